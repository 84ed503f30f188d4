"""The report: the paper's figures, the talk's measurements, errors against run time, fitted constants.

``build_report(rundirs, outdir, table=...)`` reads the gathered sweep table (``shearcell gather``'s
summary.csv / .parquet: one source of truth for every number: f_0, mu^s, xi/xi_el, ...) and,
for curves only, each run's Parquet tables (C(l), xi(theta), P(F), snapshots, errors against run
length); nothing is recomputed from dumps. Without ``table`` the rows are gathered in memory by
the same function that writes the table. It writes ``outdir/index.html`` (self-contained:
figures embedded as PNG), every figure as PNG and SVG with its data as CSV, and the tables as
CSV. Each figure and table is one function of the :class:`Sweep` (listed in ``FIGURE_FUNCTIONS``
and ``TABLE_FUNCTIONS``), so one can be added without reading the others.
"""
from __future__ import annotations

import base64
import csv
import html
import io
import json
import math
import textwrap
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .analysis.errors import AnalysisError
from .analysis.fits import (LAWS, PUBLISHED, PUBLISHED_LAWS, compare_published, pointwise_published,
                            sweep_fits)
from .analysis.gather import gather_rows, read_analysis
from .analysis.tables import write_rows

MAIN = ["mu", "P_yy", "phi", "Z", "C", "beta", "A", "f", "xi"]


# ---------------------------------------------------------------- inputs

def _num(v) -> float:
    try:
        return math.nan if v is None or v == "" else float(v)
    except (TypeError, ValueError):
        return math.nan


def load_table(path: str | Path) -> list[dict]:
    """Rows of a gathered table: the Parquet file (or the one beside a CSV), else the CSV."""
    path = Path(path)
    pq_path = path if path.suffix == ".parquet" else path.with_suffix(".parquet")
    if pq_path.exists():
        import pyarrow.parquet as pq
        cols = pq.read_table(pq_path).to_pydict()
        names = list(cols)
        return [{k: cols[k][i] for k in names} for i in range(len(cols[names[0]]))] if names else []
    if not path.exists():
        raise AnalysisError(f"{path}: no sweep table (run 'shearcell gather' first)")
    rows = []
    with open(path, newline="") as fh:
        for r in csv.DictReader(fh):
            row = {}
            for k, v in r.items():
                if v in ("True", "False"):
                    row[k] = v == "True"
                else:
                    x = _num(v)
                    row[k] = x if (math.isfinite(x) or v in ("", "nan")) else v
            rows.append(row)
    return rows


def _parquet(path: Path):
    if not path.exists():
        return None
    import pyarrow.parquet as pq
    return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}


@dataclass
class RunFiles:
    """A run folder's curves and facts that the sweep table does not hold."""
    dir: Path
    meta: dict
    summary: dict
    frames: dict | None
    corr: dict | None
    xi_theta: dict | None
    pf: dict | None
    ev: dict | None

    @classmethod
    def read(cls, d: Path) -> "RunFiles":
        return cls(d, read_analysis(d)[0], json.loads((d / "summary.json").read_text()), _parquet(d / "frames.parquet"),
                   _parquet(d / "correlation.parquet"), _parquet(d / "xi_theta.parquet"),
                   _parquet(d / "force_distribution.parquet"), _parquet(d / "error_vs_strain.parquet"))


@dataclass
class Sweep:
    """What every figure and table reads: the gathered rows (sorted by I), the runs' curves, the fits."""
    rows: list[dict]
    runs: dict                      # run name -> RunFiles
    fits: dict
    target: dict
    outdir: Path
    figs: dict = field(default_factory=dict)      # figure name -> base64 PNG
    convergence: dict | None = None               # the convergence study (systematic errors), if found

    def col(self, key) -> np.ndarray:
        return np.array([_num(r.get(key)) for r in self.rows])

    @property
    def I(self) -> np.ndarray:
        return self.col("I")

    @property
    def Igrid(self):
        I = self.I[np.isfinite(self.I) & (self.I > 0)]
        return np.logspace(np.log10(I.min() / 1.5), np.log10(I.max() * 1.5), 200) if len(I) else None

    @property
    def reference(self):
        refs = {r.get("xi_el_reference") for r in self.rows if r.get("xi_el_reference")}
        return next(iter(refs)) if refs else None

    def f0(self) -> dict:
        """The sweep's f_0 as the table holds it (every row carries the same)."""
        r = self.rows[0] if self.rows else {}
        return {k: r.get(k) for k in ("f0", "f0_se", "f0_slope", "f0_slope_se", "f0_status", "f0_reason")}

    def errbar(self, ax, x, key, label, xerr_key=None, **kw):
        y, e = self.col(key), self.col(key + "_se")
        xe = self.col(xerr_key) if xerr_key else None
        ax.errorbar(x, y, yerr=e, xerr=xe, fmt=kw.pop("fmt", "o"), capsize=3, label=label, **kw)

    def law_curve(self, ax, name, **kw):
        res = self.fits.get(name, {})
        if not res.get("ok") or self.Igrid is None:
            return
        p = [v["value"] for v in res["params"].values()]
        ax.plot(self.Igrid, LAWS[name][2](self.Igrid, *p), "-", **kw)

    def published_curve(self, ax, key, **kw):
        if self.Igrid is not None:
            ax.plot(self.Igrid, PUBLISHED_LAWS[key](self.Igrid), ":", color="gray", label="published", **kw)


def _data(sw: Sweep, name: str, cols: list[str], extra: dict | None = None) -> list[dict]:
    """A figure's data: the table's columns it plots, one row per run (written as <name>.csv)."""
    out = [{"run": r.get("run"), **{c: r.get(c) for c in cols}, **(extra or {})} for r in sw.rows]
    write_rows(out, sw.outdir / f"{name}.csv")
    return out


# ---------------------------------------------------------------- figures

