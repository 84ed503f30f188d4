"""Command line: ``shearcell validate|check|deck|run|sweep|tabulate|analyse``.

Expected failures (bad scene, refused deck, failed run, unusable files) print one clear message
and exit non-zero, without a traceback.
"""
from __future__ import annotations

import argparse
import sys
from pathlib import Path

from .cli_analyse import add_analyse_parser


def _cmd_validate(args) -> int:
    from .scene import Scene
    for path in args.scenes:
        s = Scene.from_file(path)
        print(f"{path}: ok ({s.dimension}D, N = {s.N}, protocol {s.protocol}, "
              f"gamma_dot = {s.gamma_dot:.6g}, dt = {s.dt:.6g})")
    return 0


def _cmd_deck(args) -> int:
    from .deck import render
    from .scene import Scene
    scene = Scene.from_file(args.scene)
    deck = render(scene, allow_unsafe_dt=args.unsafe_dt)
    path = deck.write(args.output, "in.shear")
    print(f"{path} (sha256 {deck.sha256[:12]}; writes {', '.join(deck.outputs)})")
    return 0


def _cmd_run(args) -> int:
    from .run import RunInterrupted, run_scene
    from .scene import Scene
    scene = Scene.from_file(args.scene)
    try:
        meta = run_scene(scene, args.output, np=args.np, timeout=args.timeout or None,
                         allow_unsafe_dt=args.unsafe_dt, walltime=args.walltime or None,
                         launcher=args.launcher, force=args.force, insitu=True if args.insitu else None)
    except RunInterrupted as exc:
        print(f"shearcell: {exc}", file=sys.stderr)
        return exc.exit_code
    if meta.get("already_complete"):
        print(f"{args.output}: already complete (same scene and deck); nothing to do")
        return 0
    resumed = f", resumed at step(s) {', '.join(map(str, meta['restarts']))}" if meta["restarts"] else ""
    print(f"{args.output}: ok, {meta['engine_version']}, {meta['mpi_ranks']} rank(s) ({meta['launcher']}), "
          f"{meta['cpu_seconds']:.1f} CPU s, {meta['wall_seconds']:.1f} wall s in "
          f"{len(meta['sessions'])} session(s){resumed}")
    a = meta.get("adaptive")
    if a:
        reached = ", ".join(f"{k} {r['rel_se']:.3g} (target {r['target']:g})" for k, r in a["reached"].items())
        why = ("every target met" if a["ended_by"] == "targets" else
               f"the cap strain.sampling_max = {a['sampling_max_strain']:g} reached; unmet: {', '.join(a['unmet'])}")
        print(f"{args.output}: adaptive length: sampled strain {a['sampled_strain']:.3g}, ended by {why}; "
              f"relative errors {reached}")
    st = meta.get("stability") or {}
    if st.get("verdict") == "degraded":
        print(f"{args.output}: {st['reason']}; 'shearcell analyse' refuses its numbers "
              "(--accept-degraded shows them, marked degraded)", file=sys.stderr)
    return 0


def _cmd_sweep(args) -> int:
    from .scene import load_config
    from .sweep import expand_config
    runs = expand_config(load_config(args.config), args.config)
    for name, s in runs.items():
        extra = f"I = {s.inertial_number:g}" if s.inertial_number else f"nu = {s.data['loading']['nu']:g}"
        print(f"{name}\t{s.dimension}D N = {s.N} {extra}")
    if args.write:
        for name, s in runs.items():
            d = Path(args.write) / name
            d.mkdir(parents=True, exist_ok=True)
            (d / "scene.yaml").write_text(s.to_yaml())
    return 0


def _cmd_tabulate(args) -> int:
    from .analysis.tables import timeseries_row, write_rows
    rows = [timeseries_row(d) for d in args.rundirs]
    print(write_rows(rows, args.output))
    return 0


def _cmd_plan(args) -> int:
    from .plan import plan_config
    from .scene import load_config
    from .sweep import expand_config
    cfg = load_config(args.config)
    runs = expand_config(cfg, args.config)
    ranks = args.np or int(cfg.get("mpi_ranks", 1))
    from .calibrate import calibrate, calibration_path, load_calibration
    cal = None
    if args.calibrate:
        cal = calibrate()
        print(f"calibrated this machine ({cal['host']}): {cal['cpu_seconds']:.1f} engine CPU s in "
              f"{cal['wall_seconds']:.0f} wall s, load average {cal['load_average']['before'][0]:.1f}; "
              f"factors (measured / model) " + ", ".join(
                  f"{D}D shear {f['shear']:.2f} compression {f['compression']:.2f}" for D, f in cal["factors"].items())
              + f"; stored in {calibration_path()}")
    elif not args.no_calibration:
        cal = load_calibration()
        if cal:
            print(f"priced with this machine's calibration of {cal['date']} ({calibration_path()}; "
                  "'shearcell plan --calibrate' measures it again)")
    plans = plan_config(runs, ranks, cal)
    print(f"{'run':40s} {'N':>7s} {'steps':>12s} {'us/atom-step':>12s} {'CPU s':>10s} {'wall s':>10s} {'output GB':>10s}")
    for p in plans:
        print(f"{p.name:40s} {p.N:7d} {p.steps:12d} {p.us_per_atom_step:12.4f} {p.cpu_seconds:10.0f} "
              f"{p.wall_seconds:10.0f} {p.output_bytes / 1e9:10.3g}")
    total = sum(p.cpu_seconds for p in plans)
    print(f"{len(plans)} runs, {total:.0f} CPU seconds ({total / 3600:.2f} CPU hours) at {ranks} rank(s) per run, "
          f"about {sum(p.output_bytes for p in plans) / 1e9:.3g} GB of output")
    return 0


