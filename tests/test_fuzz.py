"""Property-based fuzzing of what users hand to shearcell: dumps (text, gzip, LAMMPS binary) from a
real run, scenes and workflow configs, mutated (truncation, counts, columns, boxes, ids, values,
timesteps, lines, encodings, compression, sizes).

Every mutation must end one of three ways, in at most TIME_BOUND seconds and MEMORY_BOUND_MB of
traced memory (tracemalloc: NumPy arrays and bytearrays included):

- refused: a ShearcellError whose message names the file and a place in it (line, timestep,
  byte, field);
- dropped and counted: the analysis goes on without the frames it says it dropped, and every
  frame it keeps has exactly the numbers of the same frame of the unmutated input;
- the same numbers as the unmutated input (a mutation the analysis does not read, frames
  reordered, CRLF line ends, ...).

Never a traceback. The budget here is small and deterministic (derandomize); a longer search:

    SHEARCELL_FUZZ_EXAMPLES=5000 pytest tests/test_fuzz.py

Every failure found becomes a case of REGRESSIONS (or a test in test_bad_input.py).
"""
from __future__ import annotations

import gzip
import math
import os
import re
import signal
import struct
import tracemalloc
import warnings
from contextlib import contextmanager

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import TINY, scene_dict
from dumpwriter import text_copies
from shearcell.analysis.driver import analyse
from shearcell.analysis.errors import ShearcellError
from shearcell.analysis.readers import DumpReader
from shearcell.check import check_scene
from shearcell.deck import render
from shearcell.plan import job_resources
from shearcell.run import run_deck
from shearcell.scene import Scene, check_workflow_configfiles, load_config
from shearcell.sweep import expand_config
from shearcell.volume import output_volume

#: a case taking longer than this is a hang (one analysis of the fixture takes about a second)
TIME_BOUND = 60
#: a case tracing more than this is memory taken from a count (the fixture's dumps are ~0.5 MB)
MEMORY_BOUND_MB = 200
#: examples per property: small in the suite, SHEARCELL_FUZZ_EXAMPLES for a long search
EXAMPLES = int(os.environ.get("SHEARCELL_FUZZ_EXAMPLES", "0"))
FUZZ = settings(max_examples=EXAMPLES or 12, derandomize=True, deadline=None, database=None,
                suppress_health_check=list(HealthCheck))
#: the per-frame numbers compared with the unmutated input's
KEYS = ("N", "V", "n_pairs", "phi", "P", "P_yy", "tau", "mu", "T", "Z", "d_mean", "s_a")
#: a place in a file, as the messages name it
PLACE = re.compile(r"line \d+|timesteps? -?\d+|step -?\d+|byte \d+|row \d+|frame|field|'[\w.]+'|\bkey\b|\d+ bytes")
SHEAR_RATE = 0.1


class CaseTimeout(Exception):
    pass


@contextmanager
def bounded():
    """TIME_BOUND (SIGALRM) and MEMORY_BOUND_MB (tracemalloc peak) around one case."""
    def alarm(signum, frame):
        raise CaseTimeout(f"more than {TIME_BOUND} s")
    old = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, TIME_BOUND)
    tracemalloc.start()
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, old)
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    assert peak < MEMORY_BOUND_MB, f"{peak:.0f} MB traced"


# --- the corpus: one short real run --------------------------------------------------------------
@pytest.fixture(scope="module")
def corpus(tmp_path_factory):
    """A short 2D sheared run with grain forces: grains.bin, contacts.txt, their text copies and
    the analysis of the unmutated files, frame by frame."""
    out = tmp_path_factory.mktemp("fuzz")
    s = Scene.from_dict(scene_dict(
        N=100, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.1},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, out)
    text_copies(out, type_column=True)     # a column the analysis does not read
    ref = analyse(out / "g.txt", out / "c.txt", shear_rate=SHEAR_RATE)
    rows = {int(t): {k: ref.table[k][i] for k in KEYS if k in ref.table} for i, t in enumerate(ref.table["step"])}
    assert len(rows) >= 5
    return {"dir": out, "rows": rows, "scene": s}


