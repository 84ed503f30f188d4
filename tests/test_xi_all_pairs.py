"""xi against a brute-force all-pairs integral written here (plain numpy, every contact-point pair,
minimum image in the sheared box), on small Lees-Edwards runs whose C(l) crosses zero; xi's
independence of the shell width and of l_max; its status; xi_g; the length unit d."""
import itertools
import math

import numpy as np
import pytest

from shearcell.analysis import correlations as corr
from shearcell.analysis.correlations import ForceCorrelation, correlation_results
from shearcell.analysis.driver import CONTACT_3D, CONTACT_REQUIRED, GRAIN_REQUIRED, analyse
from shearcell.analysis.observables import contacts, grains_from_frame, interactions_from_frame
from shearcell.analysis.readers import DumpReader, FramePairs
from shearcell.deck import render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict
from dumpwriter import frame_text

DLS = (0.05, 0.1, 0.2, 0.25)


def _run(tmp_path_factory, name, **over):
    out = tmp_path_factory.mktemp(name)
    s = Scene.from_dict(scene_dict(observables=["rheology", "correlations"],
                                   correlation={"l_max": 3.0, "dl": 0.1, "sectors": 0}, **over))
    run_deck(render(s), s, out)
    return out


@pytest.fixture(scope="module")
def run3d(tmp_path_factory):
    """3D, 500 frictional spheres at I = 0.1: C(l) falls through zero near 1.25 d (half box 3.4 d)."""
    return _run(tmp_path_factory, "xi3d", dimension=3, N=500,
                strain={"compression": 8, "preparation": 0.3, "transient": 0.1, "sampling": 0.6},
                output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02})


@pytest.fixture(scope="module")
def run2d(tmp_path_factory):
    """2D, 600 frictional disks at I = 0.3: C(l) dips below zero at 1.25-1.3 d, past the first
    neighbour shell, before a second peak near 2 d."""
    return _run(tmp_path_factory, "xi2d", N=600, loading={"protocol": "pressure", "I": 0.3},
                strain={"compression": 10, "preparation": 0.5, "transient": 0.3, "sampling": 1.0},
                output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02})


def frames_of(rundir):
    """Per frame: contact points, |F_n|, the box, and the grain centres with their loads."""
    gr = DumpReader(str(rundir / "grains.bin"), "atoms", GRAIN_REQUIRED, required3d=("z",))
    cr = DumpReader(str(rundir / "contacts.txt"), "entries", CONTACT_REQUIRED, required3d=CONTACT_3D)
    out = []
    for gf, cf in FramePairs(gr, cr):
        g = grains_from_frame(gf)
        it = interactions_from_frame(cf, g.box, g)
        F = np.linalg.norm(it.Fn, axis=1)
        # grain loads by hand: each pair adds |F_n| to both of its grains
        load = {}
        for a, b, f in zip(it.i_id.tolist(), it.j_id.tolist(), F):
            load[a] = load.get(a, 0.0) + f
            load[b] = load.get(b, 0.0) + f
        ids = np.array(sorted(load))
        centres = g.x[g.row_of_id[ids]]
        out.append({"points": contacts(g, it).point, "F": F, "box": g.box, "d": 2 * g.radius.mean(),
                    "centres": centres, "loads": np.array([load[i] for i in ids.tolist()])})
    return out


def _distances(p, h):
    """Minimum-image lengths of all separations p_b - p_a (n, n) in the lattice of columns of h:
    fractional coordinates reduced to [-1/2, 1/2], then the shortest of the 3^D neighbouring images."""
    dr = p[None, :, :] - p[:, None, :]
    f = dr @ np.linalg.inv(h).T
    f -= np.round(f)
    base = f @ h.T
    best = np.full(dr.shape[:2], np.inf)
    for shift in itertools.product((-1, 0, 1), repeat=h.shape[0]):
        best = np.minimum(best, np.sqrt(((base + h @ np.array(shift, float)) ** 2).sum(-1)))
    return best


def all_pairs(frames, l_max, points="points", weights="F"):
    """Every ordered pair a != b of every frame closer than l_max (in d): distance and product of
    the standardised weights of that frame."""
    dist, prod = [], []
    for fr in frames:
        D = fr["box"].dimension
        w = (fr[weights] - fr[weights].mean()) / fr[weights].std()
        r = _distances(fr[points] / fr["d"], fr["box"].h[:D, :D] / fr["d"])
        np.fill_diagonal(r, np.inf)
        a, b = np.nonzero(r < l_max)
        dist.append(r[a, b])
        prod.append(w[a] * w[b])
    return np.concatenate(dist), np.concatenate(prod)


