"""Kinetic theory at the Enskog level for 2D disks and 3D spheres, and the radial distribution at contact.

Symbols (docs/physics.md): nu packing fraction, T = <|u|^2>/D the granular temperature (a velocity
variance; m T plays the part of k_B T), rho the material density (mass density of the flow
rho nu), d the grain diameter, e the normal restitution, g0 the radial distribution function at
contact, gamma_dot the shear rate. Natural units d = 1, rho = 1.

Formulas and their sources:

- Pressure (Enskog, inelastic hard disks/spheres; Jenkins & Richman, Phys. Fluids 28, 3485 (1985)
  for disks, Lun, Savage, Jeffrey & Chepurniy, J. Fluid Mech. 140, 223 (1984) for spheres):
  p = rho nu T [1 + (1 + e) 2^(D-2) nu g0], i.e. 2D: 1 + (1 + e) nu g0, 3D: 1 + 2 (1 + e) nu g0.
  The first term is the kinetic (streaming) part, the second the collisional part, which is what
  the binary-collision stress p^bc measures.
- Shear viscosity (elastic Enskog, e = 1; first Sonine approximation): 2D, Gass, J. Chem. Phys.
  54, 1898 (1971): eta = eta_0 [1/g0 + 2 nu + (1 + 8/pi) nu^2 g0], eta_0 = (1/(2d)) sqrt(m m T/pi);
  3D, Chapman & Cowling (1970), ch. 16: eta = eta_0 [1/g0 + (16/5) nu + 12.18 nu^2 g0]
  (0.7614 (b rho)^2 with b rho = 4 nu), eta_0 = (5/(16 d^2)) sqrt(m m T/pi); s = eta gamma_dot.
  The inelastic corrections of order 1 - e are NOT included: for e < 1 the shear stress is the
  elastic Enskog value at the measured T (a stated approximation).
- g0 closed forms: 2D Henderson, Mol. Phys. 30, 971 (1975): g0 = (1 - 7 nu/16)/(1 - nu)^2;
  3D Carnahan & Starling, J. Chem. Phys. 51, 635 (1969): g0 = (1 - nu/2)/(1 - nu)^3.
- Polydisperse grains: the monodisperse formulas with d the mean diameter and m the mean mass
  (a stated approximation; exact only for equal grains).

Measured g0 (:class:`ContactRDF`): pairs binned by their scaled distance s = r/(r_i + r_j) on
[1, s_max) (ordered pairs, minimum image in the sheared box), each bin normalised by the count
an ideal gas of the same grains would give, (1/V) sum_(a != b) c_D sigma_ab^D (s_2^D - s_1^D); g0 is
the value at s = 1 of a straight line through the bins (soft grains' overlapping pairs, s < 1,
are left out).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .contact import grain_mass  # the one definition (rho pi d^2/4, rho pi d^3/6)

from .correlations import padded_images


def g0_closed(nu, D: int):
    """Radial distribution at contact: Henderson (2D) or Carnahan-Starling (3D)."""
    nu = np.asarray(nu, float)
    if D == 2:
        return (1 - 7 * nu / 16) / (1 - nu) ** 2
    return (1 - nu / 2) / (1 - nu) ** 3


def enskog_pressure(nu, T, e, g0, D: int, rho: float = 1.0) -> dict:
    """Enskog pressure and its kinetic and collisional parts (module docstring)."""
    kin = rho * np.asarray(nu, float) * np.asarray(T, float)
    col = kin * (1 + np.asarray(e, float)) * 2.0 ** (D - 2) * nu * np.asarray(g0, float)
    return {"p": kin + col, "p_kinetic": kin, "p_collisional": col}


def enskog_viscosity(nu, T, g0, D: int, d: float = 1.0, rho: float = 1.0):
    """Elastic Enskog shear viscosity (module docstring); m = the grain mass of diameter d."""
    nu, T, g0 = (np.asarray(a, float) for a in (nu, T, g0))
    m = grain_mass(d, D, rho)
    if D == 2:
        eta0 = 1.0 / (2 * d) * np.sqrt(m * m * T / math.pi)
        return eta0 * (1 / g0 + 2 * nu + (1 + 8 / math.pi) * nu ** 2 * g0)
    eta0 = 5.0 / (16 * d * d) * np.sqrt(m * m * T / math.pi)
    return eta0 * (1 / g0 + 3.2 * nu + 0.7614 * 16 * nu ** 2 * g0)


def enskog_shear_stress(nu, T, gamma_dot, g0, D: int, d: float = 1.0, rho: float = 1.0):
    """s = eta gamma_dot with the elastic Enskog viscosity."""
    return enskog_viscosity(nu, T, g0, D, d, rho) * np.asarray(gamma_dot, float)


def _ideal_pair_factor(radius: np.ndarray, D: int) -> float:
    """sum over ordered pairs a != b of c_D (r_a + r_b)^D, c_D the unit ball's volume."""
    S = [float(np.sum(radius ** k)) for k in range(D + 1)]
    total = sum(math.comb(D, k) * S[k] * S[D - k] for k in range(D + 1)) - float(np.sum((2 * radius) ** D))
    return (math.pi if D == 2 else 4 * math.pi / 3) * total


@dataclass
class ContactRDF:
    """Accumulates the scaled-distance pair histogram near contact over frames; :meth:`g0`."""
    s_max: float = 1.3
    ds: float = 0.05
    counts: np.ndarray | None = None
    ideal: np.ndarray | None = None
    frames: int = 0
    per_frame: list = field(default_factory=list)

    @property
    def edges(self) -> np.ndarray:
        return 1.0 + self.ds * np.arange(int(round((self.s_max - 1) / self.ds)) + 1)

    def frame(self, x: np.ndarray, radius: np.ndarray, box) -> None:
        D = box.dimension
        edges = self.edges
        reach = 2 * float(radius.max()) * self.s_max
        pos, src = padded_images(x, box, reach)
        tree = cKDTree(pos)
        r_img = radius[src]
        pairs = cKDTree(pos[: len(x)]).query_ball_tree(tree, reach)
        a = np.repeat(np.arange(len(x)), [len(p) for p in pairs])
        b = np.concatenate([np.asarray(p, int) for p in pairs]) if len(a) else np.zeros(0, int)
        keep = src[b] != a
        a, b = a[keep], b[keep]
        s = np.linalg.norm(pos[a] - pos[b], axis=1) / (radius[a] + r_img[b])
        c, _ = np.histogram(s, edges)
        ideal = _ideal_pair_factor(radius, D) * np.diff(edges ** D) / box.volume
        self.counts = c.astype(float) if self.counts is None else self.counts + c
        self.ideal = ideal if self.ideal is None else self.ideal + ideal
        self.per_frame.append(c / ideal)
        self.frames += 1

    def g0(self) -> dict:
        """g0 (straight line through the bins, at s = 1) with its error from the frames' spread."""
        if not self.frames:
            return {"value": math.nan, "se": math.nan}
        mid = 0.5 * (self.edges[1:] + self.edges[:-1])
        g = self.counts / self.ideal
        value = float(np.polyval(np.polyfit(mid - 1, g, 1), 0.0))
        pf = np.array([np.polyval(np.polyfit(mid - 1, row, 1), 0.0) for row in self.per_frame])
        from .stats import blocking
        b = blocking(pf)
        return {"value": value, "se": b.se, "plateau": b.plateau, "g_of_s": g.tolist(), "s": mid.tolist(),
                "method": "straight line through g(s) on s = r/(r_i + r_j) in [1, %g) in bins of %g, at s = 1"
                          % (self.s_max, self.ds)}
