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
import math
import os
import re
import struct
import warnings
from array import array
from bisect import bisect_left
from dataclasses import dataclass, field
from pathlib import Path
from typing import Iterable, Iterator

import numpy as np

from .box import Box
from .errors import AnalysisError
from .parallel import threads

try:  # the C accelerator (built by pip install); a NumPy fallback keeps everything working
    from ._native import frame_ok as _frame_ok, parse_table as _parse_table, scan_frame as _scan_frame
except ImportError:  # pragma: no cover - exercised only where the build failed
    _parse_table = _frame_ok = _scan_frame = None

CHUNK = 1 << 22  # 4 MiB reads
FILL_MAX = 1 << 26  # at most 64 MiB read ahead at once, whatever a frame's count says
#: the fewest bytes a text row of k numbers takes: a digit and a separator each
MIN_BYTES_PER_VALUE = 2
#: rows allocated at first for a frame of a compressed file (more as the rows arrive)
COMPRESSED_ROWS = 1 << 16


class DumpFormatError(AnalysisError):
    """A dump that is not what it claims to be; the message names the file and line."""

    row: int | None = None   # for a body parse error: the row within the parsed block


class TruncatedDumpWarning(UserWarning):
    pass


class _ShortFrame(Exception):
    """A frame body that stops at an 'ITEM:' line before the rows its count declares."""

    def __init__(self, rows: int, line: int):
        super().__init__(rows, line)
        self.rows, self.line = rows, line


@dataclass
class Frame:
    """One snapshot: timestep, box, and columns by (canonical) name."""

    step: int
    box: Box
    columns: dict[str, np.ndarray]
    path: str
    kind: str  # "atoms" or "entries"
    first_line: int | None = None  # file line of the first body row (text dumps)
    block: np.ndarray | None = field(default=None, repr=False)  # the parsed (rows, columns) block
    coordinates: str | None = None  # the form positions were read in (see positions_of)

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
        rows, used, bad, why = _parse_table(buf, ncols, out, max_rows, threads())
        if bad >= 0:
            err = DumpFormatError(f"{path}: line {first_line + bad}: {why} "
                                  f"(expected {ncols} numbers a line)")
            err.row = bad
            raise err
        return rows, used
    # NumPy fallback (no C kernel): the same checks, line by line
    data = bytes(buf)
    lines = data.split(b"\n")[:-1][:max_rows]
    for i, line in enumerate(lines):
        if len(line.split()) != ncols:
            err = DumpFormatError(f"{path}: line {first_line + i}: {len(line.split())} numbers "
                                  f"(expected {ncols} numbers a line)")
            err.row = i
            raise err
    used = sum(len(line) + 1 for line in lines)
    try:
        arr = np.array(data[:used].split(), dtype=float)
    except ValueError as exc:
        raise DumpFormatError(f"{path}: lines {first_line}-{first_line + len(lines) - 1}: "
                              f"not a number ({exc})") from None
    out[: arr.size] = arr
    return len(lines), used


MAGIC = {b"\x1f\x8b": "gzip", b"BZh": "bzip2", b"\xfd7zXZ\x00": "xz", b"\x28\xb5\x2f\xfd": "zstd"}


def compression_of(path: str | os.PathLike) -> str | None:
    """'gzip', 'bzip2', 'xz', 'zstd' or None (plain), from the file's first bytes (the suffix is
    only a hint: a renamed file is still read by what it holds)."""
    with open(path, "rb") as fh:
        head = fh.read(6)
    for magic, kind in MAGIC.items():
        if head.startswith(magic):
            return kind
    return None


def _open_compressed(path: str, kind: str):
    # imported here: reading a plain dump needs none of them
    global _DECODE_ERRORS
    import lzma
    import zlib
    _DECODE_ERRORS = tuple(dict.fromkeys(_DECODE_ERRORS + (zlib.error, lzma.LZMAError)))
    if kind == "gzip":
        import gzip
        return gzip.open(path, "rb")
    if kind == "bzip2":
        import bz2
        return bz2.open(path, "rb")
    if kind == "xz":
        return lzma.open(path, "rb")
    import zstandard
    _DECODE_ERRORS = tuple(dict.fromkeys(_DECODE_ERRORS + (zstandard.ZstdError,)))
    return _ZstdStream(path, zstandard.ZstdDecompressor())


class _ZstdStream:
    """A zstd file as a stream of its frames' bytes that, like gzip, bz2 and lzma, raises
    EOFError when the file ends inside a frame (zstandard's own stream reader does not say)."""

    def __init__(self, path: str, decompressor):
        self.fh = open(path, "rb")
        self.d = decompressor
        self.obj = decompressor.decompressobj()
        self.pending = b""
        self.inside = False          # some input of the current frame has been read

    def read1(self, n: int) -> bytes:
        while not self.pending:
            chunk = self.fh.read(1 << 20)
            if not chunk:
                if self.inside and not self.obj.eof:
                    raise EOFError("the zstd stream ends inside a frame")
                return b""
            data = self.obj.decompress(chunk)
            self.inside = not self.obj.eof
            while self.obj.eof and self.obj.unused_data:      # the next frame of a multi-frame file
                rest = self.obj.unused_data
                self.obj = self.d.decompressobj()
                data += self.obj.decompress(rest)
                self.inside = not self.obj.eof
            self.pending = data
        out, self.pending = self.pending[:n], self.pending[n:]
        return out

    def close(self) -> None:
        self.fh.close()


#: what a decompressor raises on corrupt data (its own errors added when a file of its kind is opened)
_DECODE_ERRORS: tuple = (OSError, ValueError)


