"""Contact-law conformance: the project's contact-law lines (decks/<engine>/contact.lmp.j2, the ones
every production deck includes) run in LAMMPS and in LIGGGHTS on two-grain decks
(shearcell/conformance.py) with the scene's time step, against known answers:

- a normal collision: the restitution against the scene's e and an independent solution of the
  contact's equation of motion (solve_ivp, below), the contact time against t_c (analysis/contact.py);
  the error shrinks with the step (first order);
- a tangential loading to sliding at fixed positions: the spring and the dashpot as the scene states
  them, |F_t| never above mu_p |F_n|, the two engines equal to round-off with the tangential dashpot
  off; LIGGGHTS with a tangential dashpot exceeds the cap (why such scenes are refused for it);
- a grain-wall contact: a grain rebounding off a fixed wall grain of the walls decks' wall mass;
- rolling: counter-rotating grains (rolling without slip) feel no tangential force in either
  engine, and a grain spinning against a fixed one loads the spring at k_t r omega, where the
  engines' lever arms (r in LAMMPS, r - delta/2 in LIGGGHTS) differ by delta/(2r) = 1e-4 at the
  overlap of a contact carrying P d^(D-1), ten times below the stated tolerance.

Tolerances: collisions 2.5 % of e at dt = t_c/50 (the measured first-order error of velocity
Verlet's damping is 1.0-1.6 %), contact time 2 dt; forces at fixed positions 1e-9 relative
(round-off of the overlap); rolling 1e-3 relative.
"""
from __future__ import annotations


import numpy as np
import pytest
from shearcell.conformance import (DELTA0, V0, VT, by_id, collide, ode_collision, pressed_pair, run_pair,
                                   sliding_steps)
from shearcell.check import check_scene
from shearcell.deck import contact_law_lines, walls_parameters
from shearcell.scene import Scene, SceneError

from conftest import scene_dict

ENGINES = ["lammps", "liggghts"]
E_TOL = 0.025            # relative, at dt = t_c/50


def law_scene(D: int, **contact) -> Scene:
    return Scene.from_dict(scene_dict(dimension=D, contact={"gammat_over_gamman": 0.0, **contact}), "law.yaml")


@pytest.mark.parametrize("D", [2, 3])
@pytest.mark.parametrize("limit_damping", [False, True])
def test_normal_collision_gives_the_scenes_restitution_and_contact_time(tmp_path, D, limit_damping):
    scene = law_scene(D, limit_damping=limit_damping)
    c = scene.contact
    m = c.m_eff(1.0, 1.0)
    e_ode, t_ode = ode_collision(c.k_n, c.gamma_n, m, m, V0, limit_damping)
    if not limit_damping:
        # the contract of analysis/contact.py: e and t_c of two mean grains, exactly
        assert e_ode == pytest.approx(c.e, rel=1e-8) and t_ode == pytest.approx(c.t_c_mean, rel=1e-8)
    else:
        # no attractive dashpot force at the end: the grains leave faster than e says, with the
        # clipped law's own restitution (0.550 at e = 0.5), which `shearcell check` prints
        assert e_ode > c.e * 1.05 and e_ode == pytest.approx(c.e_clipped, rel=1e-8)
        assert check_scene(scene).numbers["e_rebound"] == c.e_clipped
    results = {}
    for engine in ENGINES:
        e, n_overlap, masses = collide(engine, scene, tmp_path / engine)
        # both engines give the grains the project's masses (2D: disks of area density 1)
        assert masses == pytest.approx([m * 2] * 2, rel=1e-12)
        assert e == pytest.approx(e_ode, rel=E_TOL)
        assert abs(n_overlap * scene.dt - t_ode) <= 2 * scene.dt
        results[engine] = e
    # the same integrator and law: the two engines' trajectories are the same to round-off
    assert results["lammps"] == pytest.approx(results["liggghts"], rel=1e-10)


