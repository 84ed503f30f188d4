"""Force correlations and distributions (Lois, Lemaitre & Carlson; docs/physics.md).

Each interaction is one point: its contact point r_k (on grain id1) and its force magnitude F_k
(normal part by default, total with ``force="total"``). Per frame, with F_bar and var(F) of that
frame,

    C(l) = sum_{pairs a != b, |r_a - r_b| in the shell at l} (F_a - F_bar)(F_b - F_bar)
           / (n_pairs in the shell * var(F)),

distances by minimum image in the sheared periodic box. Frames are pooled (numerators and pair
counts summed over frames). The unnormalised sum of the talk, sum F_a F_b over the shell, is kept
beside it. xi = int l C dl / int C dl from 0 to the first zero of C (or l_max, never past half
the smallest box height), and xi_fit from C ~ exp(-l/xi_fit) over the same range. A shell enters
when it holds at least ``min_pairs`` (800) ordered pairs over the pooled frames: an absolute rule,
so xi does not change with l_max once the first zero lies inside it. With ``sectors`` > 0 the
same is done per angular sector of the pair direction theta in [0, pi) (from the flow direction
x), and xi(theta) = (xi/2pi)(1 - a_0 sin[2(theta - theta_0)]) is fitted. Errors of xi, xi_fit,
a_0, theta_0 (and of C(l), xi(theta), the P(F) tail): Flyvbjerg-Petersen reblocking of per-frame
jackknife pseudo-values, with the plateau verdict (:func:`correlation_results`). xi is "not
determined" (NaN with the reason) when fewer than MIN_SHELLS shells with enough pairs lie before
C's first zero or when C there is not resolved from zero (:func:`correlation_length`,
:func:`_resolved`): such a number would be set by the shell width dl, not by the data.

Pair search: the primary cell's points are padded with their periodic images within l_max of the
cell (shifts of the triclinic box vectors, any tilt); a C cell list (cells of side l_max/3 in
2D, l_max/2 in 3D, each unordered pair visited once) then bins every pair (cost linear in the
number of contacts at fixed l_max, exact). It runs on :func:`.parallel.threads` threads; the work is cut
into a fixed set of blocks summed in a fixed order, so the sums are the same, bit for bit,
whatever the thread count. Without the C kernel, scipy's dual-tree ``count_neighbors`` gives
the same sums.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from .box import Box
from .parallel import threads
from .stats import block_plan, se_in_blocks

try:  # the C cell-list kernel; the k-d tree path below gives the same sums without it
    from ._native import pair_bins as _pair_bins
except ImportError:  # pragma: no cover
    _pair_bins = None


def cKDTree(*args, **kw):
    """scipy's k-d tree, imported on first use (scipy.spatial costs a fresh process ~0.3 s)."""
    from scipy.spatial import cKDTree as tree
    return tree(*args, **kw)


def padded_images(points: np.ndarray, box: Box, reach: float) -> tuple[np.ndarray, np.ndarray]:
    """Points plus every periodic image within ``reach`` of the primary cell: (positions, source index)."""
    box = box.lattice_reduced()
    D = box.dimension
    h = box.h[:D, :D]
    hinv = np.linalg.inv(h)
    origin = np.array([box.xlo, box.ylo, box.zlo][:D])
    frac = (points - origin) @ hinv.T
    frac -= np.floor(frac)                      # wrap into the primary cell
    inside = origin + frac @ h.T
    heights = np.array(box.heights)
    eps = reach / heights                        # reach in fractional units, per box vector
    nx = int(math.ceil(abs(box.xy) / box.lx + abs(box.xz) / box.lx)) + 1
    ranges = [range(-nx - 1, nx + 2)] + [range(-1, 2)] * (D - 1)
    pos, src = [inside], [np.arange(len(points))]
    near = None
    if np.all(eps < 1):
        # only shifts of -1, 0, 1 can land within eps of the cell, and only points within eps
        # of the faces they cross: test just those (the same images, in the same order)
        near = [{-1: np.nonzero(frac[:, a] > 1 - eps[a])[0], 0: None,
                 1: np.nonzero(frac[:, a] < eps[a])[0]} for a in range(D)]
    for shift in itertools.product(*ranges):
        if not any(shift):
            continue
        if near is not None:
            if any(abs(k) > 1 for k in shift):
                continue
            idx = None
            for a, k in enumerate(shift):
                if k:
                    idx = near[a][k] if idx is None else np.intersect1d(idx, near[a][k], assume_unique=True)
            f = frac[idx] + np.array(shift, dtype=float)
            keep = np.all((f > -eps) & (f < 1 + eps), axis=1)
            if keep.any():
                pos.append(origin + f[keep] @ h.T)
                src.append(idx[keep])
            continue
        f = frac + np.array(shift, dtype=float)
        keep = np.all((f > -eps) & (f < 1 + eps), axis=1)
        if keep.any():
            pos.append(origin + f[keep] @ h.T)
            src.append(np.nonzero(keep)[0])
    return np.concatenate(pos), np.concatenate(src)


def max_range(box: Box) -> float:
    """The largest l_max allowed: half the smallest distance between opposite faces of the
    (tilt-reduced) cell."""
    return 0.5 * min(box.lattice_reduced().heights)


def clipped_l_max(l_max: float, dl: float, box: Box) -> float | None:
    """None if ``l_max`` fits this frame's box; else the range used from this frame on: for the
    worst tilt a flip allows (|xy| = lx/2), with a 5 % margin for a breathing box, in whole
    shells, so that every later frame keeps it (the dump path and the in-situ one alike)."""
    if l_max <= max_range(box):
        return None
    worst = dataclasses.replace(box, xy=0.5 * box.lx)
    return dl * math.floor(0.95 * max_range(worst) / dl)


