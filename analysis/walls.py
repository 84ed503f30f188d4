"""Analysis of a walls run: profiles across the gap, the homogeneous core, observables in the core.

One pass over the grain and contact frames (matched by timestep, the same readers as every run:
LIGGGHTS's ``compute pair/gran/local`` dump is read through a column mapping, its branch vectors
rebuilt from the grain frame by the minimum image in x (and z)). In each frame:

- the wall surfaces y_b, y_t are the mean y of each wall's innermost row (ids from meta.json);
- the gap [y_b, y_t] is cut into n_bins = round(h0 / walls.bin_width) bins (h0: the gap at shear
  start), the same number in every frame, so profiles average bin by bin;
- only flowing grains (ids 1..n_flow) and their contacts enter: the wall layers are excluded;
- per bin (analysis/profiles.py): grain volume share, mass, momentum, grain count (by centre),
  contact count, contact stress sum sum F_a l_b and kinetic stress sum (velocities relative to the
  bin's mean), and the moments of F_y and l_x for C.

The core is the set of bins farther than a margin from both surfaces: ``walls.core_margin`` from the
scene, else found from the time-averaged phi profile (:func:`profiles.core_from_phi`, tolerance
max(PHI_TOLERANCE, 3 standard errors of each bin), at least 2 d). In the core (docs/physics.md definitions): phi, sigma, P, tau, mu, Z (contacts
on core grains over core grains), C (Pearson of F_y and l_x over the contacts on core grains), the
local shear rate gdot (mass-weighted linear fit of the core's v_x profile) and I = gdot d sqrt(rho/P);
when the scene asks for them (opt-in, as every observable), f and beta ('decomposition': F_y and l_x
pooled over the core's contacts, :func:`pooled_core`), A ('accelerations': |a| = |F|/m of the grains
centred in the core) and P(F/<F>) ('force_distribution': the normal forces of the pairs whose contact
point lies in the core, :class:`.correlations.ForceHistogram`, the Lees-Edwards analysis's).
Errors: the larger of the reblocking error (analysis/stats.py) and the spread of N_BLOCKS_C
contiguous block means (short walls runs correlate over a good part of their window: the gap and
the wall breathe, and reblocking alone came out too small in repeated runs); C (a ratio of pooled
sums) and f, beta, A from N_BLOCKS_C contiguous blocks of frames; P(F)'s tail as the Lees-Edwards one.
"""
from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .errors import AnalysisError
from .observables import contacts as contacts_of, grain_volumes, grains_from_frame, interactions_from_frame
from .profiles import core_from_phi, frame_profiles, linear_rate, slab_shares
from .correlations import ForceHistogram
from .frames import FrameLoop
from .readers import DumpReader
from .results import AnalysisResult, histogram_outputs, jsonable
from .stats import blocking

#: column mapping of LIGGGHTS's contact dump (compute pair/gran/local id force_normal force_tangential):
#: id1 id2 periodic-flag fn (on id1) ft (on id1); no dx: branch vectors come from the grain frame
LIGGGHTS_CONTACT_COLUMNS = {"id1": "c_pair_gran[1]", "id2": "c_pair_gran[2]",
                            "fnx": "c_pair_gran[4]", "fny": "c_pair_gran[5]", "fnz": "c_pair_gran[6]",
                            "ftx": "c_pair_gran[7]", "fty": "c_pair_gran[8]", "ftz": "c_pair_gran[9]"}
CONTACT_COLUMNS = {"lammps": {}, "liggghts": LIGGGHTS_CONTACT_COLUMNS}
#: phi tolerance of the automatic core: from each wall, the core starts at the first bin whose
#: time-averaged phi (smoothed over 3 bins) is within max(PHI_TOLERANCE, 3 standard errors of that
#: bin's frame-to-frame mean) of the central median
PHI_TOLERANCE = 0.03
N_BLOCKS_C = 8


def contact_reader(path, engine: str) -> DumpReader:
    """The contact dump of either engine, read by the one DumpReader through a column mapping."""
    required = ("id1", "id2", "fnx", "fny", "ftx", "fty") + (("dx", "dy") if engine == "lammps" else ())
    return DumpReader(path, kind="entries", required=required, columns=CONTACT_COLUMNS[engine])


