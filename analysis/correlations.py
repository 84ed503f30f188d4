"""Force correlations and distributions (Lois, Lemaitre & Carlson; PHYSICS.md).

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
cell (shifts of the triclinic box vectors, any tilt); a C cell list with cells of side l_max then
bins every pair (cost linear in the number of contacts at fixed l_max, exact). Without the C
kernel, scipy's dual-tree ``count_neighbors`` gives the same sums.
"""
from __future__ import annotations

import dataclasses
import itertools
import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial import cKDTree

from .box import Box
from .stats import block_plan, se_in_blocks

try:  # the C cell-list kernel; the k-d tree path below gives the same sums without it
    from ._native import pair_bins as _pair_bins
except ImportError:  # pragma: no cover
    _pair_bins = None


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
    for shift in itertools.product(*ranges):
        if not any(shift):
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


def pair_sums(points: np.ndarray, w: np.ndarray, box: Box, edges: np.ndarray):
    """(weighted sum of w_a w_b, pair count) per distance bin over ordered pairs a != b.

    Exact for edges[-1] <= half the smallest box height (each pair has one image in range).
    Ordered pairs: every unordered pair is counted twice.
    """
    l_max = edges[-1]
    if l_max > max_range(box) * (1 + 1e-12):
        raise ValueError(f"l_max = {l_max:g} exceeds half the smallest box height ({max_range(box):g})")
    pos, src = padded_images(points, box, l_max)
    dl = edges[1] - edges[0]
    if _pair_bins is not None and np.allclose(edges, dl * np.arange(len(edges)), rtol=0, atol=1e-12 * l_max):
        nb = len(edges) - 1
        s, cnt = np.zeros(nb), np.zeros(nb)
        _pair_bins(np.ascontiguousarray(pos, dtype=float), len(points), box.dimension,
                   np.ascontiguousarray(w[src], dtype=float), float(dl), nb, 1, s, cnt)
        return s, cnt
    return _pair_sums_tree(points, w, pos, src, edges)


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
                chunk: int = 4096):
    """Like :func:`pair_sums` but binned also by pair direction theta in [0, pi): arrays (sectors, bins)."""
    l_max = edges[-1]
    pos, src = padded_images(points, box, l_max)
    nb = len(edges) - 1
    dl = edges[1] - edges[0]
    if _pair_bins is not None and np.allclose(edges, dl * np.arange(len(edges)), rtol=0, atol=1e-12 * l_max):
        s, cnt = np.zeros(sectors * nb), np.zeros(sectors * nb)
        _pair_bins(np.ascontiguousarray(pos, dtype=float), len(points), box.dimension,
                   np.ascontiguousarray(w[src], dtype=float), float(dl), nb, sectors, s, cnt)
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
                  spacing: float | None = None):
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
    return (np.bincount(k[ok], weights=auto_w[ok], minlength=nb)[:nb],
            np.bincount(k[ok], weights=auto_n[ok], minlength=nb)[:nb])


#: ordered pairs a shell needs to enter xi: for uncorrelated unit weights the shell mean of
#: w_a w_b over m ordered (m/2 distinct) pairs has standard error sqrt(2/m), 0.05 at 800.
MIN_PAIRS = 800

#: shells that must enter xi (before C's first zero) for xi to be determined. With k shells the
#: midpoint rule places xi between shell centres, so a C(l) resolved by few shells gives an xi set
#: by the shell width dl: for a C falling linearly to zero over k shells it is off the continuous
#: value by 50 %, 12 % and 6 % at k = 1, 2, 3 (one shell: xi is that shell's centre, whatever C).
MIN_SHELLS = 3

#: xi is determined only where C(l) is resolved from zero: the integral of C over the shells used
#: must exceed RESOLVED_SE standard errors (its per-frame jackknife pseudo-values, reblocked). Of
#: forces uncorrelated within the errors, the first zero of C is where the noise first dips below
#: zero, and the integral would return a number set by the noise and dl.
RESOLVED_SE = 3.0