def pair_sums(points: np.ndarray, w: np.ndarray, box: Box, edges: np.ndarray, with_r: bool = False,
              nthreads: int | None = None):
    """(weighted sum of w_a w_b, pair count[, sum of pair distances]) per distance bin over
    ordered pairs a != b (``with_r``: the third, for each bin's pair-weighted mean distance).

    Points and edges in the box's length unit; bins [edges[k], edges[k+1]). Exact for
    edges[-1] <= half the smallest box height (each pair has one image in range). Ordered pairs:
    every unordered pair is counted twice. ``nthreads``: threads of the C kernel (default
    :func:`.parallel.threads`); the sums are the same for any count.
    """
    l_max = edges[-1]
    if l_max > max_range(box) * (1 + 1e-12):
        raise ValueError(f"l_max = {l_max:g} exceeds half the smallest box height ({max_range(box):g})")
    pos, src = padded_images(points, box, l_max)
    dl = edges[1] - edges[0]
    if _pair_bins is not None and np.allclose(edges, dl * np.arange(len(edges)), rtol=0, atol=1e-12 * l_max):
        nb = len(edges) - 1
        s, cnt, r = np.zeros(nb), np.zeros(nb), np.zeros(nb)
        _pair_bins(np.ascontiguousarray(pos, dtype=float), len(points), box.dimension,
                   np.ascontiguousarray(w[src], dtype=float), float(dl), nb, 1, s, cnt,
                   r if with_r else None, nthreads or threads())
        return (s, cnt, r) if with_r else (s, cnt)
    out = _pair_sums_tree(points, w, pos, src, edges)
    if not with_r:
        return out
    t_p, t_q = cKDTree(pos[: len(points)]), cKDTree(pos)
    m = t_p.sparse_distance_matrix(t_q, l_max, output_type="ndarray")
    d = m["v"][(src[m["j"]] != m["i"]) & (m["v"] > 0)]
    k = np.searchsorted(edges, d, side="left") - 1          # bins (r_k-1, r_k], as the tree's
    ok = (k >= 0) & (k < len(edges) - 1)
    return (*out, np.bincount(k[ok], weights=d[ok], minlength=len(edges) - 1)[: len(edges) - 1])


def _pair_sums_tree(points, w, pos, src, edges):
    t_p = cKDTree(pos[: len(points)])
    t_q = cKDTree(pos)
    r = np.concatenate([[0.0], edges[1:]])
    cnt = np.diff(t_p.count_neighbors(t_q, r, cumulative=True).astype(float))
    wq = w[src]
    s = np.diff(t_p.count_neighbors(t_q, r, weights=(w, wq), cumulative=True))
    # bins are (r_k-1, r_k]: the self pairs (distance 0) fall in no bin
    return s, cnt


def pair_sums_brute(points: np.ndarray, w: np.ndarray, box: Box, edges: np.ndarray):
    """O(N^2) reference with explicit minimum images (for tests)."""
    n = len(points)
    s = np.zeros(len(edges) - 1)
    cnt = np.zeros(len(edges) - 1)
    for a in range(n):
        dr = box.minimum_image(points - points[a])
        d = np.sqrt((dr * dr).sum(axis=1))
        d[a] = np.inf
        k = np.searchsorted(edges, d, side="right") - 1
        ok = (k >= 0) & (k < len(edges) - 1)
        np.add.at(s, k[ok], w[a] * w[ok])
        np.add.at(cnt, k[ok], 1.0)
    return s, cnt


def sector_sums(points: np.ndarray, w: np.ndarray, box: Box, edges: np.ndarray, sectors: int,
                chunk: int = 4096, nthreads: int | None = None):
    """Like :func:`pair_sums` but binned also by pair direction theta in [0, pi): arrays (sectors, bins)."""
    l_max = edges[-1]
    pos, src = padded_images(points, box, l_max)
    nb = len(edges) - 1
    dl = edges[1] - edges[0]
    if _pair_bins is not None and np.allclose(edges, dl * np.arange(len(edges)), rtol=0, atol=1e-12 * l_max):
        s, cnt = np.zeros(sectors * nb), np.zeros(sectors * nb)
        _pair_bins(np.ascontiguousarray(pos, dtype=float), len(points), box.dimension,
                   np.ascontiguousarray(w[src], dtype=float), float(dl), nb, sectors, s, cnt,
                   None, nthreads or threads())
        return s.reshape(sectors, nb), cnt.reshape(sectors, nb)
    t_q = cKDTree(pos)
    s = np.zeros(sectors * nb)
    cnt = np.zeros(sectors * nb)
    inside = pos[: len(points)]
    for lo in range(0, len(points), chunk):
        t_p = cKDTree(inside[lo: lo + chunk])
        m = t_p.sparse_distance_matrix(t_q, l_max, output_type="ndarray")
        i = m["i"] + lo
        j = m["j"]
        d = m["v"]
        keep = src[j] != i
        i, j, d = i[keep], j[keep], d[keep]
        dv = pos[j] - inside[i]
        theta = np.mod(np.arctan2(dv[:, 1], dv[:, 0]), np.pi)
        kb = np.searchsorted(edges, d, side="right") - 1
        ks = np.minimum((theta / np.pi * sectors).astype(int), sectors - 1)
        ok = (kb >= 0) & (kb < nb)
        idx = ks[ok] * nb + kb[ok]
        s += np.bincount(idx, weights=w[i[ok]] * w[src[j[ok]]], minlength=sectors * nb)
        cnt += np.bincount(idx, minlength=sectors * nb)
    return s.reshape(sectors, nb), cnt.reshape(sectors, nb)


