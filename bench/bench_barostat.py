"""The every-N barostat (control 'barostat', fix pyy/barostat) against LAMMPS's every-step fix nph.

    python bench/bench_barostat.py [--N 1000] [--I 0.05 0.1 0.3] [--sampling 4]

For each I: ``control: nph`` (fix nph/sphere y every step) and ``control: barostat`` with its
automatic interval (``barostat_every: auto``, shearcell/deck.py). At the middle I also the
barostat acting every step (N = 1) and at 2, 4, 8 and 30 times the automatic interval (where the
box's elastic oscillation is no longer resolved), and a 10x stiffer contact (kappa = 1e5, whose
automatic interval the same rule sets) against fix nph at that stiffness. A run that a guard stops
is recorded as such.

Over the sampling window (strain 2 to 2 + sampling), from the time series (one line per 0.01
strain): <P_yy>/P - 1, std(P_yy)/P, the true shear rate's mean error, <phi>, std(phi), <mu>, and the
shear stage's CPU seconds per atom-step (LAMMPS loop time x its % CPU). Targets (issue 14): mean
within 1 %, std under 5 % (the std of a finite system is physical: compare at equal N and I).
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, cpu_share, record, timing_breakdown  # noqa: E402

from shearcell.analysis.timeseries import read_timeseries  # noqa: E402
from shearcell.deck import render  # noqa: E402
from shearcell.run import RunFailed, run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def cpu_per_atom_step(log: str) -> float:
    b = timing_breakdown(log)
    return 1e6 * b["loop_seconds"] * cpu_share(log) / (b["steps"] * b["atoms"])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--I", type=float, nargs="+", default=[0.05, 0.1, 0.3])
    ap.add_argument("--sampling", type=float, default=4.0)
    ap.add_argument("--name", default="barostat")
    args = ap.parse_args()
    lo, hi = 2.0, 2.0 + args.sampling
    rows = []

    def one(label: str, I: float, loading: dict, kappa: float = 1.0e4) -> dict:
        sc = Scene.from_dict({"dimension": 2, "N": args.N, "seed": 11,
                              "contact": {"kappa": kappa, "e": 0.5, "mu_p": 0.5},
                              "strain": {"compression": 20, "preparation": 1, "transient": 1, "sampling": args.sampling},
                              "observables": [], "loading": {"protocol": "pressure", "I": I, **loading}})
        every = render(sc).params["barostat_every"] if loading["control"] == "barostat" else 1
        d = OUT / args.name / f"I{I:g}_{label}"
        row = {"I": I, "run": label, "control": loading["control"], "kappa": kappa, "barostat_every": every}
        try:
            run_scene(sc, d, force=True)
        except RunFailed as exc:
            row["stopped"] = str(exc).splitlines()[0]
            rows.append(row)
            print(row, flush=True)
            return row
        ts = read_timeseries(d / "timeseries.txt").window(lo, hi * (1 + 1e-9))
        P = sc.pressure
        row.update({
            "P_yy_mean_rel_error": float(np.mean(ts["Pyy"]) / P - 1), "P_yy_std_rel": float(np.std(ts["Pyy"]) / P),
            "true_shear_rate_rel_error": float(ts.true_shear_rate() / sc.gamma_dot - 1),
            "phi_mean": float(np.mean(ts["phi"])), "phi_std": float(np.std(ts["phi"])),
            "mu_mean": float(np.mean(ts["mu"])), "timeseries_lines": len(ts),
            "cpu_us_per_atom_step": cpu_per_atom_step((d / "log.lammps").read_text(errors="replace"))})
        rows.append(row)
        print(row, flush=True)
        return row

    mid = sorted(args.I)[len(args.I) // 2]
    for I in args.I:
        one("nph", I, {"control": "nph"})
        auto = one("barostat", I, {"control": "barostat"})["barostat_every"]
        if I == mid:
            for k in (1, 2, 4, 8, 30):
                n = 1 if k == 1 else k * auto
                one(f"barostat_every{n}", I, {"control": "barostat", "barostat_every": n})
            one("nph_kappa1e5", I, {"control": "nph"}, kappa=1.0e5)
            one("barostat_kappa1e5", I, {"control": "barostat"}, kappa=1.0e5)
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "e": 0.5, "mu_p": 0.5, "sampling_strain": [lo, hi]},
        "targets": {"mean_P_yy": "within 1 % of P", "std_P_yy": "under 5 % of P", "true_shear_rate": "mean within 0.1 % of imposed"},
        "runs": rows})


if __name__ == "__main__":
    main()
