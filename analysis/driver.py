"""The frame loop: readers -> per-frame records -> window summary -> summary.json + frames.parquet.

One pass over the dumps (frames matched by timestep), one record per frame, then pure window
statistics (:mod:`.summary`). Works on this project's run directories and on anybody's dumps.
"""
from __future__ import annotations

import math
import re
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from .errors import AnalysisError
from .collisions import attach_collisions, collision_results
from .correlations import SUM_KEYS, ForceCorrelation, ForceHistogram, correlation_results
from .observables import CONVENTION_MIN_PAIRS, convention_defect, frame_record, grain_loads, with_contact_record
from . import lammps_log
from .insitu_records import load_records
from .integrity import file_record, provenance
from .results import AnalysisResult, histogram_outputs
from .readers import DumpReader
from .frames import FrameLoop, GeometryWarning, PairedFrame, pair_defect, step_window
from .trajectory import TRAJECTORY_SUFFIXES, TrajectoryReader, is_trajectory
from .stats import drift, transient_end
from .summary import Context, choose_blocks, error_vs_time, per_frame_derived, summarise
from .tables import load_meta, run_provenance, timeseries_means
from .timeseries import TimeSeries, read_timeseries, restart_effect
from .walls import walls_analysis

GRAIN_REQUIRED = ("id", "x", "y")
GRAIN_USED = ("id", "x", "y", "z", "radius", "mass", "vx", "vy", "vz", "fx", "fy", "fz")
CONTACT_REQUIRED = ("id1", "id2", "dx", "dy", "fnx", "fny", "ftx", "fty")
CONTACT_3D = ("dz", "fnz", "ftz")
CONTACT_USED = CONTACT_REQUIRED + CONTACT_3D


class InsituUnusable(AnalysisError):
    """An insitu.jsonl that cannot stand for the contact dump (cut short, frames missing, another
    run's); the message says why. analyse_rundir then reads contacts.txt instead."""


