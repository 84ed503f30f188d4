"""Numerical stability: preflight numbers by hand, refusals naming the field, a step stable for any e,
deck switches (limit_damping, neighbor multi), and real runs of extreme and known-unstable scenes."""
import json
import math
import subprocess

import pytest

from shearcell.analysis.driver import analyse_rundir
from shearcell.analysis.tables import RunNotUsable
from shearcell.analysis.timeseries import read_timeseries
from shearcell.check import MAX_RUN_STEPS, CheckRefused, check_scene
from shearcell.deck import DeckError, jamming_packing, render
from shearcell.run import RunFailed, run_scene
from shearcell.scene import Scene

from conftest import scene_dict, write_scene

from test_deck import commands, has


def test_preflight_of_the_default_contact_by_hand():
    # 2D disks in [0.8, 1.2], kappa = 1e4, e = 0.5, P = 1, I = 0.1, dt = t_c/50 of the smallest pair
    s = Scene.from_dict(scene_dict())
    n = check_scene(s).numbers
    k = 1.0e4
    m_mean = math.pi * 0.5 ** 2 / 2            # m_eff of two mean disks: m/2, m = pi r^2
    m_small = math.pi * 0.4 ** 2 / 2
    ln_e = math.log(0.5)
    gamma_n = 2 * math.sqrt(k / m_mean) * -ln_e / math.sqrt(math.pi ** 2 + ln_e ** 2)
    t_c_small = math.pi / math.sqrt(k / m_small - gamma_n ** 2 / 4)
    t_c_mean = math.pi / math.sqrt(k / m_mean - gamma_n ** 2 / 4)
    dt = 0.02 * t_c_small
    assert n["t_c_min"] == pytest.approx(t_c_small, rel=1e-12)
    assert n["t_c_mean"] == pytest.approx(t_c_mean, rel=1e-12)
    assert n["dt"] == pytest.approx(dt, rel=1e-12) and n["dt_limited_by"] == "t_c"
    assert n["omega0_dt"] == pytest.approx(math.sqrt(k / m_small) * dt, rel=1e-12)
    assert n["gamma_n_dt"] == pytest.approx(gamma_n * dt, rel=1e-12)
    # e of the smallest and largest pairs: exp(-gamma_n t_c / 2) with their own t_c
    m_large = math.pi * 0.6 ** 2 / 2
    t_c_large = math.pi / math.sqrt(k / m_large - gamma_n ** 2 / 4)
    assert n["e_smallest"] == pytest.approx(math.exp(-gamma_n * t_c_small / 2), rel=1e-12)
    assert n["e_largest"] == pytest.approx(math.exp(-gamma_n * t_c_large / 2), rel=1e-12)
    assert n["e_smallest"] > 0.5 > n["e_largest"]
    assert n["steps_per_strain"] == pytest.approx(1 / (0.1 * dt), rel=1e-12)
    # strain 0.5 + 0.2 + 0.5 = 1.2 sheared, compression 15 t_i (t_i = 1)
    assert n["steps_shear"] == sum(round(g / (0.1 * dt)) for g in (0.5, 0.2, 0.5))
    assert n["steps_compress"] == round(15 / dt)
    assert n["run_segments_shear"] == 1 and n["neighbor"] == "bin" and n["size_ratio"] == pytest.approx(1.5)
    assert n["cpu_seconds"] > 0 and n["memory_mb"] > 0
    r = check_scene(s)
    assert not r.refused and any("N = 200 grains is few" in w for w in r.warnings)
    r.raise_if_refused()


def test_preflight_of_monodisperse_grains_at_e_1e_minus_8_by_hand():
    # the case: t_c -> infinity as e -> 0, so dt/t_c alone gave omega_0 dt = 0.37, gamma_n dt = 0.74
    s = Scene.from_dict(scene_dict(polydispersity={"width": 0.0}, contact={"e": 1e-8}))
    n = check_scene(s).numbers
    k, m = 1.0e4, math.pi * 0.25 / 2
    w0 = math.sqrt(k / m)
    ln_e = math.log(1e-8)
    gamma_n = 2 * w0 * -ln_e / math.sqrt(math.pi ** 2 + ln_e ** 2)
    t_c = math.pi / math.sqrt(w0 ** 2 - gamma_n ** 2 / 4)
    assert 0.02 * t_c * w0 == pytest.approx(0.37, abs=0.005)          # the old rule
    assert 0.02 * t_c * gamma_n == pytest.approx(0.74, abs=0.005)
    dt = 0.02 * 2 * math.pi / gamma_n                                   # the damping bound sets it
    assert n["dt_limited_by"] == "gamma_n" and n["dt"] == pytest.approx(dt, rel=1e-12)
    assert n["gamma_n_dt"] == pytest.approx(0.04 * math.pi, rel=1e-12)
    assert n["omega0_dt"] == pytest.approx(w0 * dt, rel=1e-12) and n["omega0_dt"] < 0.07
    assert n["dt_over_tc"] == pytest.approx(dt / t_c, rel=1e-12)
    assert n["e_smallest"] == pytest.approx(1e-8, rel=1e-6) == n["e_largest"]
    # and the deck uses that step
    assert render(s).params["dt"] == pytest.approx(dt, rel=1e-12)


