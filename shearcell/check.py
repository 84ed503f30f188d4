"""Preflight: the numbers that decide whether a scene's run can be stable, before anything runs.

:func:`check_scene` is a pure function of a validated scene. Its :class:`CheckReport` carries

- numbers: contact times t_c of the smallest and the mean pair, dt, dt/t_c, omega_0 dt and
  gamma_n dt of the smallest pair (which of the step's three bounds set it, contact.py), the
  spread of e across pair sizes, steps per unit strain and in each stage, run segments, and the
  predicted CPU and wall seconds and memory;
- warnings: what will run but may mislead (soft grains, a box too small, too few grains, ...);
- refusals: what cannot work (an unstable step, nu above jamming, kappa too soft for the
  collisions of the scene's I, an imposed-P I above the largest I of a steady flow of such
  grains: :data:`I_MAX_MEASURED`), each naming the field.

:func:`step_verdict` is the verdict a run's meta.json records on its step ('degraded' when it was
forced past the limits; the analysis then refuses its numbers unless accepted).

``report.raise_if_refused()`` raises :class:`CheckRefused` (a DeckError, so the command line
prints it without a traceback). Natural units: d = 1, rho = 1, stress unit P.
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

from .analysis import measured
from .deck import (DT_OVER_TC_LIMIT, MAX_RUN_STEPS, DeckError, MULTI_SIZE_RATIO, STEP_LIMIT, deck_parameters,
                   interval_refusals, jamming_packing, jamming_refusal, step_excess, step_refusals)
from .plan import PARALLEL_EFFICIENCY, box_height, compress_cost, engine_memory_mb, shear_cost
from .scene import Scene

#: below this kappa grains are soft: overlaps ~ 1/kappa d change the rheology
KAPPA_SOFT = 1.0e3
#: fewer grains than this (per dimension) give a box of a few diameters and noisy means
N_FEW = {2: 500, 3: 1000}
#: slow flows correlate over ~ XI_SLOW / sqrt(I) d (a rule of thumb for the box height)
XI_SLOW = 5.0
#: collisions overlap by about COLLISION_OVERLAP I/sqrt(kappa) d at the highest speeds of a flow
#: at inertial number I (delta ~ v sqrt(m/k_n) with v ~ gamma_dot d; the factor measured: the
#: largest overlap was 0.30 d_min at I = 5, kappa = 1e4, width 0.2)
COLLISION_OVERLAP = 5.0
#: I_max: the largest inertial number I = gamma_dot d / sqrt(P_yy/rho) of a steady simple shear,
#: by restitution e of the mean pair. At a fixed shear rate P diverges both at jamming and as nu -> 0
#: (a dilute gas: T ~ (gamma_dot l)^2, l ~ d/nu, so P ~ rho gamma_dot^2 d^2/(nu (1 - e^2))), so I(nu)
#: has a maximum; under an imposed P a flow asked for I > I_max has no steady state, and on the
#: dilute side of the maximum P grows as the box dilates, so the barostat dilates it further.
#: Measured at fixed volume over nu = 0.05 ... 0.8 (bench/bench_imax.py, bench/results/imax.json;
#: 2D, N = 200, kappa = 1e5, width 0.2): the largest steady I over mu_p in {0, 0.5, 10} at each e
#: (friction does not raise it monotonically: sticking contacts store energy in their springs)
#: (the scatter between neighbouring nu, ~ 0.2 at e <= 0.1 where grains cluster, exceeds the blocked
#: standard errors, ~ 0.05)
I_MAX_MEASURED = {float(e): float(v) for e, v in measured.load("imax")["I_max_envelope_by_e"].items()}
#: a pressure-controlled I above this factor times the bound is refused (for what N, kappa, width
#: and dimension may shift, not measured); above I_MAX_WARN times it, a warning
I_MAX_REFUSE, I_MAX_WARN = 1.2, 0.8


def i_max_bound(e: float) -> float:
    """Upper bound of I_max for grains of restitution e: the measured I_max at the largest measured
    e' <= e (I_max falls as e rises: less dissipation, a hotter flow, a higher P at the same rate),
    or at the smallest measured e below it."""
    below = [k for k in I_MAX_MEASURED if k <= e]
    return I_MAX_MEASURED[max(below)] if below else I_MAX_MEASURED[min(I_MAX_MEASURED)]




class CheckRefused(DeckError):
    """A scene that cannot run stably; the message names the field and what is expected."""


@dataclass
class CheckReport:
    """Preflight of one scene: numbers (natural units), warnings and refusals (one line each)."""

    scene: str
    numbers: dict = field(default_factory=dict)
    warnings: list[str] = field(default_factory=list)
    refusals: list[str] = field(default_factory=list)

    @property
    def refused(self) -> bool:
        return bool(self.refusals)

    def raise_if_refused(self) -> None:
        if self.refusals:
            raise CheckRefused("\n".join(self.refusals))

    def format(self) -> str:
        n = self.numbers
        lines = [f"{self.scene}: {'REFUSED' if self.refused else 'ok'}"]
        rows = [
            ("t_c of the smallest / mean pair", f"{n['t_c_min']:.6g} / {n['t_c_mean']:.6g}"),
            ("dt (set by)", f"{n['dt']:.6g} ({n['dt_limited_by']})"),
            ("dt/t_c, omega_0 dt, gamma_n dt", f"{n['dt_over_tc']:.4g}, {n['omega0_dt']:.4g}, {n['gamma_n_dt']:.4g}"
                                               f"  (refused above {n['dt_over_tc_limit']:g}, {n['step_limit']:.3g}, {n['step_limit']:.3g})"),
            ("e of the smallest / mean / largest pair", f"{n['e_smallest']:.4g} / {n['e']:.4g} / {n['e_largest']:.4g}"),
            ("rebound e of two mean grains (limit_damping clips the pull)", f"{n['e_rebound']:.4g}"),
            ("size ratio d_max/d_min, neighbour lists", f"{n['size_ratio']:.3g}, {n['neighbor']}"),
            ("steps per unit strain", f"{n['steps_per_strain']:.4g}"),
            ("steps: compression, shear, all", f"{n['steps_compress']}, {n['steps_shear']}, {n['steps_total']}"),
            ("run segments (<= 2^31-1 steps each)", f"{n['run_segments_compress']} + {n['run_segments_shear']}"),
            ("predicted CPU s, wall s (ranks)", f"{n['cpu_seconds']:.4g}, {n['wall_seconds']:.4g} ({n['ranks']})"),
            ("predicted memory per rank", f"{n['memory_mb']:.4g} MB"),
        ]
        if n.get("target_error"):
            rows.append(("adaptive: targets; sampled strain min, cap",
                         ", ".join(f"{k} {v:g}" for k, v in n["target_error"].items())
                         + f"; {n['sampling_min']:g}, {n['sampling_max']:g} (steps and cost above: at the cap)"))
        if n.get("collision_overlap") is not None:
            rows.append(("collision overlap ~ 5 I/sqrt(kappa) / d_min", f"{n['collision_overlap']:.2g}"))
        if n.get("I") is not None:
            rows.append(("loading.I, bound of I_max for this e", f"{n['I']:g}, {n['I_max_bound']:.3g}"))
        if n.get("barostat_every") is not None:
            where = "the YADE deck's fix pyy/barostat equation" if n.get("engine") == "yade" else "plugin fix pyy/barostat"
            rows.append(("barostat acts every (steps)", f"{n['barostat_every']}  ({where})"))
        if n.get("output_bytes") is not None:
            rows.append(("predicted output (limit)", f"{n['output_bytes'] / 1e9:.3g} GB ({n['output_limit_gb']:g} GB)"))
        if n.get("phi_J") is not None:
            rows.append(("nu, jamming packing phi_J", f"{n['nu']:g}, {n['phi_J']:.3f}"))
        lines += [f"  {k:42s} {v}" for k, v in rows]
        lines += [f"  warning: {w}" for w in self.warnings]
        lines += [f"  refused: {r}" for r in self.refusals]
        return "\n".join(lines)


#: what the stability map measured at steps beyond the limits (bench/results/stability/cases.csv;
#: 2D, N = 200, e = 0.5, mu_p = 0.5, I = 0.1, kappa 1e3 ... 1e6), quoted by :func:`step_verdict`
UNRESOLVED_STEP_EVIDENCE = ("on the stability map (bench/results/stability/cases.csv) such steps gave Z 0.37-0.56 "
                            "times and A 2.3-9.9 times their resolved values at dt = t_c/2, and P_yy off by 5-6 % "
                            "from dt = t_c/5 at kappa = 1e6, with no guard firing")


def step_verdict(params: dict) -> dict:
    """The verdict a run's meta.json records on its step: 'stable', or 'degraded' with the reason.

    ``params``: the deck's numbers (dt_over_tc, omega0_dt, gamma_n_dt). A step beyond the deck's
    limits (dt > t_c/10 of the smallest pair, or omega_0 dt or gamma_n dt > 2 pi/10) resolves a
    contact in too few steps: the time series stays plausible while Z and A are wrong by factors
    (measured; the guards do not see it: at kappa = 1e4 the largest overlap only doubles), so such a
    run can only be made by forcing (``allow_unsafe_dt``) and its numbers are refused by the
    analysis unless explicitly accepted.
    """
    x, w, g = params["dt_over_tc"], params.get("omega0_dt", 0.0), params.get("gamma_n_dt", 0.0)
    over = [f"{name} = {v:.3g} > {lim:.3g}" for name, v, lim in step_excess(x, w, g)]
    out = {"verdict": "degraded" if over else "stable", "dt_over_tc": x, "omega0_dt": w, "gamma_n_dt": g,
           "dt_over_tc_limit": DT_OVER_TC_LIMIT, "step_limit": STEP_LIMIT}
    if over:
        out["reason"] = (f"degraded: {', '.join(over)} (the step was forced past the stable limit; a contact "
                         f"lasts about {1 / x:.3g} steps): {UNRESOLVED_STEP_EVIDENCE}")
    return out


def _segments(steps: int) -> int:
    return max(1, math.ceil(steps / MAX_RUN_STEPS))


def check_scene(scene: Scene, ranks: int = 1, max_output_gb: float | None = None) -> CheckReport:
    """Preflight numbers, warnings and refusals of a validated scene (runs nothing).
    ``max_output_gb`` overrides the scene's limit of its predicted output (:mod:`.volume`)."""
    c = scene.contact
    D, N = scene.dimension, scene.N
    # the deck's own numbers, even for a scene that will be refused
    p = deck_parameters(scene, allow_unsafe_dt=True)
    e_small, e_large = c.e_range
    size_ratio = scene.d_max / scene.d_min if scene.d_min > 0 else math.inf
    c_shear = shear_cost(scene)
    cpu = N * (p["steps_compress"] * compress_cost(scene) + p["steps_shear"] * c_shear) * 1e-6
    wall = cpu / (1.0 if ranks == 1 else ranks * PARALLEL_EFFICIENCY)
    memory = engine_memory_mb(scene, ranks)
    L = box_height(scene)
    numbers = dict(
        t_c_min=c.t_c_min, t_c_mean=c.t_c_mean, dt=scene.dt, dt_over_tc=scene.dt / c.t_c_min,
        omega0_dt=c.omega_0_max * scene.dt, gamma_n_dt=c.gamma_n * scene.dt,
        dt_limited_by=c.step_limited_by, dt_over_tc_limit=0.1, step_limit=STEP_LIMIT,
        e=c.e, e_smallest=e_small, e_largest=e_large, size_ratio=size_ratio,
        e_rebound=c.e_clipped if scene.data["contact"]["limit_damping"] else c.e,
        neighbor="multi" if p["multi"] else "bin",
        steps_per_strain=1.0 / (scene.gamma_dot * scene.dt),
        steps_compress=p["steps_compress"], steps_shear=p["steps_shear"],
        steps_total=p["steps_compress"] + p["steps_shear"],
        run_segments_compress=_segments(p["steps_compress"]), run_segments_shear=_segments(p["steps_shear"]),
        cpu_seconds=cpu, wall_seconds=wall, ranks=ranks, memory_mb=memory, box_side=L,
        collision_overlap=(COLLISION_OVERLAP * scene.inertial_number / math.sqrt(c.kappa) / scene.d_min
                           if scene.inertial_number is not None else None),
        nu=float(scene.data["loading"]["nu"]) if scene.protocol == "volume" else None,
        phi_J=jamming_packing(D, scene.width) if scene.protocol == "volume" else None,
        I=scene.inertial_number, I_max_bound=i_max_bound(c.e),
        # walls scenes have no barostat (the top wall carries the load)
        barostat_every=(p["barostat_every"] if scene.geometry != "walls" and scene.protocol == "pressure"
                        and p["control"] == "barostat" else None),
        target_error=scene.target_error or None,
        sampling_min=float(scene.data["strain"]["sampling"]),
        sampling_max=float(scene.data["strain"].get("sampling_max", scene.data["strain"]["sampling"])),
        engine=scene.engine,
    )
    report = CheckReport(scene.source if scene.source != "<scene>" else scene.name, numbers)
    report.refusals += step_refusals(scene) + interval_refusals(scene, p)
    jam = jamming_refusal(scene)
    if jam:
        report.refusals.append(jam)
    coll = numbers["collision_overlap"]
    omax = float(scene.data["guards"]["overlap_max"])
    if coll is not None and coll > omax:
        I = scene.inertial_number
        report.refusals.append(
            f"{report.scene}: field 'contact.kappa' = {c.kappa:g} is too soft for loading.I = {I:g}: collisions "
            f"would overlap by about {coll:.2g} d_min, beyond guards.overlap_max = {omax:g} (the overlap guard "
            f"would stop the run); use contact.kappa >= {(COLLISION_OVERLAP * I / (omax * scene.d_min)) ** 2:.3g}")
    if scene.protocol == "pressure" and scene.inertial_number is not None:
        I, b = scene.inertial_number, numbers["I_max_bound"]
        if I > I_MAX_REFUSE * b:
            report.refusals.append(
                f"{report.scene}: field 'loading.I' = {I:g} is above the largest inertial number a steady simple "
                f"shear reaches with grains of e = {c.e:g}: I_max <= {b:.3g} (measured at fixed volume, "
                f"bench/results/imax.json); under an imposed P such a flow dilutes without limit (its P grows as "
                f"it dilutes and the barostat dilutes it further) and has no steady state; give loading.I <= "
                f"{I_MAX_REFUSE * b:.3g}, or study the dilute flow at fixed packing: protocol 'volume' with "
                "loading.nu and loading.gamma_dot")
    report.warnings += _warnings(scene, numbers)
    _output_volume(scene, report, max_output_gb)
    if scene.engine == "yade":
        from .deck import yade_refusals
        report.refusals += yade_refusals(scene)
        if ranks > 1:
            report.refusals.append(f"{report.scene}: field 'engine' = 'yade' runs serially here ({ranks} ranks "
                                   "asked); use --np 1")
        report.warnings.append(
            f"{report.scene}: engine yade: guards (overlap, temperature, box height) are checked every "
            f"{p['every_ts']} steps (each time-series line); stop requests and wall-time limits are not seen (the "
            "workflow kills the engine); no checkpoints: a run interrupted (signal, wall-time limit, kill) starts "
            "again from the beginning, so keep it within one job's time limit (shearcell plan prices it); serial only")
    if scene.geometry == "walls":
        from .walls import walls_warnings
        report.warnings += walls_warnings(scene, report.scene)
        if scene.engine == "liggghts" and ranks > 1:
            report.refusals.append(f"{report.scene}: field 'engine' = 'liggghts' runs serially here ({ranks} "
                                   "ranks asked): its MPI is OpenMPI, not the workflow's launchers; use --np 1")
    return report


