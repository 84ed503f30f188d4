"""Text/binary dump reading, whole processes: shearcell against OVITO, pandas and MDAnalysis in one run.

    python bench/bench_readers.py [--grains 2500] [--frames 300] [--repeats 5]
                                  [--ovito-python /tmp/ovenv/bin/python]

Generates (once, in bench/out/) a real LAMMPS run's grain dump (dump custom, 14 columns, %.17g)
and contact dump (dump local, %.17g) of --frames frames of --grains grains, plus the binary grain
dump of the same frames. Each reader runs in a fresh interpreter (imports, then every frame of
the file), so that its start-up, its CPU and its peak resident memory are its own: shearcell's
DumpReader, OVITO's import_file + compute of every frame, pandas' read_csv per frame body,
MDAnalysis' LAMMPSDUMP reader. shearcell and OVITO run with 1 and 2 threads (SHEARCELL_THREADS,
OVITO_THREAD_COUNT). Repetitions are interleaved (every reader once per repetition) and the
medians reported: the process's wall and CPU seconds (parent side), the read loop's CPU seconds
(child side, after the imports), peak RSS. Every reader must count the same rows. The load
average at start and end is recorded (the machine is shared). shearcell's own modules are
byte-compiled first, as pip does when it installs a package: with PYTHONDONTWRITEBYTECODE set (it
is on the machine of the committed results) an editable install would otherwise compile its
sources again in every process (about 20 ms of CPU), while OVITO's and numpy's were compiled when
they were installed.

numpy's OpenBLAS starts its own pool of threads when numpy is imported (one a CPU), in every
process here, OVITO's included; its start costs CPU although no reader calls BLAS. The main rows
leave it as it is (as a user's process has it); shearcell and OVITO are also run once a repetition
with OPENBLAS_NUM_THREADS=1 beside their 1-thread rows (``openblas_threads``: 1), so that the
strict one-thread-each figure is there too. ``--note`` records the state of the machine (say,
that its background jobs were suspended for the run); the shearcell processes also report which
token parser of the C kernel they used (``simd``: 0 portable, 1 AVX2).
"""
from __future__ import annotations

import argparse
import os
import subprocess
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DISKS_DECK_HEAD, OUT, record, timed_process  # noqa: E402

DECK = DISKS_DECK_HEAD.replace("{tilt}", "5.0") + """pair_style gran/hooke/history 1000 285 5 2.5 0.5 1
pair_coeff * *
timestep 0.0001
fix e2d all enforce2d
fix nve all nve/sphere disc
fix shear all deform 1 xy erate 0.1 remap v flip yes
compute pl all pair/local dx dy fx fy p1 p2 cutoff radius
compute pp all property/local patom1 patom2 cutoff radius
dump g all custom {every} grains.txt id type radius mass x y z vx vy vz fx fy fz omegaz
dump_modify g format float %.17g
dump b all custom {every} grains.bin id type radius mass x y z vx vy vz fx fy fz omegaz
dump c all local {every} contacts.txt c_pp[1] c_pp[2] c_pl[*]
dump_modify c format float %.17g colname 1 id1 colname 2 id2 colname 3 dx colname 4 dy colname 5 fnx colname 6 fny colname 7 ftx colname 8 fty
run {steps}
"""


def generate(N: int, frames: int) -> Path:
    d = OUT / f"readers_{N}x{frames}"
    if (d / "done").exists():
        return d
    d.mkdir(parents=True, exist_ok=True)
    L = (N * 0.8 / 0.75) ** 0.5
    (d / "in.gen").write_text(DECK.format(L=L, N=N, every=5, steps=5 * (frames - 1)))
    lmp = Path(sys.executable).parent / "lmp"
    subprocess.run([str(lmp), "-in", "in.gen", "-log", "log.gen", "-screen", "none"], cwd=d, check=True)
    (d / "done").write_text("ok")
    return d