def test_unstable_step_and_jamming_are_refused_naming_the_field(tmp_path):
    fast = check_scene(Scene.from_dict(scene_dict(timestep={"dt_over_tc": 0.2}), "fast.yaml"))
    assert fast.refused and "timestep.dt_over_tc <= 0.1" in fast.refusals[0]
    with pytest.raises(CheckRefused, match="fast.yaml: time step"):
        fast.raise_if_refused()
    phi_J = jamming_packing(2, 0.2)
    assert 0.83 < phi_J < 0.85
    dense = Scene.from_dict(scene_dict(loading={"protocol": "volume", "nu": 0.95, "gamma_dot": 0.1}), "dense.yaml")
    r = check_scene(dense)
    assert r.refused and r.refusals[0].startswith(
        f"dense.yaml: field 'loading.nu' = 0.95 is above the jamming packing phi_J = {phi_J:.3f}")
    with pytest.raises(DeckError, match="loading.nu"):
        render(dense)
    # at jamming it renders
    render(Scene.from_dict(scene_dict(loading={"protocol": "volume", "nu": phi_J, "gamma_dot": 0.1})))
    # the command line: the numbers, the refusal, exit 1, no traceback
    p = write_scene(tmp_path / "dense.yaml", dense.data)
    out = subprocess.run(["shearcell", "check", str(p)], capture_output=True, text=True)
    assert out.returncode == 1 and "Traceback" not in out.stderr
    assert "refused:" in out.stdout and "field 'loading.nu' = 0.95" in out.stdout
    assert "omega_0 dt" in out.stdout and "run segments" in out.stdout
    ok = write_scene(tmp_path / "ok.yaml", scene_dict())
    out = subprocess.run(["shearcell", "check", str(ok)], capture_output=True, text=True)
    assert out.returncode == 0 and ": ok" in out.stdout


def test_a_scene_beyond_two_to_the_31_steps_is_counted_in_segments():
    # kappa = 1e7 at I = 1e-6: about 1e11 steps per unit strain
    s = Scene.from_dict(scene_dict(contact={"kappa": 1e7}, loading={"protocol": "pressure", "I": 1e-6},
                                   strain={"preparation": 0, "transient": 0, "sampling": 0.1}))
    r = check_scene(s)
    n = r.numbers
    assert n["steps_shear"] > MAX_RUN_STEPS
    assert n["run_segments_shear"] == math.ceil(n["steps_shear"] / MAX_RUN_STEPS) > 1
    assert any("segments" in w for w in r.warnings)


def test_limit_damping_by_default_and_off_on_request():
    on = render(Scene.from_dict(scene_dict())).text
    off = render(Scene.from_dict(scene_dict(contact={"limit_damping": False}))).text
    fl = render(Scene.from_dict(scene_dict(contact={"mu_p": 0}))).text
    assert has(on, r"^pair_style gran/hooke/history .* 1 limit_damping$")
    assert has(fl, r"^pair_style gran/hooke .* 0.0 1 limit_damping$")
    assert has(off, r"^pair_style gran/hooke/history .* 1$")


def test_size_ratio_ten_uses_neighbor_multi():
    s = Scene.from_dict(scene_dict(polydispersity={"width": 9 / 11}))
    assert s.d_max / s.d_min == pytest.approx(10)
    text = render(s).text
    cmds = commands(text)
    assert "neighbor 0.2 multi" in cmds and "comm_modify mode multi vel yes" in cmds
    coll = [c for c in cmds if c.startswith("neigh_modify collection/interval")][0].split()[2:]
    cuts = [float(v) for v in coll[1:]]
    assert int(coll[0]) == len(cuts) and cuts == sorted(cuts) and cuts[-1] >= s.d_max
    assert not has(render(Scene.from_dict(scene_dict())).text, "multi")
    assert any("neighbor multi" in w for w in check_scene(s).warnings)


SHORT = {"compression": 10, "preparation": 0.3, "transient": 0.2, "sampling": 1.0}
EXTREMES = {
    "e=1e-6": dict(contact={"e": 1e-6}),
    "kappa=1e7": dict(N=100, contact={"kappa": 1e7},
                      strain={"compression": 3, "preparation": 0.2, "transient": 0.1, "sampling": 0.3}),
    "frictionless I=1e-3": dict(contact={"mu_p": 0}, loading={"protocol": "pressure", "I": 1e-3},
                                strain={"compression": 15, "preparation": 0.01, "transient": 0.005, "sampling": 0.02}),
    "mu_p=10": dict(contact={"mu_p": 10}),
    # a dilute gas takes ~ 15 strain to heat up to its steady temperature (at any rate: Bagnold)
    "nu=0.3": dict(loading={"protocol": "volume", "nu": 0.3, "gamma_dot": 1.0},
                   strain={"compression": 10, "preparation": 15, "transient": 3, "sampling": 10}),
    "nu=phi_J": dict(loading={"protocol": "volume", "nu": jamming_packing(2, 0.2), "gamma_dot": 0.1}),
    "3D e=1e-6": dict(dimension=3, N=250, contact={"e": 1e-6}),
    "size ratio 10": dict(polydispersity={"width": 9 / 11},
                          strain={"compression": 5, "preparation": 1.5, "transient": 0.3, "sampling": 1.0}),
}