def _warnings(scene: Scene, n: dict) -> list[str]:
    c = scene.contact
    D, src = scene.dimension, scene.source
    out = []
    if c.kappa < KAPPA_SOFT:
        out.append(f"{src}: contact.kappa = {c.kappa:g} < {KAPPA_SOFT:g}: soft grains (overlaps ~ 1/kappa = "
                   f"{1 / c.kappa:.2g} d) change phi, Z and mu; the rigid limit needs kappa >= 1e4")
    if scene.N < N_FEW[D]:
        out.append(f"{src}: N = {scene.N} grains is few for {D}D (box side ~ {n['box_side']:.3g} d): "
                   f"means are noisy and finite-size effects likely; use N >= {N_FEW[D]}")
    I = scene.inertial_number
    if n["collision_overlap"] is not None and 0.05 < n["collision_overlap"] <= float(scene.data["guards"]["overlap_max"]):
        out.append(f"{src}: collisions at loading.I = {I:g} overlap by about {n['collision_overlap']:.2g} d_min "
                   f"with contact.kappa = {c.kappa:g} (~ {COLLISION_OVERLAP:g} I/sqrt(kappa)): grains are soft for "
                   "this flow; raise kappa with I^2")
    b = n["I_max_bound"]
    if scene.protocol == "pressure" and I is not None and I_MAX_WARN * b < I <= I_MAX_REFUSE * b:
        out.append(f"{src}: loading.I = {I:g} is near the largest I of a steady simple shear with e = {c.e:g} "
                   f"(I_max <= {b:.3g}, measured at fixed volume): under imposed P the flow may dilute without "
                   "limit (the height guard then stops it); prefer protocol 'volume' for dilute flows")
    if I is not None and n["box_side"] < XI_SLOW / math.sqrt(I):
        out.append(f"{src}: box height ~ {n['box_side']:.3g} d is shorter than {XI_SLOW:g} d/sqrt(I) = "
                   f"{XI_SLOW / math.sqrt(I):.3g} d at loading.I = {I:g}: slow flows correlate over lengths "
                   "that grow as I^-1/2; expect finite-size effects (raise N)")
    if "correlations" in scene.observables:
        l_max = float(scene.data["correlation"]["l_max"])
        if l_max > 0.5 * n["box_side"]:
            out.append(f"{src}: correlation.l_max = {l_max:g} d exceeds half the box height "
                       f"(~ {0.5 * n['box_side']:.3g} d): xi is integrated over a clipped range (raise N)")
    if n["size_ratio"] > MULTI_SIZE_RATIO:
        out.append(f"{src}: size ratio d_max/d_min = {n['size_ratio']:.3g} > {MULTI_SIZE_RATIO:g} needs "
                   "LAMMPS's 'neighbor multi' (the deck uses it)")
    if c.e == 1.0 and not c.frictional:
        out.append(f"{src}: contact.e = 1 with contact.mu_p = 0: no dissipation at all, so the sheared "
                   "flow heats without bound and has no steady state")
    if n["e_largest"] == 0.0:
        out.append(f"{src}: the largest pairs are overdamped (e = 0; e = {c.e:g} holds for two mean grains)")
    if not scene.data["contact"]["limit_damping"] and c.e < 1.0:
        out.append(f"{src}: contact.limit_damping = false: the dashpot pulls grains together at the end "
                   "of a contact (worse as e -> 0)")
    if D == 2 and scene.width < 0.05:
        out.append(f"{src}: polydispersity.width = {scene.width:g}: nearly equal disks crystallise under shear")
    if n["cpu_seconds"] > 86400:
        out.append(f"{src}: predicted {n['cpu_seconds']:.3g} CPU seconds ({n['cpu_seconds'] / 86400:.3g} CPU days)")
    if n["run_segments_shear"] > 1 or n["run_segments_compress"] > 1:
        out.append(f"{src}: {n['steps_total']} steps exceed LAMMPS's limit of {MAX_RUN_STEPS} per run: "
                   f"the run is split into {n['run_segments_compress'] + n['run_segments_shear']} segments")
    return out


def _output_volume(scene: Scene, report: CheckReport, limit_gb: float | None) -> None:
    """The predicted output (:func:`.volume.output_volume`) in the numbers; a refusal past the limit."""
    from .volume import output_limit_gb, output_volume, volume_refusal
    volume = output_volume(scene)
    limit = output_limit_gb(scene, limit_gb)
    report.numbers.update(output_bytes=volume["total_bytes"], output_limit_gb=limit, output_volume=volume)
    why = volume_refusal(scene, volume, limit, report.scene)
    if why:
        report.refusals.append(why)