def walls_frame(gf, cf, walls: dict, n_bins: int, D: int, force_distribution: bool = False) -> dict:
    """Per-bin extensive sums of one frame (see the module docstring); with ``force_distribution``
    also each pair's normal force magnitude and the bin of its contact point."""
    g = grains_from_frame(gf)
    it = interactions_from_frame(cf, gf.box, g) if cf is not None else None
    n, nb, nr = walls["n_flow"], walls["n_bottom"], walls["n_row"]
    ids = g.ids
    y = g.x[:, 1]
    yb = float(y[(ids > n) & (ids <= n + nr)].mean())
    yt = float(y[(ids > n + nb) & (ids <= n + nb + nr)].mean())
    edges = np.linspace(yb, yt, n_bins + 1)
    flow = ids <= n
    rec = {"step": gf.step, "y_bottom": yb, "y_top": yt}
    Fl = cy = None
    if it is not None:
        c = contacts_of(g, it)
        on_flow = flow[c.grain]
        Fl = c.F[on_flow][:, :, None] * c.l[on_flow][:, None, :]
        cy = y[c.grain[on_flow]]
        kc = np.searchsorted(edges, cy, side="right") - 1
        ok = (kc >= 0) & (kc < n_bins)
        rec["n_contacts"] = np.bincount(kc[ok], minlength=n_bins)
        Fy, lx = c.F[on_flow][ok, 1], c.l[on_flow][ok, 0]
        rec["moments"] = np.stack([np.bincount(kc[ok], weights=w, minlength=n_bins)
                                   for w in (Fy, Fy * Fy, lx, lx * lx, Fy * lx)], axis=1)
        if force_distribution:
            rec["pair_F"] = np.linalg.norm(it.Fn, axis=1)
            rec["pair_bin"] = np.searchsorted(edges, c.point[:, 1], side="right") - 1
    if g.f is not None:         # |a| of flowing grains, binned by centre
        a = np.linalg.norm(g.f[flow] / g.mass[flow][:, None], axis=1)
        ka = np.searchsorted(edges, y[flow], side="right") - 1
        ok = (ka >= 0) & (ka < n_bins)
        rec["acc"] = np.stack([np.bincount(ka[ok], weights=w, minlength=n_bins)
                               for w in (np.ones(ok.sum()), a[ok], a[ok] ** 2)], axis=1)
    p = frame_profiles(y[flow], g.radius[flow], g.mass[flow], g.v[flow] if g.v is not None else None,
                       edges, walls["area"], D, cy, Fl)
    shares = slab_shares(y[flow], g.radius[flow], edges, D)
    vol = shares.sum(axis=1)                    # 0 for a grain wholly inside a wall's layers
    w = shares * (g.mass[flow] / np.where(vol > 0, vol, 1.0))[:, None]
    rec.update(V=p["V"], vol=shares.sum(axis=0), mass=w.sum(axis=0),
               momentum=(w * g.v[flow][:, 0][:, None]).sum(axis=0), n_grains=p["n_grains"],
               sigV=p["sigma"] * p["V"][:, None, None], y=p["y"], phi=p["phi"], vx=p["vx"],
               d_mean=float(2 * g.radius[flow].mean()),
               rho=float(g.mass[flow][vol > 0].sum() / grain_volumes(g.radius[flow][vol > 0], D).sum()))
    return rec


