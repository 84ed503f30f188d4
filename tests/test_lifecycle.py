"""The run lifecycle with the real engine: checkpoints, resume, signals, folders that never lie."""
import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from shearcell.analysis.readers import DumpReader
from shearcell.analysis.tables import timeseries_row
from shearcell.analysis.timeseries import read_timeseries
from shearcell.deck import MAX_RUN_STEPS, DeckError, render
from shearcell.engine import find_executable
from shearcell.outputs import binary_frame_spans
from shearcell.packing import make_packing
from shearcell.run import RunRefused, run_scene
from shearcell.scene import Scene

from conftest import scene_dict, write_scene

LIFE = scene_dict(
    N=300, strain={"compression": 5, "preparation": 0.3, "transient": 0.1, "sampling": 1.4},
    output={"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05,
            "checkpoint_every": 0.2},
    observables=["rheology"])


def engine_processes(folder: Path) -> list[int]:
    """Live processes whose working directory is inside ``folder`` (the engine runs there)."""
    found = []
    for pid in filter(str.isdigit, os.listdir("/proc")):
        try:
            cwd = os.readlink(f"/proc/{pid}/cwd")
            state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z" and cwd.startswith(str(folder)):
            found.append(int(pid))
    return found


def wait_for(predicate, seconds: float, what: str):
    t0 = time.monotonic()
    while time.monotonic() - t0 < seconds:
        value = predicate()
        if value:
            return value
        time.sleep(0.02)
    raise AssertionError(f"timed out after {seconds} s waiting for {what}")


def checkpoint_after(work: Path, step: int):
    def check():
        steps = [int(p.name.split(".")[1]) for p in [*work.glob("checkpoint.*.restart"), *work.glob("periodic.*.restart")]]
        return max(steps, default=0) > step and max(steps)
    return check


def start_run(scene_file: Path, rundir: Path, *extra) -> subprocess.Popen:
    return subprocess.Popen([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o",
                             str(rundir), *extra], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True)


def frame_steps(rundir: Path) -> dict:
    ts = np.loadtxt(rundir / "timeseries.txt", ndmin=2)
    return {"grains": [s for s, _, _ in binary_frame_spans(rundir / "grains.bin")],
            "contacts": [f.step for f in DumpReader(rundir / "contacts.txt", kind="entries")],
            "timeseries": ts[:, 0].astype(int).tolist()}


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    meta = run_scene(Scene.from_dict(LIFE), out)
    return out, meta


def test_segments_end_with_checkpoints(uninterrupted):
    out, meta = uninterrupted
    assert meta["status"] == "ok" and meta["restarts"] == [] and len(meta["sessions"]) == 1
    d = meta["derived"]
    # one run command for the shear (each setup disturbs the ghosts' velocities), checkpoints
    # written during it every checkpoint_every of strain
    assert d["n_segments"] == 1 and meta["segment_ends"] == [d["step_end"]]
    assert d["every_checkpoint"] == round(0.2 / (d["gamma_dot"] * d["dt"]))
    log = (out / "log.lammps").read_text()
    printed = [int(line.split()[-1]) for line in log.splitlines() if line.startswith("SHEARCELL-CHECKPOINT")]
    assert printed == [d["steps_compress"], d["step_end"]]
    assert f"restart         {d['every_checkpoint']} periodic.*.restart" in (out / "in.shear").read_text()
    assert not list(out.glob("checkpoint.*")) and not list(out.glob("periodic.*"))
    assert (out / "final.restart").exists()
    # one time-series line per interval, no setup repeats at the segment boundaries
    steps = frame_steps(out)["timeseries"]
    assert steps == sorted(set(steps)) and len(steps) == len(range(steps[0], steps[-1] + 1, d["every_ts"]))
    # every file of the run is recorded with its hash
    for name, rec in meta["files"].items():
        assert rec["bytes"] == (out / name).stat().st_size, name


