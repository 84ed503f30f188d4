"""Dump dialects other LAMMPS set-ups write: each variant of one real sheared run gives the plain
file's summary (to 1e-9 relative)."""
import bz2
import gzip
import lzma

import numpy as np
import pytest

from shearcell.analysis.driver import analyse
from shearcell.analysis.readers import DumpFormatError, DumpReader
from shearcell.deck import render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict
from dumpwriter import frame_text


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("dialects")
    s = Scene.from_dict(scene_dict(
        N=150, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.2},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, out)
    text = []
    for f in DumpReader(out / "grains.bin"):
        b = f.box
        text.append(frame_text(f.step, f.columns, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz), b.xy))
    (out / "g.txt").write_text("".join(text))
    return out


def summary(run, grains, contacts=None, **kw):
    return analyse(grains, contacts or run / "contacts.txt", shear_rate=0.1, **kw).summary


def same(a, b):
    assert a["frames"]["read"] == b["frames"]["read"]
    assert set(a["observables"]) == set(b["observables"])
    for k, v in a["observables"].items():
        assert b["observables"][k]["value"] == pytest.approx(v["value"], rel=1e-9, abs=1e-12), k


def zstd(data: bytes) -> bytes:
    import zstandard
    return zstandard.ZstdCompressor().compress(data)


@pytest.mark.parametrize("kind, compress", [("gz", gzip.compress), ("bz2", bz2.compress), ("xz", lzma.compress),
                                            ("zst", zstd)])
def test_compressed_dumps_stream_by_suffix_or_magic(run, tmp_path, kind, compress):
    plain = summary(run, run / "g.txt")
    for name in (f"g.txt.{kind}", f"g_{kind}_renamed.txt"):      # the suffix, or only the magic bytes
        (tmp_path / name).write_bytes(compress((run / "g.txt").read_bytes()))
        (tmp_path / f"c.{name}").write_bytes(compress((run / "contacts.txt").read_bytes()))
        same(plain, summary(run, tmp_path / name, tmp_path / f"c.{name}"))


@pytest.mark.parametrize("kind, compress", [("bz2", bz2.compress), ("xz", lzma.compress), ("zst", zstd)])
def test_truncated_compressed_dump_drops_its_last_frame(run, tmp_path, kind, compress):
    data = compress((run / "g.txt").read_bytes())
    (tmp_path / f"g.txt.{kind}").write_bytes(data[: len(data) * 9 // 10])
    r = DumpReader(tmp_path / f"g.txt.{kind}")
    with pytest.warns(UserWarning, match=rf"g.txt.{kind}: (dropped the truncated last frame|truncated: the "
                                         rf"{'bzip2' if kind == 'bz2' else kind} stream ends early)"):
        got = list(r)
    n = len(list(DumpReader(run / "g.txt")))
    # bzip2 decodes whole 900 kB blocks: a cut block yields nothing, and the loss is still reported
    assert len(got) < n and len(r.dropped) == 1 and (len(got) > 0 or kind == "bz2")


def test_corrupted_compressed_dump_names_the_file(run, tmp_path):
    data = bytearray(bz2.compress((run / "g.txt").read_bytes()))
    data[len(data) // 2: len(data) // 2 + 64] = b"\0" * 64
    (tmp_path / "g.txt.bz2").write_bytes(bytes(data))
    with pytest.raises(DumpFormatError, match=r"g.txt.bz2: after line \d+: corrupted bzip2 data"):
        list(DumpReader(tmp_path / "g.txt.bz2"))


def test_last_row_without_final_newline_ends_a_complete_frame(run, tmp_path):
    text = (run / "g.txt").read_bytes()
    (tmp_path / "g.txt").write_bytes(text.rstrip(b"\n"))
    r = DumpReader(tmp_path / "g.txt")
    with __import__("warnings").catch_warnings():
        __import__("warnings").simplefilter("error")
        got = list(r)
    assert len(got) == len(list(DumpReader(run / "g.txt"))) and not r.dropped
    same(summary(run, run / "g.txt"), summary(run, tmp_path / "g.txt"))
    # a last row with fewer columns is a truncated frame, and the reason says so
    (tmp_path / "cut.txt").write_bytes(text.rstrip(b"\n").rsplit(b" ", 3)[0])
    r = DumpReader(tmp_path / "cut.txt")
    with pytest.warns(UserWarning, match=r"dropped the truncated last frame \(timestep \d+\): the file ends inside "
                                         r"row 150 of 150 \(\d+ of \d+ columns\)"):
        assert len(list(r)) == len(got) - 1
    # a frame with rows missing: the rows are counted
    lines = text.decode().splitlines(keepends=True)
    (tmp_path / "rows.txt").write_text("".join(lines[:-10]))
    r = DumpReader(tmp_path / "rows.txt")
    with pytest.warns(UserWarning, match=r"the file ends after row 140 of 150"):
        list(r)
    # a file that stops inside a frame header
    head = max(i for i, x in enumerate(lines) if x.startswith("ITEM: TIMESTEP"))
    (tmp_path / "head.txt").write_text("".join(lines[:head + 3]).rstrip("\n"))
    r = DumpReader(tmp_path / "head.txt")
    with pytest.warns(UserWarning, match=r"the file ends inside the frame header"):
        list(r)
    assert np.array_equal(got[0]["x"], list(DumpReader(run / "g.txt"))[0]["x"])


def _variant(run, path, change):
    """The run's grain dump as text, each frame's columns changed by change(columns, box)."""
    text = []
    for f in DumpReader(run / "grains.bin"):
        b = f.box
        cols = change({k: v.copy() for k, v in f.columns.items()}, b)
        text.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz), b.xy))
    path.write_text("".join(text))


