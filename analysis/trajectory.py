"""Grain trajectories in formats that MDAnalysis reads (H5MD, TRR, ...), as the native :class:`Frame`.

The analysis needs, of every grain in every frame, its id, position, velocity, radius and mass
(forces where the observables use them). A trajectory format carries positions, the box and the
timestep, some also velocities and forces (H5MD, TRR; not DCD or XTC); none of them carries a
grain's radius. Those come from a topology: a LAMMPS data file of ``atom_style sphere`` (or
LIGGGHTS's ``granular``), whose Atoms section gives each grain's diameter and density (LAMMPS's
mass: density x 4/3 pi r^3, in 2D too, as its read_data sets it; a ``Masses`` section is not used
for finite-size grains). The trajectory's atoms are the data file's atoms in increasing id order
(as LAMMPS writes dcd/h5md dumps and MDAnalysis writes any).

Values are taken as the file stores them (MDAnalysis's unit conversion is off: the numbers are in
the trajectory's own unit system). The box comes from the frame's three edge vectors, which must
be LAMMPS's restricted triclinic form a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz); the
formats have no origin, so positions are relative to the lower corner (xlo = ylo = zlo = 0).
Contacts still come from LAMMPS local dumps (:class:`.readers.DumpReader`), paired by timestep.

The native readers stay the default for LAMMPS dumps: on those they are many times faster than
MDAnalysis (bench/bench_readers.py, bench/results/readers.json). A format without velocities, or a topology without radii, is refused with
a message naming the file and what is missing.
"""
from __future__ import annotations

import math
import os
import re
import warnings
from pathlib import Path
from typing import Iterator

import numpy as np

from .box import Box
from .readers import DumpFormatError, DumpReader, Frame

#: suffixes read by MDAnalysis here (lower case); anything else is a LAMMPS dump for the native readers
TRAJECTORY_SUFFIXES = {".h5md": "H5MD", ".trr": "TRR", ".dcd": "DCD", ".xtc": "XTC", ".nc": "NCDF",
                       ".ncdf": "NCDF", ".trz": "TRZ", ".gsd": "GSD", ".tng": "TNG"}
#: atom styles whose Atoms lines are "id type diameter density x y z"
SPHERE_STYLES = ("sphere", "granular")


class TrajectoryError(DumpFormatError):
    """A trajectory or topology that cannot give the analysis what it needs; the message names
    the file and what is missing."""


def is_trajectory(spec) -> bool:
    """True if ``spec`` (a path, glob or list) names files of a format read through MDAnalysis."""
    if spec is None:
        return False
    first = str(spec) if isinstance(spec, (str, os.PathLike)) else (str(next(iter(spec), "")))
    return Path(first).suffix.lower() in TRAJECTORY_SUFFIXES


