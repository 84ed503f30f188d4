"""Measured constants are read from the files the benchmarks wrote, never copied: the bound on I,
the plan's cost constants and the convergence study come from bench/results as installed."""
from __future__ import annotations

import json
from pathlib import Path

from shearcell import check, plan, run
from shearcell.analysis import measured
from shearcell.analysis.systematic import CONVERGENCE_JSON

RESULTS = Path(__file__).resolve().parents[1] / "bench" / "results"


def test_the_installed_results_are_the_benchmarks_files():
    for name in ("imax", "plan", "convergence"):
        assert measured.path(name).resolve() == (RESULTS / f"{name}.json").resolve()
        assert measured.load(name) == json.loads((RESULTS / f"{name}.json").read_text())
    assert CONVERGENCE_JSON.resolve() == (RESULTS / "convergence.json").resolve()


def test_the_bound_on_i_and_its_messages_are_the_measured_envelope():
    envelope = json.loads((RESULTS / "imax.json").read_text())["I_max_envelope_by_e"]
    for e, v in envelope.items():
        assert check.i_max_bound(float(e)) == v
    # the run's guard message quotes the same numbers
    text = run.GUARD_REASONS["guard_height_high"]
    for e, v in envelope.items():
        assert f"{v:.3g} at e = {float(e):g}" in text


def test_the_plan_prices_with_the_fitted_constants():
    fitted = json.loads((RESULTS / "plan.json").read_text())["fitted"]
    for D, f in fitted.items():
        D = int(D)
        assert plan.C_FLOOR[D] == f["C_FLOOR"] and plan.C_PAIR_NB[D] == f["C_PAIR_NB"]
        assert plan.BUILDS_PER_R[D] == f["BUILDS_PER_R"]
        assert plan.C_COMPRESS[(D, "pressure")] == f["C_COMPRESS_PRESSURE"]
        for control, v in f["C_CONTROL"].items():
            assert plan.C_CONTROL[(D, control)] == v


def test_a_missing_results_file_is_named_with_its_benchmark():
    import pytest
    from shearcell.analysis.errors import ShearcellError
    with pytest.raises(ShearcellError, match=r"nothing\.json.*python bench/bench_nothing\.py writes them"):
        measured.load("nothing")
