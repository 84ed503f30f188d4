"""Adaptive run length (target_error): the target check on hand-built series with known errors,
scene validation, and real LAMMPS runs that end on their targets, on their cap, and resume an
interrupted extension to the stop it had planned."""
import json
import math
import signal
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from shearcell.analysis.driver import analyse_rundir
from shearcell.analysis.targets import check_targets
from shearcell.analysis.timeseries import TimeSeries, read_timeseries
from shearcell.run import run_scene
from shearcell.scene import Scene, SceneError

from conftest import scene_dict, write_scene


def hand_built(n: int, rho: float, seed: int = 1, spacing: float = 0.01) -> TimeSeries:
    """Time series of n lines: P = 1, tau = 0.4 + AR(1) noise (std 0.04, lag-1 correlation rho),
    phi = 0.8 + white noise of std 0.0008; tau_int of tau = (1 + rho) / (2 (1 - rho)) lines."""
    rng = np.random.default_rng(seed)
    e = rng.normal(size=n)
    x = np.empty(n)
    x[0] = e[0]
    for i in range(1, n):
        x[i] = rho * x[i - 1] + math.sqrt(1 - rho ** 2) * e[i]
    strain = 1.0 + spacing * np.arange(n)
    tau = 0.4 + 0.04 * x
    cols = {"step": np.arange(n) * 10.0 + 1000, "strain": strain, "P": np.ones(n), "Pyy": np.ones(n),
            "tau": tau, "mu": tau, "phi": 0.8 + 0.0008 * rng.normal(size=n), "T": np.full(n, 1e-3)}
    return TimeSeries(cols, "<hand-built>")


@pytest.mark.parametrize("rho", [0.0, 0.8])
def test_check_gives_the_known_error_and_the_strain_that_reaches_a_target(rho):
    n = 8000
    ts = hand_built(n, rho)
    tau_int = (1 + rho) / (2 * (1 - rho))
    # known: SE of the mean of n lines = std sqrt(2 tau_int / n); relative to mu = 0.4
    rel_known = 0.1 * math.sqrt(2 * tau_int / n)
    c = check_targets(ts, 1.0, {"mu": 0.5 * rel_known, "phi": 1e-3}, dimension=2)
    mu = c["observables"]["mu"]
    assert c["window_start_strain"] == pytest.approx(1.0, abs=0.5)    # no transient in the data
    assert mu["value"] == pytest.approx(np.mean(ts["tau"]), rel=1e-3)  # window may drop the first lines
    assert mu["plateau"] and mu["rel_se"] == pytest.approx(rel_known, rel=0.25)
    assert not mu["met"] and not c["met"]
    # half the error needs four times the lines: 4 n, i.e. about 4 n spacing of sampled strain
    assert mu["needed_from"] == "tau_int"
    assert mu["needed_sampled_strain"] == pytest.approx(4 * n * 0.01, rel=0.25)
    assert mu["tau_int_strain"] == pytest.approx(tau_int * 0.01, rel=0.25)
    # phi: std 0.0008 / 0.8 = 1e-3 per line, white: rel SE 1e-3 / sqrt(n), met
    phi = c["observables"]["phi"]
    assert phi["met"] and phi["rel_se"] == pytest.approx(1e-3 / math.sqrt(n), rel=0.25)
    assert c["needed_end_strain"] == pytest.approx(c["window_start_strain"] + mu["needed_sampled_strain"])
    # a target twice the error: met everywhere
    c2 = check_targets(ts, 1.0, {"mu": 2 * rel_known}, dimension=2)
    assert c2["met"] and c2["needed_end_strain"] == c2["strain"]


def test_check_refuses_an_unknown_observable():
    with pytest.raises(ValueError, match="no target estimator for xi"):
        check_targets(hand_built(100, 0.0), 1.0, {"xi": 0.1}, dimension=2)


def test_a_series_without_a_plateau_is_not_met_and_asks_for_twice_the_window():
    # a random walk has no plateau: reblocking never converges
    rng = np.random.default_rng(3)
    ts = hand_built(512, 0.0)
    ts.columns["tau"] = 0.4 + 0.01 * np.cumsum(rng.normal(size=512)) / 20
    c = check_targets(ts, 1.0, {"mu": 0.5}, dimension=2)
    mu = c["observables"]["mu"]
    if not mu["plateau"]:
        assert not mu["met"]
        assert mu["needed_sampled_strain"] >= 2 * c["sampled_strain"] - 1e-9


