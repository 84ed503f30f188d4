"""Collisions: contact onsets and ends at fine time resolution, and the binary-collision reference.

Pure functions of a sequence of frames (grains and contacts at the same timesteps) sampled every
k engine steps with k dt well under the contact time t_c (the scene's ``collisions`` windows:
``decks/lammps/shear.lmp.j2`` writes ``collisions.grains.txt`` and ``collisions.contacts.txt``
only when the scene asks for the observable ``collisions``). Symbols as in docs/physics.md, section
"Kinetic theory, pressure model and STZ (Lois)".

Definitions (stated choices where docs/physics.md and the talk are silent):

- A pair (i, j) is in contact in a frame when it is a row of that frame's contact dump (overlap
  > 0). An **onset** is a pair in contact at frame f and not at frame f-1 of the same window; an
  **end** is a pair in contact at f-1 and not at f. The first frame of a window has no onsets.
- Pre-collision normal velocity: g = (v_i - v_j) . sigma_hat_ij with the velocities of frame f-1
  (the last frame before the contact) and sigma_hat_ij the unit vector from i to j at the instant
  of contact, |x_i - x_j| = r_i + r_j, found by free flight from frame f-1 (:func:`at_contact`;
  exact while no other force acts): g > 0 for an approaching pair. The same for the post-collision
  g_after, by free flight back from the end frame. The image
  of j nearest to i may lie n box heights above j (Lees-Edwards): its velocity is then
  v_j + n gamma_dot L_y x_hat, with gamma_dot the true shear rate.
- F^bc = (1 + e_ij)/dt m_ij g, m_ij = m_i m_j/(m_i + m_j), along dx (the force on i, away from
  j). **dt is the sampling interval of the window** (k engine steps, in time units): F^bc is the
  binary-collision impulse (1 + e) m_ij g spread over the interval in which the onset was seen,
  so that the sum over the onsets of an interval, divided by V, is the rate of momentum transfer
  by collisions (the talk's Sigma_bc ~ (1 + e)/dt sum R v_n). e_ij is the restitution of the pair
  from the contact law (it varies with m_ij: analysis/contact.py), or a given number.
- Sigma_bc_ab = -(1/V) sum_onsets F^bc_a R_b with R = sigma_ij sigma_hat the centre-to-centre
  vector at contact (sigma_ij = r_i + r_j, the hard-sphere limit; the same sign convention as the
  contact stress: tension positive). p^bc = -(Sigma_bc_xx + Sigma_bc_yy)/2 and p^s the same of
  the measured contact stress sigma^c of the window's frames (docs/physics.md's P, in the shear plane).
- Soft grains: during a contact |x_i - x_j| < sigma_ij, so even for strictly binary collisions
  p^s = p^bc (1 - <(2/pi) delta_max/sigma>), with delta_max = g/omega_0 (omega_0 = sqrt(k_n/m_ij),
  undamped) averaged with the impulse as weight; given k_n, that estimate is reported beside the
  measured p^s/p^bc (``ps_over_pbc_softness_estimate``: about 1 - 4 sqrt(T/(pi kappa m_ij)) / sigma).
- z: contacts per grain over the grains that have at least one, pooled over the window's frames
  (sum of 2 n_pairs over sum of grains with a contact): z -> 1 in the dilute, binary limit.
  G = alpha (z - 1), alpha = 1/D.
- A collision is **binary** when both grains have no other contact in any frame from onset to end
  (``binary_fraction``: of the collisions whose onset and end were both seen);
  for those, the measured restitution is e_meas = -g_after/g_before, with g_after from the end
  frame's velocities.
- Molecular chaos (:func:`chaos_test`): the pre-collision g against the distribution predicted by
  independent Maxwellian velocities of the measured T (T = <|u|^2>/D, each component of u_i - u_j
  of variance 2T), the mean shear flow between the centres, isotropic contact directions and the
  collision flux weight g Theta(g); Kolmogorov-Smirnov statistic and p-value.

Errors: per-interval series (onsets and Sigma_bc of each interval, p^s and z of each frame).
With at least 4 windows (spread over the sampling stage, so farther apart than the flow's
correlation time) a mean's standard error is the spread of the windows' means and a ratio's a
jackknife over windows; with fewer, reblocking of the series (:func:`stats.blocking`), marked a
lower bound when it finds no plateau (a window shorter than the correlation time has none).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from scipy import special, stats as sps

from .errors import AnalysisError
from .observables import Grains, Interactions, contact_stress, fluctuating_velocity, grain_volumes
from .stats import block_plan, blocking
from .contact import grain_mass

#: the dump files of the collision windows (the deck writes them; shearcell/deck.py lists them)
GRAIN_FILE = "collisions.grains.txt"
CONTACT_FILE = "collisions.contacts.txt"


def pair_keys(i_id: np.ndarray, j_id: np.ndarray) -> np.ndarray:
    """One integer per unordered pair of atom ids."""
    a, b = np.minimum(i_id, j_id).astype(np.int64), np.maximum(i_id, j_id).astype(np.int64)
    return a * (1 << 31) + b


def at_contact(r: np.ndarray, w: np.ndarray, sigma: np.ndarray, direction: int) -> np.ndarray:
    """Unit vector from j to i when |r| = sigma, by free flight from separation r = x_i - x_j' with
    relative velocity w: forward in time (``direction`` +1, from the frame before an onset) or
    backward (-1, from the frame after an end). Exact while no other force acts; where no such
    time exists (the pair did not fly freely) the frame's own direction r/|r| is kept."""
    rw = np.einsum("ij,ij->i", r, w) * direction
    ww = np.einsum("ij,ij->i", w, w)
    c = np.einsum("ij,ij->i", r, r) - sigma ** 2
    disc = rw * rw - ww * c
    with np.errstate(invalid="ignore", divide="ignore"):
        tau = np.where((disc >= 0) & (ww > 0), (-rw - np.sqrt(np.maximum(disc, 0))) / ww, 0.0)
    tau = np.where(np.isfinite(tau) & (tau >= 0), tau, 0.0)
    rc = r + direction * tau[:, None] * w
    return rc / np.linalg.norm(rc, axis=1)[:, None]


