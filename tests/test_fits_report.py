"""Sweep fits recover known laws; the report builds from a small real sweep with every figure
and table; plan predicts steps exactly and CPU time from the cost model."""
import json
import math
import os
import subprocess

import numpy as np
import pytest
import yaml

from shearcell.analysis.fits import (LAWS, PUBLISHED_LAWS, compare_published, f0_columns, f0_fit, fit_law,
                                     mu_law, pointwise_published, sweep_fits)
from shearcell.analysis.summary import product
from shearcell.deck import deck_parameters
from shearcell.plan import plan_scene, shear_cost
from shearcell.report import FIGURES
from shearcell.scene import Scene

from conftest import REPO, scene_dict


def synthetic_rows(rng, noise=0.01):
    I = np.array([0.001, 0.003, 0.01, 0.03, 0.1, 0.3, 0.6])
    truth = {"mu": mu_law(I, 0.26, 0.88, 0.29), "phi": 0.81 - 0.29 * I, "Z": 4.0 - 3.7 * I ** 0.21,
             "C": 0.46 - 0.25 * np.exp(-I / 0.29), "A": 11 * I}
    truth["f"] = 1.1 + truth["A"]
    rows = []
    for k in range(len(I)):
        row = {"run": f"r{k}", "I": I[k], "steady": True, "alpha_l": 0.36, "alpha_l_se": 0.002,
               "beta": truth["mu"][k] / truth["f"][k], "beta_se": 0.001}
        for key, v in truth.items():
            se = noise * max(abs(v[k]), 0.05)
            row[key] = v[k] + rng.normal(scale=se)
            row[key + "_se"] = se
        rows.append(row)
    return rows


def test_fits_recover_the_published_laws_inside_their_intervals():
    rng = np.random.default_rng(0)
    fits = sweep_fits(synthetic_rows(rng))
    expected = {"mu(I)": {"mu_0": 0.26, "mu_2": 0.88, "I_0": 0.29}, "phi(I)": {"phi_0": 0.81, "phi_slope": 0.29},
                "Z(I)": {"Z_0": 4.0, "Z_a": 3.7, "Z_b": 0.21}, "C(I)": {"C_inf": 0.46, "C_c": 0.25, "I_c": 0.29},
                "A(I)": {"A_slope": 11.0}, "f(A)": {"f_0": 1.1, "f_slope": 1.0}}
    for law, params in expected.items():
        assert fits[law]["ok"], (law, fits[law])
        for k, true in params.items():
            lo, hi = fits[law]["params"][k]["ci95"]
            # a 95 % interval: allow 3 sigma so that the test fails for a wrong fit, not for bad luck
            se = fits[law]["params"][k]["se"]
            assert abs(fits[law]["params"][k]["value"] - true) < 3 * se + 1e-12, (law, k, lo, hi)
    assert fits["closure"]["max_relative_difference"] < 0.1
    table = compare_published(fits)
    assert {r["constant"] for r in table} >= {"mu_0", "mu_2", "I_0", "f_0", "alpha_l"}


def test_unsteady_runs_are_left_out_of_fits():
    rng = np.random.default_rng(1)
    rows = synthetic_rows(rng)
    rows[3]["mu"] = 5.0                       # a blown value in an unsteady run
    rows[3]["steady"] = False
    fits = sweep_fits(rows)
    assert fits["mu(I)"]["n"] == len(rows) - 1
    assert abs(fits["mu(I)"]["params"]["mu_0"]["value"] - 0.26) < 0.02


def test_laws_are_fitted_over_one_geometry_and_engine():
    """Walls cores and a second engine's copy of the same scene stay out of the sweep's laws (and
    out of f_0): a blown walls value would move mu(I) if they were pooled."""
    rng = np.random.default_rng(2)
    lees = synthetic_rows(rng)
    walls = []
    for r in synthetic_rows(rng)[:4]:
        for engine in ("lammps", "liggghts"):
            walls.append({**r, "run": f"w-{engine}-{r['run']}", "geometry": "walls", "engine": engine,
                          "mu": 5.0, "f": 50.0})
    fits = sweep_fits(lees + walls)
    assert fits["mu(I)"]["n"] == len(lees)
    assert abs(fits["mu(I)"]["params"]["mu_0"]["value"] - 0.26) < 0.02
    assert fits["mu(I)"]["family"] == "geometry lees-edwards, engine lammps"
    assert sorted(fits["mu(I)"]["runs_left_out"]) == sorted(w["run"] for w in walls)
    assert abs(f0_fit(lees + walls)["params"]["f_0"]["value"] - 1.1) < 0.1
    # a sweep of walls runs only: the family with the most runs
    only = walls + [{**walls[0], "run": "extra", "engine": "liggghts"}]
    assert sweep_fits(only)["mu(I)"]["family"] == "geometry walls, engine liggghts"


