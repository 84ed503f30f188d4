"""Results as pandas DataFrames: the one reader of what ``shearcell analyse`` and ``gather`` wrote.

``open_run(folder)`` opens a run folder (or the output folder of an analysis of dumps) and
``open_results(folder)`` a results folder (the gathered ``summary.parquet`` with its runs under
``runs/`` or ``analyses/`` and the report's ``fits.json``). Everything is read on first access
and kept; nothing is recomputed: a DataFrame costs what reading its Parquet file costs. The
folder's analysis is checked once, on first access, by :func:`.integrity.check_outputs` (every
file as the manifest records it), the time series against the run's ``meta.json``.

Naming rule: a value column is named by its observable (``mu``) and its standard error is the
same name with ``_se`` (``mu_se``); a curve's error column likewise (``C`` and ``C_se``). Units
are in ``df.attrs["units"]`` (column -> unit, in the unit system named by
``df.attrs["unit_system"]``); a column without an entry has no unit recorded. Fits are
:class:`Fit` objects, their parameters :class:`Param`.

Errors are :class:`ResultsError` (a :class:`ShearcellError`), naming the file and, for a missing
column or curve, the column and what the file has. Nothing here prints.
"""
from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path

import numpy as np

from .errors import AnalysisError
from .integrity import ANALYSIS_MANIFEST, check_outputs, file_record
from .tables import check_summary, load_meta

#: curve tables an analysis may write (AnalysisResult.write: one Parquet each), and what they hold
CURVES = {
    "correlation": "C(l): the force correlation against distance l (in d), with C_se and the pairs per shell",
    "xi_theta": "xi(theta): the correlation length of pair directions in angular sectors",
    "force_distribution": "P(F): the distribution of F/<F> on a linear and a logarithmic axis ('scale')",
    "error_vs_strain": "standard errors against run length (sampled strain, CPU seconds), measured and predicted",
    "collisions_g": "g at contact before collisions (observable 'collisions')",
}

UNIT_SYSTEM_RUN = "the run's natural units: mean diameter d = 1, grain density rho = 1, imposed P = 1"
UNIT_SYSTEM_DUMPS = "the dumps' own unit system (lengths as in the dumps; d is their mean grain diameter)"

_STRESS = ("P", "P_yy", "tau", "sigma_yx", "Pxx", "Pyy", "Pxy")
_ONE = ("mu", "I", "phi", "Z", "Z_nr", "rattler_fraction", "C", "C_xy", "alpha_l", "beta", "f", "f_x",
        "beta_f", "A", "delta_a", "f0", "f_minus_A", "mu_i", "mu_s", "a0", "PF_tail_decay", "strain",
        "C_frame", "f_frame", "beta_frame", "closure_mean_term", "closure_kinetic_term", "closure_residual",
        "I_imposed", "kappa", "e", "mu_p", "nu_imposed", "F_over_mean", "fraction", "xi_over_xi_el",
        "sampled_strain", "window_start_strain", "f0_slope")
_COUNT = ("N", "N_c", "n_pairs", "n_m", "frames", "frames_dropped", "pairs", "contacts", "dimension")
UNITS = {
    **{k: "stress" for k in _STRESS}, **{k: "1" for k in _ONE}, **{k: "count" for k in _COUNT},
    "gamma_dot": "1/time", "gamma_dot_profile": "1/time", "gamma_dot_imposed": "1/time",
    "u0": "velocity", "T": "velocity^2", "n_c": "length^-D", "V": "length^D", "rho": "mass/length^D",
    "d_mean": "length", "F_mean": "force", "dF_x": "force", "dF_y": "force", "mean_F_y": "force",
    "dl_x": "length", "dl_y": "length", "mean_l_x": "length", "xy": "length", "lx": "length", "ly": "length",
    "xi": "d", "xi_fit": "d", "l": "d", "theta": "radian", "theta0": "radian", "step": "timestep",
    "time": "time", "cpu_seconds": "CPU second", "run_cpu_seconds": "CPU second",
    "analysis_cpu_seconds": "CPU second", "us_per_atom_step": "microsecond", "cpu_us_per_atom_step": "microsecond",
}
# the prefix families of the per-frame table: stress tensors
_PREFIX_UNITS = (("sigc_", "stress"), ("sigk_", "stress"))


