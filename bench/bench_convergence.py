"""Convergence of the defaults: mu, phi, Z, C, f and A at one I against dt/t_c and kappa.

Each case is a real run analysed like any other (``analyse_rundir``), with its blocked standard
errors. The reference of the dt axis is its smallest step (the dt -> 0 limit, within its error);
the systematic error of the default step (dt = t_c/50) is the difference from it, with the
combined standard error. The kappa axis is reported against the stiffest kappa the same way.

    python bench/bench_convergence.py [--config config/stability.yaml]

Writes bench/results/convergence.json (and results/stability/convergence.csv with --table).
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, clear_run_folder, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene, load_yaml  # noqa: E402
from shearcell.sweep import deep_merge  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
KEYS = ("mu", "phi", "Z", "C", "f", "A")




def one(scene: Scene, outdir: Path) -> dict:
    clear_run_folder(outdir)
    t0 = time.monotonic()
    meta = run_scene(scene, outdir)
    s = analyse_rundir(outdir).summary
    row = {"cpu_seconds": meta["cpu_seconds"], "wall_seconds": time.monotonic() - t0,
           "steady_verdict": s["steady_state"]["verdict"],
           "sampled_strain": s["window"]["sampled_strain"] if "window" in s else None}
    for k in KEYS:
        o = s["observables"].get(k, {})
        row[k], row[k + "_se"] = o.get("value"), o.get("se")
    return row


def against(rows: list[dict], ref: dict) -> None:
    for r in rows:
        for k in KEYS:
            if r[k] is None or ref[k] is None:
                continue
            r[k + "_minus_ref"] = r[k] - ref[k]
            r[k + "_minus_ref_se"] = math.hypot(r[k + "_se"] or 0.0, ref[k + "_se"] or 0.0)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(REPO / "config" / "stability.yaml"))
    ap.add_argument("--out", default=str(OUT / "convergence"))
    args = ap.parse_args()
    c = load_yaml(args.config)["convergence"]
    out = Path(args.out)
    dt_rows, kappa_rows = [], []
    for x in c["dt_over_tc"]:
        r = one(Scene.from_dict(deep_merge(c["scene"], {"timestep": {"dt_over_tc": x}})), out / f"dt{x:g}")
        dt_rows.append({"dt_over_tc": x, **r})
        print(dt_rows[-1], flush=True)
    for kappa in c["kappa"]:
        r = one(Scene.from_dict(deep_merge(c["scene"], {"contact": {"kappa": kappa}})), out / f"kappa{kappa:g}")
        kappa_rows.append({"kappa": kappa, **r})
        print(kappa_rows[-1], flush=True)
    against(dt_rows, min(dt_rows, key=lambda r: r["dt_over_tc"]))
    against(kappa_rows, max(kappa_rows, key=lambda r: r["kappa"]))
    default = next(r for r in dt_rows if r["dt_over_tc"] == 0.02)
    statement = {k: (f"at dt = t_c/50, {k} = {default[k]:.4g} ± {default[k + '_se']:.2g} (statistical) is "
                     f"{default[k + '_minus_ref']:+.2g} ± {default[k + '_minus_ref_se']:.2g} from its value at the "
                     f"smallest step dt = t_c/{1 / min(c['dt_over_tc']):.0f} (systematic)")
                 for k in KEYS if default.get(k + "_minus_ref") is not None}
    record("convergence", {"scene": c["scene"], "dt_axis": dt_rows, "kappa_axis": kappa_rows,
                           "systematic_error_of_the_default_step": statement})
    return 0


if __name__ == "__main__":
    sys.exit(main())
