"""Write the measured numbers of docs/api.md from the results files (never typed by hand).

    python scripts/api_doc_numbers.py          # rewrite the block between the markers
    python scripts/api_doc_numbers.py --check  # exit 1 if the page differs from what this writes

The block lies between ``<!-- numbers: begin -->`` and ``<!-- numbers: end -->``; its sources are
bench/results/readers.json (bench/bench_readers.py: read speeds against OVITO, MDAnalysis and pandas) and
bench/results/trajectory.json (bench/bench_trajectory.py: the MDAnalysis trajectory path's cost).
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
PAGE = REPO / "docs" / "api.md"
BEGIN, END = "<!-- numbers: begin -->", "<!-- numbers: end -->"


def block() -> str:
    r = json.loads((REPO / "bench" / "results" / "readers.json").read_text())
    by = {(x["reader"], x["file"], x.get("threads", 1)): x for x in r["results"]
          if x.get("openblas_threads", "default") == "default"}   # the main rows (not the OpenBLAS-1 ones)
    own, mda = by["shearcell", "grains.txt", 1], by["MDAnalysis", "grains.txt", 1]
    return (f"On a {own['MB']:.0f} MB LAMMPS text grain dump ({own['rows']:,} rows), the native reader parses "
            f"{own['MB_per_s_cpu']:.0f} MB per CPU second and MDAnalysis's LAMMPS dump reader "
            f"{mda['MB_per_s_cpu']:.0f}: the native reader is {r['ratios']['grains_text_vs_MDAnalysis']:.0f} times "
            f"faster (`{r['command']}`, {r['date']}, bench/results/readers.json).\n\n" + trajectory())


def trajectory() -> str:
    t = json.loads((REPO / "bench" / "results" / "trajectory.json").read_text())
    by = {x["file"]: x for x in t["results"]}
    nat, h5, trr = by["grains.bin"], by["grains.h5md"], by["grains.trr"]
    return (f"A trajectory read through MDAnalysis costs more a frame than the native binary-dump reader on "
            f"the same frames ({t['grains']} grains, {t['frames']} frames; {nat['ms_per_frame']:.2f} ms a frame): "
            f"H5MD {h5['ms_per_frame']:.1f} ms ({h5['over_native']:.0f} times), TRR {trr['ms_per_frame']:.1f} ms "
            f"({trr['over_native']:.0f} times) (`{t['command']}`, {t['date']}, bench/results/trajectory.json).")


def page_with_block(text: str) -> str:
    if BEGIN not in text or END not in text:
        raise SystemExit(f"{PAGE}: no {BEGIN} ... {END} block")
    head, rest = text.split(BEGIN, 1)
    _, tail = rest.split(END, 1)
    return f"{head}{BEGIN}\n{block()}\n{END}{tail}"


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    text = PAGE.read_text()
    new = page_with_block(text)
    if "--check" in argv:
        if new != text:
            print(f"{PAGE}: its numbers differ from the results files (run scripts/api_doc_numbers.py)")
            return 1
        return 0
    tmp = PAGE.with_name(PAGE.name + ".tmp")
    tmp.write_text(new)
    tmp.replace(PAGE)
    return 0


if __name__ == "__main__":
    sys.exit(main())
