"""Cost of a production run and of its analysis against N, and the analysis of 10^6 grains, in one run.

    python bench/bench_scale.py [--sizes 1000 10000 100000] [--N3d 100000] [--tile 10] [--frames 3 6] [--reuse]

About 20 minutes on the shared machine (the two runs of 10^5 grains are most of it); ``--reuse``
re-reads complete runs in bench/out/scale instead of re-running them (analyses are redone).

Part 1, runs: for each 2D size (and one 3D size) a production scene (barostat, I = 0.1, the
default observables rheology, structure, decomposition, accelerations, kappa = 1e4) with a short
compression (5 t_i) and shear (0.2 strain: a few thousand steps, enough for the cost per
atom-step), frames every 0.04 strain. At 10^5 grains 5 t_i do not bring the packing to P (the
compression front is slow in a large box): its shear stage is still compacting, a packing near,
not at, the steady state. Recorded: LAMMPS's loop time of the shear stage per atom-step (wall,
and CPU: times the loop's "% CPU use", as the machine is shared) and its sections (Pair, Neigh, Comm, Output, Modify, Other as fractions of the loop),
the run's CPU seconds; then ``analyse`` of the run folder in a subprocess of its own: CPU seconds
and peak resident memory (VmHWM), CPU seconds per frame, and the projected analysis share of
a run at the default output rates (grains and contacts every 0.05 strain): analysis CPU per frame
x 20 frames per strain / run CPU per unit strain of shear.

Part 2, 10^6 grains: the last 2D run's grain and contact frames tiled ``--tile`` times along x
(a Lees-Edwards box tiles along x exactly: same L_y and tilt, ids and contact partners mapped to
their copies by minimum image) and written as text dumps of ``--frames`` frames each (the run's
frames in turn, repeated under later timesteps past its last: 3 and 6 frames are the same data
once and twice, so a difference in memory is the frames' count, not their contents); ``analyse``
of each in its own subprocess: peak memory must not grow with frames (streaming) and grows about
linearly with grains (against the untiled run analysed from the same text form).
"""
from __future__ import annotations

import argparse
import json
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, cpu_share, record, timing_breakdown  # noqa: E402

from shearcell.analysis.readers import DumpReader  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

OBS = ["rheology", "structure", "decomposition", "accelerations"]
FRAME_EVERY = 0.04
DEFAULT_FRAMES_PER_STRAIN = 20     # grains and contacts every 0.05 strain (the schema's defaults)

# peak resident memory of this process's own address space: /proc's VmHWM, not ru_maxrss, which
# Linux carries over from the parent's memory across fork and exec (the parent holds frames here)
HWM = """
def hwm():
    for line in open("/proc/self/status"):
        if line.startswith("VmHWM:"):
            return int(line.split()[1])
"""
ANALYSE_RUNDIR = HWM + """
import json, sys, time
from shearcell.analysis.driver import analyse_rundir
t0 = time.process_time()
res = analyse_rundir(sys.argv[1])
cpu = time.process_time() - t0
print(json.dumps({"cpu": cpu, "frames": res.summary["frames"]["read"], "maxrss_kb": hwm()}))
"""
ANALYSE_DUMPS = HWM + """
import json, sys, time
from shearcell.analysis.driver import analyse
t0 = time.process_time()
res = analyse(grains=sys.argv[1], contacts=sys.argv[2], shear_rate=float(sys.argv[3]), dimension=2)
cpu = time.process_time() - t0
obs = res.summary["observables"]
print(json.dumps({"cpu": cpu, "frames": res.summary["frames"]["read"],
                  "observables": {k: obs[k]["value"] for k in ("P", "mu", "phi", "Z", "T")}, "maxrss_kb": hwm()}))
"""


def _python(code: str, *args) -> dict:
    r = subprocess.run([sys.executable, "-c", code, *map(str, args)], capture_output=True, text=True)
    if r.returncode != 0:
        raise RuntimeError(f"analysis failed: {r.stderr[-2000:]}")
    return json.loads(r.stdout.strip().splitlines()[-1])