def pair_sums_fft(points: np.ndarray, w: np.ndarray, box: Box, edges: np.ndarray,
                  spacing: float | None = None, with_r: bool = False):
    """Grid estimate of :func:`pair_sums` for long ranges: O(M log M) in the number of grid cells.

    Points are assigned to the nearest node of a grid laid on the box's own (sheared) axes, with
    about ``spacing`` (default dl/2) between nodes; the periodic autocorrelations of the weight and
    count fields (FFT) are binned by the minimum-image length of each lag vector, and the
    zero-lag self pairs removed. Distances are then known to within about one grid spacing: use it
    when l_max spans many d and the exact cell list would be slow; compare with the exact mode.
    """
    D = box.dimension
    b = box.lattice_reduced()
    h = b.h[:D, :D]
    dl = edges[1] - edges[0]
    spacing = spacing or dl / 2
    if edges[-1] > max_range(box) * (1 + 1e-12):
        raise ValueError(f"l_max = {edges[-1]:g} exceeds half the smallest box height ({max_range(box):g})")
    lengths = np.array([b.lx, b.ly, b.lz][:D])
    n = np.maximum(8, np.ceil(lengths / spacing)).astype(int)
    origin = np.array([b.xlo, b.ylo, b.zlo][:D])
    frac = (points - origin) @ np.linalg.inv(h).T
    idx = np.mod(np.floor(frac * n + 0.5).astype(int), n)
    flat = np.ravel_multi_index(tuple(idx.T), tuple(n))
    size = int(np.prod(n))
    W = np.bincount(flat, weights=w, minlength=size).reshape(n)
    Ncnt = np.bincount(flat, minlength=size).astype(float).reshape(n)
    axes = tuple(range(D))
    auto_w = np.fft.irfftn(np.abs(np.fft.rfftn(W)) ** 2, s=tuple(n), axes=axes).ravel()
    auto_n = np.fft.irfftn(np.abs(np.fft.rfftn(Ncnt)) ** 2, s=tuple(n), axes=axes).ravel()
    auto_w[0] -= float(np.dot(w, w))           # self pairs
    auto_n[0] -= len(points)
    # lag vectors as fractions in [-1/2, 1/2): for |r| below half the smallest height this is
    # the minimum image (every fraction of such a vector is below 1/2 in magnitude)
    grids = np.meshgrid(*[np.fft.fftfreq(k) for k in n], indexing="ij", sparse=True)
    r2 = 0.0
    for row in h:
        comp = sum(row[j] * grids[j] for j in range(D))
        r2 = r2 + comp * comp
    r = np.sqrt(r2).ravel()
    k = np.floor(r / dl).astype(int)
    ok = k < len(edges) - 1
    nb = len(edges) - 1
    out = (np.bincount(k[ok], weights=auto_w[ok], minlength=nb)[:nb],
           np.bincount(k[ok], weights=auto_n[ok], minlength=nb)[:nb])
    if with_r:     # each lag at its own length (to within the grid, as the bins)
        out = (*out, np.bincount(k[ok], weights=(auto_n * r)[ok], minlength=nb)[:nb])
    return out


#: n_min, the ordered pairs a merged shell holds at least: for uncorrelated unit weights the shell
#: mean of w_a w_b over m ordered (m/2 distinct) pairs has standard error sqrt(2/m), 0.05 at 800.
MIN_PAIRS = 800

#: merged shells that must lie before C's first zero for xi to be determined. With k shells the
#: midpoint rule places xi between shell centres, so a C(l) resolved by few shells gives an xi set
#: by the shell width dl: for a C falling linearly to zero over k shells it is off the continuous
#: value by 50 %, 12 % and 6 % at k = 1, 2, 3 (one shell: xi is that shell's centre, whatever C).
MIN_SHELLS = 3

#: xi is determined only where C(l) is resolved from zero: the integral of C over the shells used
#: must exceed RESOLVED_SE standard errors (its per-frame jackknife pseudo-values, reblocked). Of
#: forces uncorrelated within the errors, the first zero of C is where the noise first dips below
#: zero, and the integral would return a number set by the noise and dl.
RESOLVED_SE = 3.0

#: the statuses of xi (and xi_g, xi_fit): only "determined" enters a ratio such as xi_g/xi_el
DETERMINED, DEPENDS, NOT_DETERMINED = "determined", "depends on l_max", "not determined"


def shell_groups(cnt: np.ndarray, n_min: int = MIN_PAIRS) -> np.ndarray:
    """Merged shells of fine shells with pair counts ``cnt``: one label per fine shell (-1 before
    the first shell that holds a pair). From that shell outwards, consecutive shells are joined
    until the group holds ``n_min`` ordered pairs; a last group short of n_min joins the one before
    it. No pair is left out: every shell from the first occupied one belongs to a group."""
    cnt = np.asarray(cnt, float)
    lab = np.full(len(cnt), -1, dtype=int)
    occupied = np.nonzero(cnt > 0)[0]
    if not len(occupied):
        return lab
    g, acc = 0, 0.0
    for k in range(occupied[0], len(cnt)):
        lab[k] = g
        acc += cnt[k]
        if acc >= n_min:
            g, acc = g + 1, 0.0
    if g > 0 and acc < n_min:              # the short tail (or shells with no pair) joins its neighbour
        lab[lab == g] = g - 1
    return lab


def merge_shells(edges: np.ndarray, s: np.ndarray, cnt: np.ndarray, lab: np.ndarray,
                 rsum: np.ndarray | None = None) -> dict:
    """Merged shells of fine-shell sums: pair-weighted mean l (from the fine shells' sums of pair
    distances ``rsum``; without them, fine-shell centres weighted by their pairs), C = sum s /
    sum cnt, pairs, and the lower and upper edges of each group."""
    ok = lab >= 0
    if not ok.any():
        e = np.zeros(0)
        return {"l": e, "C": e, "pairs": e, "lo": e, "hi": e}
    ng = int(lab.max()) + 1
    centres = 0.5 * (edges[1:] + edges[:-1])
    lab_ok = lab[ok]
    N = np.bincount(lab_ok, np.asarray(cnt, float)[ok], ng)
    S = np.bincount(lab_ok, np.asarray(s, float)[ok], ng)
    rs = np.asarray(cnt, float) * centres if rsum is None else np.asarray(rsum, float)
    Lw = np.bincount(lab_ok, rs[ok], ng)
    k = np.nonzero(ok)[0]
    first = np.full(ng, len(lab))
    last = np.full(ng, -1)
    np.minimum.at(first, lab_ok, k)
    np.maximum.at(last, lab_ok, k)
    with np.errstate(invalid="ignore", divide="ignore"):
        return {"l": Lw / N, "C": S / N, "pairs": N, "lo": edges[first], "hi": edges[last + 1]}


