"""The frame loop: readers -> per-frame records -> window summary -> summary.json + frames.parquet.

One pass over the dumps (frames matched by timestep), one record per frame, then pure window
statistics (:mod:`.summary`). Works on this project's run directories and on anybody's dumps.
"""
from __future__ import annotations

import dataclasses
import json
import math
import sys
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .errors import AnalysisError
from .correlations import ForceCorrelation, ForceHistogram, correlation_results, max_range
from .observables import contacts as contacts_of, frame_record, grains_from_frame, interactions_from_frame
from .readers import DumpReader, FramePairs, TruncatedDumpWarning
from .stats import drift, transient_end
from .summary import Context, choose_blocks, error_vs_time, per_frame_derived, summarise
from ..outputs import record_own_files
from .tables import load_meta, run_provenance, timeseries_means
from .timeseries import read_timeseries, restart_effect

GRAIN_REQUIRED = ("id", "x", "y")
CONTACT_REQUIRED = ("id1", "id2", "dx", "dy", "fnx", "fny", "ftx", "fty")


@dataclass
class AnalysisResult:
    summary: dict
    table: dict = field(repr=False)
    curves: dict = field(default_factory=dict, repr=False)   # name -> columns, one Parquet each

    def write(self, outdir: str | Path) -> tuple[Path, Path]:
        """Write summary.json and frames.parquet atomically (temporary name, then rename)."""
        import pyarrow as pa
        import pyarrow.parquet as pq
        outdir = Path(outdir)
        outdir.mkdir(parents=True, exist_ok=True)
        pq_path, js_path = outdir / "frames.parquet", outdir / "summary.json"
        tmp = pq_path.with_name(pq_path.name + ".tmp")
        pq.write_table(pa.table({k: np.asarray(v) for k, v in self.table.items()}), tmp)
        tmp.replace(pq_path)
        for name, cols in self.curves.items():
            path = outdir / f"{name}.parquet"
            tmp = path.with_name(path.name + ".tmp")
            pq.write_table(pa.table({k: np.asarray(v) for k, v in cols.items()}), tmp)
            tmp.replace(path)
        tmp = js_path.with_name(js_path.name + ".tmp")
        tmp.write_text(json.dumps(_jsonable(self.summary), indent=2) + "\n")
        tmp.replace(js_path)
        record_own_files(outdir, [js_path.name, pq_path.name, *(f"{n}.parquet" for n in self.curves)])
        return js_path, pq_path


