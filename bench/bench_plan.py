"""The cost model of `shearcell plan` against real runs, in one run.

    python bench/bench_plan.py

Runs scenes that the model was not calibrated on (another N, I, protocol and dimension) and
reports predicted / measured CPU seconds for each (target: within +-30 %).
"""
from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402

from shearcell.plan import plan_scene  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

BASE = {"seed": 5, "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "strain": {"compression": 10, "preparation": 0.5, "transient": 0.5, "sampling": 1.5}}
# the constants were fitted on the CALIBRATION scenes below (and the demo and control runs);
# the SCENES are other sizes, rates and packings, never used for fitting
SCENES = {
    "2D-N1200-I0.2-pressure-dumps": {"dimension": 2, "N": 1200, "loading": {"protocol": "pressure", "I": 0.2},
                                     "observables": ["rheology", "structure"]},
    "2D-N900-nu0.78-volume-bare": {"dimension": 2, "N": 900, "loading": {"protocol": "volume", "nu": 0.78, "gamma_dot": 0.15},
                                   "observables": []},
    "3D-N600-I0.05-pressure-dumps": {"dimension": 3, "N": 600, "loading": {"protocol": "pressure", "I": 0.05},
                                     "observables": ["rheology"],
                                     "strain": {"compression": 10, "preparation": 0.2, "transient": 0.1, "sampling": 0.3}},
}
CALIBRATION = {
    "2D-N600-I0.3-pressure-dumps": {"dimension": 2, "N": 600, "loading": {"protocol": "pressure", "I": 0.3},
                                    "observables": ["rheology", "decomposition", "accelerations"]},
    "2D-N1500-nu0.8-volume-bare": {"dimension": 2, "N": 1500, "loading": {"protocol": "volume", "nu": 0.8, "gamma_dot": 0.2},
                                   "observables": []},
    "3D-N500-I0.2-pressure-dumps": {"dimension": 3, "N": 500, "loading": {"protocol": "pressure", "I": 0.2},
                                    "observables": ["rheology"]},
    "3D-N1200-I0.1-pressure-bare": {"dimension": 3, "N": 1200, "loading": {"protocol": "pressure", "I": 0.1},
                                    "observables": [], "strain": {"compression": 10, "preparation": 0.3,
                                                                  "transient": 0.2, "sampling": 0.5}},
}


def main() -> None:
    rows = []
    for name, over in (CALIBRATION | SCENES).items():
        data = {**BASE, **over}
        scene = Scene.from_dict(data)
        meta = run_scene(scene, OUT / "plan" / name, force=True)
        p = plan_scene(scene)
        rows.append({"scene": name, "role": "check" if name in SCENES else "calibration", "steps": p.steps, "predicted_cpu_seconds": p.cpu_seconds,
                     "measured_cpu_seconds": meta["cpu_seconds"],
                     "ratio_predicted_over_measured": p.cpu_seconds / meta["cpu_seconds"]})
    worst = max(abs(r["ratio_predicted_over_measured"] - 1) for r in rows if r["role"] == "check")
    record("plan", {"target": "predicted CPU time within +-30 % of real runs", "runs": rows,
                    "worst_relative_error_on_checks": worst})


if __name__ == "__main__":
    main()