@pytest.mark.parametrize("case", list(EXTREMES))
def test_extreme_scenes_run_to_a_steady_verdict(case, tmp_path):
    over = dict(EXTREMES[case])
    over.setdefault("strain", SHORT)
    s = Scene.from_dict(scene_dict(**over))
    assert not check_scene(s).refused
    run_scene(s, tmp_path)
    summary = analyse_rundir(tmp_path).summary
    assert summary["steady_state"]["verdict"] == "steady", summary["steady_state"]
    if s.protocol == "pressure":
        assert abs(summary["observables"]["P_yy"]["value"] - 1) < 0.1
    assert 0 < summary["observables"]["mu"]["value"] < 1.5


def test_a_fast_flow_at_I_5_dilutes_and_no_height_guard_stops_it(tmp_path):
    # measured: under imposed P no steady state exists at I = 5 for these grains; the box grows
    # past the old fixed bound of 3 without a blow-up, so the verdict must be "no steady state"
    s = Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 5}, contact={"kappa": 1e6},
                                   strain={"compression": 10, "preparation": 5, "transient": 2, "sampling": 5}))
    r = check_scene(s)
    assert not r.refused and any("loading.I = 5 > 2" in w for w in r.warnings)
    assert render(s).params["height_ratio_max"] == pytest.approx(9.0)
    run_scene(s, tmp_path)
    ts = read_timeseries(tmp_path / "timeseries.txt")
    assert ts["ly"].max() / ts["ly"][0] > 3
    st = analyse_rundir(tmp_path).summary["steady_state"]
    assert not st["steady"] and st["verdict"].startswith("no steady state: drift in")
    # too soft for such collisions: refused, naming the field
    soft = check_scene(Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 5}), "soft.yaml"))
    assert soft.refused and soft.refusals[0].startswith("soft.yaml: field 'contact.kappa' = 10000 is too soft")


def test_elastic_frictionless_flow_heats_and_has_no_steady_state(tmp_path):
    s = Scene.from_dict(scene_dict(contact={"e": 1.0, "mu_p": 0},
                                   strain={"compression": 15, "preparation": 0.5, "transient": 0.2, "sampling": 2}))
    assert any("no steady state" in w for w in check_scene(s).warnings)
    run_scene(s, tmp_path)            # no guard stops it: it is not a blow-up
    st = analyse_rundir(tmp_path).summary["steady_state"]
    assert not st["steady"] and st["verdict"].startswith("no steady state: drift in")
    assert st["drift"]["T"]["drifting"]


def test_a_forced_unstable_step_is_stopped_and_leaves_no_summary(tmp_path):
    s = Scene.from_dict(scene_dict(contact={"kappa": 1e5}, timestep={"dt_over_tc": 1.0},
                                   strain={"compression": 20}))
    assert check_scene(s).refused
    with pytest.raises(RunFailed) as exc:
        run_scene(s, tmp_path, allow_unsafe_dt=True)
    assert "guard guard_" in str(exc.value) or "LAMMPS: ERROR" in str(exc.value)
    assert json.loads((tmp_path / "incomplete" / "meta.json").read_text())["status"] == "failed"
    assert not (tmp_path / "meta.json").exists()
    with pytest.raises(RunNotUsable, match="its numbers are not reported"):
        analyse_rundir(tmp_path)
    assert not (tmp_path / "summary.json").exists()


def test_energy_balance_guard_on_undamped_grains(tmp_path):
    base = dict(N=150, contact={"e": 1.0, "mu_p": 0}, loading={"protocol": "volume", "nu": 0.8, "gamma_dot": 0.1},
                strain={"compression": 5, "preparation": 0.5, "transient": 0.2, "sampling": 1.0})
    ok = Scene.from_dict(scene_dict(**base))
    assert has(render(ok).text, r"^fix guard_energy all halt ")
    assert not has(render(Scene.from_dict(scene_dict())).text, "guard_energy")     # damped: no balance to check
    run_scene(ok, tmp_path / "ok")                       # t_c/50 keeps the balance to ~ 3e-4
    fast = Scene.from_dict(scene_dict(**base, timestep={"dt_over_tc": 0.3}))
    with pytest.raises(RunFailed, match=r"guard guard_energy stopped the run at step \d+: energy balance"):
        run_scene(fast, tmp_path / "fast", allow_unsafe_dt=True)
