"""YADE runs outside a run folder (bench/bench_yade.py, tests/test_yade.py): the deck of a scene
(shearcell.deck.yade_deck, or a refused law with ``force``) and its initial packing written into a
folder, YADE run there under the engine's supervision, and its dumps analysed by the project's
analysis. A scene with ``engine: yade`` runs through ``shearcell run`` and the workflow instead
(shearcell/run.py); what YADE can give and the deck: shearcell/deck.py, docs/contact-laws.md.
Natural units (d = 1, rho = 1, stress unit P).
"""
from __future__ import annotations

import json
import signal
from pathlib import Path

from .analysis.errors import ShearcellError
from .deck import deck_parameters, yade_deck
from .engine import supervise, yade_binary
from .packing import make_packing
from .scene import Scene

def run_yade(scene: Scene, folder: str | Path, force: bool = False) -> dict:
    """Render the YADE deck into ``folder`` with the scene's initial packing (grains.data) and run
    it there, outside the workflow (bench/bench_yade.py); returns yade.json's record (CPU seconds,
    steps, atoms, version) and the deck parameters the analysis needs."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    yade_deck(scene, force).write(folder, "in.shear.py")
    make_packing(scene.N, 3, scene.d_min, scene.d_max, scene.mean_grain_volume,
                 int(scene.data["seed"])).write_data(folder / "grains.data")
    binary, env = yade_binary()
    (folder / "log.yade").unlink(missing_ok=True)
    # supervised as every engine is: it dies with this process (PR_SET_PDEATHSIG), and a stop
    # signal kills it at once (its deck cannot see a stop request, as LIGGGHTS's)
    out = supervise([binary, "-n", "-x", "in.shear.py", "log.yade"], folder, folder / "engine.out", env=env,
                    grace=0.0)
    if out.stop_signal:
        raise ShearcellError(f"{folder}: yade was stopped by {signal.Signals(out.stop_signal).name} "
                             "(it writes no checkpoint: run it again)")
    if out.returncode != 0 or not (folder / "yade.json").exists():
        log = (folder / "log.yade").read_text(errors="replace") if (folder / "log.yade").exists() else ""
        why = next((ln for ln in log.splitlines() if ln.startswith("SHEARCELL-ERROR")), f"see {folder / 'engine.out'}")
        raise ShearcellError(f"{folder}: yade stopped with status {out.returncode}: {why}")
    info = json.loads((folder / "yade.json").read_text())
    p = deck_parameters(scene)
    info.update(steps_compress=p["steps_compress"], dt=scene.dt, gamma_dot=scene.gamma_dot,
                sampling_start_strain=float(scene.data["strain"]["preparation"]) + float(scene.data["strain"]["transient"]))
    return info


def analyse_yade(folder: str | Path, info: dict):
    """The project's analysis of a YADE run's dumps (the imposed rate, the sampling window)."""
    from .analysis.driver import analyse
    folder = Path(folder)
    step0, dt, gd, lo = info["steps_compress"], info["dt"], info["gamma_dot"], info["sampling_start_strain"]
    return analyse(folder / "grains.txt", folder / "contacts.txt", shear_rate=gd, dimension=3,
                   strain_of_step=lambda s: (s - step0) * dt * gd,
                   keep_step=lambda s: (s - step0) * dt * gd >= lo - 1e-9, name=folder.name)
