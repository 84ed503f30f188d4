"""In-situ contact reductions: the per-frame contact sums computed inside the LAMMPS run.

A drop-in for the engine binary: ``python -m shearcell.insitu -in in.shear [lmp options]`` takes
the same command line as ``lmp`` (``-log``, ``-screen``, ``-var``, ...), runs the rendered deck
through LAMMPS's Python module in this process and, at every contact-dump step of the shear
segments, hands numpy views of a ``compute pair/local`` (dx dy [dz] fx fy [fz] p1 p2 [p3]), a
``compute property/local patom1 patom2`` and the per-atom id, radius and rmass arrays to
:func:`shearcell.analysis.observables.frame_record` - the same function the dump path feeds from
the readers (one definition per quantity). One JSON line per frame goes to ``insitu.jsonl``
(``step`` plus the record; floats round-trip exactly). No text is formatted or parsed per contact.

How it hooks into the single ``run`` of each segment (no extra ``run`` commands: each run's setup
would recompute forces without the ghosts' Lees-Edwards velocity): the deck is split before its
shear-segment loop; after the first part, ``fix shearcell_insitu all external pf/callback E 1``
(E = the contact dump interval; its external force, zeroed, is applied only then) is defined and a ctypes callback registered; then the second part
runs. LAMMPS calls it in ``post_force`` of every step that is a multiple of E (and at each run's
setup: a step already reduced is skipped), so other steps cost nothing. At post_force the
positions and pair forces are those the dump and the virial see at the end of that step; the box
is not quite: ``fix deform`` sets the step's tilt (and, with control 'rate', ``fix
deform/pressure`` its L_y) in end_of_step, after post_force, so the record's box is one step's
change behind the dump's (measured: the tilt by gamma_dot L_y dt; the volume equal bit for bit
with the barostat, 6e-6 relative with control 'rate'). The analysis rescales the record's
volume-normalised sums to the grain frame's volume (``observables.with_contact_record``); the
correlation shells use the step's own tilt (below).

Conventions and limits (this round):
- contact quantities only: the grain record has no velocities or forces, so the kinetic stress,
  T, accelerations are not in the in-situ record (they come from the grain dump, which is cheap
  binary), and the record's P, P_yy, tau, mu are the contact stress's (``stress_has_kinetic``
  false). Everything else of ``frame_record`` that needs contacts is there: sigc_ab, n_pairs,
  N_c, n_c, F_mean, Z, Z_nr, rattler_fraction, the raw moments s_Fyl*/s_Fxl* (delta F, delta l,
  C, beta pool from these), V, phi, d_mean, rho. The analysis of a run folder
  (``analysis.driver.analyse_rundir``) joins them to the grain dump's frames
  (``observables.with_contact_record``: the total stress rebuilt with the kinetic part).
- the correlation shells: when the run's scene (``scene.yaml`` in the run folder) asks for the
  observable 'correlations', each record also holds that frame's shell sums (``corr``: the dump
  path's ``ForceCorrelation.frame`` on the same contact points and forces, with the settings and
  range they were made with), which the analysis pools; with 'force_distribution', the frame's
  P(F) counts (``pf``: ``ForceHistogram.counts``, the dump path's binning). The tilt is the one
  fix deform sets at the end of the step (the dump's: it comes after post_force), so the shells
  and counts equal the dump path's exactly (tests/test_insitu_scene.py).
- the pair forces are re-evaluated at post_force, with the half-step velocities the force
  computation itself used, so with damping the in-situ contact stress equals LAMMPS's virial
  exactly while the dump's (end-of-step velocities, docs/engine-facts.md) is off by ~0.1 %; without damping
  both agree to round-off.
- serial only (one MPI rank): the reduction across ranks would need mpi4py.
- the wheel has no PYTHON package (no ``fix python/invoke``), hence ``fix external``.
- a session stopped by the workflow (stop file, wall time) ends with ``quit 0``, which in library
  mode ends this process at once (exit status 0, nothing after it runs): the records are flushed
  frame by frame, and a resumed session cuts them back to its checkpoint (``run.py``).
- the run lifecycle: the scene's ``output: {insitu: true}`` (or ``shearcell run --insitu`` /
  ``run_scene(..., insitu=True)`` as an override) starts this module instead of the binary (same
  arguments), in ``shearcell run``, the Snakemake rules and so the SLURM jobs. The deck differs by
  one header line (so does its sha256): a folder completed without in-situ is not complete for
  an in-situ run, and is rerun. The contact dump is still written (re-analysis, and the fallback
  of the analysis, which otherwise reads ``insitu.jsonl``: ``analysis.driver.analyse_rundir``).
"""
from __future__ import annotations