READERS = {
    # name: code run in a fresh interpreter with PATH and KIND bound; prints the frame count
    "shearcell": """
from shearcell.analysis.readers import DumpReader
from shearcell.analysis import _native
T0 = time.process_time()
n = 0
for f in DumpReader(PATH, KIND):
    n += len(f)
print("simd", _native.simd())
""",
    "pandas": """
import pandas as pd
import io
T0 = time.process_time()
n = 0
with open(PATH, 'rb') as fh:
    while True:
        line = fh.readline()
        if not line:
            break
        assert line.startswith(b'ITEM: TIMESTEP')
        fh.readline(); fh.readline(); count = int(fh.readline())
        for _ in range(4): fh.readline()
        names = fh.readline().split()[2:]
        pos = fh.tell()
        body = b''.join(fh.readline() for _ in range(count))
        df = pd.read_csv(io.BytesIO(body), sep=' ', header=None, usecols=range(len(names)),
                         engine='c', float_precision='round_trip')
        n += len(df)
""",
    "MDAnalysis": """
import MDAnalysis as mda
T0 = time.process_time()
u = mda.Universe(PATH, format='LAMMPSDUMP', lammps_coordinate_convention='unscaled')
n = 0
for ts in u.trajectory:
    n += len(ts.positions)
""",
    "OVITO": """
from ovito.io import import_file
T0 = time.process_time()
pipeline = import_file(PATH)
n = 0
for i in range(pipeline.source.num_frames):
    n += pipeline.compute(i).particles.count
""",
}


def compile_package() -> list[str]:
    """Byte-compile the modules of shearcell and shearcell.analysis (see the module docstring);
    returns the folders compiled."""
    import compileall
    import shearcell
    import shearcell.analysis
    dirs = [os.path.dirname(m.__file__) for m in (shearcell, shearcell.analysis)]
    for d in dirs:
        if not compileall.compile_dir(d, maxlevels=0, quiet=1):
            raise SystemExit(f"byte-compiling {d} failed")
    return dirs


