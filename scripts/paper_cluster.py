#!/usr/bin/env python3
"""A persistent single-node SLURM cluster for the validation sweeps, and the driver that runs them.

    python scripts/paper_cluster.py start     # munge, slurmctld, slurmd (slurmd under nice -n 19)
    python scripts/paper_cluster.py drive     # in the background: the sweeps, one after the other
    python scripts/paper_cluster.py status    # daemons, queue, driver
    python scripts/paper_cluster.py stop      # driver (SIGINT: its jobs are cancelled), then daemons

Everything lives under one folder outside any checkout (``--root``, default /root/shearcell-paper):
``cluster/`` (munge key and socket, slurm.conf, spool, state, pid and daemon logs, ``jobcomp.txt``:
one line per finished job, written by SLURM's jobcomp/filetxt), ``results/<sweep>/`` (the run
folders; a run that outlives its job checkpoints and the next job resumes it), ``log/`` (one
Snakemake log per round). The launch recipe is that of tests/slurm_cluster.py (see docs/engine-facts.md for the SLURM
facts) with three differences: fixed folder, slurmd started under ``nice -n 19`` so that every
job inherits the lowest CPU priority, and a job-completion file as the record of what SLURM did.

The driver runs each stage's Snakemake through the project's SLURM profile (profiles/slurm), with
one MPI rank per job (two one-task jobs fill the node's two CPUs) and ``max_runtime`` minutes per
job, shorter than the longest runs, so that checkpoint/resume carries them across jobs. A round
that stops (a run out of attempts, a lost job) is started again until the stage completes;
Snakemake's --rerun-incomplete and the run folders' checkpoints make each round resume.
Restarting after the machine stopped: ``start`` then ``drive`` again (nothing else).
"""
from __future__ import annotations

import argparse
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

REPO = Path(__file__).resolve().parent.parent
DEFAULT_ROOT = Path("/root/shearcell-paper")
PARTITION = "paper"
NICE = 19
#: minutes per SLURM job (the rules' runtime is capped at this): shorter than the longest runs
MAX_RUNTIME = 30
RANKS = 1

#: (name, config file, targets or None for the whole workflow), run in this order: the cheap points
#: first (the paper's five cheapest runs, its other I >= 0.02, then the finite-size check at I = 0.1
#: and 0.5), so that a partial record answers the high-I questions (mu_2, I_0, mu at I = 0.5)
#: early; then the middle of the sweep (I = 0.01, 0.005), the 3D sweep and the finite-size runs;
#: then the long runs.
STAGES = [
    ("paper-first", "config/paper.yaml",
     [f"results/paper/runs/{r}/summary.json"
      for r in ("paper-I1", "paper-I0.1", "paper-I0.5", "paper-el", "paper-I0.2")]),
    ("paper-short", "config/paper.yaml",
     [f"results/paper/runs/{r}/summary.json" for r in
      ("paper-el", "paper-I1", "paper-I0.5", "paper-I0.2", "paper-I0.1", "paper-I0.05", "paper-I0.02")]),
    ("finite-size-short", "config/finite-size.yaml",
     [f"results/finite-size/runs/{r}/summary.json" for r in
      ("fs-N2000-I0.5", "fs-N2000-I0.1", "short-I0.5", "short-I0.1", "fs-N8000-I0.5", "fs-N8000-I0.1")]),
    ("paper-mid", "config/paper.yaml",
     [f"results/paper/runs/{r}/summary.json" for r in ("paper-I0.1", "paper-I0.01", "paper-I0.005")]),
    # the 3D companion and the rest of the finite-size check before the two slowest paper runs
    # (I = 0.002 and 0.001, each several CPU hours: `shearcell plan config/paper.yaml`)
    ("paper3d", "config/paper3d.yaml", None),
    ("finite-size", "config/finite-size.yaml", None),
    ("paper", "config/paper.yaml", None),
]
MAX_ROUNDS = 40


def paths(root: Path) -> dict:
    c = root / "cluster"
    return {"cluster": c, "conf": c / "slurm.conf", "socket": c / "munge" / "munge.socket",
            "jobcomp": c / "jobcomp.txt", "log": root / "log", "driver_pid": root / "driver.pid",
            "driver_log": root / "log" / "driver.log", "stages": root / "stages.json"}