import ctypes
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

SPLIT = "# ---- Shear: checkpoints during the run"
FIX_ID = "shearcell_insitu"
OUTPUT = "insitu.jsonl"


def split_deck(text: str) -> tuple[str, str]:
    """(head, tail) of a rendered deck: tail starts at the shear-segment loop."""
    k = text.find(SPLIT)
    if k < 0:
        raise ValueError(f"deck has no line '{SPLIT}': not a shearcell shear deck")
    return text[:k], text[k:]


class Reducer:
    """Holds the LAMMPS handle; fix external calls it at the contact-dump steps."""

    def __init__(self, lmp, every: int, first: int, out: Path):
        from lammps import LMP_STYLE_LOCAL, LMP_TYPE_ARRAY
        from .analysis import observables  # noqa: F401 - imported before the run, not in a callback
        self.lmp, self.every, self.first, self.out = lmp, every, first, out
        self.local = (LMP_STYLE_LOCAL, LMP_TYPE_ARRAY)
        self.D = int(lmp.extract_setting("dimension"))
        self.done: set[int] = set()
        self.error: BaseException | None = None
        self.seconds = 0.0           # process time spent in the reductions
        self.fh = open(out, "a")
        self.corr, self.hist, self.hist_force = correlation_settings(Path("scene.yaml"))
        self.corr_frames = 0
        # the tilt the box will have at the end of a step (see correlation_sums)
        self.dxy_per_ly = float(lmp.extract_variable("gamma_dot")) * float(lmp.extract_variable("dt"))
        cols = "dx dy dz fx fy fz p1 p2 p3" if self.D == 3 else "dx dy fx fy p1 p2"
        lmp.command(f"compute {FIX_ID}_pair all pair/local {cols} cutoff radius")
        lmp.command(f"compute {FIX_ID}_ids all property/local patom1 patom2 cutoff radius")
        lmp.command(f"fix {FIX_ID} all external pf/callback {every} {every}")
        # no part in the pressure or energy: LAMMPS's fix external counts its virial in every
        # compute pressure (thermo_virial = 1) and, on each step it applies its forces, copies it
        # from a user_virial that nothing initialises (fix_external.cpp): uninitialised memory in
        # the barostat's pressure (seen: "Non-numeric pressure" at the shear run's setup)
        lmp.command(f"fix_modify {FIX_ID} virial no energy no")
        self._cfunc = lmp.FIX_EXTERNAL_CALLBACK_FUNC(self._callback)
        lmp.lib.lammps_set_fix_external_callback(lmp.lmp, FIX_ID.encode(), self._cfunc, None)

    # the C callback: exceptions must not escape into ctypes (they would be printed and ignored)
    def _callback(self, caller, step, nlocal, tag, x, f):
        if self.error is not None:
            return
        try:
            ctypes.memset(f[0], 0, 3 * nlocal * 8)   # no external force (grown rows are not zeroed)
            if step >= self.first and step % self.every == 0 and step not in self.done:
                t0 = time.process_time()
                rec = {"step": int(step), **record(self._grab(), self._box(), self.D, self)}
                self.fh.write(json.dumps(rec) + "\n")
                self.fh.flush()
                self.done.add(int(step))
                self.seconds += time.process_time() - t0
        except BaseException as exc:      # noqa: BLE001 - re-raised after the run
            self.error = exc

    def _grab(self) -> dict:
        lmp, D = self.lmp, self.D
        n = lmp.extract_global("nlocal")
        rows = lmp.numpy.extract_compute(f"{FIX_ID}_pair", *self.local)
        ids = lmp.numpy.extract_compute(f"{FIX_ID}_ids", *self.local)
        rows = np.zeros((0, 3 * D)) if rows is None else np.array(rows, dtype=float).reshape(-1, 3 * D)
        ids = np.zeros((0, 2)) if ids is None else np.array(ids, dtype=float).reshape(-1, 2)
        return {"id": np.array(lmp.numpy.extract_atom("id")[:n], dtype=np.int64),
                "x": np.array(lmp.numpy.extract_atom("x")[:n, :D]),
                "radius": np.array(lmp.numpy.extract_atom("radius")[:n]),
                "mass": np.array(lmp.numpy.extract_atom("rmass")[:n]),
                "rows": rows, "pair_ids": ids.astype(np.int64)}

    def _box(self):
        from .analysis.box import Box
        lo, hi, xy, yz, xz, _, _ = self.lmp.extract_box()
        l = [h - a for a, h in zip(lo, hi)]
        return Box(l[0], l[1], l[2], xy, xz, yz, lo[0], lo[1], lo[2], dimension=self.D)

    def close(self) -> None:
        self.fh.close()
        if self.error is not None:
            raise RuntimeError(f"in-situ reduction failed: {self.error!r}") from self.error


