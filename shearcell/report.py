"""The report: the paper's figures, the talk's measurements, errors against run time, fitted constants.

``build_report(rundirs, outdir, table=...)`` reads the gathered sweep table (``shearcell gather``'s
summary.csv / .parquet: one source of truth for every number: f_0, mu^s, xi/xi_el, ...) and,
for curves only, each run's Parquet tables (C(l), xi(theta), P(F), snapshots, errors against run
length); nothing is recomputed from dumps. Without ``table`` the rows are gathered in memory by
the same function that writes the table. It writes ``outdir/index.html`` (self-contained:
figures embedded as PNG), every figure as PNG and SVG with its data as CSV, and the tables as
CSV. Each figure and table is one function of the :class:`Sweep` (listed in ``FIGURE_FUNCTIONS``
and ``TABLE_FUNCTIONS``), so one can be added without reading the others.

The page leads with the answer (``_summary_html``: mu(I), phi(I) and mu against beta f beside the
paper's laws, the fitted constants with their verdicts, one list of what needs attention, every
run), then a table of contents and one section per ``SECTIONS`` entry, each with its figures
first and its tables after; long per-run tables are collapsed (``<details>``) in their own
scrolling box and sort by a click on a header (a few lines of inline script). Nothing is fetched:
the page works offline. tests/test_fits_report.py renders it in headless Chromium.
"""
from __future__ import annotations

import base64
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
from .analysis.gather import gather_rows
from .analysis.results_api import open_run, sweep_rows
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
    return sweep_rows(path)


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
        run = open_run(d)
        return cls(d, run.meta, run.summary, run.arrays("frames"), run.arrays("correlation"), run.arrays("xi_theta"),
                   run.arrays("force_distribution"), run.arrays("error_vs_strain"))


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
        return {k: r.get(k) for k in ("f0", "f0_se", "f0_slope", "f0_slope_se", "f0_status", "f0_reason",
                                       "f0_chi2_per_dof", "f0_scatter")}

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

