"""Lois's measurements: collisions (onsets, F^bc, Sigma_bc, z, G, molecular chaos), Enskog kinetic
theory, the pressure model and the STZ fit. Hand-built frames with known answers, synthetic
samples with known distributions and parameters, and one real dilute elastic LAMMPS gas."""
import math
from pathlib import Path

import numpy as np
import pytest

from shearcell.analysis.box import Box
from shearcell.analysis.collisions import CollisionWindows, chaos_cdf, chaos_test
from shearcell.analysis.observables import Grains, Interactions

M = math.pi / 4          # a disk of diameter 1, rho = 1


def grains(box, x, v, radius=0.5, mass=M):
    x, v = np.asarray(x, float), np.asarray(v, float)
    n = len(x)
    ids = np.arange(1, n + 1)
    row = np.full(n + 1, -1)
    row[ids] = np.arange(n)
    return Grains(ids, box, x, np.full(n, radius), np.full(n, mass), v, None, row)


def contacts(box, pairs, g, k_n=1e4):
    """Touching pairs (id1, id2) of grain frame g: dx by minimum image, a repulsive normal force."""
    D = box.dimension
    if not pairs:
        z = np.zeros((0, D))
        return Interactions(np.zeros(0, int), np.zeros(0, int), z, z, z, box)
    i = np.array([p[0] for p in pairs])
    j = np.array([p[1] for p in pairs])
    dx = box.minimum_image(g.x[g.row_of_id[i]] - g.x[g.row_of_id[j]])
    dist = np.linalg.norm(dx, axis=1)
    F = (k_n * (1.0 - dist))[:, None] * dx / dist[:, None]
    return Interactions(i, j, dx, F, F, box)


BOX = Box(10.0, 10.0, 1.0, dimension=2)
DT = 0.01


def head_on(e=0.8, third=False):
    """Grains 1 and 2 approach head-on at +-1 along x; they touch at step 2 (overlap) until
    step 3 and leave at -+e; with ``third``, grain 3 touches grain 2 all along."""
    frames = []
    xs = {0: (3.0, 4.06), 1: (3.02, 4.04), 2: (3.04, 4.02), 3: (3.04, 4.02), 4: (3.02, 4.04)}
    for step in range(5):
        x1, x2 = xs[step]
        v1, v2 = (1.0, -1.0) if step <= 2 else (-e, e)
        pos, vel = [(x1, 5.0), (x2, 5.0)], [(v1, 0.0), (v2, 0.0)]
        if third:
            pos.append((x2 + 0.98, 5.0))
            vel.append((v2, 0.0))
        pos.append((8.0, 8.0))          # a grain far away, never in contact
        vel.append((0.0, 0.3))
        g = grains(BOX, pos, vel)
        pairs = [(1, 2)] if step in (2, 3) else []
        if third:
            pairs.append((3, 2))
        frames.append((step, g, contacts(BOX, pairs, g)))
    return frames


def run_frames(frames, e, gamma_dot=0.0):
    cw = CollisionWindows(lambda m: e, DT, gamma_dot, 2)
    out = [cw.frame(s, g, it) for s, g, it in frames]
    return cw, out


def test_two_grain_collision_onset_velocity_force_and_z():
    e = 0.8
    frames = head_on(e)
    cw, ons = run_frames(frames, e)
    assert ons[0] is None                          # a window's first frame has no onsets
    assert [len(o.g) for o in ons[1:]] == [0, 1, 0, 0]
    o = ons[2]
    assert o.g[0] == pytest.approx(2.0)            # (v_1 - v_2) . sigma_hat_12
    m_ij = M / 2
    F_bc = (1 + e) / DT * m_ij * 2.0
    # p^bc of the onset's interval: (1 + e) m_ij g sigma / (D V dt) with R = sigma n_hat
    assert cw.intervals[1]["p_bc"] == pytest.approx(F_bc * 1.0 / (2 * BOX.volume))
    assert cw.intervals[0]["p_bc"] == 0.0
    assert cw.n_onsets == 1 and cw.n_ends == 1 and cw.n_binary == 1
    assert cw.binary_e == [(pytest.approx(2.0), pytest.approx(-2 * e))]   # (g_before, g_after)
    r = cw.result()
    assert r["facts"]["e_measured_binary"]["value"] == pytest.approx(e)
    assert r["facts"]["binary_fraction"] == 1.0
    # z: 2 contacts on 2 touching grains in the contact frames (the far grain does not count)
    assert r["observables"]["z_I"]["value"] == pytest.approx(1.0)
    assert r["observables"]["G"]["value"] == pytest.approx(0.0)
    assert r["facts"]["contact_duration_median"] == pytest.approx(2 * DT)


