"""``shearcell analyse`` and ``shearcell gather``."""
from __future__ import annotations

from pathlib import Path


def _cmd_analyse(args) -> int:
    from .analysis.driver import analyse, analyse_rundir, parse_columns
    from .analysis.errors import AnalysisError
    from .analysis.integrity import check_output_folder
    if args.rundir:
        if args.grains or args.contacts:
            raise AnalysisError("give a run directory, or --grains/--contacts, not both")
        if args.output and Path(args.output).resolve() != Path(args.rundir).resolve():
            check_output_folder(args.output)
        res = analyse_rundir(args.rundir, accept_degraded=args.accept_degraded)
        out = Path(args.output or args.rundir)
    else:
        if not args.output:
            raise AnalysisError("--output is required with --grains/--contacts")
        check_output_folder(args.output)
        corr = None
        if args.correlations:
            corr = {"l_max": args.l_max, "dl": args.dl, "sectors": args.sectors, "force": args.force}
        window = {"from_step": args.from_step, "to_step": args.to_step,
                  "from_strain": args.from_strain, "to_strain": args.to_strain}
        res = analyse(args.grains, args.contacts, columns=parse_columns(args.columns),
                      density=args.density, shear_rate=args.shear_rate, dimension=args.dimension,
                      name=Path(args.output).name, correlation=corr,
                      force_distribution=args.force_distribution, skip_bad_frames=args.skip_bad_frames,
                      allow_unmatched=args.allow_unmatched, window=window, dt=args.dt, log=args.log,
                      topology=args.topology)
        _collision_windows(args, res)
        out = Path(args.output)
    js, pq = res.write(out)
    s = res.summary
    obs = s["observables"]
    show = [k for k in ("mu", "mu_c", "I", "phi", "Z", "C", "beta", "f", "A", "xi", "xi_fit", "xi_g", "a0") if k in obs]
    print(f"{js} and {pq}: {s['frames']['read']} frames ({s['frames']['dropped']} dropped)"
          + (f"; observables of the {s['region']}" if s.get("observables_from") == "core" else ""))
    if (s.get("stability") or {}).get("verdict") == "degraded":
        print(f"  DEGRADED, accepted on request: {s['stability']['reason']}")
    for k in show:
        note = f"  ({obs[k]['note']})" if obs[k].get("note") else ""
        status = obs[k].get("status")
        status = f"  [{status}]" if status and status != "determined" else ""
        print(f"  {k:5s} = {obs[k]['value']:.6g} +- {obs[k]['se']:.2g}{status}{note}")
    if "mu_c" in obs:
        print("  mu_c is the contact stress's tau_c/P_c: the kinetic part is missing (no grain velocities), so it is not mu")
    if (s.get("correlation") or {}).get("warning"):
        print(f"  xi: {s['correlation']['warning']}")
    if "force_distribution" in s:
        fd = s["force_distribution"]
        verdict = f"peak at F/<F> = {fd['peak_F_over_mean']:.2f}" if fd["has_peak"] else "no peak (monotonic)"
        print(f"  P(F): {verdict}, exponential tail constant {fd['tail_decay']:.3g} +- {fd['tail_decay_se']:.2g}")
    for k, why in s["assumed"].items():
        print(f"  assumed {k}: {why}")
    if s["not_computed"]:
        print(f"  not computed: {', '.join(sorted(s['not_computed']))} (reasons in summary.json)")
    return 0


def _collision_windows(args, res) -> None:
    """--collision-grains/--collision-contacts: fine-resolution windows of existing dumps
    (:mod:`.collisions`), with the pairs' restitution, the MD timestep and the shear rate given."""
    from .analysis.collisions import analyse_windows, attach_collisions
    from .analysis.errors import AnalysisError
    if not (args.collision_grains or args.collision_contacts):
        return
    if not (args.collision_grains and args.collision_contacts):
        raise AnalysisError("give both --collision-grains and --collision-contacts")
    if args.restitution is None or args.dt is None:
        raise AnalysisError("collision windows need --restitution E (the normal restitution of the pairs) "
                            "and --dt (the MD timestep)")
    rate = args.shear_rate if args.shear_rate is not None else res.summary.get("shear_rate")
    if rate is None:
        raise AnalysisError("collision windows need the true shear rate: give --shear-rate")
    e = float(args.restitution)
    w = analyse_windows(args.collision_grains, args.collision_contacts, e_of_pair=lambda m: e,
                        dt_step=float(args.dt), gamma_dot=float(rate), dimension=args.dimension,
                        density=args.density, k_n=args.kn)
    attach_collisions(res, w)
    res.summary.setdefault("assumed", {})["collisions"] = (
        f"restitution {e:g} for every pair (--restitution), MD timestep {args.dt:g}, shear rate {rate:.6g}")