@pytest.mark.parametrize("e", [0.005, 0.02, 0.0432, 0.1, 0.3, 0.5, 0.8, 0.99])
def test_the_clipped_laws_restitution_equals_the_equation_of_motion(e):
    """analysis/contact.restitution_clipped (closed form, both branches around beta = omega_0/sqrt 2,
    e = exp(-pi) = 0.0432) against the independent solution of the clipped contact's equation of
    motion; it is above e for every e < 1."""
    from shearcell.analysis.contact import gamma_n_for, restitution_clipped
    k_n, m = 1.0e4, 0.39
    g = gamma_n_for(e, k_n, m)
    e_ode, _ = ode_collision(k_n, g, m, m, V0, True)
    assert restitution_clipped(k_n, g, m) == pytest.approx(e_ode, rel=1e-7, abs=1e-9)
    assert restitution_clipped(k_n, g, m) > e


def test_collision_error_is_first_order_in_the_step(tmp_path):
    """The 1-2 % restitution error at dt = t_c/50 is the step's: a quarter of the step gives under
    0.4 of the error (first order: 0.25)."""
    errors = []
    for x in (0.02, 0.005):
        scene = Scene.from_dict(scene_dict(contact={"gammat_over_gamman": 0.0, "limit_damping": False},
                                           timestep={"dt_over_tc": x}), "law.yaml")
        e, _, _ = collide("lammps", scene, tmp_path / str(x))
        errors.append(abs(e - scene.contact.e))
    assert 1e-4 < errors[0] < E_TOL * 0.5 and errors[1] < 0.4 * errors[0]


@pytest.mark.parametrize("D", [2, 3])
def test_grain_wall_contact_follows_the_wall_mass(tmp_path, D):
    """A grain hitting a fixed wall grain: the dashpot is gamma_n m_eff with m_eff of the grain and
    the walls decks' wall mass (the mean grain mass), but only the grain moves, so it rebounds with
    a larger e than two free grains (0.61 against 0.5 for two mean grains, without limit_damping:
    bench/results/contact_laws.json)."""
    scene = law_scene(D, limit_damping=False)
    walls = Scene.from_dict(scene_dict(dimension=D, geometry="walls", contact={"gammat_over_gamman": 0.0}), "w.yaml")
    m_wall = walls_parameters(walls)["m_wall"]
    c = scene.contact
    m1 = c.m_eff(1.0, 1.0) * 2
    m_eff = m1 * m_wall / (m1 + m_wall)
    e_ode, t_ode = ode_collision(c.k_n, c.gamma_n, m_eff, m1, V0, False)
    assert e_ode > c.e + 0.05
    out = []
    for engine in ENGINES:
        e, n_overlap, masses = collide(engine, scene, tmp_path / engine, wall_mass=m_wall)
        assert masses[1] == pytest.approx(m_wall, rel=1e-12)
        assert e == pytest.approx(e_ode, rel=E_TOL)
        assert abs(n_overlap * scene.dt - t_ode) <= 2 * scene.dt
        out.append(e)
    assert out[0] == pytest.approx(out[1], rel=1e-10)


def expected_tangential(scene, n, capped_total: bool):
    """F_y on grain 1 after n steps of grain 2 sliding at VT along y: the spring k_t n VT dt plus the
    dashpot m_eff gamma_t VT; with ``capped_total`` (LAMMPS) the sum is capped at mu_p k_n delta,
    else (LIGGGHTS 3.8) the spring alone is capped and the dashpot added while it is below the cap."""
    c = scene.contact
    spring = c.k_t * n * VT * scene.dt
    dash = c.m_eff(1.0, 1.0) * c.gamma_t * VT
    cap = c.mu_p * c.k_n * DELTA0
    if capped_total:
        return np.minimum(spring + dash, cap)
    return np.where(spring > cap, cap, spring + dash)


@pytest.mark.parametrize("D", [2, 3])
@pytest.mark.parametrize("gammat", [0.0, 0.5])
def test_tangential_loading_to_sliding_follows_the_law_and_the_cap(tmp_path, D, gammat):
    scene = Scene.from_dict(scene_dict(dimension=D, contact={"gammat_over_gamman": gammat}), "law.yaml")
    c = scene.contact
    steps = sliding_steps(scene)
    n = np.arange(steps + 1)
    engines = ENGINES if gammat == 0 else ["lammps"]          # LIGGGHTS refuses a tangential dashpot
    got = {}
    for engine in engines:
        fr = pressed_pair(engine, scene, tmp_path / engine, steps, v2=(0, VT, 0))
        Fn, Ft = by_id(fr, "fx")[:, 0], by_id(fr, "fy")[:, 0]
        assert Fn == pytest.approx(np.full(len(n), -c.k_n * DELTA0), rel=1e-9)
        assert Ft == pytest.approx(expected_tangential(scene, n, True), rel=1e-9, abs=1e-12)
        assert np.all(np.abs(Ft) <= c.mu_p * np.abs(Fn) * (1 + 1e-12))
        assert np.isclose(Ft[-1], c.mu_p * abs(Fn[-1]), rtol=1e-12)              # sliding at the cap
        got[engine] = Ft
    if gammat == 0:
        assert got["lammps"] == pytest.approx(got["liggghts"], rel=1e-12, abs=1e-12)


