"""Observables of one frame: pure functions of a grain frame and/or a contact frame.

Conventions (docs/physics.md): Cauchy stress, tension positive, sigma_ab = (1/V) sum_contacts F_a l_b
+ sigma^kin_ab; each interaction gives two contacts, one on each grain, with F the force on that
grain and l the branch vector from its centre to the contact point x_g + (r_g - delta/2) n.
LAMMPS's ``pair/local`` rows give dx = x_i - x_j (minimum image, i = id1) and the force on i,
normal (fn*) plus tangential (ft*). P = -(sigma_xx + sigma_yy)/2, P_yy = -sigma_yy,
tau = (sigma_xy + sigma_yx)/2, mu = tau/P. V is an area in 2D.

The per-frame record keeps raw sums (``s_*``) so that pooled window statistics (C, dF_y, dl_x,
da, ...) are exact functions of column sums; see :mod:`shearcell.analysis.summary`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .box import Box
from .errors import AnalysisError
from .readers import Frame

AXES = "xyz"


@dataclass
class Grains:
    """Grain state of one frame, rows in id order of the dump. Units: the dump's own."""

    ids: np.ndarray
    box: Box
    x: np.ndarray                 # (N, D)
    radius: np.ndarray | None
    mass: np.ndarray | None
    v: np.ndarray | None          # (N, D)
    f: np.ndarray | None          # (N, D) total force
    row_of_id: np.ndarray         # id -> row (-1 if absent)
    wrapped: int = 0              # grains brought back into the box (see grains_from_frame)

    @property
    def D(self) -> int:
        return self.box.dimension

    @property
    def N(self) -> int:
        return len(self.ids)


def grains_from_frame(frame: Frame, density: float | None = None, gamma_dot: float | None = None) -> Grains:
    """Gather a grain frame's arrays; mass from ``mass`` or from ``density`` and ``radius``.

    Positions outside the box (LAMMPS holds grains there between neighbour-list builds; other
    tools write unwrapped positions) are wrapped into it by whole edge vectors before any
    observable sees them, with the Lees-Edwards velocity remap that LAMMPS applies (``fix deform
    remap v``): a grain moved down by n_y box heights has v_x lowered by n_y gamma_dot L_y, with
    gamma_dot the given shear rate, else the slope of this frame's velocity profile fitted on the
    grains inside the box. ``Grains.wrapped`` counts the grains moved.
    """
    D = frame.box.dimension
    ids = frame["id"].astype(np.int64)
    x = np.column_stack([frame[a] for a in AXES[:D]])
    radius = frame.get("radius")
    mass = frame.get("mass")
    if density is not None and radius is not None:
        mass = density * grain_volumes(radius, D)
    v = np.column_stack([frame[f"v{a}"] for a in AXES[:D]]) if all(f"v{a}" in frame for a in AXES[:D]) else None
    f = np.column_stack([frame[f"f{a}"] for a in AXES[:D]]) if all(f"f{a}" in frame for a in AXES[:D]) else None
    row = np.full(int(ids.max()) + 1 if len(ids) else 1, -1, dtype=np.int64)
    row[ids] = np.arange(len(ids))
    g = Grains(ids, frame.box, x, radius, mass, v, f, row)
    g.wrapped = _wrap_into_box(g, gamma_dot)
    return g


def _wrap_into_box(g: "Grains", gamma_dot: float | None) -> int:
    b, D = g.box, g.box.dimension
    h = b.h[:D, :D]
    lo = np.array([b.xlo, b.ylo, b.zlo])[:D]
    s = np.linalg.solve(h, (g.x - lo).T).T
    n = np.floor(s)
    out = np.any(n != 0, axis=1)
    if not out.any():
        return 0
    g.x = g.x - n @ h.T
    if g.v is not None and np.any(n[:, 1]):
        if gamma_dot is None:   # the profile of the grains that were inside
            y = g.x[~out, 1] - b.ylo
            A = np.column_stack([np.ones_like(y), y])
            (_, gamma_dot), *_ = np.linalg.lstsq(A, g.v[~out, 0], rcond=None)
        g.v = g.v.copy()
        g.v[:, 0] -= n[:, 1] * gamma_dot * b.ly
    return int(out.sum())


def grain_volumes(radius: np.ndarray, D: int) -> np.ndarray:
    return np.pi * radius ** 2 if D == 2 else 4.0 / 3.0 * np.pi * radius ** 3


