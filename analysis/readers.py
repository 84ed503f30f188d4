"""Streaming readers for LAMMPS dumps: ``dump custom`` (text, gzip, binary) and ``dump local``.

Each reader yields :class:`Frame` objects one at a time; memory holds one frame (plus one read
buffer), whatever the file's length. Columns are found by the names in each ``ITEM:`` header, in
any order, extra columns ignored; ``columns`` maps canonical names to the file's own
(``{"ftx": "c_pc[5]"}``). A truncated last frame (a job killed mid-write) is dropped with a
warning naming the file and timestep and counted in ``reader.dropped``; anything malformed
before the end of a file is a :class:`DumpFormatError` naming the file, line and expectation.
"""
from __future__ import annotations

import glob
import gzip
import os
import re
import struct
import warnings
import zlib
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from .box import Box
from .errors import AnalysisError

try:  # the C accelerator (built by pip install); a NumPy fallback keeps everything working
    from ._native import parse_table as _parse_table
except ImportError:  # pragma: no cover - exercised only where the build failed
    _parse_table = None

CHUNK = 1 << 22  # 4 MiB reads


class DumpFormatError(AnalysisError):
    """A dump that is not what it claims to be; the message names the file and line."""


class TruncatedDumpWarning(UserWarning):
    pass


@dataclass
class Frame:
    """One snapshot: timestep, box, and columns by (canonical) name."""

    step: int
    box: Box
    columns: dict[str, np.ndarray]
    path: str
    kind: str  # "atoms" or "entries"

    def __len__(self) -> int:
        return len(next(iter(self.columns.values()))) if self.columns else 0

    def __getitem__(self, name: str) -> np.ndarray:
        return self.columns[name]

    def __contains__(self, name: str) -> bool:
        return name in self.columns

    def get(self, name: str, default=None):
        return self.columns.get(name, default)


@dataclass
class Dropped:
    path: str
    step: int | None
    reason: str


def expand_paths(spec: str | os.PathLike | Iterable[str | os.PathLike]) -> list[Path]:
    """One file, a list of files, or a glob (``dump.*.txt``), in natural (numeric) order."""
    if isinstance(spec, (str, os.PathLike)):
        s = str(spec)
        if any(ch in s for ch in "*?["):
            paths = glob.glob(s)
            if not paths:
                raise AnalysisError(f"{s}: no file matches this pattern")
        else:
            paths = [s]
    else:
        paths = [str(p) for p in spec]
    for p in paths:
        if not os.path.exists(p):
            raise AnalysisError(f"{p}: no such file")

    def natural(p: str):
        return [int(t) if t.isdigit() else t for t in re.split(r"(\d+)", p)]

    return [Path(p) for p in sorted(paths, key=natural)]


def _parse_into(buf: memoryview, ncols: int, out: np.ndarray, max_rows: int, path: str, first_line: int):
    """Parse up to max_rows complete lines of buf into out (flat); return (rows, bytes used)."""
    if _parse_table is not None:
        rows, used, bad, why = _parse_table(buf, ncols, out, max_rows)
        if bad >= 0:
            raise DumpFormatError(f"{path}: line {first_line + bad}: {why} "
                                  f"(expected {ncols} numbers a line)")
        return rows, used
    # NumPy fallback (no C kernel): the same checks, line by line
    data = bytes(buf)
    lines = data.split(b"\n")[:-1][:max_rows]
    for i, line in enumerate(lines):
        if len(line.split()) != ncols:
            raise DumpFormatError(f"{path}: line {first_line + i}: {len(line.split())} numbers "
                                  f"(expected {ncols} numbers a line)")
    used = sum(len(line) + 1 for line in lines)
    try:
        arr = np.array(data[:used].split(), dtype=float)
    except ValueError as exc:
        raise DumpFormatError(f"{path}: lines {first_line}-{first_line + len(lines) - 1}: "
                              f"not a number ({exc})") from None
    out[: arr.size] = arr
    return len(lines), used