def test_a_fit_with_too_few_runs_says_so():
    res = fit_law([0.1, 0.2], [0.3, 0.4], [0.01, 0.01], mu_law, ("mu_0", "mu_2", "I_0"), (0.2, 0.8, 0.3))
    assert not res["ok"] and "2 usable runs for 3 parameters" in res["reason"]


def test_a_fit_with_a_parameter_at_its_bound_is_not_determined():
    """Z rising to 12.5 at I -> 0 puts Z_0 on its bound of 12: not determined, and no ratio."""
    rng = np.random.default_rng(2)
    I = np.array([0.001, 0.003, 0.01, 0.03, 0.1, 0.3])
    Z = 12.5 - 0.5 * I ** 0.3 + rng.normal(scale=0.01, size=len(I))
    _, _, fn, names, p0, bounds = LAWS["Z(I)"]
    res = fit_law(I, Z, np.full(len(I), 0.01), fn, names, p0, bounds)
    assert not res["ok"] and res["status"] == "not determined"
    assert "Z_0 = 12 is at its upper bound 12" in res["reason"]
    rows = compare_published({"Z(I)": res})
    assert all(r["status"].startswith("not determined") and math.isnan(r["ratio"]) for r in rows)


def test_degenerate_parameters_are_not_determined():
    """mu(I) sampled only far below I_0: mu_2 and I_0 are fixed only as a combination."""
    I = np.array([1e-4, 2e-4, 4e-4, 8e-4, 1.6e-3])
    y = mu_law(I, 0.26, 0.88, 0.29)
    res = fit_law(I, y, np.full(len(I), 1e-3), mu_law, ("mu_0", "mu_2", "I_0"), (0.26, 0.8, 0.3))
    assert not res["ok"] and ("correlated" in res["reason"] or "wider than" in res["reason"])


def test_alpha_l_is_compared_with_its_expected_value_and_the_caveat():
    rows = compare_published(sweep_fits(synthetic_rows(np.random.default_rng(5))))
    a = next(r for r in rows if r["constant"] == "alpha_l")
    assert a["expected"] == 0.36 and "contradicts" in a["note"]
    assert a["ratio_to_expected"] == pytest.approx(1.0, abs=0.02) and a["ratio"] == pytest.approx(0.5, abs=0.01)


def test_pointwise_ratios_to_the_published_laws():
    """Runs lying on the published laws give ratios of 1; errors follow from y's and I's."""
    I = np.array([0.01, 0.1, 0.3])
    rows = [{"run": f"r{k}", "I": I[k], "I_se": 0.0, "steady": True,
             **{q: float(PUBLISHED_LAWS[q](I[k])) for q in ("mu", "phi", "Z", "C", "A")},
             **{q + "_se": 0.01 for q in ("mu", "phi", "Z", "C", "A")}} for k in range(3)]
    out = pointwise_published(rows)
    assert len(out) == 15
    for r in out:
        assert r["ratio"] == pytest.approx(1.0, rel=1e-12)
        assert r["ratio_se"] == pytest.approx(0.01 / r["published_at_I"], rel=1e-9)
    rows[0]["I_se"] = 0.001                 # an uncertain I widens the ratio's error
    assert pointwise_published(rows)[0]["ratio_se"] > out[0]["ratio_se"]


def test_one_f0_and_mu_s_with_the_beta_f0_covariance():
    rng = np.random.default_rng(7)
    rows = synthetic_rows(rng)
    fit = f0_fit(rows)
    cols = f0_columns(rows)
    assert {c["f0"] for c in cols} == {fit["params"]["f_0"]["value"]}
    for r, c in zip(rows, cols):
        r.update(c)
    assert sweep_fits(rows)["f(A)"]["params"]["f_0"]["value"] == fit["params"]["f_0"]["value"]   # read, not refit
    # a run in the fit whose beta and f are correlated: the covariance enters mu^s's error
    rows2 = [dict(r, cov_beta_f=0.0) for r in rows]
    rows3 = [dict(r, cov_beta_f=0.9 * r["beta_se"] * r["f_se"]) for r in rows]
    e2, e3 = f0_columns(rows2)[0]["mu_s_se"], f0_columns(rows3)[0]["mu_s_se"]
    assert e3 != e2 and f0_columns(rows3)[0]["cov_beta_f0"] > 0


