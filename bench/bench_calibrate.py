"""`shearcell plan --calibrate` against real runs it did not measure.

    python bench/bench_calibrate.py [--scenes NAME ...]

Calibrates this machine (shearcell/calibrate.py, into a temporary XDG_CACHE_HOME: the user's
stored calibration is not touched), then runs the CHECK scenes of bench/bench_plan.py (none of
them is a calibration scene: other N, I, packing fractions, e, dimension and controllers) and
compares the engine CPU seconds each one spent (meta.json: the engine process's CPU time) with the
plan's prediction, with and without the calibration. Target: within +-30 % with it. The load
average before and after is recorded (CPU time, not wall time, is what is priced and measured).
"""
from __future__ import annotations

import argparse
import os
import re
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_plan import BASE, CHECK  # noqa: E402
from common import OUT, clear_run_folder, record  # noqa: E402

from shearcell import plan as model  # noqa: E402
from shearcell.calibrate import calibrate  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--scenes", nargs="*", help="names of bench_plan.py's CHECK scenes (default: all)")
    args = ap.parse_args()
    os.nice(10)
    load = {"before": list(os.getloadavg())}
    with tempfile.TemporaryDirectory() as cache:
        os.environ["XDG_CACHE_HOME"] = cache
        cal = calibrate()
    rows = []
    for name, part in CHECK.items():
        if args.scenes and name not in args.scenes:
            continue
        s = Scene.from_dict({**BASE, **part}, name)
        out = OUT / "calibrate" / re.sub(r"[^\w.-]", "_", name)
        clear_run_folder(out)
        meta = run_scene(s, out)
        with_cal = model.plan_scene(s, calibration=cal).cpu_seconds
        without = model.plan_scene(s).cpu_seconds
        rows.append({"scene": name, "N": s.N, "measured_cpu_seconds": meta["cpu_seconds"],
                     "predicted_calibrated": with_cal, "predicted_model": without,
                     "ratio_calibrated": with_cal / meta["cpu_seconds"], "ratio_model": without / meta["cpu_seconds"]})
    load["after"] = list(os.getloadavg())
    record("calibrate", {
        "target": "calibrated plan within +-30 % of the engine CPU of scenes the calibration did not run",
        "calibration": {k: cal[k] for k in ("date", "host", "cpu_seconds", "wall_seconds", "factors",
                                            "startup_cpu_seconds", "load_average")},
        "load_average": load, "runs": rows,
        "worst_relative_error_calibrated": max(abs(r["ratio_calibrated"] - 1) for r in rows),
        "worst_relative_error_model": max(abs(r["ratio_model"] - 1) for r in rows),
        "within_30_percent_calibrated": sum(abs(r["ratio_calibrated"] - 1) <= 0.3 for r in rows),
        "within_30_percent_model": sum(abs(r["ratio_model"] - 1) <= 0.3 for r in rows), "scenes": len(rows),
    })


if __name__ == "__main__":
    main()