def test_liggghts_tangential_dashpot_exceeds_the_cap_so_such_scenes_are_refused(tmp_path):
    """LIGGGHTS 3.8 with its tangential dashpot on (not what the project renders) caps only the
    spring: |F_t| = mu_p |F_n| + m_eff gamma_t v_t just before sliding; the scene is refused."""
    scene = Scene.from_dict(scene_dict(contact={"gammat_over_gamman": 0.5}), "law.yaml")
    with pytest.raises(SceneError, match="contact.gammat_over_gamman"):
        Scene.from_dict(scene_dict(geometry="walls", engine="liggghts", contact={"gammat_over_gamman": 0.5}), "l.yaml")
    lines = contact_law_lines(scene, "liggghts")
    assert "tangential_damping off" in lines
    c = scene.contact
    steps = sliding_steps(scene)
    fr = pressed_pair("liggghts", scene, tmp_path, steps, v2=(0, VT, 0),
                      law=lines.replace("tangential_damping off", "tangential_damping on"))
    Fn, Ft = by_id(fr, "fx")[:, 0], by_id(fr, "fy")[:, 0]
    n = np.arange(steps + 1)
    assert Ft == pytest.approx(expected_tangential(scene, n, False), rel=1e-9, abs=1e-12)
    assert np.abs(Ft).max() > 1.2 * c.mu_p * abs(Fn[0])


OMEGA = 0.2              # spin, sqrt(P/rho)/d
DELTA_ROLL = 1.0e-4      # a contact carrying P d^(D-1): delta = 1/kappa


@pytest.mark.parametrize("D", [2, 3])
def test_rolling_without_slip_gives_no_tangential_force(tmp_path, D):
    scene = law_scene(D)
    for engine in ENGINES:
        fr = pressed_pair(engine, scene, tmp_path / engine, 100, DELTA_ROLL, omega1=OMEGA, omega2=-OMEGA)
        Ft = by_id(fr, "fy")
        tq = by_id(fr, "tqz")
        assert np.abs(Ft).max() < 1e-12 and np.abs(tq).max() < 1e-12
        assert by_id(fr, "fx")[:, 0] == pytest.approx(np.full(len(fr), -scene.contact.k_n * DELTA_ROLL), rel=1e-8)


@pytest.mark.parametrize("D", [2, 3])
def test_spin_against_a_grain_loads_the_spring_through_the_lever_arm(tmp_path, D):
    """Grain 2 spins at OMEGA against grain 1: its contact point slides at r OMEGA (LAMMPS's lever arm
    r) or (r - delta/2) OMEGA (LIGGGHTS's), the spring grows by k_t (lever) OMEGA dt a step up to mu_p
    |F_n|, and the torque on each grain is the lever arm times F_t."""
    scene = law_scene(D)
    c = scene.contact
    r = 0.5
    cap = c.mu_p * c.k_n * DELTA_ROLL
    steps = 3 * int(cap / (c.k_t * r * OMEGA * scene.dt))
    n = np.arange(steps + 1)
    lever = {"lammps": r, "liggghts": r - DELTA_ROLL / 2}
    spring = {}
    for engine in ENGINES:
        fr = pressed_pair(engine, scene, tmp_path / engine, steps, DELTA_ROLL, omega2=OMEGA)
        Ft, tq = by_id(fr, "fy"), by_id(fr, "tqz")
        # within the stated tolerance whatever the lever-arm convention
        expected = np.minimum(c.k_t * r * OMEGA * n * scene.dt, cap)
        assert np.abs(Ft[:, 0]) == pytest.approx(expected, rel=1e-3, abs=1e-12)
        assert np.all(np.abs(Ft[:, 0]) <= cap * (1 + 1e-12))
        # and exactly with the engine's own lever arm
        exact = np.minimum(c.k_t * lever[engine] * OMEGA * n * scene.dt, cap)
        assert np.abs(Ft[:, 0]) == pytest.approx(exact, rel=1e-7, abs=1e-12)
        assert np.abs(tq) == pytest.approx(np.abs(Ft) * lever[engine], rel=1e-7, abs=1e-12)
        spring[engine] = np.abs(Ft[:, 0])
    loading = (n > 0) & (spring["lammps"] < cap * (1 - 1e-9))
    ratio = spring["liggghts"][loading] / spring["lammps"][loading]
    assert ratio == pytest.approx(np.full(loading.sum(), 1 - DELTA_ROLL / (2 * r)), rel=1e-7)