def brute_xi(dist, prod, dl, n_min=corr.MIN_PAIRS):
    """docs/physics.md's xi written out on the pair list: shells of width dl from the first that holds
    a pair, each short of n_min joined to the next (a short last one to the one before); a shell
    is at the mean distance of its pairs, with C the mean product; sum l C w / sum C w up to the
    first shell with C <= 0. None when C has no zero."""
    k = np.floor(dist / dl).astype(int)
    n, q, r = (np.bincount(k, weights=x) for x in (np.ones_like(dist), prod, dist))
    groups, cur = [], []
    for b in range(k.min(), len(n)):
        cur.append(b)
        if n[cur].sum() >= n_min:
            groups.append(cur)
            cur = []
    if cur:
        groups[-1] += cur
    shells = np.array([(r[g].sum() / n[g].sum(), q[g].sum() / n[g].sum(), g[0] * dl, (g[-1] + 1) * dl)
                       for g in groups])
    zero = np.nonzero(shells[:, 1] <= 0)[0]
    if not len(zero):
        return None
    l, C, a, b = shells[: zero[0]].T
    return float((l * C * (b - a)).sum() / (C * (b - a)).sum())


def equal_count_xi(dist, prod, per_bin):
    """The same integral on bins of ``per_bin`` consecutive pairs (no shell width at all)."""
    o = np.argsort(dist)
    nb = len(o) // per_bin
    r, q = dist[o][: nb * per_bin].reshape(nb, per_bin), prod[o][: nb * per_bin].reshape(nb, per_bin)
    l, C = r.mean(1), q.mean(1)
    lo = np.concatenate([[r[0, 0]], 0.5 * (r[1:, 0] + r[:-1, -1])])
    w = np.diff(np.concatenate([lo, [r[-1, -1]]]))
    z = np.nonzero(C <= 0)[0][0]
    return float((l[:z] * C[:z] * w[:z]).sum() / (C[:z] * w[:z]).sum())


def production(frames, l_max, dl):
    fc = ForceCorrelation(l_max=l_max, dl=dl, d=frames[0]["d"])
    for fr in frames:
        fc.frame(fr["points"], fr["F"], fr["box"], grains=(fr["centres"], fr["loads"]))
    return correlation_results(fc)


@pytest.fixture(scope="module")
def cases(run3d, run2d):
    out = {}
    for name, rundir, l_max in (("3d", run3d, 3.0), ("2d", run2d, 3.0)):
        frames = frames_of(rundir)
        out[name] = frames, all_pairs(frames, l_max), l_max
    return out


@pytest.mark.parametrize("D", ["3d", "2d"])
@pytest.mark.parametrize("dl", DLS)
def test_xi_equals_the_all_pairs_integral(cases, D, dl):
    frames, (dist, prod), l_max = cases[D]
    obs, info, curves = production(frames, l_max, dl)
    xi = obs["xi"]
    ref = brute_xi(dist, prod, dl)
    if ref is None:       # 2D from dl 0.1 on: the dip below zero at 1.25-1.3 d is narrower than a shell
        assert D == "2d" and dl > 0.05
        assert xi["status"] == "depends on l_max" and info["range_end"] == "l_max", info
        return
    assert info["range_end"] == "first zero" and xi["status"] == "determined", info
    assert abs(xi["value"] - ref) < 0.05 * ref and abs(xi["value"] - ref) < xi["se"], (xi, ref)
    # no pair left out: the merged shells hold every pair the fine shells hold
    shells = curves["correlation_shells"]
    assert shells["pairs"].sum() == curves["correlation"]["pairs"].sum() == np.count_nonzero(dist < info["l_max"])
    assert shells["pairs"][:-1].min() >= corr.MIN_PAIRS


def test_xi_does_not_move_with_dl_or_l_max_in_3d(cases):
    """The first zero (1.25 d) inside every range: xi within 5 % across dl and l_max, and equal to
    the all-pairs integral on bins of equal pair count (no shell width)."""
    frames, (dist, prod), _ = cases["3d"]
    ref = equal_count_xi(dist, prod, 4000)
    got = {}
    for dl in DLS:
        for l_max in (2.0, 3.0):
            obs, info, _ = production(frames, l_max, dl)
            assert obs["xi"]["status"] == "determined" and info["first_zero"] < 2.0
            got[dl, l_max] = obs["xi"]["value"]
    for k, v in got.items():
        assert abs(v - ref) < 0.05 * ref, (k, v, ref)
    assert max(got.values()) - min(got.values()) < 0.05 * ref


