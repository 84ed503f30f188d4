"""Crafted dumps: every defect is refused naming the file and the line or timestep, or handled by a
stated rule that the summary counts. The corpus is built from one small real run (a fixture)."""
import json
import re
import struct
import subprocess

import numpy as np
import pytest

from shearcell.analysis.driver import analyse, analyse_rundir
from shearcell.analysis.errors import AnalysisError
from shearcell.analysis.readers import DumpFormatError, DumpReader
from shearcell.analysis.timeseries import TimeSeriesError, read_timeseries
from shearcell.deck import render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict
from dumpwriter import frame_text, text_copies


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    """A short 2D sheared run with grain forces, and its dumps rewritten as text."""
    out = tmp_path_factory.mktemp("badinput")
    s = Scene.from_dict(scene_dict(
        N=150, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.2},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, out)
    text_copies(out)
    return out


def lines(path):
    return path.read_text().splitlines(keepends=True)


def body_line(ls, frame, row, item="ITEM: ATOMS"):
    """0-based index in ``ls`` of body row ``row`` of frame ``frame``."""
    heads = [i for i, x in enumerate(ls) if x.startswith(item)]
    return heads[frame] + 1 + row


def step_of(ls, frame):
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")]
    return int(ls[heads[frame] + 1])


def reference(run):
    return analyse(run / "g.txt", run / "c.txt").summary


def test_text_copies_give_the_run_numbers(run):
    a = analyse(run / "grains.bin", run / "contacts.txt").summary["observables"]
    b = reference(run)["observables"]
    for k, v in a.items():
        assert b[k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k


def test_inverted_box_is_refused_or_dropped_and_counted(run, tmp_path, capsys):
    ls = lines(run / "g.txt")
    i = [k for k, x in enumerate(ls) if x.startswith("ITEM: BOX BOUNDS")][3] + 1
    lo, hi, tilt = ls[i].split()
    ls[i] = f"{hi} {lo} {tilt}\n"
    (tmp_path / "g.txt").write_text("".join(ls))
    step = step_of(ls, 3)
    with pytest.raises(DumpFormatError, match=rf"g.txt: timestep {step}: impossible box: x extent -[0-9.]+ "
                                              r"\(expected xlo < xhi after removing the tilt\)"):
        analyse(tmp_path / "g.txt", run / "c.txt")
    s = analyse(tmp_path / "g.txt", run / "c.txt", skip_bad_frames=True).summary
    assert capsys.readouterr().err.startswith(f"shearcell: warning: dropped: {tmp_path / 'g.txt'}: timestep {step}: "
                                              "impossible box")
    n = len(list(DumpReader(run / "g.txt")))
    assert s["frames"]["read"] == n - 1 and s["frames"]["dropped"] == 1
    assert s["frames"]["dropped_detail"][0]["step"] == step
    assert s["observables"]["phi"]["value"] > 0   # the frame's partner left out with it, not an error


def test_repeated_atom_row_names_both_lines(run, tmp_path):
    ls = lines(run / "g.txt")
    a, b = body_line(ls, 2, 10), body_line(ls, 2, 40)
    ls[b] = ls[a]
    (tmp_path / "g.txt").write_text("".join(ls))
    atom = int(ls[a].split()[0])
    with pytest.raises(DumpFormatError, match=rf"g.txt: timestep {step_of(ls, 2)}: line {b + 1}: atom id "
                                              rf"{atom} repeats line {a + 1}"):
        analyse(tmp_path / "g.txt", run / "c.txt")


def test_repeated_contact_pair_is_refused(run, tmp_path):
    ls = lines(run / "c.txt")
    a, b = body_line(ls, 1, 0, "ITEM: ENTRIES"), body_line(ls, 1, 5, "ITEM: ENTRIES")
    i, j, *rest = ls[a].split()
    ls[b] = " ".join([j, i] + rest) + "\n"    # the same pair, the other way round
    (tmp_path / "c.txt").write_text("".join(ls))
    with pytest.raises(DumpFormatError, match=rf"c.txt: timestep {step_of(ls, 1)}: line {b + 1}: the pair "
                                              rf"{i}-{j} repeats line {a + 1}"):
        analyse(run / "g.txt", tmp_path / "c.txt")


@pytest.mark.parametrize("column, value", [("vx", "nan"), ("mass", "inf"), ("radius", "nan"),
                                           ("fy", "-inf"), ("y", "nan")])
def test_non_finite_value_names_line_and_column(run, tmp_path, column, value):
    ls = lines(run / "g.txt")
    names = next(x for x in ls if x.startswith("ITEM: ATOMS")).split()[2:]
    k = body_line(ls, 4, 17)
    row = ls[k].split()
    row[names.index(column)] = value
    ls[k] = " ".join(row) + "\n"
    (tmp_path / "g.txt").write_text("".join(ls))
    shown = repr(float(value))
    with pytest.raises(DumpFormatError, match=rf"g.txt: timestep {step_of(ls, 4)}: line {k + 1}: {column} = "
                                              rf"{shown} \(expected a finite number\)"):
        analyse(tmp_path / "g.txt", run / "c.txt")
    s = analyse(tmp_path / "g.txt", run / "c.txt", skip_bad_frames=True).summary
    assert s["frames"]["dropped"] == 1 and s["frames"]["dropped_detail"][0]["step"] == step_of(ls, 4)
    assert all(v["value"] is None or np.isfinite(v["value"]) for v in s["observables"].values())


def test_non_finite_contact_force(run, tmp_path):
    ls = lines(run / "c.txt")
    k = body_line(ls, 0, 3, "ITEM: ENTRIES")
    row = ls[k].split()
    row[-1] = "nan"
    ls[k] = " ".join(row) + "\n"
    (tmp_path / "c.txt").write_text("".join(ls))
    with pytest.raises(DumpFormatError, match=rf"c.txt: timestep {step_of(ls, 0)}: line {k + 1}: fty = nan"):
        analyse(run / "g.txt", tmp_path / "c.txt")


def test_frame_with_no_atoms(run, tmp_path):
    ls = lines(run / "g.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")]
    a, b = heads[5], heads[6]
    frame = ls[a:b]
    n = int(frame[3])
    frame[3] = "0\n"
    del frame[-n:]
    ls[a:b] = frame
    (tmp_path / "g.txt").write_text("".join(ls))
    with pytest.raises(DumpFormatError, match=rf"g.txt: timestep {int(frame[1])}: 0 atoms \(expected at least one grain\)"):
        analyse(tmp_path / "g.txt", run / "c.txt")


