"""Window statistics: observables over the sampling window, each with a standard error.

Input: the per-frame table (dict of equal-length arrays) of :func:`observables.frame_record`.
Every window observable is a function of the table; pooled ones (C, dF_y, dl_x, da, ...) use
column sums, so "over all contacts and all frames" is exact. The standard error comes from
blocks of consecutive frames (equal strain blocks for equally spaced frames): the observable is
evaluated on each block and SE = std(block values, ddof=1)/sqrt(n_blocks). Each observable's
number of blocks comes from Flyvbjerg-Petersen reblocking of its own per-frame series (the
observable evaluated on single frames; :func:`stats.n_blocks_for`), so its blocks outlast its
correlation time; the effective number of independent samples is reported per series in
``blocks``. f_0 is the intercept
of the least-squares line of per-frame f against per-frame A (its SE the larger of a bootstrap
over blocks of frames, since snapshots are correlated, and the fit covariance);
mu^s = beta f_0 and mu^i = beta A carry first-order propagated errors.

Normalisations (PHYSICS.md): d = mean grain diameter of the frames, rho = material density,
n_c d^D, P d^(D-1), a_i = P/(rho d), I = gamma_dot d sqrt(rho/P).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import numpy as np

from .stats import block_bootstrap, blocking, n_blocks_for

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
OBSERVABLES: dict[str, tuple[tuple[str, ...], Callable]] = {
    "P": (("P",), lambda t, c: _P(t)),
    "P_yy": (("P_yy",), lambda t, c: _mean(t, "P_yy")),
    "tau": (("tau",), lambda t, c: _mean(t, "tau")),
    "mu": (("tau", "P"), lambda t, c: _mean(t, "tau") / _P(t)),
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


def estimate(t: dict, fn: Callable, ctx: Context, n_blocks: int | None = None) -> dict:
    """{'value', 'se', 'n_blocks'} of one window observable.

    Without ``n_blocks`` the block count comes from reblocking the observable's own per-frame
    series (:func:`stats.n_blocks_for`).
    """
    try:
        with np.errstate(all="ignore"):
            value = float(fn(t, ctx))
    except (ZeroDivisionError, ValueError):
        value = math.nan
    n = len(next(iter(t.values())))
    if n_blocks is None:
        series = per_frame_values(t, fn, ctx)
        n_blocks = n_blocks_for(series[np.isfinite(series)]) if np.isfinite(series).sum() >= 8 else min(N_BLOCKS, n)
    nb = min(n_blocks, n)
    se = math.nan
    if nb >= 2:
        b = block_values(t, fn, ctx, nb)
        b = b[np.isfinite(b)]
        if len(b) >= 2:
            se = float(b.std(ddof=1) / math.sqrt(len(b)))
    return {"value": value, "se": se, "n_blocks": nb}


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


def linear_fit(x: np.ndarray, y: np.ndarray) -> dict:
    """Least squares y = a + b x with standard errors from the fit covariance."""
    x, y = np.asarray(x, float), np.asarray(y, float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    if len(x) < 3 or np.ptp(x) == 0:
        return {"intercept": math.nan, "slope": math.nan, "intercept_se": math.nan, "slope_se": math.nan, "n": len(x)}
    (b, a), cov = np.polyfit(x, y, 1, cov=True)
    return {"intercept": float(a), "slope": float(b), "intercept_se": float(math.sqrt(cov[1, 1])),
            "slope_se": float(math.sqrt(cov[0, 0])), "n": int(len(x))}


def _product(a: dict, b: dict) -> dict:
    v = a["value"] * b["value"]
    se = abs(v) * math.sqrt((a["se"] / a["value"]) ** 2 + (b["se"] / b["value"]) ** 2) \
        if a["value"] and b["value"] else math.nan
    return {"value": v, "se": se}


def choose_blocks(t: dict) -> dict:
    """Block count for the run and the reblocking facts behind it."""
    n = len(next(iter(t.values())))
    per = {k: n_blocks_for(t[k]) for k in KEY_SERIES if k in t and n >= 8}
    nb = min(per.values()) if per else min(N_BLOCKS, n)
    n_eff = {k: blocking(t[k]).n_eff for k in per}
    return {"n_blocks": int(nb), "frames_per_block": n / nb if nb else math.nan,
            "blocks_by_series": per, "n_eff": n_eff}


def summarise(t: dict, ctx: Context, n_blocks: int | None = None) -> tuple[dict, dict]:
    """(window observables, {observable: reason}) for every observable the columns allow.

    ``n_blocks`` None: each observable's block count from reblocking its own per-frame series.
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
    derived = per_frame_derived(t, ctx)
    if "f_frame" in derived and "A_frame" in derived:
        A_t, f_t = derived["A_frame"], derived["f_frame"]
        fit = linear_fit(A_t, f_t)
        # snapshots are correlated in time: errors by resampling blocks of frames (not the fit's
        # own covariance, which treats every snapshot as independent)
        nb = n_blocks_for(f_t[np.isfinite(f_t)]) if np.isfinite(f_t).sum() >= 8 else 0
        se_i = se_s = math.nan
        if nb >= 3:
            se_i = block_bootstrap(len(f_t), lambda idx: linear_fit(A_t[idx], f_t[idx])["intercept"], nb)
            se_s = block_bootstrap(len(f_t), lambda idx: linear_fit(A_t[idx], f_t[idx])["slope"], nb)
        # the larger of the two: the fit's own error ignores correlation, a bootstrap over few
        # blocks is itself noisy
        results["f0"] = {"value": fit["intercept"], "se": float(np.nanmax([se_i, fit["intercept_se"]])),
                         "n_blocks": nb, "method": "snapshot fit; error max(block bootstrap, fit covariance)"}
        results["f0_slope"] = {"value": fit["slope"], "se": float(np.nanmax([se_s, fit["slope_se"]]))}
        results["f_minus_A"] = estimate(t, lambda tt, c: _f(tt, c) - _A(tt, c), ctx, n_blocks)
        beta = results["beta"]
        results["mu_s"] = _product(beta, results["f0"])
        results["mu_i"] = _product(beta, results["A"])
        if "I" in results:
            scale = ctx.d ** 2 * abs(results["gamma_dot"]["value"]) / results["I"]["value"] ** 2
            for k in ("s", "i"):
                m = results[f"mu_{k}"]
                results[f"nu_{k}"] = {"value": m["value"] * scale, "se": m["se"] * scale}
    else:
        for name in ("f0", "mu_s", "mu_i", "nu_s", "nu_i"):
            missing[name] = "needs per-frame f and A (contacts with radii, and grain forces)"
    return results, missing
