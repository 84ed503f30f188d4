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
    # (every output interval within the engine's limit too: issue 27's interval refusals)
    s = Scene.from_dict(scene_dict(contact={"kappa": 1e7}, loading={"protocol": "pressure", "I": 1e-6},
                                   strain={"preparation": 0, "transient": 0, "sampling": 0.1},
                                   output={"timeseries_every": 1e-4, "grains_every": 1e-3, "contacts_every": 1e-3}))
    r = check_scene(s)
    n = r.numbers
    assert n["steps_shear"] > MAX_RUN_STEPS
    assert n["run_segments_shear"] == math.ceil(n["steps_shear"] / MAX_RUN_STEPS) > 1
    assert any("segments" in w for w in r.warnings)
    # and the deck renders them: one run command per segment, each ending with a checkpoint
    d = render(s)
    assert d.params["n_segments"] == n["run_segments_shear"] and d.params["segment_steps"] == MAX_RUN_STEPS
    ends = d.segment_ends
    assert len(ends) == n["run_segments_shear"] and ends[-1] == n["steps_total"]
    assert all(b - a <= MAX_RUN_STEPS for a, b in zip([n["steps_compress"], *ends[:-1]], ends))
    assert f"variable        k loop ${{k_first}} {n['run_segments_shear']}" in d.text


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


def test_a_fast_flow_at_I_5_under_pressure_is_refused_and_forced_is_stopped_naming_the_cause(tmp_path):
    # I(nu) at fixed volume peaks at I_max ~ 2.2 for e = 0.5 (bench/results/imax.json): under an imposed
    # P a flow at I = 5 dilutes without limit (measured at kappa = 1e5: L_y x9 within ~ 3 strain with
    # the every-N barostat, ~ 19 with fix nph, whose thermostat chain on the box variable brakes it)
    s = Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 5}, contact={"kappa": 1e5},
                                   strain={"compression": 10, "preparation": 60, "transient": 2, "sampling": 5}),
                        "fast.yaml")
    r = check_scene(s)
    assert r.refused and r.refusals[0].startswith("fast.yaml: field 'loading.I' = 5 is above the largest inertial "
                                                  "number a steady simple shear reaches with grains of e = 0.5")
    assert "protocol 'volume' with loading.nu" in r.refusals[0]
    assert render(s).params["height_ratio_max"] == pytest.approx(9.0)
    with pytest.raises(RunFailed) as exc:
        run_scene(s, tmp_path, allow_unsafe_dt=True)
    msg = str(exc.value)
    assert "guard guard_height_high stopped the run" in msg and "the flow dilutes without limit" in msg
    assert "study dilute flows at fixed packing: protocol 'volume' with loading.nu" in msg
    assert not (tmp_path / "meta.json").exists()
    with pytest.raises(RunNotUsable, match="its numbers are not reported"):
        analyse_rundir(tmp_path)
    # a shorter forced run ends before the guard: its verdict names the dilution and the remedy
    short = Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 5}, contact={"kappa": 1e5},
                                       strain={"compression": 10, "preparation": 1, "transient": 0.5, "sampling": 1}))
    run_scene(short, tmp_path / "short", allow_unsafe_dt=True)
    ts = read_timeseries(tmp_path / "short" / "timeseries.txt")
    assert 3 < ts["ly"].max() / ts["ly"][0] < 9
    st = analyse_rundir(tmp_path / "short").summary["steady_state"]
    assert not st["steady"] and st["drift"]["phi"]["drifting"] and st["drift"]["phi"]["change_over_window"] < 0
    assert "under the imposed P the flow dilutes without limit" in st["verdict"]
    assert "protocol 'volume' with loading.nu" in st["verdict"]
    # near I_max: a warning, not a refusal; well below it: nothing
    near = check_scene(Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 2}, contact={"kappa": 1e6})))
    assert not near.refused and any("near the largest I of a steady simple shear" in w for w in near.warnings)
    assert not any("I_max" in w for w in check_scene(Scene.from_dict(scene_dict())).warnings)
    # too soft for such collisions: refused, naming the field, too
    soft = check_scene(Scene.from_dict(scene_dict(loading={"protocol": "pressure", "I": 5}), "soft.yaml"))
    assert any(m.startswith("soft.yaml: field 'contact.kappa' = 10000 is too soft") for m in soft.refusals)