def judge(run, names, truncated: bool = False):
    """run() under the bounds; the outcome: 'refused', 'dropped' or 'same', else an AssertionError."""
    with bounded(), warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            res = run()
        except ShearcellError as exc:
            msg = str(exc)
            assert any(n in msg for n in names), f"the message names no file: {msg}"
            assert PLACE.search(msg), f"the message names no place in the file: {msg}"
            assert "Traceback" not in msg
            return "refused"
    return res


def check_numbers(res, rows, truncated: bool) -> str:
    """Every frame kept has the unmutated frame's numbers; frames missing are dropped and counted
    (or cut off with the file)."""
    steps = [int(t) for t in res.table["step"]]
    assert len(set(steps)) == len(steps)
    for i, t in enumerate(steps):
        assert t in rows, f"timestep {t} is not one of the input's"
        for k, v in rows[t].items():
            got = res.table[k][i]
            assert (got == v) or (isinstance(v, float) and math.isnan(v) and math.isnan(got)), \
                f"timestep {t}: {k} = {got!r}, unmutated {v!r}"
    missing = set(rows) - set(steps)
    frames = res.summary["frames"]
    if not missing:
        return "same"
    counted = frames["dropped"] + sum(frames["unmatched"].values())
    assert counted > 0 or truncated, f"timesteps {sorted(missing)} left out without being counted"
    return "dropped"


# --- text dump mutations -------------------------------------------------------------------------
BAD_VALUES = ["nan", "inf", "-inf", "1e999", "abc", "", "1,5", "--1", "0x10", "1e", "NaN"]
BAD_COUNTS = ["-1", "0", "abc", "1e9", "", "9" * 30, str(10 ** 7), str(10 ** 9), str(10 ** 18), str(2 ** 31), "-999999999999"]


def frames_of(ls):
    heads = [i for i, x in enumerate(ls) if x.startswith(b"ITEM: TIMESTEP")]
    return list(zip(heads, heads[1:] + [len(ls)]))


