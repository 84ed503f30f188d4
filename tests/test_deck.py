"""Rendered decks contain exactly the commands their scene needs, and LAMMPS runs every variant."""
import itertools
import re
import subprocess

import numpy as np

import pytest

from shearcell.deck import DeckError, render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict, write_scene


def variant(D, protocol, frictional, observables=()):
    loading = ({"protocol": "pressure", "I": 0.1} if protocol == "pressure"
               else {"protocol": "volume", "nu": 0.8 if D == 2 else 0.6, "gamma_dot": 0.1})
    return Scene.from_dict(scene_dict(
        dimension=D, N=60 if D == 2 else 80, loading=loading,
        contact={"mu_p": 0.5 if frictional else 0.0},
        strain={"compression": 2, "preparation": 0.02, "transient": 0.01, "sampling": 0.03},
        output={"timeseries_every": 0.01, "grains_every": 0.01, "contacts_every": 0.01},
        observables=list(observables)))


def commands(text: str) -> list[str]:
    """Deck lines without comments and continuation, whitespace folded."""
    text = re.sub(r"&\n\s*", " ", text)
    return [" ".join(line.split()) for line in text.splitlines()
            if line.strip() and not line.lstrip().startswith("#")]


def has(text, pattern) -> bool:
    return any(re.search(pattern, c) for c in commands(text))


VARIANTS = list(itertools.product([2, 3], ["pressure", "volume"], [True, False]))


@pytest.mark.parametrize("D, protocol, frictional", VARIANTS)
def test_deck_contains_what_the_scene_needs(D, protocol, frictional):
    text = render(variant(D, protocol, frictional)).text
    assert has(text, rf"^dimension {D}$")
    # 2D: disks need enforce2d and disc inertia; 3D must have neither
    assert has(text, r"^fix plane all enforce2d$") == (D == 2)
    assert has(text, r"density/disc") == (D == 2)
    assert has(text, r"nph/sphere .* disc|nve/sphere disc") == (D == 2)
    # tangential history only with friction
    assert has(text, r"^pair_style gran/hooke/history ") == frictional
    assert has(text, r"^pair_style gran/hooke \d") == (not frictional)
    # pressure controller only under the pressure protocol: by default the barostat acting every
    # N steps (the project's plugin, loaded from the run folder) beside nve/sphere; with control
    # 'nph' LAMMPS's fix nph every step, which integrates the grains itself; with control 'rate'
    # the box rate, in the one fix deform that also drives the tilt
    pressure = protocol == "pressure"
    assert has(text, r"^fix barostat all pyy/barostat [1-9]\d* \$\{P\} \$\{Pdamp\} \$\{Ptemp\}$") == pressure
    assert has(text, r"^plugin load \./shearcell_pyy\.so$") == pressure
    assert not has(text, r"^fix barostat all nph/sphere")
    assert has(text, r"^fix shear all deform 1 xy variable v_xy_displacement v_xy_rate remap v flip yes$") == pressure
    assert has(text, r"^fix integrate all nve/sphere( disc)?$")
    assert not has(text, r"deform/pressure")
    if pressure:
        s = variant(D, protocol, frictional)
        s.data["loading"]["control"] = "nph"
        nph = render(s).text
        assert has(nph, r"^fix barostat all nph/sphere y \$\{P\} \$\{P\} \$\{Pdamp\}( disc)? ptemp \$\{Ptemp\} mtk no$")
        assert not has(nph, r"^fix integrate all nve/sphere") and not has(nph, r"^plugin ")
        s.data["loading"]["control"] = "rate"
        rate = render(s).text
        assert has(rate, r"^fix shear all deform/pressure 1 xy variable v_xy_displacement v_xy_rate "
                         r"y pressure \$\{P\} \$\{P_gain\} normalize/pressure yes max/rate \S+ remap v flip yes$")
        assert has(rate, r"^variable Pyy equal c_shear_press\[2\]$")
        assert has(rate, r"^fix integrate all nve/sphere( disc)?$") and not has(rate, r"^fix barostat ")
    assert has(text, r"^fix shear all deform 1 xy erate \$\{gamma_dot\} remap v flip yes$") == (protocol == "volume")
    assert has(text, r"^fix guard_height_high ") == (protocol == "pressure")
    # no observable asked: no dumps, no contact computes beyond the overlap guard
    assert not has(text, r"^dump ")
    assert not has(text, r"property/local")
    assert has(text, r"^comm_modify vel yes$")
    # the shear runs in segments that end with a checkpoint; the last one becomes final.restart
    assert has(text, r"^run \$\(v_seg_end:%\.0f\) upto$") and has(text, r"^write_restart checkpoint.tmp$")
    assert has(text, r"^shell mv checkpoint\.\$\(step:%\.0f\)\.restart final\.restart$")
    # a resumed session (which skips the compression block) integrates the grains too
    resumed = commands(text.split("\nlabel           resume\n")[1])
    assert any(re.match(r"fix (integrate|barostat) all n[vp][eh]/sphere", c) for c in resumed)
    # grains come from the data file made from the seed, never from LAMMPS's per-rank random()
    assert has(text, r"^read_data grains.data$") and not has(text, r"random\(") and not has(text, "create_atoms")


