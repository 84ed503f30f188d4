"""Bytes per row of a run's output files, measured on real runs: the constants of
shearcell/volume.py (the output-volume prediction of 'shearcell check' and 'shearcell plan').

    python bench/bench_output_volume.py          # writes bench/results/output_volume.json

For a 2D and a 3D run (small, short): the grain dump (LAMMPS binary: 8 bytes a value, plus a
header per frame), the contact dump (text, %.17g floats, integer ids), the time series (one text
line per row), and the contact pairs per grain (against the bound the prediction takes: half the
kissing number, 3 in 2D, 6 in 3D). Then the prediction for each run's own scene against the
file sizes it wrote.
"""
from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, record  # noqa: E402
from conftest import scene_dict  # noqa: E402

from shearcell.analysis.readers import DumpReader  # noqa: E402
from shearcell.deck import deck_parameters, render  # noqa: E402
from shearcell.run import run_deck  # noqa: E402
from shearcell.scene import Scene  # noqa: E402


def text_frames(path: Path):
    """(header bytes, body rows, body bytes, values per row) of each frame of a text dump."""
    out = []
    with open(path, "rb") as fh:
        lines = fh.read().split(b"\n")[:-1]
    i = 0
    while i < len(lines):
        header = sum(len(x) + 1 for x in lines[i:i + 9])
        n = int(lines[i + 3])
        body = lines[i + 9:i + 9 + n]
        out.append((header, n, sum(len(x) + 1 for x in body), len(lines[i + 8].split()) - 2))
        i += 9 + n
    return out


def measure(D: int, N: int, folder: Path) -> dict:
    s = Scene.from_dict(scene_dict(
        dimension=D, N=N, strain={"compression": 8, "preparation": 0.1, "transient": 0.0, "sampling": 0.3},
        output={"timeseries_every": 0.01, "grains_every": 0.02, "contacts_every": 0.02},
        observables=["rheology", "decomposition", "accelerations"]))
    run_deck(render(s), s, folder)
    p = deck_parameters(s)
    frames = list(DumpReader(folder / "grains.bin"))
    ncols = len(p["grain_columns"].split())
    gbytes = (folder / "grains.bin").stat().st_size
    header_bin = (gbytes - len(frames) * N * ncols * 8) / len(frames)
    tf = text_frames(folder / "contacts.txt")
    rows = sum(f[1] for f in tf)
    values = tf[0][3]
    body = sum(f[2] for f in tf)
    floats = [len(t) + 1 for x in (folder / "contacts.txt").read_bytes().split(b"\n")
              if x and not x.startswith(b"ITEM") and len(x.split()) == values for t in x.split()[2:]]
    ts = (folder / "timeseries.txt").read_bytes().split(b"\n")[:-1]
    ts_rows = [x for x in ts if not x.startswith(b"#")]
    return {
        "D": D, "N": N, "scene": s.data,
        "grain_frames": len(frames), "grain_columns": ncols, "grains_bin_bytes": gbytes,
        "binary_header_bytes_per_frame": header_bin,
        "contact_frames": len(tf), "contact_rows": rows, "contact_values_per_row": values,
        "contacts_txt_bytes": (folder / "contacts.txt").stat().st_size,
        "text_header_bytes_per_frame": float(np.mean([f[0] for f in tf])),
        "text_bytes_per_contact_row": body / rows,
        "text_bytes_per_float": float(np.mean(floats)), "text_bytes_per_float_max": max(floats),
        "pairs_per_grain_mean": rows / len(tf) / N, "pairs_per_grain_max": max(f[1] for f in tf) / N,
        "timeseries_rows": len(ts_rows), "timeseries_bytes": (folder / "timeseries.txt").stat().st_size,
        "timeseries_bytes_per_row": sum(len(x) + 1 for x in ts_rows) / len(ts_rows),
    }


def main() -> None:
    runs = [measure(2, 300, OUT / "output_volume" / "2d"), measure(3, 400, OUT / "output_volume" / "3d")]
    from shearcell.volume import output_volume
    for r in runs:
        v = output_volume(Scene.from_dict(r["scene"]))
        r["predicted"] = {k: v[k]["bytes"] for k in ("grains", "contacts", "timeseries")}
        r["actual"] = {"grains": r["grains_bin_bytes"], "contacts": r["contacts_txt_bytes"],
                       "timeseries": r["timeseries_bytes"]}
        r["predicted_over_actual"] = {k: r["predicted"][k] / r["actual"][k] for k in r["actual"]}
        del r["scene"]
    record("output_volume", {"runs": runs})


if __name__ == "__main__":
    main()