def summary_laws(sw: Sweep, plt):
    """The answer first: mu(I) and phi(I) with their fits and the paper's laws, and mu against
    beta f (the paper's decomposition: on the diagonal up to the kinetic and mean-force terms)."""
    fig, (a, b, c) = plt.subplots(1, 3, figsize=(12, 3.6))
    for ax, key, law, lab in ((a, "mu", "mu(I)", r"$\mu$ (dimensionless)"), (b, "phi", "phi(I)", r"$\phi$ (dimensionless)")):
        sw.errbar(ax, sw.I, key, "runs", xerr_key="I_se", color="k", fmt="s", ms=4)
        sw.law_curve(ax, law, color="tab:blue", label="fit")
        sw.published_curve(ax, key)
        ax.set_xscale("log")
        ax.set_xlabel(r"$\mathcal{I}=\dot\gamma d\sqrt{\rho/P}$ (dimensionless)")
        ax.set_ylabel(lab)
        ax.legend(fontsize=7)
    bf, mu = sw.col("beta_f"), sw.col("mu")
    c.errorbar(bf, mu, xerr=sw.col("beta_f_se"), yerr=sw.col("mu_se"), fmt="o", capsize=3, color="k", ms=4, label="runs")
    fin = np.isfinite(bf) & np.isfinite(mu)
    if fin.any():
        lo, hi = float(min(bf[fin].min(), mu[fin].min())), float(max(bf[fin].max(), mu[fin].max()))
        pad = 0.05 * (hi - lo or 1)
        c.plot([lo - pad, hi + pad], [lo - pad, hi + pad], ":", color="gray", label=r"$\mu=\beta f$ (the paper)")
    c.set_xlabel(r"$\beta f$ (dimensionless)")
    c.set_ylabel(r"$\mu$ (dimensionless)")
    c.legend(fontsize=7)
    _data(sw, "summary_laws", ["I", "I_se", "mu", "mu_se", "phi", "phi_se", "beta_f", "beta_f_se"])
    return fig, ("mu(I) and phi(I) of the sweep with their fits (blue) and the paper's laws (dotted), and mu against "
                 "beta f: the paper's mu = beta f holds up to the kinetic stress and the <F_y><l_x> term")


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
    ax.set_xlabel(r"$\mathcal{I}$ (dimensionless)")
    ax.set_ylabel(r"friction $\mu$, $\mu^s$, $\mu^i$ (dimensionless)")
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
    ax.set_xlabel(r"$\mathcal{A}=\delta a/a_i$ (dimensionless)")
    ax.set_ylabel(r"$f=\delta F_y/(P d^{D-1})$ (dimensionless)")
    ax.legend(fontsize=8)
    sw.errbar(ax2, sw.I, "A", r"$\mathcal{A}$", color="tab:red")
    sw.errbar(ax2, sw.I, "f", r"$f$", color="tab:blue")
    sw.law_curve(ax2, "A(I)", color="tab:red")
    sw.published_curve(ax2, "A")
    ax2.set_xscale("log")
    ax2.set_xlabel(r"$\mathcal{I}$ (dimensionless)")
    ax2.set_ylabel(r"$\mathcal{A}$, $f$ (dimensionless)")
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
        ax.set_xlabel(r"$\mathcal{I}$ (dimensionless)")
        ax.set_ylabel(lab + " (dimensionless)")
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
    ax.set_xlabel(r"$\ell/d$ (contact-point distance over the mean diameter)")
    ax.set_ylabel(r"$C(\ell)$ (dimensionless)")
    ax.legend(fontsize=7)
    sw.errbar(ax2, sw.I, "xi", r"$\xi$ (contact points)", color="k")
    if _has(sw, "xi_g"):
        sw.errbar(ax2, sw.I, "xi_g", r"$\xi_g$ (grain centres)", color="tab:red")
    ax2.legend(fontsize=7)
    ax2.set_xscale("log")
    ax2.set_xlabel(r"$\mathcal{I}$ (dimensionless)")
    ax2.set_ylabel(r"$\xi/d$")
    if ref and not _has(sw, "xi_over_xi_el"):
        axs[2].text(0.5, 0.5, "\n".join(textwrap.wrap(_xi_el_not_determined(sw) or "no xi/xi_el", 40)),
                    ha="center", va="center", transform=axs[2].transAxes, fontsize=7)
    elif ref:
        sw.errbar(axs[2], sw.I, "xi_over_xi_el", rf"$\xi/\xi_{{el}}$ (reference {ref})", color="tab:blue")
        axs[2].axhline(1, color="gray", lw=0.5)
        axs[2].set_xscale("log")
        axs[2].set_xlabel(r"$\mathcal{I}$ (dimensionless)")
        axs[2].set_ylabel(r"$\xi/\xi_{el}$ (dimensionless)")
        axs[2].legend(fontsize=7)
    _data(sw, "correlation_length", ["I", "xi", "xi_se", "xi_fit", "xi_range", "xi_status", "xi_g", "xi_g_se",
                                     "xi_g_status", "xi_el", "xi_el_se", "xi_over_xi_el",
                                     "xi_over_xi_el_se", "xi_over_xi_el_status", "xi_el_reference"])
    tail = (f"; xi/xi_el against the reference run {ref}" if ref else
            "; no reference run named, so no xi/xi_el (shearcell gather --reference RUN)")
    el = _xi_el_not_determined(sw)
    if el:
        tail += f"; xi/xi_el {el}"
    undet = [str(r.get("run")) for r in sw.rows if str(r.get("xi_status") or "").startswith("not determined")]
    if undet:
        tail += f"; xi not determined in {', '.join(undet)} (reasons in the table)"
    open_ = [str(r.get("run")) for r in sw.rows if r.get("xi_range") == "l_max"]
    if open_:
        tail += f"; C has no zero below l_max in {', '.join(open_)}: there xi is integrated to l_max and depends on it"
    return fig, ("C(l) of force magnitudes and xi (contact points) and xi_g (grain centres) against I, in d; "
                 "xi/xi_el = xi_g/xi_g(reference)") + tail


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
    means = [np.nanmean(rf.xi_theta["xi"]) for rf in sw.runs.values()
             if rf.xi_theta is not None and np.isfinite(rf.xi_theta["xi"]).any()]
    if means:
        t = np.linspace(0, 2 * np.pi, 200)
        ax.plot(t, np.nanmean(means) * (1 - TALK_A0 * np.sin(2 * (t - np.radians(TALK_THETA0_DEG)))), ":",
                color="gray", label=f"talk: a0 = {TALK_A0}, theta0 = {TALK_THETA0_DEG} deg")
    ax.set_title(r"$\xi(\theta)/d$ against the pair direction $\theta$, with $(\xi/2\pi)(1-a_0\sin 2(\theta-\theta_0))$",
                 fontsize=8)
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
    ax.set_xlabel(r"$F/\langle F\rangle$ (dimensionless)")
    ax.set_ylabel(r"$P(F)$ (probability density)")
    ax2.set_xlabel(r"$F/\langle F\rangle$ (dimensionless)")
    ax2.set_ylabel(r"$P(F)$ (probability density)")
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
        a.set_xlabel("sampled strain (dimensionless)")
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
    ax.set_xlabel("sampled strain (dimensionless)")
    ax2.set_xlabel("shear-stage CPU time (s, compression apart)")
    ax.legend(fontsize=7)
    return fig, ("relative standard error of mu against sampled strain and against the shear stage's CPU seconds "
                 "(measured prefixes and the prediction from the whole window)")