def unit_of(name: str) -> str | None:
    """The unit of a column (see the module docstring), None where none is recorded."""
    base = name
    for suffix in ("_se_predicted_err", "_se_predicted", "_se_err", "_se"):
        if name.endswith(suffix) and name != suffix:
            base = name[: -len(suffix)]
            break
    if base in UNITS:
        return UNITS[base]
    for prefix, unit in _PREFIX_UNITS:
        if base.startswith(prefix):
            return unit
    if name.endswith("_n_blocks"):
        return "count"
    return None


class ResultsError(AnalysisError):
    """A results file that is missing, unreadable, or without the column asked for; the
    message names the file (and the column)."""


class MissingCurve(ResultsError, AttributeError):
    """A curve the analysis did not write (an AttributeError too, so ``hasattr`` is False)."""


class MissingColumn(ResultsError, KeyError):
    """A column that a table does not have; the message names the file and lists its columns."""

    def __str__(self) -> str:          # KeyError would quote the message
        return str(self.args[0])


@dataclass(frozen=True)
class Param:
    """A fitted parameter: value, standard error, 95 % interval."""
    value: float
    se: float
    ci95: tuple[float, float]


@dataclass(frozen=True)
class Fit:
    """One fit as the workflow stored it (no refit).

    ``status`` is "determined" or "not determined" (then ``reason`` says why); ``chi2_per_dof``
    is None where the analysis did not record one; ``source`` names the file it was read from."""
    name: str
    status: str
    reason: str
    params: dict[str, Param]
    n: int | None = None
    chi2_per_dof: float | None = None
    interval: str = ""
    correlation: list | None = field(default=None, repr=False)
    source: str = ""

    @property
    def determined(self) -> bool:
        return self.status == "determined"

    def __getitem__(self, name: str) -> Param:
        if name not in self.params:
            raise MissingColumn(f"{self.source}: fit {self.name!r} has no parameter {name!r} "
                                f"(it has {', '.join(self.params) or 'none'})")
        return self.params[name]

    @classmethod
    def from_record(cls, name: str, rec: dict, source: str) -> "Fit":
        """From a fit record of :mod:`.fits` (``fits.json``, ``f0_record``)."""
        params = {k: Param(_float(p.get("value")), _float(p.get("se")),
                           tuple(_float(c) for c in (p.get("ci95") or (math.nan, math.nan))))
                  for k, p in (rec.get("params") or {}).items()}
        chi2 = rec.get("chi2_per_dof")
        return cls(name, rec.get("status") or ("determined" if rec.get("ok") else "not determined"),
                   rec.get("reason") or "", params, rec.get("n"), None if chi2 is None else _float(chi2),
                   rec.get("interval", ""), rec.get("correlation"), source)


def _float(v) -> float:
    try:
        return math.nan if v is None else float(v)
    except (TypeError, ValueError):
        return math.nan


def _arrow(path: Path):
    """A Parquet file as a pyarrow Table (ResultsError naming the file if it cannot be read)."""
    import pyarrow.parquet as pq
    try:
        return pq.read_table(path)
    except FileNotFoundError:
        raise ResultsError(f"{path}: no such file") from None
    except (OSError, ValueError) as exc:   # pyarrow's ArrowInvalid is a ValueError
        raise ResultsError(f"{path}: not a readable Parquet table ({exc})") from None


def _frame(table, source: Path, unit_system: str):
    """A pyarrow Table as a DataFrame with attrs: source, units, unit_system."""
    df = table.to_pandas()
    df.attrs.update(source=str(source), unit_system=unit_system,
                    units={c: u for c in df.columns if (u := unit_of(str(c))) is not None})
    return df


