"""YADE in the Lees-Edwards geometry (shearcell/yade.py, decks/yade/shear.py.j2): the scenes it
cannot give exactly are refused by field, and a short real run writes dumps that the project's
readers take, whose contact stress equals YADE's own stress tensor at every dumped step."""
from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import time

import numpy as np
import pytest

from shearcell.analysis.observables import contact_stress, grains_from_frame, interactions_from_frame
from shearcell.analysis.readers import DumpReader
from shearcell.deck import render
from shearcell.scene import Scene
from shearcell.deck import YadeRefusal, render_yade, yade_refusals
from shearcell.yade import analyse_yade, run_yade

from conftest import scene_dict
from test_lifecycle import engine_processes, wait_for

EXACT = dict(dimension=3, N=100, seed=5, polydispersity={"width": 0.0},
             contact={"kappa": 1.0e4, "e": 1.0, "mu_p": 0.5, "gammat_over_gamman": 0.0},
             loading={"protocol": "pressure", "I": 0.1},
             strain={"compression": 20, "preparation": 0.3, "transient": 0.1, "sampling": 0.4},
             output={"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05},
             observables=["rheology", "structure", "decomposition", "accelerations"])


def yade_scene(**over) -> Scene:
    return Scene.from_dict(scene_dict(**{**EXACT, **over}), "yade.yaml")


DAMPED = {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0}


@pytest.mark.parametrize("over, field", [
    ({"dimension": 2}, "field 'dimension' = 2"),
    ({"polydispersity": {"width": 0.2}}, "field 'polydispersity.width' = 0.2"),
    ({"contact": DAMPED}, "field 'contact.e' = 0.5"),
    ({"contact": {**DAMPED, "limit_damping": False}}, "field 'contact.limit_damping' = false"),
    ({"contact": {**DAMPED, "gammat_over_gamman": 0.5}}, "field 'contact.gammat_over_gamman' = 0.5"),
    ({"loading": {"protocol": "volume", "nu": 0.55, "gamma_dot": 0.1}}, "field 'loading.protocol' = 'volume'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "control": "rate"}}, "field 'loading.control' = 'rate'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "control": "nph"}}, "field 'loading.control' = 'nph'"),
])
def test_scenes_yade_cannot_give_exactly_are_refused_by_field(over, field):
    scene = yade_scene(**over)
    problems = yade_refusals(scene)
    assert any(field in p for p in problems)
    with pytest.raises(YadeRefusal, match=field.replace("(", r"\(")):
        render_yade(scene)


LE_PAIR = """import math
{law}
O.periodic = True
O.cell.hSize = Matrix3(6, 0, 0, 0, 6, 0, 0, 0, 6)
O.materials.append(CONTACT_MATERIAL)
O.bodies.append(sphere((3, 0.4995, 3), 0.5, material=CONTACT_MATERIAL))
O.bodies.append(sphere((3, 5.5005, 3), 0.5, material=CONTACT_MATERIAL))
O.cell.velGrad = Matrix3(0, {gd!r}, 0, 0, 0, 0, 0, 0, 0)
O.cell.homoDeform = 0
for b in O.bodies:
    b.state.vel = Vector3({gd!r} * b.state.pos[1], 0, 0)
    b.state.blockedDOFs = "xyzXYZ"
P0 = [Vector3(b.state.pos) for b in O.bodies]
def hold():
    for b, p in zip(O.bodies, P0):
        b.state.pos = p
out = open("shear.txt", "w")
def rec():
    for i in O.interactions:
        if i.isReal:
            out.write("%d %r\\n" % (O.iter, -i.phys.shearForce[0]))
O.dt = {dt!r}
O.engines = [ForceResetter(), InsertionSortCollider([Bo1_Sphere_Aabb()]), CONTACT_LOOP,
             PyRunner(command="rec()", iterPeriod=1, initRun=True), NewtonIntegrator(damping=0.0),
             PyRunner(command="hold()", iterPeriod=1, initRun=True)]
O.run(10, True)
out.close()
"""


