"""Every step count and output interval a deck will hold fits LAMMPS's 32-bit integers: checked
by ``shearcell check`` and ``shearcell run`` before anything runs, naming the scene field."""
import subprocess
import sys

import pytest

from shearcell.check import check_scene
from shearcell.deck import DECK_INTEGERS, MAX_RUN_STEPS, DeckError, render
from shearcell.scene import Scene

from conftest import scene_dict, write_scene

SLOW = scene_dict(loading={"protocol": "pressure", "I": 1.0e-6},
                  strain={"compression": 5, "preparation": 0.01, "transient": 0.0, "sampling": 1.0},
                  output={"timeseries_every": 0.01, "grains_every": 1, "contacts_every": 1},
                  observables=["rheology"])


def steps_per_strain(data: dict) -> float:
    s = Scene.from_dict(data)
    return 1.0 / (s.gamma_dot * s.dt)


def test_an_output_interval_above_the_limit_is_refused_by_check_and_run(tmp_path):
    # I = 1e-6: one strain is 3.1e9 steps, so grains every strain 1 does not fit a dump command
    assert steps_per_strain(SLOW) > MAX_RUN_STEPS
    report = check_scene(Scene.from_dict(SLOW))
    assert report.refused
    fields = [r for r in report.refusals if "more than LAMMPS takes" in r]
    assert any("'output.grains_every' = 1 is " in r for r in fields), report.refusals
    assert any("'output.contacts_every' = 1 is " in r for r in fields), report.refusals
    with pytest.raises(DeckError, match="output.grains_every"):
        render(Scene.from_dict(SLOW))
    scene = write_scene(tmp_path / "slow.yaml", SLOW)
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "check", str(scene)], capture_output=True, text=True)
    assert r.returncode != 0 and "REFUSED" in r.stdout and "output.grains_every" in r.stdout, r.stdout
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene), "-o", str(tmp_path / "run")],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "output.grains_every" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert not (tmp_path / "run").exists()          # refused before anything was written


def test_the_limit_is_the_deck_integer_not_the_scene_interval():
    """The thermo interval is 10 time-series intervals: a timeseries_every whose own step count
    fits but whose thermo interval does not is refused, naming timeseries_every."""
    per = steps_per_strain(SLOW)
    ok = dict(SLOW, output={"timeseries_every": 0.05, "grains_every": 0.05, "contacts_every": 0.05})
    p = render(Scene.from_dict(ok)).params
    assert all(p[k] <= MAX_RUN_STEPS for k in DECK_INTEGERS if isinstance(p.get(k), int))
    assert not [r for r in check_scene(Scene.from_dict(ok)).refusals if "more than LAMMPS takes" in r]
    ts = 0.5 * MAX_RUN_STEPS / per           # every_ts fits, 10 x every_ts does not
    bad = dict(SLOW, output={"timeseries_every": ts, "grains_every": 0.05, "contacts_every": 0.05})
    refusals = [r for r in check_scene(Scene.from_dict(bad)).refusals if "more than LAMMPS takes" in r]
    assert len(refusals) == 1 and "'output.timeseries_every'" in refusals[0] and "every_thermo" in refusals[0]