def correlation_length(l: np.ndarray, C: np.ndarray, pairs: np.ndarray | None = None,
                       min_pairs: int = MIN_PAIRS, usable: np.ndarray | None = None, fit: bool = True,
                       min_shells: int = MIN_SHELLS) -> dict:
    """xi = int_0 l C dl / int_0 C dl over the shells (centres l, equal widths) before the first
    zero of C, or up to the last shell (l_max) when C has no zero inside; midpoint rule.
    xi_fit from a weighted straight line through log C over the same shells.

    A shell enters when it holds at least ``min_pairs`` ordered pairs (an absolute rule, the same
    whatever l_max: :data:`MIN_PAIRS` gives C to about 0.05); shells below it (the nearly empty
    ones under the closest approach of two contact points) contribute nothing. ``usable`` (a
    mask) overrides the rule, so that resamplings of the same frames use the same shells;
    ``fit`` False skips xi_fit (NaN).

    xi is *not determined* (``determined`` False, xi and xi_fit NaN, ``reason`` says why) when
    no shell has enough pairs, when C is not positive in the nearest shell that has, when fewer
    than ``min_shells`` (:data:`MIN_SHELLS`) shells enter before C's first zero, or when the
    centroid of C lies within one shell width of the first shell used (C concentrated in one
    shell, noise after it): the shells then do not resolve C(l), and the integral would return a
    number set by dl.

    Returns xi, xi_fit, l_upper (where the integral stops), first_zero (None without a zero),
    ``integrated_to`` ("first zero" or "l_max": then xi depends on l_max), shells_used,
    determined and reason (None when determined).
    """
    l, C = np.asarray(l, float), np.asarray(C, float)
    dl = l[1] - l[0] if len(l) > 1 else 1.0
    if usable is None:
        usable = np.ones(len(l), bool) if pairs is None else np.asarray(pairs, float) >= min_pairs
    usable = usable & np.isfinite(C)
    idx = np.nonzero(usable)[0]
    rule = f"at least {min_pairs} ordered pairs" if pairs is not None else "pairs enough (the given mask)"

    def undetermined(reason, used=0, first_zero=None, upper=math.nan):
        return {"xi": math.nan, "xi_fit": math.nan, "l_upper": upper, "first_zero": first_zero,
                "integrated_to": None if first_zero is None and not used else
                ("first zero" if first_zero is not None else "l_max"),
                "shells_used": int(used), "determined": False, "reason": reason}

    if len(idx) == 0:
        most = f" (the fullest holds {int(np.max(pairs))})" if pairs is not None and len(pairs) else ""
        return undetermined(f"too few pairs: no shell has {rule}{most}")
    if C[idx[0]] <= 0:
        return undetermined(f"C is not positive in the nearest shell with {rule} (l = {l[idx[0]]:.3g})")
    neg = idx[C[idx] <= 0]
    first_zero = None
    if len(neg):
        k = neg[0]
        prev = idx[idx < k][-1]
        first_zero = float(l[prev] + (l[k] - l[prev]) * C[prev] / (C[prev] - C[k]))
        use = idx[idx < k]
    else:
        use = idx
    upper = float(l[use[-1]] + 0.5 * dl)
    if len(use) < min_shells:
        before = f"before C's first zero at l = {first_zero:.3g}" if first_zero is not None else "within l_max"
        nearer = ""
        short = np.asarray(pairs, float)[: use[0]] if pairs is not None else np.zeros(0)
        if short.sum() > 0:
            nearer = f"; the {use[0]} nearer shells hold {int(short.sum())} pairs together"
        return undetermined(f"too few qualifying shells: {len(use)} shell(s) with {rule} {before} "
                            f"(xi needs {min_shells}; with fewer it is set by the shell width "
                            f"dl = {dl:.3g}, not by C){nearer}", len(use), first_zero, upper)
    xi = float(np.sum(l[use] * C[use]) / np.sum(C[use]))
    start = float(l[use[0]] - 0.5 * dl)
    if xi - start < dl:
        return undetermined(f"C(l) is not resolved by the shells: its weight lies within one shell width "
                            f"dl = {dl:.3g} of the first shell used (l from {start:.3g}; centroid {xi:.3g}), "
                            "so xi would be set by dl", len(use), first_zero, upper)
    xi_fit = math.nan
    if fit and len(use) >= 2:
        slope, _ = np.polyfit(l[use], np.log(C[use]), 1, w=np.sqrt(C[use]))
        xi_fit = float(-1.0 / slope) if slope < 0 else math.inf
    return {"xi": xi, "xi_fit": xi_fit, "l_upper": upper, "first_zero": first_zero,
            "integrated_to": "first zero" if first_zero is not None else "l_max", "shells_used": int(len(use)),
            "determined": True, "reason": None}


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


