"""scripts/validation_record.py on a real tiny sweep: the page's numbers are the gathered table's.

Two of the three runs of a config are run (real LAMMPS through the Snakefile), the third is left
missing; the record must name it, show each complete run's values as the table holds them, the
published laws at the measured I as computed here independently, and the verdicts by the stated rule.
"""
import csv
import json
import math
import os
import re
import subprocess
import sys

import pytest
import yaml

from conftest import REPO
from test_fits_report import SWEEP as REPORT_SWEEP

SWEEP = {
    "results": "results/tiny",
    # the report test's tiny scenes, with shells of 0.25 d
    "defaults": dict(REPORT_SWEEP["defaults"], correlation={"l_max": 3.0, "dl": 0.25, "sectors": 4}),
    "sweeps": [{"name": "tiny", "product": {"loading.I": [0.05, 0.2, 0.4]}}],
}
DONE = ["tiny-I0.05", "tiny-I0.2"]
# the finite-size companion: half N at one of the sweep's I (run), and one more point (not run)
FS = {**SWEEP, "results": "results/tiny-fs",
      "sweeps": [{"name": "fs", "product": {"N": [100], "loading.I": [0.05, 0.4]}}]}


# the sensitivity companion: the finite-size run's scene with one contact choice changed
SENS = {**FS, "results": "results/tiny-sens",
        "sweeps": [{"name": "sens", "scene": {"N": 100, "loading": {"I": 0.05}}, "product": {"contact.e": [0.9]}}]}


def mu_pub(I):
    return 0.26 + (0.88 - 0.26) / (0.29 / I + 1)


PUB = {"mu": mu_pub, "mu_c": mu_pub, "phi": lambda I: 0.81 - 0.29 * I, "Z": lambda I: 4.0 - 3.7 * I ** 0.21,
       "C": lambda I: 0.46 - 0.25 * math.exp(-I / 0.29), "A": lambda I: 11 * I,
       "beta": lambda I: mu_pub(I) / (1.1 + 11 * I), "f_minus_A": lambda I: 1.1, "alpha_l": lambda I: 0.72}
HEADINGS = {"mu": "μ(I)", "mu_c": "μ_c(I) = τ_c/P_c: the paper's μ, from the contact stress alone", "phi": "φ(I)", "Z": "Z(I)", "C": "C(I)", "beta": "β(I)", "A": "A(I)",
            "f_minus_A": "f(A)/f₀: (f − A)/f₀", "alpha_l": "α_l"}


@pytest.fixture(scope="module")
def record(tmp_path_factory):
    root = tmp_path_factory.mktemp("validation")
    env = dict(os.environ, XDG_CACHE_HOME=str(root / "cache"))
    for name, config, targets in (("sweep.yaml", SWEEP, [f"results/tiny/runs/{n}/summary.json" for n in DONE]),
                                  ("fs.yaml", FS, ["results/tiny-fs/runs/fs-N100-I0.05/summary.json"]),
                                  ("sens.yaml", SENS, ["results/tiny-sens/runs/sens-e0.9/summary.json"])):
        (root / name).write_text(yaml.safe_dump(config))
        r = subprocess.run(["timeout", "-s", "INT", "900", "nice", "-n", "10", "snakemake", *targets,
                            "--snakefile", str(REPO / "Snakefile"), "--directory", str(root),
                            "--configfile", str(root / name), "--cores", "2"],
                           capture_output=True, text=True, env=env)
        assert r.returncode == 0, r.stderr[-4000:]
    out, data = root / "docs" / "validation.md", root / "docs" / "validation"
    r = subprocess.run([sys.executable, str(REPO / "scripts" / "validation_record.py"), "--root", str(root),
                        "--config", str(root / "sweep.yaml"), "--finite-size", str(root / "fs.yaml"),
                        "--paper3d", str(root / "none.yaml"), "--sensitivity", str(root / "sens.yaml"),
                        "--sensitivity-reference", "finite-size/fs-N100-I0.05", "--out", str(out), "--data", str(data),
                        "--jobs", str(root / "none.json")], capture_output=True, text=True, cwd=root)
    assert r.returncode == 0, r.stderr[-4000:]
    table = {row["run"]: row for row in csv.DictReader(open(data / "paper" / "summary.csv"))}
    return root, out.read_text(), table, data