def test_no_zero_below_l_max_is_depends_on_l_max_never_determined(cases):
    frames, _, _ = cases["3d"]
    obs, info, _ = production(frames, 1.0, 0.05)          # the zero lies at 1.25 d
    assert obs["xi"]["status"] == "depends on l_max" and "depends on l_max" in info["xi_status"]
    assert info["range_end"] == "l_max" and "warning" in info and math.isfinite(obs["xi"]["value"])
    assert obs["xi_fit"]["status"] != "determined"


@pytest.mark.parametrize("D", ["3d", "2d"])
def test_xi_g_equals_the_all_pairs_integral_over_grain_centres(cases, D):
    frames, _, l_max = cases[D]
    obs, info, curves = production(frames, l_max, 0.1)
    ref = brute_xi(*all_pairs(frames, l_max, "centres", "loads"), 0.1)
    g = obs["xi_g"]
    assert g["status"] == "determined" and info["grain_centred"]["status"] == "determined", info
    assert abs(g["value"] - ref) < 0.05 * ref and abs(g["value"] - ref) < g["se"], (g, ref)
    assert "status" in obs["xi"] and "xi_g" in obs and "grain_correlation" in curves


def test_xi_fit_whose_error_exceeds_its_value_is_not_determined():
    whole = {"xi": 1.0, "xi_fit": 0.5, "has_value": True, "status": "determined", "reason": None}
    rng = np.random.default_rng(2)
    ps = {"xi": 1.0 + rng.normal(0, 0.05, 64), "xi_fit": 0.5 + rng.normal(0, 8.0, 64)}
    obs, _ = corr._length_obs(whole, ps, ("xi", "xi_fit"), 64)
    assert obs["xi"]["status"] == "determined"
    assert obs["xi_fit"]["status"] == "not determined" and "exceeds its value" in obs["xi_fit"]["reason"]
    ps["xi_fit"] = 0.5 + rng.normal(0, 0.2, 64)
    assert corr._length_obs(whole, ps, ("xi", "xi_fit"), 64)[0]["xi_fit"]["status"] == "determined"


def _rescaled_dumps(rundir, folder, k):
    """Text dumps of the run with every length multiplied by k (positions, radii, box, branch
    vectors); masses and forces as they were."""
    gr = DumpReader(str(rundir / "grains.bin"), "atoms", GRAIN_REQUIRED, required3d=("z",))
    cr = DumpReader(str(rundir / "contacts.txt"), "entries", CONTACT_REQUIRED, required3d=CONTACT_3D)
    gt, ct = [], []
    for gf, cf in FramePairs(gr, cr):
        b = gf.box
        box = (b.xlo * k, (b.xlo + b.lx) * k, b.ylo * k, (b.ylo + b.ly) * k, -0.5 * k, 0.5 * k)
        gcols = {c: gf[c] * (k if c in ("x", "y", "radius") else 1) for c in ("id", "x", "y", "radius", "mass", "vx", "vy")}
        gcols["id"] = gf["id"]
        gt.append(frame_text(gf.step, gcols, box, b.xy * k))
        ccols = {c: cf[c] * (k if c in ("dx", "dy") else 1) for c in ("id1", "id2", "dx", "dy", "fnx", "fny", "ftx", "fty")}
        ct.append(frame_text(cf.step, ccols, box, b.xy * k, kind="entries"))
    folder.mkdir()
    (folder / "grains.txt").write_text("".join(gt))
    (folder / "contacts.txt").write_text("".join(ct))
    return folder / "grains.txt", folder / "contacts.txt"


def test_l_max_dl_and_xi_are_in_units_of_the_mean_diameter(run2d, tmp_path):
    """The same run with every length 2.5 times larger: xi/d, the range and the curves in d are
    the same; only d changes."""
    setting = {"l_max": 3.0, "dl": 0.05, "sectors": 0}
    res = {k: analyse(*_rescaled_dumps(run2d, tmp_path / f"k{k}", k), correlation=setting, shear_rate=0.3)
           for k in (1.0, 2.5)}
    a, b = res[1.0].summary, res[2.5].summary
    assert b["d"] == pytest.approx(2.5 * a["d"], rel=1e-12)
    assert a["correlation"]["l_max"] == b["correlation"]["l_max"] == 3.0 and b["correlation"]["unit"] == "d"
    assert a["observables"]["xi"]["status"] == "determined"
    for key in ("xi", "xi_g", "xi_fit"):
        x, y = a["observables"][key], b["observables"][key]
        assert x["status"] == y["status"], key
        assert y["value"] == pytest.approx(x["value"], rel=1e-9, nan_ok=True), key
        assert y["se"] == pytest.approx(x["se"], rel=1e-6, nan_ok=True), key
    np.testing.assert_array_equal(res[1.0].curves["correlation"]["pairs"], res[2.5].curves["correlation"]["pairs"])