def test_frames_in_another_order_are_paired_by_timestep(run, tmp_path):
    ls = lines(run / "c.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")] + [len(ls)]
    frames = [ls[a:b] for a, b in zip(heads[:-1], heads[1:])]
    (tmp_path / "c.txt").write_text("".join(sum(reversed(frames), [])))
    ref = reference(run)
    s = analyse(run / "g.txt", tmp_path / "c.txt").summary
    assert s["frames"]["read"] == ref["frames"]["read"] == len(frames)
    assert s["frames"]["unmatched"] == {"grains": 0, "contacts": 0}
    for k, v in ref["observables"].items():
        assert s["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k
    # shuffled grain frames against reversed contacts: the same
    g = lines(run / "g.txt")
    gh = [i for i, x in enumerate(g) if x.startswith("ITEM: TIMESTEP")] + [len(g)]
    gframes = [g[a:b] for a, b in zip(gh[:-1], gh[1:])]
    order = np.random.default_rng(1).permutation(len(gframes))
    (tmp_path / "g.txt").write_text("".join(sum((gframes[i] for i in order), [])))
    s = analyse(tmp_path / "g.txt", tmp_path / "c.txt").summary
    assert s["frames"]["read"] == len(frames)
    assert s["observables"]["mu"]["value"] == pytest.approx(ref["observables"]["mu"]["value"], rel=1e-12)


def test_unmatched_frames_are_an_error_unless_allowed(run, tmp_path):
    ls = lines(run / "c.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")] + [len(ls)]
    gone = int(ls[heads[4] + 1])
    del ls[heads[4]:heads[5]]
    (tmp_path / "c.txt").write_text("".join(ls))
    with pytest.raises(AnalysisError, match=rf"1 grain frame\(s\) of .*g.txt have no contact frame of the same "
                                            rf"timestep in .*c.txt \(timesteps {gone}\); give --allow-unmatched"):
        analyse(run / "g.txt", tmp_path / "c.txt")
    s = analyse(run / "g.txt", tmp_path / "c.txt", allow_unmatched=True).summary
    assert s["frames"]["unmatched"] == {"grains": 1, "contacts": 0}
    assert s["frames"]["read"] == len(heads) - 2


