"""Output volume of a scene's run, predicted before anything runs (``shearcell check``, ``shearcell
plan``, the batch jobs' disk request), and the limit past which a scene is refused.

Every file is frames x rows x bytes a row (+ a header a frame):

- grain dump: a frame every ``output.grains_every`` of the sampling stage, N rows (walls: the wall
  grains too); LAMMPS binary (8 bytes a value) or, with LIGGGHTS, text;
- contact dump (text): a frame every ``output.contacts_every``, PAIRS_PER_GRAIN[D] N rows: half
  the isostatic coordination (Z = 4 in 2D, 6 in 3D), which sheared flows reach only near jamming
  (the short runs of bench/results/output_volume.json have a third to a half of it);
- time series (text): a line every ``output.timeseries_every`` of the whole run (walls) or of the
  shear stages (Lees-Edwards);
- collision windows: :func:`collision_window_cost`.

Bytes a row are measured on this project's runs by bench/bench_output_volume.py
(bench/results/output_volume.json, which also holds the prediction of each run against the sizes
it wrote): a %.17g float takes at most TEXT_FLOAT_BYTES with its separator, an integer id the
digits of its largest value and a separator, a binary value 8 bytes.
"""
from __future__ import annotations

import math

from .analysis import measured
from .scene import Scene

#: contact pairs per grain: half the isostatic coordination number (4 in 2D, 6 in 3D)
PAIRS_PER_GRAIN = {2: 2.0, 3: 3.0}
_RUNS = measured.load("output_volume")["runs"]
#: a %.17g float with its separator, at most (as measured)
TEXT_FLOAT_BYTES = max(r["text_bytes_per_float_max"] for r in _RUNS)
#: bytes of a frame's header, the largest measured rounded up to 64 (binary dump custom of LAMMPS
#: with units and column names; text)
BINARY_HEADER_BYTES = 64 * math.ceil(max(r["binary_header_bytes_per_frame"] for r in _RUNS) / 64)
TEXT_HEADER_BYTES = 64 * math.ceil(max(r["text_header_bytes_per_frame"] for r in _RUNS) / 64)
#: a time-series line (16 numbers, %.17g and %g mixed), the largest mean measured
TIMESERIES_ROW_BYTES = max(r["timeseries_bytes_per_row"] for r in _RUNS)
#: a scene predicted to write more than this is refused unless ``output.max_gb`` (or ``shearcell
#: check --max-output-gb``) raises it
MAX_OUTPUT_GB = 50.0


#: the collision windows' cost per grain and window frame, measured by bench/bench_collisions.py
#: and read from bench/results/collisions.json (2D N = 1000: engine CPU against the same run
#: without windows, analysis CPU, bytes of text)
_CW = measured.load("collisions")
CW_ENGINE_US = 1e6 * _CW["extra_cpu_seconds_per_frame_and_grain"]
CW_ANALYSIS_US = 1e6 * _CW["analysis_cpu_seconds_per_frame_and_grain"]
CW_BYTES_PER_GRAIN = _CW["bytes_per_frame"] / _CW["scene"]["N"]


def collision_window_cost(scene: Scene, params: dict) -> dict:
    """Engine CPU seconds, analysis CPU seconds, bytes and frames of a scene's collision windows
    (all 0 without the observable), from the deck's own window frame count ``cw_frames``."""
    frames = int(params.get("cw_frames", 0)) if params.get("collisions") else 0
    grain_frames = scene.N * frames
    return {"frames": frames, "cpu_seconds": grain_frames * CW_ENGINE_US * 1e-6,
            "analysis_cpu_seconds": grain_frames * CW_ANALYSIS_US * 1e-6,
            "bytes": grain_frames * CW_BYTES_PER_GRAIN}


