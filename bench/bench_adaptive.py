"""Adaptive run length against fixed-length runs that reach the same errors.

    python bench/bench_adaptive.py [--N 400] [--I 0.05 0.1 0.2] [--seeds 1 2 3] [--mu 0.02] [--phi 0.002]
                                   [--cap 80] [--workers 2]

A sweep of small 2D scenes (pressure-controlled, one per I) over seeds, each run twice:

- adaptive: ``target_error: {mu, phi}`` with ``strain.sampling`` 2 (the first check) and the cap
  ``strain.sampling_max``;
- fixed: ``strain.sampling`` = the longest sampled strain any adaptive run of the sweep needed
  (a fixed-length sweep has one length; this is the shortest one that reaches the targets in every
  run, known only from the adaptive runs). The CPU time of a step depends on the machine's load
  (shared caches): with ``--fixed-length`` (the length from an earlier run; the adaptive runs are
  deterministic, so they stop where they stopped then) each adaptive run runs beside the fixed run
  of its scene and seed, so that both see the same load.

Recorded per run: engine CPU seconds (meta.json: CPU time of the engine process, not wall time, so
the load of a shared machine enters only through cache and memory contention), the sampled strain,
what ended the adaptive run, and the relative errors at its end (the same check,
analysis/targets.py, applied to the fixed run's time series). The errors reached are also tested
against the scatter: z = (mu_adaptive - mu_fixed) / sqrt(se_a^2 + se_f^2) over the pairs of runs of
one scene and seed (different lengths, so their trajectories differ after the first check), whose
standard deviation is 1 when the reported errors are right (and the stop rule does not bias them).
"""
from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, clear_run_folder, record  # noqa: E402

BASE = {
    "dimension": 2,
    "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
    "output": {"timeseries_every": 0.01, "checkpoint_every": 1.0},
    "observables": [],
}


def scene_data(N: int, I: float, seed: int, sampling: float, cap: float | None, targets: dict | None) -> dict:
    d = dict(BASE, N=N, seed=seed, name=f"I{I:g}-s{seed}" + ("-adaptive" if targets else "-fixed"),
             loading={"protocol": "pressure", "I": I},
             strain={"compression": 15, "preparation": 1, "transient": 1, "sampling": sampling})
    if targets:
        d["target_error"] = targets
        d["strain"]["sampling_max"] = cap
    return d


