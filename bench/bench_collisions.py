"""Cost of the collision windows (observable 'collisions') against the same run without them.

    python bench/bench_collisions.py [--N 1000] [--nu 0.75] [--windows 4] [--duration 15] [--every 0.2]

Runs one fixed-volume scene (2D, e = 0.75, mu_p = 0, kappa = 1e4, gamma_dot = 0.1) twice in the
same invocation: observables [rheology] (the baseline) and [rheology, collisions]. Reports the
shear stage's CPU seconds (LAMMPS loop times of the log), the window dumps' bytes, frames and
collisions, and the analysis CPU seconds of the windows (reading + onsets + g0).
"""
from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402

from shearcell.analysis.collisions import CONTACT_FILE, GRAIN_FILE, collision_results  # noqa: E402
from shearcell.analysis.lammps_log import loops  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def shear_loop_seconds(log: str) -> float:
    return sum(lp.seconds for lp in loops(log)[1:])          # the first loop is the compression


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--nu", type=float, default=0.75)
    ap.add_argument("--windows", type=int, default=4)
    ap.add_argument("--duration", type=float, default=15.0)
    ap.add_argument("--every", type=float, default=0.2)
    args = ap.parse_args()
    base = {"dimension": 2, "N": args.N, "seed": 3, "contact": {"kappa": 1.0e4, "e": 0.75, "mu_p": 0.0},
            "loading": {"protocol": "volume", "nu": args.nu, "gamma_dot": 0.1},
            "strain": {"compression": 5, "preparation": 0.5, "transient": 0.0, "sampling": 1.0},
            "output": {"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05}}
    out = {}
    for label, obs in (("baseline", ["rheology"]), ("collisions", ["rheology", "collisions"])):
        scene = Scene.from_dict({**base, "observables": obs,
                                 "collisions": {"windows": args.windows, "duration": args.duration, "every": args.every}})
        d = OUT / f"collisions_{label}"
        meta = run_scene(scene, d, force=True)
        out[label] = {"cpu_seconds": meta["cpu_seconds"],
                      "shear_loop_seconds": shear_loop_seconds((d / "log.lammps").read_text())}
        if label == "collisions":
            t0 = time.process_time()
            r = collision_results(d, json.loads((d / "meta.json").read_text()), scene.gamma_dot)
            out[label].update(analysis_cpu_seconds=time.process_time() - t0,
                              bytes=sum((d / f).stat().st_size for f in (GRAIN_FILE, CONTACT_FILE)),
                              frames=r["facts"]["frames"], onsets=r["facts"]["onsets"],
                              ps_over_pbc=r["observables"]["ps_over_pbc"], z_I=r["observables"]["z_I"])
    b, c = out["baseline"], out["collisions"]
    record("collisions", {
        "scene": {**base, "collisions": {"windows": args.windows, "duration": args.duration, "every": args.every}},
        **out,
        "extra_shear_loop_fraction": c["shear_loop_seconds"] / b["shear_loop_seconds"] - 1,
        "bytes_per_frame": c["bytes"] / c["frames"],
        "extra_cpu_seconds_per_frame_and_grain": (c["cpu_seconds"] - b["cpu_seconds"]) / (c["frames"] * args.N),
        "analysis_cpu_seconds_per_frame_and_grain": c["analysis_cpu_seconds"] / (c["frames"] * args.N),
        "note": "loop times are wall seconds on a shared machine (noisy); the CPU figures are the engine's CPU seconds",
    })


if __name__ == "__main__":
    main()
