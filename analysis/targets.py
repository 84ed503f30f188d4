"""Targets of an adaptive run: is each targeted observable's relative standard error reached, and
how much sampled strain would reach it.

Input: the run's time series (``timeseries.txt`` as a :class:`TimeSeries`, from the start of shear
to the step reached), the scene's sampling start (strain) and the targets {observable: relative
standard error}. The window is the one the analysis of the finished run takes
(:func:`driver.steady_state`: the later of the sampling start and the MSER transient end, then a
drift test). Each observable is the window estimator of :data:`summary.OBSERVABLES` evaluated on
the time-series lines (mu = <tau>/<P>, phi = <phi>, P_yy = <P_yy>, ...), with the standard error
of :func:`summary.estimate`: blocks of consecutive lines, their number from reblocking the
observable's own series, and the plateau verdict. A target is met when that error has a plateau,
the window is steady and se/|value| <= target.

Sampled strain needed: from the integrated autocorrelation time of the observable's per-line
jackknife pseudo-values (:func:`summary.pseudo_values`, :func:`stats.integrated_time`; for a plain
mean these are the lines themselves): n = 2 tau_int var / (target |value|)^2 lines. When tau_int's
window did not converge or the error has no plateau, from the blocked error instead:
n_window (se / (target |value|))^2 (sigma ~ T^(-1/2)), and without a plateau at least twice the
window. Strains in units of the shear strain, errors relative (dimensionless).
"""
from __future__ import annotations

import math

import numpy as np

from .driver import diluting, steady_state
from .stats import integrated_time
from .summary import OBSERVABLES, Context, estimate, pseudo_values
from .timeseries import TimeSeries

#: observable -> its column in timeseries.txt (mu is <tau>/<P> of two columns)
TARGETABLE = {"mu": None, "phi": "phi", "P_yy": "Pyy", "P": "P", "tau": "tau", "T": "T"}
#: the table columns the estimators read, from timeseries.txt's
TABLE_COLUMNS = {"tau": "tau", "P": "P", "phi": "phi", "P_yy": "Pyy", "T": "T"}
#: fewest lines in the window before an error is judged
MIN_LINES = 16


def check_targets(ts: TimeSeries, sampling_start: float, targets: dict[str, float],
                  dimension: int, pressure: bool = True) -> dict:
    """Whether every target is met on the time series so far, and the strain each one needs.

    Returns {"strain": last strain, "window_start_strain", "sampled_strain", "steady",
    "verdict", "met", "observables": {name: {"value", "se", "rel_se", "target", "plateau", "note",
    "met", "tau_int_strain", "needed_sampled_strain", "needed_from"}},
    "needed_end_strain"}: ``needed_end_strain`` is the strain (from the start of shear) at which
    the slowest unmet observable is predicted to reach its target (the current one when all are met).
    """
    unknown = sorted(set(targets) - set(TARGETABLE))
    if unknown:
        raise ValueError(f"no target estimator for {', '.join(unknown)}; expected some of {', '.join(TARGETABLE)}")
    s = ts["strain"]
    end = float(s[-1]) if len(s) else 0.0
    out: dict = {"strain": end, "observables": {}}
    if end <= sampling_start or len(s) < 2:
        out.update(window_start_strain=sampling_start, sampled_strain=0.0, steady=False,
                   verdict="the sampling window has not started", met=False,
                   needed_end_strain=math.nan)
        return out
    steady = steady_state(ts, sampling_start, end)
    if pressure:
        steady = diluting(steady)
    lo = steady["window_start_strain"]
    win = ts.window(lo, end * (1 + 1e-9))
    n = len(win)
    spacing = float(np.median(np.diff(win["strain"]))) if n > 1 else math.nan
    table = {k: win[c] for k, c in TABLE_COLUMNS.items() if c in win.columns}
    ctx = Context(D=dimension, d=1.0, rho=None, shear_rate=None)
    out.update(window_start_strain=lo, sampled_strain=end - lo, steady=bool(steady["steady"]),
               verdict=steady["verdict"], lines=n)
    needed_end = end
    for name, target in targets.items():
        _, fn = OBSERVABLES[name]
        rec: dict = {"target": float(target)}
        if n < MIN_LINES:
            rec.update(value=math.nan, se=math.nan, rel_se=math.nan, plateau=False, met=False,
                       note=f"{n} lines in the window, fewer than {MIN_LINES}",
                       needed_sampled_strain=2 * (end - lo), needed_from="too few lines: twice the window")
            out["observables"][name] = rec
            needed_end = max(needed_end, lo + rec["needed_sampled_strain"])
            continue
        est = estimate(table, fn, ctx)
        value, se = est["value"], est["se"]
        rel = abs(se / value) if value and math.isfinite(se) else math.nan
        plateau = bool(est["plateau"])
        x = table[name] if TARGETABLE[name] else pseudo_values(table, fn, ctx)
        it = integrated_time(x)
        goal = target * abs(value)
        lines_tau = 2 * it.tau * it.var / goal ** 2 if goal > 0 else math.inf
        lines_block = n * (se / goal) ** 2 if goal > 0 and math.isfinite(se) else math.inf
        if it.converged and plateau and math.isfinite(lines_tau):
            lines, basis = lines_tau, "tau_int"
        elif plateau:
            lines, basis = lines_block, "blocked error (tau_int window not converged)"
        else:
            lines, basis = max(lines_block, 2 * n), "no plateau: at least twice the window"
        met = plateau and out["steady"] and math.isfinite(rel) and rel <= target
        rec.update(value=value, se=se, rel_se=rel, plateau=plateau, note=est["note"], met=bool(met),
                   tau_int_strain=it.tau * spacing, tau_int_converged=bool(it.converged),
                   needed_sampled_strain=lines * spacing, needed_from=basis)
        out["observables"][name] = rec
        if not met:
            needed_end = max(needed_end, lo + lines * spacing)
    out["met"] = bool(out["steady"] and all(r["met"] for r in out["observables"].values()))
    out["needed_end_strain"] = needed_end
    return out
