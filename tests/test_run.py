"""Real LAMMPS runs: pressure and shear-rate control, guards, failures, metadata, MPI."""
import hashlib
import json
import os
import signal
import subprocess

import numpy as np
import pytest

from shearcell.analysis.tables import RunNotUsable, load_meta, timeseries_row
from shearcell.analysis.timeseries import read_timeseries
from shearcell.run import RunFailed, RunRefused, run_scene
from shearcell.scene import Scene

from conftest import scene_dict, write_scene


def test_short_run_holds_pressure_and_true_shear_rate(steady_run):
    out, meta = steady_run
    row = timeseries_row(out)
    # looser than the benchmark (400 grains, 3 strain units), but real
    assert abs(row["P_yy"] - 1.0) < 0.05
    assert abs(row["gamma_dot_true"] / row["gamma_dot_imposed"] - 1) < 1e-3
    ts = read_timeseries(out / "timeseries.txt").window(1.5)
    assert np.std(ts["Pyy"]) / np.mean(ts["Pyy"]) < 0.3
    # L_y breathes under the barostat, yet the true rate stays imposed
    assert np.ptp(ts["ly"]) > 0
    assert np.nanmax(np.abs(ts.true_shear_rate_series()[1:] / 0.1 - 1)) < 0.01
    assert 0.7 < row["phi"] < 0.85 and 0.1 < row["mu"] < 0.6


def test_metadata_records_engine_deck_and_cost(steady_run):
    out, meta = steady_run
    m = json.loads((out / "meta.json").read_text())
    assert m["status"] == "ok" and m["engine"] == "lammps"
    assert m["engine_version"] == "LAMMPS (22 Jul 2025 - Update 4)"
    assert m["deck_sha256"] == hashlib.sha256((out / "in.shear").read_bytes()).hexdigest()
    assert m["mpi_ranks"] == 1 and m["mpi_ranks_in_log"] == 1
    assert m["cpu_seconds"] > 0 and m["wall_seconds"] > 0
    assert m["scene"]["loading"]["I"] == 0.1
    assert Scene.from_file(out / "scene.yaml").data == m["scene"]


def test_fixed_volume_run_keeps_packing_fraction(tmp_path):
    s = Scene.from_dict(scene_dict(loading={"protocol": "volume", "nu": 0.82, "gamma_dot": 0.1},
                                   strain={"compression": 10, "preparation": 0.2,
                                           "transient": 0.1, "sampling": 0.3}))
    run_scene(s, tmp_path)
    ts = read_timeseries(tmp_path / "timeseries.txt")
    assert np.allclose(ts["phi"], 0.82, rtol=1e-9)
    assert np.ptp(ts["ly"]) == 0
    assert ts.true_shear_rate() == pytest.approx(0.1, rel=1e-6)


def test_guards_stop_an_unstable_run(tmp_path):
    s = Scene.from_dict(scene_dict(contact={"kappa": 1e5}, timestep={"dt_over_tc": 0.7},
                                   strain={"compression": 20}))
    with pytest.raises(RunFailed) as exc:
        run_scene(s, tmp_path, allow_unsafe_dt=True)
    msg = str(exc.value)
    assert "guard guard_" in msg and "stopped the run at step" in msg
    # the failure record stays in the work folder; nothing is presented as a run
    assert not (tmp_path / "meta.json").exists() and not (tmp_path / "timeseries.txt").exists()
    meta = json.loads((tmp_path / "incomplete" / "meta.json").read_text())
    assert meta["status"] == "failed" and meta["failure"] in msg
    assert meta["sessions"][-1]["outcome"] == "failed"
    assert "Fix halt condition for fix-id guard_" in (tmp_path / "incomplete" / "log.1.lammps").read_text()
    # a failed run is not resumed: running it again is refused with the reason
    with pytest.raises(RunRefused, match="a run that failed"):
        run_scene(s, tmp_path, allow_unsafe_dt=True)
    with pytest.raises(RunNotUsable, match="run failed"):
        load_meta(tmp_path)


