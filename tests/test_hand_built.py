"""Hand-built configurations with known answers (no engine): lattice, single pair, uniform motion."""
import math

import numpy as np
import pytest

from shearcell.analysis.box import Box
from shearcell.analysis.driver import analyse
from shearcell.analysis.observables import (contacts, frame_record, grains_from_frame,
                                            interactions_from_frame)
from shearcell.analysis.readers import DumpReader

from dumpwriter import frame_text


def square_lattice(n=6, a=0.9, k=100.0):
    """n x n disks of diameter 1 on a square lattice of spacing a < 1 (periodic): every bond
    pushes with F = k (1 - a) along the bond."""
    ids, xs, ys = [], [], []
    for i in range(n):
        for j in range(n):
            ids.append(i * n + j + 1)
            xs.append((i + 0.5) * a)
            ys.append((j + 0.5) * a)
    L = n * a
    grains = {"id": ids, "type": [1] * len(ids), "radius": [0.5] * len(ids),
              "mass": [math.pi / 4] * len(ids), "x": xs, "y": ys, "z": [0.0] * len(ids),
              "vx": [0.0] * len(ids), "vy": [0.0] * len(ids), "vz": [0.0] * len(ids)}
    F = k * (1 - a)
    rows = {"id1": [], "id2": [], "dx": [], "dy": [], "fnx": [], "fny": [], "ftx": [], "fty": []}
    for i in range(n):
        for j in range(n):
            me = i * n + j + 1
            for di, dj in ((1, 0), (0, 1)):
                other = ((i + di) % n) * n + (j + dj) % n + 1
                # dx = x_i - x_j; the force on i pushes it away from j
                rows["id1"].append(me)
                rows["id2"].append(other)
                rows["dx"].append(-a * di)
                rows["dy"].append(-a * dj)
                rows["fnx"].append(-F * di)
                rows["fny"].append(-F * dj)
                rows["ftx"].append(0.0)
                rows["fty"].append(0.0)
    return grains, rows, L, F


def test_isotropic_lattice_has_no_shear_and_no_correlation(tmp_path):
    grains, rows, L, F = square_lattice()
    box = (0.0, L, 0.0, L, -0.5, 0.5)
    gtext = "".join(frame_text(s, grains, box) for s in (0, 10, 20))
    ctext = "".join(frame_text(s, rows, box, kind="entries") for s in (0, 10, 20))
    (tmp_path / "g.txt").write_text(gtext)
    (tmp_path / "c.txt").write_text(ctext)
    res = analyse(tmp_path / "g.txt", tmp_path / "c.txt", shear_rate=0.0)
    o = res.summary["observables"]
    a = 0.9
    # each grain has 4 bonds of length a pushing with F: P = (1/V) * N * 2 bonds * F * a / 2 ... exactly:
    # sigma_xx = -(1/V) sum_pairs F_x dx_x = -(N F a)/L^2 (one x-bond per grain)
    N = 36
    assert o["P"]["value"] == pytest.approx(N * F * a / L ** 2, rel=1e-14)
    assert o["tau"]["value"] == pytest.approx(0.0, abs=1e-14)
    assert o["mu"]["value"] == pytest.approx(0.0, abs=1e-14)
    assert o["C"]["value"] == pytest.approx(0.0, abs=1e-14)
    assert o["Z"]["value"] == 4.0 and o["Z_nr"]["value"] == 4.0
    assert o["rattler_fraction"]["value"] == 0.0
    assert o["phi"]["value"] == pytest.approx(N * math.pi / 4 / L ** 2, rel=1e-14)
    assert o["dl_x"]["value"] == pytest.approx(a / 2 * math.sqrt(0.5), rel=1e-12)  # l_x = +-a/2 on half the contacts
    assert o["mean_F_y"]["value"] == pytest.approx(0.0, abs=1e-14)


