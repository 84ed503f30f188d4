"""The same walls scenes in LAMMPS and in LIGGGHTS, with the one frictional law both engines give
alike (tangential dashpot off: docs/contact-laws.md): the core's mu, phi, P, Z, C, I, f and beta agree
on three scenes (2D at two restitutions, 3D), and every error compared comes from a reblocking plateau
(not a lower bound). Engine CPU time of the six runs: about 250 s (measured: 18/27 s, 21/31 s and
61/95 s LAMMPS/LIGGGHTS).

"Agree" is a statement about 24 differences at once (8 quantities, 3 scenes), each in units of its
combined standard error (z). Two engines that compute the same thing still give |z| > 3 somewhere in
one suite run in about 6 % of runs (24 x 0.27 %; more, since each error is itself estimated from a
few blocks): the 3D scene's phi at seed 11 is such a case (z = 3.3; at seeds 12 and 13 it is -0.5
and -1.2, measured). So each |z| must stay below the family-wise bound Z_FAMILY (a false alarm in
1 % of suite runs: Bonferroni over 24) and, per scene, the sum of z^2 must stay below the 0.1 % point
of chi^2 with 8 degrees of freedom (many 2-sigma differences in one scene fail it). The law that
differs (the tangential dashpot on in LIGGGHTS) gave phi 4.8 sigma and mu 2.9 sigma apart in one
scene: z^2 alone is 31, which fails both."""
from __future__ import annotations

import math

import pytest
from scipy.stats import chi2, norm

from shearcell.analysis.walls import analyse_walls
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import scene_dict

BASE = dict(geometry="walls", seed=11, loading={"protocol": "pressure", "I": 0.1},
            # frames 0.2 strain apart over 16-20 strain: reblocking reaches its plateau for every compared
            # quantity (frames 0.1 apart over 24 strain left phi's error a lower bound; measured)
            output={"timeseries_every": 0.05, "grains_every": 0.2, "contacts_every": 0.2},
            observables=["rheology", "structure", "decomposition"], walls={"core_margin": 3.0})
SCENES = {
    "2d-e0.5": dict(dimension=2, N=300, contact={"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 20}),
    "2d-e0.9": dict(dimension=2, N=300, contact={"kappa": 1.0e4, "e": 0.9, "mu_p": 0.4, "gammat_over_gamman": 0.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 20}),
    "3d-e0.5": dict(dimension=3, N=400, contact={"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5, "gammat_over_gamman": 0.0},
                    walls={"core_margin": 2.0},
                    strain={"compression": 30, "preparation": 0.5, "transient": 0.5, "sampling": 16}),
}
KEYS = ("mu", "phi", "P", "Z", "C", "I", "f", "beta")
COMPARISONS = len(KEYS) * len(SCENES)
#: |z| bound with a false alarm in 1 % of suite runs over all comparisons (two-sided Bonferroni)
Z_FAMILY = float(norm.isf(0.01 / (2 * COMPARISONS)))
#: bound of the sum of z^2 of one scene: the 0.1 % point of chi^2 with len(KEYS) degrees of freedom
CHI2_SCENE = float(chi2.isf(0.001, len(KEYS)))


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
def test_the_engines_agree_in_the_core(both_engines):
    name, res = both_engines
    a, b = res["lammps"], res["liggghts"]
    z = {}
    for key in KEYS:
        sa, sb = a[key], b[key]
        # reblocked quantities: the error reached a plateau; C's error is the spread of block means
        assert sa.get("plateau") is not False and sb.get("plateau") is not False, (name, key, sa, sb)
        combined = math.hypot(sa["se"], sb["se"])
        assert combined > 0, (name, key, sa, sb)
        z[key] = (sa["value"] - sb["value"]) / combined
    print(name, {k: round(v, 2) for k, v in z.items()})
    assert max(abs(v) for v in z.values()) < Z_FAMILY, (name, z, Z_FAMILY)
    assert sum(v * v for v in z.values()) < CHI2_SCENE, (name, z, CHI2_SCENE)
    # a sheared dense core in both: the comparison is of flows, not of two empty boxes
    assert a["I"]["value"] > 5 * a["I"]["se"] and 0.5 < a["phi"]["value"] < 0.85


def test_the_bounds_are_those_stated():
    """Z_FAMILY and CHI2_SCENE are the stated quantiles; the dashpot-on differences fail them."""
    assert Z_FAMILY == pytest.approx(3.53, abs=0.01) and CHI2_SCENE == pytest.approx(26.12, abs=0.01)
    assert 4.8 ** 2 + 2.9 ** 2 > CHI2_SCENE and 4.8 > Z_FAMILY