def _images(n, seed):
    rng = np.random.default_rng(seed)
    return rng.integers(-3, 4, n).astype(float), rng.integers(-2, 3, n).astype(float)


def _rename(cols, new):
    out = {}
    for k, v in cols.items():
        out[new.get(k, k)] = v
    return out


def scaled(cols, b):
    ys = (cols["y"] - b.ylo) / b.ly
    xs = (cols["x"] - b.xlo - ys * b.xy) / b.lx
    cols["x"], cols["y"] = xs, ys
    if "z" in cols:                     # the deck's 2D dumps have no z
        cols["z"] = (cols["z"] - b.zlo) / b.lz
    return _rename(cols, {"x": "xs", "y": "ys", "z": "zs"})


def unwrapped(flags):
    def change(cols, b):
        ix, iy = _images(len(cols["x"]), 5)
        cols["x"] = cols["x"] + ix * b.lx + iy * b.xy
        cols["y"] = cols["y"] + iy * b.ly
        cols = _rename(cols, {"x": "xu", "y": "yu", "z": "zu"})
        if flags:
            cols["ix"], cols["iy"], cols["iz"] = ix, iy, np.zeros_like(ix)
        return cols
    return change


def outside(cols, b):
    """Grains moved by whole box vectors, with the Lees-Edwards velocity shift of the images."""
    ix, iy = _images(len(cols["x"]), 9)
    cols["x"] = cols["x"] + ix * b.lx + iy * b.xy
    cols["y"] = cols["y"] + iy * b.ly
    cols["vx"] = cols["vx"] + iy * 0.1 * b.ly
    return cols


@pytest.mark.parametrize("name, change, form", [
    ("scaled", scaled, "scaled"),
    ("unwrapped_flags", unwrapped(True), "unwrapped with image flags"),
    ("unwrapped", unwrapped(False), "unwrapped (wrapped into the box)"),
    ("outside", outside, "wrapped"),
])
def test_coordinate_forms_give_the_plain_summary(run, tmp_path, name, change, form):
    plain = summary(run, run / "g.txt")
    _variant(run, tmp_path / f"{name}.txt", change)
    s = summary(run, tmp_path / f"{name}.txt")
    same(plain, s)
    assert s["dimension"] == 2 and s["coordinates"]["forms"] == [form]
    assert plain["coordinates"] == {"forms": ["wrapped"], "grains_wrapped_into_the_box": 0}
    if name == "outside":
        assert s["coordinates"]["grains_wrapped_into_the_box"] > 0.5 * plain["frames"]["read"] * 150
    # and the grains' positions themselves: those of the run, to rounding
    for a, b in zip(DumpReader(run / "grains.bin"), DumpReader(tmp_path / f"{name}.txt")):
        from shearcell.analysis.observables import grains_from_frame
        ga, gb = grains_from_frame(a, gamma_dot=0.1), grains_from_frame(b, gamma_dot=0.1)
        np.testing.assert_allclose(gb.x, ga.x, rtol=0, atol=1e-12)
        np.testing.assert_allclose(gb.v, ga.v, rtol=0, atol=1e-12)


