"""Linear spring-dashpot contact law (LAMMPS ``gran/hooke[/history]``), in the symbols of docs/physics.md.

Natural units: mean diameter d = 1, material density rho = 1, stress unit = the imposed P
(at fixed packing fraction, the stress unit in which kappa is given). In D dimensions

    k_n   = kappa * P * d**(D-2)
    F_n   = k_n delta - m_eff gamma_n v_n,    m_eff = m_i m_j / (m_i + m_j)
    t_c   = pi / sqrt(k_n/m_eff - gamma_n**2/4)
    e     = exp(-gamma_n t_c / 2)

gamma_n is one number for all pairs (LAMMPS multiplies it by m_eff), so e depends on m_eff in a
polydisperse packing: the scene's e is the value for two grains of the mean diameter d, and
:func:`restitution` gives it for any pair.

Time step. t_c grows without bound as e -> 0 (t_c = pi sqrt(1 + ln^2 e / pi^2) / omega_0, with
omega_0 = sqrt(k_n/m_eff)), so a fraction x of t_c alone is not a stable step. The step is

    dt = x * min(t_c, 2 pi / omega_0, 2 pi / gamma_n)          (all of the smallest pair)

so that omega_0 dt <= 2 pi x and gamma_n dt <= 2 pi x as well as dt <= x t_c. The damping bound
binds first, and only for strongly damped pairs (gamma_n > sqrt(2) omega_0: e < exp(-pi) = 0.043
for two equal grains); the default (x = 0.02) caps omega_0 dt and gamma_n dt at 0.126.
"""
from __future__ import annotations

import math
from dataclasses import dataclass


def grain_mass(diameter: float, dimension: int, density: float = 1.0) -> float:
    """Mass of a grain: rho pi r^2 for a disk (2D, rho per area), rho 4/3 pi r^3 for a sphere."""
    r = 0.5 * diameter
    return density * (math.pi * r * r if dimension == 2 else 4.0 / 3.0 * math.pi * r ** 3)


def grain_volume(diameter: float, dimension: int) -> float:
    """Area (2D) or volume (3D) of one grain."""
    return grain_mass(diameter, dimension, 1.0)


def gamma_n_for(e: float, k_n: float, m_eff: float) -> float:
    """Normal damping rate gamma_n [1/time] giving restitution e for a pair of effective mass m_eff."""
    if not 0.0 < e <= 1.0:
        raise ValueError(f"restitution e must be in (0, 1], got {e}")
    if e == 1.0:
        return 0.0
    ln_e = math.log(e)
    return 2.0 * math.sqrt(k_n / m_eff) * (-ln_e) / math.sqrt(math.pi ** 2 + ln_e ** 2)


def contact_time(k_n: float, gamma_n: float, m_eff: float) -> float:
    """Binary contact time t_c = pi / sqrt(k_n/m_eff - gamma_n^2/4); inf when overdamped."""
    w2 = k_n / m_eff - 0.25 * gamma_n ** 2
    return math.pi / math.sqrt(w2) if w2 > 0 else math.inf


def omega_0(k_n: float, m_eff: float) -> float:
    """Undamped angular frequency sqrt(k_n/m_eff) of a pair [1/time]."""
    return math.sqrt(k_n / m_eff)


#: omega_0 dt and gamma_n dt may not exceed STEP_BOUND_FACTOR times the scene's dt/t_c fraction x
STEP_BOUND_FACTOR = 2.0 * math.pi


def restitution(k_n: float, gamma_n: float, m_eff: float) -> float:
    """Normal restitution e = exp(-gamma_n t_c / 2) of a pair of effective mass m_eff (0 if overdamped)."""
    t_c = contact_time(k_n, gamma_n, m_eff)
    return 0.0 if math.isinf(t_c) else math.exp(-0.5 * gamma_n * t_c)