def correlation_settings(scene_file: Path):
    """(ForceCorrelation or None, ForceHistogram or None, the force P(F) bins: 'normal'|'total')
    for the run's scene: a ForceCorrelation of its ``correlation`` settings when it asks for the
    observable 'correlations', a ForceHistogram when it asks for 'force_distribution' (of the
    force the dump path bins: the correlations' when they are asked for, else the normal one).
    The run folder holds the scene (run.py); a deck run elsewhere (the benches) has none."""
    if not scene_file.exists():
        return None, None, "normal"
    from .analysis.correlations import ForceCorrelation, ForceHistogram
    from .scene import Scene
    scene = Scene.from_file(scene_file)
    corr = ForceCorrelation(**dict(scene.data["correlation"])) if "correlations" in scene.observables else None
    hist = ForceHistogram() if "force_distribution" in scene.observables else None
    return corr, hist, corr.force if corr is not None else "normal"


def correlation_sums(red, c, it, box, g) -> dict:
    """One frame's shell sums (ForceCorrelation.frame: the dump path's function, on the same
    contact points and forces) with the settings they were made with. The range is clipped at the
    first frame as the dump path clips it (:func:`correlations.clipped_l_max`); a later frame whose
    box no longer holds it gets an error entry instead (the analysis then reads the dump)."""
    import dataclasses
    from .analysis.observables import grain_loads
    corr = red.corr
    # fix deform sets the step's tilt in end_of_step, after post_force: the dump's box (and so the
    # dump path's minimum images between contact points) is the step's own, this one the step
    # before's; the decks shear by d(xy) = gamma_dot L_y dt per step (measured: the two tilts
    # differ by that, positions not at all). The box used is recorded: the analysis takes the
    # sums only if it is the grain frame's (not with control 'rate', whose L_y also changes then)
    box = dataclasses.replace(box, xy=box.xy + red.dxy_per_ly * box.ly)
    if not red.corr_frames:          # the length unit: the mean diameter, as the dump path takes it
        corr.d = float(2 * np.mean(g.radius))
    try:
        corr.fit_range(box, first=not red.corr_frames)
    except ValueError as exc:
        return {"error": str(exc)}
    corr.frame(c.point, it.Fn if corr.force == "normal" else it.F, box, grains=grain_loads(g, it, corr.force))
    sums = corr.frames.pop()
    red.corr_frames += 1
    return {"l_max": corr.l_max, "dl": corr.dl, "sectors": corr.sectors, "force": corr.force,
            "unnormalised": corr.unnormalised, "mode": corr.mode, "d": corr.d,
            "box": [box.lx, box.ly, box.lz, box.xy, box.xz, box.yz],
            **{k: np.asarray(v).tolist() for k, v in sums.items()}}