def _jsonable(x):
    if isinstance(x, dict):
        return {k: _jsonable(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_jsonable(v) for v in x]
    if isinstance(x, (np.floating, float)):
        return None if not math.isfinite(float(x)) else float(x)
    if isinstance(x, np.integer):
        return int(x)
    if isinstance(x, np.bool_):
        return bool(x)
    return x


def _progress(iterable, label: str):
    if not sys.stderr.isatty():
        return iterable
    from tqdm import tqdm
    return tqdm(iterable, desc=label, unit=" frames", leave=False)


def analyse(grains=None, contacts=None, *, columns: dict | None = None, density: float | None = None,
            shear_rate: float | None = None, dimension: int | None = None,
            strain_of_step=None, name: str = "dumps", extra: dict | None = None,
            correlation: dict | None = None, force_distribution: bool = False,
            keep_step=None) -> AnalysisResult:
    """Analyse grain and/or contact dumps (paths, lists or globs); see the module docstring.

    ``density`` overrides the grain density found from masses and radii; ``shear_rate`` is the
    imposed or true shear rate (without it the measured velocity profile is used);
    ``strain_of_step`` maps timesteps to strain for the table. ``correlation`` (l_max, dl,
    sectors, force, unnormalised) asks for C(l), xi and xi(theta); ``force_distribution`` for P(F).
    """
    if grains is None and contacts is None:
        raise AnalysisError("nothing to analyse: give grain dumps, contact dumps, or both")
    t0 = time.process_time()
    gr = DumpReader(grains, "atoms", GRAIN_REQUIRED, columns, dimension) if grains is not None else None
    cr = DumpReader(contacts, "entries", CONTACT_REQUIRED, columns, dimension) if contacts is not None else None
    pairs = FramePairs(gr, cr)
    rows: list[dict] = []
    assumed: dict = {}
    corr = ForceCorrelation(**{k: v for k, v in (correlation or {}).items()}) if correlation is not None else None
    hist = ForceHistogram() if force_distribution else None
    needs_points = corr is not None or hist is not None
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for gf, cf in _progress(pairs, f"reading {name}"):
            if keep_step is not None and not keep_step((gf or cf).step):
                continue
            g = grains_from_frame(gf, density) if gf is not None else None
            box = g.box if g is not None else cf.box
            it = interactions_from_frame(cf, box) if cf is not None else None
            rec = {"step": (gf or cf).step}
            D = box.dimension
            c = None
            if needs_points and it is not None:
                if hist is not None:
                    hist.add(it.Fn if (corr is None or corr.force == "normal") else it.F)
                if corr is not None:
                    if g is None or g.radius is None:
                        raise AnalysisError("force correlations need contact points: grain dumps with radii")
                    c = contacts_of(g, it)
                    if corr.l_max > max_range(box):
                        if corr.frames:
                            raise AnalysisError(
                                f"step {rec['step']}: the box's smallest half height {max_range(box):g} "
                                f"fell below the correlation l_max {corr.l_max:g} used so far; "
                                "give a smaller l_max")
                        # the worst tilt a flip allows (|xy| = lx/2) and a margin for a breathing
                        # box, so that every later frame keeps the same range
                        worst = dataclasses.replace(box, xy=0.5 * box.lx)
                        clipped = corr.dl * math.floor(0.95 * max_range(worst) / corr.dl)
                        assumed["l_max"] = (f"l_max clipped from {corr.l_max:g} to {clipped:g} "
                                            f"(half the smallest box height is {max_range(box):g})")
                        corr.l_max = clipped
                    corr.frame(c.point, it.Fn if corr.force == "normal" else it.F, box)
            rec.update(frame_record(g, it, c))
            rows.append(rec)
    for w in caught:   # the reader's truncation warnings reach the user; numeric noise does not
        if issubclass(w.category, TruncatedDumpWarning):
            print(f"shearcell: warning: {w.message}", file=sys.stderr)
    if not rows:
        raise AnalysisError(f"{name}: no frames to analyse"
                            + (" (no grain and contact frames share a timestep)" if gr and cr else ""))
    keys = [k for k in rows[0]]
    for r in rows[1:]:
        if list(r) != keys:
            raise AnalysisError(f"{name}: step {r['step']}: columns differ from the first frame's")
    table = {k: np.array([r[k] for r in rows]) for k in keys}
    if strain_of_step is not None:
        table["strain"] = np.array([strain_of_step(s) for s in table["step"]], dtype=float)
    if "d_mean" in table:
        d = float(np.mean(table["d_mean"]))
    else:
        d = 1.0
        assumed["d"] = "mean diameter 1 (no grain radii in the dumps)"
    rho = float(density) if density is not None else (float(np.mean(table["rho"])) if "rho" in table else None)
    if density is not None:
        assumed["rho"] = f"grain density {density:g} from --density"
    if shear_rate is None and "gamma_dot_profile" in table:
        assumed["gamma_dot"] = "shear rate from the fitted velocity profile"
    ctx = Context(D=D, d=d, rho=rho, shear_rate=shear_rate)
    blocks = choose_blocks(table)
    obs, missing = summarise(table, ctx)
    table.update(per_frame_derived(table, ctx))   # snapshot f, A, C, beta for the frames table
    dropped = (gr.dropped if gr else []) + (cr.dropped if cr else [])
    summary = {
        "run": name,
        "inputs": {"grains": [str(p) for p in gr.paths] if gr else [],
                   "contacts": [str(p) for p in cr.paths] if cr else []},
        "dimension": D, "d": d, "rho": rho, "shear_rate": shear_rate,
        "assumed": assumed,
        "frames": {"read": len(rows), "dropped": len(dropped),
                   "dropped_detail": [vars(x) for x in dropped], "unmatched": pairs.unmatched},
        "window": {"step_first": int(table["step"][0]), "step_last": int(table["step"][-1])},
        "observables": obs,
        "not_computed": missing,
        "blocks": blocks,
        "cost": {"analysis_cpu_seconds": time.process_time() - t0,
                 "bytes_read": (gr.bytes_read if gr else 0) + (cr.bytes_read if cr else 0)},
    }
    if "strain" in table:
        s = table["strain"]
        spacing = float(np.median(np.diff(s))) if len(s) > 1 else 0.0
        summary["window"].update(strain_first=float(s[0]), strain_last=float(s[-1]),
                                 sampled_strain=float(s[-1] - s[0] + spacing))
    ev, summary["error_prediction"] = error_vs_time(table, ctx, corr)
    curves = {"error_vs_strain": ev}
    if corr is not None and corr.frames:
        xi_obs, summary["correlation"], xi_curves = correlation_results(corr)
        obs.update(xi_obs)
        curves.update(xi_curves)
    elif correlation is not None:
        missing["correlations"] = "needs contact frames"
    if hist is not None and hist.n:
        r = hist.result()
        obs["PF_tail_decay"] = {"value": r["tail_decay"], "se": r["tail_decay_se"],
                                "plateau": r["tail_decay_plateau"], "note": r["tail_decay_note"]}
        summary["force_distribution"] = {"has_peak": r["has_peak"], "peak_F_over_mean": r["peak"],
                                         "tail_decay": r["tail_decay"], "tail_decay_se": r["tail_decay_se"],
                                         "contacts": r["n"]}
        curves["force_distribution"] = {"scale": np.array(["linear"] * len(r["linear"]["x"]) + ["log"] * len(r["log"]["x"])),
                                        "F_over_mean": np.concatenate([r["linear"]["x"], r["log"]["x"]]),
                                        "P": np.concatenate([r["linear"]["P"], r["log"]["P"]])}
    if extra:
        summary.update(extra)
    return AnalysisResult(summary, table, curves)


def analyse_rundir(rundir: str | Path) -> AnalysisResult:
    """Analyse a run directory written by ``shearcell run`` (refuses failed runs)."""
    rundir = Path(rundir)
    meta = load_meta(rundir)
    provenance = run_provenance(rundir, meta)
    dv = meta["derived"]
    grains = rundir / "grains.bin"
    contacts = rundir / "contacts.txt"
    g = grains if grains.exists() else None
    c = contacts if contacts.exists() else None
    lo, hi = meta["sampling_strain"][1], meta["sampling_strain"][2]
    whole = read_timeseries(rundir / "timeseries.txt")
    steady = steady_state(whole, lo, hi)
    lo = steady["window_start_strain"]
    ts = whole.window(lo, hi * (1 + 1e-9))
    rate = ts.true_shear_rate()
    ts_means = timeseries_means(ts, meta)   # the same (steady) window as the dump analysis
    # every run command's setup (segment boundaries) and every resume from a checkpoint
    setups = restart_effect(ts, [*meta.get("segment_ends", [])[:-1], *meta.get("restarts", [])])
    if g is None and c is None:
        # the scene asked for no dumps: the engine's time series is all there is
        obs = {k: {"value": ts_means[k], "se": ts_means[k + "_se"]} for k in ("mu", "P_yy", "P", "phi")}
        obs["gamma_dot"] = {"value": ts_means["gamma_dot_true"], "se": ts_means["gamma_dot_true_se"]}
        summary = {"run": meta["name"], "scene": meta["scene"], "source": "time series only",
                   "frames": {"read": 0, "dropped": 0}, "window": {"strain_first": lo, "strain_last": hi,
                                                                  "sampled_strain": hi - lo},
                   "observables": obs, "assumed": {}, "steady_state": steady,
                   "not_computed": {"all contact and grain observables": "the scene asked for no dumps"},
                   "cost": {"analysis_cpu_seconds": 0.0, "run_cpu_seconds": meta["cpu_seconds"]},
                   "run_setups": setups, "provenance": provenance}
        return AnalysisResult(summary, {"strain": ts["strain"], "P_yy": ts["Pyy"], "mu": ts["mu"]})
    step0, dt, gdot = dv["steps_compress"], dv["dt"], dv["gamma_dot"]
    wanted = set(meta["scene"].get("observables", []))
    res = analyse(g, c, shear_rate=rate, dimension=meta["scene"]["dimension"],
                  strain_of_step=lambda s: (s - step0) * dt * gdot, name=meta["name"],
                  correlation=dict(meta["scene"].get("correlation", {})) if "correlations" in wanted else None,
                  force_distribution="force_distribution" in wanted,
                  keep_step=lambda s: (s - step0) * dt * gdot >= lo - 1e-9,
                  extra={"scene": meta["scene"], "engine_version": meta["engine_version"],
                         "deck_sha256": meta["deck_sha256"]})
    _cost_columns(res, meta, lo, rundir)
    res.summary["shear_rate_source"] = "true rate from the tilt history (time series)"
    res.summary["steady_state"] = steady
    res.summary["run_setups"] = setups
    res.summary["provenance"] = provenance
    res.summary["timeseries"] = ts_means
    res.summary["cost"]["run_cpu_seconds"] = meta["cpu_seconds"]
    res.summary["cost"]["analysis_fraction_of_run"] = (
        res.summary["cost"]["analysis_cpu_seconds"] / meta["cpu_seconds"] if meta["cpu_seconds"] else None)
    return res


def _stage_cpu(meta: dict, rundir: Path) -> tuple[float, float, str]:
    """(compression, shear) CPU seconds: the run's CPU split by LAMMPS's loop times of its two
    stages (log.lammps), or by step counts when the log does not have them."""
    dv, cpu = meta["derived"], meta["cpu_seconds"]
    steps_c = dv["steps_compress"]
    steps_s = dv["steps_prep"] + dv["steps_transient"] + dv["steps_sample"]
    loops = []
    log = rundir / "log.lammps"
    if log.exists():
        for line in log.read_text(errors="replace").splitlines():
            if line.startswith("Loop time of "):
                parts = line.split()
                try:
                    loops.append((float(parts[3]), int(parts[8])))
                except (IndexError, ValueError):
                    pass
    if len(loops) >= 2 and loops[0][1] == steps_c and sum(n for _, n in loops[1:]) == steps_s:
        t_c, t_s = loops[0][0], sum(t for t, _ in loops[1:])
        if t_c + t_s > 0:
            return cpu * t_c / (t_c + t_s), cpu * t_s / (t_c + t_s), "LAMMPS loop times of the two stages"
    total = steps_c + steps_s
    return cpu * steps_c / total, cpu * steps_s / total, "in proportion to the stages' steps"


def _cost_columns(res: AnalysisResult, meta: dict, window_start: float, rundir: Path | None = None) -> None:
    """Sampled strain and shear-stage CPU seconds for each prefix of error_vs_strain.

    CPU seconds to reach the end of a prefix = the shear stage's CPU seconds (preparation and
    transient included: the cost a user pays to get there) times the fraction of its strain done
    by then; the compression's CPU seconds are reported apart (``cost``).
    """
    ev = res.curves.get("error_vs_strain")
    if not ev or "strain" not in res.table or not len(ev.get("frames", [])):
        return
    dv = meta["derived"]
    s = res.table["strain"]
    spacing = float(np.median(np.diff(s))) if len(s) > 1 else 0.0
    end_strain = s[ev["frames"].astype(int) - 1] + spacing
    ev["sampled_strain"] = end_strain - window_start
    cpu_c, cpu_s, how = _stage_cpu(meta, Path(rundir) if rundir else Path("."))
    shear_strain = (dv["steps_prep"] + dv["steps_transient"] + dv["steps_sample"]) * dv["gamma_dot"] * dv["dt"]
    ev["cpu_seconds"] = cpu_s * np.minimum(end_strain / shear_strain, 1.0)
    per_strain = cpu_s / shear_strain
    res.summary["cost"].update(cpu_seconds_compression=cpu_c, cpu_seconds_shear=cpu_s,
                               cpu_seconds_per_strain=per_strain,
                               cpu_seconds_before_window=per_strain * window_start, cpu_split=how)


STEADY_SERIES = ("Pyy", "mu", "phi", "T")


def steady_state(ts, scene_start: float, end: float) -> dict:
    """Where the steady window starts, and whether the run has one.

    The transient end is the latest MSER truncation (:func:`stats.transient_end`) of the P_yy,
    mu, phi and T series from the start of shear; the window starts there or at the scene's
    sampling start, whichever is later. The run is steady unless one of those series drifts over
    the window (:func:`stats.drift`: a linear change beyond 4 standard errors and 2 %).
    """
    whole = ts.window(0.0, end * (1 + 1e-9))
    s = whole["strain"]
    detected = 0.0
    for k in STEADY_SERIES:
        if k in whole.columns and len(s) >= 8:
            detected = max(detected, float(s[transient_end(whole[k])]))
    start = max(scene_start, detected)
    if start >= end:
        start = scene_start
    win = ts.window(start, end * (1 + 1e-9))
    drifts = {}
    for k in STEADY_SERIES:
        if k in win.columns:
            d = drift(win["strain"], win[k])
            drifts[k] = {"change_over_window": d.change, "se_of_mean": d.se_mean, "drifting": d.drifting}
    bad = [k for k, d in drifts.items() if d["drifting"]]
    verdict = "steady" if not bad else "no steady state: drift in " + ", ".join(bad)
    return {"verdict": verdict, "steady": not bad, "window_start_strain": start,
            "scene_window_start_strain": scene_start, "detected_transient_end_strain": detected,
            "window_end_strain": end, "drift": drifts}


def parse_columns(spec: str | None) -> dict[str, str]:
    """'ftx=c_pc[5],fty=c_pc[6]' -> {'ftx': 'c_pc[5]', 'fty': 'c_pc[6]'}."""
    out: dict[str, str] = {}
    if not spec:
        return out
    for part in spec.split(","):
        if "=" not in part:
            raise AnalysisError(f"--columns: {part!r} is not CANONICAL=NAME")
        k, v = (s.strip() for s in part.split("=", 1))
        if not k or not v:
            raise AnalysisError(f"--columns: {part!r} is not CANONICAL=NAME")
        out[k] = v
    return out
