"""A production run at 1 and 2 MPI ranks, and a weak-scaling projection from LAMMPS's timing breakdown.

    python bench/bench_mpi.py [--N 10000] [--repeat 2] [--paper-N 4000] [--latency-us 3] [--control barostat|nph|rate] [--name mpi]

About 3 minutes. Runs the same production scene (2D, barostat, I = 0.1, default observables,
short compression and shear as in bench_scale.py) at 1 and 2 ranks, interleaved (1, 2, 1, 2),
and records each shear stage's loop time, sections (min/avg/max over ranks) and "% CPU use".
Parallel efficiency = T_1 / (2 T_2) per pair of runs. On a machine whose 2 cores are shared with
other work a rank that is descheduled makes the other wait inside MPI (counted as Comm, and as
Modify where the barostat reduces its temperature and pressure over the ranks), so the figure
is a lower bound of what a free node gives.

Projection for one run of the paper's sweep (2D, N = 4000 grains) on P ranks of a cluster, from
the 1-rank run's own sections (serial, so not disturbed by waiting): per step,

    t(P) = w n + x n_ghost(n) + k L log2(P),   n = N / P grains per rank

w = (loop - Comm) per atom-step of the 1-rank run (the work that divides), x = Comm per ghost
atom-step of the same run (its periodic images cost the same copy as a neighbour's ghosts), the
ghosts of a square 2D subdomain n_ghost = 4 (sqrt(n) + 1) x (cutoff + skin) / d per unit length
(about 4 sqrt(n) x 1.4 at d = 1), and k L log2 P the global reductions of a step (the neighbour
check's one, plus the controller's: 6 for fix nph, control 'nph', its temperature four times and its
pressure twice; 2/N for the every-N barostat, the default; the guards' occasional ones neglected),
with an assumed latency L (``--latency-us``, 3 us by default: a
small MPI_Allreduce on a cluster network). Recorded: speed-up, efficiency and the reduction share
by P, and the P at which the efficiency drops below 0.5.
"""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, last_loop, record, timing_breakdown  # noqa: E402

from bench_scale import production_scene  # noqa: E402

#: ghost shell width in d: pair cutoff (d_max = 1.2) + skin 0.2
GHOST_WIDTH = 1.4
#: global reductions of a step: the neighbour-list check (every step, neigh_modify check yes)
#: and the P_yy controller's: fix nph (control 'nph') its temperature four times and its pressure
#: twice every step; the every-N barostat (control 'barostat') one temperature and one pressure
#: every N steps
REDUCTIONS_NEIGHBOUR_CHECK = 1
REDUCTIONS_NPH = 6
from shearcell.deck import render  # noqa: E402
from shearcell.run import run_scene  # noqa: E402


def reductions_per_step(scene) -> float:
    control = scene.data["loading"].get("control", "barostat")
    if control == "nph":
        return REDUCTIONS_NEIGHBOUR_CHECK + REDUCTIONS_NPH
    if control == "barostat":
        return REDUCTIONS_NEIGHBOUR_CHECK + 2.0 / render(scene).params["barostat_every"]
    return REDUCTIONS_NEIGHBOUR_CHECK + 1.0      # rate: its pressure every step


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=10000)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--paper-N", type=int, default=4000)
    ap.add_argument("--latency-us", type=float, default=3.0)
    ap.add_argument("--control", choices=["barostat", "nph", "rate"], default="barostat")
    ap.add_argument("--name", default="mpi")
    args = ap.parse_args()
    scene = production_scene(2, args.N)
    scene.data["loading"]["control"] = args.control
    k = reductions_per_step(scene)
    runs: dict[int, list] = {1: [], 2: []}
    for _ in range(args.repeat):
        for np_ in (1, 2):
            d = OUT / args.name / f"N{args.N}_np{np_}"
            run_scene(scene, d, np=np_, force=True)
            log = (d / "log.lammps").read_text()
            b = timing_breakdown(log)
            lp = last_loop(log)
            b["spread"] = {k: list(lp.sections[k]) for k in ("Pair", "Neigh", "Comm", "Modify") if k in lp.sections}
            b["cpu_use"] = 100 * lp.cpu_share
            runs[np_].append(b)
            print(np_, b, flush=True)
    best = {p: min(r, key=lambda b: b["loop_seconds"]) for p, r in runs.items()}
    effs = [a["loop_seconds"] / (2 * b["loop_seconds"]) for a, b in zip(runs[1], runs[2])]
    t1 = best[1]
    steps, N = t1["steps"], args.N
    w = (t1["loop_seconds"] - t1["sections"]["Comm"]) / (steps * N)
    ghosts_1 = 4 * (math.sqrt(N) + 1) * GHOST_WIDTH          # the 1-rank box's periodic images
    x = t1["sections"]["Comm"] / (steps * ghosts_1)
    L = args.latency_us * 1e-6
    proj = {}
    for P in (1, 2, 4, 8, 16, 32, 64, 128):
        n = args.paper_N / P
        work = w * n
        comm = x * 4 * (math.sqrt(n) + 1) * GHOST_WIDTH
        reduce = k * L * math.log2(P) if P > 1 else 0.0
        t = work + comm + reduce
        t_serial = w * args.paper_N + x * 4 * (math.sqrt(args.paper_N) + 1) * GHOST_WIDTH
        proj[P] = {"grains_per_rank": n, "step_us": 1e6 * t, "speedup": t_serial / t, "efficiency": t_serial / t / P,
                   "comm_share": comm / t, "reduction_share": reduce / t}
    half = next((P for P, v in proj.items() if v["efficiency"] < 0.5), None)
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "I": 0.1, "control": args.control, "shear_steps": steps,
                  "barostat_every": render(scene).params["barostat_every"]},
        "loop_seconds": {p: [r["loop_seconds"] for r in rs] for p, rs in runs.items()},
        "cpu_use": {p: [r["cpu_use"] for r in rs] for p, rs in runs.items()},
        "sections_min_avg_max_seconds": {p: [r["spread"] for r in rs] for p, rs in runs.items()},
        "parallel_efficiency_each_repeat": effs, "parallel_efficiency_best": max(effs),
        "projection_paper_N": {"N": args.paper_N, "latency_us_assumed": args.latency_us,
                               "reductions_per_step": k,
                               "w_us_per_atom_step": 1e6 * w, "x_us_per_ghost_step": 1e6 * x,
                               "by_ranks": proj, "ranks_where_efficiency_below_half": half},
    })


if __name__ == "__main__":
    main()
