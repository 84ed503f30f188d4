"""Hashes and the integrity records of a folder: the one place a file's sha256 is computed.

A folder that shearcell writes into holds up to three records, each with one job:

- ``meta.json`` (a run folder; written by the run side): the run's completion record, with
  :func:`file_record` of every file the run produced. ``"status": "ok"`` means complete.
- ``manifest.json`` (:func:`write_outputs`, :func:`check_outputs`): the outputs of one
  analysis, written last, so that an analysis appears whole or not at all.
- ``.shearcell-files`` (:func:`record_own_files`, :func:`own_files`): the names of every file
  shearcell wrote there. It survives a workflow manager deleting ``meta.json`` so that stale
  files can still be told from the user's own, which are never deleted or overwritten.

All three use :func:`file_record` ({"bytes", "sha256"}); an analysis's inputs add their path
(:func:`input_record`).
"""
from __future__ import annotations

import hashlib
import json
import os
import re
from pathlib import Path
from typing import Callable

from .errors import AnalysisError

BLOCK = 1 << 22
ANALYSIS_MANIFEST = "manifest.json"
OWN_FILES = ".shearcell-files"


def sha256(path: str | os.PathLike) -> str:
    """Hex sha256 of a file's bytes, read in blocks of 4 MiB."""
    h = hashlib.sha256()
    with open(path, "rb", buffering=0) as fh:
        buf = bytearray(BLOCK)
        view = memoryview(buf)
        while n := fh.readinto(view):
            h.update(view[:n])
    return h.hexdigest()


def file_record(path: str | os.PathLike) -> dict:
    """{"bytes": size, "sha256": digest}: what meta.json and manifest.json hold for a file."""
    path = Path(path)
    return {"bytes": path.stat().st_size, "sha256": sha256(path)}


def input_record(path: str | os.PathLike) -> dict:
    """:func:`file_record` with the absolute path in front: an analysis input."""
    path = Path(path)
    return {"path": str(path.resolve()), **file_record(path)}


def provenance(paths, columns: dict, assumed: dict) -> dict:
    """``summary["provenance"]`` of an analysis of dumps: {"inputs": [input_record, ...],
    "columns": the --columns mapping (canonical -> the file's name, '-' for a negated column),
    "assumed": what the analysis took as given (shear rate, density, dimension, window, frame
    rule) and where from}."""
    return {"inputs": [input_record(p) for p in paths], "columns": dict(columns), "assumed": assumed}


