"""Sweep tables: one row per run from each run's summary.json, as CSV and Parquet.

Beside each run's own numbers, xi/xi_el against a named reference run: xi_g of the run over
xi_el = xi_g of the reference (the grain-centred correlation length, docs/physics.md; first-order
propagated error, the two runs independent; NaN with ``xi_over_xi_el_status`` "not determined:
..." unless both xi_g are "determined"), and the sweep's f_0 (:func:`fits.f0_fit`, the one definition:
the weighted line f = f_0 + s A through the steady runs) with each run's mu^s = beta f_0 and nu^s,
their errors carrying the beta-f_0 covariance (:func:`fits.f0_columns`).
"""
from __future__ import annotations

import math
from pathlib import Path

from .errors import AnalysisError
from .collisions import table_columns as collision_columns
from .fits import f0_columns
from .results_api import Run, open_run, read_run
from .tables import engine_cost, write_rows

SCENE_COLUMNS = {
    "dimension": ("dimension",), "N": ("N",), "I_imposed": ("loading", "I"),
    "gamma_dot_imposed": ("loading", "gamma_dot"), "nu_imposed": ("loading", "nu"),
    "kappa": ("contact", "kappa"), "e": ("contact", "e"), "mu_p": ("contact", "mu_p"),
}


def _get(d, path):
    for p in path:
        if not isinstance(d, dict) or p not in d:
            return None
        d = d[p]
    return d


def _rel(row: dict, key: str) -> float:
    se = row.get(key + "_se", math.nan)
    return se / abs(row[key]) if row[key] else math.nan


def read_analysis(folder: str | Path) -> tuple[dict, dict]:
    """(meta, summary) of a run directory or of an analysis of external dumps (``shearcell
    analyse --grains ... -o FOLDER``: no meta.json; what it knows of its origin is the summary's
    provenance). The analysis must be complete (:func:`.integrity.check_outputs`). The reader is
    :class:`.results_api.Run` (one reader of results)."""
    return read_run(folder)


def run_row(rundir: str | Path | Run) -> dict:
    run = rundir if isinstance(rundir, Run) else open_run(rundir)
    rundir = run.folder
    meta, s = run.meta, run.summary
    row = {"run": s["run"]}
    for col, p in SCENE_COLUMNS.items():
        row[col] = _get(meta["scene"], p)
    # geometry and engine (runs recorded before walls existed: Lees-Edwards in LAMMPS), and where
    # the observables were measured: a walls run's in its core (analysis/walls.py), under the same names
    row["geometry"] = meta.get("geometry", "lees-edwards")
    row["engine"] = meta.get("engine", "lammps")
    row["inertia"] = meta.get("inertia") or s.get("inertia") or {2: "disk", 3: "sphere"}.get(row["dimension"])
    row["region"] = s.get("region", "whole box")
    row["core_margin"] = (s.get("walls") or {}).get("core_margin")
    for k, v in s["observables"].items():
        row[k] = v["value"]
        row[k + "_se"] = v.get("se")
    fd = s.get("force_distribution")
    if fd:
        row["PF_has_peak"] = fd["has_peak"]
        row["PF_peak_F_over_mean"] = fd["peak_F_over_mean"]
    row.update(collision_columns(s))
    st = s.get("steady_state", {})
    row["steady"] = st.get("steady", True)
    row["steady_verdict"] = st.get("verdict", "not assessed")
    row["window_start_strain"] = st.get("window_start_strain", math.nan)
    row["step_verdict"] = (s.get("stability") or {}).get("verdict", "not recorded")
    mc = ((s.get("collisions") or {}).get("facts") or {}).get("molecular_chaos")
    if mc:      # the molecular-chaos verdict is drawn only on a steady window
        row["chaos_verdict"] = (mc.get("verdict", "") if row["steady"] in (True, "True", "true", 1) else
                                f"no verdict: the window is not steady ({row['steady_verdict']})")
    row["frames"] = s["frames"]["read"]
    row["frames_dropped"] = s["frames"]["dropped"]
    row["sampled_strain"] = s["window"].get("sampled_strain")
    row["source"] = s.get("source", "run")
    row["run_cpu_seconds"] = meta["cpu_seconds"]
    cost = engine_cost(rundir) if meta.get("source") != "dumps" else {}
    row["us_per_atom_step"] = cost.get("us_per_atom_step")
    row["cpu_us_per_atom_step"] = cost.get("cpu_us_per_atom_step")
    row["analysis_cpu_seconds"] = s["cost"]["analysis_cpu_seconds"]
    row["engine_version"] = meta["engine_version"]
    row["deck_sha256"] = meta["deck_sha256"]
    setups = s.get("run_setups", {})
    row["run_setups"] = len(setups.get("setup_steps", []))
    row["run_setups_matter"] = setups.get("matters", False)
    row["restarts"] = len(meta.get("restarts", []))
    return {k: (math.nan if v is None else v) for k, v in row.items()}