def core_values(rec: dict, core: np.ndarray, D: int) -> dict:
    """Observables of one frame's core bins."""
    V = rec["V"][core].sum()
    sig = rec["sigV"][core].sum(axis=0) / V
    P = -(sig[0, 0] + sig[1, 1]) / 2
    tau = (sig[0, 1] + sig[1, 0]) / 2
    y, m = rec["y"][core], rec["mass"][core]
    full = m > 0
    _, gdot = linear_rate(y[full], rec["momentum"][core][full] / m[full], m[full])
    out = {"phi": rec["vol"][core].sum() / V, "P": P, "tau": tau, "mu": tau / P, "P_yy": -sig[1, 1],
           "gamma_dot": gdot, "I": gdot * rec["d_mean"] * math.sqrt(rec["rho"] / P) if P > 0 else math.nan,
           "gap": rec["y_top"] - rec["y_bottom"]}
    if "n_contacts" in rec:
        out["Z"] = rec["n_contacts"][core].sum() / max(1, rec["n_grains"][core].sum())
        out["n_c"] = rec["n_contacts"][core].sum() / V
        out["moments"] = np.concatenate([[rec["n_contacts"][core].sum()], rec["moments"][core].sum(axis=0)])
    if "acc" in rec:
        out["acc"] = rec["acc"][core].sum(axis=0)
    out["d"], out["rho"] = rec["d_mean"], rec["rho"]
    return out


def pooled_core(per: list[dict], D: int) -> dict:
    """f, beta and A of a run of frames' core values (docs/physics.md, as analysis/summary.py):
    f = dF_y / (P d^(D-1)), beta = (dl_x / d) n_c d^D C, A = delta_a / (P / (rho d)), with dF_y,
    dl_x, C pooled over the core's contacts and delta_a over its grains' |a| (all frames), P, n_c,
    d, rho the frames' means."""
    P = float(np.mean([p["P"] for p in per]))
    d = float(np.mean([p["d"] for p in per]))
    out = {}
    if "moments" in per[0]:
        n, sa, saa, sb, sbb, _ = np.sum([p["moments"] for p in per], axis=0)
        dF = math.sqrt(max(saa / n - (sa / n) ** 2, 0.0))
        dl = math.sqrt(max(sbb / n - (sb / n) ** 2, 0.0))
        C = pearson(np.sum([p["moments"] for p in per], axis=0))
        out["f"] = dF / (P * d ** (D - 1))
        out["beta"] = (dl / d) * float(np.mean([p["n_c"] for p in per])) * d ** D * C
    if "acc" in per[0]:
        n, s1, s2 = np.sum([p["acc"] for p in per], axis=0)
        delta_a = math.sqrt(max(s2 / n - (s1 / n) ** 2, 0.0))
        out["A"] = delta_a / (P / (float(np.mean([p["rho"] for p in per])) * d))
    return out


def _block_se(x: np.ndarray, n_blocks: int = N_BLOCKS_C) -> float:
    """Standard error of the mean from n_blocks contiguous blocks (the spread of block means)."""
    means = [b.mean() for b in np.array_split(x, n_blocks) if len(b)]
    return float(np.std(means, ddof=1) / math.sqrt(len(means))) if len(means) > 1 else math.nan


def pearson(m: np.ndarray) -> float:
    """C from pooled sums (n, sum a, sum a^2, sum b, sum b^2, sum ab)."""
    n, sa, saa, sb, sbb, sab = m
    cov = sab / n - sa * sb / n ** 2
    return float(cov / math.sqrt((saa / n - (sa / n) ** 2) * (sbb / n - (sb / n) ** 2)))


def analyse_walls(rundir: str | Path, core_margin: float | str | None = "scene") -> dict:
    """Profiles and core observables of a complete walls run (mean, standard error per quantity).
    ``core_margin``: "scene" (the scene's walls.core_margin, else found from the phi profile),
    None (found from the phi profile) or a distance in d."""
    return _measure(rundir, core_margin)[0]


class _WallsFrames:
    """Reduction of the frame loop: :func:`walls_frame` of every sampled frame, in time order."""

    def __init__(self, walls: dict, n_bins: int, D: int, force_distribution: bool):
        self.args = (walls, n_bins, D, force_distribution)

    def prepare(self) -> None:
        self._by_step: dict[int, dict] = {}

    def frame(self, fr) -> None:
        self._by_step[fr.step] = walls_frame(fr.grain_frame, fr.contact_frame, *self.args)

    def conclude(self, steps: list[int]) -> None:
        self.frames = [self._by_step[s] for s in steps]


