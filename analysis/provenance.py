"""Provenance of an analysis: which files, read how, under which assumptions.

``summary["provenance"]`` = {"inputs": [{"path", "bytes", "sha256"}, ...], "columns": the
--columns mapping (canonical -> the file's name, '-' for a negated column), "assumed": what the
analysis took as given (shear rate, density, dimension, window, frame rule) and where from}.
"""
from __future__ import annotations

import hashlib
import os
from pathlib import Path

BLOCK = 1 << 22


def file_record(path: str | os.PathLike) -> dict:
    """{"path": absolute path, "bytes": size, "sha256": hex digest of the file's bytes}."""
    path = Path(path)
    h = hashlib.sha256()
    with open(path, "rb", buffering=0) as fh:
        buf = bytearray(BLOCK)
        view = memoryview(buf)
        while True:
            n = fh.readinto(view)
            if not n:
                break
            h.update(view[:n])
    return {"path": str(path.resolve()), "bytes": path.stat().st_size, "sha256": h.hexdigest()}


def provenance(paths, columns: dict, assumed: dict) -> dict:
    return {"inputs": [file_record(p) for p in paths], "columns": dict(columns), "assumed": assumed}
