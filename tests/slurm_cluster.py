"""A real single-node SLURM cluster (munge, slurmctld, slurmd) in a private folder, for tests.

Everything lives under one folder: a private munge key and socket, slurm.conf, spool, state,
pid and log files. ``SLURM_CONF`` in :attr:`SlurmCluster.env` points the client commands at it.
The Debian packages are installed by ``scripts/install-slurm.sh`` (``make test`` runs it).
Facts this relies on are in docs/engine-facts.md (munge's socket folder must be world-executable;
proctrack/linuxproc and task/none; CR_Core; MinJobAge above the status-check delay).
"""
from __future__ import annotations

import os
import shutil
import signal
import socket
import subprocess
import time
from pathlib import Path

DAEMONS = ("slurmd", "slurmctld", "munged")


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class SlurmCluster:
    def __init__(self, root: Path):
        self.root = Path(root)
        self.conf = self.root / "slurm.conf"
        self.socket = self.root / "munge" / "munge.socket"
        self.env = dict(os.environ, SLURM_CONF=str(self.conf))

    @staticmethod
    def available() -> str | None:
        """None when every program is installed, else what is missing."""
        missing = [p for p in ("munged", "mungekey", "slurmctld", "slurmd", "sbatch", "squeue", "srun")
                   if not shutil.which(p)]
        return ", ".join(missing) or None

    def start(self, partition: str = "test") -> "SlurmCluster":
        r = self.root
        for sub in ("munge", "state", "spool", "log"):
            (r / sub).mkdir(parents=True, exist_ok=True)
        # munged checks that every folder above its socket is world-executable
        p = r
        while p != p.parent:
            if p.stat().st_mode & 0o001 == 0:
                p.chmod(p.stat().st_mode | 0o755)
            p = p.parent
        (r / "munge").chmod(0o755)
        key = r / "munge" / "munge.key"
        subprocess.run(["mungekey", "-c", "-f", "-k", str(key)], check=True, capture_output=True)
        key.chmod(0o600)
        subprocess.run(["munged", "--force", f"--key-file={key}", f"--socket={self.socket}",
                        f"--pid-file={r / 'munge' / 'munged.pid'}", f"--log-file={r / 'log' / 'munged.log'}",
                        f"--seed-file={r / 'munge' / 'munged.seed'}"], check=True, capture_output=True)
        node = subprocess.run(["slurmd", "-C"], capture_output=True, text=True, check=True).stdout.splitlines()[0]
        host = node.split()[0].split("=", 1)[1]
        self.partition = partition
        self.conf.write_text("\n".join([
            "ClusterName=shearcell-test",
            f"SlurmctldHost={host}(127.0.0.1)",
            f"SlurmctldPort={_free_port()}",
            f"SlurmdPort={_free_port()}",
            "SlurmUser=root",
            "SlurmdUser=root",
            "AuthType=auth/munge",
            "CredType=cred/munge",
            f"AuthInfo=socket={self.socket}",
            f"StateSaveLocation={r / 'state'}",
            f"SlurmdSpoolDir={r / 'spool'}",
            f"SlurmctldPidFile={r / 'slurmctld.pid'}",
            f"SlurmdPidFile={r / 'slurmd.pid'}",
            f"SlurmctldLogFile={r / 'log' / 'slurmctld.log'}",
            f"SlurmdLogFile={r / 'log' / 'slurmd.log'}",
            "ProctrackType=proctrack/linuxproc",
            "TaskPlugin=task/none",
            "SelectType=select/cons_tres",
            "SelectTypeParameters=CR_Core",
            "MpiDefault=pmi2",
            "MinJobAge=300",
            "KillWait=10",
            "ReturnToService=2",
            "SchedulerType=sched/backfill",
            "AccountingStorageType=accounting_storage/none",
            "JobCompType=jobcomp/none",
            node + " State=UNKNOWN",
            f"PartitionName={partition} Nodes=ALL Default=YES MaxTime=INFINITE State=UP",
            "",
        ]))
        for daemon in ("slurmctld", "slurmd"):
            subprocess.run([daemon, "-f", str(self.conf)], check=True, env=self.env, capture_output=True)
        t0 = time.monotonic()
        while time.monotonic() - t0 < 30:
            state = subprocess.run(["sinfo", "-h", "-o", "%T"], capture_output=True, text=True,
                                   env=self.env).stdout.strip()
            if state == "idle":
                return self
            time.sleep(0.2)
        self.stop()
        raise RuntimeError(f"the test cluster's node did not become idle (state {state!r}); "
                           f"logs in {r / 'log'}")

    def stop(self) -> None:
        """Stop every daemon by the pid in its pid file (a zombie counts as stopped)."""
        subprocess.run(["scancel", "--full", "--user=root"], env=self.env, capture_output=True)
        for name, pid_file in (("slurmd", self.root / "slurmd.pid"), ("slurmctld", self.root / "slurmctld.pid"),
                               ("munged", self.root / "munge" / "munged.pid")):
            try:
                pid = int(pid_file.read_text().split()[0])
            except (OSError, ValueError, IndexError):
                continue
            try:
                os.kill(pid, signal.SIGTERM)
            except ProcessLookupError:
                continue
            for _ in range(50):
                try:
                    state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
                except OSError:
                    break
                if state == "Z":
                    break
                time.sleep(0.1)
            else:
                os.kill(pid, signal.SIGKILL)