def fig1a_mu_of_I(sw: Sweep, plt):
    """Fig. 1a: mu, mu^s = beta f_0 (the sweep's f_0) and mu^i = beta A against I."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    f0 = sw.f0()
    sw.errbar(ax, sw.I, "mu", r"$\mu$", color="k", fmt="s")
    sw.errbar(ax, sw.I, "mu_s", rf"$\mu^s=\beta f_0$ ($f_0$ = {_num(f0['f0']):.3g} of the sweep)", color="tab:blue")
    sw.errbar(ax, sw.I, "mu_i", r"$\mu^i=\beta\mathcal{A}$", color="tab:red")
    sw.law_curve(ax, "mu(I)", color="k", label="fit")
    sw.published_curve(ax, "mu")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\mathcal{I}$")
    ax.set_ylabel("friction")
    ax.legend(fontsize=8)
    _data(sw, "fig1a_mu_of_I", ["I", "I_se", "mu", "mu_se", "mu_s", "mu_s_se", "mu_i", "mu_i_se", "beta", "f0", "f0_se"])
    status = "" if f0["f0_status"] == "determined" else f" (f_0 {f0['f0_status']}: {f0['f0_reason']})"
    return fig, "Fig. 1a: mu, mu^s = beta f_0 and mu^i = beta A against I, with the mu(I) fit and the published law" + status


def fig2a_f_of_A(sw: Sweep, plt):
    """Fig. 2a: f against A (snapshots and run means) with the sweep's f = f_0 + s A; A(I), f(I)."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for name, rf in sw.runs.items():
        fr = rf.frames
        if fr is not None and "f_frame" in fr and "A_frame" in fr:
            ax.plot(fr["A_frame"], fr["f_frame"], ".", ms=2, alpha=0.4)
    A = sw.col("A")
    sw.errbar(ax, A, "f", "run means", xerr_key="A_se", color="k", fmt="s")
    f0 = sw.f0()
    xs = np.linspace(0, np.nanmax(A) * 1.1 if np.isfinite(A).any() else 1, 50)
    if math.isfinite(_num(f0["f0"])):
        ax.plot(xs, _num(f0["f0"]) + _num(f0["f0_slope"]) * xs, "k-",
                label=f"f = {_num(f0['f0']):.3f}({_num(f0['f0_se']):.2g}) + {_num(f0['f0_slope']):.2f} A"
                + ("" if f0["f0_status"] == "determined" else " (not determined)"))
    ax.plot(xs, PUBLISHED["f_0"] + xs, ":", color="gray", label="published f = 1.1 + A")
    ax.set_xlabel(r"$\mathcal{A}$")
    ax.set_ylabel(r"$f=\delta F_y/(P d^{D-1})$")
    ax.legend(fontsize=8)
    sw.errbar(ax2, sw.I, "A", r"$\mathcal{A}$", color="tab:red")
    sw.errbar(ax2, sw.I, "f", r"$f$", color="tab:blue")
    sw.law_curve(ax2, "A(I)", color="tab:red")
    sw.published_curve(ax2, "A")
    ax2.set_xlabel(r"$\mathcal{I}$")
    ax2.legend(fontsize=8)
    _data(sw, "fig2a_f_of_A", ["I", "A", "A_se", "f", "f_se", "cov_f_A", "f0", "f0_se", "f0_slope", "f0_slope_se",
                               "f0_status"])
    return fig, "Fig. 2a: f against A (snapshots and run means) with the sweep's f = f_0 + s A; A(I) and f(I)"


def fig3a_beta_of_I(sw: Sweep, plt):
    """Fig. 3a: beta, phi, Z and C against I, with the fits and the published phi(I), Z(I), C(I)."""
    fig, axs = plt.subplots(2, 2, figsize=(9, 7))
    f0 = sw.f0()
    for ax, key, law, lab in [(axs[0, 0], "beta", None, r"$\beta$"), (axs[0, 1], "phi", "phi(I)", r"$\phi$"),
                              (axs[1, 0], "Z", "Z(I)", r"$Z$"), (axs[1, 1], "C", "C(I)", r"$C$")]:
        sw.errbar(ax, sw.I, key, lab, color="k")
        if law:
            sw.law_curve(ax, law, color="k", label="fit")
            sw.published_curve(ax, key)
        if key == "beta" and math.isfinite(_num(f0["f0"])):
            ax.plot(sw.I, sw.col("mu") / (_num(f0["f0"]) + _num(f0["f0_slope"]) * sw.col("A")), "x",
                    color="tab:green", label=r"$\mu/(f_0+s\mathcal{A})$")
        ax.set_xscale("log")
        ax.set_xlabel(r"$\mathcal{I}$")
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    _data(sw, "fig3a_beta_of_I", ["I", "beta", "beta_se", "phi", "phi_se", "Z", "Z_se", "C", "C_se", "mu", "A", "f0",
                                  "f0_slope"])
    return fig, "Fig. 3a: beta against I (x: mu/(f_0 + s A)), phi, Z and C against I with their fits and the published laws"


def correlation_length(sw: Sweep, plt):
    """The talk: C(l) of each run, xi against I and, when a reference run is named, xi/xi_el."""
    ref = sw.reference
    fig, axs = plt.subplots(1, 3 if ref else 2, figsize=(13 if ref else 9, 4))
    ax, ax2 = axs[0], axs[1]
    for name, rf in sw.runs.items():
        c = rf.corr
        if c is not None:
            ax.errorbar(c["l"], c["C"], yerr=c.get("C_se"), ms=2, fmt=".-", label=name)
    ax.axhline(0, color="gray", lw=0.5)
    ax.set_xlabel(r"$\ell/d$")
    ax.set_ylabel(r"$C(\ell)$")
    ax.legend(fontsize=7)
    sw.errbar(ax2, sw.I, "xi", r"$\xi$", color="k")
    ax2.set_xscale("log")
    ax2.set_xlabel(r"$\mathcal{I}$")
    ax2.set_ylabel(r"$\xi/d$")
    if ref and not _has(sw, "xi_over_xi_el"):
        axs[2].text(0.5, 0.5, "\n".join(textwrap.wrap(_xi_el_not_determined(sw) or "no xi/xi_el", 40)),
                    ha="center", va="center", transform=axs[2].transAxes, fontsize=7)
    elif ref:
        sw.errbar(axs[2], sw.I, "xi_over_xi_el", rf"$\xi/\xi_{{el}}$ (reference {ref})", color="tab:blue")
        axs[2].axhline(1, color="gray", lw=0.5)
        axs[2].set_xscale("log")
        axs[2].set_xlabel(r"$\mathcal{I}$")
        axs[2].set_ylabel(r"$\xi/\xi_{el}$")
        axs[2].legend(fontsize=7)
    _data(sw, "correlation_length", ["I", "xi", "xi_se", "xi_fit", "xi_range", "xi_status", "xi_over_xi_el",
                                     "xi_over_xi_el_se", "xi_over_xi_el_status", "xi_el_reference"])
    tail = (f"; xi/xi_el against the reference run {ref}" if ref else
            "; no reference run named, so no xi/xi_el (shearcell gather --reference RUN)")
    el = _xi_el_not_determined(sw)
    if el:
        tail += f"; xi/xi_el {el}"
    undet = [str(r.get("run")) for r in sw.rows if str(r.get("xi_status") or "").startswith("not determined")]
    if undet:
        tail += f"; xi not determined (too few correlation shells with enough pairs) in {', '.join(undet)}"
    open_ = [str(r.get("run")) for r in sw.rows if r.get("xi_range") == "l_max"]
    if open_:
        tail += f"; C has no zero below l_max in {', '.join(open_)}: there xi is integrated to l_max and depends on it"
    return fig, "C(l) of force magnitudes and xi against I" + tail


