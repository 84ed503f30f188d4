"""Plans: predicted steps and CPU seconds of every run of a config, before anything runs.

Steps come from the rendered deck's own numbers (compression, preparation, transient,
sampling). CPU seconds = N x (compression steps x c_comp + shear steps x c_shear), with costs
per atom-step in microseconds fitted section by section (LAMMPS's timing breakdown) on this
project's machines (2 shared cores, December 2026) by bench/bench_plan.py, which also checks
them on runs it did not fit (target +-30 %):

    c_shear = (N/1000)**x_D * (C_FLOOR + C_CONTROL + pair + neigh)
    pair    = C_PAIR_NB phi/phi_ref + C_PAIR_CONTACTS min(4, exp((phi - phi_ref)/w))
    neigh   = B r (C_NEIGH0 + C_NEIGH1 phi/phi_ref),   r = gamma_dot L_y dt / (skin/2)

C_FLOOR is what every grain costs whatever its contacts (integration, communication, guards:
Modify + Comm + Other), so that no scene, however dilute, is priced below it; C_CONTROL is the
P_yy controller's addition (barostat, nph or rate, 0 at fixed volume). The pair work has a part that
grows with the neighbours per grain (phi) and one that comes with lasting contacts, which appear
steeply near jamming (phi_ref = 0.8 in 2D, 0.58 in 3D: where pressure-controlled flows sit;
w = 0.1 / 0.03); phi is nu at fixed volume, phi_ref under pressure. A neighbour-list build costs
C_NEIGH0 + C_NEIGH1 phi/phi_ref per grain, and B r builds come a step: r is the streaming
motion's rate (the top grains move by gamma_dot L_y dt a step; a rebuild comes every skin/2 of
travel), B = 2 its measured ratio to the builds. Compression: a constant per dimension and
protocol. ``--np`` divides wall time by ranks x 0.9 (docs/engine-facts.md: 1.8x on 2 free cores).

The collision windows (observable 'collisions') add a separate term,
:func:`collision_window_cost`: engine CPU, analysis CPU and text written, per grain and window
frame, measured by bench/bench_collisions.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .analysis import measured
from .deck import SKIN, deck_parameters
from .scene import Scene
from .volume import collision_window_cost, output_volume

# fitted by bench/bench_plan.py: read from bench/results/plan.json ("fitted", the every-N barostat
# as control 'barostat'); 3D 'nph' is not in that fit: it is the previous fit's (fix nph was then
# the barostat), and 3D 'rate' is 2D 'rate' scaled by the 3D/2D ratio of 'nph'
_FIT = {int(D): f for D, f in measured.load("plan")["fitted"].items()}
C_FLOOR = {D: f["C_FLOOR"] for D, f in _FIT.items()}
C_CONTROL = {(D, c): v for D, f in _FIT.items() for c, v in f["C_CONTROL"].items()}
C_CONTROL.setdefault((3, "nph"), 0.0412)
C_CONTROL.setdefault((3, "rate"), C_CONTROL[(2, "rate")] * C_CONTROL[(3, "nph")] / C_CONTROL[(2, "nph")])
C_PAIR_NB = {D: f["C_PAIR_NB"] for D, f in _FIT.items()}
C_PAIR_CONTACTS = {D: f["C_PAIR_CONTACTS"] for D, f in _FIT.items()}
C_NEIGH0 = {D: f["C_NEIGH0"] for D, f in _FIT.items()}
C_NEIGH1 = {D: f["C_NEIGH1"] for D, f in _FIT.items()}
BUILDS_PER_R = {D: f["BUILDS_PER_R"] for D, f in _FIT.items()}
PHI_REF = {2: 0.8, 3: 0.58}
CONTACT_WIDTH = {2: 0.1, 3: 0.03}
N_EXPONENT = {2: 0.05, 3: 0.09}   # from bench/bench_scale.py (N = 10^3 to 10^5)
C_COMPRESS = {(D, p): f[f"C_COMPRESS_{p.upper()}"] for D, f in _FIT.items() for p in ("pressure", "volume")}
PARALLEL_EFFICIENCY = 0.9
#: engine yade: its CPU per atom-step over LAMMPS's on the same scene, the largest that
#: bench/bench_yade.py measured (every bench/results/yade_*.json; most of it the barostat's Python pass)
YADE_COST_FACTOR = max(measured.load(p.stem).get("cost_ratio_yade_over_lammps", 0.0)
                       for p in measured.path("plan").parent.glob("yade_*.json"))


@dataclass
class Plan:
    name: str
    N: int
    steps: int
    us_per_atom_step: float
    cpu_seconds: float
    wall_seconds: float
    ranks: int
    #: the collision windows' share (:func:`collision_window_cost`); cpu_seconds includes the engine's
    collision_windows: dict | None = None
    #: predicted bytes of the run's data files (:func:`shearcell.volume.output_volume`)
    output_bytes: float = 0.0


def packing_fraction(scene: Scene) -> float:
    """nu at fixed volume, PHI_REF under pressure."""
    return PHI_REF[scene.dimension] if scene.protocol == "pressure" else float(scene.data["loading"]["nu"])


def box_height(scene: Scene) -> float:
    """L_y estimated from N at ``packing_fraction``."""
    return (scene.N * scene.mean_grain_volume / packing_fraction(scene)) ** (1.0 / scene.dimension)


def streaming_rate(scene: Scene) -> float:
    """r = gamma_dot L_y dt / (skin/2): the top grains' travel a step in half-skins."""
    return scene.gamma_dot * box_height(scene) * scene.dt / (SKIN / 2)