def test_sigterm_checkpoints_and_resume_loses_and_doubles_no_frame(uninterrupted, tmp_path):
    ref, ref_meta = uninterrupted
    scene_file = write_scene(tmp_path / "s.yaml", LIFE)
    rundir = tmp_path / "run"
    proc = start_run(scene_file, rundir)
    work = rundir / "incomplete"
    shear0 = ref_meta["derived"]["steps_compress"]
    wait_for(checkpoint_after(work, shear0), 120, "a checkpoint inside the shear stage")
    time.sleep(0.3)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert "interrupted: stopped by SIGTERM; checkpoint at step" in err and "Traceback" not in err
    assert engine_processes(rundir) == []
    m = json.loads((work / "meta.json").read_text())
    assert m["status"] == "interrupted" and m["checkpoint_step"] > shear0
    assert m["sessions"][0]["outcome"] == "interrupted"
    assert not (rundir / "meta.json").exists()        # nothing presented as a result
    # the same command resumes from that checkpoint
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads((rundir / "meta.json").read_text())
    assert meta["restarts"] == [m["checkpoint_step"]] and len(meta["sessions"]) == 2
    assert frame_steps(rundir) == frame_steps(ref)
    assert not work.exists()
    # statistics agree with the uninterrupted run within their errors
    a, b = timeseries_row(rundir), timeseries_row(ref)
    for key in ("P_yy", "mu", "phi"):
        assert abs(a[key] - b[key]) < 4 * math.hypot(a[key + "_se"], b[key + "_se"]), key


def test_walltime_limit_stops_cleanly_and_the_next_job_finishes(uninterrupted, tmp_path):
    ref, _ = uninterrupted
    scene_file = write_scene(tmp_path / "s.yaml", LIFE)
    rundir = tmp_path / "run"
    # 6 s of wall time: the engine stops itself (timer timeout) 5 s before, at about 1 s
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir),
                        "--walltime", "6"], capture_output=True, text=True)
    assert r.returncode == 75, r.stderr
    assert "stopped before the wall-time limit" in r.stderr
    m = json.loads((rundir / "incomplete" / "meta.json").read_text())
    assert m["status"] == "interrupted" and m["sessions"][0]["walltime_seconds"] == 6
    assert "Wall time limit reached" in (rundir / "incomplete" / "log.1.lammps").read_text()
    for _ in range(10):
        r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir),
                            "--walltime", "8"], capture_output=True, text=True)
        if r.returncode == 0:
            break
        assert r.returncode == 75, r.stderr
    assert r.returncode == 0
    meta = json.loads((rundir / "meta.json").read_text())
    assert len(meta["sessions"]) >= 2 and len(meta["restarts"]) == len(meta["sessions"]) - 1
    assert frame_steps(rundir) == frame_steps(ref)


@pytest.mark.parametrize("np_", [1, 2])
def test_sigkill_of_the_workflow_leaves_no_engine_and_the_run_resumes(tmp_path, np_):
    scene_file = write_scene(tmp_path / "s.yaml", LIFE)
    rundir = tmp_path / "run"
    proc = start_run(scene_file, rundir, "--np", str(np_))
    work = rundir / "incomplete"
    wait_for(lambda: engine_processes(work), 60, "the engine to start")
    wait_for(checkpoint_after(work, 0), 120, "the first checkpoint")
    proc.kill()
    proc.communicate()
    # PR_SET_PDEATHSIG: the engine (and, with MPI, every rank) dies with the workflow
    wait_for(lambda: not engine_processes(rundir), 10, "the engine to die with its parent")
    m = json.loads((work / "meta.json").read_text())
    assert m["status"] == "running"                      # it could not say more: it was killed
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir),
                        "--np", str(np_)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads((rundir / "meta.json").read_text())
    assert meta["restarts"] and meta["mpi_ranks_in_log"] == np_


def test_folders_are_never_clobbered(uninterrupted, tmp_path):
    ref, ref_meta = uninterrupted
    s = Scene.from_dict(LIFE)
    # a folder of the user's own files is refused, and with --force they survive
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    (user / "log.lammps").write_text("my own log")
    with pytest.raises(RunRefused, match=r"not a shearcell run folder \(it holds log.lammps, notes.txt\)"):
        run_scene(s, user)
    assert sorted(p.name for p in user.iterdir()) == ["log.lammps", "notes.txt"]
    # the CLI says the same without a traceback
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(write_scene(tmp_path / "s.yaml", LIFE)),
                        "-o", str(user)], capture_output=True, text=True)
    assert r.returncode == 1 and "not a shearcell run folder" in r.stderr and "Traceback" not in r.stderr
    # the same scene again into a complete run: nothing to do, nothing touched
    before = (ref / "meta.json").read_text()
    assert run_scene(s, ref)["already_complete"] and (ref / "meta.json").read_text() == before
    # another scene into an analysed run: refused, with the difference named
    (ref / "summary.json").write_text("{}")
    other = Scene.from_dict(dict(LIFE, loading={"protocol": "pressure", "I": 0.2}))
    with pytest.raises(RunRefused, match=r"another scene \(loading.I: 0.1 -> 0.2\)"):
        run_scene(other, ref)
    assert (ref / "meta.json").read_text() == before and (ref / "summary.json").exists()


