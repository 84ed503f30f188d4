"""Geometry 'walls': plane shear between two rough walls of frozen grains (both engines).

Layout (natural units, d = 1, rho = 1, stress unit P; x flow, y gradient, z neutral):

- periodic in x (and z in 3D), y bounded (shrink-wrapped);
- each wall is ``walls.layers`` rows of grains with the scene's diameters on a square lattice of
  spacing a = L_x / floor(L_x / d_max) >= d_max (in 3D the same lattice in z), the rows staggered
  by a/2 and 1.05 d_max apart, each centre jittered in y by up to 0.1 d_min: a rough wall that no
  grain can pass. The wall's inner surface is at the mean y of its innermost row's centres; the
  gap h is the distance between the two inner surfaces;
- L_x (= L_z in 3D) is chosen so that the N flowing grains fill a gap of ``walls.aspect`` L_x at
  packing PHI_GAP (0.8 in 2D, 0.6 in 3D);
- the flowing grains start at rest on a staggered lattice (cells of 1.05 d_max in x, rows
  sqrt(3)/2 cells apart, 90 % of the cells filled at random) between the walls.

Ids: 1..N flowing grains, then the bottom wall, then the top wall (all atom type 1). The bottom
wall never moves. The top wall moves as one rigid body: every one of its grains gets the same
force (the sum of the contact forces on the wall, shared out), plus a downward load P L_x (L_z)
in total, so that it carries the normal stress P. Wall grains all have the mean grain mass
(equal forces then give equal accelerations: a rigid body); its x velocity is held at U = gamma_dot h, with
h the gap at the end of compression. At fixed volume (protocol 'volume'), after the compression under
P the top wall is moved at constant speed to the gap h_nu = V_flow / (nu A) in T_MOVE t_i and held
there (every force on it cancelled); loading.P is then only the compression load and stress unit.
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np

#: packing fraction of the gap used to size the box from N
PHI_GAP = {2: 0.8, 3: 0.6}
#: row spacing of wall layers and cell side of the dilute start, in units of d_max
ROW_MARGIN = 1.05
#: fraction of the start lattice's cells that hold a grain
START_FILL = 0.9
#: y jitter of wall grains, in units of d_min
WALL_JITTER = 0.1


@dataclass(frozen=True)
class WallsPacking:
    """Grains of a fresh walls run: diameters, positions (n x 3), box, group sizes, wall offsets."""

    diameters: np.ndarray
    positions: np.ndarray
    dimension: int
    L_x: float
    n_flow: int
    n_bottom: int
    n_top: int
    y_bottom_surface: float     # mean y of the bottom wall's innermost row
    y_top_surface: float        # mean y of the top wall's innermost row
    bottom_cm_offset: float     # y of the bottom wall's centre of mass minus its inner surface
    top_cm_offset: float        # y of the top wall's centre of mass minus its inner surface

    @property
    def L_z(self) -> float:
        return self.L_x if self.dimension == 3 else 1.0

    @property
    def area(self) -> float:
        """Wall area: L_x (2D, a length) or L_x L_z (3D)."""
        return self.L_x * (self.L_x if self.dimension == 3 else 1.0)

    def write_data(self, path: str | Path) -> Path:
        """LAMMPS/LIGGGHTS data file (atom_style sphere: id type diameter density x y z), atomically."""
        from .packing import write_sphere_data
        D = self.dimension
        y = self.positions[:, 1]
        ylo, yhi = float(y.min()) - 2.0, float(y.max()) + 2.0
        zlo, zhi = (-0.5, 0.5) if D == 2 else (0.0, self.L_z)
        return write_sphere_data(path, f"shearcell walls grains ({D}D: {self.n_flow} flowing, {self.n_bottom} bottom "
                                 f"wall, {self.n_top} top wall; generated from the scene's seed)",
                                 f"0 {self.L_x!r} xlo xhi\n{ylo!r} {yhi!r} ylo yhi\n{zlo!r} {zhi!r} zlo zhi",
                                 self.diameters, self.positions)


def box_length(N: int, dimension: int, mean_grain_volume: float, aspect: float, d_max: float) -> float:
    """L_x (= L_z in 3D) such that N grains fill a gap of aspect L_x at packing PHI_GAP, at least
    4 d_max, rounded to six significant digits."""
    V = N * mean_grain_volume / PHI_GAP[dimension]
    L = max((V / aspect) ** (1.0 / dimension), 4.0 * d_max)
    # six significant digits: LIGGGHTS writes its dumps' box header with %g, which then holds the
    # periodic length exactly (the minimum image of rebuilt branch vectors needs it)
    return float(f"{L:.6g}")


def make_walls_packing(N: int, dimension: int, d_min: float, d_max: float, mean_grain_volume: float,
                       seed: int, aspect: float, layers: int) -> WallsPacking:
    """The grains of a fresh walls run, a function of its arguments only (see the module docstring)."""
    D = dimension
    rng = np.random.Generator(np.random.PCG64(seed))
    L = box_length(N, D, mean_grain_volume, aspect, d_max)
    # wall lattice in x (and z)
    m = max(1, int(math.floor(L / d_max)))
    a = L / m
    row_dy = ROW_MARGIN * d_max

    def wall(y_inner: float, direction: int) -> np.ndarray:
        rows = []
        for k in range(layers):
            shift = 0.5 * a * (k % 2)
            if D == 2:
                x = (np.arange(m) + 0.5) * a + shift
                z = np.zeros(m)
            else:
                gx, gz = np.meshgrid(np.arange(m), np.arange(m), indexing="ij")
                x = (gx.ravel() + 0.5) * a + shift
                z = (gz.ravel() + 0.5) * a + shift
            x = np.mod(x, L)
            z = np.mod(z, L) if D == 3 else z
            y = y_inner + direction * k * row_dy + (rng.random(len(x)) - 0.5) * 2 * WALL_JITTER * d_min
            rows.append(np.column_stack([x, y, z]))
        return np.concatenate(rows)

    # dilute start lattice for the flowing grains
    c = ROW_MARGIN * d_max
    mx = max(1, int(math.floor(L / c)))
    cx = L / mx
    cells_per_row = mx * (mx if D == 3 else 1)
    ny = int(math.ceil(N / (START_FILL * cells_per_row)))
    cells = rng.permutation(cells_per_row * ny)[:N]
    diameters = d_min + (d_max - d_min) * rng.random(N)
    if D == 2:
        ix, iy = cells % mx, cells // mx
        iz = np.zeros(N)
    else:
        ix, iz, iy = cells % mx, (cells // mx) % mx, cells // (mx * mx)
    free_x = (cx - diameters)
    pos = np.zeros((N, 3))
    # rows staggered by half a cell, sqrt(3)/2 cells apart (no two cells' grains can touch)
    cy = c * math.sqrt(3.0) / 2.0
    pos[:, 0] = np.mod((ix + 0.5 + 0.5 * (iy % 2)) * cx + (rng.random(N) - 0.5) * free_x, L)
    y0 = row_dy                                       # first cell row centre above the bottom wall
    pos[:, 1] = y0 + iy * cy
    if D == 3:
        pos[:, 2] = (iz + 0.5) * cx + (rng.random(N) - 0.5) * free_x
    y_top_inner = y0 + (ny - 1) * cy + row_dy
    bottom = wall(0.0, -1)
    top = wall(y_top_inner, +1)
    n_row = m ** (D - 1)
    d_walls = d_min + (d_max - d_min) * rng.random(len(bottom) + len(top))
    diam = np.concatenate([diameters, d_walls])
    positions = np.concatenate([pos, bottom, top])
    yb = float(bottom[:n_row, 1].mean())
    yt = float(top[:n_row, 1].mean())
    cm_b = float(bottom[:, 1].mean())                 # wall grains all have one mass (see walls_parameters)
    cm_t = float(top[:, 1].mean())
    return WallsPacking(diam, positions, D, L, N, len(bottom), len(top), yb, yt, cm_b - yb, cm_t - yt)


def walls_packing(scene) -> WallsPacking:
    """The walls packing of a validated scene (from its seed)."""
    w = scene.data["walls"]
    return make_walls_packing(scene.N, scene.dimension, scene.d_min, scene.d_max, scene.mean_grain_volume,
                              int(scene.data["seed"]), float(w["aspect"]), int(w["layers"]))


#: LIGGGHTS has no ``fix halt``: its deck runs in chunks of this many guard intervals and checks
#: the guards between them (every run's setup costs a neighbour build; harmless without Lees-Edwards)
LIGGGHTS_GUARD_CHUNK = 10
#: compression (in t_i) below which the top wall was measured not to have settled from the start lattice
COMPRESSION_MIN = 30.0


def walls_warnings(scene, where: str) -> list[str]:
    """Preflight warnings of a walls scene (shearcell check): what runs but may mislead."""
    out = []
    if float(scene.data["strain"]["compression"]) < COMPRESSION_MIN:
        out.append(f"{where}: field 'strain.compression' = {scene.data['strain']['compression']:g} t_i: the top "
                   f"wall settles from the start lattice in about {COMPRESSION_MIN:g} t_i (measured, 2D, N = 300); "
                   "a shorter compression leaves the gap still closing during the shear")
    if scene.engine == "liggghts":
        out.append(f"{where}: engine liggghts: guards are checked every "
                   f"{LIGGGHTS_GUARD_CHUNK * int(scene.data['guards']['every'])} steps (between run chunks, no "
                   "fix halt); stop requests and wall-time limits are not seen (the workflow kills the engine); no "
                   "checkpoints: a run interrupted (signal, wall-time limit, kill) starts again from the beginning, "
                   "so keep it within one job's time limit (shearcell plan prices it); serial only")
    if scene.protocol == "volume":
        out.append(f"{where}: field 'loading.nu' = {scene.data['loading']['nu']:g} is the mean packing of the "
                   "gap between the walls' inner surfaces; the layered grains next to the walls are looser, so "
                   "the core is denser than nu (the analysis reports the core's phi)")
    if scene.dimension == 3:
        out.append(f"{where}: 3D walls: small grains sink up to ~0.7 d into the holes of the walls' square "
                   "lattices (rougher walls); keep walls.core_margin >= 2 d")
    return out