def image_velocity_shift(g: Grains, i_row, j_row, gamma_dot: float) -> tuple[np.ndarray, np.ndarray]:
    """(minimum-image separation x_i - x_j', velocity correction) for pairs of one grain frame.

    j' is the image of j nearest to i; it lies n box heights above j, and moves faster by
    n gamma_dot L_y along x: v_i - v_j' = v_i - v_j - n gamma_dot L_y x_hat (returned as the
    correction to add to v_i - v_j).
    """
    raw = g.x[i_row] - g.x[j_row]
    sep = g.box.minimum_image(raw)
    n = np.rint((raw - sep)[:, 1] / g.box.ly)     # (x_j' - x_j)_y / L_y
    corr = np.zeros_like(raw)
    corr[:, 0] = -n * gamma_dot * g.box.ly
    return sep, corr


@dataclass
class Onsets:
    """Onsets seen at one frame (one row per colliding pair)."""
    i_id: np.ndarray
    j_id: np.ndarray
    g: np.ndarray          # pre-collision normal velocity, > 0 approaching
    m_ij: np.ndarray
    e_ij: np.ndarray
    sigma: np.ndarray      # r_i + r_j
    n_hat: np.ndarray      # (n, D) unit vector from j to i at contact
    key: np.ndarray | None = None