def sweep_cost(sw: Sweep, plt):
    """Each run's cost against the relative error of its mu."""
    fig, ax = plt.subplots(figsize=(5.5, 4))
    for r in sw.rows:
        mu, se, cpu = _num(r.get("mu")), _num(r.get("mu_se")), _num(r.get("run_cpu_seconds"))
        rel = se / abs(mu) if mu else math.nan
        ev = sw.runs[r["run"]].ev if r.get("run") in sw.runs else None
        err = (float(ev["mu_se_err"][-1]) / abs(mu) if ev is not None and "mu_se_err" in ev and len(ev["mu_se_err"])
               and mu else math.nan)
        ax.errorbar([cpu], [rel], yerr=[err] if math.isfinite(err) else None, fmt="o", capsize=3)
        ax.set_xscale("log")
        ax.set_yscale("log")
        ax.annotate(str(r.get("run")), (cpu, rel), fontsize=7)
    ax.set_xlabel("run CPU time (s)")
    ax.set_ylabel(r"relative standard error of $\mu$")
    return fig, ("cost of each run (CPU seconds) against the relative standard error of its mu (error bar: the "
                 "error of that error)")


FIGURE_FUNCTIONS = [summary_laws, fig1a_mu_of_I, fig2a_f_of_A, fig3a_beta_of_I, correlation_length, xi_theta,
                    force_distribution, error_vs_strain_all, error_vs_cost, sweep_cost]
FIGURES = [f.__name__ for f in FIGURE_FUNCTIONS]


# ---------------------------------------------------------------- tables