def test_three_grain_collision_z_and_not_binary():
    e = 0.5
    cw, ons = run_frames(head_on(e, third=True), e)
    assert [len(o.g) for o in ons[1:]] == [0, 1, 0, 0]
    assert ons[2].g[0] == pytest.approx(2.0)
    assert cw.n_binary == 0                        # grain 2 also touches grain 3
    # frames 1..4: contacts/touching grains = 2/2, 4/3, 4/3, 2/2
    assert cw.result()["observables"]["z_I"]["value"] == pytest.approx((2 + 4 + 4 + 2) / (2 + 3 + 3 + 2))


def test_onset_across_the_lees_edwards_boundary_uses_the_image_velocity():
    """Grain 2 sits near the bottom; its image one box height above meets grain 1 along
    (0.6, 0.8). The image moves faster by gamma_dot L_y along x."""
    gd = 0.5
    shift = gd * BOX.ly
    frames = []
    for step, gap in ((0, 1.05), (1, 0.99)):
        x1 = np.array([5.0, 9.5])
        x2i = x1 + gap * np.array([0.6, 0.8])         # image of grain 2, above the box
        x2 = x2i - np.array([0.0, BOX.ly])
        g = grains(BOX, [x1, x2], [(0.0, 0.0), (-0.6 - shift, -0.8)])
        frames.append((step, g, contacts(BOX, [(1, 2)] if step == 1 else [], g)))
    cw, ons = run_frames(frames, 1.0, gamma_dot=gd)
    # v_1 - v_2' = (0, 0) - (-0.6 - shift + shift, -0.8) = (0.6, 0.8), along the centre line: g = 1
    # (without the image's velocity the pair would not even meet head-on)
    assert ons[1].g[0] == pytest.approx(1.0)
    assert ons[1].n_hat[0] == pytest.approx([-0.6, -0.8])


# ---------------------------------------------------------------- molecular chaos

def flux_weighted_sample(T, n, rng, D=2):
    """Pre-collision g of independent Maxwellian velocities (variance T per component) and
    isotropic directions, accepted with probability proportional to g (the collision flux)."""
    out = []
    while len(out) < n:
        w = rng.normal(0.0, math.sqrt(2 * T), 4 * n)
        w = w[w > 0]
        keep = rng.uniform(0, 1, len(w)) < w / (6 * math.sqrt(2 * T))
        out.extend(w[keep & (w < 6 * math.sqrt(2 * T))].tolist())
    return np.array(out[:n])


def test_chaos_cdf_is_rayleigh_without_shear_and_a_distribution_with_shear():
    g = np.linspace(0, 5, 11)
    assert chaos_cdf(g, 0.7, 2) == pytest.approx(1 - np.exp(-g ** 2 / (4 * 0.7)), abs=1e-9)
    F = chaos_cdf(np.linspace(0, 20, 200), 0.5, 3, gamma_dot=1.0, sigma=1.0)
    assert F[0] == pytest.approx(0.0, abs=1e-12) and F[-1] == pytest.approx(1.0, abs=1e-9)
    assert np.all(np.diff(F) >= -1e-12)