def test_force_keeps_files_the_workflow_did_not_write(tmp_path):
    user = tmp_path / "user"
    user.mkdir()
    (user / "notes.txt").write_text("mine")
    (user / "log.lammps").write_text("my own log")
    s = Scene.from_dict(scene_dict(strain={"compression": 2, "preparation": 0.05, "transient": 0.0,
                                           "sampling": 0.05}))
    run_scene(s, user, force=True)
    assert (user / "notes.txt").read_text() == "mine"
    assert (user / "log.lammps.before-shearcell").read_text() == "my own log"
    assert json.loads((user / "meta.json").read_text())["status"] == "ok"


def test_a_failed_replacement_keeps_the_previous_good_run(tmp_path):
    s = Scene.from_dict(scene_dict(strain={"compression": 2, "preparation": 0.05, "transient": 0.0,
                                           "sampling": 0.05}))
    run_scene(s, tmp_path)
    good = (tmp_path / "meta.json").read_text()
    bad = Scene.from_dict(scene_dict(contact={"kappa": 1e5}, timestep={"dt_over_tc": 0.7},
                                     strain={"compression": 20}))
    with pytest.raises(Exception, match="guard"):
        run_scene(bad, tmp_path, allow_unsafe_dt=True, force=True)
    assert (tmp_path / "meta.json").read_text() == good and (tmp_path / "timeseries.txt").exists()


def test_no_run_command_exceeds_the_engine_limit():
    # I = 1e-6 needs ~10^10 shear steps: segments of at most 2^31 - 1 steps, refused nowhere
    s = Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 1e-6},
                                   strain={"compression": 1, "preparation": 0.0, "transient": 0.0,
                                           "sampling": 1.0},
                                   output={"checkpoint_every": 1e3}))
    d = render(s)
    p = d.params
    assert p["steps_shear"] > MAX_RUN_STEPS and p["segment_steps"] <= MAX_RUN_STEPS
    ends = [p["steps_compress"], *d.segment_ends]
    assert max(np.diff(ends)) <= MAX_RUN_STEPS and ends[-1] == p["step_end"]
    # a compression too long for one run command is refused before anything runs
    long = Scene.from_dict(scene_dict(contact={"kappa": 1e9}, strain={"compression": 1e4}))
    with pytest.raises(DeckError, match=r"field 'strain.compression'"):
        render(long)


def test_packing_is_the_same_for_any_number_of_ranks(tmp_path):
    s = Scene.from_dict(scene_dict(N=500, polydispersity={"width": 0.4}))
    pk = make_packing(s.N, 2, s.d_min, s.d_max, s.mean_grain_volume, 7)
    again = make_packing(s.N, 2, s.d_min, s.d_max, s.mean_grain_volume, 7)
    assert np.array_equal(pk.positions, again.positions) and np.array_equal(pk.diameters, again.diameters)
    # no two grains overlap and all lie in the box
    from scipy.spatial import cKDTree
    pairs = cKDTree(pk.positions[:, :2]).query_pairs(s.d_max)
    for i, j in pairs:
        assert np.linalg.norm(pk.positions[i] - pk.positions[j]) >= 0.5 * (pk.diameters[i] + pk.diameters[j])
    assert (pk.positions[:, :2] > 0).all() and (pk.positions[:, :2] < pk.L0).all()
    assert np.ptp(pk.diameters) > 0.7
    # LAMMPS reads the same grains on 1 and on 2 ranks
    pk.write_data(tmp_path / "grains.data")
    (tmp_path / "in.read").write_text(
        "units lj\ndimension 2\natom_style sphere\nboundary p p p\nread_data grains.data\n"
        "write_dump all custom initial.np${np}.txt id diameter x y z modify sort id format float %.17g\n")
    for np_ in (1, 2):
        cmd = [find_executable("lmp"), "-in", "in.read", "-var", "np", str(np_), "-log", "none", "-screen", "none"]
        if np_ > 1:
            cmd = [find_executable("mpirun"), "-np", "2", *cmd]
        subprocess.run(cmd, cwd=tmp_path, check=True)
    one = np.loadtxt(tmp_path / "initial.np1.txt", skiprows=9)
    two = np.loadtxt(tmp_path / "initial.np2.txt", skiprows=9)
    assert np.array_equal(one, two)
    assert np.array_equal(one[:, 1], pk.diameters)
    assert np.allclose(one[:, 2:4], pk.positions[:, :2], rtol=0, atol=1e-12)   # LAMMPS remaps into the box
    # a different seed gives other grains
    assert not np.array_equal(make_packing(s.N, 2, s.d_min, s.d_max, s.mean_grain_volume, 8).diameters,
                              pk.diameters)


