"""Cross-validation of the walls geometry: the same walls scene in LAMMPS and LIGGGHTS, LAMMPS walls
against LAMMPS Lees-Edwards at the core's inertial number, and each engine's cost per atom-step.

    python bench/bench_walls.py [--N 1000] [--sampling 10] [--quick]

Runs (2D, kappa = 1e4, e = 0.5, mu_p = 0.5, tangential dashpot off, nominal I = 0.1 at the wall speed U = gamma_dot h0):
1. walls, LAMMPS, disk inertia; 2. walls, LIGGGHTS (disk inertia: its only 2D choice, measured in
tests/test_liggghts.py); 3. walls, LAMMPS, sphere inertia (what inertia changes); 4. Lees-Edwards,
LAMMPS, disk inertia, at I = the core I measured in run 1. Observables of the walls runs in the
core (analysis/walls.py), of the Lees-Edwards run in the whole box (analysis/driver.py).
Cost (shearcell.analysis.tables.engine_cost): sum of the engine's own "Loop time" lines over the whole
run (all stages, dumps included; wall clock) and the run's CPU seconds, each divided by the sum of
steps x atoms (wall grains included). Results: bench/results/walls.json.
"""
from __future__ import annotations

import argparse
import copy
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import OUT, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.analysis.tables import engine_cost  # noqa: E402
from shearcell.analysis.walls import analyse_walls  # noqa: E402
from shearcell.report import agreement  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

KEYS = ("mu", "phi", "Z", "C", "I", "P_yy")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--sampling", type=float, default=10.0)
    ap.add_argument("--quick", action="store_true", help="N = 300, sampling 2 (a smoke run)")
    args = ap.parse_args()
    if args.quick:
        args.N, args.sampling = 300, 2.0
    # the same core in every walls run (named: an automatic core follows each run's own phi noise)
    base = {"dimension": 2, "N": args.N, "seed": 21, "geometry": "walls", "walls": {"core_margin": 4.0},
            # tangential dashpot off: the one frictional law both engines give alike (docs/contact-laws.md)
            "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
            "loading": {"protocol": "pressure", "I": 0.1},
            "strain": {"compression": 30, "preparation": 1, "transient": 1, "sampling": args.sampling},
            "output": {"timeseries_every": 0.02, "grains_every": 0.1, "contacts_every": 0.1},
            "observables": ["rheology"]}
    variants = {"lammps_disk": {"engine": "lammps", "walls": {"inertia": "disk"}},
                "liggghts_disk": {"engine": "liggghts", "walls": {"inertia": "disk"}},
                "lammps_sphere": {"engine": "lammps", "walls": {"inertia": "sphere"}}}
    runs = {}
    for name, over in variants.items():
        data = copy.deepcopy(base)
        data["walls"] = {**data["walls"], **over.pop("walls")}
        data.update(over)
        folder = OUT / "walls" / name
        meta = run_scene(Scene.from_dict(data, name), folder, force=True)
        res = analyse_walls(folder)
        res.pop("profiles")
        runs[name] = {"scene": data, "core": {k: res[k] for k in KEYS if k in res},
                      "core_margin": res["core_margin"], "core_bins": res["core_bins"], "gap": res["gap"],
                      "engine_version": meta["engine_version"], "inertia": meta["inertia"],
                      "cpu_seconds": meta["cpu_seconds"],
                      "cost": engine_cost(folder)}
    # Lees-Edwards at the core's I of the LAMMPS walls run
    I_core = runs["lammps_disk"]["core"]["I"]["value"]
    le = {k: v for k, v in base.items() if k not in ("geometry", "walls")}
    le = copy.deepcopy(le)
    le["N"] = args.N
    le["loading"] = {"protocol": "pressure", "I": float(f"{I_core:.4g}")}
    le["strain"] = {"compression": 20, "preparation": 1, "transient": 1, "sampling": args.sampling}
    folder = OUT / "walls" / "lammps_lees_edwards"
    meta = run_scene(Scene.from_dict(le, "lees-edwards"), folder, force=True)
    summ = analyse_rundir(folder).summary
    obs = summ["observables"]
    le_core = {k: {"value": obs[k]["value"], "se": obs[k]["se"]} for k in ("mu", "phi", "Z", "C", "P_yy") if k in obs}
    le_core["I"] = {"value": le["loading"]["I"], "se": 0.0}
    runs["lammps_lees_edwards"] = {"scene": le, "core": le_core, "engine_version": meta["engine_version"],
                                   "inertia": "disk", "cpu_seconds": meta["cpu_seconds"],
                                   "cost": engine_cost(folder)}
    doc = {
        "runs": runs,
        "agreement": {
            "lammps_vs_liggghts_same_inertia": agreement(runs["lammps_disk"]["core"], runs["liggghts_disk"]["core"]),
            "lammps_disk_vs_sphere_inertia": agreement(runs["lammps_disk"]["core"], runs["lammps_sphere"]["core"]),
            "lammps_walls_core_vs_lees_edwards": agreement(runs["lammps_disk"]["core"],
                                                           runs["lammps_lees_edwards"]["core"]),
        },
        # loop (wall-clock) time grows with the load of the shared machine; CPU time does not
        "cost_ratio_liggghts_over_lammps": (runs["liggghts_disk"]["cost"]["us_per_atom_step"]
                                            / runs["lammps_disk"]["cost"]["us_per_atom_step"]),
        "cpu_cost_ratio_liggghts_over_lammps": (runs["liggghts_disk"]["cost"]["cpu_us_per_atom_step"]
                                                / runs["lammps_disk"]["cost"]["cpu_us_per_atom_step"]),
        "notes": "inertia: both engines' walls runs use disk inertia (LIGGGHTS 3.8's only 2D choice); the "
                 "sphere-inertia LAMMPS run shows what the choice changes. Core observables exclude the wall "
                 "layers (a named core: 4 d from each wall surface); the Lees-Edwards run is imposed at the "
                 "LAMMPS walls core's measured I.",
    }
    record("walls", doc)
    from common import RESULTS
    from shearcell.report import engines_section
    page = ("<!doctype html><html><head><meta charset='utf-8'><title>walls</title></head><body>"
            f"{engines_section(doc)}</body></html>")
    (RESULTS / "walls.html").write_text(page)


if __name__ == "__main__":
    main()
