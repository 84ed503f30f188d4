"""Initial grains: diameters and positions generated from the scene's seed, written as a data file.

LAMMPS's atom-style ``random()`` is seeded per MPI rank (seed + rank), and ``create_atoms``
numbers atoms in rank order, so a packing made inside LAMMPS depends on the number of ranks.
Here every grain is made from the seed alone (NumPy's PCG64), so the seed and the deck identify
the system whatever the ranks:

- diameters uniform in [d_min, d_max] (natural units, mean d = 1);
- a dilute start: the box (side L0, packing fraction ``PHI_INSERT`` of the dimension) is cut
  into m^D cubic cells, m = ceil(N^(1/D)); N cells are drawn at random, and each grain sits at a
  uniformly random place inside its cell with its whole disk/sphere in the cell, so no two
  grains overlap. When the cells would be smaller than 1.05 d_max (few grains, wide sizes),
  L0 is raised until they are not (a slightly more dilute start).

Grains start at rest; the compression stage randomises the structure. 2D grains lie at z = 0 in
a slab -0.5 < z < 0.5. The data file gives every grain density 1; the deck sets disk masses in
2D (``set density/disc``).
"""
from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: packing fraction of the dilute box in which grains are placed
PHI_INSERT = {2: 0.2, 3: 0.1}
#: smallest cell side in units of d_max
CELL_MARGIN = 1.05


@dataclass(frozen=True)
class Packing:
    """Grains of a fresh run: ids 1..N, diameters and positions (N x 3), cubic box side L0."""

    diameters: np.ndarray
    positions: np.ndarray
    L0: float
    dimension: int

    def write_data(self, path: str | Path) -> Path:
        """Write a LAMMPS data file (atom_style sphere: id type diameter density x y z), atomically."""
        D, L0, N = self.dimension, self.L0, len(self.diameters)
        zlo, zhi = (-0.5, 0.5) if D == 2 else (0.0, L0)
        return write_sphere_data(path, f"shearcell initial grains ({D}D, {N} grains; generated from the scene's seed)",
                                 f"0 {L0!r} xlo xhi\n0 {L0!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi\n0 0 0 xy xz yz",
                                 self.diameters, self.positions, "Atoms # sphere")


def write_sphere_data(path: str | Path, title: str, box: str, diameters: np.ndarray, positions: np.ndarray,
                      section: str = "Atoms") -> Path:
    """A data file of one atom type (atom_style sphere rows: id type diameter density x y z, ids
    1..n, density 1, full precision), written to a temporary name and renamed. ``box``: the box
    lines (``xlo xhi`` ...), which LAMMPS and LIGGGHTS read alike."""
    path = Path(path)
    n = len(diameters)
    head = f"{title}\n\n{n} atoms\n1 atom types\n\n{box}\n\n{section}\n\n"
    table = np.column_stack([np.arange(1, n + 1), np.ones(n), diameters, np.ones(n), positions])
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w") as fh:
        fh.write(head)
        np.savetxt(fh, table, fmt=["%d", "%d", "%.17g", "%d", "%.17g", "%.17g", "%.17g"])
    os.replace(tmp, path)
    return path


def box_side(N: int, dimension: int, mean_grain_volume: float, d_max: float) -> float:
    """Side L0 of the dilute box: N grains at PHI_INSERT, raised so that cells hold d_max."""
    m = math.ceil(round(N ** (1.0 / dimension), 9))
    L0 = (N * mean_grain_volume / PHI_INSERT[dimension]) ** (1.0 / dimension)
    return max(L0, m * CELL_MARGIN * d_max)


def make_packing(N: int, dimension: int, d_min: float, d_max: float, mean_grain_volume: float,
                 seed: int) -> Packing:
    """The grains of a fresh run, a function of its arguments only (see the module docstring)."""
    rng = np.random.Generator(np.random.PCG64(seed))
    diameters = d_min + (d_max - d_min) * rng.random(N)
    m = math.ceil(round(N ** (1.0 / dimension), 9))
    L0 = box_side(N, dimension, mean_grain_volume, d_max)
    a = L0 / m
    cells = rng.permutation(m ** dimension)[:N]
    index = np.stack(np.unravel_index(cells, (m,) * dimension), axis=1).astype(float)
    free = (a - diameters)[:, None]                      # room left for the centre in each cell
    centre = (index + 0.5) * a + (rng.random((N, dimension)) - 0.5) * free
    positions = np.zeros((N, 3))
    positions[:, :dimension] = centre
    return Packing(diameters, positions, L0, dimension)
