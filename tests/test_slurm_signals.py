"""SLURM's signals reach the workflow, not the engine: ``scancel`` and a time limit shortened while
the job runs end in a checkpoint at the step reached (not the last periodic one), and the resumed
run loses and doubles no frame. Real jobs on the private cluster of tests/slurm_cluster.py."""
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import yaml

from shearcell.analysis.readers import DumpReader
from shearcell.deck import render
from shearcell.engine import launch_prefix
from shearcell.plan import job_resources
from shearcell.outputs import binary_frame_spans
from shearcell.scene import Scene

from conftest import REPO, scene_dict
from test_lifecycle import checkpoint_after, engine_processes, wait_for
from test_slurm import cluster, expected_steps, on_cluster, snakemake  # noqa: F401 (the fixture)

SIG = scene_dict(
    N=200, seed=4, strain={"compression": 5, "preparation": 0.2, "transient": 0.1, "sampling": 1.2},
    output={"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05, "checkpoint_every": 0.25},
    observables=["rheology"])


def frames(run) -> dict:
    return {"grains": [s for s, _, _ in binary_frame_spans(run / "grains.bin")],
            "contacts": [f.step for f in DumpReader(run / "contacts.txt", kind="entries")],
            "timeseries": np.loadtxt(run / "timeseries.txt", ndmin=2)[:, 0].astype(int).tolist()}


def last_series_step(work) -> int:
    try:
        lines = (work / "timeseries.txt").read_text().splitlines()
    except OSError:
        return -1
    return max((int(line.split()[0]) for line in lines[-3:] if line.strip() and not line.startswith("#")), default=-1)


def past_a_shear_checkpoint(work, shear0: int, every_ts: int):
    """The newest whole checkpoint inside the shear, once the time series is 3 records past it."""
    def check():
        step = work.exists() and checkpoint_after(work, shear0)()
        return step and last_series_step(work) > step + 3 * every_ts and step
    return check


def job_gone(c, job: str):
    return lambda: not subprocess.run(["squeue", "-h", "-j", job], env=c.env, capture_output=True,
                                      text=True).stdout.strip()


@pytest.mark.parametrize("ranks", [1, 2])
def test_scancel_checkpoints_at_the_step_reached(cluster, tmp_path, ranks):
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(SIG))
    run, work = tmp_path / "run", tmp_path / "run" / "incomplete"
    p = render(Scene.from_dict(SIG)).params
    script = tmp_path / "job.sh"
    script.write_text(f"#!/bin/sh\nexport PATH={os.path.dirname(sys.executable)}:$PATH\n"
                      f"exec shearcell run {scene} -o {run} --np {ranks}\n")
    job = subprocess.run(["sbatch", "--parsable", "-n", str(ranks), "-t", "20", "-o", str(tmp_path / "job.out"),
                          str(script)], env=cluster.env, capture_output=True, text=True, check=True).stdout.strip()
    periodic = wait_for(past_a_shear_checkpoint(work, p["steps_compress"], p["every_ts"]), 600,
                        "a shear checkpoint and three time-series records after it")
    reached = last_series_step(work)
    subprocess.run(["scancel", job], env=cluster.env, check=True)
    wait_for(job_gone(cluster, job), 60, "the cancelled job to end")
    wait_for(lambda: not engine_processes(tmp_path), 30, "no engine left")
    m = json.loads((work / "meta.json").read_text())
    s = m["sessions"][-1]
    out = (tmp_path / "job.out").read_text()
    assert m["status"] == "interrupted" and s["stop_signal"] == "SIGTERM", (m["status"], out)
    assert s["launcher"] == ("serial" if ranks == 1 else "mpirun") and s["returncode"] == 0, (s, out)
    # the checkpoint is at the step reached, past the periodic one and the records seen
    assert m["checkpoint_step"] >= reached > periodic, (m["checkpoint_step"], reached, periodic)
    assert (work / f"checkpoint.{m['checkpoint_step']}.restart").exists()
    # resumed outside SLURM: from that step, every frame once
    r = subprocess.run([sys.executable, "-m", "shearcell.cli", "run", str(scene), "-o", str(run), "--np", str(ranks)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads((run / "meta.json").read_text())
    assert meta["restarts"] == [m["checkpoint_step"]]
    want = expected_steps(meta)
    got = frames(run)
    assert got["grains"] == got["contacts"] == want["grains"] and got["timeseries"] == want["timeseries"]


def test_a_shortened_time_limit_and_scancel_under_snakemake_resume_from_the_step_reached(cluster, tmp_path):
    """Two ranks through the project's profile. The first job's limit is shortened while it runs
    (scontrol): shearcell sees the time left drop and stops with a checkpoint at the step reached;
    the rule's next attempt, a new job, resumes. That job is cancelled (scancel): the checkpoint is
    again at the step reached, and the attempt after it, inside the same Snakemake invocation,
    resumes and finishes the run."""
    # slow enough that each session outlives a poll of the time left (SLURM_POLL_SECONDS) after its
    # first shear checkpoint (at I = 0.1 the 100 grains shear 1 strain in 1 s and the run ended
    # first), short enough that the third job finishes within its 10 minutes on a loaded machine
    # (1.5 strain of shear: about 40 s of engine time on 2 idle cores)
    cfg = {"results": "out", "mpi_ranks": 2, "max_runtime": 10,
           "defaults": dict(SIG, N=100, loading={"protocol": "pressure", "I": 0.004},
                            strain=dict(SIG["strain"], sampling=1.2),
                            output=dict(SIG["output"], checkpoint_every=0.1)),
           "scenes": [{"name": "sig"}]}
    scene = Scene.from_dict(dict(cfg["defaults"], name="sig"))
    p = render(scene).params
    assert job_resources(scene, 2, cfg["max_runtime"])["simulate"]["attempts"] >= 3
    work = tmp_path / "out" / "runs" / "sig" / "incomplete"
    (tmp_path / "sweep.yaml").write_text(yaml.safe_dump(cfg))
    env = dict(cluster.env, XDG_CACHE_HOME=str(tmp_path / "cache"))
    proc = subprocess.Popen(
        ["timeout", "-s", "INT", "1800", "snakemake", "out/runs/sig/meta.json", "--snakefile", str(REPO / "Snakefile"), "--directory",
         str(tmp_path), "--configfile", str(tmp_path / "sweep.yaml"), *on_cluster(cluster)],
        env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)

    def running_job():
        jobs = subprocess.run(["squeue", "-h", "-o", "%i %M %j"], env=cluster.env, capture_output=True,
                              text=True).stdout.split("\n")
        return next((line.split() for line in jobs if line.strip()), None)

    def unless_ended(check):
        def either():
            if proc.poll() is not None:
                raise AssertionError(f"Snakemake ended early ({proc.returncode}): {proc.stderr.read()[-3000:]}")
            return check()
        return either

    def stop_next(how: str, sessions_before: int) -> dict:
        step = wait_for(unless_ended(past_a_shear_checkpoint(work, p["steps_compress"], p["every_ts"])), 900,
                        f"a shear checkpoint in session {sessions_before + 1}")
        reached = last_series_step(work)
        job, elapsed, _ = running_job()
        if how == "limit":
            minutes = int(elapsed.split(":")[-2]) + 2      # 1-2 minutes left: below the margin
            subprocess.run(["scontrol", "update", f"JobId={job}", f"TimeLimit={minutes}"], env=cluster.env, check=True)
        else:
            subprocess.run(["scancel", job], env=cluster.env, check=True)
        def ended():                     # no meta.json in incomplete/ once the run was swapped in
            x = json.loads((work / "meta.json").read_text()) if (work / "meta.json").exists() else None
            return x and len(x["sessions"]) > sessions_before and x["sessions"][sessions_before].get("outcome") and x
        m = wait_for(unless_ended(ended), 300, f"session {sessions_before + 1} to end")
        s = m["sessions"][sessions_before]
        assert s["outcome"] == "interrupted", s
        assert s["checkpoint_step"] >= reached > step, (s["checkpoint_step"], reached, step)
        return s

    try:
        first = stop_next("limit", 0)
        assert first.get("slurm_time_left_at_stop") is not None and first.get("stop_signal") is None, first
        second = stop_next("scancel", 1)
        assert second["stop_signal"] == "SIGTERM", second
        _, err = proc.communicate(timeout=1800)
    finally:
        if proc.poll() is None:          # Snakemake cancels its jobs on SIGINT
            proc.send_signal(signal.SIGINT)
            proc.communicate(timeout=300)
    assert proc.returncode == 0, err[-3000:]
    run = tmp_path / "out" / "runs" / "sig"
    meta = json.loads((run / "meta.json").read_text())
    assert meta["restarts"] == [first["checkpoint_step"], second["checkpoint_step"]]
    assert all(s["launcher"] == "mpirun" and s["mpi_ranks_in_log"] == 2 for s in meta["sessions"])
    want, got = expected_steps(meta), frames(run)
    assert got["grains"] == got["contacts"] == want["grains"] and got["timeseries"] == want["timeseries"]


def rank_cpu_seconds(folder) -> dict:
    """(start time in clock ticks since boot, utime + stime in s) of every live LAMMPS process
    working in ``folder``, by pid."""
    out = {}
    for pid in engine_processes(folder):
        try:
            if not os.readlink(f"/proc/{pid}/exe").endswith("lmp"):
                continue
            fields = open(f"/proc/{pid}/stat").read().rsplit(")", 1)[1].split()
        except OSError:
            continue
        out[pid] = (int(fields[19]), (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK"))
    return out


def test_the_cpu_of_ranks_started_by_srun_is_recorded(cluster, tmp_path):
    """srun's ranks are children of slurmstepd, not of `shearcell run`: their CPU comes from the
    engine's log, checked against the ranks' own CPU counters read from /proc while they run."""
    from test_run_cost import COST
    scene = tmp_path / "scene.yaml"
    scene.write_text(yaml.safe_dump(dict(COST, N=100)))
    run = tmp_path / "run"
    script = tmp_path / "job.sh"
    script.write_text(f"#!/bin/sh\nexport PATH={os.path.dirname(sys.executable)}:$PATH\n"
                      f"exec shearcell run {scene} -o {run} --np 2 --launcher srun\n")
    job = subprocess.run(["sbatch", "--parsable", "-n", "2", "-t", "20", "-o", str(tmp_path / "job.out"), str(script)],
                         env=cluster.env, capture_output=True, text=True, check=True).stdout.strip()
    seen: dict = {}
    t0 = time.monotonic()
    gone = job_gone(cluster, job)
    polls = 0
    while not (run / "meta.json").exists() and time.monotonic() - t0 < 900:
        seen.update(rank_cpu_seconds(tmp_path))
        time.sleep(0.1)
        polls += 1
        if polls % 20 == 0 and gone():        # the job ended without a complete run
            break
    wait_for(gone, 60, "the job to end")
    assert (run / "meta.json").exists(), (tmp_path / "job.out").read_text()[-3000:]
    meta = json.loads((run / "meta.json").read_text())
    (s,) = meta["sessions"]
    assert s["launcher"] == "srun" and s["mpi_ranks_in_log"] == 2 and len(seen) >= 2, (s, seen)
    # the ranks of the launch that ran: the two started last (a launch that failed before the
    # engine started, launched again, leaves ranks that spun in MPI_Init until srun killed them)
    assert len(seen) == 2 or s.get("launch_failures"), (s, seen)
    ranks = sum(cpu for _, cpu in sorted(seen.values())[-2:])
    assert s["cpu_seconds_children"] < 0.1 * ranks            # what the issue saw: 10^-4 of the truth
    assert meta["cpu_seconds"] == s["cpu_seconds_log"]
    assert 0.7 * ranks - 1.0 <= meta["cpu_seconds"] <= ranks + 0.5, (meta["cpu_seconds"], ranks, s, seen)
    assert meta["cpu_seconds"] <= 2 * meta["wall_seconds"] * 1.02 + 0.5


def test_a_rank_that_dies_ends_the_srun_step(cluster):
    """Seen once under load: MPI_Init failed on one of srun's two ranks and the other waited in MPI
    for ever (the run never ended, the job ran to its limit). The project's srun prefix ends the
    step when a rank exits with an error: rank 0 fails at once, rank 1 would sleep 300 s."""
    t0 = time.monotonic()
    r = subprocess.run([*launch_prefix(2, "srun"), "sh", "-c", 'if [ "$SLURM_PROCID" = 0 ]; then exit 3; fi; sleep 300'],
                       env=cluster.env, capture_output=True, text=True, timeout=240)
    took = time.monotonic() - t0
    assert r.returncode != 0, r.stderr
    assert took < 120, (took, r.stderr)