def production_scene(D: int, N: int) -> Scene:
    return Scene.from_dict({
        "dimension": D, "N": N, "seed": 3, "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure", "I": 0.1},
        "strain": {"compression": 5, "preparation": 0.04, "transient": 0.04, "sampling": 0.12},
        "output": {"grains_every": FRAME_EVERY, "contacts_every": FRAME_EVERY},
        "observables": OBS})


def run_and_analyse(D: int, N: int, reuse: bool) -> dict:
    scene = production_scene(D, N)
    d = OUT / "scale" / f"{D}D_N{N}"
    meta = run_scene(scene, d, force=not reuse)
    log = (d / "log.lammps").read_text()
    b = timing_breakdown(log)
    cpu_use = cpu_share(log)
    shear_strain = b["steps"] * scene.dt * scene.gamma_dot
    run_cpu_per_strain = cpu_use * b["loop_seconds"] / shear_strain
    a = _python(ANALYSE_RUNDIR, d)
    per_frame = a["cpu"] / max(a["frames"], 1)
    return {"dimension": D, "N": N, "shear_steps": b["steps"],
            "us_per_atom_step_shear": 1e6 * b["loop_seconds"] / (b["steps"] * b["atoms"]),
            "cpu_use": cpu_use, "us_per_atom_step_shear_cpu": 1e6 * cpu_use * b["loop_seconds"] / (b["steps"] * b["atoms"]),
            "sections_fraction_of_loop": {k: v / b["loop_seconds"] for k, v in b["sections"].items()},
            "run_cpu_seconds": meta["cpu_seconds"], "run_cpu_seconds_per_strain_of_shear": run_cpu_per_strain,
            "analysis_cpu_seconds": a["cpu"], "analysis_frames": a["frames"],
            "analysis_cpu_seconds_per_frame": per_frame, "analysis_peak_rss_mb": a["maxrss_kb"] / 1024,
            "projected_analysis_share_at_default_outputs": per_frame * DEFAULT_FRAMES_PER_STRAIN / run_cpu_per_strain}


def _fmt_rows(cols: list[np.ndarray], ints: int) -> str:
    fmt = " ".join(["%d"] * ints + ["%.10g"] * (len(cols) - ints))
    from io import StringIO
    s = StringIO()
    np.savetxt(s, np.column_stack(cols), fmt=fmt)
    return s.getvalue()


def _header(step: int, n: int, box, kind: str, names: list[str]) -> str:
    xlo, xhi, ylo, yhi = box["xlo"], box["xhi"], box["ylo"], box["yhi"]
    xy = box["xy"]
    count, body = ("NUMBER OF ATOMS", "ATOMS") if kind == "atoms" else ("NUMBER OF ENTRIES", "ENTRIES")
    return (f"ITEM: TIMESTEP\n{step}\nITEM: {count}\n{n}\nITEM: BOX BOUNDS xy xz yz pp pp pp\n"
            f"{xlo + min(0.0, xy)!r} {xhi + max(0.0, xy)!r} {xy!r}\n{ylo!r} {yhi!r} 0.0\n-0.5 0.5 0.0\n"
            f"ITEM: {body} {' '.join(names)}\n")