def read_data_grains(path: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(ids, radius, mass) of a LAMMPS data file's Atoms section, sorted by id.

    The section must name its style (``Atoms # sphere``, as write_data writes it), one of
    :data:`SPHERE_STYLES`; a grain of diameter 0 (a point particle) has no radius and is refused."""
    path = Path(path)
    try:
        lines = path.read_text(errors="replace").splitlines()
    except OSError as exc:
        raise TrajectoryError(f"{path}: cannot read ({exc.strerror})") from None
    start = style = None
    for i, line in enumerate(lines):
        m = re.match(r"^\s*Atoms\s*(?:#\s*(\S+))?\s*$", line)
        if m:
            start, style = i, m.group(1)
            break
    if start is None:
        raise TrajectoryError(f"{path}: no Atoms section (expected a LAMMPS data file giving each grain's "
                              "diameter and density, atom_style sphere)")
    if style not in SPHERE_STYLES:
        what = f"atom_style {style}" if style else "no atom style named (expected 'Atoms # sphere')"
        raise TrajectoryError(f"{path}: line {start + 1}: {what}: no grain radii (the analysis needs each grain's "
                              "radius and mass: a data file of atom_style sphere, id type diameter density x y z, "
                              "as LAMMPS write_data writes it)")
    rows, first = [], None
    for j in range(start + 1, len(lines)):
        text = lines[j].split("#", 1)[0].strip()
        if not text:
            if rows:
                break
            continue
        if text[0].isalpha():      # the next section
            break
        first = j if first is None else first
        rows.append((j + 1, text.split()))
    if not rows:
        raise TrajectoryError(f"{path}: line {start + 1}: the Atoms section is empty")
    data = np.empty((len(rows), 4))
    for k, (line_no, tok) in enumerate(rows):
        if len(tok) not in (7, 10):
            raise TrajectoryError(f"{path}: line {line_no}: {len(tok)} values (atom_style {style}: expected "
                                  "id type diameter density x y z, optionally 3 image flags)")
        try:
            data[k] = (int(tok[0]), float(tok[2]), float(tok[3]), 0.0)
        except ValueError:
            raise TrajectoryError(f"{path}: line {line_no}: expected numbers (id type diameter density ...), "
                                  f"found {' '.join(tok[:4])!r}") from None
        if not (data[k, 1] > 0 and math.isfinite(data[k, 1])):
            raise TrajectoryError(f"{path}: line {line_no}: diameter {tok[2]} (expected a positive number: "
                                  "a grain needs a radius)")
        if not (data[k, 2] > 0 and math.isfinite(data[k, 2])):
            raise TrajectoryError(f"{path}: line {line_no}: density {tok[3]} (expected a positive number: "
                                  "a grain needs a mass)")
    order = np.argsort(data[:, 0], kind="stable")
    ids, d, rho = data[order, 0], data[order, 1], data[order, 2]
    if np.any(ids[1:] == ids[:-1]):
        raise TrajectoryError(f"{path}: atom id {int(ids[1:][ids[1:] == ids[:-1]][0])} appears twice in the Atoms section")
    r = d / 2
    return ids, r, rho * 4.0 / 3.0 * math.pi * r ** 3


class TrajectoryReader(DumpReader):
    """Grain frames of trajectory files read by MDAnalysis, with radii and masses from
    ``topology`` (a LAMMPS data file; :func:`read_data_grains`); see the module docstring.

    A drop-in for a grain :class:`DumpReader`: the same checks of every frame (``frame_defect``,
    repeated timesteps, ``skip_bad_frames``), the same :class:`Frame` objects."""

    def __init__(self, spec, topology, dimension: int | None = None, skip_bad_frames: bool = False,
                 finite=None, required=("id", "x", "y")):
        super().__init__(spec, "atoms", required, dimension=dimension, required3d=("z",), finite=finite,
                         skip_bad_frames=skip_bad_frames)
        first = self.paths[0]
        if topology is None:
            raise TrajectoryError(f"{first}: a trajectory ({TRAJECTORY_SUFFIXES.get(first.suffix.lower(), '?')}) "
                                  "carries no grain radii or masses: give the topology (--topology DATA: a LAMMPS "
                                  "data file of atom_style sphere)")
        self.topology = Path(topology)
        if not self.topology.exists():
            raise TrajectoryError(f"{self.topology}: no such file (the topology: grain radii and masses)")
        self.ids, self.radius, self.mass = read_data_grains(self.topology)

    @property
    def input_paths(self) -> list[Path]:
        """Every file the frames are made of (provenance): the trajectories and the topology."""
        return [*self.paths, self.topology]

    def _frames_of(self, path: Path) -> Iterator[Frame]:
        from MDAnalysis.coordinates.core import get_reader_for
        fmt = TRAJECTORY_SUFFIXES.get(path.suffix.lower())
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")        # MDAnalysis's notes on missing units and dt
            try:
                traj = get_reader_for(str(path), format=fmt)(str(path), convert_units=False)
            except ImportError as exc:
                raise TrajectoryError(f"{path}: reading {fmt} needs a package that is not installed ({exc})") from None
            except (OSError, ValueError, RuntimeError, EOFError, TypeError) as exc:
                raise TrajectoryError(f"{path}: not a readable {fmt} trajectory ({exc})") from None
        if traj.n_atoms != len(self.ids):
            traj.close()
            raise TrajectoryError(f"{path}: {traj.n_atoms} atoms, but the topology {self.topology} has {len(self.ids)}")
        try:
            yield from self._convert(traj, path, fmt)
        finally:
            traj.close()
        self.bytes_read += path.stat().st_size

    def _convert(self, traj, path: Path, fmt: str) -> Iterator[Frame]:
        for ts in traj:
            step = ts.data.get("step")
            if step is None:
                raise TrajectoryError(f"{path}: frame {ts.frame}: no timestep recorded (needed to pair the frames "
                                      "with the contact dumps)")
            if not ts.has_velocities:
                raise TrajectoryError(f"{path}: frame {ts.frame} (timestep {int(step)}): no velocities ({fmt} "
                                      f"{'stores none' if fmt in ('DCD', 'XTC') else 'file without them'}); the analysis "
                                      "needs each grain's velocity (kinetic stress, velocity profile, T): give a "
                                      "trajectory with velocities (H5MD, TRR) or LAMMPS dumps")
            h = ts.triclinic_dimensions
            if h is None:
                raise TrajectoryError(f"{path}: frame {ts.frame} (timestep {int(step)}): no box")
            h = np.asarray(h, dtype=float)
            if h[0, 1] != 0 or h[0, 2] != 0 or h[1, 2] != 0:
                raise TrajectoryError(f"{path}: frame {ts.frame} (timestep {int(step)}): box edge vectors {h.tolist()} "
                                      "are not LAMMPS's restricted triclinic form (a along x, b in the xy plane)")
            x = np.asarray(ts.positions, dtype=float)
            v = np.asarray(ts.velocities, dtype=float)
            cols = {"id": self.ids.copy(), "x": x[:, 0], "y": x[:, 1], "z": x[:, 2],
                    "radius": self.radius.copy(), "mass": self.mass.copy(),
                    "vx": v[:, 0], "vy": v[:, 1], "vz": v[:, 2]}
            if ts.has_forces:
                fo = np.asarray(ts.forces, dtype=float)
                cols.update(fx=fo[:, 0], fy=fo[:, 1], fz=fo[:, 2])
            if self.dimension is None:
                self.dimension = 2 if not np.any(x[:, 2]) else 3
            box = Box(*(float(h[i, j]) for i, j in ((0, 0), (1, 1), (2, 2), (1, 0), (2, 0), (2, 1))),
                      0.0, 0.0, 0.0, self.dimension)
            yield Frame(int(step), box, cols, str(path), "atoms", coordinates="wrapped")
