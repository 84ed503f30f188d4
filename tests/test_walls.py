"""Geometry 'walls': scene rules, decks holding only what the scene needs, profiles (exact
invariants), and short real runs in LAMMPS and LIGGGHTS that reach a steady core and agree."""
from __future__ import annotations

import math

import numpy as np
import pytest

from shearcell.analysis.profiles import (bin_edges, core_from_phi, frame_profiles, linear_rate,
                                         shear_rate_profile, slab_shares)
from shearcell.analysis.walls import analyse_walls
from shearcell.deck import render
from shearcell.run import run_scene
from shearcell.scene import Scene, SceneError
from shearcell.walls import walls_packing

from conftest import scene_dict

WALLS = dict(geometry="walls", N=300, seed=11, loading={"protocol": "pressure", "I": 0.1},
             # the tangential dashpot off: the one frictional law both engines give alike (docs/contact-laws.md)
             contact={"gammat_over_gamman": 0.0},
             strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 4},
             output={"timeseries_every": 0.02, "grains_every": 0.1, "contacts_every": 0.1},
             observables=["rheology", "decomposition", "accelerations", "force_distribution"],
             walls={"core_margin": 3.0})


def walls_scene(**over) -> Scene:
    return Scene.from_dict(scene_dict(**{**WALLS, **over}), "walls.yaml")


# --- scene ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("over, expected", [
    ({"engine": "liggghts"}, ["field 'engine' = 'liggghts'", "field 'geometry' = 'lees-edwards'"]),
    ({"walls": {"layers": 2}}, ["field 'walls'", "geometry: walls"]),
    ({"geometry": "walls", "engine": "liggghts", "walls": {"inertia": "sphere"}},
     ["field 'walls.inertia' = 'sphere'", "field 'engine' = 'liggghts'"]),
    ({"geometry": "walls", "walls": {"aspect": 0.1}}, ["field 'walls.aspect'"]),
    # what a walls run cannot compute is refused, not silently left out
    ({"geometry": "walls", "observables": ["rheology", "correlations"]},
     ["field 'observables'", "'correlations'", "geometry 'walls'"]),
    ({"geometry": "walls", "observables": ["collisions", "virial_check"]},
     ["'collisions'", "'virial_check'", "remove them"]),
    # LIGGGHTS cannot give a frictional law with a tangential dashpot exactly (docs/contact-laws.md)
    ({"geometry": "walls", "engine": "liggghts"},
     ["field 'contact.gammat_over_gamman' = 0.5", "engine 'liggghts'", "caps only the tangential spring"]),
])
def test_bad_walls_scenes_name_the_fields(over, expected):
    with pytest.raises(SceneError) as exc:
        Scene.from_dict(scene_dict(**over), "bad.yaml")
    for text in expected:
        assert text in str(exc.value)


def test_default_scene_is_lees_edwards_in_lammps_with_disk_inertia():
    s = Scene.from_dict(scene_dict(), "s.yaml")
    assert (s.geometry, s.engine, s.inertia) == ("lees-edwards", "lammps", "disk")
    assert walls_scene(engine="liggghts").inertia == "disk"
    assert walls_scene(walls={"inertia": "sphere"}).inertia == "sphere"


# --- packing -------------------------------------------------------------------------------------
@pytest.mark.parametrize("D", [2, 3])
def test_walls_packing_has_no_overlap_and_rows_that_hold_the_grains(D):
    s = walls_scene(dimension=D, N=200 if D == 2 else 300)
    pk = walls_packing(s)
    x, r = pk.positions, pk.diameters / 2
    L = pk.L_x
    d = x[:, None, :] - x[None, :, :]
    d[..., 0] -= L * np.round(d[..., 0] / L)
    if D == 3:
        d[..., 2] -= L * np.round(d[..., 2] / L)
    dist = np.linalg.norm(d[..., :D], axis=2)
    np.fill_diagonal(dist, np.inf)
    assert (dist - (r[:, None] + r[None, :])).min() > 0
    flow_y = x[:pk.n_flow, 1]
    assert pk.y_bottom_surface < flow_y.min() and flow_y.max() < pk.y_top_surface
    assert float(f"{L:g}") == L          # LIGGGHTS's %g box header holds L_x exactly