def _measured_I(rundir) -> tuple[float, float]:
    """I = gamma_dot d / sqrt(P_yy/rho) of a fixed-volume run, with its standard error (d = rho = 1)."""
    s = analyse_rundir(rundir).summary
    p, g = s["observables"]["P_yy"], s["observables"]["gamma_dot"]["value"]
    return g / math.sqrt(p["value"]), 0.5 * g / math.sqrt(p["value"]) * p["se"] / p["value"], s


DILUTE = dict(observables=[], contact={"kappa": 1e5, "e": 0.9},
              strain={"compression": 10, "preparation": 30, "transient": 5, "sampling": 15})


def test_I_of_nu_at_fixed_volume_has_a_maximum(tmp_path):
    # the kinetic-theory argument: P diverges at jamming and, at a fixed rate, as nu -> 0
    I = {}
    for nu in (0.05, 0.25, 0.5):
        s = Scene.from_dict(scene_dict(**DILUTE, loading={"protocol": "volume", "nu": nu, "gamma_dot": 1.0}))
        run_scene(s, tmp_path / f"nu{nu}")
        I[nu] = _measured_I(tmp_path / f"nu{nu}")
        assert I[nu][2]["steady_state"]["verdict"] == "steady", (nu, I[nu][2]["steady_state"])
    top, se = I[0.25][0], I[0.25][1]
    for nu in (0.05, 0.5):
        assert top - I[nu][0] > 4 * math.hypot(se, I[nu][1]), I
    from shearcell.check import I_MAX_REFUSE, i_max_bound
    assert top <= I_MAX_REFUSE * i_max_bound(0.9)        # the check's bound holds for what was measured


def test_a_dilute_fixed_volume_flow_at_the_largest_steady_I_runs_to_a_steady_verdict(tmp_path):
    # nearly inelastic, very rough grains at nu = 0.08: I = 4.35 +- 0.05 measured, the largest steady I
    # found for any grains (bench/results/imax.json); no height guard at fixed volume, no guard fires
    s = Scene.from_dict(scene_dict(observables=[], contact={"kappa": 1e5, "e": 1e-6, "mu_p": 10},
                                   loading={"protocol": "volume", "nu": 0.08, "gamma_dot": 1.0},
                                   strain={"compression": 10, "preparation": 40, "transient": 10, "sampling": 20}))
    assert not check_scene(s).refused
    run_scene(s, tmp_path)
    I, se, summary = _measured_I(tmp_path)
    assert summary["steady_state"]["verdict"] == "steady", summary["steady_state"]
    assert I - 3.5 > 3 * se
    from shearcell.check import I_MAX_REFUSE, i_max_bound
    assert I <= I_MAX_REFUSE * i_max_bound(1e-6)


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
    with pytest.raises(RunNotUsable, match="its numbers are not reported"):
        analyse_rundir(tmp_path / "fast")
    assert not (tmp_path / "fast" / "summary.json").exists() and not (tmp_path / "fast" / "meta.json").exists()


# --- a step forced past the stable limit: recorded 'degraded', its numbers refused unless accepted ---
FORCED = dict(observables=["structure", "accelerations"],
              strain={"compression": 8, "preparation": 0.3, "transient": 0.1, "sampling": 0.4})


