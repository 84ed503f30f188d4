"""Statistics: means with standard errors that respect time correlation.

``block_mean`` splits a series (ordered in strain) into ``n_blocks`` contiguous blocks and returns
the mean and the standard error of the block means (ddof = 1). Blocks must be longer than the
correlation time for the error to be honest; a later issue chooses the block length automatically.
"""
from __future__ import annotations

import math

import numpy as np


def block_mean(x, n_blocks: int = 10) -> tuple[float, float, int]:
    """(mean, standard error, number of blocks used) of a series; the error is NaN below 2 blocks."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n == 0:
        return math.nan, math.nan, 0
    nb = min(n_blocks, n)
    if nb < 2:
        return float(x.mean()), math.nan, nb
    size = n // nb
    blocks = x[: nb * size].reshape(nb, size).mean(axis=1)
    return float(x.mean()), float(blocks.std(ddof=1) / math.sqrt(nb)), nb