def _cmd_gather(args) -> int:
    from .analysis.gather import gather
    csv, pq = gather(args.rundirs, args.output, reference=args.reference)
    print(f"{csv} and {pq}")
    return 0


def add_analyse_parser(sub) -> None:
    a = sub.add_parser("analyse", help="micromechanics of a run directory or of existing dumps",
                       description="Analyse RUNDIR (written by 'shearcell run'), or existing dumps.")
    a.add_argument("rundir", nargs="?", help="run directory")
    a.add_argument("--grains", help="dump custom file(s): path or quoted glob (text, .gz or .bin); or a trajectory "
                   "read through MDAnalysis (.h5md, .trr, ...) with --topology")
    a.add_argument("--topology", help="LAMMPS data file (atom_style sphere) giving the grains' radii and masses, "
                   "for a --grains trajectory that is not a LAMMPS dump")
    a.add_argument("--contacts", help="dump local file(s): path or quoted glob (text or .gz)")
    a.add_argument("-o", "--output", help="output folder (default: the run directory)")
    a.add_argument("--columns", help="canonical=name pairs, e.g. 'ftx=c_pc[5],fty=c_pc[6]'")
    a.add_argument("--density", type=float, help="grain material density (if the dump has no mass)")
    a.add_argument("--shear-rate", type=float, help="imposed shear rate (else the velocity profile's)")
    a.add_argument("--dimension", type=int, choices=(2, 3), help="2 or 3 (default: from the files)")
    a.add_argument("--dt", type=float, help="MD timestep: the true shear rate is then measured from the box tilt "
                   "(default: the 'timestep' of a log.lammps beside the dumps, if any)")
    a.add_argument("--log", help="LAMMPS log to take the timestep from")
    a.add_argument("--from-step", type=int, help="first timestep analysed")
    a.add_argument("--to-step", type=int, help="last timestep analysed")
    a.add_argument("--from-strain", type=float, help="first strain analysed (tilt strain, 0 at the first frame)")
    a.add_argument("--to-strain", type=float, help="last strain analysed")
    a.add_argument("--skip-bad-frames", action="store_true",
                   help="drop (and count) frames with a non-finite value, a repeated id or timestep, "
                        "or an impossible box, instead of refusing the files")
    a.add_argument("--allow-unmatched", action="store_true",
                   help="analyse only the timesteps both dumps have (default: refuse unmatched frames)")
    a.add_argument("--accept-degraded", action="store_true",
                   help="analyse a run whose step was forced past the stable limit (its summary says degraded)")
    a.add_argument("--correlations", action="store_true", help="force correlations C(l), xi, xi(theta)")
    a.add_argument("--l-max", type=float, default=10.0, help="correlation range in d (default 10)")
    a.add_argument("--dl", type=float, default=0.25, help="shell width in d (default 0.25)")
    a.add_argument("--sectors", type=int, default=8, help="angular sectors for xi(theta) (0: none)")
    a.add_argument("--force", choices=("normal", "total"), default="normal", help="force magnitude used")
    a.add_argument("--force-distribution", action="store_true", help="P(F/<F>) with peak and tail")
    a.add_argument("--collision-grains", help="grain dump(s) of fine-resolution collision windows (observable 'collisions')")
    a.add_argument("--collision-contacts", help="contact dump(s) of the same windows and timesteps")
    a.add_argument("--restitution", type=float, help="normal restitution e of the pairs (for F^bc), with --collision-*")
    a.add_argument("--kn", type=float, help="normal stiffness k_n (optional: the soft-grain estimate of p^s/p^bc)")
    a.set_defaults(func=_cmd_analyse)

    g = sub.add_parser("gather", help="one row per run: results/summary.csv and .parquet")
    g.add_argument("rundirs", nargs="+")
    g.add_argument("-o", "--output", required=True, help="CSV path; the Parquet goes beside it")
    g.add_argument("--reference", help="run whose xi is xi_el (for xi/xi_el)")
    g.set_defaults(func=_cmd_gather)