# --- decks ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_walls_decks_hold_only_what_the_scene_needs(engine):
    bare = render(walls_scene(engine=engine, observables=[])).text
    full = render(walls_scene(engine=engine, observables=["rheology"])).text
    for text in (bare, full):
        assert "deform" not in text and "xy" not in text.replace("xy0", "")
        assert "aveforce" in text and "setforce" in text
        assert "guard_overlap" in text and "guard_temperature" in text and "guard_height_low" in text
    assert "dump            contacts" not in bare and "dump            grains" not in bare
    assert "dump            contacts" in full and "dump            grains" in full
    if engine == "liggghts":
        assert "pair/gran/local delta" in bare and "force_normal" not in bare
        assert "communicate     single vel yes" in full and "disc" not in full
    else:
        assert "pair/local dx dy fx fy p1 p2" in full and "nve/sphere disc" in full
        sphere = render(walls_scene(walls={"inertia": "sphere"})).text
        assert "fix             integrate flow nve/sphere\n" in sphere


# --- profiles: exact invariants and hand-built answers --------------------------------------------
@pytest.fixture
def random_layer():
    rng = np.random.default_rng(3)
    n, D, area = 400, 2, 12.0
    y = rng.uniform(1.0, 29.0, n)
    radius = rng.uniform(0.4, 0.6, n)
    mass = math.pi * radius ** 2
    v = rng.normal(size=(n, D))
    nc = 700
    owner = rng.integers(0, n, nc)
    Fl = rng.normal(size=(nc, D, D))
    return y, radius, mass, v, owner, Fl, area, D


@pytest.mark.parametrize("width", [0.37, 1.0, 2.5, 7.0])
def test_profile_integrals_do_not_depend_on_bin_width(random_layer, width):
    y, radius, mass, v, owner, Fl, area, D = random_layer
    edges = bin_edges(0.0, 30.0, width)
    p = frame_profiles(y, radius, mass, v, edges, area, D, y[owner], Fl)
    assert (p["phi"] * p["V"]).sum() == pytest.approx((math.pi * radius ** 2).sum(), rel=1e-12)
    assert (p["sigc"] * p["V"][:, None, None]).sum(axis=0) == pytest.approx(Fl.sum(axis=0), rel=1e-12)
    shares = slab_shares(y, radius, edges, D)
    momentum = (shares * (mass / shares.sum(axis=1))[:, None] * v[:, 0][:, None]).sum()
    assert momentum == pytest.approx((mass * v[:, 0]).sum(), rel=1e-12)


def test_slab_shares_of_a_sphere_and_a_disk_are_exact():
    r = np.array([0.5])
    # a disk cut through its centre: half its area in each slab; a sphere likewise
    assert slab_shares(np.array([1.0]), r, np.array([0.0, 1.0, 2.0]), 2)[0] == pytest.approx([math.pi / 8] * 2)
    assert slab_shares(np.array([1.0]), r, np.array([0.0, 1.0, 2.0]), 3)[0] == pytest.approx([math.pi / 12] * 2)
    # a cap of height r/2 of a sphere: pi h^2 (3r - h)/3
    h = 0.25
    cap = slab_shares(np.array([0.0]), r, np.array([0.25, 1.0]), 3)[0][0]
    assert cap == pytest.approx(math.pi * h * h * (3 * 0.5 - h) / 3)


def test_linear_velocity_profile_gives_its_rate():
    rng = np.random.default_rng(5)
    n, gdot, u0 = 3000, 0.0731, -0.4
    y = rng.uniform(0.0, 40.0, n)
    radius = np.full(n, 0.05)         # small grains: slab shares ~ centre assignment
    v = np.column_stack([u0 + gdot * y, np.zeros(n)])
    p = frame_profiles(y, radius, np.ones(n), v, bin_edges(0.0, 40.0, 2.0), 1.0, 2)
    got_u0, got = linear_rate(p["y"], p["vx"])
    assert got == pytest.approx(gdot, rel=2e-3) and got_u0 == pytest.approx(u0, abs=0.01)
    # the gradient of an exactly linear profile is its slope everywhere
    yb = np.linspace(0, 10, 11)
    assert shear_rate_profile(yb, 2.0 + gdot * yb) == pytest.approx(np.full(11, gdot))


def test_core_from_phi_excludes_layered_bins_near_walls():
    y = np.arange(0.5, 30.0, 1.0)
    phi = np.full_like(y, 0.80)
    phi[:4] = [0.45, 0.70, 0.74, 0.84]      # layering at the bottom wall
    phi[-2:] = [0.72, 0.44]
    margin = core_from_phi(y, phi, 0.0, 30.0, 0.03)
    # smoothed over 3 bins: 0.63, 0.76 are out, then (0.74 + 0.84 + 0.80)/3 is in: three bins out
    assert margin == pytest.approx(3.0)
    assert core_from_phi(y, np.full_like(y, 0.8), 0.0, 30.0, 0.03) == 2.0   # the stated minimum


