"""Decks: render a validated :class:`~shearcell.scene.Scene` into a LAMMPS input deck.

Every value that reaches the deck passes through :func:`_num` (a finite int or float, written in
full precision) or is one of the template's own keywords, so no string from a scene can reach
LAMMPS (which has a ``shell`` command). The deck contains only what the scene's observables need.
"""
from __future__ import annotations

import copy
import hashlib
import json
import math
import numbers
from dataclasses import dataclass
from pathlib import Path

import jinja2
import numpy as np

from . import __version__
from .resources import deck_template_dir
from .analysis.errors import ShearcellError
from .scene import Scene
from .walls import LIGGGHTS_GUARD_CHUNK, walls_packing

#: largest dt / t_c (smallest pair) a deck may be rendered with
DT_OVER_TC_LIMIT = 0.1
#: LAMMPS refuses a ``run`` of more steps (docs/engine-facts.md): no segment is longer
MAX_RUN_STEPS = 2 ** 31 - 1
#: the barostat period is never shorter than this many mean contact times
PDAMP_MIN_TC = 20.0
#: control 'rate': L_y changes by at most this fraction per unit shear strain (the start of shear
#: from rest at high I spikes P_yy tenfold; an unbraked box overshoots and refills slowly)
P_MAX_RATE_PER_STRAIN = 0.2
#: control 'barostat', barostat_every 'auto': Omega N dt of the box's elastic oscillation at most this
BAROSTAT_OMEGA_DT = 0.5
#: ... and N dt at most this fraction of the contact time scale the step resolves
BAROSTAT_STEP_FRACTION = 0.1
BAROSTAT_EVERY_MAX = 1000
#: neighbour skin in units of d (docs/engine-facts.md: 0.2 d gave no dangerous builds)
SKIN = 0.2
#: size ratio d_max/d_min above which neighbour lists are built per size collection (neighbor multi)
MULTI_SIZE_RATIO = 3.0
#: refused above: omega_0 dt and gamma_n dt of the smallest pair (2 pi x the t_c limit; contact.py)
STEP_LIMIT = 2.0 * math.pi * DT_OVER_TC_LIMIT


def jamming_packing(dimension: int, width: float) -> float:
    """Packing fraction phi_J above which grains of this dimension and size spread must overlap.

    Measured (bench/bench_stability.py, section ``jamming``): frictionless grains with diameters
    uniform in [1-w, 1+w] d, N = 400, compressed from the deck's dilute insertion for 30 t_i at
    P with kappa = 1e5 (overlaps ~ 1e-5 d); phi_J rises with the spread and is interpolated
    linearly in w. Nearly monodisperse disks (w < 0.05) crystallise (0.885 measured at w = 0), so
    in 2D they are bounded by hexagonal packing instead.
    """
    if dimension == 2:
        return HEXAGONAL_2D if width < 0.05 else _interp(width, JAMMING_2D)
    return _interp(width, JAMMING_3D)


def _interp(x: float, table: dict[float, float]) -> float:
    xs = sorted(table)
    return float(np.interp(x, xs, [table[k] for k in xs]))


HEXAGONAL_2D = math.pi / (2.0 * math.sqrt(3.0))
#: phi_J at a few widths w (measured, see jamming_packing)
JAMMING_2D = {0.05: 0.840, 0.2: 0.840, 0.5: 0.843, 0.82: 0.847}
JAMMING_3D = {0.0: 0.631, 0.2: 0.637, 0.5: 0.650, 0.82: 0.650}


def height_ratio_bound(scene: Scene) -> float:
    """Upper bound of L_y / L_y(shear start): the scene's, or max(3, 1.5 (1 + I)).

    A healthy flow at high I is dilute and tall (measured, 2D, e = 0.5, mu_p = 0.5: L_y grows by
    1.25 at I = 0.5, 1.5 at I = 1, about 3 at I = 2), so a fixed bound of 3 would stop it.
    """
    g = scene.data["guards"]
    if "height_ratio_max" in g:
        return float(g["height_ratio_max"])
    I = scene.inertial_number or 0.0
    return max(3.0, 1.5 * (1.0 + I))