def test_a_forced_unresolved_step_is_degraded_and_its_numbers_are_refused(tmp_path):
    # dt = t_c/2 finishes without any guard firing (the map: Z x0.41, A x6.8 at kappa = 1e4)
    s = Scene.from_dict(scene_dict(timestep={"dt_over_tc": 0.5}, **FORCED))
    assert check_scene(s).refused
    meta = run_scene(s, tmp_path / "forced", allow_unsafe_dt=True)
    st = meta["stability"]
    assert meta["status"] == "ok" and st["verdict"] == "degraded"
    assert st["reason"].startswith("degraded: dt/t_c = 0.5 > 0.1") and "Z 0.37-0.56 times" in st["reason"]
    assert json.loads((tmp_path / "forced" / "meta.json").read_text())["stability"]["verdict"] == "degraded"
    with pytest.raises(RunNotUsable, match=r"dt/t_c = 0.5 > 0.1, .*its numbers are not reported"):
        analyse_rundir(tmp_path / "forced")
    with pytest.raises(RunNotUsable, match="degraded"):
        from shearcell.analysis.tables import timeseries_row
        timeseries_row(tmp_path / "forced")
    out = subprocess.run(["shearcell", "analyse", str(tmp_path / "forced")], capture_output=True, text=True)
    assert out.returncode != 0 and "Traceback" not in out.stderr and "numbers are not reported" in out.stderr
    assert not (tmp_path / "forced" / "summary.json").exists()
    # accepted explicitly: computed, and the summary says degraded
    out = subprocess.run(["shearcell", "analyse", str(tmp_path / "forced"), "--accept-degraded"],
                         capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    assert "DEGRADED, accepted on request" in out.stdout
    summary = json.loads((tmp_path / "forced" / "summary.json").read_text())
    assert summary["stability"]["verdict"] == "degraded"
    # the default step of the same scene: stable, analysed without asking
    ok = run_scene(Scene.from_dict(scene_dict(**FORCED)), tmp_path / "ok")
    assert ok["stability"]["verdict"] == "stable" and ok["stability"]["dt_over_tc"] == pytest.approx(0.02)
    assert analyse_rundir(tmp_path / "ok").summary["stability"]["verdict"] == "stable"


def test_step_verdict_names_each_bound_it_exceeds():
    from shearcell.check import step_verdict
    assert step_verdict({"dt_over_tc": 0.1, "omega0_dt": 0.6, "gamma_n_dt": 0.1})["verdict"] == "stable"
    v = step_verdict({"dt_over_tc": 0.05, "omega0_dt": 0.2, "gamma_n_dt": 0.9})
    assert v["verdict"] == "degraded" and v["reason"].startswith("degraded: gamma_n dt = 0.9 > 0.628 (")


# --- the report states the systematic error of each run's settings, from the convergence study ---
def test_report_states_the_systematic_error_from_the_convergence_study(tmp_path):
    import csv
    from shearcell.report import build_report
    from shearcell.analysis.systematic import CONVERGENCE_JSON, load_convergence, systematic_rows
    conv = load_convergence()
    assert conv is not None and conv["_path"] == str(CONVERGENCE_JSON)
    runs = {"default": scene_dict(**FORCED),                                       # the study's flow and step
            "dense": scene_dict(**FORCED, loading={"protocol": "pressure", "I": 0.05}),   # another flow
            "forced": scene_dict(**FORCED, timestep={"dt_over_tc": 0.5})}         # a degraded step
    dirs = []
    for name, d in runs.items():
        d["name"] = name
        run_scene(Scene.from_dict(d), tmp_path / name, allow_unsafe_dt=name == "forced")
        analyse_rundir(tmp_path / name, accept_degraded=name == "forced").write(tmp_path / name)
        dirs.append(tmp_path / name)
    # the numbers come from the study file: a copy with one number changed changes the page
    changed = json.loads(CONVERGENCE_JSON.read_text())
    row = next(r for r in changed["dt_axis"] if r["dt_over_tc"] == 0.02)
    row["mu_minus_ref"], row["mu_minus_ref_se"] = 0.0123, 0.0045
    (tmp_path / "conv.json").write_text(json.dumps(changed))
    for study, mu_shift in ((None, next(r for r in conv["dt_axis"] if r["dt_over_tc"] == 0.02)["mu_minus_ref"]),
                            (tmp_path / "conv.json", 0.0123)):
        rep = tmp_path / f"report-{study is None}"
        build_report(dirs, rep, convergence=study)
        page = (rep / "index.html").read_text()
        assert "Systematic error of the settings" in page
        rows = {(r["run"], r["observable"]): r for r in csv.DictReader(open(rep / "systematic.csv"))}
        assert {k for _, k in rows} == {"mu", "phi", "Z", "C", "f", "A"}
        mu = rows[("default", "mu")]
        assert mu["within_study"] == "True" and float(mu["dt_shift"]) == pytest.approx(mu_shift)
        assert mu["statement"].startswith(f"at dt = t_c/50, mu is within {mu_shift:+.2g} ± ")
        assert "of its dt -> 0 limit (dt = t_c/200" in mu["statement"] and float(mu["se"]) > 0
        # the page holds the numbers in columns (one shared note); the sentences are in systematic.csv
        assert f"{float(mu['dt_shift']):.4g} ± {float(mu['dt_shift_se']):.2g}" in page
        assert html_escaped(mu["statement"]) not in page
        # Z, f and A are not converged in kappa by 1e6 (measured): said so
        assert "not converged in kappa" in rows[("default", "Z")]["statement"]
        dense = rows[("dense", "mu")]
        assert dense["within_study"] == "False" and dense["statement"].startswith(
            "OUTSIDE the convergence study: the flow differs from the study's (I = 0.05 (study: 0.1))")
        assert "<td>I = 0.05 (study: 0.1)</td>" in page
        assert rows[("forced", "mu")]["statement"].startswith("DEGRADED step, numbers shown only because accepted")
        sweep = {r["run"]: r for r in csv.DictReader(open(rep / "sweep.csv"))}
        assert sweep["forced"]["step_verdict"] == "degraded" and sweep["default"]["step_verdict"] == "stable"
        assert "<b>Runs at a degraded step</b>" in page and "<b>forced</b>: degraded: dt/t_c = 0.5 &gt; 0.1" in page
    # no study at all: said plainly, no number invented
    assert load_convergence(tmp_path / "absent.json") is None
    meta = json.loads((tmp_path / "default" / "meta.json").read_text())
    for r in systematic_rows("default", meta, {"mu": (0.4, 0.01)}, None):
        assert math.isnan(r["dt_shift"]) and r["statement"].startswith("no convergence study found")


def html_escaped(text: str) -> str:
    import html
    return html.escape(text)


def test_systematic_error_between_and_outside_the_studied_settings():
    from shearcell.analysis.systematic import load_convergence, systematic_rows
    conv = load_convergence()
    meta = {"derived": {"dt_over_tc": 0.03}, "scene": scene_dict()}
    r = {x["observable"]: x for x in systematic_rows("r", meta, {}, conv)}
    # between t_c/50 and t_c/20: the larger of the two shifts (a bound), kappa = 1e4 studied
    pts = {p["dt_over_tc"]: p for p in conv["dt_axis"]}
    worst = max((pts[0.02], pts[0.05]), key=lambda p: abs(p["mu_minus_ref"]) + p["mu_minus_ref_se"])
    assert r["mu"]["dt_shift"] == worst["mu_minus_ref"] and "between studied steps" in r["mu"]["statement"]
    assert r["mu"]["within_study"]
    meta = {"derived": {"dt_over_tc": 0.001}, "scene": scene_dict(contact={"kappa": 1e7})}
    r = systematic_rows("r", meta, {}, conv)[0]
    assert not r["within_study"] and math.isnan(r["dt_shift"]) and math.isnan(r["kappa_shift"])
    assert r["statement"].startswith("OUTSIDE the convergence study: dt = t_c/1e+03 is outside the studied steps "
                                     "t_c/10 ... t_c/200; kappa = 1e+07 is outside the studied 1000 ... 1e+06")
