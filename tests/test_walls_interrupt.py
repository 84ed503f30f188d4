"""A walls run stopped by SIGTERM: the engine is dead and incomplete/meta.json says interrupted.
LAMMPS: stopped in the shear, it checkpoints and a second run resumes there, giving the frames of an
uninterrupted run; LIGGGHTS (no checkpoints) or a stop during compression: the second run starts
from the beginning."""
import json
import math
import os
import signal
import subprocess
import time

import numpy as np
import pytest

from shearcell.scene import Scene

from conftest import scene_dict

LONG = dict(geometry="walls", N=200, seed=11, loading={"protocol": "pressure", "I": 0.1},
            contact={"gammat_over_gamman": 0.0},   # the law both engines give alike
            strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 200},
            output={"timeseries_every": 0.02, "grains_every": 0.1, "contacts_every": 0.1},
            observables=["rheology"], walls={"core_margin": 3.0})


def engines_in(folder) -> list[int]:
    """Pids of live processes whose working directory is ``folder`` (the engine runs there)."""
    out = []
    for p in os.listdir("/proc"):
        if p.isdigit():
            try:
                if os.readlink(f"/proc/{p}/cwd") == str(folder) and alive(int(p)):
                    out.append(int(p))
            except OSError:
                continue
    return out


def alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except OSError:
        return False


def start_and_stop(scene_file, folder, when="log"):
    """Start ``shearcell run``, wait until the engine has logged its first thermo line (``when`` =
    "log") or written contacts (when = "sampling"), SIGTERM it."""
    proc = subprocess.Popen(["shearcell", "run", str(scene_file), "-o", str(folder)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    work = folder / "incomplete"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline:
        logs = list(work.glob("log.*.lammps")) if work.exists() else []
        ready = (logs and "Step" in logs[0].read_text(errors="replace") if when == "log"
                 else (work / "contacts.txt").exists() and (work / "contacts.txt").stat().st_size > 0)
        if ready and engines_in(work.resolve()):
            break
        time.sleep(0.1)
    engines = engines_in(work.resolve())
    assert engines, "the engine never started"
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    return proc.returncode, err, engines


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_sigterm_early_leaves_an_interrupted_walls_run_and_no_engine(engine, tmp_path):
    scene = Scene.from_dict(scene_dict(**LONG, engine=engine), "long.yaml")
    (tmp_path / "long.yaml").write_text(scene.to_yaml())
    folder = tmp_path / "run"
    rc, err, engines = start_and_stop(tmp_path / "long.yaml", folder)
    assert rc == 128 + signal.SIGTERM, err     # the signal's exit status
    assert "restarts from the beginning" in err
    assert not any(alive(p) for p in engines)
    meta = json.loads((folder / "incomplete" / "meta.json").read_text())
    assert meta["status"] == "interrupted" and meta["interruption"].startswith("stopped by SIGTERM")
    assert meta["checkpoint_step"] is None and meta["sessions"][-1]["outcome"] == "interrupted"
    assert not (folder / "meta.json").exists()
    log = next((folder / "incomplete").glob("log.*.lammps")).read_text(errors="replace")
    if engine == "lammps":      # it saw the stop file (fix halt) and stopped by itself, in the compression
        assert "SHEARCELL-STOPPED" in log and "during compression" in log and "killed" not in meta["interruption"]
    else:                       # LIGGGHTS cannot: killed at once
        assert "killed" in meta["interruption"]
    # again: a fresh start (nothing of the first session is kept), interrupted again
    first = meta["sessions"][0]["started"]
    rc, err, engines = start_and_stop(tmp_path / "long.yaml", folder)
    assert rc == 128 + signal.SIGTERM and not any(alive(p) for p in engines)
    meta = json.loads((folder / "incomplete" / "meta.json").read_text())
    assert len(meta["sessions"]) == 1 and meta["sessions"][0]["resumed_from_step"] is None
    assert meta["sessions"][0]["started"] >= first


SHORT = dict(LONG, N=300, strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 4},
             output={"timeseries_every": 0.001, "grains_every": 0.1, "contacts_every": 0.1})


def test_lammps_walls_run_stopped_in_the_shear_resumes_from_its_checkpoint(tmp_path):
    from shearcell.analysis.walls import walls_analysis
    from shearcell.run import run_scene
    scene = Scene.from_dict(scene_dict(**SHORT), "short.yaml")
    (tmp_path / "short.yaml").write_text(scene.to_yaml())
    folder = tmp_path / "run"
    rc, err, engines = start_and_stop(tmp_path / "short.yaml", folder, when="sampling")
    assert rc == 128 + signal.SIGTERM, err
    assert not any(alive(p) for p in engines)
    meta = json.loads((folder / "incomplete" / "meta.json").read_text())
    assert meta["status"] == "interrupted" and "killed" not in meta["interruption"]
    ckpt = meta["checkpoint_step"]
    assert ckpt > meta["derived"]["step_sample0"] and f"checkpoint at step {ckpt}" in err
    resumed = run_scene(scene, folder)
    assert resumed["status"] == "ok" and resumed["restarts"] == [ckpt] and len(resumed["sessions"]) == 2
    # the same run uninterrupted: the same frames and time series lines, once each
    ref_folder = tmp_path / "ref"
    assert run_scene(scene, ref_folder)["restarts"] == []
    a, b = walls_analysis(folder), walls_analysis(ref_folder)
    assert list(a.table["step"]) == list(b.table["step"])
    ts = [[int(line.split()[0]) for line in (f / "timeseries.txt").read_text().splitlines() if not line.startswith("#")]
          for f in (folder, ref_folder)]
    assert ts[0] == ts[1]
    # the resumed state is the checkpointed one: the first time-series line after the checkpoint (at
    # most 32 steps later) continues the uninterrupted run's
    rows = [np.loadtxt(f / "timeseries.txt", comments="#") for f in (folder, ref_folder)]
    k = int(np.searchsorted(rows[0][:, 0], ckpt, side="right"))
    assert np.all(rows[0][:k] == rows[1][:k])        # before it: the uninterrupted run's lines, exactly
    ra, rb = rows[0][k], rows[1][k]
    assert ra[0] == rb[0] <= ckpt + 32
    # the gap (a position: it integrates the wall's motion) to 1e-5; not the wall's forces: a resumed
    # session's first forces use the full-step velocities in the dashpots where an uninterrupted run
    # uses the half-step ones (LAMMPS velocity Verlet), a one-step transient of up to ~0.2 P measured
    assert abs(ra[3] - rb[3]) < 1e-5 * rb[3], (ra, rb)
    # and the same core within errors (mu, Z, C; the core phi's error of so short a run is too small:
    # the gap breathes slowly, and two runs sharing their start differ by ~2 of its standard errors)
    for key in ("mu", "Z", "C"):
        x, y = a.summary["observables"][key], b.summary["observables"][key]
        assert abs(x["value"] - y["value"]) < 3 * math.hypot(x["se"], y["se"]), (key, x, y)