def test_repeated_timestep_across_files(run, tmp_path):
    ls = lines(run / "g.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")]
    (tmp_path / "g.1.txt").write_text("".join(ls[:heads[3]]))
    (tmp_path / "g.2.txt").write_text("".join(ls[heads[2]:]))
    with pytest.raises(DumpFormatError, match=rf"g.2.txt: timestep {step_of(ls, 2)} appears again "
                                              rf"\(first in .*g.1.txt\)"):
        analyse(str(tmp_path / "g.*.txt"), run / "c.txt")
    s = analyse(str(tmp_path / "g.*.txt"), run / "c.txt", skip_bad_frames=True).summary
    assert s["frames"]["dropped"] == 1 and s["frames"]["read"] == len(heads)


def _binary_offsets(raw: bytes):
    """(start of each frame, offset of its first chunk-length int) in a LAMMPS binary dump."""
    out, pos = [], 0
    while pos < len(raw):
        start = pos
        (step,) = struct.unpack_from("<q", raw, pos)
        pos += 8
        if step < 0:
            pos += -step + 8 + 8
        natoms, = struct.unpack_from("<q", raw, pos)
        pos += 8
        (tri,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + 24 + 48 + (24 if tri else 0)
        (size_one,) = struct.unpack_from("<i", raw, pos)
        pos += 4
        (ulen,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + ulen
        (flag,) = struct.unpack_from("<b", raw, pos)
        pos += 1 + (8 if flag else 0)
        (clen,) = struct.unpack_from("<i", raw, pos)
        pos += 4 + clen
        (nchunk,) = struct.unpack_from("<i", raw, pos)
        pos += 4
        chunk = pos
        for _ in range(nchunk):
            (n,) = struct.unpack_from("<i", raw, pos)
            pos += 4 + 8 * n
        out.append((start, chunk, natoms * size_one))
    return out


@pytest.mark.parametrize("value, expected", [
    (2 ** 31 - 1, "chunk length in bytes 17179869176 \\(expected 0 to {limit}\\)"),
    (-5, "chunk length in bytes -40 \\(expected 0 to {limit}\\)"),
])
def test_binary_bad_record_length(run, tmp_path, value, expected):
    raw = bytearray((run / "grains.bin").read_bytes())
    start, chunk, nvalues = _binary_offsets(bytes(raw))[2]
    struct.pack_into("<i", raw, chunk, value)
    (tmp_path / "g.bin").write_bytes(bytes(raw))
    with pytest.raises(DumpFormatError, match=r"g.bin: byte \d+: timestep \d+: " + expected.format(limit=8 * nvalues)):
        list(DumpReader(tmp_path / "g.bin"))


def test_binary_bad_atom_count_and_magic(run, tmp_path):
    raw = bytearray((run / "grains.bin").read_bytes())
    start, chunk, _ = _binary_offsets(bytes(raw))[1]
    (magic,) = struct.unpack_from("<q", raw, start)
    bad = bytearray(raw)
    struct.pack_into("<q", bad, start + 8 + -magic + 8 + 8, -3)   # natoms
    (tmp_path / "n.bin").write_bytes(bytes(bad))
    with pytest.raises(DumpFormatError, match=r"n.bin: byte \d+: timestep \d+: -3 atoms \(expected a count >= 0\)"):
        list(DumpReader(tmp_path / "n.bin"))
    bad = bytearray(raw)
    struct.pack_into("<q", bad, start, -(10 ** 9))   # magic string length
    (tmp_path / "m.bin").write_bytes(bytes(bad))
    with pytest.raises(DumpFormatError, match=r"m.bin: byte \d+: magic string length 1000000000 \(expected 0 to 64\)"):
        list(DumpReader(tmp_path / "m.bin"))


def test_2d_dump_without_z_reads_as_2d(run, tmp_path):
    text = []
    for f in DumpReader(run / "grains.bin"):
        b = f.box
        cols = {k: v for k, v in f.columns.items() if k not in ("z", "vz", "fz")}
        text.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz), b.xy))
    (tmp_path / "g.txt").write_text("".join(text))
    s = analyse(tmp_path / "g.txt", run / "c.txt", log=run / "log.lammps").summary   # the same dt
    assert s["dimension"] == 2
    ref = reference(run)
    for k, v in ref["observables"].items():
        assert s["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k
    with pytest.raises(DumpFormatError, match=r"g.txt: step \d+: a 3D grain dump needs column\(s\) z "
                                              r"\(--dimension 3 was given\)"):
        analyse(tmp_path / "g.txt", run / "c.txt", dimension=3)


def _rewrite_contacts(run, path, change):
    text = []
    for f in DumpReader(run / "contacts.txt", "entries"):
        b = f.box
        cols = change({k: v.copy() for k, v in f.columns.items()})
        text.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz),
                               b.xy, "entries"))
    path.write_text("".join(text))