def test_product_error_uses_the_covariance():
    a = {"value": 2.0, "se": 0.1}
    assert product(a, a, 0.01)["se"] == pytest.approx(2 * 2.0 * 0.1)          # d(a^2) = 2 a da
    assert product(a, a, 0.0)["se"] == pytest.approx(math.sqrt(2) * 2.0 * 0.1)
    # fully anticorrelated factors: |b se_a - a se_b|
    assert product(a, {"value": 0.5, "se": 0.05}, -0.1 * 0.05)["se"] == pytest.approx(abs(0.5 * 0.1 - 2.0 * 0.05))


def test_plan_counts_the_decks_steps():
    s = Scene.from_dict(scene_dict(N=800))
    p = plan_scene(s)
    d = deck_parameters(s)
    assert p.steps == d["steps_compress"] + d["steps_prep"] + d["steps_transient"] + d["steps_sample"]
    assert p.cpu_seconds == pytest.approx(p.steps * 800 * p.us_per_atom_step * 1e-6)
    # faster shear means more neighbour rebuilds per sheared step
    fast = Scene.from_dict(scene_dict(N=800, loading={"protocol": "pressure", "I": 0.5}))
    assert shear_cost(fast) > shear_cost(s)
    assert shear_cost(Scene.from_dict(scene_dict(N=800, dimension=3))) > shear_cost(s)