def analyse(grains=None, contacts=None, *, columns: dict | None = None, density: float | None = None,
            shear_rate: float | None = None, dimension: int | None = None,
            strain_of_step=None, name: str = "dumps", extra: dict | None = None,
            correlation: dict | None = None, force_distribution: bool = False,
            keep_step=None, skip_bad_frames: bool = False, allow_unmatched: bool = False,
            window: dict | None = None, dt: float | None = None, log: str | Path | None = None,
            insitu: str | Path | None = None, insitu_steps=None,
            topology: str | Path | None = None) -> AnalysisResult:
    """Analyse grain and/or contact dumps (paths, lists or globs); see the module docstring.

    ``density`` overrides the grain density found from masses and radii; ``shear_rate`` is the
    imposed or true shear rate. Without it, the true rate is measured from the box tilt when the
    timestep is known (``dt``, or a ``timestep`` in ``log`` or in a ``log.lammps`` beside the
    dumps), else the velocity profile's rate is used. ``strain_of_step`` maps timesteps to strain;
    without it the strain is the tilt strain (sum of d(xy)/L_y, flips undone), zero at the first
    frame of the dumps. ``window`` (from_step, to_step, from_strain, to_strain; any subset, ends
    included) selects the frames; ``keep_step`` is a further filter. ``correlation`` (l_max, dl,
    sectors, force, unnormalised) asks for C(l), xi and xi(theta); ``force_distribution`` for P(F).

    Bad input: a defective frame is an error unless ``skip_bad_frames`` (then dropped and counted,
    see :class:`readers.DumpReader`); grain and contact frames are paired by timestep whatever
    their order, and a frame without a partner is an error unless ``allow_unmatched`` (a partner
    dropped as truncated or defective does not count). The contact columns' sign convention is
    checked (:func:`observables.convention_defect`).

    ``grains`` may also be a trajectory that MDAnalysis reads (H5MD, TRR, ...; by its suffix,
    :mod:`.trajectory`), with ``topology`` a LAMMPS data file giving the grains' radii and masses;
    its frames are the same :class:`readers.Frame` objects, so everything downstream is shared.

    ``insitu``: an ``insitu.jsonl`` of the same run (:mod:`shearcell.insitu`) in place of the
    contact dumps: each grain frame's contact quantities come from the record of its step
    (:func:`observables.with_contact_record`); a grain frame without one, or a record without
    its grain frame, counts as a frame without a partner. ``insitu_steps``: the timesteps whose
    records must be there (the run's contact-dump steps in the window). Correlations and P(F) come
    from the records' shell sums and force counts (made in the run by the same
    ForceCorrelation.frame and ForceHistogram.counts), used only if made with this analysis's
    settings, range and box. A file cut short, a record missing, not of the grain frame of its
    step or without the sums asked for: :class:`InsituUnusable`.
    """
    if grains is None and contacts is None:
        raise AnalysisError("nothing to analyse: give grain dumps, contact dumps, or both")
    records = None
    if insitu is not None:
        if contacts is not None or grains is None:
            raise AnalysisError("in-situ records replace the contact dumps and need the grain dumps")
        try:
            records = load_records(insitu)
        except (OSError, ValueError) as exc:
            raise InsituUnusable(str(exc)) from None
        absent = [s for s in (insitu_steps or ()) if s not in records]
        if absent:
            raise InsituUnusable(
                f"{insitu}: no record of {len(absent)} of the {len(list(insitu_steps))} contact frames of the "
                f"window (timesteps {', '.join(map(str, absent[:5]))}{', ...' if len(absent) > 5 else ''})")
    t0 = time.process_time()
    window = {k: v for k, v in (window or {}).items() if v is not None}
    unknown = set(window) - {"from_step", "to_step", "from_strain", "to_strain"}
    if unknown:
        raise ValueError(f"unknown window keys {sorted(unknown)}")
    common = dict(columns=columns, dimension=dimension, skip_bad_frames=skip_bad_frames)
    if is_trajectory(grains):
        gr = TrajectoryReader(grains, topology, dimension=dimension, skip_bad_frames=skip_bad_frames,
                              finite=GRAIN_USED, required=GRAIN_REQUIRED)
    elif topology is not None:
        raise AnalysisError(f"{topology}: a topology is for grain trajectories read through MDAnalysis "
                            f"({', '.join(sorted(TRAJECTORY_SUFFIXES))}); LAMMPS dumps carry radius and mass themselves")
    else:
        gr = DumpReader(grains, "atoms", GRAIN_REQUIRED, required3d=("z",), finite=GRAIN_USED,
                        **common) if grains is not None else None
    # with grain dumps, the contact geometry may be rebuilt from the positions (no dx dy dz)
    c_required = CONTACT_REQUIRED if grains is None else tuple(c for c in CONTACT_REQUIRED if c[0] != "d")
    cr = DumpReader(contacts, "entries", c_required, required3d=CONTACT_3D if grains is None else ("fnz", "ftz"),
                    finite=CONTACT_USED, **common) if contacts is not None else None
    loop = FrameLoop(gr, cr, name=name, records=records, in_window=step_window(window, keep_step),
                     allow_unmatched=allow_unmatched, density=density, shear_rate=shear_rate,
                     pair_check=pair_defect, skip_bad_frames=skip_bad_frames)
    by_strain = "from_strain" in window or "to_strain" in window
    assumed: dict = {}
    corr_r = _Correlations(correlation, assumed, insitu) if correlation is not None else None
    hist_r = _ForceDistribution(corr_r, insitu, keep_frames=by_strain) if force_distribution else None
    frames = _FrameRecords({k: (columns or {}).get(k, k) for k in CONTACT_USED}, assumed, insitu)
    reductions = [r for r in (corr_r, hist_r, frames) if r is not None]
    report = loop.run(reductions)
    boxes = report.boxes

    # the strain of every frame, then the steps kept (time order)
    steps = sorted(report.steps)
    strain_note = None
    if strain_of_step is None:
        strain_of_step, strain_note = _tilt_strain(boxes, name)
    if strain_of_step is not None and by_strain:
        s_lo, s_hi = window.get("from_strain", -math.inf), window.get("to_strain", math.inf)
        steps = [s for s in steps if s_lo - 1e-9 <= strain_of_step(s) <= s_hi + 1e-9]
    elif by_strain:
        raise AnalysisError(f"{name}: --from-strain/--to-strain need the strain of each frame: {strain_note}")
    loop.conclude(reductions, steps)
    rows = frames.rows
    corr = corr_r.corr if corr_r is not None else None
    hist = hist_r.hist if hist_r is not None else None
    if not rows:
        gave = "; ".join(f"{r.paths[0]}{' ...' if len(r.paths) > 1 else ''}: {r.frames_read} frame(s) read, "
                         f"{len(r.dropped)} dropped" for r in (gr, cr) if r is not None)
        raise AnalysisError(f"{name}: no frames to analyse ({gave})"
                            + (" (no grain and contact frames share a timestep)" if gr and cr and not window
                               else " in the selected window" if window else ""))
    keys = [k for k in rows[0]]
    for r in rows[1:]:
        if list(r) != keys:
            files = " and ".join(f"{x.paths[0]}{' ...' if len(x.paths) > 1 else ''}" for x in (gr, cr) if x is not None)
            raise AnalysisError(f"{files}: timestep {r['step']}: the frame's quantities ({', '.join(sorted(set(keys) ^ set(r)))} "
                                f"in one of the two only) differ from the first frame's: files of another kind of dump?")
    table = {k: np.array([r[k] for r in rows]) for k in keys}
    D = (gr or cr).dimension
    if strain_of_step is not None:
        table["strain"] = np.array([strain_of_step(s) for s in table["step"]], dtype=float)
    if "d_mean" in table:
        d = float(np.mean(table["d_mean"]))
    else:
        d = 1.0
        assumed["d"] = "mean diameter 1 (no grain radii in the dumps)"
    rho = float(density) if density is not None else (float(np.mean(table["rho"])) if "rho" in table else None)
    if density is not None:
        assumed["rho"] = f"grain density {density:g} from --density"
    rate_source = "given" if shear_rate is not None else None
    if shear_rate is None:
        shear_rate, rate_source = _rate_from_tilt(table["step"], boxes, dt, log, gr or cr)
    if shear_rate is not None and rate_source != "given":
        assumed["gamma_dot"] = f"true shear rate {shear_rate:.6g} {rate_source}"
    elif shear_rate is None and "gamma_dot_profile" in table:
        assumed["gamma_dot"] = "shear rate from the fitted velocity profile" + (
            f" ({rate_source})" if rate_source else "")
    if strain_note and strain_of_step is not None:
        assumed["strain"] = strain_note
    ctx = Context(D=D, d=d, rho=rho, shear_rate=shear_rate)
    blocks = choose_blocks(table)
    obs, missing = summarise(table, ctx)
    table.update(per_frame_derived(table, ctx))   # snapshot f, A, C, beta for the frames table
    contact_only = "stress_has_kinetic" in table and not np.any(table["stress_has_kinetic"])
    if contact_only:
        _contact_stress_only(obs, table, missing)
    summary = {
        "run": name,
        "source": "dumps",
        "inputs": {"grains": [str(p) for p in gr.paths] if gr else [],
                   "contacts": [str(p) for p in cr.paths] if cr else [],
                   **({"topology": [str(gr.topology)]} if isinstance(gr, TrajectoryReader) else {}),
                   **({"insitu": [str(insitu)]} if records is not None else {})},
        "dimension": D, "d": d, "rho": rho, "shear_rate": shear_rate,
        "assumed": assumed,
        "frames": {**report.frames, "read": len(rows)},
        "coordinates": {"forms": sorted(f for f in report.forms if f),
                        "grains_wrapped_into_the_box": frames.wrapped},
        "window": {"step_first": int(table["step"][0]), "step_last": int(table["step"][-1]),
                   "selection": dict(window)},
        "observables": obs,
        "stress": ("contact stress only: the kinetic part is missing (no grain velocities), so mu_c, P_c "
                   "and P_yy_c are the contact stress's, not mu, P and P_yy" if contact_only else
                   "contact + kinetic (velocities relative to each frame's measured flow profile)"),
        "not_computed": missing,
        "blocks": blocks,
        "cost": {"analysis_cpu_seconds": time.process_time() - t0,
                 "bytes_read": loop.bytes_read
                 + (Path(insitu).stat().st_size if records is not None else 0)},
    }
    if "strain" in table:
        s = table["strain"]
        spacing = float(np.median(np.diff(s))) if len(s) > 1 else 0.0
        summary["window"].update(strain_first=float(s[0]), strain_last=float(s[-1]),
                                 sampled_strain=float(s[-1] - s[0] + spacing))
    xi_curves = {}
    if corr is not None and corr.frames:
        xi_obs, summary["correlation"], xi_curves = correlation_results(corr)
        obs.update(xi_obs)
    elif correlation is not None:
        missing["correlations"] = "needs contact frames"
    # xi's error against run length only where xi is determined
    xi_ok = corr is not None and obs.get("xi", {}).get("status") == "determined"
    ev, summary["error_prediction"] = error_vs_time(table, ctx, corr if xi_ok else None, reported=obs)
    curves = {"error_vs_strain": ev, **xi_curves}
    if hist is not None and hist.n:
        obs["PF_tail_decay"], summary["force_distribution"], curves["force_distribution"] = histogram_outputs(hist)
    summary["provenance"] = provenance(
        [*((gr.input_paths if isinstance(gr, TrajectoryReader) else gr.paths) if gr else []),
         *(cr.paths if cr else []), *([insitu] if records is not None else [])],
        columns or {},
        {"dimension": {"value": D, "source": "--dimension" if dimension else "the dump columns"},
         "shear_rate": {"value": shear_rate, "source": rate_source or "velocity profile of each frame"},
         "density": {"value": rho, "source": "--density" if density is not None else "masses and radii"},
         "window": {**summary["window"], "strain": strain_note or "given by the run"},
         "coordinates": summary["coordinates"],
         "frames": ("frames with a non-finite value, a repeated id or timestep, or an impossible box "
                    + ("are dropped and counted (--skip-bad-frames)" if skip_bad_frames else "are refused")
                    + "; frames without a partner "
                    + ("are left out and counted (--allow-unmatched)" if allow_unmatched else "are refused")),
         **{k: v for k, v in assumed.items()
                                                  if k not in ("gamma_dot", "rho", "strain")}})
    if extra:
        summary.update(extra)
    return AnalysisResult(summary, table, curves)