def xi_theta(sw: Sweep, plt):
    """xi(theta) of each run with the fit (xi/2pi)(1 - a_0 sin 2(theta - theta_0))."""
    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    by_run = {r.get("run"): r for r in sw.rows}
    for name, rf in sw.runs.items():
        xt = rf.xi_theta
        if xt is None:
            continue
        th = np.concatenate([xt["theta"], xt["theta"] + np.pi])
        xi = np.concatenate([xt["xi"], xt["xi"]])
        line, = ax.plot(th, xi, "o", ms=3, label=name)
        a0, t0 = _num(by_run.get(name, {}).get("a0")), _num(by_run.get(name, {}).get("theta0"))
        if math.isfinite(a0) and math.isfinite(t0):
            t = np.linspace(0, 2 * np.pi, 200)
            ax.plot(t, np.nanmean(xt["xi"]) * (1 - a0 * np.sin(2 * (t - t0))), "-", color=line.get_color(), lw=0.8)
    ax.set_title(r"$\xi(\theta)$ and $(\xi/2\pi)(1-a_0\sin 2(\theta-\theta_0))$", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    _data(sw, "xi_theta", ["a0", "a0_se", "theta0", "theta0_se"])
    return fig, "xi(theta) with the fit (xi/2pi)(1 - a_0 sin 2(theta - theta_0))"


def force_distribution(sw: Sweep, plt):
    """P(F/<F>) on linear and logarithmic axes, with the tail constant and its error."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    by_run = {r.get("run"): r for r in sw.rows}
    for name, rf in sw.runs.items():
        pf = rf.pf
        if pf is None:
            continue
        lin = pf["scale"] == "linear"
        r = by_run.get(name, {})
        ax.plot(pf["F_over_mean"][lin], pf["P"][lin], ".-", ms=3,
                label=f"{name}: tail {_num(r.get('PF_tail_decay')):.3f}({_num(r.get('PF_tail_decay_se')):.1g})")
        ax2.loglog(pf["F_over_mean"][~lin], np.where(pf["P"][~lin] > 0, pf["P"][~lin], np.nan), ".-", ms=3)
    ax.set_yscale("log")
    ax.set_xlabel(r"$F/\langle F\rangle$")
    ax.set_ylabel(r"$P(F)$")
    ax2.set_xlabel(r"$F/\langle F\rangle$")
    ax.legend(fontsize=7)
    _data(sw, "force_distribution", ["PF_has_peak", "PF_peak_F_over_mean", "PF_tail_decay", "PF_tail_decay_se"])
    return fig, "P(F/<F>) on linear and logarithmic axes; legend: the tail constant x_tail of P ~ exp(-x/x_tail) and its error"


def _prediction(rf: RunFiles, key: str):
    return (rf.summary.get("error_prediction") or {}).get(key)


def _error_panel(ax, sw: Sweep, key: str, x: str = "sampled_strain"):
    """Relative SE of ``key`` against sampled strain (or shear-stage CPU seconds): each run's
    measured prefixes (error bars: the error of the error) and its prediction with its band."""
    by_run = {r.get("run"): r for r in sw.rows}
    for name, rf in sw.runs.items():
        ev, val = rf.ev, abs(_num(by_run.get(name, {}).get(key)))
        if ev is None or x not in ev or f"{key}_se" not in ev or not val:
            continue
        xs = ev[x]
        eb = ax.errorbar(xs, ev[f"{key}_se"] / val, yerr=ev[f"{key}_se_err"] / val, fmt="o", ms=3, capsize=2,
                         label=name)
        color = eb[0].get_color()
        p, cost = _prediction(rf, key), rf.summary.get("cost", {})
        if p and p.get("strain_per_frame") and (x == "sampled_strain" or "cpu_seconds_per_strain" in cost):
            # the prediction from a quarter of the shortest prefix to past the target's run length
            t = sw.target.get(key)
            s_need = 2 * p["tau_int_frames"] * p["var_per_frame"] * p["strain_per_frame"] / (t * val) ** 2 if t else 0
            s_lo = 0.25 * float(np.nanmin(ev["sampled_strain"]))
            s_hi = 1.5 * max(float(np.nanmax(ev["sampled_strain"])), s_need)
            grid = np.geomspace(s_lo, s_hi, 60)
            pred = np.sqrt(2 * p["tau_int_frames"] * p["var_per_frame"] * p["strain_per_frame"] / grid) / val
            band = pred * 0.5 * p["tau_int_se"] / p["tau_int_frames"]
            gx = grid if x == "sampled_strain" else cost.get("cpu_seconds_before_window", 0.0) + cost["cpu_seconds_per_strain"] * grid
            ax.plot(gx, pred, "-", color=color, lw=1)
            ax.fill_between(gx, pred - band, pred + band, color=color, alpha=0.15, lw=0)
    ax.set_xscale("log")
    ax.set_yscale("log")
    ax.axhline(sw.target.get(key, math.nan), color="gray", ls=":", lw=1)


def error_vs_strain_all(sw: Sweep, plt):
    """Every main observable's relative standard error against the sampled strain."""
    fig, axs = plt.subplots(3, 3, figsize=(11, 9), sharex=True)
    for a, key in zip(axs.ravel(), MAIN):
        _error_panel(a, sw, key)
        a.set_title(key, fontsize=9)
    for a in axs[-1]:
        a.set_xlabel("sampled strain")
    for a in axs[:, 0]:
        a.set_ylabel("relative standard error")
    axs[0, 0].legend(fontsize=6)
    return fig, ("relative standard error of each main observable against the sampled strain: points are the first "
                 "part of the window (error bars: the error of the error), lines the prediction "
                 "sqrt(2 tau_int var / n) of the whole window with the band its tau_int uncertainty gives")


def error_vs_cost(sw: Sweep, plt):
    """mu's relative standard error against sampled strain and against shear-stage CPU seconds."""
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    _error_panel(ax, sw, "mu", "sampled_strain")
    _error_panel(ax2, sw, "mu", "cpu_seconds")
    for a in (ax, ax2):
        a.set_ylabel(r"relative standard error of $\mu$")
    ax.set_xlabel("sampled strain")
    ax2.set_xlabel("shear-stage CPU seconds (compression apart)")
    ax.legend(fontsize=7)
    return fig, ("relative standard error of mu against sampled strain and against the shear stage's CPU seconds "
                 "(measured prefixes and the prediction from the whole window)")


def sweep_cost(sw: Sweep, plt):
    """Each run's cost against the relative error of its mu."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for r in sw.rows:
        mu, se, cpu = _num(r.get("mu")), _num(r.get("mu_se")), _num(r.get("run_cpu_seconds"))
        rel = se / abs(mu) if mu else math.nan
        ax.loglog(cpu, rel, "o")
        ax.annotate(str(r.get("run")), (cpu, rel), fontsize=7)
    ax.set_xlabel("run CPU seconds")
    ax.set_ylabel(r"relative standard error of $\mu$")
    return fig, "cost of each point against its error"


FIGURE_FUNCTIONS = [fig1a_mu_of_I, fig2a_f_of_A, fig3a_beta_of_I, correlation_length, xi_theta,
                    force_distribution, error_vs_strain_all, error_vs_cost, sweep_cost]
FIGURES = [f.__name__ for f in FIGURE_FUNCTIONS]


# ---------------------------------------------------------------- tables

def table_runs(sw: Sweep) -> list[dict]:
    return [{k: r.get(k) for k in ["run", "geometry", "engine", "region", "I", "I_se", "mu", "mu_se", "phi", "Z", "C", "beta", "f", "A", "mu_s",
                                   "mu_s_se", "mu_i", "mu_i_se", "xi", "xi_se", "xi_range", "xi_status", "steady_verdict",
                                   "lower_bound_errors"]} for r in sw.rows]


def table_published(sw: Sweep) -> list[dict]:
    return compare_published(sw.fits)


def table_pointwise(sw: Sweep) -> list[dict]:
    return pointwise_published(sw.rows)


def table_systematic(sw: Sweep) -> list[dict]:
    """Each run's statistical error beside the systematic error of its dt/t_c and kappa, read
    from the convergence study (shearcell.analysis.systematic); settings outside it are said to be."""
    from .analysis.systematic import systematic_rows
    by_run = {r.get("run"): r for r in sw.rows}
    out = []
    for name, rf in sw.runs.items():
        r = by_run.get(name, {})
        stats = {k: (_num(r.get(k)), _num(r.get(k + "_se"))) for k in ("mu", "phi", "Z", "C", "f", "A")}
        out += systematic_rows(name, rf.meta, stats, sw.convergence, rf.summary.get("stability"))
    return out


def table_error_vs_cost(sw: Sweep) -> list[dict]:
    out = []
    for name, rf in sw.runs.items():
        ev = rf.ev
        if ev is None or "frames" not in ev:
            continue
        for i in range(len(ev["frames"])):
            out.append({"run": name, **{k: ev[k][i] for k in ev}})
    return out


def table_error_prediction(sw: Sweep) -> list[dict]:
    out = []
    for name, rf in sw.runs.items():
        for key, p in (rf.summary.get("error_prediction") or {}).items():
            out.append({"run": name, "observable": key, **p})
    return out


def table_run_length_for_target(sw: Sweep) -> list[dict]:
    """Sampled strain and shear-stage CPU seconds to reach each target relative error, from the
    prediction SE(strain) = sqrt(2 tau_int var delta / strain) (delta: strain per frame); the
    uncertainty from tau_int's. The compression's CPU seconds are a fixed cost apart."""
    by_run = {r.get("run"): r for r in sw.rows}
    out = []
    for name, rf in sw.runs.items():
        cost = rf.summary.get("cost", {})
        r = by_run.get(name, {})
        for key, t in sw.target.items():
            p, val = _prediction(rf, key), abs(_num(r.get(key)))
            row = {"run": name, "observable": key, "target_relative_error": t,
                   "relative_error_now": _num(r.get(key + "_se")) / val if val else math.nan,
                   "sampled_strain_now": _num(r.get("sampled_strain")), "strain_needed": math.nan,
                   "strain_needed_err": math.nan, "cpu_seconds_shear_needed": math.nan,
                   "cpu_seconds_compression": cost.get("cpu_seconds_compression", math.nan),
                   "tau_int_converged": None}
            if p and val and p.get("strain_per_frame") and p["tau_int_frames"] > 0:
                strain = 2 * p["tau_int_frames"] * p["var_per_frame"] * p["strain_per_frame"] / (t * val) ** 2
                row.update(strain_needed=strain, strain_needed_err=strain * p["tau_int_se"] / p["tau_int_frames"],
                           tau_int_converged=p["converged"])
                if "cpu_seconds_per_strain" in cost:
                    row["cpu_seconds_shear_needed"] = (cost.get("cpu_seconds_before_window", 0.0)
                                                       + cost["cpu_seconds_per_strain"] * strain)
            out.append(row)
    return out


def table_provenance(sw: Sweep) -> list[dict]:
    by_run = {r.get("run"): r for r in sw.rows}
    out = []
    for name, rf in sw.runs.items():
        r, m = by_run.get(name, {}), rf.meta
        out.append({"run": name, "engine_version": m["engine_version"], "deck_sha256": m["deck_sha256"],
                    "seed": m["scene"].get("seed"), "mpi_ranks": m["mpi_ranks"], "run_cpu_seconds": m["cpu_seconds"],
                    "cpu_seconds_compression": rf.summary.get("cost", {}).get("cpu_seconds_compression"),
                    "wall_seconds": m["wall_seconds"], "steady": r.get("steady"), "verdict": r.get("steady_verdict"),
                    "window_start_strain": r.get("window_start_strain"), "sampled_strain": r.get("sampled_strain"),
                    "restarts": len(m.get("restarts") or []), "source": m.get("source", "run"),
                    "inputs": "; ".join(f"{i['path']} ({i['bytes']} bytes, sha256 {i['sha256']})" for i in
                                        (rf.summary.get("provenance") or {}).get("inputs", []))})
    return out


TABLE_FUNCTIONS = {"runs": table_runs, "published": table_published, "pointwise": table_pointwise,
                   "sweep": lambda sw: sw.rows, "systematic": table_systematic, "error_vs_cost": table_error_vs_cost,
                   "error_prediction": table_error_prediction,
                   "run_length_for_target": table_run_length_for_target, "provenance": table_provenance}


# ---------------------------------------------------------------- page

def _finite(x):
    """JSON-safe: non-finite floats become null."""
    if isinstance(x, dict):
        return {k: _finite(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_finite(v) for v in x]
    if isinstance(x, (float, np.floating)):
        return float(x) if math.isfinite(x) else None
    if isinstance(x, np.integer):
        return int(x)
    return x


def _save(sw: Sweep, fig, name: str, plt) -> None:
    from matplotlib.ticker import NullFormatter
    for a in fig.axes:
        if a.get_xscale() == "log":
            a.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    (sw.outdir / f"{name}.png").write_bytes(buf.getvalue())
    fig.savefig(sw.outdir / f"{name}.svg")
    plt.close(fig)
    sw.figs[name] = base64.b64encode(buf.getvalue()).decode()


def _tab(rows, cols) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = ""
    for r in rows:
        cells = []
        for c in cols:
            v = r.get(c, "")
            v = "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v
            cells.append(f"<td>{v:.4g}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>")
        body += "<tr>" + "".join(cells) + "</tr>"
    return f"<table><tr>{head}</tr>{body}</table>"


def _img(sw: Sweep, name: str, caption: str) -> str:
    return (f'<figure id="{name}"><img alt="{name}" src="data:image/png;base64,{sw.figs[name]}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _page(sw: Sweep, captions: dict, tables: dict, extra: str = "", lois: str = "") -> str:
    f0 = sw.f0()
    f0_line = (f"f_0 = {_num(f0['f0']):.4g} ± {_num(f0['f0_se']):.2g} (slope {_num(f0['f0_slope']):.3g}), "
               f"{f0['f0_status']}{': ' + str(f0['f0_reason']) if f0['f0_reason'] else ''}")
    lb = [r for r in sw.rows if r.get("lower_bound_errors")]
    lb_text = ("".join(f"<li>{html.escape(str(r['run']))}: {html.escape(str(r['lower_bound_errors']))}</li>" for r in lb)
               or "<li>none</li>")
    und = [f"{k}: {v.get('reason')}" for k, v in sw.fits.items() if not v.get("ok")]
    und_text = "".join(f"<li>{html.escape(u)}</li>" for u in und) or "<li>none</li>"
    fam = next((v for v in sw.fits.values() if v.get("runs_left_out")), None)
    family_text = ("" if fam is None else
                   f" The laws are fitted over one family, {html.escape(fam['family'])}; left out (see the engines "
                   f"section): {html.escape(', '.join(fam['runs_left_out']))}.")
    return f"""<!doctype html><html><head><meta charset="utf-8"><title>shearcell report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px}}figure{{display:inline-block;margin:8px}}img{{max-width:100%}}</style>
