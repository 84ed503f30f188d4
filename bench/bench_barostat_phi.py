"""Does the every-N barostat's larger phi fluctuation matter for any observable's mean or error?

    python bench/bench_barostat_phi.py [--N 1000] [--I 0.1] [--seeds 1 2 3] [--sampling 12] [--workers 2]

bench/results/barostat.json found std(phi) 1.8x larger under control 'barostat' (fix pyy/barostat
acting every N steps) than under control 'nph' (fix nph/sphere every step), at the same <P_yy> and
std(P_yy). Here both controls run the same 2D scene over several seeds, and for mu, phi, P_yy, P,
tau and T over the steady window of each run (analysis/targets.py: the window and the blocked
errors the analysis takes) this records the mean, its blocked standard error, the standard
deviation of the lines and tau_int (strain). Per control: the mean over seeds with the error from
the seeds' scatter (std / sqrt(n_seeds)). The verdicts:

- mean: z = (barostat - nph) / sqrt(se_b^2 + se_n^2), once with the errors from the seeds' scatter
  (n_seeds - 1 degrees of freedom each: heavy-tailed for few seeds) and once from the runs' blocked
  errors (sqrt(sum se^2) / n_seeds); it matters when both |z| > 3;
- error: the ratio of the mean blocked standard errors (barostat / nph, equal sampled strain),
  with its uncertainty from the seeds' scatter of the errors; matters when it is more than 3 of its
  uncertainties from 1 (the error decides a run's length, and so its cost).
"""
from __future__ import annotations

import argparse
import itertools
import math
import os
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, clear_run_folder, record  # noqa: E402

NAMES = ("mu", "phi", "P_yy", "P", "tau", "T")
COLUMN = {"mu": "mu", "phi": "phi", "P_yy": "Pyy", "P": "P", "tau": "tau", "T": "T"}


