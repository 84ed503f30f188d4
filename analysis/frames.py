"""The one frame loop: paired frames in, plug-in reductions out (in the spirit of MDAnalysis's
``AnalysisBase``).

:class:`FrameLoop` owns everything about reading frames that every analysis needs and that must
mean the same everywhere:

- pairing grain and contact frames by timestep whatever their order (:class:`readers.FramePairs`),
  and reading again from the start, every reduction prepared anew, when the frames turn out to be
  in an order that the memory-saving pairing cannot follow (:class:`readers.PairingRestart`);
- in-situ records (``insitu.jsonl``) standing for the contact frames;
- the step window (``in_window``): frames outside it are read (their boxes give the tilt strain)
  but reach no reduction;
- frames without a partner: an error naming the files and timesteps unless ``allow_unmatched``
  (a partner dropped as defective does not count); counted either way;
- defective frames dropped and counted by the readers (``skip_bad_frames``), their warnings
  forwarded to the user once;
- the dimension of the two files agreeing.

A reduction is a small object with ``prepare()``, ``frame(frame)`` for every :class:`PairedFrame`
in the window, and ``conclude(steps)`` with the timesteps that the analysis finally keeps (time
order; a strain window is only known once every box has been read). A frame converts its dump
frames to :class:`observables.Grains` and :class:`observables.Interactions` once, however many
reductions ask (cached attributes).
"""
from __future__ import annotations

import math
import sys
import warnings
from dataclasses import dataclass, field
from functools import cached_property
from typing import Callable, Iterable, Protocol

import numpy as np

from .errors import AnalysisError
from .observables import contacts as contacts_of, grains_from_frame, interactions_from_frame
from .readers import (BadFrameWarning, Dropped, DumpReader, Frame, FramePairs, PairingRestart,
                      TruncatedDumpWarning)


BOX_TOLERANCE = 1e-5


def box_difference(a, b, grains: str = "the grain frame") -> str | None:
    """How the box of contact frame b differs from that of grain frame a (None: the same box);
    ``grains`` names the grain frame in the message."""
    D = a.dimension
    # the box's shape and tilt: everything the analysis sees is invariant under a shift of the
    # origin (a trajectory written relative to the box's lower corner has xlo = 0)
    names = ("lx", "ly", "xy") + (("lz", "xz", "yz") if D == 3 else ())
    scale = max(abs(getattr(a, k)) for k in names) or 1.0
    diff = [k for k in names if not abs(getattr(a, k) - getattr(b, k)) <= BOX_TOLERANCE * scale]
    if not diff:
        return None
    return (f"its box differs from that of {grains}: " + ", ".join(
        f"{k} = {getattr(b, k)!r} (grain frame: {getattr(a, k)!r})" for k in diff))


def pair_defect(frame: "PairedFrame") -> str | None:
    """What makes a contact frame unusable with its grain frame, or alone; None if nothing.

    With a grain frame: another box; no contact force at all (no rows, or every force entry
    zero) while the grains carry forces (a contact dump emptied or cut: its stress would be
    zero or partial). Alone or without grain forces and velocities: no stress at all (P = 0,
    mu = tau/P undefined). In-situ records are checked as they are read, not here."""
    if frame.record is not None:
        return None
    g, it = frame.grains, frame.interactions
    box_of_grains = frame.grain_frame.box if frame.grain_frame is not None else None
    box_of_contacts = frame.contact_frame.box if frame.contact_frame is not None else None
    grains = f"the grain frame in {frame.grain_frame.path}" if frame.grain_frame is not None else ""
    if box_of_grains is not None and box_of_contacts is not None:
        why = box_difference(box_of_grains, box_of_contacts, grains)
        if why:
            return why
    if it is None:
        return None
    forceless = it.n == 0 or not np.any(it.F)
    if not forceless:
        return None
    listed = f"{it.n} contact rows, every force zero" if it.n else "no contact rows"
    if g is not None and g.f is not None and np.any(g.f):
        fmax = float(np.max(np.linalg.norm(g.f, axis=1)))
        return (f"{listed}, but the grains of {grains} carry forces (largest |f| = {fmax:.6g}): "
                "a contact dump emptied or cut would give a wrong stress")
    if g is None or g.v is None or g.mass is None:
        return (f"{listed} and {'no grain frame' if g is None else 'no grain velocities and masses'}: "
                "no stress at all (P = 0, so mu = tau/P is undefined)")
    return None


class GeometryWarning(UserWarning):
    """Contact geometry rebuilt from grain positions."""


#: warnings of the readers that reach the user (numeric noise does not)
FORWARDED = (TruncatedDumpWarning, BadFrameWarning, GeometryWarning)


