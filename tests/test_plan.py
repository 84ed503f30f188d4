"""The cost model of `shearcell plan`: its structure (the constants are fitted and checked against
real runs by bench/bench_plan.py, never by a timed test)."""
from __future__ import annotations

import pytest
from conftest import scene_dict

from shearcell import plan
from shearcell.check import check_scene
from shearcell.deck import deck_parameters
from shearcell.scene import Scene


def _vol(nu: float, D: int = 2, **over) -> Scene:
    return Scene.from_dict(scene_dict(dimension=D, N=1000, loading={"protocol": "volume", "nu": nu, "gamma_dot": 0.1},
                                      **over))


def test_no_scene_costs_less_than_the_per_atom_floor():
    # the dilute elastic reference of config/paper.yaml was priced 25x below the engine's floor
    for D in (2, 3):
        for nu in (0.05, 0.1, 0.3):
            s = _vol(nu, D, contact={"e": 0.99})
            assert plan.shear_cost(s) >= plan.C_FLOOR[D]
            assert plan.compress_cost(s) >= plan.C_FLOOR[D]


def test_cost_grows_with_the_packing_fraction_and_the_dimension():
    # at equal streaming rate r (a looser box of the same N is taller: its top streams faster and
    # forces more neighbour rebuilds, priced apart)
    scenes = [_vol(nu) for nu in (0.1, 0.3, 0.5, 0.7, 0.85)]
    rebuild = [plan.BUILDS_PER_R[2] * plan.streaming_rate(s) * (plan.C_NEIGH0[2] + plan.C_NEIGH1[2] * plan.terms(s)[2])
               for s in scenes]
    costs = [plan.shear_cost(s) - b for s, b in zip(scenes, rebuild)]
    assert costs == sorted(costs) and costs[-1] > 2 * costs[0]
    heights = [plan.box_height(s) for s in scenes]
    assert heights == sorted(heights, reverse=True)
    rates = [plan.streaming_rate(s) for s in scenes]
    assert rates == sorted(rates, reverse=True)
    assert plan.shear_cost(_vol(0.5, 3)) > plan.shear_cost(_vol(0.5, 2))


def test_each_controller_is_priced_by_its_own_measured_addition():
    def at(control):
        return Scene.from_dict(scene_dict(N=1000, loading={"protocol": "pressure", "I": 0.05, "control": control}))
    bar, nph, rate = at("barostat"), at("nph"), at("rate")
    vol = Scene.from_dict(scene_dict(N=1000, loading={"protocol": "volume", "nu": plan.PHI_REF[2], "gamma_dot": bar.gamma_dot}))
    for a, b in ((nph, rate), (rate, bar)):
        assert plan.shear_cost(a) - plan.shear_cost(b) == pytest.approx(
            plan.C_CONTROL[(2, a.data["loading"]["control"])] - plan.C_CONTROL[(2, b.data["loading"]["control"])])
    # fixed volume has no controller; fix nph every step costs most (measured: 3.5x the every-N
    # barostat's addition); the every-N barostat and the rate controller are close
    assert plan.shear_cost(vol) < min(plan.shear_cost(bar), plan.shear_cost(rate))
    assert plan.shear_cost(nph) > max(plan.shear_cost(bar), plan.shear_cost(rate))


@pytest.mark.parametrize("over", [
    {"loading": {"protocol": "volume", "nu": 0.3, "gamma_dot": 0.1}},
    {"loading": {"protocol": "pressure", "I": 0.2}, "dimension": 3},
])
def test_check_and_plan_price_a_scene_alike(over):
    # one cost model: the preflight's CPU seconds are the plan's
    s = Scene.from_dict(scene_dict(N=700, **over))
    p = plan.plan_scene(s)
    assert check_scene(s).numbers["cpu_seconds"] == pytest.approx(p.cpu_seconds, rel=1e-12)
    d = deck_parameters(s)
    assert p.cpu_seconds == pytest.approx(
        700e-6 * (d["steps_compress"] * plan.compress_cost(s) + d["steps_shear"] * plan.shear_cost(s)), rel=1e-12)


def test_one_memory_model_for_the_preflight_and_the_batch_job(steady_run):
    """check's memory is the plan's engine model; the engine's own count in the log lies within
    it (a model fitted at N = 1000 and 30 000, checked here at N = 400) and the job asks for more."""
    import re

    from shearcell.check import check_scene
    from shearcell.plan import MEM_BASE_MB, engine_memory_mb, job_resources
    from shearcell.scene import Scene
    out, meta = steady_run
    scene = Scene.from_dict(meta["scene"])
    assert check_scene(scene).numbers["memory_mb"] == engine_memory_mb(scene)
    logged = [float(x) for x in re.findall(r"Per MPI rank memory allocation \(min/avg/max\) = \S+ \| (\S+) \|",
                                           (out / "log.lammps").read_text())]
    assert logged and max(logged) <= 1.5 * engine_memory_mb(scene) and max(logged) >= 0.5 * engine_memory_mb(scene)
    assert job_resources(scene)["simulate"]["mem_mb"] >= MEM_BASE_MB + max(logged)