class _LineStream:
    """Buffered binary line access over a plain or gzip file, counting lines.

    One growable bytearray holds the unread data [pos, end); plain files are read straight into
    it (``readinto``), so a byte is copied once from the page cache and then parsed in place.
    """

    def __init__(self, path: Path):
        self.path = str(path)
        self.gz = self.path.endswith(".gz")
        self.fh = gzip.open(self.path, "rb") if self.gz else open(self.path, "rb", buffering=0)
        self.buf = bytearray(CHUNK)
        self.pos = 0
        self.end = 0
        self.line = 0  # lines consumed so far
        self.eof = False

    def close(self):
        self.fh.close()

    def _fill(self, need_bytes: int = 0) -> bool:
        """Read at least one more chunk (about ``need_bytes`` if larger); False at end of file."""
        if self.eof:
            return False
        want = max(need_bytes, CHUNK)
        if self.pos:  # move the unread part to the front
            n = self.end - self.pos
            self.buf[:n] = self.buf[self.pos:self.end]
            self.pos, self.end = 0, n
        if len(self.buf) - self.end < want:  # grow with a chunk of slack, so small remainders never ratchet it up
            self.buf.extend(bytes(self.end + want + CHUNK - len(self.buf)))
        got = 0
        view = memoryview(self.buf)
        try:
            if self.gz:
                while got < want:  # read1: a gzip stream cut short still yields what came before the cut
                    part = self.fh.read1(want - got)
                    if not part:
                        break
                    view[self.end + got:self.end + got + len(part)] = part
                    got += len(part)
            else:
                while got < want:
                    k = self.fh.readinto(view[self.end + got:self.end + want])
                    if not k:
                        break
                    got += k
        except EOFError:
            pass
        except (zlib.error, gzip.BadGzipFile, OSError) as exc:
            raise DumpFormatError(f"{self.path}: after line {self.line}: corrupted compressed data ({exc})") from None
        finally:
            view.release()
        self.end += got
        if not got:
            self.eof = True
            return False
        return True

    def readline(self) -> bytes | None:
        """The next line without its newline; None at a clean end of file."""
        while True:
            i = self.buf.find(b"\n", self.pos, self.end)
            if i >= 0:
                line = bytes(self.buf[self.pos:i])
                self.pos = i + 1
                self.line += 1
                return line
            if not self._fill():
                if self.pos < self.end:  # last line without newline: incomplete
                    rest = bytes(self.buf[self.pos:self.end])
                    self.pos = self.end
                    raise EOFError(rest)
                return None

    def complete_lines(self) -> memoryview:
        """A view of the unread data up to its last newline (empty if there is none)."""
        last = self.buf.rfind(b"\n", self.pos, self.end)
        return memoryview(self.buf)[self.pos:last + 1] if last >= 0 else memoryview(b"")

    def more(self, rows_left: int, bytes_per_row: float) -> bool:
        return self._fill(int(rows_left * bytes_per_row * 1.05) + 4096)

    def advance(self, nbytes: int, nlines: int) -> None:
        self.pos += nbytes
        self.line += nlines


def _resolve(names: list[str], columns: dict[str, str], required: Iterable[str], path: str, step: int):
    """Map canonical names to column indices; raise naming any missing required column."""
    index = {n: i for i, n in enumerate(names)}
    for canon, own in columns.items():
        if own in index:
            index[canon] = index[own]
    missing = [c for c in required if c not in index]
    if missing:
        raise DumpFormatError(
            f"{path}: step {step}: missing required column(s) {', '.join(missing)}; the file has "
            f"{' '.join(names)} (map other names with --columns, e.g. {missing[0]}=NAME)")
    return index