def _column(df, name: str):
    """df[name], or MissingColumn naming the file and listing its columns."""
    if name not in df.columns:
        raise MissingColumn(f"{df.attrs.get('source', 'table')}: no column {name!r} "
                            f"(the file has {', '.join(map(str, df.columns))})")
    return df[name]


class Run:
    """One analysed run folder, read lazily (see the module docstring).

    ``summary`` and ``meta`` are the JSON records; ``observables`` one row per observable
    (value, se, plateau, note, unit); ``frames`` the per-frame table; ``timeseries`` the engine's
    time series (run folders only); each curve of :data:`CURVES` that the analysis wrote is an
    attribute of the same name (``run.correlation``); ``fits`` the run's fits.
    """

    def __init__(self, folder: str | Path):
        self.folder = Path(folder).absolute()
        if not (self.folder / "summary.json").exists() and not (self.folder / "meta.json").exists():
            raise ResultsError(f"{self.folder}: neither a run directory (no meta.json) nor an analysis "
                               "(no summary.json)")
        self._checked = False
        self._tables: dict = {}

    def __repr__(self) -> str:
        return f"Run({str(self.folder)!r})"

    # ---- the records
    def _check(self) -> dict:
        """The manifest of the folder's complete analysis (checked once)."""
        if not self._checked:
            try:
                self._files = check_outputs(self.folder)
            except ResultsError:
                raise
            except AnalysisError as exc:     # one kind of error for everything this module reads
                raise ResultsError(str(exc)) from None
            self._checked = True
        return self._files

    @cached_property
    def _records(self) -> tuple[dict, dict]:
        folder = self.folder
        path = folder / "summary.json"
        if not path.exists():
            load_meta(folder)    # a run's own reason (failed, interrupted) first
            raise ResultsError(f"{folder}: no summary.json (run 'shearcell analyse {folder}' first)")
        self._check()
        try:
            s = json.loads(path.read_text())
        except ValueError as exc:
            raise ResultsError(f"{path}: not valid JSON ({exc})") from None
        if not (folder / "meta.json").exists() and s.get("source") == "dumps":
            return {"name": s["run"], "status": "ok", "source": "dumps", "scene": {"dimension": s["dimension"]},
                    "engine_version": "", "deck_sha256": "", "cpu_seconds": None, "wall_seconds": None,
                    "mpi_ranks": None, "provenance": s.get("provenance")}, s
        meta = load_meta(folder, accept_degraded=(s.get("stability") or {}).get("verdict") == "degraded")
        check_summary(folder, s)
        return meta, s

    @property
    def meta(self) -> dict:
        """meta.json of a run folder (for an analysis of dumps: what its summary knows of its origin)."""
        return self._records[0]

    @property
    def summary(self) -> dict:
        """summary.json."""
        return self._records[1]

    @property
    def name(self) -> str:
        return self.summary["run"]

    @property
    def unit_system(self) -> str:
        return UNIT_SYSTEM_DUMPS if self.summary.get("source") == "dumps" else UNIT_SYSTEM_RUN

    @cached_property
    def observables(self):
        """One row per observable of summary.json: value, se, plateau, note, status, unit."""
        import pandas as pd
        obs = self.summary.get("observables", {})
        df = pd.DataFrame([{"value": _float(v.get("value")), "se": _float(v.get("se")),
                            "plateau": v.get("plateau"), "note": v.get("note", ""),
                            "status": v.get("status", ""), "unit": unit_of(k)} for k, v in obs.items()],
                          index=pd.Index(list(obs), name="observable"),
                          columns=["value", "se", "plateau", "note", "status", "unit"])
        df.attrs.update(source=str(self.folder / "summary.json"), unit_system=self.unit_system)
        return df

    def value(self, name: str) -> tuple[float, float]:
        """(value, standard error) of an observable; MissingColumn names summary.json and what it has."""
        obs = self.summary.get("observables", {})
        if name not in obs:
            why = (self.summary.get("not_computed") or {}).get(name)
            raise MissingColumn(f"{self.folder / 'summary.json'}: no observable {name!r}"
                                + (f" (not computed: {why})" if why else f" (it has {', '.join(obs)})"))
        return _float(obs[name].get("value")), _float(obs[name].get("se"))

    # ---- tables
    def _table_names(self) -> list[str]:
        """Curve tables listed in the manifest (no hashing: for tab completion)."""
        try:
            files = json.loads((self.folder / ANALYSIS_MANIFEST).read_text())["files"]
        except (OSError, ValueError, KeyError, TypeError):
            return []
        return [n[: -len(".parquet")] for n in files if n.endswith(".parquet") and n != "frames.parquet"]

    @property
    def curves(self) -> list[str]:
        """Names of the curve tables this analysis wrote."""
        self._check()
        return self._table_names()

    def arrow(self, name: str):
        """The table ``name`` (frames or a curve) as pyarrow, read once."""
        if name not in self._tables:
            files = self._check()
            fname = f"{name}.parquet"
            if fname not in files:
                have = ", ".join(self._table_names()) or "none"
                # not an AttributeError for frames: a property raising one would hide its message
                cls = ResultsError if name == "frames" else MissingCurve
                raise cls(f"{self.folder}: the analysis wrote no {fname} (its curves: {have})")
            self._tables[name] = _arrow(self.folder / fname)
        return self._tables[name]

    def arrays(self, name: str) -> dict | None:
        """The table ``name`` as {column: numpy array}, or None if the analysis did not write it."""
        if f"{name}.parquet" not in self._check():
            return None
        return {k: np.asarray(v) for k, v in self.arrow(name).to_pydict().items()}

    def table(self, name: str):
        """The table ``name`` (``frames`` or one of :attr:`curves`) as a DataFrame."""
        return _frame(self.arrow(name), self.folder / f"{name}.parquet", self.unit_system)

    @property
    def frames(self):
        """The per-frame table (frames.parquet): one row per analysed frame."""
        return self.table("frames")

    def series(self, name: str):
        """A column of the per-frame table (MissingColumn names frames.parquet and its columns)."""
        return _column(self.frames, name)

    @property
    def timeseries(self):
        """The engine's time series (timeseries.txt, one row per output line), checked against
        the run's meta.json; a run folder only."""
        from .timeseries import read_timeseries
        import pandas as pd
        path = self.folder / "timeseries.txt"
        rec = (self.meta.get("files") or {}).get("timeseries.txt")
        if self.meta.get("source") == "dumps" or rec is None:
            raise ResultsError(f"{self.folder}: no time series (an analysis of dumps has none; "
                               "a run folder records timeseries.txt in its meta.json)")
        if not path.exists():
            raise ResultsError(f"{path}: missing (meta.json records it)")
        if file_record(path) != rec:
            raise ResultsError(f"{path}: differs from the file the run recorded in meta.json")
        ts = read_timeseries(path)
        df = pd.DataFrame(dict(ts.columns))
        df.attrs.update(source=str(path), unit_system=self.unit_system,
                        units={c: u for c in df.columns if (u := unit_of(c)) is not None})
        return df

    # ---- fits
    @cached_property
    def fits(self) -> dict[str, Fit]:
        """The run's fits as stored in summary.json: 'xi_fit' (C ~ exp(-l/xi_fit)), 'xi_theta'
        (xi(theta) = (xi/2pi)(1 - a_0 sin 2(theta - theta_0))), 'PF_tail' (P(F) ~ exp(-k F/<F>)),
        each where the analysis made it. The analysis does not record their chi^2/dof (None)."""
        obs = self.summary.get("observables", {})
        src = str(self.folder / "summary.json")
        out = {}

        def fit(name, keys, rename=None):
            if not all(k in obs for k in keys):
                return
            params, statuses, reasons = {}, set(), []
            for k in keys:
                v, se = _float(obs[k].get("value")), _float(obs[k].get("se"))
                params[(rename or {}).get(k, k)] = Param(v, se, (v - 1.96 * se, v + 1.96 * se))
                st = obs[k].get("status") or "determined"
                if not math.isfinite(v):
                    st = "not determined"
                statuses.add(st)
                if st != "determined":
                    reasons.append(obs[k].get("reason") or obs[k].get("note") or f"{k} is not finite")
            status = "determined" if statuses == {"determined"} else "not determined"
            out[name] = Fit(name, status, "; ".join(dict.fromkeys(reasons)), params, self.summary["frames"]["read"],
                            None, "95 % from the blocked standard error", None, src)

        fit("xi_fit", ("xi_fit",))
        fit("xi_theta", ("a0", "theta0"))
        fit("PF_tail", ("PF_tail_decay",), {"PF_tail_decay": "tail_decay"})
        return out

    # ---- tab completion and curve attributes
    def __dir__(self):
        return sorted(set(super().__dir__()) | set(self._table_names()))

    def __getattr__(self, name: str):
        if name.startswith("_") or "folder" not in self.__dict__:    # (a copy before its __init__)
            raise AttributeError(name)
        if name in CURVES or name in self._table_names():
            return self.table(name)
        raise AttributeError(f"{type(self).__name__!s} has no attribute {name!r}")


