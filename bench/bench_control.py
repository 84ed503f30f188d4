"""Pressure and shear-rate control, and the cost of outputs and control, in one run.

    python bench/bench_control.py [--N 2500] [--I 0.05] [--sampling 4] [--control barostat|nph|rate] [--repeat 1] [--name control]

Runs the same 2D scene twice: (1) production: P_yy control (``loading.control``, default the
scene's default) and the default observables
(rheology, structure, decomposition, accelerations) at the default intervals; (2) baseline: the
same grains at the packing fraction the production run reached, fixed volume (no controller),
no dumps, a time-series line only every 10 strain. Reports the cost per atom-step of each shear
stage (LAMMPS loop time) and their ratio, and over the sampling window: <P_yy>/P - 1,
std(P_yy)/P, and mean true shear rate / imposed - 1.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record, timing_breakdown  # noqa: E402

from shearcell.analysis.timeseries import read_timeseries  # noqa: E402
from shearcell.deck import render  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=2500)
    ap.add_argument("--I", type=float, default=0.05)
    ap.add_argument("--sampling", type=float, default=4.0)
    ap.add_argument("--control", choices=["barostat", "nph", "rate"], default=None)
    ap.add_argument("--name", default="control", help="result file bench/results/<name>.json")
    ap.add_argument("--repeat", type=int, default=1, help="passes of both runs; the fastest of each counts")
    args = ap.parse_args()
    loading = {"protocol": "pressure", "I": args.I, **({"control": args.control} if args.control else {})}
    base = {"dimension": 2, "N": args.N, "seed": 11,
            "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
            "strain": {"compression": 20, "preparation": 1, "transient": 1, "sampling": args.sampling}}
    prod = Scene.from_dict({**base, "loading": loading,
                            "observables": ["rheology", "structure", "decomposition", "accelerations"]})
    d = OUT / args.name
    run_scene(prod, d / "production", force=True)
    lo, hi = 2.0, 2.0 + args.sampling
    ts = read_timeseries(d / "production" / "timeseries.txt").window(lo, hi * (1 + 1e-9))
    phi = float(np.mean(ts["phi"]))
    bare = Scene.from_dict({**base, "loading": {"protocol": "volume", "nu": phi, "gamma_dot": prod.gamma_dot},
                            "observables": [], "output": {"timeseries_every": 10.0},
                            "guards": {"every": 1000000}})
    run_scene(bare, d / "baseline", force=True)
    # --repeat K: K - 1 more passes of both (interleaved: production, baseline, ...); the cost of
    # each is the pass with the smallest loop time (other work on the machine only slows a run)
    for k in range(1, args.repeat):
        run_scene(prod, d / f"production.{k}", force=True)
        run_scene(bare, d / f"baseline.{k}", force=True)
    cost = {}
    for name in ("production", "baseline"):
        passes = []
        for k in range(args.repeat):
            b = timing_breakdown((d / (name if k == 0 else f"{name}.{k}") / "log.lammps").read_text())
            passes.append(b)
        b = min(passes, key=lambda x: x["loop_seconds"])
        t, steps, atoms = b["loop_seconds"], b["steps"], b["atoms"]
        cost[name] = {"loop_seconds": t, "steps": steps, "atoms": atoms, "us_per_atom_step": 1e6 * t / (steps * atoms),
                      "sections_seconds": b["sections"], "loop_over_pair": t / b["sections"]["Pair"],
                      "loop_seconds_passes": [x["loop_seconds"] for x in passes]}
    P = prod.pressure
    record(args.name, {
        "scene": {"N": args.N, "I": args.I, "kappa": 1e4, "e": 0.5, "mu_p": 0.5, "sampling_strain": args.sampling,
                  "control": prod.data["loading"]["control"], "gain_per_t_i": prod.data["loading"]["gain"],
                  "pdamp_t_i": prod.data["loading"]["pdamp"],
                  "barostat_every": render(prod).params["barostat_every"]},
        "targets": {"mean_P_yy": "within 1 % of P", "std_P_yy": "under 5 % of P",
                    "true_shear_rate": "mean within 0.1 % of imposed"},
        "P_yy_mean_rel_error": float(np.mean(ts["Pyy"]) / P - 1),
        "P_yy_std_rel": float(np.std(ts["Pyy"]) / P),
        "true_shear_rate_rel_error": float(ts.true_shear_rate() / prod.gamma_dot - 1),
        "timeseries_lines": len(ts),
        "cost": cost,
        "cost_ratio_production_over_baseline": cost["production"]["us_per_atom_step"] / cost["baseline"]["us_per_atom_step"],
        # each run's loop time in units of its own Pair time: less disturbed by other work on the
        # machine, but it counts the production's every-step virial (inside Pair) as free
        "loop_over_pair_ratio": cost["production"]["loop_over_pair"] / cost["baseline"]["loop_over_pair"],
    })


if __name__ == "__main__":
    main()