class _LineStream:
    """Buffered binary line access over a plain or compressed (gzip, bzip2, xz, zstd) file,
    counting lines.

    One growable bytearray holds the unread data [pos, end); plain files are read straight into
    it (``readinto``), so a byte is copied once from the page cache and then parsed in place.
    A last line without a newline gets one at the end of the file (``newline_added``), so a
    complete last row ends its frame; whether a frame is complete is decided by its row and
    column counts.
    """

    def __init__(self, path: Path):
        self.path = str(path)
        self.compression = compression_of(self.path)
        self.fh = (_open_compressed(self.path, self.compression) if self.compression
                   else open(self.path, "rb", buffering=0))
        self.buf = bytearray(2 * CHUNK + 1)   # the room a first read of CHUNK asks for (see _fill)
        self.pos = 0
        self.end = 0
        self.line = 0  # lines consumed so far
        self.eof = False
        self.newline_added = False
        self.stream_cut = False
        self.select: list[int] | None = None   # columns to convert, once a string column was met
        self.size = None if self.compression else os.fstat(self.fh.fileno()).st_size
        self.file_pos = 0   # bytes read from the (plain) file so far

    def bytes_left(self) -> int | None:
        """Bytes of the file not yet consumed (plain files; None for a compressed one)."""
        return None if self.size is None else self.size - self.file_pos + (self.end - self.pos)

    def close(self):
        self.fh.close()

    def _fill(self, need_bytes: int = 0) -> bool:
        """Read at least one more chunk (about ``need_bytes`` if larger); False at end of file."""
        if self.eof:
            return False
        # never more than the file holds, nor more than FILL_MAX at once (a count read from the
        # file decides need_bytes: it must not decide an allocation)
        want = max(min(need_bytes, FILL_MAX), CHUNK)
        if self.size is not None:
            want = min(want, max(CHUNK, self.size - self.file_pos))
        if self.pos:  # move the unread part to the front
            n = self.end - self.pos
            self.buf[:n] = self.buf[self.pos:self.end]
            self.pos, self.end = 0, n
        if len(self.buf) - self.end < want + 1:  # grow with a chunk of slack, so small remainders never ratchet it up
            self.buf.extend(bytes(self.end + want + 1 + CHUNK - len(self.buf)))
        got = 0
        view = memoryview(self.buf)
        try:
            if self.compression:
                while got < want:  # read1: a stream cut short still yields what came before the cut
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
                self.file_pos += got
        except EOFError:   # a compressed stream cut short
            self.stream_cut = True
        except _DECODE_ERRORS as exc:
            raise DumpFormatError(f"{self.path}: after line {self.line}: corrupted {self.compression} "
                                  f"data ({exc})") from None
        finally:
            view.release()
        self.end += got
        if not got:
            self.eof = True
            # a last line without its newline is a whole row, unless the stream was cut inside it
            if self.end > self.pos and self.buf[self.end - 1] != 0x0A and not self.stream_cut:
                self.buf[self.end] = 0x0A
                self.end += 1
                self.newline_added = True
                return True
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

    def skip_to(self, prefix: bytes) -> int:
        """Consume whole lines up to the next one starting with ``prefix`` (left unread), or to
        the end of the file; returns the lines skipped."""
        skipped = 0
        while True:
            i = self.buf.find(b"\n", self.pos, self.end)
            if i < 0:
                if not self._fill():
                    self.pos = self.end
                    return skipped
                continue
            if self.buf.startswith(prefix, self.pos, i + 1):
                return skipped
            self.pos = i + 1
            self.line += 1
            skipped += 1

    def more(self, rows_left: int, bytes_per_row: float) -> bool:
        return self._fill(int(rows_left * bytes_per_row * 1.05) + 4096)

    def advance(self, nbytes: int, nlines: int) -> None:
        self.pos += nbytes
        self.line += nlines


def _resolve(names: list[str], columns: dict[str, str], required: Iterable[str], path: str, step: int):
    """Map canonical names to column indices; raise naming any missing required column.

    A mapped name may carry a leading '-' (``dx=-c_pl[1]``): the column is read negated, for
    files written in another sign convention. Returns (index, negated canonical names).
    """
    file_index = {n: i for i, n in enumerate(names)}
    index = dict(file_index)
    negated: set[str] = set()
    for canon, own in columns.items():   # against the file's names, so that id1=id2,id2=id1 swaps
        neg = own.startswith("-") and own not in file_index
        own = own[1:] if neg else own
        if own in file_index:
            index[canon] = file_index[own]
            if neg:
                negated.add(canon)
    missing = [c for c in required if c not in index
               and not any(alt in index for alt in POSITION_ALTERNATIVES.get(c, ()))]
    if missing:
        raise DumpFormatError(
            f"{path}: step {step}: missing required column(s) {', '.join(missing)}; the file has "
            f"{' '.join(names)} (map other names with --columns, e.g. {missing[0]}=NAME)")
    return index, negated


# LAMMPS's forms of a position (dump custom): wrapped, scaled, unwrapped, scaled and unwrapped
POSITION_FORMS = {"wrapped": "xyz", "scaled": ("xs", "ys", "zs"), "unwrapped": ("xu", "yu", "zu"),
                  "scaled unwrapped": ("xsu", "ysu", "zsu")}
POSITION_ALTERNATIVES = {a: tuple(f[i] for f in list(POSITION_FORMS.values())[1:]) for i, a in enumerate("xyz")}
IMAGE_FLAGS = ("ix", "iy", "iz")