def test_string_column_no_observable_needs_is_skipped(run, tmp_path):
    ls = (run / "g.txt").read_text().splitlines(keepends=True)
    out = []
    for x in ls:
        if x.startswith("ITEM: ATOMS"):
            out.append(x.replace("ITEM: ATOMS id ", "ITEM: ATOMS id element "))
        elif len(x.split()) > 6 and not x.startswith("ITEM"):
            t = x.split()
            out.append(" ".join([t[0], "Si" if int(t[0]) % 2 else "O"] + t[1:]) + "\n")
        else:
            out.append(x)
    (tmp_path / "g.txt").write_text("".join(out))
    same(summary(run, run / "g.txt"), summary(run, tmp_path / "g.txt"))
    # read for every column (no analysis to say which are needed): the column is named
    with pytest.raises(DumpFormatError, match=r"g.txt: line 10: column element: '(Si|O)' is not a number"):
        list(DumpReader(tmp_path / "g.txt"))
    # a non-numeric value in a column the analysis needs: file, line and column named
    head = next(i for i, x in enumerate(out) if x.startswith("ITEM: ATOMS"))
    k = head + 30
    t = out[k].split()
    t[out[head].split()[2:].index("vx")] = "fast"
    out[k] = " ".join(t) + "\n"
    (tmp_path / "g2.txt").write_text("".join(out))
    with pytest.raises(DumpFormatError, match=rf"g2.txt: line {k + 1}: column vx: 'fast' is not a number"):
        summary(run, tmp_path / "g2.txt")


def test_contacts_without_branch_geometry_are_rebuilt_from_positions(run, tmp_path, capsys):
    text = []
    for f in DumpReader(run / "contacts.txt", "entries"):
        b = f.box
        cols = {k: v for k, v in f.columns.items() if k not in ("dx", "dy")}
        text.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz),
                               b.xy, "entries"))
    (tmp_path / "c.txt").write_text("".join(text))
    s = summary(run, run / "g.txt", tmp_path / "c.txt")
    plain = summary(run, run / "g.txt")
    # LAMMPS's dx comes from ghost images built before the step's last box deformation, so across
    # the y boundary it differs from the dumped box's minimum image by gamma_dot L_y dt (~6e-4 d here,
    # for the tenth of the pairs that cross it: measured up to 1.0e-4 relative, in beta)
    assert set(s["observables"]) == set(plain["observables"])
    for k in ("mu", "P", "P_yy", "tau", "Z", "C", "beta", "f", "A", "dl_x", "alpha_l", "dF_y"):
        v = plain["observables"][k]["value"]
        assert s["observables"][k]["value"] == pytest.approx(v, rel=3e-4), k
    assert s["observables"]["phi"]["value"] == plain["observables"]["phi"]["value"]
    assert "rebuilt from the grain positions" in s["assumed"]["geometry"]
    assert "no dx dy columns: contact branch vectors rebuilt" in capsys.readouterr().err
    with pytest.raises(DumpFormatError, match=r"c.txt: step \d+: missing required column\(s\) dx, dy"):
        analyse(contacts=tmp_path / "c.txt")


def test_unwrapped_columns_mapped_as_x_are_read_as_unwrapped(run, tmp_path):
    _variant(run, tmp_path / "u.txt", unwrapped(False))
    s = summary(run, tmp_path / "u.txt", columns={"x": "xu", "y": "yu", "z": "zu"})
    same(summary(run, run / "g.txt"), s)
    assert s["coordinates"]["forms"] == ["unwrapped (wrapped into the box)"]


@pytest.mark.parametrize("kind, compress", [("xz", lzma.compress), ("zst", zstd)])
def test_a_stream_cut_anywhere_is_truncation_never_a_bad_number(run, tmp_path, kind, compress):
    # a cut inside a number (e.g. '-0.12' -> '-') must read as a truncated frame, not as garbage
    data = compress((run / "g.txt").read_bytes())
    n = len(list(DumpReader(run / "g.txt")))
    for q in (0.31, 0.5, 0.77, 0.9, 0.97, 0.999):
        path = tmp_path / f"g{q}.txt.{kind}"
        path.write_bytes(data[: int(len(data) * q)])
        r = DumpReader(path)
        with pytest.warns(UserWarning, match="truncated|ends early"):
            got = list(r)
        assert len(got) < n and len(r.dropped) == 1, q