@dataclass
class CollisionWindows:
    """Accumulates frames of fine-resolution windows; :meth:`result` gives the observables.

    ``e_of_pair(m_ij)`` gives each pair's restitution (or a constant); ``dt_step`` is the engine
    time step (time of a frame = step dt_step); ``gamma_dot`` the true shear rate. A new window
    starts whenever the step gap to the previous frame differs from the window's sampling
    interval (or ``new_window()`` is called).
    """
    e_of_pair: Callable[[np.ndarray], np.ndarray]
    dt_step: float
    gamma_dot: float
    D: int = 2
    k_n: float | None = None       # normal stiffness: gives the soft-grain estimate of p^s/p^bc
    # per-interval series
    intervals: list = field(default_factory=list)
    g_pre: list = field(default_factory=list)
    T_frames: list = field(default_factory=list)
    windows: int = 0
    binary_e: list = field(default_factory=list)
    durations: list = field(default_factory=list)
    n_onsets: int = 0
    n_ends: int = 0
    n_binary: int = 0
    n_ends_seen: int = 0           # ends of contacts whose onset was seen
    _prev: tuple | None = None
    _gap: int | None = None
    _open: dict = field(default_factory=dict)
    sigma_mean: list = field(default_factory=list)
    _soft: list = field(default_factory=lambda: [0.0, 0.0])

    def new_window(self) -> None:
        self._prev, self._gap, self._open = None, None, {}

    def frame(self, step: int, g: Grains, it: Interactions) -> Onsets | None:
        """Add one frame; returns its onsets (None for a window's first frame)."""
        if g.v is None or g.mass is None or g.radius is None:
            raise ValueError("collision frames need grain velocities, masses and radii")
        ri, rj = g.row_of_id[it.i_id], g.row_of_id[it.j_id]
        keys = pair_keys(it.i_id, it.j_id)
        # contacts of each grain, once: the frame's z numbers and the binary test below
        counts = (np.bincount(ri, minlength=g.N) + np.bincount(rj, minlength=g.N)) if it.n else np.zeros(g.N, int)
        nc, ng = int(counts.sum()), int(np.count_nonzero(counts))
        u, _, _ = fluctuating_velocity(g)
        self.T_frames.append(float((u * u).sum(axis=1).mean() / g.D))
        sig_c = contact_stress(it, g.box.volume)
        if self._prev is not None and self._gap is not None and step - self._prev[0] != self._gap:
            self.new_window()
        if self._prev is None:
            self.windows += 1
            self._prev = (step, g, keys)
            self._open = {int(k): {"step": step, "g": math.nan, "binary": False} for k in keys}
            return None
        pstep, pg, pkeys = self._prev
        self._gap = step - pstep
        dt_s = self._gap * self.dt_step
        new = ~np.isin(keys, pkeys)
        ended = ~np.isin(pkeys, keys)
        ons = self._onsets(it, pg, new)
        self.n_onsets += len(ons.g)
        self.g_pre.extend(ons.g.tolist())
        self.sigma_mean.extend(ons.sigma.tolist())
        if self.k_n:
            J = (1.0 + ons.e_ij) * ons.m_ij * ons.g
            self._soft[0] += float((J * ons.sigma).sum())
            self._soft[1] += float((J * (2 / np.pi) * ons.g / np.sqrt(self.k_n / ons.m_ij)).sum())
        # binary-collision stress of this interval: -(1/V) sum F^bc_a R_b; F^bc on i and
        # R = x_i - x_j at contact both point from j to i (along n_hat)
        F = ((1.0 + ons.e_ij) * ons.m_ij * ons.g / dt_s)[:, None] * ons.n_hat
        R = ons.sigma[:, None] * ons.n_hat
        sig_bc = -(F.T @ R) / g.box.volume
        self.intervals.append({"step": step, "window": self.windows, "dt_s": dt_s, "onsets": len(ons.g),
                               "p_bc": float(-(sig_bc[0, 0] + sig_bc[1, 1]) / 2),
                               "s_bc": float((sig_bc[0, 1] + sig_bc[1, 0]) / 2),
                               "p_s": float(-(sig_c[0, 0] + sig_c[1, 1]) / 2),
                               "s_s": float((sig_c[0, 1] + sig_c[1, 0]) / 2),
                               "contacts": nc, "touching_grains": ng, "T": self.T_frames[-1]})
        # ends: the post-collision normal velocity from this frame, for collisions that stayed binary
        for k in pkeys[ended]:
            st = self._open.pop(int(k), None)
            self.n_ends += 1
            if st is None or not math.isfinite(st["g"]):
                continue       # in contact when the window began: onset not seen
            self.n_ends_seen += 1
            self.durations.append((step - st["step"]) * self.dt_step)
            if st["binary"]:
                self.n_binary += 1
                a, b = divmod(int(k), 1 << 31)
                g_after = self._g_after(g, g.row_of_id[a], g.row_of_id[b])
                self.binary_e.append((st["g"], g_after))
        binary = (counts[ri] == 1) & (counts[rj] == 1)
        onset_row = {int(k): n for n, k in enumerate(ons.key)}
        for n, k in enumerate(keys.tolist()):
            if k in onset_row:
                self._open[k] = {"step": step, "g": float(ons.g[onset_row[k]]), "binary": bool(binary[n])}
            elif k in self._open:
                self._open[k]["binary"] &= bool(binary[n])
        self._prev = (step, g, keys)
        return ons

    def _onsets(self, it: Interactions, pg: Grains, new: np.ndarray) -> Onsets:
        i_id, j_id = it.i_id[new], it.j_id[new]
        ri, rj = pg.row_of_id[i_id], pg.row_of_id[j_id]
        sep, corr = image_velocity_shift(pg, ri, rj, self.gamma_dot)
        vrel = pg.v[ri] - pg.v[rj] + corr
        sigma = pg.radius[ri] + pg.radius[rj]
        n_hat = at_contact(sep, vrel, sigma, +1)
        gn = -np.einsum("ij,ij->i", vrel, n_hat)                   # (v_i - v_j) . sigma_hat_ij
        mi, mj = pg.mass[ri], pg.mass[rj]
        m_ij = mi * mj / (mi + mj)
        e = np.broadcast_to(np.asarray(self.e_of_pair(m_ij), float), m_ij.shape).copy()
        return Onsets(i_id, j_id, gn, m_ij, e, sigma, n_hat, pair_keys(i_id, j_id))

    def _g_after(self, g: Grains, ra: int, rb: int) -> float:
        """(v_a - v_b) . sigma_hat_ab at the end of the contact, from this frame's free flight."""
        sep, corr = image_velocity_shift(g, np.array([ra]), np.array([rb]), self.gamma_dot)
        vrel = g.v[[ra]] - g.v[[rb]] + corr
        n = at_contact(sep, vrel, g.radius[[ra]] + g.radius[[rb]], -1)
        return float(-(vrel * n).sum())

    def result(self) -> dict:
        """Observables (value, se, plateau, note) and facts of the windows (see module docstring)."""
        if not self.intervals:
            return {"observables": {}, "facts": {"windows": self.windows, "intervals": 0,
                                                   "note": "no interval: a window needs two frames"}}
        s = {k: np.array([r[k] for r in self.intervals], float) for k in self.intervals[0]}
        obs = {}
        # names in the run summary: the windows' own p^s, s^s and T carry "_windows" (the
        # frame loop's P, tau and T are over the 0.05-strain frames)
        w = s["window"]
        for k, name in (("p_bc", "p_bc"), ("p_s", "p_s_windows"), ("s_bc", "s_bc"), ("s_s", "s_s_windows"),
                        ("T", "T_windows")):
            obs[name] = _mean_se(s[k], w)
        obs["z_I"] = ratio_se(s["contacts"], s["touching_grains"], w)
        D = self.D
        alpha = 1.0 / D
        obs["G"] = {**obs["z_I"], "value": alpha * (obs["z_I"]["value"] - 1.0), "se": alpha * obs["z_I"]["se"]}
        obs["ps_over_pbc"] = ratio_se(s["p_s"], s["p_bc"], w)
        obs["onset_rate"] = _mean_se(s["onsets"] / s["dt_s"], w)     # onsets per unit time in the box
        v = obs["ps_over_pbc"]
        obs["pressure_excess"] = {**v, "value": v["value"] - 1.0}     # (p^s - p^bc)/p^bc
        gaps = np.diff([r["step"] for r in self.intervals]) if len(self.intervals) > 1 else np.array([])
        facts = {"windows": self.windows, "intervals": len(self.intervals), "onsets": self.n_onsets,
                 "ends": self.n_ends, "binary_collisions": self.n_binary,
                 "binary_fraction": self.n_binary / self.n_ends_seen if self.n_ends_seen else math.nan,
                 "sampling_interval_steps": int(np.median(gaps)) if len(gaps) else None,
                 "dt_of_F_bc": "the window's sampling interval (k engine steps)",
                 "alpha": alpha}
        if self.k_n and self._soft[0]:
            facts["ps_over_pbc_softness_estimate"] = 1.0 - self._soft[1] / self._soft[0]
        if self.binary_e:
            # -sum g_after / sum g_before: grazing collisions (g -> 0) would dominate a mean of ratios
            gb, ga = np.array(self.binary_e).T
            r = ratio_se(-ga, gb)      # collisions are independent events
            facts["e_measured_binary"] = {"value": r["value"], "se": r["se"], "n": len(gb),
                                          "definition": "-sum g_after / sum g_before over binary collisions"}
        if self.durations:
            facts["contact_duration_median"] = float(np.median(self.durations))
        g = np.array(self.g_pre)
        if len(g) >= 8:
            T = float(np.mean(self.T_frames))
            facts["molecular_chaos"] = chaos_test(g, T, D, self.gamma_dot, float(np.mean(self.sigma_mean)))
        return {"observables": obs, "facts": facts, "g_pre": g, "series": s}


