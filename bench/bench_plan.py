"""The cost model of `shearcell plan`: fitted on some real runs, checked on others, in one run.

    python bench/bench_plan.py [--reuse]

Runs each scene below through ``shearcell run`` (``--reuse``: complete runs in bench/out/plan are
read again, not re-run; about 4 minutes without) and reads LAMMPS's loop time and sections of
its compression and of its shear stage (us per atom-step), times the loop's "% CPU use" (CPU,
not wall, time). From the FIT scenes it fits the constants of ``shearcell/plan.py`` section by
section (recorded under ``fitted``): the floor = (Modify + Comm + Other + Output) per atom-step
of the fixed-volume scenes; each controller's addition to it (pressure scenes); the pair term
a phi' + b min(4, e^((phi - phi_ref)/w)) and the cost per neighbour build c + e phi' by
non-negative least squares on relative residuals; the builds per step against the model's
streaming rate r; the compression costs. The N exponents come from bench_scale.py (these runs
are all near N = 1000). The constants in plan.py are these, copied by hand. Then it compares the plan's predicted CPU seconds
(plan.py as it is) with each run's measured CPU seconds (whole engine process: start-up, data file,
checkpoints included) for every scene (target: within +-30 % on the CHECK scenes, which no fit
uses: other N, I, packing fractions, e and dimension, dilute ones among them).
"""
from __future__ import annotations

import argparse
import re
import sys
from pathlib import Path

import numpy as np
from scipy.optimize import nnls

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402
from shearcell.analysis import lammps_log  # noqa: E402

from shearcell import plan as model  # noqa: E402
from shearcell.deck import deck_parameters  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