class DumpReader:
    """Frames of ``dump custom`` (text/gz/binary) or ``dump local`` (text/gz) files.

    ``kind`` is "atoms" (dump custom) or "entries" (dump local); ``required`` lists canonical
    columns that must be present. ``dropped`` collects truncated frames that were skipped.
    """

    def __init__(self, spec, kind: str = "atoms", required: Iterable[str] = (),
                 columns: dict[str, str] | None = None, dimension: int | None = None):
        if kind not in ("atoms", "entries"):
            raise ValueError(kind)
        self.paths = expand_paths(spec)
        self.kind = kind
        self.required = list(required)
        self.columns = dict(columns or {})
        self.dimension = dimension
        self.dropped: list[Dropped] = []
        self.bytes_read = 0

    def __iter__(self) -> Iterator[Frame]:
        for path in self.paths:
            if str(path).endswith(".bin"):
                if self.kind != "atoms":
                    raise DumpFormatError(f"{path}: dump local files are text in LAMMPS; binary is only for dump custom")
                yield from self._binary_frames(path)
            else:
                yield from self._text_frames(path)

    # --- text -----------------------------------------------------------------------------------
    def _drop(self, path, step, why):
        msg = f"{path}: dropped the truncated last frame (timestep {step}): {why}"
        warnings.warn(msg, TruncatedDumpWarning, stacklevel=3)
        self.dropped.append(Dropped(str(path), step, why))

    def _text_frames(self, path: Path) -> Iterator[Frame]:
        s = _LineStream(path)
        item_count = "NUMBER OF ATOMS" if self.kind == "atoms" else "NUMBER OF ENTRIES"
        item_body = "ATOMS" if self.kind == "atoms" else "ENTRIES"
        try:
            while True:
                step = None
                try:
                    line = s.readline()
                    if line is None:
                        return
                    n = None
                    bounds = None
                    triclinic = False
                    while True:
                        if not line.startswith(b"ITEM: "):
                            raise DumpFormatError(f"{path}: line {s.line}: expected an 'ITEM:' line, "
                                                  f"found {line[:60]!r}")
                        item = line[6:].decode(errors="replace").strip()
                        if item == "TIMESTEP":
                            step = self._int(s, path, "a timestep")
                        elif item == item_count:
                            n = self._int(s, path, f"the {item_count.lower()}")
                        elif item.startswith("BOX BOUNDS"):
                            triclinic = "xy" in item.split()
                            rows = [self._value(s, path, "box bounds") for _ in range(3)]
                            try:
                                bounds = np.array([r.split() for r in rows], dtype=float)
                            except ValueError:
                                raise DumpFormatError(f"{path}: line {s.line}: malformed BOX BOUNDS") from None
                        elif item.startswith(item_body):
                            names = item.split()[1:]
                            break
                        elif item.startswith(("NUMBER OF", "ATOMS", "ENTRIES")):
                            raise DumpFormatError(
                                f"{path}: line {s.line}: 'ITEM: {item.split()[0]} ...' found; this reader "
                                f"expects a dump {'custom' if self.kind == 'atoms' else 'local'} file")
                        else:  # UNITS, TIME and other one-value items
                            self._value(s, path, item)
                        line = s.readline()
                        if line is None:
                            raise EOFError(b"")
                    if step is None or n is None or bounds is None:
                        raise DumpFormatError(f"{path}: line {s.line}: frame header lacks TIMESTEP, "
                                              f"{item_count} or BOX BOUNDS")
                    index = _resolve(names, self.columns, self.required, str(path), step)
                    data = self._body(s, n, len(names), path)
                except EOFError:
                    self._drop(path, step, "the file ends inside this frame")
                    return
                box = self._box(bounds, triclinic, data, index)
                yield Frame(step, box, {k: data[:, i] for k, i in index.items()}, str(path), self.kind)
        finally:
            s.close()

    def _body(self, s: _LineStream, n: int, ncols: int, path) -> np.ndarray:
        """Parse the n body lines of a frame, reading more of the file as the parser needs."""
        out = np.empty((n, ncols), dtype=float)
        flat = out.reshape(-1)
        done = 0
        while done < n:
            view = s.complete_lines()
            if len(view):
                rows, used = _parse_into(view, ncols, flat[done * ncols:], n - done, str(path), s.line + 1)
                view.release()
                s.advance(used, rows)
                self.bytes_read += used
                done += rows
                per_row = used / rows if rows else 100.0 * ncols
            else:
                view.release()
                per_row = 100.0 * ncols
            if done < n and not s.more(n - done, per_row):
                raise EOFError(b"")
        return out

    @classmethod
    def _int(cls, s: _LineStream, path, what) -> int:
        line = cls._value(s, path, what)
        try:
            return int(line)
        except ValueError:
            raise DumpFormatError(f"{path}: line {s.line}: expected {what} (an integer), "
                                  f"found {line[:60]!r}") from None

    @staticmethod
    def _value(s: _LineStream, path, what) -> bytes:
        line = s.readline()
        if line is None:
            raise EOFError(b"")
        if line.startswith(b"ITEM:"):
            raise DumpFormatError(f"{path}: line {s.line}: expected {what}, found {line[:60]!r}")
        return line

    def _box(self, bounds, triclinic, data, index) -> Box:
        D = self.dimension
        if D is None:
            D = 3
            if self.kind == "atoms" and "z" in index and len(data):
                D = 2 if not np.any(data[:, index["z"]]) else 3
            elif self.kind == "entries":
                D = 3 if "dz" in index else 2
        return Box.from_lammps_bounds(bounds, triclinic, D)

    # --- binary ---------------------------------------------------------------------------------
    def _binary_frames(self, path: Path) -> Iterator[Frame]:
        with open(path, "rb") as fh:
            while True:
                head = fh.read(8)
                if not head:
                    return
                step = None
                try:
                    (step,) = struct.unpack("<q", self._exact(fh, head, 8))
                    magic = None
                    revision = 0
                    if step < 0:  # newer format: magic string, endian flag, revision, real step
                        magic = self._exact(fh, fh.read(-step), -step).decode(errors="replace")
                        endian, revision = struct.unpack("<ii", self._exact(fh, fh.read(8), 8))
                        if endian != 1:
                            raise DumpFormatError(f"{path}: byte {fh.tell()}: big-endian binary dumps are not supported")
                        (step,) = struct.unpack("<q", self._exact(fh, fh.read(8), 8))
                    (natoms,) = struct.unpack("<q", self._exact(fh, fh.read(8), 8))
                    (triclinic,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                    self._exact(fh, fh.read(24), 24)  # boundary flags
                    box6 = struct.unpack("<6d", self._exact(fh, fh.read(48), 48))
                    tilt = struct.unpack("<3d", self._exact(fh, fh.read(24), 24)) if triclinic else (0.0, 0.0, 0.0)
                    (size_one,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                    names = None
                    if magic is not None and revision > 1:
                        (ulen,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                        if ulen > 0:
                            self._exact(fh, fh.read(ulen), ulen)
                        (flag,) = struct.unpack("<b", self._exact(fh, fh.read(1), 1))
                        if flag:
                            self._exact(fh, fh.read(8), 8)
                        (clen,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                        names = self._exact(fh, fh.read(clen), clen).decode().split()
                    (nchunk,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                    parts = []
                    for _ in range(nchunk):
                        (nval,) = struct.unpack("<i", self._exact(fh, fh.read(4), 4))
                        raw = self._exact(fh, fh.read(8 * nval), 8 * nval)
                        parts.append(np.frombuffer(raw, dtype="<f8"))
                        self.bytes_read += 8 * nval + 4
                except EOFError:
                    self._drop(path, step, "the file ends inside this frame")
                    return
                if names is None:
                    raise DumpFormatError(f"{path}: step {step}: binary dump without column names "
                                          "(written by a LAMMPS older than 2021); convert it with binary2txt")
                if len(names) != size_one:
                    raise DumpFormatError(f"{path}: step {step}: {len(names)} column names for {size_one} columns")
                data = np.concatenate(parts) if parts else np.empty(0)
                if data.size != natoms * size_one:
                    raise DumpFormatError(f"{path}: step {step}: {data.size} values, expected "
                                          f"{natoms} atoms x {size_one} columns")
                data = data.reshape(natoms, size_one)
                index = _resolve(names, self.columns, self.required, str(path), step)
                bounds = np.array([[box6[0], box6[1], tilt[0]], [box6[2], box6[3], tilt[1]],
                                   [box6[4], box6[5], tilt[2]]])
                box = self._box(bounds, bool(triclinic), data, index)
                yield Frame(step, box, {k: data[:, i] for k, i in index.items()}, str(path), self.kind)

    @staticmethod
    def _exact(fh, data: bytes, n: int) -> bytes:
        if len(data) != n:
            raise EOFError(data)
        return data


@dataclass
class FramePairs:
    """Pairs (grain frame, contact frame) with equal timesteps; with one reader, (frame, None)
    or (None, frame). Frames present in only one set are counted in ``unmatched``."""

    grains: DumpReader | None
    contacts: DumpReader | None
    unmatched: dict = field(default_factory=lambda: {"grains": 0, "contacts": 0})

    def __iter__(self):
        if self.grains is None or self.contacts is None:
            for f in (self.grains or self.contacts):
                yield (f, None) if self.contacts is None else (None, f)
            return
        gi, ci = iter(self.grains), iter(self.contacts)
        g, c = next(gi, None), next(ci, None)
        while g is not None and c is not None:
            if g.step == c.step:
                yield g, c
                g, c = next(gi, None), next(ci, None)
            elif g.step < c.step:
                self.unmatched["grains"] += 1
                g = next(gi, None)
            else:
                self.unmatched["contacts"] += 1
                c = next(ci, None)
        self.unmatched["grains"] += sum(1 for _ in gi) + (g is not None)
        self.unmatched["contacts"] += sum(1 for _ in ci) + (c is not None)
