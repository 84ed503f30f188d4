"""The analysis of a run folder from insitu.jsonl against the dump path, on the same run.

    python bench/bench_insitu_analysis.py [--N 1000] [--sampling 0.5] [--rates 1 10] [--repeat 3]
                                          [--correlations] [--name insitu_analysis]

One 2D production scene (P_yy control, observables rheology, structure, decomposition, the scene
option ``output: {insitu: true}``), run once per output rate by ``run_scene`` (the in-situ engine;
the contact dump is still written). Then, in this process, interleaved ``--repeat`` times:
``analyse_rundir`` on the run folder (contact sums from ``insitu.jsonl``, grain-side quantities
from ``grains.bin``) and on a copy of it without ``insitu.jsonl`` (the dump path: ``contacts.txt``
parsed). Figures: process time of each call (the smaller of the repeats), their ratio, the bytes
each read, and how far apart their observables are (this scene is damped, e = 0.5: the dumped pair
forces are re-evaluated with end-of-step velocities, ~0.1 %, docs/engine-facts.md; the in-situ ones are the
force computation's, so a relative difference of that order is expected in the force moments).
``--correlations`` adds the observables 'correlations' and 'force_distribution' (default
settings): the in-situ run then also computes the shell sums and P(F) counts (the callback's own
process time, from the log, is reported beside the analysis times: that work moved from the
analysis into the run).
"""
from __future__ import annotations

import argparse
import math
import shutil
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, clear_run_folder, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.run import run_scene  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

DEFAULT_EVERY = 0.05
CONTACT_OBSERVABLES = ("Z", "Z_nr", "n_c", "phi", "C", "C_xy", "dF_y", "dl_x", "beta", "f", "mu", "P", "P_yy")


def scene_of(N: int, sampling: float, rate: float, correlations: bool = False) -> Scene:
    every = DEFAULT_EVERY / rate
    return Scene.from_dict({
        "dimension": 2, "N": N, "seed": 11,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure", "I": 0.05},
        "strain": {"compression": 20, "preparation": 0.1, "transient": 0.1, "sampling": sampling},
        "output": {"grains_every": every, "contacts_every": every, "insitu": True},
        "observables": ["rheology", "structure", "decomposition",
                        *(["correlations", "force_distribution"] if correlations else [])]})


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--sampling", type=float, default=0.5)
    ap.add_argument("--rates", type=float, nargs="*", default=[1.0, 10.0])
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--correlations", action="store_true")
    ap.add_argument("--name", default="insitu_analysis")
    args = ap.parse_args()
    out: dict = {}
    for rate in args.rates:
        base = OUT / args.name / f"rate{rate:g}"
        run, dump = base / "run", base / "dump"
        clear_run_folder(run)
        clear_run_folder(dump)
        meta = run_scene(scene_of(args.N, args.sampling, rate, args.correlations), run)
        callback = [ln.split() for ln in (run / "log.lammps").read_text().splitlines()
                    if ln.startswith("SHEARCELL-INSITU")][-1]
        shutil.copytree(run, dump, ignore=shutil.ignore_patterns("insitu.jsonl"))
        times: dict = {"insitu": [], "dump": []}
        results: dict = {}
        for _ in range(args.repeat):
            for name, folder in (("insitu", run), ("dump", dump)):
                t0 = time.process_time()
                res = analyse_rundir(folder)
                times[name].append(time.process_time() - t0)
                results[name] = res
        ins, dmp = results["insitu"].summary, results["dump"].summary
        if ins["contact_source"] != "insitu" or dmp["contact_source"] != "dump":
            raise RuntimeError(f"contact sources {ins['contact_source']!r}, {dmp['contact_source']!r}")
        diff = {}
        for k in CONTACT_OBSERVABLES + (("xi", "xi_fit", "PF_tail_decay") if args.correlations else ()):
            a, b = ins["observables"][k]["value"], dmp["observables"][k]["value"]
            diff[k] = abs(a - b) / abs(b) if b and math.isfinite(a) and math.isfinite(b) else None
        best = {k: min(v) for k, v in times.items()}
        out[f"rate_{rate:g}x"] = {
            "contacts_every_strain": DEFAULT_EVERY / rate,
            "frames": ins["frames"]["read"],
            "run_cpu_seconds": meta["cpu_seconds"],
            "insitu_callback_cpu_seconds": float(callback[2]),
            "analysis_cpu_seconds": best,
            "analysis_cpu_seconds_repeats": times,
            "dump_over_insitu": best["dump"] / best["insitu"],
            "bytes_read": {"insitu": ins["cost"]["bytes_read"], "dump": dmp["cost"]["bytes_read"]},
            "analysis_fraction_of_run": {k: v / meta["cpu_seconds"] for k, v in best.items()},
            "observables_relative_difference": diff,
        }
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "I": 0.05, "kappa": 1e4, "e": 0.5, "mu_p": 0.5,
                  "sampling_strain": args.sampling,
                  "observables": ["rheology", "structure", "decomposition",
                                  *(["correlations", "force_distribution"] if args.correlations else [])],
                  "output": {"insitu": True}},
        "method": ("analyse_rundir process time on the in-situ run folder (insitu.jsonl + grains.bin) and on a "
                   f"copy without insitu.jsonl (contacts.txt + grains.bin); interleaved, best of {args.repeat}"),
        "rates": out,
    })


if __name__ == "__main__":
    main()