@dataclass
class ForceCorrelation:
    """Frame-by-frame accumulation of C(l) (and optionally of its angular sectors)."""

    l_max: float = 10.0
    dl: float = 0.25
    sectors: int = 0
    force: str = "normal"          # "normal" or "total"
    unnormalised: bool = False     # also accumulate the talk's sum of F_a F_b per shell
    mode: str = "exact"            # "exact" (cell list) or "fft" (grid estimate, long ranges)
    min_pairs: int = MIN_PAIRS     # ordered pairs a shell needs to enter xi (absolute rule)
    frames: list = field(default_factory=list)

    @property
    def edges(self) -> np.ndarray:
        return np.arange(0.0, self.l_max + 0.5 * self.dl, self.dl)

    def frame(self, points: np.ndarray, F: np.ndarray, box: Box) -> None:
        """Accumulate one frame: contact points (n, D) and force vectors (n, D)."""
        mag = np.linalg.norm(F, axis=1)
        var = mag.var()
        w = (mag - mag.mean()) / math.sqrt(var) if var > 0 else np.zeros_like(mag)
        sums = pair_sums_fft if self.mode == "fft" else pair_sums
        s, cnt = sums(points, w, box, self.edges)
        rec = {"s": s, "cnt": cnt, "V": box.volume}
        if self.unnormalised:
            rec["raw"], _ = sums(points, mag, box, self.edges)
        if self.sectors:
            rec["ss"], rec["sc"] = sector_sums(points, w, box, self.edges, self.sectors)
        self.frames.append(rec)

    def curves(self, frames=None) -> dict:
        frames = self.frames if frames is None else frames
        s = sum(f["s"] for f in frames)
        cnt = sum(f["cnt"] for f in frames)
        with np.errstate(invalid="ignore", divide="ignore"):
            out = {"l": 0.5 * (self.edges[1:] + self.edges[:-1]), "C": s / cnt, "pairs": cnt}
            if self.unnormalised:
                out["unnormalised"] = sum(f["raw"] for f in frames) / len(frames)
            if self.sectors:
                out["sector_pairs"] = sum(f["sc"] for f in frames)
                out["C_sector"] = sum(f["ss"] for f in frames) / out["sector_pairs"]
        return out

    def masks(self, c: dict) -> dict:
        """Shells (and sector shells) with at least ``min_pairs`` ordered pairs in curves ``c``."""
        m = {"shells": c["pairs"] >= self.min_pairs}
        if self.sectors:
            m["sectors"] = c["sector_pairs"] >= self.min_pairs
        return m

    def lengths(self, frames=None, masks: dict | None = None) -> dict:
        """xi, xi_fit (and xi(theta), a_0, theta_0) of the pooled frames; ``masks`` fixes the
        shells (default: those of these frames with at least ``min_pairs`` pairs)."""
        c = self.curves(frames)
        return self._lengths(c, masks or self.masks(c))

    def _lengths(self, c: dict, m: dict, only_xi: bool = False) -> dict:
        res = correlation_length(c["l"], c["C"], pairs=c.get("pairs"), min_pairs=self.min_pairs,
                                 usable=m["shells"], fit=not only_xi)
        if self.sectors and not only_xi:
            theta = (np.arange(self.sectors) + 0.5) * np.pi / self.sectors
            xi_t = np.array([correlation_length(c["l"], row, usable=mk, fit=False)["xi"]
                             for row, mk in zip(c["C_sector"], m["sectors"])])
            res["xi_theta"] = xi_t
            res.update(fit_anisotropy(theta, xi_t))
            if not res["determined"]:     # xi(theta)'s scale is xi: not determined with it
                res.update(a0=math.nan, theta0=math.nan)
        return res

    def pseudo_values(self, frames=None, only_xi: bool = False) -> tuple[dict, dict]:
        """(whole-window lengths, per-frame jackknife pseudo-values n x - (n-1) x_(-i)).

        The pseudo-values of xi, xi_fit, a0, theta0 (and of each xi(theta) and each shell's C)
        form per-frame series whose mean is the estimate and whose reblocking gives its standard
        error with the frames' time correlation (the shells are those of the whole window in
        every leave-one-out). ``only_xi``: xi alone (the others NaN), for errors against run length.
        """
        frames = self.frames if frames is None else frames
        n = len(frames)
        c = self.curves(frames)
        m = self.masks(c)
        whole = self._lengths(c, m, only_xi=only_xi)
        keys = ["xi"] if only_xi else ["xi", "xi_fit"] + (["a0", "theta0"] if self.sectors else [])
        S, N = np.array([f["s"] for f in frames]), np.array([f["cnt"] for f in frames])
        St, Nt = S.sum(0), N.sum(0)
        sectors = self.sectors and not only_xi
        if sectors:
            SS, SC = np.array([f["ss"] for f in frames]), np.array([f["sc"] for f in frames])
            SSt, SCt = SS.sum(0), SC.sum(0)
        out = {k: np.full(n, math.nan) for k in ("xi", "xi_fit", "a0", "theta0")}
        out["xi_theta"] = np.full((n, self.sectors), math.nan)
        with np.errstate(invalid="ignore", divide="ignore"):
            out["C"] = n * c["C"] - (n - 1) * (St - S) / (Nt - N)
            if n < 2:
                return whole, out
            for i in range(n):
                ci = {"l": c["l"], "C": (St - S[i]) / (Nt - N[i])}
                if sectors:
                    ci["C_sector"] = (SSt - SS[i]) / (SCt - SC[i])
                li = self._lengths(ci, m, only_xi=only_xi)
                for k in keys:
                    v = li[k]
                    if k == "theta0" and math.isfinite(v) and math.isfinite(whole[k]):
                        v = whole[k] + (v - whole[k] + 0.5 * np.pi) % np.pi - 0.5 * np.pi   # period pi
                    out[k][i] = n * whole[k] - (n - 1) * v if math.isfinite(v) else math.nan
                if sectors:
                    out["xi_theta"][i] = n * whole["xi_theta"] - (n - 1) * li["xi_theta"]
        return whole, out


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