</head><body><h1>shearcell report</h1>
<p>{len(sw.rows)} runs, read from the gathered sweep table. Every value carries a standard error from blocks sized
by reblocking; fits are weighted by those errors with 95 % intervals from the fit covariance; runs without a
steady state are shown but not fitted. The sweep's {html.escape(f0_line)}: the one f_0 of the table, the fits and
every figure.{family_text}</p>
<p>Errors that are lower bounds (no reblocking plateau):</p><ul>{lb_text}</ul>
<h2>Runs</h2>{_tab(tables["runs"], list(tables["runs"][0]) if tables["runs"] else [])}
{_systematic_html(sw, tables["systematic"])}
<h2>The paper (Macaulay &amp; Rognon)</h2>
{_img(sw, "fig1a_mu_of_I", captions["fig1a_mu_of_I"])}
{_img(sw, "fig2a_f_of_A", captions["fig2a_f_of_A"])}
{_img(sw, "fig3a_beta_of_I", captions["fig3a_beta_of_I"])}
<h2>Fitted constants against the published ones</h2>
<p>A ratio is given only for a determined fit. Fits not determined:</p><ul>{und_text}</ul>
{_tab(tables["published"], ["law", "constant", "value", "se", "ci95_low", "ci95_high", "published", "status", "ratio",
                             "ratio_se", "expected", "ratio_to_expected", "note"])}
