"""The engine process: how it is launched (serial, mpirun, srun) and how it is supervised.

The engine never outlives the workflow:

- it runs in its own session (a terminal's Ctrl-C reaches the workflow, which decides), with
  ``PR_SET_PDEATHSIG`` = SIGKILL, so it dies when ``shearcell run`` is killed, even by SIGKILL;
- SIGTERM, SIGINT and SIGHUP to ``shearcell run`` ask the engine to stop cleanly: the workflow
  creates the stop file that the deck's ``fix halt`` watches, the engine finishes its step, writes a
  checkpoint and exits. After ``STOP_GRACE_SECONDS`` (or the same signal a second time) the whole
  process group is killed;
- the engine (every rank of it) ignores SIGTERM: SLURM sends it to every process of a job at
  ``scancel`` or the time limit, and only ``shearcell run`` must act on it (KillWait seconds later
  SLURM sends SIGKILL: the checkpoint must be written by then);
- a wall-clock ``timeout`` kills it outright (a blown-up box can make LAMMPS crawl forever).

MPI ranks are started by the ``mpirun`` of the lammps wheel (inside a SLURM job with
``-launcher fork``); in a SLURM job on more than one node by ``srun --mpi=pmi2`` (Slurm's default
``--mpi=none`` would start independent one-rank copies), whose step SLURM's SIGTERM kills at once. LIGGGHTS (geometry 'walls' only) is Debian's
``liggghts`` binary, run serially (:func:`liggghts_binary`).
"""
from __future__ import annotations

import ctypes
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path

from .analysis.errors import ShearcellError

#: seconds between a stop request and killing the engine if it has not stopped by itself
STOP_GRACE_SECONDS = 20.0
#: name of the file whose existence asks the deck to checkpoint and stop
STOP_FILE = "shearcell.stop"
_PR_SET_PDEATHSIG = 1
_STOP_SIGNALS = (signal.SIGTERM, signal.SIGINT, signal.SIGHUP)


class EngineError(ShearcellError, RuntimeError):
    """The engine cannot be found or started."""


def find_executable(name: str) -> str:
    """An executable from this Python's environment first (the lammps wheel), then PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise EngineError(f"cannot find '{name}': install the package with pip (it brings lammps[mpi])")
    return found


def engine_binary() -> tuple[str, dict]:
    """The LAMMPS executable itself and the environment it needs.

    The wheel's ``lmp`` console script is a Python wrapper that starts the real binary as its
    child: a signal or PR_SET_PDEATHSIG aimed at the wrapper would leave the engine running. So
    the binary inside the ``lammps`` package is started directly, with the MPICH library folder on
    ``LD_LIBRARY_PATH`` as the wrapper would set it. Elsewhere (a LAMMPS built by hand), ``lmp``.
    """
    import importlib.util
    env = dict(os.environ, OMP_NUM_THREADS="1")
    spec = importlib.util.find_spec("lammps")
    for folder in (spec.submodule_search_locations or []) if spec else []:
        binary = Path(folder) / "lmp"
        if binary.is_file() and os.access(binary, os.X_OK):
            try:
                from importlib import metadata
                libmpi = [f for f in metadata.files("mpich") or [] if "libmpi.so" in str(f)]
                if libmpi:
                    lib = str(Path(libmpi[0].locate()).parent.resolve())
                    env["LD_LIBRARY_PATH"] = os.pathsep.join(
                        filter(None, [env.get("LD_LIBRARY_PATH", ""), lib]))
            except Exception:        # no MPICH distribution: a serial wheel
                pass
            return str(binary), env
    return find_executable("lmp"), env


#: the LIGGGHTS executable (Debian's liggghts package, scripts/install-liggghts.sh)
LIGGGHTS = "liggghts"


def liggghts_binary() -> tuple[str, dict]:
    """Debian's ``liggghts`` (built with OpenMPI) and its environment. Serial only here: its MPI
    launcher would be OpenMPI's mpirun, not the MPICH one of the lammps wheel."""
    found = shutil.which(LIGGGHTS)
    if not found:
        raise EngineError("cannot find 'liggghts': install Debian's liggghts package "
                          "(scripts/install-liggghts.sh, as root)")
    return found, dict(os.environ, OMP_NUM_THREADS="1")


