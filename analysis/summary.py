"""Window statistics: observables over the sampling window, each with a standard error.

Input: the per-frame table (dict of equal-length arrays) of :func:`observables.frame_record`.
Every window observable is a function of the table; pooled ones (C, dF_y, dl_x, da, ...) use
column sums, so "over all contacts and all frames" is exact. The standard error comes from
blocks of consecutive frames (equal strain blocks for equally spaced frames): the observable is
evaluated on each block and SE = std(block values, ddof=1)/sqrt(n_blocks). Each observable's
number of blocks comes from Flyvbjerg-Petersen reblocking of its own per-frame series (the
observable evaluated on single frames; :func:`stats.block_plan`), so its blocks outlast its
correlation time; when reblocking finds no plateau the error is marked a lower bound
(``plateau`` False, ``note``). The effective number of independent samples is reported per
series in ``blocks``. Products carry the covariance of their factors (same blocks): mu^i =
beta A. f_0 (hence mu^s, nu^s) is a sweep quantity, fitted once over the runs by
:func:`fits.f0_fit` in ``shearcell gather``; a single run reports f - A.

Normalisations (docs/physics.md): d = mean grain diameter of the frames, rho = material density,
n_c d^D, P d^(D-1), a_i = P/(rho d), I = gamma_dot d sqrt(rho/P).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .stats import block_plan, blocking, integrated_time, se_in_blocks

N_BLOCKS = 10  # used only where a caller fixes the block count

KEY_SERIES = ("P", "tau", "P_yy", "phi", "Z", "T")


@dataclass
class Context:
    D: int
    d: float
    rho: float | None
    shear_rate: float | None  # imposed or measured true rate; None: use the velocity profile


def _sum(t, k):
    return float(np.sum(t[k]))


def _mean(t, k):
    return float(np.mean(t[k]))


def pooled(t: dict, prefix: str) -> dict:
    """Means, fluctuations and Pearson correlation of (a, b) pooled over contacts and frames."""
    n = _sum(t, "n_m")
    if n == 0:
        return {k: math.nan for k in ("mean_a", "mean_b", "d_a", "d_b", "C", "mean_ab")}
    ma, mb = _sum(t, f"s_{prefix}a") / n, _sum(t, f"s_{prefix}b") / n
    va = _sum(t, f"s_{prefix}a2") / n - ma * ma
    vb = _sum(t, f"s_{prefix}b2") / n - mb * mb
    cov = _sum(t, f"s_{prefix}ab") / n - ma * mb
    da, db = math.sqrt(max(va, 0.0)), math.sqrt(max(vb, 0.0))
    return {"mean_a": ma, "mean_b": mb, "d_a": da, "d_b": db,
            "C": cov / (da * db) if da > 0 and db > 0 else math.nan, "mean_ab": _sum(t, f"s_{prefix}ab") / n}


def _P(t):
    return _mean(t, "P")


def _rate(t, ctx: Context):
    return ctx.shear_rate if ctx.shear_rate is not None else _mean(t, "gamma_dot_profile")


def _delta_a(t):
    n = _sum(t, "n_a")
    if n == 0:
        return math.nan
    m = _sum(t, "s_a") / n
    return math.sqrt(max(_sum(t, "s_a2") / n - m * m, 0.0))


def _beta(t, ctx):
    p = pooled(t, "Fyl")
    return (p["d_b"] / ctx.d) * _mean(t, "n_c") * ctx.d ** ctx.D * p["C"]


def _f(t, ctx):
    return pooled(t, "Fyl")["d_a"] / (_P(t) * ctx.d ** (ctx.D - 1))


def _A(t, ctx):
    return _delta_a(t) / (_P(t) / (ctx.rho * ctx.d))


#: window observable -> (columns it needs, function of (table, context))
def _mu_c(t: dict) -> float:
    """tau_c / P_c of the contact stress alone: mean (sigc_xy + sigc_yx)/2 over mean -(sigc_xx + sigc_yy)/2."""
    return float(np.mean(t["sigc_xy"] + t["sigc_yx"]) / np.mean(-(t["sigc_xx"] + t["sigc_yy"])))


OBSERVABLES: dict[str, tuple[tuple[str, ...], Callable]] = {
    "P": (("P",), lambda t, c: _P(t)),
    "P_yy": (("P_yy",), lambda t, c: _mean(t, "P_yy")),
    "tau": (("tau",), lambda t, c: _mean(t, "tau")),
    "mu": (("tau", "P"), lambda t, c: _mean(t, "tau") / _P(t)),
    # the contact stress's own ratio tau_c/P_c (the paper computes its stress from the contacts
    # alone), beside mu when the kinetic part is known (without it, mu itself is renamed mu_c)
    "mu_c": (("sigc_xy", "sigk_xy"), lambda t, c: _mu_c(t)),
    "I": (("P", "rho"), lambda t, c: _rate(t, c) * c.d * math.sqrt(c.rho / _P(t))),
    "gamma_dot": (("gamma_dot_profile",), lambda t, c: _rate(t, c)),
    "gamma_dot_profile": (("gamma_dot_profile",), lambda t, c: _mean(t, "gamma_dot_profile")),
    "u0": (("u0",), lambda t, c: _mean(t, "u0")),
    "T": (("T",), lambda t, c: _mean(t, "T")),
    "phi": (("phi",), lambda t, c: _mean(t, "phi")),
    "Z": (("Z",), lambda t, c: _mean(t, "Z")),
    "Z_nr": (("Z_nr",), lambda t, c: _mean(t, "Z_nr")),
    "rattler_fraction": (("rattler_fraction",), lambda t, c: _mean(t, "rattler_fraction")),
    "n_c": (("n_c",), lambda t, c: _mean(t, "n_c")),
    "dF_y": (("n_m",), lambda t, c: pooled(t, "Fyl")["d_a"]),
    "dF_x": (("n_m",), lambda t, c: pooled(t, "Fxl")["d_a"]),
    "dl_x": (("n_m",), lambda t, c: pooled(t, "Fyl")["d_b"]),
    "dl_y": (("n_m",), lambda t, c: pooled(t, "Fxl")["d_b"]),
    "mean_F_y": (("n_m",), lambda t, c: pooled(t, "Fyl")["mean_a"]),
    "mean_l_x": (("n_m",), lambda t, c: pooled(t, "Fyl")["mean_b"]),
    "C": (("n_m",), lambda t, c: pooled(t, "Fyl")["C"]),
    "C_xy": (("n_m",), lambda t, c: pooled(t, "Fxl")["C"]),
    "alpha_l": (("n_m",), lambda t, c: pooled(t, "Fyl")["d_b"] / c.d),
    "beta": (("n_m", "n_c"), _beta),
    "f": (("n_m", "P"), _f),
    "f_x": (("n_m", "P"), lambda t, c: pooled(t, "Fxl")["d_a"] / (_P(t) * c.d ** (c.D - 1))),
    # closure of mu = beta f + n_c <F_y><l_x>/P + kinetic + (asymmetry and pooling residual)
    "beta_f": (("n_m", "n_c", "P"), lambda t, c: _beta(t, c) * _f(t, c)),
    "closure_mean_term": (("n_m", "n_c", "P"), lambda t, c: _mean(t, "n_c") * pooled(t, "Fyl")["mean_a"]
                          * pooled(t, "Fyl")["mean_b"] / _P(t)),
    "closure_kinetic_term": (("sigk_xy", "P"), lambda t, c: _mean(t, "sigk_xy") / _P(t)),
    "closure_residual": (("n_m", "n_c", "P", "sigk_xy"), lambda t, c: _mean(t, "tau") / _P(t) - (
        _beta(t, c) * _f(t, c) + _mean(t, "n_c") * pooled(t, "Fyl")["mean_a"] * pooled(t, "Fyl")["mean_b"] / _P(t)
        + _mean(t, "sigk_xy") / _P(t))),
    "delta_a": (("n_a",), lambda t, c: _delta_a(t)),
    "a_i": (("P", "rho"), lambda t, c: _P(t) / (c.rho * c.d)),
    "A": (("n_a", "P", "rho"), _A),
}


def block_values(t: dict, fn: Callable, ctx: Context, n_blocks: int) -> np.ndarray:
    n = len(next(iter(t.values())))
    edges = np.linspace(0, n, n_blocks + 1).round().astype(int)
    out = []
    for lo, hi in zip(edges[:-1], edges[1:]):
        if hi > lo:
            try:
                with np.errstate(all="ignore"):
                    out.append(fn({k: v[lo:hi] for k, v in t.items()}, ctx))
            except (ZeroDivisionError, ValueError):
                out.append(math.nan)
    return np.array(out, dtype=float)


def per_frame_values(t: dict, fn: Callable, ctx: Context) -> np.ndarray:
    """The observable evaluated on each frame alone (its own time series)."""
    n = len(next(iter(t.values())))
    out = np.full(n, math.nan)
    with np.errstate(all="ignore"):
        for i in range(n):
            try:
                out[i] = fn({k: v[i:i + 1] for k, v in t.items()}, ctx)
            except (ZeroDivisionError, ValueError):   # a frame without contacts, say
                pass
    return out


def pseudo_values(t: dict, fn: Callable, ctx: Context) -> np.ndarray:
    """Per-frame jackknife pseudo-values n x - (n - 1) x_(-i) of a window observable x: the
    series whose mean is x and whose variance / n its variance, for pooled ratios too (a
    single frame's ratio over-weights frames with few contacts or a small P)."""
    n = len(next(iter(t.values())))
    out = np.full(n, math.nan)
    if n < 2:
        return out
    with np.errstate(all="ignore"):
        try:
            whole = float(fn(t, ctx))
        except (ZeroDivisionError, ValueError):
            return out
        keep = np.ones(n, bool)
        for i in range(n):
            keep[i] = False
            try:
                out[i] = n * whole - (n - 1) * float(fn({k: v[keep] for k, v in t.items()}, ctx))
            except (ZeroDivisionError, ValueError):
                pass
            keep[i] = True
    return out


def estimate(t: dict, fn: Callable, ctx: Context, n_blocks: int | None = None) -> dict:
    """{'value', 'se', 'n_blocks', 'plateau', 'note'} of one window observable.

    Without ``n_blocks`` the block count comes from reblocking the observable's own per-frame
    series (:func:`stats.block_plan`); ``plateau`` False (and ``note``) marks an error that is a
    lower bound. A caller's ``n_blocks`` is not a reblocking verdict: plateau is None then.
    """
    try:
        with np.errstate(all="ignore"):
            value = float(fn(t, ctx))
    except (ZeroDivisionError, ValueError):
        value = math.nan
    n = len(next(iter(t.values())))
    plateau, note = None, ""
    if n_blocks is None:
        series = per_frame_values(t, fn, ctx)
        if np.isfinite(series).sum() >= 8:
            plan = block_plan(series[np.isfinite(series)])
            n_blocks, plateau, note = plan.n_blocks, plan.plateau, plan.note
        else:
            n_blocks, plateau = min(N_BLOCKS, n), False
            note = f"lower bound: {n} frames, too few to reblock ({min(N_BLOCKS, n)} blocks)"
    nb = min(n_blocks, n)
    se = math.nan
    if nb >= 2:
        b = block_values(t, fn, ctx, nb)
        b = b[np.isfinite(b)]
        if len(b) >= 2:
            se = float(b.std(ddof=1) / math.sqrt(len(b)))
    return {"value": value, "se": se, "n_blocks": nb, "plateau": plateau, "note": note}


def covariance(t: dict, fa: Callable, fb: Callable, ctx: Context, n_blocks: int, se_a: float, se_b: float) -> float:
    """Covariance of the window values of two observables (pooled from the same contacts, so not
    independent): r se_a se_b, with r the correlation of their values on the same ``n_blocks``
    blocks of frames (bounded by 1, and consistent with each one's own standard error)."""
    a = block_values(t, fa, ctx, n_blocks)
    b = block_values(t, fb, ctx, n_blocks)
    ok = np.isfinite(a) & np.isfinite(b)
    if ok.sum() < 3 or np.std(a[ok]) == 0 or np.std(b[ok]) == 0:
        return math.nan
    return float(np.corrcoef(a[ok], b[ok])[0, 1] * se_a * se_b)


def per_frame_derived(t: dict, ctx: Context) -> dict:
    """Per-snapshot f, A, C and beta (each frame pooled over its own contacts)."""
    out = {}
    with np.errstate(all="ignore"):
        return _per_frame_derived(t, ctx, out)


def _per_frame_derived(t: dict, ctx: Context, out: dict) -> dict:
    if "n_m" in t and "P" in t:
        n = t["n_m"]
        ma, mb = t["s_Fyla"] / n, t["s_Fylb"] / n
        da = np.sqrt(np.maximum(t["s_Fyla2"] / n - ma ** 2, 0))
        db = np.sqrt(np.maximum(t["s_Fylb2"] / n - mb ** 2, 0))
        out["C_frame"] = (t["s_Fylab"] / n - ma * mb) / (da * db)
        out["f_frame"] = da / (t["P"] * ctx.d ** (ctx.D - 1))
        out["beta_frame"] = db / ctx.d * t["n_c"] * ctx.d ** ctx.D * out["C_frame"]
    if "n_a" in t and "P" in t and ctx.rho is not None:
        m = t["s_a"] / t["n_a"]
        da = np.sqrt(np.maximum(t["s_a2"] / t["n_a"] - m ** 2, 0))
        out["A_frame"] = da / (t["P"] / (ctx.rho * ctx.d))
    return out


def product(a: dict, b: dict, cov_ab: float = 0.0) -> dict:
    """x = a b with the first-order error sqrt(b^2 se_a^2 + a^2 se_b^2 + 2 a b cov_ab)."""
    va, vb = a["value"], b["value"]
    var = vb ** 2 * a["se"] ** 2 + va ** 2 * b["se"] ** 2 + 2 * va * vb * (cov_ab if math.isfinite(cov_ab) else 0.0)
    out = {"value": va * vb, "se": math.sqrt(var) if var >= 0 else math.nan,
           "covariance_used": cov_ab if math.isfinite(cov_ab) else None}
    notes = [x.get("note") for x in (a, b) if x.get("note")]
    out["plateau"] = all(x.get("plateau") is not False for x in (a, b))
    out["note"] = "; ".join(notes) if notes else ""
    return out


def choose_blocks(t: dict) -> dict:
    """Block count for the run and the reblocking facts behind it."""
    n = len(next(iter(t.values())))
    plans = {k: block_plan(t[k]) for k in KEY_SERIES if k in t and n >= 8}
    per = {k: p.n_blocks for k, p in plans.items()}
    nb = min(per.values()) if per else min(N_BLOCKS, n)
    n_eff = {k: blocking(t[k]).n_eff for k in per}
    return {"n_blocks": int(nb), "frames_per_block": n / nb if nb else math.nan,
            "blocks_by_series": per, "n_eff": n_eff,
            "no_plateau": [k for k, p in plans.items() if not p.plateau]}


def summarise(t: dict, ctx: Context, n_blocks: int | None = None) -> tuple[dict, dict]:
    """(window observables, {observable: reason}) for every observable the columns allow.

    ``n_blocks`` None: each observable's block count from reblocking its own per-frame series.
    mu^i = beta A carries the beta-A covariance (same contacts, same blocks). f_0, mu^s and nu^s
    are sweep quantities (the intercept of f against A over the sweep's runs): ``shearcell
    gather`` computes them (:func:`fits.f0_fit`); a single run gives f - A instead.
    """
    results, missing = {}, {}
    for name, (needs, fn) in OBSERVABLES.items():
        absent = [k for k in needs if k not in t]
        if name in ("I", "a_i", "A") and ctx.rho is None:
            absent.append("rho (grain masses, or --density)")
        if absent:
            missing[name] = "needs " + ", ".join(absent)
            continue
        results[name] = estimate(t, fn, ctx, n_blocks)
    if "beta" in results and "f" in results and "A" in results:
        results["f_minus_A"] = estimate(t, lambda tt, c: _f(tt, c) - _A(tt, c), ctx, n_blocks)
        nb = min(results[k]["n_blocks"] for k in ("beta", "f", "A"))
        se = {k: results[k]["se"] for k in ("beta", "f", "A")}
        cov = {"beta,f": covariance(t, _beta, _f, ctx, nb, se["beta"], se["f"]),
               "beta,A": covariance(t, _beta, _A, ctx, nb, se["beta"], se["A"]),
               "f,A": covariance(t, _f, _A, ctx, nb, se["f"], se["A"])}
        for k, v in cov.items():   # one column each in the sweep table: cov_beta_f, ...
            results["cov_" + k.replace(",", "_")] = {"value": v, "se": None, "n_blocks": nb,
                                                     "note": "r se_a se_b, r from the same blocks"}
        results["mu_i"] = product(results["beta"], results["A"], cov["beta,A"])
        if "I" in results:
            scale = ctx.d ** 2 * abs(results["gamma_dot"]["value"]) / results["I"]["value"] ** 2
            results["nu_scale"] = {"value": scale, "se": None, "note": "d^2 |gamma_dot| / I^2: nu = mu * nu_scale"}
            m = results["mu_i"]
            results["nu_i"] = {"value": m["value"] * scale, "se": m["se"] * scale,
                               "plateau": m["plateau"], "note": m["note"]}
        for name in ("f0", "mu_s", "nu_s"):
            missing[name] = "a sweep quantity: 'shearcell gather' fits f = f_0 + s A over the runs"
    else:
        for name in ("f_minus_A", "mu_i", "nu_i", "f0", "mu_s", "nu_s"):
            missing[name] = "needs beta, f and A (contacts with radii, and grain forces)"
    return results, missing


MAIN_OBSERVABLES = ("mu", "P_yy", "phi", "Z", "C", "beta", "A", "f")


#: blocks a measured prefix's error is drawn from at least (fewer frames than that many whole
#: window blocks: shorter blocks, and the error is marked a lower bound)
PREFIX_MIN_BLOCKS = 4


def prefix_lengths(n: int, count: int = 10, smallest: int = PREFIX_MIN_BLOCKS) -> np.ndarray:
    """About ``count`` log-spaced prefix lengths (frames) from max(smallest, n/16) to n: at least
    8 lengths spanning 8x or more once n >= 64 (16x from n = 64 on)."""
    lo = max(smallest, n // 16, 1)
    if n < lo:
        return np.array([], dtype=int)
    return np.unique(np.round(np.geomspace(lo, n, count)).astype(int))


def _block_se(b: np.ndarray) -> float:
    b = b[np.isfinite(b)]
    return float(b.std(ddof=1) / math.sqrt(len(b))) if len(b) >= 2 else math.nan


def error_vs_time(t: dict, ctx: Context, corr=None, names=MAIN_OBSERVABLES, reported: dict | None = None
                  ) -> tuple[dict, dict]:
    """Standard error against run length: the prediction of the whole window and measured prefixes.

    For each observable, from its per-frame jackknife pseudo-values over the whole window
    (:func:`pseudo_values`; for xi :meth:`ForceCorrelation.pseudo_values`): the integrated
    autocorrelation time tau_int (frames) and variance predict
    SE(k frames) = sqrt(2 tau_int var / k) with the uncertainty that tau_int carries
    (:class:`stats.IntegratedTime`). Measured: the first k frames (log-spaced k,
    :func:`prefix_lengths`), the observable recomputed on them, its error by the estimator the
    summary uses (blocks of frames for a mean, reblocked jackknife pseudo-values for xi) with the
    whole window's block length: round(n_blocks k / n) blocks, n_blocks the summary's
    (``reported``, the summary's observables; else reblocking). So the last point (k = n) is
    the reported error by construction. A prefix shorter than :data:`PREFIX_MIN_BLOCKS` such
    blocks is cut into that many shorter ones and its error marked a lower bound
    (``<k>_lower_bound``). The error of an error is SE / sqrt(2 (n_blocks - 1)).

    Returns (curves, prediction): curves columns frames, fraction and per observable <k>,
    <k>_se, <k>_se_err, <k>_n_blocks, <k>_lower_bound, <k>_se_predicted, <k>_se_predicted_err;
    prediction per observable tau_int_frames, tau_int_se, var_per_frame, block_frames,
    converged, and strain_per_frame when the table has strain.
    """
    n = len(next(iter(t.values())))
    reported = reported or {}
    pred: dict = {}
    spacing = float(np.median(np.diff(t["strain"]))) if "strain" in t and n > 1 else None
    series: dict = {}
    for name in names:
        needs, fn = OBSERVABLES[name]
        if any(k not in t for k in needs) or (name == "A" and ctx.rho is None):
            continue
        series[name] = (pseudo_values(t, fn, ctx), fn)
    if corr is not None and len(corr.frames) == n and n >= 2:
        series["xi"] = (corr.pseudo_values(only_xi=True)[1]["xi"], None)
    series = {k: v for k, v in series.items() if np.isfinite(v[0]).sum() >= 8}
    ks = prefix_lengths(n)
    curves: dict = {"frames": ks.astype(float), "fraction": ks / n if n else ks.astype(float)}
    for name, (x, fn) in series.items():
        it = integrated_time(x)
        nb_full = reported.get(name, {}).get("n_blocks")
        if not nb_full:
            nb_full = block_plan(x[np.isfinite(x)]).n_blocks
        nb_full = int(min(nb_full, n))
        pred[name] = {"tau_int_frames": it.tau, "tau_int_se": it.tau_se, "var_per_frame": it.var,
                      "block_frames": n / nb_full, "n_blocks": nb_full, "converged": it.converged,
                      "window": it.window,
                      "se_predicted_full": float(it.se(n)), "se_predicted_full_err": float(it.se_band(n))}
        if spacing:
            pred[name]["strain_per_frame"] = spacing
        cols = {k: [] for k in ("", "_se", "_se_err", "_n_blocks", "_lower_bound")}
        for k in ks:
            nb = int(round(nb_full * k / n))
            short = nb < PREFIX_MIN_BLOCKS
            nb = min(max(nb, PREFIX_MIN_BLOCKS), k)
            if fn is None:
                whole, ps = (corr.pseudo_values(corr.frames[:k], only_xi=True) if k < n else
                             corr.pseudo_values(only_xi=True))
                v = whole["xi"]
                se = se_in_blocks(ps["xi"], nb) if np.isfinite(ps["xi"]).sum() >= 2 else math.nan
            else:
                sub = {key: col[:k] for key, col in t.items()} if k < n else t
                with np.errstate(all="ignore"):
                    try:
                        v = float(fn(sub, ctx))
                    except (ZeroDivisionError, ValueError):
                        v = math.nan
                se = _block_se(block_values(sub, fn, ctx, nb)) if nb >= 2 else math.nan
            se_err = se / math.sqrt(2 * (nb - 1)) if nb >= 2 and math.isfinite(se) else math.nan
            for suffix, val in zip(cols, (v, se, se_err, nb, float(short))):
                cols[suffix].append(val)
        for suffix, vals in cols.items():
            curves[name + suffix] = np.asarray(vals, dtype=float)
        curves[name + "_se_predicted"] = it.se(ks)
        curves[name + "_se_predicted_err"] = it.se_band(ks)
    return curves, pred