# --- real runs in both engines --------------------------------------------------------------------
@pytest.fixture(scope="module")
def walls_runs(tmp_path_factory):
    out = {}
    for engine in ("lammps", "liggghts"):
        folder = tmp_path_factory.mktemp(f"walls-{engine}")
        meta = run_scene(walls_scene(engine=engine), folder)
        out[engine] = (meta, folder, analyse_walls(folder))
    return out


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_core_decomposition_closes_mu(walls_runs, engine):
    # docs/physics.md: mu = beta f + n_c <F_y><l_x>/P + kinetic part; in a dense core the mean term
    # vanishes by symmetry and the kinetic part is a few per cent at I ~ 0.1
    res = walls_runs[engine][2]
    bf = res["beta"]["value"] * res["f"]["value"]
    se = bf * math.hypot(res["beta"]["se"] / res["beta"]["value"], res["f"]["se"] / res["f"]["value"])
    assert abs(bf - res["mu"]["value"]) < 3 * math.hypot(se, res["mu"]["se"]) + 0.1 * res["mu"]["value"]
    assert 0 < res["A"]["value"] and res["A"]["se"] > 0
    # P(F) of the core's pairs: normalised, exponential tail of order <F>
    fd = res["force_distribution"]
    assert fd["contacts"] > 1000 and 0.3 < res["PF_tail_decay"]["value"] < 3


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_short_walls_run_reaches_a_steady_core(walls_runs, engine):
    meta, folder, res = walls_runs[engine]
    assert meta["status"] == "ok" and meta["engine"] == engine and meta["inertia"] == "disk"
    assert meta["engine_version"].startswith("LAMMPS (" if engine == "lammps" else "LIGGGHTS (")
    assert res["core_bins"] >= 3
    # the top wall carries P (force control): the core's P_yy is the imposed P within its errors
    assert abs(res["P_yy"]["value"] - 1.0) < 3 * res["P_yy"]["se"] + 0.05
    # momentum balance (no gravity): the shear and normal stress in the core are those the top wall
    # feels (time series, from the forces on the wall grains), within their errors
    from shearcell.analysis.stats import blocking
    ts = np.loadtxt(folder / "timeseries.txt", comments="#")
    ts = ts[ts[:, 2] >= meta["sampling_strain"][1]]
    tau_wall, P_wall = blocking(ts[:, 5]), blocking(ts[:, 4])
    assert abs(res["tau"]["value"] - tau_wall.mean) < 3 * math.hypot(res["tau"]["se"], tau_wall.se) + 0.02
    assert abs(P_wall.mean - 1.0) < 3 * P_wall.se + 0.02
    # a flowing dense core: positive local rate, phi below jamming, mu between static and dilute values
    assert res["gamma_dot"]["value"] > 5 * res["gamma_dot"]["se"]
    assert 0.70 < res["phi"]["value"] < 0.84
    assert 0.15 < res["mu"]["value"] < 0.7
    # the core's velocity profile is linear: its rate profile is flat within the core
    prof = res["profiles"]
    core = np.array(prof["core"])
    vx, y = np.array(prof["vx"])[core], np.array(prof["y"])[core]
    _, gd = linear_rate(y, vx)
    resid = vx - (vx.mean() + gd * (y - y.mean()))
    assert np.abs(resid).max() < 0.15 * gd * (y.max() - y.min())


def test_the_two_engines_agree_in_the_core(walls_runs):
    a, b = walls_runs["lammps"][2], walls_runs["liggghts"][2]
    for key in ("mu", "phi", "Z", "C", "f", "beta", "A", "PF_tail_decay"):
        sa, sb = a[key], b[key]
        combined = math.hypot(sa["se"], sb["se"])
        assert abs(sa["value"] - sb["value"]) < 3 * combined, (key, sa, sb)


def test_engines_section_shows_both_engines_and_the_inertia():
    from shearcell.report import engines_section, table_engines
    core = {k: {"value": 0.5, "se": 0.01} for k in ("mu", "phi", "Z", "C", "I", "P_yy")}
    walls = {"runs": {"a": {"engine_version": "LAMMPS (x)", "inertia": "disk", "core_margin": 4.0, "core": core,
                            "cost": {"us_per_atom_step": 0.09}},
                      "b": {"engine_version": "LIGGGHTS (y)", "inertia": "disk", "core_margin": 4.0, "core": core,
                            "cost": {"us_per_atom_step": 0.16}}},
             "agreement": {"a_vs_b": {"mu": {"difference": 0.05, "combined_se": 0.01, "sigmas": 5.0,
                                             "within_3_se": False}}}}
    html_text = engines_section(walls)
    assert "LAMMPS (x)" in html_text and "LIGGGHTS (y)" in html_text
    assert "Moment of inertia used: disk" in html_text and "DIFFER" in html_text
    rows = table_engines(walls)
    assert [r["us_per_atom_step"] for r in rows] == [0.09, 0.16] and rows[0]["region"].startswith("core (4 d")