def slurm_nodes() -> int | None:
    """Nodes of this SLURM job (None outside a job)."""
    if not os.environ.get("SLURM_JOB_ID"):
        return None
    try:
        return int(os.environ.get("SLURM_JOB_NUM_NODES") or os.environ.get("SLURM_NNODES") or 1)
    except ValueError:
        return 1


YADE = "yade"


def yade_binary() -> tuple[str, dict]:
    """Debian's ``yade`` (2023.02a) and its environment (one thread)."""
    found = shutil.which(YADE)
    if not found:
        raise EngineError("cannot find 'yade': install Debian's yade package (scripts/install-yade.sh, as root)")
    return found, dict(os.environ, OMP_NUM_THREADS="1")


def choose_launcher(np: int, launcher: str = "auto") -> str:
    """'serial', 'mpirun' or 'srun' for ``np`` ranks (``auto``: srun only for a SLURM job on more
    than one node; a one-node job's ranks are started by mpirun, see :func:`launch_prefix`)."""
    if launcher not in ("auto", "mpirun", "srun"):
        raise EngineError(f"launcher {launcher!r}: expected auto, mpirun or srun")
    if np == 1 and launcher == "auto":
        return "serial"
    if launcher == "auto":
        return "srun" if (slurm_nodes() or 1) > 1 and shutil.which("srun") else "mpirun"
    return launcher


#: every rank ignores SIGTERM, as a serial engine does (:func:`_die_with_parent`): the launcher's
#: children do not inherit this process's dispositions
RANK_WRAPPER = ["sh", "-c", 'trap "" TERM; exec "$@"', "sh"]


def launch_prefix(np: int, launcher: str) -> list[str]:
    """The command before the engine's. srun turns a SIGTERM it receives (``scancel``, the time
    limit) into SIGKILL of its step, so no checkpoint can be written: inside a one-node SLURM job
    the ranks are started by MPICH's mpirun with ``-launcher fork`` (it would otherwise start its
    proxies with srun), and srun is used only across nodes. ``--kill-on-bad-exit``: a rank that
    dies (MPI_Init failing on one rank was seen) ends the step; without it the other ranks wait in
    MPI for ever and the run never ends."""
    if launcher == "serial":
        return []
    if launcher == "srun":
        srun = shutil.which("srun")
        if not srun:
            raise EngineError("launcher srun: no srun on PATH")
        return [srun, "--mpi=pmi2", "--kill-on-bad-exit=1", "-n", str(np), *RANK_WRAPPER]
    fork = ["-launcher", "fork"] if slurm_nodes() else []
    return [find_executable("mpirun"), *fork, "-np", str(np), *RANK_WRAPPER]


def _die_with_parent() -> None:  # pragma: no cover - runs in the child between fork and exec
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
    except (OSError, AttributeError):
        pass
    # signals blocked by the workflow must not be inherited
    signal.pthread_sigmask(signal.SIG_SETMASK, [])
    # SLURM's SIGTERM (scancel, the time limit) goes to every process of the job, whatever its
    # session: the engine ignores it (inherited through exec) and stops when shearcell, which
    # receives it too, asks for a checkpoint at the step reached
    signal.signal(signal.SIGTERM, signal.SIG_IGN)


@dataclass
class Outcome:
    """How an engine session ended."""

    returncode: int
    stop_signal: int | None     # the signal that asked for a stop (SIGTERM, SIGINT, SIGHUP)
    killed: bool                # the process group had to be killed
    timed_out: bool             # the wall-clock timeout passed
    wall_seconds: float
    cpu_seconds: float


