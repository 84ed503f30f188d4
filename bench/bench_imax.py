"""I_max: the largest inertial number a steady simple shear reaches, from fixed-volume runs.

At a fixed shear rate the pressure of a sheared granular flow diverges both at jamming and as
phi -> 0 (a dilute gas: T ~ (gamma_dot l)^2 with the mean free path l ~ d/phi, so P ~ rho
gamma_dot^2 d^2 / (phi (1 - e^2))), so I = gamma_dot d / sqrt(P_yy/rho) has a maximum I_max over
nu. Under an imposed P a flow asked for I > I_max has no steady state, and on the dilute side of
the maximum (dI/dnu > 0) a box that dilates at fixed gamma_dot has a higher P, which the barostat
answers by dilating further: that branch is unstable under a barostat. Each
case is a real fixed-volume run (protocol 'volume') analysed like any other; I is measured from
the sampled P_yy with its blocked standard error. Materials span the dissipation: I_max grows with
it (dilute limit I ~ sqrt(phi (1 - e^2))), so the most dissipative grains bound it.

    python bench/bench_imax.py [--config config/stability.yaml] [--only NAME] [--resummarise]

Writes bench/results/imax.json.
"""
from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from common import OUT, RESULTS, clear_run_folder, record  # noqa: E402

from shearcell.analysis.driver import analyse_rundir  # noqa: E402
from shearcell.run import RunFailed, run_scene  # noqa: E402
from shearcell.scene import Scene, load_yaml  # noqa: E402
from shearcell.sweep import deep_merge  # noqa: E402

REPO = Path(__file__).resolve().parents[1]




def one(scene: Scene, outdir: Path) -> dict:
    clear_run_folder(outdir)
    t0 = time.monotonic()
    try:
        meta = run_scene(scene, outdir)
    except RunFailed as exc:
        return {"status": "stopped", "reason": str(exc), "wall_seconds": time.monotonic() - t0}
    s = analyse_rundir(outdir).summary
    o = s["observables"]
    pyy, pyy_se = o["P_yy"]["value"], o["P_yy"]["se"]
    g = scene.gamma_dot
    I = g * math.sqrt(1.0 / pyy) if pyy > 0 else math.nan
    return {"status": "ok", "steady_verdict": s["steady_state"]["verdict"], "P_yy": pyy, "P_yy_se": pyy_se,
            "I": I, "I_se": 0.5 * I * pyy_se / pyy if pyy > 0 else math.nan,
            "mu": o["mu"]["value"], "mu_se": o["mu"]["se"], "T": o.get("T", {}).get("value"),
            "cpu_seconds": meta["cpu_seconds"], "wall_seconds": time.monotonic() - t0}


def maximum(rows: list[dict], nus: list[float]) -> dict:
    """I_max over the steady flows only (a drifting run has no I of its own), and where."""
    ok = [r for r in rows if r["status"] == "ok" and math.isfinite(r["I"]) and r["steady_verdict"] == "steady"]
    top = max(ok, key=lambda r: r["I"]) if ok else None
    return {"I_max": top["I"] if top else None, "I_max_se": top["I_se"] if top else None,
            "nu_at_I_max": top["nu"] if top else None,
            "interior_maximum": bool(top) and top["nu"] not in (min(nus), max(nus))}


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", default=str(REPO / "config" / "stability.yaml"))
    ap.add_argument("--out", default=str(OUT / "imax"))
    ap.add_argument("--only", default=None, help="one material by name")
    ap.add_argument("--record", default="imax", help="result name (bench/results/NAME.json)")
    ap.add_argument("--resummarise", action="store_true", help="run nothing: recompute the maxima of the result")
    args = ap.parse_args()
    c = load_yaml(args.config)["imax"]
    out = Path(args.out)
    old = RESULTS / f"{args.record}.json"
    keep = old.exists() and (args.only or args.resummarise)
    materials = json.loads(old.read_text())["materials"] if keep else {}
    for name, over in c["materials"].items():
        if args.resummarise or (args.only and name != args.only):
            continue
        rows = []
        nus = over.get("nu", c["nu"])          # a material may sample nu more finely
        scene_over = {k: v for k, v in over.items() if k != "nu"}
        for nu in nus:
            s = Scene.from_dict(deep_merge(deep_merge(c["scene"], scene_over), {"loading": {"nu": nu}}))
            r = {"nu": nu, **one(s, out / f"{name}_nu{nu:g}")}
            rows.append(r)
            print(name, r, flush=True)
        materials[name] = {"over": over, "rows": rows}
    envelope: dict[str, float] = {}
    for m in materials.values():
        m.update(maximum(m["rows"], m["over"].get("nu", c["nu"])))
        e = str(deep_merge(c["scene"], {k: v for k, v in m["over"].items() if k != "nu"})["contact"]["e"])
        if m["I_max"] is not None:
            envelope[e] = max(envelope.get(e, 0.0), m["I_max"])
    # the bound shearcell.check uses (I_MAX_MEASURED): the largest steady I over mu_p at each e
    record(args.record, {"scene": c["scene"], "nu": c["nu"], "materials": materials,
                         "I_max_envelope_by_e": envelope})
    return 0


if __name__ == "__main__":
    sys.exit(main())
