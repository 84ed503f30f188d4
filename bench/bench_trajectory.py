"""Reading grain frames through MDAnalysis (H5MD, TRR; analysis/trajectory.py) against the native
LAMMPS binary-dump reader, on the same frames, in the same run.

    python bench/bench_trajectory.py [--grains 4000] [--frames 40]

LAMMPS writes a binary grain dump of a small sheared 2D packing (bench/out/trajectory/); the
frames are written again as H5MD and TRR by MDAnalysis (tests/trajwriter.py) with a LAMMPS data
file for radii and masses. Each reader's CPU seconds to yield every frame (best of 3) are
recorded, with the ratios to the native reader.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from common import DISKS_DECK_HEAD, OUT, record  # noqa: E402

DECK = DISKS_DECK_HEAD.replace("{tilt}", "0") + """velocity all create 0.01 5 dist gaussian
timestep 0.001
fix e2d all enforce2d
fix nve all nve/sphere disc
fix shear all deform 1 xy erate 0.1 remap v flip yes
dump b all custom {every} grains.bin id type radius mass x y z vx vy vz fx fy fz
run {steps}
"""


def generate(n: int, frames: int) -> Path:
    d = OUT / "trajectory" / f"N{n}_F{frames}"
    if (d / "grains.bin").exists():
        return d
    d.mkdir(parents=True, exist_ok=True)
    every = 10
    (d / "in.bench").write_text(DECK.format(L=(n * 1.3) ** 0.5, N=n, every=every, steps=every * (frames - 1)))
    subprocess.run(["lmp", "-in", "in.bench", "-log", "none", "-screen", "none"], cwd=d, check=True)
    return d


def cpu_seconds(make_reader) -> tuple[float, int]:
    best, count = float("inf"), 0
    for _ in range(3):
        t0 = time.process_time()
        count = sum(1 for _ in make_reader())
        best = min(best, time.process_time() - t0)
    return best, count


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--grains", type=int, default=4000)
    ap.add_argument("--frames", type=int, default=40)
    args = ap.parse_args()
    from shearcell.analysis.readers import DumpReader
    from shearcell.analysis.trajectory import TrajectoryReader
    from trajwriter import write_data, write_mdanalysis, write_trr

    d = generate(args.grains, args.frames)
    frames = list(DumpReader(d / "grains.bin"))
    write_data(d / "grains.data", frames[0])
    write_mdanalysis(d / "grains.h5md", frames)
    write_trr(d / "grains.trr", frames)
    rows = []
    native, n = cpu_seconds(lambda: DumpReader(d / "grains.bin"))
    rows.append({"reader": "native", "file": "grains.bin", "frames": n, "cpu_seconds": native})
    for name in ("grains.h5md", "grains.trr"):
        t, n = cpu_seconds(lambda: TrajectoryReader(d / name, d / "grains.data"))
        rows.append({"reader": "MDAnalysis", "file": name, "frames": n, "cpu_seconds": t})
    for r in rows:
        r["bytes"] = (d / r["file"]).stat().st_size
        r["ms_per_frame"] = 1e3 * r["cpu_seconds"] / r["frames"]
        r["over_native"] = r["cpu_seconds"] / native
    record("trajectory", {"grains": args.grains, "frames": len(frames),
                          "note": "CPU seconds to yield every frame as readers.Frame, best of 3; over_native: "
                                  "ratio to the native binary-dump reader in the same run",
                          "results": rows})


if __name__ == "__main__":
    main()