def open_run(folder: str | Path) -> Run:
    """A run folder or an analysis folder, read lazily (:class:`Run`)."""
    return Run(folder)


def read_run(folder: str | Path) -> tuple[dict, dict]:
    """(meta, summary) of a run folder or an analysis of dumps, its analysis checked complete."""
    r = Run(folder)
    return r.meta, r.summary


# ---------------------------------------------------------------- the sweep table

def sweep_rows(path: str | Path) -> list[dict]:
    """Rows of a gathered table: the Parquet file (or the one beside a CSV), else the CSV."""
    import csv
    path = Path(path)
    pq_path = path if path.suffix == ".parquet" else path.with_suffix(".parquet")
    if pq_path.exists():
        cols = _arrow(pq_path).to_pydict()
        names = list(cols)
        return [{k: cols[k][i] for k in names} for i in range(len(cols[names[0]]))] if names else []
    if not path.exists():
        raise ResultsError(f"{path}: no sweep table (run 'shearcell gather' first)")
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                if v in ("True", "False"):
                    row[k] = v == "True"
                else:
                    x = _float(v) if v not in ("", "nan") else math.nan
                    row[k] = x if (math.isfinite(x) or v in ("", "nan")) else v
            rows.append(row)
    return rows


RUN_FOLDERS = ("runs", "analyses")     # where the main workflow and the re-analysis put their runs


