"""Force-correlation cost: shearcell's cell list against freud on the same points, in one run.

    python bench/bench_correlations.py [--contacts 199000] [--l-max 10]

Points: a random packing-like set of contact points (density 1.1 per d^2) in a sheared 2D box,
with exponential force magnitudes. Measures CPU seconds per frame of C(l) at l_max for several
sizes (linearity), the freud.density.CorrelationFunction time on the largest, their ratio, and
the peak memory of ours (tracemalloc) against the input size.
"""
from __future__ import annotations

import argparse
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import record  # noqa: E402

from shearcell.analysis.box import Box  # noqa: E402
from shearcell.analysis.correlations import pair_sums  # noqa: E402


def points(n: int, rng):
    L = (n / 1.1) ** 0.5
    box = Box(L, L, 1.0, 0.3 * L, dimension=2, xlo=-L / 2, ylo=-L / 2)
    p = rng.uniform(0, 1, (n, 2)) @ box.h[:2, :2].T + np.array([box.xlo, box.ylo])
    F = rng.exponential(size=n)
    return box, p, (F - F.mean()) / F.std()


def ours(box, p, w, l_max, dl):
    edges = np.arange(0, l_max + dl / 2, dl)
    t = time.process_time()
    s, c = pair_sums(p, w, box, edges)
    return time.process_time() - t, s / c


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--contacts", type=int, default=199000)
    ap.add_argument("--l-max", type=float, default=10.0)
    ap.add_argument("--dl", type=float, default=0.25)
    args = ap.parse_args()
    rng = np.random.default_rng(1)
    sizes = [args.contacts // 8, args.contacts // 4, args.contacts // 2, args.contacts]
    scaling = []
    for n in sizes:
        box, p, w = points(n, rng)
        tracemalloc.start()
        cpu, C = ours(box, p, w, args.l_max, args.dl)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        scaling.append({"contacts": n, "cpu_seconds": cpu, "us_per_contact": 1e6 * cpu / n,
                        "peak_MB": peak / 1e6, "input_MB": p.nbytes / 1e6})
    import freud
    box, p, w = points(args.contacts, rng)
    fbox = freud.box.Box(Lx=box.lx, Ly=box.ly, xy=box.xy / box.ly, is2D=True)
    pts = np.column_stack([p, np.zeros(len(p))]).astype(np.float32)
    nb = int(round(args.l_max / args.dl))
    cf = freud.density.CorrelationFunction(bins=nb, r_max=args.l_max)
    freud.parallel.set_num_threads(1)
    t = time.process_time()
    cf.compute(system=(fbox, pts), values=w.astype(np.complex128))
    t_freud = time.process_time() - t
    cpu, C = ours(box, p, w, args.l_max, args.dl)
    diff = float(np.nanmax(np.abs(cf.correlation.real - C)))
    record("correlations", {
        "target": "faster than freud (7.0 s) and OVITO (4.3 s) for 199 000 contacts at l_max = 10 d, exact; linear in contacts",
        "l_max": args.l_max, "dl": args.dl, "scaling": scaling,
        "largest": {"contacts": args.contacts, "shearcell_cpu_seconds": cpu, "freud_cpu_seconds": t_freud,
                    "speedup_over_freud": t_freud / cpu, "max_abs_difference_in_C": diff},
        "linearity": scaling[-1]["us_per_contact"] / scaling[0]["us_per_contact"],
    })


if __name__ == "__main__":
    main()