# --- YADE (Debian's 2023.02a, scripts/install-yade.sh): what its linear law can express ----------
# Law2_ScGeom_ViscElPhys_Basic (decks/yade/contact.py.j2): normal spring-dashpot never attractive
# (limit_damping: true only), tangential spring capped at mu_p |F_n| with the dashpot added below
# the cap (LIGGGHTS's law: exact with the dashpot off), and one normal dashpot constant cn for all
# pairs instead of gamma_n m_eff (exact for two mean grains only). 3D only.


def test_yade_install_script_is_idempotent_and_quiet():
    import shutil
    import subprocess
    from pathlib import Path
    assert shutil.which("yade"), "make test runs scripts/install-yade.sh first"
    script = Path(__file__).resolve().parents[1] / "scripts" / "install-yade.sh"
    out = subprocess.run(["bash", str(script)], capture_output=True, text=True)
    assert out.returncode == 0 and out.stdout == "" and out.stderr == ""


def test_yade_collision_of_two_mean_grains_is_lammps_s(tmp_path):
    scene = law_scene(3)                       # limit_damping: true, the default
    c = scene.contact
    m = c.m_eff(1.0, 1.0)
    e_ode, t_ode = ode_collision(c.k_n, c.gamma_n, m, m, V0, True)
    out = {}
    for engine in ("lammps", "yade"):
        e, n_overlap, masses = collide(engine, scene, tmp_path / engine)
        assert masses == pytest.approx([2 * m] * 2, rel=1e-12)
        assert e == pytest.approx(e_ode, rel=E_TOL) and abs(n_overlap * scene.dt - t_ode) <= 2 * scene.dt
        out[engine] = e
    assert out["yade"] == pytest.approx(out["lammps"], rel=1e-10)


def test_yade_dashpot_is_one_constant_so_unequal_pairs_differ(tmp_path):
    """Two smallest grains (d = 0.8): LAMMPS's dashpot is gamma_n m_eff of this pair, YADE's the
    constant of two mean grains, so YADE's restitution follows its own reference and differs from
    LAMMPS's by far more than the tolerance: polydisperse scenes have no exact YADE form."""
    scene = law_scene(3)
    c = scene.contact
    d = scene.d_min
    m_small, m_mean = c.m_eff(d, d), c.m_eff(1.0, 1.0)
    e_lammps_ref, _ = ode_collision(c.k_n, c.gamma_n, m_small, m_small, V0, True)
    e_yade_ref, _ = ode_collision(c.k_n, c.gamma_n * m_mean / m_small, m_small, m_small, V0, True)
    got = {}
    for engine in ("lammps", "yade"):
        fr = run_pair(engine, scene, tmp_path / engine, [d, d], [[4.5 - d / 2 - 5e-4, 5, 5], [4.5 + d / 2 + 5e-4, 5, 5]],
                      "fix int all nve/sphere\n", int(round(0.05 / scene.dt)),
                      velocities=[[V0 / 2, 0, 0, 0, 0, 0], [-V0 / 2, 0, 0, 0, 0, 0]])
        vx = by_id(fr, "vx")
        got[engine] = (vx[-1, 1] - vx[-1, 0]) / V0
    assert got["lammps"] == pytest.approx(e_lammps_ref, rel=E_TOL)
    assert got["yade"] == pytest.approx(e_yade_ref, rel=E_TOL)
    assert abs(got["yade"] - got["lammps"]) > 2 * E_TOL * got["lammps"]


