#!/usr/bin/env python3
"""docs/validation.md from the gathered tables of the validation sweeps (never typed by hand).

    python scripts/validation_record.py [--root /root/shearcell-paper] [--out docs/validation.md]
                                        [--data docs/validation] [--jobs docs/validation/jobs.json]

``--root`` is the folder the sweeps ran in (scripts/paper_cluster.py: ``results/<sweep>/runs/*``).
For the paper sweep (``--config``, default config/paper.yaml) the complete runs (analysed, their
outputs checked) are gathered by :func:`shearcell.analysis.gather.gather_rows` (the table of
``shearcell gather``, written to ``<data>/paper/summary.csv``), fitted by
:func:`shearcell.analysis.fits.sweep_fits` and compared with the published laws point by point
(:func:`shearcell.analysis.fits.pointwise_published`, plus beta, whose published law follows from
the paper's mu = beta f and f = f_0 + A). The figures are the report's (``shearcell report``),
copied small, and one of ratios. The companion sweeps (``--finite-size``, ``--paper3d``) are
planned (``shearcell plan``) and compared where they have complete runs. Runs that are not
complete are listed as missing, with how far they got. Every table the page shows is also written
as CSV under ``--data``; every number on the page is formatted from those rows by :func:`fmt`.
"""
from __future__ import annotations

import argparse
import json
import math
import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(REPO))

from shearcell.analysis.errors import ShearcellError  # noqa: E402
from shearcell.analysis.fits import (PUBLISHED, PUBLISHED_LAW_TEXT, PUBLISHED_LAWS, compare_published,  # noqa: E402
                                     mu_law, pointwise_published, sweep_fits)
from shearcell.analysis.gather import gather_rows, read_analysis  # noqa: E402
from shearcell.analysis.tables import write_rows  # noqa: E402
from shearcell.plan import plan_scene  # noqa: E402
from shearcell.scene import Scene, load_yaml  # noqa: E402
from shearcell.sweep import expand_config  # noqa: E402

DEFAULT_ROOT = Path("/root/shearcell-paper")

#: relative tolerance of each comparison with a published law. A point agrees when its ratio to the
#: law is within the tolerance of 1 to within two standard errors: |r - 1| <= tol + 2 se_r.
#: phi, mu, C and f - A: "within a few per cent" is what a correct implementation gives
#: (docs/physics.md); Z, beta, A and alpha_l depend on kappa, e and the contact definition, so 10 %.
TOLERANCE = {"mu": 0.05, "mu_c": 0.05, "phi": 0.02, "Z": 0.10, "C": 0.05, "beta": 0.10, "A": 0.10, "f_minus_A": 0.05,
             "alpha_l": 0.10, "a0": 0.25}
SIGMAS = 2.0
SYMBOL = {"mu": "μ", "mu_c": "μ_c", "phi": "φ", "Z": "Z", "C": "C", "beta": "β", "A": "A", "f_minus_A": "(f − A)/f₀",
          "alpha_l": "α_l", "a0": "a₀"}
#: the constants' tolerance: that of the law they belong to
CONSTANT_TOLERANCE = {"mu_0": "mu", "mu_2": "mu", "I_0": "mu", "phi_0": "phi", "phi_slope": "phi",
                      "Z_0": "Z", "Z_a": "Z", "Z_b": "Z", "C_inf": "C", "C_c": "C", "I_c": "C",
                      "A_slope": "A", "f_0": "f_minus_A", "alpha_l": "alpha_l"}
TALK_A0 = 0.21
QUANTITIES = [  # (key, heading, published law in words)
    ("mu", "μ(I)", "μ₀ + (μ₂ − μ₀)/(I₀/I + 1), μ₀ = 0.26, μ₂ = 0.88, I₀ = 0.29"),
    ("mu_c", "μ_c(I) = τ_c/P_c: the paper's μ, from the contact stress alone",
     "the same μ(I) law: the paper computes its stress from the contact forces only (docs/physics.md)"),
    ("phi", "φ(I)", "0.81 − 0.29 I"),
    ("Z", "Z(I)", "4.0 − 3.7 I^0.21"),
    ("C", "C(I)", "0.46 − 0.25 exp(−I/0.29)"),
    ("beta", "β(I)", "μ(I)/(f₀ + A(I)) with the published μ(I), f₀ = 1.1 and A = 11 I (μ = β f, f = f₀ + A)"),
    ("A", "A(I)", "11 I"),
    ("f_minus_A", "f(A)/f₀: (f − A)/f₀", "f = f₀ + A with f₀ = 1.1 (Eq. 6), i.e. (f − A)/f₀ = 1"),
    ("alpha_l", "α_l", "0.72 (the paper); 0.36 expected from its own definition (docs/physics.md)"),
]
BETA_TEXT = "mu_pub(I)/(1.1 + 11 I)"
COMPARE_KEYS = ("mu", "mu_c", "phi", "Z", "C", "beta", "A", "f", "alpha_l", "xi")
FIGURES = {  # report figure -> caption here
    "fig1a_mu_of_I": "μ, μˢ = β f₀ and μⁱ = β A against I, with the μ(I) fit and the published law (dotted)",
    "fig2a_f_of_A": "f against A with the sweep's f = f₀ + s A and the published f = 1.1 + A; A(I) and f(I)",
    "fig3a_beta_of_I": "β, φ, Z and C against I with their fits and the published laws (dotted)",
    "correlation_length": "C(ℓ) of the force magnitudes, ξ against I and ξ/ξ_el",
    "force_distribution": "P(F/⟨F⟩) on logarithmic axes",
}


# ---------------------------------------------------------------- numbers

def _num(v) -> float:
    try:
        return math.nan if v is None or v == "" else float(v)
    except (TypeError, ValueError):
        return math.nan


def sig(v, digits: int = 4) -> str:
    """``v`` to ``digits`` significant digits ("—" when not finite)."""
    v = _num(v)
    if not math.isfinite(v):
        return "—"
    return f"{v:.{digits}g}"