def size_collections(d_min: float, d_max: float) -> list[float]:
    """Upper diameters of the neighbor-multi size collections: factors of 2 from d_min up to d_max."""
    out = []
    c = 2.0 * d_min
    while c < d_max:
        out.append(c)
        c *= 2.0
    out.append(d_max * (1 + 1e-9))
    return out


class DeckError(ShearcellError, ValueError):
    """A scene that validates but cannot be rendered safely (message names the numbers)."""


def _num(value) -> str:
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"deck values must be numbers, got {value!r}")
    if isinstance(value, numbers.Integral):
        return str(int(value))
    value = float(value)
    if not math.isfinite(value):
        raise DeckError(f"non-finite number {value!r} would reach the deck")
    return repr(value)


def _environment(engine: str = "lammps") -> jinja2.Environment:
    env = jinja2.Environment(
        loader=jinja2.FileSystemLoader(str(deck_template_dir(engine))),
        undefined=jinja2.StrictUndefined, trim_blocks=True, lstrip_blocks=True,
        keep_trailing_newline=True, autoescape=False)
    env.filters["num"] = _num
    return env


@dataclass(frozen=True)
class Deck:
    """A rendered deck: its text, its sha256, and the numbers it was rendered from."""

    text: str
    params: dict

    @property
    def sha256(self) -> str:
        return hashlib.sha256(self.text.encode()).hexdigest()

    @property
    def outputs(self) -> list[str]:
        """Data files a complete run holds besides its log (grains.bin joined from the sessions)."""
        out = ["timeseries.txt", "final.restart"]
        if self.params["grains"]:
            out.append(self.params.get("grain_file", "grains.bin"))
        if self.params["contacts"]:
            out.append("contacts.txt")
        if self.params["virial"]:
            out.append("virial.txt")
        if self.params["collisions"]:
            out += ["collisions.grains.txt", "collisions.contacts.txt"]
        if self.params.get("insitu"):
            out.append("insitu.jsonl")
        return out

    @property
    def segment_ends(self) -> list[int]:
        """Steps at which shear segments end (each with a checkpoint); the last is the run's end."""
        p = self.params
        return [min(p["steps_compress"] + k * p["segment_steps"], p["step_end"])
                for k in range(1, p["n_segments"] + 1)]

    def write(self, directory: str | Path, name: str = "in.shear") -> Path:
        directory = Path(directory)
        directory.mkdir(parents=True, exist_ok=True)
        path = directory / name
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(self.text)
        tmp.replace(path)
        return path


def deck_parameters(scene: Scene, allow_unsafe_dt: bool = False) -> dict:
    """Every number and switch of the deck, derived from the scene (natural units): computed once
    per scene and content (check, plan, the walls deck and the rendering share it), handed out as a
    copy that the caller may change."""
    cache = scene.__dict__.setdefault("_deck_parameters", {})
    key = (allow_unsafe_dt, json.dumps(scene.data, sort_keys=True, default=str))   # a changed scene: new numbers
    if key not in cache:
        cache[key] = _deck_parameters(scene, allow_unsafe_dt)
    return copy.deepcopy(cache[key])


