"""Where a production run's time goes: the production deck with each component removed in turn.

    python bench/bench_cost_breakdown.py [--N 1000] [--I 0.05] [--sampling 1] [--repeat 1] [--only V ...]

Renders the production deck of one 2D scene (P_yy control, the default observables: rheology,
structure, decomposition, accelerations) and runs it, and variants of the same text with one
component taken out, on the same grains (the data file from the seed) for the same steps:

- ``production``: the deck as rendered (P_yy held by the default control 'barostat': fix nph's
  barostat equation acting every N steps, the plugin ``fix pyy/barostat``);
- ``production_nph``: the same scene with ``loading.control: nph`` (LAMMPS's ``fix nph/sphere y``
  every step, the default before the plugin);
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
  ``fix ave/time``): the floor of any P_yy controller that acts every step;
- ``bare_temperature_every_step`` / ``bare_pressure_every_step``: ``bare`` plus a ``compute temp``
  (one O(N) pass over the velocities) / a ``compute pressure`` with it, evaluated every step;
- ``bare_barostat``: ``bare`` plus the default every-N barostat (the controller alone);
  ``bare_barostat_every_step``: the same acting every step (N = 1); ``bare_barostat_still``: the
  same with a box too heavy to move (Pdamp 1e12): the controller's own work on ``bare``'s packing
  (the other pressure-controlled variants also shear a dilated packing, see the caveat below);
- ``bare_nph``: ``bare`` with fix nph instead of ``nve/sphere``;
- ``bare_nph_no_temperature``: the same, its temperature (and so the kinetic part of its
  pressure) taken from an empty group: what fix nph's own temperature passes cost (it
  computes the temperature four times a step, twice as a tensor);
- ``bare_nph_virial_pressure``: fix nph reading a virial-only pressure (it still
  computes its temperature);
- ``bare_nph_pchain0``: no thermostat chain on the barostat variable (O(1) work);
- ``bare_rate``: ``bare`` with the ``control: rate`` controller (``fix deform/pressure``).

The figures come from LAMMPS's own "MPI task timing breakdown" of the shear stage (the last
``run`` of each log), which is steadier than wall time on shared machines: the shear stage's loop
time relative to ``bare``, and each section (Pair, Neigh, Comm, Output, Modify, Other) in units of
the same run's Pair time (``loop_over_pair`` relative to ``bare`` is the figure least disturbed by
other work on the machine). Variants run one after another in this process tree; ``--repeat 2``
runs the whole list twice (interleaved, ABAB) and keeps the smaller loop time of each; the spread
of ``loop_over_pair`` over the repeats is recorded. ``bare`` runs at the volume the compression
reached, the others at the volume their controller holds (sheared packings dilate, so their Pair
time is smaller): compare the barostat variants with each other in Modify / Pair.
"""
from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, deck_folder, record, timing_breakdown  # noqa: E402

from shearcell.deck import render  # noqa: E402
from shearcell.engine import engine_binary  # noqa: E402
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
    if re.search(r"^fix\s+barostat all pyy/barostat ", t, re.M):
        return _drop(_drop(t, r"^plugin\s+load "), r"^fix\s+barostat all pyy/barostat ")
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


def _with_nph(t: str, D: int) -> str:
    disc = " disc" if D == 2 else ""
    t = _sub(t, rf"^fix\s+integrate all nve/sphere{disc}\n", "")
    return _sub(t, r"^(fix\s+shear all deform 1 xy variable .*)$",
                f"\\1\nfix             barostat all nph/sphere y ${{P}} ${{P}} ${{Pdamp}}{disc} ptemp ${{Ptemp}} mtk no")


def _with_every_n(t: str, every: int) -> str:
    return _sub(t, r"^(fix\s+shear all deform 1 xy variable .*)$",
                f"\\1\nplugin          load ./shearcell_pyy.so\n"
                f"fix             barostat all pyy/barostat {every} ${{P}} ${{Pdamp}} ${{Ptemp}}")


def _after_deform(t: str, extra: str) -> str:
    return _sub(t, r"^(fix\s+shear all deform 1 xy variable .*)$", "\\1\n" + extra)


def bare_temperature_every_step(t: str, D: int) -> str:
    return _after_deform(bare(t, D), "compute         T_every all temp\nfix             T_sample all ave/time 1 1 1 c_T_every")


def bare_pressure_every_step(t: str, D: int) -> str:
    return _after_deform(bare(t, D), "compute         T_every all temp\ncompute         p_every all pressure T_every\n"
                                     "fix             p_sample all ave/time 1 1 1 c_p_every[2]")