def test_cli_failed_run_quotes_the_lammps_error(tmp_path):
    # frictionless grains packed far beyond jamming at fixed volume: the box cannot hold them
    p = write_scene(tmp_path / "s.yaml", scene_dict(
        contact={"kappa": 10, "mu_p": 0}, loading={"protocol": "volume", "nu": 0.95, "gamma_dot": 0.1},
        guards={"overlap_max": 0.01}, strain={"compression": 3}))
    r = subprocess.run(["shearcell", "run", str(p), "-o", str(tmp_path / "r")],
                       capture_output=True, text=True)
    # refused before anything runs, naming the field
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "field 'loading.nu' = 0.95 is above the jamming packing" in r.stderr
    assert not (tmp_path / "r" / "log.lammps").exists()
    # forced through, the overlap guard stops it
    r = subprocess.run(["shearcell", "run", str(p), "-o", str(tmp_path / "r"), "--unsafe-dt"],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "guard guard_overlap stopped the run" in r.stderr
    assert "largest overlap delta/d" in r.stderr


def test_two_mpi_ranks(tmp_path):
    s = Scene.from_dict(scene_dict(strain={"compression": 3, "preparation": 0.05,
                                           "transient": 0.0, "sampling": 0.1}))
    meta = run_scene(s, tmp_path, np=2)
    assert meta["mpi_ranks"] == 2 and meta["mpi_ranks_in_log"] == 2
    assert "1 by 2 by 1 MPI processor grid" in (tmp_path / "log.lammps").read_text() or \
        "2 by 1 by 1 MPI processor grid" in (tmp_path / "log.lammps").read_text()


# a launcher that fails on its first ``n`` launches before "the engine" writes a line, then starts
FLAKY_START = ('n=$(cat launches 2>/dev/null || echo 0); echo $((n + 1)) > launches; '
               'if [ "$n" -lt "$FAILS" ]; then echo "Abort(1) on node 1: Fatal error in MPI_Init"; exit 15; fi; '
               'echo "LAMMPS (test)" > log; exit "$RC"')


@pytest.mark.parametrize("fails, rc, launches, failed", [(2, 0, 3, 2), (5, 0, 3, 2), (0, 7, 1, 0)])
def test_a_launch_that_fails_before_the_engine_starts_is_launched_again(tmp_path, fails, rc, launches, failed):
    """A real process: launches that fail before the log has a line are repeated (up to 3), and
    what each printed is kept; one that fails after it started is not repeated."""
    from shearcell.engine import supervise_start
    started = lambda: (tmp_path / "log").exists()          # noqa: E731
    env = dict(os.environ, FAILS=str(fails), RC=str(rc))
    out, failures = supervise_start(["sh", "-c", FLAKY_START], tmp_path, tmp_path / "out.txt", started,
                                    attempts=3, pause=0.1, env=env)
    assert int((tmp_path / "launches").read_text()) == launches
    assert len(failures) == failed
    assert all(f["returncode"] == 15 and f["output"] == "Abort(1) on node 1: Fatal error in MPI_Init"
               for f in failures)
    assert out.returncode == (15 if fails >= 3 else rc)


def test_an_engine_killed_without_an_error_line_is_reported_with_what_the_launcher_said(tmp_path):
    """One of two ranks killed (as an out-of-memory killer would): the run fails once (it had
    started, so it is not launched again) and the message quotes the end of engine.out, where
    MPICH's mpirun names the signal."""
    from test_lifecycle import engine_processes, wait_for
    p = write_scene(tmp_path / "s.yaml", scene_dict(strain={"compression": 3, "preparation": 0.05,
                                                            "transient": 0.0, "sampling": 50}))
    run = tmp_path / "r"
    proc = subprocess.Popen(["shearcell", "run", str(p), "-o", str(run), "--np", "2"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    log = run / "incomplete" / "log.1.lammps"
    wait_for(lambda: log.exists() and "Step" in log.read_text(), 120, "the engine to start")
    ranks = [pid for pid in engine_processes(run) if os.readlink(f"/proc/{pid}/exe").endswith("lmp")]
    assert len(ranks) == 2, ranks
    os.kill(ranks[1], signal.SIGKILL)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode == 1 and "Traceback" not in err, err
    assert "without an ERROR line; the end of" in err and "engine.out" in err, err
    assert "Killed (signal 9)" in err, err
    meta = json.loads((run / "incomplete" / "meta.json").read_text())
    assert meta["status"] == "failed" and "launch_failures" not in meta["sessions"][-1]
