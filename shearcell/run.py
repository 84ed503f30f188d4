"""Runs: a scene's deck run by the engine under guards, checkpointed, resumable, never lying.

A run directory ``DIR`` is complete when ``DIR/meta.json`` says ``"status": "ok"``; it then holds
``scene.yaml``, ``in.shear`` (the deck), ``grains.data`` (the initial grains, made from the seed),
``log.lammps``, the data outputs and ``meta.json`` (with the size and sha256 of every file).

A run is built in ``DIR/incomplete/`` and moved into ``DIR`` only when it has succeeded, so a
previous good run is replaced only by a good one. The shear stage runs in segments, each ending
with a checkpoint (a restart file with the contact history). An engine session ends in one of:

- done: the outputs are finalised (time series de-duplicated, per-session dumps joined,
  hashed) and swapped in; ``meta.json`` says ``ok``;
- stopped (SIGTERM/SIGINT/SIGHUP, or the wall-time limit through LAMMPS's ``timer timeout``):
  the engine writes a checkpoint at the step it reached; ``incomplete/meta.json`` says
  ``"interrupted"`` with that checkpoint, and ``shearcell run`` on the same folder resumes;
- killed (SIGKILL, node failure, a timeout): the folder still holds the last segment's
  checkpoint, and a later ``shearcell run`` resumes from it (``meta.json`` may still say
  ``running``: the lock file tells a live run from a dead one);
- failed (LAMMPS ERROR, a guard): ``incomplete/meta.json`` says ``failed`` with the quoted reason
  and the log is kept; no numbers are ever reported from it and it is not resumed.

A folder that holds something other than a shearcell run is refused unless ``force``; files that
the workflow did not write are never deleted (with ``force``, one whose name a run output takes
is renamed ``<name>.before-shearcell``). A folder holding a run of another scene is refused with
the differing fields named.
"""
from __future__ import annotations

import fcntl
import json
import os
import re
import shutil
import signal
import sys
import time
from pathlib import Path

from . import __version__
from .check import I_MAX_MEASURED
from .deck import Deck, render
from .engine import (STOP_FILE, Outcome, choose_launcher, engine_binary, launch_prefix, output_tail,
                     supervise_start)
from .analysis import lammps_log
from .analysis.errors import ShearcellError
from .analysis.integrity import OWN_FILES, file_record, own_files, record_own_files, remove_analysis
from .outputs import join_files, strictly_increasing, truncate_binary_dump, truncate_text_dump
from .packing import make_packing
from .scene import Scene

WORK = "incomplete"
#: exit status of ``shearcell run`` for a run stopped with a checkpoint (resubmit to resume)
EXIT_INTERRUPTED = 75
#: names a complete run folder may hold besides the data outputs (the run's own files)
RUN_FILES = ("meta.json", "scene.yaml", "in.shear", "grains.data", "log.lammps", "shear_start.txt")
#: launches of one session when the engine does not start (MPI_Init failing on one of srun's
#: ranks was seen on a loaded machine), and the pause between them (s)
LAUNCH_ATTEMPTS = 3
LAUNCH_PAUSE_SECONDS = 5.0
#: seconds kept free before a wall-time limit to write the checkpoint and exit:
#: 20 % of the time left, at least 5 s and at most 120 s
WALLTIME_MARGIN = (0.2, 5.0, 120.0)


def walltime_margin(walltime: float) -> float:
    frac, lo, hi = WALLTIME_MARGIN
    return min(hi, max(lo, frac * walltime))

#: what each deck guard means, keyed by its fix id
GUARD_REASONS = {
    "guard_temperature": "granular temperature T = {value} exceeded the bound T_max = {T_max:.6g} "
                         "(the system is heating without bound: time step too large or a blow-up)",
    "guard_height_high": "box height L_y/L_y(shear start) = {value} exceeded {height_ratio_max:g} "
                         "(the flow dilutes without limit: under an imposed P simple shear has a steady state "
                         "only below the largest inertial number I_max of these grains, measured at fixed volume "
                         "(" + ", ".join(f"{v:.3g} at e = {e:g}" for e, v in sorted(I_MAX_MEASURED.items(), reverse=True))
                         + ": bench/results/imax.json); above it P grows as the flow dilutes and the barostat dilutes "
                         "it further; study dilute flows at fixed packing: protocol 'volume' with loading.nu)",
    "guard_height_low": "box height L_y/L_y(shear start) = {value} fell below {height_ratio_min:g} "
                        "(pressure control lost: the box is collapsing)",
    "guard_overlap": "largest overlap delta/d_min (d_min: the smallest grain) = {value} exceeded {overlap_max:g} "
                     "(time step too large for the stiffness, or grains passing through each other)",
    "guard_energy": "energy balance |E - E(0) - W|/(E(0) + |W|) = {value} exceeded {energy_error_max:g} "
                    "(undamped grains: the integrator is not conserving energy, time step too large)",
}
#: the engines' names in messages, and those whose runs write no checkpoint
ENGINE_NAMES = {"lammps": "LAMMPS", "liggghts": "LIGGGHTS", "yade": "YADE"}
NO_CHECKPOINTS = ("liggghts", "yade")
_HALT = re.compile(r"Fix halt condition for fix-id (\S+) met on step (\d+) with value (\S+)")
_CHECKPOINT = re.compile(r"^checkpoint\.(\d+)\.restart$")
_PERIODIC = re.compile(r"^periodic\.(\d+)\.restart$")


