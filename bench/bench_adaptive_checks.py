"""The CPU the target checks of adaptive runs cost, against the engine CPU of those runs.

    python bench/bench_adaptive_checks.py [FOLDER ...]

For every complete adaptive run folder (default: those bench_adaptive.py left in
bench/out/adaptive), each check recorded in meta.json is done again on the run's time series cut
at that check's step (shearcell/adaptive.py ``check``: the same function on the same lines), its
process CPU time measured, and its verdict compared with the recorded one (they must agree: the
check is a pure function of the lines). Also: which targets were still unmet at each run's
last check before its end, and why (no plateau, or an error above its target).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402

from shearcell import adaptive  # noqa: E402
from shearcell.deck import render  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def main() -> None:
    folders = [Path(a) for a in sys.argv[1:]] or sorted((OUT / "adaptive").glob("*-adaptive"))
    rows = []
    for d in folders:
        meta = json.loads((d / "meta.json").read_text())
        scene = Scene.from_file(d / "scene.yaml")
        p = render(scene).params
        cpu, same = [], []
        for c in meta["adaptive"]["checks"]:
            t0 = time.process_time()
            again = adaptive.check(d, scene, p, c["step"])
            cpu.append(time.process_time() - t0)
            same.append(again["met"] == c["met"] and all(
                again["observables"][k]["rel_se"] == r["rel_se"] for k, r in c["observables"].items()))
        # what held the run back at its last check before the end: each unmet target, and why
        checks = meta["adaptive"]["checks"]
        held = {}
        if len(checks) >= 2:
            for k, r in checks[-2]["observables"].items():
                if not r["met"]:
                    held[k] = "no plateau" if not r["plateau"] else "error above target"
        rows.append({"run": d.name, "held_back_by": held, "checks": len(cpu), "check_cpu_seconds": sum(cpu), "each": cpu,
                     "engine_cpu_seconds": meta["cpu_seconds"], "fraction_of_engine": sum(cpu) / meta["cpu_seconds"],
                     "verdicts_reproduced": all(same)})
    reasons: dict = {}
    for r in rows:
        for k, why in r["held_back_by"].items():
            reasons.setdefault(k, {}).setdefault(why, 0)
            reasons[k][why] += 1
    record("adaptive_checks", {"runs": rows, "held_back_by": reasons,
                               "check_cpu_seconds": sum(r["check_cpu_seconds"] for r in rows),
                               "engine_cpu_seconds": sum(r["engine_cpu_seconds"] for r in rows),
                               "all_reproduced": all(r["verdicts_reproduced"] for r in rows)})


if __name__ == "__main__":
    main()