def test_check_warns_about_what_a_walls_scene_cannot_do():
    from shearcell.check import check_scene
    short = walls_scene(engine="liggghts", strain={"compression": 10, "preparation": 0.5, "transient": 0.5,
                                                    "sampling": 1})
    report = check_scene(short)
    assert not report.refused
    text = "\n".join(report.warnings)
    assert "field 'strain.compression' = 10" in text and "engine liggghts: guards are checked every 1000 steps" in text
    assert not any("liggghts" in w for w in check_scene(walls_scene()).warnings)
    # a walls scene has no barostat: the check prints none
    assert "barostat" not in check_scene(walls_scene()).format()
    assert "barostat acts every" in check_scene(Scene.from_dict(scene_dict(), "le.yaml")).format()
    assert "no checkpoints: a run interrupted" in text and "starts again from the beginning" in text
    assert not any("checkpoints" in w for w in check_scene(walls_scene()).warnings)   # LAMMPS resumes
    assert any("runs serially" in r for r in check_scene(short, ranks=2).refusals)


def test_walls_runs_are_analysed_in_their_core_under_the_lees_edwards_names(walls_runs, capsys):
    import json
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.analysis.walls import CORE_OBSERVABLES, main
    folder = walls_runs["liggghts"][1]
    res = walls_runs["liggghts"][2]
    # the run folder's analysis (shearcell analyse, the pipeline's rule) is the walls analysis of its core
    s = analyse_rundir(folder).summary
    assert s["geometry"] == "walls" and s["observables_from"] == "core" and s["region"].startswith("core (3 d")
    for k in CORE_OBSERVABLES:
        assert s["observables"][k]["value"] == res[k]["value"] and s["observables"][k]["se"] == res[k]["se"]
    assert s["cost"]["us_per_atom_step"] > 0 and s["frames"]["read"] == res["frames"]
    assert main([str(folder)]) == 0
    assert "disk inertia" in capsys.readouterr().out
    written = json.loads((folder / "walls.json").read_text())
    summary = json.loads((folder / "summary.json").read_text())
    assert all(summary["observables"][k]["value"] == written[k]["value"] for k in CORE_OBSERVABLES)
    # the core found from the phi profile: the layered bins at the walls are out, a core remains
    auto = analyse_walls(folder, core_margin=None)
    assert auto["core_margin_from"] == "phi profile"
    assert 2.0 <= auto["core_margin"] < 0.5 * auto["gap"]["value"] - 1.0 and auto["core_bins"] >= 3
    phi = np.array(auto["profiles"]["phi"])
    assert phi[0] < auto["phi"]["value"] - 0.1 and phi[-1] < auto["phi"]["value"] - 0.1
    # the run folder stays a shearcell run folder: running the scene again finds it complete
    meta = run_scene(walls_scene(engine="liggghts"), folder)
    assert meta.get("already_complete")


@pytest.mark.parametrize("engine", ["lammps", "liggghts"])
def test_fixed_volume_walls_hold_the_gap_of_nu(engine, tmp_path):
    scene = walls_scene(engine=engine, N=200, loading={"protocol": "volume", "nu": 0.76, "gamma_dot": 0.1},
                        strain={"compression": 30, "preparation": 0.2, "transient": 0.1, "sampling": 0.5},
                        observables=[])
    deck = render(scene)
    assert "wall_hold" in deck.text and "guard_height" not in deck.text.split("Fixed volume")[1]
    h_nu = deck.params["h_nu"]
    assert h_nu == pytest.approx(deck.params["V_flow"] / (0.76 * deck.params["area"]))
    meta = run_scene(scene, tmp_path)
    assert meta["status"] == "ok"
    rows = [line.split() for line in (tmp_path / "timeseries.txt").read_text().splitlines()
            if not line.startswith("#")]
    gap = np.array([float(r[3]) for r in rows])
    assert gap == pytest.approx(np.full(len(gap), h_nu), rel=1e-9)
    assert float((tmp_path / "shear_start.txt").read_text().split()[0]) == pytest.approx(h_nu, rel=1e-9)