def bare_barostat(t: str, D: int) -> str:
    """The bare engine with the default controller: the every-N barostat (fix pyy/barostat)."""
    every = int(re.search(r"^fix\s+barostat all pyy/barostat (\d+) ", t, re.M).group(1))
    return _with_every_n(bare(t, D), every)


def bare_barostat_still(t: str, D: int) -> str:
    """``bare_barostat`` with a box too heavy to move (Pdamp 1e12): all the controller's work (its
    pressure, temperature and dilation pass every N steps) on the packing of ``bare``."""
    return _sub(bare_barostat(t, D), r"^(fix\s+barostat all pyy/barostat \d+ \$\{P\}) \$\{Pdamp\}", "\\1 1e12")


def bare_barostat_every_step(t: str, D: int) -> str:
    return _with_every_n(bare(t, D), 1)


def bare_nph(t: str, D: int) -> str:
    return _with_nph(bare(t, D), D)


def bare_nph_no_temperature(t: str, D: int) -> str:
    t = _sub(bare_nph(t, D), r"^(fix\s+barostat all nph/sphere .*)$",
             "group           nobody empty\ncompute         T_none nobody temp\n\\1\nfix_modify      barostat temp T_none")
    return t


def bare_nph_virial_pressure(t: str, D: int) -> str:
    return _sub(bare_nph(t, D), r"^(fix\s+barostat all nph/sphere .*)$",
                "compute         p_virial all pressure NULL virial\n\\1\nfix_modify      barostat press p_virial")


def bare_nph_pchain0(t: str, D: int) -> str:
    return _sub(bare_nph(t, D), r"^(fix\s+barostat all nph/sphere .*)$", "\\1 pchain 0")


VARIANTS = {
    "production": lambda t, D: t,
    "production_nph": None,               # rendered from the scene with control: nph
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
    "bare_temperature_every_step": bare_temperature_every_step,
    "bare_pressure_every_step": bare_pressure_every_step,
    "bare_barostat": bare_barostat,
    "bare_barostat_still": bare_barostat_still,
    "bare_barostat_every_step": bare_barostat_every_step,
    "bare_nph": bare_nph,
    "bare_nph_no_temperature": bare_nph_no_temperature,
    "bare_nph_virial_pressure": bare_nph_virial_pressure,
    "bare_nph_pchain0": bare_nph_pchain0,
    "bare_rate": None,                    # bare with the rate controller's fix deform/pressure
}


def bare_rate(t_rate: str, D: int) -> str:
    """``bare`` of the control: rate deck: the rate controller alone."""
    for f in (no_guards, no_overlap_check, no_timeseries, no_grain_dump, no_contact_dump):
        t_rate = f(t_rate, D)
    return t_rate


def run_variant(name: str, text: str, scene: Scene, folder: Path) -> dict:
    deck_folder(folder, text, scene)
    lmp, env = engine_binary()
    cmd = [lmp, "-in", "in.shear", "-log", "log.lammps", "-screen", "none", "-nocite"]
    r = subprocess.run(cmd, cwd=folder, env=env, capture_output=True, text=True)
    log = (folder / "log.lammps").read_text(errors="replace")
    if r.returncode != 0 or "SHEARCELL-DONE" not in log:
        err = [line for line in log.splitlines() if line.startswith("ERROR")]
        raise RuntimeError(f"variant {name}: the engine failed ({err[:1] or r.stderr[-500:]})")
    res = timing_breakdown(log)
    res["builds"] = int(re.findall(r"Neighbor list builds = (\d+)", log)[-1])
    return res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--N", type=int, default=1000)
    ap.add_argument("--I", type=float, default=0.05)
    ap.add_argument("--sampling", type=float, default=1.0)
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
    rate_text = render(production_scene("rate")).text
    nph_text = render(production_scene("nph")).text
    texts = {n: rate_text if n == "control_rate" else bare_rate(rate_text, scene.dimension) if n == "bare_rate"
             else nph_text if n == "production_nph"
             else VARIANTS[n](deck.text, scene.dimension) for n in names}
    best: dict[str, dict] = {}
    spread: dict[str, list] = {n: [] for n in names}
    for _ in range(args.repeat):
        for n in names:
            res = run_variant(n, texts[n], scene, OUT / args.name / n)
            spread[n].append(res["loop_seconds"] / (res["sections"]["Pair"] or float("nan")))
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
            "loop_over_pair_repeats": spread[n],
            "neighbour_builds": b["builds"],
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