class _FrameRecords:
    """Reduction: every frame's :func:`observables.frame_record` (the frames table), from the
    contact frame or from the step's in-situ record; the contact columns' sign convention checked
    on the first frames that can show it."""

    def __init__(self, names: dict, assumed: dict, insitu):
        self.names, self.assumed, self.insitu = names, assumed, insitu

    def prepare(self) -> None:
        self._rows: list[dict] = []
        self.checked = False
        self.wrapped = 0                 # grains brought back into the box, over all frames

    def frame(self, fr: PairedFrame) -> None:
        g = fr.grains
        if g is not None:
            self.wrapped += g.wrapped
        rec = {"step": fr.step}
        if fr.record is not None:
            try:
                rec.update(with_contact_record(frame_record(g, None), fr.record, g.D))
            except AnalysisError as exc:
                raise InsituUnusable(f"{self.insitu}: timestep {fr.step}: {exc}") from None
            self._rows.append(rec)
            return
        cf, it = fr.contact_frame, fr.interactions
        if cf is not None and "dx" not in cf and "geometry" not in self.assumed:
            self.assumed["geometry"] = (
                "contact branch vectors rebuilt from the grain positions by minimum image (no dx dy dz "
                "columns): exact only to the dumped precision, and for pairs across the y boundary to one "
                "timestep of box deformation")
            warnings.warn(f"{cf.path}: no dx dy columns: {self.assumed['geometry']}", GeometryWarning)
        if it is not None and not self.checked and (it.n >= CONVENTION_MIN_PAIRS or g is not None and it.n):
            why = convention_defect(it, g, self.names)
            if why:
                raise AnalysisError(f"{cf.path}: timestep {fr.step}: {why}")
            self.checked = it.n >= CONVENTION_MIN_PAIRS
        try:
            c = fr.contacts if (g is not None and g.radius is not None and it is not None) else None
            rec.update(frame_record(g, it, c))
        except AnalysisError as exc:   # name the files and the timestep
            raise AnalysisError(f"{fr.where}: timestep {fr.step}: {exc}") from None
        self._rows.append(rec)

    def conclude(self, steps: list[int]) -> None:
        by_step = {r["step"]: r for r in self._rows}
        self.rows = [by_step[s] for s in steps if s in by_step]