def correlation_length(l: np.ndarray, C: np.ndarray, pairs: np.ndarray | None = None,
                       min_pairs: int = MIN_PAIRS, fit: bool = True, min_shells: int = MIN_SHELLS,
                       lo: np.ndarray | None = None, hi: np.ndarray | None = None) -> dict:
    """xi = int l C dl / int C dl over shells, from the first shell to the first zero of C, or
    to l_max when C has no zero inside (then xi *depends on l_max*).

    Shells are either fine shells of equal width (centres ``l``; with ``pairs``, their ordered
    pair counts, they are first merged outwards to hold ``min_pairs`` each, :func:`shell_groups`),
    or merged shells given with their edges ``lo``, ``hi`` (``l`` then their pair-weighted mean
    l). Each shell enters with its C at its l, over its width: xi = sum l C w / sum C w. xi_fit
    from a weighted straight line through log C over the same shells (``fit`` False: NaN).

    ``status``: "determined"; "depends on l_max" (no zero of C below l_max: the value is given
    but is not a property of the flow); or "not determined" (xi and xi_fit NaN, ``reason`` says
    why): no shell holds a pair, C is not positive in the nearest shell, fewer than ``min_shells``
    (:data:`MIN_SHELLS`) shells lie before C's first zero, or the centroid of C lies within the
    first shell (C concentrated there, noise after it): then the integral returns a number set by
    the shell width, not by C. ``determined`` is True for "determined" only; ``has_value`` for
    either of the first two.

    Returns xi, xi_fit, l_upper (where the integral stops), first_zero (None without a zero),
    ``integrated_to`` ("first zero" or "l_max"), shells_used, int_C (the integral of C over
    them), status, determined, has_value and reason (None when determined).
    """
    l, C = np.asarray(l, float), np.asarray(C, float)
    if lo is None or hi is None:
        dl = l[1] - l[0] if len(l) > 1 else 1.0
        if pairs is not None:
            edges = np.concatenate([l - 0.5 * dl, [l[-1] + 0.5 * dl]]) if len(l) else np.zeros(1)
            P = np.asarray(pairs, float)
            m = merge_shells(edges, np.where(P > 0, np.nan_to_num(C) * P, 0.0), P, shell_groups(P, min_pairs))
            l, C, lo, hi = m["l"], m["C"], m["lo"], m["hi"]
        else:
            lo, hi = l - 0.5 * dl, l + 0.5 * dl
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    idx = np.nonzero(np.isfinite(C))[0]

    def undetermined(reason, used=0, first_zero=None, upper=math.nan):
        return {"xi": math.nan, "xi_fit": math.nan, "l_upper": upper, "first_zero": first_zero,
                "integrated_to": None if first_zero is None and not used else
                ("first zero" if first_zero is not None else "l_max"), "int_C": math.nan,
                "shells_used": int(used), "status": NOT_DETERMINED, "determined": False,
                "has_value": False, "reason": reason}

    if len(idx) == 0:
        return undetermined("too few pairs: no shell holds a pair")
    if C[idx[0]] <= 0:
        return undetermined(f"C is not positive in the nearest shell (l = {l[idx[0]]:.3g} d, "
                            f"C = {C[idx[0]]:.3g}): no positive correlation to integrate")
    neg = idx[C[idx] <= 0]
    first_zero = None
    if len(neg):
        k = neg[0]
        prev = idx[idx < k][-1]
        first_zero = float(l[prev] + (l[k] - l[prev]) * C[prev] / (C[prev] - C[k]))
        use = idx[idx < k]
    else:
        use = idx
    upper = float(hi[use[-1]])
    if len(use) < min_shells:
        before = f"before C's first zero at l = {first_zero:.3g} d" if first_zero is not None else "within l_max"
        return undetermined(f"too few shells: {len(use)} merged shell(s) of at least {min_pairs} pairs {before} "
                            f"(xi needs {min_shells}; with fewer it is set by the shell width, not by C)",
                            len(use), first_zero, upper)
    w = hi[use] - lo[use]
    int_C = float(np.sum(C[use] * w))
    xi = float(np.sum(l[use] * C[use] * w) / int_C)
    if xi < hi[use[0]]:
        return undetermined(f"C(l) is not resolved by the shells: its centroid {xi:.3g} d lies within the "
                            f"first shell ({lo[use[0]]:.3g} to {hi[use[0]]:.3g} d), so xi would be set by the "
                            "shell width", len(use), first_zero, upper)
    xi_fit = math.nan
    if fit and len(use) >= 2:
        slope, _ = np.polyfit(l[use], np.log(C[use]), 1, w=np.sqrt(C[use]))
        xi_fit = float(-1.0 / slope) if slope < 0 else math.inf
    status = DETERMINED if first_zero is not None else DEPENDS
    return {"xi": xi, "xi_fit": xi_fit, "l_upper": upper, "first_zero": first_zero,
            "integrated_to": "first zero" if first_zero is not None else "l_max", "int_C": int_C,
            "shells_used": int(len(use)), "status": status, "determined": status == DETERMINED,
            "has_value": True,
            "reason": None if status == DETERMINED else
            f"C has no zero below l_max = {upper:.3g} d: xi is integrated to l_max and changes with it"}