def env_of(root: Path) -> dict:
    p = paths(root)
    return dict(os.environ, SLURM_CONF=str(p["conf"]), XDG_CACHE_HOME=str(root / "cache"),
                PATH=f"{Path(sys.executable).parent}:{os.environ.get('PATH', '')}")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _alive(pid_file: Path) -> int | None:
    try:
        pid = int(pid_file.read_text().split()[0])
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, ValueError, IndexError):
        return None
    return None if state == "Z" else pid


def daemons(root: Path) -> dict:
    c = paths(root)["cluster"]
    return {"munged": _alive(c / "munge" / "munged.pid"), "slurmctld": _alive(c / "slurmctld.pid"),
            "slurmd": _alive(c / "slurmd.pid")}


def start(root: Path) -> None:
    p = paths(root)
    c = p["cluster"]
    if all(daemons(root).values()):
        print(f"cluster already running ({c})")
        return
    stop_daemons(root)
    for sub in ("munge", "state", "spool", "log"):
        (c / sub).mkdir(parents=True, exist_ok=True)
    p["log"].mkdir(parents=True, exist_ok=True)
    q = c / "munge"
    while q != q.parent:                   # munged wants every folder above its socket world-executable
        if q.stat().st_mode & 0o001 == 0:
            q.chmod(q.stat().st_mode | 0o755)
        q = q.parent
    key = c / "munge" / "munge.key"
    if not key.exists():
        subprocess.run(["mungekey", "-c", "-f", "-k", str(key)], check=True, capture_output=True)
    key.chmod(0o600)
    subprocess.run(["munged", "--force", f"--key-file={key}", f"--socket={p['socket']}",
                    f"--pid-file={c / 'munge' / 'munged.pid'}", f"--log-file={c / 'log' / 'munged.log'}",
                    f"--seed-file={c / 'munge' / 'munged.seed'}"], check=True, capture_output=True)
    node = subprocess.run(["slurmd", "-C"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
    host = node.split()[0].split("=", 1)[1]
    p["conf"].write_text("\n".join([
        "ClusterName=shearcell-paper",
        f"SlurmctldHost={host}(127.0.0.1)",
        f"SlurmctldPort={_free_port()}",
        f"SlurmdPort={_free_port()}",
        "SlurmUser=root",
        "SlurmdUser=root",
        "AuthType=auth/munge",
        "CredType=cred/munge",
        f"AuthInfo=socket={p['socket']}",
        f"StateSaveLocation={c / 'state'}",
        f"SlurmdSpoolDir={c / 'spool'}",
        f"SlurmctldPidFile={c / 'slurmctld.pid'}",
        f"SlurmdPidFile={c / 'slurmd.pid'}",
        f"SlurmctldLogFile={c / 'log' / 'slurmctld.log'}",
        f"SlurmdLogFile={c / 'log' / 'slurmd.log'}",
        "ProctrackType=proctrack/linuxproc",
        "TaskPlugin=task/none",
        "SelectType=select/cons_tres",
        "SelectTypeParameters=CR_Core",
        "MpiDefault=pmi2",
        "MinJobAge=300",
        "KillWait=30",
        # a job of an earlier life of the cluster is never started again behind a new workflow's back
        "JobRequeue=0",
        f"FirstJobId={_next_job_id(p['jobcomp'])}",
        "ReturnToService=2",
        "SchedulerType=sched/backfill",
        "AccountingStorageType=accounting_storage/none",
        # one line per finished job (id, name, state, limit, start, end): the record of what SLURM did
        "JobCompType=jobcomp/filetxt",
        f"JobCompLoc={p['jobcomp']}",
        node + " State=UNKNOWN",
        f"PartitionName={PARTITION} Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
        "",
    ]))
    env = env_of(root)
    subprocess.run(["slurmctld", "-f", str(p["conf"])], check=True, env=env, capture_output=True)
    # every job step is a child of slurmd (via slurmstepd) and inherits its niceness
    subprocess.run(["nice", "-n", str(NICE), "slurmd", "-f", str(p["conf"])], check=True, env=env,
                   capture_output=True)
    t0 = time.monotonic()
    state = ""
    while time.monotonic() - t0 < 60:
        state = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True, env=env).stdout.strip()
        if state in ("idle", "allocated", "mixed", "completing"):
            # jobs an earlier life left in the saved state (they hold the node): their engines are
            # gone; the driver's workflow submits its own (the run folders' checkpoints carry the runs)
            subprocess.run(["scancel", f"--partition={PARTITION}"], env=env, capture_output=True)
        if state == "idle":
            print(f"cluster up: SLURM_CONF={p['conf']}  (partition {PARTITION}, node {host})")
            return
        time.sleep(0.3)
    raise SystemExit(f"the node did not become idle (state {state!r}); logs in {c / 'log'}")


def _next_job_id(jobcomp: Path) -> int:
    """One above every job id SLURM recorded so far (job ids stay unique if the state is lost)."""
    try:
        ids = [int(m) for m in re.findall(r"^JobId=(\d+)", jobcomp.read_text(), re.M)]
    except OSError:
        ids = []
    return max(ids, default=0) + 1


def stop_daemons(root: Path) -> None:
    c = paths(root)["cluster"]
    for pid_file in (c / "slurmd.pid", c / "slurmctld.pid", c / "munge" / "munged.pid"):
        pid = _alive(pid_file)
        if pid is None:
            continue
        os.kill(pid, signal.SIGTERM)
        for _ in range(100):
            if _alive(pid_file) is None:
                break
            time.sleep(0.1)
        else:
            os.kill(pid, signal.SIGKILL)


def snakemake_command(root: Path, configfile: str, targets: list[str] | None) -> list[str]:
    # targets first: --config and --default-resources take every word after them
    return ["nice", "-n", str(NICE), "snakemake", *(targets or []), "--snakefile", str(REPO / "Snakefile"),
            "--directory", str(root), "--configfile", str(REPO / configfile),
            "--config", f"mpi_ranks={RANKS}", f"max_runtime={MAX_RUNTIME}",
            "--workflow-profile", str(REPO / "profiles" / "slurm"), "--jobs", "2",
            # a run out of attempts does not stop the others (the next round resumes it)
            "--keep-going",
            # the job logs say which job was which run (scripts/job_record.py)
            "--slurm-keep-successful-logs",
            # only a changed scene reruns a simulation: an edit of the workflow's rules (a shell
            # line, a param) must not delete hours of finished runs (docs/cluster.md)
            "--rerun-triggers", "mtime", "input",
            "--default-resources", f"slurm_partition={PARTITION}", "runtime=30", "mem_mb=1000"]


def _stamp() -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S", time.gmtime())


def drive(root: Path) -> None:
    """Run every stage to completion, one Snakemake round after another (the foreground loop)."""
    p = paths(root)
    p["log"].mkdir(parents=True, exist_ok=True)
    env = env_of(root)
    done = json.loads(p["stages"].read_text()) if p["stages"].exists() else {}
    current = {"proc": None, "stop": False}

    def on_signal(signum, frame):
        # only forward (Snakemake cancels its jobs on SIGINT) and flag: waiting here would deadlock
        # with the Popen.wait() this interrupts
        current["stop"] = True
        proc = current["proc"]
        if proc is not None and proc.returncode is None:
            try:
                os.kill(proc.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    signal.signal(signal.SIGTERM, on_signal)
    signal.signal(signal.SIGINT, on_signal)
    started_one = False
    with open(p["driver_log"], "a") as log:
        for name, configfile, targets in STAGES:
            if done.get(name, {}).get("status") == "complete":
                continue
            if not (REPO / configfile).exists():
                print(f"{_stamp()} stage {name}: {configfile} not in {REPO}, skipped", file=log, flush=True)
                continue
            if started_one:
                # between stages nothing runs: start again from the file, so that edits of this
                # script (the stage list) take effect without cancelling a job
                log.flush()
                os.execv(sys.executable, [sys.executable, __file__, "--root", str(root), "drive", "--foreground"])
            started_one = True
            for round_ in range(1, MAX_ROUNDS + 1):
                out = p["log"] / f"{name}-round{round_:02d}-{time.strftime('%Y%m%dT%H%M%S', time.gmtime())}.log"
                cmd = snakemake_command(root, configfile, targets)
                if not leftovers(root):
                    # nothing else works here: a lock left by a Snakemake that was killed (the machine
                    # stopped) is stale, and would refuse every round
                    subprocess.run([*cmd, "--unlock"], env=env, cwd=root, capture_output=True)
                print(f"{_stamp()} stage {name} round {round_}: {' '.join(cmd)} > {out}", file=log, flush=True)
                with open(out, "w") as fh:
                    current["proc"] = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT, env=env,
                                                       cwd=root)
                    rc = current["proc"].wait()
                print(f"{_stamp()} stage {name} round {round_}: exit {rc}", file=log, flush=True)
                if current["stop"]:
                    print(f"{_stamp()} stopped by a signal", file=log, flush=True)
                    return
                rec = done.setdefault(name, {"rounds": []})
                rec["rounds"].append({"round": round_, "log": str(out), "exit": rc, "end": _stamp()})
                if rc == 0:
                    rec["status"] = "complete"
                tmp = p["stages"].with_suffix(".tmp")
                tmp.write_text(json.dumps(done, indent=1))
                tmp.replace(p["stages"])
                if rc == 0:
                    break
                for _ in range(30):
                    if current["stop"]:
                        return
                    time.sleep(1)
        print(f"{_stamp()} every stage done", file=log, flush=True)


def drive_in_background(root: Path) -> None:
    p = paths(root)
    if _alive(p["driver_pid"]):
        print(f"driver already running (pid {_alive(p['driver_pid'])})")
        return
    p["log"].mkdir(parents=True, exist_ok=True)
    proc = subprocess.Popen([sys.executable, __file__, "--root", str(root), "drive", "--foreground"],
                            stdout=open(p["log"] / "driver.out", "a"), stderr=subprocess.STDOUT,
                            start_new_session=True, cwd=root)
    p["driver_pid"].write_text(f"{proc.pid}\n")
    print(f"driver started (pid {proc.pid}); log {p['driver_log']}")


def status(root: Path) -> None:
    p = paths(root)
    print("daemons:", daemons(root))
    print("driver pid:", _alive(p["driver_pid"]))
    if all(daemons(root).values()):
        print(subprocess.run(["squeue", "-o", "%.8i %.40j %.8T %.10M %.10l"], capture_output=True,
                             text=True, env=env_of(root)).stdout)
    if p["driver_log"].exists():
        print("".join(p["driver_log"].read_text().splitlines(keepends=True)[-6:]))


def leftovers(root: Path) -> list[int]:
    """Processes still working in ``root`` (a cancelled job's batch script can outlive its job
    under proctrack/linuxproc), other than this one and SLURM's and munge's own."""
    skip = {os.getpid(), *(pid for pid in daemons(root).values() if pid)}
    out = []
    for proc in Path("/proc").iterdir():
        if not proc.name.isdigit() or int(proc.name) in skip:
            continue
        try:
            cwd = Path(os.readlink(proc / "cwd"))
            stat = (proc / "stat").read_text()
        except OSError:
            continue
        name, state = stat.split("(", 1)[1].rsplit(")", 1)[0], stat.rsplit(")", 1)[1].split()[0]
        if name.startswith(("slurm", "munge")):     # slurmctld's slurmscriptd, a job's slurmstepd
            continue
        if state != "Z" and (cwd == root or root in cwd.parents):
            out.append(int(proc.name))
    return out


def stop(root: Path) -> None:
    pid = _alive(paths(root)["driver_pid"])
    if pid:
        os.kill(pid, signal.SIGTERM)
        for _ in range(600):
            if _alive(paths(root)["driver_pid"]) is None:
                break
            time.sleep(0.5)
    if all(daemons(root).values()):
        subprocess.run(["scancel", f"--partition={PARTITION}"], env=env_of(root), capture_output=True)
        time.sleep(35)                          # KillWait: the engines checkpoint on SIGTERM
    stop_daemons(root)
    for pid in leftovers(root):
        print(f"stopping leftover process {pid} in {root}")
        try:
            os.kill(pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    sub = ap.add_subparsers(dest="cmd", required=True)
    sub.add_parser("start")
    d = sub.add_parser("drive")
    d.add_argument("--foreground", action="store_true")
    sub.add_parser("status")
    sub.add_parser("stop")
    a = ap.parse_args(argv)
    root = a.root.resolve()
    for prog in ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue"):
        if not shutil.which(prog):
            raise SystemExit(f"{prog} is not installed: run scripts/install-slurm.sh")
    if a.cmd == "start":
        start(root)
    elif a.cmd == "drive":
        drive(root) if a.foreground else drive_in_background(root)
    elif a.cmd == "status":
        status(root)
    else:
        stop(root)


if __name__ == "__main__":
    main()