class _Correlations:
    """Reduction: the correlation shell sums of every frame (:class:`ForceCorrelation`), from
    the contact points and forces or from the step's in-situ record."""

    def __init__(self, settings: dict, assumed: dict, insitu):
        self.settings, self.assumed, self.insitu = dict(settings), assumed, insitu

    def prepare(self) -> None:
        self.corr = ForceCorrelation(**self.settings)
        self._steps: list[int] = []

    def frame(self, fr: PairedFrame) -> None:
        corr = self.corr
        if fr.record is not None:
            try:
                _set_diameter(corr, fr.grains)
                corr.frames.append(_shell_sums(corr, fr.record, fr.box, fr.step, self.assumed))
            except AnalysisError as exc:
                raise InsituUnusable(f"{self.insitu}: timestep {fr.step}: {exc}") from None
        elif fr.interactions is not None:
            if fr.grains is None or fr.grains.radius is None:
                raise AnalysisError("force correlations need contact points: grain dumps with radii")
            g, it = fr.grains, fr.interactions
            _set_diameter(corr, g)
            _fit_range(corr, fr.box, fr.step, self.assumed)
            corr.frame(fr.contacts.point, it.Fn if corr.force == "normal" else it.F, fr.box,
                       grains=grain_loads(g, it, corr.force))
        else:
            return
        self._steps.append(fr.step)

    def conclude(self, steps: list[int]) -> None:
        by_step = dict(zip(self._steps, self.corr.frames))
        self.corr.frames = [by_step[s] for s in steps if s in by_step]


class _ForceDistribution:
    """Reduction: P(F) (:class:`ForceHistogram`) of the contact forces, or of the in-situ
    records' counts. Forces are binned as they come unless a strain window decides later
    (``keep_frames``): then each frame's forces wait for :meth:`conclude`."""

    def __init__(self, corr: _Correlations | None, insitu, keep_frames: bool):
        self.corr_r, self.insitu, self.keep_frames = corr, insitu, keep_frames

    def prepare(self) -> None:
        self.hist = ForceHistogram()
        self._kept: dict[int, object] = {}

    def frame(self, fr: PairedFrame) -> None:
        corr = self.corr_r.corr if self.corr_r is not None else None
        if fr.record is not None:
            try:
                item = _force_counts(self.hist, fr.record, corr)
            except AnalysisError as exc:
                raise InsituUnusable(f"{self.insitu}: timestep {fr.step}: {exc}") from None
        elif fr.interactions is not None:
            it = fr.interactions
            item = it.Fn if (corr is None or corr.force == "normal") else it.F
        else:
            return
        if self.keep_frames:
            self._kept[fr.step] = item
        else:
            self._add(item)

    def _add(self, item) -> None:
        if isinstance(item, tuple):         # counts from an in-situ record
            self.hist.add_counts(*item)
        elif item is not None:
            self.hist.add(item)

    def conclude(self, steps: list[int]) -> None:
        for s in steps:
            if s in self._kept:
                self._add(self._kept[s])

#: the stress observables that are the contact stress's alone without grain velocities
STRESS_KEYS = ("mu", "P", "P_yy", "tau", "sigma_yx")


