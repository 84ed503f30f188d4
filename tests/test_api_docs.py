"""The results API (shearcell.open_results / open_run): docs/api.md's code runs as written on a real
results folder, and every DataFrame holds exactly what the workflow stored (no recomputation)."""
import json
import math
import os
import re
import shutil
import subprocess
import sys

import numpy as np
import pyarrow.parquet as pq
import pytest

import shearcell
from shearcell.analysis import results_api
from shearcell.analysis.gather import gather_rows
from shearcell.analysis.results_api import MissingColumn, MissingCurve, ResultsError
from shearcell.run import run_scene
from shearcell.scene import Scene

from conftest import REPO, scene_dict

PAGE = REPO / "docs" / "api.md"


def sh(*args, cwd=None):
    return subprocess.run([str(a) for a in args], capture_output=True, text=True, cwd=cwd)


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    """results/: two small runs (runs/NAME, analysed), the gathered table and the report."""
    root = tmp_path_factory.mktemp("api")
    res = root / "results"
    dirs = []
    for name, I in (("i010", 0.1), ("i020", 0.2)):
        s = Scene.from_dict(scene_dict(
            name=name, N=150, loading={"protocol": "pressure", "I": I},
            strain={"compression": 8, "preparation": 0.1, "transient": 0.1, "sampling": 0.3},
            output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
            observables=["rheology", "decomposition", "correlations", "force_distribution"]))
        d = res / "runs" / name
        run_scene(s, d)
        r = sh("shearcell", "analyse", d)
        assert r.returncode == 0, r.stderr
        dirs.append(d)
    r = sh("shearcell", "gather", *dirs, "-o", res / "summary.csv")
    assert r.returncode == 0, r.stderr
    r = sh("shearcell", "report", *dirs, "-o", res / "report", "--table", res / "summary.csv")
    assert r.returncode == 0, r.stderr
    return res


def python_blocks(text: str) -> list[str]:
    return re.findall(r"^```python\n(.*?)^```", text, re.S | re.M)


def test_the_page_runs_and_shows_what_the_workflow_stored(results, capsys):
    blocks = python_blocks(PAGE.read_text())
    assert len(blocks) >= 6
    ns: dict = {}
    cwd = os.getcwd()
    os.chdir(results.parent)
    try:
        for i, code in enumerate(blocks):
            exec(compile(code, f"{PAGE}:python block {i + 1}", "exec"), ns)
    finally:
        os.chdir(cwd)
    import matplotlib.pyplot as plt
    plt.close("all")
    # the sweep table: gather's rows, value for value
    rows = gather_rows(sorted((results / "runs").iterdir()))
    df = ns["df"]
    assert list(df["run"]) == [r["run"] for r in rows] == ["i010", "i020"]
    for col in ("mu", "mu_se", "I", "I_se", "phi", "Z", "C", "beta", "xi", "f0_status"):
        for r, v in zip(rows, df[col]):
            assert v == r[col] or (isinstance(v, float) and math.isnan(v) and math.isnan(r[col])), col
    assert ns["units"]["mu"] == "1" and ns["units"]["P_yy"] == "stress" and ns["units"]["mu_se"] == "1"
    # one run: each table is its Parquet file; observables are summary.json's
    d = results / "runs" / "i010"
    s = json.loads((d / "summary.json").read_text())
    assert ns["run"].name == "i010"
    assert ns["obs"].loc["mu", "value"] == s["observables"]["mu"]["value"]
    assert ns["obs"].loc["mu", "se"] == s["observables"]["mu"]["se"]
    for name, key in (("frames", "frames"), ("C", "correlation"), ("xi_theta", "xi_theta"),
                      ("pf", "force_distribution"), ("ev", "error_vs_strain")):
        want = pq.read_table(d / f"{key}.parquet").to_pandas()
        assert ns[name].equals(want), name
        assert ns[name].attrs["source"] == str(d / f"{key}.parquet")
    assert sorted(ns["run"].curves) == ["correlation", "correlation_shells", "error_vs_strain", "force_distribution",
                                        "grain_correlation", "xi_theta"]
    # the time series is timeseries.txt's columns
    ts = np.loadtxt(d / "timeseries.txt", ndmin=2)
    assert ns["ts"].shape == ts.shape and np.array_equal(ns["ts"].to_numpy(), ts)
    # fits: as stored (summary.json, the table's f0 columns, report/fits.json)
    stored = s["observables"]["xi_fit"]["value"]          # JSON null is the API's nan
    got = ns["xi_fit"]["xi_fit"].value
    assert got == stored or (stored is None and math.isnan(got)), (got, stored)
    fits = json.loads((results / "report" / "fits.json").read_text())
    assert ns["mu_I"].status == fits["mu(I)"]["status"] == "not determined"
    assert ns["mu_I"].reason == fits["mu(I)"]["reason"]
    assert "usable runs for 3 parameters" in ns["mu_I"].reason or "no steady run to fit" in ns["mu_I"].reason
    assert ns["f0"].status == df["f0_status"][0]
    assert "frames.parquet: no column 'mu_typo' (the file has step" in ns["message"]
    out = capsys.readouterr().out
    assert "False" in out.splitlines()[-1]          # hasattr(run, "collisions_g")