def positions_of(columns: dict[str, np.ndarray], box: Box, form: str | None = None) -> tuple[np.ndarray, str] | None:
    """(N, 3) Cartesian positions as LAMMPS holds them, and the form read; None if none is there.

    wrapped x y z: as they are. scaled xs ys zs (fractions of the box edge vectors, as LAMMPS
    defines them for a triclinic box): r = lo + h s. unwrapped xu yu zu: with image flags
    ix iy iz, r = r_u - h i (exactly LAMMPS's x); without them, wrapped into the box by whole
    edge vectors, velocities unchanged (LAMMPS remapped them when it wrapped the grain). Scaled
    unwrapped: both. In 2D, z is 0. ``form`` forces one form (when --columns maps x to xu, say).
    """
    if form is not None:
        names = POSITION_FORMS[form]
    else:
        for form, names in POSITION_FORMS.items():
            if names[0] in columns and names[1] in columns:
                break
        else:
            return None
    n = len(columns[names[0]])
    r = np.zeros((n, 3))
    for a, name in enumerate(names):
        if name in columns:
            r[:, a] = columns[name]
    if form == "wrapped":
        return r, form
    h, lo = box.h, np.array([box.xlo, box.ylo, box.zlo])
    if box.dimension == 2:
        h = h.copy()
        h[2] = h[:, 2] = 0.0
        h[2, 2] = 1.0
        lo[2] = 0.0
        if "s" in form.split()[0]:
            r[:, 2] = 0.0
    if form.startswith("scaled"):
        r = lo + r @ h.T
    if form.endswith("unwrapped"):
        flags = [f for f in IMAGE_FLAGS[: box.dimension] if f in columns]
        if len(flags) == box.dimension:
            img = np.column_stack([columns[f] for f in flags] + [np.zeros(n)] * (3 - box.dimension))
            r = r - img @ h.T
            form += " with image flags"
        else:
            s = np.linalg.solve(h, (r - lo).T).T
            s[:, : box.dimension] -= np.floor(s[:, : box.dimension])
            r = lo + s @ h.T
            form += " (wrapped into the box)"
    if box.dimension == 2:
        r[:, 2] = 0.0
    return r, form


def _is_number(token: bytes) -> bool:
    try:
        float(token)
    except ValueError:
        return False
    return True


def _check_names(names: list[str], where: str, what: str) -> None:
    """Refuse a column name given twice (the reader could not tell which one is meant)."""
    seen: dict[str, int] = {}
    for i, name in enumerate(names):
        if name in seen:
            raise DumpFormatError(f"{where}: column {name!r} appears twice in the {what} (columns "
                                  f"{seen[name] + 1} and {i + 1}); each column must have its own name")
        seen[name] = i


def _columns(data: np.ndarray, index: dict[str, int], negated: set[str]) -> dict[str, np.ndarray]:
    return {k: (-data[:, i] if k in negated else data[:, i]) for k, i in index.items()}


MAX_ID = 2 ** 31 - 1


def _has_repeats(keys: np.ndarray) -> bool:
    s = np.sort(keys)
    return bool((s[1:] == s[:-1]).any())


def frame_defect(frame: "Frame", finite: Iterable[str] | None = None) -> str | None:
    """What makes a parsed frame unusable, or None. Vectorised checks on the frame's arrays.

    Checked: the box (finite, every length positive), at least one atom (grain frames), finite
    values in ``finite`` (canonical names; all columns if None), radius and mass > 0, ids that are
    integers in [1, 2^31) and not repeated (grain frames), contact rows with two different ids
    and no pair listed twice (contact frames). The frame's parsed block, when it has one, gives
    one pass for the common all-finite case. The reason names the line (text) or row (binary).
    """
    b = frame.box
    where = (lambda row: f"line {frame.first_line + row}") if frame.first_line is not None else (
        lambda row: f"atom row {row + 1}")
    lengths = (b.lx, b.ly, b.lz)
    if not all(map(math.isfinite, (*lengths, b.xy, b.xz, b.yz, b.xlo, b.ylo, b.zlo))):
        return "box bounds are not finite numbers"
    for axis, length in zip("xyz", lengths):
        if length <= 0:
            return (f"impossible box: {axis} extent {length:g} (expected {axis}lo < {axis}hi "
                    "after removing the tilt)")
    n = len(frame)
    if frame.kind == "atoms" and n == 0:
        return "0 atoms (expected at least one grain)"
    if n == 0:
        return None
    data = frame.block
    if _frame_ok is not None and data is not None and data.dtype == np.float64 and data.flags.c_contiguous:
        # one C pass says the frame passes every check below; when it cannot say, they run
        cols = frame.columns
        get = cols.get
        if frame.kind == "atoms":
            ids, radius, mass = get("id"), get("radius"), get("mass")
            if ids is not None and ids.dtype == np.float64 and _frame_ok(data, radius, mass, ids, None):
                return None
        else:
            i, j = get("id1"), get("id2")
            if (i is not None and j is not None and i.dtype == np.float64 and j.dtype == np.float64
                    and _frame_ok(data, None, None, i, j)):
                return None
    if data is None or not math.isfinite(float(data.sum())):   # NaN and inf make the sum non-finite
        names = list(frame.columns) if finite is None else [k for k in finite if k in frame.columns]
        for k in names:
            col = frame.columns[k]
            ok = np.isfinite(col)
            if not ok.all():
                row = int(np.argmin(ok))
                return f"{where(row)}: {k} = {float(col[row])!r} (expected a finite number)"
    positive = [k for k in ("radius", "mass") if frame.kind == "atoms" and k in frame.columns]
    for k in positive:
        col = frame.columns[k]
        if col.min() <= 0:
            row = int(np.argmin(col))
            return f"{where(row)}: {k} = {float(col[row])!r} (expected a positive number)"
    id_cols = ("id",) if frame.kind == "atoms" else ("id1", "id2")
    ints = {}
    for k in id_cols:
        if k not in frame.columns:
            return None
        col = frame.columns[k]
        ints[k] = col.astype(np.int64)
        lo, hi = ints[k].min(), ints[k].max()
        # ids >= 1 truncate downwards, so a fractional id makes the sums differ
        if lo < 1 or hi > MAX_ID or float(ints[k].sum()) != float(col.sum()):
            bad = (col != np.round(col)) | (col < 1) | (col > MAX_ID)
            row = int(np.argmax(bad))
            return f"{where(row)}: {k} = {float(col[row])!r} (expected an atom id, an integer from 1 to {MAX_ID})"
    if frame.kind == "atoms":
        keys = ints["id"]
        hi = int(keys.max())
        repeated = (np.bincount(keys, minlength=hi + 1).max() > 1 if hi <= 4 * n + 1024
                    else _has_repeats(keys))
    else:
        i, j = ints["id1"], ints["id2"]
        same = i == j
        if same.any():
            row = int(np.argmax(same))
            return f"{where(row)}: a contact of atom {i[row]} with itself"
        keys = (np.minimum(i, j) << 31) | np.maximum(i, j)   # ids < 2^31
        repeated = _has_repeats(keys)
    if not repeated:
        return None
    order = np.argsort(keys, kind="stable")   # only to name the two lines
    rep = keys[order[1:]] == keys[order[:-1]]
    k = int(np.argmax(rep))
    first, second = sorted((int(order[k]), int(order[k + 1])))
    what = (f"atom id {keys[first]}" if frame.kind == "atoms"
            else f"the pair {frame.columns['id1'][first]:.0f}-{frame.columns['id2'][first]:.0f}")
    return f"{where(second)}: {what} repeats {where(first)}"