@st.composite
def text_mutation(draw, data: bytes):
    """One mutation of a text dump's bytes; returns (new bytes, whether it cut the file short)."""
    ls = data.split(b"\n")[:-1]
    fr = frames_of(ls)
    a, b = fr[draw(st.integers(0, len(fr) - 1))]
    names = ls[a + 8].split()[2:]
    rows = list(range(a + 9, b))
    kind = draw(st.sampled_from(["truncate", "count", "rename", "drop_name", "box", "id", "value", "timestep",
                                 "delete_line", "duplicate_line", "swap_frames", "crlf", "bytes", "tabs", "append"]))
    truncated = False
    if kind == "truncate":
        return data[:draw(st.integers(0, len(data) - 1))], True
    if kind == "count":
        n = int(ls[a + 3])
        ls[a + 3] = draw(st.one_of(st.sampled_from(BAD_COUNTS), st.integers(-3, n + 3).map(str))).encode()
    elif kind == "rename":
        i = draw(st.integers(0, len(names) - 1))
        names[i] = draw(st.one_of(st.sampled_from(names), st.sampled_from([b"vx2", b"x ", b"", b"\xff"])))
        ls[a + 8] = b" ".join(ls[a + 8].split()[:2] + names)
    elif kind == "drop_name":
        names.pop(draw(st.integers(0, len(names) - 1)))
        ls[a + 8] = b" ".join(ls[a + 8].split()[:2] + names)
    elif kind == "box":
        k = a + 5 + draw(st.integers(0, 2))
        t = ls[k].split()
        j = draw(st.integers(0, len(t) - 1))
        t[j] = draw(st.one_of(st.sampled_from([b"nan", b"inf", b"abc", b"1e999"]),
                              st.sampled_from([0.5, 1.1, -1.0, 2.0]).map(lambda f: repr(float(t[j]) * f + f).encode())))
        ls[k] = b" ".join(t)
    elif kind in ("id", "value") and rows:
        r = draw(st.sampled_from(rows))
        t = ls[r].split()
        id_cols = [i for i, n in enumerate(names) if n in (b"id", b"id1", b"id2")]
        if kind == "id":
            j = draw(st.sampled_from(id_cols))
            other = ls[draw(st.sampled_from(rows))].split()[j]
            t[j] = draw(st.one_of(st.sampled_from([b"0", b"-3", b"7.5", b"nan", b"2147483648", b"99999"]),
                                  st.just(other), st.just(t[1 - j] if len(id_cols) == 2 else b"0")))
        else:
            j = draw(st.integers(0, len(t) - 1))
            bad = BAD_VALUES + (["0", "-0.5"] if names[j] in (b"radius", b"mass") else [])
            t[j] = draw(st.sampled_from(bad)).encode()
        ls[r] = b" ".join(t)
    elif kind == "timestep":
        others = [ls[x + 1] for x, _ in fr]
        ls[a + 1] = draw(st.one_of(st.sampled_from(others), st.sampled_from([b"-1", b"abc", b"1e5", b"", b"9" * 25])))
    elif kind == "delete_line":
        k = draw(st.integers(0, len(ls) - 1))
        truncated = k == len(ls) - 1
        del ls[k]
    elif kind == "duplicate_line":
        k = draw(st.integers(0, len(ls) - 1))
        ls.insert(k, ls[k])
    elif kind == "swap_frames":
        order = draw(st.permutations(range(len(fr))))
        ls = [line for k in order for line in ls[fr[k][0]:fr[k][1]]]
    elif kind == "crlf":
        return data.replace(b"\n", b"\r\n"), False
    elif kind == "tabs":
        return data.replace(b" ", b"\t"), False
    elif kind == "bytes":
        at = draw(st.integers(0, len(data) - 1))
        junk = draw(st.sampled_from([b"\xff", b"\x00", b"\xef\xbb\xbf", "é".encode("latin-1"), b"\n", b"ITEM: "]))
        return data[:at] + junk + data[at + draw(st.integers(0, 2)):], False
    elif kind == "append":
        return data + draw(st.sampled_from([b"ITEM: TIMESTEP\n", b"garbage\n", b"\x00" * 100, data[:200]])), True
    return b"\n".join(ls) + b"\n", truncated


@st.composite
def compressed(draw, data: bytes, truncated: bool):
    """The mutated text as gzip, sometimes with its compressed stream cut or corrupted."""
    gz = gzip.compress(data, mtime=0)
    what = draw(st.sampled_from(["none", "none", "cut", "flip", "append", "two_members"]))
    if what == "cut":
        return gz[:draw(st.integers(0, len(gz) - 1))], True
    if what == "flip":
        at = draw(st.integers(0, len(gz) - 1))
        return gz[:at] + bytes([gz[at] ^ draw(st.integers(1, 255))]) + gz[at + 1:], True
    if what == "append":
        return gz + b"garbage", truncated
    if what == "two_members":
        half = len(data) // 2
        return gzip.compress(data[:half], mtime=0) + gzip.compress(data[half:], mtime=0), truncated
    return gz, truncated


@given(st.data())
@FUZZ
def test_fuzz_text_and_gzip_dumps(corpus, tmp_path_factory, data):
    d = corpus["dir"]
    side = data.draw(st.sampled_from(["grains", "contacts"]), label="side")
    src = d / ("g.txt" if side == "grains" else "c.txt")
    raw, truncated = data.draw(text_mutation(src.read_bytes()), label="mutation")
    gz = data.draw(st.booleans(), label="gzip")
    work = tmp_path_factory.mktemp("t")
    name = ("g" if side == "grains" else "c") + (".txt.gz" if gz else ".txt")
    if gz:
        raw, truncated = data.draw(compressed(raw, truncated), label="compression")
    (work / name).write_bytes(raw)
    g, c = (work / name, d / "c.txt") if side == "grains" else (d / "g.txt", work / name)
    skip = data.draw(st.booleans(), label="skip_bad_frames")
    unmatched = data.draw(st.booleans(), label="allow_unmatched")
    res = judge(lambda: analyse(g, c, shear_rate=SHEAR_RATE, skip_bad_frames=skip, allow_unmatched=unmatched),
                [name], truncated)
    if res != "refused":
        check_numbers(res, corpus["rows"], truncated)