def run_one(reader: str, path: Path, kind: str, threads: int = 1, python: str | None = None,
            openblas: int | None = None) -> dict:
    """One fresh process of ``reader``; ``openblas``: OPENBLAS_NUM_THREADS for it (None: unset,
    OpenBLAS's own default)."""
    code = (f"import resource, time\nPATH = {str(path)!r}; KIND = {kind!r}\n" + READERS[reader]
            + "print(n, time.process_time() - T0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    env = dict(os.environ, SHEARCELL_THREADS=str(threads), OVITO_THREAD_COUNT=str(threads))
    env.pop("OPENBLAS_NUM_THREADS", None)
    if openblas is not None:
        env["OPENBLAS_NUM_THREADS"] = str(openblas)
    stdout, wall, cpu = timed_process([python or sys.executable, "-c", code], env, f"{reader} on {path.name}")
    size = path.stat().st_size
    words = stdout.split()
    rows, loop_cpu, rss_kb = words[-3:]
    r = {"reader": reader, "file": path.name, "threads": threads,
         "openblas_threads": "default" if openblas is None else openblas, "MB": size / 1e6, "rows": int(rows),
         "process_cpu_seconds": cpu, "read_cpu_seconds": float(loop_cpu), "wall_seconds": wall,
         "peak_rss_MB": int(rss_kb) / 1024}
    if "simd" in words:
        r["simd"] = int(words[words.index("simd") + 1])
    return r


def median_row(runs: list[dict]) -> dict:
    r = dict(runs[0])
    for k in ("process_cpu_seconds", "read_cpu_seconds", "wall_seconds", "peak_rss_MB"):
        r[k] = float(np.median([x[k] for x in runs]))
    r["wall_seconds_all"] = [x["wall_seconds"] for x in runs]
    r["process_cpu_seconds_all"] = [x["process_cpu_seconds"] for x in runs]
    r["repeats"] = len(runs)
    r["MB_per_s_cpu"] = r["MB"] / r["read_cpu_seconds"]
    r["MB_per_s_process"] = r["MB"] / r["process_cpu_seconds"]
    return r


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--grains", type=int, default=2500)
    ap.add_argument("--frames", type=int, default=300)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--ovito-python", default="/tmp/ovenv/bin/python",
                    help="an interpreter with ovito (kept out of the project's environment)")
    ap.add_argument("--note", default="", help="the state of the machine, recorded with the results")
    args = ap.parse_args()
    d = generate(args.grains, args.frames)
    compiled = compile_package()
    load_start = os.getloadavg()
    g, b, c = d / "grains.txt", d / "grains.bin", d / "contacts.txt"
    plan = [("shearcell", g, "atoms", 1, None, None), ("shearcell", g, "atoms", 2, None, None),
            ("OVITO", g, "atoms", 1, args.ovito_python, None), ("OVITO", g, "atoms", 2, args.ovito_python, None),
            ("pandas", g, "atoms", 1, None, None), ("MDAnalysis", g, "atoms", 1, None, None),
            ("shearcell", b, "atoms", 1, None, None), ("shearcell", b, "atoms", 2, None, None),
            ("shearcell", c, "entries", 1, None, None), ("shearcell", c, "entries", 2, None, None),
            ("pandas", c, "entries", 1, None, None),
            ("shearcell", g, "atoms", 1, None, 1), ("OVITO", g, "atoms", 1, args.ovito_python, 1),
            ("shearcell", b, "atoms", 1, None, 1)]
    runs: dict[tuple, list[dict]] = {}
    for rep in range(args.repeats):          # interleaved: every reader once per repetition
        for reader, path, kind, threads, python, blas in plan:
            runs.setdefault((reader, path.name, threads, blas), []).append(
                run_one(reader, path, kind, threads, python, blas))
    rows = [median_row(rs) for rs in runs.values()]
    by = {(r["reader"], r["file"], r["threads"], r["openblas_threads"]): r for r in rows}
    assert len({r["rows"] for r in rows if r["file"].startswith("grains")}) == 1, "readers disagree on the rows"
    sc = {t: by["shearcell", "grains.txt", t, "default"] for t in (1, 2)}
    ov = {t: by["OVITO", "grains.txt", t, "default"] for t in (1, 2)}
    sc1, ov1 = by["shearcell", "grains.txt", 1, 1], by["OVITO", "grains.txt", 1, 1]
    by = {k[:3]: r for k, r in by.items() if k[3] == "default"}
    ratios = {
        "grains_text_vs_pandas": sc[1]["MB_per_s_cpu"] / by["pandas", "grains.txt", 1]["MB_per_s_cpu"],
        "grains_text_vs_MDAnalysis": sc[1]["MB_per_s_cpu"] / by["MDAnalysis", "grains.txt", 1]["MB_per_s_cpu"],
        "contacts_text_vs_pandas": by["shearcell", "contacts.txt", 1]["MB_per_s_cpu"] / by["pandas", "contacts.txt", 1]["MB_per_s_cpu"],
        # whole processes against OVITO, each tool with the same thread count
        **{f"grains_text_vs_OVITO_t{t}_process_wall": ov[t]["wall_seconds"] / sc[t]["wall_seconds"] for t in (1, 2)},
        **{f"grains_text_vs_OVITO_t{t}_process_cpu": ov[t]["process_cpu_seconds"] / sc[t]["process_cpu_seconds"] for t in (1, 2)},
        **{f"grains_text_vs_OVITO_t{t}_read_cpu": ov[t]["read_cpu_seconds"] / sc[t]["read_cpu_seconds"] for t in (1, 2)},
        # the same, 1 thread each with OPENBLAS_NUM_THREADS=1 in both processes
        "grains_text_vs_OVITO_t1_openblas1_process_wall": ov1["wall_seconds"] / sc1["wall_seconds"],
        "grains_text_vs_OVITO_t1_openblas1_process_cpu": ov1["process_cpu_seconds"] / sc1["process_cpu_seconds"],
        "grains_text_vs_OVITO_t1_openblas1_read_cpu": ov1["read_cpu_seconds"] / sc1["read_cpu_seconds"],
    }
    record("readers", {"target": "a text grain dump read at least 3x faster than OVITO's reader, whole process; "
                                 "binary faster still",
                       "grains": args.grains, "frames": args.frames,
                       "note": "medians of interleaved repetitions; MB_per_s_cpu = file bytes / CPU seconds of the "
                               "read loop (after imports); wall and process CPU: the whole process (interpreter "
                               "start-up, imports, reading); peak RSS of each reader's own process",
                       "byte_compiled": {"folders": [os.path.relpath(x, Path(__file__).resolve().parents[1]) for x in compiled],
                                         "PYTHONDONTWRITEBYTECODE": os.environ.get("PYTHONDONTWRITEBYTECODE")},
                       "machine_note": args.note,
                       "results": rows, "ratios": ratios,
                       "load_average": {"start": load_start, "end": os.getloadavg()}})


if __name__ == "__main__":
    main()