class RunFailed(ShearcellError, RuntimeError):
    """The engine did not finish cleanly; the message says why (ERROR line or guard)."""


class RunInterrupted(ShearcellError, RuntimeError):
    """The run stopped with a checkpoint (signal or wall time); running it again resumes it."""

    def __init__(self, message: str, signum: int | None = None):
        super().__init__(message)
        self.exit_code = 128 + signum if signum else EXIT_INTERRUPTED


class RunRefused(ShearcellError, RuntimeError):
    """The run folder holds something this run must not touch; the message says what."""


# --- log parsing ----------------------------------------------------------------------------------
def engine_version(log_text: str) -> str | None:
    """The exact version line the engine prints first, e.g. 'LAMMPS (22 Jul 2025 - Update 4)' or
    'LIGGGHTS (Version LIGGGHTS-PUBLIC 3.8.0, compiled ...)' or 'YADE (2023.02a)' (the YADE deck's)."""
    m = re.search(r"^((?:LAMMPS|LIGGGHTS|YADE) \([^)]*\))", log_text, re.M)
    return m.group(1) if m else None


def mpi_ranks_in_log(log_text: str) -> int | None:
    m = re.search(r"on (\d+) procs? for", log_text)
    return int(m.group(1)) if m else None


def cpu_seconds_in_log(log_text: str) -> float:
    """CPU seconds of every rank in the engine's run loops, from its own timing: the sum over run
    commands of 'Loop time' x procs x 'CPU use' (what ranks started by srun cost: they are not
    children of this process, so its resource usage does not see them)."""
    return sum(lp.cpu_seconds_all_ranks for lp in lammps_log.loops(log_text))


def failure_reason(log_text: str, params: dict) -> str | None:
    """The guard's reason, or the first LAMMPS ERROR line quoted, or None if none is in the log."""
    for m in _HALT.finditer(log_text):
        fix_id, step, value = m.groups()
        if fix_id == "stop_requested":
            continue
        template = GUARD_REASONS.get(fix_id, "fix halt " + fix_id + " tripped with value {value}")
        return f"guard {fix_id} stopped the run at step {step}: " + template.format(value=value, **params)
    m = re.search(r"^SHEARCELL-ERROR (.*)$", log_text, re.M)
    if m:
        return m.group(1).strip()
    m = re.search(r"^(ERROR.*)$", log_text, re.M)
    if m:
        return "LAMMPS: " + m.group(1).strip()
    return None


def _write_json(path: Path, data: dict) -> None:
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(data, indent=2, sort_keys=False) + "\n")
    tmp.replace(path)


def _read_json(path: Path) -> dict | None:
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


# --- scenes and folders ---------------------------------------------------------------------------
def scene_differences(old: dict, new: dict, prefix: str = "") -> list[str]:
    """Dotted fields whose values differ, as 'field: old -> new'."""
    out = []
    for key in sorted(set(old) | set(new), key=str):
        a, b = old.get(key, "(absent)"), new.get(key, "(absent)")
        name = f"{prefix}{key}"
        if isinstance(a, dict) and isinstance(b, dict):
            out += scene_differences(a, b, name + ".")
        elif a != b:
            out.append(f"{name}: {a!r} -> {b!r}")
    return out


def _other_scene(old: dict, new: dict) -> list[str]:
    """scene_differences, but for output.insitu (the same run, its contact sums computed another
    way: the deck's sha256 tells the two apart)."""
    return [d for d in scene_differences(old, new) if not d.startswith("output.insitu:")]


