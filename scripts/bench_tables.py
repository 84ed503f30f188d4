"""Write the measured tables of the docs from bench/results (never typed by hand).

Every block between ``<!-- BEGIN bench:NAME -->`` and ``<!-- END bench:NAME -->`` in a page of
docs/ is replaced by what the generator NAME makes from the JSON files in bench/results (each
block ends with the command that measured it). ``python scripts/bench_tables.py`` rewrites the
pages in place (temp name, then rename); ``--check`` writes nothing and exits 1 when a page
differs from what the committed results give (tests/test_bench_tables.py runs it).
"""
from __future__ import annotations

import argparse
import json
import math
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "bench" / "results"
DOCS = ROOT / "docs"
BLOCK = re.compile(r"(<!-- BEGIN bench:([\w.-]+) -->\n)(.*?)(<!-- END bench:\2 -->)", re.S)


# ---------------------------------------------------------------- formatting
def sig(x, n=3):
    """x to n significant digits, plain notation where it reads well."""
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "—"
    if x == 0:
        return "0"
    mag = math.floor(math.log10(abs(x)))
    if mag >= 6 or mag <= -4:
        return f"{x:.{n - 1}e}"
    return f"{x:.{max(n - 1 - mag, 0)}f}"


def fixed(x, d):
    return "—" if x is None else f"{x:.{d}f}"


def pct(x, d=2, signed=True):
    if x is None:
        return "—"
    return (f"{100 * x:+.{d}f} %" if signed else f"{100 * x:.{d}f} %")


def table(header, rows):
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(out)


def load(name):
    return json.loads((RESULTS / name).read_text())


def use_results(path) -> None:
    """Read the results from another folder (tests, or a results set not yet committed)."""
    global RESULTS
    RESULTS = Path(path)


def measured(*docs):
    cmds = [f"`{d['command']}`" for d in docs]
    dates = sorted({d["date"][:10] for d in docs})
    return f"\nMeasured by {', '.join(cmds)} ({', '.join(dates)}, {docs[0]['machine']['cpus']} cores)."


def pm(v, se, d=None):
    if d is None:
        return f"{sig(v, 4)} ± {sig(se, 2)}"
    return f"{v:.{d}f} ± {se:.{d}f}"


# ---------------------------------------------------------------- generators
def readers():
    d = load("readers.json")
    blas = lambda r: r.get("openblas_threads", "default")   # noqa: E731 (results before it was recorded: default)
    rows = [[r["reader"], r["file"], r["threads"], fixed(r["MB"], 0), f"{r['rows']:,}", fixed(r["MB_per_s_cpu"], 0),
             fixed(r["wall_seconds"], 2), fixed(r["process_cpu_seconds"], 2), fixed(r["peak_rss_MB"], 0), blas(r)]
            for r in d["results"]]
    t = table(["reader", "file", "threads", "MB", "rows", "MB/s (read CPU)", "process wall s", "process CPU s",
               "peak MB", "OpenBLAS threads"], rows)
    r = d["ratios"]
    by = {(x["reader"], x["file"], x["threads"], blas(x)): x for x in d["results"]}
    binary = [by[k] for k in (("shearcell", "grains.bin", 1, "default"), ("shearcell", "grains.bin", 2, "default"),
                              ("shearcell", "grains.bin", 1, 1)) if k in by]
    ovito = "".join(
        f"\n- {t} thread{'s' if t > 1 else ''} each: {r[f'grains_text_vs_OVITO_t{t}_process_wall']:.2f}× in wall "
        f"time, {r[f'grains_text_vs_OVITO_t{t}_process_cpu']:.2f}× in process CPU, "
        f"{r[f'grains_text_vs_OVITO_t{t}_read_cpu']:.2f}× in read-loop CPU;" for t in (1, 2))
    if "grains_text_vs_OVITO_t1_openblas1_process_cpu" in r:
        ovito += (f"\n- 1 thread each and OPENBLAS_NUM_THREADS=1 in both processes (numpy's BLAS pool not "
                  f"started): {r['grains_text_vs_OVITO_t1_openblas1_process_wall']:.2f}× in wall time, "
                  f"{r['grains_text_vs_OVITO_t1_openblas1_process_cpu']:.2f}× in process CPU, "
                  f"{r['grains_text_vs_OVITO_t1_openblas1_read_cpu']:.2f}× in read-loop CPU;")
    simd = {x.get("simd") for x in d["results"] if x["reader"] == "shearcell"} - {None}
    parser = (f" shearcell's token parser: {'AVX2' if simd == {1} else 'portable' if simd == {0} else simd}."
              if simd else "")
    note = f" {d['machine_note'].rstrip('.')}." if d.get("machine_note") else ""
    load_avg = d["load_average"]
    return (t + f"\n\n{d['frames']} frames of {d['grains']:,} grains. shearcell's whole process against OVITO's "
            f"on the grain text:{ovito}\n- the binary dump of the same frames: "
            + ", ".join(f"{x['wall_seconds']:.2f} s wall, {x['process_cpu_seconds']:.2f} CPU s "
                        f"({x['threads']} thread{'s' if x['threads'] > 1 else ''}"
                        f"{', OpenBLAS 1' if blas(x) == 1 else ''})" for x in binary)
            + f".\n\nRead-loop CPU against pandas on grain text: {r['grains_text_vs_pandas']:.1f}×, against "
            f"MDAnalysis: {r['grains_text_vs_MDAnalysis']:.1f}×; contact text against pandas: "
            f"{r['contacts_text_vs_pandas']:.1f}×. Medians of {d['results'][0]['repeats']} interleaved "
            f"repetitions; load average {load_avg['start'][0]:.1f} at the start, {load_avg['end'][0]:.1f} at the end."
            f"{note}{parser}\n" + measured(d))


