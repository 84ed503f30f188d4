"""xi against the all-pairs integral, across the shell width and l_max; xi_g; the figures of the
"numbers a physicist can stake a paper on" checks, measured on runs this script makes.

Runs (bench/out/xi_all_pairs/, made afresh): the test suite's 3D (500 frictional spheres,
I = 0.1) and 2D (600 frictional disks, I = 0.3) Lees-Edwards runs, and a dense frictionless 2D
run at nu = 0.82. For each: xi +- se and status (analysis/correlations.py) at dl = 0.05, 0.1,
0.2, 0.25 and two l_max, the brute-force all-pairs value of the same definition at each dl
(tests/test_xi_all_pairs.py's plain-numpy integral), the equal-pair-count integral (no shell
width), xi_g +- se, xi_fit's status; and, on the 2D run, mu against the contacts-only mu_c and
the error-against-run-time end point against the summary's error. Writes
bench/results/xi_all_pairs.json.

    nice -n 10 python bench/bench_xi_all_pairs.py
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "tests"))
from bench.common import OUT, clear_run_folder, record  # noqa: E402
from conftest import scene_dict  # noqa: E402
from shearcell.analysis.driver import analyse, analyse_rundir  # noqa: E402
from shearcell.deck import render  # noqa: E402
from shearcell.run import run_deck  # noqa: E402
from shearcell.scene import Scene  # noqa: E402
from test_xi_all_pairs import DLS, all_pairs, brute_xi, equal_count_xi, frames_of, production  # noqa: E402

RUNS = {
    "3d_I0.1": dict(dimension=3, N=500, strain={"compression": 8, "preparation": 0.3, "transient": 0.1, "sampling": 0.6},
                    output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02}),
    "2d_I0.3": dict(N=600, loading={"protocol": "pressure", "I": 0.3},
                    strain={"compression": 10, "preparation": 0.5, "transient": 0.3, "sampling": 1.0},
                    output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02}),
    "2d_nu0.82": dict(N=500, contact={"kappa": 1e4, "e": 0.5, "mu_p": 0.0},
                      loading={"protocol": "volume", "nu": 0.82, "gamma_dot": 0.1},
                      strain={"compression": 5, "preparation": 0.5, "transient": 0.2, "sampling": 1.0},
                      output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02}),
}
L_MAX = {"3d_I0.1": (2.0, 3.0), "2d_I0.3": (3.0, 5.0), "2d_nu0.82": (3.0, 5.0)}


def _obs(o: dict) -> dict:
    return {k: o.get(k) for k in ("value", "se", "status", "reason")}


def main() -> None:
    out = {}
    base = OUT / "xi_all_pairs"
    for name, over in RUNS.items():
        folder = base / name
        clear_run_folder(folder)
        folder.mkdir(parents=True)
        s = Scene.from_dict(scene_dict(observables=["rheology", "correlations"],
                                       correlation={"l_max": 3.0, "dl": 0.1, "sectors": 0}, **over))
        meta = run_deck(render(s), s, folder)
        frames = frames_of(folder)
        lo, hi = L_MAX[name]
        dist, prod = all_pairs(frames, hi)
        rec = {"frames": len(frames), "contact_points_per_frame": float(np.mean([len(f["F"]) for f in frames])),
               "run_cpu_seconds": meta.get("cpu_seconds"), "by_dl": {}}
        ec = equal_count_xi(dist, prod, 4000) if (prod < 0).any() else None
        rec["equal_count_4000_pairs"] = ec
        for dl in DLS:
            row = {"brute_force": brute_xi(dist, prod, dl)}
            for l_max in (lo, hi):
                obs, info, _ = production(frames, l_max, dl)
                row[f"l_max_{l_max:g}"] = {"xi": _obs(obs["xi"]), "xi_fit": _obs(obs["xi_fit"]),
                                           "xi_g": _obs(obs["xi_g"]), "first_zero": info["first_zero"],
                                           "shells_used": info["shells_used"]}
            rec["by_dl"][f"{dl:g}"] = row
        if name == "2d_I0.3":
            full = analyse_rundir(folder)
            o, ev = full.summary["observables"], full.curves["error_vs_strain"]
            rec["error_vs_time_end"] = {k: {"curve": float(ev[k + "_se"][-1]), "summary": o[k]["se"],
                                            "finite_prefixes": int(np.isfinite(ev[k + "_se"]).sum())}
                                        for k in ("mu", "P_yy", "phi", "Z", "xi") if k + "_se" in ev}
            only = analyse(None, folder / "contacts.txt")
            rec["mu_with_kinetic"] = _obs(full.summary["observables"]["mu"])
            rec["mu_c_contacts_only"] = _obs(only.summary["observables"]["mu_c"])
        out[name] = rec
    record("xi_all_pairs", {"runs": out, "n_min": 800})


if __name__ == "__main__":
    main()