@dataclass
class PairedFrame:
    """One timestep: its grain frame, contact frame and/or in-situ record (any may be None).

    ``density`` and ``shear_rate`` are the loop's options for :func:`observables.grains_from_frame`.
    """
    step: int
    grain_frame: Frame | None
    contact_frame: Frame | None
    record: dict | None = None
    density: float | None = None
    shear_rate: float | None = None

    @cached_property
    def grains(self):
        """:class:`observables.Grains` of the grain frame (None without one)."""
        if self.grain_frame is None:
            return None
        return grains_from_frame(self.grain_frame, self.density, self.shear_rate)

    @property
    def box(self):
        """The grains' box (wrapped and checked), else the contact frame's."""
        return self.grains.box if self.grains is not None else self.contact_frame.box

    @cached_property
    def interactions(self):
        """:class:`observables.Interactions` of the contact frame (None without one)."""
        if self.contact_frame is None:
            return None
        return interactions_from_frame(self.contact_frame, self.box, self.grains)

    @cached_property
    def contacts(self):
        """Contact points and branch vectors (:func:`observables.contacts`): needs grain radii."""
        g = self.grains
        if g is None or g.radius is None:
            raise AnalysisError("contact points need grain dumps with radii")
        return contacts_of(g, self.interactions)

    @property
    def where(self) -> str:
        """The files of this frame, for messages."""
        return " and ".join(f.path for f in (self.grain_frame, self.contact_frame) if f is not None)


class Reduction(Protocol):
    """A plug-in of :class:`FrameLoop`."""

    def prepare(self) -> None:
        """Called before the first frame, and again if the loop reads the frames anew."""

    def frame(self, frame: PairedFrame) -> None:
        """One frame of the window, in reading order (not necessarily time order)."""

    def conclude(self, steps: list[int]) -> None:
        """The timesteps kept, in time order; results become attributes of the reduction."""


@dataclass
class LoopReport:
    """What the loop saw: boxes of every frame read (xy, lx, ly), frames per reason."""
    boxes: dict[int, tuple] = field(default_factory=dict)
    steps: list[int] = field(default_factory=list)           # frames handed to the reductions
    unmatched: dict = field(default_factory=lambda: {"grains": 0, "contacts": 0})
    dropped: list = field(default_factory=list)
    forms: set = field(default_factory=set)                  # coordinate forms of the grain frames

    @property
    def frames(self) -> dict:
        """The summary's ``frames`` entry (read = the frames that were handed on)."""
        return {"read": len(self.steps), "dropped": len(self.dropped),
                "dropped_detail": [vars(x) for x in self.dropped], "unmatched": self.unmatched}