ADAPTIVE = scene_dict(strain={"compression": 15, "preparation": 0.5, "transient": 0.5, "sampling": 1,
                              "sampling_max": 12},
                      output={"timeseries_every": 0.01, "checkpoint_every": 0.5},
                      target_error={"mu": 0.04, "phi": 0.003})


@pytest.mark.parametrize("change, message", [
    ({"strain": {"sampling_max": None}}, "field 'target_error' needs field 'strain.sampling_max'"),
    ({"strain": {"sampling": 5, "sampling_max": 2}}, "'strain.sampling_max' = 2 is below 'strain.sampling' = 5"),
    ({"observables": ["collisions"]}, "field 'target_error' with observable 'collisions'"),
    ({"target_error": None}, "field 'strain.sampling_max' is the cap of an adaptive run; it needs field 'target_error'"),
    ({"target_error": {"xi": 0.1}}, "target_error"),
])
def test_bad_adaptive_scenes_are_refused_naming_the_field(change, message):
    d = json.loads(json.dumps(ADAPTIVE))
    for k, v in change.items():
        if isinstance(v, dict) and isinstance(d.get(k), dict):
            d[k].update(v)
            d[k] = {a: b for a, b in d[k].items() if b is not None}
        elif v is None:
            d.pop(k)
        else:
            d[k] = v
    with pytest.raises(SceneError, match=message.replace("(", r"\(").replace(")", r"\)")):
        Scene.from_dict(d, "s.yaml")


def _checks_consistent(meta: dict, ts: TimeSeries) -> None:
    """Every pause is a check, every check but the last planned the next session's stop, and the
    time series runs without a gap or a doubled line to the run's last step."""
    a, dv = meta["adaptive"], meta["derived"]
    steps = ts["step"].astype(int)
    assert (np.diff(steps) == dv["every_ts"]).all()
    # to the run's last step: its last line is the last multiple of every_ts (the cap, where a run
    # ends at it, need not be one)
    assert dv["step_end"] == a["checks"][-1]["step"]
    assert dv["step_end"] - dv["every_ts"] < steps[-1] <= dv["step_end"]
    stops = [int(s["command"][s["command"].index("step_stop") + 1]) for s in meta["sessions"]]
    assert [c["step"] for c in a["checks"]] == stops[:len(a["checks"])]
    assert [c["next_stop_step"] for c in a["checks"][:-1]] == stops[1:len(a["checks"])]
    assert meta["restarts"] == stops[:len(meta["sessions"]) - 1]


def test_adaptive_run_ends_when_every_target_is_met(tmp_path):
    meta = run_scene(Scene.from_dict(ADAPTIVE), tmp_path)
    a = meta["adaptive"]
    assert a["ended_by"] == "targets" and a["unmet"] == []
    ts = read_timeseries(tmp_path / "timeseries.txt")
    _checks_consistent(meta, ts)
    last, before = a["checks"][-1], a["checks"][:-1]
    assert a["checks_cpu_seconds"] == pytest.approx(sum(c["cpu_seconds"] for c in a["checks"])) and all(
        c["cpu_seconds"] > 0 for c in a["checks"])
    assert last["met"] and all(not c["met"] for c in before)
    for k, r in last["observables"].items():
        assert r["plateau"] and r["rel_se"] <= a["targets"][k]
    # the value judged is the window's <tau>/<P> and <phi>, recomputed here from the file
    win = ts.window(last["window_start_strain"], math.inf)
    assert last["observables"]["mu"]["value"] == pytest.approx(win["tau"].mean() / win["P"].mean(), rel=1e-12)
    assert last["observables"]["phi"]["value"] == pytest.approx(win["phi"].mean(), rel=1e-12)
    # the run stopped before its cap, and its record says how far it went
    assert dv_strain(meta) < 12 and meta["sampling_strain"][2] == pytest.approx(1.0 + a["sampled_strain"])
    assert meta["sampling_strain"][2] == pytest.approx(float(ts["strain"][-1]), abs=0.011)
    assert (tmp_path / "final.restart").exists() and not (tmp_path / "incomplete").exists()
    res = analyse_rundir(tmp_path)
    rl = res.summary["run_length"]
    assert rl["mode"] == "adaptive" and rl["ended_by"] == "targets" and rl["checks"] == len(a["checks"])
    assert res.summary["window"]["strain_last"] == meta["sampling_strain"][2]


def dv_strain(meta: dict) -> float:
    dv = meta["derived"]
    return dv["steps_sample"] * dv["dt"] * dv["gamma_dot"]


