"""Lois's constitutive tests across the runs of a sweep: the pressure model and the STZ steady state.

Rows are those of the gathered sweep table (one per run; columns as ``shearcell gather`` writes
them). Runs without a steady state are left out. Symbols as in docs/physics.md ("Kinetic theory,
pressure model and STZ (Lois)").

- Pressure model: (p^s - p^bc)/p^bc = 2 (G - G^r)/(1 - G), G = alpha (z - 1), r = xi/xi_el,
  alpha = 1/D. Per run: the measured left side (``pressure_excess`` from the collision windows)
  against the prediction from the run's z (``z_I``) and xi/xi_el, with the prediction's error
  propagated from those of z and r (numerical derivatives, independent); chi^2 over the runs with
  its p-value (``consistent`` at the 0.01 level or ``rejected``). The talk's sum runs to
  xi/xi_el - 1 (an integer); the closed form is used for any r >= 1, as the talk writes it.
  alpha is also fitted (one parameter, bounded to (0, 1]) with a verdict as in :mod:`.fits`.
  xi/xi_el is xi_g/xi_el (the grain-centred lengths, :mod:`.gather`). The model always gets a
  verdict where z and the measured ratio exist: the bound (p^s - p^bc)/p^bc <= 2G/(1 - G), which
  holds for every xi/xi_el >= 1, is tested on every run, and the full prediction where xi/xi_el is
  determined ("accepted", or "rejected at N sigma" from 3 standard errors, :func:`pressure_model_test`).
- STZ flowing steady state: d gamma_dot / sqrt(T) = A [sinh(kappa mu) - cosh(kappa mu)/(zeta mu)],
  mu = s/p, with A (the proportionality constant), kappa and zeta fitted (weighted by the error
  of the left side; the error of mu is left out). Bounds A in (0, 100], kappa in (0, 50],
  zeta in (0, 1e3]; a constant at a bound, with an unbounded or wider-than-value interval or
  ill-conditioned is "not determined" (:func:`.fits.verdict`). d = 1 (natural units).
"""
from __future__ import annotations

import math

import numpy as np
from scipy import stats as sps
from scipy.optimize import curve_fit

from .fits import _num, _result, fit_family, fit_law

LEVEL = 0.01


def _steady(rows):
    """The steady runs of the one (geometry, engine) family the sweep's laws are fitted over
    (:func:`fits.fit_family`: a walls core, or the same scene on another engine, is not pooled)."""
    family, _, _ = fit_family(rows)
    return [rows[i] for i in family if rows[i].get("steady", True) in (True, "True", "true", 1)]


def pressure_model(G, r):
    """2 (G - G^r)/(1 - G)."""
    G, r = np.asarray(G, float), np.asarray(r, float)
    return 2 * (G - np.power(G, r)) / (1 - G)


def xi_el_not_determined(rows: list[dict]) -> str | None:
    """"not determined: xi_el not determined (reference ...: reason)" when the sweep's xi_el is not."""
    return next((str(r["xi_over_xi_el_status"]) for r in rows
                 if "xi_el not determined" in str(r.get("xi_over_xi_el_status") or "")), None)


#: standard errors at which a measured ratio beyond the model's bound (or prediction) rejects it
REJECT_SIGMA = 3.0


def pressure_bound(G):
    """2G/(1 - G): the largest (p^s - p^bc)/p^bc the model allows for any xi/xi_el >= 1 (G < 1)."""
    G = np.asarray(G, float)
    return 2 * G / (1 - G)


def _verdict(dist: float) -> str:
    return (f"rejected at {dist:.1f} sigma" if dist >= REJECT_SIGMA else "accepted") if math.isfinite(dist) else "no verdict"


