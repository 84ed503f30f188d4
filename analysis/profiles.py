"""Profiles across the gap of the walls geometry: pure functions of one frame's arrays.

Bins are slabs [e_k, e_k+1) in y of the wall area A (L_x in 2D, L_x L_z in 3D), so a bin's volume
is A (e_k+1 - e_k). Conventions as docs/physics.md (Cauchy stress, tension positive; each interaction
gives two contacts, F on and l from each grain). Choices (stated here, docs/physics.md is silent):

- packing fraction phi(y): each grain's exact share of its area (volume) inside each slab
  (circle segments in 2D, spherical caps in 3D), so that sum_k phi_k V_k is the grains' total
  volume whatever the bins;
- velocity v_x(y): momentum density over mass density with the same slab shares as weights
  (sum_k of the momentum profile times V_k is the total momentum, whatever the bins);
- contact stress sigma^c_ab(y) = (1/V_k) sum over contacts of grains whose centre lies in slab k
  of F_a l_b (the grain's whole contact sum goes to its centre's slab): sum_k sigma^c_k V_k is the
  whole packing's sum, whatever the bins;
- kinetic stress -(1/V_k) sum_g m u_a u_b over grains centred in slab k, with u the velocity
  relative to that slab's mean velocity;
- local shear rate: d v_x / dy of the profile (central differences); I(y) = gdot(y) d sqrt(rho/P(y)).
"""
from __future__ import annotations

import numpy as np


def slab_shares(y: np.ndarray, radius: np.ndarray, edges: np.ndarray, D: int) -> np.ndarray:
    """(n_grains, n_bins) area (2D) or volume (3D) of each grain inside each slab (exact)."""
    t = edges[None, :] - y[:, None]                       # slab edges relative to each centre
    r = radius[:, None]
    s = np.clip(t / r, -1.0, 1.0)
    if D == 2:     # area of a disk below height t: r^2 (asin s + s sqrt(1 - s^2)) + pi r^2 / 2
        below = r ** 2 * (np.arcsin(s) + s * np.sqrt(1.0 - s * s)) + 0.5 * np.pi * r ** 2
    else:          # volume of a sphere below height t: pi r^3 (s - s^3/3) + 2 pi r^3 / 3
        below = np.pi * r ** 3 * (s - s ** 3 / 3.0) + 2.0 * np.pi * r ** 3 / 3.0
    return np.diff(below, axis=1)


def bin_edges(y_lo: float, y_hi: float, width: float) -> np.ndarray:
    """Edges of bins of (about) ``width`` covering [y_lo, y_hi] exactly (a whole number of bins)."""
    n = max(1, int(round((y_hi - y_lo) / width)))
    return np.linspace(y_lo, y_hi, n + 1)


def frame_profiles(y: np.ndarray, radius: np.ndarray, mass: np.ndarray, v: np.ndarray | None,
                   edges: np.ndarray, area: float, D: int,
                   contact_grain_y: np.ndarray | None = None, Fl: np.ndarray | None = None) -> dict:
    """Profiles of one frame in the slabs ``edges`` (grains: centres ``y``, radii, masses,
    velocities (n, D); contacts: the centre height of the grain each contact belongs to and its
    F_a l_b (n_c, D, D)). Returns per-bin arrays: y (bin centres), V, phi, and where given vx,
    sigc (n_bins, D, D), sigk (n_bins, D, D), sigma (their sum), n_grains (centres in the bin)."""
    V = area * np.diff(edges)
    shares = slab_shares(y, radius, edges, D)
    out = {"y": 0.5 * (edges[1:] + edges[:-1]), "V": V, "phi": shares.sum(axis=0) / V}
    k = np.clip(np.searchsorted(edges, y, side="right") - 1, 0, len(V) - 1)
    inside = (y >= edges[0]) & (y < edges[-1])
    out["n_grains"] = np.bincount(k[inside], minlength=len(V))
    sig = np.zeros((len(V), D, D))
    if v is not None:
        vol = shares.sum(axis=1)
        w = shares * (mass / np.where(vol > 0, vol, 1.0))[:, None]     # mass of each grain in each slab
        m_bin = w.sum(axis=0)
        with np.errstate(invalid="ignore", divide="ignore"):
            out["vx"] = np.where(m_bin > 0, (w * v[:, 0][:, None]).sum(axis=0) / m_bin, np.nan)
        # kinetic stress of the grains centred in each slab, relative to that slab's mean velocity
        sigk = np.zeros((len(V), D, D))
        for b in np.unique(k[inside]):
            sel = inside & (k == b)
            u = v[sel] - np.average(v[sel], axis=0, weights=mass[sel])
            sigk[b] = -((mass[sel][:, None] * u).T @ u) / V[b]
        out["sigk"] = sigk
        sig = sig + sigk
    if Fl is not None:
        kc = np.searchsorted(edges, contact_grain_y, side="right") - 1
        ok = (kc >= 0) & (kc < len(V))
        sigc = np.zeros((len(V), D, D))
        np.add.at(sigc, kc[ok], Fl[ok])
        sigc /= V[:, None, None]
        out["sigc"] = sigc
        sig = sig + sigc
    out["sigma"] = sig
    return out


def shear_rate_profile(y: np.ndarray, vx: np.ndarray) -> np.ndarray:
    """d v_x / dy at the bin centres (central differences; one-sided at the ends)."""
    return np.gradient(vx, y)


def linear_rate(y: np.ndarray, vx: np.ndarray, weights: np.ndarray | None = None) -> tuple[float, float]:
    """Least-squares line v_x = u0 + gdot y (optionally weighted): (u0, gdot)."""
    w = np.ones_like(y) if weights is None else weights
    A = np.column_stack([np.ones_like(y), y]) * np.sqrt(w)[:, None]
    (u0, gdot), *_ = np.linalg.lstsq(A, vx * np.sqrt(w), rcond=None)
    return float(u0), float(gdot)


def core_from_phi(y: np.ndarray, phi: np.ndarray, y_bottom: float, y_top: float, tolerance,
                  minimum: float = 2.0) -> float:
    """Margin (distance from each wall surface) of the homogeneous core found from a (time-averaged)
    phi profile of equal bins: the reference phi_c is the median of the central half of the gap;
    phi is smoothed by a running mean over 3 bins; from each wall inwards, the core starts at the
    first bin whose smoothed phi lies within ``tolerance`` (a number, or one per bin) of phi_c (the
    layered, dilute bins at a wall lie outside it). The margin is the larger of the two sides, at
    least ``minimum`` (in d), at most half the gap."""
    h = y_top - y_bottom
    mid = (y > y_bottom + 0.25 * h) & (y < y_top - 0.25 * h)
    if not mid.any() or len(y) < 3:
        return minimum
    phi_c = float(np.median(phi[mid]))
    smooth = np.convolve(np.pad(phi, 1, mode="edge"), np.ones(3) / 3.0, mode="valid")
    good = np.abs(smooth - phi_c) <= tolerance
    half = 0.5 * (y[1] - y[0])
    centre = 0.5 * (y_bottom + y_top)
    lower = np.where(good & (y < centre))[0]
    upper = np.where(good & (y > centre))[0]
    m_lo = y[lower.min()] - half - y_bottom if len(lower) else 0.5 * h
    m_hi = y_top - (y[upper.max()] + half) if len(upper) else 0.5 * h
    return float(min(max(minimum, m_lo, m_hi), 0.5 * h))