def test_plan_command_on_the_paper_config():
    r = subprocess.run(["shearcell", "plan", str(REPO / "config" / "paper.yaml")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "paper-I0.001" in r.stdout and "paper-el" in r.stdout and "CPU hours" in r.stdout


SWEEP = {
    "results": "out",
    "reference": "small-el",
    "defaults": {
        "dimension": 2, "N": 200, "seed": 3,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure"},
        "strain": {"compression": 8, "preparation": 1.0, "transient": 0.2, "sampling": 1.0},
        "output": {"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        "observables": ["rheology", "structure", "decomposition", "accelerations", "correlations", "force_distribution"],
        # shells finer than the first-neighbour peak of C_g (about 0.8-1.3 d): at 0.25 d it spans
        # two shells and xi_g (so xi_el) is not determined
        "correlation": {"l_max": 3.0, "dl": 0.05, "sectors": 4},
    },
    "sweeps": [{"name": "small", "product": {"loading.I": [0.05, 0.1, 0.2, 0.4]}}],
    # a nearly elastic reference at a dense I: a dilute one needs far more grains or frames than a
    # test affords to reach the pair count a shell needs to enter xi (its C(l) is then noise, and
    # xi not determined: every xi/xi_el would be "not determined")
    "scenes": [{"name": "small-el", "contact": {"e": 0.99}, "loading": {"protocol": "pressure", "I": 0.05}}],
}


@pytest.fixture(scope="module")
def small_sweep(tmp_path_factory):
    d = tmp_path_factory.mktemp("sweep")
    (d / "sweep.yaml").write_text(yaml.safe_dump(SWEEP))
    env = dict(os.environ, XDG_CACHE_HOME=str(d / "cache"))
    r = subprocess.run(["timeout", "-s", "INT", "900", "snakemake", "--snakefile", str(REPO / "Snakefile"),
                        "--directory", str(d), "--configfile", str(d / "sweep.yaml"), "--cores", "2"],
                       capture_output=True, text=True, env=env)
    assert r.returncode == 0, r.stderr[-4000:]
    return d


def test_report_contains_every_figure_and_table(small_sweep):
    rep = small_sweep / "out" / "report"
    page = (rep / "index.html").read_text()
    for name in FIGURES:
        assert (rep / f"{name}.png").stat().st_size > 5000, name
        assert (rep / f"{name}.svg").read_text().lstrip().startswith("<?xml"), name
        assert f'<figure id="{name}"><img alt="{name}" src="data:image/png;base64,' in page, name
    # self-contained: nothing fetched (the one script is inline, a few lines that sort tables)
    assert "src=\"http" not in page and "<script src" not in page and "<link" not in page
    for table in ("published", "sweep", "provenance", "run_length_for_target", "error_vs_cost"):
        assert (rep / f"{table}.csv").stat().st_size > 50, table
    import csv
    prov = list(csv.DictReader(open(rep / "provenance.csv")))
    assert {p["run"] for p in prov} == {"small-I0.05", "small-I0.1", "small-I0.2", "small-I0.4", "small-el"}
    assert all(p["engine_version"] == "LAMMPS (22 Jul 2025 - Update 4)" and len(p["deck_sha256"]) == 64 for p in prov)
    pub = list(csv.DictReader(open(rep / "published.csv")))
    assert {"phi_0", "alpha_l", "A_slope"} <= {p["constant"] for p in pub}
    for p in pub:
        assert float(p["ci95_low"]) <= float(p["value"]) <= float(p["ci95_high"])
        if p["status"] == "determined":
            assert float(p["ratio"]) == pytest.approx(float(p["value"]) / float(p["published"]))
        else:                     # a fit that is not determined gives no ratio
            assert p["ratio"] == "" and p["status"].startswith("not determined: ")
    fits = json.loads((rep / "fits.json").read_text())
    # a law that a tiny noisy sweep cannot fit says why, it is not silently absent or "ok"
    assert all((f["ok"] and f["status"] == "determined") or (not f["ok"] and f["reason"]) for f in fits.values())
    assert (rep / "pointwise.csv").stat().st_size > 50
    for h in ("Fitted constants against the published ones", "Error against run time", "Provenance"):
        assert h in page


def test_sweep_table_has_errors_steadiness_and_xi_ratio(small_sweep):
    import csv
    rows = {r["run"]: r for r in csv.DictReader(open(small_sweep / "out" / "summary.csv"))}
    assert float(rows["small-el"]["xi_over_xi_el"]) == 1.0
    assert math.isfinite(float(rows["small-I0.1"]["xi_over_xi_el"]))
    for r in rows.values():
        assert r["steady_verdict"] in ("steady",) or r["steady_verdict"].startswith("no steady state")
        assert float(r["mu_se"]) > 0
    s = json.loads((small_sweep / "out" / "runs" / "small-I0.1" / "summary.json").read_text())
    assert s["steady_state"]["window_start_strain"] >= 0.5 - 1e-9
    ev = s["observables"]
    assert {"xi", "a0", "mu_i", "cov_beta_A"} <= set(ev)
    assert "f0" not in ev and "mu_s" not in ev          # sweep quantities: in the table only
    assert all("plateau" in ev[k] for k in ("mu", "C", "beta", "xi", "PF_tail_decay"))
    assert {"mu_s", "mu_s_se", "f0", "f0_se", "f0_status"} <= set(rows["small-I0.1"])


def test_one_f0_in_the_table_the_fits_and_the_figures(small_sweep):
    import csv
    out = small_sweep / "out"
    table = {r["run"]: r for r in csv.DictReader(open(out / "summary.csv"))}
    f0 = {r["f0"] for r in table.values()}
    assert len(f0) == 1
    f0 = float(f0.pop())
    fits = json.loads((out / "report" / "fits.json").read_text())
    assert fits["f(A)"]["status"] == next(iter(table.values()))["f0_status"]
    if fits["f(A)"].get("params"):
        assert fits["f(A)"]["params"]["f_0"]["value"] == f0
    for fig in ("fig1a_mu_of_I", "fig2a_f_of_A", "fig3a_beta_of_I"):
        data = list(csv.DictReader(open(out / "report" / f"{fig}.csv")))
        assert {float(r["f0"]) for r in data} == {f0}, fig
    for r in table.values():       # mu^s = beta f_0 with that f_0
        assert float(r["mu_s"]) == pytest.approx(float(r["beta"]) * f0, rel=1e-12)


def test_report_reads_its_numbers_from_the_gathered_table(small_sweep, tmp_path):
    """An f_0 changed in the table (and nowhere else) is the f_0 of fits.json and of the figures."""
    import csv
    from shearcell.report import build_report
    out = small_sweep / "out"
    rows = list(csv.DictReader(open(out / "summary.csv")))
    for r in rows:
        r["f0"], r["f0_status"] = "1.234", "determined"
    table = tmp_path / "summary.csv"               # no Parquet beside it: the CSV is read
    with open(table, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    rep = tmp_path / "report"
    build_report(sorted((out / "runs").iterdir()), rep, table=table)
    assert json.loads((rep / "fits.json").read_text())["f(A)"]["params"]["f_0"]["value"] == 1.234
    assert {r["f0"] for r in csv.DictReader(open(rep / "fig2a_f_of_A.csv"))} == {"1.234"}


def test_report_shows_xi_over_xi_el_and_errors_against_run_time(small_sweep):
    import csv
    rep = small_sweep / "out" / "report"
    page = (rep / "index.html").read_text()
    assert "xi/xi_el against the reference run small-el" in page
    xi = {r["run"]: r for r in csv.DictReader(open(rep / "correlation_length.csv"))}
    assert float(xi["small-el"]["xi_over_xi_el"]) == 1.0
    ev = list(csv.DictReader(open(rep / "error_vs_cost.csv")))
    runs = {r["run"] for r in ev}
    for run in runs:
        mine = [r for r in ev if r["run"] == run]
        assert len(mine) >= 8 and float(mine[-1]["fraction"]) == 1.0
        assert all(float(r["mu_se_predicted"]) > 0 for r in mine)
        # a prefix holding two blocks of the whole window's block length has an error and its error
        for r in mine:
            assert (r["mu_se_err"] != "") == (float(r["mu_n_blocks"]) >= 2)
        assert mine[-1]["mu_se_err"] != ""
    need = list(csv.DictReader(open(rep / "run_length_for_target.csv")))
    assert all(float(r["cpu_seconds_compression"]) > 0 for r in need)
    prov = {r["run"]: r for r in csv.DictReader(open(rep / "provenance.csv"))}
    for r in prov.values():   # the compression is reported apart from the shear stage
        assert 0 < float(r["cpu_seconds_compression"]) < float(r["run_cpu_seconds"])


# ---------------------------------------------------------------- the report in a real browser

#: what the page reports to the test, evaluated in the page
PAGE_FACTS = """(() => {
  const summary = [];
  for (let el = document.getElementById('summary').nextElementSibling; el && el.tagName !== 'H2';
       el = el.nextElementSibling) summary.push(el.textContent);
  return {scrollWidth: document.documentElement.scrollWidth,
          images: [...document.images].map(i => [i.alt, i.complete, i.naturalWidth]),
          summary: summary.join(' '),
          toc: [...document.querySelectorAll('nav a')].map(a => a.getAttribute('href')),
          ids: [...document.querySelectorAll('[id]')].map(e => e.id)};
})()"""

#: click the first header of the first sortable table twice; the first column's cells after each
SORT_TWICE = """(() => {
  const t = document.querySelector('table.sortable'), th = t.querySelector('th');
  const col = () => [...t.tBodies[0].rows].map(r => r.cells[0].textContent);
  th.click(); const up = col(); th.click(); return [up, col()];
})()"""


@pytest.fixture(scope="module")
def browser():
    from browser import Browser
    with Browser(width=1400, height=900) as b:
        yield b


def test_the_browser_check_sees_what_it_must(browser, tmp_path):
    """On a hand-built page with a console error, a broken image and a wide block, the checks fire."""
    page = tmp_path / "bad.html"
    page.write_text('<!doctype html><html><body><div style="width:2000px">wide</div>'
                    '<img alt="x" src="absent.png"><script>console.error("boom")</script></body></html>')
    browser.open(page)
    facts = browser.evaluate("({w: document.documentElement.scrollWidth, n: document.images[0].naturalWidth})")
    errors = browser.errors()
    assert facts["w"] > 1400 and facts["n"] == 0
    assert any("boom" in e for e in errors) and any("absent.png" in e for e in errors)


def test_report_renders_in_a_browser_at_1400_px(small_sweep, browser):
    """The demo's report in headless Chromium: no console error, no horizontal scroll at 1400 px,
    every image loads, the summary names every run, the contents link every section, long tables
    sort; a full-page screenshot is kept as an artefact."""
    import csv
    rep = small_sweep / "out" / "report"
    browser.open(rep / "index.html")
    facts = browser.evaluate(PAGE_FACTS)
    sorted_twice = browser.evaluate(SORT_TWICE)
    opened = browser.evaluate("document.querySelectorAll('details').forEach(d => d.open = true), "
                              "[document.querySelectorAll('details').length, document.documentElement.scrollWidth]")
    browser.evaluate("1")                     # let late console messages arrive
    shot = browser.screenshot(REPO / "tests" / "artifacts" / "report-1400px.png")
    print(f"screenshot of the report at 1400 px: {shot}")
    assert browser.errors() == []
    assert facts["scrollWidth"] <= 1400
    assert opened[0] >= 3 and opened[1] <= 1400          # the long tables scroll in their own boxes
    assert len(facts["images"]) >= len(FIGURES)
    assert all(complete and width > 0 for _, complete, width in facts["images"]), facts["images"]
    runs = {r["run"] for r in csv.DictReader(open(small_sweep / "out" / "summary.csv"))}
    assert len(runs) == 5 and all(run in facts["summary"] for run in runs)
    assert "Needs attention" in facts["summary"] and "Fitted constants" in facts["summary"]
    assert facts["toc"] and all(href[1:] in facts["ids"] for href in facts["toc"])
    up, down = sorted_twice
    assert up == sorted(up, key=str.lower) and down == up[::-1]
    assert shot.stat().st_size > 50_000