def test_outputs_follow_observables():
    none = render(variant(2, "pressure", True)).text
    rheo = render(variant(2, "pressure", True, ["rheology"])).text
    acc = render(variant(2, "pressure", True, ["accelerations"])).text
    vir = render(variant(2, "pressure", True, ["virial_check"])).text
    assert not has(none, "^dump ")
    assert has(rheo, r"^dump contacts all local ") and has(rheo, r"^dump grains all custom ")
    assert not has(rheo, r"grains.\$\{session\}.bin .* fx fy")          # no per-grain forces unless asked
    assert has(acc, r"grains.\$\{session\}.bin .* fx fy$") and not has(acc, r"^dump contacts ")
    assert has(vir, r"pressure NULL virial") and not has(rheo, r"pressure NULL virial")


def test_deck_values_are_validated_numbers_only():
    s = variant(2, "pressure", True)
    text = render(s).text
    # the parameter block (everything before 'units') defines variables as plain numbers
    cmds = commands(text)
    block = [c for c in cmds[:cmds.index("units lj")] if not c.startswith("if ")]
    assert len(block) > 15
    for c in block:
        name, style, value = c.split()[1:]
        assert c.startswith("variable ") and style in ("equal", "index"), c
        assert re.fullmatch(r"-?[0-9]+(\.[0-9]*)?(e[-+]?[0-9]+)?", value), c
    # the only shell commands move and remove the deck's own checkpoint files
    for c in cmds:
        if c.startswith("shell") or "shell " in c:
            assert re.search(r"shell (mv checkpoint\.tmp checkpoint\.\$\(step:%\.0f\)\.restart|"
                             r"rm checkpoint\.\$\{ckpt_prev\}\.restart|"
                             r"mv checkpoint\.\$\(step:%\.0f\)\.restart final\.restart)", c), c
    named = Scene.from_dict(scene_dict(name="my-run.v2"))
    assert "my-run.v2" not in render(named).text


def test_dt_above_a_tenth_of_tc_is_refused(tmp_path):
    s = Scene.from_dict(scene_dict(timestep={"dt_over_tc": 0.2}), "fast.yaml")
    with pytest.raises(DeckError) as exc:
        render(s)
    msg = str(exc.value)
    assert "0.2 t_c of the smallest pair" in msg and f"t_c = {s.contact.t_c_min:.6g}" in msg
    assert f"dt = {s.dt:.6g}" in msg
    # and through the CLI: a message, no traceback, no deck written
    p = write_scene(tmp_path / "fast.yaml", scene_dict(timestep={"dt_over_tc": 0.2}))
    r = subprocess.run(["shearcell", "deck", str(p), "-o", str(tmp_path / "d")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr and "refused" in r.stderr
    assert not (tmp_path / "d" / "in.shear").exists()


def test_contact_law_numbers_in_deck():
    s = variant(2, "pressure", True)
    p = render(s).params
    c = s.contact
    assert p["kn"] == pytest.approx(1e4)                    # kappa * P in 2D
    # restitution of two mean grains is the scene's e, and the spread is recorded
    from shearcell.analysis.contact import restitution
    assert restitution(c.k_n, c.gamma_n, c.m_eff(1, 1)) == pytest.approx(0.5, rel=1e-12)
    assert p["e_small"] > 0.5 > p["e_large"]


@pytest.mark.parametrize("D, protocol, frictional", VARIANTS)
def test_every_variant_runs_in_lammps(D, protocol, frictional, tmp_path):
    s = variant(D, protocol, frictional, ["rheology", "accelerations", "virial_check"])
    meta = run_deck(render(s), s, tmp_path)
    assert meta["status"] == "ok"
    for name in ("timeseries.txt", "grains.bin", "contacts.txt", "virial.txt", "final.restart"):
        assert (tmp_path / name).stat().st_size > 0, name
    head = (tmp_path / "contacts.txt").read_text().split("ITEM: ENTRIES ")[1].split("\n")[0].split()
    expected = ["id1", "id2", "dx", "dy"] + (["dz"] if D == 3 else []) + ["fnx", "fny"] + \
        (["fnz"] if D == 3 else []) + ["ftx", "fty"] + (["ftz"] if D == 3 else [])
    assert head == expected
    # 2D grains are disks (docs/engine-facts.md: without density/disc LAMMPS gives them sphere masses)
    from shearcell.analysis.readers import DumpReader
    f = next(iter(DumpReader(tmp_path / "grains.bin")))
    r = f["radius"]
    volume = np.pi * r ** 2 if D == 2 else 4 / 3 * np.pi * r ** 3
    np.testing.assert_allclose(f["mass"], volume, rtol=1e-12)
    assert (f.box.dimension == 2) == (D == 2) and f.box.xy != 0.0
    assert 0.8 - 1e-12 <= 2 * r.min() and 2 * r.max() <= 1.2 + 1e-12


def test_deck_parameters_are_computed_once_per_scene_and_handed_out_as_copies(monkeypatch):
    from shearcell import deck as deck_module
    from shearcell.check import check_scene
    from shearcell.plan import plan_scene
    calls = []
    real = deck_module._deck_parameters
    monkeypatch.setattr(deck_module, "_deck_parameters", lambda s, a: calls.append(a) or real(s, a))
    scene = Scene.from_dict(scene_dict())
    first = deck_module.deck_parameters(scene)
    first_steps = first["steps_shear"]
    first["steps_shear"] = -1                    # a caller's change stays its own
    render(scene)
    plan_scene(scene)
    check_scene(scene)                           # asks for the unchecked numbers: one more
    assert calls == [False, True]
    assert deck_module.deck_parameters(scene)["steps_shear"] > 0
    scene.data["strain"]["sampling"] *= 2        # a scene changed in place gets its own numbers
    assert deck_module.deck_parameters(scene)["steps_shear"] > first_steps and calls == [False, True, False]