def test_calibration_is_stored_and_prices_with_its_measured_factors(tmp_path, monkeypatch):
    """The calibration measures this machine (small real runs), is stored per machine and read
    back, and the plan prices a scene it did not run with its measured factors of that scene's
    dimension and protocol. How close that price comes to the CPU a scene then spends (within
    +-30 % on unseen scenes) is measured by bench/bench_calibrate.py, not asserted here: a
    CPU-time bound in the suite is a timed test (it failed once at +36 % on a loaded machine)."""
    import json
    from shearcell.calibrate import SCENES, calibrate, calibration_path, load_calibration
    from shearcell.deck import deck_parameters
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    rec = calibrate()
    path = calibration_path()
    assert path.parent == tmp_path / "cache" / "shearcell" and json.loads(path.read_text()) == rec
    assert load_calibration() == rec
    # small real runs: well under a CPU minute
    assert 0 < rec["cpu_seconds"] < 60 and set(rec["runs"]) == set(SCENES)
    assert {"2", "3", "2-pressure", "2-volume", "3-pressure", "3-volume"} <= set(rec["factors"])
    # unseen: another N, I, packing fraction and shear rate, priced with the measured factors
    for over in (dict(N=1400, loading={"protocol": "pressure", "I": 0.04}),
                 dict(dimension=3, N=400, loading={"protocol": "volume", "nu": 0.55, "gamma_dot": 0.2})):
        s = Scene.from_dict(scene_dict(**over))
        f = rec["factors"][f"{s.dimension}-{s.protocol}"]
        assert f["shear"] > 0 and f["compression"] > 0
        p = deck_parameters(s)
        model = s.N * (p["steps_compress"] * plan.compress_cost(s) + p["steps_shear"] * plan.shear_cost(s)) * 1e-6
        want = (s.N * (p["steps_compress"] * plan.compress_cost(s) * f["compression"]
                       + p["steps_shear"] * plan.shear_cost(s) * f["shear"]) * 1e-6
                + float(rec.get("startup_cpu_seconds", 0.0)))
        assert plan.plan_scene(s).cpu_seconds == pytest.approx(model, rel=1e-12)
        assert plan.plan_scene(s, calibration=rec).cpu_seconds == pytest.approx(want, rel=1e-12)


def test_a_broken_calibration_is_ignored_with_a_warning(tmp_path, monkeypatch, capsys):
    from shearcell.calibrate import calibration_path, load_calibration
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    calibration_path().parent.mkdir(parents=True)
    calibration_path().write_text("{not json")
    assert load_calibration() is None
    err = capsys.readouterr().err
    assert "ignored" in err and str(calibration_path()) in err and "--calibrate" in err
    s = Scene.from_dict(scene_dict(N=1000))
    # without a calibration the model's constants price alone; a calibration scales by its factors
    base = plan.plan_scene(s)
    cal = {"factors": {"2": {"shear": 2.0, "compression": 1.0}}, "startup_cpu_seconds": 0.5}
    p = deck_parameters(s)
    assert plan.plan_scene(s, calibration=cal).cpu_seconds == pytest.approx(
        base.cpu_seconds + s.N * p["steps_shear"] * plan.shear_cost(s) * 1e-6 + 0.5)


def test_plan_prices_with_the_stored_calibration_and_says_so(tmp_path):
    import json
    import os
    import subprocess
    import yaml
    cache = tmp_path / "cache"
    env = dict(os.environ, XDG_CACHE_HOME=str(cache))
    import socket
    path = cache / "shearcell" / f"calibration-{socket.gethostname()}.json"
    path.parent.mkdir(parents=True)
    rec = {"version": 1, "date": "2026-12-21T12:00:00+0000", "factors": {"2": {"shear": 3.0, "compression": 2.0}},
           "startup_cpu_seconds": 1.0}
    path.write_text(json.dumps(rec))
    cfg = tmp_path / "c.yaml"
    cfg.write_text(yaml.safe_dump({"defaults": scene_dict(N=1000), "sweeps": [{"name": "a", "product": {"loading.I": [0.1]}}]}))
    out = subprocess.run(["shearcell", "plan", str(cfg)], capture_output=True, text=True, env=env)
    assert out.returncode == 0, out.stderr
    assert "priced with this machine's calibration of 2026-12-21" in out.stdout and str(path) in out.stdout
    s = Scene.from_dict({**scene_dict(N=1000), "name": "a-I0.1", "loading": {"protocol": "pressure", "I": 0.1}})
    row = next(line for line in out.stdout.splitlines() if line.startswith("a-I0.1"))
    assert float(row.split()[4]) == pytest.approx(plan.plan_scene(s, calibration=rec).cpu_seconds, abs=0.5)
    plain = subprocess.run(["shearcell", "plan", str(cfg), "--no-calibration"], capture_output=True, text=True, env=env)
    row = next(line for line in plain.stdout.splitlines() if line.startswith("a-I0.1"))
    assert "calibration" not in plain.stdout
    assert float(row.split()[4]) == pytest.approx(plan.plan_scene(s).cpu_seconds, abs=0.5)

