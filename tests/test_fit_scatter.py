"""Fits that own their scatter: chi^2/dof reported; above 1 + sqrt(2/dof) the model "does not
describe the data within their errors" and the parameter errors (and the ratios built from
them) are scaled by sqrt(chi^2/dof). Synthetic data with a known scatter."""
import math

import numpy as np
import pytest

from shearcell.analysis import fits
from shearcell.analysis.fits import NOT_DESCRIBED, compare_published, fit_law, phi_law, scatter
from shearcell.analysis.lois import stz_fit, stz_law


def _weighted_line(x, y, se):
    """Independent weighted least squares for phi_0 - b x: (params, unscaled errors, chi^2/dof)."""
    X = np.column_stack([np.ones_like(x), -x])
    W = 1 / se ** 2
    cov = np.linalg.inv(X.T @ (W[:, None] * X))
    p = cov @ (X.T @ (W * y))
    chi2 = float((W * (y - X @ p) ** 2).sum() / (len(x) - 2))
    return p, np.sqrt(np.diag(cov)), chi2


def test_the_rule_and_its_spread():
    assert scatter(1.0 + 0.99 * math.sqrt(2 / 8), 8)["errors_scaled"] is False
    s = scatter(1.0 + 1.01 * math.sqrt(2 / 8), 8)
    assert s["errors_scaled"] and s["birge_ratio"] == pytest.approx(math.sqrt(1.0 + 1.01 * 0.5))
    assert s["scatter"].startswith(NOT_DESCRIBED) and "Birge" in s["scatter"]
    assert scatter(0.2, 8)["birge_ratio"] == 1.0            # never shrinks an error
    assert scatter(5.0, 0)["errors_scaled"] is False


def test_errors_scaled_by_the_birge_ratio_when_the_points_scatter_three_times_their_errors():
    rng = np.random.default_rng(1)
    x = np.linspace(0.01, 0.3, 12)
    se = np.full_like(x, 0.002)
    y = phi_law(x, 0.81, 0.29) + rng.normal(0, 3 * se)       # true scatter: 3 x the stated errors
    res = fit_law(x, y, se, phi_law, ("phi_0", "phi_slope"), (0.8, 0.3))
    p, e, chi2 = _weighted_line(x, y, se)
    assert res["chi2_per_dof"] == pytest.approx(chi2, rel=1e-8) and res["dof"] == 10
    assert res["chi2_per_dof"] > 1 + math.sqrt(2 / 10) and res["errors_scaled"]
    assert NOT_DESCRIBED in res["scatter"]
    for k, v, err in zip(("phi_0", "phi_slope"), p, e):
        assert res["params"][k]["value"] == pytest.approx(v, rel=1e-7)
        assert res["params"][k]["se"] == pytest.approx(err * math.sqrt(chi2), rel=1e-6)
    # every ratio built from the errors carries the scaling
    row = next(r for r in compare_published({"phi(I)": res}) if r["constant"] == "phi_0")
    assert row["ratio_se"] == pytest.approx(res["params"]["phi_0"]["se"] / fits.PUBLISHED["phi_0"])
    assert row["chi2_per_dof"] == res["chi2_per_dof"] and NOT_DESCRIBED in row["scatter"]


@pytest.mark.parametrize("factor", [1.0, 3.0])
def test_scaled_errors_cover_the_truth_as_often_as_a_standard_error_should(factor):
    """Over 300 synthetic sweeps, the true phi_0 lies within one reported error of the fit in
    about 68 % of them, whether the stated errors are right (factor 1: errors rarely scaled) or
    three times too small (factor 3: without the scaling, about 26 %)."""
    rng = np.random.default_rng(int(factor * 10))
    x = np.linspace(0.01, 0.3, 10)
    se = np.full_like(x, 0.002)
    hit, scaled = 0, 0
    for _ in range(300):
        y = phi_law(x, 0.81, 0.29) + rng.normal(0, factor * se)
        res = fit_law(x, y, se, phi_law, ("phi_0", "phi_slope"), (0.8, 0.3))
        hit += abs(res["params"]["phi_0"]["value"] - 0.81) < res["params"]["phi_0"]["se"]
        scaled += res["errors_scaled"]
    assert 0.60 < hit / 300 < 0.78, hit
    if factor == 1.0:
        assert scaled / 300 < 0.3          # P(chi^2/dof > 1 + sqrt(2/dof)) is about 0.15 at dof 8
    else:
        assert scaled / 300 > 0.95


def test_f0_and_stz_report_chi2_and_scale_their_errors():
    rng = np.random.default_rng(4)
    A = np.linspace(0.2, 3.0, 9)
    f_se = np.full_like(A, 0.01)
    rows = [{"run": f"r{i}", "f": 1.1 + a + rng.normal(0, 0.1), "f_se": 0.01, "A": a, "A_se": 0.0, "steady": True}
            for i, a in enumerate(A)]
    f0 = fits.f0_fit(rows)
    assert f0["chi2_per_dof"] > 20 and f0["errors_scaled"] and NOT_DESCRIBED in f0["scatter"]
    X = np.column_stack([np.ones_like(A), A])
    y = np.array([r["f"] for r in rows])
    cov = np.linalg.inv(X.T @ X / 0.01 ** 2)
    assert f0["params"]["f_0"]["se"] == pytest.approx(math.sqrt(cov[0, 0] * f0["chi2_per_dof"]), rel=1e-6)
    assert f0["params"]["f_0"]["se"] > 0.05                  # what the points allow, not 0.01/3
    # the table's columns carry the scaled error and the statement (one f_0 for table and report)
    col = fits.f0_columns(rows)[0]
    assert col["f0_se"] == f0["params"]["f_0"]["se"] and NOT_DESCRIBED in col["f0_scatter"]
    rec = fits.f0_record(col)
    assert rec["errors_scaled"] and rec["chi2_per_dof"] == f0["chi2_per_dof"]
    # STZ: points scattered 5 % about the law with 1 % errors stated
    mu = np.linspace(0.25, 0.6, 10)
    yt = stz_law(mu, 0.5, 6.0, 20.0)
    ys = yt * (1 + rng.normal(0, 0.05, len(mu)))
    fit = stz_fit(mu, ys, 0.01 * np.abs(yt))
    assert fit["chi2_per_dof"] > 1 + math.sqrt(2 / fit["dof"]) and fit["errors_scaled"], fit
    assert NOT_DESCRIBED in fit["scatter"]
    good = stz_fit(mu, yt * (1 + rng.normal(0, 0.01, len(mu))), 0.01 * np.abs(yt))
    assert good["chi2_per_dof"] < 1 + 3 * math.sqrt(2 / good["dof"])
