"""The one reader of a LAMMPS (or LIGGGHTS) log's timing lines.

After every ``run`` command LAMMPS prints

    Loop time of T on P procs for S steps with N atoms
    ...
    C% CPU use with P MPI tasks x 1 OpenMP threads
    ...
    Section |  min time  |  avg time  |  max time  |%varavg| %total
    Pair    | ...

T is wall-clock seconds of the loop (as the engine measures it: it grows with the machine's
load); C is the CPU share of rank 0 over that loop, so T x C/100 is one rank's CPU seconds.
:func:`loops` returns one :class:`Loop` per run command, in the order of the log; a loop
whose lines are cut short (a log of a killed run) has what was printed.
"""
from __future__ import annotations

import re
from dataclasses import dataclass, field

SECTIONS = ("Pair", "Neigh", "Comm", "Output", "Modify", "Other")

_LOOP = re.compile(r"^Loop time of (\S+) on (\d+) procs for (\d+) steps with (\d+) atoms", re.M)
_CPU = re.compile(r"^([\d.]+)% CPU use", re.M)
_SECTION = re.compile(r"^(Pair|Neigh|Comm|Output|Modify|Other)\s*\|([^|\n]*)\|([^|\n]*)\|([^|\n]*)\|", re.M)


@dataclass
class Loop:
    """One run command's timing: wall seconds, ranks, steps, atoms, rank 0's CPU share (a
    fraction, at most 1; None where the log was cut before it: the loop's CPU is then not known
    and counts 0 in :attr:`cpu_seconds`) and the sections' (min, avg, max) seconds."""
    seconds: float
    procs: int
    steps: int
    atoms: int
    cpu_share: float | None = None
    sections: dict = field(default_factory=dict)

    @property
    def atom_steps(self) -> int:
        return self.steps * self.atoms

    @property
    def cpu_seconds(self) -> float:
        """One rank's CPU seconds over the loop (wall x CPU share)."""
        return self.seconds * (self.cpu_share or 0.0)

    @property
    def cpu_seconds_all_ranks(self) -> float:
        """Every rank's CPU seconds over the loop (wall x CPU share x procs: rank 0's share for all)."""
        return self.cpu_seconds * self.procs

    def section(self, name: str) -> float:
        """The average over ranks of a section's seconds (0 where it is not printed)."""
        return self.sections.get(name, (0.0, 0.0, 0.0))[1]


def loops(text: str) -> list[Loop]:
    """Every run command's :class:`Loop`, in the order of the log."""
    heads = list(_LOOP.finditer(text))
    out = []
    for k, m in enumerate(heads):
        tail = text[m.end(): heads[k + 1].start() if k + 1 < len(heads) else len(text)]
        try:
            loop = Loop(float(m.group(1)), int(m.group(2)), int(m.group(3)), int(m.group(4)))
        except ValueError:
            continue
        cpu = _CPU.search(tail)
        if cpu:
            loop.cpu_share = min(1.0, float(cpu.group(1)) / 100)
        loop.sections = {name: _times(a, b, c) for name, a, b, c in _SECTION.findall(tail)}
        out.append(loop)
    return out


def _times(*cols: str) -> tuple[float, float, float]:
    """(min, avg, max) of a section row; 'Other' prints only the average: it stands for all three."""
    vals = [float(c) if c.strip() else None for c in cols]
    avg = vals[1] if vals[1] is not None else 0.0
    return tuple(v if v is not None else avg for v in vals)


def last_loop(text: str) -> Loop:
    """The last run command's :class:`Loop`; ValueError when the log has none."""
    found = loops(text)
    if not found:
        raise ValueError("no 'Loop time' line in the log")
    return found[-1]
