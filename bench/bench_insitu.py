"""In-situ contact reductions against the dump path, at the default output rate and at 10x.

    python bench/bench_insitu.py [--N 1000] [--sampling 0.5] [--rates 1 10] [--repeat 2]

One 2D production scene (P_yy control, observables rheology, structure, decomposition), the same
grains (data file from the seed) and the same steps for every variant; the contact and grain
frame interval is the default strain 0.05 divided by the rate. Per rate, three variants of the
same rendered deck:

- ``dump``: as rendered (grain dump + contact dump ``contacts.txt`` at %.17g), the engine binary;
  then the dump path's analysis, ``analyse(grains.bin, contacts.txt)`` (read + parse + pool);
- ``insitu``: the contact dump taken out, run by ``python -m shearcell.insitu`` (the contact sums
  computed in memory at the same steps, ``insitu.jsonl``); then the analysis that is left:
  ``analyse(grains.bin)`` for the grain-side quantities plus ``summarise_records``;
- ``no_contacts``: the contact dump taken out, the engine binary, no reduction: the floor.

Engine figures are LAMMPS's own loop time of the shear stage (the last ``run`` of the log) and
its Output/Modify sections (the dump is in Output, the in-situ callback in Modify); analysis
figures are the process time of the analysis calls in this process. Variants run interleaved
(dump, insitu, no_contacts, dump, ...); the smaller figure of the repeats is kept. The loop-time
differences between variants are within the noise of a shared machine (+-10 %), so the contact
cost is also measured directly (``contact_cost``): for the dump path, its Output section above the
floor's plus the contact part of its analysis (analyse(grains, contacts) - analyse(grains)); for
the in-situ path, the callback's own process time plus ``summarise_records``.
"""
from __future__ import annotations

import argparse
import subprocess
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from bench_cost_breakdown import no_contact_dump  # noqa: E402
from common import OUT, deck_folder, record, timing_breakdown  # noqa: E402

from shearcell.analysis.driver import analyse  # noqa: E402
from shearcell.deck import render  # noqa: E402
from shearcell.engine import engine_binary  # noqa: E402
from shearcell.analysis.insitu_records import summarise_records  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

DEFAULT_EVERY = 0.05


def scene_of(N: int, sampling: float, rate: float) -> Scene:
    every = DEFAULT_EVERY / rate
    return Scene.from_dict({
        "dimension": 2, "N": N, "seed": 11,
        "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
        "loading": {"protocol": "pressure", "I": 0.05},
        "strain": {"compression": 20, "preparation": 0.1, "transient": 0.1, "sampling": sampling},
        "output": {"grains_every": every, "contacts_every": every},
        "observables": ["rheology", "structure", "decomposition"]})


def run_engine(name: str, text: str, scene: Scene, folder: Path, insitu: bool) -> dict:
    deck_folder(folder, text, scene)
    lmp, env = engine_binary()
    head = [sys.executable, "-m", "shearcell.insitu"] if insitu else [lmp]
    cmd = [*head, "-in", "in.shear", "-log", "log.lammps", "-screen", "none", "-nocite",
           "-var", "session", "1"]
    t0 = time.perf_counter()
    r = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True)
    wall = time.perf_counter() - t0
    log = (folder / "log.lammps").read_text(errors="replace")
    if r.returncode != 0 or "SHEARCELL-DONE" not in log:
        err = [line for line in log.splitlines() if line.startswith("ERROR")]
        raise RuntimeError(f"{name}: the engine failed ({err[:1] or r.stderr[-500:]})")
    res = timing_breakdown(log)
    res["process_wall_seconds"] = wall
    if insitu:
        line = [ln for ln in log.splitlines() if ln.startswith("SHEARCELL-INSITU")][-1].split()
        res["insitu_callback_cpu_seconds"], res["frames"] = float(line[2]), int(line[4])
    return res


