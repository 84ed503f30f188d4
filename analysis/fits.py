"""Rheology fits across a sweep, weighted by the runs' standard errors, with 95 % intervals.

Laws (PHYSICS.md / the paper): mu(I) = mu_0 + (mu_2 - mu_0)/(I_0/I + 1); phi(I) = phi_0 - b I;
Z(I) = Z_0 - a I^b; C(I) = C_inf - c exp(-I/I_c); A(I) = k I (through zero); f = f_0 + s A;
alpha_l constant (weighted mean); closure mu = beta (f_0 + A) tested as mu against beta (f_0 + A).
Z(I) is bounded (Z_0 <= 12, 0.02 <= b <= 1) so that a sweep whose Z hardly varies cannot run off
to an unphysical power law. Each fit is weighted least squares (scipy ``curve_fit`` with sigma = the standard errors and
``absolute_sigma=True``); intervals are +-1.96 sqrt(diag(cov)) from the fit covariance. Runs
without a steady state are left out.
"""
from __future__ import annotations

import math

import numpy as np
from scipy.optimize import curve_fit

PUBLISHED = {  # Macaulay & Rognon, 2D (PHYSICS.md)
    "mu_0": 0.26, "mu_2": 0.88, "I_0": 0.29, "alpha_l": 0.72, "f_0": 1.1, "A_slope": 11.0,
    "Z_0": 4.0, "Z_a": 3.7, "Z_b": 0.21, "phi_0": 0.81, "phi_slope": 0.29,
    "C_inf": 0.46, "C_c": 0.25, "I_c": 0.29,
}


def mu_law(I, mu_0, mu_2, I_0):
    return mu_0 + (mu_2 - mu_0) / (I_0 / I + 1)


LAWS = {
    # name: (x key, y key, function, parameter names, initial guess)
    "mu(I)": ("I", "mu", mu_law, ("mu_0", "mu_2", "I_0"), (0.26, 0.8, 0.3)),
    "phi(I)": ("I", "phi", lambda I, phi_0, phi_slope: phi_0 - phi_slope * I, ("phi_0", "phi_slope"), (0.8, 0.3)),
    "Z(I)": ("I", "Z", lambda I, Z_0, Z_a, Z_b: Z_0 - Z_a * np.power(I, Z_b), ("Z_0", "Z_a", "Z_b"), (4.0, 3.7, 0.21),
             ([0.0, 0.0, 0.02], [12.0, 20.0, 1.0])),
    "C(I)": ("I", "C", lambda I, C_inf, C_c, I_c: C_inf - C_c * np.exp(-I / I_c), ("C_inf", "C_c", "I_c"), (0.46, 0.25, 0.29)),
    "A(I)": ("I", "A", lambda I, A_slope: A_slope * I, ("A_slope",), (11.0,)),
    "f(A)": ("A", "f", lambda A, f_0, f_slope: f_0 + f_slope * A, ("f_0", "f_slope"), (1.1, 1.0)),
}


def fit_law(x, y, se, fn, names, p0, bounds=(-np.inf, np.inf)) -> dict:
    x, y, se = (np.asarray(a, dtype=float) for a in (x, y, se))
    ok = np.isfinite(x) & np.isfinite(y) & np.isfinite(se) & (se > 0)
    npar = len(names)
    if ok.sum() < npar + 1:
        return {"ok": False, "reason": f"{int(ok.sum())} usable runs for {npar} parameters", "n": int(ok.sum())}
    try:
        p, cov = curve_fit(fn, x[ok], y[ok], p0=p0, sigma=se[ok], absolute_sigma=True, maxfev=20000,
                           bounds=bounds)
    except (RuntimeError, ValueError) as exc:
        return {"ok": False, "reason": f"fit did not converge ({exc})", "n": int(ok.sum())}
    err = np.sqrt(np.diag(cov)) if np.all(np.isfinite(cov)) else np.full(npar, math.nan)
    resid = (y[ok] - fn(x[ok], *p)) / se[ok]
    return {"ok": True, "n": int(ok.sum()), "chi2_per_dof": float((resid ** 2).sum() / max(ok.sum() - npar, 1)),
            "params": {k: {"value": float(v), "se": float(e), "ci95": [float(v - 1.96 * e), float(v + 1.96 * e)]}
                       for k, v, e in zip(names, p, err)},
            "interval": "95 % from the weighted fit covariance (absolute sigma)"}


def sweep_fits(rows: list[dict]) -> dict:
    """All laws over the steady runs of a sweep (rows as in the sweep table)."""
    steady = [r for r in rows if r.get("steady", True)]

    def col(k):
        return np.array([r.get(k, math.nan) for r in steady], dtype=float)

    out = {}
    for name, (xk, yk, fn, names, p0, *bounds) in LAWS.items():
        if steady and xk in steady[0]:
            out[name] = fit_law(col(xk), col(yk), col(yk + "_se"), fn, names, p0, *bounds)
        else:
            out[name] = {"ok": False, "reason": f"no {xk} in the runs", "n": 0}
    a, ase = col("alpha_l"), col("alpha_l_se")
    ok = np.isfinite(a) & np.isfinite(ase) & (ase > 0)
    if ok.any():
        w = 1 / ase[ok] ** 2
        m = float((w * a[ok]).sum() / w.sum())
        e = float(1 / math.sqrt(w.sum()))
        out["alpha_l"] = {"ok": True, "n": int(ok.sum()), "params": {"alpha_l": {"value": m, "se": e,
                          "ci95": [m - 1.96 * e, m + 1.96 * e]}}, "interval": "weighted mean"}
    # closure: mu against beta (f_0 + A), f_0 from the f(A) fit
    if out.get("f(A)", {}).get("ok"):
        f0 = out["f(A)"]["params"]["f_0"]["value"]
        pred = col("beta") * (f0 + col("A"))
        out["closure"] = {"ok": True, "f_0": f0, "mu": col("mu").tolist(), "beta_f0_plus_A": pred.tolist(),
                          "max_relative_difference": float(np.nanmax(np.abs(pred / col("mu") - 1)))}
    return out


def compare_published(fits: dict) -> list[dict]:
    """Rows (constant, ours, se, published, ratio) for every fitted constant with a published value."""
    rows = []
    for name, res in fits.items():
        for k, v in (res.get("params") or {}).items():
            if k in PUBLISHED:
                rows.append({"law": name, "constant": k, "value": v["value"], "se": v["se"],
                             "ci95_low": v["ci95"][0], "ci95_high": v["ci95"][1],
                             "published": PUBLISHED[k], "ratio": v["value"] / PUBLISHED[k]})
    return rows