def test_chaos_statistic_accepts_maxwellian_and_rejects_bimodal():
    rng = np.random.default_rng(3)
    T = 0.4
    ok = chaos_test(flux_weighted_sample(T, 3000, rng), T, 2)
    assert ok["p_value"] > 0.01 and "consistent" in ok["verdict"]
    # two populations at T/4 and 7T/4: the same mean temperature T, far from one Maxwellian
    mix = np.concatenate([flux_weighted_sample(T / 4, 1500, rng), flux_weighted_sample(7 * T / 4, 1500, rng)])
    bad = chaos_test(mix, T, 2)
    assert bad["p_value"] < 1e-6 and "rejected" in bad["verdict"]


# ---------------------------------------------------------------- kinetic theory

def test_enskog_pressure_limits_and_closed_forms():
    from shearcell.analysis.kinetic import enskog_pressure, g0_closed
    assert g0_closed(0.0, 2) == pytest.approx(1.0) and g0_closed(0.0, 3) == pytest.approx(1.0)
    assert g0_closed(0.3, 2) == pytest.approx((1 - 2.1 / 16) / 0.49)
    assert g0_closed(0.3, 3) == pytest.approx(0.85 / 0.343)
    # elastic: p = rho nu T (1 + 2^(D-1) nu g0) (the hard-sphere virial equation)
    for D in (2, 3):
        p = enskog_pressure(0.2, 1.5, 1.0, 1.3, D)
        assert p["p"] == pytest.approx(0.2 * 1.5 * (1 + 2 ** (D - 1) * 0.2 * 1.3))
        # perfectly inelastic: the collisional part halves
        p0 = enskog_pressure(0.2, 1.5, 0.0, 1.3, D)
        assert p0["p_collisional"] == pytest.approx(p["p_collisional"] / 2)


def test_contact_rdf_of_an_ideal_gas_is_one():
    """Uniform random points (no excluded volume): g(s) = 1 near s = 1, so g0 = 1 within errors."""
    from shearcell.analysis.kinetic import ContactRDF
    rng = np.random.default_rng(5)
    box = Box(30.0, 30.0, 1.0, xy=4.0, dimension=2)
    rdf = ContactRDF()
    for _ in range(20):
        s = rng.uniform(0, 1, (900, 2))
        x = s @ box.h[:2, :2].T
        rdf.frame(x, rng.uniform(0.4, 0.6, 900), box)
    g0 = rdf.g0()
    assert abs(g0["value"] - 1.0) < 4 * g0["se"] + 0.02


# ---------------------------------------------------------------- pressure model and STZ