def _contact_stress_only(obs: dict, table: dict, missing: dict) -> None:
    """Without the kinetic stress the stress observables are the contact stress's: named
    mu_c, P_c, ... (never mu), in the summary and the frames table (docs/physics.md, Errors)."""
    for k in STRESS_KEYS:
        if k in obs:
            o = obs.pop(k)
            obs[k + "_c"] = {**o, "note": "; ".join(x for x in (o.get("note"), "contact stress only: the kinetic "
                                                                 "part is missing") if x)}
        if k in table:
            table[k + "_c"] = table.pop(k)
    missing["mu"] = ("the kinetic stress is missing (contacts without grain velocities): mu_c = tau_c/P_c is the "
                     "contact stress's, which is not mu")


def _set_diameter(corr, g) -> None:
    """The correlation's length unit: the mean diameter d of the first frame's grains (l_max, dl,
    l and xi are in d)."""
    if corr.frames or g is None or g.radius is None or not len(g.radius):
        return
    corr.d = float(2 * np.mean(g.radius))


def _fit_range(corr, box, step: int, assumed: dict) -> None:
    """The correlation range this frame allows: clipped at the first frame if it must be."""
    try:
        note = corr.fit_range(box, first=not corr.frames)
    except ValueError as exc:
        raise AnalysisError(f"step {step}: {exc}") from None
    if note:
        assumed["l_max"] = note


def _shell_sums(corr, record: dict, box, step: int, assumed: dict) -> dict:
    """A frame's correlation shell sums from its in-situ record, if they were made with the
    settings and the range this analysis uses (else an AnalysisError saying what differs)."""
    cs = record.get("corr")
    if cs is None or "error" in cs:
        raise AnalysisError("no correlation shell sums in the record"
                            + (f" ({cs['error']})" if cs else " (the run did not compute them)"))
    _fit_range(corr, box, step, assumed)
    want = {k: getattr(corr, k) for k in ("l_max", "dl", "sectors", "force", "unnormalised", "mode", "d")}
    have = {k: cs.get(k) for k in want}
    if have["d"] is not None and want["d"] and abs(have["d"] / want["d"] - 1) < 1e-9:
        have["d"] = want["d"]           # the same mean diameter, computed from the same radii
    if have != want:
        raise AnalysisError(f"correlation sums made with {have}, this analysis uses {want}")
    # the box of their minimum images must be the frame's (the tilt up to whole flips)
    lx, ly, lz, xy, xz, yz = cs.get("box") or (math.nan,) * 6
    dxy = xy - box.xy
    dxy -= box.lx * round(dxy / box.lx) if math.isfinite(dxy) else 0.0
    scale = max(box.lx, box.ly, box.lz if box.dimension == 3 else 0.0)
    off = max(abs(lx - box.lx), abs(ly - box.ly), abs(dxy),
              *((abs(lz - box.lz), abs(xz - box.xz), abs(yz - box.yz)) if box.dimension == 3 else ()))
    if not off <= 1e-12 * scale:
        raise AnalysisError(f"correlation sums made in a box {cs.get('box')} that is not the frame's "
                            f"({box.lx!r}, {box.ly!r}, xy {box.xy!r}): the box changed after the force "
                            "computation (control 'rate')")
    if "gs" not in cs or "r" not in cs:
        raise AnalysisError("correlation sums without the grain-centred ones (a record of an older version)")
    return {k: np.asarray(cs[k], dtype=float) for k in SUM_KEYS if k in cs}


def _force_counts(hist, record: dict, corr) -> tuple | None:
    """A frame's P(F) counts from its in-situ record, if binned as this analysis bins them."""
    pf = record.get("pf")
    if pf is None:
        raise AnalysisError("no P(F) counts in the record (the run did not compute them)")
    want = {**hist.settings, "force": corr.force if corr is not None else "normal"}
    have = {k: pf.get(k) for k in want}
    if have != want:
        raise AnalysisError(f"P(F) counts made with {have}, this analysis uses {want}")
    return (np.asarray(pf["lin"]), np.asarray(pf["log"]), int(pf["n"])) if pf["n"] else None


def _tilt_series(boxes: dict, steps=None) -> dict:
    steps = np.array(sorted(boxes) if steps is None else steps, dtype=np.int64)
    xy, lx, ly = (np.array([boxes[int(s)][k] for s in steps], dtype=float) for k in range(3))
    return {"step": steps, "xy": xy, "lx": lx, "ly": ly}


def _tilt_strain(boxes: dict, name: str):
    """(strain_of_step, note) from the frames' tilt, or (None, why not)."""
    if len(boxes) < 2:
        return None, "a single frame has no strain history"
    cols = _tilt_series(boxes)
    ts = TimeSeries({**cols, "time": cols["step"].astype(float)}, name)
    xy = ts.unwrapped_tilt()
    if np.any(np.abs(np.diff(xy)) > 0.25 * cols["lx"][1:]):
        return None, ("the tilt changes by more than L_x/4 between frames, so flips cannot be "
                      "undone reliably")
    if not np.any(np.diff(xy)):
        return None, "the box tilt does not change (no Lees-Edwards shear in these dumps)"
    strain = dict(zip(cols["step"].tolist(), ts.tilt_strain().tolist()))
    return (lambda s: strain[int(s)]), ("tilt strain: sum of d(xy)/L_y over the frames, flips undone, "
                                        f"zero at timestep {int(cols['step'][0])}")


