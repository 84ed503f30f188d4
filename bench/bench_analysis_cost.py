"""Analysis cost against the run's own CPU time, at default outputs.

    python bench/bench_analysis_cost.py [--I 0.1] [--N 1000]

Runs the demo scene (config/config.yaml defaults) at one inertial number, then `analyse` on it,
and reports analysis CPU seconds / run CPU seconds (target: at most 10 %). The default
observables include C(l), xi(theta) and P(F); --no-correlations leaves them out.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene, load_yaml  # noqa: E402
from shearcell.sweep import deep_merge  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--I", type=float, default=0.1)
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--no-correlations", action="store_true")
    args = ap.parse_args()
    cfg = load_yaml(REPO / "config" / "config.yaml")
    data = deep_merge(cfg["defaults"], {"N": args.N, "loading": {"I": args.I}})
    if args.no_correlations:
        data["observables"] = [o for o in data["observables"] if o not in ("correlations", "force_distribution")]
    scene = Scene.from_dict(data)
    out = OUT / f"analysis_cost_I{args.I}{'_nocorr' if args.no_correlations else ''}"
    meta = run_scene(scene, out, force=True)
    t0 = time.process_time()
    res = analyse_rundir(out)
    res.write(out)
    cpu = time.process_time() - t0
    record("analysis_cost" + ("_no_correlations" if args.no_correlations else ""), {
        "target": "whole analysis of a run <= 10 % of the run's CPU time at default outputs",
        "scene": {"N": args.N, "I": args.I, "observables": data["observables"]},
        "run_cpu_seconds": meta["cpu_seconds"], "analysis_cpu_seconds": cpu,
        "ratio": cpu / meta["cpu_seconds"], "frames": res.summary["frames"]["read"],
        "bytes_read": res.summary["cost"]["bytes_read"],
    })


if __name__ == "__main__":
    main()