# --- binary dump mutations -----------------------------------------------------------------------
def binary_fields(raw: bytes):
    """Offsets and formats of every header field of each frame of a LAMMPS binary dump."""
    out, pos = [], 0
    while pos < len(raw):
        f = {}
        (step,) = struct.unpack_from("<q", raw, pos)
        f["magic_len"] = (pos, "<q")
        pos += 8 + -step
        f["endian"], f["revision"] = (pos, "<i"), (pos + 4, "<i")
        pos += 8
        f["step"] = (pos, "<q")
        f["natoms"] = (pos + 8, "<q")
        (natoms,) = struct.unpack_from("<q", raw, pos + 8)
        pos += 16
        f["triclinic"] = (pos, "<i")
        (tri,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + 24
        f["box"] = (pos, "<d")
        pos += 48 + (24 if tri else 0)
        f["size_one"] = (pos, "<i")
        pos += 4
        f["ulen"] = (pos, "<i")
        (ulen,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + ulen
        f["flag"] = (pos, "<b")
        (flag,) = struct.unpack_from("<b", raw, pos)
        pos += 1 + (8 if flag else 0)
        f["clen"] = (pos, "<i")
        (clen,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + clen
        f["nchunk"] = (pos, "<i")
        (nchunk,) = struct.unpack_from("<i", raw, pos)
        pos += 4
        f["nval"] = (pos, "<i")
        (nval,) = struct.unpack_from("<i", raw, pos)
        f["value"] = (pos + 4, "<d")
        f["nvalues"] = nval
        for _ in range(nchunk):
            (n,) = struct.unpack_from("<i", raw, pos)
            pos += 4 + 8 * n
        f["end"] = pos
        out.append(f)
    return out


@st.composite
def binary_mutation(draw, raw: bytes):
    fr = binary_fields(raw)
    k = draw(st.integers(0, len(fr) - 1))
    f = fr[k]
    kind = draw(st.sampled_from(["field", "field", "box", "value", "truncate", "delete", "append", "swap"]))
    if kind == "truncate":
        return raw[:draw(st.integers(0, len(raw) - 1))], True
    if kind == "delete":
        at = draw(st.integers(0, len(raw) - 1))
        return raw[:at] + raw[at + draw(st.integers(1, 64)):], True
    if kind == "append":
        return raw + draw(st.sampled_from([b"\x00" * 7, b"\xff" * 16, raw[:100]])), True
    if kind == "swap":
        starts = [0] + [x["end"] for x in fr]
        parts = [raw[starts[i]:starts[i + 1]] for i in range(len(fr))]
        order = draw(st.permutations(range(len(fr))))
        return b"".join(parts[i] for i in order), False
    out = bytearray(raw)
    if kind == "box":
        at = f["box"][0] + 8 * draw(st.integers(0, 5))
        (v,) = struct.unpack_from("<d", out, at)
        struct.pack_into("<d", out, at, draw(st.sampled_from([math.nan, math.inf, v * 1.1 + 1.0, -v - 1.0, 1e300])))
        return bytes(out), False
    if kind == "value":
        at = f["value"][0] + 8 * draw(st.integers(0, f["nvalues"] - 1))
        struct.pack_into("<d", out, at, draw(st.sampled_from([math.nan, math.inf, -math.inf])))
        return bytes(out), False
    name = draw(st.sampled_from(["magic_len", "endian", "revision", "step", "natoms", "triclinic", "size_one",
                                 "ulen", "flag", "clen", "nchunk", "nval"]))
    at, fmt = f[name]
    (v,) = struct.unpack_from(fmt, out, at)
    lim = {"<q": 2 ** 63 - 1, "<i": 2 ** 31 - 1, "<b": 127}[fmt]
    new = draw(st.sampled_from([v - 1, v + 1, 0, -1, 2, -v, lim, -lim - 1, 10 ** 9 % lim, 10 ** 18 % lim]))
    struct.pack_into(fmt, out, at, max(-lim - 1, min(lim, new)))
    return bytes(out), name == "nchunk"


@given(st.data())
@FUZZ
def test_fuzz_binary_dumps(corpus, tmp_path_factory, data):
    d = corpus["dir"]
    raw, truncated = data.draw(binary_mutation((d / "grains.bin").read_bytes()), label="mutation")
    work = tmp_path_factory.mktemp("b")
    (work / "g.bin").write_bytes(raw)
    skip = data.draw(st.booleans(), label="skip_bad_frames")
    unmatched = data.draw(st.booleans(), label="allow_unmatched")
    res = judge(lambda: analyse(work / "g.bin", d / "c.txt", shear_rate=SHEAR_RATE, skip_bad_frames=skip,
                                allow_unmatched=unmatched), ["g.bin"], truncated)
    if res != "refused":
        check_numbers(res, corpus["rows"], truncated)


# --- scenes and workflow configs -----------------------------------------------------------------
BAD_LEAVES = [-1, 0, 1e308, 1e-320, "abc", None, [], {}, True, 2 ** 63, 10 ** 400, float("nan"), float("inf"),
              "1e9", 1e9, 1e12, -1e-9, "", "a\nb"]


def leaves(d, path=()):
    if isinstance(d, dict):
        for k, v in d.items():
            yield from leaves(v, path + (k,))
    elif isinstance(d, list):
        for i, v in enumerate(d):
            yield from leaves(v, path + (i,))
    else:
        yield path


def set_path(d, path, value):
    for k in path[:-1]:
        d = d[k]
    d[path[-1]] = value


@st.composite
def yaml_mutation(draw, doc: dict):
    """A YAML text: doc with a leaf changed, or its text mutated (repeated key, alias bomb, cut,
    bytes, nesting, size)."""
    import copy
    kind = draw(st.sampled_from(["leaf", "leaf", "leaf", "repeat", "bomb", "cut", "bytes", "deep", "huge", "key"]))
    doc = copy.deepcopy(doc)
    if kind in ("leaf", "key"):
        paths = list(leaves(doc))
        path = draw(st.sampled_from(paths))
        if kind == "leaf":
            value = draw(st.one_of(st.sampled_from(BAD_LEAVES), st.floats(allow_nan=True), st.integers(-10 ** 20, 10 ** 20)))
            set_path(doc, path, value)
        else:
            parent = doc
            for k in path[:-1]:
                parent = parent[k]
            if isinstance(parent, dict):
                parent[draw(st.sampled_from(["colour", "N ", "__proto__", "dimension", "x" * 300]))] = 1
        try:
            return yaml.safe_dump(doc, sort_keys=False, allow_unicode=True)
        except (ValueError, OverflowError):
            return yaml.safe_dump(doc, sort_keys=False)
    text = yaml.safe_dump(doc, sort_keys=False)
    if kind == "repeat":
        first = text.split(":")[0]
        return text + f"{first}: 3\n"
    if kind == "bomb":
        out = ["lol0: &l0 [x, x, x, x, x, x, x, x, x, x]"]
        out += [f"lol{k}: &l{k} [{', '.join([f'*l{k - 1}'] * 10)}]" for k in range(1, draw(st.integers(2, 12)))]
        return text + "\n".join(out) + "\n"
    if kind == "cut":
        return text[:draw(st.integers(0, len(text)))]
    if kind == "bytes":
        at = draw(st.integers(0, len(text)))
        return text[:at] + draw(st.sampled_from(["\t", "\x00", "&a", "*a", "!!python/object:os.system", "{", "\ufeff", "%"])) + text[at:]
    if kind == "deep":
        n = draw(st.integers(20, 200))
        return text + "deep: " + "[" * n + "]" * n + "\n"
    return text + "big: [" + ", ".join(["1"] * draw(st.integers(10 ** 4, 10 ** 5))) + "]\n"


def write_text(path, text: str):
    try:
        path.write_text(text, encoding="utf-8")
    except UnicodeEncodeError:
        path.write_bytes(text.encode("utf-8", "surrogateescape"))
    return path


@given(st.data())
@FUZZ
def test_fuzz_scenes(tmp_path_factory, data):
    """A scene file, mutated: refused naming the file (and line or field), or a scene that check,
    the output volume and the batch resources take without a traceback."""
    base = scene_dict(observables=["rheology", "correlations"], correlation={"l_max": 4})
    if data.draw(st.booleans(), label="walls"):
        base.update(geometry="walls")
    path = write_text(tmp_path_factory.mktemp("s") / "scene.yaml", data.draw(yaml_mutation(base), label="scene"))

    def run():
        s = Scene.from_file(path)
        check_scene(s)
        output_volume(s)
        job_resources(s)
        return "taken"
    judge(run, ["scene.yaml"])



@given(st.data())
@FUZZ
def test_fuzz_workflow_configs(tmp_path_factory, data):
    """A workflow config, mutated: what the Snakefile does with it (load_config, then the sweep's
    expansion) and the reanalysis workflow's check refuse it naming the file, or take it."""
    path = write_text(tmp_path_factory.mktemp("w") / "config.yaml", data.draw(yaml_mutation(TINY), label="config"))

    def run():
        check_workflow_configfiles([str(path)])
        for s in expand_config(load_config([str(path)]), str(path)).values():
            check_scene(s)
        return "taken"
    judge(run, ["config.yaml"])


# --- what the fuzzer found, kept ------------------------------------------------------------------
def test_bounds_hold_for_a_count_of_a_billion(corpus, tmp_path):
    """The bounds themselves: a frame declaring 10^9 atoms is refused within MEMORY_BOUND_MB."""
    ls = (corpus["dir"] / "g.txt").read_bytes().split(b"\n")
    ls[3] = b"1000000000"
    (tmp_path / "g.txt").write_bytes(b"\n".join(ls))
    assert judge(lambda: list(DumpReader(tmp_path / "g.txt")), ["g.txt"]) == "refused"


def test_a_scene_of_many_values_is_refused_quickly(tmp_path):
    """Found by the fuzzer: 10^4 to 10^5 values in a scene took minutes of PyYAML parsing on a loaded
    machine; at most MAX_EVENTS are read, with libyaml."""
    from shearcell.scene import MAX_EVENTS
    text = yaml.safe_dump(scene_dict(), sort_keys=False)
    write_text(tmp_path / "scene.yaml", text + "big: [" + ", ".join(["1"] * 60000) + "]\n")
    assert judge(lambda: Scene.from_file(tmp_path / "scene.yaml"), ["scene.yaml"]) == "refused"
    with pytest.raises(ShearcellError, match=rf"scene.yaml: line 21: more than {MAX_EVENTS} values"):
        Scene.from_file(tmp_path / "scene.yaml")


def test_an_empty_grain_dump_is_named(corpus, tmp_path):
    """Found by the fuzzer: an empty grain dump gave 'dumps: no frames to analyse', naming no file."""
    (tmp_path / "g.txt").write_bytes(b"")
    for unmatched in (False, True):
        with pytest.raises(ShearcellError, match=r"g.txt") as exc:
            analyse(tmp_path / "g.txt", corpus["dir"] / "c.txt", allow_unmatched=unmatched)
        assert "c.txt" in str(exc.value)


def test_a_grain_box_changed_names_the_grain_file(corpus, tmp_path):
    """Found by the fuzzer: a grain frame's box changed in the binary dump was refused naming only
    the contact file."""
    raw = bytearray((corpus["dir"] / "grains.bin").read_bytes())
    at = binary_fields(bytes(raw))[0]["box"][0]
    (v,) = struct.unpack_from("<d", raw, at)
    struct.pack_into("<d", raw, at, v - 1.5)
    (tmp_path / "g.bin").write_bytes(bytes(raw))
    with pytest.raises(ShearcellError, match=r"c.txt: timestep \d+: its box differs from that of the grain frame "
                                             r"in .*g.bin: lx = [\d.]+ \(grain frame: [\d.]+\)"):
        analyse(tmp_path / "g.bin", corpus["dir"] / "c.txt")


@pytest.mark.parametrize("junk, expected", [
    ("\x00", r"scene.yaml: line 3: character #x0000 is not allowed in YAML"),
    (None, r"scene.yaml: \d+ bytes, larger than 256 KiB"),
])
def test_a_scene_with_a_nul_byte_or_too_large_names_line_or_size(tmp_path, junk, expected):
    """Found by the fuzzer: a NUL character gave 'scene.yaml:: not valid YAML (...)' (no line), and a
    file over the size limit named no size."""
    text = yaml.safe_dump(scene_dict(), sort_keys=False)
    lines = text.splitlines(keepends=True)
    text = "".join(lines[:2] + [lines[2][:3] + junk + lines[2][3:]] + lines[3:]) if junk else text + "#" * (300 << 10)
    write_text(tmp_path / "scene.yaml", text)
    with pytest.raises(ShearcellError, match=expected):
        Scene.from_file(tmp_path / "scene.yaml")


@pytest.mark.parametrize("src, item, old, new", [
    ("c.txt", b"ITEM: ENTRIES", b"dx", b"vx2"),     # one frame's contacts rebuilt from positions: P off by 4e-6
    ("g.txt", b"ITEM: ATOMS", b"radius", b"vx2"),   # 'dumps: step N: columns differ' named no file
])
def test_a_frame_with_other_columns_than_the_first_is_refused_or_dropped(corpus, tmp_path, src, item, old, new):
    """Found by the fuzzer: a frame whose header has other columns than the file's first frame."""
    d = corpus["dir"]
    ls = (d / src).read_bytes().split(b"\n")
    heads = [i for i, x in enumerate(ls) if x.startswith(item)]
    ls[heads[1]] = ls[heads[1]].replace(b" " + old + b" ", b" " + new + b" ")
    (tmp_path / src).write_bytes(b"\n".join(ls))
    g, c = (tmp_path / src, d / "c.txt") if src == "g.txt" else (d / "g.txt", tmp_path / src)
    step = int(ls[heads[1] - 7])
    with pytest.raises(ShearcellError, match=rf"{src}: line {heads[1] + 1}: timestep {step}: its {item.decode()} "
                                             rf"header \(.*\) differs from the file's first frame's"):
        analyse(g, c, shear_rate=SHEAR_RATE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = analyse(g, c, shear_rate=SHEAR_RATE, skip_bad_frames=True)
    assert [x["step"] for x in res.summary["frames"]["dropped_detail"]] == [step]
    assert check_numbers(res, corpus["rows"], False) == "dropped"


def test_files_of_a_glob_with_other_quantities_name_the_files(corpus, tmp_path):
    """The same across the files of a glob (each with its own first frame): refused naming the files."""
    ls = (corpus["dir"] / "g.txt").read_bytes().split(b"\n")[:-1]
    fr = frames_of(ls)
    for k, (a, b) in enumerate(fr[:2]):
        part = ls[a:b]
        if k == 1:   # no mass: no density, no kinetic stress from this file's frame
            names = part[8].split()[2:]
            j = names.index(b"mass")
            part = part[:8] + [b"ITEM: ATOMS " + b" ".join(names[:j] + names[j + 1:])] + [
                b" ".join(x.split()[:j] + x.split()[j + 1:]) for x in part[9:]]
        (tmp_path / f"g.{k}.txt").write_bytes(b"\n".join(part) + b"\n")
    with pytest.raises(ShearcellError, match=r"g.0.txt \.\.\. and .*c.txt: timestep \d+: the frame's quantities"):
        analyse(str(tmp_path / "g.*.txt"), corpus["dir"] / "c.txt", shear_rate=SHEAR_RATE, allow_unmatched=True)