def timestep_from_log(path: Path) -> float | None:
    """The ``timestep`` of a LAMMPS log, if it sets exactly one value; else an AnalysisError."""
    try:
        text = path.read_text(errors="replace")
    except OSError as exc:
        raise AnalysisError(f"{path}: cannot read ({exc.strerror})") from None
    values = set()
    for m in re.findall(r"^\s*timestep\s+(\S+)\s*$", text, re.M):
        try:
            values.add(float(m))
        except ValueError:   # a ${variable} line, echoed again with its value
            continue
    if not values:
        return None
    if len(values) > 1:
        raise AnalysisError(f"{path}: the log sets several timesteps ({', '.join(f'{v:g}' for v in sorted(values))}); "
                            "give --dt, or --shear-rate")
    return values.pop()


def _rate_from_tilt(steps, boxes: dict, dt, log, reader) -> tuple[float | None, str | None]:
    """The true shear rate over the analysed frames from the tilt and the timestep, if known."""
    source = "--dt" if dt is not None else None
    if dt is None:
        path = Path(log) if log is not None else Path(reader.paths[0]).parent / "log.lammps"
        if log is not None or path.exists():
            dt = timestep_from_log(path)
            source = str(path) if dt is not None else None
        if dt is None:
            return None, None if log is None else f"no timestep in {path}"
    if not (math.isfinite(float(dt)) and float(dt) > 0):
        raise AnalysisError(f"timestep dt = {dt} ({source}): expected a positive number")
    if len(steps) < 2:
        return None, "a single frame has no tilt history"
    cols = _tilt_series(boxes, steps)
    ts = TimeSeries({**cols, "time": cols["step"] * float(dt)}, "frames")
    return ts.true_shear_rate(), f"from the box tilt of the frames and dt = {float(dt):g} ({source})"


def analyse_rundir(rundir: str | Path, accept_degraded: bool = False) -> AnalysisResult:
    """Analyse a run directory written by ``shearcell run`` (refuses failed runs, and runs whose
    step was forced past the stable limit unless ``accept_degraded``: then the summary's
    ``stability`` says so)."""
    rundir = Path(rundir)
    meta = load_meta(rundir, accept_degraded)
    if meta.get("geometry") == "walls":     # the whole box holds walls: only the core is measured
        return walls_analysis(rundir)
    run_prov = run_provenance(rundir, meta)
    dv = meta["derived"]
    # LAMMPS writes grains.bin, YADE's deck grains.txt (the project's text dump)
    grains = next((rundir / n for n in ("grains.bin", "grains.txt") if (rundir / n).exists()), None)
    contacts = rundir / "contacts.txt"
    g = grains
    c = contacts if contacts.exists() else None
    lo, hi = meta["sampling_strain"][1], meta["sampling_strain"][2]
    whole = read_timeseries(rundir / "timeseries.txt")
    steady = steady_state(whole, lo, hi)
    if meta["scene"].get("loading", {}).get("protocol") == "pressure":
        steady = diluting(steady)
    lo = steady["window_start_strain"]
    ts = whole.window(lo, hi * (1 + 1e-9))
    rate = ts.true_shear_rate()
    ts_means = timeseries_means(ts, meta)   # the same (steady) window as the dump analysis
    # every run command's setup (segment boundaries) and every resume from a checkpoint
    setups = restart_effect(ts, [*meta.get("segment_ends", [])[:-1], *meta.get("restarts", [])])
    wanted = set(meta["scene"].get("observables", []))
    windows = collision_results(rundir, meta, rate) if "collisions" in wanted else None
    if g is None and c is None:
        # the scene asked for no dumps: the engine's time series is all there is
        obs = {k: {"value": ts_means[k], "se": ts_means[k + "_se"]} for k in ("mu", "P_yy", "P", "phi")}
        obs["gamma_dot"] = {"value": ts_means["gamma_dot_true"], "se": ts_means["gamma_dot_true_se"]}
        summary = {"run": meta["name"], "scene": meta["scene"], "source": "time series only",
                   "frames": {"read": 0, "dropped": 0}, "window": {"strain_first": lo, "strain_last": hi,
                                                                  "sampled_strain": hi - lo},
                   "observables": obs, "assumed": {}, "steady_state": steady,
                   "not_computed": {"all contact and grain observables": "the scene asked for no dumps"},
                   "cost": {"analysis_cpu_seconds": 0.0, "run_cpu_seconds": meta["cpu_seconds"]},
                   "run_setups": setups, "provenance": run_prov, "stability": meta.get("stability"),
                   "run_length": run_length(meta)}
        res = AnalysisResult(summary, {"strain": ts["strain"], "P_yy": ts["Pyy"], "mu": ts["mu"]})
        attach_collisions(res, windows)
        return res
    step0, dt, gdot = dv["steps_compress"], dv["dt"], dv["gamma_dot"]
    keep = lambda s: (s - step0) * dt * gdot >= lo - 1e-9   # noqa: E731
    common = dict(shear_rate=rate, dimension=meta["scene"]["dimension"],
                  strain_of_step=lambda s: (s - step0) * dt * gdot, name=meta["name"],
                  correlation=dict(meta["scene"].get("correlation", {})) if "correlations" in wanted else None,
                  force_distribution="force_distribution" in wanted, keep_step=keep, allow_unmatched=True,
                  extra={"source": "run", "scene": meta["scene"], "engine_version": meta["engine_version"],
                         "deck_sha256": meta["deck_sha256"]})
    # the contact sums: from the in-situ records when the run wrote them and they cover the
    # window's contact frames, else (and for re-analysis) from contacts.txt
    res, source, note = None, "dump", None
    if (rundir / "insitu.jsonl").exists() and g is not None:
        why = _insitu_unusable(rundir, meta)
        if why is None:
            try:
                res = analyse(g, None, insitu=rundir / "insitu.jsonl", insitu_steps=contact_steps(dv, keep), **common)
                source = "insitu"
            except InsituUnusable as exc:
                why = str(exc)
        if why is not None:
            if c is None:
                raise AnalysisError(f"{why}; and the run folder has no contacts.txt to read instead")
            note = f"insitu.jsonl not used: {why}; contacts.txt read instead"
            print(f"shearcell: warning: {rundir}: {note}", file=sys.stderr)
    if res is None:
        res = analyse(g, c, **common)
    else:
        run_prov = run_provenance(rundir, meta, names=INSITU_INPUTS)
    res.summary["contact_source"] = source
    if note:
        res.summary["contact_source_note"] = note
    _cost_columns(res, meta, lo, rundir)
    attach_collisions(res, windows)
    res.summary["shear_rate_source"] = "true rate from the tilt history (time series)"
    res.summary["steady_state"] = steady
    res.summary["stability"] = meta.get("stability")
    res.summary["run_setups"] = setups
    res.summary["run_length"] = run_length(meta)
    res.summary.setdefault("provenance", {}).update(run_prov, contact_source=source)
    res.summary["timeseries"] = ts_means
    res.summary["cost"]["run_cpu_seconds"] = meta["cpu_seconds"]
    res.summary["cost"]["analysis_fraction_of_run"] = (
        res.summary["cost"]["analysis_cpu_seconds"] / meta["cpu_seconds"] if meta["cpu_seconds"] else None)
    return res


