"""Stability suite: which scenes run stably, which a guard stops, and what the step costs in accuracy.

Sections (each writes its part of bench/results/stability.json; run all or name some):

  jamming   phi_J: packing fraction of frictionless grains compressed at P (kappa = 1e5) by width
  height    largest L_y / L_y(shear start) of healthy dilute flows at high I (the height guard),
            kappa raised with I^2 so that collisions stay resolved
  map       kappa x dt/t_c (and e, mu_p, I at one kappa): stable / degraded / stopped, with reasons
  energy    energy error of undamped grains (e = 1, mu_p = 0, no shear) against dt/t_c
  multi     'neighbor multi' against 'bin' at size ratio 10 (loop time)
  redraw    verdicts, map and table again from the recorded map (after changing the tolerances)

    python bench/bench_stability.py [--config config/stability.yaml] [--out DIR] [section ...]

The cases come from config/stability.yaml (``reduced`` set unless --full). Figures and the
per-case table go to results/stability/ (the map as PNG and SVG, the table as CSV).
"""
from __future__ import annotations

import argparse
import json
import math
import re
import sys
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, RESULTS, clear_run_folder, deck_folder, loop_time, record  # noqa: E402

from shearcell.deck import Deck, _environment, deck_parameters, render  # noqa: E402
from shearcell.engine import engine_binary  # noqa: E402
from shearcell.run import RunFailed, run_deck  # noqa: E402
from shearcell.scene import Scene, load_yaml  # noqa: E402

REPO = Path(__file__).resolve().parents[1]


def merged(base: dict, over: dict) -> dict:
    out = json.loads(json.dumps(base))
    for k, v in over.items():
        if isinstance(v, dict) and isinstance(out.get(k), dict) and k != "loading":
            out[k] = merged(out[k], v)
        else:
            out[k] = v
    return out


def set_dotted(d: dict, key: str, value) -> dict:
    d = json.loads(json.dumps(d))
    parts = key.split(".")
    cur = d
    for p in parts[:-1]:
        cur = cur.setdefault(p, {})
    cur[parts[-1]] = value
    return d


def run_case(scene: Scene, outdir: Path, unsafe: bool = True, timeout: float = 600) -> dict:
    """Run one scene; return status, reason, wall seconds and the time-series figures."""
    clear_run_folder(outdir)
    from shearcell.check import check_scene
    t0 = time.monotonic()
    refusals = check_scene(scene).refusals
    # the suite runs refused scenes too (unsafe), to show that a guard stops them
    row = {"status": "ok", "reason": None, "refused_by_check": refusals[0].split(": ", 1)[-1] if refusals else None}
    try:
        deck = render(scene, allow_unsafe_dt=unsafe)
        run_deck(deck, scene, outdir, timeout=timeout)
    except RunFailed as exc:
        row.update(status="stopped", reason=str(exc).split(": ", 1)[-1].split(" (log kept")[0])
    row["wall_seconds"] = time.monotonic() - t0
    row.update(timeseries_figures(scene, outdir, row["status"] == "ok"))
    return row