def fit_anisotropy(theta: np.ndarray, xi_theta: np.ndarray) -> dict:
    """Fit xi(theta) = (xi/2pi)(1 - a_0 sin[2(theta - theta_0)]) by linear least squares."""
    ok = np.isfinite(xi_theta)
    t, y = theta[ok], xi_theta[ok]
    if len(t) < 3:
        return {"xi_scale": math.nan, "a0": math.nan, "theta0": math.nan}
    M = np.column_stack([np.ones_like(t), np.sin(2 * t), np.cos(2 * t)])
    (c0, c1, c2), *_ = np.linalg.lstsq(M, y, rcond=None)
    a0 = math.hypot(c1, c2) / c0
    theta0 = 0.5 * math.atan2(c2, -c1)
    return {"xi_scale": float(2 * math.pi * c0), "a0": float(a0), "theta0": float(theta0)}


def scaled_box(box: Box, k: float) -> Box:
    """``box`` with every length multiplied by ``k`` (to units of d: k = 1/d)."""
    if k == 1.0:
        return box
    return dataclasses.replace(box, **{f: getattr(box, f) * k for f in
                                       ("lx", "ly", "lz", "xy", "xz", "yz", "xlo", "ylo", "zlo")})


#: the per-frame sums: contact points (s, cnt, and r the pair distances), the talk's
#: unnormalised sum (raw), angular sectors (ss, sc), grain centres (gs, gc, gr)
SUM_KEYS = ("s", "cnt", "r", "V", "raw", "ss", "sc", "gs", "gc", "gr")