def terms(scene: Scene) -> tuple[float, float, float]:
    """(phi/phi_ref, min(4, exp((phi - phi_ref)/w)), phi/phi_ref): the pair and build factors."""
    D = scene.dimension
    phi = packing_fraction(scene)
    return phi / PHI_REF[D], min(4.0, math.exp((phi - PHI_REF[D]) / CONTACT_WIDTH[D])), phi / PHI_REF[D]


def _factor(calibration: dict | None, scene: Scene, stage: str) -> float:
    """A calibration's measured / model factor: of the scene's dimension and protocol, else of its
    dimension (1 without a calibration, or for a dimension it did not run)."""
    if not calibration:
        return 1.0
    f = calibration["factors"]
    own = f.get(f"{scene.dimension}-{scene.protocol}") or f.get(str(scene.dimension)) or {}
    return float(own.get(stage, 1.0))


def shear_cost(scene: Scene, calibration: dict | None = None) -> float:
    """Cost of one sheared atom-step, microseconds (times this machine's measured factor when a
    calibration is given: shearcell/calibrate.py)."""
    D = scene.dimension
    control = C_CONTROL[(D, scene.data["loading"].get("control", "barostat"))] if scene.protocol == "pressure" else 0.0
    pair_nb, pair_c, neigh = terms(scene)
    c = C_FLOOR[D] + control + C_PAIR_NB[D] * pair_nb + C_PAIR_CONTACTS[D] * pair_c \
        + BUILDS_PER_R[D] * streaming_rate(scene) * (C_NEIGH0[D] + C_NEIGH1[D] * neigh)
    return (scene.N / 1000.0) ** N_EXPONENT[D] * c * _factor(calibration, scene, "shear") * _engine(scene)


def _engine(scene: Scene) -> float:
    """The engine's cost over LAMMPS's (YADE_COST_FACTOR for engine yade, else 1)."""
    return YADE_COST_FACTOR if scene.engine == "yade" else 1.0


def compress_cost(scene: Scene, calibration: dict | None = None) -> float:
    """Cost of one atom-step of the compression stage, microseconds (see :func:`shear_cost`)."""
    return C_COMPRESS[(scene.dimension, scene.protocol)] * _factor(calibration, scene, "compression") * _engine(scene)