def _cmd_report(args) -> int:
    from .report import build_report
    from .analysis.errors import AnalysisError
    target = {}
    for part in (args.target or "mu=0.02").split(","):
        k, _, v = part.partition("=")
        try:
            target[k.strip()] = float(v)
        except ValueError:
            raise AnalysisError(f"--target: {part!r} is not OBSERVABLE=RELATIVE_ERROR (e.g. mu=0.02)") from None
        if not k.strip() or not 0 < target[k.strip()] < 1:
            raise AnalysisError(f"--target: {part!r}: give a name and a relative error between 0 and 1")
    print(build_report(args.rundirs, args.output, target=target, reference=args.reference, table=args.table,
                       convergence=args.convergence))
    return 0


def _cmd_check(args) -> int:
    from .check import check_scene
    from .scene import Scene
    refused = False
    for path in args.scenes:
        report = check_scene(Scene.from_file(path), ranks=args.np, max_output_gb=args.max_output_gb)
        print(report.format())
        refused |= report.refused
    if refused:
        print("shearcell: error: refused (see 'refused:' above)", file=sys.stderr)
    return 1 if refused else 0


def _add_check_parser(sub) -> None:
    c = sub.add_parser("check", help="preflight: time step, stability bounds, steps, cost; refuses what cannot work")
    c.add_argument("scenes", nargs="+")
    c.add_argument("--np", type=int, default=1, help="MPI ranks for the wall-time and memory estimate")
    c.add_argument("--max-output-gb", type=float, help="largest predicted output a scene may write, GB "
                   "(default: the scene's output.max_gb, else 50)")
    c.set_defaults(func=_cmd_check)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="shearcell", description=__doc__.splitlines()[0])
    sub = p.add_subparsers(dest="command", required=True)

    v = sub.add_parser("validate", help="check scenes against the schema")
    v.add_argument("scenes", nargs="+")
    v.set_defaults(func=_cmd_validate)
    _add_check_parser(sub)

    d = sub.add_parser("deck", help="render a scene's LAMMPS deck")
    d.add_argument("scene")
    d.add_argument("-o", "--output", required=True, help="folder for in.shear")
    d.add_argument("--unsafe-dt", action="store_true", help=argparse.SUPPRESS)
    d.set_defaults(func=_cmd_deck)

    r = sub.add_parser("run", help="render and run one scene")
    r.add_argument("scene")
    r.add_argument("-o", "--output", required=True, help="run directory")
    r.add_argument("--np", type=int, default=1, help="MPI ranks")
    r.add_argument("--launcher", default="auto", choices=["auto", "mpirun", "srun"],
                   help="how ranks are started (auto: srun --mpi=pmi2 inside a SLURM job, else mpirun)")
    r.add_argument("--walltime", type=float, default=0,
                   help="seconds this job may run: the engine checkpoints and stops before (default: "
                        "the SLURM job's time left, else no limit)")
    r.add_argument("--timeout", type=float, default=0,
                   help="hard wall-clock limit in seconds, after which the engine is killed")
    r.add_argument("--force", action="store_true",
                   help="run in a folder holding other files or another scene's run (nothing shearcell "
                        "did not write is deleted; a previous run is replaced only on success)")
    r.add_argument("--insitu", action="store_true",
                   help="also compute the contact sums inside the run (shearcell.insitu, one rank): "
                        "insitu.jsonl in the run directory (as the scene's output.insitu: true does)")
    r.add_argument("--unsafe-dt", action="store_true", help=argparse.SUPPRESS)
    r.set_defaults(func=_cmd_run)

    s = sub.add_parser("sweep", help="list (and optionally write) the runs of a config")
    s.add_argument("config")
    s.add_argument("--write", metavar="DIR", help="write DIR/<run>/scene.yaml for each run")
    s.set_defaults(func=_cmd_sweep)

    t = sub.add_parser("tabulate", help="time-series means over the sampling window, one row a run")
    t.add_argument("rundirs", nargs="+")
    t.add_argument("-o", "--output", required=True, help="CSV file")
    t.set_defaults(func=_cmd_tabulate)

    pl = sub.add_parser("plan", help="predicted steps and CPU time of each run of a config")
    pl.add_argument("config")
    pl.add_argument("--np", type=int, default=0, help="MPI ranks per run (default: the config's)")
    pl.add_argument("--calibrate", action="store_true",
                    help="first measure this machine's engine cost (small real runs, well under a CPU "
                         "minute), store it per host under $XDG_CACHE_HOME/shearcell, price with it")
    pl.add_argument("--no-calibration", action="store_true",
                    help="price with the model's constants alone, even when a calibration is stored")
    pl.set_defaults(func=_cmd_plan)

    rp = sub.add_parser("report", help="HTML report with the paper's figures, fits and errors against cost")
    rp.add_argument("rundirs", nargs="+")
    rp.add_argument("-o", "--output", required=True, help="report folder (index.html, PNG/SVG, CSV)")
    rp.add_argument("--target", help="target relative errors, e.g. 'mu=0.02' (the default)")
    rp.add_argument("--table", help="the gathered sweep table (summary.csv or .parquet): the report's numbers")
    rp.add_argument("--reference", help="without --table: the run whose xi is xi_el")
    rp.add_argument("--convergence", help="the convergence study for the systematic errors "
                    "(default: bench/results/convergence.json)")
    rp.set_defaults(func=_cmd_report)

    add_analyse_parser(sub)
    return p


def main(argv: list[str] | None = None) -> int:
    from .analysis.errors import ShearcellError
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ShearcellError, OSError) as exc:
        print(f"shearcell: error: {exc}", file=sys.stderr)
        return 1
    except KeyboardInterrupt:
        print("shearcell: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