@pytest.mark.slow
@pytest.mark.parametrize("e", [0.5, 1.0])
def test_yade_lees_edwards_image_velocity(tmp_path, e):
    """Two grains touching across the sheared y boundary of a periodic cell (cell 6 d, velGrad xy =
    gamma_dot, both on the mean flow, positions held): the contact point slides at gamma_dot times
    the centres' y distance (0.999 d), so the spring grows by k_t gamma_dot 0.999 dt a step. The
    spring-only law (e = 1, CundallStrack) does; the spring-dashpot law (e < 1, ViscElPhys) adds
    the image's velocity with the wrong sign and grows at k_t gamma_dot (0.4995 - 5.5005 - 6) dt:
    why the YADE Lees-Edwards deck refuses e < 1."""
    import subprocess
    from shearcell.deck import contact_law_lines
    from shearcell.engine import yade_binary
    # no cap within the ten steps (mu_p = 100)
    scene = Scene.from_dict(scene_dict(dimension=3, contact={**DAMPED, "e": e, "mu_p": 100.0}), "pair.yaml")
    gd, dt = 0.2, 1.0e-4
    (tmp_path / "pair.py").write_text(LE_PAIR.format(law=contact_law_lines(scene, "yade"), gd=gd, dt=dt))
    binary, env = yade_binary()
    subprocess.run([binary, "-n", "-x", "pair.py"], cwd=tmp_path, env=env, check=True, capture_output=True, timeout=300)
    rows = np.loadtxt(tmp_path / "shear.txt", ndmin=2)
    slope = abs(np.diff(rows[:, 1]).mean())
    kt = scene.contact.k_t
    right, wrong = kt * gd * 0.999 * dt, kt * gd * abs(0.4995 - 5.5005 - 6.0) * dt
    assert slope == pytest.approx(right if e == 1.0 else wrong, rel=0.02)


def test_yade_deck_holds_the_scenes_law_and_control():
    scene = yade_scene()
    assert yade_refusals(scene) == []
    text = render_yade(scene)
    c = scene.contact
    # elastic grains: the spring-only law, young = 2 k_n for two equal spheres, poisson = k_t/k_n
    assert f"young={2 * c.k_n!r}" in text and f"poisson={c.kt_over_kn!r}" in text
    assert "Law2_ScGeom_FrictPhys_CundallStrack()" in text and "ViscEl" not in text.split("import time")[1]
    assert f"math.atan({c.mu_p!r})" in text
    assert f"GAMMA_DOT = {scene.gamma_dot!r}" in text and "NewtonIntegrator(damping=0.0)" in text
    # the pressure control is the LAMMPS deck's barostat: the same N, P, Pdamp and Ptemp as its
    # fix pyy/barostat line, and the same equation (mass and update)
    lmp = render(scene).text
    n = re.search(r"^fix +barostat all pyy/barostat (\d+) ", lmp, re.M).group(1)
    P, pdamp, ptemp = (re.search(rf"^variable +{v} +equal (\S+)$", lmp, re.M).group(1) for v in ("P", "Pdamp", "Ptemp"))
    assert f"BAROSTAT_EVERY = {n}\n" in text and f"P = {P}\n" in text
    assert f"PDAMP = {pdamp}\n" in text and f"PTEMP = {ptemp}\n" in text
    assert "W = (len(O.bodies) + 1) * PTEMP * PDAMP ** 2" in text
    assert "self.eps_dot += BAROSTAT_EVERY * DT * (p_now - P) * O.cell.volume / W" in text
    assert "PeriTriaxController" not in text