def workflow_ancestor() -> str | None:
    """'pid:start time' of the nearest Snakemake process above this one (Linux /proc), or None.

    A run stopped by a user's signal records it; a retry of the same job inside the same Snakemake
    invocation (Snakemake may retry a job that ended before it handled its own Ctrl-C) then sees
    the same ancestor and does not resume the run the user stopped.
    """
    pid = os.getppid()
    for _ in range(16):
        if pid <= 1:
            return None
        try:
            argv = Path(f"/proc/{pid}/cmdline").read_bytes().split(b"\0")
            after = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            return None
        if any(Path(a.decode(errors="replace")).name.startswith("snakemake") for a in argv[:2]):
            return f"{pid}:{after[19]}"          # field 22 of stat: the start time
        pid = int(after[1])                     # field 4: the parent
    return None


def walltime_from_slurm() -> float | None:
    """Seconds left in this SLURM job (``squeue -o %L``), or None outside a job or when unknown."""
    job = os.environ.get("SLURM_JOB_ID")
    squeue = shutil.which("squeue")
    if not job or not squeue:
        return None
    import subprocess
    try:
        left = subprocess.run([squeue, "-h", "-j", job, "-o", "%L"], capture_output=True, text=True,
                              timeout=20).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return parse_slurm_time(left)


def parse_slurm_time(text: str) -> float | None:
    """SLURM's [days-]hours:minutes:seconds (or minutes:seconds) in seconds; None if unlimited."""
    m = re.fullmatch(r"(?:(\d+)-)?(?:(\d+):)?(\d+):(\d+)", text.strip())
    if not m:
        return None
    d, h, mi, s = (int(g) if g else 0 for g in m.groups())
    return ((d * 24 + h) * 60 + mi) * 60 + s


#: seconds between two readings of the time left in a SLURM job while the engine runs
SLURM_POLL_SECONDS = 15.0


class SlurmLimitWatch:
    """Asks the engine to checkpoint and stop (the stop file) once SLURM's time left, read again
    every SLURM_POLL_SECONDS, is down to ``margin`` seconds: a limit shortened after the start
    (``scontrol update JobId=N TimeLimit=...``) is met with a checkpoint at the step reached, before
    SLURM's SIGTERM. The deck's ``timer timeout`` only knows the limit at the start."""

    def __init__(self, stop_file: Path, margin: float):
        self.stop_file, self.margin = stop_file, margin
        self.last = time.monotonic()
        self.left_when_stopped: float | None = None

    def __call__(self) -> None:
        now = time.monotonic()
        if self.left_when_stopped is not None or now - self.last < SLURM_POLL_SECONDS:
            return
        self.last = now
        left = walltime_from_slurm()
        if left is not None and left <= self.margin:
            self.left_when_stopped = left
            try:
                self.stop_file.touch()
            except OSError:
                pass


def _checkpoints(work: Path) -> list[int]:
    """Steps of the checkpoints written by the deck's write_restart (renamed into place: whole)."""
    return sorted(int(m.group(1)) for p in work.iterdir() if (m := _CHECKPOINT.match(p.name)))


def _last_record_step(path: Path) -> int:
    """Step of the last complete line of a time series (-1 if none)."""
    try:
        with open(path, "rb") as fh:
            fh.seek(0, os.SEEK_END)
            fh.seek(max(0, fh.tell() - 65536))
            lines = fh.read().split(b"\n")[:-1]
    except OSError:
        return -1
    for line in reversed(lines):
        try:
            return int(line.split(None, 1)[0])
        except (ValueError, IndexError):
            continue
    return -1


def whole_periodic_checkpoints(work: Path) -> list[int]:
    """Steps of the restart files LAMMPS wrote during a run (``restart N periodic.*.restart``)
    that are known whole: a later one exists, or the time series went past their step (its
    lines are written after the restart file of the same step is closed)."""
    steps = sorted(int(m.group(1)) for p in work.iterdir() if (m := _PERIODIC.match(p.name)))
    if not steps:
        return []
    past = _last_record_step(work / "timeseries.txt")
    return steps[:-1] + ([steps[-1]] if past > steps[-1] else [])


def prune_checkpoints(work: Path) -> None:
    """Keep the newest whole checkpoint (and any newer file still being written); remove the rest."""
    whole = whole_periodic_checkpoints(work)
    atomic = _checkpoints(work)
    newest = max(whole + atomic, default=None)
    if newest is None:
        return
    for p in work.iterdir():
        m = _PERIODIC.match(p.name) or _CHECKPOINT.match(p.name)
        if m and int(m.group(1)) < newest:
            p.unlink(missing_ok=True)


