"""How tightly each P_yy controller holds P_yy, across I and the rate controller's settings, in one run.

    python bench/bench_control_scan.py [--N 1000] [--I 0.05 0.1 0.3] [--sampling 4]

For each I: fix nph every step (``loading.control: nph``; the default 'barostat', the same
equation every N steps, is compared with it by bench_barostat.py), the rate controller
(``control: rate``) at its default gain 0.3 and brake 0.2 L_y per unit strain, and, at each I, the
same grains at fixed volume at the packing fraction fix nph reached (no controller: the
fluctuations of P_yy of this finite system when the box cannot breathe at all). At the middle I
(0.1 by default) also the rate controller at gains 0.1, 1 and brakes 1 (the brake is the module
constant ``shearcell.deck.P_MAX_RATE_PER_STRAIN``, set here for the scan only).

Over the sampling window (strain 2 to 2 + sampling) it records <P_yy>/P - 1, std(P_yy)/P of the
time series (one line per 0.01 strain), the true shear rate's mean error, <phi> and std(phi).
The targets (issue 14): mean within 1 %, std under 5 %, true rate within 0.1 %. The std of a
finite system is physical (about 1/sqrt(N)): compare controllers at equal N and I.
No outputs but the time series: the std does not depend on them.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402

import shearcell.deck as deck  # noqa: E402
from shearcell.analysis.timeseries import read_timeseries  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--I", type=float, nargs="+", default=[0.05, 0.1, 0.3])
    ap.add_argument("--sampling", type=float, default=4.0)
    ap.add_argument("--name", default="control_scan")
    args = ap.parse_args()
    base = {"dimension": 2, "N": args.N, "seed": 11, "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
            "strain": {"compression": 20, "preparation": 1, "transient": 1, "sampling": args.sampling},
            "observables": []}
    lo, hi = 2.0, 2.0 + args.sampling
    brake0 = deck.P_MAX_RATE_PER_STRAIN
    rows = []

    def one(label: str, I: float, loading: dict, brake: float = brake0) -> dict:
        deck.P_MAX_RATE_PER_STRAIN = brake
        try:
            sc = Scene.from_dict({**base, "loading": loading})
            d = OUT / args.name / f"I{I:g}_{label}"
            run_scene(sc, d, force=True)
        finally:
            deck.P_MAX_RATE_PER_STRAIN = brake0
        ts = read_timeseries(d / "timeseries.txt").window(lo, hi * (1 + 1e-9))
        P = 1.0 if loading["protocol"] == "volume" else sc.pressure
        row = {"I": I, "run": label, "control": loading.get("control", "none"),
               "gain_per_t_i": loading.get("gain"), "brake_per_strain": brake if loading.get("control") == "rate" else None,
               "P_yy_mean_rel_error": float(np.mean(ts["Pyy"]) / P - 1), "P_yy_std_rel": float(np.std(ts["Pyy"]) / P),
               "true_shear_rate_rel_error": float(ts.true_shear_rate() / sc.gamma_dot - 1),
               "phi_mean": float(np.mean(ts["phi"])), "phi_std": float(np.std(ts["phi"])), "mu_mean": float(np.mean(ts["mu"])),
               "timeseries_lines": len(ts)}
        rows.append(row)
        print(row, flush=True)
        return row

    mid = sorted(args.I)[len(args.I) // 2]
    for I in args.I:
        bar = one("barostat", I, {"protocol": "pressure", "I": I, "control": "nph"})
        one("rate", I, {"protocol": "pressure", "I": I, "control": "rate"})
        gamma_dot = I   # d = rho = P = 1: gamma_dot = I / t_i with t_i = 1
        one("fixed_volume", I, {"protocol": "volume", "nu": bar["phi_mean"], "gamma_dot": gamma_dot})
        if I == mid:
            for gain, brake in ((0.1, brake0), (1.0, brake0), (0.3, 1.0), (0.1, 1.0)):
                one(f"rate_gain{gain:g}_brake{brake:g}", I, {"protocol": "pressure", "I": I, "control": "rate", "gain": gain}, brake)
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "kappa": 1e4, "e": 0.5, "mu_p": 0.5, "sampling_strain": [lo, hi]},
        "targets": {"mean_P_yy": "within 1 % of P", "std_P_yy": "under 5 % of P", "true_shear_rate": "mean within 0.1 % of imposed"},
        "note": "fixed_volume: the same grains at the barostat's <phi>, P_yy relative to the barostat's P = 1",
        "runs": rows})


if __name__ == "__main__":
    main()