#: with at least this many windows, errors come from the spread between windows
MIN_WINDOWS_FOR_ERRORS = 4


def _groups(window, n: int):
    """Block edges: one block per window when there are enough windows, else None."""
    if window is None:
        return None
    w = np.asarray(window)
    cuts = np.nonzero(np.diff(w))[0] + 1
    if len(cuts) + 1 < MIN_WINDOWS_FOR_ERRORS:
        return None
    return np.concatenate([[0], cuts, [n]])


def _mean_se(x, window=None) -> dict:
    """Mean and standard error: from the windows' means when there are at least
    MIN_WINDOWS_FOR_ERRORS windows (spread over the sampling stage, longer apart than the
    flow's correlation time), else by reblocking of the series (a lower bound without plateau)."""
    x = np.asarray(x, float)
    edges = _groups(window, len(x))
    if edges is not None:
        m = np.array([x[a:b].mean() for a, b in zip(edges[:-1], edges[1:])])
        return {"value": float(x.mean()), "se": float(m.std(ddof=1) / math.sqrt(len(m))), "plateau": True,
                "note": f"from the spread of {len(m)} windows"}
    b = blocking(x)
    return {"value": b.mean, "se": b.se, "plateau": b.plateau,
            "note": "" if b.plateau else f"lower bound: no plateau in {b.n_blocks} blocks"}


