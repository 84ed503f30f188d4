"""Write the measured section of docs/adaptive.md from bench/results (never typed by hand).

    python bench/docs_adaptive.py [--check]

Reads bench/results/adaptive.json (bench_adaptive.py), calibrate.json (bench_calibrate.py) and
barostat_phi.json (bench_barostat_phi.py), those that exist, and replaces the text between the
``measured:begin`` and ``measured:end`` marks. ``--check``: exit 1 if the page is not what the
results give.
"""
from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"
PAGE = HERE.parent / "docs" / "adaptive.md"
BEGIN = "<!-- measured:begin (written by python bench/docs_adaptive.py from bench/results; do not edit) -->"
END = "<!-- measured:end -->"


def _load(name: str) -> dict | None:
    p = RESULTS / f"{name}.json"
    return json.loads(p.read_text()) if p.exists() else None


def _load_text(r: dict) -> str:
    return f"load average {r['load_average']['before'][0]:.1f} before, {r['load_average']['after'][0]:.1f} after"


def adaptive_section(r: dict) -> list[str]:
    t, sc = r["totals"], r["scenes"]
    targets = ", ".join(f"{k} ± {100 * v:g} %" for k, v in r["targets"].items())
    out = [f"**Adaptive against fixed length** (`{r['command']}`, {r['date']}, {_load_text(r)}): "
           f"{t['runs']} runs, 2D, N = {sc['N']}, I = {', '.join(f'{i:g}' for i in sc['I'])}, seeds "
           f"{', '.join(map(str, sc['seeds']))}, targets {targets}, first check after "
           f"{r['first_check_strain']:g} strain, cap {r['cap_strain']:g}.", "",
           "| run | adaptive: sampled strain | checks | ended by | engine CPU s | fixed: engine CPU s |",
           "|---|---|---|---|---|---|"]
    for a, f in zip(r["adaptive"], r["fixed"]):
        out.append(f"| {a['name'].replace('-adaptive', '')} | {a['sampled_strain']:.1f} | {a['checks']} | {a['ended_by']} "
                   f"| {a['cpu_seconds']:.1f} | {f['cpu_seconds']:.1f} |")
    ratio = t["cpu_ratio_adaptive_over_fixed"]
    per = r.get("cpu_seconds_per_sampled_strain")
    side = (f" Adaptive and fixed runs ran side by side (the fixed length given, {r['fixed_sampling_strain']:g}, from an "
            f"earlier run of the benchmark; the adaptive runs are deterministic and stopped at the same steps), so both "
            f"saw the same load: {per['adaptive']:.2f} and {per['fixed']:.2f} engine CPU s per sampled strain."
            if r.get("fixed_length_given") and per else "")
    out += ["",
            f"The fixed-length sweep that reaches the same errors in every run needs the longest sampled strain any "
            f"adaptive run needed, {r['fixed_sampling_strain']:g}, for all {t['runs']} runs: "
            f"{t['cpu_seconds_fixed']:.0f} engine CPU s against {t['cpu_seconds_adaptive']:.0f} adaptive "
            f"(ratio {ratio:.2f}; sampled strain {t['sampled_strain_adaptive']:.0f} against {t['sampled_strain_fixed']:.0f}). "
            f"Adaptive runs ended by their targets: {t['adaptive_ended_by']['targets']} of {t['runs']}, by the cap "
            f"{t['adaptive_ended_by']['cap']}; fixed runs meeting each target: "
            + ", ".join(f"{k} {v} of {t['runs']}" for k, v in t["fixed_met"].items()) + "." + side, ""]
    for k in r["targets"]:
        a = t["rel_se_over_target_adaptive"][k]
        out.append(f"- {k}: relative error reached / target, adaptive runs: "
                   + ", ".join(f"{x:.2f}" for x in a) + f" (fixed runs: "
                   + ", ".join(f"{x:.2f}" for x in t["rel_se_over_target_fixed"][k]) + ")")
    if t.get("z_mu_std") is not None:
        out += ["", f"Are the errors reached honest? z = (μ_adaptive − μ_fixed)/√(se_a² + se_f²) over the "
                    f"{len(t['z_mu_adaptive_vs_fixed'])} pairs of one scene and seed: std(z) = {t['z_mu_std']:.2f} "
                    f"± {t['z_mu_std_se']:.2f} (1 when the reported errors are right), values "
                    + ", ".join(f"{z:+.2f}" for z in t["z_mu_adaptive_vs_fixed"]) + "."]
    return out


def checks_section(r: dict) -> list[str]:
    return [f"The checks themselves (`{r['command']}`: each one done again on the same lines, CPU time measured) cost "
            f"{r['check_cpu_seconds']:.1f} CPU s over these runs, {100 * r['check_cpu_seconds'] / r['engine_cpu_seconds']:.1f} % "
            f"of their {r['engine_cpu_seconds']:.0f} engine CPU s; every verdict was reproduced: "
            f"{'yes' if r['all_reproduced'] else 'no'}. At each run's last check before its end, the targets still unmet: "
            + ("; ".join(f"{k}: " + ", ".join(f"{why} in {n}" for why, n in v.items()) for k, v in r.get("held_back_by", {}).items())
               or "none") + f" (of {len(r['runs'])} runs)."]