def test_pressure_model_limits_and_test_statistic():
    from shearcell.analysis.lois import pressure_model, pressure_model_test
    assert pressure_model(0.0, 3.0) == 0.0                      # dilute: z -> 1
    assert pressure_model(0.3, 1.0) == pytest.approx(0.0)       # xi -> xi_el
    assert pressure_model(0.3, 2.0) == pytest.approx(2 * (0.3 - 0.09) / 0.7)
    rng = np.random.default_rng(1)
    rows = []
    for z, r in ((1.1, 1.2), (1.3, 1.5), (1.6, 2.0), (1.9, 3.0), (2.2, 4.0), (1.5, 1.8)):
        y = float(pressure_model(0.5 * (z - 1), r))
        rows.append({"run": f"z{z}", "dimension": 2, "z_I": z, "z_I_se": 0.0, "xi_over_xi_el": r,
                     "xi_over_xi_el_se": 0.0, "pressure_excess": y + rng.normal(0, 0.01), "pressure_excess_se": 0.01})
    res = pressure_model_test(rows)
    assert res["status"] == "accepted" and res["n"] == 6
    assert all(p["bound_verdict"] == "accepted" and p["measured"] < p["bound"] + 3 * p["measured_se"] for p in res["runs"])
    fit = res["alpha_fit"]
    assert fit["status"] == "determined"
    assert abs(fit["params"]["alpha"]["value"] - 0.5) < 3 * fit["params"]["alpha"]["se"]
    # the same data read as 3D (alpha = 1/3): the model is rejected
    assert pressure_model_test(rows, D=3)["status"] == "rejected"
    # a run whose xi is not determined is tested against the bound only, and named
    rows[0]["xi_over_xi_el_status"] = "not determined: xi_g not determined (too few shells: ...)"
    res = pressure_model_test(rows)
    assert res["n"] == 5 and [x["run"] for x in res["left_out"]] == ["z1.1"]
    assert res["runs"][0]["bound_verdict"] == "accepted" and "bound only" in res["reason"]
    # xi_el not determined: still a verdict, from the bound (which needs no xi_el)
    for r in rows:
        r["xi_over_xi_el_status"] = "not determined: xi_el not determined (reference el: C_g not positive)"
    res = pressure_model_test(rows)
    assert res["status"] == "accepted" and "not tested" not in res["reason"] and "alpha_fit" not in res
    assert "full prediction: no verdict, xi_el not determined" in res["reason"]
    # a measured ratio 5 standard errors above the bound: rejected, with the distance
    G = 0.5 * (rows[2]["z_I"] - 1)
    rows[2]["pressure_excess"] = 2 * G / (1 - G) + 5 * 0.01
    res = pressure_model_test(rows)
    run = next(p for p in res["runs"] if p["run"] == rows[2]["run"])
    assert run["bound_distance_in_se"] == pytest.approx(5.0) and run["bound_verdict"] == "rejected at 5.0 sigma"
    assert res["status"] == "rejected" and "5.0 sigma" in res["reason"]


def test_stz_fit_recovers_parameters_and_says_not_determined_on_degenerate_data():
    from shearcell.analysis.lois import stz_fit, stz_law
    A, kappa, zeta = 0.5, 6.0, 8.0
    mu = np.linspace(0.25, 0.6, 9)
    y0 = stz_law(mu, A, kappa, zeta)
    assert np.all(y0 > 0)
    rng = np.random.default_rng(2)
    se = 0.01 * y0
    fit = stz_fit(mu, y0 + rng.normal(0, 1, len(mu)) * se, se)
    assert fit["status"] == "determined", fit.get("reason")
    for k, v in (("A", A), ("kappa", kappa), ("zeta", zeta)):
        p = fit["params"][k]
        assert abs(p["value"] - v) < 3.5 * p["se"], (k, p)
    # every run at the same mu: only one number is measured, three cannot be determined
    flat = stz_fit(np.full(6, 0.4), np.full(6, 1.0) + rng.normal(0, 0.01, 6), np.full(6, 0.01))
    assert flat["status"] == "not determined" and not flat["ok"] and flat["reason"]


# ---------------------------------------------------------------- the deck and a real run

