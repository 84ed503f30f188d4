"""Error bars: reblocking on series with known autocorrelation, steady-state detection, drift."""
import math

import numpy as np
import pytest

from shearcell.analysis.stats import (block_bootstrap, block_mean, block_plan, blocking, drift, integrated_time,
                                      transient_end)
from shearcell.analysis.summary import Context, error_vs_time


def ar1(n, phi, rng, sigma=1.0):
    e = rng.normal(scale=sigma, size=n)
    x = np.empty(n)
    x[0] = e[0] / math.sqrt(1 - phi ** 2)
    for i in range(1, n):
        x[i] = phi * x[i - 1] + e[i]
    return x


def test_white_noise_gives_the_naive_error():
    rng = np.random.default_rng(0)
    x = rng.normal(size=20000)
    b = blocking(x)
    naive = x.std(ddof=1) / math.sqrt(len(x))
    assert b.se == pytest.approx(naive, rel=0.15)
    assert b.n_eff == pytest.approx(len(x), rel=0.3)


@pytest.mark.parametrize("phi", [0.5, 0.9, 0.97])
def test_ar1_recovers_the_known_standard_error(phi):
    """For AR(1) with unit innovations the variance of the mean of n samples is
    (1/n) * sigma_x^2 * (1 + phi)/(1 - phi), sigma_x^2 = 1/(1 - phi^2)."""
    rng = np.random.default_rng(int(phi * 100))
    n = 2 ** 16
    true = math.sqrt((1 / (1 - phi ** 2)) * (1 + phi) / (1 - phi) / n)
    ests = [blocking(ar1(n, phi, rng)).se for _ in range(4)]
    # each estimate carries about sqrt(2/(n_blocks-1)) relative uncertainty; the average of four must
    # sit within 25 % of the truth (the naive error is off by sqrt((1+phi)/(1-phi)) = 1.7 to 8)
    assert np.mean(ests) == pytest.approx(true, rel=0.25)
    naive = math.sqrt(1 / (1 - phi ** 2) / n)
    assert np.mean(ests) > 1.5 * naive


def test_block_mean_uses_the_plateau():
    rng = np.random.default_rng(3)
    x = ar1(2 ** 14, 0.9, rng)
    m, se, nb = block_mean(x)
    assert nb < len(x) / 8 and se == blocking(x).se


def test_transient_end_finds_a_change_point():
    rng = np.random.default_rng(4)
    x = np.concatenate([np.linspace(5, 1, 300) + rng.normal(scale=0.1, size=300),
                        1 + rng.normal(scale=0.1, size=1700)])
    d = transient_end(x)
    assert 250 <= d <= 360


def test_drift_is_flagged_and_a_steady_series_is_not():
    rng = np.random.default_rng(5)
    t = np.linspace(0, 10, 2000)
    steady = 1 + 0.05 * ar1(2000, 0.8, rng)
    drifting = steady + 0.02 * t
    assert not drift(t, steady).drifting
    d = drift(t, drifting)
    assert d.drifting and d.change == pytest.approx(0.2, rel=0.2)


def test_block_bootstrap_matches_the_blocked_error_of_a_mean():
    rng = np.random.default_rng(6)
    x = ar1(8192, 0.8, rng)
    se_boot = block_bootstrap(len(x), lambda idx: x[idx].mean(), n_blocks=32, samples=400)
    assert se_boot == pytest.approx(blocking(x).se, rel=0.35)


def test_integrated_time_of_ar1():
    """tau_int of AR(1) = (1 + phi) / (2 (1 - phi)) samples."""
    rng = np.random.default_rng(11)
    for phi in (0.0, 0.8, 0.95):
        it = integrated_time(ar1(2 ** 15, phi, rng))
        true = (1 + phi) / (2 * (1 - phi))
        assert it.converged
        assert abs(it.tau - true) < 3 * it.tau_se + 0.02, (phi, it.tau, true, it.tau_se)


def test_block_plan_says_when_the_error_is_a_lower_bound():
    rng = np.random.default_rng(12)
    long_white = block_plan(rng.normal(size=4096))
    assert long_white.plateau and long_white.note == ""
    short_correlated = block_plan(ar1(40, 0.97, rng))      # correlation time ~ the whole series
    assert not short_correlated.plateau
    assert short_correlated.note.startswith(f"lower bound: no plateau in {short_correlated.n_blocks} blocks")


@pytest.mark.parametrize("phi", [0.5, 0.9])
def test_predicted_error_against_run_length_matches_measured_prefixes(phi):
    """For AR(1) of known tau the prediction sigma(T) = sqrt(2 tau var / n_T) from the whole
    window matches the measured prefixes within their errors, and the exact answer within its band."""
    rng = np.random.default_rng(int(100 * phi))
    n = 4096
    x = ar1(n, phi, rng)
    table = {"step": np.arange(n), "P_yy": x, "strain": 0.01 * np.arange(n)}
    curves, pred = error_vs_time(table, Context(D=2, d=1.0, rho=None, shear_rate=None), names=("P_yy",))
    k = curves["frames"]
    assert len(k) >= 8 and k[-1] == n
    assert np.all(np.diff(np.log(k)) > 0)                                    # log-spaced, increasing
    se, nb = curves["P_yy_se"], curves["P_yy_n_blocks"]
    p, band = curves["P_yy_se_predicted"], curves["P_yy_se_predicted_err"]
    assert np.all(np.isfinite(se)) and np.all(nb >= 4)
    assert np.allclose(curves["P_yy_se_err"], se / np.sqrt(2 * (nb - 1)))
    # a standard error from nb blocks scatters by SE / sqrt(2 (nb - 1)) about the true one
    z = np.abs(se - p) / np.hypot(p / np.sqrt(2 * (nb - 1)), band)
    assert np.all(z < 3), z
    exact = np.sqrt((1 / (1 - phi ** 2)) * (1 + phi) / (1 - phi) / k)
    assert np.all(np.abs(p - exact) < 3 * band + 1e-12)
    assert pred["P_yy"]["strain_per_frame"] == pytest.approx(0.01)
