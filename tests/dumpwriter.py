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


def text_copies(folder, type_column: bool = False) -> None:
    """Rewrite a run's grains.bin and contacts.txt as the text dumps g.txt and c.txt (every column,
    full precision); ``type_column``: the grain dump gains a 'type' column the analysis does not read."""
    from shearcell.analysis.readers import DumpReader
    for src, dst, kind in (("grains.bin", "g.txt", "atoms"), ("contacts.txt", "c.txt", "entries")):
        text = []
        for f in DumpReader(folder / src, kind):
            b = f.box
            cols = dict(f.columns)
            if kind == "atoms" and type_column:
                cols = {"id": cols.pop("id"), "type": np.ones(len(f)), **cols}
            text.append(frame_text(f.step, cols, (b.xlo, b.xlo + b.lx, b.ylo, b.ylo + b.ly, b.zlo, b.zlo + b.lz),
                                   b.xy, kind))
        (folder / dst).write_text("".join(text))