def test_summary_knows_its_run_and_gather_refuses_another(uninterrupted, tmp_path):
    import shutil
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.analysis.gather import gather
    from shearcell.analysis.tables import RunNotUsable
    ref, meta = uninterrupted
    run = tmp_path / "run"
    shutil.copytree(ref, run)
    analyse_rundir(run).write(run)
    s = json.loads((run / "summary.json").read_text())
    prov = s["provenance"]
    assert prov["deck_sha256"] == meta["deck_sha256"] and prov["scene_sha256"] == meta["scene_sha256"]
    assert {i["path"] for i in prov["inputs"]} == {"timeseries.txt", "grains.bin", "contacts.txt"}
    assert all(i["sha256"] == meta["files"][i["path"]]["sha256"] for i in prov["inputs"])
    # an uninterrupted run has no run setup inside its window (resumed ones: tests/test_slurm.py)
    assert s["run_setups"]["setup_steps"] == [] and "no run setup" in s["run_setups"]["verdict"]
    gather([run], tmp_path / "ok.csv")
    # the run is replaced by another scene's run while the old summary stays behind
    analysis_files = [*json.loads((run / "manifest.json").read_text())["files"], "manifest.json"]
    old = {n: (run / n).read_bytes() for n in analysis_files}
    other = Scene.from_dict(dict(LIFE, loading={"protocol": "pressure", "I": 0.2},
                                 strain={"compression": 2, "preparation": 0.05, "transient": 0.0,
                                         "sampling": 0.1}))
    run_scene(other, run, force=True)
    assert not (run / "summary.json").exists()           # the swap removed the stale analysis
    for n, data in old.items():                          # the old analysis put back whole
        (run / n).write_bytes(data)
    with pytest.raises(RunNotUsable, match="summary.json was computed from another run"):
        gather([run], tmp_path / "bad.csv")
    assert not (tmp_path / "bad.csv").exists()
    # a dump changed after the run is refused by the analysis, naming the file
    with open(run / "timeseries.txt", "a") as fh:
        fh.write("# appended by hand\n")
    with pytest.raises(RunNotUsable, match=r"timeseries.txt: \d+ bytes, but the run wrote"):
        analyse_rundir(run)


def _workflow_at_a_shear_checkpoint(tmp_path):
    """The project's Snakefile running LIFE in ``tmp_path``, in its own process group (as a
    terminal's foreground job: Ctrl-C reaches the whole group), once the run has written a
    checkpoint in the shear stage: (process, command, environment, the run's work folder)."""
    import yaml
    from conftest import snakemake_command
    cfg = {"results": "out", "scenes": [dict(LIFE, name="life")]}
    (tmp_path / "c.yaml").write_text(yaml.safe_dump(cfg))
    cmd, env = snakemake_command(tmp_path, "c.yaml", "out/runs/life/meta.json")
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    work = tmp_path / "out" / "runs" / "life" / "incomplete"
    wait_for(lambda: work.exists() and checkpoint_after(work, 20000)(), 120, "a shear checkpoint")
    return proc, cmd, env, work