<h2>The data against the published laws at the measured I (no fitting)</h2>
{_tab(tables["pointwise"], ["run", "I", "quantity", "value", "se", "published_law", "published_at_I", "ratio",
                             "ratio_se", "note"])}
<h2>The talk (Lois, Lemaitre &amp; Carlson)</h2>
{_img(sw, "correlation_length", captions["correlation_length"])}
{_img(sw, "xi_theta", captions["xi_theta"])}
{_img(sw, "force_distribution", captions["force_distribution"])}
{lois}
<h2>Error against run time</h2>
{_img(sw, "error_vs_strain_all", captions["error_vs_strain_all"])}
{_img(sw, "error_vs_cost", captions["error_vs_cost"])}
{_img(sw, "sweep_cost", captions["sweep_cost"])}
<p>Sampled strain and shear-stage CPU seconds predicted to reach the target error, from the whole window's
integrated autocorrelation time (SE = sqrt(2 tau_int var delta / strain)); CPU = the shear stage before the window
plus the measured cost per strain; the compression is a fixed cost apart.</p>
{_tab(tables["run_length_for_target"], list(tables["run_length_for_target"][0]) if tables["run_length_for_target"] else [])}
{extra}
<h2>Provenance</h2>{_tab(tables["provenance"], list(tables["provenance"][0]) if tables["provenance"] else [])}
</body></html>"""


def _systematic_html(sw: Sweep, rows: list[dict]) -> str:
    """The systematic error of each run's settings next to its statistical error."""
    conv = sw.convergence
    src = (f"the convergence study {html.escape(conv['_path'])} ({html.escape(str(conv.get('command')))}, "
           f"{html.escape(str(conv.get('date')))})" if conv else "no convergence study (python bench/bench_convergence.py)")
    degraded = [f"<li><b>{html.escape(n)}</b>: {html.escape(str(rf.summary['stability'].get('reason')))}</li>"
                for n, rf in sw.runs.items() if (rf.summary.get("stability") or {}).get("verdict") == "degraded"]
    warn = (f"<p><b>Runs at a degraded step</b> (forced past the stable limit; shown only because their analysis "
            f"was explicitly accepted, their numbers are not trustworthy):</p><ul>{''.join(degraded)}</ul>"
            if degraded else "")
    cols = ["run", "observable", "value", "se", "dt_over_tc", "kappa", "dt_shift", "dt_shift_se", "kappa_shift",
            "kappa_shift_se", "within_study", "statement"]
    return (f"<h2>Systematic error of the settings</h2><p>Statistical error (se: blocked standard error) beside the "
            f"systematic error of the run's time step and stiffness, from {src}: the shift of each observable from "
            "its dt -> 0 limit (the study's smallest step) and from its stiffest kappa, with the standard error of "
            "that difference. A run whose settings or flow lie outside the study is marked OUTSIDE: its systematic "
            f"error is not measured.</p>{warn}{_tab(rows, cols)}")