@dataclass
class Interactions:
    """Touching pairs of one contact frame (one row per pair, i = id1)."""

    i_id: np.ndarray
    j_id: np.ndarray
    dx: np.ndarray      # (n, D): x_i - x_j, minimum image
    F: np.ndarray       # (n, D): total force on i
    Fn: np.ndarray      # (n, D): normal force on i
    box: Box

    @property
    def n(self) -> int:
        return len(self.i_id)


def interactions_from_frame(frame: Frame, box: Box | None = None, grains: "Grains | None" = None) -> Interactions:
    """Touching pairs of a contact frame. Without dx dy (dz) columns the branch geometry is
    rebuilt from the grain frame: dx = minimum image of x_id1 - x_id2 in the sheared box (exact
    only to the precision the positions were dumped with)."""
    box = box or frame.box
    D = box.dimension
    if "dx" in frame:
        dx = np.column_stack([frame[f"d{a}"] for a in AXES[:D]])
    elif grains is not None:
        i = _rows(grains, frame["id1"].astype(np.int64), "id1")
        j = _rows(grains, frame["id2"].astype(np.int64), "id2")
        dx = box.minimum_image(grains.x[i] - grains.x[j])
    else:
        raise AnalysisError("contact rows without dx dy columns need the grain dump of the same timesteps "
                            "(to rebuild the branch vectors), or map the columns with --columns")
    fn = np.column_stack([frame[f"fn{a}"] for a in AXES[:D]])
    ft = np.column_stack([frame[f"ft{a}"] for a in AXES[:D]])
    return Interactions(frame["id1"].astype(np.int64), frame["id2"].astype(np.int64), dx, fn + ft, fn, box)


@dataclass
class Contacts:
    """Two contacts per interaction: forces F on, and branch vectors l from, each grain."""

    F: np.ndarray       # (2n, D)
    l: np.ndarray       # (2n, D)
    grain: np.ndarray   # (2n,) row of the grain the contact belongs to
    point: np.ndarray   # (n, D) contact point of each interaction, on grain i


def contacts(g: Grains, it: Interactions) -> Contacts:
    """Branch vectors and forces of both contacts of every interaction (needs grain radii)."""
    if g.radius is None:
        raise AnalysisError("branch vectors need grain radii (a 'radius' column in the grain dump)")
    ri_row = _rows(g, it.i_id, "id1")
    rj_row = _rows(g, it.j_id, "id2")
    r_i, r_j = g.radius[ri_row], g.radius[rj_row]
    dist = np.linalg.norm(it.dx, axis=1)
    n = -it.dx / dist[:, None]                 # unit normal from i to j
    delta = r_i + r_j - dist
    l_i = (r_i - 0.5 * delta)[:, None] * n
    l_j = -(r_j - 0.5 * delta)[:, None] * n
    F = np.concatenate([it.F, -it.F])
    l = np.concatenate([l_i, l_j])
    grain = np.concatenate([ri_row, rj_row])
    return Contacts(F, l, grain, g.x[ri_row] + l_i)


def grain_loads(g: Grains, it: Interactions, force: str = "normal") -> tuple[np.ndarray, np.ndarray]:
    """(centres (m, D), F_g (m)) of the m grains with at least one contact, F_g the sum of the
    force magnitudes of its contacts (normal part, or ``force`` "total"): the points and weights
    of the grain-centred correlation C_g (docs/physics.md). Units: the dump's."""
    F = it.Fn if force == "normal" else it.F
    mag = np.linalg.norm(F, axis=1)
    rows = np.concatenate([_rows(g, it.i_id, "id1"), _rows(g, it.j_id, "id2")])
    n = len(g.ids)
    load = np.bincount(rows, weights=np.concatenate([mag, mag]), minlength=n)
    has = np.bincount(rows, minlength=n) > 0
    return g.x[has], load[has]


def _rows(g: Grains, ids: np.ndarray, what: str) -> np.ndarray:
    ok = ids < len(g.row_of_id)
    rows = np.where(ok, g.row_of_id[np.minimum(ids, len(g.row_of_id) - 1)], -1)
    if np.any(rows < 0):
        bad = ids[rows < 0][0]
        raise AnalysisError(f"contact {what} = {bad} is not a grain of the grain frame of the same timestep "
                            "(are the two dumps from the same run?)")
    return rows


def contact_stress(it: Interactions, volume: float) -> np.ndarray:
    """sigma^c_ab = -(1/V) sum_pairs F_a dx_b  (= (1/V) sum_contacts F_a l_b, exactly)."""
    return -(it.F.T @ it.dx) / volume