def table_runs(sw: Sweep) -> list[dict]:
    return [{k: r.get(k) for k in ["run", "geometry", "engine", "region", "I", "I_se", "mu", "mu_se", "phi", "Z", "C", "beta", "f", "A", "mu_s",
                                   "mu_s_se", "mu_i", "mu_i_se", "xi", "xi_se", "xi_range", "xi_status", "xi_g", "xi_g_se", "xi_g_status", "steady_verdict",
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
        # a log axis with nothing positive to show (a sweep whose runs lack that quantity) is
        # drawn linear rather than failing the whole report
        lim = a.dataLim
        for scale, hi, setter in ((a.get_xscale, lim.x1, a.set_xscale), (a.get_yscale, lim.y1, a.set_yscale)):
            if scale() == "log" and not (np.isfinite(hi) and hi > 0):
                setter("linear")
        if a.get_xscale() == "log":
            a.xaxis.set_minor_formatter(NullFormatter())
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    (sw.outdir / f"{name}.png").write_bytes(buf.getvalue())
    fig.savefig(sw.outdir / f"{name}.svg")
    plt.close(fig)
    sw.figs[name] = base64.b64encode(buf.getvalue()).decode()


def _cell(v) -> str:
    v = "" if v is None or (isinstance(v, float) and not math.isfinite(v)) else v
    if isinstance(v, (float, np.floating)):
        return f"<td>{v:.4g}</td>"
    if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
        text = str(v)
        return f'<td class="long">{html.escape(text)}</td>' if len(text) > 40 else f"<td>{html.escape(text)}</td>"
    return f"<td>{v}</td>"


def _tab(rows, cols, sortable: bool = False) -> str:
    """A table in its own horizontally scrolling box (the page itself never scrolls sideways)."""
    head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
    body = "".join("<tr>" + "".join(_cell(r.get(c, "")) for c in cols) + "</tr>" for r in rows)
    cls = ' class="sortable"' if sortable else ""
    return f'<div class="box"><table{cls}><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table></div>'


def _details(title: str, rows, cols, note: str = "") -> str:
    """A long per-run table, collapsed, sortable by a click on a column's header."""
    note = f"<p>{note}</p>" if note else ""
    return (f"<details><summary>{html.escape(title)} ({len(rows)} rows; click a header to sort)</summary>"
            f"{note}{_tab(rows, cols, sortable=True)}</details>")


def _img(sw: Sweep, name: str, caption: str) -> str:
    return (f'<figure id="{name}"><img alt="{name}" src="data:image/png;base64,{sw.figs[name]}">'
            f"<figcaption>{html.escape(caption)}</figcaption></figure>")


def _pm(v, se) -> str:
    v, se = _num(v), _num(se)
    if not math.isfinite(v):
        return ""
    return f"{v:.4g} ± {se:.2g}" if math.isfinite(se) else f"{v:.4g}"


#: a few lines of inline script: click a header of a table of class "sortable" to sort by it
_SORT_JS = """
document.querySelectorAll('table.sortable th').forEach(function (th) {
  th.addEventListener('click', function () {
    var table = th.closest('table'), body = table.tBodies[0], col = th.cellIndex;
    var up = th.getAttribute('data-order') !== 'up';
    table.querySelectorAll('th').forEach(function (h) { h.removeAttribute('data-order'); });
    th.setAttribute('data-order', up ? 'up' : 'down');
    var key = function (row) {
      var t = row.cells[col] ? row.cells[col].textContent.trim() : '';
      var x = parseFloat(t);
      return isNaN(x) ? t.toLowerCase() : x;
    };
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (a, b) {
      var x = key(a), y = key(b);
      if (typeof x !== typeof y) { x = String(x); y = String(y); }
      return (x < y ? -1 : x > y ? 1 : 0) * (up ? 1 : -1);
    });
    rows.forEach(function (r) { body.appendChild(r); });
  });
});
"""

_CSS = """
body{font-family:sans-serif;max-width:1250px;margin:0 auto;padding:0 16px;line-height:1.4;overflow-wrap:anywhere}
h2{border-bottom:1px solid #ccc;margin-top:2em}
.box{overflow:auto;width:fit-content;max-width:100%;max-height:34em;margin:6px 0;border:1px solid #eee}
table{border-collapse:collapse;font-size:12px;overflow-wrap:normal}
td,th{border:1px solid #ccc;padding:2px 6px;text-align:left;vertical-align:top;white-space:nowrap}
td.long{white-space:normal;min-width:24em;max-width:48em}
thead th{position:sticky;top:0;background:#f4f4f4}
table.sortable th{cursor:pointer}
th[data-order=up]::after{content:" \\25B2"}th[data-order=down]::after{content:" \\25BC"}
figure{margin:10px 0}img{max-width:100%;height:auto}figcaption{font-size:13px;color:#333;max-width:70em}
details{margin:8px 0}summary{cursor:pointer;font-weight:bold}
.attention li{margin:2px 0}nav ol{columns:2;font-size:14px}
"""

#: the talk's columns of the per-run table of its section
TALK_COLUMNS = ["run", "I", "xi", "xi_se", "xi_fit", "xi_range", "xi_status", "xi_over_xi_el", "xi_over_xi_el_se",
                "a0", "a0_se", "theta0", "theta0_se", "PF_has_peak", "PF_tail_decay", "PF_tail_decay_se"]

#: the sections of the page: (anchor, title), in order
SECTIONS = [("summary", "Summary"), ("paper", "The paper: Macaulay & Rognon, two mechanisms"),
            ("constants", "Fitted constants against the published ones"),
            ("pointwise", "The data against the published laws at the measured I"),
            ("talk", "The talk: Lois, correlations in granular flow"), ("lois", "Lois's measurements"),
            ("errors", "Error against run time"), ("systematic", "Systematic error of the settings"),
            ("engines", "Geometries and engines"), ("runs", "Runs"), ("provenance", "Provenance")]


def _attention(sw: Sweep, systematic: list[dict]) -> list[str]:
    """What a reader must not miss, one line each: lower-bound errors, fits not determined, runs
    outside the convergence study, degraded steps, runs without a steady state."""
    items = []
    lb = []
    for r in sw.rows:
        names = [n.strip() for n in str(r.get("lower_bound_errors") or "").split(",") if n.strip()]
        if names:
            main = [n for n in names if n in MAIN or n in ("I", "P")]
            more = len(names) - len(main)
            lb.append(f"{r['run']}: " + ", ".join(main) + (f" and {more} more" if more else "")
                      if main else f"{r['run']}: {len(names)} secondary observables")
    if lb:
        items.append("Errors that are lower bounds (no reblocking plateau; every name in the runs table, column "
                     "lower_bound_errors): " + "; ".join(lb))
    und = [f"{k} ({v.get('reason')})" for k, v in sw.fits.items() if not v.get("ok")]
    if und:
        items.append("Fits not determined (no ratio to the published constant): " + "; ".join(und))
    f0 = sw.f0()
    if f0.get("f0_status") and f0["f0_status"] != "determined":
        items.append(f"f_0 {f0['f0_status']}: {f0.get('f0_reason')}")
    outside = sorted({r["run"] for r in systematic if not r.get("within_study")
                      and not str(r.get("statement", "")).startswith("DEGRADED")})
    if outside:
        items.append("Runs outside the convergence study (their systematic error is not measured): " + ", ".join(outside))
    degraded = [n for n, rf in sw.runs.items() if (rf.summary.get("stability") or {}).get("verdict") == "degraded"]
    if degraded:
        items.append("Runs at a degraded time step (numbers not trustworthy): " + ", ".join(degraded))
    unsteady = [str(r["run"]) for r in sw.rows if str(r.get("steady_verdict") or "steady") != "steady"]
    if unsteady:
        items.append("Runs without a steady state (shown, not fitted): " + ", ".join(unsteady))
    if f0.get("f0_scatter") and "does not describe" in str(f0.get("f0_scatter")):
        items.append(f"f_0: chi^2/dof = {_num(f0.get('f0_chi2_per_dof')):.3g}: {f0['f0_scatter']} (its error scaled by "
                     "sqrt(chi^2/dof))")
    fam = next((v for v in sw.fits.values() if v.get("runs_left_out")), None)
    if fam is not None:
        items.append(f"Laws fitted over one family, {fam['family']}; left out: {', '.join(fam['runs_left_out'])}")
    return items


def _constants(sw: Sweep) -> list[dict]:
    """The fitted constants with their verdicts, compact: one row per constant."""
    out = []
    for r in compare_published(sw.fits):
        fit = sw.fits.get(r["law"], {})
        chi2, n, npar = _num(fit.get("chi2_per_dof")), fit.get("n") or 0, len(fit.get("params") or {})
        dof = n - npar
        verdict = "determined" if fit.get("ok") else "not determined"
        if fit.get("scatter"):            # the fit's own statement (fits.py: the Birge rule)
            verdict += f"; {fit['scatter']}"
        elif fit.get("ok") and dof > 0 and math.isfinite(chi2) and chi2 > 1 + 2 * math.sqrt(2 / dof):
            verdict += "; chi2/dof above 1 + 2 sqrt(2/dof): the law misses the points"
        out.append({"law": r["law"], "constant": r["constant"], "fitted": _pm(r["value"], r["se"]),
                    "published": r["published"], "ratio": _pm(r["ratio"], r["ratio_se"]),
                    "chi2/dof": fit.get("chi2_per_dof"), "runs": n, "verdict": verdict})
    return out


def _summary_html(sw: Sweep, captions: dict, systematic: list[dict]) -> str:
    I = sw.I[np.isfinite(sw.I)]
    span = f", I from {I.min():.3g} to {I.max():.3g}" if len(I) else ""
    f0 = sw.f0()
    f0_line = (f"f_0 = {_pm(f0['f0'], f0['f0_se'])} (slope {_num(f0['f0_slope']):.3g}; {f0['f0_status']}): the one "
               "f_0 of the table, the fits and every figure")
    glance = [{"run": r.get("run"), "I": _pm(r.get("I"), r.get("I_se")), "mu": _pm(r.get("mu"), r.get("mu_se")),
               "phi": _pm(r.get("phi"), r.get("phi_se")), "beta f": _pm(r.get("beta_f"), r.get("beta_f_se")),
               "steady": str(r.get("steady_verdict") or "").split(" (")[0]} for r in sw.rows]
    items = _attention(sw, systematic)
    att = "".join(f"<li>{html.escape(i)}</li>" for i in items) or "<li>nothing</li>"
    return (f'<p>{len(sw.rows)} runs{html.escape(span)}. Every value carries a standard '
            "error from blocks sized by reblocking; fits are weighted by those errors, each with its chi^2/dof: "
            "above 1 + sqrt(2/dof) the model does not describe the data within their errors and its parameter "
            "errors (and every ratio built from them) are scaled by sqrt(chi^2/dof), the Birge ratio; runs without "
            f"a steady state are shown but not fitted. The sweep's {html.escape(f0_line)}.</p>"
            + _img(sw, "summary_laws", captions["summary_laws"])
            + "<h3>Fitted constants and their verdicts</h3>"
            + _tab(_constants(sw), ["law", "constant", "fitted", "published", "ratio", "chi2/dof", "runs", "verdict"])
            + f'<h3>Needs attention</h3><ul class="attention">{att}</ul>'
            + "<h3>The runs</h3>" + _tab(glance, ["run", "I", "mu", "phi", "beta f", "steady"]))


def _section(key: str, body: str) -> str:
    if not body:
        return ""
    if key == "engines":            # engines_section carries its own heading
        return f'<div id="{key}"></div>{body}'
    return f'<h2 id="{key}">{html.escape(dict(SECTIONS)[key], quote=False)}</h2>{body}'



def _page(sw: Sweep, captions: dict, tables: dict, extra: str = "", lois: str = "") -> str:
    runs_cols = list(tables["runs"][0]) if tables["runs"] else []
    body = {
        "summary": None,
        "paper": "".join(_img(sw, n, captions[n]) for n in ("fig1a_mu_of_I", "fig2a_f_of_A", "fig3a_beta_of_I")),
        "constants": ("<p>A ratio is given only for a determined fit; the 95 % interval is from the weighted fit's "
                      "covariance.</p>"
                      + _tab(tables["published"], ["law", "constant", "value", "se", "ci95_low", "ci95_high", "published",
                                                   "status", "ratio", "ratio_se", "expected", "ratio_to_expected"])
                      + "".join(f"<p>{html.escape(r['constant'])}: {html.escape(r['note'])}</p>"
                                for r in {r["constant"]: r for r in tables["published"] if r.get("note")}.values())),
        "pointwise": ("<p>Each steady run's value over the published law at its measured I (no fitting).</p>"
                      + _details("pointwise ratios", tables["pointwise"],
                                 ["run", "I", "quantity", "value", "se", "published_law", "published_at_I", "ratio",
                                  "ratio_se", "note"])),
        "talk": "".join(_img(sw, n, captions[n]) for n in ("correlation_length", "xi_theta", "force_distribution"))
                + _details("xi, xi(theta) and P(F) per run", sw.rows, TALK_COLUMNS),
        "lois": lois,
        "errors": ("".join(_img(sw, n, captions[n]) for n in ("error_vs_strain_all", "error_vs_cost", "sweep_cost"))
                   + _details("run length for the target error", tables["run_length_for_target"],
                              list(tables["run_length_for_target"][0]) if tables["run_length_for_target"] else [],
                              "Sampled strain and shear-stage CPU seconds predicted to reach the target error, from "
                              "the whole window's integrated autocorrelation time (SE = sqrt(2 tau_int var delta / "
                              "strain)); CPU = the shear stage before the window plus the measured cost per strain; "
                              "the compression is a fixed cost apart.")),
        "systematic": _systematic_html(sw, tables["systematic"]),
        "engines": extra,
        "runs": _details("every run", tables["runs"], runs_cols),
        "provenance": _details("provenance of every run", tables["provenance"],
                               list(tables["provenance"][0]) if tables["provenance"] else []),
    }
    body["summary"] = _summary_html(sw, captions, tables["systematic"])
    present = [k for k, _ in SECTIONS if body.get(k)]
    toc = "".join(f'<li><a href="#{k}">{html.escape(dict(SECTIONS)[k], quote=False)}</a></li>' for k in present)
    sections = "\n".join(_section(k, body[k]) for k in present)
    return f"""<!doctype html><html lang="en"><head><meta charset="utf-8"><title>shearcell report</title>
<meta name="viewport" content="width=device-width, initial-scale=1"><style>{_CSS}</style>
</head><body><h1>shearcell report</h1>
<nav><ol>{toc}</ol></nav>
{sections}
<script>{_SORT_JS}</script>
</body></html>"""


def _systematic_html(sw: Sweep, rows: list[dict]) -> str:
    """The systematic error of each run's settings next to its statistical error: one row per run,
    numbers in columns, one shared note (the per-run sentences are in systematic.csv)."""
    conv = sw.convergence
    src = (f"the convergence study {html.escape(conv['_path'])} ({html.escape(str(conv.get('command')))}, "
           f"{html.escape(str(conv.get('date')))})" if conv else "no convergence study (python bench/bench_convergence.py)")
    degraded = [f"<li><b>{html.escape(n)}</b>: {html.escape(str(rf.summary['stability'].get('reason')))}</li>"
                for n, rf in sw.runs.items() if (rf.summary.get("stability") or {}).get("verdict") == "degraded"]
    warn = (f"<p><b>Runs at a degraded step</b> (forced past the stable limit; shown only because their analysis "
            f"was explicitly accepted, their numbers are not trustworthy):</p><ul>{''.join(degraded)}</ul>"
            if degraded else "")
    by_run: dict = {}
    for r in rows:
        by_run.setdefault(r["run"], []).append(r)
    runs, settings = [], {}
    for run, rs in by_run.items():
        first = rs[0]
        st = str(first.get("statement", ""))
        reason = ""
        if st.startswith("DEGRADED"):
            where = "degraded step: not stated"
        elif not first.get("within_study"):
            where = "outside: not measured"
            reason = st.removeprefix("OUTSIDE the convergence study: ").split(": the systematic error")[0]
            prefix = "the flow differs from the study's ("
            if reason.startswith(prefix) and reason.endswith(")"):
                reason = reason[len(prefix):-1]
        else:
            where = "inside"
        runs.append({"run": run, "dt/t_c": first.get("dt_over_tc"), "kappa": first.get("kappa"), "study": where,
                     "differs from the study in": reason})
        key = (first.get("dt_over_tc"), first.get("kappa"))
        if key not in settings and not st.startswith("DEGRADED"):
            settings[key] = [{"observable": r["observable"], "Δdt": _pm(r["dt_shift"], r["dt_shift_se"]),
                              "Δκ": _pm(r["kappa_shift"], r["kappa_shift_se"]),
                              "converged in κ": "" if not math.isfinite(_num(r["kappa_shift"])) else
                              ("no" if "not converged in kappa" in str(r.get("statement", "")) else "yes")}
                             for r in rs]
    note = (f"<p>From {src}. Δdt: the shift of an observable from its dt → 0 limit (the study's smallest step); Δκ: "
            "its shift from the study's stiffest κ; each ± the standard error of that difference, to be read beside "
            "the run's statistical error (the runs table). A setting between two studied points gets the larger of "
            "their shifts (a bound); \"converged in κ: no\" means the two stiffest κ still differ, so quote the "
            "observable with κ. A run whose settings or flow lie outside the study has no measured systematic "
            "error: the shifts of its settings are the study's, at the study's flow. Each run's sentence is in "
            "systematic.csv.</p>")
    shifts = "".join(f"<h3>Shifts at dt/t_c = {_num(x):.3g}, κ = {_num(k):g}</h3>"
                     + _tab(t, ["observable", "Δdt", "Δκ", "converged in κ"]) for (x, k), t in settings.items())
    return (f"{note}{warn}{shifts}<h3>Each run against the study</h3>"
            + _tab(runs, ["run", "dt/t_c", "kappa", "study", "differs from the study in"], sortable=True))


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
    parts = ["<p>Against nu: the imposed packing fraction, or the measured phi of a pressure-controlled run.</p>"]

    def fig_done(fig, name, caption):
        _save(sw, fig, name, plt)
        parts.append(_img(sw, name, caption))

    if have_xi:
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        sc = a.scatter(nu, sw.col("xi_over_xi_el"), c=e, cmap="viridis", zorder=3)
        a.errorbar(nu, sw.col("xi_over_xi_el"), yerr=sw.col("xi_over_xi_el_se"), fmt="none", ecolor="gray")
        fig.colorbar(sc, ax=a, label="e")
        a.axhline(1, color="gray", lw=0.5)
        a.set_xlabel(r"$\nu$ (packing fraction)")
        a.set_ylabel(r"$\xi/\xi_{el}$ (dimensionless)")
        sc = b.scatter(1 - e, sw.col("xi_over_xi_el"), c=nu, cmap="plasma", zorder=3)
        b.errorbar(1 - e, sw.col("xi_over_xi_el"), yerr=sw.col("xi_over_xi_el_se"), fmt="none", ecolor="gray")
        fig.colorbar(sc, ax=b, label=r"$\nu$")
        b.set_xlabel("1 - e (dimensionless)")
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
        a.set_xlabel(r"$\nu$ (packing fraction)")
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
        b.set_xlabel(r"$F/\langle F\rangle$ (dimensionless)")
        b.set_ylabel(r"$P(F)$ (probability density)")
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
            ax.set_xlabel(r"$\nu$ (packing fraction)")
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
            m = np.array([[p["bound"], p["bound_se"], p["measured"], p["measured_se"], p["predicted"], p["predicted_se"]]
                          for p in pm["runs"]])
            a.errorbar(m[:, 0], m[:, 2], xerr=m[:, 1], yerr=m[:, 3], fmt="s", mfc="none", label="against the bound 2G/(1-G)")
            if np.isfinite(m[:, 4]).any():
                a.errorbar(m[:, 4], m[:, 2], xerr=m[:, 5], yerr=m[:, 3], fmt="o", label="against the prediction")
            lim = [min(0.0, np.nanmin(m[:, [0, 2]])), np.nanmax(m[:, [0, 2]]) * 1.1 + 1e-9]
            a.plot(lim, lim, "k:", lw=0.8)
            a.legend(fontsize=7)
        else:
            a.text(0.5, 0.5, f"{pm['status']}:\n" + "\n".join(textwrap.wrap(str(pm.get("reason", "")), 40)),
                   ha="center", va="center", transform=a.transAxes, fontsize=7)
        a.set_xlabel(r"bound $2G/(1-G)$ or prediction $2(G-G^{\xi_g/\xi_{el}})/(1-G)$")
        a.set_ylabel(r"$(p^s-p^{bc})/p^{bc}$")
        sw.errbar(b, nu, "z_I", r"$z_I$", color="k")
        sw.errbar(b, nu, "G", r"$G=\alpha(z_I-1)$", color="tab:blue")
        b.set_xlabel(r"$\nu$ (packing fraction)")
        b.set_ylabel(r"$z_I$, $G$ (dimensionless)")
        b.legend(fontsize=7)
        fig_done(fig, "lois_pressure_model", "pressure model: measured (p^s - p^bc)/p^bc against the bound 2G/(1 - G) "
                                             "and the prediction 2(G - G^(xi_g/xi_el))/(1 - G), "
                                             f"alpha = 1/D: {pm['status']} ({pm.get('reason', '')}); z_I and G against nu")
        fa = pm.get("alpha_fit") or {}
        alpha_text = f" alpha fitted: {html.escape(_const_text(fa, 'alpha'))}." if fa else ""
        tables += (f"<p>Pressure model: {html.escape(pm['status'])}: {html.escape(str(pm.get('reason', '')))}."
                   f"{alpha_text}</p>"
                   + _details("pressure model per run", pm["runs"], ["run", "G", "measured", "measured_se", "bound",
                                                                      "bound_se", "bound_distance_in_se", "bound_verdict",
                                                                      "xi_over_xi_el", "predicted", "predicted_se",
                                                                      "residual_in_se", "prediction_verdict"]))
        # kinetic theory
        fig, (a, b) = plt.subplots(1, 2, figsize=(9, 4))
        sw.errbar(a, nu, "p_bc", r"$p^{bc}$", color="tab:red")
        sw.errbar(a, nu, "p_s_windows", r"$p^s$ (contacts)", color="k")
        sw.errbar(a, nu, "p_c_enskog", r"Enskog collisional, measured $g_0$", color="tab:blue", fmt="s")
        a.plot(nu, sw.col("p_c_enskog_closed_form"), "x", color="tab:green", label="Enskog collisional, closed-form $g_0$")
        a.set_yscale("log")
        a.set_ylabel(r"pressure (natural units: $d = \rho = 1$)")
        sw.errbar(b, nu, "tau", r"measured $s$", color="k")
        sw.errbar(b, nu, "s_enskog", r"elastic Enskog $s$, measured $g_0$", color="tab:blue", fmt="s")
        b.plot(nu, sw.col("s_enskog_closed_form"), "x", color="tab:green", label="closed-form $g_0$")
        b.set_yscale("log")
        b.set_ylabel(r"shear stress $s$ (natural units: $d = \rho = 1$)")
        for ax in (a, b):
            ax.set_xlabel(r"$\nu$ (packing fraction)")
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
                  "e_measured_binary": _num(r.get("e_measured_binary")), "steady_verdict": r.get("steady_verdict"),
                  "verdict": r.get("chaos_verdict")} for r in sw.rows]
        write_rows(chaos, sw.outdir / "lois_molecular_chaos.csv")
        ref = next((r for r in sw.rows if r.get("run") == sw.reference), None) if sw.reference else None
        ref_text = ("" if ref is None else
                    f" The binary-collision reference {sw.reference}: {ref.get('steady_verdict')}.")
        tables += _details("Molecular chaos per run", chaos, list(chaos[0]) if chaos else [],
                           "KS test of the pre-collision normal velocities against the flux-weighted Maxwellian of "
                           "the measured T (with the mean shear across a contact), a verdict only on a steady window."
                           + ref_text)
    mu, y, ye = stz_columns(sw.rows)
    if np.isfinite(y).sum() >= 1:
        fit = stz_fit(mu, y, ye)
        fig, ax = plt.subplots(figsize=(5.5, 4))
        ax.errorbar(mu, y, yerr=ye, fmt="o", label="steady runs")
        if fit.get("params"):
            g = np.linspace(np.nanmin(mu) * 0.9, np.nanmax(mu) * 1.1, 200)
            ax.plot(g, stz_law(g, *[fit["params"][k]["value"] for k in ("A", "kappa", "zeta")]),
                    "-" if fit.get("ok") else "--", label="STZ fit" + ("" if fit.get("ok") else " (not determined)"))
        ax.set_xlabel(r"$\mu = s/p$ (dimensionless)")
        ax.set_ylabel(r"$d\dot\gamma/\sqrt{T}$ (dimensionless)")
        ax.legend(fontsize=7)
        write_rows([{"constant": k, **v} for k, v in (fit.get("params") or {}).items()], sw.outdir / "lois_stz.csv")
        fig_done(fig, "lois_stz", f"STZ flowing steady state: {fit['law']}; the constants below")
        consts = [{"constant": k, "value": p["value"], "ci95_low": p["ci95"][0], "ci95_high": p["ci95"][1]}
                  for k, p in (fit.get("params") or {}).items()]
        verdict = fit.get("status", "not determined") + (f": {fit['reason']}" if fit.get("reason") else "")
        if "chi2_per_dof" in fit:
            verdict += f"; chi^2/dof = {fit['chi2_per_dof']:.3g}" + (f": {fit['scatter']}" if fit.get("scatter") else "")
        tables += (f"<p>STZ constants (95 % intervals), {html.escape(verdict)}.</p>"
                   + _tab(consts, ["constant", "value", "ci95_low", "ci95_high"]))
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