def ratio_se(a, b, window=None) -> dict:
    """sum(a)/sum(b) with a jackknife error over blocks: the windows (at least
    MIN_WINDOWS_FOR_ERRORS), else blocks of consecutive samples sized by reblocking of a/b."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    tot = b.sum()
    value = a.sum() / tot if tot else math.nan
    if len(a) < 2 or not tot:
        return {"value": value, "se": math.nan, "plateau": False, "note": "lower bound: too few samples"}
    edges = _groups(window, len(a))
    if edges is not None:
        plateau, note = True, f"jackknife over {len(edges) - 1} windows"
    else:
        with np.errstate(invalid="ignore", divide="ignore"):
            per = np.where(b != 0, a / np.where(b != 0, b, 1), np.nan)
        plan = block_plan(per[np.isfinite(per)] if np.isfinite(per).sum() >= 2 else a)
        nb = max(2, min(plan.n_blocks, len(a)))
        edges = np.linspace(0, len(a), nb + 1).round().astype(int)
        plateau, note = plan.plateau, plan.note
    A = np.array([a[p:q].sum() for p, q in zip(edges[:-1], edges[1:])])
    B = np.array([b[p:q].sum() for p, q in zip(edges[:-1], edges[1:])])
    nb = len(A)
    with np.errstate(invalid="ignore", divide="ignore"):
        jk = (A.sum() - A) / (B.sum() - B)
        se = float(math.sqrt((nb - 1) / nb * np.sum((jk - jk.mean()) ** 2)))
    return {"value": float(value), "se": se, "plateau": plateau, "note": note}


# ---------------------------------------------------------------- molecular chaos

def _directions(D: int, n: int = 720) -> np.ndarray:
    """Evenly spread unit vectors (2D: a circle; 3D: a Fibonacci sphere)."""
    if D == 2:
        t = (np.arange(n) + 0.5) * 2 * np.pi / n
        return np.column_stack([np.cos(t), np.sin(t)])
    k = np.arange(4 * n) + 0.5
    z = 1 - 2 * k / (4 * n)
    phi = np.pi * (1 + 5 ** 0.5) * k
    r = np.sqrt(1 - z * z)
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def chaos_cdf(g, T: float, D: int = 2, gamma_dot: float = 0.0, sigma: float = 1.0) -> np.ndarray:
    """CDF of the pre-collision normal velocity g under molecular chaos (module docstring).

    For contact direction sigma_hat, g = w + c with w ~ N(0, s^2), s^2 = 2T, and the mean shear
    flow's part c = -gamma_dot sigma sigma_hat_x sigma_hat_y; collisions weight g Theta(g). With
    phi, Phi the normal density and distribution of w:
    int_0^G g phi(g - c) dg = s^2 [phi(-c) - phi(G - c)] + c [Phi((G - c)/s) - Phi(-c/s)],
    averaged over isotropic directions and normalised by its value at G -> inf. Without shear
    this is the Rayleigh law 1 - exp(-G^2 / (4T)).
    """
    g = np.atleast_1d(np.asarray(g, float))
    s = math.sqrt(2.0 * T)
    n = _directions(D)
    c = -gamma_dot * sigma * n[:, 0] * n[:, 1]

    def dens(u):
        return np.exp(-0.5 * (u / s) ** 2) / (s * math.sqrt(2 * math.pi))

    def Phi(u):
        return 0.5 * special.erfc(-u / (s * math.sqrt(2)))

    G = np.maximum(g, 0.0)[:, None]
    part = s * s * (dens(-c) - dens(G - c)) + c * (Phi(G - c) - Phi(-c))
    full = s * s * dens(-c) + c * (1 - Phi(-c))
    return part.mean(axis=1) / full.mean()


def chaos_test(g, T: float, D: int = 2, gamma_dot: float = 0.0, sigma: float = 1.0, level: float = 0.01) -> dict:
    """Kolmogorov-Smirnov test of pre-collision g against :func:`chaos_cdf` at the measured T.

    Returns the statistic, the p-value, the sample size and a verdict at ``level``. Collisions
    are taken as independent events (the p-value is optimistic if they are correlated).
    """
    g = np.asarray(g, float)
    g = g[np.isfinite(g)]
    if len(g) < 8 or not (T > 0):
        return {"statistic": math.nan, "p_value": math.nan, "n": int(len(g)), "T": T,
                "verdict": "not tested (fewer than 8 collisions or no temperature)"}
    res = sps.kstest(g, lambda x: chaos_cdf(x, T, D, gamma_dot, sigma))
    ok = res.pvalue >= level
    return {"statistic": float(res.statistic), "p_value": float(res.pvalue), "n": int(len(g)), "T": T,
            "gamma_dot": gamma_dot, "sigma": sigma, "level": level,
            "verdict": ("consistent with molecular chaos" if ok else "molecular chaos rejected")
                       + f" at the {level:g} level (KS, n = {len(g)})"}


# ---------------------------------------------------------------- reading a run's windows

class _WindowFrames:
    """Reduction of the frame loop: the collision windows' frames streamed, in time order, into
    :class:`CollisionWindows` (which pairs consecutive frames, so a frame earlier than the one
    before it is refused), the contact RDF (every ``rdf_every``-th frame) and the windows'
    packing fraction, mean diameter and density. Only frames with both dumps count."""

    def __init__(self, e_of_pair, dt_step, gamma_dot, k_n, density, rdf_every, rdf_class):
        self.args = (e_of_pair, dt_step, gamma_dot)
        self.k_n, self.density, self.rdf_every, self.rdf_class = k_n, density, rdf_every, rdf_class

    def prepare(self) -> None:
        self.cw = None
        self.rdf = self.rdf_class()
        self.phi, self.d_mean, self.rho = [], [], []
        self.last = None

    def frame(self, fr) -> None:
        if fr.grain_frame is None or fr.contact_frame is None:
            return
        if self.last is not None and fr.step <= self.last:
            raise AnalysisError(f"{fr.where}: timestep {fr.step} comes after timestep {self.last}: collision "
                                "windows are read in time order (consecutive frames make a window)")
        self.last = fr.step
        g, it = fr.grains, fr.interactions
        if self.cw is None:
            self.D = g.box.dimension
            self.cw = CollisionWindows(*self.args, self.D, self.k_n)
        self.cw.frame(fr.step, g, it)
        vol = grain_volumes(g.radius, self.D)
        self.phi.append(float(vol.sum() / g.box.volume))
        self.d_mean.append(float(2 * g.radius.mean()))
        self.rho.append(float(g.mass.sum() / vol.sum()))
        if (len(self.phi) - 1) % self.rdf_every == 0:
            self.rdf.frame(g.x, g.radius, g.box)

    def conclude(self, steps: list[int]) -> None:
        pass


def analyse_windows(grains, contacts, *, e_of_pair, dt_step: float, gamma_dot: float,
                    dimension: int | None = None, density: float | None = None, rdf_every: int = 10,
                    k_n: float | None = None) -> dict:
    """Read the windows' grain and contact dumps (paths) and return the collision observables.

    Beside :meth:`CollisionWindows.result`: the measured g0 (every ``rdf_every``-th frame,
    :class:`kinetic.ContactRDF`), the windows' packing fraction, and the Enskog predictions at
    the measured nu, T and g0 (and with the closed-form g0) for pressure and shear stress.
    """
    from .kinetic import ContactRDF, enskog_pressure, enskog_shear_stress, g0_closed
    from .frames import FrameLoop
    from .readers import DumpReader
    gr = DumpReader(grains, "atoms", ("id", "x", "y", "vx", "vy", "radius", "mass"), required3d=("z",),
                    dimension=dimension)
    cr = DumpReader(contacts, "entries", ("id1", "id2", "dx", "dy", "fnx", "fny", "ftx", "fty"),
                    required3d=("dz", "fnz", "ftz"), dimension=dimension)
    windows = _WindowFrames(e_of_pair, dt_step, gamma_dot, k_n, density, rdf_every, ContactRDF)
    loop = FrameLoop(gr, cr, name=f"collision windows {gr.paths[0]}", allow_unmatched=True, density=density,
                     shear_rate=gamma_dot)
    report = loop.run([windows])
    loop.conclude([windows], sorted(report.steps))
    if windows.cw is None:
        return {"observables": {}, "facts": {"frames": 0, "note": "no collision-window frames"}}
    cw, rdf, phi, d_mean, rho, D = windows.cw, windows.rdf, windows.phi, windows.d_mean, windows.rho, windows.D
    out = cw.result()
    out["facts"]["frames"] = len(phi)
    obs = out["observables"]
    obs["phi_windows"] = _mean_se(phi)
    g0 = rdf.g0()
    obs["g0"] = {k: g0[k] for k in ("value", "se", "plateau")}
    out["g0"] = g0
    nu, T, d, r = obs["phi_windows"]["value"], obs["T_windows"]["value"], float(np.mean(d_mean)), float(np.mean(rho))
    e_mean = float(np.mean(e_of_pair(np.array([grain_mass(d, D, r) / 2]))))
    kin = {}
    for label, g0v in (("measured", g0["value"]), ("closed_form", float(g0_closed(nu, D)))):
        p = enskog_pressure(nu, T, e_mean, g0v, D, r)
        kin[label] = {"g0": g0v, "p": float(p["p"]), "p_collisional": float(p["p_collisional"]),
                      "p_kinetic": float(p["p_kinetic"]),
                      "s": float(enskog_shear_stress(nu, T, gamma_dot, g0v, D, d, r))}
    # errors of the measured-g0 predictions from those of T and g0 (first order, independent)
    pc = kin["measured"]["p_collisional"]
    rel_T = obs["T_windows"]["se"] / T if T else math.nan
    rel_g = g0["se"] / g0["value"] if g0["value"] else math.nan
    obs["p_c_enskog"] = {"value": pc, "se": pc * math.hypot(rel_T, rel_g), "note": "Enskog collisional pressure, measured g0"}
    obs["p_enskog"] = {"value": kin["measured"]["p"], "se": kin["measured"]["p"] * math.hypot(rel_T, rel_g * pc / kin["measured"]["p"]),
                       "note": "Enskog pressure (kinetic + collisional), measured g0"}
    obs["s_enskog"] = {"value": kin["measured"]["s"], "se": kin["measured"]["s"] * math.hypot(0.5 * rel_T, rel_g),
                       "note": "elastic Enskog shear stress, measured g0 (the 1/g0 and g0 terms' errors bounded by rel. error of g0)"}
    out["kinetic"] = {"nu": nu, "T": T, "d": d, "rho": r, "e": e_mean, "gamma_dot": gamma_dot, **kin,
                      "sources": "analysis/kinetic.py (Jenkins & Richman 1985, Lun et al. 1984, Gass 1971, "
                                 "Chapman & Cowling, Henderson 1975, Carnahan & Starling 1969)"}
    return out


def collision_results(rundir, meta: dict, gamma_dot: float) -> dict:
    """The collision windows of a run directory (observable 'collisions'); e of each pair from
    the contact law in meta.json (k_n, gamma_n: e = exp(-gamma_n t_c/2) at its m_ij; with
    limit_damping the engine's e is slightly larger, the contact ending when the force vanishes)."""
    from pathlib import Path
    from .contact import restitution
    rundir = Path(rundir)
    dv = meta["derived"]
    kn, gn = float(dv["kn"]), float(dv["gamma_n"])
    e_of_pair = np.vectorize(lambda m: restitution(kn, gn, float(m)), otypes=[float])
    gp, cp = rundir / GRAIN_FILE, rundir / CONTACT_FILE
    if not (gp.exists() and cp.exists()):
        return {"observables": {}, "facts": {"note": f"no {GRAIN_FILE} / {CONTACT_FILE} in {rundir}"}}
    import time
    t0 = time.process_time()
    out = analyse_windows(gp, cp, e_of_pair=e_of_pair, dt_step=float(dv["dt"]), gamma_dot=gamma_dot,
                          dimension=int(meta["scene"]["dimension"]), k_n=kn)
    out["cpu_seconds"] = time.process_time() - t0
    return out


def attach_collisions(res, windows: dict | None) -> None:
    """Put the windows' observables into a run's summary (``collisions`` and ``observables``)."""
    if windows is None:
        return
    res.summary["observables"].update(windows.get("observables", {}))
    res.summary["collisions"] = {"facts": windows.get("facts", {}), "kinetic": windows.get("kinetic"),
                                 "g0": windows.get("g0")}
    if "cpu_seconds" in windows:       # the windows are read apart from the frame loop
        cost = res.summary.setdefault("cost", {})
        cost["collisions_cpu_seconds"] = windows["cpu_seconds"]
        cost["analysis_cpu_seconds"] = cost.get("analysis_cpu_seconds", 0.0) + windows["cpu_seconds"]
    g = windows.get("g_pre")
    if g is not None and len(g):
        res.curves["collisions_g"] = {"g_pre": np.asarray(g, float)}


def table_columns(summary: dict) -> dict:
    """Sweep-table columns of a run's collision facts (the observables are columns already):
    the molecular-chaos test, the measured restitution of binary collisions, the softness
    estimate of p^s/p^bc and the Enskog predictions with the closed-form g0."""
    cw = summary.get("collisions")
    if not cw:
        return {}
    f = cw.get("facts") or {}
    mc = f.get("molecular_chaos") or {}
    e = f.get("e_measured_binary") or {}
    cf = (cw.get("kinetic") or {}).get("closed_form") or {}
    return {"chaos_statistic": mc.get("statistic"), "chaos_p_value": mc.get("p_value"), "chaos_n": mc.get("n"),
            "e_measured_binary": e.get("value"), "e_measured_binary_se": e.get("se"),
            "binary_fraction": f.get("binary_fraction"), "collision_onsets": f.get("onsets"),
            "ps_over_pbc_softness_estimate": f.get("ps_over_pbc_softness_estimate"),
            "g0_closed_form": cf.get("g0"), "p_enskog_closed_form": cf.get("p"),
            "p_c_enskog_closed_form": cf.get("p_collisional"), "s_enskog_closed_form": cf.get("s")}
