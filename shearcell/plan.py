"""Plans: predicted steps and CPU seconds of every run of a config, before anything runs.

Steps come from the rendered deck's own numbers (compression, preparation, transient,
sampling). CPU seconds = N x (compression steps x c_comp + shear steps x c_shear), with costs
per atom-step in microseconds calibrated on this project's machines (2 cores, December 2026,
single runs; bench/bench_plan.py checks the model against other real runs):

    c_shear = a_D * (N/1000)**x_D * (1 + b * r) * (f_P, or at fixed volume min(1, e^((nu-0.79)/0.1)))
    r = gamma_dot L_y dt / (skin/2)

r is the rate of neighbour-list rebuilds forced by the streaming motion (the top grains move by
gamma_dot L_y dt a step; a rebuild comes every skin/2 of travel), L_y estimated from N at a
packing fraction of 0.8 (2D) or 0.6 (3D) under pressure, or nu. a_2D = 0.034, a_3D = 0.089,
x_2D = 0.2, x_3D = 0, b = 50 rebuild-equivalents, f_P = 1.45 for the barostat and its outputs;
looser fixed-volume packings have fewer contacts and cost less. Compression costs
c_comp = 0.085 (2D) / 0.127 (3D) under pressure, 0.044 / 0.07 at fixed volume. ``--np``
divides wall time by ranks x 0.9 (ENGINES.md: 1.8x on 2 free cores).

The collision windows (observable 'collisions') add a separate term,
:func:`collision_window_cost`: engine CPU, analysis CPU and text written, per grain and window
frame, measured by bench/bench_collisions.py.
"""
from __future__ import annotations

import math
from dataclasses import dataclass

from .deck import SKIN, deck_parameters
from .scene import Scene

A_SHEAR = {2: 0.034, 3: 0.0894}
N_EXPONENT = {2: 0.2, 3: 0.0}
REBUILD_COST = 50.0
NU_SCALE = 0.1   # fixed volume below nu = 0.79: fewer contacts, cost x exp((nu - 0.79)/0.1)
FACTOR_BAROSTAT = 1.45
C_COMPRESS = {(2, "pressure"): 0.085, (3, "pressure"): 0.127, (2, "volume"): 0.044, (3, "volume"): 0.07}
PHI_GUESS = {2: 0.8, 3: 0.6}
PARALLEL_EFFICIENCY = 0.9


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


#: the collision windows' cost per grain and window frame, measured by bench/bench_collisions.py
#: (bench/results/collisions.json, 2D N = 1000, 304 frames: 1.75 us engine CPU against the same
#: run without windows, 4.0 us analysis CPU, 127.7 kB per 1000 grains of text)
CW_ENGINE_US, CW_ANALYSIS_US, CW_BYTES_PER_GRAIN = 1.75, 4.0, 127.7


def collision_window_cost(scene: Scene, params: dict) -> dict:
    """Engine CPU seconds, analysis CPU seconds, bytes and frames of a scene's collision windows
    (all 0 without the observable), from the deck's own window frame count ``cw_frames``."""
    frames = int(params.get("cw_frames", 0)) if params.get("collisions") else 0
    grain_frames = scene.N * frames
    return {"frames": frames, "cpu_seconds": grain_frames * CW_ENGINE_US * 1e-6,
            "analysis_cpu_seconds": grain_frames * CW_ANALYSIS_US * 1e-6,
            "bytes": grain_frames * CW_BYTES_PER_GRAIN}


def shear_cost(scene: Scene) -> float:
    """Cost of one sheared atom-step, microseconds."""
    D = scene.dimension
    phi = PHI_GUESS[D] if scene.protocol == "pressure" else float(scene.data["loading"]["nu"])
    L_y = (scene.N * scene.mean_grain_volume / phi) ** (1.0 / D)
    r = scene.gamma_dot * L_y * scene.dt / (SKIN / 2)
    c = A_SHEAR[D] * (scene.N / 1000.0) ** N_EXPONENT[D] * (1 + REBUILD_COST * r)
    if scene.protocol == "pressure":
        return c * FACTOR_BAROSTAT
    return c * min(1.0, math.exp((phi - 0.79) / NU_SCALE))


def plan_scene(scene: Scene, ranks: int = 1) -> Plan:
    p = deck_parameters(scene)
    c_comp = C_COMPRESS[(scene.dimension, scene.protocol)]
    c_shear = shear_cost(scene)
    steps = p["steps_compress"] + p["steps_shear"]
    cpu = scene.N * (p["steps_compress"] * c_comp + p["steps_shear"] * c_shear) * 1e-6
    cw = collision_window_cost(scene, p)
    cpu += cw["cpu_seconds"]
    speedup = 1.0 if ranks == 1 else ranks * PARALLEL_EFFICIENCY
    return Plan(scene.name, scene.N, steps, cpu / (steps * scene.N) * 1e6, cpu, cpu / speedup, ranks,
                collision_windows=cw)


def plan_config(runs: dict[str, Scene], ranks: int = 1) -> list[Plan]:
    return [plan_scene(s, ranks) for s in runs.values()]


#: a job's runtime = SAFETY x predicted wall time + SLACK minutes (the model is within +-30 %
#: on this project's machines: bench/bench_plan.py), at most the config's max_runtime
RUNTIME_SAFETY = 2.0
RUNTIME_SLACK_MINUTES = 10
#: memory: LAMMPS ~2 kB per granular grain (atoms, neighbour lists, contact history) + a base
#: per rank; the analysis ~3 kB per grain of one frame (frames stream) + correlations + a base
MEM_BASE_MB, MEM_PER_RANK_MB, MEM_PER_GRAIN_KB = 300, 150, 2.0
ANALYSIS_BASE_MB, ANALYSIS_PER_GRAIN_KB = 500, 3.0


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
    mem = MEM_BASE_MB + MEM_PER_RANK_MB * ranks + scene.N * MEM_PER_GRAIN_KB / 1024.0
    return {
        "simulate": {"runtime": runtime, "mem_mb": math.ceil(mem), "tasks": ranks,
                     "attempts": attempts, "predicted_wall_seconds": plan.wall_seconds},
        "analyse": {"runtime": max(10, math.ceil(runtime / 10)), "tasks": 1,
                    "mem_mb": math.ceil(ANALYSIS_BASE_MB + scene.N * ANALYSIS_PER_GRAIN_KB / 1024.0)},
    }
