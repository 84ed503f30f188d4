"""Does a resume bias a run? One scene at several seeds, each run uninterrupted and resumed (stopped
by SIGTERM after its first checkpoint inside the shear, then run again), analysed whole.

    python bench/bench_resume_statistics.py [--seeds 1,2,3,4,5,6] [--sampling 5] [--label after]

For mu, phi and Z: the paired differences resumed - uninterrupted, their mean in units of the
standard error from their scatter (Student's t, len(seeds) - 1 degrees of freedom), the chi^2 of
the differences against the runs' reported errors, and the scatter of the uninterrupted runs
against their reported errors (is the error itself right?). Written to
bench/results/resume_statistics_<label>.json with the command. Runs are kept in
bench/out/resume/<label>/ and reused."""
from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np
from scipy.stats import chi2, t as student_t

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))
from common import OUT, record  # noqa: E402
from test_lifecycle import LIFE, stop_in_shear_and_resume  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

KEYS = ("mu", "phi", "Z")


def runs(seeds, sampling: float, folder: Path) -> list[dict]:
    rows = []
    for seed in seeds:
        scene = dict(LIFE, seed=seed, strain=dict(LIFE["strain"], sampling=sampling),
                     observables=["rheology", "structure"])
        u = folder / f"u{seed}-{sampling}"
        if not (u / "meta.json").exists():
            run_scene(Scene.from_dict(scene), u)
        r = folder / f"r{seed}-{sampling}"
        r.mkdir(parents=True, exist_ok=True)
        if not (r / "run" / "meta.json").exists():
            stop_in_shear_and_resume(scene, r)
        a = analyse_rundir(u).summary["observables"]
        b = analyse_rundir(r / "run").summary["observables"]
        rows.append({"seed": seed, **{f"{k}_{w}": {"value": o[k]["value"], "se": o[k]["se"],
                                                    "plateau": o[k].get("plateau")}
                                      for k in KEYS for w, o in (("uninterrupted", a), ("resumed", b))}})
        print(seed, {k: round(b[k]["value"] - a[k]["value"], 5) for k in KEYS}, flush=True)
    return rows


def verdicts(rows: list[dict]) -> dict:
    out = {}
    n = len(rows)
    for k in KEYS:
        u = np.array([r[f"{k}_uninterrupted"]["value"] for r in rows])
        v = np.array([r[f"{k}_resumed"]["value"] for r in rows])
        su = np.array([r[f"{k}_uninterrupted"]["se"] for r in rows])
        sv = np.array([r[f"{k}_resumed"]["se"] for r in rows])
        d = v - u
        se_mean = float(d.std(ddof=1) / math.sqrt(n))
        t = float(d.mean() / se_mean)
        c2 = float(np.sum(d ** 2 / (su ** 2 + sv ** 2)))
        spread = float(u.std(ddof=1))
        c2_u = float(np.sum((u - u.mean()) ** 2 / su ** 2))
        out[k] = {
            "mean_difference": float(d.mean()), "se_of_mean_difference": se_mean, "t": t,
            "p_two_sided": float(2 * student_t.sf(abs(t), n - 1)),
            "chi2_differences": c2, "dof": n, "p_chi2_differences": float(chi2.sf(c2, n)),
            "spread_uninterrupted": spread, "rms_reported_se_uninterrupted": float(np.sqrt(np.mean(su ** 2))),
            "chi2_uninterrupted": c2_u, "p_chi2_uninterrupted": float(chi2.sf(c2_u, n - 1)),
            "plateaus": int(sum(bool(r[f"{k}_{w}"]["plateau"]) for r in rows for w in ("uninterrupted", "resumed"))),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="1,2,3,4,5,6")
    ap.add_argument("--sampling", type=float, default=5.0)
    ap.add_argument("--label", default="after")
    args = ap.parse_args()
    seeds = [int(s) for s in args.seeds.split(",")]
    rows = runs(seeds, args.sampling, OUT / "resume" / args.label)
    v = verdicts(rows)
    for k, x in v.items():
        print(k, {a: round(b, 4) if isinstance(b, float) else b for a, b in x.items()})
    record(f"resume_statistics_{args.label}", {"scene": "tests/test_lifecycle.py LIFE", "sampling_strain": args.sampling,
                                               "seeds": seeds, "runs": rows, "verdicts": v})


if __name__ == "__main__":
    main()
