"""Statistics: standard errors that respect time correlation, steady-state detection, bootstrap.

- :func:`blocking` — Flyvbjerg-Petersen reblocking: the series is repeatedly halved by averaging
  neighbouring pairs; the standard error at each level is sqrt(var/(n-1)). The optimal level is
  the smallest block size B with B^3 > 2 n (SE_k/SE_0)^4 (Lee, Kent, Needs and Rios' criterion,
  as in pyblock), which lies on the plateau once blocks outlast the correlation time. The
  effective number of independent samples is n_eff = var / SE^2.
- :func:`block_mean` — mean and standard error with that automatic block length.
- :func:`transient_end` — MSER (marginal standard error rule): the truncation d (at most half the
  series) minimising var(x[d:]) / (n - d); the steady window starts after it.
- :func:`drift` — the slope of a straight line through the retained window and the change it
  implies over the window, compared with that change's standard error (sqrt(12) times the
  blocked standard error of the mean).
- :func:`block_bootstrap` — errors of derived quantities by resampling contiguous blocks.
- :func:`block_plan` — blocks for pooled statistics, with the reblocking's plateau verdict
  ("lower bound: no plateau in n blocks").
- :func:`integrated_time` — the integrated autocorrelation time (Sokal's window), which
  predicts a standard error sigma(T) = sqrt(2 tau var / n_T) for any run length.
- :func:`se_at_block_size` — the error of a prefix with the full window's block length, and its
  error.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass
class Blocking:
    mean: float
    se: float
    block_size: int        # samples per block at the chosen level
    n_blocks: int
    n_eff: float           # effective number of independent samples
    plateau: bool          # False: no level satisfied the criterion (the error is a lower bound)
    levels: list           # (block size, n blocks, SE, error of SE) per level


def blocking(x) -> Blocking:
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 2:
        return Blocking(float(x.mean()) if n else math.nan, math.nan, 1, n, float(n), False, [])
    mean = float(x.mean())
    levels = []
    y = x.copy()
    B = 1
    while len(y) >= 2:
        m = len(y)
        se = float(np.sqrt(y.var(ddof=1) / m))
        levels.append((B, m, se, se / math.sqrt(2 * (m - 1))))
        if m < 4:
            break
        y = 0.5 * (y[: m // 2 * 2: 2] + y[1: m // 2 * 2: 2])
        B *= 2
    se0 = levels[0][2]
    chosen = None
    for B_k, m_k, se_k, _ in levels:
        if se0 == 0:
            chosen = levels[0]
            break
        if B_k ** 3 > 2 * n * (se_k / se0) ** 4:
            chosen = (B_k, m_k, se_k, _)
            break
    plateau = chosen is not None
    if chosen is None:  # correlation time comparable to the series: take the last reliable level
        usable = [lv for lv in levels if lv[1] >= 4] or levels
        chosen = max(usable, key=lambda lv: lv[2])
    B_k, m_k, se_k, _ = chosen
    var = float(x.var(ddof=1))
    n_eff = var / se_k ** 2 if se_k > 0 else float(n)
    return Blocking(mean, se_k, B_k, m_k, min(n_eff, float(n)), plateau, levels)


def block_mean(x, n_blocks: int | None = None) -> tuple[float, float, int]:
    """(mean, standard error, number of blocks): automatic (reblocking) unless n_blocks is given."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, 0
    if n_blocks is None:
        b = blocking(x)
        return b.mean, b.se, b.n_blocks
    nb = min(n_blocks, n)
    if nb < 2:
        return float(x.mean()), math.nan, nb
    size = n // nb
    blocks = x[: nb * size].reshape(nb, size).mean(axis=1)
    return float(x.mean()), float(blocks.std(ddof=1) / math.sqrt(nb)), nb


@dataclass
class BlockPlan:
    """How many equal blocks a series' pooled statistics use, and whether that error is trusted."""
    n_blocks: int
    block_size: int        # samples per block (n // n_blocks)
    plateau: bool          # False: the error from these blocks is a lower bound
    note: str              # "" or "lower bound: no plateau in <n> blocks" (and why)


