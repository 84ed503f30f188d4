"""Runs: render a scene's deck, run the engine under guards, record metadata.

A run directory holds ``scene.yaml`` (validated, defaults filled), ``in.shear`` (the deck),
``log.lammps``, the outputs the deck writes, and ``meta.json``, written last and atomically:
a run is complete only when ``meta.json`` says ``"status": "ok"``. When LAMMPS aborts, a guard
stops it, or the time limit passes, :class:`RunFailed` carries the quoted ERROR line or the
guard's reason, the log is kept, the data outputs are renamed ``*.incomplete`` and ``meta.json``
says ``"status": "failed"``.
"""
from __future__ import annotations

import itertools
import json
import os
import re
import resource
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

from . import __version__
from .deck import Deck, render
from .scene import Scene

ENGINE = "lammps"

#: what each deck guard means, keyed by its fix id
GUARD_REASONS = {
    "guard_temperature": "granular temperature T = {value} exceeded the bound T_max = {T_max:.6g} "
                         "(the system is heating without bound: time step too large or a blow-up)",
    "guard_height_high": "box height L_y/L_y(shear start) = {value} exceeded {height_ratio_max:g} "
                         "(pressure control lost: the box is inflating)",
    "guard_height_low": "box height L_y/L_y(shear start) = {value} fell below {height_ratio_min:g} "
                        "(pressure control lost: the box is collapsing)",
    "guard_overlap": "largest overlap delta/d_min (d_min: the smallest grain) = {value} exceeded {overlap_max:g} "
                     "(time step too large for the stiffness, or grains passing through each other)",
    "guard_energy": "energy balance |E - E(0) - W|/(E(0) + |W|) = {value} exceeded {energy_error_max:g} "
                    "(undamped grains: the integrator is not conserving energy, time step too large)",
}
_HALT = re.compile(r"Fix halt condition for fix-id (\S+) met on step (\d+) with value (\S+)")


class RunFailed(RuntimeError):
    """The engine did not finish cleanly; the message says why (ERROR line or guard)."""


def find_executable(name: str) -> str:
    """An executable from this Python's environment first (the lammps wheel), then PATH."""
    here = Path(sys.executable).parent / name
    if here.exists():
        return str(here)
    found = shutil.which(name)
    if not found:
        raise RunFailed(f"cannot find '{name}': install the package with pip (it brings lammps[mpi])")
    return found


def engine_version(log_text: str) -> str | None:
    """The exact version line LAMMPS prints first, e.g. 'LAMMPS (22 Jul 2025 - Update 4)'."""
    m = re.search(r"^(LAMMPS \([^)]*\))", log_text, re.M)
    return m.group(1) if m else None


def mpi_ranks_in_log(log_text: str) -> int | None:
    m = re.search(r"on (\d+) procs? for", log_text)
    return int(m.group(1)) if m else None


def failure_reason(log_text: str, params: dict) -> str | None:
    """The guard's reason, or the first LAMMPS ERROR line quoted, or None if none is in the log."""
    m = _HALT.search(log_text)
    if m:
        fix_id, step, value = m.groups()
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


def engine_command(deck_name: str, np: int) -> list[str]:
    lmp = find_executable("lmp")
    cmd = [lmp, "-in", deck_name, "-log", "log.lammps", "-screen", "none", "-nocite"]
    if np > 1:
        cmd = [find_executable("mpirun"), "-np", str(np), *cmd]
    return cmd


def run_deck(deck: Deck, scene: Scene, outdir: str | Path, np: int = 1,
             timeout: float | None = None) -> dict:
    """Run a rendered deck in ``outdir``; return the metadata written to ``meta.json``."""
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    for stale in ["meta.json", *deck.outputs, "log.lammps"]:
        (outdir / stale).unlink(missing_ok=True)
    scene_file = outdir / "scene.yaml"
    if not scene_file.exists() or scene_file.read_text() != scene.to_yaml():
        scene_file.write_text(scene.to_yaml())
    deck.write(outdir, "in.shear")
    cmd = engine_command("in.shear", np)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.monotonic()
    timed_out = False
    with open(outdir / "engine.out", "wb") as out:
        proc = subprocess.Popen(cmd, cwd=outdir, stdout=out, stderr=subprocess.STDOUT, env=env,
                                start_new_session=True)
        try:
            rc = proc.wait(timeout=timeout)
        except subprocess.TimeoutExpired:
            timed_out = True
            os.killpg(proc.pid, signal.SIGKILL)
            rc = proc.wait()
    wall = time.monotonic() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    log_path = outdir / "log.lammps"
    log_text = log_path.read_text(errors="replace") if log_path.exists() else ""
    p = deck.params
    meta = {
        "shearcell_version": __version__,
        "name": scene.name,
        "scene": scene.data,
        "deck_sha256": deck.sha256,
        "engine": ENGINE,
        "engine_version": engine_version(log_text),
        "command": cmd,
        "mpi_ranks": np,
        "mpi_ranks_in_log": mpi_ranks_in_log(log_text),
        "cpu_seconds": cpu,
        "wall_seconds": wall,
        "derived": {k: p[k] for k in ("kn", "kt", "gamma_n", "gamma_t", "dt", "t_c", "dt_over_tc",
                                      "e_small", "e_large", "gamma_dot", "steps_compress",
                                      "steps_prep", "steps_transient", "steps_sample",
                                      "step_sample0", "every_ts", "every_grains",
                                      "every_contacts", "T_max", "pdamp")},
        # strain at the end of preparation, of the transient, of sampling
        "sampling_strain": list(itertools.accumulate(
            float(scene.data["strain"][k]) for k in ("preparation", "transient", "sampling"))),
        "outputs": deck.outputs,
    }
    reason = None
    if timed_out:
        reason = (f"the run exceeded its time limit of {timeout:g} s and was killed "
                  "(a blown-up box can make LAMMPS crawl without stopping)")
    elif rc != 0 or not re.search(r"^SHEARCELL-DONE", log_text, re.M):
        reason = failure_reason(log_text, p) or (
            f"LAMMPS exited with code {rc} without an ERROR line; see {outdir / 'engine.out'}")
    if reason:
        for name in deck.outputs:
            f = outdir / name
            if f.exists():
                f.replace(f.with_name(f.name + ".incomplete"))
        meta.update(status="failed", failure=reason)
        _write_json(outdir / "meta.json", meta)
        raise RunFailed(f"run {outdir} failed: {reason} (log kept: {log_path})")
    meta["status"] = "ok"
    _write_json(outdir / "meta.json", meta)
    return meta


def run_scene(scene: Scene, outdir: str | Path, np: int = 1, timeout: float | None = None,
              allow_unsafe_dt: bool = False) -> dict:
    """Render and run one scene (see :func:`run_deck`)."""
    return run_deck(render(scene, allow_unsafe_dt=allow_unsafe_dt), scene, outdir, np, timeout)
