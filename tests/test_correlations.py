"""Force correlations and P(F): brute force, freud, synthetic fields with known answers, real runs."""
import math

import numpy as np
import pytest

from shearcell.analysis import correlations as corr
from shearcell.analysis import parallel
from shearcell.analysis.box import Box
from shearcell.analysis.correlations import (ForceCorrelation, correlation_length, fit_anisotropy,
                                             force_distribution, pair_sums, pair_sums_brute, sector_sums)
from shearcell.analysis.driver import analyse_rundir
from shearcell.deck import render
from shearcell.run import run_deck
from shearcell.scene import Scene

from conftest import scene_dict


def random_points(box, n, rng):
    D = box.dimension
    return rng.uniform(0, 1, (n, D)) @ box.h[:D, :D].T + np.array([box.xlo, box.ylo, box.zlo][:D])


@pytest.mark.parametrize("xy", [0.0, 3.7, -4.9, 13.0, -21.5])   # |xy| > lx/2 is beyond a flip
def test_cell_list_and_tree_equal_brute_force_in_a_tilted_box(xy):
    rng = np.random.default_rng(abs(int(xy * 10)) + 1)
    box = Box(10.0, 8.0, 1.0, xy, dimension=2, xlo=-3.0, ylo=2.0)
    p = random_points(box, 250, rng)
    w = rng.normal(size=len(p))
    edges = np.linspace(0, 3.5, 15)
    s_ref, c_ref = pair_sums_brute(p, w, box, edges)
    s, c = pair_sums(p, w, box, edges)                      # C cell list
    pos, src = corr.padded_images(p, box, edges[-1])
    s_t, c_t = corr._pair_sums_tree(p, w, pos, src, edges)  # scipy k-d tree
    ss, sc = sector_sums(p, w, box, edges, 6)
    assert np.array_equal(c, c_ref) and np.array_equal(c_t, c_ref) and np.array_equal(sc.sum(0), c_ref)
    np.testing.assert_allclose(s, s_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(s_t, s_ref, rtol=0, atol=1e-11)
    np.testing.assert_allclose(ss.sum(0), s_ref, rtol=0, atol=1e-11)


def test_three_dimensional_triclinic_box_brute_force():
    rng = np.random.default_rng(5)
    box = Box(9.0, 8.0, 7.0, 2.0, 1.0, -1.5, dimension=3)
    p = random_points(box, 200, rng)
    w = rng.normal(size=len(p))
    edges = np.linspace(0, 3.0, 7)
    s_ref, c_ref = pair_sums_brute(p, w, box, edges)
    s, c = pair_sums(p, w, box, edges)
    assert np.array_equal(c, c_ref)
    np.testing.assert_allclose(s, s_ref, atol=1e-11)


@pytest.mark.parametrize("dimension", [2, 3])
def test_threaded_kernel_equals_brute_force_and_threads_do_not_change_the_sums(dimension, monkeypatch):
    """The C kernel (each pair once, blocks of cell rows summed in a fixed order) against the
    O(N^2) reference to 1e-12 relative for 1 and 2 threads; the thread count, given or set
    (parallel.THREADS, $SHEARCELL_THREADS), gives the same sums bit for bit, with sectors and
    distances too."""
    if corr._pair_bins is None:
        pytest.skip("no C kernel")
    rng = np.random.default_rng(17 + dimension)
    box = (Box(30.0, 26.0, 1.0, 7.5, dimension=2, xlo=-4.0, ylo=1.0) if dimension == 2 else
           Box(12.0, 11.0, 10.0, 2.5, -1.0, 1.5, dimension=3))
    p = random_points(box, 1500 if dimension == 2 else 900, rng)
    w = rng.normal(size=len(p))
    edges = np.arange(0, 4.75, 0.25)
    s_ref, c_ref = pair_sums_brute(p, w, box, edges)
    runs = {}
    for nt in (1, 2, 3):
        runs[nt] = (*pair_sums(p, w, box, edges, with_r=True, nthreads=nt),
                    *sector_sums(p, w, box, edges, 5, nthreads=nt))
        s, c = runs[nt][:2]
        assert np.array_equal(c, c_ref)
        np.testing.assert_allclose(s, s_ref, rtol=1e-12, atol=1e-12 * np.abs(s_ref).max())
        ss, sc = runs[nt][3:]
        assert np.array_equal(sc.sum(0), c_ref)
        np.testing.assert_allclose(ss.sum(0), s_ref, rtol=1e-12, atol=1e-12 * np.abs(s_ref).max())
    for nt in (2, 3):
        assert all(np.array_equal(a, b) for a, b in zip(runs[nt], runs[1]))
    # the setting: the module's, else the environment's
    monkeypatch.setenv("SHEARCELL_THREADS", "2")
    assert parallel.threads() == 2
    monkeypatch.setattr(parallel, "THREADS", 1)
    assert parallel.threads() == 1
    assert all(np.array_equal(a, b) for a, b in zip(pair_sums(p, w, box, edges, with_r=True), runs[1][:3]))
    monkeypatch.setattr(parallel, "THREADS", None)
    assert all(np.array_equal(a, b) for a, b in zip(pair_sums(p, w, box, edges, with_r=True), runs[1][:3]))


def test_range_past_half_the_box_height_is_refused():
    box = Box(10.0, 8.0, 1.0, 0.0, dimension=2)
    with pytest.raises(ValueError, match="exceeds half the smallest box height"):
        pair_sums(np.zeros((2, 2)), np.ones(2), box, np.linspace(0, 4.5, 4))


def test_agrees_with_freud_correlation_function():
    """freud returns the mean of w_a w_b over ordered pairs a != b in each bin; our sum / count
    is the same estimator. freud works in single precision, so bins whose edges some pair sits
    within 1e-4 of are skipped and the rest compared to 1e-10 (values are float64 products)."""
    freud = pytest.importorskip("freud")
    rng = np.random.default_rng(11)
    lx, ly, xy = 20.0, 16.0, 5.0
    box = Box(lx, ly, 1.0, xy, dimension=2, xlo=-lx / 2, ylo=-ly / 2)
    p = random_points(box, 150, rng)
    w = rng.normal(size=len(p))
    nb, r_max = 20, 6.0
    edges = np.linspace(0, r_max, nb + 1)
    s, c = pair_sums(p, w, box, edges)
    fbox = freud.box.Box(Lx=lx, Ly=ly, xy=xy / ly, is2D=True)
    pts = np.column_stack([p, np.zeros(len(p))]).astype(np.float32)
    # freud's box is centred on the origin, like ours here
    cf = freud.density.CorrelationFunction(bins=nb, r_max=r_max)
    cf.compute(system=(fbox, pts), values=w.astype(np.complex128))
    ours = s / c
    # bins with a pair near an edge are compared loosely (single-precision distances)
    d = []
    for a in range(len(p)):
        dr = box.minimum_image(p - p[a])
        dd = np.hypot(dr[:, 0], dr[:, 1])
        d.append(dd[(dd > 0) & (dd < r_max)])
    d = np.concatenate(d)
    near = np.abs(d[:, None] - edges[None, :]) < 1e-4
    risky = set(np.nonzero(near.any(axis=0))[0]) | {k - 1 for k in np.nonzero(near.any(axis=0))[0]}
    safe = [k for k in range(nb) if k not in risky and c[k] > 0]
    assert len(safe) >= nb - 4
    np.testing.assert_allclose(cf.correlation.real[safe], ours[safe], rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(cf.bin_counts[safe], c[safe])


def test_uncorrelated_forces_give_no_correlation():
    rng = np.random.default_rng(2)
    box = Box(40.0, 40.0, 1.0, 7.0, dimension=2)
    fc = ForceCorrelation(l_max=10, dl=0.5)
    for _ in range(5):
        p = random_points(box, 1500, rng)
        F = np.column_stack([rng.exponential(size=1500), np.zeros(1500)])
        fc.frame(p, F, box)
    c = fc.curves()
    # C ~ 0 with noise ~ 1/sqrt(pairs) in every shell
    assert np.all(np.abs(c["C"][c["pairs"] > 0]) < 5 / np.sqrt(c["pairs"][c["pairs"] > 0]) + 1e-3)
    assert fc.lengths()["xi"] < 2.0 or math.isnan(fc.lengths()["xi"])


def test_exponentially_correlated_field_returns_its_length():
    """A Gaussian field with covariance exp(-r/lam) (positive definite in 2D) on random points."""
    rng = np.random.default_rng(7)
    lam = 1.5
    box = Box(30.0, 30.0, 1.0, 0.0, dimension=2)
    fc = ForceCorrelation(l_max=12, dl=0.25)
    for _ in range(4):
        p = random_points(box, 1400, rng)
        dr = p[:, None, :] - p[None, :, :]
        dr = box.minimum_image(dr.reshape(-1, 2)).reshape(len(p), len(p), 2)
        cov = np.exp(-np.hypot(dr[..., 0], dr[..., 1]) / lam)
        L = np.linalg.cholesky(cov + 1e-9 * np.eye(len(p)))
        field = 5.0 + L @ rng.normal(size=len(p))       # force magnitudes around a mean of 5
        fc.frame(p, np.column_stack([field, np.zeros_like(field)]), box)
    res = fc.lengths()
    assert res["xi_fit"] == pytest.approx(lam, rel=0.2)
    assert res["xi"] == pytest.approx(lam, rel=0.3)


def test_correlation_length_of_a_known_curve_and_first_zero():
    edges = np.linspace(0, 30, 601)
    l = 0.5 * (edges[1:] + edges[:-1])
    r = correlation_length(l, np.exp(-l / 2.0))
    assert r["xi"] == pytest.approx(2.0, rel=1e-3) and r["xi_fit"] == pytest.approx(2.0, rel=1e-6)
    r = correlation_length(l, np.exp(-l / 2.0) - 0.05)      # crosses zero at 2 ln 20
    assert r["first_zero"] == pytest.approx(2 * math.log(20), rel=1e-3)
    assert r["l_upper"] == pytest.approx(r["first_zero"], abs=0.05)
    z = 2 * math.log(20)                                      # xi of the truncated curve, exactly
    num = 4 - 2 * (z + 2) * math.exp(-z / 2) - 0.05 * z ** 2 / 2
    den = 2 - 2 * math.exp(-z / 2) - 0.05 * z
    assert r["xi"] == pytest.approx(num / den, rel=0.02)


def test_anisotropy_fit_recovers_a0_and_theta0():
    theta = (np.arange(12) + 0.5) * np.pi / 12
    xi, a0, t0 = 3.0, 0.21, math.radians(0.75)
    r = fit_anisotropy(theta, xi / (2 * np.pi) * (1 - a0 * np.sin(2 * (theta - t0))))
    assert r["a0"] == pytest.approx(a0, rel=1e-10) and r["theta0"] == pytest.approx(t0, abs=1e-10)
    assert r["xi_scale"] == pytest.approx(xi, rel=1e-10)


def test_force_distribution_peak_detector():
    rng = np.random.default_rng(3)
    exp = force_distribution(rng.exponential(size=200000))
    assert not exp["has_peak"] and exp["tail_decay"] == pytest.approx(1.0, rel=0.05)
    g = rng.gamma(3.0, size=200000)               # mode at 2, mean 3: peak at F/<F> = 2/3
    got = force_distribution(g)
    assert got["has_peak"] and got["peak"] == pytest.approx(2 / 3, abs=0.125)


@pytest.fixture(scope="module")
def correlation_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("corr")
    s = Scene.from_dict(scene_dict(
        N=400, strain={"compression": 10, "preparation": 0.3, "transient": 0.0, "sampling": 0.3},
        output={"timeseries_every": 0.01, "grains_every": 0.03, "contacts_every": 0.03},
        observables=["correlations", "force_distribution"],
        correlation={"l_max": 4.0, "dl": 0.25, "sectors": 6}))
    run_deck(render(s), s, out)
    return out


def test_run_with_correlations_reports_xi_and_curves(correlation_run):
    res = analyse_rundir(correlation_run)
    res.write(correlation_run)
    o = res.summary["observables"]
    assert 0.2 < o["xi"]["value"] < 4 and o["xi"]["se"] > 0
    assert {"a0", "theta0", "xi_fit"} <= set(o)
    assert res.summary["force_distribution"]["has_peak"] in (True, False)
    import pyarrow.parquet as pq
    c = pq.read_table(correlation_run / "correlation.parquet").to_pydict()
    assert len(c["l"]) == 16 and max(c["pairs"]) > 0
    assert len(pq.read_table(correlation_run / "xi_theta.parquet").to_pydict()["theta"]) == 6
    assert (correlation_run / "force_distribution.parquet").exists()


def test_correlation_observable_decides_the_deck():
    base = scene_dict(observables=["rheology"])
    with_xi = scene_dict(observables=["correlations"])
    d0 = render(Scene.from_dict(base)).text
    d1 = render(Scene.from_dict(with_xi)).text
    assert "dump            contacts" in d1 and " fx" not in d1.split("dump            grains")[1].split("\n")[0]
    assert "dump            contacts" in render(Scene.from_dict(scene_dict(observables=["force_distribution"]))).text
    assert "dump            contacts" in d0
    none = render(Scene.from_dict(scene_dict(observables=[]))).text
    assert "dump " not in none


def test_fft_mode_estimates_the_exact_correlation():
    """The grid (FFT) estimate agrees with the exact cell list to within its grid resolution."""
    rng = np.random.default_rng(9)
    lam = 2.0
    box = Box(40.0, 32.0, 1.0, 6.0, dimension=2)
    p = random_points(box, 1600, rng)
    dr = box.minimum_image((p[:, None, :] - p[None, :, :]).reshape(-1, 2)).reshape(len(p), len(p), 2)
    cov = np.exp(-np.hypot(dr[..., 0], dr[..., 1]) / lam)
    field = 3.0 + np.linalg.cholesky(cov + 1e-9 * np.eye(len(p))) @ rng.normal(size=len(p))
    F = np.column_stack([field, np.zeros_like(field)])
    exact = ForceCorrelation(l_max=12, dl=0.5)
    fft = ForceCorrelation(l_max=12, dl=0.5, mode="fft")
    exact.frame(p, F, box)
    fft.frame(p, F, box)
    ce, cf = exact.curves(), fft.curves()
    # grid snapping moves pairs between neighbouring shells, not in or out of range:
    # cumulative pair counts agree within a few per cent beyond the first shells
    far = ce["l"] > 3
    np.testing.assert_allclose(np.cumsum(cf["pairs"])[far], np.cumsum(ce["pairs"])[far], rtol=0.03)
    assert fft.lengths()["xi"] == pytest.approx(exact.lengths()["xi"], rel=0.1)
    with pytest.raises(ValueError, match="exceeds half the smallest box height"):
        corr.pair_sums_fft(p, field, box, np.linspace(0, 20, 5))


def test_three_dimensional_run_is_analysed_end_to_end(tmp_path):
    s = Scene.from_dict(scene_dict(
        dimension=3, N=300, strain={"compression": 8, "preparation": 0.2, "transient": 0.1, "sampling": 0.3},
        output={"timeseries_every": 0.01, "grains_every": 0.03, "contacts_every": 0.03},
        observables=["rheology", "decomposition", "accelerations", "correlations", "force_distribution"],
        correlation={"l_max": 2.5, "sectors": 4}))
    run_deck(render(s), s, tmp_path)
    res = analyse_rundir(tmp_path)
    o = res.summary["observables"]
    assert res.summary["dimension"] == 3
    assert 0.5 < o["phi"]["value"] < 0.7 and 0.1 < o["mu"]["value"] < 0.8
    assert o["I"]["value"] == pytest.approx(0.1, rel=0.05)
    # 3D normalisations: beta f reproduces mu up to the kinetic and mean terms
    closure = o["beta_f"]["value"] + o["closure_mean_term"]["value"] + o["closure_kinetic_term"]["value"]
    assert closure == pytest.approx(o["mu"]["value"], abs=0.01)
    assert math.isfinite(o["xi"]["value"]) and "sigc_zz" in res.table


def test_l_max_past_half_the_box_is_clipped_and_said(correlation_run):
    from shearcell.analysis.driver import analyse
    res = analyse(correlation_run / "grains.bin", correlation_run / "contacts.txt",
                  correlation={"l_max": 100.0, "dl": 0.5, "sectors": 0})
    assert "l_max clipped from 100" in res.summary["assumed"]["l_max"]
    used = res.summary["correlation"]["l_max"]
    assert 1.0 < used < 100 and used % 0.5 == 0
    assert math.isfinite(res.summary["observables"]["xi"]["value"])


def gaussian_field_3d(L, n, cov_fn, frames, rng, mean=5.0):
    """Frames of a Gaussian field with covariance cov_fn(r) (minimum image in a cube of side L)
    sampled at n uniform random points shared by all frames, the field drawn afresh per frame."""
    p = rng.uniform(0, L, (n, 3))
    dr = p[:, None, :] - p[None, :, :]
    dr -= L * np.round(dr / L)
    chol = np.linalg.cholesky(cov_fn(np.sqrt((dr ** 2).sum(-1))) + 1e-9 * np.eye(n))
    out = []
    for _ in range(frames):
        f = mean + chol @ rng.normal(size=n)
        out.append((p, np.column_stack([f, np.zeros(n), np.zeros(n)])))
    return out


def test_xi_does_not_depend_on_l_max_in_3d():
    """C(l) = exp(-l/2) sin(k l)/(k l) (positive definite in 3D) first crosses zero at pi/k = 2.4 d.
    In 3D the near shells hold few pairs (the count grows as l^2): they must enter xi whatever l_max."""
    rng = np.random.default_rng(21)
    L = 20.5
    k = math.pi / 2.4
    frames = gaussian_field_3d(L, 2500, lambda r: np.exp(-r / 2.0) * np.sinc(k * r / math.pi), 4, rng)
    box = Box(L, L, L, 0.0, dimension=3)
    res = {}
    for l_max in (3.0, 5.0, 10.0):
        fc = ForceCorrelation(l_max=l_max, dl=0.25)
        for p, F in frames:
            fc.frame(p, F, box)
        obs, info, curves = corr.correlation_results(fc)
        res[l_max] = (obs, info, fc.curves())
    for l_max in (5.0, 10.0):
        assert res[l_max][0]["xi"]["value"] == pytest.approx(res[3.0][0]["xi"]["value"], rel=1e-12)
        assert res[l_max][0]["xi"]["se"] == pytest.approx(res[3.0][0]["xi"]["se"], rel=1e-9)
        assert res[l_max][1]["first_zero"] == pytest.approx(res[3.0][1]["first_zero"], rel=1e-12)
    info, c = res[10.0][1], res[10.0][2]
    assert info["range_end"] == "first zero" and info["first_zero"] == pytest.approx(2.4, abs=0.3)
    # the trap of a rule relative to other shells: shells used here hold under 5 % of the median
    used = c["pairs"] >= fc.min_pairs
    assert c["pairs"][used].min() < 0.05 * np.median(c["pairs"])


def _shell_expectation(edges, lam, V):
    """Shell means (pairs uniform in r^2 dr) of (c - cbar)/(1 - cbar), c = exp(-r/lam): the
    per-frame mean removal shifts C by cbar = (1/V) int c dV = 8 pi lam^3 / V."""
    G = lambda r: -lam * np.exp(-r / lam) * (r ** 2 + 2 * lam * r + 2 * lam ** 2)   # int r^2 e^(-r/lam)
    a, b = edges[:-1], edges[1:]
    c = (G(b) - G(a)) / ((b ** 3 - a ** 3) / 3)
    cbar = 8 * math.pi * lam ** 3 / V
    return 0.5 * (a + b), (c - cbar) / (1 - cbar)


def test_exponential_field_in_3d_gives_xi_within_its_error():
    """32 independent frames: reblocking has a plateau, and over 16 seeds the spread of xi (0.016)
    matched its mean error (0.020; with fresh points per frame 0.015 and 0.017); the first-order
    expectation below sits about 0.014 under the mean (each frame's variance normalises it)."""
    rng = np.random.default_rng(0)
    L, lam = 8.0, 1.0
    box = Box(L, L, L, 0.0, dimension=3)
    fc = ForceCorrelation(l_max=4.0, dl=0.25)
    for p, F in gaussian_field_3d(L, 1000, lambda r: np.exp(-r / lam), 32, rng):
        fc.frame(p, F, box)
    obs, info, curves = corr.correlation_results(fc)
    l, C = _shell_expectation(fc.edges, lam, L ** 3)
    expected = correlation_length(l, C)
    xi = obs["xi"]
    assert (fc.curves()["pairs"] >= fc.min_pairs).all()      # every shell enters here
    assert 0 < xi["se"] < 0.1 * xi["value"] and xi["plateau"]
    assert abs(xi["value"] - expected["xi"]) < 3 * xi["se"], (xi, expected["xi"])
    # the expected curve's own zero (the mean removal) is where the data's lies
    assert info["first_zero"] == pytest.approx(expected["first_zero"], abs=0.5)


def test_xi_error_does_not_shrink_when_frames_repeat():
    """Each frame written four times holds no more information: reblocking of the per-frame
    pseudo-values sees the correlation and gives the same error, not half of it."""
    rng = np.random.default_rng(8)
    L, lam = 10.0, 1.0
    box = Box(L, L, L, 0.0, dimension=3)
    frames = gaussian_field_3d(L, 1200, lambda r: np.exp(-r / lam), 16, rng)
    once, four = ForceCorrelation(l_max=4.0, dl=0.25), ForceCorrelation(l_max=4.0, dl=0.25)
    for p, F in frames:
        once.frame(p, F, box)
        for _ in range(4):
            four.frame(p, F, box)
    a, b = corr.correlation_results(once)[0]["xi"], corr.correlation_results(four)[0]["xi"]
    assert b["value"] == pytest.approx(a["value"], rel=1e-9)
    assert b["se"] == pytest.approx(a["se"], rel=0.5)          # not a / 2
    assert b["se"] > 0.75 * a["se"]


def test_force_distribution_tail_has_an_error():
    rng = np.random.default_rng(4)
    h = corr.ForceHistogram()
    for _ in range(40):
        h.add(rng.exponential(size=3000))
    r = h.result()
    assert 0 < r["tail_decay_se"] < 0.05
    assert abs(r["tail_decay"] - 1.0) < 3 * r["tail_decay_se"] + 0.02


def _field_2d(L, n, lam, frames, rng):
    box = Box(L, L, 1.0, 0.0, dimension=2)
    out = []
    for _ in range(frames):
        p = random_points(box, n, rng)
        dr = box.minimum_image((p[:, None, :] - p[None, :, :]).reshape(-1, 2)).reshape(n, n, 2)
        cov = np.exp(-np.hypot(dr[..., 0], dr[..., 1]) / lam)
        field = 5.0 + np.linalg.cholesky(cov + 1e-9 * np.eye(n)) @ rng.normal(size=n)
        out.append((p, np.column_stack([field, np.zeros(n)])))
    return box, out


def _xi_of(box, frames, **kw):
    fc = ForceCorrelation(**kw)
    for p, F in frames:
        fc.frame(p, F, box)
    return corr.correlation_results(fc)


def test_xi_does_not_depend_on_dl_or_l_max_where_determined():
    """A 2D field with covariance exp(-r/1.5): xi is determined at every shell width and range,
    and the values agree within their errors (same frames: the differences are far smaller)."""
    rng = np.random.default_rng(31)
    box, frames = _field_2d(28.0, 900, 1.5, 8, rng)
    res = {(dl, l_max): _xi_of(box, frames, l_max=l_max, dl=dl)
           for dl, l_max in [(0.125, 8.0), (0.25, 8.0), (0.5, 8.0), (0.25, 12.0)]}
    ref = res[(0.25, 8.0)][0]["xi"]
    for key, (obs, info, _) in res.items():
        xi = obs["xi"]
        assert xi["status"] == "determined" and info["xi_status"] == "determined", (key, info)
        assert info["shells_used"] >= corr.MIN_SHELLS
        assert 0 < xi["se"] < 0.3 * xi["value"]
        assert abs(xi["value"] - ref["value"]) < math.hypot(xi["se"], ref["se"]), (key, xi, ref)


def test_one_shell_correlation_says_not_determined_whatever_dl():
    """The dilute binary-collision state as measured (config/lois.yaml's reference, 2008 frames):
    one shell clears the 800-pair rule before C's first zero; xi must not be that shell's centre."""
    l = np.arange(8) * 0.25 + 0.125
    pairs = np.array([0, 610, 6458, 8598, 4682, 3154, 6064, 8324])
    C = np.array([np.nan, -0.130, 0.0097, -0.0094, -0.0099, -0.0177, -0.0394, 0.0025])
    r = correlation_length(l, C, pairs=pairs)
    assert not r["determined"] and math.isnan(r["xi"]) and math.isnan(r["xi_fit"])
    # the 610 pairs of the nearest shell are merged into the next (no pair dropped): C there is
    # negative, so there is no positive correlation to integrate
    assert "not positive in the nearest shell" in r["reason"] and r["status"] == "not determined"
    assert r["reason"].startswith("C is not positive") and "0.603" in r["reason"]     # (610 l1 + 6458 l2) / 7068
    r = correlation_length(l, C, pairs=pairs // 20)
    assert not r["determined"] and not r["has_value"] and math.isnan(r["xi"])
    # a field correlated over 0.1 d seen through shells of 0.25 and 0.5 d: not determined either
    rng = np.random.default_rng(5)
    box, frames = _field_2d(25.0, 700, 0.1, 6, rng)
    for dl in (0.25, 0.5):
        obs, info, _ = _xi_of(box, frames, l_max=6.0, dl=dl, sectors=4)
        assert obs["xi"]["status"] == "not determined" and math.isnan(obs["xi"]["value"])
        assert math.isnan(obs["a0"]["value"]) and info["xi_status"].startswith("not determined")


def test_shells_positive_by_noise_are_not_resolved_and_a_signal_is():
    """Per-frame shell sums built by hand: four shells whose C is 0.01 +- 0.1 a frame (noise, as
    the dilute reference gave at dl = 0.05: four shells within 1 se of zero) before C turns
    negative pass the shell rules but are not resolved from zero; C = 0.3 with the same noise is."""
    rng = np.random.default_rng(3)
    out = {}
    for mean in (0.01, 0.3):
        fc = ForceCorrelation(l_max=2.0, dl=0.1)
        for _ in range(40):
            cnt = np.zeros(20)
            cnt[5:] = 100.0                                   # shells from l = 0.5 on
            C = np.zeros(20)
            C[5:9] = mean + rng.normal(0, 0.1, 4)
            C[9:] = -0.2
            fc.frames.append({"s": C * cnt, "cnt": cnt, "V": 900.0})
        out[mean] = corr.correlation_results(fc)
    obs, info, _ = out[0.01]
    assert obs["xi"]["status"] == "not determined" and "not resolved from zero" in info["xi_status"]
    assert info["shells_used"] >= corr.MIN_SHELLS
    obs, info, _ = out[0.3]
    assert obs["xi"]["status"] == "determined", info
    assert obs["xi"]["value"] == pytest.approx(0.7, abs=0.05)     # centroid of four equal shells