def correlations():
    d = load("correlations.json")
    rows = [[f"{s['contacts']:,}", fixed(s["cpu_seconds"], 3), fixed(s["us_per_contact"], 2),
             fixed(s["peak_MB"], 1)] for s in d["scaling"]]
    t = table(["contacts", "CPU s (1 thread)", "µs per contact", "peak MB"], rows)
    procs = [[p["tool"], p["threads"], fixed(p["process_wall_s"], 2), fixed(p["process_cpu_s"], 2),
              fixed(p["import_s"], 2), fixed(p["read_s"], 2), fixed(p["compute_wall_s"], 3),
              fixed(p["compute_cpu_s"], 3), fixed(p["peak_rss_MB"], 0)] for p in d["processes"]]
    t2 = table(["tool", "threads", "process wall s", "process CPU s", "imports s", "read s", "C(ℓ) wall s",
                "C(ℓ) CPU s", "peak MB"], procs)
    r = d["ratios"]
    lines = "".join(
        f"\n- against {other}, {n} thread{'s' if n > 1 else ''} each: whole process "
        f"{r[f'{other}_t{n}']['process_wall']:.1f}× (wall), {r[f'{other}_t{n}']['process_cpu']:.1f}× (CPU); "
        f"C(ℓ) alone {r[f'{other}_t{n}']['compute_wall']:.1f}× (wall), {r[f'{other}_t{n}']['compute_cpu']:.1f}× (CPU);"
        for other in ("OVITO", "freud") for n in (1, 2))
    diff = d["max_abs_difference_in_C"]
    load_avg = d["load_average"]
    return (t + f"\n\nWhole processes on {d['input']['contacts']:,} contacts ({d['input']['MB']:.0f} MB of text; "
            f"ℓ_max = {d['l_max']:g}, dl = {d['dl']:g}), medians of {d['processes'][0]['repeats']} interleaved "
            f"repetitions:\n\n" + t2 + f"\n\nshearcell's speed-up:{lines}\n- largest |ΔC| against OVITO "
            f"{sig(diff['OVITO'], 2)}, against freud {sig(diff['freud'], 2)} (single precision). Load average "
            f"{load_avg['start'][0]:.1f} at the start, {load_avg['end'][0]:.1f} at the end.\n" + measured(d))


def analysis_cost():
    rows, docs = [], []
    for name in ("analysis_cost.json", "analysis_cost_no_correlations.json"):
        d = load(name)
        docs.append(d)
        rows.append([", ".join(d["scene"]["observables"]), d["scene"]["N"], d["frames"],
                     fixed(d["run_cpu_seconds"], 2), fixed(d["analysis_cpu_seconds"], 2), pct(d["ratio"], 1, False)])
    return table(["observables", "N", "frames", "run CPU s", "analysis CPU s", "analysis / run"], rows) + \
        f"\n\nTarget: {docs[0]['target']}.\n" + measured(*docs)


