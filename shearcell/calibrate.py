"""This machine's engine cost, measured: ``shearcell plan --calibrate``.

The constants of :mod:`shearcell.plan` were fitted on the project's machines. A calibration runs
:data:`SCENES` (small, short, representative: 2D and 3D under the every-N barostat, 2D at fixed
volume) through ``shearcell run`` in a temporary folder, in well under a minute of CPU, and reads
from each log the engine's CPU seconds per atom-step of the compression and of the shear stage
(LAMMPS's loop time times its "% CPU use": CPU time, not wall time) and the CPU the engine process
spent outside the loops (start-up, reading the data file, checkpoints). Its factors, per dimension
(and per dimension and protocol where a scene of it ran) and stage, are measured / predicted by
plan.py's model (ratios of sums over the scenes); ``plan`` multiplies the model's costs by
them and adds the start-up CPU per run.

Load on a shared machine: CPU time does not count the time a process waits for a core, so a busy
machine does not inflate it the way it inflates wall time; what it does change (shared caches and
memory bandwidth, a core's sibling thread, clock frequency) is in the calibration as measured then.
The record keeps the load average before and after; calibrate again when the load has changed much,
or on each kind of node a sweep will run on (the calibration is stored per host name).

Stored outside the repository, per machine: ``$XDG_CACHE_HOME/shearcell/calibration-<host>.json``
(``~/.cache`` when XDG_CACHE_HOME is unset), written to a temporary name and renamed.
"""
from __future__ import annotations

import json
import os
import re
import socket
import tempfile
import time
from pathlib import Path

from .analysis.errors import ShearcellError

#: small representative scenes: (name, partial scene); short strains (the cost per step is steady
#: after a few hundred steps)
_CONTACT = {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5}
_STRAIN = {"compression": 5, "preparation": 0.1, "transient": 0.05, "sampling": 0.8}
SCENES = {
    "2D-N800-I0.1-barostat": {"dimension": 2, "N": 800, "loading": {"protocol": "pressure", "I": 0.1}},
    "2D-N800-nu0.7-volume": {"dimension": 2, "N": 800, "loading": {"protocol": "volume", "nu": 0.7, "gamma_dot": 0.1}},
    "3D-N500-I0.2-barostat": {"dimension": 3, "N": 500, "loading": {"protocol": "pressure", "I": 0.2},
                              "strain": {**_STRAIN, "sampling": 0.4}},
}
VERSION = 1


class CalibrationError(ShearcellError, RuntimeError):
    pass


def calibration_path(host: str | None = None) -> Path:
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "shearcell" / f"calibration-{host or socket.gethostname()}.json"


def _loops(log: str) -> list[tuple[float, int, int, float]]:
    """(CPU seconds, steps, atoms, CPU share) of each run command's loop."""
    loops = re.findall(r"Loop time of (\S+) on \d+ procs for (\d+) steps with (\d+) atoms", log)
    use = [min(1.0, float(u) / 100) for u in re.findall(r"([\d.]+)% CPU use", log)]
    return [(float(t) * u, int(s), int(a), u) for (t, s, a), u in zip(loops, use)]


def measure(scene, folder: Path) -> dict:
    """Run one calibration scene in ``folder``; its measured and predicted costs."""
    from . import plan
    from .deck import deck_parameters
    from .run import run_scene
    meta = run_scene(scene, folder)
    p = deck_parameters(scene)
    loops = _loops((folder / "log.lammps").read_text(errors="replace"))
    comp = [lp for lp in loops if lp[1] == p["steps_compress"]][:1]
    shear = [lp for lp in loops if lp not in comp and lp[1] > 0]
    if not comp or not shear:
        raise CalibrationError(f"{folder}/log.lammps: no loop times of the compression and the shear "
                               "(expected 'Loop time of ...' lines)")
    c_comp = 1e6 * comp[0][0] / (comp[0][1] * comp[0][2])
    c_shear = 1e6 * sum(lp[0] for lp in shear) / sum(lp[1] * lp[2] for lp in shear)
    loop_cpu = comp[0][0] + sum(lp[0] for lp in shear)
    return {"dimension": scene.dimension, "protocol": scene.protocol, "N": scene.N, "cpu_seconds": meta["cpu_seconds"],
            "loop_cpu_seconds": loop_cpu, "outside_loops_cpu_seconds": max(0.0, meta["cpu_seconds"] - loop_cpu),
            "cpu_share": min(lp[3] for lp in [*comp, *shear]),
            "us_per_atom_step": {"compression": c_comp, "shear": c_shear},
            "model_us_per_atom_step": {"compression": plan.compress_cost(scene),
                                       "shear": plan.shear_cost(scene)}}


def calibrate(path: Path | None = None, scenes: dict | None = None) -> dict:
    """Measure this machine (see the module docstring) and store the record at ``path``."""
    from .scene import Scene
    path = Path(path) if path else calibration_path()
    load0 = list(os.getloadavg())
    t0 = time.time()
    runs = {}
    with tempfile.TemporaryDirectory(prefix="shearcell-calibrate-") as tmp:
        for name, part in (scenes or SCENES).items():
            data = {"seed": 3, "contact": _CONTACT, "strain": _STRAIN, "observables": [], **part}
            runs[name] = measure(Scene.from_dict(data, f"calibration scene {name}"), Path(tmp) / name)
    factors = {}
    for D in (2, 3):
        rs = [r for r in runs.values() if r["dimension"] == D]
        if not rs:
            continue
        factors[str(D)] = {st: sum(r["us_per_atom_step"][st] for r in rs) / sum(r["model_us_per_atom_step"][st] for r in rs)
                           for st in ("compression", "shear")}
    # and per dimension and protocol where one was run (the controller's cost is its own)
    for D, proto in {(r["dimension"], r["protocol"]) for r in runs.values()}:
        rs = [r for r in runs.values() if (r["dimension"], r["protocol"]) == (D, proto)]
        factors[f"{D}-{proto}"] = {st: sum(r["us_per_atom_step"][st] for r in rs)
                                   / sum(r["model_us_per_atom_step"][st] for r in rs) for st in ("compression", "shear")}
    record = {"version": VERSION, "host": socket.gethostname(), "date": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
              "cpus": os.cpu_count(), "load_average": {"before": load0, "after": list(os.getloadavg())},
              "wall_seconds": time.time() - t0, "cpu_seconds": sum(r["cpu_seconds"] for r in runs.values()),
              "factors": factors,
              "startup_cpu_seconds": sum(r["outside_loops_cpu_seconds"] for r in runs.values()) / len(runs),
              "runs": runs}
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text(json.dumps(record, indent=2) + "\n")
    tmp.replace(path)
    return record


def load_calibration(path: Path | None = None) -> dict | None:
    """This machine's stored calibration, or None when there is none (or it is unreadable: then a
    warning names it, and the model's constants price alone)."""
    path = Path(path) if path else calibration_path()
    if not path.exists():
        return None
    try:
        rec = json.loads(path.read_text())
        if rec.get("version") != VERSION or not isinstance(rec.get("factors"), dict):
            raise ValueError("not a calibration record of this shearcell version")
        return rec
    except (OSError, ValueError) as exc:
        import sys
        print(f"shearcell: warning: {path}: ignored ({exc}); run 'shearcell plan --calibrate' again", file=sys.stderr)
        return None