@dataclass
class FrameLoop:
    """Grain and/or contact dump readers (and in-situ records in place of the contact dumps),
    the window, and the rules for frames without a partner; :meth:`run` feeds reductions."""
    grains: DumpReader | None
    contacts: DumpReader | None
    name: str = "dumps"
    records: dict[int, dict] | None = None
    in_window: Callable[[int], bool] = lambda step: True
    allow_unmatched: bool = False
    density: float | None = None
    shear_rate: float | None = None
    progress: bool = True
    #: a check of each frame with its partner (e.g. :func:`pair_defect`): a frame it finds a
    #: defect in is refused, or dropped and counted with ``skip_bad_frames`` (like the readers')
    pair_check: Callable[["PairedFrame"], str | None] | None = None
    skip_bad_frames: bool = False

    def __post_init__(self):
        if self.grains is None and self.contacts is None:
            raise AnalysisError("nothing to analyse: give grain dumps, contact dumps, or both")
        if self.records is not None and (self.contacts is not None or self.grains is None):
            raise AnalysisError("in-situ records replace the contact dumps and need the grain dumps")

    @property
    def dimension(self) -> int:
        return (self.grains or self.contacts).dimension

    @property
    def bytes_read(self) -> int:
        return sum(r.bytes_read for r in (self.grains, self.contacts) if r is not None)

    @property
    def paths(self) -> list:
        return [*(self.grains.paths if self.grains else []), *(self.contacts.paths if self.contacts else [])]

    def run(self, reductions: Iterable[Reduction]) -> LoopReport:
        """Every frame of the window through every reduction; the report of what was read. The
        reductions are not concluded: call :meth:`conclude` with the steps to keep."""
        reductions = list(reductions)
        for evict in (True, False):
            try:
                report = self._read(reductions, evict)
                break
            except PairingRestart:      # frames in another order than assumed: read again, keeping them all
                continue
        self._check_unmatched(report)
        return report

    @staticmethod
    def conclude(reductions: Iterable[Reduction], steps: list[int]) -> None:
        for r in reductions:
            r.conclude(steps)

    def _read(self, reductions, evict: bool) -> LoopReport:
        for r in reductions:
            r.prepare()
        self._pairs = pairs = FramePairs(self.grains, self.contacts, evict=evict)
        report = LoopReport()
        self._seen: set[int] = set()
        pair_dropped: list = []          # frames dropped for what their pair shows (pair_check)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            for gf, cf in _progress(pairs, f"reading {self.name}", self.progress):
                first = gf if gf is not None else cf
                step = first.step
                fb = first.box
                report.boxes[step] = (fb.xy, fb.lx, fb.ly)
                if not self.in_window(step):
                    continue
                if gf is not None and cf is not None and gf.box.dimension != cf.box.dimension:
                    raise AnalysisError(
                        f"{gf.path} is {gf.box.dimension}D but {cf.path} is {cf.box.dimension}D "
                        f"(timestep {step}); give --dimension")
                record = None
                if self.records is not None:
                    self._seen.add(step)
                    if step not in self.records:     # a grain frame between contact frames: not converted
                        continue
                    record = self.records[step]
                if gf is not None:
                    report.forms.add(gf.coordinates)
                frame = PairedFrame(step, gf, cf, record, self.density, self.shear_rate)
                why = self.pair_check(frame) if self.pair_check is not None else None
                if why is not None:
                    msg = f"{(cf if cf is not None else gf).path}: timestep {step}: {why}"
                    if not self.skip_bad_frames:
                        raise AnalysisError(msg + " (--skip-bad-frames drops such frames and counts them)")
                    warnings.warn(f"dropped: {msg}", BadFrameWarning)
                    pair_dropped.append(Dropped((cf if cf is not None else gf).path, step, why))
                    continue
                for r in reductions:
                    r.frame(frame)
                report.steps.append(step)
        shown = set()
        for w in caught:
            text = str(w.message)
            if issubclass(w.category, FORWARDED) and text not in shown:
                shown.add(text)
                print(f"shearcell: warning: {text}", file=sys.stderr)
        report.unmatched = pairs.unmatched
        report.dropped = ((self.grains.dropped if self.grains else []) + (self.contacts.dropped if self.contacts else [])
                          + pair_dropped)
        return report

    def _check_unmatched(self, report: LoopReport) -> None:
        """Frames without a partner are an error unless allowed; a partner dropped does not count."""
        gr, cr, pairs = self.grains, self.contacts, self._pairs
        parts = []
        if gr is not None and cr is not None and not self.allow_unmatched:
            lost = {"grains": {d.step for d in cr.dropped}, "contacts": {d.step for d in gr.dropped}}
            def files(reader):
                return f"{reader.paths[0]}{' ...' if len(reader.paths) > 1 else ''}"
            for side, other, reader, partner in (("grains", "contact", gr, cr), ("contacts", "grain", cr, gr)):
                steps = sorted(s for s in pairs.unmatched_steps[side] if self.in_window(s) and s not in lost[side])
                if steps:
                    parts.append(f"{len(steps)} {side[:-1]} frame(s) of {files(reader)} have no {other} frame of "
                                 f"the same timestep in {files(partner)} (timesteps {_steps(steps)})")
        if self.records is not None:
            lost = {d.step for d in gr.dropped}
            alone = {"grain": sorted(self._seen - set(self.records)),
                     "in-situ": sorted(s for s in self.records
                                       if self.in_window(s) and s not in self._seen and s not in lost)}
            # counted as the dump path counts grain and contact frames without a partner
            report.unmatched = dict(report.unmatched, grains=len(alone["grain"]), contacts=len(alone["in-situ"]))
            if not self.allow_unmatched:
                parts += [f"{len(v)} {k} frame(s) without a {'record' if k == 'grain' else 'grain frame'} of the "
                          f"same timestep (timesteps {_steps(v)})" for k, v in alone.items() if v]
        if parts:
            raise AnalysisError(f"{self.name}: " + "; ".join(parts)
                                + "; give --allow-unmatched to analyse only the timesteps both have")


def _steps(steps: list[int]) -> str:
    return ", ".join(str(s) for s in steps[:5]) + (", ..." if len(steps) > 5 else "")


def _progress(iterable, label: str, show: bool):
    if not (show and sys.stderr.isatty()):
        return iterable
    from tqdm import tqdm
    return tqdm(iterable, desc=label, unit=" frames", leave=False)


def step_window(window: dict, keep_step=None) -> Callable[[int], bool]:
    """The step part of a window (from_step, to_step; ends included) and a further filter."""
    lo, hi = window.get("from_step", -math.inf), window.get("to_step", math.inf)
    return lambda step: lo <= step <= hi and (keep_step is None or keep_step(step))