@pytest.mark.slow
def test_a_short_yade_run_is_read_by_the_projects_readers(tmp_path):
    scene = yade_scene()
    info = run_yade(scene, tmp_path)
    assert info["steps"] > 0 and info["atoms"] == scene.N and info["version"].startswith("YADE (2023")
    stress = {int(r[0]): (r[1], r[2:].reshape(3, 3)) for r in np.loadtxt(tmp_path / "stress.txt", ndmin=2)}
    grains = {f.step: f for f in DumpReader(tmp_path / "grains.txt", required=("id", "x", "y", "z", "fx"))}
    contacts = list(DumpReader(tmp_path / "contacts.txt", kind="entries", required=("id1", "id2", "dx", "fnx")))
    assert len(contacts) >= 3 and set(stress) == {c.step for c in contacts} == set(grains)
    for cf in contacts:
        V, yade_sigma = stress[cf.step]
        # independent: sigma = -(1/V) sum_pairs F_1 (x) (x_1 - x_2)  (docs/physics.md, tension positive)
        F = np.stack([cf["fnx"] + cf["ftx"], cf["fny"] + cf["fty"], cf["fnz"] + cf["ftz"]], axis=1)
        dx = np.stack([cf["dx"], cf["dy"], cf["dz"]], axis=1)
        mine = -np.einsum("ka,kb->ab", F, dx) / V
        assert mine == pytest.approx(yade_sigma, abs=1e-9 * np.abs(yade_sigma).max())
        gf = grains[cf.step]
        assert gf.box.volume == pytest.approx(V, rel=1e-12)
        it = interactions_from_frame(cf, gf.box, grains_from_frame(gf))
        assert contact_stress(it, V) == pytest.approx(mine, abs=1e-9 * np.abs(mine).max())
    # each grain's velocity is its image's: within the cell the flow is v_x = gamma_dot y + c, and no
    # grain is off it by the image velocity gamma_dot L_y (a grain wrapped back into the cell keeps
    # the flow of its unwrapped position in YADE: the deck shifts it); the fluctuations of this
    # tiny flow reach 0.6 gamma_dot L_y
    for gf in grains.values():
        y, vx = gf["y"], gf["vx"]
        off = vx - scene.gamma_dot * y
        off -= np.median(off)
        assert np.abs(off).max() < 0.8 * scene.gamma_dot * gf.box.ly, (gf.step, np.abs(off).max())
    # the compression is isotropic and the shear moves L_y only: x and z stay the side of the cube
    # that the compression ended with, and the shear starts from that cube (exact)
    names = open(tmp_path / "timeseries.txt").readline().split()[1:]
    ts = {int(r[0]): dict(zip(names, r)) for r in np.loadtxt(tmp_path / "timeseries.txt", ndmin=2)}
    first = ts[min(ts)]
    assert first["lx"] == first["ly"]
    common = sorted(set(ts) & set(grains))
    assert len(common) >= 3
    for step in common:
        gf, row, (V, sigma) = grains[step], ts[step], stress[step]
        assert gf.box.lx == gf.box.lz == first["lx"]
        # the time series' pressures (the LAMMPS deck's definitions) rebuilt from the dumps: the
        # contact part from YADE's stress, the kinetic part from the dumped velocities without the
        # profile gamma_dot y and the mean (compression positive); the dumped v_y has zero mean
        m = gf["mass"]
        u = np.stack([gf["vx"] - scene.gamma_dot * gf["y"], gf["vy"], gf["vz"]], axis=1)
        assert abs(np.average(gf["vy"], weights=m)) < 1e-3 * np.std(gf["vy"])      # the dilation about the origin removed
        u -= np.average(u, axis=0, weights=m)
        K = np.einsum("g,ga,gb->ab", m, u, u) / V
        assert row["Pyy"] == pytest.approx(K[1, 1] - sigma[1, 1], rel=1e-9)
        assert row["Pxy"] == pytest.approx(K[0, 1] - sigma[0, 1], rel=1e-9)
        assert row["T"] == pytest.approx(np.trace(K) * V / (3 * (scene.N - 1)), rel=1e-9)
        assert K[1, 1] > 0 and row["Pyy"] > -sigma[1, 1]
    res = analyse_yade(tmp_path, info).summary["observables"]
    # a dense sheared packing of equal spheres, its P_yy (contact and kinetic, from the dumps) at
    # the barostat's target
    assert 0.5 < res["phi"]["value"] < 0.66 and res["Z"]["value"] > 1.0
    assert abs(res["P_yy"]["value"] - scene.pressure) < 3 * res["P_yy"]["se"]


