"""Every LAMMPS dump in MDAnalysisTests' data folder: ids, positions (wrapped the same way) and box
agree with MDAnalysis's own reader to the files' precision; the two malformed ones are refused with
the line named (MDAnalysis reads them by column position and silently shifts the values)."""
import glob
import os
import warnings

import numpy as np
import pytest

from shearcell.analysis.readers import DumpFormatError, DumpReader

mda = pytest.importorskip("MDAnalysis")
tests_data = pytest.importorskip("MDAnalysisTests")
DATA = os.path.join(os.path.dirname(tests_data.__file__), "data", "lammps")
FILES = sorted(os.path.basename(f) for f in glob.glob(os.path.join(DATA, "*.lammpstrj*")) +
               glob.glob(os.path.join(DATA, "*.dump")))
MALFORMED = {
    # a row with more values than the ITEM: ATOMS line names
    "wat.lammpstrj_long.bz2": r"wat.lammpstrj_long.bz2: line 10: more numbers than columns \(expected 5 numbers a line\)",
    "spce_no_coords.lammpstrj.bz2": r"spce_no_coords.lammpstrj.bz2: line \d+: more numbers than columns",
}


def ours(name):
    # the columns an analysis reads (positions); string columns such as 'element' are skipped
    return list(DumpReader(os.path.join(DATA, name), required=("id",), finite=("id", "x", "y", "z")))


def edge_vectors(dimensions):
    """LAMMPS-style edge vectors (rows) from MDAnalysis's lengths and angles."""
    from MDAnalysis.lib.mdamath import triclinic_vectors
    return triclinic_vectors(dimensions)


def wrapped_fractions(r, h):
    """Fractional coordinates of positions r (relative to the box origin) in [0, 1)."""
    s = np.linalg.solve(h, r.T).T
    return s - np.floor(s)


def test_the_data_folder_holds_the_expected_dumps():
    assert len(FILES) >= 10 and "albite_triclinic.dump" in FILES


@pytest.mark.parametrize("name", [f for f in FILES if f not in MALFORMED])
def test_ids_positions_and_box_agree_with_mdanalysis(name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        u = mda.Universe(os.path.join(DATA, name), format="LAMMPSDUMP")
    frames = ours(name)
    assert len(frames) == len(u.trajectory)
    for ts, f in zip(u.trajectory, frames):
        b = f.box
        h = b.h                                 # columns: a, b, c
        # the box: MDAnalysis's lengths and angles of the same edge vectors
        vec = edge_vectors(ts.dimensions)
        np.testing.assert_allclose(vec, h.T, rtol=0, atol=1e-4 * max(b.lx, b.ly, b.lz))
        order = np.argsort(f["id"])
        np.testing.assert_array_equal(u.atoms.ids, f["id"][order].astype(int))
        # positions, both wrapped into the box by whole edge vectors and compared as fractions
        r_ours = np.column_stack([f["x"], f["y"], f["z"]])[order] - [b.xlo, b.ylo, b.zlo]
        r_mda = u.atoms.positions.astype(float)
        # MDAnalysis subtracts the box origin from every position, also from scaled ones that its
        # transform_StoR already gave relative to the origin (LAMMPS: x = xlo + xs lx + ys xy + zs xz)
        if f.coordinates.startswith("scaled"):
            r_mda = r_mda + [b.xlo, b.ylo, b.zlo]
        d = wrapped_fractions(r_ours, h) - wrapped_fractions(r_mda, h)
        d -= np.round(d)                        # 0.999.. against 0.000..
        # float32 positions in MDAnalysis, 6 significant digits in most files
        np.testing.assert_allclose(d, 0, atol=2e-5)
    assert frames[0].coordinates in ("wrapped", "scaled", "unwrapped (wrapped into the box)",
                                     "unwrapped with image flags", "scaled unwrapped (wrapped into the box)")


@pytest.mark.parametrize("name", list(MALFORMED))
def test_malformed_dumps_are_refused_with_the_line(name):
    assert name in FILES
    with pytest.raises(DumpFormatError, match=MALFORMED[name]):
        ours(name)


def test_albite_without_final_newline_keeps_its_only_frame():
    raw = open(os.path.join(DATA, "albite_triclinic.dump"), "rb").read()
    assert not raw.endswith(b"\n")
    r = DumpReader(os.path.join(DATA, "albite_triclinic.dump"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        frames = list(r)
    assert len(frames) == 1 and not r.dropped and len(frames[0]) == 17
    assert frames[0].coordinates == "scaled"