@dataclass
class ForceCorrelation:
    """Frame-by-frame accumulation of C(l) (contact points), of its angular sectors, and of the
    grain-centred C_g(l).

    ``l_max`` and ``dl`` are in units of the mean diameter ``d`` (given in the dumps' length unit;
    positions are divided by it), and so are every l and xi this returns. Pair sums are kept per
    fine shell of width dl; xi merges them outwards into shells of at least ``min_pairs`` (n_min)
    ordered pairs (:func:`shell_groups`), so that no pair is left out.
    """

    l_max: float = 10.0
    dl: float = 0.25
    sectors: int = 0
    force: str = "normal"          # "normal" or "total"
    unnormalised: bool = False     # also accumulate the talk's sum of F_a F_b per shell
    mode: str = "exact"            # "exact" (cell list) or "fft" (grid estimate, long ranges)
    min_pairs: int = MIN_PAIRS     # n_min: ordered pairs a merged shell holds at least
    d: float = 1.0                 # the mean diameter, in the length unit of the positions
    frames: list = field(default_factory=list)

    @property
    def edges(self) -> np.ndarray:
        """Fine-shell edges in d: whole shells of dl up to l_max (a partial last shell is left out
        of the range, so the range never passes l_max)."""
        return self.dl * np.arange(int(math.floor(self.l_max / self.dl + 1e-9)) + 1)

    def box_in_d(self, box: Box) -> Box:
        return scaled_box(box, 1.0 / self.d)

    def fit_range(self, box: Box, first: bool) -> str | None:
        """Clip l_max (in d) to what ``box`` allows (:func:`clipped_l_max`) at the first frame;
        None if nothing changed, else a note; a later frame that no longer holds it: ValueError."""
        b = self.box_in_d(box)
        clipped = clipped_l_max(self.l_max, self.dl, b)
        if clipped is None:
            return None
        if not first:
            raise ValueError(f"the box's smallest half height {max_range(b):g} d fell below the correlation "
                             f"l_max {self.l_max:g} d used so far; give a smaller l_max")
        note = (f"l_max clipped from {self.l_max:g} d to {clipped:g} d "
                f"(half the smallest box height is {max_range(b):g} d)")
        self.l_max = clipped
        return note

    def frame(self, points: np.ndarray, F: np.ndarray, box: Box, grains: tuple | None = None) -> None:
        """Accumulate one frame: contact points (n, D) and force vectors (n, D) or magnitudes (n);
        ``grains``: (centres (m, D), loads F_g (m)) of the grains with a contact, for C_g."""
        F = np.asarray(F, float)
        mag = np.linalg.norm(F, axis=1) if F.ndim == 2 else np.abs(F)
        b = self.box_in_d(box)
        sums = pair_sums_fft if self.mode == "fft" else pair_sums
        p = np.asarray(points, float) / self.d
        w = _standardised(mag)
        s, cnt, r = sums(p, w, b, self.edges, with_r=True)
        rec = {"s": s, "cnt": cnt, "r": r, "V": b.volume}
        if self.unnormalised:
            rec["raw"], _ = sums(p, mag, b, self.edges)
        if self.sectors:
            rec["ss"], rec["sc"] = sector_sums(p, w, b, self.edges, self.sectors)
        if grains is not None:
            centres, loads = grains
            rec["gs"], rec["gc"], rec["gr"] = sums(np.asarray(centres, float) / self.d,
                                                   _standardised(np.asarray(loads, float)), b, self.edges, with_r=True)
        self.frames.append(rec)

    def curves(self, frames=None, kind: str = "contact") -> dict:
        """Pooled fine-shell curves: l (centres, d), C, pairs (and sectors, unnormalised sum);
        ``kind`` "grain": the grain-centred C_g."""
        frames = self.frames if frames is None else frames
        ks, kc, kr = ("s", "cnt", "r") if kind == "contact" else ("gs", "gc", "gr")
        s = sum(f[ks] for f in frames)
        cnt = sum(f[kc] for f in frames)
        rsum = sum(f[kr] for f in frames) if all(kr in f for f in frames) else None
        with np.errstate(invalid="ignore", divide="ignore"):
            out = {"l": 0.5 * (self.edges[1:] + self.edges[:-1]), "C": s / cnt, "pairs": cnt, "s": s, "rsum": rsum}
            if kind == "contact" and self.unnormalised:
                out["unnormalised"] = sum(f["raw"] for f in frames) / len(frames)
            if kind == "contact" and self.sectors:
                out["sector_pairs"] = sum(f["sc"] for f in frames)
                out["sector_s"] = sum(f["ss"] for f in frames)
                out["C_sector"] = out["sector_s"] / out["sector_pairs"]
        return out

    def groups(self, c: dict) -> dict:
        """The merged shells (labels per fine shell, :func:`shell_groups`) of curves ``c``."""
        m = {"shells": shell_groups(c["pairs"], self.min_pairs)}
        if "sector_pairs" in c:
            m["sectors"] = [shell_groups(row, self.min_pairs) for row in c["sector_pairs"]]
        return m

    def merged(self, c: dict, m: dict) -> dict:
        return merge_shells(self.edges, c["s"], c["pairs"], m["shells"], c.get("rsum"))

    def lengths(self, frames=None, groups: dict | None = None, kind: str = "contact") -> dict:
        """xi, xi_fit (and xi(theta), a_0, theta_0) of the pooled frames; ``groups`` fixes the
        merged shells (default: those of these frames)."""
        c = self.curves(frames, kind)
        return self._lengths(c, groups or self.groups(c))

    def _lengths(self, c: dict, m: dict, only_xi: bool = False) -> dict:
        ms = self.merged(c, m)
        res = correlation_length(ms["l"], ms["C"], lo=ms["lo"], hi=ms["hi"], min_pairs=self.min_pairs,
                                 fit=not only_xi)
        if "sectors" in m and not only_xi:
            theta = (np.arange(self.sectors) + 0.5) * np.pi / self.sectors
            xi_t = []
            for s, cnt, lab in zip(c["sector_s"], c["sector_pairs"], m["sectors"]):
                mt = merge_shells(self.edges, s, cnt, lab)
                r = correlation_length(mt["l"], mt["C"], lo=mt["lo"], hi=mt["hi"], fit=False)
                xi_t.append(r["xi"])
            xi_t = np.array(xi_t)
            res["xi_theta"] = xi_t
            res.update(fit_anisotropy(theta, xi_t))
            if not res["has_value"]:     # xi(theta)'s scale is xi: not determined with it
                res.update(a0=math.nan, theta0=math.nan)
        return res

    def pseudo_values(self, frames=None, only_xi: bool = False, kind: str = "contact") -> tuple[dict, dict]:
        """(whole-window lengths, per-frame jackknife pseudo-values n x - (n-1) x_(-i)).

        The pseudo-values of xi, xi_fit, a0, theta0, of the integral of C over the shells xi used
        (``int_C``), of each xi(theta) and of each fine shell's C form per-frame series whose mean
        is the estimate and whose reblocking gives its standard error with the frames' time
        correlation (the merged shells are those of the whole window in every leave-one-out).
        ``only_xi``: xi alone (the others NaN), for errors against run length; ``kind``
        "grain": of C_g.
        """
        frames = self.frames if frames is None else frames
        n = len(frames)
        c = self.curves(frames, kind)
        sectors = bool(self.sectors) and kind == "contact" and not only_xi
        if not sectors:
            c = {k: v for k, v in c.items() if not k.startswith("sector") and k != "C_sector"}
        m = self.groups(c)
        whole = self._lengths(c, m, only_xi=only_xi)
        keys = ["xi"] if only_xi else ["xi", "xi_fit"] + (["a0", "theta0"] if sectors else [])
        ks, kc, kr = ("s", "cnt", "r") if kind == "contact" else ("gs", "gc", "gr")
        S, N = np.array([f[ks] for f in frames]), np.array([f[kc] for f in frames])
        St, Nt = S.sum(0), N.sum(0)
        R = np.array([f[kr] for f in frames]) if c.get("rsum") is not None else None
        if sectors:
            SS, SC = np.array([f["ss"] for f in frames]), np.array([f["sc"] for f in frames])
            SSt, SCt = SS.sum(0), SC.sum(0)
        out = {k: np.full(n, math.nan) for k in ("xi", "xi_fit", "a0", "theta0", "int_C")}
        out["xi_theta"] = np.full((n, self.sectors), math.nan)
        ms = self.merged(c, m)
        use = np.isfinite(ms["C"]) & (ms["hi"] <= whole["l_upper"] + 1e-9 * self.dl) if whole["has_value"] \
            else np.zeros(len(ms["C"]), bool)
        width = ms["hi"] - ms["lo"]
        with np.errstate(invalid="ignore", divide="ignore"):
            out["C"] = n * c["C"] - (n - 1) * (St - S) / (Nt - N)
            if n < 2:
                return whole, out
            for i in range(n):
                ci = {"l": c["l"], "s": St - S[i], "pairs": Nt - N[i],
                      "rsum": None if R is None else c["rsum"] - R[i]}
                if sectors:
                    ci.update(sector_s=SSt - SS[i], sector_pairs=SCt - SC[i])
                li = self._lengths(ci, m, only_xi=only_xi)
                for k in keys:
                    v = li[k]
                    if k == "theta0" and math.isfinite(v) and math.isfinite(whole[k]):
                        v = whole[k] + (v - whole[k] + 0.5 * np.pi) % np.pi - 0.5 * np.pi   # period pi
                    out[k][i] = n * whole[k] - (n - 1) * v if math.isfinite(v) else math.nan
                if use.any():
                    Ci = merge_shells(self.edges, ci["s"], ci["pairs"], m["shells"], ci["rsum"])["C"]
                    out["int_C"][i] = n * whole["int_C"] - (n - 1) * float(np.sum(Ci[use] * width[use]))
                if sectors:
                    out["xi_theta"][i] = n * whole["xi_theta"] - (n - 1) * li["xi_theta"]
        return whole, out


def _standardised(x: np.ndarray) -> np.ndarray:
    """(x - mean) / std of one frame (zeros when it has no spread)."""
    var = x.var() if len(x) else 0.0
    return (x - x.mean()) / math.sqrt(var) if var > 0 else np.zeros_like(x)