def test_yade_dies_with_the_process_that_runs_it(tmp_path):
    """The engine is not trusted to stop: YADE is supervised as LAMMPS is, so a run_yade whose
    process is killed (SIGKILL: no clean-up runs) leaves no YADE behind."""
    scene = json.dumps(scene_dict(**{**EXACT, "strain": {**EXACT["strain"], "sampling": 500}}))
    code = ("import json, sys; from shearcell.scene import Scene; from shearcell.yade import run_yade; "
            f"run_yade(Scene.from_dict(json.loads({scene!r}), 'yade.yaml'), {str(tmp_path / 'run')!r})")
    parent = subprocess.Popen([sys.executable, "-c", code])
    try:
        wait_for(lambda: (tmp_path / "run" / "log.yade").exists() and engine_processes(tmp_path / "run"), 120,
                 "YADE to start")
        time.sleep(1.0)
        assert parent.poll() is None
        os.kill(parent.pid, signal.SIGKILL)
        parent.wait()
        wait_for(lambda: not engine_processes(tmp_path / "run"), 10, "YADE to die with its parent")
    finally:
        for pid in engine_processes(tmp_path / "run"):
            os.kill(pid, signal.SIGKILL)


PIPELINE = {
    "results": "out",
    "defaults": {**{k: v for k, v in EXACT.items() if k != "N"}, "N": 100},
    # the same Lees-Edwards scene in both engines
    "sweeps": [{"name": "le", "product": {"engine": ["lammps", "yade"]}}],
}