def build_report(rundirs, outdir: str | Path, target: dict | None = None, reference: str | None = None,
                 table: str | Path | None = None, convergence: str | Path | None = None) -> Path:
    """Write the report of a sweep; ``table`` is the gathered summary.csv / .parquet (without it the
    rows are gathered in memory, with ``reference`` naming the xi_el run); ``convergence`` the
    convergence study (default: bench/results/convergence.json, :mod:`shearcell.analysis.systematic`)."""
    from .analysis.systematic import load_convergence
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    rundirs = [Path(d) for d in rundirs]
    rows = load_table(table) if table is not None else gather_rows(rundirs, reference)
    files = {}
    for d in rundirs:
        rf = RunFiles.read(d)
        files[rf.summary["run"]] = rf
    missing = [r.get("run") for r in rows if r.get("run") not in files]
    if missing:
        raise AnalysisError(f"the sweep table names runs that are not among the run folders: {', '.join(map(str, missing))}")
    rows = sorted(rows, key=lambda r: (_num(r.get("I")) if math.isfinite(_num(r.get("I"))) else math.inf))
    runs = {r["run"]: files[r["run"]] for r in rows}
    sw = Sweep(rows, runs, sweep_fits(rows), target or {"mu": 0.02}, outdir, convergence=load_convergence(convergence))
    captions = {}
    for fn in FIGURE_FUNCTIONS:
        fig, captions[fn.__name__] = fn(sw, plt)
        _save(sw, fig, fn.__name__, plt)
    tables = {name: fn(sw) for name, fn in TABLE_FUNCTIONS.items()}
    for name, t in tables.items():
        write_rows(t, outdir / f"{name}.csv")
    engines = engines_of_sweep(sw)
    if engines is not None:         # a walls run or another engine in the sweep: its runs side by side
        write_rows(table_engines(engines), outdir / "engines.csv")
    tmp = outdir / "fits.json.tmp"
    tmp.write_text(json.dumps(_finite(sw.fits), indent=2) + "\n")
    tmp.replace(outdir / "fits.json")
    page = _page(sw, captions, tables, engines_section(engines) if engines is not None else "",
                 lois_section(sw, plt))
    tmp = outdir / "index.html.tmp"
    tmp.write_text(page)
    tmp.replace(outdir / "index.html")
    return outdir / "index.html"


# ---------------------------------------------------------------- Lois's measurements (issue 13)

#: the talk's anisotropy of xi(theta) (a_0, theta_0 in degrees)
TALK_A0, TALK_THETA0_DEG = 0.21, 0.75


def _xi_el_not_determined(sw: Sweep) -> str | None:
    from .analysis.lois import xi_el_not_determined
    return xi_el_not_determined(sw.rows)


def _has(sw: Sweep, key: str) -> bool:
    return bool(np.isfinite(sw.col(key)).any())


def _x_nu(sw: Sweep) -> np.ndarray:
    nu = sw.col("nu_imposed")
    return np.where(np.isfinite(nu), nu, sw.col("phi"))