def _resolved(corr: ForceCorrelation, whole: dict, ps: dict) -> str | None:
    """None when int C dl over the shells xi used exceeds :data:`RESOLVED_SE` standard errors,
    else the reason xi is not determined (C not resolved from zero)."""
    if not whole["determined"]:
        return None
    c = corr.curves()
    use = corr.masks(c)["shells"] & np.isfinite(c["C"]) & (c["l"] < whole["l_upper"])
    integral = float(np.sum(c["C"][use]) * corr.dl)
    x = ps["C"][:, use].sum(1) * corr.dl
    x = x[np.isfinite(x)]
    if len(x) < 4:
        return f"C(l) not resolved from zero: {len(x)} frames give no error of int C dl"
    se = se_in_blocks(x, block_plan(x).n_blocks)
    if integral > RESOLVED_SE * se:
        return None
    return (f"C(l) not resolved from zero: int C dl over the {int(use.sum())} shells before its first zero "
            f"is {integral:.3g} +- {se:.2g} (needs {RESOLVED_SE:g} standard errors): the forces are "
            "uncorrelated within the errors, so the first zero and xi would be set by noise and dl")


def correlation_results(corr: ForceCorrelation) -> tuple[dict, dict, dict]:
    """(observables, settings and range, curves) of an accumulated :class:`ForceCorrelation`.

    xi, xi_fit (and a_0, theta_0) with standard errors from Flyvbjerg-Petersen reblocking of
    their per-frame jackknife pseudo-values (:meth:`ForceCorrelation.pseudo_values`), the
    plateau verdict carried ("lower bound: ..." when there is none); C(l) and xi(theta) with
    errors from blocks of the same length.
    """
    whole, ps = corr.pseudo_values()
    n = len(corr.frames)
    resolved = _resolved(corr, whole, ps)
    if whole["determined"] and resolved is not None:
        whole.update(determined=False, reason=resolved, xi=math.nan, xi_fit=math.nan)
    obs = {}
    plan = None
    for key in ("xi", "xi_fit") + (("a0", "theta0") if corr.sectors else ()):
        x = ps[key]
        ok = np.isfinite(x)
        se, nb, plateau, note = math.nan, int(ok.sum()), False, f"lower bound: {int(ok.sum())} frames"
        if ok.sum() >= 4:
            p = block_plan(x[ok])
            se, nb, plateau, note = se_in_blocks(x[ok], p.n_blocks), p.n_blocks, p.plateau, p.note
            if key == "xi":
                plan = p
        obs[key] = {"value": whole[key], "se": se, "n_blocks": nb, "plateau": plateau, "note": note,
                    "method": "reblocking of per-frame jackknife pseudo-values"}
        if not whole["determined"]:
            obs[key].update(value=math.nan, se=math.nan, plateau=False, status="not determined",
                            reason=whole["reason"], note=f"not determined: {whole['reason']}")
        else:
            obs[key]["status"] = "determined"
    if whole["determined"] and not np.isfinite(ps["xi"]).all() and math.isfinite(whole["xi"]):
        obs["xi"]["note"] = (obs["xi"]["note"] + "; " if obs["xi"]["note"] else "") + \
            f"{int((~np.isfinite(ps['xi'])).sum())} leave-one-out values undefined"
    nb = plan.n_blocks if plan else min(10, n)
    info = {"l_max": corr.l_max, "dl": corr.dl, "sectors": corr.sectors, "force": corr.force,
            "min_pairs": corr.min_pairs, "shells_used": whole["shells_used"],
            "integrated_to": whole["l_upper"], "range_end": whole["integrated_to"],
            "first_zero": whole["first_zero"],
            "xi_status": "determined" if whole["determined"] else f"not determined: {whole['reason']}",
            "min_shells": MIN_SHELLS,
            "shell_rule": f"a shell enters xi with at least {corr.min_pairs} ordered pairs (absolute)",
            "normalisation": "mean removed, divided by var(F) of each frame"}
    if whole["determined"] and whole["integrated_to"] == "l_max":
        info["warning"] = "C has no zero below l_max: xi is integrated to l_max and depends on it"
    c = corr.curves()
    cols = {"l": c["l"], "C": c["C"], "pairs": c["pairs"],
            "C_se": np.array([se_in_blocks(col, nb) for col in ps["C"].T]),
            "used": corr.masks(c)["shells"]}
    if corr.unnormalised:
        cols["unnormalised"] = c["unnormalised"]
    curves = {"correlation": cols}
    if corr.sectors:
        theta = (np.arange(corr.sectors) + 0.5) * np.pi / corr.sectors
        curves["xi_theta"] = {"theta": theta, "xi": whole["xi_theta"],
                              "xi_se": np.array([se_in_blocks(col, nb) for col in ps["xi_theta"].T])}
    return obs, info, curves