def restitution_clipped(k_n: float, gamma_n: float, m_eff: float) -> float:
    """Restitution of the force-clipped law (``limit_damping``: F_n never attractive, so the contact
    ends when k_n delta - m_eff gamma_n v_n reaches 0, before delta does). With beta = gamma_n/2,
    omega_0^2 = k_n/m_eff, omega^2 = omega_0^2 - beta^2 (Schwager & Poeschel, Granular Matter 9, 465
    (2007)):

        e = exp(-(beta/omega) (pi - arctan(2 beta omega / (omega^2 - beta^2))))   beta < omega_0/sqrt(2)
        e = exp(-(beta/omega) arctan(2 beta omega / (beta^2 - omega^2)))          beta > omega_0/sqrt(2)

    and exp(-beta/omega) in between; above the unclipped :func:`restitution` for every e < 1 (at
    e = 0.5 it is 0.550). Overdamped pairs (omega^2 <= 0) give 0."""
    beta = 0.5 * gamma_n
    w2 = k_n / m_eff - beta * beta
    if beta == 0.0:
        return 1.0
    if w2 <= 0.0:
        return 0.0
    w = math.sqrt(w2)
    a = w2 - beta * beta
    phase = (math.pi - math.atan(2 * beta * w / a)) if a > 0 else (
        math.atan(2 * beta * w / -a) if a < 0 else 0.5 * math.pi)
    return math.exp(-beta / w * phase)


@dataclass(frozen=True)
class ContactLaw:
    """Every number the deck needs for the contact law, derived from the scene's dimensionless groups.

    Attributes are in natural units (d = 1, rho = 1, stress unit P).
    ``t_c_min`` is the contact time of the smallest pair (two grains of the smallest diameter),
    which sets the time step; ``e_range`` is the restitution of the smallest and largest pairs.
    """

    dimension: int
    kappa: float
    pressure: float
    e: float
    mu_p: float
    kt_over_kn: float
    gammat_over_gamman: float
    d_min: float
    d_max: float

    @property
    def k_n(self) -> float:
        return self.kappa * self.pressure  # times d**(D-2), and d = 1

    @property
    def k_t(self) -> float:
        return self.kt_over_kn * self.k_n

    def m_eff(self, d_a: float, d_b: float) -> float:
        m_a, m_b = grain_mass(d_a, self.dimension), grain_mass(d_b, self.dimension)
        return m_a * m_b / (m_a + m_b)

    @property
    def gamma_n(self) -> float:
        return gamma_n_for(self.e, self.k_n, self.m_eff(1.0, 1.0))

    @property
    def gamma_t(self) -> float:
        return self.gammat_over_gamman * self.gamma_n

    @property
    def frictional(self) -> bool:
        return self.mu_p > 0.0

    @property
    def t_c_min(self) -> float:
        return contact_time(self.k_n, self.gamma_n, self.m_eff(self.d_min, self.d_min))

    @property
    def omega_0_max(self) -> float:
        """omega_0 of the smallest pair (the largest of the packing) [1/time]."""
        return omega_0(self.k_n, self.m_eff(self.d_min, self.d_min))

    def time_step(self, x: float) -> float:
        """dt = x min(t_c, 2 pi/omega_0, 2 pi/gamma_n) of the smallest pair (module docstring)."""
        return x * min(self.step_scales().values())

    def step_scales(self) -> dict[str, float]:
        """The three time scales the step is a fraction of: t_c, 2 pi/omega_0, 2 pi/gamma_n."""
        g = self.gamma_n
        return {"t_c": self.t_c_min, "omega_0": STEP_BOUND_FACTOR / self.omega_0_max,
                "gamma_n": STEP_BOUND_FACTOR / g if g > 0 else math.inf}

    @property
    def step_limited_by(self) -> str:
        """Which scale sets the step: 't_c', 'omega_0' or 'gamma_n'."""
        sc = self.step_scales()
        return min(sc, key=sc.get)

    @property
    def t_c_mean(self) -> float:
        return contact_time(self.k_n, self.gamma_n, self.m_eff(1.0, 1.0))

    @property
    def e_clipped(self) -> float:
        """Restitution of two mean grains under ``limit_damping`` (:func:`restitution_clipped`):
        what they rebound with when the dashpot may not pull; e itself sets gamma_n."""
        return restitution_clipped(self.k_n, self.gamma_n, self.m_eff(1.0, 1.0))

    @property
    def e_range(self) -> tuple[float, float]:
        """(e of the smallest pair, e of the largest pair)."""
        return (restitution(self.k_n, self.gamma_n, self.m_eff(self.d_min, self.d_min)),
                restitution(self.k_n, self.gamma_n, self.m_eff(self.d_max, self.d_max)))