class _Steps:
    """The timesteps a pass has yielded, each with the file it came in: runs of increasing steps
    of one file, each in an int64 array (8 bytes a frame: a set of many frames holds them all,
    so memory hardly grows with its length), searched by bisection; past 64 runs (steps in no
    order) a dict."""

    MAX_RUNS = 64

    def __init__(self):
        self.runs: list[tuple[array, str]] = []
        self.hi: int | None = None     # the largest step so far: any larger one is new
        self.table: dict[int, str] | None = None

    def get(self, step: int) -> str | None:
        if self.table is not None:
            return self.table.get(step)
        if self.hi is None or step > self.hi:
            return None
        for steps, path in self.runs:
            if steps[0] <= step <= steps[-1]:
                i = bisect_left(steps, step)
                if steps[i] == step:
                    return path
        return None

    def add(self, step: int, path: str) -> None:
        if self.table is not None:
            self.table[step] = path
            return
        if self.runs and self.runs[-1][1] == path and step > self.runs[-1][0][-1] and -2 ** 63 <= step < 2 ** 63:
            self.runs[-1][0].append(step)
        elif len(self.runs) < self.MAX_RUNS and -2 ** 63 <= step < 2 ** 63:
            self.runs.append((array("q", [step]), path))
        else:
            self.table = {int(x): p for steps, p in self.runs for x in steps}
            self.table[step] = path
            self.runs = []
            return
        self.hi = step if self.hi is None else max(self.hi, step)


class BadFrameWarning(UserWarning):
    """A frame dropped under ``skip_bad_frames`` (non-finite value, repeated id, impossible box)."""


