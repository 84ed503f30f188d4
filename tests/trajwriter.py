"""Write grain frames (readers.Frame, from a run's LAMMPS dump) in the formats MDAnalysis reads,
with MDAnalysis's own writers, and the LAMMPS data file that gives their radii and masses.

The formats have no box origin: positions are written relative to the lower corner (x - xlo).
"""
from __future__ import annotations

import math
import warnings

import numpy as np


def write_data(path, frame) -> None:
    """A LAMMPS data file (atom_style sphere) of a frame: id type diameter density x y z, with
    density = mass / (4/3 pi r^3) (LAMMPS's read_data convention, 2D too)."""
    b = frame.box
    order = np.argsort(frame["id"])
    r, m = frame["radius"][order], frame["mass"][order]
    lines = ["grains written from a LAMMPS dump for the trajectory test", "",
             f"{len(order)} atoms", "1 atom types", "",
             f"{b.xlo!r} {b.xlo + b.lx!r} xlo xhi", f"{b.ylo!r} {b.ylo + b.ly!r} ylo yhi",
             f"{b.zlo!r} {b.zlo + b.lz!r} zlo zhi", f"{b.xy!r} 0.0 0.0 xy xz yz", "", "Atoms # sphere", ""]
    for k, i in enumerate(order):
        rk = float(r[k])
        rho = float(m[k]) / (4.0 / 3.0 * math.pi * rk ** 3)
        z = frame.get("z", np.zeros(len(order)))
        lines.append(f"{int(frame['id'][i])} 1 {2 * rk!r} {rho!r} {float(frame['x'][i])!r} {float(frame['y'][i])!r} "
                     f"{float(z[i])!r}")
    path.write_text("\n".join(lines) + "\n")


def _arrays(frame):
    """Positions (from the lower corner), velocities, forces (zero where the dump has none; a 2D
    dump's z), sorted by id, and the box edge vectors."""
    b = frame.box
    order = np.argsort(frame["id"])
    zero = np.zeros(len(order))
    lo = np.array([b.xlo, b.ylo, b.zlo if b.dimension == 3 else 0.0])
    x = np.column_stack([frame.get(a, zero)[order] for a in "xyz"]) - lo
    v = np.column_stack([frame.get(f"v{a}", zero)[order] for a in "xyz"])
    f = np.column_stack([frame.get(f"f{a}", zero)[order] for a in "xyz"])
    h = np.array([[b.lx, 0, 0], [b.xy, b.ly, 0], [b.xz, b.yz, b.lz]])
    return x, v, f, h


def write_mdanalysis(path, frames, velocities: bool = True, forces: bool | None = None) -> None:
    """frames through MDAnalysis's writer for path's suffix (H5MD, DCD, XTC), values as they are
    (no unit conversion), each with its timestep; forces if the dump has them (``forces`` None)."""
    import MDAnalysis as mda
    if forces is None:
        forces = "fx" in frames[0]
    n = len(frames[0])
    u = mda.Universe.empty(n, trajectory=True, velocities=velocities, forces=forces)
    u.trajectory.units = {"time": None, "length": None, "velocity": None, "force": None}
    ts = u.trajectory.ts
    kw = {"convert_units": False}
    if str(path).endswith(".h5md"):
        kw.update(velocities=velocities, forces=forces)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with mda.Writer(str(path), n, **kw) as w:
            for k, fr in enumerate(frames):
                x, v, f, h = _arrays(fr)
                ts.positions = x
                if velocities:
                    ts.velocities = v
                if forces:
                    ts.forces = f
                ts.triclinic_dimensions = h
                ts.data["step"] = fr.step
                ts.time = float(fr.step)
                ts.frame = k
                w.write(u)


def write_trr(path, frames) -> None:
    """frames as a GROMACS TRR with MDAnalysis's XDR writer (positions, velocities, forces, box,
    timestep), values as they are (MDAnalysis's TRRWriter cannot skip the unit conversion)."""
    from MDAnalysis.lib.formats.libmdaxdr import TRRFile
    with TRRFile(str(path), "w") as fh:
        for fr in frames:
            x, v, f, h = _arrays(fr)
            fh.write(x, v, f if "fx" in fr else None, h, fr.step, float(fr.step), 0.0, len(x))
