"""YADE against LAMMPS in the Lees-Edwards geometry at controlled P_yy (3D, equal grains: the only
grains whose contact law YADE gives exactly, docs/contact-laws.md).

    python bench/bench_yade.py [--N 200] [--sampling 6] [--I 0.1] [--e 1] [--seed 5] [--table]

YADE refuses e < 1 in this geometry (shearcell/yade.py: its spring-dashpot law's Lees-Edwards
sign); --force-viscel runs such a scene anyway, to measure what that law gives.

LAMMPS: the scene run by shearcell (fix pyy/barostat on P_yy, analysis/driver.py via the run
folder). YADE: decks/yade/shear.py.j2 rendered from the same scene's deck parameters and the same
initial packing (grains.json), run by ``yade -n -x``, its dumps (the project's text format)
analysed by the same analyse() with the imposed rate (shearcell/yade.py). The two pressure
controls differ: YADE's PeriTriaxController is a stiffness servo on the contact stress only.
Results: bench/results/yade_N<N>-I<I>-e<e>.json (observables with errors, agreement in combined
standard errors, cost per atom-step of each engine from its CPU time); the YADE table of
docs/contact-laws.md is rewritten from every such file.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from common import OUT, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.report import agreement  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402
from shearcell.yade import analyse_yade, run_yade  # noqa: E402

KEYS = ("mu", "phi", "P_yy", "Z", "C", "beta", "f", "A", "T")


def yade_observables(scene: Scene, folder: Path, force: bool = False) -> dict:
    info = run_yade(scene, folder, force=force)
    obs = analyse_yade(folder, info).summary["observables"]
    return {"observables": {k: {"mean": obs[k]["value"], "se": obs[k]["se"]} for k in KEYS if k in obs},
            "plateau": {k: obs[k].get("plateau") for k in KEYS if k in obs},
            "cpu_seconds": info["cpu_seconds"],
            "us_per_atom_step": 1e6 * info["cpu_seconds"] / (info["steps"] * info["atoms"]),
            "version": info["version"]}


def run_lammps(scene: Scene, folder: Path) -> dict:
    meta = run_scene(scene, folder, force=True)
    summ = analyse_rundir(folder).summary
    obs = summ["observables"]
    steps = meta["derived"]["step_end"] if "step_end" in meta["derived"] else None
    return {"observables": {k: {"mean": obs[k]["value"], "se": obs[k]["se"]} for k in KEYS if k in obs},
            "plateau": {k: obs[k].get("plateau") for k in KEYS if k in obs},
            "cpu_seconds": meta["cpu_seconds"],
            "us_per_atom_step": 1e6 * meta["cpu_seconds"] / (steps * scene.N) if steps else None,
            "version": meta["engine_version"]}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=200)
    ap.add_argument("--sampling", type=float, default=6.0)
    ap.add_argument("--I", type=float, default=0.1)
    ap.add_argument("--e", type=float, default=1.0)
    ap.add_argument("--seed", type=int, default=5, help="the initial packing's seed (another realisation)")
    ap.add_argument("--only", choices=["yade", "lammps"], default=None)
    ap.add_argument("--table", action="store_true", help="only rewrite the docs table from the results")
    ap.add_argument("--force-viscel", action="store_true", help="run a scene with e < 1 despite the refusal")
    args = ap.parse_args()
    if args.table:
        write_table()
        return
    data = {"dimension": 3, "N": args.N, "seed": args.seed, "polydispersity": {"width": 0.0},
            "contact": {"kappa": 1.0e4, "e": args.e, "mu_p": 0.5, "gammat_over_gamman": 0.0},
            "loading": {"protocol": "pressure", "I": args.I},
            "strain": {"compression": 20, "preparation": 1, "transient": 1, "sampling": args.sampling},
            "output": {"timeseries_every": 0.01, "grains_every": 0.1, "contacts_every": 0.1},
            "observables": ["rheology", "structure", "decomposition", "accelerations"]}
    scene = Scene.from_dict(data, "yade-vs-lammps")
    tag = (f"N{args.N}-I{args.I:g}-e{args.e:g}" + (f"-s{args.sampling:g}" if args.sampling != 6.0 else "")
           + (f"-seed{args.seed}" if args.seed != 5 else ""))
    runs = {}
    if args.only != "lammps":
        runs["yade"] = yade_observables(scene, OUT / "yade" / f"yade-{tag}", args.force_viscel)
    if args.only != "yade":
        runs["lammps"] = run_lammps(scene, OUT / "yade" / f"lammps-{tag}")
    doc = {"scene": data, "runs": runs}
    if len(runs) == 2:
        values = {e: {k: {"value": v["mean"], "se": v["se"]} for k, v in runs[e]["observables"].items()}
                  for e in runs}
        doc["agreement"] = agreement(values["lammps"], values["yade"], KEYS)
        doc["cost_ratio_yade_over_lammps"] = runs["yade"]["us_per_atom_step"] / runs["lammps"]["us_per_atom_step"]
    record(f"yade_{tag}", doc)
    write_table()


DOC = HERE.parent / "docs" / "contact-laws.md"
BEGIN, END = "<!-- yade table: generated by bench/bench_yade.py -->", "<!-- end of yade table -->"


def table_text() -> str:
    """The YADE table block of docs/contact-laws.md, from every bench/results/yade_*.json."""
    from common import RESULTS
    out = ["| scene (3D, equal grains) | quantity | LAMMPS | YADE | difference / combined SE | plateau (LAMMPS, YADE) |",
           "|---|---|---|---|---|---|"]
    cost = ["", "| scene | LAMMPS µs/atom-step | YADE µs/atom-step | YADE / LAMMPS |", "|---|---|---|---|"]
    for path in sorted(RESULTS.glob("yade_*.json")):
        doc = json.loads(path.read_text())
        if "agreement" not in doc:
            continue
        sc = doc["scene"]
        name = (f"N = {sc['N']}, I = {sc['loading']['I']:g}, e = {sc['contact']['e']:g}, "
                f"{sc['strain']['sampling']:g} strain, seed {sc['seed']}")
        if sc["contact"]["e"] < 1:
            name += " (ViscElPhys: refused)"
        la, ya = doc["runs"]["lammps"], doc["runs"]["yade"]
        for k, a in doc["agreement"].items():
            out.append(f"| {name} | {k} | {la['observables'][k]['mean']:.4g} ± {la['observables'][k]['se']:.2g} | "
                       f"{ya['observables'][k]['mean']:.4g} ± {ya['observables'][k]['se']:.2g} | "
                       f"{a['sigmas']:.2f}{'' if a['within_3_se'] else ' (differ)'} | "
                       f"{la['plateau'].get(k)}, {ya['plateau'].get(k)} |")
        cost.append(f"| {name} | {la['us_per_atom_step']:.3g} | {ya['us_per_atom_step']:.3g} | "
                    f"{doc['cost_ratio_yade_over_lammps']:.3g} |")
    # the family of differences of the laws both engines give exactly (the refused law left out)
    family = [(a["sigmas"], k, doc["scene"]) for path in sorted(RESULTS.glob("yade_*.json"))
              for doc in [json.loads(path.read_text())] if "agreement" in doc and doc["scene"]["contact"]["e"] == 1
              for k, a in doc["agreement"].items()]
    if family:
        worst = max(family, key=lambda f: f[0])
        out += ["", f"Of the {len(family)} differences above (e = 1), {sum(s <= 3 for s, _, _ in family)} are within "
                f"3 combined SE; the largest is {worst[0]:.2f} ({worst[1]}, I = {worst[2]['loading']['I']:g}, "
                f"seed {worst[2]['seed']}). Were they independent normal differences, {len(family) * 0.0027:.2g} "
                "would be expected beyond 3 SE; they are not independent (beta, f and A share the contacts, "
                "mu and P_yy the stress)."]
    out += realisations()
    return "\n" + "\n".join(out + cost) + "\n"


def write_table() -> None:
    """Rewrite the YADE table of docs/contact-laws.md from every bench/results/yade_*.json."""
    text = DOC.read_text()
    i, j = text.index(BEGIN) + len(BEGIN), text.index(END)
    tmp = DOC.with_suffix(".tmp")
    tmp.write_text(text[:i] + table_text() + text[j:])
    tmp.replace(DOC)


def realisations() -> list[str]:
    """Rows for the scenes run from two or more seeds: the difference between two realisations in
    one engine, in their combined SE (what the errors of one run are worth)."""
    from common import RESULTS
    groups: dict[str, list[dict]] = {}
    for path in sorted(RESULTS.glob("yade_*.json")):
        doc = json.loads(path.read_text())
        if "agreement" in doc:
            sc = {k: v for k, v in doc["scene"].items() if k != "seed"}
            groups.setdefault(json.dumps(sc, sort_keys=True), []).append(doc)
    rows, pooled = [], []
    for docs in groups.values():
        if len(docs) < 2:
            continue
        docs = sorted(docs, key=lambda d: d["scene"]["seed"])
        sc = docs[0]["scene"]
        base = (f"N = {sc['N']}, I = {sc['loading']['I']:g}, e = {sc['contact']['e']:g}, "
                f"{sc['strain']['sampling']:g} strain")
        for a, b in zip(docs, docs[1:]):
            name = f"{base}, seeds {a['scene']['seed']} and {b['scene']['seed']}"
            for engine in ("lammps", "yade"):
                oa, ob = a["runs"][engine]["observables"], b["runs"][engine]["observables"]
                sig = {k: abs(oa[k]["mean"] - ob[k]["mean"]) / (oa[k]["se"] ** 2 + ob[k]["se"] ** 2) ** 0.5
                       for k in KEYS if k in oa and k in ob}
                rows.append(f"| {name} | {'LAMMPS' if engine == 'lammps' else 'YADE'} | "
                            + ", ".join(f"{k} {s:.2f}" for k, s in sig.items()) + " |")
        # the engines compared on the mean of the n realisations (independent: SE = sqrt(sum se^2)/n)
        name = f"{base}, seeds " + ", ".join(str(d["scene"]["seed"]) for d in docs)
        n = len(docs)
        mean = {e: {k: (sum(d["runs"][e]["observables"][k]["mean"] for d in docs) / n,
                        sum(d["runs"][e]["observables"][k]["se"] ** 2 for d in docs) ** 0.5 / n)
                    for k in KEYS if all(k in d["runs"][e]["observables"] for d in docs)}
                for e in ("lammps", "yade")}
        for k, (m, s) in mean["lammps"].items():
            my, sy = mean["yade"][k]
            pooled.append(f"| {name} | {k} | {m:.4g} ± {s:.2g} | {my:.4g} ± {sy:.2g} | "
                          f"{abs(m - my) / (s * s + sy * sy) ** 0.5:.2f} |")
    if not rows:
        return []
    return ["", "Two realisations of one scene in one engine: the difference in combined SE.", "",
            "| scene | engine | difference / combined SE |", "|---|---|---|", *rows,
            "", "The engines on the mean of the realisations:", "",
            "| scene | quantity | LAMMPS | YADE | difference / combined SE |", "|---|---|---|---|---|", *pooled]


if __name__ == "__main__":
    main()