def stress_from_contacts(c: Contacts, volume: float) -> np.ndarray:
    """sigma^c_ab = (1/V) sum_contacts F_a l_b (the paper's definition, from branch vectors)."""
    return (c.F.T @ c.l) / volume


def mean_flow(g: Grains) -> tuple[float, float]:
    """Least-squares fit v_x = u0 + gdot (y - ylo) over grains: (u0, gdot)."""
    y = g.x[:, 1] - g.box.ylo
    A = np.column_stack([np.ones_like(y), y])
    (u0, gdot), *_ = np.linalg.lstsq(A, g.v[:, 0], rcond=None)
    return float(u0), float(gdot)


def fluctuating_velocity(g: Grains) -> tuple[np.ndarray, float, float]:
    """Velocities relative to the frame's measured mean flow, with (u0, gdot).

    The mean flow is the least-squares line v_x = u0 + gdot (y - ylo) plus the mean of every
    other velocity component (a packing drifting as a whole carries no kinetic stress).
    """
    u0, gdot = mean_flow(g)
    u = g.v - g.v.mean(axis=0)
    u[:, 0] = g.v[:, 0] - (u0 + gdot * (g.x[:, 1] - g.box.ylo))
    return u, u0, gdot


def kinetic_stress(g: Grains, u: np.ndarray) -> np.ndarray:
    """sigma^kin_ab = -(1/V) sum_grains m u_a u_b."""
    return -((g.mass[:, None] * u).T @ u) / g.box.volume


def rattlers(n_grains: int, i_row: np.ndarray, j_row: np.ndarray, D: int) -> tuple[np.ndarray, np.ndarray]:
    """(contacts per grain z_g, rattler mask): rattlers have fewer than D + 1 contacts (docs/physics.md).

    One pass, as docs/physics.md defines them (not the iterative pruning used for jammed packings).
    """
    z = np.bincount(i_row, minlength=n_grains) + np.bincount(j_row, minlength=n_grains)
    return z, z < D + 1


def _moments(prefix: str, a: np.ndarray, b: np.ndarray, out: dict) -> None:
    out[f"s_{prefix}a"] = float(a.sum())
    out[f"s_{prefix}a2"] = float((a * a).sum())
    out[f"s_{prefix}b"] = float(b.sum())
    out[f"s_{prefix}b2"] = float((b * b).sum())
    out[f"s_{prefix}ab"] = float((a * b).sum())


def frame_record(g: Grains | None, it: Interactions | None, c: Contacts | None = None) -> dict:
    """Every per-frame observable that the available frames allow, plus raw sums for pooling.

    Keys: step-independent physics only; the caller adds step and strain.
    """
    rec: dict = {}
    box = (g or it).box
    D, V = box.dimension, box.volume
    rec["V"] = V
    sig = np.zeros((D, D))
    if it is not None:
        sig_c = contact_stress(it, V)
        sig += sig_c
        rec["n_pairs"] = it.n
        rec["N_c"] = 2 * it.n
        rec["n_c"] = 2 * it.n / V
        for a in range(D):
            for b in range(D):
                rec[f"sigc_{AXES[a]}{AXES[b]}"] = float(sig_c[a, b])
        Fmag = np.linalg.norm(it.F, axis=1)
        rec["F_mean"] = float(Fmag.mean()) if it.n else np.nan
    if g is not None:
        rec["N"] = g.N
        if g.radius is not None:
            rec["d_mean"] = float(2 * g.radius.mean())
            rec["phi"] = float(grain_volumes(g.radius, D).sum() / V)
            if g.mass is not None:
                rec["rho"] = float(g.mass.sum() / grain_volumes(g.radius, D).sum())
        if g.v is not None and g.mass is not None:
            u, u0, gdot = fluctuating_velocity(g)
            sig_k = kinetic_stress(g, u)
            sig += sig_k
            rec["u0"], rec["gamma_dot_profile"] = u0, gdot
            rec["T"] = float((u * u).sum(axis=1).mean() / D)
            for a in range(D):
                for b in range(a, D):
                    rec[f"sigk_{AXES[a]}{AXES[b]}"] = float(sig_k[a, b])
        if g.f is not None and g.mass is not None:
            amag = np.linalg.norm(g.f / g.mass[:, None], axis=1)
            rec["n_a"] = g.N
            rec["s_a"] = float(amag.sum())
            rec["s_a2"] = float((amag * amag).sum())
    have_kin = "sigk_xx" in rec
    if it is not None:
        rec["stress_has_kinetic"] = have_kin
        _total_stress(rec, sig)
    if g is not None and it is not None and g.radius is not None:
        c = c if c is not None else contacts(g, it)
        _moments("Fyl", c.F[:, 1], c.l[:, 0], rec)   # a = F_y, b = l_x
        _moments("Fxl", c.F[:, 0], c.l[:, 1], rec)   # a = F_x, b = l_y
        rec["n_m"] = len(c.F)
        i_row, j_row = c.grain[: it.n], c.grain[it.n:]
        rec["Z"] = 2 * it.n / g.N
        z, rattler = rattlers(g.N, i_row, j_row, D)
        rec["rattler_fraction"] = float(rattler.mean())
        rec["Z_nr"] = float(z[~rattler].mean()) if (~rattler).any() else 0.0
    return rec