def _deck_parameters(scene: Scene, allow_unsafe_dt: bool) -> dict:
    c = scene.contact
    ratio = scene.dt / c.t_c_min
    omega0_dt, gamma_n_dt = c.omega_0_max * scene.dt, c.gamma_n * scene.dt
    if not allow_unsafe_dt:
        problems = step_refusals(scene)
        if problems:
            raise DeckError(problems[0])
        refuse_above_jamming(scene)
    D, N = scene.dimension, scene.N
    obs = scene.observables
    contacts = scene.needs_contacts
    # contact analyses need grain positions and radii at the same steps
    grains = scene.needs_grains or contacts
    every_grains = scene.interval_steps("grains_every")
    every_contacts = scene.interval_steps("contacts_every")
    if contacts:
        every_contacts = max(1, round(every_contacts / every_grains)) * every_grains
    strain = scene.data["strain"]
    steps_prep = scene.steps_for_strain(strain["preparation"])
    steps_transient = scene.steps_for_strain(strain["transient"])
    steps_sample = max(1, scene.steps_for_strain(strain["sampling"]))
    # an adaptive run (target_error) is rendered to its cap; each session stops at step_stop
    adaptive = bool(scene.data.get("target_error"))
    steps_sample_min = steps_sample
    if adaptive:
        steps_sample = max(steps_sample, scene.steps_for_strain(strain["sampling_max"]))
    steps_compress = max(1, int(round(strain["compression"] * scene.t_i / scene.dt)))
    if steps_compress > MAX_RUN_STEPS:
        raise DeckError(
            f"{scene.source}: field 'strain.compression': {strain['compression']:g} t_i is {steps_compress} "
            f"steps of dt = {scene.dt:.6g}, more than LAMMPS runs in one command ({MAX_RUN_STEPS}); "
            "shorten the compression")
    every_ts = scene.interval_steps("timeseries_every")
    steps_shear = steps_prep + steps_transient + steps_sample
    # one run command per MAX_RUN_STEPS (each run's setup recomputes the forces without the
    # ghosts' Lees-Edwards velocity: docs/engine-facts.md), checkpoints written during the run
    segment_steps = MAX_RUN_STEPS
    n_segments = -(-steps_shear // segment_steps)
    every_checkpoint = min(MAX_RUN_STEPS, max(1, scene.steps_for_strain(scene.data["output"]["checkpoint_every"])))
    g = scene.data["guards"]
    # temperature scale: m_mean * (P/rho) * max(1, I^2)   (stress unit P, d = 1)
    I_like = scene.gamma_dot * scene.t_i
    T_scale = scene.mean_grain_mass * scene.pressure * max(1.0, I_like ** 2)
    pdamp = barostat_period(scene)
    size_ratio = scene.d_max / scene.d_min
    e_small, e_large = c.e_range
    params = dict(
        version=__version__, D=D, N=N, protocol=scene.protocol,
        seed=int(scene.data["seed"]), d_min=scene.d_min, d_max=scene.d_max,
        kappa=c.kappa, e=c.e, e_small=e_small, e_large=e_large, mu_p=c.mu_p,
        kt_over_kn=c.kt_over_kn, frictional=c.frictional,
        tangential_damping=c.gamma_t > 0.0,
        # YADE's one normal dashpot constant: gamma_n m_eff of two mean grains
        cn=c.gamma_n * c.m_eff(1.0, 1.0),
        kn=c.k_n, kt=c.k_t, gamma_n=c.gamma_n, gamma_t=c.gamma_t,
        dt=scene.dt, dt_over_tc=ratio, t_c=c.t_c_min, gamma_dot=scene.gamma_dot,
        omega0_dt=omega0_dt, gamma_n_dt=gamma_n_dt,
        dt_limited_by=c.step_limited_by,
        limit_damping=bool(scene.data["contact"]["limit_damping"]),
        energy_guard=scene.protocol == "volume" and c.e == 1.0 and not c.frictional,
        energy_error_max=float(g["energy_error_max"]),
        size_ratio=size_ratio, multi=size_ratio > MULTI_SIZE_RATIO,
        collections=size_collections(scene.d_min, scene.d_max),
        P=scene.pressure, pdamp=pdamp,
        ptemp=T_scale, nu=float(scene.data["loading"].get("nu", 0.0)),
        control=scene.data["loading"].get("control", "barostat"),
        p_gain=float(scene.data["loading"].get("gain", 0.3)) / scene.t_i,
        p_max_rate=P_MAX_RATE_PER_STRAIN * scene.gamma_dot,
        barostat_every=barostat_every(scene, T_scale, pdamp),
        steps_compress=steps_compress, steps_prep=steps_prep, steps_transient=steps_transient,
        steps_sample=steps_sample, steps_shear=steps_shear,
        step_sample0=steps_compress + steps_prep + steps_transient + 1,
        step_end=steps_compress + steps_shear, segment_steps=segment_steps, n_segments=n_segments,
        every_checkpoint=every_checkpoint, adaptive=adaptive, steps_sample_min=steps_sample_min,
        every_ts=every_ts, every_thermo=max(every_ts, 10 * every_ts),
        every_guard=int(g["every"]), every_overlap=10 * int(g["every"]), every_grains=every_grains, every_contacts=every_contacts,
        T_max=float(g["temperature_factor"]) * T_scale, overlap_max=float(g["overlap_max"]),
        height_ratio_max=height_ratio_bound(scene), height_ratio_min=float(g["height_ratio_min"]),
        skin=SKIN, grains=grains, grain_forces=scene.needs_grain_forces, contacts=contacts,
        virial="virial_check" in obs,
        # the deck is the same but for one header line, so its sha256 tells the two runs apart
        insitu=scene.insitu,
    )
    # the project's LAMMPS plugin (fix pyy/barostat), copied into the run folder by the workflow
    params["plugin"] = scene.protocol == "pressure" and params["control"] == "barostat"
    names = (["dx", "dy", "dz", "fnx", "fny", "fnz", "ftx", "fty", "ftz"] if D == 3
             else ["dx", "dy", "fnx", "fny", "ftx", "fty"])
    params.update(collision_windows(scene, params))
    over = interval_refusals(scene, params)
    if over and not allow_unsafe_dt:
        raise DeckError(over[0])
    params["contact_colnames"] = " ".join(f"colname {i + 3} {n}" for i, n in enumerate(names))
    params["contact_columns"] = ["id1", "id2", *names]
    xyz = ("x", "y", "z")[:D]
    params["grain_columns"] = " ".join(
        ["id", "radius", "mass", *xyz, *("v" + a for a in xyz), *(("f" + a for a in xyz) if scene.needs_grain_forces else ())])
    return params


def barostat_period(scene: Scene) -> float:
    """Pdamp: the scene's loading.pdamp t_i, raised to at least PDAMP_MIN_TC mean contact times."""
    return max(float(scene.data["loading"]["pdamp"]) * scene.t_i, PDAMP_MIN_TC * scene.contact.t_c_mean)


def barostat_every(scene: Scene, ptemp: float, pdamp: float) -> int:
    """Steps between two actions of the barostat (``loading.barostat_every``, control 'barostat').

    'auto': the box variable of fix nph's equation (mass W = (N + 1) Ptemp Pdamp^2) oscillates
    with the packing's elastic modulus B at Omega^2 = V B / W, far faster than 2 pi / Pdamp for
    stiff grains; integrated with the outer step N dt it needs Omega N dt < 2. N is the largest
    with Omega N dt <= BAROSTAT_OMEGA_DT for the upper bounds B = kappa P and V = N v_grain / 0.5,
    and with N dt at most BAROSTAT_STEP_FRACTION of the shortest contact time scale the step
    resolves (dt / dt_over_tc: t_c, 2 pi/omega_0 or 2 pi/gamma_n), so that no dilation comes in
    coarser than a tenth of a contact (at e = 1e-6, where gamma_n sets dt, the first bound alone
    gave 15 steps and a P_yy std of 0.36 against 0.27-0.33 at 1 and 4 steps)
    (measured, 2D, kappa = 1e4, N = 1000, I = 0.1: auto gives 4, whose P_yy std is 4.9 % against
    fix nph's 4.5 % and the same equation every step's 4.5 %; 8 and 16 steps give 5.0 and 5.3 %, 32
    steps 8.8 %, and 120 steps are stopped by the height guard: bench/bench_barostat.py).
    """
    if scene.protocol != "pressure" or scene.data["loading"].get("control", "barostat") != "barostat":
        return 1
    given = scene.data["loading"].get("barostat_every", "auto")
    if given != "auto":
        return int(given)
    volume = scene.N * scene.mean_grain_volume / 0.5
    W = (scene.N + 1) * ptemp * pdamp ** 2
    omega = math.sqrt(volume * scene.contact.kappa * scene.pressure / W)
    by_omega = math.floor(BAROSTAT_OMEGA_DT / (omega * scene.dt))
    # and a dilation at most every BAROSTAT_STEP_FRACTION of the time the step resolves (the
    # shortest of t_c, 2 pi/omega_0, 2 pi/gamma_n: dt / dt_over_tc)
    x = float(scene.data["timestep"]["dt_over_tc"])
    by_step = math.floor(BAROSTAT_STEP_FRACTION / x + 1e-9)
    return int(max(1, min(BAROSTAT_EVERY_MAX, by_omega, by_step)))


def collision_windows(scene: Scene, p: dict) -> dict:
    """Steps of the fine-resolution windows of the observable 'collisions' (``cw_*``), or
    ``collisions: False``.

    ``cw_windows`` windows of ``cw_steps`` steps (a multiple of ``cw_every``), one per equal slot
    of ``cw_gap`` steps of the sampling stage, centred in it; grains and contacts are dumped every
    ``cw_every`` steps (the scene's ``collisions.every`` t_c of the smallest pair, at least one
    step) from each window's first step to its last: ``cw_frames`` frames in all.
    """
    if "collisions" not in scene.observables:
        return {"collisions": False}
    cw = scene.data["collisions"]
    t_c = scene.contact.t_c_min
    every = max(1, int(math.floor(float(cw["every"]) * t_c / scene.dt + 1e-9)))
    n_w = int(cw["windows"])
    gap = p["steps_sample"] // n_w
    steps = every * max(1, int(round(float(cw["duration"]) * t_c / scene.dt / every)))
    if steps > gap - every:
        raise DeckError(
            f"{scene.source}: field 'collisions.duration': {n_w} window(s) of {cw['duration']:g} t_c "
            f"({steps} steps) do not fit in the sampling stage ({p['steps_sample']} steps, {gap} per "
            "window); shorten collisions.duration, give fewer collisions.windows or a longer strain.sampling")
    start = p["step_sample0"] + (gap - steps) // 2
    return {"collisions": True, "cw_every": every, "cw_steps": steps, "cw_windows": n_w, "cw_gap": gap,
            "cw_start": start, "cw_never": 2 * p["step_end"] + 1000, "cw_every_tc": every * scene.dt / t_c,
            "cw_frames": n_w * (steps // every + 1),
            "cw_grain_columns": " ".join(["id", "radius", "mass", *("xyz"[:scene.dimension]),
                                          *("v" + a for a in "xyz"[:scene.dimension])])}


#: the deck's integer arguments that are step counts or output intervals, and the scene field each
#: comes from (LAMMPS reads them as 32-bit integers: "Integer ... out of range" after compression)
DECK_INTEGERS = {
    "every_ts": "output.timeseries_every", "every_thermo": "output.timeseries_every",
    "every_grains": "output.grains_every", "every_contacts": "output.contacts_every",
    "every_checkpoint": "output.checkpoint_every", "every_guard": "guards.every",
    "every_overlap": "guards.every", "barostat_every": "loading.pdamp",
    "steps_compress": "strain.compression",
    "cw_every": "collisions.every", "cw_steps": "collisions.duration", "cw_gap": "collisions.windows",
}


def interval_refusals(scene: Scene, params: dict) -> list[str]:
    """Why a step count or output interval of the deck cannot be given to LAMMPS (above 2^31 - 1
    steps), each naming the scene field it comes from; empty if all fit."""
    out = []
    for key, field in DECK_INTEGERS.items():
        v = params.get(key)
        if isinstance(v, int) and not isinstance(v, bool) and v > MAX_RUN_STEPS:
            value = scene.data
            for part in field.split("."):
                value = value.get(part, {}) if isinstance(value, dict) else {}
            given = f" = {value:g}" if isinstance(value, (int, float)) else ""
            out.append(f"{scene.source}: field '{field}'{given} is {v} steps of dt = {scene.dt:.6g} "
                       f"({key} of the deck), more than LAMMPS takes ({MAX_RUN_STEPS}); give a smaller "
                       f"{field.split('.')[-1]}")
    return out


def step_excess(dt_over_tc: float, omega0_dt: float, gamma_n_dt: float) -> list[tuple[str, float, float]]:
    """(name, value, limit) of each of the step's numbers above the deck's limits (the one rule)."""
    return [(name, v, lim) for name, v, lim in
            (("dt/t_c", dt_over_tc, DT_OVER_TC_LIMIT), ("omega_0 dt", omega0_dt, STEP_LIMIT),
             ("gamma_n dt", gamma_n_dt, STEP_LIMIT))
            if v > lim * (1 + 1e-12)]


def step_refusals(scene: Scene) -> list[str]:
    """Why the scene's step cannot be stable (empty if it can); each message names the field."""
    c = scene.contact
    ratio = scene.dt / c.t_c_min
    over = step_excess(ratio, c.omega_0_max * scene.dt, c.gamma_n * scene.dt)
    out = []
    for name, value, _ in over:
        if name == "dt/t_c":
            out.append(
                f"{scene.source}: time step dt = {scene.dt:.6g} is {ratio:.3g} t_c of the smallest pair "
                f"(t_c = {c.t_c_min:.6g}); decks are refused above dt = {DT_OVER_TC_LIMIT} t_c "
                f"(set timestep.dt_over_tc <= {DT_OVER_TC_LIMIT})")
        else:
            out.append(f"{scene.source}: time step dt = {scene.dt:.6g} gives {name} = {value:.3g} for the "
                       f"smallest pair; decks are refused above {STEP_LIMIT:.3g} "
                       f"(set timestep.dt_over_tc <= {DT_OVER_TC_LIMIT})")
    return out


def jamming_refusal(scene: Scene) -> str | None:
    """Why a fixed-volume scene is packed beyond jamming (None if it is not)."""
    if scene.protocol != "volume":
        return None
    nu, phi_J = float(scene.data["loading"]["nu"]), jamming_packing(scene.dimension, scene.width)
    if nu <= phi_J:
        return None
    # mean overlap the grains would need, relative to d: (nu/phi_J)^(1/D) - 1
    strain = (nu / phi_J) ** (1.0 / scene.dimension) - 1.0
    return (f"{scene.source}: field 'loading.nu' = {nu:g} is above the jamming packing phi_J = "
            f"{phi_J:.3f} of {scene.dimension}D grains of width {scene.width:g}: at fixed volume they "
            f"would overlap by about {strain:.2g} d; give loading.nu <= {phi_J:.3f} "
            "(or use protocol 'pressure')")


def refuse_above_jamming(scene: Scene) -> None:
    problem = jamming_refusal(scene)
    if problem:
        raise DeckError(problem)


#: during compression the top wall is braked (``fix viscous``) to this terminal speed, in sqrt(P/rho):
#: a heavy wall falling freely onto the grains overlaps them by ~0.2 d on impact (measured)
V_BRAKE = 2.0
#: fixed volume: time in t_i over which the top wall is moved from its loaded gap to h_nu
T_MOVE = 10.0


def walls_parameters(scene, allow_unsafe_dt: bool = False) -> dict:
    """Every number of a walls deck (either engine): the Lees-Edwards deck's contact law, step and
    stage lengths (:func:`deck_parameters`), plus the walls layout."""
    p = deck_parameters(scene, allow_unsafe_dt)
    pk = walls_packing(scene)
    D = scene.dimension
    n, nb, nt = pk.n_flow, pk.n_bottom, pk.n_top
    n_row = nb // int(scene.data["walls"]["layers"])
    for key in ("steps_compress", "steps_prep", "steps_transient", "steps_sample"):
        if p[key] > MAX_RUN_STEPS:
            raise DeckError(f"{scene.source}: stage {key[6:]} is {p[key]} steps, more than one run command "
                            f"takes ({MAX_RUN_STEPS}); shorten it (walls decks run each stage in one command)")
    load = scene.pressure * pk.area
    V_flow = float(np.sum(np.pi * (pk.diameters[:n] / 2) ** 2) if D == 2
                   else np.sum(4.0 / 3.0 * np.pi * (pk.diameters[:n] / 2) ** 3))
    # fixed volume: after the compression under P the top wall moves at constant speed, in
    # T_MOVE t_i, to the gap h_nu = V_flow / (nu A) between the inner surfaces, and is held there
    steps_load = p["steps_compress"]
    steps_move = int(round(T_MOVE * scene.t_i / scene.dt)) if scene.protocol == "volume" else 0
    p["steps_compress"] = steps_load + steps_move
    p["step_end"] = p["steps_compress"] + p["steps_shear"]
    p.update(
        geometry="walls", engine=scene.engine, inertia=scene.inertia,
        n_flow=n, n_bottom=nb, n_top=nt, n_row=n_row,
        bottom_first=n + 1, bottom_last=n + nb, top_first=n + nb + 1, top_last=n + nb + nt,
        L_x=pk.L_x, area=pk.area, load=load, load_per_grain=-load / nt,
        y_bottom_surface=pk.y_bottom_surface, y_top_surface=pk.y_top_surface,
        cm_offsets=pk.top_cm_offset - pk.bottom_cm_offset,
        V_flow=V_flow, steps_load=steps_load, steps_move=steps_move, t_move=steps_move * scene.dt,
        h_nu=V_flow / (p["nu"] * pk.area) if scene.protocol == "volume" else None,
        step_sample0=p["steps_compress"] + p["steps_prep"] + p["steps_transient"] + 1,
        segment_steps=p["steps_shear"], n_segments=1,
        grain_file="grains.bin" if scene.engine == "lammps" else "grains.txt",
        guard_chunk=LIGGGHTS_GUARD_CHUNK * p["every_guard"],
        brake=(load / nt) / (V_BRAKE * math.sqrt(scene.pressure)),
        pdamp=None, ptemp=None, m_wall=scene.mean_grain_mass,
    )
    xyz = ("x", "y", "z")[:D]
    cols = ["id", "radius", "mass", *xyz, *("v" + a for a in xyz)]
    if scene.needs_grain_forces:
        cols += ["f" + a for a in xyz]
    p["grain_column_list"] = cols
    p["contact_fields"] = " ".join(f"c_pair_gran[{k}]" for k in range(1, 10))
    p["grain_format"] = " ".join(["%d"] + ["%.17g"] * (len(cols) - 1))
    return p


def contact_law_lines(scene: Scene, engine: str | None = None) -> str:
    """The contact-law commands of the scene's decks in ``engine`` (default: the scene's), as the
    production templates include them (``decks/<engine>/contact.lmp.j2``): the conformance decks
    of tests/test_contact_law.py run exactly these lines."""
    params = deck_parameters(scene)
    engine = engine or scene.engine
    name = "contact.py.j2" if engine == "yade" else "contact.lmp.j2"
    return _environment(engine).get_template(name).render(**params)


def render(scene: Scene, allow_unsafe_dt: bool = False, insitu: bool | None = None) -> Deck:
    """Render the LAMMPS deck of a scene.

    ``allow_unsafe_dt`` (only to test the guards) lets an unstable step or a packing beyond
    jamming through. ``insitu`` overrides the scene's ``output.insitu`` (``shearcell run
    --insitu``): the deck says so in its header, and lists ``insitu.jsonl`` among its outputs.
    """
    if scene.engine == "yade":           # refuses what YADE cannot give (yade_refusals)
        return yade_deck(scene)
    if scene.geometry == "walls":       # either engine (shearcell/walls.py)
        params = walls_parameters(scene, allow_unsafe_dt)
        text = _environment(scene.engine).get_template("walls.lmp.j2").render(**params)
        return Deck(text, params)
    params = deck_parameters(scene, allow_unsafe_dt)
    if insitu is not None:
        params["insitu"] = bool(insitu)
    text = _environment().get_template("shear.lmp.j2").render(**params)
    return Deck(text, params)


# ---- YADE (Lees-Edwards, 3D): what its deck can give, and the deck ------------------------------
# What YADE 2023.02a can express exactly: equal grains (polydispersity.width 0: its normal dashpot
# is one constant, not gamma_n m_eff), 3D (no disks), limit_damping true (its normal force is never
# attractive), no tangential dashpot with friction (it caps only the spring, as LIGGGHTS); and in the
# sheared periodic cell elastic grains only (e = 1): its spring-dashpot law gets the Lees-Edwards
# image velocity's sign wrong, its spring-only law (CundallStrack) does not. The pressure control
# is control 'barostat''s equation (fix pyy/barostat), integrated in the deck, and the compression
# the same equation on the mean pressure, isotropic (decks/yade/shear.py.j2; docs/contact-laws.md).
#: observables the YADE deck cannot give (what it writes: the time series, grains.txt, contacts.txt)
YADE_UNSUPPORTED = {
    "collisions": "the YADE deck writes no collision windows",
    "virial_check": "the YADE deck writes no virial time series (its contact stress is checked against "
                    "the contact dump by tests/test_yade.py instead)",
}


class YadeRefusal(ShearcellError, ValueError):
    """A scene whose contact law or geometry YADE cannot give exactly."""


def yade_refusals(scene: Scene) -> list[str]:
    """Why YADE cannot run the scene exactly (each names the field); empty if it can."""
    c = scene.data["contact"]
    src = scene.source
    out = []
    if scene.geometry != "lees-edwards":
        out.append(f"{src}: field 'geometry' = {scene.geometry!r}: the YADE deck is Lees-Edwards only")
    if scene.dimension != 3:
        out.append(f"{src}: field 'dimension' = 2: YADE has spheres only (no disk inertia or disk masses)")
    if scene.width > 0:
        out.append(f"{src}: field 'polydispersity.width' = {scene.width:g}: YADE's normal dashpot is one constant for "
                   "every pair, not gamma_n m_eff (two of the smallest grains rebound with e = 0.44 in YADE against "
                   "0.64 in LAMMPS at e = 0.5: bench/results/contact_laws.json), and its spring-only law's k_n depends "
                   "on the radii, so only equal grains get the scene's law; set polydispersity.width: 0")
    if not c["limit_damping"] and c["e"] < 1:
        out.append(f"{src}: field 'contact.limit_damping' = false: YADE's normal force is never attractive "
                   "(it gives limit_damping: true only)")
    if float(c["mu_p"]) > 0 and float(c["gammat_over_gamman"]) > 0:
        out.append(f"{src}: field 'contact.gammat_over_gamman' = {c['gammat_over_gamman']:g}: YADE caps only the "
                   "tangential spring at mu_p |F_n| and adds the dashpot below the cap (LAMMPS caps the sum); "
                   "set contact.gammat_over_gamman: 0")
    if scene.geometry == "lees-edwards" and c["e"] < 1:
        out.append(f"{src}: field 'contact.e' = {c['e']:g}: YADE 2023.02a's only linear spring-dashpot law "
                   "(Law2_ScGeom_ViscElPhys_Basic) adds the Lees-Edwards image velocity with the wrong sign: a "
                   "contact across the sheared boundary slides at v_1 - v_2 + gamma_dot L_y instead of - gamma_dot "
                   "L_y (measured, tests/test_yade.py); its spring-only law (CundallStrack) is right, so the YADE "
                   "deck takes elastic grains only; set contact.e: 1")
    control = scene.data["loading"].get("control", "barostat")
    if scene.protocol == "pressure" and control != "barostat":
        out.append(f"{src}: field 'loading.control' = {control!r}: the YADE deck integrates control 'barostat''s "
                   "equation (fix pyy/barostat: no barostat chain, every barostat_every steps), not fix nph/sphere's "
                   "(with its chain, every step) nor fix deform/pressure's rate; set loading.control: barostat")
    for name, why in YADE_UNSUPPORTED.items():
        if name in scene.observables:
            out.append(f"{src}: field 'observables' has {name!r}: {why}; remove it (or use engine: lammps)")
    if scene.data["output"].get("insitu"):
        out.append(f"{src}: field 'output.insitu' = true: in-situ reductions run inside LAMMPS only; remove it")
    if scene.data.get("target_error"):
        out.append(f"{src}: field 'target_error': an adaptive run extends from checkpoints, and YADE runs write "
                   "none; give strain.sampling instead")
    if scene.protocol != "pressure":
        out.append(f"{src}: field 'loading.protocol' = {scene.protocol!r}: the YADE deck holds P_yy (protocol "
                   "'pressure') only")
    return out


class YadeDeck(Deck):
    """The YADE deck of a scene (``shearcell run`` of an ``engine: yade`` scene): run as
    ``yade -n -x in.shear.py LOG``; writes no restart file (a run stopped before its end starts
    again from the beginning, as LIGGGHTS's)."""

    @property
    def outputs(self) -> list[str]:
        out = ["timeseries.txt"]
        if self.params["grains"]:
            out.append("grains.txt")
        if self.params["contacts"]:
            out += ["contacts.txt", "stress.txt"]
        return out

    @property
    def segment_ends(self) -> list[int]:
        return [self.params["step_end"]]


def yade_deck(scene: Scene, force: bool = False) -> YadeDeck:
    """The YADE deck of a scene (refused with :class:`YadeRefusal` if YADE cannot give it, unless
    ``force``: only to measure what a refused law gives, bench/bench_yade.py)."""
    problems = yade_refusals(scene)
    if problems and not force:
        raise YadeRefusal("; ".join(problems))
    p = deck_parameters(scene)
    p.update(grain_file="grains.txt", plugin=False)      # not LAMMPS's plugin: the equation is in the deck
    return YadeDeck(_environment("yade").get_template("shear.py.j2").render(**p), p)


def render_yade(scene: Scene, force: bool = False) -> str:
    """The text of :func:`yade_deck`."""
    return yade_deck(scene, force).text