@dataclass
class ForceHistogram:
    """P(F/<F>) accumulated frame by frame on fixed linear and logarithmic bins.

    Each frame's forces are normalised by that frame's mean. Peak: the highest linear bin lies at
    F/<F> > 0 (not the first bin) and stands above the first bin by more than 3 combined Poisson
    errors. Tail: P ~ exp(-x/x_tail) fitted (weighted by counts) for x in [1.5, 4]; its standard
    error from reblocking the per-frame jackknife pseudo-values (frames are correlated).
    """

    x_max: float = 5.0
    linear_bins: int = 40
    log_bins: int = 40
    log_min: float = 1e-3
    log_max: float = 100.0

    def __post_init__(self):
        self.lin_edges = np.linspace(0, self.x_max, self.linear_bins + 1)
        self.log_edges = np.logspace(math.log10(self.log_min), math.log10(self.log_max), self.log_bins + 1)
        self.lin = np.zeros(self.linear_bins)
        self.log = np.zeros(self.log_bins)
        self.n = 0
        self.frames: list = []      # (linear counts, contacts) per frame, for the tail's error

    def add(self, F: np.ndarray) -> None:
        counts = self.counts(F)
        if counts is not None:
            self.add_counts(*counts)

    def counts(self, F: np.ndarray) -> tuple | None:
        """One frame's (linear counts, log counts, contacts) of F/<F>, or None (no force)."""
        mag = np.asarray(F, dtype=float)
        if mag.ndim == 2:
            mag = np.linalg.norm(mag, axis=1)
        if len(mag) == 0 or mag.mean() <= 0:
            return None
        x = mag / mag.mean()
        return np.histogram(x, self.lin_edges)[0], np.histogram(x, self.log_edges)[0], len(x)

    def add_counts(self, lin: np.ndarray, log: np.ndarray, n: int) -> None:
        """Pool one frame's counts (:meth:`counts`, here or in the run: shearcell.insitu)."""
        self.lin += lin
        self.log += log
        self.n += n
        self.frames.append((lin, n))

    @property
    def settings(self) -> dict:
        return {k: getattr(self, k) for k in ("x_max", "linear_bins", "log_bins", "log_min", "log_max")}

    def _tail(self, counts, n) -> float:
        return _tail_of(self.lin_edges, counts, n)

    def result(self) -> dict:
        n, counts, edges = self.n, self.lin, self.lin_edges
        width = edges[1] - edges[0]
        density = counts / (n * width)
        err = np.sqrt(np.maximum(counts, 1)) / (n * width)
        k = int(np.argmax(counts))
        significant = k > 0 and (density[k] - density[0]) > 3 * math.hypot(err[k], err[0])
        peak = float(0.5 * (edges[k] + edges[k + 1])) if significant else None
        centres = 0.5 * (edges[1:] + edges[:-1])
        x_tail = self._tail(counts, n)
        tail = {"se": math.nan, "plateau": False, "note": "lower bound: fewer than 4 frames"}
        if len(self.frames) >= 4 and math.isfinite(x_tail):
            m = len(self.frames)
            ps = np.array([m * x_tail - (m - 1) * self._tail(counts - c, n - nk) for c, nk in self.frames])
            ok = np.isfinite(ps)
            if ok.sum() >= 4:
                plan = block_plan(ps[ok])
                tail = {"se": se_in_blocks(ps[ok], plan.n_blocks), "plateau": plan.plateau,
                        "note": plan.note}
        return {"peak": peak, "has_peak": peak is not None, "tail_decay": x_tail, "n": n,
                "tail_decay_se": tail["se"], "tail_decay_plateau": tail["plateau"],
                "tail_decay_note": tail["note"],
                "linear": {"x": centres, "P": density, "P_err": err},
                "log": {"x": np.sqrt(self.log_edges[1:] * self.log_edges[:-1]),
                        "P": self.log / (n * np.diff(self.log_edges))}}


def _tail_of(edges, counts, n) -> float:
    """x_tail of P ~ exp(-x/x_tail), counts-weighted line through log P for x in [1.5, 4]."""
    width = edges[1] - edges[0]
    centres = 0.5 * (edges[1:] + edges[:-1])
    tail = (centres >= 1.5) & (centres <= 4.0) & (counts > 0)
    if tail.sum() < 3 or n <= 0:
        return math.nan
    slope, _ = np.polyfit(centres[tail], np.log(counts[tail] / (n * width)), 1, w=np.sqrt(counts[tail]))
    return float(-1.0 / slope) if slope < 0 else math.inf


def force_distribution(F_over_mean: np.ndarray, **kw) -> dict:
    """P(F/<F>) of one set of magnitudes (see :class:`ForceHistogram`)."""
    h = ForceHistogram(**kw)
    h.add(F_over_mean)
    return h.result()


def _resolved(whole: dict, ps: dict) -> str | None:
    """None when int C dl over the shells xi used exceeds :data:`RESOLVED_SE` standard errors
    (reblocked jackknife pseudo-values), else the reason xi is not determined."""
    if not whole["has_value"]:
        return None
    x = ps["int_C"][np.isfinite(ps["int_C"])]
    if len(x) < 4:
        return f"C(l) not resolved from zero: {len(x)} frames give no error of int C dl"
    se = se_in_blocks(x, block_plan(x).n_blocks)
    if whole["int_C"] > RESOLVED_SE * se:
        return None
    return (f"C(l) not resolved from zero: int C dl over the {whole['shells_used']} shells before its first zero "
            f"is {whole['int_C']:.3g} +- {se:.2g} d (needs {RESOLVED_SE:g} standard errors): the forces are "
            "uncorrelated within the errors, so the first zero and xi would be set by noise and dl")