def _error_facts(s: dict) -> dict:
    """A run's observables whose standard error is a lower bound (no reblocking plateau), and
    where its xi integral stops ("first zero", or "l_max": then xi depends on l_max), and whether
    xi is determined ("determined" or "not determined: <reason>"; "" without correlations)."""
    corr = s.get("correlation") or {}
    status = corr.get("xi_status") or ""
    if corr and not status:      # a summary written before the status was recorded
        xi = (s.get("observables", {}).get("xi") or {}).get("value")
        status = "determined" if xi is not None and math.isfinite(xi) else "not determined: no finite xi"
    g = corr.get("grain_centred") or {}
    return {"lower_bound_errors": ", ".join(k for k, v in s.get("observables", {}).items()
                                            if isinstance(v, dict) and v.get("plateau") is False),
            "xi_range": corr.get("range_end") or "", "xi_status": status,
            "xi_g_status": g.get("status") or ("not determined: no grain-centred sums (an older analysis)"
                                               if corr else "")}


def gather(rundirs, csv_path: str | Path, reference: str | None = None) -> tuple[Path, Path]:
    """Write the sweep table; ``reference`` names the run whose xi is xi_el (binary-collision state)."""
    return write_table(gather_rows(rundirs, reference), csv_path)


def gather_rows(rundirs, reference: str | None = None) -> list[dict]:
    """The sweep table's rows (what :func:`gather` writes)."""
    runs = [open_run(d) for d in rundirs]
    rows = [run_row(r) for r in runs]
    for r, run in zip(rows, runs):
        r.update(_error_facts(run.summary))
    if reference is not None:
        apply_reference(rows, reference)
    # the sweep's f_0 (one definition: fits.f0_fit) and each run's mu^s, nu^s with it
    for r, cols in zip(rows, f0_columns(rows)):
        r.update(cols)
    return rows


def apply_reference(rows: list[dict], reference: str) -> None:
    """xi_el = xi_g of the reference run (a steady binary-collision state) and, in every row,
    xi_over_xi_el = xi_g / xi_el with its status (module docstring)."""
    ref = next((r for r in rows if r["run"] == reference), None)
    if ref is None:
        raise AnalysisError(f"reference run {reference!r} is not among the gathered runs")
    if not ref.get("xi_g_status"):
        raise AnalysisError(f"reference run {reference!r} has no xi_g: it needs the 'correlations' observable")
    # xi_el is xi_g of the binary-collision reference (docs/physics.md): the contact-point xi of
    # isolated collisions is 0/0, the grain-centred one is about a diameter
    ref_steady = ref.get("steady", True) in (True, "True", "true", 1)
    if not ref_steady:     # the reference state must be a steady state, or xi_el is not its length
        ref["xi_g_status"] = (f"not determined: the reference has no steady state ({ref.get('steady_verdict')})"
                              if ref["xi_g_status"] == "determined" else ref["xi_g_status"])
    ref_ok = ref["xi_g_status"] == "determined" and math.isfinite(ref.get("xi_g", math.nan))
    for r in rows:
        r["xi_el_reference"] = reference
        r["xi_el"] = ref.get("xi_g", math.nan) if ref_ok else math.nan
        r["xi_el_se"] = ref.get("xi_g_se", math.nan) if ref_ok else math.nan
        r["xi_over_xi_el"] = r["xi_over_xi_el_se"] = math.nan
        if not ref_ok:
            r["xi_over_xi_el_status"] = (f"not determined: xi_el not determined (reference {reference}: xi_g "
                                         f"{ref['xi_g_status'].removeprefix('not determined: ')})")
        elif r.get("xi_g_status") == "determined" and math.isfinite(r.get("xi_g", math.nan)):
            ratio = r["xi_g"] / ref["xi_g"]
            rel = math.hypot(_rel(r, "xi_g"), _rel(ref, "xi_g")) if r is not ref else 0.0
            r["xi_over_xi_el"], r["xi_over_xi_el_se"] = ratio, abs(ratio) * rel
            r["xi_over_xi_el_status"] = "determined"
        else:
            r["xi_over_xi_el_status"] = (f"not determined: xi_g "
                                         f"{(r.get('xi_g_status') or 'no correlations').removeprefix('not determined: ')}")


def write_table(rows: list[dict], csv_path: str | Path) -> tuple[Path, Path]:
    """The rows as CSV and Parquet beside it, each written atomically."""
    csv_path = write_rows(rows, csv_path)
    import pyarrow as pa
    import pyarrow.parquet as pq
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    table = pa.table({k: [r.get(k) for r in rows] for k in fields})
    pq_path = csv_path.with_suffix(".parquet")
    tmp = pq_path.with_name(pq_path.name + ".tmp")
    pq.write_table(table, tmp)
    tmp.replace(pq_path)
    return csv_path, pq_path