def tile(rundir: Path, k: int, frames: int, out: Path) -> tuple[Path, Path, int]:
    """Text dumps of ``frames`` frames of the run tiled k times along x (ids: id + copy*N).

    The run's paired frames are used in turn; past the last, they repeat under later timesteps
    (for the memory test only: the same flow, more frames)."""
    out.mkdir(parents=True, exist_ok=True)
    g_path, c_path = out / "grains.txt", out / "contacts.txt"
    greader = DumpReader(sorted(rundir.glob("grains*.bin")), "atoms")
    creader = DumpReader(rundir / "contacts.txt", "entries")
    cframes = {f.step: f for f in creader}
    paired = [(g, cframes[g.step]) for g in greader if g.step in cframes]
    if not paired:
        raise RuntimeError(f"{rundir}: no paired frames to tile")
    period = paired[-1][0].step - paired[0][0].step + (paired[1][0].step - paired[0][0].step if len(paired) > 1 else 1)
    with open(g_path, "w") as gf, open(c_path, "w") as cf:
        for i in range(frames):
            g, c = paired[i % len(paired)]
            step = g.step + (i // len(paired)) * period
            bx = g.box
            lx, ly, xy = bx.lx, bx.ly, bx.xy
            N = len(g)
            order = np.argsort(g["id"])
            ids = g["id"][order].astype(np.int64)
            if not np.array_equal(ids, np.arange(1, N + 1)):
                raise RuntimeError("grain ids are not 1..N")
            x, y = g["x"][order], g["y"][order]
            # contact partners: j's copy is the one nearest to x_i - dx (minimum image in the big box)
            i1, i2 = c["id1"].astype(np.int64) - 1, c["id2"].astype(np.int64) - 1
            dx, dy = c["dx"], c["dy"]
            xj_target = x[i1] - dx
            yj_target = y[i1] - dy
            xj_target = xj_target - np.round((yj_target - y[i2]) / ly) * xy   # across the y boundary
            shift = np.round((xj_target - x[i2]) / lx).astype(np.int64)       # copies to the right of i's
            gnames = [n for n in ("id", "radius", "mass", "x", "y", "vx", "vy", "fx", "fy") if n in g]
            big = {"xlo": bx.xlo, "xhi": bx.xlo + k * lx, "ylo": bx.ylo, "yhi": bx.ylo + ly, "xy": xy}
            gf.write(_header(step, k * N, big, "atoms", gnames))
            cnames = ["id1", "id2", "dx", "dy", "fnx", "fny", "ftx", "fty"]
            cf.write(_header(step, k * len(c), big, "entries", cnames))
            for m in range(k):
                cols = []
                for n in gnames:
                    v = g[n][order]
                    cols.append(ids + m * N if n == "id" else v + m * lx if n == "x" else v)
                gf.write(_fmt_rows(cols, 1))
                cc = [i1 + 1 + m * N, (i2 + (m + shift) % k * N) + 1] + [c[n] for n in cnames[2:]]
                cf.write(_fmt_rows(cc, 2))
    return g_path, c_path, frames


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="*", default=[1000, 10000, 100000])
    ap.add_argument("--N3d", type=int, default=100000, help="0: no 3D run")
    ap.add_argument("--tile", type=int, default=10)
    ap.add_argument("--frames", type=int, nargs="*", default=[3, 6])
    ap.add_argument("--reuse", action="store_true", help="read complete runs in bench/out/scale again")
    args = ap.parse_args()
    runs = [run_and_analyse(2, N, args.reuse) for N in args.sizes]
    if args.N3d:
        runs.append(run_and_analyse(3, args.N3d, args.reuse))
    for r in runs:
        print(r, flush=True)
    big = []
    if args.sizes and args.tile:
        N = max(args.sizes)
        rundir = OUT / "scale" / f"2D_N{N}"
        gdot = production_scene(2, N).gamma_dot
        for k in (1, args.tile):
            for nf in args.frames:
                t0 = time.time()
                g, c, nw = tile(rundir, k, nf, OUT / "scale" / f"tiled_{k}x_{nf}f")
                write_s = time.time() - t0
                a = _python(ANALYSE_DUMPS, g, c, gdot)
                big.append({"grains": k * N, "frames": a["frames"], "analysis_cpu_seconds": a["cpu"],
                            "analysis_cpu_seconds_per_frame": a["cpu"] / max(a["frames"], 1),
                            "peak_rss_mb": a["maxrss_kb"] / 1024, "observables": a["observables"],
                            "text_bytes": g.stat().st_size + c.stat().st_size, "write_seconds": write_s})
                print(big[-1], flush=True)
                g.unlink()
                c.unlink()
    # tiling along x changes no intensive number: the check that the tiled dumps are the same flow
    agree = {}
    for nf in args.frames:
        one = [b for b in big if b["frames"] == nf]
        if len(one) == 2:
            agree[f"{nf}_frames"] = max(abs(one[1]["observables"][k] / one[0]["observables"][k] - 1) for k in one[0]["observables"])
    record("scale", {
        "method": "production scenes (barostat, I = 0.1, default observables); shear stage cost from "
                  "LAMMPS's loop time; analysis in a subprocess (CPU, VmHWM)",
        "runs": runs, "tiled_analysis": big, "tiled_over_untiled_max_relative_difference": agree,
        "targets": {"analysis_share": "under 10 % of the run's CPU at the default output rates",
                    "memory": "flat in frames, linear in grains"}})


if __name__ == "__main__":
    main()