def fmt(v, se=None, digits: int = 4) -> str:
    """"v ± se" with v to ``digits`` and se to 2 significant digits (the page's one format)."""
    if se is None or not math.isfinite(_num(se)):
        return sig(v, digits)
    return f"{sig(v, digits)} ± {sig(se, 2)}"


def _ratio_verdict(r: float, r_se: float, tol: float) -> str:
    if not math.isfinite(r):
        return "not determined"
    se = r_se if math.isfinite(r_se) else 0.0
    return "agrees" if abs(r - 1) <= tol + SIGMAS * se else "disagrees"


def beta_law(I):
    return mu_law(I, PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"]) / (
        PUBLISHED["f_0"] + PUBLISHED["A_slope"] * np.asarray(I, float))


def pointwise_rows(rows: list[dict]) -> list[dict]:
    """fits.pointwise_published, plus beta against its published law, each with its tolerance and verdict."""
    laws = dict(PUBLISHED_LAWS, beta=beta_law)
    texts = dict(PUBLISHED_LAW_TEXT, beta=BETA_TEXT)
    out = pointwise_published(rows)
    for r in rows:                       # beta, by the same formula as pointwise_published
        if r.get("steady", True) not in (True, "True", "true", 1):
            continue
        I, I_se = _num(r.get("I")), np.nan_to_num(_num(r.get("I_se")))
        y, se = _num(r.get("beta")), _num(r.get("beta_se"))
        if not (math.isfinite(I) and I > 0 and math.isfinite(y)):
            continue
        g, h = float(laws["beta"](I)), 1e-6 * I
        dg = float((laws["beta"](I + h) - laws["beta"](I - h)) / (2 * h))
        rse = math.sqrt((se / g) ** 2 + (y * dg / g ** 2 * I_se) ** 2) if math.isfinite(se) else math.nan
        out.append({"run": r.get("run"), "I": I, "quantity": "beta", "value": y, "se": se,
                    "published_law": texts["beta"], "published_at_I": g, "ratio": y / g, "ratio_se": rse,
                    "note": "derived from the paper's mu(I), f_0 and A(I)"})
    for p in out:
        p["tolerance"] = TOLERANCE[p["quantity"]]
        p["verdict"] = _ratio_verdict(p["ratio"], p["ratio_se"], p["tolerance"])
        if p["quantity"] == "alpha_l":
            e = 0.36
            p["ratio_to_expected_se"] = p["se"] / e if math.isfinite(_num(p["se"])) else math.nan
            p["verdict_to_expected"] = _ratio_verdict(p["ratio_to_expected"], p["ratio_to_expected_se"], p["tolerance"])
    return sorted(out, key=lambda p: ([q for q, _, _ in QUANTITIES].index(p["quantity"]), p["I"]))


def xi_rows(rows: list[dict]) -> list[dict]:
    """xi and xi/xi_el (the talk: xi >= xi_el, xi = 1.25 xi_el at e = 0.75), a_0 against the talk's 0.21."""
    out = []
    for r in sorted(rows, key=lambda r: _num(r.get("I"))):
        ratio, rse = _num(r.get("xi_over_xi_el")), _num(r.get("xi_over_xi_el_se"))
        if not r.get("xi_el_reference"):
            v = "not determined: no reference run (ξ_el) complete"
        elif math.isfinite(ratio):
            v = "consistent (ξ ≥ ξ_el)" if ratio - 1 >= -SIGMAS * (rse if math.isfinite(rse) else 0) else "violates ξ ≥ ξ_el"
        else:
            v = str(r.get("xi_over_xi_el_status") or "not determined")
        a0, a0se = _num(r.get("a0")), _num(r.get("a0_se"))
        ar = a0 / TALK_A0
        out.append({"run": r.get("run"), "I": _num(r.get("I")), "xi": _num(r.get("xi")), "xi_se": _num(r.get("xi_se")),
                    "xi_status": r.get("xi_status") or "", "xi_range": r.get("xi_range") or "",
                    "xi_over_xi_el": ratio, "xi_over_xi_el_se": rse, "xi_verdict": v,
                    "a0": a0, "a0_se": a0se, "a0_ratio_to_talk": ar,
                    "a0_ratio_se": a0se / TALK_A0 if math.isfinite(a0se) else math.nan,
                    "a0_verdict": _ratio_verdict(ar, a0se / TALK_A0 if math.isfinite(a0se) else math.nan,
                                                 TOLERANCE["a0"])})
    return out


def pf_rows(rows: list[dict]) -> list[dict]:
    """P(F): the talk's flow signature is no peak (a monotonic decay with an exponential tail)."""
    out = []
    for r in sorted(rows, key=lambda r: _num(r.get("I"))):
        peak = r.get("PF_has_peak")
        peak = peak in (True, "True", "true", 1) if peak not in (None, "") else None
        out.append({"run": r.get("run"), "I": _num(r.get("I")), "has_peak": peak,
                    "peak_F_over_mean": _num(r.get("PF_peak_F_over_mean")),
                    "tail_decay": _num(r.get("PF_tail_decay")), "tail_decay_se": _num(r.get("PF_tail_decay_se")),
                    "verdict": ("not determined" if peak is None else
                                "disagrees (a peak: the jamming signature)" if peak else "agrees (no peak)")})
    return out


def constant_rows(fits: dict) -> list[dict]:
    out = []
    for c in compare_published(fits):
        tol = TOLERANCE[CONSTANT_TOLERANCE[c["constant"]]]
        c["chi2_per_dof"] = _num(fits.get(c["law"], {}).get("chi2_per_dof"))
        c["n_runs"] = fits.get(c["law"], {}).get("n")
        c["tolerance"] = tol
        c["verdict"] = _ratio_verdict(c["ratio"], c["ratio_se"], tol)
        out.append(c)
    return out


# ---------------------------------------------------------------- runs