def test_deck_has_the_collision_windows_only_when_asked():
    from shearcell.deck import render
    from shearcell.scene import Scene
    from conftest import scene_dict
    plain = render(Scene.from_dict(scene_dict(observables=["rheology"])))
    assert "cw_" not in plain.text and "collisions" not in " ".join(plain.outputs)
    d = render(Scene.from_dict(scene_dict(observables=["collisions"], collisions={"windows": 3, "duration": 20, "every": 0.1})))
    p = d.params
    assert "dump            cw_grains" in d.text and "collisions.contacts.txt" in d.outputs
    # every = 0.1 t_c of the smallest pair at dt = t_c/50: 5 steps; 20 t_c = 1000 steps
    assert p["cw_every"] == 5 and p["cw_steps"] == 1000 and p["cw_windows"] == 3
    assert p["cw_frames"] == 3 * (1000 // 5 + 1)
    assert p["cw_start"] >= p["step_sample0"] and p["cw_start"] + 2 * p["cw_gap"] + p["cw_steps"] <= p["step_end"]


def test_collision_windows_that_do_not_fit_are_refused():
    from shearcell.deck import DeckError, render
    from shearcell.scene import Scene
    from conftest import scene_dict
    with pytest.raises(DeckError, match="collisions.duration"):
        render(Scene.from_dict(scene_dict(observables=["collisions"], collisions={"windows": 4, "duration": 1e5})))


def test_dilute_elastic_gas_binary_collision_pressure_and_enskog(tmp_path):
    """A real LAMMPS run: 200 equal elastic frictionless disks at nu = 0.3, heated by shear to
    gamma_dot d/sqrt(T) ~ 0.1 (near equilibrium). Collisions there are binary, so the contact
    pressure is p^bc up to the grains' softness (its estimate from the onsets); p^bc is the
    Enskog collisional pressure with the measured g0 within Enskog's accuracy (10 %) and the
    measured restitution of binary collisions is 1."""
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    scene = Scene.from_dict({
        "dimension": 2, "N": 200, "seed": 11, "polydispersity": {"distribution": "uniform", "width": 0.0},
        "contact": {"kappa": 1.0e4, "e": 1.0, "mu_p": 0.0},
        "loading": {"protocol": "volume", "nu": 0.3, "gamma_dot": 0.5},
        "strain": {"compression": 5, "preparation": 16, "transient": 0, "sampling": 4},
        "output": {"timeseries_every": 0.05}, "observables": ["collisions", "correlations"],
        "collisions": {"windows": 2, "duration": 100, "every": 0.2}})
    run_scene(scene, tmp_path)
    res = analyse_rundir(tmp_path)
    o, c = res.summary["observables"], res.summary["collisions"]
    # the binary-collision state's xi (xi_el) is not determined here: no number, the reason said
    assert o["xi"]["status"] == "not determined" and math.isnan(o["xi"]["value"])
    assert res.summary["correlation"]["xi_status"].startswith("not determined: ")
    f = c["facts"]
    assert f["frames"] == 2 * (100 * 50 // 10 + 1) and f["onsets"] > 1000
    assert f["binary_fraction"] > 0.5
    e = f["e_measured_binary"]
    assert abs(e["value"] - 1.0) < 4 * e["se"] + 2e-3
    r, soft = o["ps_over_pbc"], f["ps_over_pbc_softness_estimate"]
    assert 0.9 < soft < 1.0
    assert abs(r["value"] - soft) < 3 * r["se"] + 0.005
    assert abs(o["z_I"]["value"] - 1.0) < 0.15                  # dilute: z -> 1
    pc = o["p_c_enskog"]
    assert abs(o["p_bc"]["value"] / pc["value"] - 1) < 0.10 + 2 * math.hypot(o["p_bc"]["se"] / o["p_bc"]["value"],
                                                                             pc["se"] / pc["value"])
    assert "molecular chaos" in f["molecular_chaos"]["verdict"]
    # the same windows as anybody's dumps, through the command line: the same numbers
    import json, subprocess, sys
    dv = json.loads((tmp_path / "meta.json").read_text())["derived"]
    w = [str(tmp_path / n) for n in ("collisions.grains.txt", "collisions.contacts.txt")]
    subprocess.run([str(Path(sys.executable).parent / "shearcell"), "analyse", "--grains", w[0], "--contacts", w[1],
                    "--collision-grains", w[0], "--collision-contacts", w[1], "--restitution", "1",
                    "--dt", repr(dv["dt"]), "--shear-rate", repr(o["gamma_dot"]["value"]),
                    "-o", str(tmp_path / "external")], check=True, capture_output=True)
    ext = json.loads((tmp_path / "external" / "summary.json").read_text())["observables"]
    assert ext["p_bc"]["value"] == pytest.approx(o["p_bc"]["value"], rel=1e-9)
    assert ext["z_I"]["value"] == pytest.approx(o["z_I"]["value"], rel=1e-12)
    # the report has the section, with the kinetic-theory figure and the chaos table
    from shearcell.report import build_report
    res.write(tmp_path)
    page = build_report([tmp_path], tmp_path / "report", reference=res.summary["run"]).read_text()
    assert "Lois's measurements" in page and (tmp_path / "report" / "lois_kinetic.png").exists()
    assert "lois_pressure_model" in page and "Molecular chaos" in page
    # this run as the reference: xi/xi_el and the pressure model say xi_el is not determined
    assert "xi/xi_el: not determined: xi_el not determined" in page
    assert "Pressure model: not tested: xi_el not determined" in page


def test_dilute_elastic_gas_in_3d(tmp_path):
    """The same in 3D (spheres, nu = 0.2): the window dumps carry dz; p^bc is Enskog's
    collisional pressure with the measured g0 (Carnahan-Starling's within 10 %), e_measured = 1."""
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    scene = Scene.from_dict({
        "dimension": 3, "N": 250, "seed": 11, "polydispersity": {"distribution": "uniform", "width": 0.0},
        "contact": {"kappa": 1.0e4, "e": 1.0, "mu_p": 0.0},
        "loading": {"protocol": "volume", "nu": 0.2, "gamma_dot": 0.5},
        "strain": {"compression": 5, "preparation": 12, "transient": 0, "sampling": 4},
        "output": {"timeseries_every": 0.05}, "observables": ["collisions"],
        "collisions": {"windows": 4, "duration": 40, "every": 0.2}})
    run_scene(scene, tmp_path)
    s = analyse_rundir(tmp_path).summary
    o, f, kin = s["observables"], s["collisions"]["facts"], s["collisions"]["kinetic"]
    assert f["onsets"] > 1000
    e = f["e_measured_binary"]
    assert abs(e["value"] - 1.0) < 4 * e["se"] + 2e-3
    pc = o["p_c_enskog"]
    assert abs(o["p_bc"]["value"] / pc["value"] - 1) < 0.10 + 2 * math.hypot(o["p_bc"]["se"] / o["p_bc"]["value"],
                                                                             pc["se"] / pc["value"])
    assert abs(o["g0"]["value"] / kin["closed_form"]["g0"] - 1) < 0.10
    assert 1.0 <= o["z_I"]["value"] < 1.1
    assert 0.95 < o["ps_over_pbc"]["value"] <= 1.0 + 3 * o["ps_over_pbc"]["se"]


def test_binary_collision_stress_does_not_depend_on_the_sampling_interval(tmp_path):
    """The dumps do not change the trajectory, so the same collisions are seen every 0.1 and
    every 0.25 t_c: p^bc (total impulse over the windows' time) and the onset g agree."""
    from shearcell.analysis.driver import analyse_rundir
    from shearcell.run import run_scene
    from shearcell.scene import Scene
    out = {}
    for every in (0.1, 0.25):
        scene = Scene.from_dict({
            "dimension": 2, "N": 200, "seed": 5, "contact": {"kappa": 1.0e4, "e": 0.9, "mu_p": 0.0},
            "loading": {"protocol": "volume", "nu": 0.4, "gamma_dot": 0.5},
            "strain": {"compression": 5, "preparation": 4, "transient": 0, "sampling": 1},
            "output": {"timeseries_every": 0.05}, "observables": ["collisions"],
            "collisions": {"windows": 1, "duration": 40, "every": every}})
        run_scene(scene, tmp_path / str(every))
        out[every] = analyse_rundir(tmp_path / str(every)).summary
    a, b = (out[k]["observables"] for k in (0.1, 0.25))
    fa, fb = (out[k]["collisions"]["facts"] for k in (0.1, 0.25))
    assert fa["sampling_interval_steps"] == 5 and fb["sampling_interval_steps"] == 12
    assert abs(fa["onsets"] - fb["onsets"]) <= 2 and fa["onsets"] > 100
    # the windows cover the same steps up to one interval: p^bc to within that edge effect
    assert a["p_bc"]["value"] == pytest.approx(b["p_bc"]["value"], rel=0.03)
    assert a["z_I"]["value"] == pytest.approx(b["z_I"]["value"], rel=0.02)


def test_a_run_stopped_inside_a_collision_window_resumes_without_lost_or_doubled_frames(tmp_path):
    """SIGKILL after a checkpoint inside the window (the dumps then hold frames past it), then the
    same command: the window's dumps hold exactly the frames the deck plans (start + j k), once."""
    import json, signal, subprocess, sys, time
    from shearcell.analysis.readers import DumpReader
    from shearcell.deck import render
    from shearcell.run import whole_periodic_checkpoints
    from shearcell.scene import Scene
    from conftest import write_scene
    scene = {"dimension": 2, "N": 300, "seed": 4, "contact": {"kappa": 1.0e4, "e": 0.7, "mu_p": 0.0},
             "loading": {"protocol": "volume", "nu": 0.7, "gamma_dot": 0.1},
             "strain": {"compression": 5, "preparation": 0, "transient": 0, "sampling": 1.4},
             "output": {"timeseries_every": 0.01, "checkpoint_every": 0.1}, "observables": ["collisions"],
             "collisions": {"windows": 1, "duration": 600, "every": 0.5}}
    p = render(Scene.from_dict(scene)).params
    planned = list(range(p["cw_start"], p["cw_start"] + p["cw_steps"] + 1, p["cw_every"]))
    scene_file = write_scene(tmp_path / "s.yaml", scene)
    rundir = tmp_path / "run"
    cmd = [sys.executable, "-m", "shearcell.cli", "run", str(scene_file), "-o", str(rundir)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    work = rundir / "incomplete"
    t0 = time.monotonic()
    def last_frame() -> int:
        try:
            tail = (work / "collisions.grains.txt").read_bytes()[-200000:]
        except OSError:
            return -1
        marks = tail.split(b"ITEM: TIMESTEP\n")
        return max((int(m.split(b"\n", 1)[0]) for m in marks[1:-1]), default=-1)

    ckpt = 0
    while time.monotonic() - t0 < 120:
        # complete checkpoints only (what a resume may use)
        steps = [int(q.name.split(".")[1]) for q in work.glob("checkpoint.*.restart")]
        steps += whole_periodic_checkpoints(work) if work.is_dir() else []
        ckpt = max(steps, default=0)
        if ckpt > p["cw_start"] + p["cw_every"] and last_frame() > ckpt + 2 * p["cw_every"]:
            break                                  # frames past that checkpoint are written
        time.sleep(0.01)
    proc.send_signal(signal.SIGKILL)               # the engine dies with it; no checkpoint now
    proc.communicate(timeout=60)
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads((rundir / "meta.json").read_text())
    (resumed,) = meta["restarts"]
    assert planned[0] < resumed < planned[-1]                  # the stop fell inside the window
    for name, kind in (("collisions.grains.txt", "atoms"), ("collisions.contacts.txt", "entries")):
        assert [f.step for f in DumpReader(rundir / name, kind=kind)] == planned, name


def test_plan_prices_the_collision_windows():
    """The same scene with and without 'collisions': the plan differs by the windows' measured
    cost per grain and window frame (bench/results/collisions.json) times N and the frames the
    deck writes (2 windows of 100 t_c every 0.2 t_c at dt = t_c/50: 2 x 501, as the real run of
    test_dilute_elastic_gas_binary_collision_pressure_and_enskog counts)."""
    import json
    from shearcell.plan import plan_scene
    from shearcell.volume import CW_ANALYSIS_US, CW_BYTES_PER_GRAIN, CW_ENGINE_US
    from shearcell.scene import Scene
    base = {"dimension": 2, "N": 200, "seed": 11, "polydispersity": {"distribution": "uniform", "width": 0.0},
            "contact": {"kappa": 1.0e4, "e": 1.0, "mu_p": 0.0},
            "loading": {"protocol": "volume", "nu": 0.3, "gamma_dot": 0.5},
            "strain": {"compression": 5, "preparation": 16, "transient": 0, "sampling": 4},
            "output": {"timeseries_every": 0.05}}
    plain = plan_scene(Scene.from_dict({**base, "observables": ["rheology"]}))
    cw = plan_scene(Scene.from_dict({**base, "observables": ["rheology", "collisions"],
                                     "collisions": {"windows": 2, "duration": 100, "every": 0.2}}))
    frames = 2 * (100 * 50 // 10 + 1)
    assert plain.collision_windows["frames"] == 0 and plain.collision_windows["cpu_seconds"] == 0
    assert cw.collision_windows["frames"] == frames and cw.steps == plain.steps
    assert cw.cpu_seconds - plain.cpu_seconds == pytest.approx(200 * frames * CW_ENGINE_US * 1e-6, rel=1e-9)
    assert cw.collision_windows["analysis_cpu_seconds"] == pytest.approx(200 * frames * CW_ANALYSIS_US * 1e-6)
    assert cw.collision_windows["bytes"] == pytest.approx(200 * frames * CW_BYTES_PER_GRAIN)
    # the constants are the benchmark's measurements
    m = json.loads((Path(__file__).resolve().parents[1] / "bench" / "results" / "collisions.json").read_text())
    assert CW_ENGINE_US == pytest.approx(m["extra_cpu_seconds_per_frame_and_grain"] * 1e6, rel=0.02)
    assert CW_ANALYSIS_US == pytest.approx(m["analysis_cpu_seconds_per_frame_and_grain"] * 1e6, rel=0.02)
    assert CW_BYTES_PER_GRAIN == pytest.approx(m["bytes_per_frame"] / m["scene"]["N"], rel=0.02)


def test_xi_el_is_xi_g_of_a_steady_reference_and_the_ratio_uses_xi_g():
    from shearcell.analysis.gather import apply_reference
    from shearcell.analysis.lois import pressure_model_test

    def rows(steady=True):
        return [{"run": "el", "xi": math.nan, "xi_status": "not determined: C is not positive in the nearest shell",
                 "xi_g": 1.05, "xi_g_se": 0.02, "xi_g_status": "determined", "steady": steady,
                 "steady_verdict": "steady" if steady else "no steady state: drift in T"},
                {"run": "dense", "xi": 0.9, "xi_status": "determined", "xi_g": 2.1, "xi_g_se": 0.04,
                 "xi_g_status": "determined", "steady": True, "steady_verdict": "steady", "dimension": 2,
                 "z_I": 1.8, "z_I_se": 0.01, "pressure_excess": 0.5, "pressure_excess_se": 0.05},
                {"run": "open", "xi": 3.0, "xi_status": "depends on l_max: C has no zero below l_max",
                 "xi_g": 4.0, "xi_g_se": 0.1, "xi_g_status": "depends on l_max: C has no zero below l_max",
                 "steady": True}]
    r = rows()
    apply_reference(r, "el")
    assert r[1]["xi_el"] == 1.05 and r[1]["xi_over_xi_el"] == pytest.approx(2.0)
    assert r[1]["xi_over_xi_el_se"] == pytest.approx(2.0 * math.hypot(0.02 / 1.05, 0.04 / 2.1))
    assert r[0]["xi_over_xi_el"] == 1.0          # the contact-point xi of the reference is 0/0; xi_g is not
    assert r[2]["xi_over_xi_el_status"].startswith("not determined: xi_g depends on l_max")
    pm = pressure_model_test(r)
    run = next(p for p in pm["runs"] if p["run"] == "dense")
    assert run["predicted"] == pytest.approx(2 * (0.4 - 0.4 ** 2.0) / 0.6) and pm["status"] in ("accepted", "rejected")
    # a reference without a steady state gives no xi_el, and says why
    r = rows(steady=False)
    apply_reference(r, "el")
    assert math.isnan(r[1]["xi_over_xi_el"]) and "no steady state: drift in T" in r[1]["xi_over_xi_el_status"]
    pm = pressure_model_test(r)
    assert pm["status"] != "not tested" and "bound" in pm["reason"] and "xi_el not determined" in pm["reason"]