class RunFolder:
    """The run directory and its work folder ``incomplete/`` (see the module docstring)."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        self.work = self.path / WORK

    def meta(self) -> dict | None:
        m = _read_json(self.path / "meta.json")
        return m if m and "shearcell_version" in m else None

    def work_meta(self) -> dict | None:
        m = _read_json(self.work / "meta.json")
        return m if m and "shearcell_version" in m else None

    def own_files(self, meta: dict | None) -> set[str]:
        """Names in DIR that a previous shearcell run (or its analysis) wrote."""
        names = own_files(self.path) | {OWN_FILES}
        if meta is not None:
            names |= set(RUN_FILES) | set(meta.get("files", {})) | set(meta.get("outputs", []))
        return names

    def foreign_files(self, meta: dict | None, scene_text: str) -> list[str]:
        own = self.own_files(meta)
        out = []
        if not self.path.exists():
            return out
        for p in sorted(self.path.iterdir()):
            if p.name in own or p.name == WORK or p.name.startswith(".snakemake"):
                continue
            if p.name == "scene.yaml" and p.is_file() and p.read_text(errors="replace") == scene_text:
                continue        # the scene itself, placed here by the workflow
            out.append(p.name)
        return out


# --- the run --------------------------------------------------------------------------------------
def run_scene(scene: Scene, outdir: str | Path, np: int = 1, timeout: float | None = None,
              allow_unsafe_dt: bool = False, walltime: float | None = None, launcher: str = "auto",
              force: bool = False, insitu: bool | None = None) -> dict:
    """Run (or resume, or find complete) one scene in ``outdir``; return the run's metadata.

    ``insitu`` (None: the scene's ``output.insitu``; True: on whatever the scene says, ``shearcell
    run --insitu``): the engine is :mod:`shearcell.insitu` (serial): the contact sums are also
    computed in memory at the contact-dump steps and written to ``insitu.jsonl``. The deck says
    so in its header, so its sha256 differs: a folder completed the other way is not complete for
    this run (it is rerun; the previous run stays until the new one has succeeded).

    ``walltime``: seconds this job may still run (default: what SLURM says is left, else none);
    the engine checkpoints and stops ``WALLTIME_MARGIN`` before it. ``timeout``: a hard limit
    after which the engine is killed. The preflight (``shearcell check``) runs first and refuses
    what cannot work (``allow_unsafe_dt`` skips it: only for testing the guards). Raises
    CheckRefused, RunFailed, RunInterrupted or RunRefused.
    """
    if not allow_unsafe_dt:
        from .check import check_scene
        check_scene(scene, np).raise_if_refused()
    deck = render(scene, allow_unsafe_dt=allow_unsafe_dt, insitu=insitu)
    return run_deck(deck, scene, outdir, np, timeout, launcher=launcher, force=force, walltime=walltime)


def run_deck(deck: Deck, scene: Scene, outdir: str | Path, np: int = 1,
             timeout: float | None = None, **kw) -> dict:
    """Run an already rendered deck (see :func:`run_scene`)."""
    run = Run(scene, deck, RunFolder(outdir), np, kw.pop("launcher", "auto"), kw.pop("force", False))
    # a deck rendered with in-situ reductions (output.insitu, or render(..., insitu=True)): the
    # engine is shearcell.insitu (contact sums in memory, insitu.jsonl; serial). Only the deck
    # decides, so its sha256 tells such a run folder apart.
    run.insitu = bool(deck.params.get("insitu"))
    if run.insitu and np != 1:
        from .scene import insitu_rank_refusal
        raise RunRefused(insitu_rank_refusal(scene, np) if scene.insitu else
                         f"--insitu: in-situ reductions run on one MPI rank only (np = 1), not {np}")
    if run.insitu:
        from .insitu import SPLIT
        if SPLIT not in deck.text or getattr(scene, "engine", "lammps") != "lammps":
            raise RunRefused("in-situ reductions need the LAMMPS Lees-Edwards shear deck "
                             "(engine lammps, the shear geometry)")
        if not deck.params.get("contacts"):
            raise RunRefused(f"{scene.source}: in-situ reductions need a contact dump to reduce, and no "
                             "observable of the scene needs contacts")
    return run.execute(timeout, kw.pop("walltime", None))


class Run:
    def __init__(self, scene: Scene, deck: Deck, folder: RunFolder, np: int, launcher: str, force: bool):
        self.scene, self.deck, self.folder, self.np, self.force = scene, deck, folder, np, force
        self.launcher = choose_launcher(np, launcher)
        self.scene_text = scene.to_yaml()
        self.insitu = False

    # -- deciding what to do with the folder --
    def _check_folder(self) -> str:
        """'complete', 'resume' or 'fresh'; raises RunRefused for a folder this run must not use."""
        f = self.folder
        old = f.meta()
        if old is not None:
            # output.insitu changes how the contact sums are computed, not the run: such a folder
            # is rerun (its deck differs), not refused as another scene's
            diff = _other_scene(old.get("scene", {}), self.scene.data)
            if diff and not self.force:
                raise RunRefused(f"{f.path} holds a run of another scene ({'; '.join(diff[:8])}); "
                                 "choose another folder, or give --force to replace it once the new "
                                 "run has succeeded")
            if not diff and old.get("status") == "ok" and old.get("deck_sha256") == self.deck.sha256 \
                    and not self.force:
                return "complete"
        foreign = f.foreign_files(old, self.scene_text)
        if foreign and not self.force:
            raise RunRefused(f"{f.path} is not a shearcell run folder (it holds {', '.join(foreign[:5])}"
                             f"{' ...' if len(foreign) > 5 else ''}); choose an empty or new folder, or give "
                             "--force to run there (files shearcell did not write are never deleted)")
        work = f.work_meta()
        if work is not None:
            diff = _other_scene(work.get("scene", {}), self.scene.data)
            reason = None
            if diff:
                reason = f"an unfinished run of another scene ({'; '.join(diff[:8])})"
            elif bool(work.get("insitu", False)) != self.insitu:
                reason = (f"an unfinished run {'with' if work.get('insitu') else 'without'} in-situ "
                          f"reductions (output.insitu, --insitu), and this run is "
                          f"{'with' if self.insitu else 'without'}: resumed, its insitu.jsonl would "
                          "miss the frames before the checkpoint")
            elif work.get("deck_sha256") != self.deck.sha256:
                reason = "an unfinished run whose deck differs (another shearcell version rendered it)"
            elif work.get("status") == "failed":
                reason = f"a run that failed ({work.get('failure')})"
            if reason:
                if not self.force:
                    raise RunRefused(f"{f.work} holds {reason}; give --force to discard it and start over")
                return "fresh"
            if _checkpoints(f.work) or whole_periodic_checkpoints(f.work) or (f.work / "final.restart").exists():
                return "resume"
        elif f.work.exists() and any(p.name != ".lock" for p in f.work.iterdir()):
            if not self.force:
                raise RunRefused(f"{f.work} exists but holds no shearcell run record; remove it or give --force")
            # not ours: never deleted, only moved aside
            f.work.replace(f.path / f"{WORK}.before-shearcell")
        return "fresh"

    def execute(self, timeout: float | None, walltime: float | None) -> dict:
        f = self.folder
        f.path.mkdir(parents=True, exist_ok=True)
        state = self._check_folder()
        if state == "complete":
            meta = f.meta()
            meta["already_complete"] = True
            return meta
        if f.meta() is None:
            # no complete run here (a workflow job replacing the run deleted it, or it never was):
            # an analysis left in DIR is of a run that is gone, and must not be reported
            remove_analysis(f.path)
        f.work.mkdir(exist_ok=True)
        lock = open(f.work / ".lock", "w")
        try:
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise RunRefused(f"{f.work} is being run by another shearcell process right now") from None
        try:
            if state == "fresh":
                self._start_fresh()
            meta = self._work_record()
            if walltime is None:
                walltime = walltime_from_slurm()
            return self._session(meta, timeout, walltime)
        finally:
            lock.close()

    # -- the work folder --
    def _start_fresh(self) -> None:
        w = self.folder.work
        for p in w.iterdir():
            if p.name != ".lock":
                shutil.rmtree(p) if p.is_dir() else p.unlink()
        s = self.scene
        (w / "scene.yaml").write_text(self.scene_text)
        self.deck.write(w, "in.shear")
        if s.geometry == "walls":
            from .walls import walls_packing
            walls_packing(s).write_data(w / "grains.data")
        else:
            make_packing(s.N, s.dimension, s.d_min, s.d_max, s.mean_grain_volume,
                         int(s.data["seed"])).write_data(w / "grains.data")
        p = self.deck.params
        _write_json(w / "meta.json", {
            "shearcell_version": __version__, "name": s.name, "status": "new", "scene": s.data,
            "deck_sha256": self.deck.sha256, "engine": s.engine, "geometry": s.geometry,
            "insitu": self.insitu,
            "inertia": s.inertia,
            "derived": {k: p[k] for k in ("kn", "kt", "gamma_n", "gamma_t", "dt", "t_c", "dt_over_tc",
                                          "e_small", "e_large", "gamma_dot", "steps_compress",
                                          "steps_prep", "steps_transient", "steps_sample",
                                          "step_sample0", "step_end", "segment_steps", "n_segments", "every_checkpoint",
                                          "every_ts", "every_grains", "every_contacts", "T_max",
                                          "pdamp")},
            "segment_ends": self.deck.segment_ends,
            "sessions": [],
            **({"walls": {k: p[k] for k in ("n_flow", "n_bottom", "n_top", "n_row", "L_x", "area", "load",
                                            "y_bottom_surface", "y_top_surface", "inertia")}}
               if s.geometry == "walls" else {}),
        })

    def _work_record(self) -> dict:
        return _read_json(self.folder.work / "meta.json")

    def _resume_point(self) -> int:
        """Cut every output back to the latest checkpoint; return its step (0: none)."""
        w = self.folder.work
        periodic, atomic = whole_periodic_checkpoints(w), _checkpoints(w)
        if not periodic and not atomic:
            return 0
        s = max(periodic + atomic)
        if s not in atomic:
            os.replace(w / f"periodic.{s}.restart", w / f"checkpoint.{s}.restart")
        for p in list(w.iterdir()):          # older checkpoints, and a restart file cut short
            m = _PERIODIC.match(p.name) or _CHECKPOINT.match(p.name)
            if m and int(m.group(1)) != s or (m and p.name.startswith("periodic.")):
                p.unlink()
        for name in ("contacts.txt", "collisions.grains.txt", "collisions.contacts.txt"):
            truncate_text_dump(w / name, s)
        for part in w.glob("grains.*.bin"):
            truncate_binary_dump(part, s)
        for name in ("timeseries.txt", "virial.txt"):
            strictly_increasing(w / name, upto=s)
        if self.insitu:
            from .insitu import truncate
            truncate(w / "insitu.jsonl", s)
        return s

    def _session(self, meta: dict, timeout: float | None, walltime: float | None) -> dict:
        w, p = self.folder.work, self.deck.params
        if (w / "final.restart").exists():          # finished, but not yet finalised
            return self._finalise(meta)
        last = meta["sessions"][-1] if meta.get("sessions") else {}
        here = workflow_ancestor()
        if last.get("stop_signal") and here is not None and last.get("workflow") == here:
            raise RunInterrupted(f"run {self.folder.path} was stopped by {last['stop_signal']} in this workflow "
                                 "invocation; not resumed by its retry (run the workflow again to resume)",
                                 getattr(signal, last["stop_signal"], None))
        resume = self._resume_point()
        n = len(meta["sessions"]) + 1
        var = {"resume": resume, "session": n, "walltime": 0,
               "dump_first": max(p["step_sample0"], resume + 1)}
        if p.get("adaptive"):                   # target_error: shearcell/adaptive.py
            from . import adaptive
            stop = adaptive.session_stop(self, meta, resume)
            if stop is None:
                adaptive.end_here(self, meta, resume, lambda m: _write_json(w / "meta.json", m))
                return self._finalise(meta)
            var["step_stop"] = stop
        if resume:
            var["k_first"] = (resume - p["steps_compress"]) // p["segment_steps"] + 1
            var["ly_shear0_resumed"] = float((w / "shear_start.txt").read_text().split()[0])
        if walltime is not None:
            margin = walltime_margin(walltime)
            if walltime - margin < 1:
                raise RunInterrupted(f"run {self.folder.path}: only {walltime:.0f} s of wall time left; "
                                     "not starting (resubmit with more time)")
            var["walltime"] = int(walltime - margin)
        log_name = f"log.{n}.lammps"
        if self.scene.engine == "liggghts":
            from .engine import EngineError, liggghts_binary
            if self.launcher != "serial":
                raise EngineError("engine liggghts runs serially here (np = 1): its MPI is OpenMPI, "
                                  "the workflow's launchers are the lammps wheel's MPICH and srun")
            lmp, env = liggghts_binary()
        elif self.scene.engine == "yade":
            from .engine import EngineError, yade_binary
            if self.launcher != "serial":
                raise EngineError("engine yade runs serially here (np = 1)")
            lmp, env = yade_binary()
        else:
            lmp, env = engine_binary()
        if self.launcher != "srun":
            # inside a SLURM step (srun --mpi=pmi2) a serial engine (or mpirun's ranks, which get
            # their own) must not try to join its PMI
            env = {k: v for k, v in env.items() if not k.startswith(("PMI_", "PMIX_", "PMI2_"))}
        if self.insitu:
            lmp = [sys.executable, "-m", "shearcell.insitu"]
        if p.get("plugin"):               # fix pyy/barostat (shearcell/plugin.py), loaded by the deck
            from .plugin import install
            install(w)
        if self.scene.engine == "yade":
            # yade runs only a file named *.py; the session's log is its argument (no -var: a YADE
            # run has no checkpoint to resume from, so every session starts from the beginning)
            link = w / "in.shear.py"
            link.unlink(missing_ok=True)
            link.symlink_to("in.shear")
            cmd = [lmp, "-n", "-x", "in.shear.py", log_name]
        else:
            cmd = [*launch_prefix(self.np, self.launcher), *([lmp] if isinstance(lmp, str) else lmp),
                   "-in", "in.shear", "-log", log_name,
                   "-screen", "none", "-nocite"]
            for k, v in var.items():
                cmd += ["-var", k, repr(v) if isinstance(v, float) else str(v)]
        session = {"session": n, "started": time.strftime("%Y-%m-%dT%H:%M:%S%z"), "pid": os.getpid(),
                   "host": os.uname().nodename, "launcher": self.launcher, "mpi_ranks": self.np,
                   "resumed_from_step": resume or None, "command": cmd, "walltime_seconds": walltime,
                   "workflow": here}
        meta["sessions"].append(session)
        meta["status"] = "running"
        _write_json(w / "meta.json", meta)
        # LIGGGHTS's and YADE's decks cannot see a stop request (no fix halt) and have no
        # checkpoint to write: they are killed at once rather than after the grace time
        grace = {"grace": 0.0} if self.scene.engine in NO_CHECKPOINTS else {}
        watch = (SlurmLimitWatch(w / STOP_FILE, walltime_margin(walltime))
                 if walltime is not None and os.environ.get("SLURM_JOB_ID") else None)

        def housekeeping():
            prune_checkpoints(w)
            if watch is not None:
                watch()
        log = w / log_name

        def started() -> bool:           # the engine printed its version line
            return log.exists() and engine_version(log.read_text(errors="replace")) is not None
        out, failures = supervise_start(cmd, w, w / "engine.out", started, LAUNCH_ATTEMPTS,
                                        LAUNCH_PAUSE_SECONDS, timeout=timeout, env=env,
                                        every_5s=housekeeping, **grace)
        if failures:                     # launched again: nothing was computed by these
            session["launch_failures"] = failures
        if watch is not None and watch.left_when_stopped is not None:
            session["slurm_time_left_at_stop"] = watch.left_when_stopped
        self._walltime_left = None if walltime is None else walltime - out.wall_seconds
        log_text = (w / log_name).read_text(errors="replace") if (w / log_name).exists() else ""
        # the children's CPU covers serial and mpirun ranks; srun's ranks only appear in the log
        in_log = cpu_seconds_in_log(log_text)
        session.update(returncode=out.returncode, cpu_seconds=max(out.cpu_seconds, in_log),
                       cpu_seconds_children=out.cpu_seconds, cpu_seconds_log=in_log,
                       wall_seconds=out.wall_seconds, engine_version=engine_version(log_text),
                       mpi_ranks_in_log=mpi_ranks_in_log(log_text))
        prune_checkpoints(w)
        steps = _checkpoints(w) + whole_periodic_checkpoints(w)
        session["checkpoint_step"] = max(steps) if steps else None
        return self._conclude(meta, session, out, log_text, timeout)

    def _conclude(self, meta: dict, session: dict, out: Outcome, log_text: str, timeout) -> dict:
        w, where = self.folder.work, self.folder.path
        done = re.search(r"^SHEARCELL-DONE", log_text, re.M) and out.returncode == 0 and not out.killed
        stopped = bool(re.search(r"^SHEARCELL-STOPPED", log_text, re.M)) and out.returncode == 0
        if done:
            session["outcome"] = "done"
            return self._finalise(meta)
        if re.search(r"^SHEARCELL-PAUSED", log_text, re.M) and out.returncode == 0 and not out.killed:
            # an adaptive run's planned stop: the next session checks the targets, then extends or ends
            session["outcome"] = "paused"
            meta["status"] = "extending"
            _write_json(w / "meta.json", meta)
            return self._session(meta, timeout, self._walltime_left)
        reason = None
        if out.timed_out:
            reason = (f"the run exceeded its time limit of {timeout:g} s and was killed "
                      "(a blown-up box can make LAMMPS crawl without stopping)")
        elif not out.stop_signal and not stopped:
            reason = failure_reason(log_text, self.deck.params) or (
                f"{ENGINE_NAMES[self.scene.engine]} exited with code {out.returncode} without an ERROR line"
                + (" before it started" if engine_version(log_text) is None else "")
                + f"; the end of {w / 'engine.out'}:\n{output_tail(w / 'engine.out')}\n")
        if reason:
            session["outcome"] = "failed"
            meta.update(status="failed", failure=reason)
            _write_json(w / "meta.json", meta)
            raise RunFailed(f"run {where} failed: {reason} (log and meta.json kept in {w})")
        ckpt = session["checkpoint_step"]
        if out.stop_signal:
            why = f"stopped by {signal.Signals(out.stop_signal).name}"
            session["stop_signal"] = signal.Signals(out.stop_signal).name
        else:
            why = "stopped before the wall-time limit"
        if out.killed:
            why += " (the engine did not stop in time and was killed)"
        where_ckpt = (f"checkpoint at step {ckpt}" if ckpt else
                      f"no checkpoint ({ENGINE_NAMES[self.scene.engine]} runs write none): it restarts from the beginning"
                      if self.scene.engine in NO_CHECKPOINTS else "no checkpoint yet (it restarts from the beginning)")
        session["outcome"] = "interrupted"
        meta.update(status="interrupted", interruption=why, checkpoint_step=ckpt)
        _write_json(w / "meta.json", meta)
        again = "to run it again" if self.scene.engine in NO_CHECKPOINTS else "to resume"
        raise RunInterrupted(f"run {where} interrupted: {why}; {where_ckpt}; run the same command again "
                             f"{again}", out.stop_signal)

    # -- completion: finalise in the work folder, then swap into the run folder --
    def _finalise(self, meta: dict) -> dict:
        w, f = self.folder.work, self.folder
        for name in ("timeseries.txt", "virial.txt"):
            strictly_increasing(w / name)
        if self.deck.params["grains"] and self.deck.params.get("grain_file", "grains.bin") == "grains.bin":
            parts = sorted(w.glob("grains.*.bin"), key=lambda q: int(q.name.split(".")[1]))
            join_files(parts, w / "grains.bin")
        logs = sorted(w.glob("log.*.lammps"), key=lambda q: int(q.name.split(".")[1]))
        join_files(logs, w / "log.lammps")
        sessions = meta["sessions"]
        log_text = (w / "log.lammps").read_text(errors="replace")
        names = [*self.deck.outputs, "in.shear", "grains.data", "scene.yaml",
                 *(["shearcell_pyy.so"] if self.deck.params.get("plugin") else [])]
        missing = [n for n in names if not (w / n).exists()]
        if missing:
            meta.update(status="failed", failure=f"the engine finished without writing {', '.join(missing)}")
            _write_json(w / "meta.json", meta)
            raise RunFailed(f"run {f.path} failed: {meta['failure']}")
        meta.update(
            status="ok",
            engine_version=engine_version(log_text),
            command=sessions[-1]["command"],
            mpi_ranks=self.np,
            mpi_ranks_in_log=mpi_ranks_in_log(log_text),
            launcher=self.launcher,
            cpu_seconds=sum(s.get("cpu_seconds", 0.0) for s in sessions),
            wall_seconds=sum(s.get("wall_seconds", 0.0) for s in sessions),
            sampling_strain=_sampling_strain(self.scene) if not self.deck.params.get("adaptive") else None,
            outputs=self.deck.outputs,
            restarts=[s["resumed_from_step"] for s in sessions if s.get("resumed_from_step")],
            scene_sha256=file_record(w / "scene.yaml")["sha256"],
            files={n: file_record(w / n) for n in names},
        )
        if self.deck.params.get("adaptive"):
            from .adaptive import at_finalise
            meta["sampling_strain"] = at_finalise(self, meta)
        from .check import step_verdict
        meta["stability"] = step_verdict(self.deck.params)     # 'degraded' runs are refused by the analysis
        meta.pop("interruption", None)
        meta.pop("checkpoint_step", None)
        self._swap_in(meta)
        return meta

    def _swap_in(self, meta: dict) -> None:
        """Move the finished run from incomplete/ into the run folder, meta.json last."""
        f, w = self.folder, self.folder.work
        old = f.meta()
        own = f.own_files(old)
        incoming = [n for n in meta["files"] if n != "scene.yaml"] + ["log.lammps", "shear_start.txt"]
        # what the previous run (or its analysis) left goes: it is stale now
        for name in sorted(own):
            p = f.path / name
            if name == "scene.yaml" or not p.is_file():
                continue
            p.unlink()
        for name in incoming:
            target = f.path / name
            if target.exists():             # not ours (ours were removed above): keep it aside
                target.replace(f.path / f"{name}.before-shearcell")
            (w / name).replace(target)
        scene_file = f.path / "scene.yaml"
        if not scene_file.exists() or scene_file.read_text(errors="replace") != self.scene_text:
            if scene_file.exists() and "scene.yaml" not in own:
                scene_file.replace(f.path / "scene.yaml.before-shearcell")
            (w / "scene.yaml").replace(scene_file)
        _write_json(f.path / "meta.json", meta)
        record_own_files(f.path, [*incoming, "scene.yaml", "meta.json"])
        shutil.rmtree(w)


def _sampling_strain(scene: Scene) -> list[float]:
    """Strain at the end of preparation, of the transient, of sampling."""
    import itertools
    return list(itertools.accumulate(float(scene.data["strain"][k])
                                     for k in ("preparation", "transient", "sampling")))