def output_tail(path: Path, start: int = 0, lines: int = 12) -> str:
    """The last ``lines`` lines written to ``path`` after byte ``start`` (what the launcher said)."""
    try:
        with open(path, "rb") as f:
            f.seek(start)
            text = f.read().decode(errors="replace")
    except OSError:
        return ""
    return "\n".join(text.strip().splitlines()[-lines:])


def supervise_start(cmd: list[str], cwd: Path, log_path: Path, started, attempts: int, pause: float,
                    **kw) -> tuple[Outcome, list[dict]]:
    """:func:`supervise`, launched again (up to ``attempts`` times, ``pause`` s apart) while the
    command fails before it started: a non-zero exit that no signal or timeout asked for, with
    ``started()`` false (the engine's log has no line yet; srun or MPI_Init failing on one rank).
    Nothing was computed by such a launch, so repeating it changes no result. Returns the last
    outcome and, for each failed launch, its exit code and the end of what it printed."""
    failures: list[dict] = []
    while True:
        start = log_path.stat().st_size if log_path.exists() else 0
        out = supervise(cmd, cwd, log_path, **kw)
        if (out.returncode == 0 or out.stop_signal or out.timed_out or started()
                or len(failures) == attempts - 1):
            return out, failures
        failures.append({"returncode": out.returncode, "output": output_tail(log_path, start)})
        time.sleep(pause)


def supervise(cmd: list[str], cwd: Path, log_path: Path, timeout: float | None = None,
              grace: float = STOP_GRACE_SECONDS, env: dict | None = None, every_5s=None) -> Outcome:
    """Run ``cmd`` in ``cwd`` until it exits; stop it cleanly on SIGTERM/SIGINT/SIGHUP.
    ``every_5s`` is called every 5 s while it runs (housekeeping, e.g. old checkpoints)."""
    import resource
    stop_file = cwd / STOP_FILE
    stop_file.unlink(missing_ok=True)
    requested: list[int] = []

    def on_signal(signum, frame):
        requested.append(signum)
        try:
            stop_file.touch()
        except OSError:
            pass

    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    env = env if env is not None else dict(os.environ, OMP_NUM_THREADS="1")
    previous = {s: signal.signal(s, on_signal) for s in _STOP_SIGNALS}
    killed = timed_out = False
    try:
        with open(log_path, "ab") as out:
            proc = subprocess.Popen(cmd, cwd=cwd, stdout=out, stderr=subprocess.STDOUT, env=env,
                                    start_new_session=True, preexec_fn=_die_with_parent)
        stop_at = None
        tick = time.monotonic()
        while True:
            try:
                rc = proc.wait(timeout=0.2)
                break
            except subprocess.TimeoutExpired:
                pass
            now = time.monotonic()
            if every_5s is not None and now - tick > 5.0:
                tick = now
                every_5s()
            if requested and stop_at is None:
                stop_at = now + grace
            if timeout is not None and now - t0 > timeout:
                timed_out = True
            # the same signal twice (Ctrl-C pressed again) does not wait; a terminal's SIGINT
            # followed by the workflow manager's SIGTERM does
            repeated = len(requested) > len(set(requested))
            if timed_out or repeated or (stop_at is not None and now > stop_at):
                killed = True
                _kill_group(proc)
                rc = proc.wait()
                break
    finally:
        for s, h in previous.items():
            signal.signal(s, h)
        stop_file.unlink(missing_ok=True)
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return Outcome(rc, requested[0] if requested else None, killed, timed_out,
                   time.monotonic() - t0, cpu)


def _kill_group(proc: subprocess.Popen) -> None:
    for sig, wait in ((signal.SIGTERM, 3.0), (signal.SIGKILL, None)):
        try:
            os.killpg(proc.pid, sig)
        except ProcessLookupError:
            return
        if wait is None:
            return
        try:
            proc.wait(timeout=wait)
            return
        except subprocess.TimeoutExpired:
            continue