def sweep_state(root: Path, config_path: Path) -> dict:
    """Expected runs of a config, which are complete, and how far the others got."""
    cfg = load_yaml(config_path)
    runs = expand_config(cfg, _rel(config_path))
    res = root / cfg.get("results", "results")
    complete, missing, stale = {}, {}, []
    for name, scene in runs.items():
        d = res / "runs" / name
        try:
            meta, summary = read_analysis(d)
            complete[name] = d
            # the scene that ran (meta.json), not scene.yaml, which the workflow rewrites first
            if Scene.from_dict(meta["scene"], str(d / "meta.json")).to_yaml() != scene.to_yaml():
                stale.append(name)
            continue
        except (ShearcellError, OSError, ValueError):
            pass
        inc = d / "incomplete" / "meta.json"
        if (d / "meta.json").exists():
            missing[name] = "simulated, not analysed yet"
        elif inc.exists():
            m = json.loads(inc.read_text())
            sessions = m.get("sessions") or []
            end = (m.get("derived") or {}).get("step_end")
            # the newest checkpoint on disk (a running job has not recorded its own yet)
            on_disk = [int(q.name.split(".")[1]) for q in (d / "incomplete").glob("*.restart")
                       if q.name.split(".")[1].isdigit()]
            ck = max([m.get("checkpoint_step") or 0, *on_disk,
                      *(s.get("checkpoint_step") or 0 for s in sessions)])
            frac = f", checkpoint at step {ck} of {end} ({100 * ck / end:.0f} %)" if end and ck else ""
            missing[name] = f"{m.get('status', '?')} after {len(sessions)} job(s){frac}"
        else:
            missing[name] = "not started"
    return {"config": cfg, "runs": runs, "results": res, "complete": complete, "missing": missing,
            "stale": stale}


def cost_rows(state: dict, rows: list[dict]) -> list[dict]:
    out = []
    by = {r["run"]: r for r in rows}
    for name, d in state["complete"].items():
        meta = json.loads((d / "meta.json").read_text())
        ranks = int(meta.get("mpi_ranks") or 1)
        plan = plan_scene(state["runs"][name], ranks)
        cpu = _num(meta.get("cpu_seconds"))
        r = by.get(name, {})
        out.append({"run": name, "N": state["runs"][name].N, "ranks": ranks, "plan_cpu_seconds": plan.cpu_seconds,
                    "run_cpu_seconds": cpu, "run_over_plan": cpu / plan.cpu_seconds if plan.cpu_seconds else math.nan,
                    "cpu_hours": cpu / 3600.0, "analysis_cpu_seconds": _num(r.get("analysis_cpu_seconds")),
                    "wall_seconds": _num(meta.get("wall_seconds")), "sessions": len(meta.get("sessions") or []),
                    "restarts": len(meta.get("restarts") or [])})
    return out


def plan_rows(state: dict) -> list[dict]:
    ranks = 1
    return [{"run": n, "N": s.N, "dimension": s.dimension, "I": s.inertial_number,
             "sampling_strain": s.data["strain"]["sampling"],
             "plan_cpu_seconds": plan_scene(s, ranks).cpu_seconds,
             "status": "complete" if n in state["complete"] else state["missing"].get(n, "")}
            for n, s in state["runs"].items()]


def companion_compare(state: dict, base_rows: list[dict], base_N: int) -> list[dict]:
    """Each complete finite-size run against the paper run at the same imposed I (the paper's N)."""
    if not state["complete"]:
        return []
    rows = gather_rows(list(state["complete"].values()))
    base = {round(_num(r.get("I_imposed")), 12): r for r in base_rows if r.get("N") == base_N}
    out = []
    for r in rows:
        b = base.get(round(_num(r.get("I_imposed")), 12))
        if b is None:
            continue
        for d in differences(r, b):
            out.append({"run": r["run"], "reference": b["run"], "N": r.get("N"),
                        "sampled_strain": _num(r.get("sampled_strain")), "I_imposed": _num(r.get("I_imposed")), **d})
    return out


def differences(r: dict, b: dict) -> list[dict]:
    """Each COMPARE_KEYS quantity of row ``r`` against row ``b``: the difference, its combined error
    and whether it exceeds SIGMAS of it (quantities missing in either row left out)."""
    out = []
    for k in COMPARE_KEYS:
        v, s, bv, bs = (_num(x) for x in (r.get(k), r.get(k + "_se"), b.get(k), b.get(k + "_se")))
        if not (math.isfinite(v) and math.isfinite(bv)):
            continue
        sd = math.hypot(s, bs) if math.isfinite(s) and math.isfinite(bs) else math.nan
        diff = v - bv
        out.append({"quantity": k, "value": v, "se": s, "reference_value": bv, "reference_se": bs,
                    "difference": diff, "difference_se": sd, "difference_over_se": diff / sd if sd else math.nan,
                    "exceeds_errors": bool(math.isfinite(sd) and abs(diff) > SIGMAS * sd)})
    return out


#: the sensitivity sweep's reference: the unchanged scene at its N and I, a run of another sweep
#: (``--sensitivity-reference``)
SENSITIVITY_REFERENCE = "finite-size/fs-N2000-I0.5"


