"""Run tables: one row per run, written atomically as CSV (and Parquet when asked)."""
from __future__ import annotations

import csv
import json
import math
from pathlib import Path

from .errors import ShearcellError
from .integrity import sha256
from .lammps_log import loops
from .stats import block_mean
from .timeseries import read_timeseries


class RunNotUsable(ShearcellError, ValueError):
    """A run directory without a complete, successful run."""


def load_meta(rundir: str | Path, accept_degraded: bool = False) -> dict:
    """A complete run's meta.json; RunNotUsable (with what happened) for any other folder, and for
    a run whose meta.json says its step was degraded (forced past the stable limit) unless
    ``accept_degraded``."""
    path = Path(rundir) / "meta.json"
    if not path.exists():
        work = Path(rundir) / "incomplete" / "meta.json"
        if work.exists():
            try:
                w = json.loads(work.read_text())
            except ValueError:
                w = {}
            why = {"failed": f"run failed ({w.get('failure', 'unknown reason')})",
                   "interrupted": f"run interrupted ({w.get('interruption', '')}; checkpoint at step "
                                  f"{w.get('checkpoint_step')}): run it again to resume"}.get(
                w.get("status"), f"run not finished (status {w.get('status')!r})")
            raise RunNotUsable(f"{rundir}: {why}; its numbers are not reported")
        raise RunNotUsable(f"{rundir}: no meta.json (not a shearcell run, or the run did not finish)")
    try:
        meta = json.loads(path.read_text())
    except ValueError as exc:
        raise RunNotUsable(f"{path}: not valid JSON ({exc})") from None
    if meta.get("status") != "ok":
        raise RunNotUsable(f"{rundir}: run failed ({meta.get('failure', 'unknown reason')}); "
                           "its numbers are not reported")
    st = meta.get("stability") or {}
    if st.get("verdict") == "degraded" and not accept_degraded:
        raise RunNotUsable(f"{rundir}: {st.get('reason', 'degraded step')}; its numbers are not reported "
                           "(shearcell analyse --accept-degraded computes them, marked degraded)")
    return meta


def timeseries_means(ts, meta: dict) -> dict:
    """Means of a time-series window (a :class:`TimeSeries`), each with a blocked standard error."""
    s = ts["strain"]
    row = {"run": meta["name"], "strain_lo": float(s[0]) if len(s) else float("nan"),
           "strain_hi": float(s[-1]) if len(s) else float("nan"), "lines": len(ts)}
    for col, key in [("mu", "mu"), ("P_yy", "Pyy"), ("P", "P"), ("phi", "phi"), ("T", "T")]:
        m, se, _ = block_mean(ts[key])
        row[col], row[col + "_se"] = m, se
    row["gamma_dot_imposed"] = meta["derived"]["gamma_dot"]
    row["gamma_dot_true"] = ts.true_shear_rate()
    row["gamma_dot_true_se"] = block_mean(ts.true_shear_rate_series())[1]
    row["cpu_seconds"] = meta["cpu_seconds"]
    row["engine_version"] = meta["engine_version"]
    return row


def timeseries_row(rundir: str | Path, accept_degraded: bool = False) -> dict:
    """Time-series means over the scene's sampling window of a finished run."""
    rundir = Path(rundir)
    meta = load_meta(rundir, accept_degraded)
    lo, hi = meta["sampling_strain"][1], meta["sampling_strain"][2]
    return timeseries_means(read_timeseries(rundir / "timeseries.txt").window(lo, hi * (1 + 1e-9)), meta)


def write_rows(rows: list[dict], path: str | Path) -> Path:
    """Write rows as CSV to a temporary name, then rename."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fields: list[str] = []
    for r in rows:
        fields += [k for k in r if k not in fields]
    tmp = path.with_name(path.name + ".tmp")
    with open(tmp, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=fields)
        w.writeheader()
        for r in rows:
            w.writerow({k: ("" if isinstance(v, float) and math.isnan(v) else v) for k, v in r.items()})
    tmp.replace(path)
    return path


#: the data files of a run that an analysis reads (grains.txt: LIGGGHTS walls runs)
RUN_INPUTS = ("timeseries.txt", "grains.bin", "grains.txt", "contacts.txt")


def engine_cost(rundir: str | Path) -> dict:
    """The engine's cost per atom-step of a run folder (either engine): the sum of its log's
    "Loop time of T on n procs for S steps with N atoms" lines (every run command of every
    session: all stages, dumps and guards included) over the sum of S N (wall grains count).
    ``us_per_atom_step``: microseconds of loop time (wall clock, as the engine measures it: it
    grows with the machine's load); ``cpu_us_per_atom_step``: the run's CPU seconds (meta.json,
    start-up included) over the same atom-steps (what a shared machine does not inflate).
    None without a log."""
    rundir = Path(rundir)
    log = rundir / "log.lammps"
    if not log.exists():
        return {"loop_seconds": None, "atom_steps": None, "us_per_atom_step": None,
                "cpu_us_per_atom_step": None, "run_commands": 0}
    lines = loops(log.read_text(errors="replace"))
    t = sum(lp.seconds for lp in lines)
    work = sum(lp.atom_steps for lp in lines)
    try:
        cpu = json.loads((rundir / "meta.json").read_text()).get("cpu_seconds")
    except (OSError, ValueError):
        cpu = None
    return {"loop_seconds": t, "atom_steps": work, "us_per_atom_step": 1e6 * t / work if work else None,
            "cpu_us_per_atom_step": 1e6 * cpu / work if work and cpu else None, "run_commands": len(lines)}


def run_provenance(rundir: str | Path, meta: dict, names=RUN_INPUTS) -> dict:
    """What a run folder's analysis is computed from: meta.json's sha256, the scene and deck
    hashes, and each input file (of ``names`` present) with its recorded size and sha256 (the
    sizes are checked now; a file that changed since the run is refused, naming it)."""
    rundir = Path(rundir)
    files = meta.get("files", {})
    inputs = []
    for name in names:
        path = rundir / name
        if not path.exists():
            continue
        rec = files.get(name)
        if rec is None:
            raise RunNotUsable(f"{path}: not recorded in meta.json (a run of an older shearcell?); "
                               "run it again")
        if path.stat().st_size != rec["bytes"]:
            raise RunNotUsable(f"{path}: {path.stat().st_size} bytes, but the run wrote {rec['bytes']}: "
                               "the file changed after the run")
        inputs.append({"path": name, **rec})
    return {"run_meta_sha256": sha256(rundir / "meta.json"), "scene_sha256": meta.get("scene_sha256"),
            "deck_sha256": meta.get("deck_sha256"), "inputs": inputs}


def check_summary(rundir: str | Path, summary: dict) -> None:
    """Refuse a run folder's summary.json that was not computed from the run now in the folder."""
    rundir = Path(rundir)
    prov = summary.get("provenance") or {}
    if "run_meta_sha256" not in prov:
        if prov.get("inputs") is not None:
            return          # an analysis of external dumps: it has no run to match
        raise RunNotUsable(f"{rundir}: summary.json records no provenance (an older analysis); "
                           f"run 'shearcell analyse {rundir}' again")
    if prov["run_meta_sha256"] != sha256(rundir / "meta.json"):
        raise RunNotUsable(f"{rundir}: summary.json was computed from another run than the one in the "
                           f"folder now (meta.json changed); run 'shearcell analyse {rundir}' again")