def _measure(rundir: str | Path, core_margin: float | str | None = "scene") -> tuple[dict, list[dict], np.ndarray, dict]:
    """(:func:`analyse_walls`'s result, each sampled frame's core values, their timesteps, curve tables)."""
    rundir = Path(rundir)
    meta = json.loads((rundir / "meta.json").read_text())
    if meta.get("geometry") != "walls" or meta.get("status") != "ok":
        raise AnalysisError(f"{rundir}: not a complete walls run (meta.json geometry/status)")
    walls, scene, engine = meta["walls"], meta["scene"], meta["engine"]
    D = int(scene["dimension"])
    h0 = float((rundir / "shear_start.txt").read_text().split()[0])
    width = float(scene["walls"]["bin_width"])
    n_bins = max(3, int(round(h0 / width)))
    grain_file = rundir / ("grains.bin" if (rundir / "grains.bin").exists() else "grains.txt")
    gr = DumpReader(grain_file, kind="atoms", required=("id", "x", "y", "radius", "mass", "vx", "vy"))
    cr = contact_reader(rundir / "contacts.txt", engine) if (rundir / "contacts.txt").exists() else None
    step0 = meta["derived"]["step_sample0"] - 1
    wanted = set(scene.get("observables", []))
    pf = "force_distribution" in wanted and cr is not None
    reduction = _WallsFrames(walls, n_bins, D, pf)
    loop = FrameLoop(gr, cr, name=str(rundir), in_window=lambda step: step >= step0, allow_unmatched=True)
    report = loop.run([reduction])
    loop.conclude([reduction], sorted(report.steps))
    frames = reduction.frames
    if len(frames) < 4:
        raise AnalysisError(f"{rundir}: {len(frames)} sampled frames; at least 4 are needed")
    mean_y = np.mean([f["y"] - f["y_bottom"] for f in frames], axis=0)
    mean_phi = np.mean([f["phi"] for f in frames], axis=0)
    mean_vx = np.nanmean([f["vx"] for f in frames], axis=0)
    h = float(np.mean([f["y_top"] - f["y_bottom"] for f in frames]))
    given = scene["walls"].get("core_margin") if core_margin == "scene" else core_margin
    se_phi = np.std([f["phi"] for f in frames], axis=0, ddof=1) / math.sqrt(len(frames))
    tol = np.maximum(PHI_TOLERANCE, 3 * se_phi)
    margin = float(given) if given is not None else core_from_phi(mean_y, mean_phi, 0.0, h, tol)
    core = (mean_y > margin) & (mean_y < h - margin)
    if core.sum() < 2:
        raise AnalysisError(f"{rundir}: the core (margin {margin:.3g} d from each wall) holds fewer than 2 bins "
                            f"of the gap h = {h:.3g} d; give a smaller walls.core_margin or a taller gap")
    per = [core_values(f, core, D) for f in frames]
    result = {"engine": engine, "engine_version": meta.get("engine_version"), "inertia": meta.get("inertia"),
              "dimension": D, "frames": len(frames), "core_margin": margin,
              "core_margin_from": "scene" if given is not None else "phi profile",
              "core_bins": int(core.sum()), "n_bins": n_bins, "gap": h}
    for key in ("mu", "phi", "P", "P_yy", "tau", "gamma_dot", "I", "Z", "gap"):
        if key in per[0]:
            x = np.array([p[key] for p in per])
            b = blocking(x)
            se_blocks = _block_se(x)
            result[key] = {"value": b.mean, "se": max(b.se, se_blocks), "se_reblocking": b.se,
                           "se_blocks": se_blocks, "plateau": b.plateau}
    if "moments" in per[0]:
        mom = np.array([p["moments"] for p in per])
        blocks = np.array_split(mom, N_BLOCKS_C)
        cb = [pearson(b.sum(axis=0)) for b in blocks if len(b)]
        result["C"] = {"value": pearson(mom.sum(axis=0)), "se": float(np.std(cb, ddof=1) / math.sqrt(len(cb))),
                       "plateau": None}
    # opt-in (the scene's observables): f, beta ('decomposition'), A ('accelerations'), each with
    # the spread of N_BLOCKS_C contiguous blocks of frames as its error
    keys = ({"f", "beta"} if "decomposition" in wanted else set()) | ({"A"} if "accelerations" in wanted else set())
    curves = {}
    if keys:
        whole = pooled_core(per, D)
        blocks = [pooled_core(b, D) for b in np.array_split(np.array(per, dtype=object), N_BLOCKS_C) if len(b)]
        for k in sorted(keys & set(whole)):
            vals = [b[k] for b in blocks]
            result[k] = {"value": whole[k], "se": float(np.std(vals, ddof=1) / math.sqrt(len(vals))), "plateau": None}
    if pf:          # P(F/<F>) of the pairs whose contact point lies in the core (analysis/correlations.py)
        hist = ForceHistogram()
        for f in frames:
            inside = (f["pair_bin"] >= 0) & (f["pair_bin"] < n_bins)
            hist.add(f["pair_F"][inside][core[f["pair_bin"][inside]]])
        if hist.n:
            tail, result["force_distribution"], curves["force_distribution"] = histogram_outputs(hist)
            result["PF_tail_decay"] = {"value": tail["value"], "se": tail["se"], "plateau": tail["plateau"],
                                       "note": tail["note"]}
    sig = np.mean([f["sigV"] / f["V"][:, None, None] for f in frames], axis=0)
    P_prof = -(sig[:, 0, 0] + sig[:, 1, 1]) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        gd = np.gradient(mean_vx, mean_y)
        result["profiles"] = {"y": mean_y.tolist(), "phi": mean_phi.tolist(), "vx": mean_vx.tolist(),
                              "P": P_prof.tolist(), "tau": ((sig[:, 0, 1] + sig[:, 1, 0]) / 2).tolist(),
                              "gamma_dot": gd.tolist(),
                              "I": (gd * frames[0]["d_mean"] / np.sqrt(np.where(P_prof > 0, P_prof, np.nan))).tolist(),
                              "core": core.tolist()}
    result["cpu_seconds"] = meta.get("cpu_seconds")
    return result, per, np.array([f["step"] for f in frames], dtype=np.int64), curves