def test_adaptive_run_that_cannot_meet_its_target_ends_at_the_cap(tmp_path):
    d = scene_dict(**{**ADAPTIVE, "strain": {**ADAPTIVE["strain"], "sampling": 1, "sampling_max": 2},
                      "target_error": {"mu": 1e-4}})
    meta = run_scene(Scene.from_dict(d), tmp_path)
    a = meta["adaptive"]
    assert a["ended_by"] == "cap" and a["unmet"] == ["mu"]
    assert meta["derived"]["step_end"] == a["cap_step_end"] and meta["sessions"][-1]["outcome"] == "done"
    assert dv_strain(meta) == pytest.approx(2.0, rel=1e-4)
    assert a["reached"]["mu"]["rel_se"] > 1e-4 and not a["reached"]["mu"]["met"]
    ts = read_timeseries(tmp_path / "timeseries.txt")
    # the cap need not be on the time-series grid (the stops before it are)
    assert 0 <= meta["derived"]["step_end"] - ts["step"][-1] < meta["derived"]["every_ts"]
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "analyse", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads((tmp_path / "summary.json").read_text())["run_length"]["ended_by"] == "cap"


def test_an_interrupted_extension_resumes_to_the_stop_it_had_planned(tmp_path):
    from test_lifecycle import start_run, wait_for
    scene_file = write_scene(tmp_path / "s.yaml", ADAPTIVE)
    rundir, work = tmp_path / "run", tmp_path / "run" / "incomplete"

    def extending():
        try:
            m = json.loads((work / "meta.json").read_text())
        except (OSError, ValueError):
            return None
        checks = m.get("adaptive", {}).get("checks", [])
        if not checks or checks[-1]["met"]:
            return None
        # a periodic checkpoint past the first check, inside the extension
        steps = [int(p.name.split(".")[1]) for p in work.glob("periodic.*.restart")]
        return max(steps, default=0) > checks[-1]["step"] and m
    proc = start_run(scene_file, rundir)
    m = wait_for(extending, 300, "a checkpoint inside the first extension")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    if proc.returncode == 0:
        pytest.skip("the run ended before the signal reached it")
    assert proc.returncode == 128 + signal.SIGTERM, err
    m = json.loads((work / "meta.json").read_text())
    planned = m["adaptive"]["checks"][-1]["next_stop_step"]
    stopped_at = m["checkpoint_step"]
    assert m["status"] == "interrupted" and stopped_at < planned
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "adaptive length" in r.stdout
    meta = json.loads((rundir / "meta.json").read_text())
    resumed = next(s for s in meta["sessions"] if s["resumed_from_step"] == stopped_at)
    # no check at the interruption: the resumed session runs on to the stop planned before it
    assert int(resumed["command"][resumed["command"].index("step_stop") + 1]) == planned
    assert stopped_at not in [c["step"] for c in meta["adaptive"]["checks"]]
    ts = read_timeseries(rundir / "timeseries.txt")
    assert (np.diff(ts["step"]) == meta["derived"]["every_ts"]).all()
    assert meta["adaptive"]["ended_by"] in ("targets", "cap")


def test_the_measured_section_of_docs_adaptive_is_generated_from_the_results():
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "bench"))
    import docs_adaptive
    text = docs_adaptive.PAGE.read_text()
    assert docs_adaptive.render(text) == text, "run python bench/docs_adaptive.py"
    assert (docs_adaptive.RESULTS / "adaptive.json").exists()


def test_a_sweep_config_makes_its_runs_adaptive_through_defaults():
    from shearcell.deck import render
    from shearcell.sweep import expand_config
    cfg = {"defaults": {**{k: v for k, v in ADAPTIVE.items() if k != "loading"}, "loading": {"protocol": "pressure"}},
           "sweeps": [{"name": "a", "product": {"loading.I": [0.1, 0.2]}}]}
    runs = expand_config(cfg, "sweep.yaml")
    assert set(runs) == {"a-I0.1", "a-I0.2"}
    for s in runs.values():
        p = render(s).params
        assert s.target_error == {"mu": 0.04, "phi": 0.003} and p["adaptive"]
        # the deck runs to the cap; the first check comes after strain.sampling
        assert p["steps_sample"] == s.steps_for_strain(12) and p["steps_sample_min"] == s.steps_for_strain(1)
        assert "variable step_stop          index" in render(s).text
    # a fixed-length scene's deck has none of it
    fixed = Scene.from_dict(scene_dict())
    assert not render(fixed).params["adaptive"] and "step_stop" not in render(fixed).text
