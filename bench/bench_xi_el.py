"""xi_el: is the binary-collision reference's correlation length determined, and does it depend on dl?

For each run directory (a reference-state candidate, already run by ``shearcell run``), the
sampling stage's grain and contact dumps are read once with C(l) accumulated on fine shells
(dl = 0.05, l_max = 3); coarser shell widths (0.1, 0.25, 0.5) are the exact sums of adjacent
fine shells of the same frames. For each dl: xi with its error and verdict
(:func:`analysis.correlations.correlation_results`), shells used, first zero, and C with its
error and pair count in the shells below l = 1.5. Also the run's z_I, binary fraction, frames
and CPU seconds. Writes bench/results/xi_el.json.

    python bench/bench_xi_el.py --nu 0.3 0.5 0.7     # config/lois.yaml's reference 'lois-el' at
                                                     # these nu, run in bench/out/xi_el/, then measured
    python bench/bench_xi_el.py RUNDIR [RUNDIR ...]  # runs already made by 'shearcell run' + 'analyse'
"""
from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
from bench.common import record  # noqa: E402
from shearcell.analysis.correlations import ForceCorrelation, correlation_results  # noqa: E402
from shearcell.analysis.driver import analyse  # noqa: E402

FINE = 0.05
L_MAX = 3.0
WIDTHS = (0.05, 0.1, 0.25, 0.5)


def coarsen(fine: ForceCorrelation, dl: float) -> ForceCorrelation:
    k = int(round(dl / fine.dl))
    c = ForceCorrelation(l_max=fine.l_max, dl=dl)
    nb = len(c.edges) - 1
    for f in fine.frames:
        c.frames.append({"s": f["s"][: nb * k].reshape(nb, k).sum(1),
                         "cnt": f["cnt"][: nb * k].reshape(nb, k).sum(1), "V": f["V"]})
    return c


def candidates(nus) -> list[str]:
    """config/lois.yaml's reference scene at each nu, run and analysed under bench/out/xi_el/."""
    import yaml
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    from shearcell.sweep import expand_config
    repo = Path(__file__).resolve().parents[1]
    ref = expand_config(yaml.safe_load((repo / "config" / "lois.yaml").read_text()))["lois-el"]
    dirs = []
    for nu in nus:
        d = dict(ref.data)
        d["loading"] = {**d["loading"], "nu": float(nu)}
        d["name"] = f"lois-el-nu{nu}"
        rundir = repo / "bench" / "out" / "xi_el" / d["name"]
        run_scene(Scene.from_dict(d), rundir)
        analyse_rundir(rundir).write(rundir)
        dirs.append(str(rundir))
    return dirs


def main(argv):
    import argparse
    ap = argparse.ArgumentParser(description="xi_el of binary-collision reference candidates (see the docstring)")
    ap.add_argument("rundirs", nargs="*", help="run directories made by 'shearcell run' and 'shearcell analyse'")
    ap.add_argument("--nu", nargs="+", help="run config/lois.yaml's reference 'lois-el' at these nu first")
    args = ap.parse_args(argv)
    if not args.nu and not args.rundirs:
        ap.error("give run directories or --nu")
    out = {"fine_dl": FINE, "l_max": L_MAX, "runs": {}}
    for arg in (candidates(args.nu) if args.nu else args.rundirs):
        rundir = Path(arg)
        s = json.loads((rundir / "summary.json").read_text())
        meta = json.loads((rundir / "meta.json").read_text())
        fine = _fine_correlation(rundir, s, meta)
        o = s["observables"]
        row = {"nu": meta["scene"]["loading"]["nu"], "e": meta["scene"]["contact"]["e"], "N": meta["scene"]["N"],
               "frames": len(fine.frames), "run_cpu_seconds": meta.get("cpu_seconds"),
               "contacts_per_frame": float(np.mean([f["n"] for f in fine.frames])) if fine.frames else 0.0,
               "z_I": (o.get("z_I") or {}).get("value"), "binary_fraction": ((s.get("collisions") or {}).get("facts") or {}).get("binary_fraction"),
               "by_dl": {}}
        for dl in WIDTHS:
            c = coarsen(fine, dl) if dl != FINE else fine
            obs, info, curves = correlation_results(c)
            cc = curves["correlation"]
            near = cc["l"] < 1.5
            row["by_dl"][str(dl)] = {
                "xi": obs["xi"]["value"], "xi_se": obs["xi"]["se"], "status": info["xi_status"],
                "plateau": obs["xi"]["plateau"], "shells_used": info["shells_used"], "first_zero": info["first_zero"],
                "shells": [{"l": float(l), "C": float(C), "C_se": float(e), "pairs": int(p)}
                           for l, C, e, p in zip(cc["l"][near], cc["C"][near], cc["C_se"][near], cc["pairs"][near])]}
        out["runs"][rundir.name] = row
    record("xi_el", out)


def _fine_correlation(rundir: Path, s: dict, meta: dict) -> ForceCorrelation:
    """The sampling stage's C(l) on the fine shells, frame by frame (one read of the dumps)."""
    from shearcell.analysis import driver
    grabbed = {}
    real = driver.ForceCorrelation

    class Grab(real):
        def frame(self, points, F, box):
            super().frame(points, F, box)
            self.frames[-1]["n"] = len(points)
            grabbed["c"] = self

    driver.ForceCorrelation = Grab
    try:
        grains = rundir / "grains.bin" if (rundir / "grains.bin").exists() else rundir / "grains.txt"
        analyse(grains, rundir / "contacts.txt", correlation={"l_max": L_MAX, "dl": FINE},
                shear_rate=meta["scene"]["loading"]["gamma_dot"],
                window={"from_step": s["window"]["step_first"], "to_step": s["window"]["step_last"]})
    finally:
        driver.ForceCorrelation = real
    return grabbed["c"]


if __name__ == "__main__":
    main(sys.argv[1:])