def control():
    rows, docs = [], []
    for N in (1000, 4000):
        for c in ("barostat", "nph", "rate"):
            d = load(f"control_{c}_N{N}.json")
            docs.append(d)
            passes = d["cost"]["production"].get("loop_seconds_passes")
            base = d["cost"]["baseline"].get("loop_seconds_passes")
            if passes and base:
                ratios = ", ".join(f"{p / b:.2f}" for p, b in zip(passes, base))
            else:
                ratios = "one pass"
            rows.append([N, c, d["scene"].get("barostat_every", "—"), pct(d["P_yy_mean_rel_error"]),
                         pct(d["P_yy_std_rel"], 1, False), sig(d["true_shear_rate_rel_error"], 1),
                         f"{d['cost_ratio_production_over_baseline']:.2f} ({ratios})",
                         f"{d['loop_over_pair_ratio']:.2f}"])
    t = table(["N", "control", "acts every", "⟨P_yy⟩/P − 1", "std(P_yy)/P", "true γ̇ / imposed − 1",
               "loop ratio (passes)", "loop/Pair ratio"], rows)
    return t + f"\n\nTargets: {'; '.join(docs[0]['targets'].values())}.\n" + measured(*docs)


def _breakdown_rows(d, bare):
    rows = []
    for name, v in d["variants"].items():
        reps = [r / bare for r in v["loop_over_pair_repeats"]]
        rng = "" if name == "bare" else f" ({min(reps):.2f}–{max(reps):.2f})"
        s = v["sections_over_pair"]
        rows.append([f"`{name}`", f"{v['loop_over_pair'] / bare:.2f}{rng}",
                     *(f"{s[k]:.3f}" for k in ("Neigh", "Comm", "Output", "Modify", "Other")),
                     v["neighbour_builds"]])
    return rows


def cost_breakdown():
    d = load("cost_breakdown.json")
    s = load("cost_breakdown_still.json")
    head = ["variant of the shear stage", "loop/Pair ÷ bare's (range)", "Neigh", "Comm", "Output",
            "Modify", "Other", "builds"]
    t1 = table(head, _breakdown_rows(d, d["variants"]["bare"]["loop_over_pair"]))
    t2 = table(head, _breakdown_rows(s, s["variants"]["bare"]["loop_over_pair"]))
    sc = d["scene"]
    return (f"Scene: {sc['dimension']}D, N = {sc['N']}, I = {sc['I']}, κ = {sc['kappa']:g}, e = {sc['e']}, "
            f"μ_p = {sc['mu_p']}, {sc['shear_steps']:,} shear steps; sections in units of the run's Pair time.\n\n"
            + t1 + "\n\nThe barostat's own work on a box too heavy to move (`bare_barostat_still`), same run:\n\n"
            + t2 + "\n" + measured(d, s))


def barostat():
    d = load("barostat.json")
    rows = []
    for r in d["runs"]:
        if r.get("P_yy_mean_rel_error") is None:
            guard = re.search(r"guard (\w+) stopped", r.get("stopped", ""))
            why = f"stopped by {guard.group(1)}" if guard else "stopped"
            rows.append([r["I"], r["run"], f"{r['kappa']:g}", r.get("barostat_every", "—"), why,
                         "", "", "", "", "", ""])
            continue
        rows.append([r["I"], r["run"], f"{r['kappa']:g}", r["barostat_every"], pct(r["P_yy_mean_rel_error"]),
                     pct(r["P_yy_std_rel"], 1, False), sig(r["true_shear_rate_rel_error"], 1),
                     fixed(r["phi_mean"], 4), fixed(r["phi_std"], 4), fixed(r["mu_mean"], 3),
                     fixed(r["cpu_us_per_atom_step"], 3)])
    t = table(["I", "run", "κ", "acts every", "⟨P_yy⟩/P − 1", "std(P_yy)/P", "true γ̇ / imposed − 1",
               "⟨φ⟩", "std φ", "⟨μ⟩", "CPU µs/atom-step"], rows)
    return t + "\n" + measured(d)