def sensitivity_compare(state: dict, ref_state: dict | None, name: str) -> list[dict]:
    """Each complete sensitivity run (one contact choice changed) against the unchanged scene (the
    run ``name`` of ``ref_state``), and mu against the published law at the run's measured I."""
    if not state["complete"] or ref_state is None or name not in ref_state["complete"]:
        return []
    ref = gather_rows([ref_state["complete"][name]])[0]
    out = []
    for r in gather_rows(list(state["complete"].values())):
        changed = scene_change(state["runs"][r["run"]], ref_state["runs"][name])
        for d in differences(r, ref):
            row = {"run": r["run"], "reference": name, "reference_I": _num(ref.get("I")), "changed": changed,
                   "I": _num(r.get("I")), **d}
            k, v, s = d["quantity"], d["value"], d["se"]
            if k == "mu":
                law = mu_law(row["I"], PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"])
                row.update(published=law, ratio=v / law, ratio_se=s / law if math.isfinite(s) else math.nan)
            out.append(row)
    return out


def scene_change(scene: Scene, ref: Scene) -> str:
    """The fields in which a scene differs from the reference, as 'field = value' (its words)."""
    def flat(d, pre=""):
        for k, v in d.items():
            if isinstance(v, dict):
                yield from flat(v, f"{pre}{k}.")
            else:
                yield f"{pre}{k}", v
    a, b = dict(flat(scene.data)), dict(flat(ref.data))
    return ", ".join(f"{k} = {a[k]:g}" if isinstance(a[k], float) else f"{k} = {a[k]}"
                     for k in sorted(a) if k in b and a[k] != b[k] and k not in ("observables", "name")
                     and not k.startswith("correlation.")) or "nothing"


# ---------------------------------------------------------------- figures

def figures(state: dict, table: Path, figdir: Path, points: list[dict]) -> dict:
    """The report's figures (run through shearcell.report on the gathered table), and the ratios."""
    from shearcell.report import build_report
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    figdir.mkdir(parents=True, exist_ok=True)
    made = {}
    with tempfile.TemporaryDirectory() as tmp:
        try:
            build_report(list(state["complete"].values()), Path(tmp), table=table)
        except (ShearcellError, ValueError) as exc:
            made["report"] = f"the report could not be built: {exc}"
        else:
            for name in FIGURES:
                src = Path(tmp) / f"{name}.png"
                if src.exists():
                    _small_png(src, figdir / f"{name}.png", plt)
                    made[name] = figdir / f"{name}.png"
    fig, ax = plt.subplots(figsize=(6.5, 4))
    for q, label, _ in QUANTITIES:
        ps = [p for p in points if p["quantity"] == q]
        if ps:
            ax.errorbar([p["I"] for p in ps], [p["ratio"] for p in ps], yerr=[_num(p["ratio_se"]) for p in ps],
                        fmt="o-", ms=3, capsize=2, label=label)
    ax.axhline(1, color="gray", lw=0.8)
    ax.set_xscale("log")
    ax.set_xlabel("I")
    ax.set_ylabel("measured / published law at the measured I")
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(figdir / "ratios.png", dpi=80)
    plt.close(fig)
    made["ratios"] = figdir / "ratios.png"
    return made


def _small_png(src: Path, dst: Path, plt) -> None:
    """The report's PNG, halved in each direction when above 120 kB (the record keeps figures small)."""
    if src.stat().st_size <= 120_000:
        shutil.copyfile(src, dst)
        return
    tmp = dst.with_name(dst.stem + ".tmp.png")
    plt.imsave(tmp, plt.imread(src)[::2, ::2])
    tmp.replace(dst)


# ---------------------------------------------------------------- page

def _table(header: list[str], body: list[list[str]]) -> str:
    if not body:
        return "_(none yet)_\n"
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    lines += ["| " + " | ".join(row) + " |" for row in body]
    return "\n".join(lines) + "\n"


def _jobs_section(jobs_path: Path | None) -> str:
    if jobs_path is None or not jobs_path.exists():
        return "_No job record (python scripts/job_record.py writes it)._\n"
    rec = json.loads(jobs_path.read_text())
    states: dict[str, int] = {}
    for j in rec["jobs"]:
        states[j["state"]] = states.get(j["state"], 0) + 1
    head = (f"Recorded {rec['generated']} by `{rec['command']}` ({jobs_path.name}, {jobs_path.with_suffix('.csv').name}): "
            f"{len(rec['jobs'])} SLURM jobs (" + ", ".join(f"{v} {k}" for k, v in sorted(states.items())) + ").")
    eng = rec.get("engines_running") or []
    if eng:
        head += (f" Engines running then: {len(eng)}, niceness "
                 + ", ".join(sorted({str(e['nice']) for e in eng})) + " (inherited from slurmd, started under nice -n 19).")
    head += "\n\n"
    body = []
    for r in sorted(rec["runs"], key=lambda r: (r["sweep"], r["run"])):
        body.append([r["sweep"], r["run"], r["status"], str(r["simulate_jobs"]), ", ".join(r["simulate_job_states"]),
                     str(r["sessions"]), ", ".join(r["outcomes"]),
                     ", ".join(str(s) for s in r["resumed_from_steps"]) or "—",
                     sig(r["simulate_jobs_elapsed_seconds"], 5), sig(r["cpu_seconds"], 5)])
    return head + _table(["sweep", "run", "status", "simulate jobs", "job states", "engine sessions", "outcomes",
                          "resumed from steps", "jobs' wall s", "engine CPU s"], body)


def render(ctx: dict) -> str:
    st, rows, points = ctx["state"], ctx["rows"], ctx["points"]
    n_exp, n_done = len(st["runs"]), len(st["complete"])
    L = ["# Validation record: the paper's sweep at its own scale", "",
         f"Generated {ctx['generated']} by `{ctx['command']}` from the gathered table "
         f"`{ctx['table']}` (the rows of `shearcell gather` over the complete runs of `{ctx['config']}`). "
         "Do not edit: every number below is formatted from the CSV files beside this page "
         f"(`{ctx['data']}/`).", "",
         "## Status", "",
         f"**{n_done} of {n_exp} runs of `{ctx['config']}` are complete**"
         + (" (the sweep is finished)." if n_done == n_exp else
            "; the record below is built from those only, and every law, fit and verdict may change when the "
            "missing runs arrive."), ""]
    if st["missing"]:
        L += ["Missing runs:", ""] + [f"- `{n}`: {why}" for n, why in st["missing"].items()] + [""]
    if st["stale"]:
        L += ["Complete runs whose scene is no longer the config's (shown below as they are; the workflow redoes "
              "them): " + ", ".join(f"`{n}`" for n in st["stale"]) + ".", ""]
    unsteady = [r for r in rows if r.get("steady", True) not in (True, "True", "true", 1)]
    if unsteady:
        L += ["Complete runs without a steady state (left out of every comparison and fit below; the reference "
              "state needs none):", "",
              _table(["run", "I imposed", "I measured", "φ", "μ", "verdict"],
                     [[str(r["run"]), sig(r.get("I_imposed")), fmt(r.get("I"), r.get("I_se")), fmt(r.get("phi"), r.get("phi_se")),
                       fmt(r.get("mu"), r.get("mu_se")), str(r.get("steady_verdict"))] for r in unsteady])]
    L += ["Scene: " + ctx["scene_text"], "", ctx["preflight"], "",
          "## Observables against the published laws", "",
          "Each steady run's value (± its standard error) beside the published law at the run's measured I, "
          "their ratio (± its error, from the value's and I's errors), and a verdict: **agrees** when "
          f"|ratio − 1| ≤ tolerance + {SIGMAS:g} × its error, else **disagrees**. Tolerances: "
          + ", ".join(f"{SYMBOL[k]} {100 * v:g} %" for k, v in TOLERANCE.items() if k != "a0")
          + " (φ, μ, C and f − A: 'within a few per cent' is what a correct implementation gives at the usual contact "
            "choices; Z, β, A and α_l depend on κ, e and the contact definition; docs/physics.md). Table: "
          f"`{ctx['data']}/pointwise.csv`.", ""]
    for q, heading, law in QUANTITIES:
        ps = [p for p in points if p["quantity"] == q]
        L += [f"### {heading}", "", f"Published: {law}.", ""]
        body = [[p["run"], sig(p["I"]), fmt(p["value"], p["se"]), sig(p["published_at_I"]),
                 fmt(p["ratio"], p["ratio_se"]), p["verdict"]] for p in ps]
        hdr = ["run", "I", "measured", "published at I", "ratio", "verdict"]
        if q == "alpha_l":
            hdr += ["ratio to 0.36", "verdict to 0.36"]
            for b, p in zip(body, ps):
                b += [fmt(p["ratio_to_expected"], p["ratio_to_expected_se"]), p["verdict_to_expected"]]
        L += [_table(hdr, body)]
    xr = ctx["xi"]
    L += ["### ξ(I)", "",
          "Published (the talk, fixed-volume flows of another model): no law ξ(I); ξ ≥ ξ_el, with ξ = 1.25 ξ_el at "
          f"e = 0.75; the anisotropy a₀ = {TALK_A0} (tolerance {100 * TOLERANCE['a0']:g} %). "
          f"ξ_el is the ξ of the reference run `{ctx['reference'] or '(none)'}`. Table: `{ctx['data']}/xi.csv`.", "",
          _table(["run", "I", "ξ/d", "ξ status", "ξ/ξ_el", "verdict", "a₀", "a₀/0.21", "verdict"],
                 [[x["run"], sig(x["I"]), fmt(x["xi"], x["xi_se"]), x["xi_status"],
                   fmt(x["xi_over_xi_el"], x["xi_over_xi_el_se"]), x["xi_verdict"], fmt(x["a0"], x["a0_se"]),
                   fmt(x["a0_ratio_to_talk"], x["a0_ratio_se"]), x["a0_verdict"]] for x in xr]),
          "### P(F)", "",
          "Published (the talk): a peak of P(F/⟨F⟩) at F > 0 is the jamming signature; in flow it disappears and P(F) "
          f"decays monotonically with an exponential tail P ~ exp(−x/x_tail). Table: `{ctx['data']}/pf.csv`.", "",
          _table(["run", "I", "peak", "peak at F/⟨F⟩", "tail x_tail", "verdict"],
                 [[p["run"], sig(p["I"]), str(p["has_peak"]), sig(p["peak_F_over_mean"]),
                   fmt(p["tail_decay"], p["tail_decay_se"]), p["verdict"]] for p in ctx["pf"]])]
    L += ["## Fitted constants against the published ones", "",
          "Weighted fits over the steady runs (`shearcell.analysis.fits.sweep_fits`; 95 % intervals; a fit with "
          "χ²/dof above 1 has its errors scaled). The ratio and its verdict only for a determined fit, with the "
          f"tolerance of its law. Table: `{ctx['data']}/constants.csv`.", "",
          _table(["law", "constant", "fitted", "95 % interval", "published", "ratio", "χ²/dof", "runs", "verdict",
                  "status"],
                 [[c["law"], c["constant"], fmt(c["value"], c["se"]), f"[{sig(c['ci95_low'])}, {sig(c['ci95_high'])}]",
                   sig(c["published"]), fmt(c["ratio"], c["ratio_se"]), sig(c["chi2_per_dof"], 3), str(c["n_runs"]),
                   c["verdict"], c["status"]] for c in ctx["constants"]])]
    notes = sorted({c["constant"]: c["note"] for c in ctx["constants"] if c["note"]}.items())
    if notes:
        L += ["Notes on the published constants:", ""] + [f"- {k}: {v}" for k, v in notes] + [""]
    L += ["## Where the reproduction disagrees", ""]
    dis = sorted({p["quantity"] for p in points if p["verdict"] == "disagrees"})
    if not dis:
        L += ["No point disagrees beyond its tolerance" + (" (so far)." if st["missing"] else "."), ""]
    for q in dis:
        ps = [p for p in points if p["quantity"] == q and p["verdict"] == "disagrees"]
        L += [f"- **{q}** at I = " + ", ".join(sig(p["I"], 3) for p in ps) + ": ratios "
              + ", ".join(fmt(p["ratio"], p["ratio_se"], 3) for p in ps) + ". " + EXPLANATION.get(q, UNEXPLAINED)
              + _size_evidence(q, ps, ctx) + _contact_evidence(q, ctx)]
    L += ["", f"Nothing was tuned to the published numbers: the scene is the one of `{ctx['config']}`, fixed before "
          "any of these runs.", ""]
    L += ["## Figures", ""]
    for name, path in ctx["figures"].items():
        if name == "report":
            L += [f"_{path}_", ""]
        elif name == "ratios":
            L += [f"![measured over published]({path})", "",
                  "Every quantity's ratio to its published law at the measured I (1: agreement).", ""]
        else:
            L += [f"![{name}]({path})", "", FIGURES[name] + ".", ""]
    cost = ctx["cost"]
    tot_plan = sum(c["plan_cpu_seconds"] for c in cost)
    tot_run = sum(c["run_cpu_seconds"] for c in cost)
    L += ["## Cost", "",
          "Engine CPU seconds of each complete run (its meta.json, summed over the jobs that carried it) against "
          "the prediction of `shearcell plan` for the same scene and ranks; CPU hours per point; the analysis's CPU "
          f"seconds. Table: `{ctx['data']}/cost.csv`.", "",
          _table(["run", "N", "ranks", "plan CPU s", "run CPU s", "run/plan", "CPU h", "analysis CPU s", "wall s",
                  "engine sessions", "restarts"],
                 [[c["run"], str(c["N"]), str(c["ranks"]), sig(c["plan_cpu_seconds"]), sig(c["run_cpu_seconds"]),
                   sig(c["run_over_plan"], 3), sig(c["cpu_hours"], 3), sig(c["analysis_cpu_seconds"], 3),
                   sig(c["wall_seconds"]), str(c["sessions"]), str(c["restarts"])] for c in cost])]
    if cost:
        L += [f"Complete runs: {sig(tot_run / 3600, 3)} CPU hours spent against {sig(tot_plan / 3600, 3)} planned "
              f"(ratio {sig(tot_run / tot_plan, 3)}); the whole sweep is planned at "
              f"{sig(ctx['plan_total'] / 3600, 3)} CPU hours on one rank per run.", ""]
    else:
        L += [f"The whole sweep is planned at {sig(ctx['plan_total'] / 3600, 3)} CPU hours on one rank per run.", ""]
    L += ["## What each job did", "",
          "Each run longer than its job's time limit checkpoints before the limit and the next job resumes it "
          "(profiles/slurm; the runs' time limits are at most 30 minutes here, shorter than the longest runs).", "",
          _jobs_section(ctx["jobs"])]
    L += ["## Companion sweeps (planned)", ""]
    for label, comp in ctx["companions"]:
        if comp is None:
            continue
        cst, cmp_rows = comp["state"], comp["compare"]
        L += [f"### {label}: `{comp['config']}`", "", comp["purpose"], "",
              f"`shearcell plan {comp['config']}`: {len(cst['runs'])} runs, "
              f"{sig(sum(p['plan_cpu_seconds'] for p in comp['plan']) / 3600, 3)} CPU hours on one rank per run; "
              f"{len(cst['complete'])} complete. "
              + (f"Run on this machine, not on the cluster (cheap): `snakemake --configfile {comp['config']} --cores 1` "
                 f"in `{ctx['root']}`." if comp["slug"] == "sensitivity" else
                 "On the same cluster, in the order of the stages under 'How to resume'."), "",
              _table(["run", "D", "N", "I", "sampled strain", "plan CPU s", "status"],
                     [[p["run"], str(p["dimension"]), str(p["N"]), sig(p["I"]), sig(p["sampling_strain"]),
                       sig(p["plan_cpu_seconds"]), p["status"]] for p in comp["plan"]])]
        if cmp_rows and comp["slug"] == "sensitivity":
            mus = [c for c in cmp_rows if c["quantity"] == "mu"]
            L += [f"μ of each run against the published law at its measured I (reference `{mus[0]['reference']}`: "
                  f"μ = {fmt(mus[0]['reference_value'], mus[0]['reference_se'])}). Table: "
                  f"`{ctx['data']}/{comp['slug']}.csv`.", "",
                  _table(["run", "changed", "I", "μ", "published μ(I)", "ratio", "Δμ/σ from the reference"],
                         [[c["run"], c["changed"], sig(c["I"], 3), fmt(c["value"], c["se"]), sig(c["published"]),
                           fmt(c["ratio"], c["ratio_se"], 3), sig(c["difference_over_se"], 3)] for c in mus]),
                  f"Every quantity against the reference, in units of the combined error; **exceeds** when "
                  f"|Δ| > {SIGMAS:g} σ.", "",
                  _table(["run", "quantity", "value", "reference", "Δ", "Δ/σ", ""],
                         [[c["run"], c["quantity"], fmt(c["value"], c["se"]),
                           fmt(c["reference_value"], c["reference_se"]), fmt(c["difference"], c["difference_se"]),
                           sig(c["difference_over_se"], 3), "**exceeds**" if c["exceeds_errors"] else ""]
                          for c in cmp_rows])]
        elif cmp_rows:
            L += [f"Differences from the paper run at the same imposed I (N = {ctx['base_N']}, "
                  f"{sig(ctx['base_strain'], 3)} strain sampled), in units of the combined "
                  f"error; **exceeds** when |Δ| > {SIGMAS:g} σ. Table: `{ctx['data']}/{comp['slug']}.csv`.", "",
                  _table(["run", "reference", "quantity", "value", "reference", "Δ", "Δ/σ", ""],
                         [[c["run"], c["reference"], c["quantity"], fmt(c["value"], c["se"]),
                           fmt(c["reference_value"], c["reference_se"]), fmt(c["difference"], c["difference_se"]),
                           sig(c["difference_over_se"], 3), "**exceeds**" if c["exceeds_errors"] else ""]
                          for c in cmp_rows])]
    L += [RESUME.format(root=ctx["root"]), ""]
    return "\n".join(L)


def _size_evidence(q: str, ps: list[dict], ctx: dict) -> str:
    """What the finite-size and run-length runs at the same imposed I say about a disagreeing quantity."""
    key = {"f_minus_A": "f"}.get(q, q)
    fs = next((c for label, c in ctx["companions"] if c and c["slug"] == "finite-size"), None)
    if fs is None or not fs["compare"]:
        return ""
    runs = {p["run"] for p in ps}
    out = []
    for c in fs["compare"]:
        if c["reference"] in runs and c["quantity"] == key:
            what = f"N = {c['N']}" if c["N"] != 4000 else f"{sig(c['sampled_strain'], 3)} strain sampled"
            out.append(f"{what} at I = {sig(c['I_imposed'], 3)}: Δ{key} = {fmt(c['difference'], c['difference_se'], 3)} "
                       f"({'exceeds' if c['exceeds_errors'] else 'within'} {SIGMAS:g} σ)")
    return (" Finite-size and run-length runs: " + "; ".join(out) + ".") if out else ""


def _contact_evidence(q: str, ctx: dict) -> str:
    """What the contact-choice runs at I = 0.5 say about a disagreeing quantity."""
    key = {"f_minus_A": "f"}.get(q, q)
    sens = next((c for label, c in ctx["companions"] if c and c["slug"] == "sensitivity"), None)
    if sens is None or not sens["compare"]:
        return ""
    rows = [c for c in sens["compare"] if c["quantity"] == key]
    if not rows:
        return ""
    out = [f"{c['changed']}: Δ{key} = {fmt(c['difference'], c['difference_se'], 3)}" for c in rows]
    text = (f" Contact choices changed one at a time (against `{rows[0]['reference']}` at I = "
            f"{sig(rows[0]['reference_I'], 3)}): " + "; ".join(out) + ".")
    if key in ("mu", "mu_c"):
        # the gap to the published law at the reference's measured I, against the largest rise
        I = rows[0]["reference_I"]
        gap = mu_law(I, PUBLISHED["mu_0"], PUBLISHED["mu_2"], PUBLISHED["I_0"]) - rows[0]["reference_value"]
        top = max(rows, key=lambda c: c["difference"])
        text += (f" The published law is {sig(gap, 3)} above the reference there; the largest rise, "
                 f"{fmt(top['difference'], top['difference_se'], 3)} ({top['changed']}), "
                 + ("closes it." if top["difference"] >= gap else "does not close it."))
    return text


EXPLANATION = {
    "mu_c": "The paper's contact parameters are in its Supplemental Material, not at hand here; the runs below test "
            "which contact choices could matter.",
    "mu": "μ here is the full stress's (contact and kinetic: the contract's definition); the paper computes its "
          "stress from the contact forces alone, so its law describes μ_c = τ_c/P_c (below), which the kinetic "
          "stress separates from μ more as I grows.",
    "alpha_l": "Expected: the published 0.72 contradicts the paper's own definition (l from the grain centre to the "
               "contact point gives about 0.36 d, the only value consistent with its other fits; docs/physics.md).",
    "A": "A depends on κ, e and the contact definition (docs/physics.md: A near 24 I with this contact model, against the "
         "paper's 11 I; the paper does not give its κ, e or contact law).",
    "Z": "Z depends on κ and the contact definition (an overlap δ > 0 counts as a contact here; the paper does not give "
         "its κ or contact threshold).",
    "beta": "β's published law is derived from μ(I), f₀ and A(I): a disagreement of A propagates into it.",
}
UNEXPLAINED = "Not explained yet: compare with the finite-size and run-length check below before concluding."

RESUME = """## How to resume

The cluster and the runs live in `{root}` (outside any checkout): `cluster/` (munge key, slurm.conf,
SLURM state and logs, `jobcomp.txt`), `results/<sweep>/runs/` (run folders; an unfinished run keeps
its checkpoints in `incomplete/`), `log/` (the driver's log and one Snakemake log per round),
`stages.json` (which stages are complete). From a checkout of this branch with its virtualenv:

```
cd <checkout> && export PATH=$PWD/.venv/bin:$PATH
python scripts/paper_cluster.py start    # munge, slurmctld, slurmd (nice -n 19); cancels jobs of an earlier life
python scripts/paper_cluster.py drive    # background: the stages below, in order
python scripts/paper_cluster.py status   # daemons, queue, the driver's last lines
```

The stages (`STAGES` in scripts/paper_cluster.py; `stages.json` says which are complete): the
paper's five cheapest runs (I = 1, 0.5, 0.2, 0.1 and the reference), its other runs at I ≥ 0.02,
the finite-size check at I = 0.1 and 0.5, the rest of the paper sweep (I ≤ 0.01: the long runs),
the rest of the finite-size check, the 3D sweep. Each stage is
`snakemake --workflow-profile profiles/slurm --configfile config/<sweep>.yaml --config mpi_ranks=1
max_runtime=30 --jobs 2 --keep-going` in `{root}`: one-rank jobs (two fill the node's two CPUs) whose
time limit is the plan's prediction × 2 + 10 minutes, at most 30, so the long runs span many jobs,
each resumed from the last checkpoint by the next (Snakemake's `--rerun-incomplete`; a round whose run
ran out of attempts is started again by the driver). slurmd runs under `nice -n 19`, so every engine
does. Then, to refresh this page:

```
python scripts/job_record.py --root {root} -o docs/validation/jobs.json
python scripts/validation_record.py --root {root}
```

`python scripts/paper_cluster.py stop` stops the driver (its jobs are cancelled, the checkpoints
stay) and the daemons."""

PURPOSE = {
    "sensitivity": "The paper scene with one contact choice changed at a time (e, μ_p, κ, the polydispersity, the "
                   "attractive dashpot tail: the config says which, at which I and N); each run is compared with the "
                   "unchanged scene, a run of the finite-size check, and its μ with the published law at its measured I.",
    "finite-size": "The same scenes at half and double N (2000, 8000 disks) and at half the sampled strain (5), at "
                   "I = 0.01, 0.1 and 0.5; each is compared with the paper run at that I.",
    "paper3d": "Spheres with the same contact choices at five inertial numbers from 0.05 to 1 (12000 spheres: a box at "
               "least 5 d/√I high there) and an elastic reference for ξ/ξ_el. The paper's laws are 2D: a companion, "
               "not a reproduction.",
}


def _scene_text(cfg: dict) -> str:
    d = cfg.get("defaults", {})
    c = d.get("contact", {})
    s = d.get("strain", {})
    return (f"{d.get('dimension')}D, N = {d.get('N')}, polydispersity width {d.get('polydispersity', {}).get('width', 0.2)}, "
            f"κ = {c.get('kappa'):g}, e = {c.get('e')}, μ_p = {c.get('mu_p')}, k_t/k_n = {c.get('kt_over_kn', 2 / 7):.4g}, "
            f"imposed P, strain: compression {s.get('compression')}, preparation {s.get('preparation')}, transient "
            f"{s.get('transient')}, sampling {s.get('sampling')}.")


def preflight(state: dict) -> str:
    """The range's upper end against I_max, and `shearcell check`'s warnings for the sweep's runs."""
    from shearcell.check import check_scene, i_max_bound
    runs = state["runs"]
    Is = [s.inertial_number for s in runs.values() if s.inertial_number]
    out = []
    if Is:
        es = sorted({s.contact.e for s in runs.values() if s.inertial_number})
        bound = ", ".join(f"{i_max_bound(e):.3g} (e = {e:g})" for e in es)
        text = (f"Preflight (`shearcell check`): the sweep reaches I = {max(Is):g} under imposed P; the bound of "
                f"I_max used by the check is {bound}")
        try:
            mats = json.loads((REPO / "bench" / "results" / "imax.json").read_text())["materials"]
            meas = [f"I_max = {fmt(m['I_max'], m['I_max_se'])} at e = {m['over']['contact']['e']:g}, "
                    f"μ_p = {m['over']['contact']['mu_p']:g}" for m in mats.values()
                    if m["over"]["contact"]["e"] in es]
            text += " (bench/results/imax.json, fixed volume: " + "; ".join(meas) + ")"
        except (OSError, KeyError, ValueError):
            pass
        out.append(text + ". Its warnings:")
    warn = [w for s in runs.values() for w in check_scene(s).warnings]
    out += [f"- {w}" for w in warn] or ["- none"]
    return "\n".join(out)


def build(root: Path, config: Path, out: Path, data: Path, jobs: Path | None, companions: dict,
          sens_ref: str = SENSITIVITY_REFERENCE) -> Path:
    state = sweep_state(root, config)
    data.mkdir(parents=True, exist_ok=True)
    ref = state["config"].get("reference")
    ref = ref if ref in state["complete"] else None
    rows = gather_rows(list(state["complete"].values()), ref) if state["complete"] else []
    table = write_rows(rows, data / "paper" / "summary.csv") if rows else None
    points = pointwise_rows(rows)
    fits = sweep_fits(rows) if rows else {}
    consts = constant_rows(fits) if rows else []
    xi, pf = xi_rows(rows), pf_rows(rows)
    cost = cost_rows(state, rows)
    for name, t in (("pointwise", points), ("constants", consts), ("xi", xi), ("pf", pf), ("cost", cost)):
        write_rows(t, data / f"{name}.csv")
    figs = figures(state, table, data / "figures", points) if rows else {}
    comps, states = [], {}
    for slug, label in (("finite-size", "Finite-size and run-length check"), ("paper3d", "3D companion sweep"),
                        ("sensitivity", "Contact choices, one at a time")):
        path = companions.get(slug)
        if path is None or not path.exists():
            comps.append((label, None))
            continue
        cst = states[slug] = sweep_state(root, path)
        cmp_rows = (companion_compare(cst, rows, state["config"]["defaults"]["N"]) if slug == "finite-size"
                    else sensitivity_compare(cst, states.get(sens_ref.split("/")[0]), sens_ref.split("/")[1])
                    if slug == "sensitivity"
                    else [])
        plan = plan_rows(cst)
        write_rows(plan, data / f"{slug}-plan.csv")
        if cmp_rows:
            write_rows(cmp_rows, data / f"{slug}.csv")
        comps.append((label, {"state": cst, "compare": cmp_rows, "plan": plan, "slug": slug,
                              "config": _rel(path), "purpose": PURPOSE[slug]}))
    ctx = {"state": state, "rows": rows, "points": points, "xi": xi, "pf": pf, "constants": consts,
           "cost": cost, "figures": _relative_figs(figs, out), "jobs": jobs, "companions": comps,
           "reference": ref, "root": root, "config": _rel(config), "data": _rel(data),
           "table": _rel(table) if table else "(no complete run yet)",
           "generated": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
           "command": "python scripts/validation_record.py --root " + str(root),
           "base_N": state["config"]["defaults"]["N"],
           "base_strain": state["config"]["defaults"]["strain"]["sampling"],
           "scene_text": _scene_text(state["config"]), "preflight": preflight(state),
           "plan_total": sum(plan_scene(s, 1).cpu_seconds for s in state["runs"].values())}
    text = render(ctx)
    out.parent.mkdir(parents=True, exist_ok=True)
    tmp = out.with_name(out.name + ".tmp")
    tmp.write_text(text)
    tmp.replace(out)
    return out


def _rel(p: Path) -> str:
    p = Path(p).resolve()
    try:
        return str(p.relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(p)


def _relative_figs(figs: dict, out: Path) -> dict:
    """Figure paths relative to the page (a message stays a message)."""
    import os
    return {k: (os.path.relpath(v, out.resolve().parent) if isinstance(v, Path) else v) for k, v in figs.items()}


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--root", type=Path, default=DEFAULT_ROOT)
    ap.add_argument("--config", type=Path, default=REPO / "config" / "paper.yaml")
    ap.add_argument("--finite-size", type=Path, default=REPO / "config" / "finite-size.yaml")
    ap.add_argument("--paper3d", type=Path, default=REPO / "config" / "paper3d.yaml")
    ap.add_argument("--sensitivity", type=Path, default=REPO / "config" / "sensitivity.yaml")
    ap.add_argument("--sensitivity-reference", default=SENSITIVITY_REFERENCE,
                    help="the unchanged scene, as <companion>/<run> (default %(default)s)")
    ap.add_argument("--out", type=Path, default=Path("docs/validation.md"))
    ap.add_argument("--data", type=Path, default=Path("docs/validation"))
    ap.add_argument("--jobs", type=Path, default=Path("docs/validation/jobs.json"))
    a = ap.parse_args(argv)
    if not a.root.is_dir():
        raise SystemExit(f"{a.root}: no such folder (where the sweeps ran)")
    if not a.config.exists():
        raise SystemExit(f"{a.config}: no such config")
    out = build(a.root.resolve(), a.config, a.out, a.data, a.jobs if a.jobs.exists() else None,
                {"finite-size": a.finite_size, "paper3d": a.paper3d, "sensitivity": a.sensitivity},
                a.sensitivity_reference)
    print(out)


if __name__ == "__main__":
    main()
