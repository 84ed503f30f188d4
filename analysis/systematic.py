"""The systematic error of a run's numerical settings, read from the convergence study.

One source: ``bench/results/convergence.json`` (``python bench/bench_convergence.py``), which holds
mu, phi, Z, C, f and A of one flow against dt/t_c (at one kappa; reference: its smallest step, the
dt -> 0 limit within its error) and against kappa (at dt = t_c/50; reference: its stiffest kappa).
:func:`systematic_rows` matches a run's dt/t_c (of the smallest pair) and kappa to those axes and
states, per observable, the shift from the reference with its standard error (the two runs'
blocked standard errors combined). A setting between two studied points gets the larger shift of
the two (a bound, not an interpolation); a setting outside an axis, or a run whose flow differs
from the study's (dimension, protocol, I, e, mu_p), is said plainly to be outside the study: its
systematic error is not measured. Natural units (d = 1, rho = 1, stress unit P).
"""
from __future__ import annotations

import json
import math
from pathlib import Path

from . import measured

#: the convergence result (the one place the systematic error is read from)
CONVERGENCE_JSON = measured.path("convergence")
#: the observables the study measured
KEYS = ("mu", "phi", "Z", "C", "f", "A")
_REL = 1e-6


def load_convergence(path: str | Path | None = None) -> dict | None:
    """The convergence study as written by bench/bench_convergence.py, or None if there is none."""
    p = Path(path) if path is not None else CONVERGENCE_JSON
    try:
        data = json.loads(p.read_text())
    except (OSError, ValueError):
        return None
    if not isinstance(data, dict) or not data.get("dt_axis") or not data.get("kappa_axis"):
        return None        # not a study with both axes: no statement rather than a traceback
    data["_path"] = str(p)
    return data


def _frac(x: float) -> str:
    """dt/t_c as 't_c/50'."""
    return f"t_c/{1 / x:.3g}" if x > 0 else f"{x:g} t_c"


def _same(a, b) -> bool:
    return a is not None and b is not None and math.isclose(float(a), float(b), rel_tol=_REL)


def study_flow(conv: dict) -> dict:
    """The flow the study was made at: dimension, protocol, I, e, mu_p (scene defaults filled in)."""
    s = conv["scene"]
    return {"dimension": s.get("dimension", 2), "protocol": s.get("loading", {}).get("protocol", "pressure"),
            "I": s.get("loading", {}).get("I"), "e": s.get("contact", {}).get("e"),
            "mu_p": s.get("contact", {}).get("mu_p"), "kappa": s.get("contact", {}).get("kappa"),
            "dt_over_tc": s.get("timestep", {}).get("dt_over_tc", 0.02)}


def flow_differences(conv: dict, scene: dict) -> list[str]:
    """How a run's scene differs from the study's flow (empty: the same flow)."""
    f = study_flow(conv)
    load, c = scene.get("loading", {}), scene.get("contact", {})
    run = {"dimension": scene.get("dimension"), "protocol": load.get("protocol"), "I": load.get("I"),
           "e": c.get("e"), "mu_p": c.get("mu_p")}
    out = []
    for k in ("dimension", "protocol", "I", "e", "mu_p"):
        a, b = f[k], run[k]
        if not (a == b or (isinstance(a, (int, float)) and isinstance(b, (int, float)) and _same(a, b))):
            out.append(f"{k} = {b} (study: {a})")
    return out


def _axis_shift(rows: list[dict], axis: str, x: float, key: str):
    """(shift, se, where) of ``key`` at ``x`` on an axis of the study; None outside it.

    ``where``: 'at' for a studied point, 'between' for a bound from the two bracketing points."""
    pts = sorted((r for r in rows if r.get(key + "_minus_ref") is not None), key=lambda r: r[axis])
    if not pts:
        return None
    xs = [float(r[axis]) for r in pts]
    for r in pts:
        if _same(r[axis], x):
            return r[key + "_minus_ref"], r[key + "_minus_ref_se"], "at"
    if not xs[0] < x < xs[-1]:
        return None
    hi = next(i for i, v in enumerate(xs) if v > x)
    a, b = pts[hi - 1], pts[hi]
    worst = max((a, b), key=lambda r: abs(r[key + "_minus_ref"]) + r[key + "_minus_ref_se"])
    return worst[key + "_minus_ref"], worst[key + "_minus_ref_se"], "between"


