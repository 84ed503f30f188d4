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


def test_calibration_prices_an_unseen_scene_within_30_percent_of_its_engine_cpu(tmp_path, monkeypatch):
    """A measured assertion on CPU time (not wall): the calibration's small runs and the unseen
    scene run here one after the other, so the machine's state is the same for both."""
    import json
    from shearcell.calibrate import SCENES, calibrate, calibration_path, load_calibration
    from shearcell.run import run_scene
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "cache"))
    rec = calibrate()
    path = calibration_path()
    assert path.parent == tmp_path / "cache" / "shearcell" and json.loads(path.read_text()) == rec
    assert load_calibration() == rec
    # small real runs: well under a CPU minute
    assert 0 < rec["cpu_seconds"] < 60 and set(rec["runs"]) == set(SCENES)
    assert {"2", "3", "2-pressure", "2-volume", "3-pressure"} <= set(rec["factors"])
    # unseen: another N, I, packing, and fixed-volume 3D (priced by the 3D factor)
    for name, over in {"2D-N1400-I0.04": dict(N=1400, loading={"protocol": "pressure", "I": 0.04},
                                               strain={"compression": 8, "preparation": 0.2, "transient": 0.1, "sampling": 0.2}),
                       "3D-N400-nu0.55": dict(dimension=3, N=400, loading={"protocol": "volume", "nu": 0.55, "gamma_dot": 0.2},
                                              strain={"compression": 8, "preparation": 0.2, "transient": 0.1, "sampling": 0.6})}.items():
        s = Scene.from_dict(scene_dict(**over))
        meta = run_scene(s, tmp_path / name)
        predicted = plan.plan_scene(s, calibration=rec).cpu_seconds
        assert abs(predicted / meta["cpu_seconds"] - 1) < 0.3, (name, predicted, meta["cpu_seconds"])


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
