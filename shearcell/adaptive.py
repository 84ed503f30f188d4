"""Adaptive run length (scene field ``target_error``): where each engine session of a run stops,
and whether the run ends there.

An adaptive scene's deck is rendered to its cap (``strain.sampling_max``) and every session is
given a stop step (``-var step_stop``). At the stop the engine writes a checkpoint and prints
``SHEARCELL-PAUSED``; :mod:`shearcell.run` then starts the next session at once, and that session
first checks the targets on the time series up to its resume step
(:func:`shearcell.analysis.targets.check_targets`, the analysis layer's blocked errors with their
plateau verdict, in the analysis's steady window):

- every target met: the run ends there; its checkpoint becomes ``final.restart`` and meta.json's
  derived steps and sampling strain are the ones reached (``adaptive.ended_by``: "targets");
- else the next stop is the end strain predicted from tau_int (:data:`MARGIN` times the sampled
  strain needed), at least :data:`EXTEND_MIN` of the sampled strain further and at most
  :data:`GROW_MAX` times it, on the time-series grid, never past the cap; a run that reaches the
  cap ends there (``ended_by``: "cap", with the targets still unmet named).

Every check is kept in meta.json (``adaptive.checks``). A session resumed below the stop that the
last check planned (a job stopped by a signal or its wall time, or killed, mid-extension) runs on
to that stop without a new check, so an interrupted run takes the same decisions as an
uninterrupted one.
"""
from __future__ import annotations

import itertools
import math
import os
import time

from .analysis.targets import check_targets
from .analysis.timeseries import read_timeseries

#: aim this far beyond the predicted sampled strain (the prediction's own noise is ~10 %)
MARGIN = 1.1
#: an extension adds at least this fraction of the sampled strain so far
EXTEND_MIN = 0.1
#: and at most makes the sampled strain this many times what it was
GROW_MAX = 3.0


def is_adaptive(params: dict) -> bool:
    return bool(params.get("adaptive"))


def _strain_of_step(p: dict, step: int) -> float:
    return (step - p["steps_compress"]) * p["dt"] * p["gamma_dot"]


def _record(meta: dict, scene, p: dict) -> dict:
    s = scene.data["strain"]
    return meta.setdefault("adaptive", {
        "targets": scene.target_error,
        "sampling_min_strain": float(s["sampling"]), "sampling_max_strain": float(s["sampling_max"]),
        "cap_step_end": p["step_end"], "cap_steps_sample": p["steps_sample"],
        "rules": {"margin": MARGIN, "extend_min": EXTEND_MIN, "grow_max": GROW_MAX},
        "checks": []})


def check(work, scene, p: dict, step: int) -> dict:
    """The targets checked on ``work/timeseries.txt`` up to ``step`` (with the check's own CPU
    seconds, ``cpu_seconds``: the analysis a check costs besides the engine)."""
    t0 = time.process_time()
    ts = read_timeseries(work / "timeseries.txt")
    ts = ts.window(-math.inf, _strain_of_step(p, step) * (1 + 1e-9))
    s = scene.data["strain"]
    out = check_targets(ts, float(s["preparation"]) + float(s["transient"]), scene.target_error,
                        scene.dimension, pressure=scene.protocol == "pressure")
    out["step"] = step
    out["cpu_seconds"] = time.process_time() - t0
    return out


def next_stop(p: dict, c: dict) -> int:
    """The step the next session stops at, after check ``c`` (see the module docstring)."""
    now, lo = c["strain"], c["window_start_strain"]
    sampled = max(now - lo, 0.0)
    want = c["needed_end_strain"]
    want = lo + MARGIN * (want - lo) if math.isfinite(want) else now + sampled
    want = max(want, now + EXTEND_MIN * sampled)
    if sampled > 0:
        want = min(want, lo + GROW_MAX * sampled)
    every = int(p["every_ts"])
    step = p["steps_compress"] + math.ceil(want / (p["dt"] * p["gamma_dot"]))
    step = -(-step // every) * every
    return int(min(max(step, c["step"] + every), p["step_end"]))


def session_stop(run, meta: dict, resume: int) -> int | None:
    """The step this session of ``run`` (a :class:`shearcell.run.Run`) stops at, or None: the targets
    are met at ``resume`` and the run ends there (``end_here`` next)."""
    p = run.deck.params
    a = _record(meta, run.scene, p)
    first = p["step_sample0"] - 1 + p["steps_sample_min"]
    last = a["checks"][-1] if a["checks"] else None
    if last is not None and last["met"] and last["step"] == resume:
        return None                         # ended here before, stopped before the swap-in
    planned = last["next_stop_step"] if last is not None else first
    if resume < planned:
        return planned
    c = check(run.folder.work, run.scene, p, resume)
    if c["met"]:
        a["checks"].append(c)
        return None
    c["next_stop_step"] = next_stop(p, c)
    a["checks"].append(c)
    return c["next_stop_step"]


def end_here(run, meta: dict, step: int, write) -> None:
    """End the run at checkpoint ``step``: meta.json's derived steps become those reached (written
    first, with ``write(meta)``), then the checkpoint becomes final.restart (a run killed between
    the two checks again and ends at the same step)."""
    dv = meta["derived"]
    dv["step_end"] = step
    dv["steps_sample"] = step - (dv["step_sample0"] - 1)
    ends = [e for e in meta.get("segment_ends", []) if e < step]
    meta["segment_ends"] = ends + [step]
    dv["n_segments"] = len(meta["segment_ends"])
    a = meta["adaptive"]
    a["ended_by"], a["unmet"] = "targets", []
    write(meta)
    w = run.folder.work
    os.replace(w / f"checkpoint.{step}.restart", w / "final.restart")


def at_finalise(run, meta: dict) -> list[float]:
    """Complete meta.json's ``adaptive`` record of a finished run (a run that reached its cap is
    checked there once more); return the sampling strain [end of preparation, of the transient,
    of sampling] reached."""
    p = run.deck.params
    a = _record(meta, run.scene, p)
    dv = meta["derived"]
    if "ended_by" not in a:                 # the deck ran to its cap
        c = check(run.folder.work, run.scene, p, dv["step_end"])
        a["checks"].append(c)
        a["ended_by"] = "targets" if c["met"] else "cap"
        a["unmet"] = [k for k, r in c["observables"].items() if not r["met"]] + (
            [] if c["steady"] else ["steady window"])
    last = a["checks"][-1]
    a["reached"] = {k: {"rel_se": r["rel_se"], "target": r["target"], "met": r["met"], "plateau": r["plateau"]}
                    for k, r in last["observables"].items()}
    a["sampled_strain"] = dv["steps_sample"] * dv["dt"] * dv["gamma_dot"]
    a["checks_cpu_seconds"] = sum(c.get("cpu_seconds", 0.0) for c in a["checks"])
    s = run.scene.data["strain"]
    return list(itertools.accumulate([float(s["preparation"]), float(s["transient"]), a["sampled_strain"]]))
