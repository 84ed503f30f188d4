"""The report: the paper's figures, the talk's measurements, errors against cost, fitted constants.

``build_report(rundirs, outdir)`` reads each run's summary.json and Parquet tables (nothing is
recomputed from dumps) and writes ``outdir/index.html`` (self-contained: figures embedded as
PNG), every figure as PNG and SVG, and the tables as CSV.
"""
from __future__ import annotations

import base64
import html
import io
import json
import math
from pathlib import Path

import numpy as np

from .analysis.fits import LAWS, PUBLISHED, compare_published, mu_law, sweep_fits
from .analysis.gather import read_analysis, run_row
from .analysis.tables import write_rows

FIGURES = ["fig1a_mu_of_I", "fig2a_f_of_A", "fig3a_beta_of_I", "correlation_length",
           "xi_theta", "force_distribution", "error_vs_strain_all", "error_vs_cost", "sweep_cost"]


def _table(path: Path):
    if not path.exists():
        return None
    import pyarrow.parquet as pq
    return {k: np.asarray(v) for k, v in pq.read_table(path).to_pydict().items()}


def _v(row, k):
    v = row.get(k, math.nan)
    return math.nan if v is None else float(v)


def prediction(ev: dict, value: float, target_rel: float, key: str = "mu") -> dict:
    """Strain and CPU seconds to reach a relative error on ``key``: SE = a / sqrt(sampled strain)
    with a from the whole window (the most reliable error; the prefixes show the trend in the
    figure), and CPU = the fixed cost (compression, unsampled strain) + the cost per strain."""
    s, cpu, se = ev["sampled_strain"], ev["cpu_seconds"], ev.get(f"{key}_se")
    if se is None:
        return {"strain": math.nan, "cpu_seconds": math.nan}
    ok = np.isfinite(se) & (s > 0) & (se > 0)
    if ok.sum() < 2 or not value:
        return {"strain": math.nan, "cpu_seconds": math.nan}
    a = float(se[ok][-1] * np.sqrt(s[ok][-1]))
    target = abs(value) * target_rel
    strain = (a / target) ** 2
    per_strain = (cpu[-1] - cpu[0]) / (s[-1] - s[0]) if s[-1] > s[0] else math.nan
    fixed = cpu[-1] - per_strain * s[-1]
    return {"strain": strain, "cpu_seconds": fixed + per_strain * strain, "se_coefficient": a}


