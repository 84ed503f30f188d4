"""Force-correlation cost: shearcell's cell list against freud and OVITO on the same points, in one run.

    python bench/bench_correlations.py [--contacts 190900] [--l-max 10] [--repeats 5]
                                       [--ovito-python /tmp/ovenv/bin/python]

Points: a random packing-like set of contact points (density 1.1 per d^2) in a sheared 2D box
(xy = 0.3 L), with exponential force magnitudes standardised to w = (F - F_bar)/std(F); lengths
in grain diameters d. Three parts:

1. scaling: CPU seconds of :func:`pair_sums` (one thread; median of 5, interleaved over the
   sizes) for several sizes (linearity), with the peak memory of ours (tracemalloc) against the
   input size;
2. whole processes: the largest set is written once as a LAMMPS text dump (``id type x y z w``,
   %.17g) in bench/out/; each tool then runs in a fresh Python process that imports, reads that
   file and computes the pair sums on the same bins [k dl, (k+1) dl) up to l_max: shearcell
   (DumpReader + pair_sums), freud (pandas read_csv + density.CorrelationFunction) and OVITO
   (import_file + SpatialCorrelationFunctionModifier, direct summation over neighbours; its FFT
   part on a coarse grid so that the direct sum dominates), each with 1 and 2 threads
   (SHEARCELL_THREADS, freud.parallel.set_num_threads, OVITO_THREAD_COUNT). Repetitions are
   interleaved (tool by tool within each repetition), and medians reported: the whole process's
   wall and CPU seconds (from the parent), the compute call's own wall and CPU seconds (from the
   child), and the child's peak RSS;
3. agreement, asserted: C(l) = sum/count of every tool on every bin. OVITO's neighbour table is
   C(l) g(l) (its value correlation over its RDF): divided by its g(l) it must equal ours to
   1e-9; freud works in single precision (a pair on a bin edge may change bin): 1e-4.

The machine is shared: wall times are what a user waits, CPU times what the work costs; both are
recorded, with the load average at the start and end of the run.
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record, timed_process  # noqa: E402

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
    s, c = pair_sums(p, w, box, edges, nthreads=1)
    return time.process_time() - t, s / c


def write_dump(path: Path, box: Box, p: np.ndarray, w: np.ndarray) -> None:
    """One frame of a 2D triclinic LAMMPS text dump of the points, z = 0, weight column w."""
    xlo, xhi = box.xlo, box.xlo + box.lx
    lines = ["ITEM: TIMESTEP", "0", "ITEM: NUMBER OF ATOMS", str(len(p)),
             "ITEM: BOX BOUNDS xy xz yz pp pp pp",
             f"{xlo + min(0.0, box.xy)!r} {xhi + max(0.0, box.xy)!r} {box.xy!r}",
             f"{box.ylo!r} {box.ylo + box.ly!r} 0", "-0.5 0.5 0", "ITEM: ATOMS id type x y z w"]
    body = np.column_stack([np.arange(1, len(p) + 1), np.ones(len(p)), p, np.zeros(len(p)), w])
    tmp = path.with_suffix(".tmp")
    with open(tmp, "w") as fh:
        fh.write("\n".join(lines) + "\n")
        np.savetxt(fh, body, fmt=["%d", "%d", "%.17g", "%.17g", "%d", "%.17g"])
    tmp.replace(path)


# Each child: binds PATH, LMAX, NB, THREADS, OUTFILE; sets T_IMPORT, T_READ, T_COMPUTE, C_COMPUTE
# and saves the C(l) it found to OUTFILE. Imports are timed from interpreter start (T_START).
CHILD_HEAD = """import time, resource, json, os
T_START = time.perf_counter()
"""
CHILD_TAIL = """
import numpy
numpy.save(OUTFILE, numpy.asarray(C, dtype=float))
print(json.dumps({"import_s": T_IMPORT, "read_s": T_READ, "compute_wall_s": T_COMPUTE,
                  "compute_cpu_s": C_COMPUTE,
                  "peak_rss_MB": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""
TOOLS = {
    "shearcell": """
from shearcell.analysis.readers import DumpReader
from shearcell.analysis.correlations import pair_sums
import numpy as np
T_IMPORT = time.perf_counter() - T_START
t = time.perf_counter()
f = next(iter(DumpReader(PATH, "atoms")))
p = np.column_stack([f["x"], f["y"]])
T_READ = time.perf_counter() - t
t, c = time.perf_counter(), time.process_time()
s, n = pair_sums(p, f["w"], f.box, np.arange(NB + 1) * (LMAX / NB), nthreads=THREADS)
C = s / n
T_COMPUTE, C_COMPUTE = time.perf_counter() - t, time.process_time() - c
""",
    "freud": """
import freud
import numpy as np
import pandas as pd
T_IMPORT = time.perf_counter() - T_START
t = time.perf_counter()
with open(PATH) as fh:
    head = [next(fh) for _ in range(9)]
(xlo, xhi, xy), (ylo, yhi, _), _ = (map(float, l.split()) for l in head[5:8])
df = pd.read_csv(PATH, sep=" ", skiprows=9, header=None, names=head[8].split()[2:], engine="c",
                 float_precision="round_trip")
Lx, Ly = (xhi - max(0.0, xy)) - (xlo - min(0.0, xy)), yhi - ylo
pts = np.zeros((len(df), 3), dtype=np.float32)
pts[:, 0] = df["x"] - ((xhi - max(0.0, xy)) + (xlo - min(0.0, xy))) / 2   # freud's box is centred
pts[:, 1] = df["y"] - (ylo + yhi) / 2
box = freud.box.Box(Lx=Lx, Ly=Ly, xy=xy / Ly, is2D=True)
pts = box.wrap(pts)
w = df["w"].to_numpy().astype(np.complex128)
T_READ = time.perf_counter() - t
freud.parallel.set_num_threads(THREADS)
t, c = time.perf_counter(), time.process_time()
cf = freud.density.CorrelationFunction(bins=NB, r_max=LMAX)
cf.compute(system=(box, pts), values=w)
C = cf.correlation.real
T_COMPUTE, C_COMPUTE = time.perf_counter() - t, time.process_time() - c
""",
    "OVITO": """
from ovito.io import import_file
from ovito.modifiers import SpatialCorrelationFunctionModifier
import numpy as np
T_IMPORT = time.perf_counter() - T_START
t = time.perf_counter()
pipeline = import_file(PATH)
T_READ = time.perf_counter() - t
def two_d(frame, data):
    data.cell_.is2D = True
pipeline.modifiers.append(two_d)
pipeline.modifiers.append(SpatialCorrelationFunctionModifier(
    property1="w", property2="w", direct_summation=True, neighbor_cutoff=LMAX, neighbor_bins=NB,
    grid_spacing=LMAX / 4, apply_window=False))
t, c = time.perf_counter(), time.process_time()
data = pipeline.compute()
Cg, g = data.tables["correlation-neighbor"].y, data.tables["correlation-neighbor-rdf"].y
C = np.asarray(Cg) / np.asarray(g)      # the table is C(l) g(l)
T_COMPUTE, C_COMPUTE = time.perf_counter() - t, time.process_time() - c
""",
}


def run_child(tool: str, python: str, path: Path, l_max: float, nb: int, threads: int, outfile: Path) -> dict:
    code = (CHILD_HEAD + f"PATH = {str(path)!r}; LMAX = {l_max!r}; NB = {nb!r}; THREADS = {threads!r}; "
            f"OUTFILE = {str(outfile)!r}\n" + TOOLS[tool] + CHILD_TAIL)
    env = dict(os.environ, SHEARCELL_THREADS=str(threads), OVITO_THREAD_COUNT=str(threads),
               OMP_NUM_THREADS=str(threads))
    stdout, wall, cpu = timed_process([python, "-c", code], env, f"{tool} ({python})")
    child = json.loads(stdout.strip().splitlines()[-1])
    return {"process_wall_s": wall, "process_cpu_s": cpu, **child}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--contacts", type=int, default=190900)
    ap.add_argument("--l-max", type=float, default=10.0)
    ap.add_argument("--dl", type=float, default=0.25)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ovito-python", default="/tmp/ovenv/bin/python",
                    help="an interpreter with ovito (kept out of the project's environment)")
    args = ap.parse_args()
    load_start = os.getloadavg()
    rng = np.random.default_rng(1)
    sizes = [args.contacts // 8, args.contacts // 4, args.contacts // 2, args.contacts]
    scaling = []
    sets = {n: points(n, rng) for n in sizes}
    peaks = {}
    for n, (box, p, w) in sets.items():
        tracemalloc.start()
        ours(box, p, w, args.l_max, args.dl)
        peaks[n] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
    cpus = {n: [] for n in sizes}
    for rep in range(5):                       # interleaved over the sizes, median of 5
        for n, (box, p, w) in sets.items():
            cpus[n].append(ours(box, p, w, args.l_max, args.dl)[0])
    for n, (box, p, w) in sets.items():
        cpu = float(np.median(cpus[n]))
        scaling.append({"contacts": n, "cpu_seconds": cpu, "cpu_seconds_all": cpus[n], "us_per_contact": 1e6 * cpu / n,
                        "peak_MB": peaks[n] / 1e6, "input_MB": p.nbytes / 1e6})

    box, p, w = points(args.contacts, np.random.default_rng(2))
    OUT.mkdir(parents=True, exist_ok=True)
    path = OUT / f"correlation_points_{args.contacts}.dump"
    write_dump(path, box, p, w)
    nb = int(round(args.l_max / args.dl))
    pythons = {"shearcell": sys.executable, "freud": sys.executable, "OVITO": args.ovito_python}
    runs: dict[tuple[str, int], list[dict]] = {}
    curves: dict[str, np.ndarray] = {}
    for rep in range(args.repeats):
        for threads in (1, 2):
            for tool in TOOLS:
                outfile = OUT / f"correlation_C_{tool}.npy"
                runs.setdefault((tool, threads), []).append(
                    run_child(tool, pythons[tool], path, args.l_max, nb, threads, outfile))
                C = np.load(outfile)
                if tool in curves:     # shearcell: the same numbers, bit for bit, for any threads
                    same = (np.array_equal(C, curves[tool]) if tool == "shearcell" else
                            np.allclose(C, curves[tool], rtol=0, atol=1e-9 if tool == "OVITO" else 1e-6))
                    assert same, f"{tool}: {threads} threads changed C(l)"
                curves.setdefault(tool, C)
    ref = curves["shearcell"]
    agreement = {t: float(np.max(np.abs(curves[t] - ref))) for t in ("OVITO", "freud")}
    assert agreement["OVITO"] < 1e-9, agreement
    assert agreement["freud"] < 1e-4, agreement
    keys = ["process_wall_s", "process_cpu_s", "import_s", "read_s", "compute_wall_s", "compute_cpu_s", "peak_rss_MB"]
    rows = []
    for (tool, threads), rs in runs.items():
        rows.append({"tool": tool, "threads": threads, "repeats": len(rs),
                     **{k: float(np.median([r[k] for r in rs])) for k in keys},
                     "process_wall_s_all": [r["process_wall_s"] for r in rs]})
    by = {(r["tool"], r["threads"]): r for r in rows}
    ratios = {}
    for other in ("OVITO", "freud"):
        for threads in (1, 2):
            o, s = by[other, threads], by["shearcell", threads]
            ratios[f"{other}_t{threads}"] = {
                "process_wall": o["process_wall_s"] / s["process_wall_s"],
                "process_cpu": o["process_cpu_s"] / s["process_cpu_s"],
                "compute_wall": o["compute_wall_s"] / s["compute_wall_s"],
                "compute_cpu": o["compute_cpu_s"] / s["compute_cpu_s"]}
    record("correlations", {
        "target": ("whole process (imports + reading the same file + C(l)) at least 3x faster than OVITO's "
                   "direct sum and 6x faster than freud, same points, same bins, same numbers; exact; "
                   "linear in contacts"),
        "l_max": args.l_max, "dl": args.dl, "scaling": scaling,
        "linearity": scaling[-1]["us_per_contact"] / scaling[0]["us_per_contact"],
        "input": {"file": path.name, "contacts": args.contacts, "MB": path.stat().st_size / 1e6},
        "processes": rows, "ratios": ratios,
        "max_abs_difference_in_C": agreement,
        "load_average": {"start": load_start, "end": os.getloadavg()},
        "note": ("medians over interleaved repetitions; wall from the parent (interpreter start to exit), "
                 "compute = the pair-sum call alone; OVITO's FFT grid at l_max/4 (its direct sum dominates); "
                 "freud reads with pandas"),
    })


if __name__ == "__main__":
    main()