def control_scan():
    d = load("control_scan.json")
    rows = [[r["I"], r["run"], pct(r["P_yy_mean_rel_error"]), pct(r["P_yy_std_rel"], 1, False),
             sig(r["true_shear_rate_rel_error"], 1), fixed(r["phi_mean"], 4), fixed(r["phi_std"], 4)]
            for r in d["runs"]]
    t = table(["I", "run", "⟨P_yy⟩/P − 1", "std(P_yy)/P", "true γ̇ / imposed − 1", "⟨φ⟩", "std φ"], rows)
    return t + "\n" + measured(d)


def plan():
    d = load("plan.json")
    rows = [[r["scene"], r["role"], fixed(r["measured_us_per_atom_step_shear"], 3),
             fixed(r["predicted_us_per_atom_step_shear"], 3), fixed(r["measured_cpu_seconds"], 2),
             fixed(r["predicted_cpu_seconds"], 2), fixed(r["ratio_predicted_over_measured"], 2)] for r in d["runs"]]
    t = table(["scene", "role", "shear µs/atom-step measured", "predicted", "CPU s measured", "predicted",
               "ratio"], rows)
    return (t + f"\n\nWorst relative error on the checks {pct(d['worst_relative_error_on_checks'], 0, False)}, "
            f"on all {pct(d['worst_relative_error_on_all'], 0, False)} (target: {d['target']}).\n" + measured(d))


def scale():
    d = load("scale.json")
    rows = []
    for r in d["runs"]:
        s = r["sections_fraction_of_loop"]
        rows.append([r["dimension"], f"{r['N']:,}", fixed(r["us_per_atom_step_shear_cpu"], 3),
                     *(f"{s[k]:.2f}" for k in ("Pair", "Neigh", "Comm", "Modify", "Output")),
                     fixed(r["analysis_cpu_seconds_per_frame"], 3), fixed(r["analysis_peak_rss_mb"], 0),
                     pct(r["projected_analysis_share_at_default_outputs"], 1, False)])
    t1 = table(["D", "N", "µs/atom-step (CPU)", "Pair", "Neigh", "Comm", "Modify", "Output",
                "analysis CPU s per frame", "analysis peak MB", "projected analysis share"], rows)
    rows = [[f"{r['grains']:,}", r["frames"], fixed(r["analysis_cpu_seconds"], 2),
             fixed(r["analysis_cpu_seconds_per_frame"], 2), fixed(r["peak_rss_mb"], 0),
             fixed(r["text_bytes"] / 1e6, 0)] for r in d["tiled_analysis"]]
    t2 = table(["grains", "frames", "analysis CPU s", "per frame", "peak MB", "text MB"], rows)
    diff = d["tiled_over_untiled_max_relative_difference"]
    return (t1 + "\n\nThe analysis of tiled frames (the 2D 10⁵ run tiled along x):\n\n" + t2
            + f"\n\nLargest relative difference of P, μ, φ, Z, T between tiled and untiled frames: "
            f"{sig(max(diff.values()), 2)}.\n" + measured(d))


def mpi():
    out, docs = [], []
    for name in ("mpi.json", "mpi_nph.json"):
        d = load(name)
        docs.append(d)
        rows = [[ranks, ", ".join(f"{x:.2f}" for x in d["loop_seconds"][ranks]),
                 ", ".join(f"{x:.1f}" for x in d["cpu_use"][ranks])] for ranks in ("1", "2")]
        out.append(f"Control `{d['scene']['control']}`, N = {d['scene']['N']:,}:\n\n"
                   + table(["ranks", "loop s (repeats)", "% CPU use"], rows)
                   + "\n\nParallel efficiency T₁/(2 T₂) of each repeat: "
                   + ", ".join(f"{e:.2f}" for e in d["parallel_efficiency_each_repeat"]) + ".")
    p = docs[0]["projection_paper_N"]
    rows = [[k, f"{v['grains_per_rank']:g}", f"{v['step_us']:.0f}", f"{v['speedup']:.2f}",
             f"{v['efficiency']:.2f}", pct(v["comm_share"], 0, False), pct(v["reduction_share"], 0, False)]
            for k, v in p["by_ranks"].items()]
    proj = (f"Projection for one run at N = {p['N']} (w = {p['w_us_per_atom_step']:.3f} µs per atom-step, "
            f"x = {p['x_us_per_ghost_step']:.3f} µs per ghost atom-step, {p['reductions_per_step']:g} "
            f"reductions a step at an assumed latency of {p['latency_us_assumed']:g} µs):\n\n"
            + table(["ranks per run", "grains per rank", "step µs", "speed-up", "efficiency",
                     "ghost exchange share", "reductions share"], rows)
            + "\n\nEfficiency falls below one half at "
            + ", ".join(f"{d['projection_paper_N']['ranks_where_efficiency_below_half']} ranks "
                        f"(`{d['scene']['control']}`)" for d in docs) + ".")
    return "\n\n".join(out) + "\n\n" + proj + "\n" + measured(*docs)