def test_yade_elastic_collision_is_lammps_s(tmp_path):
    """e = 1: YADE's spring-only law (CundallStrack, the one its Lees-Edwards deck uses) and LAMMPS
    give the same elastic rebound."""
    scene = law_scene(3, e=1.0)
    out = {engine: collide(engine, scene, tmp_path / engine)[0] for engine in ("lammps", "yade")}
    assert out["lammps"] == pytest.approx(1.0, abs=1e-3)
    assert out["yade"] == pytest.approx(out["lammps"], rel=1e-10)


@pytest.mark.parametrize("v_t", [0.03, 0.3])
def test_yade_oblique_frictional_collision_is_lammps_s(tmp_path, v_t):
    """e = 1, mu_p = 0.5: two grains meeting at V0 with a tangential speed v_t (0.03: the spring
    sticks through the contact; 0.3: it slides) leave with the same normal and tangential
    velocities and spins in YADE and LAMMPS, to 2e-3 (the lever arms, r against r - delta/2, and
    ScGeom's velocity factor differ at 1e-3): the tangential law in a moving contact is the same."""
    from shearcell.conformance import _integrator
    scene = law_scene(3, e=1.0)
    steps = int(round(0.05 / scene.dt))
    out = {}
    for engine in ("lammps", "yade"):
        vel = [[V0 / 2, v_t / 2, 0, 0, 0, 0], [-V0 / 2, -v_t / 2, 0, 0, 0, 0]]
        fr = run_pair(engine, scene, tmp_path / engine, [1.0, 1.0], [[4.4995, 5, 5], [5.5005, 5, 5]],
                      _integrator(engine, 3), steps, velocities=vel)
        vx, vy, wz = by_id(fr, "vx"), by_id(fr, "vy"), by_id(fr, "omegaz")
        out[engine] = np.array([vx[-1, 1] - vx[-1, 0], vy[-1, 1] - vy[-1, 0], wz[-1, 0], wz[-1, 1]])
    # friction acted: the tangential relative velocity changed sign or fell (stick) or by mu_p (slide)
    assert abs(out["lammps"][1] + v_t) > 0.1 * v_t
    assert out["yade"] == pytest.approx(out["lammps"], rel=2e-3)


@pytest.mark.parametrize("e", [0.5, 1.0])
def test_yade_sliding_caps_the_spring(tmp_path, e):
    """Tangential dashpot off (e = 0.5: ViscElPhys; e = 1: CundallStrack): YADE's spring grows by
    k_t v_t dt a step from the contact's first evaluation (LAMMPS's run-setup step adds none: one
    step earlier, the same law) and is capped at mu_p |F_n| exactly. CundallStrack's ScGeom
    (avoidGranularRatcheting, its default) scales the centres' relative velocity by
    alpha = (r_1 + r_2)/(r_1 + r_2 - delta): 1 + 1e-3 here, 1 + 1e-4 at a contact carrying P d^2."""
    scene = law_scene(3, e=e)
    alpha = 1.0 / (1.0 - DELTA0) if e == 1.0 else 1.0
    c = scene.contact
    steps = sliding_steps(scene)
    n = np.arange(steps + 1)
    fr = pressed_pair("yade", scene, tmp_path, steps, v2=(0, VT, 0))
    Fn, Ft = by_id(fr, "fx")[:, 0], by_id(fr, "fy")[:, 0]
    cap = c.mu_p * c.k_n * DELTA0
    assert Fn == pytest.approx(np.full(len(n), -c.k_n * DELTA0), rel=1e-9)
    assert np.abs(Ft) == pytest.approx(np.minimum(alpha * c.k_t * (n + 1) * VT * scene.dt, cap), rel=1e-9, abs=1e-12)
    assert np.all(np.abs(Ft) <= cap * (1 + 1e-12)) and np.isclose(abs(Ft[-1]), cap, rtol=1e-12)


def test_yade_rolling_without_slip_gives_no_tangential_force(tmp_path):
    scene = law_scene(3)
    fr = pressed_pair("yade", scene, tmp_path, 50, DELTA_ROLL, omega1=OMEGA, omega2=-OMEGA)
    assert np.abs(by_id(fr, "fy")).max() < 1e-12 and np.abs(by_id(fr, "tqz")).max() < 1e-12
