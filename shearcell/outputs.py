"""A run's output files across engine sessions: truncation to a checkpoint, joining (hashes: ``analysis.integrity``).

A run that is stopped and resumed writes its outputs over several engine sessions. Every record
carries its timestep, so the rules are stated in steps:

- At a resume from the checkpoint at step s, every output is cut back to its records with
  step <= s (what was written after the checkpoint is written again by the resumed session).
- A session re-prints its time-series and virial lines at the setup of each ``run`` command (the
  line at the checkpoint step, and the title when a file is appended): :func:`strictly_increasing`
  keeps the first line of each step and the first title.
- Dumps are not repeated: the resumed session's dumps start after the checkpoint
  (``dump_modify delay``). Binary dumps cannot be appended, so each session writes
  ``grains.<session>.bin`` and :func:`join_files` concatenates them (a binary dump is a sequence of
  self-contained frames).
"""
from __future__ import annotations

import mmap
import os
import struct
from pathlib import Path

TEXT_FRAME = b"ITEM: TIMESTEP\n"


def _truncate(path: Path, size: int) -> None:
    if size < path.stat().st_size:
        with open(path, "r+b") as fh:
            fh.truncate(size)


def truncate_text_dump(path: str | Path, step: int) -> int:
    """Cut a text dump (custom or local) after its last frame with timestep <= ``step``.

    Frames are in increasing step order, so the file is scanned backwards from its end.
    Returns the number of frames removed.
    """
    path = Path(path)
    if not path.exists() or path.stat().st_size == 0:
        return 0
    removed = 0
    with open(path, "rb") as fh, mmap.mmap(fh.fileno(), 0, access=mmap.ACCESS_READ) as mm:
        end = len(mm)
        cut = end
        while True:
            pos = mm.rfind(TEXT_FRAME, 0, cut)
            if pos < 0:
                cut = 0
                break
            eol = mm.find(b"\n", pos + len(TEXT_FRAME))
            try:
                frame_step = int(mm[pos + len(TEXT_FRAME): eol if eol >= 0 else end])
            except ValueError:
                frame_step = step + 1          # a header cut inside its step line: incomplete
            if frame_step <= step:
                break
            cut = pos
            removed += 1
    _truncate(path, cut)
    return removed


def binary_frame_spans(path: str | Path) -> list[tuple[int, int, int]]:
    """(step, start byte, end byte) of every complete frame of a LAMMPS binary ``dump custom``.

    Reads headers and chunk lengths only (the values are skipped). A frame cut short by the end
    of the file is left out.
    """
    spans = []
    with open(path, "rb") as fh:
        size = os.fstat(fh.fileno()).st_size

        def take(n: int) -> bytes:
            data = fh.read(n)
            if len(data) != n:
                raise EOFError
            return data

        while fh.tell() < size:
            start = fh.tell()
            try:
                (step,) = struct.unpack("<q", take(8))
                revision = 0
                if step < 0:                       # magic string, endian flag, revision, step
                    take(-step)
                    _, revision = struct.unpack("<ii", take(8))
                    (step,) = struct.unpack("<q", take(8))
                take(8)                            # natoms
                (triclinic,) = struct.unpack("<i", take(4))
                take(24 + 48 + (24 if triclinic else 0))
                take(4)                            # size_one
                if revision > 1:
                    (ulen,) = struct.unpack("<i", take(4))
                    take(max(ulen, 0))
                    (flag,) = struct.unpack("<b", take(1))
                    if flag:
                        take(8)
                    (clen,) = struct.unpack("<i", take(4))
                    take(clen)
                (nchunk,) = struct.unpack("<i", take(4))
                for _ in range(nchunk):
                    (nval,) = struct.unpack("<i", take(4))
                    fh.seek(8 * nval, os.SEEK_CUR)
                if fh.tell() > size:
                    raise EOFError
            except EOFError:
                break
            spans.append((step, start, fh.tell()))
    return spans


def truncate_binary_dump(path: str | Path, step: int) -> int:
    """Cut a binary dump after its last complete frame with timestep <= ``step``; frames removed."""
    path = Path(path)
    if not path.exists():
        return 0
    spans = binary_frame_spans(path)
    keep = [s for s in spans if s[0] <= step]
    _truncate(path, keep[-1][2] if keep else 0)
    return len(spans) - len(keep)


def strictly_increasing(path: str | Path, upto: int | None = None) -> int:
    """Rewrite a line table (first column: step) keeping its first title, the first line of each
    step in increasing order, and (when ``upto`` is given) only steps <= ``upto``. A last line
    without its newline (cut by a kill) is dropped. Returns the number of lines dropped.
    """
    path = Path(path)
    if not path.exists():
        return 0
    data = path.read_bytes()
    lines = data.split(b"\n")
    tail_cut = lines.pop()                       # b"" when the file ends with a newline
    dropped = 1 if tail_cut else 0
    out, titles_done, last = [], False, None
    for line in lines:
        if line.startswith(b"#"):
            if not titles_done:
                out.append(line)
            else:
                dropped += 1
            continue
        titles_done = True
        try:
            step = int(line.split(None, 1)[0])
        except (ValueError, IndexError):
            dropped += 1
            continue
        if (last is not None and step <= last) or (upto is not None and step > upto):
            dropped += 1
            continue
        out.append(line)
        last = step
    text = b"\n".join(out) + (b"\n" if out else b"")
    if text != data:
        tmp = path.with_name(path.name + ".tmp")
        tmp.write_bytes(text)
        os.replace(tmp, path)
    return dropped


def join_files(parts: list[Path], target: Path) -> Path:
    """Concatenate ``parts`` into ``target`` (a rename when there is one part); parts removed."""
    parts = [p for p in parts if p.exists()]
    if len(parts) == 1:
        os.replace(parts[0], target)
        return target
    tmp = target.with_name(target.name + ".tmp")
    with open(tmp, "wb") as out:
        for p in parts:
            with open(p, "rb") as fh:
                while block := fh.read(1 << 22):
                    out.write(block)
    os.replace(tmp, target)
    for p in parts:
        p.unlink()
    return target