def run_one(job) -> dict:
    N, I, seed, control, sampling = job
    from shearcell.analysis.stats import integrated_time
    from shearcell.analysis.targets import check_targets
    from shearcell.analysis.timeseries import read_timeseries
    from shearcell.deck import render
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    data = {"dimension": 2, "N": N, "seed": seed, "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
            "loading": {"protocol": "pressure", "I": I, "control": control},
            "strain": {"compression": 20, "preparation": 1, "transient": 1, "sampling": sampling},
            "output": {"timeseries_every": 0.01}, "observables": []}
    s = Scene.from_dict(data, f"{control}-s{seed}")
    out = OUT / "barostat_phi" / f"N{N}-I{I:g}-{control}-s{seed}"
    clear_run_folder(out)
    meta = run_scene(s, out)
    ts = read_timeseries(out / "timeseries.txt")
    c = check_targets(ts, 2.0, {k: 1.0 for k in NAMES}, 2)
    win = ts.window(c["window_start_strain"], math.inf)
    spacing = float(np.median(np.diff(win["strain"])))
    obs = {}
    for k in NAMES:
        r = c["observables"][k]
        x = win[COLUMN[k]]
        obs[k] = {"mean": r["value"], "se": r["se"], "plateau": r["plateau"], "std_lines": float(np.std(x, ddof=1)),
                  "tau_int_strain": integrated_time(x).tau * spacing}
    return {"control": control, "seed": seed, "barostat_every": render(s).params["barostat_every"] if control == "barostat" else 1,
            "cpu_seconds": meta["cpu_seconds"], "window_start_strain": c["window_start_strain"],
            "window_end_strain": c["strain"], "steady": c["steady"], "observables": obs}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--I", type=float, default=0.1)
    ap.add_argument("--seeds", type=int, nargs="+", default=[1, 2, 3])
    ap.add_argument("--sampling", type=float, default=12.0)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--recompute", action="store_true",
                    help="no runs: the verdicts again from the runs in bench/results/barostat_phi.json")
    args = ap.parse_args()
    if args.recompute:
        import json
        from common import RESULTS
        old = json.loads((RESULTS / "barostat_phi.json").read_text())
        runs, load, args.seeds = old["runs"], old["load_average"], old["seeds"]
        args.N, args.I, args.sampling = old["scene"]["N"], old["scene"]["I"], old["scene"]["strain"]["sampling"]
        measured_by = old["command"]
    else:
        load = {"before": list(os.getloadavg())}
        jobs = [(args.N, args.I, s, c, args.sampling) for s, c in itertools.product(args.seeds, ("barostat", "nph"))]
        with ProcessPoolExecutor(args.workers, initializer=os.nice, initargs=(10,)) as pool:
            runs = list(pool.map(run_one, jobs))
        load["after"] = list(os.getloadavg())
        measured_by = None
    n = len(args.seeds)
    per = {}
    for ctl in ("barostat", "nph"):
        rs = [r for r in runs if r["control"] == ctl]
        per[ctl] = {}
        for k in NAMES:
            m = np.array([r["observables"][k]["mean"] for r in rs])
            se = np.array([r["observables"][k]["se"] for r in rs])
            sd = np.array([r["observables"][k]["std_lines"] for r in rs])
            tau = np.array([r["observables"][k]["tau_int_strain"] for r in rs])
            per[ctl][k] = {"mean": float(m.mean()), "se_of_mean_from_seeds": float(m.std(ddof=1) / math.sqrt(n)),
                           "se_blocked_mean": float(se.mean()), "se_blocked_scatter": float(se.std(ddof=1) / math.sqrt(n)),
                           "se_of_mean_blocked": float(math.sqrt((se ** 2).sum()) / n),
                           "std_lines": float(sd.mean()), "std_lines_se": float(sd.std(ddof=1) / math.sqrt(n)),
                           "tau_int_strain": float(tau.mean()), "tau_int_strain_se": float(tau.std(ddof=1) / math.sqrt(n))}
    verdicts = {}
    for k in NAMES:
        b, q = per["barostat"][k], per["nph"][k]
        z = (b["mean"] - q["mean"]) / math.hypot(b["se_of_mean_from_seeds"], q["se_of_mean_from_seeds"])
        zb = (b["mean"] - q["mean"]) / math.hypot(b["se_of_mean_blocked"], q["se_of_mean_blocked"])
        ratio = b["se_blocked_mean"] / q["se_blocked_mean"]
        ratio_se = ratio * math.hypot(b["se_blocked_scatter"] / b["se_blocked_mean"], q["se_blocked_scatter"] / q["se_blocked_mean"])
        std_ratio = b["std_lines"] / q["std_lines"]
        std_ratio_se = std_ratio * math.hypot(b["std_lines_se"] / b["std_lines"], q["std_lines_se"] / q["std_lines"])
        verdicts[k] = {"mean_difference": b["mean"] - q["mean"], "mean_z": z, "mean_z_blocked": zb,
                       "mean_matters": bool(abs(z) > 3 and abs(zb) > 3),
                       "se_ratio_barostat_over_nph": ratio, "se_ratio_se": ratio_se,
                       "error_matters": bool(abs(ratio - 1) > 3 * ratio_se),
                       "std_ratio_barostat_over_nph": std_ratio, "std_ratio_se": std_ratio_se}
    cpu = {ctl: sum(r["cpu_seconds"] for r in runs if r["control"] == ctl) for ctl in ("barostat", "nph")}
    record("barostat_phi", {
        "scene": {"dimension": 2, "N": args.N, "I": args.I, "kappa": 1.0e4, "e": 0.5, "mu_p": 0.5,
                  "strain": {"preparation": 1, "transient": 1, "sampling": args.sampling}},
        "seeds": args.seeds, "load_average": load, **({"runs_measured_by": measured_by} if measured_by else {}), "runs": runs, "per_control": per, "verdicts": verdicts,
        "cpu_seconds": cpu, "matters_for": [k for k, v in verdicts.items() if v["mean_matters"] or v["error_matters"]],
    })


if __name__ == "__main__":
    main()