def run_one(job: tuple[dict, dict]) -> dict:
    data, targets = job
    from shearcell import adaptive
    from shearcell.analysis.timeseries import read_timeseries
    from shearcell.analysis.targets import check_targets
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    s = Scene.from_dict(data, data["name"])
    out = OUT / "adaptive" / data["name"]
    clear_run_folder(out)
    meta = run_scene(s, out)
    ts = read_timeseries(out / "timeseries.txt")
    c = check_targets(ts, meta["sampling_strain"][1], targets, s.dimension)
    a = meta.get("adaptive", {})
    return {"name": data["name"], "I": data["loading"]["I"], "seed": data["seed"],
            "cpu_seconds": meta["cpu_seconds"], "wall_seconds": meta["wall_seconds"],
            "sessions": len(meta["sessions"]), "sampled_strain": meta["sampling_strain"][2] - meta["sampling_strain"][1],
            "window_start_strain": c["window_start_strain"], "ended_by": a.get("ended_by"),
            "checks": len(a.get("checks", [])), "steady": c["steady"],
            "observables": {k: {f: r[f] for f in ("value", "se", "rel_se", "plateau", "met")}
                            for k, r in c["observables"].items()},
            "adaptive_check_steps": [ch["step"] for ch in a.get("checks", [])]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=400)
    ap.add_argument("--I", type=float, nargs="+", default=[0.05, 0.1, 0.2])
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--mu", type=float, default=0.02)
    ap.add_argument("--phi", type=float, default=0.002)
    ap.add_argument("--cap", type=float, default=80.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--fixed-length", type=float,
                    help="the fixed runs' sampling strain, known from an earlier run of this benchmark (the "
                         "adaptive runs are deterministic): adaptive and fixed runs then run side by side, "
                         "each pair under the same load")
    args = ap.parse_args()
    TARGETS = {"mu": args.mu, "phi": args.phi}
    load = {"before": os.getloadavg()}
    combos = list(itertools.product(args.I, args.seeds))
    adaptive_jobs = [(scene_data(args.N, I, s, 2.0, args.cap, TARGETS), TARGETS) for I, s in combos]
    with ProcessPoolExecutor(args.workers, initializer=os.nice, initargs=(10,)) as pool:
        if args.fixed_length is None:
            ad = list(pool.map(run_one, adaptive_jobs))
            fixed_len = math.ceil(max(r["sampled_strain"] for r in ad) * 10) / 10
            fx = list(pool.map(run_one, [(scene_data(args.N, I, s, fixed_len, None, None), TARGETS)
                                         for I, s in combos]))
        else:
            # interleaved: each adaptive run beside the fixed run of its scene and seed
            fixed_len = args.fixed_length
            jobs = [j for pair in zip(adaptive_jobs, [(scene_data(args.N, I, s, fixed_len, None, None), TARGETS)
                                                      for I, s in combos]) for j in pair]
            done = list(pool.map(run_one, jobs))
            ad, fx = done[0::2], done[1::2]
    load["after"] = os.getloadavg()
    z = [(a["observables"]["mu"]["value"] - f["observables"]["mu"]["value"])
         / math.hypot(a["observables"]["mu"]["se"], f["observables"]["mu"]["se"]) for a, f in zip(ad, fx)]
    cpu_a, cpu_f = sum(r["cpu_seconds"] for r in ad), sum(r["cpu_seconds"] for r in fx)
    strain_a, strain_f = sum(r["sampled_strain"] for r in ad), sum(r["sampled_strain"] for r in fx)
    met = {k: [bool(r["observables"][k]["met"]) for r in fx] for k in TARGETS}
    record("adaptive", {
        "scenes": {"N": args.N, "I": args.I, "seeds": args.seeds, **BASE,
                   "strain": {"compression": 15, "preparation": 1, "transient": 1}},
        "targets": TARGETS, "cap_strain": args.cap, "first_check_strain": 2.0,
        "fixed_sampling_strain": fixed_len,
        "fixed_length_given": args.fixed_length is not None,
        "longest_adaptive_sampled_strain": max(r["sampled_strain"] for r in ad),
        "cpu_seconds_per_sampled_strain": {"adaptive": sum(r["cpu_seconds"] for r in ad) / sum(r["sampled_strain"] for r in ad),
                                           "fixed": sum(r["cpu_seconds"] for r in fx) / sum(r["sampled_strain"] for r in fx)},
        "load_average": load,
        "adaptive": ad, "fixed": fx,
        "totals": {"cpu_seconds_adaptive": cpu_a, "cpu_seconds_fixed": cpu_f,
                   "cpu_ratio_adaptive_over_fixed": cpu_a / cpu_f,
                   "sampled_strain_adaptive": strain_a, "sampled_strain_fixed": strain_f,
                   "adaptive_ended_by": {k: sum(r["ended_by"] == k for r in ad) for k in ("targets", "cap")},
                   "adaptive_met": {k: sum(bool(r["observables"][k]["met"]) for r in ad) for k in TARGETS},
                   "fixed_met": {k: sum(v) for k, v in met.items()}, "runs": len(ad),
                   "rel_se_over_target_adaptive": {k: [r["observables"][k]["rel_se"] / TARGETS[k] for r in ad]
                                                   for k in TARGETS},
                   "rel_se_over_target_fixed": {k: [r["observables"][k]["rel_se"] / TARGETS[k] for r in fx]
                                                for k in TARGETS},
                   "z_mu_adaptive_vs_fixed": z, "z_mu_std": float(np.std(z, ddof=1)) if len(z) > 1 else None,
                   "z_mu_std_se": float(np.std(z, ddof=1) / math.sqrt(2 * (len(z) - 1))) if len(z) > 1 else None},
    })


if __name__ == "__main__":
    main()
