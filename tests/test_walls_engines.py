"""The same walls scenes in LAMMPS and in LIGGGHTS, with the one frictional law both engines give
alike (tangential dashpot off: docs/contact-laws.md): the core's mu, phi, P, Z, C and I agree within
3 combined standard errors, on three scenes (2D at two restitutions, 3D), and every error compared
comes from a reblocking plateau (not a lower bound). Engine CPU time of the six runs: about 250 s
(measured: 18/27 s, 21/31 s and 61/95 s LAMMPS/LIGGGHTS; largest difference 2.4 SE, 3D phi)."""
from __future__ import annotations

import math

import pytest

from shearcell.analysis.walls import analyse_walls
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import scene_dict

BASE = dict(geometry="walls", seed=11, loading={"protocol": "pressure", "I": 0.1},
            # frames 0.2 strain apart over 16-20 strain: reblocking reaches its plateau for every compared
            # quantity (frames 0.1 apart over 24 strain left phi's error a lower bound; measured)
            output={"timeseries_every": 0.05, "grains_every": 0.2, "contacts_every": 0.2},
            observables=["rheology", "structure"], walls={"core_margin": 3.0})
SCENES = {
    "2d-e0.5": dict(dimension=2, N=300, contact={"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 20}),
    "2d-e0.9": dict(dimension=2, N=300, contact={"kappa": 1.0e4, "e": 0.9, "mu_p": 0.4, "gammat_over_gamman": 0.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 20}),
    "3d-e0.5": dict(dimension=3, N=400, contact={"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
                    walls={"core_margin": 2.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 16}),
}
KEYS = ("mu", "phi", "P", "Z", "C", "I")


def scene_of(name: str, engine: str) -> Scene:
    return Scene.from_dict(scene_dict(**{**BASE, **SCENES[name], "engine": engine}), f"{name}.yaml")


@pytest.fixture(scope="module", params=sorted(SCENES))
def both_engines(request, tmp_path_factory):
    out = {}
    for engine in ("lammps", "liggghts"):
        folder = tmp_path_factory.mktemp(f"{request.param}-{engine}")
        meta = run_scene(scene_of(request.param, engine), folder)
        assert meta["status"] == "ok"
        out[engine] = analyse_walls(folder)
    return request.param, out


@pytest.mark.slow
def test_the_engines_agree_in_the_core_within_3_se(both_engines):
    name, res = both_engines
    a, b = res["lammps"], res["liggghts"]
    for key in KEYS:
        sa, sb = a[key], b[key]
        # reblocked quantities: the error reached a plateau; C's error is the spread of block means
        assert sa.get("plateau") is not False and sb.get("plateau") is not False, (name, key, sa, sb)
        combined = math.hypot(sa["se"], sb["se"])
        assert 0 < combined and abs(sa["value"] - sb["value"]) < 3 * combined, (name, key, sa, sb)
    # a sheared dense core in both: the comparison is of flows, not of two empty boxes
    assert a["I"]["value"] > 5 * a["I"]["se"] and 0.5 < a["phi"]["value"] < 0.85
