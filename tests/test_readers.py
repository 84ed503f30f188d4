"""Readers: formats agree, MDAnalysis agrees, truncation and corruption behave as specified,
renamed and reordered columns give the same summary, and memory does not grow with file length."""
import gzip
import json
import re
import subprocess
import tracemalloc
import warnings

import numpy as np
import pytest

from shearcell.analysis.driver import analyse, analyse_rundir
from shearcell.analysis.readers import DumpFormatError, DumpReader, TruncatedDumpWarning
from shearcell.deck import render
from shearcell.engine import find_executable
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict

FORMATS_DECK = """
units lj
dimension 2
atom_style sphere
boundary p p p
comm_modify vel yes
region box prism 0 20 0 16 -0.5 0.5 3.0 0 0
create_box 1 box
create_atoms 1 random 120 4242 NULL overlap 1.2 maxtry 1000
set group all diameter 1.0
set group all density/disc 1.0
pair_style gran/hooke/history 1e4 3000 10 5 0.5 1
pair_coeff * *
timestep 0.001
fix e2d all enforce2d
fix nve all nve/sphere disc
fix shear all deform 1 xy erate 0.5 remap v flip yes
velocity all create 1.0 1 dist uniform
dump t all custom 40 g.txt id type radius mass x y z vx vy vz fx fy fz
dump_modify t format float %.17g
dump b all custom 40 g.bin id type radius mass x y z vx vy vz fx fy fz
dump z all custom 40 g.txt.gz id type radius mass x y z vx vy vz fx fy fz
dump_modify z format float %.17g
dump p all custom 40 per.*.txt id type radius mass x y z vx vy vz fx fy fz
dump_modify p format float %.17g
run 400
"""


@pytest.fixture(scope="module")
def formats(tmp_path_factory):
    d = tmp_path_factory.mktemp("formats")
    (d / "in.formats").write_text(FORMATS_DECK)
    subprocess.run([find_executable("lmp"), "-in", "in.formats", "-log", "none", "-screen", "none"],
                   cwd=d, check=True)
    return d


def frames(spec, **kw):
    return list(DumpReader(spec, **kw))


def test_text_gzip_binary_and_per_step_files_agree(formats):
    ref = frames(formats / "g.txt")
    assert len(ref) == 11 and ref[3].box.xy != 0
    for other in (frames(formats / "g.bin"), frames(formats / "g.txt.gz"), frames(str(formats / "per.*.txt"))):
        assert [f.step for f in other] == [f.step for f in ref]
        for a, b in zip(ref, other):
            assert a.box == b.box
            for k in a.columns:
                assert np.array_equal(a[k], b[k]), k


def test_mdanalysis_reads_the_same_positions_box_and_ids(formats):
    import MDAnalysis as mda
    u = mda.Universe(str(formats / "g.txt"), format="LAMMPSDUMP", lammps_coordinate_convention="unscaled")
    ours = frames(formats / "g.bin")
    assert len(u.trajectory) == len(ours)
    for ts, f in zip(u.trajectory, ours):
        order = np.argsort(f["id"])
        np.testing.assert_array_equal(u.atoms.ids, f["id"][order].astype(int))
        np.testing.assert_allclose(u.atoms.positions[:, 0], f["x"][order] - f.box.xlo, rtol=0, atol=2e-5)
        np.testing.assert_allclose(u.atoms.positions[:, 1], f["y"][order] - f.box.ylo, rtol=0, atol=2e-5)
        # MDAnalysis's box: lengths and angles of the same edge vectors
        a = np.array([f.box.lx, 0, 0])
        b = np.array([f.box.xy, f.box.ly, 0])
        gamma = np.degrees(np.arccos(a @ b / (np.linalg.norm(a) * np.linalg.norm(b))))
        np.testing.assert_allclose(ts.dimensions[[0, 1, 5]], [f.box.lx, np.linalg.norm(b), gamma], rtol=1e-6)


def test_box_minimum_image_matches_brute_force(formats):
    f = frames(formats / "g.txt")[5]
    box = f.box
    rng = np.random.default_rng(3)
    dr = rng.uniform(-30, 30, (2000, 2))
    best = None
    for i in range(-4, 5):
        for j in range(-4, 5):
            cand = dr + i * np.array([box.lx, 0]) + j * np.array([box.xy, box.ly])
            best = cand if best is None else np.where(
                (np.hypot(*cand.T) < np.hypot(*best.T))[:, None], cand, best)
    np.testing.assert_allclose(box.minimum_image(dr), best, atol=1e-12)


def test_truncated_last_frame_is_dropped_with_a_warning(formats, tmp_path):
    text = (formats / "g.txt").read_bytes()
    cut = text[: len(text) - 2000]
    (tmp_path / "cut.txt").write_bytes(cut)
    r = DumpReader(tmp_path / "cut.txt")
    with pytest.warns(TruncatedDumpWarning, match=r"cut.txt: dropped the truncated last frame \(timestep 400\)"):
        got = list(r)
    assert len(got) == 10 and len(r.dropped) == 1 and r.dropped[0].step == 400
    # the reason is decided by the row and column counts of what is left
    text_lines = cut.decode().split("\n")
    head = max(i for i, x in enumerate(text_lines) if x.startswith("ITEM: ATOMS"))
    rows_left = len(text_lines) - head - 1    # the last of them incomplete
    reason = f"the file ends inside row {rows_left} of 120 ({len(text_lines[-1].split())} of 13 columns)"
    assert r.dropped[0].reason == reason
    # through the analysis: counted in the results
    res = analyse(tmp_path / "cut.txt")
    assert res.summary["frames"] == {"read": 10, "dropped": 1, "dropped_detail": [
        {"path": str(tmp_path / "cut.txt"), "step": 400, "reason": reason}],
        "unmatched": {"grains": 0, "contacts": 0}}