def _length_obs(whole: dict, ps: dict, keys, n: int) -> tuple[dict, object]:
    """Observables (value, se, reblocking facts, status) of the lengths ``keys`` from their
    pseudo-values; xi_fit is "not determined" when its error exceeds its value."""
    obs, plan = {}, None
    for key in keys:
        x = ps[key]
        ok = np.isfinite(x)
        se, nb, plateau, note = math.nan, int(ok.sum()), False, f"lower bound: {int(ok.sum())} frames"
        if ok.sum() >= 4:
            p = block_plan(x[ok])
            se, nb, plateau, note = se_in_blocks(x[ok], p.n_blocks), p.n_blocks, p.plateau, p.note
            if key == keys[0]:
                plan = p
        o = {"value": whole[key], "se": se, "n_blocks": nb, "plateau": plateau, "note": note,
             "unit": "d" if key not in ("a0", "theta0") else ("rad" if key == "theta0" else ""),
             "method": "reblocking of per-frame jackknife pseudo-values"}
        if not whole["has_value"]:
            o.update(value=math.nan, se=math.nan, plateau=False, status=NOT_DETERMINED,
                     reason=whole["reason"], note=f"not determined: {whole['reason']}")
        else:
            o["status"] = whole["status"]
            if whole["status"] != DETERMINED:
                o["reason"] = whole["reason"]
            if key.endswith("fit") and not (math.isfinite(o["value"]) and math.isfinite(se) and se <= abs(o["value"])):
                o.update(status=NOT_DETERMINED, reason=f"the exponential fit's error ({se:.2g} d) exceeds its value "
                         f"({o['value']:.3g} d)" if math.isfinite(o["value"]) else "C does not decay over the shells used")
        obs[key] = o
    if whole["has_value"] and not np.isfinite(ps[keys[0]]).all():
        obs[keys[0]]["note"] = (obs[keys[0]]["note"] + "; " if obs[keys[0]]["note"] else "") + \
            f"{int((~np.isfinite(ps[keys[0]])).sum())} leave-one-out values undefined"
    return obs, plan


def _status_text(whole: dict) -> str:
    return whole["status"] if whole["status"] == DETERMINED else f"{whole['status']}: {whole['reason']}"


def _shell_columns(corr: ForceCorrelation, kind: str, ps: dict, nb: int) -> dict:
    c = corr.curves(kind=kind)
    m = corr.groups(c)
    ms = corr.merged(c, m)
    return {"l": c["l"], "C": c["C"], "pairs": c["pairs"],
            "C_se": np.array([se_in_blocks(col, nb) for col in ps["C"].T]), "shell": m["shells"]}, \
        {"l": ms["l"], "C": ms["C"], "pairs": ms["pairs"], "lo": ms["lo"], "hi": ms["hi"]}


def correlation_results(corr: ForceCorrelation) -> tuple[dict, dict, dict]:
    """(observables, settings and range, curves) of an accumulated :class:`ForceCorrelation`.

    xi, xi_fit (and a_0, theta_0) of the contact-point C(l), and xi_g of the grain-centred C_g(l)
    when the frames hold its sums, in units of d, with standard errors from Flyvbjerg-Petersen
    reblocking of their per-frame jackknife pseudo-values, the plateau verdict carried ("lower
    bound: ..." when there is none), and each a status: "determined", "depends on l_max" (C has
    no zero below l_max) or "not determined" (with the reason; also when the integral of C over
    the shells used is within :data:`RESOLVED_SE` standard errors of zero). C(l) per fine shell
    with errors from blocks of the same length, and the merged shells xi integrates over.
    """
    n = len(corr.frames)
    kinds = ["contact"] + (["grain"] if all("gs" in f for f in corr.frames) else [])
    obs, info, curves = {}, {}, {}
    for kind in kinds:
        whole, ps = corr.pseudo_values(kind=kind)
        resolved = _resolved(whole, ps)
        if resolved is not None:
            whole.update(status=NOT_DETERMINED, determined=False, has_value=False, reason=resolved,
                         xi=math.nan, xi_fit=math.nan)
        if kind == "contact":
            keys = ("xi", "xi_fit") + (("a0", "theta0") if corr.sectors else ())
            o, plan = _length_obs(whole, ps, keys, n)
            obs.update(o)
        else:
            g = {"xi_g": whole["xi"], "xi_g_fit": whole["xi_fit"]}
            o, plan = _length_obs({**whole, **g}, {**ps, "xi_g": ps["xi"], "xi_g_fit": ps["xi_fit"]},
                                  ("xi_g", "xi_g_fit"), n)
            obs.update(o)
        nb = plan.n_blocks if plan else min(10, n)
        part = {"shells_used": whole["shells_used"], "integrated_to": whole["l_upper"],
                "range_end": whole["integrated_to"], "first_zero": whole["first_zero"],
                "status": _status_text(whole)}
        cols, merged = _shell_columns(corr, kind, ps, nb)
        if kind == "contact":
            info.update({"l_max": corr.l_max, "dl": corr.dl, "unit": "d", "d": corr.d, "sectors": corr.sectors,
                         "force": corr.force, "min_pairs": corr.min_pairs, **part,
                         "xi_status": part["status"], "min_shells": MIN_SHELLS,
                         "shell_rule": (f"fine shells of {corr.dl:g} d merged outwards until each holds at least "
                                        f"{corr.min_pairs} ordered pairs (n_min), entering at their pair-weighted "
                                        "mean l: no pair is left out"),
                         "normalisation": "mean removed, divided by var(F) of each frame"})
            if whole["status"] == DEPENDS:
                info["warning"] = "C has no zero below l_max: xi is integrated to l_max and depends on it"
            if corr.unnormalised:
                cols["unnormalised"] = corr.curves()["unnormalised"]
            curves["correlation"] = cols
            curves["correlation_shells"] = merged
            if corr.sectors:
                theta = (np.arange(corr.sectors) + 0.5) * np.pi / corr.sectors
                curves["xi_theta"] = {"theta": theta, "xi": whole["xi_theta"],
                                      "xi_se": np.array([se_in_blocks(col, nb) for col in ps["xi_theta"].T])}
        else:
            info["grain_centred"] = {**part, "definition": "each grain with a contact carries the sum of its "
                                     "contact force magnitudes at its centre (docs/physics.md, C_g)"}
            curves["grain_correlation"] = cols
    return obs, info, curves