def timeseries_figures(scene: Scene, outdir: Path, ok: bool) -> dict:
    """Largest overlap / d_min, P_yy and true-rate control errors, drift of phi, means (ok runs only)."""
    from shearcell.analysis.driver import steady_state
    from shearcell.analysis.tables import timeseries_row
    from shearcell.analysis.timeseries import read_timeseries
    name = "timeseries.txt" if ok else "timeseries.txt.incomplete"
    path = outdir / name
    out: dict = {}
    if not path.exists() or path.stat().st_size == 0:
        return out
    try:
        ts = read_timeseries(path)
    except Exception:  # a truncated series of a stopped run
        return out
    if len(ts["strain"]):
        out["overlap_max_over_dmin"] = float(np.nanmax(ts["overlap_max"])) / scene.d_min
        out["height_ratio_max"] = float(np.nanmax(ts["ly"]) / ts["ly"][0])
    if not ok:
        return out  # no numbers from a stopped run
    # the map measures what forced steps do: their degraded numbers are accepted here on purpose
    row = timeseries_row(outdir, accept_degraded=True)
    meta = json.loads((outdir / "meta.json").read_text())
    if scene.needs_contacts or scene.needs_grains:
        from shearcell.analysis.driver import analyse_rundir
        obs = analyse_rundir(outdir, accept_degraded=True).summary["observables"]
        for k in ("Z", "A"):
            if k in obs:
                out[k], out[k + "_se"] = obs[k]["value"], obs[k]["se"]
    lo, hi = meta["sampling_strain"][1], meta["sampling_strain"][2]
    st = steady_state(ts, lo, hi)
    out.update(mu=row["mu"], mu_se=row.get("mu_se"), phi=row["phi"], phi_se=row.get("phi_se"),
               P_yy=row["P_yy"], gamma_dot_error=row["gamma_dot_true"] / row["gamma_dot_imposed"] - 1,
               phi_drift=st["drift"]["phi"]["change_over_window"], steady_verdict=st["verdict"])
    if scene.protocol == "pressure":
        out["P_yy_error"] = row["P_yy"] / scene.pressure - 1
    return out


def verdict(row: dict, ref: dict | None, tol: dict) -> tuple[str, str]:
    """stable / degraded / stopped, with the reason."""
    if row["status"] != "ok":
        return "stopped", row["reason"] or "failed"
    why = []
    if row.get("overlap_max_over_dmin", 0) > tol["overlap"]:
        why.append(f"overlap {row['overlap_max_over_dmin']:.3g} d_min > {tol['overlap']}")
    if abs(row.get("P_yy_error", 0)) > tol["P_yy"]:
        why.append(f"P_yy off by {row['P_yy_error']:+.2%}")
    if abs(row.get("gamma_dot_error", 0)) > tol["gamma_dot"]:
        why.append(f"shear rate off by {row['gamma_dot_error']:+.2%}")
    if ref is not None and ref is not row and ref.get("status") == "ok":
        for k in ("mu", "phi", "Z", "A"):
            if row.get(k) is None or ref.get(k) is None:
                continue
            se = math.hypot(row.get(k + "_se") or 0, ref.get(k + "_se") or 0)
            dev = row[k] - ref[k]
            if abs(dev) > 3 * se + tol[k] * abs(ref[k]):
                ratio = f"x{row[k] / ref[k]:.2g}" if ref[k] else f"{dev:+.2g}"
                why.append(f"{k} {ratio} ({row[k]:.4g} vs {ref[k]:.4g} at the smallest dt)")
    return ("degraded", "; ".join(why)) if why else ("stable", "")


# ---- sections ---------------------------------------------------------------------------------

def section_jamming(cfg: dict, out: Path) -> dict:
    base = cfg["jamming"]["scene"]
    rows = []
    for D in cfg["jamming"]["dimensions"]:
        for w in cfg["jamming"]["widths"]:
            sc = Scene.from_dict(merged(base, {"dimension": D, "polydispersity": {"width": w}}))
            r = run_case(sc, out / f"jamming-{D}d-w{w}", unsafe=False)
            from shearcell.analysis.timeseries import read_timeseries
            ts = read_timeseries(out / f"jamming-{D}d-w{w}" / "timeseries.txt")
            # phi at the end of compression (first line of the shear stage)
            rows.append({"dimension": D, "width": w, "phi_J": float(ts["phi"][0]),
                         "P_yy_at_start": float(ts["Pyy"][0]), "status": r["status"]})
            print(rows[-1], flush=True)
    return {"jamming": rows}