def build_report(rundirs, outdir: str | Path, target: dict | None = None, reference: str | None = None) -> Path:
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    target = target or {"mu": 0.02}
    outdir = Path(outdir)
    outdir.mkdir(parents=True, exist_ok=True)
    runs = []
    for d in rundirs:
        d = Path(d)
        row = run_row(d)
        runs.append({"dir": d, "row": row, "meta": read_analysis(d)[0],
                     "summary": json.loads((d / "summary.json").read_text()),
                     "frames": _table(d / "frames.parquet"), "corr": _table(d / "correlation.parquet"),
                     "xi_theta": _table(d / "xi_theta.parquet"), "pf": _table(d / "force_distribution.parquet"),
                     "ev": _table(d / "error_vs_strain.parquet")})
    runs.sort(key=lambda r: _v(r["row"], "I"))
    rows = [r["row"] for r in runs]
    fits = sweep_fits(rows)
    figs: dict[str, str] = {}

    from matplotlib.ticker import NullFormatter

    def save(fig, name):
        for a in fig.axes:
            if a.get_xscale() == "log":
                a.xaxis.set_minor_formatter(NullFormatter())
        fig.tight_layout()
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=110)
        (outdir / f"{name}.png").write_bytes(buf.getvalue())
        fig.savefig(outdir / f"{name}.svg")
        plt.close(fig)
        figs[name] = base64.b64encode(buf.getvalue()).decode()

    I = np.array([_v(r, "I") for r in rows])
    Igrid = np.logspace(np.log10(np.nanmin(I) / 1.5), np.log10(np.nanmax(I) * 1.5), 200) if np.isfinite(I).any() else None

    def errbar(ax, x, key, label, **kw):
        y = np.array([_v(r, key) for r in rows])
        e = np.array([_v(r, key + "_se") for r in rows])
        ax.errorbar(x, y, yerr=e, fmt=kw.pop("fmt", "o"), capsize=3, label=label, **kw)

    def law_curve(ax, name, x=None, **kw):
        res = fits.get(name, {})
        if not res.get("ok") or Igrid is None:
            return
        p = [v["value"] for v in res["params"].values()]
        xs = Igrid if x is None else x
        ax.plot(xs, LAWS[name][2](xs, *p), "-", **kw)

    # Fig. 1a: mu, mu^s, mu^i against I
    fig, ax = plt.subplots(figsize=(5.5, 4))
    errbar(ax, I, "mu", r"$\mu$", color="k", fmt="s")
    if fits.get("f(A)", {}).get("ok"):   # the paper's f_0: one value for the sweep
        f0 = fits["f(A)"]["params"]["f_0"]
        for r in rows:
            b, bse = _v(r, "beta"), _v(r, "beta_se")
            r["mu_s_sweep"] = b * f0["value"]
            r["mu_s_sweep_se"] = abs(r["mu_s_sweep"]) * math.hypot(bse / b if b else math.nan, f0["se"] / f0["value"])
        errbar(ax, I, "mu_s_sweep", r"$\mu^s=\beta f_0$ ($f_0$ of the sweep)", color="tab:blue")
    else:
        errbar(ax, I, "mu_s", r"$\mu^s=\beta f_0$ ($f_0$ of each run)", color="tab:blue")
    errbar(ax, I, "mu_i", r"$\mu^i=\beta\mathcal{A}$", color="tab:red")
    law_curve(ax, "mu(I)", color="k", label="fit")
    if Igrid is not None:
        ax.plot(Igrid, mu_law(Igrid, PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"]), ":", color="gray",
                label="published fit")
    ax.set_xscale("log")
    ax.set_xlabel(r"$\mathcal{I}$")
    ax.set_ylabel("friction")
    ax.legend(fontsize=8)
    save(fig, "fig1a_mu_of_I")

    # Fig. 2a: f against A, snapshots and run means; A(I) and f(I)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for r in runs:
        fr = r["frames"]
        if fr is not None and "f_frame" in fr and "A_frame" in fr:
            ax.plot(fr["A_frame"], fr["f_frame"], ".", ms=2, alpha=0.4)
    A = np.array([_v(r, "A") for r in rows])
    errbar(ax, A, "f", "run means", color="k", fmt="s")
    if fits.get("f(A)", {}).get("ok"):
        p = fits["f(A)"]["params"]
        xs = np.linspace(0, np.nanmax(A) * 1.1 if np.isfinite(A).any() else 1, 50)
        ax.plot(xs, p["f_0"]["value"] + p["f_slope"]["value"] * xs, "k-",
                label=f"f = {p['f_0']['value']:.2f} + {p['f_slope']['value']:.2f} A")
    ax.set_xlabel(r"$\mathcal{A}$")
    ax.set_ylabel(r"$f=\delta F_y/(P d^{D-1})$")
    ax.legend(fontsize=8)
    errbar(ax2, I, "A", r"$\mathcal{A}$", color="tab:red")
    errbar(ax2, I, "f", r"$f$", color="tab:blue")
    law_curve(ax2, "A(I)", color="tab:red")
    ax2.set_xlabel(r"$\mathcal{I}$")
    ax2.legend(fontsize=8)
    save(fig, "fig2a_f_of_A")

    # Fig. 3a: beta, phi, Z, C against I
    fig, axs = plt.subplots(2, 2, figsize=(9, 7))
    for ax, key, law, lab in [(axs[0, 0], "beta", None, r"$\beta$"), (axs[0, 1], "phi", "phi(I)", r"$\phi$"),
                              (axs[1, 0], "Z", "Z(I)", r"$Z$"), (axs[1, 1], "C", "C(I)", r"$C$")]:
        errbar(ax, I, key, lab, color="k")
        if law:
            law_curve(ax, law, color="k")
        if key == "beta" and fits.get("f(A)", {}).get("ok"):
            f0 = fits["f(A)"]["params"]["f_0"]["value"]
            mu = np.array([_v(r, "mu") for r in rows])
            ax.plot(I, mu / (f0 + A), "x", color="tab:green", label=r"$\mu/(f_0+\mathcal{A})$")
            ax.legend(fontsize=8)
        ax.set_xscale("log")
        ax.set_xlabel(r"$\mathcal{I}$")
        ax.set_ylabel(lab)
    save(fig, "fig3a_beta_of_I")

    # The talk: C(l), xi against I, xi(theta), P(F)
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for r in runs:
        c = r["corr"]
        if c is not None:
            ax.errorbar(c["l"], c["C"], yerr=c.get("C_se"), ms=2, fmt=".-", label=r["row"]["run"])
    ax.axhline(0, color="gray", lw=0.5)
    ax.set_xlabel(r"$\ell/d$")
    ax.set_ylabel(r"$C(\ell)$")
    ax.legend(fontsize=7)
    errbar(ax2, I, "xi", r"$\xi$", color="k")
    if any(np.isfinite(_v(r, "xi_over_xi_el")) for r in rows):
        errbar(ax2, I, "xi_over_xi_el", r"$\xi/\xi_{el}$", color="tab:blue")
    ax2.set_xscale("log")
    ax2.set_xlabel(r"$\mathcal{I}$")
    ax2.legend(fontsize=8)
    save(fig, "correlation_length")

    fig = plt.figure(figsize=(5, 5))
    ax = fig.add_subplot(projection="polar")
    for r in runs:
        xt = r["xi_theta"]
        if xt is None:
            continue
        th = np.concatenate([xt["theta"], xt["theta"] + np.pi])
        xi = np.concatenate([xt["xi"], xt["xi"]])
        line, = ax.plot(th, xi, "o", ms=3, label=r["row"]["run"])
        o = r["summary"]["observables"]
        if "a0" in o and o["a0"]["value"] is not None:
            t = np.linspace(0, 2 * np.pi, 200)
            xm = np.nanmean(xt["xi"])
            ax.plot(t, xm * (1 - o["a0"]["value"] * np.sin(2 * (t - o["theta0"]["value"]))), "-",
                    color=line.get_color(), lw=0.8)
    ax.set_title(r"$\xi(\theta)$ and $(\xi/2\pi)(1-a_0\sin 2(\theta-\theta_0))$", fontsize=9)
    ax.legend(fontsize=6, loc="lower left")
    save(fig, "xi_theta")

    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    for r in runs:
        pf = r["pf"]
        if pf is None:
            continue
        lin = pf["scale"] == "linear"
        ax.plot(pf["F_over_mean"][lin], pf["P"][lin], ".-", ms=3, label=r["row"]["run"])
        ax2.loglog(pf["F_over_mean"][~lin], np.where(pf["P"][~lin] > 0, pf["P"][~lin], np.nan), ".-", ms=3)
    ax.set_yscale("log")
    ax.set_xlabel(r"$F/\langle F\rangle$")
    ax.set_ylabel(r"$P(F)$")
    ax2.set_xlabel(r"$F/\langle F\rangle$")
    ax.legend(fontsize=7)
    save(fig, "force_distribution")

    # Errors against run time: every main observable against sampled strain
    main = ["mu", "P_yy", "phi", "Z", "C", "beta", "A", "f", "xi"]
    fig, axs = plt.subplots(3, 3, figsize=(11, 9), sharex=True)
    for a, key in zip(axs.ravel(), main):
        for r in runs:
            ev = r["ev"]
            if ev is None or "sampled_strain" not in ev or f"{key}_se" not in ev:
                continue
            val = _v(r["row"], key)
            a.loglog(ev["sampled_strain"], ev[f"{key}_se"] / abs(val) if val else ev[f"{key}_se"], "o-", ms=3,
                     label=r["row"]["run"])
        a.set_title(key, fontsize=9)
        a.axhline(target.get(key, math.nan), color="gray", ls=":", lw=1)
    for a in axs[-1]:
        a.set_xlabel("sampled strain")
    for a in axs[:, 0]:
        a.set_ylabel("relative standard error")
    axs[0, 0].legend(fontsize=6)
    save(fig, "error_vs_strain_all")

    # Errors against run time: mu against strain and CPU seconds
    fig, (ax, ax2) = plt.subplots(1, 2, figsize=(9, 4))
    ev_rows = []
    for r in runs:
        ev = r["ev"]
        if ev is None or "sampled_strain" not in ev:
            continue
        mu = _v(r["row"], "mu")
        rel = ev["mu_se"] / abs(mu) if mu else ev["mu_se"]
        ax.loglog(ev["sampled_strain"], rel, "o-", ms=3, label=r["row"]["run"])
        ax2.loglog(ev["cpu_seconds"], rel, "o-", ms=3)
        r["prediction"] = {k: prediction(ev, _v(r["row"], k), t, k) for k, t in target.items()}
        for i in range(len(ev["frames"])):
            ev_rows.append({"run": r["row"]["run"], "sampled_strain": ev["sampled_strain"][i],
                            "cpu_seconds": ev["cpu_seconds"][i],
                            **{k: ev[k][i] for k in ev if k.endswith("_se")}})
    if ev_rows:
        s_all = np.array([e["sampled_strain"] for e in ev_rows])
        xs = np.array([s_all.min(), s_all.max()])
        ref = np.nanmedian([e["mu_se"] for e in ev_rows]) / abs(np.nanmedian([_v(r, "mu") for r in rows]))
        ax.loglog(xs, ref * np.sqrt(np.median(s_all) / xs), "k--", lw=0.8, label=r"$\propto$ strain$^{-1/2}$")
    for a in (ax, ax2):
        a.axhline(target.get("mu", 0.02), color="gray", ls=":", lw=1)
        a.set_ylabel(r"relative standard error of $\mu$")
    ax.set_xlabel("sampled strain")
    ax2.set_xlabel("CPU seconds")
    ax.legend(fontsize=7)
    save(fig, "error_vs_cost")

    fig, ax = plt.subplots(figsize=(5.5, 4))
    for r in runs:
        mu, se = _v(r["row"], "mu"), _v(r["row"], "mu_se")
        ax.loglog(_v(r["row"], "run_cpu_seconds"), se / abs(mu) if mu else math.nan, "o")
        ax.annotate(r["row"]["run"], (_v(r["row"], "run_cpu_seconds"), se / abs(mu) if mu else math.nan), fontsize=7)
    ax.set_xlabel("run CPU seconds")
    ax.set_ylabel(r"relative standard error of $\mu$")
    save(fig, "sweep_cost")

    # Tables
    published = compare_published(fits)
    write_rows(published, outdir / "published.csv")
    write_rows(rows, outdir / "sweep.csv")
    if ev_rows:
        write_rows(ev_rows, outdir / "error_vs_cost.csv")
    predictions = [{"run": r["row"]["run"], "observable": k, "target_relative_error": t,
                    "relative_error_now": _v(r["row"], k + "_se") / abs(_v(r["row"], k)) if _v(r["row"], k) else math.nan,
                    "sampled_strain_now": _v(r["row"], "sampled_strain"),
                    "strain_needed": r.get("prediction", {}).get(k, {}).get("strain", math.nan),
                    "cpu_seconds_needed": r.get("prediction", {}).get(k, {}).get("cpu_seconds", math.nan)}
                   for r in runs for k, t in target.items()]
    write_rows(predictions, outdir / "run_length_for_target.csv")
    provenance = [{"run": r["row"]["run"], "engine_version": r["meta"]["engine_version"],
                   "deck_sha256": r["meta"]["deck_sha256"], "seed": r["meta"]["scene"].get("seed"),
                   "mpi_ranks": r["meta"]["mpi_ranks"], "run_cpu_seconds": r["meta"]["cpu_seconds"],
                   "wall_seconds": r["meta"]["wall_seconds"], "steady": r["row"].get("steady"),
                   "verdict": r["row"].get("steady_verdict"),
                   "window_start_strain": r["row"].get("window_start_strain"),
                   "sampled_strain": r["row"].get("sampled_strain"),
                   "source": r["meta"].get("source", "run"),
                   "inputs": "; ".join(f"{i['path']} ({i['bytes']} bytes, sha256 {i['sha256']})" for i in
                                       (r["meta"].get("provenance") or {}).get("inputs", []))} for r in runs]
    write_rows(provenance, outdir / "provenance.csv")
    tmp = outdir / "fits.json.tmp"
    tmp.write_text(json.dumps(fits, indent=2, default=float) + "\n")
    tmp.replace(outdir / "fits.json")

    # HTML
    def tab(rows_, cols):
        head = "".join(f"<th>{html.escape(c)}</th>" for c in cols)
        body = ""
        for r in rows_:
            cells = []
            for c in cols:
                v = r.get(c, "")
                cells.append(f"<td>{v:.4g}</td>" if isinstance(v, float) else f"<td>{html.escape(str(v))}</td>")
            body += "<tr>" + "".join(cells) + "</tr>"
        return f"<table><tr>{head}</tr>{body}</table>"

    def img(name, caption):
        return (f'<figure id="{name}"><img alt="{name}" src="data:image/png;base64,{figs[name]}">'
                f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    main_cols = ["run", "I", "I_se", "mu", "mu_se", "phi", "Z", "C", "beta", "f", "A", "mu_s", "mu_i", "xi", "steady_verdict"]
    page = f"""<!doctype html><html><head><meta charset="utf-8"><title>shearcell report</title>
<style>body{{font-family:sans-serif;max-width:1100px;margin:auto}}table{{border-collapse:collapse;font-size:12px}}
td,th{{border:1px solid #ccc;padding:2px 6px}}figure{{display:inline-block;margin:8px}}img{{max-width:100%}}</style>
</head><body><h1>shearcell report</h1>
<p>{len(runs)} runs. Every value carries a standard error from blocks sized by reblocking; fits are weighted
by those errors with 95 % intervals from the fit covariance; runs without a steady state are shown but not fitted.</p>
<h2>Runs</h2>{tab(rows, main_cols)}
<h2>The paper (Macaulay &amp; Rognon)</h2>
{img("fig1a_mu_of_I", "Fig. 1a: mu, mu^s = beta f_0 and mu^i = beta A against I, with the mu(I) fit")}
{img("fig2a_f_of_A", "Fig. 2a: f against A (snapshots and run means) with f = f_0 + s A; A(I) and f(I)")}
{img("fig3a_beta_of_I", "Fig. 3a: beta against I (x: mu/(f_0 + A)), phi, Z and C against I with their fits")}
<h2>Fitted constants against the published ones</h2>{tab(published, ["law", "constant", "value", "se", "ci95_low", "ci95_high", "published", "ratio"])}
<h2>The talk (Lois, Lemaitre &amp; Carlson)</h2>
{img("correlation_length", "C(l) of force magnitudes and xi against I")}
{img("xi_theta", "xi(theta) with the fit (xi/2pi)(1 - a_0 sin 2(theta - theta_0))")}
{img("force_distribution", "P(F/<F>) on linear and logarithmic axes")}
<h2>Error against run time</h2>
{img("error_vs_strain_all", "relative standard error of each main observable against the sampled strain")}
{img("error_vs_cost", "relative standard error of mu against sampled strain and CPU seconds")}
{img("sweep_cost", "cost of each point against its error")}
<p>Sampled strain and CPU seconds predicted to reach the target error (SE = a/sqrt(strain), a from
the whole window; CPU = the fixed cost of compression and unsampled strain plus the measured cost
per strain).</p>
{tab(predictions, ["run", "observable", "target_relative_error", "relative_error_now", "sampled_strain_now", "strain_needed", "cpu_seconds_needed"])}
<h2>Provenance</h2>{tab(provenance, list(provenance[0]) if provenance else [])}
</body></html>"""
    tmp = outdir / "index.html.tmp"
    tmp.write_text(page)
    tmp.replace(outdir / "index.html")
    return outdir / "index.html"