def block_plan(x, minimum: int = 4, maximum: int = 64) -> BlockPlan:
    """Blocks for pooled statistics of a series: n / (the reblocking's optimal block size).

    When reblocking finds no plateau, or its blocks are so long that fewer than ``minimum``
    remain (then ``minimum`` shorter blocks are used), the blocks may not outlast the correlation
    time and the standard error is a lower bound: ``plateau`` is False and ``note`` says so.
    """
    xs = np.asarray(x, dtype=float)
    n = int(np.isfinite(xs).sum())
    if n < 2:
        return BlockPlan(n, 1, False, f"lower bound: {n} samples")
    b = blocking(xs)
    nb = n // max(b.block_size, 1)
    plateau, why = b.plateau, "" if b.plateau else " (no level met the criterion)"
    if nb < minimum:
        nb, plateau = min(minimum, n), False
        why = f" (blocks shortened below the {b.block_size} samples reblocking asks for)"
    nb = int(min(nb, maximum, n))
    note = "" if plateau else f"lower bound: no plateau in {nb} blocks{why}"
    return BlockPlan(nb, n // nb, plateau, note)


def se_at_block_size(x, block_size: int) -> tuple[float, float, int]:
    """(standard error of the mean, its error, n_blocks) from blocks of ``block_size`` consecutive
    samples (a trailing partial block dropped); the error of the error is SE / sqrt(2 (n_b - 1))."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    B = max(int(block_size), 1)
    nb = len(x) // B
    if nb < 2:
        return math.nan, math.nan, nb
    m = x[: nb * B].reshape(nb, B).mean(axis=1)
    se = float(m.std(ddof=1) / math.sqrt(nb))
    return se, se / math.sqrt(2 * (nb - 1)), nb


def se_in_blocks(x, n_blocks: int) -> float:
    """Standard error of the mean from ``n_blocks`` equal blocks of consecutive samples (the
    block edges of :func:`summary.block_values`)."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    nb = min(int(n_blocks), len(x))
    if nb < 2:
        return math.nan
    edges = np.linspace(0, len(x), nb + 1).round().astype(int)
    m = np.array([x[a:b].mean() for a, b in zip(edges[:-1], edges[1:]) if b > a])
    return float(m.std(ddof=1) / math.sqrt(len(m)))


@dataclass
class IntegratedTime:
    """Integrated autocorrelation time of a series, in samples (Sokal's automatic window)."""
    tau: float             # tau_int = 1/2 + sum_{t=1}^{W} rho(t); white noise: 1/2 (the floor)
    tau_se: float          # sqrt(2 (2W + 1) / n) tau (Sokal / Madras-Sokal)
    var: float             # variance of the samples
    n: int
    window: int
    converged: bool        # False: no window W >= c tau_int(W) within n / 4 (tau is a lower bound)

    def se(self, n_samples) -> np.ndarray:
        """Predicted standard error of the mean of ``n_samples`` consecutive samples:
        sqrt(2 tau var / n), the sigma(T) ~ T^(-1/2) law."""
        return np.sqrt(2 * self.tau * self.var / np.asarray(n_samples, dtype=float))

    def se_band(self, n_samples) -> np.ndarray:
        """Uncertainty of :meth:`se` from that of tau (relative tau_se / (2 tau))."""
        return self.se(n_samples) * 0.5 * self.tau_se / self.tau


def integrated_time(x, c: float = 5.0) -> IntegratedTime:
    """tau_int of a series with Sokal's self-consistent window (the smallest W >= c tau_int(W))."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 4:
        return IntegratedTime(math.nan, math.nan, math.nan, n, 0, False)
    y = x - x.mean()
    var = float(y.var())
    if var == 0:
        return IntegratedTime(0.5, 0.0, 0.0, n, 0, True)
    f = np.fft.rfft(y, 2 * n)
    acf = np.fft.irfft(f * np.conj(f))[:n] / (var * n)      # rho(t), biased estimator
    tau_w = 0.5 + np.cumsum(acf[1:])                          # tau_int(W) for W = 1 .. n-1
    W = np.arange(1, n)
    ok = np.nonzero(W >= c * tau_w)[0]
    converged = bool(len(ok)) and W[ok[0]] <= n // 4
    w = int(W[ok[0]]) if len(ok) else n // 4
    w = max(min(w, n - 1), 1)
    rel = math.sqrt(2 * (2 * w + 1) / n)
    # below 1/2 (anticorrelation, or noise in a short series) the prediction would beat white
    # noise: take white noise, the safe side
    tau = max(float(tau_w[w - 1]), 0.5)
    return IntegratedTime(tau, tau * rel, var, n, w, converged)


def transient_end(x) -> int:
    """MSER truncation index: samples before it belong to the transient."""
    x = np.asarray(x, dtype=float)
    n = len(x)
    if n < 8:
        return 0
    # cumulative sums from the end give var(x[d:]) for all d in O(n)
    rev = x[::-1]
    c1 = np.cumsum(rev)[::-1]
    c2 = np.cumsum(rev * rev)[::-1]
    m = np.arange(n, 0, -1, dtype=float)
    var = c2 / m - (c1 / m) ** 2
    score = var / m
    half = n // 2
    return int(np.argmin(score[: half + 1]))


@dataclass
class Drift:
    slope: float           # per unit of the abscissa
    change: float          # slope * window length
    se_mean: float
    drifting: bool


def drift(t, x, sigmas: float = 4.0, relative: float = 0.02) -> Drift:
    """A straight line through (t, x): drifting when its change over the window exceeds both
    ``sigmas`` standard errors of that change and ``relative`` of |mean|.

    For evenly spread samples the change L * slope has sqrt(12) times the standard error of the
    mean; that error is the blocked one of the residuals about the line, so it carries the time
    correlation of the noise and not the trend.
    """
    t, x = np.asarray(t, float), np.asarray(x, float)
    ok = np.isfinite(t) & np.isfinite(x)
    t, x = t[ok], x[ok]
    if len(x) < 8:
        return Drift(math.nan, math.nan, math.nan, False)
    slope, icpt = np.polyfit(t, x, 1)
    slope = float(slope)
    change = slope * float(t[-1] - t[0])
    se = blocking(x - (icpt + slope * t)).se   # the residuals' correlated noise, not the trend
    drifting = abs(change) > sigmas * math.sqrt(12.0) * se and abs(change) > relative * abs(float(np.mean(x)))
    return Drift(slope, change, se, bool(drifting))


def block_bootstrap(n: int, statistic, n_blocks: int, samples: int = 200, seed: int = 0) -> float:
    """Standard deviation of ``statistic(indices)`` over resamplings of ``n_blocks`` contiguous
    blocks of range(n) with replacement (the bootstrap standard error)."""
    rng = np.random.default_rng(seed)
    edges = np.linspace(0, n, n_blocks + 1).round().astype(int)
    blocks = [np.arange(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]
    vals = []
    for _ in range(samples):
        pick = rng.integers(0, len(blocks), len(blocks))
        vals.append(statistic(np.concatenate([blocks[k] for k in pick])))
    vals = np.asarray(vals, dtype=float)
    vals = vals[np.isfinite(vals)]
    return float(vals.std(ddof=1)) if len(vals) > 1 else math.nan