@pytest.mark.slow
def test_a_yade_scene_goes_through_the_pipeline_beside_lammps(tmp_path):
    """engine: yade is a scene's engine: the workflow runs it (shearcell run: a run folder with
    meta.json, the LAMMPS deck's time-series columns and guards, YADE's log with its version and
    loop times), analyses it with the same analysis, tables it and compares it with the same scene
    in LAMMPS in the report; a second invocation has nothing to do."""
    import csv

    import yaml

    from conftest import run_snakemake
    from shearcell.analysis.tables import engine_cost
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(PIPELINE))
    r = run_snakemake(tmp_path, "sweep.yaml")
    assert r.returncode == 0, r.stderr[-3000:]
    out = tmp_path / "out"
    rows = {row["run"]: row for row in csv.DictReader(open(out / "summary.csv"))}
    assert sorted(rows) == ["le-enginelammps", "le-engineyade"]
    run = out / "runs" / "le-engineyade"
    meta = json.loads((run / "meta.json").read_text())
    assert meta["status"] == "ok" and meta["engine"] == "yade" and meta["engine_version"] == "YADE (2023.02a)"
    assert {"grains.txt", "contacts.txt", "timeseries.txt", "log.lammps", "shear_start.txt"} <= set(os.listdir(run))
    summary = json.loads((run / "summary.json").read_text())
    for k in ("mu", "phi", "Z", "C"):
        assert float(rows["le-engineyade"][k]) == summary["observables"][k]["value"], k
    # the time series is in the LAMMPS deck's columns and holds P_yy near P (the barostat's target)
    ts = np.loadtxt(run / "timeseries.txt", ndmin=2)
    assert open(run / "timeseries.txt").readline().split()[1:] == open(
        out / "runs" / "le-enginelammps" / "timeseries.txt").readline().split()[1:]
    assert abs(ts[len(ts) // 2:, 7].mean() - 1.0) < 0.1
    cost = engine_cost(run)
    assert cost["run_commands"] == 2 and cost["atom_steps"] == 100 * meta["derived"]["step_end"]
    assert float(rows["le-engineyade"]["cpu_us_per_atom_step"]) == cost["cpu_us_per_atom_step"] > 0
    page = (out / "report" / "index.html").read_text()
    assert "le-enginelammps vs le-engineyade" in page
    r = run_snakemake(tmp_path, "sweep.yaml", "--dry-run")
    assert r.returncode == 0 and "Nothing to be done" in r.stdout + r.stderr


def test_a_yade_scene_the_deck_cannot_give_is_refused_by_check(tmp_path):
    from shearcell.check import check_scene
    scene = yade_scene(engine="yade", observables=["rheology", "collisions"])
    refusals = check_scene(scene, ranks=2).refusals
    assert any("field 'observables' has 'collisions'" in r for r in refusals)
    assert any("field 'engine' = 'yade' runs serially" in r for r in refusals)
    with pytest.raises(Exception, match="field 'engine' = 'yade' with field 'geometry' = 'walls'"):
        yade_scene(engine="yade", geometry="walls")


def test_plan_prices_a_yade_scene_at_the_largest_measured_cost_ratio():
    """shearcell plan (and the workflow's time limits): YADE's CPU per atom-step is LAMMPS's times
    the largest YADE/LAMMPS ratio that bench/bench_yade.py measured."""
    from pathlib import Path

    from shearcell.plan import YADE_COST_FACTOR, plan_scene
    results = Path(__file__).resolve().parents[1] / "bench" / "results"
    ratios = [json.loads(p.read_text())["cost_ratio_yade_over_lammps"] for p in results.glob("yade_*.json")]
    assert len(ratios) >= 2 and YADE_COST_FACTOR == max(ratios) > 1
    lammps, yade = plan_scene(yade_scene()), plan_scene(yade_scene(engine="yade"))
    assert yade.cpu_seconds == pytest.approx(YADE_COST_FACTOR * lammps.cpu_seconds, rel=1e-12)


@pytest.mark.slow
def test_a_yade_run_past_its_guard_is_stopped_and_reports_no_numbers(tmp_path):
    """The engine is not trusted to stop: the YADE deck checks the LAMMPS deck's guards at every
    time-series line. With an overlap bound below the packing's overlaps, the first line of the
    shear stops it: the run fails naming the guard and the step, and no run folder is complete."""
    from shearcell.run import RunFailed, run_scene
    scene = yade_scene(engine="yade", guards={"overlap_max": 1.0e-5},
                       strain={**EXACT["strain"], "compression": 2})
    with pytest.raises(RunFailed, match=r"guard guard_overlap stopped the run at step \d+: largest overlap"):
        run_scene(scene, tmp_path / "run", allow_unsafe_dt=True)     # past the preflight, which refuses it
    assert not (tmp_path / "run" / "meta.json").exists()
    meta = json.loads((tmp_path / "run" / "incomplete" / "meta.json").read_text())
    assert meta["status"] == "failed" and "guard_overlap" in meta["failure"]


def test_the_docs_yade_table_is_what_the_committed_results_give():
    """docs/contact-laws.md's YADE table is generated (bench/bench_yade.py --table), never typed:
    the committed page holds exactly what the committed bench/results/yade_*.json give."""
    from pathlib import Path
    root = Path(__file__).resolve().parents[1]
    sys.path.insert(0, str(root / "bench"))
    try:
        import bench_yade
    finally:
        sys.path.remove(str(root / "bench"))
    text = bench_yade.DOC.read_text()
    block = text[text.index(bench_yade.BEGIN) + len(bench_yade.BEGIN):text.index(bench_yade.END)]
    assert block == bench_yade.table_text(), "run python bench/bench_yade.py --table"