def test_single_pair_branch_vectors_and_signs():
    """Two disks, radii 0.5 and 0.7, centres along 30 degrees, overlap 0.1: signs of F_y l_x."""
    r_g, r_h, delta = 0.5, 0.7, 0.1
    dist = r_g + r_h - delta
    th = math.radians(30)
    n = np.array([math.cos(th), math.sin(th)])
    xg = np.array([3.0, 3.0])
    xh = xg + dist * n
    Fmag = 2.0
    F_on_g = -Fmag * n                  # repulsion pushes g away from h
    text_g = frame_text(5, {"id": [1, 2], "type": [1, 1], "radius": [r_g, r_h], "mass": [1, 1],
                            "x": [xg[0], xh[0]], "y": [xg[1], xh[1]], "z": [0, 0]})
    text_c = frame_text(5, {"id1": [1], "id2": [2], "dx": [xg[0] - xh[0]], "dy": [xg[1] - xh[1]],
                            "fnx": [F_on_g[0]], "fny": [F_on_g[1]], "ftx": [0.0], "fty": [0.0]},
                        kind="entries")
    import tempfile, pathlib
    with tempfile.TemporaryDirectory() as d:
        d = pathlib.Path(d)
        (d / "g.txt").write_text(text_g)
        (d / "c.txt").write_text(text_c)
        g = grains_from_frame(next(iter(DumpReader(d / "g.txt"))))
        it = interactions_from_frame(next(iter(DumpReader(d / "c.txt", "entries"))), g.box)
    c = contacts(g, it)
    # contact on g: branch (r_g - delta/2) n, force F_on_g; on h: -(r_h - delta/2) n and -F
    np.testing.assert_allclose(c.l[0], (r_g - delta / 2) * n, rtol=1e-14)
    np.testing.assert_allclose(c.l[1], -(r_h - delta / 2) * n, rtol=1e-14)
    np.testing.assert_allclose(c.F[0], F_on_g, rtol=1e-14)
    np.testing.assert_allclose(c.F[1], -F_on_g, rtol=1e-14)
    np.testing.assert_allclose(c.point[0], xg + (r_g - delta / 2) * n, rtol=1e-14)
    # compressive contact along +30 deg: both contacts have F_y l_x < 0
    assert np.all(c.F[:, 1] * c.l[:, 0] < 0)
    rec = frame_record(g, it)
    V = 100.0
    # sigma_yx = (1/V) sum F_y l_x = -(1/V) Fmag dist sin cos  (tension positive: negative)
    assert rec["sigc_yx"] == pytest.approx(-Fmag * dist * math.sin(th) * math.cos(th) / V, rel=1e-13)
    assert rec["sigc_xx"] == pytest.approx(-Fmag * dist * math.cos(th) ** 2 / V, rel=1e-13)
    assert rec["P"] == pytest.approx(Fmag * dist / (2 * V), rel=1e-13)


def test_uniformly_moving_sheared_packing_has_no_kinetic_stress(tmp_path):
    rng = np.random.default_rng(1)
    n = 200
    x, y = rng.uniform(0, 10, n), rng.uniform(0, 10, n)
    gdot, U, W = 0.3, -0.7, 0.25
    cols = {"id": np.arange(1, n + 1), "type": np.ones(n), "radius": np.full(n, 0.4),
            "mass": rng.uniform(0.5, 1.5, n), "x": x, "y": y, "z": np.zeros(n),
            "vx": U + gdot * y, "vy": np.full(n, W), "vz": np.zeros(n)}
    (tmp_path / "g.txt").write_text(frame_text(0, cols) + frame_text(1, cols))
    res = analyse(tmp_path / "g.txt")
    t = res.table
    for k in ("sigk_xx", "sigk_xy", "sigk_yy"):
        assert np.all(np.abs(t[k]) < 1e-13), k
    assert np.all(np.abs(t["T"]) < 1e-25)
    assert t["gamma_dot_profile"][0] == pytest.approx(gdot, rel=1e-12)
    assert t["u0"][0] == pytest.approx(U, rel=1e-12)
    # grains only: what needs contacts is named, not silently zero
    assert "mu" in res.summary["not_computed"] and "C" in res.summary["not_computed"]


def test_box_from_bounds_round_trip():
    b = Box.from_lammps_bounds(np.array([[-1.0, 11.0, 2.0], [0.0, 8.0, 0.0], [-0.5, 0.5, 0.0]]), True, 2)
    assert (b.lx, b.ly, b.xy, b.xlo) == (10.0, 8.0, 2.0, -1.0)
    assert b.volume == 80.0
