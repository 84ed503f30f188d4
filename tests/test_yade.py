"""YADE in the Lees-Edwards geometry (shearcell/yade.py, decks/yade/shear.py.j2): the scenes it
cannot give exactly are refused by field, and a short real run writes dumps that the project's
readers take, whose contact stress equals YADE's own stress tensor at every dumped step."""
from __future__ import annotations

import numpy as np
import pytest

from shearcell.analysis.observables import contact_stress, grains_from_frame, interactions_from_frame
from shearcell.analysis.readers import DumpReader
from shearcell.scene import Scene
from shearcell.yade import YadeRefusal, analyse_yade, render_yade, run_yade, yade_refusals

from conftest import scene_dict

EXACT = dict(dimension=3, N=100, seed=5, polydispersity={"width": 0.0},
             contact={"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
             loading={"protocol": "pressure", "I": 0.1},
             strain={"compression": 20, "preparation": 0.3, "transient": 0.1, "sampling": 0.4},
             output={"timeseries_every": 0.01, "grains_every": 0.05, "contacts_every": 0.05},
             observables=["rheology", "structure", "decomposition", "accelerations"])


def yade_scene(**over) -> Scene:
    return Scene.from_dict(scene_dict(**{**EXACT, **over}), "yade.yaml")


@pytest.mark.parametrize("over, field", [
    ({"dimension": 2}, "field 'dimension' = 2"),
    ({"polydispersity": {"width": 0.2}}, "field 'polydispersity.width' = 0.2"),
    ({"contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0, "limit_damping": False}},
     "field 'contact.limit_damping' = false"),
    ({"contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5}}, "field 'contact.gammat_over_gamman' = 0.5"),
    ({"loading": {"protocol": "volume", "nu": 0.55, "gamma_dot": 0.1}}, "field 'loading.protocol' = 'volume'"),
])
def test_scenes_yade_cannot_give_exactly_are_refused_by_field(over, field):
    scene = yade_scene(**over)
    problems = yade_refusals(scene)
    assert len(problems) == 1 and field in problems[0]
    with pytest.raises(YadeRefusal, match=field.replace("(", r"\(")):
        render_yade(scene)


def test_yade_deck_holds_the_scenes_law_and_control():
    scene = yade_scene()
    assert yade_refusals(scene) == []
    text = render_yade(scene)
    c = scene.contact
    assert f"kn={2 * c.k_n!r}" in text and "cs=0.0" in text and f"math.atan({c.mu_p!r})" in text
    assert f"cn={2 * c.gamma_n * c.m_eff(1.0, 1.0)!r}" in text
    assert "PeriTriaxController(stressMask=7" in text and "control.stressMask = 2" in text
    assert f"GAMMA_DOT = {scene.gamma_dot!r}" in text and "NewtonIntegrator(damping=0.0)" in text


@pytest.mark.slow
def test_a_short_yade_run_is_read_by_the_projects_readers(tmp_path):
    scene = yade_scene()
    info = run_yade(scene, tmp_path)
    assert info["steps"] > 0 and info["atoms"] == scene.N and info["version"].startswith("Yade version: 2023")
    stress = {int(r[0]): (r[1], r[2:].reshape(3, 3)) for r in np.loadtxt(tmp_path / "stress.txt", ndmin=2)}
    grains = {f.step: f for f in DumpReader(tmp_path / "grains.txt", required=("id", "x", "y", "z", "fx"))}
    contacts = list(DumpReader(tmp_path / "contacts.txt", kind="entries", required=("id1", "id2", "dx", "fnx")))
    assert len(contacts) >= 3 and set(stress) == {c.step for c in contacts} == set(grains)
    for cf in contacts:
        V, yade_sigma = stress[cf.step]
        # independent: sigma = -(1/V) sum_pairs F_1 (x) (x_1 - x_2)  (docs/physics.md, tension positive)
        F = np.stack([cf["fnx"] + cf["ftx"], cf["fny"] + cf["fty"], cf["fnz"] + cf["ftz"]], axis=1)
        dx = np.stack([cf["dx"], cf["dy"], cf["dz"]], axis=1)
        mine = -np.einsum("ka,kb->ab", F, dx) / V
        assert mine == pytest.approx(yade_sigma, abs=1e-9 * np.abs(yade_sigma).max())
        gf = grains[cf.step]
        assert gf.box.volume == pytest.approx(V, rel=1e-12)
        it = interactions_from_frame(cf, gf.box, grains_from_frame(gf))
        assert contact_stress(it, V) == pytest.approx(mine, abs=1e-9 * np.abs(mine).max())
    res = analyse_yade(tmp_path, info).summary["observables"]
    # a dense sheared packing of equal spheres held near P
    assert 0.5 < res["phi"]["value"] < 0.66 and res["Z"]["value"] > 1.0 and 0.5 < res["P_yy"]["value"] < 1.5