def section(page: str, heading: str) -> list[list[str]]:
    """The rows of the first table under '### heading'."""
    part = page.split(f"### {heading}\n", 1)[1]
    rows = []
    for line in part.splitlines()[1:]:
        if line.startswith("#"):
            break
        if line.startswith("| ") and not line.startswith("| run |"):
            rows.append([c.strip() for c in line.strip("|").split("|")])
    return rows


def pm(text: str) -> tuple[float, float]:
    m = re.fullmatch(r"(\S+) ± (\S+)", text)
    assert m, text
    return float(m.group(1)), float(m.group(2))


def same(shown: float, value: float, digits: int) -> bool:
    """shown is value printed to `digits` significant digits."""
    return shown == float(f"{value:.{digits}g}")


def test_missing_runs_are_named_and_only_complete_runs_are_gathered(record):
    root, page, table, _ = record
    assert "**2 of 3 runs of" in page
    assert "- `tiny-I0.4`: not started" in page
    assert set(table) == set(DONE)


def test_every_value_ratio_and_verdict_is_the_tables(record):
    _, page, table, _ = record
    seen = 0
    for key, heading in HEADINGS.items():
        rows = section(page, heading)
        assert {r[0] for r in rows} == set(DONE), key
        for run, I_txt, measured, pub, ratio, verdict, *rest in rows:
            row = table[run]
            I = float(row["I"])
            assert same(float(I_txt), I, 4)
            v, se = pm(measured)
            assert same(v, float(row[key]), 4) and same(se, float(row[key + "_se"]), 2), (key, run)
            assert same(float(pub), PUB[key](I), 4), (key, run)        # the law, computed here
            r, r_se = pm(ratio)
            want = float(row[key]) / PUB[key](I)
            assert same(r, want, 4), (key, run, r, want)
            # the stated rule: agrees when |r - 1| <= tolerance + 2 se_r (se_r >= se/law)
            tol = {"mu": 0.05, "mu_c": 0.05, "phi": 0.02, "Z": 0.10, "C": 0.05, "beta": 0.10, "A": 0.10, "f_minus_A": 0.05,
                   "alpha_l": 0.10}[key]
            assert r_se >= float(f"{float(row[key + '_se']) / PUB[key](I):.2g}") * (1 - 1e-9)
            if abs(want - 1) > tol + 2 * r_se * 1.01:
                assert verdict == "disagrees", (key, run)
            elif abs(want - 1) < tol + 2 * r_se * 0.99:
                assert verdict == "agrees", (key, run)
            seen += 1
    assert seen == len(HEADINGS) * len(DONE)


def test_xi_pf_cost_and_constants_come_from_the_runs(record):
    root, page, table, data = record
    for run, I_txt, xi, *_ in section(page, "ξ(I)"):
        if xi != "—":
            v, se = pm(xi)
            assert same(v, float(table[run]["xi"]), 4) and same(se, float(table[run]["xi_se"]), 2)
    for run, I_txt, peak, at, tail, verdict in section(page, "P(F)"):
        assert peak == table[run]["PF_has_peak"]
        assert verdict == ("agrees (no peak)" if peak == "False" else "disagrees (a peak: the jamming signature)")
    cost = page.split("## Cost\n", 1)[1].split("\n## ", 1)[0]
    for run in DONE:
        meta = json.loads((root / "results" / "tiny" / "runs" / run / "meta.json").read_text())
        line = next(ln for ln in cost.splitlines() if ln.startswith(f"| {run} |"))
        cells = [c.strip() for c in line.strip("|").split("|")]
        assert same(float(cells[4]), meta["cpu_seconds"], 4)
    # two runs cannot fix the three constants of mu(I): said so, no ratio
    consts = {r["constant"]: r for r in csv.DictReader(open(data / "constants.csv"))}
    if "mu_0" in consts:
        assert consts["mu_0"]["status"].startswith("not determined") and consts["mu_0"]["ratio"] == ""
    for fig in ("ratios.png", "fig1a_mu_of_I.png", "force_distribution.png"):
        p = data / "figures" / fig
        assert p.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and p.stat().st_size < 150_000, fig
        assert f"](validation/figures/{fig})" in page
    assert "## How to resume" in page and "python scripts/paper_cluster.py start" in page


