"""All outputs of one analysis appear together or not at all: a manifest written last.

``write_outputs(folder, files)`` first removes the folder's old ``manifest.json`` (from then on
the folder holds no complete analysis), writes each file under a temporary name and renames it,
deletes outputs of the previous analysis that this one does not write, and finally writes
``manifest.json`` (temporary name, then rename) with each file's size and sha256. Readers of
an analysis (``gather``, ``report``) call :func:`check_outputs`, which refuses a folder without a
manifest or whose files differ from it, so a kill at any point leaves either the previous
complete analysis (killed before the manifest was removed), or a folder that is refused, or the
new complete analysis. A manifest rather than a temporary folder renamed: a run directory holds
its analysis beside its inputs, so the outputs cannot be one folder of their own.
"""
from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Callable

from .errors import AnalysisError

MANIFEST = "manifest.json"


def _digest(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def write_outputs(folder: str | Path, files: dict[str, Callable[[Path], None]]) -> Path:
    """Write ``files`` (name -> function writing that file at the path it is given) into folder."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = folder / MANIFEST
    previous: list[str] = []
    if manifest.exists():
        try:
            previous = list(json.loads(manifest.read_text()).get("files", {}))
        except (ValueError, AttributeError):
            previous = []
        manifest.unlink()
    record = {}
    for name, write in files.items():
        path = folder / name
        tmp = path.with_name(f".{name}.{os.getpid()}.tmp")
        write(tmp)
        tmp.replace(path)
        record[name] = {"bytes": path.stat().st_size, "sha256": _digest(path)}
    for name in previous:
        if name not in files and (folder / name).exists() and "/" not in name:
            (folder / name).unlink()
    tmp = manifest.with_name(f".{MANIFEST}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"files": record}, indent=2) + "\n")
    tmp.replace(manifest)
    return manifest


def check_outputs(folder: str | Path) -> dict:
    """The manifest of a complete analysis in ``folder``; AnalysisError naming what is wrong."""
    folder = Path(folder)
    manifest = folder / MANIFEST
    if not manifest.exists():
        what = "an unfinished analysis" if (folder / "summary.json").exists() else "no analysis"
        raise AnalysisError(f"{folder}: no {MANIFEST} ({what}; run 'shearcell analyse' on it again)")
    try:
        files = json.loads(manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError):
        raise AnalysisError(f"{manifest}: not a manifest of this project") from None
    for name, rec in files.items():
        path = folder / name
        if not path.exists():
            raise AnalysisError(f"{folder}: {name} is listed in {MANIFEST} but missing")
        if path.stat().st_size != rec["bytes"] or _digest(path) != rec["sha256"]:
            raise AnalysisError(f"{folder}: {name} differs from the analysis recorded in {MANIFEST} "
                                "(written by another analysis; run 'shearcell analyse' again)")
    return files