def test_ctrl_c_of_snakemake_stops_the_engine_and_the_rerun_resumes(tmp_path):
    proc, cmd, env, work = _workflow_at_a_shear_checkpoint(tmp_path)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=120)
    wait_for(lambda: not engine_processes(tmp_path), 30, "no engine left after Ctrl-C")
    listing = sorted(str(p.relative_to(tmp_path)) for p in (tmp_path / "out").rglob("*"))
    assert (work / "meta.json").exists(), (listing, err[-3000:])
    m = json.loads((work / "meta.json").read_text())
    assert m["status"] == "interrupted" and m["checkpoint_step"], (m.get("status"), err[-3000:])
    r = subprocess.run(cmd, env=env, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    meta = json.loads((tmp_path / "out" / "runs" / "life" / "meta.json").read_text())
    assert meta["restarts"] == [m["checkpoint_step"]]


def test_a_run_stopped_by_a_signal_is_not_resumed_by_a_retry_of_its_job(tmp_path):
    """Snakemake retries a failed job (the rule's retries: the attempts of a cluster run), also a
    job that ended by a user's Ctrl-C before Snakemake handled its own interrupt (seen once: the
    workflow then resumed and finished the run the user stopped). A retry inside the same
    Snakemake invocation must not resume a run a signal stopped; the run's own process is stopped
    here, so the workflow must end failed with the run interrupted after one session."""
    proc, cmd, env, work = _workflow_at_a_shear_checkpoint(tmp_path)

    def shearcell_run():
        for pid in filter(str.isdigit, os.listdir("/proc")):
            try:
                argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
                session = os.getsid(int(pid))
            except OSError:
                continue
            # only the workflow's own: started in its session (another user's run is left alone)
            if any(a.endswith(b"shearcell") for a in argv) and b"run" in argv and session == proc.pid:
                return int(pid)
    os.kill(wait_for(shearcell_run, 30, "the shearcell run process"), signal.SIGTERM)
    _, err = proc.communicate(timeout=120)
    assert proc.returncode != 0, err[-2000:]
    if "Trying to restart" in err:
        assert "not resumed by its retry" in err, err[-2000:]
    m = json.loads((work / "meta.json").read_text())
    assert m["status"] == "interrupted" and len(m["sessions"]) == 1, (m["status"], len(m["sessions"]))


def stop_in_shear_and_resume(scene: dict, tmp_path: Path) -> tuple[Path, dict, int]:
    """Run ``scene``, SIGTERM it after its first checkpoint inside the shear, resume it."""
    scene_file = write_scene(tmp_path / "s.yaml", scene)
    rundir = tmp_path / "run"
    shear0 = render(Scene.from_dict(scene)).params["steps_compress"]
    proc = start_run(scene_file, rundir)
    wait_for(checkpoint_after(rundir / "incomplete", shear0), 120, "a checkpoint inside the shear stage")
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 128 + signal.SIGTERM, err
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads((rundir / "meta.json").read_text())
    assert len(meta["restarts"]) == 1 and len(meta["sessions"]) == 2
    return rundir, meta, meta["restarts"][0]


def test_a_resumed_fixed_volume_run_moves_its_grains(tmp_path):
    scene = {**LIFE, "loading": {"protocol": "volume", "nu": 0.8, "gamma_dot": 0.1}}
    rundir, meta, resumed = stop_in_shear_and_resume(scene, tmp_path)
    frames = [f for f in DumpReader(rundir / "grains.bin") if f.step > resumed]
    assert len(frames) >= 2
    moved = np.abs(frames[-1]["x"] - frames[0]["x"])
    assert np.median(moved) > 1e-3           # the grains are integrated after the resume
    ts = read_timeseries(rundir / "timeseries.txt")
    assert np.allclose(ts["phi"], 0.8, rtol=1e-9)


def test_rate_control_holds_p_yy_and_the_true_rate_across_a_resume(tmp_path):
    scene = {**LIFE, "N": 400, "loading": {"protocol": "pressure", "I": 0.05, "control": "rate"},
             "strain": {"compression": 20, "preparation": 1, "transient": 0.5, "sampling": 2}}
    scene["output"] = {**LIFE["output"], "checkpoint_every": 0.5}
    rundir, meta, resumed = stop_in_shear_and_resume(scene, tmp_path)
    text = (rundir / "in.shear").read_text()
    assert "deform/pressure" in text and "nph/sphere y" not in text
    row = timeseries_row(rundir)
    assert abs(row["P_yy"] - 1.0) < 0.05
    assert abs(row["gamma_dot_true"] / row["gamma_dot_imposed"] - 1) < 1e-3
    ts = read_timeseries(rundir / "timeseries.txt").window(1.5)
    after = np.asarray(ts["step"]) > resumed
    assert after.sum() > 20 and abs(np.mean(np.asarray(ts["Pyy"])[after]) - 1.0) < 0.05
    assert np.std(ts["Pyy"]) / np.mean(ts["Pyy"]) < 0.3 and np.ptp(ts["ly"]) > 0
    assert np.nanmax(np.abs(ts.true_shear_rate_series()[1:] / meta["derived"]["gamma_dot"] - 1)) < 0.01


def test_force_moves_a_foreign_incomplete_folder_aside(tmp_path):
    (tmp_path / "incomplete").mkdir()
    (tmp_path / "incomplete" / "mine.txt").write_text("mine")
    s = Scene.from_dict(scene_dict(strain={"compression": 2, "preparation": 0.05, "transient": 0.0,
                                           "sampling": 0.05}))
    with pytest.raises(RunRefused, match="holds no shearcell run record"):
        run_scene(s, tmp_path)
    run_scene(s, tmp_path, force=True)
    assert (tmp_path / "incomplete.before-shearcell" / "mine.txt").read_text() == "mine"