def test_the_finite_size_run_is_compared_with_the_sweep_run_at_its_I(record):
    root, page, table, data = record
    comp = page.split("### Finite-size and run-length check: ", 1)[1].split("\n## ", 1)[0]
    assert "2 runs" in comp and "1 complete" in comp
    rows = [[c.strip() for c in ln.strip("|").split("|")] for ln in comp.splitlines()
            if ln.startswith("| fs-N100-I0.05 | tiny-I0.05 |")]
    shown = {r[2] for r in rows}       # xi only where both runs have one
    assert {"mu", "mu_c", "phi", "Z", "C", "beta", "A", "f", "alpha_l"} <= shown <= {
        "mu", "mu_c", "phi", "Z", "C", "beta", "A", "f", "alpha_l", "xi"}
    assert len(list(csv.DictReader(open(data / "finite-size.csv")))) == len(rows)
    small = json.loads((root / "results" / "tiny-fs" / "runs" / "fs-N100-I0.05" / "summary.json").read_text())
    for run, ref, q, value, refv, diff, z, flag in rows:
        v, se = pm(value)
        ob = small["observables"][q]
        assert same(v, ob["value"], 4) and same(se, ob["se"], 2), q
        rv, rse = pm(refv)
        assert same(rv, float(table["tiny-I0.05"][q]), 4), q
        want = ob["value"] - float(table["tiny-I0.05"][q])
        sd = math.hypot(ob["se"], float(table["tiny-I0.05"][q + "_se"]))
        d, dse = pm(diff)
        assert same(d, want, 4) and same(dse, sd, 2), q
        assert (flag == "**exceeds**") == (abs(want) > 2 * sd), q
    assert "| fs-N100-I0.4 | 2 | 100 | 0.4 |" in comp and "not started" in comp


def test_a_changed_contact_choice_is_compared_with_the_unchanged_scene(record):
    """The sensitivity companion: the run with e changed against the unchanged scene (a run of the
    finite-size companion), and its mu against the published law at its measured I."""
    root, page, table, data = record
    comp = page.split("### Contact choices, one at a time: ", 1)[1].split("\n## ", 1)[0]
    changed = json.loads((root / "results" / "tiny-sens" / "runs" / "sens-e0.9" / "summary.json").read_text())
    ref = json.loads((root / "results" / "tiny-fs" / "runs" / "fs-N100-I0.05" / "summary.json").read_text())
    row = next([c.strip() for c in ln.strip("|").split("|")] for ln in comp.splitlines()
               if ln.startswith("| sens-e0.9 | contact.e = 0.9 |"))
    run, what, I, mu, pub, ratio, z = row
    ob, rb = changed["observables"]["mu"], ref["observables"]["mu"]
    v, se = pm(mu)
    assert same(v, ob["value"], 4) and same(se, ob["se"], 2)
    I_meas = changed["observables"]["I"]["value"]
    assert same(float(I), I_meas, 3) and same(float(pub), mu_pub(I_meas), 4)
    r, rse = pm(ratio)
    assert same(r, ob["value"] / mu_pub(I_meas), 3) and same(rse, ob["se"] / mu_pub(I_meas), 2)
    assert same(float(z), (ob["value"] - rb["value"]) / math.hypot(ob["se"], rb["se"]), 3)
    assert len([c for c in csv.DictReader(open(data / "sensitivity.csv")) if c["quantity"] == "mu"]) == 1