def write_outputs(folder: str | Path, files: dict[str, Callable[[Path], None]]) -> Path:
    """Write ``files`` (name -> function writing that file at the path it is given) into folder,
    all or none: the old manifest is removed first (from then on the folder holds no complete
    analysis), each file is written under a temporary name and renamed, outputs of the previous
    analysis that this one does not write are deleted, and ``manifest.json`` is written last
    (temporary name, then rename). A kill at any point leaves the previous complete analysis, a
    folder that :func:`check_outputs` refuses, or the new complete analysis. (A manifest rather
    than a temporary folder: a run folder holds its analysis beside its inputs.)"""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    manifest = folder / ANALYSIS_MANIFEST
    previous = listed_files(folder)
    if manifest.exists():
        manifest.unlink()
    record = {}
    for name, write in files.items():
        path = folder / name
        tmp = path.with_name(f".{name}.{os.getpid()}.tmp")
        write(tmp)
        tmp.replace(path)
        record_own_files(folder, [name])   # known as ours even if this analysis stops here
        record[name] = file_record(path)
    for name in previous:
        if name not in files and (folder / name).exists() and "/" not in name:
            (folder / name).unlink()
    tmp = manifest.with_name(f".{ANALYSIS_MANIFEST}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps({"files": record}, indent=2) + "\n")
    tmp.replace(manifest)
    record_own_files(folder, [ANALYSIS_MANIFEST])
    return manifest


def listed_files(folder: str | Path) -> list[str]:
    """The names the folder's manifest lists (none for a missing or unreadable manifest)."""
    try:
        listed = json.loads((Path(folder) / ANALYSIS_MANIFEST).read_text()).get("files", {})
    except (OSError, ValueError, AttributeError):
        return []
    return [n for n in listed if isinstance(n, str)]


def remove_analysis(folder: str | Path) -> list[str]:
    """Remove the analysis in ``folder``: its manifest first (from then on the folder holds no
    complete analysis), then the files the manifest lists; only names that shearcell recorded as
    its own (``.shearcell-files``), so a user's file of the same name stays. Returns the names
    removed."""
    folder = Path(folder)
    ours = own_files(folder)
    removed = []
    for name in [ANALYSIS_MANIFEST, *listed_files(folder)]:
        if name in ours and "/" not in name and (folder / name).is_file():
            (folder / name).unlink()
            removed.append(name)
    return removed


def check_outputs(folder: str | Path) -> dict:
    """The manifest of a complete analysis in ``folder``; AnalysisError naming what is wrong."""
    folder = Path(folder)
    manifest = folder / ANALYSIS_MANIFEST
    if not manifest.exists():
        what = "an unfinished analysis" if (folder / "summary.json").exists() else "no analysis"
        raise AnalysisError(f"{folder}: no {ANALYSIS_MANIFEST} ({what}; run 'shearcell analyse' on it again)")
    try:
        files = json.loads(manifest.read_text())["files"]
    except (ValueError, KeyError, TypeError):
        raise AnalysisError(f"{manifest}: not a manifest of this project") from None
    for name, rec in files.items():
        path = folder / name
        if not path.exists():
            raise AnalysisError(f"{folder}: {name} is listed in {ANALYSIS_MANIFEST} but missing")
        if path.stat().st_size != rec["bytes"] or sha256(path) != rec["sha256"]:
            raise AnalysisError(f"{folder}: {name} differs from the analysis recorded in {ANALYSIS_MANIFEST} "
                                "(written by another analysis; run 'shearcell analyse' again)")
    return files


def own_files(folder: str | Path) -> set[str]:
    """Names recorded in the folder's ``.shearcell-files``."""
    try:
        names = json.loads((Path(folder) / OWN_FILES).read_text())
    except (OSError, ValueError):
        return set()
    return {n for n in names if isinstance(n, str) and "/" not in n} if isinstance(names, list) else set()


def record_own_files(folder: str | Path, names) -> None:
    """Add ``names`` to the folder's ``.shearcell-files`` (atomically), dropping names no longer present."""
    folder = Path(folder)
    keep = {n for n in own_files(folder) | set(names) if (folder / n).exists()}
    tmp = folder / (OWN_FILES + ".tmp")
    tmp.write_text(json.dumps(sorted(keep)) + "\n")
    os.replace(tmp, folder / OWN_FILES)


def foreign_files(folder: str | Path) -> list[str]:
    """Entries of ``folder`` that no shearcell analysis wrote: not the manifest, not a file it
    lists, not in ``.shearcell-files``, not one of the temporary names this module writes. An
    absent folder has none."""
    folder = Path(folder)
    if not folder.is_dir():
        return []
    ours = {ANALYSIS_MANIFEST, OWN_FILES, OWN_FILES + ".tmp"} | own_files(folder)
    ours |= set(listed_files(folder))
    out = []
    for entry in sorted(os.listdir(folder)):
        temporary = re.fullmatch(r"\..+\.\d+\.tmp", entry) is not None   # write_outputs's, cut short
        if entry not in ours and not temporary or (folder / entry).is_dir():
            out.append(entry)
    return out


def check_output_folder(folder: str | Path) -> None:
    """Refuse to write an analysis into a folder of the user's own files: it must be new, empty,
    or hold only what a previous shearcell analysis wrote (which the new one replaces)."""
    if Path(folder).exists() and not Path(folder).is_dir():
        raise AnalysisError(f"{folder}: not a folder (give a new or empty folder for the analysis)")
    foreign = foreign_files(folder)
    if foreign:
        shown = ", ".join(foreign[:5]) + (f" and {len(foreign) - 5} more" if len(foreign) > 5 else "")
        raise AnalysisError(f"{folder}: holds files that no shearcell analysis wrote ({shown}); an analysis "
                            "replaces what is in its folder, so give a new or empty folder, or one with a "
                            "previous shearcell analysis")