def analysis_cost(name: str, folder: Path) -> dict:
    """Process seconds of the analysis calls; the grain-only analysis timed apart in both paths,
    so that the contact part of the dump path's analysis is their difference."""
    def timed(fn):
        t0 = time.process_time()
        value = fn()
        return time.process_time() - t0, value
    if name == "no_contacts":
        return {}
    t_grains, res = timed(lambda: analyse(folder / "grains.1.bin"))
    out = {"analysis_grains_cpu_seconds": t_grains, "analysed_frames": len(res.table["step"])}
    if name == "dump":
        t, _ = timed(lambda: analyse(folder / "grains.1.bin", folder / "contacts.txt"))
        out.update(analysis_cpu_seconds=t, contacts_txt_bytes=(folder / "contacts.txt").stat().st_size)
        out["analysis_contact_cpu_seconds"] = t - t_grains
    else:
        t, _ = timed(lambda: summarise_records(folder / "insitu.jsonl"))
        out.update(analysis_cpu_seconds=t_grains + t, analysis_contact_cpu_seconds=t,
                   insitu_jsonl_bytes=(folder / "insitu.jsonl").stat().st_size)
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--sampling", type=float, default=0.5)
    ap.add_argument("--rates", type=float, nargs="*", default=[1.0, 10.0])
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--name", default="insitu")
    args = ap.parse_args()
    names = ["dump", "insitu", "no_contacts"]
    out: dict = {}
    for rate in args.rates:
        scene = scene_of(args.N, args.sampling, rate)
        deck = render(scene)
        texts = {"dump": deck.text, "insitu": no_contact_dump(deck.text, 2), "no_contacts": no_contact_dump(deck.text, 2)}
        best: dict = {}
        for _ in range(args.repeat):
            for n in names:
                folder = OUT / args.name / f"rate{rate:g}" / n
                res = run_engine(n, texts[n], scene, folder, insitu=(n == "insitu"))
                res.update(analysis_cost(n, folder))
                if n not in best:
                    best[n] = {**res, "loop_seconds_repeats": [], "analysis_cpu_seconds_repeats": []}
                b = best[n]
                b["loop_seconds_repeats"].append(res["loop_seconds"])
                if "analysis_cpu_seconds" in res:
                    b["analysis_cpu_seconds_repeats"].append(res["analysis_cpu_seconds"])
                for k in ("loop_seconds", "analysis_cpu_seconds", "insitu_callback_cpu_seconds",
                          "analysis_grains_cpu_seconds", "analysis_contact_cpu_seconds"):
                    if k in res and res[k] < b[k]:
                        b[k] = res[k]
        steps = {b["steps"] for b in best.values()}
        if len(steps) != 1:
            raise RuntimeError(f"variants ran different shear steps: {sorted(steps)}")
        floor = best["no_contacts"]["loop_seconds"]
        for n in names:
            b = best[n]
            b["engine_over_no_contacts"] = b["loop_seconds"] / floor
            b["engine_extra_seconds"] = b["loop_seconds"] - floor
            b["total_seconds"] = b["loop_seconds"] + b.get("analysis_cpu_seconds", 0.0)
        d, i = best["dump"], best["insitu"]
        frames = i["frames"]
        # the contact work measured directly (the loop-time differences are within the noise of a
        # shared machine): the dump's Output section (pair/local evaluated by the dump, formatted,
        # written) above the floor's, and the in-situ callback's own process time
        dump_engine = d["sections"]["Output"] - best["no_contacts"]["sections"]["Output"]
        insitu_engine = i["insitu_callback_cpu_seconds"]
        out[f"rate_{rate:g}x"] = {
            "contacts_every_strain": DEFAULT_EVERY / rate,
            "every_contacts_steps": deck.params["every_contacts"],
            "shear_steps": steps.pop(),
            "frames": frames,
            "variants": best,
            "contact_cost": {
                "dump_engine_seconds": dump_engine,
                "dump_analysis_seconds": d["analysis_contact_cpu_seconds"],
                "dump_total_seconds": dump_engine + d["analysis_contact_cpu_seconds"],
                "insitu_engine_seconds": insitu_engine,
                "insitu_analysis_seconds": i["analysis_contact_cpu_seconds"],
                "insitu_total_seconds": insitu_engine + i["analysis_contact_cpu_seconds"],
                "dump_ms_per_frame": 1e3 * (dump_engine + d["analysis_contact_cpu_seconds"]) / frames,
                "insitu_ms_per_frame": 1e3 * (insitu_engine + i["analysis_contact_cpu_seconds"]) / frames,
                "floor_loop_seconds": floor,
                "dump_total_over_floor_loop": (dump_engine + d["analysis_contact_cpu_seconds"]) / floor,
                "insitu_total_over_floor_loop": (insitu_engine + i["analysis_contact_cpu_seconds"]) / floor,
                "contacts_txt_bytes": d["contacts_txt_bytes"], "insitu_jsonl_bytes": i["insitu_jsonl_bytes"],
            },
        }
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "I": 0.05, "kappa": 1e4, "e": 0.5, "mu_p": 0.5,
                  "sampling_strain": args.sampling,
                  "observables": ["rheology", "structure", "decomposition"]},
        "method": ("shear stage loop time (LAMMPS timing, last run) + analysis process time; "
                   f"interleaved, best of {args.repeat}; 'insitu' analysis = analyse(grains) + "
                   "summarise_records, 'dump' analysis = analyse(grains, contacts.txt)"),
        "rates": out,
    })


if __name__ == "__main__":
    main()
