"""Walls runs in a sweep: the Snakemake pipeline analyses them (either engine), the sweep table holds
their core observables under the Lees-Edwards names, and the report compares the engines from the
sweep's own runs."""
import csv
import json
import math

import pyarrow.parquet as pq
import yaml

from conftest import run_snakemake

from shearcell.analysis.tables import engine_cost
from shearcell.analysis.walls import CORE_OBSERVABLES

SWEEP = {
    "results": "out",
    "defaults": {
        "dimension": 2, "seed": 11,
        # the tangential dashpot off: the one frictional law both engines give alike
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
        "loading": {"protocol": "pressure", "I": 0.1},
    },
    # the same walls scene on both engines
    "sweeps": [{"name": "w", "product": {"engine": ["lammps", "liggghts"]},
                "scene": {"geometry": "walls", "N": 200, "walls": {"core_margin": 3.0},
                          "strain": {"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 2},
                          "output": {"timeseries_every": 0.02, "grains_every": 0.1, "contacts_every": 0.1},
                          "observables": ["rheology"]}}],
    # and a Lees-Edwards run beside them
    "scenes": [{"name": "le", "N": 100, "observables": [],
                "strain": {"compression": 5, "preparation": 0.1, "transient": 0.1, "sampling": 0.3}}],
}
WALLS = {"w-enginelammps": "lammps", "w-engineliggghts": "liggghts"}



def snakemake(workdir, *extra):
    return run_snakemake(workdir, "sweep.yaml", *extra)


def test_walls_runs_of_both_engines_go_through_the_pipeline(tmp_path):
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(SWEEP))
    r = snakemake(tmp_path)
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "out"
    rows = {row["run"]: row for row in csv.DictReader(open(out / "summary.csv"))}
    assert sorted(rows) == ["le", "w-enginelammps", "w-engineliggghts"]
    par = pq.read_table(out / "summary.parquet").to_pydict()
    par = {name: {k: par[k][i] for k in par} for i, name in enumerate(par["run"])}
    for name, engine in WALLS.items():
        row, walls = rows[name], json.loads((out / "runs" / name / "walls.json").read_text())
        assert (row["geometry"], row["engine"], row["inertia"]) == ("walls", engine, "disk")
        assert row["region"].startswith("core (3 d from each wall") and float(row["core_margin"]) == 3.0
        # the table's numbers are the walls analysis's, under the Lees-Edwards names
        for k in CORE_OBSERVABLES:
            if k in ("f", "beta", "A", "PF_tail_decay"):    # opt-in: the scene asked for rheology only
                assert k not in walls and k not in row
                continue
            assert float(row[k]) == walls[k]["value"] and float(row[k + "_se"]) == walls[k]["se"], k
            assert par[name][k] == walls[k]["value"]
        cost = engine_cost(out / "runs" / name)
        assert float(row["us_per_atom_step"]) == cost["us_per_atom_step"] > 0
        assert float(row["cpu_us_per_atom_step"]) == cost["cpu_us_per_atom_step"] > 0
        assert row["steady_verdict"] in ("steady",) or row["steady_verdict"].startswith("no steady state: drift in")
    le = rows["le"]
    assert (le["geometry"], le["engine"], le["region"]) == ("lees-edwards", "lammps", "whole box")
    assert float(le["us_per_atom_step"]) > 0

    # the report's engines section: the sweep's own runs side by side, from the table
    page = (out / "report" / "index.html").read_text()
    assert "<h2>Geometries and engines</h2>" in page and "w-enginelammps vs w-engineliggghts" in page
    eng = {row["run"]: row for row in csv.DictReader(open(out / "report" / "engines.csv"))}
    assert sorted(eng) == sorted(rows)
    for name in WALLS:
        walls = json.loads((out / "runs" / name / "walls.json").read_text())
        for k in ("mu", "phi", "Z", "C", "I", "P_yy"):
            assert float(eng[name][k]) == walls[k]["value"]
    assert eng["w-engineliggghts"]["engine"].startswith("LIGGGHTS (") and eng["le"]["region"] == "whole box"
    ratio = [float(rows["w-engineliggghts"][k]) / float(rows["w-enginelammps"][k])
             for k in ("us_per_atom_step", "cpu_us_per_atom_step")]
    assert (f"w-engineliggghts (liggghts) costs {ratio[0]:.3g} times in loop time and {ratio[1]:.3g} times in CPU "
            "time what w-enginelammps (lammps) costs per atom-step") in page
    # the comparison's difference in combined errors is the two rows'
    a, b = rows["w-enginelammps"], rows["w-engineliggghts"]
    sig = abs(float(a["mu"]) - float(b["mu"])) / math.hypot(float(a["mu_se"]), float(b["mu_se"]))
    assert f"<td>{sig:.4g}</td>" in page

    # nothing left to do
    r = snakemake(tmp_path, "--dry-run")
    assert r.returncode == 0 and "Nothing to be done" in r.stdout + r.stderr
