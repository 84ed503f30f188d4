"""Lois's constitutive tests across the runs of a sweep: the pressure model and the STZ steady state.

Rows are those of the gathered sweep table (one per run; columns as ``shearcell gather`` writes
them). Runs without a steady state are left out. Symbols as in PHYSICS.md ("Kinetic theory,
pressure model and STZ (Lois)").

- Pressure model: (p^s - p^bc)/p^bc = 2 (G - G^r)/(1 - G), G = alpha (z - 1), r = xi/xi_el,
  alpha = 1/D. Per run: the measured left side (``pressure_excess`` from the collision windows)
  against the prediction from the run's z (``z_I``) and xi/xi_el, with the prediction's error
  propagated from those of z and r (numerical derivatives, independent); chi^2 over the runs with
  its p-value (``consistent`` at the 0.01 level or ``rejected``). The talk's sum runs to
  xi/xi_el - 1 (an integer); the closed form is used for any r >= 1, as the talk writes it.
  alpha is also fitted (one parameter, bounded to (0, 1]) with a verdict as in :mod:`.fits`.
  A run whose xi/xi_el is not determined (``xi_over_xi_el_status``: its xi, or the reference's
  xi_el, resolved by too few correlation shells) is left out and listed with the reason; when
  xi_el itself is not determined the model is "not tested: xi_el not determined".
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


def pressure_model_test(rows: list[dict], D: int | None = None) -> dict:
    """The pressure model against the runs (module docstring); per-run comparison and chi^2."""
    use = _steady(rows)
    per, chi2, n, left_out = [], 0.0, 0, []
    for row in use:
        status = str(row.get("xi_over_xi_el_status") or "")
        if status.startswith("not determined"):
            left_out.append({"run": row.get("run"), "reason": status})
            continue
        Dr = int(_num(row.get("dimension")) if D is None else D)
        alpha = 1.0 / Dr
        y, ye = _num(row.get("pressure_excess")), _num(row.get("pressure_excess_se"))
        z, ze = _num(row.get("z_I")), _num(row.get("z_I_se"))
        r, re = _num(row.get("xi_over_xi_el")), _num(row.get("xi_over_xi_el_se"))
        if not all(map(math.isfinite, (y, ye, z, r))):
            continue
        G = alpha * (z - 1)
        pred = float(pressure_model(G, r))
        hG, hr = 1e-6, 1e-6 * max(1.0, abs(r))
        dG = float((pressure_model(G + hG, r) - pressure_model(G - hG, r)) / (2 * hG))
        dr = float((pressure_model(G, r + hr) - pressure_model(G, r - hr)) / (2 * hr))
        pe = math.sqrt((dG * alpha * np.nan_to_num(ze)) ** 2 + (dr * np.nan_to_num(re)) ** 2)
        tot = math.hypot(ye, pe)
        resid = (y - pred) / tot if tot > 0 else math.nan
        per.append({"run": row.get("run"), "G": G, "z_minus_1": z - 1, "xi_over_xi_el": r, "measured": y, "measured_se": ye,
                    "predicted": pred, "predicted_se": pe, "residual_in_se": resid})
        if math.isfinite(resid):
            chi2 += resid ** 2
            n += 1
    out = {"runs": per, "n": n, "alpha": "1/D", "left_out": left_out}
    el = xi_el_not_determined(rows)                                   # a sweep-wide fact
    if el is not None:
        out.update(status="not tested", reason=el.removeprefix("not determined: "))
        return out
    if n == 0:
        out.update(status="not tested", reason="no run has pressure_excess, z_I and a determined xi_over_xi_el "
                   "(observables 'collisions' and 'correlations', and gather --reference)"
                   + (f"; {len(left_out)} runs left out: xi/xi_el not determined" if left_out else ""))
        return out
    p = float(sps.chi2.sf(chi2, n))
    out.update(chi2=chi2, dof=n, p_value=p, status="consistent" if p >= LEVEL else "rejected",
               reason=f"chi^2 = {chi2:.3g} for {n} runs, p = {p:.3g} (level {LEVEL:g})"
               + (f"; {len(left_out)} runs left out: xi/xi_el not determined" if left_out else ""))
    out["alpha_fit"] = fit_alpha(per)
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