class Results:
    """A results folder: the sweep table, its runs, the report's fits (see the module docstring).

    ``table`` has one row per run (values ``mu``, errors ``mu_se``; units in ``attrs``);
    ``run(name)`` or ``runs[name]`` a :class:`Run`; ``fits`` the report's fits and ``f0`` the
    sweep's f(A) fit from the table's columns.
    """

    def __init__(self, path: str | Path):
        path = Path(path).absolute()
        if path.is_dir():
            self.folder = path
            self.path = path / "summary.parquet"
            if not self.path.exists() and (path / "summary.csv").exists():
                self.path = path / "summary.csv"
        else:
            self.folder, self.path = path.parent, path
        if not self.path.exists():
            raise ResultsError(f"{self.path}: no sweep table (run 'shearcell gather RUNDIRS -o "
                               f"{self.folder / 'summary.csv'}' first)")

    def __repr__(self) -> str:
        return f"Results({str(self.folder)!r})"

    @cached_property
    def table(self):
        """The sweep table: one row per run, indexed by 0..n-1 with a 'run' column."""
        import pandas as pd
        if self.path.suffix == ".parquet":
            df = _arrow(self.path).to_pandas()
        else:
            df = pd.DataFrame(sweep_rows(self.path))
        sources = set(df["source"]) if "source" in df.columns else {"run"}
        system = (UNIT_SYSTEM_DUMPS if sources == {"dumps"} else UNIT_SYSTEM_RUN if "dumps" not in sources
                  else f"each run's own: runs {UNIT_SYSTEM_RUN}; analyses of dumps {UNIT_SYSTEM_DUMPS}")
        df.attrs.update(source=str(self.path), unit_system=system,
                        units={c: u for c in df.columns if (u := unit_of(str(c))) is not None})
        return df

    def observable(self, name: str):
        """The columns ``run``, ``name`` and ``name_se`` of the table (MissingColumn names the file)."""
        t = self.table
        _column(t, name)
        cols = ["run", name] + ([name + "_se"] if name + "_se" in t.columns else [])
        out = t[cols].copy()
        out.attrs = {**t.attrs, "units": {c: u for c, u in t.attrs["units"].items() if c in cols}}
        return out

    @property
    def names(self) -> list[str]:
        return [str(r) for r in self.table["run"]]

    def _folder_of(self, name: str) -> Path:
        for sub in RUN_FOLDERS:
            d = self.folder / sub / name
            if (d / "summary.json").exists():
                return d
        raise ResultsError(f"{self.folder}: run {name!r} of {self.path.name} has no folder with a summary.json "
                           f"({' or '.join(str(self.folder / s / name) for s in RUN_FOLDERS)})")

    @cached_property
    def runs(self) -> dict[str, Run]:
        """Run name -> :class:`Run`, one per row of the table (each read when first used)."""
        return {n: Run(self._folder_of(n)) for n in self.names}

    def run(self, name: str) -> Run:
        if name not in self.names:
            raise ResultsError(f"{self.path}: no run {name!r} (runs: {', '.join(self.names)})")
        return self.runs[name]

    def curves(self, name: str):
        """One curve of every run that has it, stacked, with a 'run' column."""
        import pandas as pd
        parts = []
        for n, r in self.runs.items():
            if name in r.curves:
                df = r.table(name)
                df.insert(0, "run", n)
                parts.append(df)
        if not parts:
            raise MissingCurve(f"{self.folder}: no run wrote {name}.parquet")
        out = pd.concat(parts, ignore_index=True)
        out.attrs = {k: v for k, v in parts[0].attrs.items() if k != "source"}
        out.attrs["source"] = [p.attrs["source"] for p in parts]
        return out

    @cached_property
    def fits(self) -> dict[str, Fit]:
        """The report's fits (report/fits.json, written by 'shearcell report'); the laws of
        :data:`.fits.LAWS`, f(A), alpha_l, as :class:`Fit` (no refit)."""
        path = self.folder / "report" / "fits.json"
        if not path.exists():
            raise ResultsError(f"{path}: no fits (run 'shearcell report' on these runs; the sweep's f(A) "
                               "is in .f0 without it)")
        try:
            recs = json.loads(path.read_text())
        except ValueError as exc:
            raise ResultsError(f"{path}: not valid JSON ({exc})") from None
        return {k: Fit.from_record(k, v, str(path)) for k, v in recs.items()
                if isinstance(v, dict) and ("params" in v or "status" in v) and k != "closure"}

    @property
    def f0(self) -> Fit:
        """The sweep's f = f_0 + s A fit, as gather stored it in the table's f0 columns."""
        from .fits import f0_record
        rows = self.table.to_dict("records")
        if not rows or "f0_status" not in rows[0]:
            raise MissingColumn(f"{self.path}: no column 'f0_status' (a table not written by shearcell gather)")
        return Fit.from_record("f(A)", f0_record(rows[0]), str(self.path))

def open_results(path: str | Path) -> Results:
    """A results folder (or its summary.parquet / summary.csv), read lazily (:class:`Results`)."""
    return Results(path)
