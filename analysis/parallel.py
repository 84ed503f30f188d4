"""The thread count of the C kernels (dump parsing, pair binning): a setting of speed only.

Both kernels cut their work into pieces fixed by the data, not by the thread count, and combine
them in a fixed order: the parsed values and the pair sums are the same, bit for bit, for any
count.
"""
from __future__ import annotations

import os

#: threads of the C kernels (None: $SHEARCELL_THREADS, else the CPUs this process may run on)
THREADS: int | None = None


def threads() -> int:
    """:data:`THREADS`, else $SHEARCELL_THREADS, else the CPUs this process may use (at least 1)."""
    if THREADS is not None:
        return max(1, int(THREADS))
    env = os.environ.get("SHEARCELL_THREADS")
    if env:
        return max(1, int(env))
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1