def test_sign_conventions_are_detected_and_the_fix_works(run, tmp_path):
    ref = reference(run)["observables"]

    def flip_dx(c):
        c["dx"], c["dy"] = -c["dx"], -c["dy"]
        return c

    def force_on_j(c):
        for k in ("fnx", "fny", "ftx", "fty"):
            c[k] = -c[k]
        return c

    def both(c):
        return force_on_j(flip_dx(c))

    for name, change, message, fix in [
        ("dx", flip_dx, r"this file writes dx = x_id2 - x_id1 \(the analysis reads dx = x_id1 - x_id2, checked "
                        r"against the grain positions\): negate it with --columns dx=-dx,dy=-dy",
         {"dx": "-dx", "dy": "-dy"}),
        ("force", force_on_j, r"the normal force points towards the other grain in \d+% of the pairs: this file "
                              r"writes the force on id2 .*: --columns fnx=-fnx,fny=-fny,ftx=-ftx,fty=-fty",
         {k: "-" + k for k in ("fnx", "fny", "ftx", "fty")}),
        ("both", both, r"this file writes dx = x_id2 - x_id1 and the force on id2 .*: swap the ids with "
                       r"--columns id1=id2,id2=id1", {"id1": "id2", "id2": "id1"}),
    ]:
        path = tmp_path / f"c_{name}.txt"
        _rewrite_contacts(run, path, change)
        with pytest.raises(AnalysisError, match=rf"c_{name}.txt: timestep \d+: {message}"):
            analyse(run / "g.txt", path)
        s = analyse(run / "g.txt", path, columns=fix).summary["observables"]
        for k, v in ref.items():
            assert s[k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), (name, k)
    # contacts alone: the sign is still checked, both fixes named
    with pytest.raises(AnalysisError, match=r"the normal force points along -dx in \d+% of the pairs: either"):
        analyse(contacts=tmp_path / "c_dx.txt")


def test_truncated_timeseries_is_a_clear_error(run, tmp_path):
    text = (run / "timeseries.txt").read_bytes()
    (tmp_path / "t.txt").write_bytes(text[:-7])
    n = text.count(b"\n")
    with pytest.raises(TimeSeriesError, match=rf"t.txt: line {n}: "):
        read_timeseries(tmp_path / "t.txt")
    lines_ = text.decode().splitlines(keepends=True)
    lines_[5] = "1 2 3\n"
    (tmp_path / "t2.txt").write_text("".join(lines_))
    with pytest.raises(TimeSeriesError, match=r"t2.txt: line 6: 3 values, expected \d+"):
        read_timeseries(tmp_path / "t2.txt")