def insitu():
    d = load("insitu.json")
    rows = []
    for key, r in d["rates"].items():
        c = r["contact_cost"]
        v = r["variants"]
        rows.append([f"every {r['contacts_every_strain']:g} strain, {r['frames']} frames",
                     f"{c['dump_total_seconds']:.3f} s ({c['dump_ms_per_frame']:.1f} ms/frame, "
                     f"{pct(c['dump_total_over_floor_loop'], 1, False)} of the loop)",
                     f"{c['insitu_total_seconds']:.3f} s ({c['insitu_ms_per_frame']:.1f} ms/frame, "
                     f"{pct(c['insitu_total_over_floor_loop'], 1, False)})",
                     f"{v['dump']['contacts_txt_bytes'] / 1e6:.1f} MB",
                     f"{v['insitu']['insitu_jsonl_bytes'] / 1e3:.1f} kB"])
    t = table(["contact frames", "dump path", "in-situ", "contacts.txt", "insitu.jsonl"], rows)
    return t + "\n" + measured(d)


def insitu_analysis():
    rows, docs = [], []
    for name in ("insitu_analysis.json", "insitu_analysis_N4000.json", "insitu_analysis_correlations.json"):
        d = load(name)
        docs.append(d)
        extra = ", with correlations and P(F)" if "correlations" in d["scene"]["observables"] else ""
        for key, r in d["rates"].items():
            rate = key.removeprefix("rate_")
            b = r["bytes_read"]
            rows.append([f"N = {d['scene']['N']}, {rate} rate{extra}", r["frames"],
                         f"{r['analysis_cpu_seconds']['insitu']:.3f} s", f"{r['analysis_cpu_seconds']['dump']:.3f} s",
                         f"{r['dump_over_insitu']:.1f}×", f"{b['insitu'] / 1e6:.2f} / {b['dump'] / 1e6:.2f} MB",
                         max(r["observables_relative_difference"].values()) and
                         sig(max(r["observables_relative_difference"].values()), 2)])
    t = table(["run", "frames analysed", "from insitu.jsonl", "from contacts.txt", "ratio", "bytes read",
               "largest relative difference"], rows)
    return t + "\n" + measured(*docs)


def collisions():
    d = load("collisions.json")
    return (f"Engine CPU per grain and window frame: {d['extra_cpu_seconds_per_frame_and_grain'] * 1e6:.2f} µs; "
            f"analysis CPU: {d['analysis_cpu_seconds_per_frame_and_grain'] * 1e6:.2f} µs; text per frame: "
            f"{d['bytes_per_frame'] / 1e3:.0f} kB ({d['scene']['N']} grains, {d['collisions']['frames']} frames, "
            f"{d['collisions']['onsets']} onsets).\n" + measured(d))