def lois_section(sw: Sweep, plt) -> str:
    """The talk's measurements at fixed nu (HTML with its figures), or "" when the sweep has none
    of the needed observables (collisions, correlations with a reference run, force distribution).

    Figures: xi/xi_el against nu and 1 - e; the P(F) peak position against nu and P(F) of each run;
    a_0 and theta_0 against nu beside the talk's 0.21 and 0.75 deg; the pressure model, measured
    against predicted; z_I and G against nu; the STZ steady state with its fit; measured pressure
    and shear stress against nu beside Enskog (measured and closed-form g0). Tables: the pressure
    model per run, the STZ constants, the molecular-chaos test per run.
    """
    from .analysis.lois import pressure_model_test, stz_columns, stz_fit, stz_law
    have_cw, have_xi = _has(sw, "p_bc"), _has(sw, "xi_over_xi_el")
    if not (have_cw or have_xi or _has(sw, "a0") or _xi_el_not_determined(sw)):
        return ""
    nu, e = _x_nu(sw), sw.col("e")
    parts = ["<h2>Lois's measurements</h2><p>Against nu: the imposed packing fraction, or the measured phi "
             "of a pressure-controlled run.</p>"]

    def fig_done(fig, name, caption):
        _save(sw, fig, name, plt)
        parts.append(_img(sw, name, caption))

    if have_xi:
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        sc = a.scatter(nu, sw.col("xi_over_xi_el"), c=e, cmap="viridis", zorder=3)
        a.errorbar(nu, sw.col("xi_over_xi_el"), yerr=sw.col("xi_over_xi_el_se"), fmt="none", ecolor="gray")
        fig.colorbar(sc, ax=a, label="e")
        a.axhline(1, color="gray", lw=0.5)
        a.set_xlabel(r"$\nu$")
        a.set_ylabel(r"$\xi/\xi_{el}$")
        sc = b.scatter(1 - e, sw.col("xi_over_xi_el"), c=nu, cmap="plasma", zorder=3)
        b.errorbar(1 - e, sw.col("xi_over_xi_el"), yerr=sw.col("xi_over_xi_el_se"), fmt="none", ecolor="gray")
        fig.colorbar(sc, ax=b, label=r"$\nu$")
        b.set_xlabel("1 - e")
        b.axhline(1, color="gray", lw=0.5)
        _data(sw, "lois_xi", ["nu_imposed", "e", "xi", "xi_se", "xi_over_xi_el", "xi_over_xi_el_se", "xi_el_reference"])
        fig_done(fig, "lois_xi", f"xi/xi_el against nu (colour: e) and against 1 - e (colour: nu); reference run {sw.reference}")
    elif _xi_el_not_determined(sw):
        parts.append(f"<p>xi/xi_el: {html.escape(_xi_el_not_determined(sw))}; no xi/xi_el figure.</p>")
    if _has(sw, "PF_peak_F_over_mean") or any(rf.pf is not None for rf in sw.runs.values()):
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        peak = np.array([_num(r.get("PF_peak_F_over_mean")) if r.get("PF_has_peak") in (True, "True", 1) else 0.0
                         for r in sw.rows])
        a.plot(nu, peak, "o")
        a.set_xlabel(r"$\nu$")
        a.set_ylabel(r"peak of $P(F)$ at $F/\langle F\rangle$ (0: none)")
        order = np.argsort(nu)
        cmap = plt.get_cmap("plasma")
        for k, i in enumerate(order):
            rf = sw.runs[sw.rows[i]["run"]]
            if rf.pf is None:
                continue
            lin = rf.pf["scale"] == "linear"
            b.plot(rf.pf["F_over_mean"][lin], rf.pf["P"][lin], "-", color=cmap(k / max(len(order) - 1, 1)),
                   label=f"nu = {nu[i]:.3g}, e = {e[i]:.2g}")
        b.set_xlabel(r"$F/\langle F\rangle$")
        b.set_ylabel(r"$P(F)$")
        b.legend(fontsize=6)
        _data(sw, "lois_pf_peak", ["nu_imposed", "e", "PF_has_peak", "PF_peak_F_over_mean", "PF_tail_decay"])
        fig_done(fig, "lois_pf_peak", "P(F): the peak (jamming signature) against nu, and P(F/<F>) of every run (linear axes)")
    if _has(sw, "a0"):
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        a.errorbar(nu, sw.col("a0"), yerr=sw.col("a0_se"), fmt="o")
        a.axhline(TALK_A0, color="gray", ls=":", label=f"talk: {TALK_A0}")
        a.set_ylabel(r"$a_0$")
        b.errorbar(nu, np.degrees(sw.col("theta0")), yerr=np.degrees(sw.col("theta0_se")), fmt="o")
        b.axhline(TALK_THETA0_DEG, color="gray", ls=":", label=f"talk: {TALK_THETA0_DEG} deg")
        b.set_ylabel(r"$\theta_0$ (deg)")
        for ax in (a, b):
            ax.set_xlabel(r"$\nu$")
            ax.legend(fontsize=7)
        _data(sw, "lois_anisotropy", ["nu_imposed", "e", "a0", "a0_se", "theta0", "theta0_se"],
              {"talk_a0": TALK_A0, "talk_theta0_deg": TALK_THETA0_DEG})
        fig_done(fig, "lois_anisotropy", f"anisotropy of xi(theta): a_0 and theta_0 against nu, beside the talk's "
                                          f"a_0 = {TALK_A0} and theta_0 = {TALK_THETA0_DEG} deg")
    tables = ""
    if have_cw:
        pm = pressure_model_test(sw.rows)
        write_rows(pm["runs"], sw.outdir / "lois_pressure_model.csv")
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        if pm["runs"]:
            m = np.array([[p["predicted"], p["predicted_se"], p["measured"], p["measured_se"]] for p in pm["runs"]])
            a.errorbar(m[:, 0], m[:, 2], xerr=m[:, 1], yerr=m[:, 3], fmt="o")
            lim = [min(0.0, np.nanmin(m[:, [0, 2]])), np.nanmax(m[:, [0, 2]]) * 1.1 + 1e-9]
            a.plot(lim, lim, "k:", lw=0.8)
        else:
            a.text(0.5, 0.5, "not tested:\n" + "\n".join(textwrap.wrap(str(pm.get("reason", "")), 40)),
                   ha="center", va="center", transform=a.transAxes, fontsize=7)
        a.set_xlabel(r"$2(G-G^{\xi/\xi_{el}})/(1-G)$")
        a.set_ylabel(r"$(p^s-p^{bc})/p^{bc}$")
        sw.errbar(b, nu, "z_I", r"$z_I$", color="k")
        sw.errbar(b, nu, "G", r"$G=\alpha(z_I-1)$", color="tab:blue")
        b.set_xlabel(r"$\nu$")
        b.legend(fontsize=7)
        fig_done(fig, "lois_pressure_model", "pressure model: measured (p^s - p^bc)/p^bc against 2(G - G^(xi/xi_el))/(1 - G), "
                                             f"alpha = 1/D: {pm['status']} ({pm.get('reason', '')}); z_I and G against nu")
        fa = pm.get("alpha_fit") or {}
        alpha_text = f" alpha fitted: {html.escape(_const_text(fa, 'alpha'))}." if fa else ""
        tables += (f"<p>Pressure model: {html.escape(pm['status'])}: {html.escape(str(pm.get('reason', '')))}."
                   f"{alpha_text}</p>"
                   + _tab(pm["runs"], ["run", "G", "xi_over_xi_el", "measured", "measured_se", "predicted",
                                       "predicted_se", "residual_in_se"]))
        # kinetic theory
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        sw.errbar(a, nu, "p_bc", r"$p^{bc}$", color="tab:red")
        sw.errbar(a, nu, "p_s_windows", r"$p^s$ (contacts)", color="k")
        sw.errbar(a, nu, "p_c_enskog", r"Enskog collisional, measured $g_0$", color="tab:blue", fmt="s")
        a.plot(nu, sw.col("p_c_enskog_closed_form"), "x", color="tab:green", label="Enskog collisional, closed-form $g_0$")
        a.set_yscale("log")
        sw.errbar(b, nu, "tau", r"measured $s$", color="k")
        sw.errbar(b, nu, "s_enskog", r"elastic Enskog $s$, measured $g_0$", color="tab:blue", fmt="s")
        b.plot(nu, sw.col("s_enskog_closed_form"), "x", color="tab:green", label="closed-form $g_0$")
        b.set_yscale("log")
        for ax in (a, b):
            ax.set_xlabel(r"$\nu$")
            ax.legend(fontsize=6)
        _data(sw, "lois_kinetic", ["nu_imposed", "e", "p_bc", "p_bc_se", "p_s_windows", "p_s_windows_se", "p_c_enskog",
                                   "p_c_enskog_se", "p_c_enskog_closed_form", "tau", "tau_se", "s_enskog", "s_enskog_se",
                                   "s_enskog_closed_form", "g0", "g0_se", "g0_closed_form"])
        fig_done(fig, "lois_kinetic", "kinetic theory: the binary-collision and contact pressures against nu beside the Enskog "
                                      "collisional pressure (measured g0: Henderson 2D / Carnahan-Starling 3D as crosses); "
                                      "shear stress beside elastic Enskog (no 1 - e corrections)")
        chaos = [{"run": r.get("run"), "nu": _num(r.get("nu_imposed")), "e": _num(r.get("e")),
                  "statistic": _num(r.get("chaos_statistic")), "p_value": _num(r.get("chaos_p_value")),
                  "collisions": _num(r.get("chaos_n")), "binary_fraction": _num(r.get("binary_fraction")),
                  "e_measured_binary": _num(r.get("e_measured_binary"))} for r in sw.rows]
        write_rows(chaos, sw.outdir / "lois_molecular_chaos.csv")
        tables += ("<p>Molecular chaos: KS test of the pre-collision normal velocities against the flux-weighted "
                   "Maxwellian of the measured T (with the mean shear across a contact):</p>"
                   + _tab(chaos, list(chaos[0]) if chaos else []))
    mu, y, ye = stz_columns(sw.rows)
    if np.isfinite(y).sum() >= 1:
        fit = stz_fit(mu, y, ye)
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.errorbar(mu, y, yerr=ye, fmt="o", label="steady runs")
        if fit.get("params"):
            g = np.linspace(np.nanmin(mu) * 0.9, np.nanmax(mu) * 1.1, 200)
            ax.plot(g, stz_law(g, *[fit["params"][k]["value"] for k in ("A", "kappa", "zeta")]),
                    "-" if fit.get("ok") else "--", label="STZ fit" + ("" if fit.get("ok") else " (not determined)"))
        ax.set_xlabel(r"$\mu = s/p$")
        ax.set_ylabel(r"$d\dot\gamma/\sqrt{T}$")
        ax.legend(fontsize=7)
        write_rows([{"constant": k, **v} for k, v in (fit.get("params") or {}).items()], sw.outdir / "lois_stz.csv")
        fig_done(fig, "lois_stz", f"STZ flowing steady state: {fit['law']}; {fit['status']}"
                                  + (f" ({fit.get('reason')})" if fit.get("reason") else ""))
        tables += "<p>STZ constants (95 % intervals): " + html.escape(
            "; ".join(_const_text(fit, k) for k in ("A", "kappa", "zeta"))) + "</p>"
    return "\n".join(parts) + tables


