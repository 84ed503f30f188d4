"""Rheology fits across a sweep, weighted by the runs' standard errors, with 95 % intervals.

Laws (docs/physics.md / the paper): mu(I) = mu_0 + (mu_2 - mu_0)/(I_0/I + 1); phi(I) = phi_0 - b I;
Z(I) = Z_0 - a I^b; C(I) = C_inf - c exp(-I/I_c); A(I) = k I (through zero); alpha_l constant
(weighted mean). Z(I) is bounded (Z_0 <= 12, 0.02 <= b <= 1) so that a sweep whose Z hardly varies
cannot run off to an unphysical power law; a parameter that ends on such a bound is not
determined by the data. Each fit is weighted least squares (scipy ``curve_fit`` with sigma = the
standard errors and ``absolute_sigma=True``); intervals are +-1.96 sqrt(diag(cov)) from the fit
covariance. Runs without a steady state are left out.

Every fit carries a verdict (:func:`verdict`): "determined", or "not determined" with the reason
(a parameter at a bound, an interval that is not finite or wider than the value, or parameters
so correlated that the data fix only a combination of them); only a determined fit has
``ok`` True, and only its constants are compared with published ones as ratios.

f_0 has one definition (:func:`f0_fit`): the intercept of the weighted straight line
f = f_0 + s A through the steady runs' (A, f), with effective variances
se_f^2 + s^2 se_A^2 - 2 s cov(f, A) (f and A of a run come from the same frames). ``shearcell
gather`` computes it once and writes it, with mu^s = beta f_0 and nu^s (errors with the beta-f_0
covariance), into every row of the sweep table; the report and fits.json read it from there.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

PUBLISHED = {  # Macaulay & Rognon, 2D (docs/physics.md)
    "mu_0": 0.26, "mu_2": 0.88, "I_0": 0.29, "alpha_l": 0.72, "f_0": 1.1, "A_slope": 11.0,
    "Z_0": 4.0, "Z_a": 3.7, "Z_b": 0.21, "phi_0": 0.81, "phi_slope": 0.29,
    "C_inf": 0.46, "C_c": 0.25, "I_c": 0.29,
}

#: what the published constants mean for a comparison (docs/physics.md)
CAVEATS = {
    "alpha_l": "the published 0.72 contradicts the paper's own definition (l from the grain centre to "
               "the contact point): geometry gives about 0.36, the only value consistent with the "
               "paper's other fits; compare with the expected 0.36",
    "f_0": "published with the slope of f against A fixed at 1 (f = f_0 + A); the slope is fitted here",
    "A_slope": "A, Z, f and beta depend on kappa, e and the contact definition (docs/physics.md: A near 24 I "
               "with this contact model)",
    "Z_0": "Z depends on kappa, e and the contact definition (docs/physics.md)",
    "Z_a": "Z depends on kappa, e and the contact definition (docs/physics.md)",
    "Z_b": "Z depends on kappa, e and the contact definition (docs/physics.md)",
}
EXPECTED = {"alpha_l": (0.36, "geometry of l from the grain centre to the contact point (docs/physics.md)")}


def mu_law(I, mu_0, mu_2, I_0):
    return mu_0 + (mu_2 - mu_0) / (I_0 / I + 1)


def phi_law(I, phi_0, phi_slope):
    return phi_0 - phi_slope * I


def Z_law(I, Z_0, Z_a, Z_b):
    return Z_0 - Z_a * np.power(I, Z_b)


def C_law(I, C_inf, C_c, I_c):
    return C_inf - C_c * np.exp(-I / I_c)


def A_law(I, A_slope):
    return A_slope * I


LAWS = {
    # name: (x key, y key, function, parameter names, initial guess[, bounds])
    "mu(I)": ("I", "mu", mu_law, ("mu_0", "mu_2", "I_0"), (0.26, 0.8, 0.3)),
    # the same law on the contact stress's ratio tau_c/P_c: the paper's mu (its stress is from the contacts)
    "mu_c(I)": ("I", "mu_c", mu_law, ("mu_0", "mu_2", "I_0"), (0.26, 0.8, 0.3)),
    "phi(I)": ("I", "phi", phi_law, ("phi_0", "phi_slope"), (0.8, 0.3)),
    "Z(I)": ("I", "Z", Z_law, ("Z_0", "Z_a", "Z_b"), (4.0, 3.7, 0.21), ([0.0, 0.0, 0.02], [12.0, 20.0, 1.0])),
    "C(I)": ("I", "C", C_law, ("C_inf", "C_c", "I_c"), (0.46, 0.25, 0.29)),
    "A(I)": ("I", "A", A_law, ("A_slope",), (11.0,)),
}

#: the published laws at a given I, for the point-by-point comparison (no fitting)
PUBLISHED_LAWS = {
    "mu": lambda I: mu_law(I, PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"]),
    "mu_c": lambda I: mu_law(I, PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"]),
    "phi": lambda I: phi_law(I, PUBLISHED["phi_0"], PUBLISHED["phi_slope"]),
    "Z": lambda I: Z_law(I, PUBLISHED["Z_0"], PUBLISHED["Z_a"], PUBLISHED["Z_b"]),
    "C": lambda I: C_law(I, PUBLISHED["C_inf"], PUBLISHED["C_c"], PUBLISHED["I_c"]),
    "A": lambda I: A_law(I, PUBLISHED["A_slope"]),
    "f_minus_A": lambda I: PUBLISHED["f_0"] + 0 * np.asarray(I, float),
    "alpha_l": lambda I: PUBLISHED["alpha_l"] + 0 * np.asarray(I, float),
}
PUBLISHED_LAW_TEXT = {
    "mu": "0.26 + 0.62/(0.29/I + 1)", "mu_c": "0.26 + 0.62/(0.29/I + 1)", "phi": "0.81 - 0.29 I", "Z": "4.0 - 3.7 I^0.21",
    "C": "0.46 - 0.25 exp(-I/0.29)", "A": "11 I", "f_minus_A": "f_0 = 1.1", "alpha_l": "0.72",
}

CORRELATION_LIMIT = 0.9999     # |corr| above this: only a combination of two parameters is fixed


def verdict(values, cov, names, bounds=None) -> tuple[str, list[str]]:
    """("determined" | "not determined", reasons) of fitted parameters and their covariance."""
    values = np.asarray(values, float)
    cov = np.asarray(cov, float)
    reasons = []
    se = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(len(values), math.inf)
    if bounds is not None:
        lo, hi = (np.broadcast_to(np.asarray(b, float), values.shape) for b in bounds)
        for k, v, a, b in zip(names, values, lo, hi):
            width = b - a if math.isfinite(a) and math.isfinite(b) else 0.0
            for edge, side in ((a, "lower"), (b, "upper")):
                if math.isfinite(edge) and abs(v - edge) <= 1e-6 * max(1.0, abs(edge)) + 1e-4 * width:
                    reasons.append(f"{k} = {v:.4g} is at its {side} bound {edge:g}")
    for k, v, e in zip(names, values, se):
        if not math.isfinite(e):
            reasons.append(f"the interval of {k} is unbounded (singular covariance)")
        elif e > abs(v):
            reasons.append(f"the interval of {k} ({v:.3g} +- {e:.2g}) is wider than its value")
    if len(values) > 1 and np.all(np.isfinite(se)) and np.all(se > 0):
        R = cov / np.outer(se, se)
        for i in range(len(names)):
            for j in range(i + 1, len(names)):
                if abs(R[i, j]) > CORRELATION_LIMIT:
                    reasons.append(f"ill-conditioned: {names[i]} and {names[j]} are correlated at "
                                   f"{R[i, j]:+.6f} (only a combination of them is fixed)")
    return ("not determined" if reasons else "determined"), reasons


#: the scatter statement of a fit whose chi^2/dof lies above its expected spread
NOT_DESCRIBED = "the model does not describe the data within their errors"


def scatter(chi2_per_dof: float, dof: int) -> dict:
    """The scatter verdict of a weighted fit (docs/physics.md, Errors). For data that the model
    describes within their (Gaussian) errors, chi^2/dof has mean 1 and standard deviation
    sqrt(2/dof). Rule: chi^2/dof > 1 + sqrt(2/dof) says :data:`NOT_DESCRIBED`, and the parameter
    errors are scaled by the Birge ratio sqrt(chi^2/dof) (so are the intervals and every ratio
    built from them); otherwise the errors stand (scale 1; a chi^2/dof below 1 never shrinks them)."""
    chi2 = float(chi2_per_dof)
    if dof <= 0 or not math.isfinite(chi2):
        return {"dof": int(dof), "chi2_spread": math.nan, "birge_ratio": 1.0, "errors_scaled": False,
                "scatter": f"no check of the scatter: {dof} degrees of freedom"}
    spread = math.sqrt(2.0 / dof)
    rule = f"chi^2/dof = {chi2:.3g} against 1 + sqrt(2/dof) = {1 + spread:.3g} (dof {dof})"
    if chi2 > 1 + spread:
        b = math.sqrt(chi2)
        return {"dof": int(dof), "chi2_spread": spread, "birge_ratio": b, "errors_scaled": True,
                "scatter": f"{NOT_DESCRIBED}: {rule}; parameter errors scaled by sqrt(chi^2/dof) = {b:.3g} (Birge ratio)"}
    return {"dof": int(dof), "chi2_spread": spread, "birge_ratio": 1.0, "errors_scaled": False,
            "scatter": f"the data scatter within their errors: {rule}"}


def _result(names, p, cov, n, chi2, bounds=None, interval="95 % from the weighted fit covariance (absolute sigma)"):
    """A fit's record; ``chi2`` is chi^2/dof with dof = n - len(names). The covariance is scaled
    by chi^2/dof when :func:`scatter` says so, before the verdict and the errors are drawn from it."""
    sc = scatter(chi2, int(n) - len(names))
    cov = np.asarray(cov, float) * sc["birge_ratio"] ** 2
    if sc["errors_scaled"]:
        interval += ", scaled by the Birge ratio sqrt(chi^2/dof)"
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(len(names), math.nan)
    status, reasons = verdict(p, cov, names, bounds)
    se_safe = np.where(err > 0, err, np.nan)
    corr = (np.asarray(cov) / np.outer(se_safe, se_safe)).tolist() if len(names) > 1 else [[1.0]]
    return {"ok": status == "determined", "status": status, "reason": "; ".join(reasons), "n": int(n),
            "chi2_per_dof": float(chi2), **sc,
            "params": {k: {"value": float(v), "se": float(e), "ci95": [float(v - 1.96 * e), float(v + 1.96 * e)]}
                       for k, v, e in zip(names, p, err)},
            "correlation": corr, "interval": interval}


def fit_law(x, y, se, fn, names, p0, bounds=(-np.inf, np.inf)) -> dict:
    x, y, se = (np.asarray(a, dtype=float) for a in (x, y, se))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(se) & (se > 0)
    npar = len(names)
    if ok.sum() < npar + 1:
        return {"ok": False, "status": "not determined", "n": int(ok.sum()),
                "reason": f"{int(ok.sum())} usable runs for {npar} parameters"}
    try:
        p, cov = curve_fit(fn, x[ok], y[ok], p0=p0, sigma=se[ok], absolute_sigma=True, maxfev=20000,
                           bounds=bounds)
    except (RuntimeError, ValueError) as exc:
        return {"ok": False, "status": "not determined", "reason": f"fit did not converge ({exc})", "n": int(ok.sum())}
    resid = (y[ok] - fn(x[ok], *p)) / se[ok]
    chi2 = float((resid ** 2).sum() / max(ok.sum() - npar, 1))
    has_bounds = not (np.all(np.isinf(bounds[0])) and np.all(np.isinf(bounds[1])))
    return _result(names, p, cov, ok.sum(), chi2, bounds if has_bounds else None)


def _col(rows, k):
    return np.array([_num(r.get(k)) for r in rows], dtype=float)


def _num(v):
    try:
        return math.nan if v is None or v == "" else float(v)
    except (TypeError, ValueError):
        return math.nan


#: the family the sweep's laws are fitted over when a sweep mixes geometries or engines
PREFERRED_FAMILY = ("lees-edwards", "lammps")


def _family_of(row: dict) -> tuple[str, str]:
    g, e = row.get("geometry"), row.get("engine")
    return (g if isinstance(g, str) and g else "lees-edwards", e if isinstance(e, str) and e else "lammps")


def fit_family(rows: list[dict]) -> tuple[list[int], str, list[str]]:
    """(indices of the rows the sweep's laws are fitted over, which family that is, runs left out).

    A law such as mu(I) is a property of one flow in one engine: walls runs measure the core of a
    different geometry, and the same scene run on two engines would count twice. So the laws are
    fitted over one (geometry, engine) family: Lees-Edwards in LAMMPS when the sweep has it (the
    paper's geometry), otherwise the family with the most runs; the other runs are listed as left
    out (the engines section compares them).
    """
    fams: dict[tuple[str, str], list[int]] = {}
    for i, r in enumerate(rows):
        fams.setdefault(_family_of(r), []).append(i)
    if not fams:
        return [], "no runs", []
    key = PREFERRED_FAMILY if PREFERRED_FAMILY in fams else max(sorted(fams), key=lambda k: len(fams[k]))
    left = [str(rows[i].get("run")) for k, idx in fams.items() if k != key for i in idx]
    return fams[key], f"geometry {key[0]}, engine {key[1]}", left


def f0_fit(rows: list[dict]) -> dict:
    """f = f_0 + s A over the steady runs (the one definition of f_0; module docstring).

    Weighted least squares with effective variances se_f^2 + s^2 se_A^2 - 2 s cov(f, A)
    (iterated on s); the intervals from the fit covariance. Also returns, for the runs in the
    fit, the derivatives of f_0 with respect to each run's f and A ("d_f0_d_f", "d_f0_d_A"),
    which carry a run's beta-f and beta-A covariances into cov(beta, f_0).
    """
    names = ("f_0", "f_slope")
    family, _, _ = fit_family(rows)
    use = [i for i in family if rows[i].get("steady", True) in (True, "True", "true", 1)]
    f, A = _col(rows, "f")[use], _col(rows, "A")[use]
    sf, sA = _col(rows, "f_se")[use], _col(rows, "A_se")[use]
    cfa = np.nan_to_num(_col(rows, "cov_f_A")[use])
    sA = np.where(np.isfinite(sA), sA, 0.0)
    ok = np.isfinite(f) & np.isfinite(A) & np.isfinite(sf) & (sf > 0)
    idx = [use[i] for i in np.nonzero(ok)[0]]
    f, A, sf, sA, cfa = f[ok], A[ok], sf[ok], sA[ok], cfa[ok]
    if len(f) < 3:
        return {"ok": False, "status": "not determined", "n": len(f),
                "reason": f"{len(f)} usable runs for 2 parameters and a check"}
    X = np.column_stack([np.ones_like(A), A])
    s = np.polyfit(A, f, 1)[0] if np.ptp(A) > 0 else 0.0
    for _ in range(20):
        var = sf ** 2 + s ** 2 * sA ** 2 - 2 * s * cfa
        var = np.maximum(var, 1e-6 * (sf ** 2 + s ** 2 * sA ** 2))     # |r| <= 1 keeps it >= 0
        W = 1 / var
        M = X.T @ (W[:, None] * X)
        try:
            cov = np.linalg.inv(M)
        except np.linalg.LinAlgError:
            return {"ok": False, "status": "not determined", "n": len(f),
                    "reason": "singular normal equations (the runs' A do not spread): f_0 is not determined"}
        p = cov @ (X.T @ (W * f))
        if abs(p[1] - s) <= 1e-12 * max(1.0, abs(s)):
            break
        s = p[1]
    resid = f - X @ p
    chi2 = float((W * resid ** 2).sum() / max(len(f) - 2, 1))
    out = _result(names, p, cov, len(f), chi2,
                  interval="95 % from the weighted fit covariance (effective variances, absolute sigma)")
    H = cov @ (X.T * W)                                   # p = H f for fixed weights
    out["runs"] = [rows[i].get("run") for i in idx]
    out["d_f0_d_f"] = H[0].tolist()
    out["d_f0_d_A"] = (-p[1] * H[0] + cov[0, 1] * W * resid).tolist()
    out["cov_f0_slope"] = float(cov[0, 1]) * out["birge_ratio"] ** 2
    return out


def f0_columns(rows: list[dict]) -> list[dict]:
    """Per row: the sweep's f_0 (:func:`f0_fit`) and this run's mu^s = beta f_0 and nu^s.

    var(mu^s) = f_0^2 se_beta^2 + beta^2 se_f0^2 + 2 beta f_0 cov(beta, f_0), with cov(beta, f_0) =
    df_0/df cov(beta, f) + df_0/dA cov(beta, A) for a run in the fit (0 for a run outside it).
    """
    fit = f0_fit(rows)
    p = fit.get("params", {})
    f0 = p.get("f_0", {}).get("value", math.nan)
    f0_se = p.get("f_0", {}).get("se", math.nan)
    base = {"f0": f0, "f0_se": f0_se, "f0_slope": p.get("f_slope", {}).get("value", math.nan),
            "f0_slope_se": p.get("f_slope", {}).get("se", math.nan), "f0_cov_slope": fit.get("cov_f0_slope", math.nan),
            "f0_n": fit.get("n", 0), "f0_chi2_per_dof": fit.get("chi2_per_dof", math.nan),
            "f0_status": fit["status"], "f0_reason": fit.get("reason", ""), "f0_scatter": fit.get("scatter", "")}
    grads = dict(zip(fit.get("runs", []), zip(fit.get("d_f0_d_f", []), fit.get("d_f0_d_A", []))))
    out = []
    for r in rows:
        col = dict(base)
        beta, beta_se = _num(r.get("beta")), _num(r.get("beta_se"))
        gf, gA = grads.get(r.get("run"), (0.0, 0.0))
        cov_bf0 = gf * np.nan_to_num(_num(r.get("cov_beta_f"))) + gA * np.nan_to_num(_num(r.get("cov_beta_A")))
        mu_s = beta * f0
        var = f0 ** 2 * beta_se ** 2 + beta ** 2 * f0_se ** 2 + 2 * beta * f0 * cov_bf0
        col.update(mu_s=mu_s, mu_s_se=math.sqrt(var) if var >= 0 else math.nan, cov_beta_f0=cov_bf0)
        scale = _num(r.get("nu_scale"))
        col.update(nu_s=mu_s * scale, nu_s_se=col["mu_s_se"] * scale)
        out.append(col)
    return out


def f0_record(row: dict) -> dict:
    """The f(A) fit as stored in a gathered row (no refit: one f_0 for table, fits and figures)."""
    status = row.get("f0_status") or "not determined"
    rec = {"ok": status == "determined", "status": status, "reason": row.get("f0_reason") or "",
           "n": int(_num(row.get("f0_n")) or 0), "chi2_per_dof": _num(row.get("f0_chi2_per_dof")),
           "interval": "95 % from the weighted fit covariance (effective variances, absolute sigma)",
           "source": "the sweep table's f0 columns (computed once by shearcell gather)"}
    n_fit = rec["n"]
    rec.update(scatter(rec["chi2_per_dof"], n_fit - 2))      # the errors in the row are already scaled
    if rec["errors_scaled"]:
        rec["interval"] += ", scaled by the Birge ratio sqrt(chi^2/dof)"
    if math.isfinite(_num(row.get("f0"))):
        rec["params"] = {}
        for k, col in (("f_0", "f0"), ("f_slope", "f0_slope")):
            v, e = _num(row.get(col)), _num(row.get(col + "_se"))
            rec["params"][k] = {"value": v, "se": e, "ci95": [v - 1.96 * e, v + 1.96 * e]}
        rec["cov_f0_slope"] = _num(row.get("f0_cov_slope"))
    return rec


def sweep_fits(rows: list[dict]) -> dict:
    """All laws over the steady runs of one family of a sweep (rows as in the sweep table;
    :func:`fit_family`: one geometry and engine).

    f(A) is read from the rows' f0 columns when they are there (the gathered table), otherwise
    fitted by :func:`f0_fit`: the same definition either way.
    """
    family, family_name, left_out = fit_family(rows)
    steady = [rows[i] for i in family if rows[i].get("steady", True) in (True, "True", "true", 1)]

    def col(k):
        return _col(steady, k)

    def lower_bounds(key):      # runs whose error of key is a lower bound (weights too large)
        return [r.get("run") for r in steady
                if key in [k.strip() for k in str(r.get("lower_bound_errors") or "").split(",")]]

    out = {}
    for name, (xk, yk, fn, names, p0, *bounds) in LAWS.items():
        if steady and xk in steady[0] and yk in steady[0]:
            out[name] = fit_law(col(xk), col(yk), col(yk + "_se"), fn, names, p0, *bounds)
            out[name]["runs_with_lower_bound_errors"] = lower_bounds(yk)
            out[name]["family"], out[name]["runs_left_out"] = family_name, left_out
        else:
            why = (f"no steady run to fit ({len(family)} run(s) of the family, none in a steady state)"
                   if not steady else f"no {xk} in the runs")
            out[name] = {"ok": False, "status": "not determined", "reason": why, "n": 0}
    if rows and "f0" in rows[0]:
        out["f(A)"] = f0_record(rows[0])
    else:
        fit = f0_fit(rows)
        out["f(A)"] = {k: v for k, v in fit.items() if k not in ("runs", "d_f0_d_f", "d_f0_d_A")}
    a, ase = col("alpha_l"), col("alpha_l_se")
    ok = np.isfinite(a) & np.isfinite(ase) & (ase > 0)
    if ok.any():
        w = 1 / ase[ok] ** 2
        m = float((w * a[ok]).sum() / w.sum())
        e = float(1 / math.sqrt(w.sum()))
        out["alpha_l"] = {"ok": True, "status": "determined", "reason": "", "n": int(ok.sum()),
                          "params": {"alpha_l": {"value": m, "se": e, "ci95": [m - 1.96 * e, m + 1.96 * e]}},
                          "interval": "weighted mean"}
    # closure: mu against beta (f_0 + s A), with the sweep's f_0 and slope
    fa = out.get("f(A)", {})
    if fa.get("ok"):
        f0, s = fa["params"]["f_0"]["value"], fa["params"]["f_slope"]["value"]
        pred = col("beta") * (f0 + s * col("A"))
        with np.errstate(invalid="ignore", divide="ignore"):
            rel = np.abs(pred / col("mu") - 1)
        out["closure"] = {"ok": True, "status": "determined", "reason": "", "f_0": f0, "f_slope": s,
                          "mu": col("mu").tolist(), "beta_f0_plus_sA": pred.tolist(),
                          "max_relative_difference": float(np.nanmax(rel)) if np.isfinite(rel).any() else math.nan}
    return out


def compare_published(fits: dict) -> list[dict]:
    """Rows (law, constant, ours, se, interval, published, status, ratio, note) for every fitted
    constant with a published value. The ratio is given only for a determined fit; a constant
    whose published value is known to be inconsistent carries that note (and the expected value).
    """
    rows = []
    for name, res in fits.items():
        for k, v in (res.get("params") or {}).items():
            if k not in PUBLISHED:
                continue
            det = bool(res.get("ok"))
            row = {"law": name, "constant": k, "value": v["value"], "se": v["se"],
                   "ci95_low": v["ci95"][0], "ci95_high": v["ci95"][1], "published": PUBLISHED[k],
                   "status": "determined" if det else f"not determined: {res.get('reason', '')}",
                   "ratio": v["value"] / PUBLISHED[k] if det else math.nan,
                   "ratio_se": v["se"] / PUBLISHED[k] if det else math.nan,
                   "expected": math.nan, "note": CAVEATS.get(k, ""),
                   "chi2_per_dof": res.get("chi2_per_dof", math.nan), "scatter": res.get("scatter", "")}
            if k in EXPECTED:
                row["expected"] = EXPECTED[k][0]
                row["ratio_to_expected"] = v["value"] / EXPECTED[k][0] if det else math.nan
            rows.append(row)
    return rows


def pointwise_published(rows: list[dict]) -> list[dict]:
    """Each steady run's value against the published law at its measured I (no fitting).

    ratio = y / law(I); its error from y's and I's standard errors (law'(I) se_I, numerically).
    """
    out = []
    for r in rows:
        if r.get("steady", True) not in (True, "True", "true", 1):
            continue
        I, I_se = _num(r.get("I")), np.nan_to_num(_num(r.get("I_se")))
        if not (math.isfinite(I) and I > 0):
            continue
        for key, law in PUBLISHED_LAWS.items():
            y, se = _num(r.get(key)), _num(r.get(key + "_se"))
            if not math.isfinite(y):
                continue
            g = float(law(I))
            h = 1e-6 * I
            dg = float((law(I + h) - law(I - h)) / (2 * h))
            ratio = y / g
            rse = math.sqrt((se / g) ** 2 + (y * dg / g ** 2 * I_se) ** 2) if math.isfinite(se) else math.nan
            row = {"run": r.get("run"), "I": I, "quantity": key, "value": y, "se": se,
                   "published_law": PUBLISHED_LAW_TEXT[key], "published_at_I": g, "ratio": ratio, "ratio_se": rse,
                   "note": CAVEATS.get("alpha_l" if key == "alpha_l" else ("f_0" if key == "f_minus_A" else
                                       ("Z_0" if key == "Z" else ("A_slope" if key == "A" else ""))), "")}
            if key == "alpha_l":
                row["expected"] = EXPECTED["alpha_l"][0]
                row["ratio_to_expected"] = y / EXPECTED["alpha_l"][0]
            out.append(row)
    return out
