"""What an analysis returns (:class:`AnalysisResult`) and how it is written.

Every observable of a summary has one shape: ``{"value", "se", "plateau", "note"}`` (the
standard error from reblocking, ``plateau`` false where the error is a lower bound).
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .correlations import ForceHistogram
from .integrity import record_own_files, write_outputs


@dataclass
class AnalysisResult:
    summary: dict
    table: dict = field(repr=False)
    curves: dict = field(default_factory=dict, repr=False)   # name -> columns, one Parquet each
    texts: dict = field(default_factory=dict, repr=False)    # name -> text of a further file (walls.json)

    def write(self, outdir: str | Path) -> tuple[Path, Path]:
        """Write summary.json, frames.parquet and the curve tables, all or none
        (:func:`.integrity.write_outputs`: each under a temporary name, then a manifest last)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        outdir = Path(outdir)

        def parquet(cols):
            return lambda path: pq.write_table(pa.table({k: np.asarray(v) for k, v in cols.items()}), path)

        files = {"frames.parquet": parquet(self.table)}
        files.update({f"{name}.parquet": parquet(cols) for name, cols in self.curves.items()})
        files.update({name: (lambda t: lambda path: path.write_text(t))(text) for name, text in self.texts.items()})
        text = json.dumps(jsonable(self.summary), indent=2) + "\n"
        files["summary.json"] = lambda path: path.write_text(text)
        write_outputs(outdir, files)
        record_own_files(outdir, [*files, "manifest.json"])
        return outdir / "summary.json", outdir / "frames.parquet"


def jsonable(x):
    """x with numpy scalars as Python numbers and non-finite floats as None (JSON null)."""
    if isinstance(x, dict):
        return {k: jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def histogram_outputs(hist: ForceHistogram) -> tuple[dict, dict, dict]:
    """P(F)'s observable (the tail constant), summary entry and curve table, for any analysis."""
    r = hist.result()
    obs = {"value": r["tail_decay"], "se": r["tail_decay_se"], "plateau": r["tail_decay_plateau"],
           "note": r["tail_decay_note"]}
    entry = {"has_peak": r["has_peak"], "peak_F_over_mean": r["peak"], "tail_decay": r["tail_decay"],
             "tail_decay_se": r["tail_decay_se"], "contacts": r["n"]}
    curve = {"scale": np.array(["linear"] * len(r["linear"]["x"]) + ["log"] * len(r["log"]["x"])),
             "F_over_mean": np.concatenate([r["linear"]["x"], r["log"]["x"]]),
             "P": np.concatenate([r["linear"]["P"], r["log"]["P"]])}
    return obs, entry, curve
