"""Text/binary dump parsing speed and peak memory, against MDAnalysis and pandas in the same run.

    python bench/bench_readers.py [--mb 300]

Generates (once, in bench/out/) a real LAMMPS grain dump (dump custom, %.17g) and contact dump
(dump local, %.17g) of about --mb MB each, plus the binary grain dump of the same frames. Each
reader runs in its own subprocess so that its peak resident memory is its own.
"""
from __future__ import annotations

import argparse
import resource
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import DISKS_DECK_HEAD, OUT, record  # noqa: E402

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


def generate(mb: int) -> Path:
    d = OUT / f"readers_{mb}MB"
    if (d / "done").exists():
        return d
    d.mkdir(parents=True, exist_ok=True)
    N = 20000
    frame_mb = N * 300 / 1e6                      # ~300 bytes a grain line at %.17g
    frames = max(2, int(mb / frame_mb))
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
T0 = time.process_time()
n = 0
for f in DumpReader(PATH, KIND):
    n += len(f)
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
}


def run_one(reader: str, path: Path, kind: str) -> dict:
    code = (f"import resource, time\nPATH = {str(path)!r}; KIND = {kind!r}\n" + READERS[reader]
            + "print(n, time.process_time() - T0, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)\n")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime
    size = path.stat().st_size
    rows, loop_cpu, rss_kb = out.stdout.split()[-3:]
    return {"reader": reader, "file": path.name, "MB": size / 1e6, "rows": int(rows),
            "process_cpu_seconds": cpu, "read_cpu_seconds": float(loop_cpu), "wall_seconds": wall,
            "MB_per_s_cpu": size / 1e6 / float(loop_cpu), "MB_per_s_process": size / 1e6 / cpu,
            "peak_rss_MB": int(rss_kb) / 1024}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--mb", type=int, default=300)
    args = ap.parse_args()
    d = generate(args.mb)
    rows = []
    # interpreter start-up and imports, to subtract nothing but to show their size
    rows.append(run_one("shearcell", d / "grains.txt", "atoms"))
    rows.append(run_one("pandas", d / "grains.txt", "atoms"))
    rows.append(run_one("MDAnalysis", d / "grains.txt", "atoms"))
    rows.append(run_one("shearcell", d / "grains.bin", "atoms"))
    rows.append(run_one("shearcell", d / "contacts.txt", "entries"))
    rows.append(run_one("pandas", d / "contacts.txt", "entries"))
    by = {(r["reader"], r["file"]): r for r in rows}
    ratios = {
        "grains_text_vs_pandas": by["shearcell", "grains.txt"]["MB_per_s_cpu"] / by["pandas", "grains.txt"]["MB_per_s_cpu"],
        "grains_text_vs_MDAnalysis": by["shearcell", "grains.txt"]["MB_per_s_cpu"] / by["MDAnalysis", "grains.txt"]["MB_per_s_cpu"],
        "contacts_text_vs_pandas": by["shearcell", "contacts.txt"]["MB_per_s_cpu"] / by["pandas", "contacts.txt"]["MB_per_s_cpu"],
    }
    record("readers", {"target": "text parsing >= 400 MB/s on one core; binary faster still",
                       "note": "MB_per_s_cpu = file bytes / CPU seconds of the read loop (after imports); "
                               "MB_per_s_process includes interpreter start-up and imports; peak RSS of each reader's own process",
                       "results": rows, "ratios": ratios})


if __name__ == "__main__":
    main()