def record(a: dict, box, D: int, red=None) -> dict:
    """The contact frame record of :func:`frame_record` from in-memory arrays (see module doc),
    with the correlation shell sums (``corr``) when the reducer ``red`` has correlation settings."""
    from .analysis.observables import Grains, Interactions, contacts, frame_record
    ids = a["id"]
    order = np.argsort(ids)
    ids = ids[order]
    row = np.full(int(ids.max()) + 1 if len(ids) else 1, -1, dtype=np.int64)
    row[ids] = np.arange(len(ids))
    g = Grains(ids, box, a["x"][order], a["radius"][order], a["mass"][order], None, None, row)
    r = a["rows"]
    dx, fn, ft = r[:, :D], r[:, D:2 * D], r[:, 2 * D:3 * D]
    it = Interactions(a["pair_ids"][:, 0], a["pair_ids"][:, 1], dx, fn + ft, fn, box)
    corr = red.corr if red is not None else None
    c = contacts(g, it) if corr is not None else None
    rec = frame_record(g, it, c)
    out = {k: (bool(v) if isinstance(v, (bool, np.bool_)) else
               int(v) if isinstance(v, (int, np.integer)) else float(v)) for k, v in rec.items()}
    if corr is not None:
        out["corr"] = correlation_sums(red, c, it, box, g)
    if red is not None and red.hist is not None:
        counts = red.hist.counts(it.Fn if red.hist_force == "normal" else it.F)
        out["pf"] = {**red.hist.settings, "force": red.hist_force,
                     **({"lin": counts[0].tolist(), "log": counts[1].tolist(), "n": counts[2]}
                        if counts is not None else {"n": 0})}
    return out


def truncate(path: Path, upto: int) -> None:
    """Keep the records of steps <= upto (a resumed session redoes the rest); temp name + rename."""
    if not path.exists():
        return
    def step_of(line: str):
        try:
            return int(json.loads(line)["step"])
        except (ValueError, KeyError, TypeError):   # a damaged line: dropped (the analysis then
            return None                             # finds that frame missing and says so)
    keep = [ln for ln in path.read_text().splitlines(keepends=True)
            if ln.strip() and ln.endswith("\n") and (st := step_of(ln)) is not None and st <= upto]
    tmp = path.with_name(path.name + ".tmp")
    tmp.write_text("".join(keep))
    os.replace(tmp, path)


def main(argv: list[str] | None = None) -> int:
    """``lmp``'s command line: -in DECK plus the options handed to LAMMPS unchanged."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if "-in" not in argv:
        print("usage: python -m shearcell.insitu -in DECK [lmp options]", file=sys.stderr)
        return 2
    k = argv.index("-in")
    deck = Path(argv[k + 1])
    args = argv[:k] + argv[k + 2:]
    head, tail = split_deck(deck.read_text())
    parts = deck.with_name(deck.name + ".head"), deck.with_name(deck.name + ".tail")
    parts[0].write_text(head)
    parts[1].write_text(tail)
    import lammps
    lmp = lammps.lammps(cmdargs=args)
    try:
        if lmp.extract_setting("world_size") != 1:
            raise RuntimeError("in-situ reductions run on one MPI rank only")
        lmp.file(str(parts[0]))
        every = int(lmp.extract_variable("every_contacts"))
        first = int(float(lmp.extract_variable("dump_first")))
        red = Reducer(lmp, every, first, Path(OUTPUT))
        try:
            lmp.file(str(parts[1]))
        finally:
            red.close()
        lmp.command(f'print "SHEARCELL-INSITU seconds {red.seconds:.6g} frames {len(red.done)}"')
    except Exception as exc:                  # the engine's error is in the log too
        print(f"shearcell.insitu: {exc}", file=sys.stderr)
        return 1
    finally:
        lmp.close()
    return 0


if __name__ == "__main__":
    sys.exit(main())