BASE = {"seed": 5, "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "strain": {"compression": 10, "preparation": 0.3, "transient": 0.2, "sampling": 0.8}}
ELASTIC = {"kappa": 1.0e4, "e": 0.99, "mu_p": 0.5}


def _vol(D, N, nu, gdot=0.1, contact=None, obs=()):
    s = {"dimension": D, "N": N, "loading": {"protocol": "volume", "nu": nu, "gamma_dot": gdot},
         "observables": list(obs)}
    if contact:
        s["contact"] = contact
    return s


def _pres(D, N, I, obs=("rheology",), control=None):
    loading = {"protocol": "pressure", "I": I, **({"control": control} if control else {})}
    return {"dimension": D, "N": N, "loading": loading, "observables": list(obs)}


FIT = {
    "2D-N1000-nu0.1-volume": _vol(2, 1000, 0.1, contact=ELASTIC),
    "2D-N1000-nu0.4-volume": _vol(2, 1000, 0.4),
    "2D-N1500-nu0.8-volume": _vol(2, 1500, 0.8, gdot=0.2),
    "2D-N600-I0.3-pressure": _pres(2, 600, 0.3, obs=("rheology", "decomposition", "accelerations")),
    "2D-N1000-I0.05-pressure": _pres(2, 1000, 0.05),
    "2D-N1000-I0.05-nph": _pres(2, 1000, 0.05, control="nph"),
    "2D-N1000-I0.05-rate": _pres(2, 1000, 0.05, control="rate"),
    "3D-N800-nu0.1-volume": _vol(3, 800, 0.1, contact=ELASTIC),
    "3D-N800-nu0.6-volume": _vol(3, 800, 0.6),
    "3D-N500-I0.2-pressure": _pres(3, 500, 0.2),
}
CHECK = {
    "2D-N2000-nu0.3-volume-elastic (paper-el)": _vol(2, 2000, 0.3, contact=ELASTIC),
    "2D-N900-nu0.78-volume": _vol(2, 900, 0.78, gdot=0.15),
    "2D-N700-nu0.6-volume": _vol(2, 700, 0.6, gdot=0.05),
    "2D-N1200-I0.2-pressure-dumps": _pres(2, 1200, 0.2, obs=("rheology", "structure")),
    "2D-N800-I0.2-rate": _pres(2, 800, 0.2, control="rate"),
    "3D-N600-nu0.3-volume-elastic": _vol(3, 600, 0.3, contact=ELASTIC),
    "3D-N600-I0.05-pressure-dumps": _pres(3, 600, 0.05),
}


def loops(log: str) -> list[tuple[float, int, int]]:
    return [(lp.seconds, lp.steps, lp.atoms) for lp in lammps_log.loops(log)]


def measure(name: str, scene: Scene, reuse: bool) -> dict:
    d = OUT / "plan" / re.sub(r"[^\w.-]", "_", name)
    meta = run_scene(scene, d, force=not reuse)
    p = deck_parameters(scene)
    log = (d / "log.lammps").read_text()
    # CPU time, not wall: on a shared machine a run may get 50 % of a core (LAMMPS's "% CPU use"
    # after each loop); the plan prices CPU seconds
    parsed = lammps_log.loops(log)
    use = [x.cpu_share if x.cpu_share is not None else 1.0 for x in parsed]
    lp = [(x.cpu_seconds, x.steps, x.atoms) for x in parsed]
    comp = next(x for x in lp if x[1] == p["steps_compress"])
    t, steps, atoms = lp[-1]
    sec = {k: parsed[-1].section(k) for k in parsed[-1].sections}
    per = 1e6 * use[-1] / (steps * atoms)
    return {"cpu_seconds": meta["cpu_seconds"],
            "c_comp": 1e6 * comp[0] / (comp[1] * comp[2]), "c_shear": t * per,
            "floor": (sec["Modify"] + sec["Comm"] + sec["Other"] + sec.get("Output", 0.0)) * per,
            "pair": sec["Pair"] * per, "neigh": sec["Neigh"] * per,
            "builds_per_step": int(re.findall(r"Neighbor list builds = (\d+)", log)[-1]) / steps}


def fit(rows: dict[str, dict], scenes: dict[str, Scene]) -> dict:
    """Section by section, per dimension (see the module docstring); sizes near 1000 (no N factor)."""
    out = {}
    for D in (2, 3):
        names = [n for n in rows if scenes[n].dimension == D]
        vol = [n for n in names if scenes[n].protocol == "volume"]
        t = {n: model.terms(scenes[n]) for n in names}
        r = {n: model.streaming_rate(scenes[n]) for n in names}
        floor = float(np.mean([rows[n]["floor"] for n in vol]))
        control = {}
        for ctl in ("barostat", "nph", "rate"):
            ps = [n for n in names if scenes[n].protocol == "pressure"
                  and scenes[n].data["loading"].get("control", "barostat") == ctl]
            if ps:
                control[ctl] = float(np.mean([rows[n]["floor"] for n in ps])) - floor
        # pair = a phi' + b e^((phi - phi_ref)/w); per build = c + e phi' (least squares, no
        # negative cost: relative residuals, so that dilute scenes weigh as much as dense ones)
        pair = np.array([rows[n]["pair"] for n in names])
        A = np.array([[t[n][0], t[n][1]] for n in names]) / pair[:, None]
        a, b = nnls(A, np.ones(len(names)))[0]
        per_build = np.array([rows[n]["neigh"] / rows[n]["builds_per_step"] for n in names])
        B = np.array([[1.0, t[n][2]] for n in names]) / per_build[:, None]
        c, e = nnls(B, np.ones(len(names)))[0]
        out[D] = {
            "C_FLOOR": floor, "C_CONTROL": control, "C_PAIR_NB": float(a), "C_PAIR_CONTACTS": float(b),
            "C_NEIGH0": float(c), "C_NEIGH1": float(e),
            "BUILDS_PER_R": float(np.mean([rows[n]["builds_per_step"] / r[n] for n in names])),
            "C_COMPRESS_VOLUME": float(np.mean([rows[n]["c_comp"] for n in vol])),
            "C_COMPRESS_PRESSURE": float(np.mean([rows[n]["c_comp"] for n in names if scenes[n].protocol == "pressure"])),
        }
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--reuse", action="store_true", help="read complete runs in bench/out/plan again")
    args = ap.parse_args()
    scenes = {n: Scene.from_dict({**BASE, **s}) for n, s in (FIT | CHECK).items()}
    rows = {n: measure(n, sc, args.reuse) for n, sc in scenes.items()}
    fitted = fit({n: rows[n] for n in FIT}, scenes)
    table = []
    for n, sc in scenes.items():
        p = model.plan_scene(sc)
        table.append({"scene": n, "role": "fit" if n in FIT else "check", "N": sc.N, "steps": p.steps,
                      "measured_us_per_atom_step_shear": rows[n]["c_shear"],
                      "predicted_us_per_atom_step_shear": model.shear_cost(sc),
                      "measured_us_per_atom_step_compression": rows[n]["c_comp"],
                      "predicted_us_per_atom_step_compression": model.compress_cost(sc),
                      "measured_builds_per_step": rows[n]["builds_per_step"],
                      "predicted_builds_per_step": model.BUILDS_PER_R[sc.dimension] * model.streaming_rate(sc),
                      "predicted_cpu_seconds": p.cpu_seconds, "measured_cpu_seconds": rows[n]["cpu_seconds"],
                      "ratio_predicted_over_measured": p.cpu_seconds / rows[n]["cpu_seconds"]})
    checks = [r for r in table if r["role"] == "check"]
    worst = max(abs(r["ratio_predicted_over_measured"] - 1) for r in checks)
    record("plan", {"target": "predicted CPU time within +-30 % of real runs (CHECK scenes, not fitted)",
                    "fitted": fitted, "runs": table, "worst_relative_error_on_checks": worst,
                    "worst_relative_error_on_all": max(abs(r["ratio_predicted_over_measured"] - 1) for r in table)})


if __name__ == "__main__":
    main()
