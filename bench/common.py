"""Shared by the benchmarks: where to put data, and how to record a result with its command."""
from __future__ import annotations

import json
import os
import platform
import resource
import shlex
import subprocess
import sys
import time
from pathlib import Path

from shearcell.analysis.lammps_log import SECTIONS, last_loop, loops

HERE = Path(__file__).resolve().parent
OUT = HERE / "out"          # generated data (not committed)
RESULTS = HERE / "results"  # measured figures (committed)

#: the start of a LAMMPS deck of N random polydisperse disks (d in [0.8, 1.2]) in a sheared
#: L x L cell; a benchmark adds its forces, integration and dumps
DISKS_DECK_HEAD = """
units lj
dimension 2
atom_style sphere
boundary p p p
comm_modify vel yes
region box prism 0 {L} 0 {L} -0.5 0.5 {tilt} 0 0
create_box 1 box
create_atoms 1 random {N} 99 NULL
variable d atom 0.8+0.4*random(0,1,7)
set group all diameter v_d
set group all density/disc 1.0
"""


def timed_process(cmd: list[str], env: dict, what: str) -> tuple[str, float, float]:
    """Run ``cmd`` as a whole process: (its stdout, wall seconds, CPU seconds of it and its
    children). A failure stops the benchmark with the end of its stderr, naming ``what``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    out = subprocess.run(cmd, capture_output=True, text=True, env=env)
    wall = time.perf_counter() - t0
    if out.returncode:
        raise SystemExit(f"{what} failed:\n{out.stderr[-3000:]}")
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return out.stdout, wall, after.ru_utime - before.ru_utime + after.ru_stime - before.ru_stime


def record(name: str, data: dict, folder: Path | None = None) -> Path:
    """Write bench/results/<name>.json (or folder/<name>.json) with the command and the machine."""
    folder = RESULTS if folder is None else Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    doc = {
        "benchmark": name,
        "command": " ".join(shlex.quote(a) for a in [Path(sys.executable).name, *sys.argv]),
        "date": time.strftime("%Y-%m-%d %H:%M:%S"),
        "machine": {"cpus": os.cpu_count(), "platform": platform.platform(),
                    "python": platform.python_version()},
        **data,
    }
    path = folder / f"{name}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(doc, indent=2) + "\n")
    tmp.replace(path)
    print(json.dumps(doc, indent=2))
    return path


def loop_time(log_text: str) -> tuple[float, int, int]:
    """(seconds, steps, atoms) of the last 'Loop time' line of a LAMMPS log."""
    lp = last_loop(log_text)
    return lp.seconds, lp.steps, lp.atoms


def timing_breakdown(log_text: str) -> dict:
    """Loop time, steps, atoms and the section times ("MPI task timing breakdown") of the last run."""
    lp = last_loop(log_text)
    return {"loop_seconds": lp.seconds, "steps": lp.steps, "atoms": lp.atoms,
            "sections": {name: lp.section(name) for name in SECTIONS}}


def cpu_share(log_text: str) -> float:
    """The last run's "% CPU use" of a LAMMPS log as a fraction, at most 1 (CPU, not wall, time on
    a shared machine: loop time x this)."""
    found = loops(log_text)
    return found[-1].cpu_share if found and found[-1].cpu_share is not None else 1.0


#: written into the folders deck_folder fills, so that only those are ever emptied again
DECK_FOLDER_MARK = ".bench-deck-folder"


def _refuse_foreign(folder: Path, what: str) -> None:
    raise SystemExit(f"{folder}: holds files this benchmark did not write ({what}); "
                     "remove it yourself or give another --name")


def clear_run_folder(folder: Path) -> None:
    """Remove a run folder a benchmark made before (a shearcell run record, finished or not), so
    that its next run starts fresh; a folder holding anything else is refused, never deleted."""
    import json
    import shutil
    folder = Path(folder)
    if not folder.exists():
        return
    for meta in (folder / "meta.json", folder / "incomplete" / "meta.json"):
        try:
            if "shearcell_version" in json.loads(meta.read_text()):
                shutil.rmtree(folder)
                return
        except (OSError, ValueError):
            continue
    if any(folder.iterdir()):
        _refuse_foreign(folder, "no shearcell run record")
    folder.rmdir()


def deck_folder(folder: Path, text: str, scene, deck_name: str = "in.shear") -> Path:
    """An emptied ``folder`` holding a deck text and the scene's grains (grains.data from its seed),
    for benchmarks that run a variant of a rendered deck directly. Only a folder that is empty or
    that this function filled before (its mark file) is emptied."""
    import shutil
    from shearcell.packing import make_packing
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    entries = list(folder.iterdir())
    if entries and not (folder / DECK_FOLDER_MARK).is_file():
        _refuse_foreign(folder, f"no {DECK_FOLDER_MARK}")
    for p in entries:
        shutil.rmtree(p) if p.is_dir() else p.unlink()
    (folder / DECK_FOLDER_MARK).write_text("made by bench/common.py deck_folder\n")
    (folder / deck_name).write_text(text)
    if "plugin          load ./shearcell_pyy.so" in text:
        from shearcell.plugin import install
        install(folder)
    make_packing(scene.N, scene.dimension, scene.d_min, scene.d_max, scene.mean_grain_volume,
                 int(scene.data["seed"])).write_data(folder / "grains.data")
    return folder