#: walls.json's core quantities that are the Lees-Edwards summary's observables of the same name
#: (docs/physics.md definitions), measured in the core: the sweep table's columns for walls runs
CORE_OBSERVABLES = ("mu", "I", "phi", "Z", "C", "P", "P_yy", "tau", "gamma_dot", "f", "beta", "A", "PF_tail_decay")
#: per-frame core series whose drift over the window makes a walls run not steady
STEADY_SERIES = ("mu", "P_yy", "phi", "gap")
#: what the walls analysis measures (the scene's other observables are reported as not computed)
MEASURED = {"rheology", "structure", "decomposition", "accelerations", "force_distribution"}


def walls_analysis(rundir: str | Path):
    """A walls run's analysis in the form of every run's (:class:`.driver.AnalysisResult`: the
    summary.json the sweep table reads, frames.parquet, and walls.json with the profiles).

    The summary's observables are the core's (:func:`analyse_walls`) under the Lees-Edwards
    names; ``region`` and ``observables_from`` say they come from the core. Steady state: a
    drift (:func:`.stats.drift`, as Lees-Edwards runs) of the core's mu, P_yy, phi or of the gap
    over the scene's sampling window (no transient detection: the window is the scene's).
    """
    import time
    from .stats import drift
    from .tables import engine_cost, load_meta, run_provenance
    t0 = time.process_time()
    rundir = Path(rundir)
    meta = load_meta(rundir)
    res, per, steps, curves = _measure(rundir)
    dv = meta["derived"]
    strain = (steps - dv["steps_compress"]) * dv["dt"] * dv["gamma_dot"]
    spacing = float(np.median(np.diff(strain))) if len(strain) > 1 else 0.0
    obs = {}
    for k in CORE_OBSERVABLES:
        if k in res:
            v = res[k]
            obs[k] = {"value": v["value"], "se": v["se"], "plateau": v.get("plateau")}
            if v.get("note"):
                obs[k]["note"] = v["note"]
            elif v.get("plateau") is False:
                obs[k]["note"] = "no reblocking plateau: the error may be a lower bound"
    table = {"step": steps, "strain": strain}
    for k in per[0]:
        if k not in ("moments", "acc"):
            table[k] = np.array([p[k] for p in per], dtype=float)
    if "moments" in per[0]:
        table["C"] = np.array([pearson(p["moments"]) for p in per])
    drifts = {}
    for k in STEADY_SERIES:
        if k in table:
            d = drift(strain, table[k])
            drifts[k] = {"change_over_window": d.change, "se_of_mean": d.se_mean, "drifting": d.drifting}
    bad = [k for k, d in drifts.items() if d["drifting"]]
    lo, hi = float(strain[0]), float(strain[-1])
    region = (f"core ({res['core_margin']:.3g} d from each wall, {res['core_margin_from']}; "
              f"{res['core_bins']} of {res['n_bins']} bins)")
    wanted = set(meta["scene"].get("observables", []))
    cost = engine_cost(rundir)
    summary = {
        "run": meta["name"], "scene": meta["scene"], "source": "run", "geometry": "walls",
        "engine": res["engine"], "engine_version": meta["engine_version"], "inertia": res["inertia"],
        "deck_sha256": meta["deck_sha256"], "region": region, "observables_from": "core",
        "walls": {k: res[k] for k in ("core_margin", "core_margin_from", "core_bins", "n_bins")},
        "frames": {"read": len(per), "dropped": 0},
        "window": {"strain_first": lo, "strain_last": hi, "sampled_strain": hi - lo + spacing},
        "observables": obs, "assumed": {},
        "not_computed": {k: ("the walls analysis measures mu, I, phi, Z, C, P, P_yy, tau, gamma_dot, f, beta, A "
                             "and P(F) in the core only") for k in sorted(wanted - MEASURED)},
        "steady_state": {"verdict": "steady" if not bad else "no steady state: drift in " + ", ".join(bad),
                         "steady": not bad, "window_start_strain": lo, "scene_window_start_strain": lo,
                         "detected_transient_end_strain": None, "window_end_strain": hi, "drift": drifts},
        "run_setups": {"setup_steps": [], "matters": False},
        "cost": {"analysis_cpu_seconds": time.process_time() - t0, "run_cpu_seconds": meta["cpu_seconds"],
                 **cost},
        "provenance": run_provenance(rundir, meta),
    }
    if "force_distribution" in res:
        summary["force_distribution"] = res["force_distribution"]
    text = json.dumps(jsonable(res), indent=2) + "\n"
    return AnalysisResult(summary, table, curves, texts={"walls.json": text})


