"""A sweep rerun after a scene change and interrupted never reports the old scene: the analysis of
a run is out of date as soon as the run is being replaced (issue: Snakemake deletes the run's files
when the job starts, not the analysis's, and a missing input does not make an output stale)."""
import csv
import json
import os
import signal
import subprocess

import pytest
import yaml

from conftest import snakemake_command
from test_lifecycle import LIFE, checkpoint_after, engine_processes, wait_for


def sweep_config(mu_p: float, runs: int) -> dict:
    defaults = dict(LIFE, contact=dict(LIFE["contact"], mu_p=mu_p))
    return {"results": "out", "defaults": defaults,
            "sweeps": [{"name": "s", "product": {"seed": [11, 12][:runs]}}]}


def table(path) -> dict:
    with open(path) as fh:
        return {row["run"]: row for row in csv.DictReader(fh)}


@pytest.mark.parametrize("runs", [1, 2])
def test_a_rerun_after_a_scene_change_stopped_midway_resumes_and_reports_the_new_scene(tmp_path, runs):
    names = [f"s-seed{s}" for s in (11, 12)[:runs]]
    out = tmp_path / "out"
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(sweep_config(0.5, runs)))
    cmd, env = snakemake_command(tmp_path, "c.yaml", "out/summary.csv")
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    before = table(out / "summary.csv")
    assert {float(before[n]["mu_p"]) for n in names} == {0.5}
    # the scene changes; the rerun is stopped (Ctrl-C: SIGINT to the process group) once a run
    # has written a checkpoint inside the shear stage
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(sweep_config(0.3, runs)))
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    works = [out / "runs" / n / "incomplete" for n in names]
    wait_for(lambda: any(w.exists() and checkpoint_after(w, 20000)() for w in works), 180,
             "a shear checkpoint of the replacing run")
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    wait_for(lambda: not engine_processes(tmp_path), 30, "no engine left after Ctrl-C")
    stopped = [n for n, w in zip(names, works) if (w / "meta.json").exists()
               and json.loads((w / "meta.json").read_text())["status"] == "interrupted"]
    assert stopped, err[-3000:]
    for n in stopped:                        # the analysis of the run being replaced is gone
        assert not (out / "runs" / n / "meta.json").exists()
        assert not (out / "runs" / n / "summary.json").exists()
    # the next rerun resumes the stopped runs and reports the new scene only
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    assert "Nothing to be done" not in r.stderr + r.stdout
    after = table(out / "summary.csv")
    assert sorted(after) == sorted(names)
    for n in names:
        assert float(after[n]["mu_p"]) == 0.3, (n, after[n]["mu_p"])
        meta = json.loads((out / "runs" / n / "meta.json").read_text())
        assert meta["status"] == "ok" and meta["scene"]["contact"]["mu_p"] == 0.3
        if n in stopped:                     # resumed from its checkpoint, not started over
            assert len(meta["restarts"]) == 1 and len(meta["sessions"]) == 2, meta["sessions"]
        assert after[n]["mu"] != before[n]["mu"]
