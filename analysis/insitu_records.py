"""Reading the in-situ record ``insitu.jsonl`` that a run's in-situ reducer wrote (the writer:
``shearcell.insitu``): one JSON line per contact-dump step, ``step`` plus the frame record of
:func:`.observables.frame_record` (contact quantities only, see the writer's docstring)."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .summary import Context, summarise


def load_records(path: str | Path) -> dict[int, dict]:
    """insitu.jsonl as {step: record}, strictly: every line a whole JSON record with an integer
    ``step``, ended by a newline (a last line without one was cut short); a repeated step keeps
    its last line (a resumed session's). ValueError naming the file and line otherwise."""
    text = Path(path).read_text()
    recs: dict[int, dict] = {}
    lines = text.split("\n")
    for k, line in enumerate(lines, 1):
        if not line.strip():
            continue
        if k == len(lines):
            raise ValueError(f"{path}: line {k}: cut short (no end of line: a run stopped while writing it?)")
        try:
            r = json.loads(line)
        except json.JSONDecodeError:
            raise ValueError(f"{path}: line {k}: not a JSON record (a run cut short?)") from None
        if not isinstance(r, dict) or not isinstance(r.get("step"), int):
            raise ValueError(f"{path}: line {k}: not an in-situ record (no integer 'step')")
        recs[r["step"]] = r
    return recs


def read_records(path: str | Path) -> dict[str, np.ndarray]:
    """insitu.jsonl as a per-frame table (columns like the dump path's frame table), step order,
    one row per step (:func:`load_records`)."""
    recs = load_records(path)
    rows = [recs[s] for s in sorted(recs)]
    return {key: np.array([r[key] for r in rows]) for key in (rows[0] if rows else {}) if key not in ("corr", "pf")}


def summarise_records(path: str | Path) -> tuple[dict, dict]:
    """(window observables, not computed) of :func:`analysis.summary.summarise` on the in-situ
    table: the contact-based pooled quantities (Z, Z_nr, n_c, C, C_xy, dF, dl, beta, phi, and
    the contact stress's P, P_yy, tau, mu). Mean diameter and grain density from the records;
    the shear rate is not in them (no velocities), so I, A, f_0 ... are left out."""
    t = read_records(path)
    if not t:
        raise ValueError(f"{path}: no in-situ frames")
    D = 3 if "sigc_zz" in t else 2
    ctx = Context(D=D, d=float(np.mean(t["d_mean"])), rho=None, shear_rate=None)
    return summarise(t, ctx)