def plan_scene(scene: Scene, ranks: int = 1, calibration: dict | None = None) -> Plan:
    """Predicted steps and CPU seconds; with ``calibration`` (shearcell/calibrate.py) the costs are
    this machine's measured ones and its engine start-up CPU is added. An adaptive scene
    (target_error) is priced at its cap, strain.sampling_max: the most it can cost."""
    p = deck_parameters(scene)
    c_comp = compress_cost(scene, calibration)
    c_shear = shear_cost(scene, calibration)
    steps = p["steps_compress"] + p["steps_shear"]
    cpu = scene.N * (p["steps_compress"] * c_comp + p["steps_shear"] * c_shear) * 1e-6
    if calibration:
        cpu += float(calibration.get("startup_cpu_seconds", 0.0))
    cw = collision_window_cost(scene, p)
    cpu += cw["cpu_seconds"]
    speedup = 1.0 if ranks == 1 else ranks * PARALLEL_EFFICIENCY
    return Plan(scene.name, scene.N, steps, cpu / (steps * scene.N) * 1e6, cpu, cpu / speedup, ranks,
                collision_windows=cw, output_bytes=output_volume(scene)["total_bytes"])


def plan_config(runs: dict[str, Scene], ranks: int = 1, calibration: dict | None = None) -> list[Plan]:
    return [plan_scene(s, ranks, calibration) for s in runs.values()]


#: a job's runtime = SAFETY x predicted wall time + SLACK minutes (the model is within +-30 %
#: on this project's machines: bench/bench_plan.py), at most the config's max_runtime
RUNTIME_SAFETY = 2.0
RUNTIME_SLACK_MINUTES = 10
#: the one memory model of a run. The engine, per rank: ENGINE_BASE_MB + N/ranks x
#: ENGINE_PER_GRAIN_KB, fitted to LAMMPS's own "Per MPI rank memory allocation" of the shear stage
#: at N = 1000 and 30 000 (with dumps); :func:`engine_memory_mb`.
ENGINE_BASE_MB = {2: 11.7, 3: 11.9}
ENGINE_PER_GRAIN_KB = {2: 0.23, 3: 0.47}
#: a batch job asks for its processes (Python and shearcell: MEM_BASE_MB; each MPI rank's process
#: beyond LAMMPS's own allocation: MEM_PER_RANK_MB) plus MEM_SAFETY times the engine's
#: allocation (what LAMMPS does not count: dump buffers, reallocation peaks)
MEM_BASE_MB, MEM_PER_RANK_MB, MEM_SAFETY = 300, 150, 4.0
#: the analysis: ~3 kB per grain of one frame (frames stream) + correlations + a base
ANALYSIS_BASE_MB, ANALYSIS_PER_GRAIN_KB = 500, 3.0
#: disk beyond the predicted data files: log, restart files, deck, plugin
DISK_SLACK_MB = 100


def engine_memory_mb(scene: Scene, ranks: int = 1) -> float:
    """The engine's predicted allocation per rank, MB (LAMMPS's own count)."""
    D = scene.dimension
    return ENGINE_BASE_MB[D] + scene.N / ranks * ENGINE_PER_GRAIN_KB[D] / 1024.0


def job_resources(scene: Scene, ranks: int = 1, max_runtime_minutes: int = 1440) -> dict:
    """Batch resources of a run's two jobs: ``simulate`` and ``analyse``.

    A run longer than ``max_runtime_minutes`` is split across jobs by its checkpoints: each job
    stops itself before its limit (``shearcell run`` reads the time left from SLURM) and the
    next attempt resumes, so ``attempts`` jobs are allowed.
    """
    plan = plan_scene(scene, ranks)
    need = math.ceil(RUNTIME_SAFETY * plan.wall_seconds / 60.0) + RUNTIME_SLACK_MINUTES
    runtime = min(need, max_runtime_minutes)
    attempts = math.ceil(need / max_runtime_minutes) + 1
    mem = MEM_BASE_MB + ranks * (MEM_PER_RANK_MB + MEM_SAFETY * engine_memory_mb(scene, ranks))
    return {
        "simulate": {"runtime": runtime, "mem_mb": math.ceil(mem), "tasks": ranks,
                     "attempts": attempts, "predicted_wall_seconds": plan.wall_seconds,
                     # the run's data files (predicted) and DISK_SLACK_MB for the rest
                     "disk_mb": math.ceil(plan.output_bytes / 1e6) + DISK_SLACK_MB},
        "analyse": {"runtime": max(10, math.ceil(runtime / 10)), "tasks": 1,
                    "mem_mb": math.ceil(ANALYSIS_BASE_MB + scene.N * ANALYSIS_PER_GRAIN_KB / 1024.0)},
    }
