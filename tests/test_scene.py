"""The scene schema accepts the demo scenes and rejects each kind of bad input with a clear message."""
import subprocess

import pytest

from shearcell.scene import Scene, SceneError, load_yaml
from shearcell.sweep import expand_config

from conftest import REPO, scene_dict, write_scene


def test_demo_config_expands_to_valid_scenes():
    runs = expand_config(load_yaml(REPO / "config" / "config.yaml"))
    assert list(runs) == [f"demo-I{i}" for i in ("0.02", "0.05", "0.1", "0.2", "0.5")]
    for name, s in runs.items():
        assert s.name == name and s.dimension == 2 and s.protocol == "pressure"
        assert 0.02 <= s.inertial_number <= 0.5
        # defaults are filled and physical
        assert s.data["timestep"]["dt_over_tc"] == 0.02
        assert abs(s.dt / s.contact.t_c_min - 0.02) < 1e-12


def test_yaml_exponent_without_dot_is_a_number(tmp_path):
    p = tmp_path / "s.yaml"
    p.write_text("dimension: 2\nN: 100\ncontact: {kappa: 1e4, e: 0.5, mu_p: 0}\n"
                 "loading: {protocol: pressure, I: 1e-2}\n")
    s = Scene.from_file(p)
    assert s.contact.kappa == 1e4 and s.inertial_number == pytest.approx(1e-2)


@pytest.mark.parametrize("over, expected", [
    ({"N": None}, "field 'N'"),                                          # wrong type
    ({"contact": {"kappa": "stiff"}}, "field 'contact.kappa'"),          # non-numeric
    ({"contact": {"e": 1.5}}, "1.5 is greater than the maximum of 1"),   # out of range
    ({"contact": {"e": 0}}, "allowed: restitution of two mean grains"),   # boundary excluded
    ({"dimension": 4}, "field 'dimension'"),
    ({"colour": "red"}, "unknown field 'colour'"),
    ({"contact": {"kappa": 1e4, "e": 0.5, "mu_p": 0.5, "mu_roll": 1}}, "unknown field 'mu_roll' in contact"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "gamma_dot": 0.1}}, "never both"),
    ({"loading": {"protocol": "pressure"}}, "missing field 'loading.I' or 'loading.gamma_dot'"),
    ({"loading": {"protocol": "volume", "gamma_dot": 0.1}}, "missing field 'loading.nu'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "nu": 0.8}}, "is for protocol 'volume'"),
    ({"loading": {"protocol": "shear"}}, "field 'loading.protocol'"),
    ({"observables": ["mu", "rheology"]}, "field 'observables.0'"),
    ({"engine": "liggghts"}, "field 'engine'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "barostat_every": 0}}, "field 'loading.barostat_every'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "barostat_every": "fast"}}, "an integer from 1 to 1000 or 'auto'"),
    ({"loading": {"protocol": "pressure", "I": 0.1, "control": "nph", "barostat_every": 3}},
     "'loading.barostat_every' is for protocol 'pressure' with control 'barostat'"),
    ({"loading": {"protocol": "volume", "nu": 0.8, "gamma_dot": 0.1, "barostat_every": 3}},
     "'loading.barostat_every' is for protocol 'pressure'"),
])
def test_bad_scenes_are_rejected_with_the_field(over, expected):
    data = scene_dict(**over)
    if over.get("N", 0) is None:
        data["N"] = "many"
    with pytest.raises(SceneError) as exc:
        Scene.from_dict(data, "bad.yaml")
    assert expected in str(exc.value)
    assert str(exc.value).startswith("bad.yaml")


def test_missing_required_field_is_named():
    data = scene_dict()
    del data["contact"]["mu_p"]
    with pytest.raises(SceneError, match=r"missing field 'contact.mu_p' \(grain friction"):
        Scene.from_dict(data, "s.yaml")


@pytest.mark.parametrize("name", ["a\nshell rm -rf /", "x; shell ls", "run$(v)", "${evil}", "a b"])
def test_strings_that_could_smuggle_commands_are_rejected(name):
    with pytest.raises(SceneError, match="field 'name'"):
        Scene.from_dict(scene_dict(name=name))


def test_a_number_field_cannot_carry_a_command():
    with pytest.raises(SceneError, match="field 'contact.kappa'"):
        Scene.from_dict(scene_dict(contact={"kappa": "1e4\nshell touch /tmp/pwned"}))


def test_cli_reports_bad_scene_without_traceback(tmp_path):
    p = write_scene(tmp_path / "bad.yaml", scene_dict(contact={"e": 2}))
    r = subprocess.run(["shearcell", "validate", str(p)], capture_output=True, text=True)
    assert r.returncode == 1
    assert "Traceback" not in r.stderr
    assert f"{p}: field 'contact.e': 2 is greater than the maximum of 1" in r.stderr


def test_cli_reports_unreadable_yaml_with_line(tmp_path):
    p = tmp_path / "broken.yaml"
    p.write_text("dimension: 2\nN: [1, 2\n")
    r = subprocess.run(["shearcell", "validate", str(p)], capture_output=True, text=True)
    assert r.returncode == 1 and "Traceback" not in r.stderr
    assert "not valid YAML" in r.stderr and "line" in r.stderr


def test_sweep_rejects_duplicate_names_and_bad_product_keys():
    cfg = {"sweeps": [{"name": "a", "scene": scene_dict(), "product": {"loading.I": [0.1, 0.1]}}]}
    with pytest.raises(SceneError, match="appears twice"):
        expand_config(cfg)
    cfg = {"sweeps": [{"name": "a", "scene": scene_dict(), "product": {"contact.kapa": [1e4]}}]}
    with pytest.raises(SceneError, match="unknown field 'kapa' in contact"):
        expand_config(cfg)