def calibrate_section(r: dict) -> list[str]:
    c = r["calibration"]
    f = ", ".join(f"{k}: shear {v['shear']:.2f}, compression {v['compression']:.2f}" for k, v in c["factors"].items())
    out = [f"**Calibration** (`{r['command']}`, {r['date']}, {_load_text(r)}): {c['cpu_seconds']:.1f} engine CPU s "
           f"({c['wall_seconds']:.0f} wall s), factors measured / model {f}; start-up "
           f"{c['startup_cpu_seconds']:.2f} CPU s a run. On scenes it did not run (bench_plan.py's CHECK scenes):", "",
           "| scene | measured CPU s | calibrated plan / measured | model plan / measured |", "|---|---|---|---|"]
    for x in r["runs"]:
        out.append(f"| {x['scene']} | {x['measured_cpu_seconds']:.1f} | {x['ratio_calibrated']:.2f} | {x['ratio_model']:.2f} |")
    out += ["", f"Within ±30 %: {r['within_30_percent_calibrated']} of {r['scenes']} calibrated "
                f"(worst {100 * r['worst_relative_error_calibrated']:.0f} %), {r['within_30_percent_model']} of "
                f"{r['scenes']} with the model alone (worst {100 * r['worst_relative_error_model']:.0f} %)."]
    return out


def barostat_section(r: dict) -> list[str]:
    sc = r["scene"]
    cmd = f"`{r['runs_measured_by']}`, verdicts by `{r['command']}`" if r.get("runs_measured_by") else f"`{r['command']}`"
    out = [f"**The every-N barostat's φ fluctuation** ({cmd}, {r['date']}, {_load_text(r)}): 2D, "
           f"N = {sc['N']}, I = {sc['I']:g}, {sc['strain']['sampling']:g} strain sampled, seeds "
           f"{', '.join(map(str, r['seeds']))}, control `barostat` (every "
           f"{r['runs'][0]['barostat_every'] if r['runs'][0]['control'] == 'barostat' else '?'} steps) against `nph`.", "",
           "| observable | barostat − nph (mean) | z (seeds' scatter) | z (blocked errors) | std of lines, ratio "
           "| blocked error, ratio | matters |",
           "|---|---|---|---|---|---|---|"]
    for k, v in r["verdicts"].items():
        out.append(f"| {k} | {v['mean_difference']:+.3g} | {v['mean_z']:+.2f} | {v.get('mean_z_blocked', float('nan')):+.2f} "
                   f"| {v['std_ratio_barostat_over_nph']:.2f} "
                   f"± {v['std_ratio_se']:.2f} | {v['se_ratio_barostat_over_nph']:.2f} ± {v['se_ratio_se']:.2f} | "
                   f"{'yes' if v['mean_matters'] or v['error_matters'] else 'no'} |")
    m = r["matters_for"]
    out += ["", ("It matters (both |z| > 3, or an error ratio more than 3 of its uncertainties from 1) for: "
                 + ", ".join(m) + ".") if m else
            "It matters for no observable's mean or error at this resolution (no mean differs by more than 3 "
            "errors both ways, and every error ratio is within 3 of its uncertainties of 1)."]
    ph = r["verdicts"]["phi"]
    out.append(f"The larger φ fluctuation of the earlier single-seed comparison (bench/results/barostat.json, 4 strain "
               f"per setting) is not reproduced over these seeds: std(φ) barostat / nph = "
               f"{ph['std_ratio_barostat_over_nph']:.2f} ± {ph['std_ratio_se']:.2f}, its blocked error ratio "
               f"{ph['se_ratio_barostat_over_nph']:.2f} ± {ph['se_ratio_se']:.2f}.")
    out.append(f"Engine CPU: barostat {r['cpu_seconds']['barostat']:.0f} s, nph {r['cpu_seconds']['nph']:.0f} s.")
    return out


def section() -> str:
    parts = []
    for name, fn in (("adaptive", adaptive_section), ("adaptive_checks", checks_section),
                     ("calibrate", calibrate_section), ("barostat_phi", barostat_section)):
        r = _load(name)
        if r is not None:
            parts.append("\n".join(fn(r)))
    return "\n\n".join(parts)


def render(text: str) -> str:
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{section()}\n{END}{tail}"


def main() -> int:
    ap = argparse.ArgumentParser()
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    text = PAGE.read_text()
    new = render(text)
    if args.check:
        if new != text:
            print(f"{PAGE}: not what bench/results give; run python bench/docs_adaptive.py", file=sys.stderr)
            return 1
        return 0
    tmp = PAGE.with_suffix(".tmp")
    tmp.write_text(new)
    tmp.replace(PAGE)
    return 0


if __name__ == "__main__":
    sys.exit(main())