def walls():
    d = load("walls.json")
    names = {"lammps_disk": "LAMMPS walls, disk inertia", "liggghts_disk": "LIGGGHTS walls, disk inertia",
             "lammps_sphere": "LAMMPS walls, sphere inertia", "lammps_lees_edwards": "LAMMPS Lees–Edwards"}
    rows = []
    for key, r in d["runs"].items():
        c = r["core"]
        rows.append([names.get(key, key), *(pm(c[k]["mean"], c[k]["se"]) for k in ("I", "mu", "phi", "Z", "C")),
                     fixed(r["cost"]["cpu_us_per_atom_step"], 3)])
    t1 = table(["run", "I (core)", "μ", "φ", "Z", "C", "CPU µs/atom-step"], rows)
    rows = [[k.replace("_", " "), *(f"{v[q]['sigmas']:.1f}" for q in ("mu", "phi", "Z", "C"))]
            for k, v in d["agreement"].items()]
    t2 = table(["comparison", "μ", "φ", "Z", "C"], rows)
    return (t1 + "\n\nDifferences in combined standard errors:\n\n" + t2
            + f"\n\nCPU cost ratio LIGGGHTS / LAMMPS (walls): {d['cpu_cost_ratio_liggghts_over_lammps']:.2f}.\n"
            + measured(d))


def convergence():
    d = load("convergence.json")
    qs = ("mu", "phi", "Z", "C", "f", "A")
    sym = {"mu": "μ", "phi": "φ"}
    out = []
    for axis, key, label in (("dt_axis", "dt_over_tc", "dt/t_c"), ("kappa_axis", "kappa", "κ")):
        rows = [[sig(r[key], 2), r["steady_verdict"], *(pm(r[q], r[q + "_se"]) for q in qs)] for r in d[axis]]
        out.append(table([label, "verdict", *(sym.get(q, q) for q in qs)], rows))
    sc = d["scene"]
    return (f"Scene: {sc['dimension']}D, N = {sc['N']}, κ = {sc['contact']['kappa']:g}, e = {sc['contact']['e']}, "
            f"μ_p = {sc['contact']['mu_p']}, I = {sc['loading']['I']}, {sc['strain']['sampling']} strain sampled.\n\n"
            "Against the step:\n\n" + out[0] + "\n\nAgainst the stiffness (dt = t_c/50):\n\n" + out[1]
            + "\n\nThe default step's systematic error:\n\n"
            + "\n".join(f"- {v}" for v in d["systematic_error_of_the_default_step"].values()) + "\n" + measured(d))


def imax():
    d = load("imax.json")
    rows = []
    for key, m in d["materials"].items():
        e, mu = key.removeprefix("e").split("_mu")
        rows.append([e, mu, pm(m["I_max"], m["I_max_se"], 2), m["nu_at_I_max"],
                     "yes" if m["interior_maximum"] else "no"])
    rows.sort(key=lambda r: (-float(r[0]), float(r[1])))
    return table(["e", "μ_p", "I_max", "ν at I_max", "interior maximum"], rows) + "\n" + measured(d)


def jamming():
    d = load("stability.json")
    rows = [[j["dimension"], j["width"], fixed(j["phi_J"], 3), j["status"]] for j in d["jamming"]]
    return table(["D", "size width", "φ_J", "status"], rows) + f"\n\nMeasured by `{d['commands']['jamming']}`."


def stability_map():
    d = load("stability.json")
    cells = [m for m in d["map"] if m.get("axis") == "kappa x dt/t_c"]
    kappas = sorted({m["kappa"] for m in cells})
    steps = sorted({m["dt_over_tc"] for m in cells})
    at = {(m["kappa"], m["dt_over_tc"]): m for m in cells}

    def short(why):
        guard = re.search(r"guard (\w+) stopped", why)
        if guard:
            return guard.group(1)
        return why.split(" - ")[0]

    def cell(m):
        if m is None:
            return ""
        word = m.get("verdict") or m["status"]
        why = short(m.get("verdict_reason") or m.get("reason") or "")
        refused = " (refused by check)" if m.get("refused_by_check") else ""
        return word + (f": {why}" if why and word != "stable" else "") + refused

    rows = [[f"{k:g}", *(cell(at.get((k, t))) for t in steps)] for k in kappas]
    t = table(["κ \\ dt/t_c", *(f"{x:g}" for x in steps)], rows)
    others = [m for m in d["map"] if m.get("axis") != "kappa x dt/t_c"]
    rows = [[f"{m.get('axis', '')} = {m.get('value', '')}", cell(m)] for m in others]
    t2 = table(["one at a time (κ = 10⁴, dt = t_c/50)", "verdict"], rows) if rows else ""
    e = table(["dt/t_c", "t_c spanned", "largest energy error", "final"],
              [[f"{r['dt_over_tc']:g}", r["t_c_span"], sig(r["energy_error_max"], 2), sig(r["energy_error_final"], 2)]
               for r in d["energy"]])
    return (t + ("\n\n" + t2 if t2 else "") + "\n\nUndamped energy balance |E − E(0) − W|/(E(0) + |W|):\n\n" + e
            + f"\n\nMeasured by `{d['commands']['map']}` and `{d['commands']['energy']}`.")