def test_truncated_gzip_is_dropped_with_a_warning(formats, tmp_path):
    gz = gzip.compress((formats / "g.txt").read_bytes())
    (tmp_path / "cut.txt.gz").write_bytes(gz[: len(gz) - 300])
    r = DumpReader(tmp_path / "cut.txt.gz")
    with pytest.warns(TruncatedDumpWarning, match="cut.txt.gz: dropped the truncated last frame"):
        got = list(r)
    assert 8 <= len(got) <= 10 and len(r.dropped) == 1


def test_truncated_binary_is_dropped_with_a_warning(formats, tmp_path):
    raw = (formats / "g.bin").read_bytes()
    (tmp_path / "cut.bin").write_bytes(raw[:-100])
    r = DumpReader(tmp_path / "cut.bin")
    with pytest.warns(TruncatedDumpWarning, match=r"timestep 400"):
        assert len(list(r)) == 10


def test_garbage_in_the_middle_names_file_and_line(formats, tmp_path):
    lines = (formats / "g.txt").read_text().splitlines(keepends=True)
    lines[200] = "1 2 3 garbage\n"
    (tmp_path / "bad.txt").write_text("".join(lines))
    with pytest.raises(DumpFormatError, match=r"bad.txt: line 201: .*expected 13 numbers a line"):
        list(DumpReader(tmp_path / "bad.txt"))
    lines = (formats / "g.txt").read_text().splitlines(keepends=True)
    start = lines.index("ITEM: TIMESTEP\n", 10)
    lines[start + 1] = "oops\n"
    (tmp_path / "bad2.txt").write_text("".join(lines))
    with pytest.raises(DumpFormatError, match=rf"bad2.txt: line {start + 2}: expected a timestep"):
        list(DumpReader(tmp_path / "bad2.txt"))


def test_missing_required_column_names_it_and_the_file(formats):
    with pytest.raises(DumpFormatError, match=r"g.txt: step 0: missing required column\(s\) omegaz"):
        list(DumpReader(formats / "g.txt", required=["id", "omegaz"]))