def _frames(first: int, last: int, every: int) -> int:
    """Steps that are multiples of ``every`` in [first, last] (LAMMPS writes a dump at those)."""
    every = max(1, every)
    return max(0, last // every - (first - 1) // every)


def output_volume(scene: Scene) -> dict:
    """{file: {"frames", "rows_per_frame", "bytes_per_row", "bytes", "format"}, ..., "total_bytes"}:
    the predicted size of every data file of the scene's run, from the deck's own numbers (no run)."""
    from .deck import deck_parameters, walls_parameters
    walls = scene.geometry == "walls"
    p = walls_parameters(scene, True) if walls else deck_parameters(scene, allow_unsafe_dt=True)
    D = scene.dimension
    n_grains = (p["n_flow"] + p["n_bottom"] + p["n_top"]) if walls else scene.N
    id_bytes = len(str(n_grains)) + 1
    out: dict = {}
    if p["grains"]:
        columns = (p["grain_column_list"] if walls else p["grain_columns"].split())
        binary = p.get("grain_file", "grains.bin").endswith(".bin")
        per_row = 8 * len(columns) if binary else id_bytes + TEXT_FLOAT_BYTES * (len(columns) - 1)
        frames = _frames(p["step_sample0"], p["step_end"], p["every_grains"])
        out["grains"] = {"file": p.get("grain_file", "grains.bin"), "format": "binary" if binary else "text",
                         "frames": frames, "rows_per_frame": n_grains, "bytes_per_row": per_row,
                         "bytes": frames * (n_grains * per_row + (BINARY_HEADER_BYTES if binary else TEXT_HEADER_BYTES))}
    if p["contacts"]:
        values = 3 * D if not walls else 9          # branch vector, normal and tangential force
        per_row = 2 * id_bytes + TEXT_FLOAT_BYTES * values
        frames = _frames(p["step_sample0"], p["step_end"], p["every_contacts"])
        rows = math.ceil(PAIRS_PER_GRAIN[D] * n_grains)
        out["contacts"] = {"file": "contacts.txt", "format": "text", "frames": frames, "rows_per_frame": rows,
                           "bytes_per_row": per_row, "bytes": frames * (rows * per_row + TEXT_HEADER_BYTES)}
    rows = _frames(0 if walls else p["steps_compress"], p["step_end"], p["every_ts"])
    out["timeseries"] = {"file": "timeseries.txt", "format": "text", "frames": rows, "rows_per_frame": 1,
                         "bytes_per_row": TIMESERIES_ROW_BYTES, "bytes": rows * TIMESERIES_ROW_BYTES}
    cw = collision_window_cost(scene, p)
    if cw["frames"]:
        out["collisions"] = {"file": "collisions.*.txt", "format": "text", "frames": cw["frames"],
                             "rows_per_frame": scene.N, "bytes_per_row": cw["bytes"] / max(1, cw["frames"] * scene.N),
                             "bytes": cw["bytes"]}
    out["total_bytes"] = sum(v["bytes"] for v in out.values())
    return out


def output_limit_gb(scene: Scene, override: float | None = None) -> float:
    """The scene's limit: ``override`` (the command line's), else ``output.max_gb``, else MAX_OUTPUT_GB."""
    if override is not None:
        return float(override)
    return float(scene.data["output"].get("max_gb", MAX_OUTPUT_GB))


def volume_refusal(scene: Scene, volume: dict, limit_gb: float, name: str) -> str | None:
    """The refusal of a scene predicted to write more than ``limit_gb`` GB, naming what writes most."""
    total = volume["total_bytes"]
    if total <= limit_gb * 1e9:
        return None
    parts = sorted(((v["bytes"], k) for k, v in volume.items() if k != "total_bytes"), reverse=True)
    big = ", ".join(f"{k} {b / 1e9:.3g} GB ({volume[k]['frames']} frames of {volume[k]['rows_per_frame']} rows)"
                    for b, k in parts if b > 0.01 * total)
    field = {"grains": "output.grains_every", "contacts": "output.contacts_every",
             "timeseries": "output.timeseries_every", "collisions": "collisions"}[parts[0][1]]
    return (f"{name}: the run would write about {total / 1e9:.3g} GB ({big}), more than the limit of "
            f"{limit_gb:g} GB: raise '{field}' (fewer frames) or shorten 'strain.sampling', or raise the "
            "limit with 'output.max_gb' in the scene (or shearcell check --max-output-gb)")