def section_height(cfg: dict, out: Path) -> dict:
    c = cfg["height"]
    rows = []
    for I in c["I"]:
        # collisions overlap by ~ I/sqrt(kappa) d: kappa grows with I^2 to keep them as small
        kappa = max(c["scene"]["contact"]["kappa"], (I / c["I_over_sqrt_kappa"]) ** 2)
        sc = Scene.from_dict(merged(c["scene"], {"loading": {"protocol": "pressure", "I": I},
                                                 "contact": {"kappa": kappa}}))
        r = run_case(sc, out / f"height-I{I}", unsafe=False)
        rows.append({"I": I, "kappa": kappa, **{k: r.get(k) for k in ("status", "reason", "height_ratio_max", "phi",
                                                        "mu", "P_yy_error", "steady_verdict", "wall_seconds")}})
        print(rows[-1], flush=True)
    return {"height": rows}


def section_map(cfg: dict, out: Path, full: bool) -> dict:
    c = cfg["map"]
    axes = c["full" if full else "reduced"]
    tol = c["tolerances"]
    cases = []
    # kappa x dt/t_c
    for kappa in axes["kappa"]:
        row_ref = None
        for x in sorted(axes["dt_over_tc"]):
            sc = Scene.from_dict(merged(c["scene"], {"contact": {"kappa": kappa}, "timestep": {"dt_over_tc": x}}))
            r = run_case(sc, out / f"map-k{kappa:g}-x{x:g}", timeout=c["timeout"])
            row_ref = row_ref or r
            r.update(axis="kappa x dt/t_c", kappa=kappa, dt_over_tc=x)
            r["verdict"], r["verdict_reason"] = verdict(r, row_ref, tol)
            cases.append(r)
            print({k: r.get(k) for k in ("kappa", "dt_over_tc", "verdict", "verdict_reason", "wall_seconds")}, flush=True)
    # one-at-a-time extremes at the default step
    for key, values in axes.get("others", {}).items():
        for v in values:
            sc = Scene.from_dict(set_dotted(c["scene"], key, v))
            r = run_case(sc, out / f"map-{key}-{v:g}", timeout=c["timeout"])
            r.update(axis=key, value=v)
            r["verdict"], r["verdict_reason"] = verdict(r, None, tol)
            cases.append(r)
            print({k: r.get(k) for k in ("axis", "value", "verdict", "verdict_reason", "steady_verdict",
                                         "wall_seconds")}, flush=True)
    return {"map": cases}


ENERGY_TAIL = """
# ---- bench: undamped NVE, energy error -----------------------------------------------------------
velocity        all create {T} {seed} dist uniform
{zero_vz}
# frictionless and elastic: F = k_n delta exactly, so the stored energy is sum F^2 / (2 k_n)
compute         ke_grains all ke
compute         f2 all reduce sumsq c_f_pair inputs local
variable        E equal c_ke_grains+c_f2/(2*${{kn}})
thermo_style    custom step c_ke_grains v_E
run             0
variable        E0 equal $(v_E)
variable        err equal abs(v_E-v_E0)/v_E0
fix             energy all print {every} "$(step) ${{err}}" file energy.txt screen no
run             {steps}
"""