def test_the_page_numbers_come_from_the_results_files():
    r = sh(sys.executable, REPO / "scripts" / "api_doc_numbers.py", "--check")
    assert r.returncode == 0, r.stdout + r.stderr
    ratio = json.loads((REPO / "bench" / "results" / "readers.json").read_text())["ratios"]["grains_text_vs_MDAnalysis"]
    assert f"{ratio:.0f} times faster" in PAGE.read_text()


def test_reading_is_lazy_and_once(results, monkeypatch):
    calls = []
    real = results_api._arrow
    monkeypatch.setattr(results_api, "_arrow", lambda p: calls.append(p.name) or real(p))
    run = shearcell.open_run(results / "runs" / "i020")
    assert calls == []
    run.observables, run.summary, run.fits
    assert calls == []                             # summary.json only
    a, b = run.frames, run.frames
    assert calls == ["frames.parquet"] and a.equals(b)
    run.correlation
    assert calls == ["frames.parquet", "correlation.parquet"]
    res = shearcell.open_results(results)
    res.table
    assert calls[-1] == "summary.parquet" and len(calls) == 3


def test_tab_completion_shows_what_exists(results):
    run = shearcell.open_run(results / "runs" / "i010")
    names = dir(run)
    for n in ("correlation", "xi_theta", "force_distribution", "error_vs_strain", "frames", "timeseries", "fits"):
        assert n in names
    assert "collisions_g" not in names
    with pytest.raises(MissingCurve, match=r"i010: the analysis wrote no collisions_g.parquet \(its curves: "):
        run.collisions_g
    assert isinstance(MissingCurve("x"), AttributeError) and not hasattr(run, "collisions_g")
    assert {"open_results", "open_run"} <= set(dir(shearcell))


def test_errors_name_the_file_and_the_column(results, tmp_path):
    res = shearcell.open_results(results)
    with pytest.raises(MissingColumn, match=r"summary.parquet: no column 'mu_typo' \(the file has run, "):
        res.observable("mu_typo")
    with pytest.raises(ResultsError, match=r"no run 'nope' \(runs: i010, i020\)"):
        res.run("nope")
    run = res.run("i010")
    with pytest.raises(MissingColumn, match=r"summary.json: no observable 'A' \(not computed: "):
        run.value("A")
    with pytest.raises(MissingColumn, match=r"fit 'xi_fit' has no parameter 'a0' \(it has xi_fit\)"):
        run.fits["xi_fit"]["a0"]
    with pytest.raises(ResultsError, match=r"no sweep table"):
        shearcell.open_results(tmp_path)
    # a changed analysis file is refused, naming it (integrity through the manifest)
    copy = tmp_path / "run"
    shutil.copytree(results / "runs" / "i010", copy)
    t = pq.read_table(copy / "correlation.parquet")
    pq.write_table(t.slice(1), copy / "correlation.parquet")
    with pytest.raises(ResultsError, match=r"correlation.parquet differs from the analysis recorded in manifest.json"):
        shearcell.open_run(copy).correlation
    # and the command line says so in one line
    r = sh("shearcell", "gather", copy, "-o", tmp_path / "t.csv")
    assert r.returncode == 1 and "Traceback" not in r.stderr and "correlation.parquet differs" in r.stderr