class DumpReader:
    """Frames of ``dump custom`` (text/gz/binary) or ``dump local`` (text/gz) files.

    ``kind`` is "atoms" (dump custom) or "entries" (dump local); ``required`` lists canonical
    columns that must be present, ``required3d`` those needed only in 3D (z, dz, ...).
    ``finite`` names the columns whose values must be finite (all columns if None).

    Every frame passes :func:`frame_defect`, and a timestep may appear once in the whole set of
    files. A defective frame (or a repeated timestep) is a :class:`DumpFormatError` naming file,
    line or timestep, unless ``skip_bad_frames``: then it is dropped with a warning and counted
    in ``dropped`` (never averaged). ``dropped`` also collects truncated last frames.

    Dimension: ``dimension`` if given; else 2 for a grain dump without a ``z`` column or with
    z = 0 everywhere in its first frame, and for a contact dump without ``dz`` or with dz = 0
    everywhere; else 3. The first frame decides for the whole set (``self.dimension``).
    """

    def __init__(self, spec, kind: str = "atoms", required: Iterable[str] = (),
                 columns: dict[str, str] | None = None, dimension: int | None = None,
                 required3d: Iterable[str] = (), finite: Iterable[str] | None = None,
                 skip_bad_frames: bool = False):
        if kind not in ("atoms", "entries"):
            raise ValueError(kind)
        self.paths = expand_paths(spec)
        self.kind = kind
        self.required = list(required)
        self.required3d = list(required3d)
        self.columns = dict(columns or {})
        self.given_dimension = dimension
        self.dimension = dimension
        self.finite = None if finite is None else list(finite)
        self.skip_bad_frames = skip_bad_frames
        self.dropped: list[Dropped] = []
        self.bytes_read = 0
        self._largest = 0   # the most rows of a complete frame read so far
        self._body_bytes = 0   # the bytes of the last text frame's body
        self.frames_read = 0   # frames yielded by the last pass

    def __iter__(self) -> Iterator[Frame]:
        self.dropped, self.bytes_read = [], 0
        self.dimension = self.given_dimension
        seen = _Steps()
        self.frames_read = 0
        for path in self.paths:
            for f in self._frames_of(path):
                # the form is that of the file column that gives x (--columns x=xu reads unwrapped)
                src = self.columns.get("x", "x").lstrip("-")
                form = next((k for k, v in POSITION_FORMS.items() if v[0] == src and k != "wrapped"), None)
                if f.kind == "atoms" and "x" in f.columns and "y" in f.columns and form is None:
                    f.coordinates = "wrapped"
                elif f.kind == "atoms":
                    got = positions_of(f.columns, f.box, form)
                    if got is not None:
                        r, f.coordinates = got
                        for a in range(f.box.dimension if f.coordinates != "wrapped" else 0):
                            f.columns["xyz"[a]] = r[:, a]
                why = frame_defect(f, self.finite)
                if why is not None:
                    msg = f"{f.path}: timestep {f.step}: {why}"
                elif (first_in := seen.get(f.step)) is not None:
                    why = "a repeated timestep"
                    where = "earlier in this file" if first_in == f.path else f"in {first_in}"
                    msg = f"{f.path}: timestep {f.step} appears again (first {where})"
                if why is not None:
                    if not self.skip_bad_frames:
                        raise DumpFormatError(msg + " (--skip-bad-frames drops such frames and counts them)")
                    warnings.warn(f"dropped: {msg}", BadFrameWarning, stacklevel=2)
                    self.dropped.append(Dropped(f.path, f.step, why))
                    continue
                seen.add(f.step, f.path)
                self.frames_read += 1
                yield f

    def _frames_of(self, path: Path) -> Iterator[Frame]:
        """The raw frames of one file (checked by ``__iter__``); a reader of another format
        (:mod:`.trajectory`) overrides this."""
        if str(path).endswith(".bin"):
            if self.kind != "atoms":
                raise DumpFormatError(f"{path}: dump local files are text in LAMMPS; binary is only for dump custom")
            return self._binary_frames(path)
        return self._text_frames(path)

    def _dimension_of(self, data: np.ndarray, index: dict, path, step, bounds=None, triclinic=False) -> int:
        """The set's dimension (see the class docstring); checks the 3D columns are present."""
        if self.dimension is None:
            D = 3
            if self.kind == "atoms":
                key = next((f[2] for f in POSITION_FORMS.values() if f[0] in index and f[2] in index), None)
                if key is None:
                    D = 2
                elif len(data):
                    z = data[:, index[key]]
                    if "s" in key:   # scaled: Cartesian z = zlo + zs lz
                        b = Box.from_lammps_bounds(bounds, triclinic, 3)
                        z = b.zlo + z * b.lz
                    if not np.any(z):
                        D = 2
            else:   # dz, or (geometry to be rebuilt) the z force
                key = "dz" if "dx" in index else "fnz"
                if key not in index or (len(data) and not np.any(data[:, index[key]])):
                    D = 2
            self.dimension = D
        if self.dimension == 3:
            missing = [c for c in self.required3d if c not in index
                       and not any(alt in index for alt in POSITION_ALTERNATIVES.get(c, ()))]
            if missing:
                raise DumpFormatError(
                    f"{path}: step {step}: a 3D {'grain' if self.kind == 'atoms' else 'contact'} dump needs "
                    f"column(s) {', '.join(missing)}"
                    + (" (--dimension 3 was given)" if self.given_dimension else
                       f" (its {'z' if self.kind == 'atoms' else 'dz'} is nonzero)")
                    + "; map other names with --columns, or give --dimension 2")
        return self.dimension

    # --- text -----------------------------------------------------------------------------------
    def _drop(self, path, step, why):
        msg = (f"{path}: dropped the truncated last frame (timestep {step}): {why}" if step is not None
               else f"{path}: truncated: {why}")
        warnings.warn(msg, TruncatedDumpWarning, stacklevel=3)
        self.dropped.append(Dropped(str(path), step, why))

    def _scan(self, s: _LineStream, fast: tuple, out: np.ndarray | None):
        """The next frame by one C call (:func:`_native.scan_frame`) when it has the usual form and
        the first frame's body header: (step, rows, bounds, triclinic, data, first line), the
        stream advanced past it; None, nothing consumed, for the general path (which reads any
        other frame and words every error). ``out``: an array for the frame, of the last frame's
        rows (another one is made when the count differs)."""
        names_line, count_item, ncols = fast
        filled = False
        while True:
            view = memoryview(s.buf)[s.pos:s.end]
            try:
                r = _scan_frame(view, names_line, count_item, ncols, out, threads())
            finally:
                view.release()
            if r[0] == 0:
                break
            if r[0] == 2:
                out = np.empty((r[1], ncols))
            elif r[0] == 1 and not filled:   # read on once, about a frame's worth
                filled = True
                if not s._fill(int(self._body_bytes * 1.1) + 4096):
                    return None
            else:
                return None
        _, step, n, bounds, triclinic, used, body = r
        first = s.line + 10
        s.advance(used, 9 + n)
        self.bytes_read += body
        self._body_bytes = body
        return step, n, bounds, bool(triclinic), out, first

    def _text_frames(self, path: Path) -> Iterator[Frame]:
        s = _LineStream(path)
        first_names = None   # the columns of the file's first frame
        resolved = None      # (index, negated) of the first frame's header
        item_count = "NUMBER OF ATOMS" if self.kind == "atoms" else "NUMBER OF ENTRIES"
        item_body = "ATOMS" if self.kind == "atoms" else "ENTRIES"
        fast = None          # once a frame was read: what the C scan of the next ones needs
        out = None           # an array for the next fast frame (of the last frame's rows)
        try:
            while True:
                if fast is not None and s.select is None:
                    got = self._scan(s, fast, out)
                    if got is not None:
                        step, n, bounds, triclinic, data, first = got
                        out = np.empty_like(data)
                        self._largest = max(self._largest, n)
                        box = self._box(bounds, triclinic, data, index, path, step)
                        yield Frame(step, box, _columns(data, index, negated), str(path), self.kind, first, data)
                        continue
                step = None
                try:
                    line = s.readline()
                    if line is None:
                        if s.stream_cut:   # nothing of the lost frames was decoded
                            self._drop(path, None, f"the {s.compression} stream ends early: whatever came "
                                                   f"after line {s.line} is lost")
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
                            count_line = s.line
                        elif item.startswith("BOX BOUNDS"):
                            triclinic = "xy" in item.split()
                            rows = [self._value(s, path, "box bounds") for _ in range(3)]
                            try:
                                bounds = np.array([r.split() for r in rows], dtype=float)
                            except ValueError:
                                raise DumpFormatError(f"{path}: line {s.line}: malformed BOX BOUNDS") from None
                        elif item.startswith(item_body):
                            names_line = line
                            names = item.split()[1:]
                            _check_names(names, f"{path}: line {s.line}", f"ITEM: {item_body} header")
                            header_line = s.line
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
                    bad, at = None, count_line
                    if first_names is None:
                        first_names = names
                    elif names != first_names:   # LAMMPS writes every frame of a dump with the same columns
                        bad, at = (f"its ITEM: {item_body} header ({' '.join(names)}) differs from the file's "
                                   f"first frame's ({' '.join(first_names)})"), header_line
                    if bad is None:
                        if resolved is None:   # a frame gets here only with the first frame's header
                            resolved = _resolve(names, self.columns, self.required, str(path), step)
                        index, negated = resolved
                        bad = (f"{item_count} = {n} (expected a count >= 0)" if n < 0 else
                               f"{item_count} = {n} (expected at most {MAX_ID}: atom ids are integers below 2^31)"
                               if self.kind == "atoms" and n > MAX_ID else None)
                    first = s.line + 1
                    if bad is None:
                        try:
                            before = self.bytes_read
                            data = self._body(s, n, names, path, self._needed(index))
                            self._body_bytes = self.bytes_read - before
                        except _ShortFrame as short:
                            bad = (f"{item_count} = {n}, but the frame has {short.rows} rows before the "
                                   f"'ITEM:' line at line {short.line}")
                    if bad is not None:
                        msg = f"{path}: line {at}: timestep {step}: {bad}"
                        if not self.skip_bad_frames:
                            raise DumpFormatError(msg + " (--skip-bad-frames drops such frames and counts them)")
                        warnings.warn(f"dropped: {msg}", BadFrameWarning, stacklevel=3)
                        self.dropped.append(Dropped(str(path), step, bad))
                        s.skip_to(b"ITEM: TIMESTEP")
                        continue
                    self._largest = max(self._largest, n)
                    if _scan_frame is not None and names == first_names:
                        fast = (names_line, item_count.encode(), len(names))
                except EOFError as exc:
                    why = exc.args[0] if exc.args and isinstance(exc.args[0], str) else "the file ends inside the frame header"
                    self._drop(path, step, why)
                    return
                box = self._box(bounds, triclinic, data, index, path, step)
                yield Frame(step, box, _columns(data, index, negated), str(path), self.kind, first, data)
        finally:
            s.close()

    def _needed(self, index: dict) -> set[int] | None:
        """File columns the analysis reads (None: all; every column must then be a number)."""
        if self.finite is None:
            return None
        names = set(self.required) | set(self.required3d) | set(self.finite) | set(IMAGE_FLAGS)
        names |= {alt for c in "xyz" for alt in POSITION_ALTERNATIVES[c]}
        return {index[c] for c in names if c in index}

    def _capacity(self, s: _LineStream, n: int, ncols: int) -> int:
        """Rows to allocate at first for a frame that declares n: never more than the rest of a
        plain file can hold (MIN_BYTES_PER_VALUE a number), nor, for a compressed file, more than
        COMPRESSED_ROWS or the largest frame already read (the array grows as rows arrive)."""
        left = s.bytes_left()
        if left is not None:
            return min(n, left // (MIN_BYTES_PER_VALUE * ncols) + 1)
        return min(n, max(COMPRESSED_ROWS, self._largest))

    @staticmethod
    def _grow(out: np.ndarray, n: int) -> np.ndarray:
        bigger = np.empty((min(n, 2 * len(out) + 1), out.shape[1]), dtype=float)
        bigger[: len(out)] = out
        return bigger

    def _body(self, s: _LineStream, n: int, names: list[str], path, need: set[int] | None = None) -> np.ndarray:
        """Parse the n body lines of a frame, reading more of the file as the parser needs.

        Memory follows the rows actually there, not the count: the array starts at
        :meth:`_capacity` rows and doubles as rows arrive. An 'ITEM:' line before the n-th row is
        :class:`_ShortFrame`; the end of the file before it, EOFError (a truncated frame).

        A non-numeric value in a column outside ``need`` (a string column no observable reads,
        such as ``element``) switches this file to a slower reader that converts only the needed
        columns (the others are NaN); in a needed column it is an error naming file, line, column.
        """
        ncols = len(names)
        out = np.empty((self._capacity(s, n, ncols), ncols), dtype=float)
        done = 0
        if getattr(s, "select", None) is not None:
            return self._body_select(s, out, n, done, names, path)
        while done < n:
            if done == len(out):
                out = self._grow(out, n)
            view = s.complete_lines()
            if len(view):
                flat = out.reshape(-1)
                try:
                    rows, used = _parse_into(view, ncols, flat[done * ncols:], len(out) - done, str(path), s.line + 1)
                except DumpFormatError as exc:
                    if exc.row is None:
                        view.release()
                        raise
                    text = bytes(view)
                    view.release()
                    lines = text.split(b"\n")
                    offset = sum(len(x) + 1 for x in lines[:exc.row])
                    if lines[exc.row].startswith(b"ITEM:"):   # the next frame (or item) already
                        s.advance(offset, exc.row)
                        self.bytes_read += offset
                        raise _ShortFrame(done + exc.row, s.line + 1) from None
                    last = lines[exc.row].split()
                    if s.eof and text.count(b"\n") == exc.row + 1 and len(last) < ncols:
                        # the file stops inside its last row
                        raise EOFError(f"the file ends inside row {done + exc.row + 1} of {n} "
                                       f"({len(last)} of {ncols} columns)") from None
                    col = next((i for i, t in enumerate(last) if not _is_number(t)), None)
                    if col is None or len(last) != ncols:
                        raise
                    if need is None or col in need:
                        raise DumpFormatError(f"{path}: line {s.line + 1 + exc.row}: column {names[col]}: "
                                              f"{last[col][:40].decode(errors='replace')!r} is not a number") from None
                    s.advance(offset, exc.row)
                    self.bytes_read += offset
                    s.select = sorted(need)
                    return self._body_select(s, out, n, done + exc.row, names, path)
                view.release()
                s.advance(used, rows)
                self.bytes_read += used
                done += rows
                per_row = used / rows if rows else 100.0 * ncols
            else:
                view.release()
                per_row = 100.0 * ncols
            if done < n and done < len(out) and not s.more(len(out) - done, per_row):
                raise EOFError(f"the file ends after row {done} of {n}")
        return out

    def _body_select(self, s: _LineStream, out: np.ndarray, n: int, done: int, names: list[str], path) -> np.ndarray:
        """The rest of a frame, line by line, converting only the columns in ``s.select``."""
        ncols = out.shape[1]
        keep = s.select
        skip = [i for i in range(ncols) if i not in set(keep)]
        while done < n:
            if done == len(out):
                out = self._grow(out, n)
            line = s.readline()
            if line is None:
                raise EOFError(f"the file ends after row {done} of {n}")
            tokens = line.split()
            if len(tokens) != ncols:
                if line.startswith(b"ITEM:"):   # leave it for the next frame
                    s.pos -= len(line) + 1
                    s.line -= 1
                    raise _ShortFrame(done, s.line + 1)
                self.bytes_read += len(line) + 1
                if s.eof and s.pos >= s.end and len(tokens) < ncols:
                    raise EOFError(f"the file ends inside row {done + 1} of {n} ({len(tokens)} of {ncols} columns)")
                raise DumpFormatError(f"{path}: line {s.line}: {len(tokens)} values (expected {ncols} a line)")
            self.bytes_read += len(line) + 1
            out[done, skip] = np.nan
            for i in keep:
                try:
                    out[done, i] = float(tokens[i])
                except ValueError:
                    raise DumpFormatError(f"{path}: line {s.line}: column {names[i]}: "
                                          f"{tokens[i][:40].decode(errors='replace')!r} is not a number") from None
            done += 1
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

    def _box(self, bounds, triclinic, data, index, path, step) -> Box:
        return Box.from_lammps_bounds(bounds, triclinic,
                                      self._dimension_of(data, index, path, step, bounds, triclinic))

    # --- binary ---------------------------------------------------------------------------------
    def _binary_frames(self, path: Path) -> Iterator[Frame]:
        """Frames of a LAMMPS binary ``dump custom``; every record length is checked against
        what the header allows and what the file holds before anything is allocated."""
        size = os.path.getsize(path)
        first_names = None   # the columns of the file's first frame
        with open(path, "rb") as fh:
            def read(n: int, what: str, limit: int) -> bytes:
                if not 0 <= n <= limit:
                    at = f"timestep {step}: " if step is not None else ""
                    raise DumpFormatError(f"{path}: byte {fh.tell()}: {at}{what} {n} "
                                          f"(expected 0 to {limit}); not a LAMMPS binary dump, or corrupted")
                if n > size - fh.tell():
                    raise EOFError(b"")
                return self._exact(fh, fh.read(n), n)

            def unpack(fmt: str) -> tuple:
                n = struct.calcsize(fmt)
                return struct.unpack(fmt, self._exact(fh, fh.read(n), n))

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
                        step, length = None, -step
                        magic = read(length, "magic string length", 64).decode(errors="replace")
                        if not magic.startswith("DUMP"):
                            raise DumpFormatError(f"{path}: byte {fh.tell()}: magic string {magic!r} "
                                                  "(expected DUMPCUSTOM): not a LAMMPS binary dump")
                        endian, revision = unpack("<ii")
                        if endian != 1:
                            raise DumpFormatError(f"{path}: byte {fh.tell()}: big-endian binary dumps are not supported")
                        (step,) = unpack("<q")
                    (natoms,) = unpack("<q")
                    if natoms < 0:
                        raise DumpFormatError(f"{path}: byte {fh.tell()}: timestep {step}: {natoms} atoms "
                                              "(expected a count >= 0); corrupted")
                    if natoms > MAX_ID:
                        raise DumpFormatError(f"{path}: byte {fh.tell()}: timestep {step}: {natoms} atoms (expected "
                                              f"at most {MAX_ID}: atom ids are integers below 2^31); corrupted")
                    (triclinic,) = unpack("<i")
                    if triclinic not in (0, 1):
                        raise DumpFormatError(f"{path}: byte {fh.tell()}: timestep {step}: triclinic flag "
                                              f"{triclinic} (expected 0 or 1; general triclinic dumps are not read)")
                    unpack("<6i")  # boundary flags
                    box6 = unpack("<6d")
                    tilt = unpack("<3d") if triclinic else (0.0, 0.0, 0.0)
                    (size_one,) = unpack("<i")
                    if not 1 <= size_one <= 4096:
                        raise DumpFormatError(f"{path}: byte {fh.tell()}: timestep {step}: {size_one} columns "
                                              "(expected 1 to 4096); corrupted")
                    names = None
                    if magic is not None and revision > 1:
                        (ulen,) = unpack("<i")
                        read(ulen, "unit-style length", 4096)
                        (flag,) = unpack("<b")
                        if flag:
                            unpack("<d")
                        (clen,) = unpack("<i")
                        names = read(clen, "column-names length", 65536).decode(errors="replace").split()
                    (nchunk,) = unpack("<i")
                    left = natoms * size_one
                    parts = []
                    for _ in range(read_count(nchunk, path, fh, step)):
                        (nval,) = unpack("<i")
                        raw = read(8 * nval, "chunk length in bytes", 8 * left)
                        parts.append(np.frombuffer(raw, dtype="<f8"))
                        left -= nval
                        self.bytes_read += 8 * nval + 4
                except EOFError:
                    self._drop(path, step, "the file ends inside this frame")
                    return
                if names is None:
                    raise DumpFormatError(f"{path}: step {step}: binary dump without column names "
                                          "(written by a LAMMPS older than 2021); convert it with binary2txt")
                if len(names) != size_one:
                    raise DumpFormatError(f"{path}: step {step}: {len(names)} column names for {size_one} columns")
                _check_names(names, f"{path}: timestep {step}", "column names")
                got = sum(len(x) for x in parts)
                if first_names is None:
                    first_names = names
                why = None
                if names != first_names:   # the chunks were read: the next frame can still be
                    why = (f"its column names ({' '.join(names)}) differ from the file's first frame's "
                           f"({' '.join(first_names)})")
                elif got != natoms * size_one:
                    why = (f"the atom count {natoms} needs {natoms} x {size_one} = {natoms * size_one} values, "
                           f"but the frame's chunks hold {got}")
                if why is not None:
                    if not self.skip_bad_frames:
                        raise DumpFormatError(f"{path}: timestep {step}: {why} (--skip-bad-frames drops such "
                                              "frames and counts them)")
                    warnings.warn(f"dropped: {path}: timestep {step}: {why}", BadFrameWarning, stacklevel=3)
                    self.dropped.append(Dropped(str(path), step, why))
                    continue
                data = np.concatenate(parts) if parts else np.empty(0)
                data = data.reshape(natoms, size_one)
                index, negated = _resolve(names, self.columns, self.required, str(path), step)
                bounds = np.array([[box6[0], box6[1], tilt[0]], [box6[2], box6[3], tilt[1]],
                                   [box6[4], box6[5], tilt[2]]])
                box = self._box(bounds, bool(triclinic), data, index, path, step)
                yield Frame(step, box, _columns(data, index, negated), str(path), self.kind, None, data)

    @staticmethod
    def _exact(fh, data: bytes, n: int) -> bytes:
        if len(data) != n:
            raise EOFError(data)
        return data


def read_count(nchunk: int, path, fh, step) -> int:
    """The number of data chunks of a binary frame (one per writing process)."""
    if not 0 <= nchunk <= 1 << 24:
        raise DumpFormatError(f"{path}: byte {fh.tell()}: timestep {step}: {nchunk} data chunks "
                              "(expected 0 to 2^24, one per writing process); corrupted")
    return nchunk


class PairingRestart(Exception):
    """Raised by :class:`FramePairs` when frames in another order than assumed lost a partner:
    the caller re-reads with ``evict=False``."""


@dataclass
class FramePairs:
    """Pairs (grain frame, contact frame) with equal timesteps, whatever the order of either set;
    with one reader, (frame, None) or (None, frame).

    Frames are read from whichever set is behind. While a set's timesteps increase, frames of the
    other set that it has passed can never be matched: they are released and counted as
    unmatched, so memory holds a frame or two. If a set then goes back in time to a timestep whose
    partner was released, :class:`PairingRestart` is raised and the caller reads again with
    ``evict=False``, which keeps unmatched frames until the end (memory grows with the disorder).
    Pairs come in reading order, not necessarily by timestep. Frames present in only one set are
    counted in ``unmatched`` and their timesteps listed in ``unmatched_steps``.
    """

    grains: DumpReader | None
    contacts: DumpReader | None
    evict: bool = True
    unmatched: dict = field(default_factory=lambda: {"grains": 0, "contacts": 0})
    unmatched_steps: dict = field(default_factory=lambda: {"grains": [], "contacts": []})

    def __iter__(self):
        self.unmatched = {"grains": 0, "contacts": 0}
        self.unmatched_steps = {"grains": [], "contacts": []}
        if self.grains is None or self.contacts is None:
            for f in (self.grains or self.contacts):
                yield (f, None) if self.contacts is None else (None, f)
            return
        sides = ("grains", "contacts")
        its = {"grains": iter(self.grains), "contacts": iter(self.contacts)}
        pending: dict = {"grains": {}, "contacts": {}}
        released: dict = {"grains": set(), "contacts": set()}
        last = {"grains": -math.inf, "contacts": -math.inf}
        rising = {"grains": True, "contacts": True}
        live = {"grains": True, "contacts": True}

        def release(side, step):
            self.unmatched[side] += 1
            self.unmatched_steps[side].append(step)

        while live["grains"] or live["contacts"]:
            side = min((s for s in sides if live[s]), key=lambda s: last[s])
            other = "contacts" if side == "grains" else "grains"
            f = next(its[side], None)
            if f is None:
                live[side] = False
                continue
            if f.step < last[side]:
                rising[side] = False
            last[side] = f.step
            if f.step in pending[other]:
                g = pending[other].pop(f.step)
                yield (f, g) if side == "grains" else (g, f)
            elif f.step in released[other]:
                raise PairingRestart(f.step)
            elif live[other] or not self.evict:
                pending[side][f.step] = f
            else:
                release(side, f.step)
            if self.evict and rising[side]:
                for step in [t for t in pending[other] if t < f.step]:
                    del pending[other][step]
                    released[other].add(step)
                    release(other, step)
        for side in sides:
            for step in pending[side]:
                release(side, step)
