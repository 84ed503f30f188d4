"""Write LAMMPS-format text dumps from arrays (for hand-built configurations in tests)."""
from __future__ import annotations

import numpy as np


def frame_text(step: int, columns: dict[str, np.ndarray], box=(0, 10, 0, 10, -0.5, 0.5), xy=0.0,
               kind: str = "atoms") -> str:
    """One frame of ``dump custom`` (kind 'atoms') or ``dump local`` (kind 'entries')."""
    xlo, xhi, ylo, yhi, zlo, zhi = (float(b) for b in box)
    xy = float(xy)
    names = list(columns)
    n = len(columns[names[0]])
    count = "NUMBER OF ATOMS" if kind == "atoms" else "NUMBER OF ENTRIES"
    body = "ATOMS" if kind == "atoms" else "ENTRIES"
    lo_b, hi_b = xlo + min(0.0, xy), xhi + max(0.0, xy)
    lines = [f"ITEM: TIMESTEP\n{step}\n", f"ITEM: {count}\n{n}\n",
             "ITEM: BOX BOUNDS xy xz yz pp pp pp\n",
             f"{lo_b!r} {hi_b!r} {xy!r}\n{ylo!r} {yhi!r} 0.0\n{zlo!r} {zhi!r} 0.0\n",
             f"ITEM: {body} {' '.join(names)}\n"]
    data = np.column_stack([np.asarray(columns[k], dtype=float) for k in names])
    ints = {"id", "type", "id1", "id2"}
    for row in data:
        lines.append(" ".join(str(int(v)) if k in ints else repr(float(v)) for k, v in zip(names, row)) + "\n")
    return "".join(lines)