def test_cli_refuses_without_traceback_and_writes_nothing(run, tmp_path):
    ls = lines(run / "g.txt")
    k = body_line(ls, 1, 2)
    row = ls[k].split()
    row[5] = "nan"
    ls[k] = " ".join(row) + "\n"
    (tmp_path / "g.txt").write_text("".join(ls))
    r = subprocess.run(["shearcell", "analyse", "--grains", str(tmp_path / "g.txt"), "--contacts", str(run / "c.txt"),
                        "-o", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert f"g.txt: timestep {step_of(ls, 1)}: line {k + 1}:" in r.stderr
    assert not (tmp_path / "out").exists()
    r = subprocess.run(["shearcell", "analyse", "--grains", str(tmp_path / "g.txt"), "--contacts", str(run / "c.txt"),
                        "--skip-bad-frames", "-o", str(tmp_path / "out")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "(1 dropped)" in r.stdout and "dropped: " in r.stderr
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["frames"]["dropped"] == 1
    assert "dropped and counted" in s["provenance"]["assumed"]["frames"]


@pytest.mark.parametrize("column, value, expected", [
    ("radius", "-0.4", "radius = -0.4 \\(expected a positive number\\)"),
    ("mass", "0", "mass = 0.0 \\(expected a positive number\\)"),
    ("id", "7.5", "id = 7.5 \\(expected an atom id, an integer from 1 to 2147483647\\)"),
    ("id", "-3", "id = -3.0 \\(expected an atom id"),
])
def test_impossible_values_name_line_and_column(run, tmp_path, column, value, expected):
    ls = lines(run / "g.txt")
    names = next(x for x in ls if x.startswith("ITEM: ATOMS")).split()[2:]
    k = body_line(ls, 3, 8)
    row = ls[k].split()
    row[names.index(column)] = value
    ls[k] = " ".join(row) + "\n"
    (tmp_path / "g.txt").write_text("".join(ls))
    with pytest.raises(DumpFormatError, match=rf"g.txt: timestep {step_of(ls, 3)}: line {k + 1}: {expected}"):
        analyse(tmp_path / "g.txt", run / "c.txt")


def test_contact_of_an_unknown_grain_names_files_and_step(run, tmp_path):
    ls = lines(run / "c.txt")
    k = body_line(ls, 2, 0, "ITEM: ENTRIES")
    row = ls[k].split()
    row[0] = "9999"
    ls[k] = " ".join(row) + "\n"
    (tmp_path / "c.txt").write_text("".join(ls))
    with pytest.raises(AnalysisError, match=rf"g.txt and .*c.txt: timestep {step_of(ls, 2)}: contact id1 = 9999 is "
                                            r"not a grain of the grain frame of the same timestep"):
        analyse(run / "g.txt", tmp_path / "c.txt")


def test_contacts_every_other_grain_frame(run, tmp_path):
    """Frames released as unmatched while both sets rise; the pairs are those of the common steps."""
    ls = lines(run / "c.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")] + [len(ls)]
    frames = [ls[a:b] for a, b in zip(heads[:-1], heads[1:])]
    (tmp_path / "c.txt").write_text("".join(sum(frames[::2], [])))
    g = lines(run / "g.txt")
    gh = [i for i, x in enumerate(g) if x.startswith("ITEM: TIMESTEP")] + [len(g)]
    gframes = [g[a:b] for a, b in zip(gh[:-1], gh[1:])]
    (tmp_path / "g.txt").write_text("".join(sum(gframes[::2], [])))
    with pytest.raises(AnalysisError, match=rf"{len(frames) // 2} grain frame\(s\) of .* have no contact frame"):
        analyse(run / "g.txt", tmp_path / "c.txt")
    s = analyse(run / "g.txt", tmp_path / "c.txt", allow_unmatched=True, shear_rate=0.1).summary
    ref = analyse(tmp_path / "g.txt", tmp_path / "c.txt", shear_rate=0.1).summary
    assert s["frames"]["unmatched"] == {"grains": len(frames) // 2, "contacts": 0}
    assert s["frames"]["read"] == ref["frames"]["read"] == len(frames[::2])
    for k, v in ref["observables"].items():
        assert s["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-12, abs=1e-15), k


def _count_line(ls, frame, item="ITEM: NUMBER OF ATOMS"):
    return [i for i, x in enumerate(ls) if x.startswith(item)][frame] + 1


def _write(path, text: str):
    if path.suffix == ".gz":
        import gzip
        path.write_bytes(gzip.compress(text.encode()))
    else:
        path.write_text(text)
    return path


def _peak_mb(fn):
    """fn()'s peak of memory traced by tracemalloc (NumPy arrays and bytearrays included), MB."""
    import tracemalloc
    tracemalloc.start()
    try:
        fn()
    finally:
        peak = tracemalloc.get_traced_memory()[1] / 1e6
        tracemalloc.stop()
    return peak


@pytest.mark.parametrize("suffix", [".txt", ".gz"])
@pytest.mark.parametrize("count, expected", [
    (10 ** 9, "NUMBER OF ATOMS = 1000000000, but the frame has {n} rows before the 'ITEM:' line at line {nxt}"),
    (10 ** 18, "NUMBER OF ATOMS = 1000000000000000000 \\(expected at most 2147483647"),
    (-7, "NUMBER OF ATOMS = -7 \\(expected a count >= 0\\)"),
    (10 ** 7, "NUMBER OF ATOMS = 10000000, but the frame has {n} rows before the 'ITEM:' line at line {nxt}"),
])
def test_atom_count_beyond_the_file_is_refused_before_allocating(run, tmp_path, suffix, count, expected):
    """A count is not an allocation: refused naming file, line, timestep and field, in bounded memory;
    under --skip-bad-frames the frame is dropped and counted and the others give the run's numbers
    less that frame."""
    ls = lines(run / "g.txt")
    k = _count_line(ls, 2)
    n = int(ls[k])
    ls[k] = f"{count}\n"
    nxt = k + 1 + 4 + 1 + n + 1   # count, box item and 3 rows, ATOMS item, n rows: the next TIMESTEP line
    path = _write(tmp_path / f"g{suffix}", "".join(ls))
    msg = rf"g{suffix}: line {k + 1}: timestep {step_of(ls, 2)}: " + expected.format(n=n, nxt=nxt)

    def refused():
        with pytest.raises(DumpFormatError, match=msg):
            list(DumpReader(path))
    assert _peak_mb(refused) < 64      # the frame's own data is ~0.1 MB; 10^9 rows would be 100 GB
    with pytest.warns(UserWarning, match="dropped: .*" + msg):
        r = DumpReader(path, skip_bad_frames=True)
        got = [f.step for f in r]
    every = [f.step for f in DumpReader(run / "g.txt")]
    assert got == every[:2] + every[3:]
    assert [(d.step, d.reason.split(" (")[0].split(",")[0]) for d in r.dropped] == [
        (step_of(ls, 2), f"NUMBER OF ATOMS = {count}")]


def test_count_too_large_in_the_last_frame_is_a_truncated_frame(run, tmp_path):
    ls = lines(run / "g.txt")
    k = _count_line(ls, -1)
    ls[k] = f"{10 ** 9}\n"
    path = _write(tmp_path / "g.txt", "".join(ls))
    with pytest.warns(UserWarning, match=r"dropped the truncated last frame .*: the file ends after row \d+ of 1000000000"):
        r = DumpReader(path)
        assert _peak_mb(lambda: list(r)) < 64
    assert len(r.dropped) == 1


def test_binary_atom_count_not_what_the_chunks_hold(run, tmp_path):
    raw = bytearray((run / "grains.bin").read_bytes())
    start, chunk, nvalues = _binary_offsets(bytes(raw))[1]
    (magic,) = struct.unpack_from("<q", raw, start)
    at = start + 8 + -magic + 8 + 8
    (natoms,) = struct.unpack_from("<q", raw, at)
    frames = list(DumpReader(run / "grains.bin"))
    for count, expected in ((10 ** 9, f"the atom count 1000000000 needs 1000000000 x {nvalues // natoms} = "
                                      f"{10 ** 9 * (nvalues // natoms)} values, but the frame's chunks hold {nvalues}"),
                            (10 ** 18, "1000000000000000000 atoms \\(expected at most 2147483647")):
        bad = bytearray(raw)
        struct.pack_into("<q", bad, at, count)
        (tmp_path / "n.bin").write_bytes(bytes(bad))
        with pytest.raises(DumpFormatError, match=rf"n.bin: (byte \d+: )?timestep {frames[1].step}: {expected}"):
            assert _peak_mb(lambda: list(DumpReader(tmp_path / "n.bin"))) < 64
    bad = bytearray(raw)
    struct.pack_into("<q", bad, at, 10 ** 7)
    (tmp_path / "n.bin").write_bytes(bytes(bad))
    with pytest.warns(UserWarning, match=rf"dropped: .*n.bin: timestep {frames[1].step}: the atom count 10000000"):
        r = DumpReader(tmp_path / "n.bin", skip_bad_frames=True)
        assert [f.step for f in r] == [f.step for f in frames[:1] + frames[2:]]
    assert len(r.dropped) == 1


@pytest.mark.parametrize("kind, item, src", [("atoms", "ITEM: ATOMS", "g.txt"), ("entries", "ITEM: ENTRIES", "c.txt")])
def test_repeated_column_name_names_file_line_and_column(run, tmp_path, kind, item, src):
    ls = lines(run / src)
    k = next(i for i, x in enumerate(ls) if x.startswith(item))
    names = ls[k].split()[2:]
    names[4] = names[1]
    ls[k] = " ".join(item.split() + names) + "\n"
    (tmp_path / src).write_text("".join(ls))
    with pytest.raises(DumpFormatError, match=rf"{src}: line {k + 1}: column '{names[1]}' appears twice in the "
                                              rf"{item} header \(columns 2 and 5\)"):
        list(DumpReader(tmp_path / src, kind))


def _contact_frame_edit(run, tmp_path, frame, edit, name="c.txt"):
    """c.txt with frame ``frame`` rewritten by edit(lines of the frame) -> lines; its timestep."""
    ls = lines(run / "c.txt")
    heads = [i for i, x in enumerate(ls) if x.startswith("ITEM: TIMESTEP")] + [len(ls)]
    a, b = heads[frame], heads[frame + 1]
    ls[a:b] = edit(ls[a:b])
    (tmp_path / name).write_text("".join(ls))
    return int(ls[a + 1])


def _zero_forces(fr):
    names = fr[8].split()[2:]
    out = fr[:9]
    for x in fr[9:]:
        t = x.split()
        for k, name in enumerate(names):
            if name.startswith(("fn", "ft")):
                t[k] = "0"
        out.append(" ".join(t) + "\n")
    return out


def _emptied(fr):
    return fr[:3] + ["0\n"] + fr[4:9]


def _taller(fr):
    lo, hi, tilt = map(float, fr[6].split())
    return fr[:6] + [f"{lo!r} {lo + 1.1 * (hi - lo)!r} {tilt!r}\n"] + fr[7:]


@pytest.mark.parametrize("edit, with_grains, expected", [
    (_zero_forces, False, "\\d+ contact rows, every force zero and no grain frame: no stress at all "
                          "\\(P = 0, so mu = tau/P is undefined\\)"),
    (_emptied, False, "no contact rows and no grain frame: no stress at all"),
    (_zero_forces, True, "\\d+ contact rows, every force zero, but the grains of the grain frame in .*g.txt carry forces"),
    (_emptied, True, "no contact rows, but the grains of the grain frame in .*g.txt carry forces \\(largest \\|f\\| = "),
    (_taller, True, "its box differs from that of the grain frame in .*g.txt: ly = "),
])
def test_contact_frame_without_stress_or_of_another_box(run, tmp_path, capsys, edit, with_grains, expected):
    """Never a ZeroDivisionError nor a silently changed number: refused naming file, timestep and
    what is wrong, or (--skip-bad-frames) dropped and counted, the others' numbers those of the
    unmutated files less that frame."""
    step = _contact_frame_edit(run, tmp_path, 3, edit)
    g = run / "g.txt" if with_grains else None
    with pytest.raises(AnalysisError, match=rf"c.txt: timestep {step}: {expected}"):
        analyse(g, tmp_path / "c.txt")
    s = analyse(g, tmp_path / "c.txt", skip_bad_frames=True)
    assert s.summary["frames"]["dropped"] == 1 and s.summary["frames"]["dropped_detail"][0]["step"] == step
    assert "dropped: " in capsys.readouterr().err
    ref = analyse(g, run / "c.txt", keep_step=lambda t: t != step)
    assert list(s.table["step"]) == list(ref.table["step"])
    keys = [k for k in ("P", "mu", "tau", "P_c", "mu_c", "tau_c", "sigc_xx", "sigc_xy", "sigc_yy", "n_pairs")
            if k in ref.table]
    assert "sigc_xy" in keys and ("mu" in keys) == with_grains
    for k in keys:
        np.testing.assert_array_equal(s.table[k], ref.table[k])


def test_box_within_text_precision_is_the_same_box(run, tmp_path):
    """The contact frame's box printed with 6 digits (%g, as older LAMMPS writes) is the same box."""
    def rounded(fr):
        return fr[:5] + [" ".join(f"{float(v):g}" for v in x.split()) + "\n" for x in fr[5:8]] + fr[8:]
    _contact_frame_edit(run, tmp_path, 3, rounded)
    a = analyse(run / "g.txt", tmp_path / "c.txt").summary["observables"]
    b = analyse(run / "g.txt", run / "c.txt").summary["observables"]
    assert a["mu"]["value"] == b["mu"]["value"]


def test_analyse_output_refuses_a_folder_of_the_users_files(run, tmp_path):
    """-o DIR: a new or empty folder, or one holding a previous shearcell analysis; never the user's files."""
    def analyse_into(out):
        return subprocess.run(["shearcell", "analyse", "--grains", str(run / "g.txt"), "--contacts",
                               str(run / "c.txt"), "-o", str(out)], capture_output=True, text=True)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("my notes\n")
    (mine / "summary.json").write_text("{}\n")     # a file of the user's that an analysis would write
    r = analyse_into(mine)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert f"{mine}: holds files that no shearcell analysis wrote (notes.txt, summary.json)" in r.stderr
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt", "summary.json"]
    assert (mine / "summary.json").read_text() == "{}\n"
    empty = tmp_path / "empty"
    empty.mkdir()
    assert analyse_into(empty).returncode == 0
    first = json.loads((empty / "summary.json").read_text())
    r = analyse_into(empty)                          # a previous analysis is replaced
    assert r.returncode == 0, r.stderr
    assert json.loads((empty / "summary.json").read_text())["observables"] == first["observables"]
    (empty / "mine.csv").write_text("1,2\n")
    r = analyse_into(empty)
    assert r.returncode == 1 and "(mine.csv)" in r.stderr
    assert analyse_into(tmp_path / "new").returncode == 0


#: address space of the CLI in the test below: enough for the analysis of the fixture (checked), far
#: below what a count of 10^9 atoms would ask (10^9 rows x 13 columns x 8 bytes = 104 GB)
CLI_ADDRESS_SPACE = 2 << 30


@pytest.mark.parametrize("suffix", [".txt", ".gz", ".bin"])
def test_cli_under_an_address_space_limit_refuses_a_billion_atoms(run, tmp_path, suffix):
    import resource

    def limit():
        resource.setrlimit(resource.RLIMIT_AS, (CLI_ADDRESS_SPACE, CLI_ADDRESS_SPACE))

    def cli(grains, out):
        return subprocess.run(["shearcell", "analyse", "--grains", str(grains), "--contacts", str(run / "c.txt"),
                               "-o", str(out)], capture_output=True, text=True, preexec_fn=limit)
    if suffix == ".bin":
        raw = bytearray((run / "grains.bin").read_bytes())
        start, _, _ = _binary_offsets(bytes(raw))[2]
        (magic,) = struct.unpack_from("<q", raw, start)
        struct.pack_into("<q", raw, start + 8 + -magic + 8 + 8, 10 ** 9)
        (tmp_path / "g.bin").write_bytes(bytes(raw))
        path, expected = tmp_path / "g.bin", r"g.bin: timestep \d+: the atom count 1000000000 needs"
    else:
        ls = lines(run / "g.txt")
        k = _count_line(ls, 2)
        ls[k] = f"{10 ** 9}\n"
        path = _write(tmp_path / f"g{suffix}", "".join(ls))
        expected = rf"g{suffix}: line {k + 1}: timestep \d+: NUMBER OF ATOMS = 1000000000, but the frame has"
    intact = cli(run / ("grains.bin" if suffix == ".bin" else "g.txt"), tmp_path / "ok")
    assert intact.returncode == 0, intact.stderr[-2000:]
    r = cli(path, tmp_path / "out")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "MemoryError" not in r.stderr, r.stderr[-2000:]
    assert re.search(expected, r.stderr), r.stderr
    assert not (tmp_path / "out").exists()