def _total_stress(rec: dict, sig: np.ndarray) -> None:
    """P, P_yy, tau, sigma_yx, mu of the frame's stress (contact + kinetic when known)."""
    rec["P"] = float(-(sig[0, 0] + sig[1, 1]) / 2)
    rec["P_yy"] = float(-sig[1, 1])
    rec["tau"] = float((sig[0, 1] + sig[1, 0]) / 2)
    rec["sigma_yx"] = float(sig[1, 0])
    if rec["P"] == 0:
        raise AnalysisError("no stress at all (P = 0: no contact force and no kinetic stress), so "
                            "mu = tau/P is undefined")
    rec["mu"] = rec["tau"] / rec["P"]


def contact_keys(D: int) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The keys of :func:`frame_record` that the contact frame alone gives (with the grains'
    radii for the moments): (counts, stress and mean force; moments and coordination)."""
    head = ("n_pairs", "N_c", "n_c", *(f"sigc_{a}{b}" for a in AXES[:D] for b in AXES[:D]), "F_mean")
    tail = (*(f"s_{p}{m}" for p in ("Fyl", "Fxl") for m in ("a", "a2", "b", "b2", "ab")),
            "n_m", "Z", "rattler_fraction", "Z_nr")
    return head, tail


def with_contact_record(grain_rec: dict, contact_rec: dict, D: int) -> dict:
    """frame_record(g, it) from frame_record(g, None) and a contact record of the same frame
    computed elsewhere (the in-situ one, :mod:`shearcell.insitu`, from the same frame_record):
    the contact keys taken from it, the total stress (P, P_yy, tau, mu) rebuilt from its contact
    stress and the grain frame's kinetic stress, as frame_record does. Same keys, same order.

    The volume is the grain frame's: a record made during the force computation can see the box
    one step's change behind the dump (fix deform(/pressure) changes it at the end of the step:
    with control 'rate' L_y, measured 6e-6 relative; with the barostat nothing), so its contact
    stress and n_c (sums over the contacts divided by V) are rescaled to the grain frame's V
    (exactly themselves when the two volumes are equal). The two must be the same frame: the
    same grains (count and total volume to round-off) and volumes within 1e-3, else an
    AnalysisError."""
    head, tail = contact_keys(D)
    missing = [k for k in ("V", "N", "phi", *head, *tail) if k not in contact_rec]
    if missing:
        raise AnalysisError(f"the contact record lacks {', '.join(missing)}")
    V, Vc = grain_rec["V"], contact_rec["V"]
    same_grains = contact_rec["N"] == grain_rec["N"] and (
        "phi" not in grain_rec or abs(contact_rec["phi"] * Vc - grain_rec["phi"] * V) <= 1e-12 * grain_rec["phi"] * V)
    if not same_grains or abs(Vc - V) > 1e-3 * abs(V):
        raise AnalysisError(f"the contact record (N = {contact_rec['N']}, V = {Vc!r}) is not of the grain frame "
                            f"(N = {grain_rec['N']}, V = {V!r}): another run's records?")
    scale = {k: Vc / V for k in head if k == "n_c" or k.startswith("sigc_")}
    rec = {"V": V, **{k: contact_rec[k] * scale.get(k, 1.0) for k in head}}
    rec.update((k, v) for k, v in grain_rec.items() if k != "V")
    sig = np.array([[rec[f"sigc_{a}{b}"] for b in AXES[:D]] for a in AXES[:D]], dtype=float)
    have_kin = "sigk_xx" in grain_rec
    if have_kin:
        sig_k = np.array([[grain_rec[f"sigk_{AXES[min(a, b)]}{AXES[max(a, b)]}"] for b in range(D)]
                          for a in range(D)])
        sig = sig + sig_k
    rec["stress_has_kinetic"] = have_kin
    _total_stress(rec, sig)
    rec.update((k, contact_rec[k]) for k in tail)
    return rec


CONVENTION_MIN_PAIRS = 10   # frames with fewer touching pairs do not decide the force sign


def convention_defect(it: Interactions, g: Grains | None, names: dict | None = None) -> str | None:
    """Whether a contact frame follows the convention the analysis reads, or what is wrong.

    Convention (LAMMPS ``compute pair/local dx dy dz fx fy fz``): dx = x_id1 - x_id2 (minimum
    image) and the force is the force on id1, so a repulsive normal force on id1 points along +dx
    (away from id2): F_n . dx > 0. Checked on one frame: with a grain frame, dx against the grain
    positions (most pairs within 1 degree of x_id1 - x_id2, or of its opposite); and the sign of
    F_n . dx over the pairs (most repulsive). A file written with dx = x_id2 - x_id1 or with the
    force on id2 is refused with the --columns mapping that reads it; ``names`` maps canonical
    names to the file's (for that message).
    """
    names = names or {}
    D = it.box.dimension

    def col(k, neg=True):
        own = names.get(k, k)
        own = own[1:] if own.startswith("-") else own
        return f"{k}=-{own}" if neg else f"{k}={own}"

    dx_fix = ",".join(col(f"d{a}") for a in AXES[:D])
    f_fix = ",".join(col(f"{p}{a}") for p in ("fn", "ft") for a in AXES[:D])
    swap = f"{col('id1', False).split('=')[0]}={names.get('id2', 'id2')},id2={names.get('id1', 'id1')}"
    if it.n == 0:
        return None
    along = np.einsum("ij,ij->i", it.Fn, it.dx)
    n_force = int(np.count_nonzero(along))
    repulsive = float(np.mean(along[along != 0] > 0)) if n_force else 1.0
    decide_force = n_force >= CONVENTION_MIN_PAIRS
    dx_reversed = None
    if g is not None:
        ok = (it.i_id < len(g.row_of_id)) & (it.j_id < len(g.row_of_id))
        ri = np.where(ok, g.row_of_id[np.minimum(it.i_id, len(g.row_of_id) - 1)], -1)
        rj = np.where(ok, g.row_of_id[np.minimum(it.j_id, len(g.row_of_id) - 1)], -1)
        both = (ri >= 0) & (rj >= 0)
        if both.any():
            sep = g.box.minimum_image(g.x[ri[both]] - g.x[rj[both]])
            dx = it.dx[both]
            cos = np.einsum("ij,ij->i", sep, dx) / (np.linalg.norm(sep, axis=1) * np.linalg.norm(dx, axis=1))
            same, opposite = float(np.mean(cos > 0.9998)), float(np.mean(cos < -0.9998))
            if opposite > 0.5:
                dx_reversed = True
            elif same > 0.5:
                dx_reversed = False
            else:
                return (f"the contacts' dx does not match the grain positions (only {same:.0%} of "
                        f"{int(both.sum())} pairs have dx along x_id1 - x_id2 in the grain frame of the "
                        "same timestep): are the two dumps from the same run, and id1/id2 atom ids?")
    if dx_reversed:
        if decide_force and repulsive > 0.5:
            return ("this file writes dx = x_id2 - x_id1 and the force on id2 (the analysis reads "
                    f"dx = x_id1 - x_id2 and the force on id1): swap the ids with --columns {swap}")
        return ("this file writes dx = x_id2 - x_id1 (the analysis reads dx = x_id1 - x_id2, checked "
                f"against the grain positions): negate it with --columns {dx_fix}")
    if decide_force and repulsive < 0.5:
        if dx_reversed is False:
            return (f"the normal force points towards the other grain in {1 - repulsive:.0%} of the "
                    "pairs: this file writes the force on id2 (the analysis reads the force on id1, "
                    f"so that a repulsive force is along dx = x_id1 - x_id2): --columns {f_fix}")
        return (f"the normal force points along -dx in {1 - repulsive:.0%} of the pairs: either dx "
                "is x_id2 - x_id1 or the force is the force on id2 (the analysis reads dx = x_id1 - x_id2 "
                f"and the force on id1); give the grain dump to tell which, or --columns {dx_fix} "
                f"(dx reversed) or --columns {f_fix} (force on id2)")
    return None