def pressure_model_test(rows: list[dict], D: int | None = None) -> dict:
    """The pressure model against the runs, with a verdict (module docstring, docs/physics.md).

    Per steady run with ``pressure_excess`` and ``z_I``: the bound 2G/(1 - G) (G = alpha (z - 1),
    alpha = 1/D, error from z's) beside the measured ratio, the distance (measured - bound) in
    combined standard errors, and "rejected at N sigma" when it is at least :data:`REJECT_SIGMA`;
    where xi/xi_el (= xi_g/xi_el) is determined, the full prediction 2 (G - G^r)/(1 - G) the same
    way (|residual|), with chi^2 over those runs. The sweep's status: "rejected" when any run
    rejects the bound or the prediction at >= 3 sigma (the worst named), else "accepted"; "cannot
    be tested" only when no run has the two measured numbers.
    """
    use = _steady(rows)
    per, chi2, n, left_out = [], 0.0, 0, []
    el = xi_el_not_determined(rows)                                   # a sweep-wide fact
    for row in use:
        y, ye = _num(row.get("pressure_excess")), _num(row.get("pressure_excess_se"))
        z, ze = _num(row.get("z_I")), np.nan_to_num(_num(row.get("z_I_se")))
        Dr = _num(row.get("dimension")) if D is None else D
        if not all(map(math.isfinite, (y, ye, z, Dr))):
            continue
        alpha = 1.0 / int(Dr)
        G = alpha * (z - 1)
        rec = {"run": row.get("run"), "G": G, "G_se": alpha * ze, "z_minus_1": z - 1,
               "measured": y, "measured_se": ye}
        if G < 1:
            B = float(pressure_bound(G))
            Be = 2 / (1 - G) ** 2 * alpha * ze
            sig = math.hypot(ye, Be)
            dist = (y - B) / sig if sig > 0 else (math.inf if y > B else -math.inf)
            rec.update(bound=B, bound_se=Be, bound_distance_in_se=dist, bound_verdict=_verdict(dist))
        else:
            rec.update(bound=math.nan, bound_se=math.nan, bound_distance_in_se=math.nan,
                       bound_verdict=f"no bound: G = {G:.3g} >= 1")
        status = str(row.get("xi_over_xi_el_status") or "")
        r, re = _num(row.get("xi_over_xi_el")), _num(row.get("xi_over_xi_el_se"))
        rec.update(xi_over_xi_el=r, predicted=math.nan, predicted_se=math.nan, residual_in_se=math.nan,
                   prediction_verdict="no verdict: " + (status.removeprefix("not determined: ") or "no xi/xi_el")
                   if status.startswith("not determined") or not math.isfinite(r) else "")
        if status.startswith("not determined") or not math.isfinite(r):
            left_out.append({"run": row.get("run"), "reason": status or "no xi/xi_el (gather --reference)"})
        else:
            pred = float(pressure_model(G, r))
            hG, hr = 1e-6, 1e-6 * max(1.0, abs(r))
            dG = float((pressure_model(G + hG, r) - pressure_model(G - hG, r)) / (2 * hG))
            dr = float((pressure_model(G, r + hr) - pressure_model(G, r - hr)) / (2 * hr))
            pe = math.sqrt((dG * alpha * ze) ** 2 + (dr * np.nan_to_num(re)) ** 2)
            tot = math.hypot(ye, pe)
            resid = (y - pred) / tot if tot > 0 else math.nan
            rec.update(predicted=pred, predicted_se=pe, residual_in_se=resid, prediction_verdict=_verdict(abs(resid)))
            if math.isfinite(resid):
                chi2 += resid ** 2
                n += 1
        per.append(rec)
    out = {"runs": per, "n": n, "alpha": "1/D", "left_out": left_out, "reject_sigma": REJECT_SIGMA,
           "rule": (f"rejected when a measured (p^s - p^bc)/p^bc lies {REJECT_SIGMA:g} or more combined standard errors "
                    "above the bound 2G/(1 - G) (valid for every xi/xi_el >= 1, G < 1), or as far from the full "
                    "prediction 2 (G - G^(xi/xi_el))/(1 - G)")}
    bounds = [p for p in per if math.isfinite(p["bound_distance_in_se"])]
    if not bounds:
        out.update(status="cannot be tested", reason="no steady run has pressure_excess and z_I with G < 1 "
                   "(observable 'collisions')")
        return out
    worst_b = max(bounds, key=lambda p: p["bound_distance_in_se"])
    parts = [f"bound: {len(bounds)} runs, the largest excess over 2G/(1 - G) is {worst_b['bound_distance_in_se']:.1f} "
             f"sigma (run {worst_b['run']}: {worst_b['measured']:.3g} +- {worst_b['measured_se']:.2g} against "
             f"{worst_b['bound']:.3g} +- {worst_b['bound_se']:.2g}), {_verdict(worst_b['bound_distance_in_se'])}"]
    full = [p for p in per if math.isfinite(p["residual_in_se"])]
    worst_p = max(full, key=lambda p: abs(p["residual_in_se"])) if full else None
    if worst_p is not None:
        pv = float(sps.chi2.sf(chi2, n))
        out.update(chi2=chi2, dof=n, p_value=pv)
        parts.append(f"full prediction with xi_g/xi_el: {n} runs, chi^2 = {chi2:.3g} (p = {pv:.3g}), the largest "
                     f"residual {worst_p['residual_in_se']:+.1f} sigma (run {worst_p['run']}), "
                     f"{_verdict(abs(worst_p['residual_in_se']))}")
        out["alpha_fit"] = fit_alpha(full)
    else:
        parts.append("full prediction: no verdict, " + (el.removeprefix("not determined: ") if el else
                     "no run has a determined xi_g/xi_el (observable 'correlations' and gather --reference)"))
    if left_out and worst_p is not None:
        parts.append(f"{len(left_out)} runs without a determined xi/xi_el are tested against the bound only")
    rejected = worst_b["bound_distance_in_se"] >= REJECT_SIGMA or (
        worst_p is not None and abs(worst_p["residual_in_se"]) >= REJECT_SIGMA)
    out.update(status="rejected" if rejected else "accepted", reason="; ".join(parts))
    return out