def test_cli_reports_unreadable_dump_without_traceback(formats, tmp_path):
    lines = (formats / "g.txt").read_text().splitlines(keepends=True)
    lines[100] = "nonsense\n"
    (tmp_path / "bad.txt").write_text("".join(lines))
    r = subprocess.run(["shearcell", "analyse", "--grains", str(tmp_path / "bad.txt"), "-o", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr and "line 101" in r.stderr
    assert not (tmp_path / "o" / "summary.json").exists()


def test_streaming_memory_does_not_grow_with_file_length(formats, tmp_path, monkeypatch):
    import shearcell.analysis.readers as readers
    monkeypatch.setattr(readers, "CHUNK", 1 << 16)   # reads much smaller than the files
    one = (formats / "g.txt").read_bytes()        # 11 frames of about 14 kB

    def copies(k):   # the same frames again and again, each copy later in time (a timestep appears once)
        return b"".join(re.sub(rb"ITEM: TIMESTEP\n(\d+)\n", lambda m: b"ITEM: TIMESTEP\n%d\n" % (int(m[1]) + 1000 * i), one)
                        for i in range(k))
    (tmp_path / "long.txt").write_bytes(copies(80))
    (tmp_path / "longer.txt").write_bytes(copies(240))
    peaks = {}
    for name, count in (("long", 880), ("longer", 2640)):
        tracemalloc.start()
        n = sum(1 for _ in DumpReader(tmp_path / f"{name}.txt"))
        peaks[name] = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert n == count
    # three times the file, the same peak: a few frames and a read buffer, never the file
    assert peaks["longer"] < 1.1 * peaks["long"], peaks
    assert peaks["longer"] < 0.1 * (tmp_path / "longer.txt").stat().st_size, peaks


@pytest.fixture(scope="module")
def sheared_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("reanalysis")
    s = Scene.from_dict(scene_dict(
        N=150, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.2},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, out)
    return out


def test_reanalysis_with_renamed_reordered_columns_gives_the_same_summary(sheared_run, tmp_path):
    out = sheared_run
    rate = analyse_rundir(out).summary["shear_rate"]
    original = analyse(out / "grains.bin", out / "contacts.txt", shear_rate=rate).summary
    # rewrite both dumps: columns in another order, under other names, as text
    from dumpwriter import frame_text
    rename_g = {"x": "xu_custom", "vx": "c_vel[1]", "fx": "f_total[1]", "radius": "r"}
    rename_c = {"ftx": "c_pc[5]", "fty": "c_pc[6]", "id1": "patom1", "id2": "patom2"}
    gtext, ctext = [], []
    for f in DumpReader(out / "grains.bin"):
        cols = {rename_g.get(k, k): v for k, v in reversed(list(f.columns.items()))}
        b = f.box
        gtext.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz), b.xy))
    for f in DumpReader(out / "contacts.txt", "entries"):
        cols = {rename_c.get(k, k): v for k, v in reversed(list(f.columns.items()))}
        cols["extra"] = np.zeros(len(f))
        b = f.box
        ctext.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz),
                                b.xy, kind="entries"))
    (tmp_path / "grains.txt").write_text("".join(gtext))
    (tmp_path / "contacts.txt").write_text("".join(ctext))
    mapping = ",".join(f"{k}={v}" for k, v in {**rename_g, **rename_c}.items())
    r = subprocess.run(["shearcell", "analyse", "--grains", str(tmp_path / "grains.txt"),
                        "--contacts", str(tmp_path / "contacts.txt"), "--columns", mapping,
                        "--shear-rate", repr(original["shear_rate"]), "-o", str(tmp_path / "re")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    again = json.loads((tmp_path / "re" / "summary.json").read_text())
    assert set(again["observables"]) == set(original["observables"])
    for k, v in original["observables"].items():
        assert again["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k
    # without the mapping, the missing column is named
    r = subprocess.run(["shearcell", "analyse", "--grains", str(tmp_path / "grains.txt"), "-o", str(tmp_path / "x")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "missing required column(s) x" in r.stderr and "--columns" in r.stderr


def test_contacts_only_and_grains_only_say_what_they_could_not(sheared_run, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        c_only = analyse(contacts=sheared_run / "contacts.txt").summary
        g_only = analyse(grains=sheared_run / "grains.bin").summary
    # contacts alone: the contact stress, named mu_c (never mu: the kinetic part is missing)
    assert "mu_c" in c_only["observables"] and "mu" not in c_only["observables"] and "C" in c_only["not_computed"]
    assert "mu" in c_only["not_computed"] and "kinetic" in c_only["not_computed"]["mu"]
    assert "delta_a" in g_only["observables"] and "mu" in g_only["not_computed"]
    assert "A" in g_only["not_computed"]  # a_i needs P, which needs contacts
    full = analyse_rundir(sheared_run).summary
    # the contact-only stress lacks only the kinetic part
    assert c_only["observables"]["P_yy_c"]["value"] == pytest.approx(full["observables"]["P_yy"]["value"], rel=0.05)


def _x87_precision_control(tmp_path):
    """set(bits) / restore() of the x87 precision control of this process (a 3-line C helper)."""
    import ctypes
    import shutil
    src = tmp_path / "pc.c"
    src.write_text("void set_pc(unsigned short pc) { unsigned short cw; __asm__ volatile (\"fnstcw %0\" : \"=m\"(cw));"
                   " cw = (unsigned short)((cw & ~0x300u) | (pc << 8)); __asm__ volatile (\"fldcw %0\" : : \"m\"(cw)); }\n"
                   "unsigned short get_cw(void) { unsigned short cw; __asm__ volatile (\"fnstcw %0\" : \"=m\"(cw)); return cw; }\n")
    cc = shutil.which("cc") or shutil.which("gcc")
    subprocess.run([cc, "-shared", "-fPIC", "-O1", str(src), "-o", str(tmp_path / "pc.so")], check=True)
    lib = ctypes.CDLL(str(tmp_path / "pc.so"))
    lib.get_cw.restype = ctypes.c_ushort
    return lib


def _random_table(fmt: str):
    import zlib
    rng = np.random.default_rng(zlib.crc32(fmt.encode()))
    a = rng.standard_normal(100000) * 10.0 ** rng.integers(-30, 30, 100000)
    a[::5] = np.round(a[::5])
    return ("\n".join(" ".join(fmt % x for x in a[i:i + 4]) for i in range(0, len(a), 4)) + "\n").encode(), len(a)


def _simd_levels():
    try:
        from shearcell.analysis import _native
    except ImportError:
        return [0]
    best = _native.set_simd(-1)
    return list(range(best + 1))


@pytest.fixture(params=_simd_levels(), ids=lambda lvl: ("portable", "avx2")[lvl])
def simd(request):
    """Each token parser of the C kernel in turn (0 portable, 1 AVX2 where the CPU has it): every
    parser test below runs on each, and each must give float()'s double, bit for bit."""
    from shearcell.analysis import _native
    _native.set_simd(request.param)
    yield request.param
    _native.set_simd(-1)


@pytest.mark.parametrize("fmt", ["%.17g", "%.15g", "%.3e", "%.20f", "%.0f"])
def test_native_parser_stays_exact_when_the_x87_unit_rounds_to_53_bits(fmt, tmp_path, simd):
    """A library that sets the x87 precision control to double (53 bits) takes the long double
    fast paths' extra precision away: the parser notices and sends those tokens to strtod."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built; the NumPy fallback is exact by construction")
    pc = _x87_precision_control(tmp_path)
    text, n = _random_table(fmt)
    ref = np.array([float(t) for t in text.split()])
    saved = pc.get_cw()
    pc.set_pc(2)                                      # 53-bit significand
    try:
        out = np.empty(n)
        rows, used, bad, why = readers._parse_table(text, 4, out, n // 4)
    finally:
        pc.set_pc((saved >> 8) & 3)
    assert pc.get_cw() == saved
    assert (rows, bad) == (n // 4, -1), why
    assert np.array_equal(out, ref) and np.array_equal(np.signbit(out), np.signbit(ref))


@pytest.mark.parametrize("fmt", ["%.17g", "%.16g", "%.15g", "%.6g", "%.3e", "%.20f", "%.0f"])
def test_native_parser_is_correctly_rounded(fmt, simd):
    """Every token parses to exactly the double Python's float() gives (the C fast paths fall
    back to strtod whenever rounding could be ambiguous)."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built; the NumPy fallback is exact by construction")
    import zlib
    rng = np.random.default_rng(zlib.crc32(fmt.encode()))
    a = rng.standard_normal(100000) * 10.0 ** rng.integers(-30, 30, 100000)
    a[::5] = np.round(a[::5])
    text = ("\n".join(" ".join(fmt % x for x in a[i:i + 4]) for i in range(0, len(a), 4)) + "\n").encode()
    out = np.empty(len(a))
    rows, used, bad, why = readers._parse_table(text, 4, out, len(a) // 4)
    assert (rows, used, bad) == (len(a) // 4, len(text), -1), why
    ref = np.array([float(t) for t in text.split()])
    assert np.array_equal(out, ref) and np.array_equal(np.signbit(out), np.signbit(ref))


def test_threaded_parser_gives_the_serial_result_for_any_thread_count(simd):
    """parse_table cut into stretches of lines, one thread each: the same values, rows, bytes
    consumed, first bad line and reason as one thread, for clean text, a row limit inside the
    text, a bad line in either half, too little room, a last line without a newline; and a
    reader's frames are the same whatever parallel.THREADS says (the next test)."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    rng = np.random.default_rng(3)
    a = rng.standard_normal(6 * 40000) * 10.0 ** rng.integers(-5, 5, 6 * 40000)
    lines = [" ".join("%.17g" % x for x in a[i:i + 6]) for i in range(0, len(a), 6)]
    clean = ("\n".join(lines) + "\n").encode()
    cases = {"clean": (clean, 40000), "row limit": (clean, 31234), "more than the text": (clean, 50000)}
    for where in (1000, 20000, 39999):
        bad = list(lines)
        bad[where] = bad[where].rsplit(" ", 1)[0]             # a column short
        cases[f"short row {where}"] = (("\n".join(bad) + "\n").encode(), 40000)
        bad[where] = lines[where].replace(" ", " x", 1)
        cases[f"not a number {where}"] = (("\n".join(bad) + "\n").encode(), 40000)
    cases["no last newline"] = ("\n".join(lines).encode(), 40000)
    cases["empty line"] = (("\n".join(lines[:30000] + [""] + lines[30000:]) + "\n").encode(), 40001)
    for name, (text, max_rows) in cases.items():
        results = {}
        for t in (1, 2, 3, 8):
            for room in (max_rows, 25000):
                out = np.full(room * 6, np.nan)
                r = readers._parse_table(text, 6, out, max_rows, t)
                results.setdefault(room, []).append((r, out[: r[0] * 6].copy()))
        for room, rs in results.items():
            for r, vals in rs[1:]:
                assert r == rs[0][0], (name, room, r, rs[0][0])
                assert np.array_equal(vals, rs[0][1]), (name, room)
    ok = readers._parse_table(clean, 6, np.empty(40000 * 6), 40000, 2)
    assert ok == (40000, len(clean), -1, "")


def test_frames_do_not_depend_on_the_thread_count(tmp_path, monkeypatch):
    from shearcell.analysis import parallel
    rng = np.random.default_rng(4)
    n, frames = 60000, 3      # frames of about 4 MB: two stretches each
    text = []
    for k in range(frames):
        text += ["ITEM: TIMESTEP", str(k), "ITEM: NUMBER OF ATOMS", str(n), "ITEM: BOX BOUNDS pp pp pp",
                 "0 50", "0 50", "-0.5 0.5", "ITEM: ATOMS id type x y z vx"]
        v = rng.uniform(0, 50, (n, 3))
        text += [f"{i + 1} 1 {x!r} {y!r} 0 {z!r}" for i, (x, y, z) in enumerate(v.tolist())]
    path = tmp_path / "d.txt"
    path.write_text("\n".join(text) + "\n")
    got = {}
    for t in (1, 2):
        monkeypatch.setattr(parallel, "THREADS", t)
        got[t] = [f.block.copy() for f in DumpReader(path, "atoms")]
    assert len(got[1]) == frames and all(np.array_equal(a, b) for a, b in zip(got[1], got[2]))


def test_native_parser_reads_long_integer_parts(simd):
    """An integer part of more than 19 digits goes to strtod: its uint64 mantissa wraps, and a
    multiple of 2^64 (a large double printed with %.0f or %.20f) wrapped to 0 once and was taken
    for a leading zero (2^64 read as 0.0)."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    tokens = [b"18446744073709551616", b"36893488147419103232.5", b"-18446744073709551616e3",
              b"0018446744073709551616", b"000.000125", b"00", b"-0.0", b"1.8446744073709551616e19",
              b"%.0f" % 2.0 ** 100, b"%.20f" % 2.0 ** 70, b"0000000000000000000000012.5"]
    text = b"\n".join(tokens) + b"\n"
    out = np.empty(len(tokens))
    assert readers._parse_table(text, 1, out, len(tokens))[:3] == (len(tokens), len(text), -1)
    ref = np.array([float(t) for t in tokens])
    assert np.array_equal(out, ref) and np.array_equal(np.signbit(out), np.signbit(ref))


def _pow5_128(q: int) -> tuple[int, int]:
    """5^q normalised to 128 bits as the Eisel-Lemire table of _native.c holds it (high, low)."""
    if q >= 0:
        p = 5 ** q
        s = p.bit_length() - 128
        c = p >> s if s > 0 else p << -s
    else:
        p = 5 ** -q
        z = (p - 1).bit_length()
        c = (1 << (z + 127 if q >= -27 else 2 * z + 128)) // p + 1
        while c >= 1 << 128:
            c >>= 1
    return c >> 64, c & (2 ** 64 - 1)


def test_native_power_of_five_table_is_exact():
    """The 651 128-bit powers of five in analysis/_native.c, recomputed with Python integers."""
    from pathlib import Path
    src = (Path(__file__).resolve().parents[1] / "analysis" / "_native.c").read_text()
    body = src.split("POW5_128[2 * (EL_QMAX - EL_QMIN + 1)] = {", 1)[1].split("};", 1)[0]
    words = [int(w, 16) for w in re.findall(r"0x([0-9a-f]{16})ULL", body)]
    want = [w for q in range(-342, 309) for w in _pow5_128(q)]
    assert words == want


def _parse_tokens(tokens: list[bytes]) -> np.ndarray:
    from shearcell.analysis import readers
    text = b"\n".join(tokens) + b"\n"
    out = np.empty(len(tokens))
    assert readers._parse_table(text, 1, out, len(tokens))[:3] == (len(tokens), len(text), -1)
    return out


def _assert_as_float(tokens: list[bytes]):
    out = _parse_tokens(tokens)
    ref = np.array([float(t) for t in tokens])
    bad = np.nonzero(out.view(np.int64) != ref.view(np.int64))[0]
    assert bad.size == 0, [(tokens[i], out[i], ref[i]) for i in bad[:5]]


def test_native_parser_edge_tokens_are_exact(simd):
    """Signs, negative zero, exponents at the ends of the table, subnormals, overflow, 17 to 25
    significant digits, leading and trailing zeros, halfway cases that round to even."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    tokens = [b"0", b"-0", b"+0", b"-0.0", b"0.000", b"-0e5", b"0e-400", b"1", b"-1", b"+7.5", b"5.", b".5",
              b"-.25", b"1e308", b"1.7976931348623157e308", b"1.7976931348623159e308", b"2e308",
              b"1e-342", b"2.2250738585072014e-308", b"2.2250738585072011e-308", b"4.9406564584124654e-324",
              b"2.4703282292062327e-324", b"2.4703282292062328e-324", b"1e-400", b"123456789012345678e-360",
              b"9007199254740993", b"9007199254740995", b"4503599627370496.5", b"4503599627370497.5",
              b"2251799813685248.25", b"9223372036854775807", b"9223372036854775808", b"18446744073709551615",
              b"99999999999999999999", b"0.30000000000000004", b"0.1000000000000000055511151231257827",
              b"1.0000000000000002", b"0.49632323980331422", b"-637.8105491765981", b"1.2345678901234567e-05",
              b"0.0012345678901234567", b"0.00012345678901234567", b"12345678.901234567", b"1234567890123456789",
              b"1234567890.123456789", b"1e22", b"1e23", b"8.98846567431158e307", b"7.2057594037927933e16",
              b"000000000000000000000000000001.5", b"1.50000000000000000000000000000", b"inf", b"-inf", b"nan"]
    _assert_as_float(tokens)
    rng = np.random.default_rng(26)
    rand = []
    for _ in range(20000):                    # random digit strings, up to 25 digits, any exponent
        digs = "".join(map(str, rng.integers(0, 10, rng.integers(1, 26))))
        cut = int(rng.integers(0, len(digs) + 1))
        s = digs[:cut] + "." + digs[cut:] if rng.random() < 0.8 else digs
        if rng.random() < 0.4:
            s += "e%d" % rng.integers(-345, 312)
        rand.append(("-" if rng.random() < 0.5 else "") + s)
    _assert_as_float([t.encode() for t in rand])
    ties = []                                  # exact midpoints between adjacent doubles
    for j in rng.integers(1, 2 ** 52, 300).tolist():
        mid = 2 ** 53 + 2 * j + 1
        ties += [str(mid * 2 ** s) for s in range(0, 11)]
        ties += [repr(mid / 2 ** s) for s in range(1, 3)]
        ties.append("%d.5" % (2 ** 52 + j))
    _assert_as_float([t.encode() for t in ties])


def test_native_parser_never_reads_past_the_text_it_is_given(simd):
    """Every token at the very end of the buffer, with digits right after it in memory (a view
    into a larger buffer): the word-at-a-time digit reading must stop at the buffer's end."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    for tok in [b"1", b"0", b"-0", b"12345678", b"1.2345678", b"0.49632323980331422", b"-637.8105491765981",
                b"123456789012345678", b"4.9e-5"]:
        for pad in range(0, 70):
            head = b"7 " * pad
            line = head + tok
            whole = bytearray(line + b"987654321987654321.5e7")
            view = memoryview(whole)[: len(line)]
            out = np.empty(pad + 1)
            rows, used, bad, why = readers._parse_table(view, pad + 1, out, 1)
            assert (rows, used, bad) == (1, len(line), -1), (tok, pad, why)
            assert out[-1] == float(tok) and np.signbit(out[-1]) == np.signbit(float(tok)), (tok, pad)


def test_reader_equals_numpy_loadtxt_on_a_real_dump(formats):
    """An independent parser: every frame body of a LAMMPS dump (%.17g) read by numpy.loadtxt,
    compared bit for bit with the reader's parsed blocks."""
    text = (formats / "g.txt").read_bytes().decode()
    lines = text.splitlines()
    blocks, i = [], 0
    while i < len(lines):
        n = int(lines[i + 3])
        blocks.append(np.loadtxt(lines[i + 9:i + 9 + n], ndmin=2))
        i += 9 + n
    got = [f.block for f in DumpReader(formats / "g.txt")]
    assert len(got) == len(blocks) > 5
    for a, b in zip(got, blocks):
        assert a.shape == b.shape and np.array_equal(a.view(np.int64), b.view(np.int64))


def test_native_parser_token_shapes_at_every_length_and_dot_position(simd):
    """Digit strings of 1 to 34 digits (the AVX2 parser's window is 32 bytes) with the dot at
    every place or none, signs, leading zeros, exponents, and other bytes before the token in
    memory (its backward loads must mask them off), at the start of the text and after other
    tokens: each equals float() bit for bit, on each token parser."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    rng = np.random.default_rng(2026)
    tokens = []
    for n in range(1, 35):
        for dot in range(-1, n + 1):
            for _ in range(2):
                digs = "".join(map(str, rng.integers(0, 10, n)))
                if rng.random() < 0.3:
                    k = int(rng.integers(0, n + 1))
                    digs = "0" * k + digs[k:]
                s = digs if dot < 0 else digs[:dot] + "." + digs[dot:]
                if s.startswith("."):
                    s = "0" + s
                if rng.random() < 0.5:
                    s = "-" + s
                if rng.random() < 0.25:
                    s += "e%d" % rng.integers(-30, 30)
                tokens.append(s.encode())
    _assert_as_float(tokens)                                    # one a line: each at a line start
    for width in (3, 7):                                        # several a line, after other tokens
        rows = [tokens[i:i + width] for i in range(0, len(tokens) - width + 1, width)]
        text = b"\n".join(b" ".join(r) for r in rows) + b"\n"
        out = np.empty(len(rows) * width)
        assert readers._parse_table(text, width, out, len(rows))[:3] == (len(rows), len(text), -1)
        ref = np.array([float(t) for r in rows for t in r])
        assert np.array_equal(out.view(np.int64), ref.view(np.int64))


def test_native_token_parsers_agree_on_a_real_dump(formats):
    """The AVX2 and the portable token parser give the same doubles for a LAMMPS dump's bodies."""
    from shearcell.analysis import _native
    if _native.set_simd(-1) < 1:
        pytest.skip("no AVX2 on this CPU")
    got = {}
    try:
        for level in (0, 1):
            _native.set_simd(level)
            got[level] = [f.block.copy() for f in DumpReader(formats / "g.txt")]
    finally:
        _native.set_simd(-1)
    assert len(got[0]) == len(got[1]) > 5
    assert all(np.array_equal(a.view(np.int64), b.view(np.int64)) for a, b in zip(got[0], got[1]))


def _read_outcome(path, monkeypatch, fast: bool, **kw):
    """Everything a pass gives: each frame's step, box, first line, block (bits) and columns, the
    dropped frames and bytes read; or the error's message and the frames before it. (Bytes read
    only for a clean pass: the rows of a truncated or bad frame counted before the stop depend on
    where the reads fell, in the line-by-line path as well.)"""
    from shearcell.analysis import readers
    if not fast:
        monkeypatch.setattr(readers, "_scan_frame", None)
        monkeypatch.setattr(readers, "_frame_ok", None)
    r = DumpReader(path, **kw)
    got = []
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for f in r:
                got.append((f.step, f.box, f.first_line, f.block.view(np.int64).tobytes(),
                            sorted((k, v.view(np.int64).tobytes()) for k, v in f.columns.items())))
        end = ("ok", [str(w.message) for w in caught])
    except DumpFormatError as exc:
        end = ("error", str(exc))
    finally:
        monkeypatch.undo()
    dropped = [(d.path, d.step, d.reason) for d in r.dropped]
    return got, end, dropped, r.bytes_read if end == ("ok", []) and not dropped else None


def test_fast_frames_equal_the_general_path(formats, monkeypatch):
    """The C scan of whole frames (scan_frame) and frame_ok give what the line-by-line path and
    numpy's checks give: the same frames, boxes, first lines, bytes read, bit for bit; and the C
    scan reads all but each file's first frame."""
    from shearcell.analysis import readers
    calls = []
    scan = readers._scan_frame
    if scan is None:
        pytest.skip("C kernel not built")

    def counting(*a):
        r = scan(*a)
        calls.append(r[0])
        return r
    for spec in (formats / "g.txt", formats / "g.txt.gz", str(formats / "per.*.txt")):
        monkeypatch.setattr(readers, "_scan_frame", counting)
        fast = _read_outcome(spec, monkeypatch, True)
        general = _read_outcome(spec, monkeypatch, False)
        assert fast == general and len(fast[0]) == 11 and fast[1][0] == "ok"
    assert calls.count(0) == 10 + 10 + 0   # per-step files: one frame each, the general path's


_GOOD_FRAME = ("ITEM: TIMESTEP\n{step}\nITEM: NUMBER OF ATOMS\n3\nITEM: BOX BOUNDS xy xz yz pp pp pp\n"
               "0 10 1.5\n0 8 0\n-0.5 0.5 0\nITEM: ATOMS id type radius mass x y z\n"
               "1 1 0.5 0.785 1.25 2.5 0\n2 1 0.5 0.785 4.5 3.125 0\n3 1 0.45 0.64 7 6.5 0\n")


@pytest.mark.parametrize("change", [
    ("", ""),                                                          # unchanged
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\n  200 \n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\n+200\n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\n2_00\n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\n-200\n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\nx\n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP\n100\n"),                   # repeated timestep
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIMESTEP \n200\n"),
    ("ITEM: TIMESTEP\n200\n", "ITEM: TIME\n0.5\nITEM: TIMESTEP\n200\n"),
    ("ITEM: NUMBER OF ATOMS\n3\n", "ITEM: NUMBER OF ATOMS\n4\n"),          # more rows declared
    ("ITEM: NUMBER OF ATOMS\n3\n", "ITEM: NUMBER OF ATOMS\n2\n"),          # fewer
    ("ITEM: NUMBER OF ATOMS\n3\n", "ITEM: NUMBER OF ATOMS\n-3\n"),
    ("ITEM: NUMBER OF ATOMS\n3\n", "ITEM: NUMBER OF ATOMS\n99999999999\n"),
    ("ITEM: NUMBER OF ATOMS\n3\n", "ITEM: NUMBER OF ENTRIES\n3\n"),
    ("ITEM: BOX BOUNDS xy xz yz pp pp pp\n", "ITEM: BOX BOUNDS pp pp pp\n"),
    ("ITEM: BOX BOUNDS xy xz yz pp pp pp\n", "ITEM: BOX BOUNDSxy xz yz pp pp pp\n"),
    ("ITEM: BOX BOUNDS xy xz yz pp pp pp\n", "ITEM: BOX BOUNDS xy xz yz pp pp pp\r\n"),
    ("ITEM: BOX BOUNDS xy xz yz pp pp pp\n", "ITEM: BOX BOUNDS\txy xz yz pp pp pp\n"),
    ("0 10 1.5\n", "0 10\n"),
    ("0 10 1.5\n", "0 10 1.5 7\n"),
    ("0 10 1.5\n", "0  10   1.5\n"),
    ("0 10 1.5\n", " 0 10 1.5 \n"),
    ("0 10 1.5\n", "0 10 0x1p1\n"),
    ("0 10 1.5\n", "0 inf 1.5\n"),
    ("0 10 1.5\n", "0 1e1 15e-1\n"),
    ("0 10 1.5\n", "0\t10 1.5\n"),
    ("0 10 1.5\n", "0 10 1,5\n"),
    ("0 10 1.5\n", "ITEM: ATOMS\n"),
    ("ITEM: ATOMS id type radius mass x y z\n", "ITEM: ATOMS id type radius mass x y z \n"),
    ("ITEM: ATOMS id type radius mass x y z\n", "ITEM: ATOMS id type radius mass y x z\n"),
    ("ITEM: ATOMS id type radius mass x y z\n", "ITEM: ATOMS id type radius mass x y\n"),
    ("ITEM: ATOMS id type radius mass x y z\n", "ITEM: UNITS\nlj\nITEM: ATOMS id type radius mass x y z\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 3.125\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 3.125 0 9\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 x 0\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 nan 0\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 -0.5 0.785 4.5 3.125 0\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "1 1 0.5 0.785 4.5 3.125 0\n"),         # repeated id
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2.5 1 0.5 0.785 4.5 3.125 0\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 3.125 0\r\n"),
    ("2 1 0.5 0.785 4.5 3.125 0\n", "2 1 0.5 0.785 4.5 3.125 0\n\n"),
    ("3 1 0.45 0.64 7 6.5 0\n", "3 1 0.45 0.64 7 6.5 0"),               # no last newline
    ("3 1 0.45 0.64 7 6.5 0\n", "3 1 0.45 0.64 7 6.5"),                 # cut inside the last row
    ("3 1 0.45 0.64 7 6.5 0\n", ""),                                    # cut before it
])
@pytest.mark.parametrize("skip", [False, True])
def test_fast_path_gives_the_general_paths_frames_and_messages(change, skip, tmp_path, monkeypatch):
    """A frame after the first one (the fast path's) changed in its header, box, columns or rows:
    the same frames, errors (each word of the message), warnings and dropped frames as the
    line-by-line path, with and without --skip-bad-frames."""
    old, new = change
    second = _GOOD_FRAME.format(step=200)
    assert old in second
    text = _GOOD_FRAME.format(step=100) + second.replace(old, new, 1) + (
        _GOOD_FRAME.format(step=300) if new.endswith("\n") or not old else "")
    path = tmp_path / "d.txt"
    path.write_text(text)
    fast = _read_outcome(path, monkeypatch, True, skip_bad_frames=skip)
    general = _read_outcome(path, monkeypatch, False, skip_bad_frames=skip)
    assert fast == general


def test_fast_path_reads_frames_larger_than_a_read(formats, tmp_path, monkeypatch):
    """Frames of several reads each (CHUNK 64 kB, frames about 180 kB), frames that change their
    count, and a frame of no atoms in the middle: the same as the general path."""
    from shearcell.analysis import readers
    monkeypatch.setattr(readers, "CHUNK", 1 << 16)
    rng = np.random.default_rng(9)
    parts = []
    for k, n in enumerate([3000, 3000, 1200, 5000, 0, 2500]):
        parts.append(f"ITEM: TIMESTEP\n{k}\nITEM: NUMBER OF ATOMS\n{n}\nITEM: BOX BOUNDS pp pp pp\n"
                     "0 50\n0 50\n-0.5 0.5\nITEM: ATOMS id type x y z vx\n")
        v = rng.uniform(0, 50, (n, 3))
        parts += [f"{i + 1} 1 {x!r} {y!r} 0 {z!r}\n" for i, (x, y, z) in enumerate(v.tolist())]
    (tmp_path / "d.txt").write_text("".join(parts))
    fast = _read_outcome(tmp_path / "d.txt", monkeypatch, True, skip_bad_frames=True)
    monkeypatch.setattr(readers, "CHUNK", 1 << 16)
    general = _read_outcome(tmp_path / "d.txt", monkeypatch, False, skip_bad_frames=True)
    assert fast == general and len(fast[0]) == 5 and len(fast[2]) == 1


def test_frame_ok_agrees_with_the_numpy_checks():
    """frame_ok says True only for frames numpy's checks pass, for each kind of defect."""
    from shearcell.analysis import readers
    from shearcell.analysis.box import Box
    if readers._frame_ok is None:
        pytest.skip("C kernel not built")
    rng = np.random.default_rng(5)
    box = Box(10, 10, 1)
    n = 500
    for trial in range(400):
        kind = "atoms" if trial % 2 else "entries"
        if kind == "atoms":
            data = np.column_stack([rng.permutation(n) + 1.0, rng.uniform(0.4, 0.6, n), rng.uniform(0.5, 1, n),
                                    rng.uniform(0, 10, (n, 2))])
            names = ["id", "radius", "mass", "x", "y"]
        else:
            i = rng.integers(1, 200, n).astype(float)
            j = i + rng.integers(1, 50, n)
            keys = np.unique(np.column_stack([i, j]), axis=0)
            data = np.column_stack([keys, rng.standard_normal((len(keys), 2))])
            names = ["id1", "id2", "fx", "fy"]
        m = len(data)
        what = trial // 2 % 10
        r = int(rng.integers(0, m))
        if what == 1:
            data[r, int(rng.integers(0, data.shape[1]))] = rng.choice([np.nan, np.inf, -np.inf])
        elif what == 2:
            data[r, 0] += 0.5
        elif what == 3:
            data[r, 0] = rng.choice([0.0, -1.0, 2.0 ** 31, 1e300])
        elif what == 4:
            data[r, :2] = data[(r + 1) % m, :2]
        elif what == 5 and kind == "atoms":
            data[r, int(rng.integers(1, 3))] = rng.choice([0.0, -0.1, np.nan])
        elif what == 5:
            data[r, 1] = data[r, 0]
        elif what == 6 and kind == "entries":
            data[r, :2] = data[(r + 1) % m, 1::-1]
        elif what == 7:
            data[:, 0] = data[:, 0] + 2.0 ** 30          # large ids, spread past 64 n
        cols = {k: data[:, c] for c, k in enumerate(names)}
        f = readers.Frame(1, box, cols, "f", kind, 1, data)
        with_c = readers.frame_defect(f)
        saved = readers._frame_ok
        readers._frame_ok = None
        try:
            without = readers.frame_defect(f)
        finally:
            readers._frame_ok = saved
        assert with_c == without, (trial, with_c, without)


def test_timesteps_repeated_across_many_files_in_any_order(tmp_path):
    """The set of timesteps seen (runs of increasing steps, a dict past 64 runs) finds a repeat
    anywhere: 100 one-frame files in a shuffled order, one step given twice."""
    rng = np.random.default_rng(1)
    steps = rng.permutation(100) * 10
    steps[77] = steps[12]
    for k, st in enumerate(steps):
        (tmp_path / f"f.{k:03d}.txt").write_text(_GOOD_FRAME.format(step=st))
    with pytest.raises(DumpFormatError, match=rf"f\.077\.txt: timestep {steps[12]} appears again \(first in .*f\.012\.txt\)"):
        frames(str(tmp_path / "f.*.txt"))
    assert len(frames(str(tmp_path / "f.*.txt"), skip_bad_frames=True)) == 99
    (tmp_path / "f.077.txt").write_text(_GOOD_FRAME.format(step=5))
    assert [f.step for f in frames(str(tmp_path / "f.*.txt"))] == [int(s) if k != 77 else 5 for k, s in enumerate(steps)]


def test_native_parser_short_numbers_are_exact(simd):
    """Integers 1 to 200,000 and short decimals (up to 15 digits, exponents -22 to 22: where an
    exact product of two doubles would do, and the AVX2 parser takes Eisel-Lemire instead) equal
    float() bit for bit."""
    from shearcell.analysis import readers
    if readers._parse_table is None:
        pytest.skip("C kernel not built")
    _assert_as_float([b"%d" % i for i in range(1, 200001)])
    rng = np.random.default_rng(15)
    toks = []
    for _ in range(100000):
        digs = "".join(map(str, rng.integers(0, 10, rng.integers(1, 16))))
        cut = int(rng.integers(0, len(digs) + 1))
        t = (digs[:cut] or "0") + "." + digs[cut:]
        if rng.random() < 0.3:
            t += "e%d" % rng.integers(-22, 23)
        toks.append(("-" if rng.random() < 0.5 else "") + t)
    _assert_as_float([t.encode() for t in toks])