def main(argv=None) -> int:
    """``python -m shearcell.analysis.walls RUN [RUN ...]``: the run's analysis (as ``shearcell analyse
    RUN``: walls.json, summary.json, frames.parquet, each under a temp name, then renamed, the
    manifest last) and print the core's observables; an expected failure prints one line, no traceback."""
    import argparse
    import sys
    ap = argparse.ArgumentParser(prog="python -m shearcell.analysis.walls", description=__doc__.split("\n")[0])
    ap.add_argument("runs", nargs="+")
    args = ap.parse_args(argv)
    for run in args.runs:
        from .tables import RunNotUsable
        try:
            walls_analysis(run).write(run)      # walls.json with summary.json, frames.parquet, manifest
        except (AnalysisError, RunNotUsable, OSError, ValueError) as exc:
            print(f"error: {exc}", file=sys.stderr)
            return 1
        out = Path(run) / "walls.json"
        res = json.loads(out.read_text())
        core = ", ".join(f"{k} = {res[k]['value']:.4g} +- {res[k]['se']:.2g}" for k in ("mu", "phi", "Z", "C", "I")
                         if k in res)
        print(f"{out}: {res['engine']} ({res['inertia']} inertia), core {res['core_margin']:.3g} d from each wall "
              f"({res['core_margin_from']}): {core}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