def _const_text(fit: dict, k: str) -> str:
    p = (fit.get("params") or {}).get(k)
    if not p:
        return f"{k}: {fit.get('status', 'not determined')} ({fit.get('reason', '')})"
    det = "" if fit.get("ok") else f" [not determined: {fit.get('reason', '')}]"
    return f"{k} = {p['value']:.4g} [{p['ci95'][0]:.4g}, {p['ci95'][1]:.4g}]{det}"


# --- engines and geometries side by side (walls geometry, bench/bench_walls.py) ----------------------
ENGINE_COLUMNS = ("mu", "phi", "Z", "C", "I", "P_yy")


def table_engines(walls: dict) -> list[dict]:
    """One row per run of a walls cross-validation (bench/results/walls.json: ``runs`` name ->
    core values, engine version, inertia, cost): value and standard error of each observable, the
    engine, the moment of inertia used, the region measured and the cost per atom-step."""
    rows = []
    for name, r in walls["runs"].items():
        row = {"run": name, "engine": r.get("engine_version"), "inertia": r.get("inertia"),
               "region": r.get("region") or (f"core ({r['core_margin']:g} d from each wall)"
                                             if r.get("core_margin") is not None else "whole box (Lees-Edwards)"),
               "us_per_atom_step": (r.get("cost") or {}).get("us_per_atom_step"),
               "cpu_us_per_atom_step": (r.get("cost") or {}).get("cpu_us_per_atom_step")}
        for k in ENGINE_COLUMNS:
            v = r["core"].get(k)
            row[k], row[k + "_se"] = (v["value"], v["se"]) if v else (None, None)
        rows.append(row)
    return rows


def engines_section(walls: dict) -> str:
    """HTML section: the runs of a walls cross-validation side by side, with the inertia each used
    and each comparison's difference in combined standard errors."""
    rows = table_engines(walls)
    cols = ["run", "engine", "inertia", "region", *[c for k in ENGINE_COLUMNS for c in (k, k + "_se")],
            "us_per_atom_step", "cpu_us_per_atom_step"]
    comp = []
    for pair, obs in walls.get("agreement", {}).items():
        for k, a in obs.items():
            comp.append({"comparison": pair, "quantity": k, "difference": a["difference"],
                         "combined_se": a["combined_se"], "sigmas": a["sigmas"],
                         "verdict": "agree (< 3 se)" if a["within_3_se"] else "DIFFER (>= 3 se)"})
    inertias = sorted({str(r["inertia"]) for r in rows})
    return (f"<h2>Geometries and engines</h2><p>Moment of inertia used: {html.escape(', '.join(inertias))} "
            "(per run below; LIGGGHTS 3.8 gives 2D grains disk inertia, m r²/2, and has no other choice in 2D). "
            "Walls runs are measured in their core, the wall layers excluded; the Lees-Edwards run in its whole box. "
            f"Cost: the engine's own loop time (wall clock: it grows with the machine's load) and the run's CPU "
            f"time per atom-step, all stages and dumps included.</p>"
            f"{_tab(rows, cols)}{_tab(comp, ['comparison', 'quantity', 'difference', 'combined_se', 'sigmas', 'verdict'])}"
            + (f"<p>{html.escape(walls['notes'])}</p>" if walls.get("notes") else ""))


AGREEMENT_KEYS = ("mu", "phi", "Z", "C")


def agreement(a: dict, b: dict, keys=AGREEMENT_KEYS) -> dict:
    """Difference of two runs' values ({key: {"value", "se"}}) per key, in combined standard errors."""
    out = {}
    for k in keys:
        if k in a and k in b:
            se = math.hypot(a[k]["se"], b[k]["se"])
            diff = a[k]["value"] - b[k]["value"]
            out[k] = {"difference": diff, "combined_se": se, "sigmas": abs(diff) / se if se else None,
                      "within_3_se": bool(abs(diff) < 3 * se)}
    return out


def engines_of_sweep(sw: Sweep) -> dict | None:
    """The sweep's own runs in :func:`engines_section`'s form (the numbers are the sweep table's;
    a run's scene only decides which runs are "the same scene"), or None when every run is
    Lees-Edwards in LAMMPS. Runs whose scenes differ only in ``engine`` are compared
    (:func:`agreement`), with the ratio of their costs per atom-step (the table's
    ``us_per_atom_step``, from each run's log: :func:`shearcell.analysis.tables.engine_cost`)."""
    if not any(r.get("geometry") == "walls" or (r.get("engine") or "lammps") != "lammps" for r in sw.rows):
        return None
    import itertools
    runs, groups = {}, {}
    for r in sw.rows:
        name = r["run"]
        core = {k: {"value": _num(r.get(k)), "se": _num(r.get(k + "_se"))} for k in ENGINE_COLUMNS
                if math.isfinite(_num(r.get(k)))}
        runs[name] = {"engine_version": r.get("engine_version"), "inertia": r.get("inertia"),
                      "region": r.get("region") or "whole box", "core": core,
                      "cost": {"us_per_atom_step": _num(r.get("us_per_atom_step")),
                               "cpu_us_per_atom_step": _num(r.get("cpu_us_per_atom_step"))}}
        scene = {k: v for k, v in sw.runs[name].meta["scene"].items() if k not in ("name", "engine")}
        groups.setdefault(json.dumps(scene, sort_keys=True, default=str), []).append(
            (str(r.get("engine") or "lammps"), name))
    comparisons, notes = {}, []
    for members in groups.values():
        for (ea, a), (eb, b) in itertools.combinations(sorted(members), 2):
            if ea == eb:
                continue
            comparisons[f"{a} vs {b}"] = agreement(runs[a]["core"], runs[b]["core"])
            ratios = []
            for key, what in (("us_per_atom_step", "loop time"), ("cpu_us_per_atom_step", "CPU time")):
                ca, cb = runs[a]["cost"][key], runs[b]["cost"][key]
                if math.isfinite(ca) and math.isfinite(cb) and ca > 0:
                    ratios.append(f"{cb / ca:.3g} times in {what}")
            if ratios:
                notes.append(f"{b} ({eb}) costs {' and '.join(ratios)} what {a} ({ea}) costs per atom-step")
    if not comparisons:
        notes.append("no scene of this sweep ran on more than one engine: nothing to compare side by side")
    return {"runs": runs, "agreement": comparisons, "notes": "; ".join(notes) + "."}
