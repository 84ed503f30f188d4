"""Two-grain conformance decks: each engine's header, the project's contact-law lines for a scene
(shearcell.deck.contact_law_lines, the lines production decks include) and its time step, a
per-step grain dump; run with the engine and read back with the project's DumpReader."""
from __future__ import annotations

import subprocess
from pathlib import Path

import numpy as np

from shearcell.analysis.readers import DumpReader
from shearcell.deck import contact_law_lines
from shearcell.engine import engine_binary, liggghts_binary
from shearcell.packing import write_sphere_data

BOX = 10.0


def header(engine: str, D: int) -> str:
    """Units, box and atom style of a two-grain deck (the same settings as the engines' walls decks)."""
    bnd = "f f f" if D == 3 else "f f p"
    if engine == "lammps":
        return (f"units lj\ndimension {D}\natom_style sphere\natom_modify map array\nboundary {bnd}\nnewton on\n"
                f"comm_modify vel yes\nread_data grains.data\nset group all {'density/disc' if D == 2 else 'density'} 1.0\n")
    return (f"units lj\ndimension {D}\natom_style granular\natom_modify map array\nboundary {bnd}\nnewton off\n"
            "communicate single vel yes\nread_data grains.data\n")


def run_pair(engine: str, scene, folder: Path, diameters, positions, body: str, steps: int,
             masses: dict | None = None, velocities=None) -> list:
    """Run two (or more) grains under the scene's contact law for ``steps`` steps and return every
    frame of the dump (steps 0..steps): columns id mass x y z vx vy vz fx fy fz omegax omegay omegaz tqx tqy tqz.

    ``body`` holds the motion commands (integrators, velocities); ``masses`` sets masses by id;
    ``velocities`` (rows vx vy vz omegax omegay omegaz) go into the data file (LIGGGHTS's ``set``
    cannot set omega)."""
    folder.mkdir(parents=True, exist_ok=True)
    D = scene.dimension
    pos = np.asarray(positions, float)
    zlo, zhi = (-0.5, 0.5) if D == 2 else (0.0, BOX)
    write_sphere_data(folder / "grains.data", "conformance grains", f"0 {BOX!r} xlo xhi\n0 {BOX!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi",
                      np.asarray(diameters, float), pos)
    if velocities is not None:
        rows = "\n".join(f"{i + 1} " + " ".join(repr(float(v)) for v in row) for i, row in enumerate(velocities))
        with open(folder / "grains.data", "a") as fh:
            fh.write(f"\nVelocities\n\n{rows}\n")
    cols = "id mass x y z vx vy vz fx fy fz omegax omegay omegaz tqx tqy tqz"
    lines = [header(engine, D), contact_law_lines(scene, engine), f"timestep {scene.dt!r}\n"]
    for i, m in (masses or {}).items():
        lines.append(f"set atom {i} mass {m!r}\n")
    if D == 2:
        lines.append("fix plane all enforce2d\n")
    lines.append(body)
    lines.append(f"dump grains all custom 1 grains.txt {cols}\n")
    fmt = " ".join(["%d"] + ["%.17g"] * 16)
    lines.append(f'dump_modify grains format "{fmt}"\n' if engine == "liggghts"
                 else "dump_modify grains format float %.17g\n")
    lines.append(f"run {steps}\n")
    (folder / "in.pair").write_text("".join(lines))
    binary, env = engine_binary() if engine == "lammps" else liggghts_binary()
    subprocess.run(["nice", "-n", "10", binary, "-in", "in.pair", "-log", "log.pair", "-screen", "none"], cwd=folder,
                   env=env, check=True, timeout=120)
    return list(DumpReader(folder / "grains.txt", required=("id", "x", "y", "vx", "vy", "fx", "fy")))