def _kappa_convergence(rows: list[dict], key: str) -> str:
    """' (not converged ...)' when the two stiffest studied kappa differ by more than 2 standard errors."""
    pts = sorted((r for r in rows if r.get(key + "_minus_ref") is not None), key=lambda r: r["kappa"])
    if len(pts) < 2:
        return ""
    r = pts[-2]
    if abs(r[key + "_minus_ref"]) > 2 * r[key + "_minus_ref_se"]:
        return (f" (not converged in kappa: kappa = {r['kappa']:g} is still {r[key + '_minus_ref']:+.2g} ± "
                f"{r[key + '_minus_ref_se']:.2g} from kappa = {pts[-1]['kappa']:g}; quote {key} with kappa)")
    return ""


def systematic_rows(run: str, meta: dict, stats: dict, conv: dict | None, stability: dict | None = None) -> list[dict]:
    """One row per observable of the study: the run's value with its statistical error, and the
    systematic shift of its dt/t_c and kappa from the study's limits, with a sentence.

    ``meta``: the run's meta.json (``derived.dt_over_tc``, ``scene``); ``stats``: observable ->
    (value, se) of the run; ``stability``: the summary's step verdict (a degraded run is said so).
    """
    derived, scene = meta.get("derived") or {}, meta.get("scene") or {}
    x = derived.get("dt_over_tc")
    kappa = (scene.get("contact") or {}).get("kappa")
    rows = []
    for key in KEYS:
        value, se = stats.get(key, (math.nan, math.nan))
        row = {"run": run, "observable": key, "value": value, "se": se, "dt_over_tc": x, "kappa": kappa,
               "dt_shift": math.nan, "dt_shift_se": math.nan, "kappa_shift": math.nan, "kappa_shift_se": math.nan,
               "within_study": False, "statement": ""}
        if stability and stability.get("verdict") == "degraded":
            row["statement"] = (f"DEGRADED step, numbers shown only because accepted: {stability.get('reason')}; "
                                "no systematic error is stated for it")
        elif conv is None:
            row["statement"] = (f"no convergence study found ({CONVERGENCE_JSON}; python bench/bench_convergence.py "
                                "writes it): the systematic error of these settings is not stated")
        elif x is None or kappa is None:
            row["statement"] = "settings unknown (not a shearcell run): no systematic error stated"
        else:
            row.update(_statement(conv, key, float(x), float(kappa), scene))
        rows.append(row)
    return rows


def _statement(conv: dict, key: str, x: float, kappa: float, scene: dict) -> dict:
    f = study_flow(conv)
    dt_rows, k_rows = conv.get("dt_axis", []), conv.get("kappa_axis", [])
    xs = sorted(float(r["dt_over_tc"]) for r in dt_rows)
    ks = sorted(float(r["kappa"]) for r in k_rows)
    x_ref, k_ref = xs[0], ks[-1]
    out, parts, outside = {}, [], []
    d = _axis_shift(dt_rows, "dt_over_tc", x, key)
    if d is None:
        outside.append(f"dt = {_frac(x)} is outside the studied steps {_frac(xs[-1])} ... {_frac(xs[0])}")
    else:
        out.update(dt_shift=d[0], dt_shift_se=d[1])
        where = f"at dt = {_frac(x)}" if d[2] == "at" else f"at dt = {_frac(x)} (between studied steps: the larger shift)"
        parts.append(f"{where}, {key} is within {d[0]:+.2g} ± {d[1]:.2g} of its dt -> 0 limit "
                     f"(dt = {_frac(x_ref)}, measured at kappa = {f['kappa']:g})")
    k = _axis_shift(k_rows, "kappa", kappa, key)
    if k is None:
        outside.append(f"kappa = {kappa:g} is outside the studied {ks[0]:g} ... {ks[-1]:g}")
    else:
        out.update(kappa_shift=k[0], kappa_shift_se=k[1])
        where = f"at kappa = {kappa:g}" if k[2] == "at" else f"at kappa = {kappa:g} (between studied kappa: the larger shift)"
        parts.append(f"{where}, {key} is {k[0]:+.2g} ± {k[1]:.2g} from its value at kappa = {k_ref:g} "
                     f"(measured at dt = {_frac(f['dt_over_tc'])})" + _kappa_convergence(k_rows, key))
    diff = flow_differences(conv, scene)
    if diff:
        outside.append("the flow differs from the study's (" + "; ".join(diff) + ")")
    text = "; ".join(parts)
    if outside:
        text = ("OUTSIDE the convergence study: " + "; ".join(outside) + ": the systematic error of these settings "
                "is not measured" + (f" (the study's nearest statement: {text})" if text else ""))
    out.update(within_study=not outside, statement=text)
    return out
