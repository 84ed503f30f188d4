"""The periodic (possibly sheared, triclinic) simulation box, as LAMMPS defines it.

Edge vectors (columns of ``h``): a = (lx, 0, 0), b = (xy, ly, 0), c = (xz, yz, lz). LAMMPS's
Lees-Edwards tilt xy is kept within [-lx/2, lx/2] by flips, but a box here may carry any tilt.
In 2D the volume is the area lx*ly and c is ignored.
"""
from __future__ import annotations

import itertools
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Box:
    lx: float
    ly: float
    lz: float
    xy: float = 0.0
    xz: float = 0.0
    yz: float = 0.0
    xlo: float = 0.0
    ylo: float = 0.0
    zlo: float = 0.0
    dimension: int = 3

    @classmethod
    def from_lammps_bounds(cls, bounds: np.ndarray, triclinic: bool, dimension: int = 3) -> "Box":
        """From a dump's BOX BOUNDS rows (lo_bound hi_bound [tilt]), as LAMMPS writes them."""
        b = np.asarray(bounds, dtype=float).reshape(3, -1)
        if triclinic:
            xy, xz, yz = b[0, 2], b[1, 2], b[2, 2]
            xlo = b[0, 0] - min(0.0, xy, xz, xy + xz)
            xhi = b[0, 1] - max(0.0, xy, xz, xy + xz)
            ylo = b[1, 0] - min(0.0, yz)
            yhi = b[1, 1] - max(0.0, yz)
        else:
            xy = xz = yz = 0.0
            xlo, xhi, ylo, yhi = b[0, 0], b[0, 1], b[1, 0], b[1, 1]
        zlo, zhi = b[2, 0], b[2, 1]
        v = [float(t) for t in (xhi - xlo, yhi - ylo, zhi - zlo, xy, xz, yz, xlo, ylo, zlo)]
        return cls(*v, dimension=dimension)

    def lattice_reduced(self) -> "Box":
        """The same periodic lattice with tilts brought into [-l/2, l/2] (as a flip does)."""
        k = round(self.yz / self.ly) if self.dimension == 3 else 0
        yz, xz = self.yz - k * self.ly, self.xz - k * self.xy
        xz -= round(xz / self.lx) * self.lx
        xy = self.xy - round(self.xy / self.lx) * self.lx
        return Box(self.lx, self.ly, self.lz, xy, xz, yz, self.xlo, self.ylo, self.zlo, self.dimension)

    @property
    def h(self) -> np.ndarray:
        return np.array([[self.lx, self.xy, self.xz], [0.0, self.ly, self.yz], [0.0, 0.0, self.lz]])

    @property
    def volume(self) -> float:
        """Area (2D) or volume (3D)."""
        return self.lx * self.ly if self.dimension == 2 else self.lx * self.ly * self.lz

    @property
    def heights(self) -> tuple[float, ...]:
        """Distances between opposite faces (the smallest bounds any periodic correlation range)."""
        h = self.h[: self.dimension, : self.dimension]
        vol = abs(np.linalg.det(h))
        out = []
        for i in range(self.dimension):
            others = [h[:, j] for j in range(self.dimension) if j != i]
            if self.dimension == 2:
                face = np.hypot(*others[0])
            else:
                face = np.linalg.norm(np.cross(others[0], others[1]))
            out.append(vol / face)
        return tuple(out)

    def wrap_fractional(self, dr: np.ndarray) -> np.ndarray:
        """Shift each separation by whole box vectors so its fractional coordinates lie in [-1/2, 1/2)."""
        dr = np.array(dr, dtype=float, copy=True)
        D = self.dimension
        # z, then y, then x: each box vector's shift is chosen after the ones above it
        for axis in range(D - 1, -1, -1):
            length = (self.lx, self.ly, self.lz)[axis]
            n = np.floor(dr[..., axis] / length + 0.5)
            dr[..., : D] -= n[..., None] * self.h[:D, axis]
        return dr

    def minimum_image(self, dr: np.ndarray) -> np.ndarray:
        """The shortest periodic image of each separation ``dr`` (shape (..., 3) or (..., D)).

        Exact for any tilt: after reducing with :meth:`wrap_fractional`, the neighbouring images
        (+-1 in every box vector) are compared and the shortest is kept.
        """
        dr = np.asarray(dr, dtype=float)
        D = self.dimension
        base = self.wrap_fractional(dr[..., :D])
        best = base.copy()
        best_r2 = np.einsum("...i,...i->...", base, base)
        h = self.h[:D, :D]
        for shift in itertools.product((-1, 0, 1), repeat=D):
            if not any(shift):
                continue
            cand = base + h @ np.array(shift, dtype=float)
            r2 = np.einsum("...i,...i->...", cand, cand)
            better = r2 < best_r2
            best[better] = cand[better]
            best_r2 = np.where(better, r2, best_r2)
        if dr.shape[-1] > D:
            out = np.array(dr, dtype=float, copy=True)
            out[..., :D] = best
            return out
        return best