def run_length(meta: dict) -> dict:
    """What set the sampled strain: 'fixed' (strain.sampling), or an adaptive run's targets, what
    ended it ('targets' or 'cap') and the relative errors reached at its last check (meta.json's
    ``adaptive``, written by the run side; docs/adaptive.md)."""
    a = meta.get("adaptive")
    if not a:
        return {"mode": "fixed"}
    return {"mode": "adaptive", "targets": a["targets"], "ended_by": a.get("ended_by"), "unmet": a.get("unmet", []),
            "reached": a.get("reached", {}), "sampled_strain": a.get("sampled_strain"),
            "sampling_min_strain": a["sampling_min_strain"], "sampling_max_strain": a["sampling_max_strain"],
            "checks": len(a.get("checks", []))}


#: the run files an analysis from the in-situ records reads (no contacts.txt)
INSITU_INPUTS = ("timeseries.txt", "grains.bin", "insitu.jsonl")


def contact_steps(derived: dict, keep=None) -> list[int]:
    """Timesteps of the run's contact frames (the contact dump's and the in-situ records'): the
    multiples of every_contacts from the first sampling step to the last, those ``keep`` allows."""
    e = int(derived["every_contacts"])
    first = -(-int(derived["step_sample0"]) // e) * e
    return [s for s in range(first, int(derived["step_end"]) + 1, e) if keep is None or keep(s)]


def _insitu_unusable(rundir: Path, meta: dict) -> str | None:
    """Why the run folder's insitu.jsonl cannot stand for its contact dump (None if it can, as
    far as the file goes: its records are checked as they are read)."""
    path = rundir / "insitu.jsonl"
    rec = meta.get("files", {}).get("insitu.jsonl")
    if rec is None:
        return f"{path}: not recorded in meta.json"
    now = file_record(path)
    if now != rec:
        return (f"{path}: changed after the run ({now['bytes']} bytes, sha256 {now['sha256'][:12]}...; the run "
                f"wrote {rec['bytes']} bytes, sha256 {rec['sha256'][:12]}...)")
    return None


def _stage_cpu(meta: dict, rundir: Path) -> tuple[float, float, str]:
    """(compression, shear) CPU seconds: the run's CPU split by LAMMPS's loop times of its two
    stages (log.lammps), or by step counts when the log does not have them."""
    dv, cpu = meta["derived"], meta["cpu_seconds"]
    steps_c = dv["steps_compress"]
    steps_s = dv["steps_prep"] + dv["steps_transient"] + dv["steps_sample"]
    log = rundir / "log.lammps"
    loops = [(lp.seconds, lp.steps) for lp in lammps_log.loops(log.read_text(errors="replace"))] if log.exists() else []
    if len(loops) >= 2 and loops[0][1] == steps_c and sum(n for _, n in loops[1:]) == steps_s:
        t_c, t_s = loops[0][0], sum(t for t, _ in loops[1:])
        if t_c + t_s > 0:
            return cpu * t_c / (t_c + t_s), cpu * t_s / (t_c + t_s), "LAMMPS loop times of the two stages"
    total = steps_c + steps_s
    return cpu * steps_c / total, cpu * steps_s / total, "in proportion to the stages' steps"


def _cost_columns(res: AnalysisResult, meta: dict, window_start: float, rundir: Path | None = None) -> None:
    """Sampled strain and shear-stage CPU seconds for each prefix of error_vs_strain.

    CPU seconds to reach the end of a prefix = the shear stage's CPU seconds (preparation and
    transient included: the cost a user pays to get there) times the fraction of its strain done
    by then; the compression's CPU seconds are reported apart (``cost``).
    """
    ev = res.curves.get("error_vs_strain")
    if not ev or "strain" not in res.table or not len(ev.get("frames", [])):
        return
    dv = meta["derived"]
    s = res.table["strain"]
    spacing = float(np.median(np.diff(s))) if len(s) > 1 else 0.0
    end_strain = s[ev["frames"].astype(int) - 1] + spacing
    ev["sampled_strain"] = end_strain - window_start
    cpu_c, cpu_s, how = _stage_cpu(meta, Path(rundir) if rundir else Path("."))
    shear_strain = (dv["steps_prep"] + dv["steps_transient"] + dv["steps_sample"]) * dv["gamma_dot"] * dv["dt"]
    ev["cpu_seconds"] = cpu_s * np.minimum(end_strain / shear_strain, 1.0)
    per_strain = cpu_s / shear_strain
    res.summary["cost"].update(cpu_seconds_compression=cpu_c, cpu_seconds_shear=cpu_s,
                               cpu_seconds_per_strain=per_strain,
                               cpu_seconds_before_window=per_strain * window_start, cpu_split=how)


STEADY_SERIES = ("Pyy", "mu", "phi", "T")


def steady_state(ts, scene_start: float, end: float) -> dict:
    """Where the steady window starts, and whether the run has one.

    The transient end is the latest MSER truncation (:func:`stats.transient_end`) of the P_yy,
    mu, phi and T series from the start of shear; the window starts there or at the scene's
    sampling start, whichever is later. The run is steady unless one of those series drifts over
    the window (:func:`stats.drift`: a linear change beyond 4 standard errors and 2 %).
    """
    whole = ts.window(0.0, end * (1 + 1e-9))
    s = whole["strain"]
    detected = 0.0
    for k in STEADY_SERIES:
        if k in whole.columns and len(s) >= 8:
            detected = max(detected, float(s[transient_end(whole[k])]))
    start = max(scene_start, detected)
    if start >= end:
        start = scene_start
    win = ts.window(start, end * (1 + 1e-9))
    drifts = {}
    for k in STEADY_SERIES:
        if k in win.columns:
            d = drift(win["strain"], win[k])
            drifts[k] = {"change_over_window": d.change, "se_of_mean": d.se_mean, "drifting": d.drifting}
    bad = [k for k, d in drifts.items() if d["drifting"]]
    verdict = "steady" if not bad else "no steady state: drift in " + ", ".join(bad)
    return {"verdict": verdict, "steady": not bad, "window_start_strain": start,
            "scene_window_start_strain": scene_start, "detected_transient_end_strain": detected,
            "window_end_strain": end, "drift": drifts}


def diluting(steady: dict) -> dict:
    """Under an imposed P, a drift of phi downwards is named: the flow dilutes without limit (above
    the largest I of a steady flow of these grains, I_max: shearcell check bounds it)."""
    d = steady["drift"].get("phi")
    if steady["steady"] or not d or not d["drifting"] or d["change_over_window"] >= 0:
        return steady
    return {**steady, "verdict": steady["verdict"] + (
        f" (phi falls by {-d['change_over_window']:.2g} over the window: under the imposed P the flow dilutes "
        "without limit, as it does above the largest inertial number I_max of a steady flow of these grains; "
        "see shearcell check, and study such flows at fixed packing: protocol 'volume' with loading.nu)")}


def parse_columns(spec: str | None) -> dict[str, str]:
    """'ftx=c_pc[5],fty=c_pc[6]' -> {'ftx': 'c_pc[5]', 'fty': 'c_pc[6]'}."""
    out: dict[str, str] = {}
    if not spec:
        return out
    for part in spec.split(","):
        if "=" not in part:
            raise AnalysisError(f"--columns: {part!r} is not CANONICAL=NAME")
        k, v = (s.strip() for s in part.split("=", 1))
        if not k or not v:
            raise AnalysisError(f"--columns: {part!r} is not CANONICAL=NAME")
        out[k] = v
    return out