def xi_el():
    d = load("xi_el.json")
    rows = []
    for name, r in d["runs"].items():
        verdicts = []
        for dl, b in r["by_dl"].items():
            status = b.get("xi_status") or b.get("status") or "?"
            verdicts.append(f"dl = {dl}: " + ":".join(status.split(":")[:2]))
        rows.append([r["nu"], r["e"], r["N"], r["frames"], fixed(r["contacts_per_frame"], 0), fixed(r["z_I"], 2),
                     fixed(r["binary_fraction"], 2), "; ".join(verdicts)])
    return table(["ν", "e", "N", "frames", "contacts / frame", "z_I", "binary fraction", "ξ"], rows) + "\n" + measured(d)


def resume_statistics():
    rows = []
    docs = []
    for label, what in (("before", "resume without the contact law stated again"), ("after", "the decks of today")):
        d = load(f"resume_statistics_{label}.json")
        docs.append(d)
        for k, v in d["verdicts"].items():
            rows.append([what, k, pm(v["mean_difference"], v["se_of_mean_difference"]), fixed(v["t"], 2),
                         f"{v['chi2_differences']:.1f} / {v['dof']} (p = {sig(v['p_chi2_differences'], 2)})",
                         f"{sig(v['spread_uninterrupted'], 2)} / {sig(v['rms_reported_se_uninterrupted'], 2)}",
                         f"{v['plateaus']} of {2 * v['dof']}"])
    d = docs[-1]
    head = (f"One scene ({d['scene']}), {len(d['seeds'])} seeds, {d['sampling_strain']:g} strain of sampling, each run "
            "uninterrupted and resumed once after its first checkpoint in the shear. Differences are resumed − "
            "uninterrupted; t is their mean over its standard error from their scatter; χ² is of the differences "
            "against the runs' reported errors; the spread is that of the uninterrupted runs over seeds, beside "
            "their reported error.\n\n")
    return head + table(["decks", "quantity", "mean difference", "t", "χ² / dof", "spread / reported error",
                         "errors with a plateau"], rows) + "\n" + measured(*docs)


GENERATORS = {f.__name__: f for f in (resume_statistics, readers, correlations, analysis_cost, control, cost_breakdown, barostat,
                                       control_scan, plan, scale, mpi, insitu, insitu_analysis, collisions,
                                       walls, convergence, imax, jamming, stability_map, xi_el)}


def render(text: str, source: str = "page") -> str:
    """The page with every bench block regenerated; an unknown block name is an error."""
    def sub(m):
        name = m.group(2)
        if name not in GENERATORS:
            raise SystemExit(f"{source}: unknown bench block {name!r} (known: {', '.join(sorted(GENERATORS))})")
        return m.group(1) + GENERATORS[name]().rstrip("\n") + "\n" + m.group(4)
    return BLOCK.sub(sub, text)


def pages(docs: Path = DOCS):
    return sorted(p for p in docs.glob("*.md") if "<!-- BEGIN bench:" in p.read_text())


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--check", action="store_true", help="write nothing; exit 1 if a page is stale")
    ap.add_argument("--results", type=Path, default=RESULTS, help="folder of the JSON results")
    ap.add_argument("--docs", type=Path, default=DOCS, help="folder of the pages")
    args = ap.parse_args(argv)
    use_results(args.results)
    stale = []
    for page in pages(args.docs):
        old = page.read_text()
        new = render(old, str(page))
        if new != old:
            stale.append(page)
            if not args.check:
                tmp = page.with_suffix(".md.tmp")
                tmp.write_text(new)
                os.replace(tmp, page)
    if args.check and stale:
        print("stale (run python scripts/bench_tables.py): " + ", ".join(map(str, stale)), file=sys.stderr)
        return 1
    for p in stale:
        print(f"wrote {p}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
