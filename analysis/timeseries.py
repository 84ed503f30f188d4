"""The run's time series (``timeseries.txt``, written by the deck's ``fix print``).

Columns (stresses from LAMMPS's pressure on the flow-corrected temperature, compression
positive): step time strain xy lx ly Pxx Pyy Pxy P tau mu phi T overlap_max, with
tau = -P_xy (= sigma_yx, docs/physics.md) and P = (P_xx + P_yy)/2. ``strain`` is the nominal strain
gamma_dot * time since the start of shear; the true shear rate is measured here from the tilt.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ShearcellError
from .readers import _is_number


class TimeSeriesError(ShearcellError, ValueError):
    pass


@dataclass
class TimeSeries:
    """Columns as arrays (attribute access by name), plus the measured true shear rate."""

    columns: dict[str, np.ndarray]
    path: str

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __len__(self) -> int:
        return len(self.columns["step"])

    def window(self, strain_lo: float, strain_hi: float = np.inf) -> "TimeSeries":
        s = self.columns["strain"]
        keep = (s >= strain_lo) & (s <= strain_hi)
        return TimeSeries({k: v[keep] for k, v in self.columns.items()}, self.path)

    def unwrapped_tilt(self) -> np.ndarray:
        """Tilt xy with Lees-Edwards flips (jumps of -+L_x) undone."""
        xy, lx = self.columns["xy"], self.columns["lx"]
        jumps = np.diff(xy)
        flips = -np.round(jumps / lx[1:])  # a flip changes xy by -L_x (for positive shear)
        return xy + np.concatenate([[0.0], np.cumsum(flips * lx[1:])])

    def tilt_strain(self) -> np.ndarray:
        """Accumulated true strain, sum of d(xy) / L_y (L_y at mid-interval), zero at the first line."""
        xy, ly = self.unwrapped_tilt(), self.columns["ly"]
        return np.concatenate([[0.0], np.cumsum(np.diff(xy) / (0.5 * (ly[1:] + ly[:-1])))])

    def true_shear_rate(self) -> float:
        """Mean true rate: total tilt increase / integral of L_y dt (trapezoid), over this series."""
        if len(self) < 2:
            raise TimeSeriesError(f"{self.path}: fewer than two time-series lines in the window")
        xy = self.unwrapped_tilt()
        t, ly = self.columns["time"], self.columns["ly"]
        return float((xy[-1] - xy[0]) / np.trapezoid(ly, t))

    def true_shear_rate_series(self) -> np.ndarray:
        """Per-interval true rate d(xy)/dt / L_y (first entry NaN)."""
        xy = self.unwrapped_tilt()
        t, ly = self.columns["time"], self.columns["ly"]
        rate = np.diff(xy) / (np.diff(t) * 0.5 * (ly[1:] + ly[:-1]))
        return np.concatenate([[np.nan], rate])


def read_timeseries(path: str | Path) -> TimeSeries:
    """Read ``timeseries.txt``; the header line names the columns."""
    path = Path(path)
    try:
        with open(path) as fh:
            header = fh.readline()
    except OSError as exc:
        raise TimeSeriesError(f"{path}: cannot read ({exc.strerror})") from None
    if not header.startswith("#"):
        raise TimeSeriesError(f"{path}: line 1: expected a '# step time ...' header")
    names = header[1:].split()
    with open(path, "rb") as fh:
        fh.seek(0, 2)
        size = fh.tell()
        fh.seek(max(size - 1, 0))
        if size and fh.read(1) != b"\n":
            _first_bad_line(path, len(names))
            lines = sum(1 for _ in open(path, "rb"))
            raise TimeSeriesError(f"{path}: line {lines}: the file ends inside this line "
                                  "(no final newline: a run killed while writing?)")
    try:
        data = np.loadtxt(path, comments="#", ndmin=2)
    except ValueError:
        _first_bad_line(path, len(names))
        raise
    if data.size and data.shape[1] != len(names):
        raise TimeSeriesError(f"{path}: {data.shape[1]} columns but the header names {len(names)}")
    if not data.size:
        data = np.empty((0, len(names)))
    return TimeSeries({n: data[:, i] for i, n in enumerate(names)}, str(path))


def _first_bad_line(path: Path, ncols: int) -> None:
    """Raise a TimeSeriesError naming the first line that is not ``ncols`` numbers."""
    with open(path, errors="replace") as fh:
        for number, line in enumerate(fh, 1):
            if line.startswith("#") or not line.strip():
                continue
            parts = line.split()
            last = not line.endswith("\n")
            if len(parts) != ncols:
                raise TimeSeriesError(
                    f"{path}: line {number}: {len(parts)} values, expected {ncols} (the header's columns)"
                    + ("; the file ends inside this line (a run killed while writing?)" if last else ""))
            try:
                [float(p) for p in parts]
            except ValueError:
                bad = next(p for p in parts if not _is_number(p))
                raise TimeSeriesError(f"{path}: line {number}: {bad[:30]!r} is not a number") from None




#: time-series lines after a run setup that are compared with the rest of the window
RESTART_LINES = 5
#: |Z| above which the setups are said to matter
RESTART_Z = 3.0


def restart_effect(ts: TimeSeries, setup_steps, columns=("Pyy", "mu"), lines: int = RESTART_LINES) -> dict:
    """Does a run setup (a segment boundary or a resume from a checkpoint) disturb the flow?

    Every ``run`` command recomputes the forces at its setup, where the Lees-Edwards velocity of
    ghost images is not yet applied (docs/engine-facts.md), and a resume starts from a restart file. For
    each setup step inside the series, the mean of the ``lines`` lines after it is compared with
    the series mean, in units of the spread of all means of ``lines`` consecutive lines (their
    standard deviation); Z = mean of those deviations x sqrt(number of setups) is ~N(0, 1) when
    the setups do not matter. The verdict says "matters" when |Z| > RESTART_Z for any column.
    """
    steps = ts["step"]
    setups = sorted(int(s) for s in setup_steps if steps.size and steps[0] <= s < steps[-1])
    out = {"setup_steps": setups, "lines_after_each": lines, "z_bound": RESTART_Z}
    n_blocks = len(steps) // lines
    if not setups or n_blocks < 4:
        out["verdict"] = "no run setup inside the window" if not setups else "too few lines to assess"
        return out
    z_all = {}
    for col in columns:
        x = ts[col]
        spread = float(np.std(x[: n_blocks * lines].reshape(n_blocks, lines).mean(axis=1), ddof=1))
        dev = []
        for s in setups:
            i = int(np.searchsorted(steps, s, side="right"))
            if i + lines <= len(x):
                dev.append((float(np.mean(x[i:i + lines])) - float(np.mean(x))) / spread)
        z_all[col] = float(np.mean(dev) * np.sqrt(len(dev))) if dev and spread > 0 else float("nan")
    out["z"] = z_all
    matters = any(abs(z) > RESTART_Z for z in z_all.values() if np.isfinite(z))
    out["matters"] = matters
    out["verdict"] = ("the setups disturb the flow: compare with a run of fewer segments" if matters
                      else "no effect of the setups within the statistics")
    return out