def fit_alpha(per: list[dict]) -> dict:
    """Fit alpha in G = alpha (z - 1) to the runs of :func:`pressure_model_test`."""
    x = np.array([[p["z_minus_1"], p["xi_over_xi_el"]] for p in per], float).T.reshape(2, -1)
    y = np.array([p["measured"] for p in per], float)
    se = np.array([p["measured_se"] for p in per], float)
    ok = np.all(np.isfinite(x), axis=0) & np.isfinite(y) & np.isfinite(se) & (se > 0)
    if ok.sum() < 2:
        return {"ok": False, "status": "not determined", "n": int(ok.sum()),
                "reason": f"{int(ok.sum())} usable runs for 1 parameter"}

    def fn(X, a):
        return pressure_model(a * X[0], X[1])

    bounds = ([1e-6], [1.0])
    try:
        p, cov = curve_fit(fn, x[:, ok], y[ok], p0=[0.4], sigma=se[ok], absolute_sigma=True, bounds=bounds)
    except (RuntimeError, ValueError) as exc:
        return {"ok": False, "status": "not determined", "n": int(ok.sum()), "reason": f"fit did not converge ({exc})"}
    chi2 = float((((y[ok] - fn(x[:, ok], *p)) / se[ok]) ** 2).sum() / max(ok.sum() - 1, 1))
    return _result(("alpha",), p, cov, ok.sum(), chi2, bounds)


def stz_law(mu, A, kappa, zeta):
    """A [sinh(kappa mu) - cosh(kappa mu)/(zeta mu)]."""
    mu = np.asarray(mu, float)
    return A * (np.sinh(kappa * mu) - np.cosh(kappa * mu) / (zeta * mu))


STZ_BOUNDS = ([1e-9, 1e-6, 1e-6], [100.0, 50.0, 1e3])
STZ_STARTS = [(A, k, z) for A in (0.01, 1.0) for k in (1.0, 5.0, 20.0) for z in (2.0, 10.0, 100.0)]


def stz_columns(rows: list[dict]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(mu, d gamma_dot/sqrt(T), its error) of the steady runs (d = 1)."""
    use = _steady(rows)
    mu = np.array([_num(r.get("mu")) for r in use])
    gd, gde = (np.array([_num(r.get(k)) for r in use]) for k in ("gamma_dot", "gamma_dot_se"))
    T, Te = (np.array([_num(r.get(k)) for r in use]) for k in ("T", "T_se"))
    with np.errstate(invalid="ignore", divide="ignore"):
        y = gd / np.sqrt(T)
        ye = np.abs(y) * np.sqrt(np.nan_to_num(gde / gd) ** 2 + (0.5 * Te / T) ** 2)
    return mu, y, ye


def stz_fit(mu, y, se) -> dict:
    """The STZ steady-state law fitted to (mu, y +- se); the best of several starting points."""
    best = None
    for p0 in STZ_STARTS:
        res = fit_law(mu, y, se, stz_law, ("A", "kappa", "zeta"), p0, STZ_BOUNDS)
        if "params" not in res:
            if best is None:
                best = res
            continue
        if best is None or "params" not in best or res["chi2_per_dof"] < best["chi2_per_dof"] - 1e-9:
            best = res
    best["law"] = "d gamma_dot / sqrt(T) = A [sinh(kappa mu) - cosh(kappa mu) / (zeta mu)]"
    return best