def section_energy(cfg: dict, out: Path) -> dict:
    c = cfg["energy"]
    rows = []
    for x in c["dt_over_tc"]:
        sc = Scene.from_dict(merged(c["scene"], {"timestep": {"dt_over_tc": x}}))
        deck = render(sc, allow_unsafe_dt=True)
        head = deck.text.split("# ---- Shear")[0]
        steps = int(round(c["t_c_span"] / x))
        text = head + ENERGY_TAIL.format(
            T=c["temperature"], seed=7, every=max(1, steps // 200), steps=steps,
            zero_vz="velocity        all set NULL NULL 0.0" if sc.dimension == 2 else "")
        d = deck_folder(out / f"energy-x{x:g}", text, sc, "in.energy")
        import subprocess
        binary, env = engine_binary()
        done = subprocess.run([binary, "-in", "in.energy", "-log", "log.lammps"], cwd=d, env=env, capture_output=True)
        if done.returncode != 0:
            raise SystemExit(f"energy case dt/t_c = {x:g}: the engine failed (exit {done.returncode}); see {d / 'log.lammps'}")
        f = d / "energy.txt"
        errs = list(np.loadtxt(f, ndmin=2)[:, 1]) if f.exists() and f.stat().st_size else []
        rows.append({"dt_over_tc": x, "t_c_span": c["t_c_span"], "energy_error_max": max(errs) if errs else None,
                     "energy_error_final": errs[-1] if errs else None})
        print(rows[-1], flush=True)
    return {"energy": rows}


def section_multi(cfg: dict, out: Path) -> dict:
    c = cfg["multi"]
    rows = []
    for D in c["dimensions"]:
        sc = Scene.from_dict(merged(c["scene"], {"dimension": D}))
        for multi in (True, False):
            p = deck_parameters(sc)
            p["multi"] = multi
            text = _environment().get_template("shear.lmp.j2").render(**p)
            d = out / f"multi-{D}d-{'multi' if multi else 'bin'}"
            t0 = time.monotonic()
            try:
                run_deck(Deck(text, p), sc, d, timeout=c["timeout"])
                status = "ok"
            except RunFailed as exc:
                status = "failed: " + str(exc)
            wall = time.monotonic() - t0
            log = (d / "log.lammps").read_text()
            loop, steps, atoms = loop_time(log)
            rows.append({"dimension": D, "neighbor": "multi" if multi else "bin", "status": status,
                         "shear_loop_seconds": loop, "steps": steps, "atoms": atoms, "wall_seconds": wall,
                         "us_per_atom_step": loop / (steps * atoms) * 1e6})
            print(rows[-1], flush=True)
        rows[-2]["speedup_over_bin"] = rows[-1]["shear_loop_seconds"] / rows[-2]["shear_loop_seconds"]
    return {"multi": rows}


def section_redraw(cfg: dict, out: Path) -> dict:
    """Verdicts again from the recorded map (e.g. after changing the tolerances), without running."""
    data = json.loads((Path(cfg["_results"]) / "stability.json").read_text())
    tol = cfg["map"]["tolerances"]
    cases = data["map"]
    refs = {}
    for c in sorted((c for c in cases if c.get("axis") == "kappa x dt/t_c"), key=lambda c: c["dt_over_tc"]):
        refs.setdefault(c["kappa"], c)
    for c in cases:
        c["verdict"], c["verdict_reason"] = verdict(c, refs.get(c.get("kappa")) if c.get("axis") == "kappa x dt/t_c" else None, tol)
    return {"map": cases, "map_tolerances": tol}


COLOURS = {"stable": "#4daf4a", "degraded": "#ff9f1c", "stopped": "#e41a1c"}


def short_reason(row: dict) -> str:
    r = row.get("verdict_reason") or ""
    m = re.search(r"guard (guard_\w+)", r)
    if m:
        return m.group(1).replace("guard_", "")
    if r.startswith("LAMMPS"):
        return "LAMMPS error"
    if "time limit" in r:
        return "time limit"
    # 'Z x0.46 (...)' -> 'Z x0.46'; several reasons on separate lines
    return "\n".join(part.split(" (")[0].strip() for part in r.split(";"))


def write_map(cases: list[dict], folder: Path) -> list[Path]:
    """The stability map (kappa against dt/t_c, coloured by verdict, the reason written in) and the table."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch
    from shearcell.analysis.tables import write_rows
    folder.mkdir(parents=True, exist_ok=True)
    grid = [c for c in cases if c.get("axis") == "kappa x dt/t_c"]
    kappas = sorted({c["kappa"] for c in grid})
    xs = sorted({c["dt_over_tc"] for c in grid})
    fig, ax = plt.subplots(figsize=(1.3 * len(xs) + 2, 0.8 * len(kappas) + 1.6))
    for c in grid:
        i, j = xs.index(c["dt_over_tc"]), kappas.index(c["kappa"])
        # hatched: refused by shearcell check (run here with the refusal forced off)
        ax.add_patch(plt.Rectangle((i - 0.5, j - 0.5), 1, 1, facecolor=COLOURS[c["verdict"]], edgecolor="white",
                                   hatch="//" if c.get("refused_by_check") else None, linewidth=1.5))
        ax.text(i, j, short_reason(c), ha="center", va="center", fontsize=7)
    ax.set_xlim(-0.5, len(xs) - 0.5), ax.set_ylim(-0.5, len(kappas) - 0.5)
    ax.set_xticks(range(len(xs)), [f"1/{1 / x:.0f}" for x in xs])
    ax.set_yticks(range(len(kappas)), [f"{k:.0e}" for k in kappas])
    ax.set_xlabel("dt / t_c (smallest pair)"), ax.set_ylabel("kappa")
    ax.set_title("stable / degraded / stopped by a guard (reason in the cell; hatched: refused by check)")
    ax.legend(handles=[Patch(color=v, label=k) for k, v in COLOURS.items()]
              + [Patch(facecolor="white", edgecolor="grey", hatch="//", label="refused by check")],
              loc="upper center", bbox_to_anchor=(0.5, -0.18), ncol=4, frameon=False)
    fig.tight_layout()
    paths = [folder / "map.png", folder / "map.svg"]
    for p in paths:
        fig.savefig(p, dpi=120)
    plt.close(fig)
    cols = ["axis", "kappa", "dt_over_tc", "value", "verdict", "verdict_reason", "refused_by_check", "overlap_max_over_dmin",
            "P_yy_error", "gamma_dot_error", "phi_drift", "mu", "mu_se", "phi", "phi_se", "Z", "Z_se", "A", "A_se",
            "steady_verdict",
            "wall_seconds"]
    paths.append(write_rows([{k: c.get(k) for k in cols} for c in cases], folder / "cases.csv"))
    return paths


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("sections", nargs="*", default=["jamming", "height", "map", "energy", "multi"])
    ap.add_argument("--config", default=str(REPO / "config" / "stability.yaml"))
    ap.add_argument("--out", default=str(OUT / "stability"))
    ap.add_argument("--full", action="store_true", help="the full map (for the cluster)")
    ap.add_argument("--name", default="stability")
    ap.add_argument("--figures", default=str(REPO / "results" / "stability"),
                    help="folder for the map (PNG, SVG) and the per-case table (CSV)")
    ap.add_argument("--results", default=str(RESULTS), help="folder for <name>.json (default bench/results)")
    args = ap.parse_args()
    cfg = load_yaml(args.config)
    cfg["_results"] = args.results
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    results = Path(args.results)
    path = results / f"{args.name}.json"
    for s in args.sections:
        t0 = time.monotonic()
        if s == "map":
            part = section_map(cfg, out, args.full)
        else:
            part = globals()[f"section_{s}"](cfg, out)
        if s != "redraw":
            part[f"{s}_wall_seconds"] = time.monotonic() - t0
        if s in ("map", "redraw"):
            files = write_map(part["map"], Path(args.figures).resolve())
            part["map_files"] = [str(p.relative_to(REPO)) if p.is_relative_to(REPO) else str(p) for p in files]
        # sections may be run one at a time: keep the others' results
        data = json.loads(path.read_text()) if path.exists() else {}
        for k in ("benchmark", "command", "date", "machine"):
            data.pop(k, None)
        data.update(part)
        data.setdefault("commands", {})[s] = " ".join(["python", *sys.argv])
        if s == "map":
            data["map_tolerances"] = cfg["map"]["tolerances"]
        record(args.name, data, results)
    return 0


if __name__ == "__main__":
    sys.exit(main())
