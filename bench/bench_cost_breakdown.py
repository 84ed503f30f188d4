"""Where a production run's time goes: the production deck with each component removed in turn.

    python bench/bench_cost_breakdown.py [--N 1000] [--I 0.05] [--sampling 2] [--repeat 1]

Renders the production deck of one 2D scene (P_yy control, the default observables: rheology,
structure, decomposition, accelerations) and runs it, and variants of the same text with one
component taken out, on the same grains (the data file from the seed) for the same steps:

- ``production``: the deck as rendered (P_yy held by the barostat, ``fix nph/sphere y``, the default);
- ``control_rate``: the same scene with ``loading.control: rate`` (``fix deform/pressure``);
- ``no_controller``: no P_yy control (fixed volume, the same tilt drive);
- ``no_guards``: no temperature, box-height and stop-file ``fix halt``;
- ``no_overlap_check``: no overlap guard and no overlap column (no ``pair/local`` force pass);
- ``no_timeseries``: no ``fix print`` time series;
- ``no_grain_dump`` / ``no_contact_dump``: that dump left out;
- ``grain_dump_unused_columns``: the grain dump with the columns that no observable reads and
  that the deck used to write (``type``, angular velocities, in 2D ``z vz fz``) put back;
- ``bare``: every component above removed at once (the bare engine: pair, neighbour lists,
  ``nve/sphere``, ``enforce2d``, the Lees-Edwards deform; the checkpoints kept);
- ``bare_virial_every_step``: ``bare`` plus the pair virial on every step (sampled by a
  ``fix ave/time``): the floor of any P_yy controller that acts every step.

The figures come from LAMMPS's own "MPI task timing breakdown" of the shear stage (the last
``run`` of each log), which is steadier than wall time on shared machines: the shear stage's loop
time relative to ``bare``, and each section (Pair, Neigh, Comm, Output, Modify, Other) in units of
the same run's Pair time (``loop_over_pair`` relative to ``bare`` is the figure least disturbed by
other work on the machine). Variants run one after another in this process tree; ``--repeat 2``
runs the whole list twice (interleaved) and keeps the smaller loop time of each.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record, timing_breakdown  # noqa: E402

from shearcell.deck import render  # noqa: E402
from shearcell.engine import engine_binary  # noqa: E402
from shearcell.packing import make_packing  # noqa: E402
from shearcell.scene import Scene  # noqa: E402

def _drop(text: str, pattern: str) -> str:
    """Remove every command line matching ``pattern`` (with its '&' continuation lines)."""
    out, skip = [], False
    for line in text.splitlines(keepends=True):
        if skip:
            skip = line.rstrip().endswith("&")
            continue
        if re.match(pattern, line):
            skip = line.rstrip().endswith("&")
            continue
        out.append(line)
    return "".join(out)


def _sub(text: str, pattern: str, repl: str, count_min: int = 1) -> str:
    new, n = re.subn(pattern, repl, text, flags=re.M)
    if n < count_min:
        raise ValueError(f"variant: pattern {pattern!r} not found in the deck")
    return new


def no_controller(t: str, D: int) -> str:
    if re.search(r"^fix\s+barostat all nph/sphere ", t, re.M):
        disc = " disc" if D == 2 else ""
        return _sub(t, r"^fix\s+barostat all nph/sphere .*$", f"fix             integrate all nve/sphere{disc}")
    return _sub(t, r"^fix\s+shear all deform 1 xy variable \S+ \S+ y variable .*&\n.*$",
                "fix             shear all deform 1 xy variable v_xy_displacement v_xy_rate remap v flip yes")


def no_guards(t: str, D: int) -> str:
    for name in ("guard_temperature", "guard_height_high", "guard_height_low", "stop_requested"):
        if not re.search(rf"^fix\s+{name} ", t, re.M):
            raise ValueError(f"variant: no fix {name} in the deck")
        t = _drop(t, rf"^fix\s+{name} ")
    return t


def no_overlap_check(t: str, D: int) -> str:
    t = _drop(t, r"^fix\s+guard_overlap ")
    t = _sub(t, r" \$\{overlap\}\"", "\"")                 # time-series column
    t = _sub(t, r" v_overlap$", "", 2)                      # thermo columns
    return t


def no_timeseries(t: str, D: int) -> str:
    if not re.search(r"^fix\s+timeseries ", t, re.M):
        raise ValueError("variant: no time series in the deck")
    return _drop(t, r"^fix\s+timeseries ")


def no_grain_dump(t: str, D: int) -> str:
    return _drop(_drop(t, r"^dump\s+grains "), r"^dump_modify\s+grains ")


def no_contact_dump(t: str, D: int) -> str:
    return _drop(_drop(t, r"^dump\s+contacts "), r"^dump_modify\s+contacts ")


def grain_dump_unused_columns(t: str, D: int) -> str:
    extra = "omegaz" if D == 2 else "omegax omegay omegaz"
    if D == 2:
        t = _sub(t, r"^(dump\s+grains .* x y) vx vy( fx fy)?$",
                 lambda m: f"{m.group(1)} z vx vy vz{' fx fy fz' if m.group(2) else ''}")
    return _sub(t, r"^(dump\s+grains .*\.bin) id (.*)$", rf"\1 id type \2 {extra}")


def bare(t: str, D: int) -> str:
    for f in (no_controller, no_guards, no_overlap_check, no_timeseries, no_grain_dump, no_contact_dump):
        t = f(t, D)
    return t


def bare_virial_every_step(t: str, D: int) -> str:
    """The bare engine plus the virial on every step (what any every-step P_yy controller needs)."""
    t = bare(t, D)
    return _sub(t, r"^(fix\s+shear all deform 1 xy variable .*)$",
                "\\1\ncompute         p_every_step all pressure NULL virial\n"
                "fix             p_sample all ave/time 1 1 1 c_p_every_step[2]")


VARIANTS = {
    "production": lambda t, D: t,
    "control_rate": None,                 # rendered from the scene with control: rate
    "no_controller": no_controller,
    "no_guards": no_guards,
    "no_overlap_check": no_overlap_check,
    "no_timeseries": no_timeseries,
    "no_grain_dump": no_grain_dump,
    "no_contact_dump": no_contact_dump,
    "grain_dump_unused_columns": grain_dump_unused_columns,
    "bare": bare,
    "bare_virial_every_step": bare_virial_every_step,
}


def run_variant(name: str, text: str, scene: Scene, folder: Path) -> dict:
    folder.mkdir(parents=True, exist_ok=True)
    for p in folder.iterdir():
        p.unlink()
    (folder / "in.shear").write_text(text)
    make_packing(scene.N, scene.dimension, scene.d_min, scene.d_max, scene.mean_grain_volume,
                 int(scene.data["seed"])).write_data(folder / "grains.data")
    lmp, env = engine_binary()
    cmd = [lmp, "-in", "in.shear", "-log", "log.lammps", "-screen", "none", "-nocite"]
    r = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True)
    log = (folder / "log.lammps").read_text(errors="replace")
    if r.returncode != 0 or "SHEARCELL-DONE" not in log:
        err = [line for line in log.splitlines() if line.startswith("ERROR")]
        raise RuntimeError(f"variant {name}: the engine failed ({err[:1] or r.stderr[-500:]})")
    return timing_breakdown(log)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--I", type=float, default=0.05)
    ap.add_argument("--sampling", type=float, default=2.0)
    ap.add_argument("--repeat", type=int, default=1)
    ap.add_argument("--only", nargs="*", help="variants to run (default: all; bare always)")
    ap.add_argument("--name", default="cost_breakdown", help="result file bench/results/<name>.json")
    args = ap.parse_args()
    def production_scene(control: str) -> Scene:
        return Scene.from_dict({
            "dimension": 2, "N": args.N, "seed": 11,
            "contact": {"kappa": 1.0e4, "e": 0.5, "mu_p": 0.5},
            "loading": {"protocol": "pressure", "I": args.I, "control": control},
            "strain": {"compression": 20, "preparation": 0.2, "transient": 0.2, "sampling": args.sampling},
            "observables": ["rheology", "structure", "decomposition", "accelerations"]})
    scene = production_scene("barostat")
    deck = render(scene)
    names = args.only or list(VARIANTS)
    if "bare" not in names:
        names.append("bare")
    texts = {n: render(production_scene("rate")).text if n == "control_rate"
             else VARIANTS[n](deck.text, scene.dimension) for n in names}
    best: dict[str, dict] = {}
    for _ in range(args.repeat):
        for n in names:
            res = run_variant(n, texts[n], scene, OUT / args.name / n)
            if n not in best or res["loop_seconds"] < best[n]["loop_seconds"]:
                best[n] = res
    steps = {b["steps"] for b in best.values()}
    if len(steps) != 1:
        raise RuntimeError(f"variants ran different shear steps: {sorted(steps)}")
    ref = best["bare"]
    table = {}
    for n in names:
        b = best[n]
        pair = b["sections"]["Pair"] or float("nan")
        table[n] = {
            "loop_seconds": b["loop_seconds"],
            "us_per_atom_step": 1e6 * b["loop_seconds"] / (b["steps"] * b["atoms"]),
            "loop_over_bare": b["loop_seconds"] / ref["loop_seconds"],
            "loop_over_pair": b["loop_seconds"] / pair,
            "sections_over_pair": {k: v / pair for k, v in b["sections"].items()},
            "sections_seconds": b["sections"],
        }
    record(args.name, {
        "scene": {"dimension": 2, "N": args.N, "I": args.I, "kappa": 1e4, "e": 0.5, "mu_p": 0.5,
                  "observables": sorted(scene.observables),
                  "shear_steps": steps.pop(),
                  "every": {k: deck.params[k] for k in ("every_ts", "every_thermo", "every_guard", "every_overlap",
                                                        "every_grains", "every_contacts", "every_checkpoint")}},
        "method": "shear stage (last run) of each variant; LAMMPS 'MPI task timing breakdown'; "
                  f"best of {args.repeat}",
        "variants": table,
    })


if __name__ == "__main__":
    main()
