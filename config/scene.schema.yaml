$schema: "http://json-schema.org/draft-07/schema#"
$id: "scene.schema.yaml"
title: shearcell scene
description: >
  One granular shear cell. Natural units: mean diameter d = 1, grain density rho = 1, stress unit P.
  Symbols as in docs/physics.md.
type: object
additionalProperties: false
required: [dimension, N, contact, loading]
properties:
  name:
    description: "run name: letters, digits, '.', '_', '-' (at most 80)"
    type: string
    pattern: "^[A-Za-z0-9][A-Za-z0-9_.=-]{0,79}$"
  dimension:
    description: "2 (disks) or 3 (spheres)"
    enum: [2, 3]
  N:
    description: "number of grains, an integer from 10 to 10000000"
    type: integer
    minimum: 10
    maximum: 10000000
  polydispersity:
    description: "diameters uniform in [(1-width) d, (1+width) d]; default width 0.2"
    type: object
    additionalProperties: false
    default: {distribution: uniform, width: 0.2}
    properties:
      distribution: {enum: [uniform], default: uniform, description: "only 'uniform'"}
      width: {type: number, minimum: 0, maximum: 0.82, default: 0.2, description: "a number in [0, 0.82] (size ratio (1+w)/(1-w) up to 10)"}
  seed:
    description: "random seed, an integer from 1 to 900000000"
    type: integer
    minimum: 1
    maximum: 900000000
    default: 12345
  contact:
    description: "linear spring-dashpot contact"
    type: object
    additionalProperties: false
    required: [kappa, e, mu_p]
    properties:
      kappa: {type: number, minimum: 10, maximum: 1.0e+9, description: "stiffness number k_n/(P d^(D-2)), from 10 to 1e9"}
      e: {type: number, exclusiveMinimum: 0, maximum: 1, description: "restitution of two mean grains, 0 < e <= 1"}
      mu_p: {type: number, minimum: 0, maximum: 100, description: "grain friction, 0 (frictionless) to 100"}
      kt_over_kn: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.2857142857142857, description: "k_t/k_n, 0 < k_t/k_n <= 1 (default 2/7)"}
      gammat_over_gamman: {type: number, minimum: 0, maximum: 1, default: 0.5, description: "gamma_t/gamma_n in [0, 1] (default 1/2)"}
      limit_damping: {type: boolean, default: true, description: "true (default): no attractive dashpot force at the end of a contact; false to match older work"}
  loading:
    description: "protocol 'pressure' (P with I or gamma_dot) or 'volume' (nu with gamma_dot)"
    type: object
    additionalProperties: false
    required: [protocol]
    properties:
      protocol: {enum: [pressure, volume], description: "'pressure' or 'volume'"}
      P: {type: number, exclusiveMinimum: 0, maximum: 1.0e+6, default: 1, description: "imposed P_yy > 0 (the stress unit)"}
      I: {type: number, minimum: 1.0e-6, maximum: 10, description: "inertial number, 1e-6 to 10"}
      gamma_dot: {type: number, exclusiveMinimum: 0, maximum: 1.0e+3, description: "true shear rate > 0, in units of sqrt(P/rho)/d"}
      nu: {type: number, minimum: 0.05, maximum: 0.95, description: "packing fraction for protocol 'volume', 0.05 to 0.95"}
      control: {enum: [barostat, nph, rate], default: barostat, description: "P_yy control under protocol 'pressure': 'barostat' (fix nph's barostat equation for L_y acting every barostat_every steps, the project's LAMMPS plugin fix pyy/barostat, built with a C++ compiler; about 1.05x the cost of a fixed-volume run), 'nph' (LAMMPS's fix nph/sphere y every step: the same barostat, about 1.5x the cost, no compiler needed) or 'rate' (the box's y strain rate is gain*(P_yy - P)/P each step, fix deform/pressure, at most 0.2 L_y per unit strain; holds P_yy within the targets at I = 0.05 but not at I >= 0.1: see README)"}
      barostat_every: {oneOf: [{type: integer, minimum: 1, maximum: 1000}, {const: auto}], description: "an integer from 1 to 1000 or 'auto': with control 'barostat', act every this many steps; 'auto' (also when not given): the largest N that resolves the box's elastic oscillation, Omega N dt <= 0.5 for a modulus kappa P"}
      gain: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.3, description: "control 'rate': y strain rate per relative P_yy error, in 1/t_i (measured: 0.1 and 0.3 hold P_yy, 1 rings)"}
      pdamp: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 0.3, description: "barostat period in inertial times t_i, > 0 (raised to at least 20 t_c); the compression always uses the barostat"}
  strain:
    description: "shear strain of each stage: preparation (not recorded), transient (recorded, discarded), sampling"
    type: object
    additionalProperties: false
    default: {}
    properties:
      compression: {type: number, exclusiveMinimum: 0, maximum: 1.0e+4, default: 20, description: "compression time in inertial times t_i (before shear)"}
      preparation: {type: number, minimum: 0, maximum: 1.0e+4, default: 1, description: "strain sheared before recording"}
      transient: {type: number, minimum: 0, maximum: 1.0e+4, default: 1, description: "recorded strain that analysis discards"}
      sampling: {type: number, exclusiveMinimum: 0, maximum: 1.0e+5, default: 4, description: "strain of the sampling window; with target_error, the least strain sampled before the first check"}
      sampling_max: {type: number, exclusiveMinimum: 0, maximum: 1.0e+5, description: "with target_error (required there): the largest sampling strain, where the run ends whether or not the targets are met"}
  target_error:
    description: "adaptive run length: relative standard errors to reach, e.g. {mu: 0.02, phi: 0.002}; the run samples strain.sampling, then extends until every one is met (blocked, with a plateau, in a steady window) or strain.sampling_max is reached (docs/adaptive.md)"
    type: object
    minProperties: 1
    additionalProperties: false
    properties:
      mu: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of mu = <tau>/<P>, 0 < x <= 1"}
      phi: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of the packing fraction phi, 0 < x <= 1"}
      P_yy: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of P_yy, 0 < x <= 1"}
      P: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of P = (P_xx + P_yy)/2, 0 < x <= 1"}
      tau: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of the shear stress tau, 0 < x <= 1"}
      T: {type: number, exclusiveMinimum: 0, maximum: 1, description: "relative standard error of the granular temperature T, 0 < x <= 1"}
  output:
    description: "sampling intervals, in strain"
    type: object
    additionalProperties: false
    default: {}
    properties:
      timeseries_every: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.01, description: "strain between time-series lines"}
      grains_every: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.05, description: "strain between grain frames"}
      contacts_every: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.05, description: "strain between contact frames"}
      checkpoint_every: {type: number, exclusiveMinimum: 0, maximum: 1.0e+5, default: 1, description: "strain between checkpoints (the shear stage runs in segments of this strain, each ending with a restart file; never more than 2^31-1 steps)"}
      max_gb: {type: number, exclusiveMinimum: 0, maximum: 1.0e+6, description: "largest predicted output of the run, in GB (grain and contact dumps, time series; shearcell check shows the prediction); a scene predicted to write more is refused; default 50"}
      insitu: {type: boolean, description: "true: the contact sums of every contact frame are also computed inside the run (LAMMPS's Python module, one MPI rank only; insitu.jsonl), and the analysis reads them instead of parsing contacts.txt (kept for re-analysis); default false"}
  timestep:
    description: "time step"
    type: object
    additionalProperties: false
    default: {}
    properties:
      dt_over_tc: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.02, description: "x in dt = x min(t_c, 2 pi/omega_0, 2 pi/gamma_n) of the smallest pair, 0 < x <= 1 (decks refuse above 0.1)"}
  engine:
    description: "simulation engine: 'lammps', 'liggghts' (LIGGGHTS-PUBLIC 3.8, only with geometry 'walls') or 'yade' (YADE 2023.02a, only Lees-Edwards in 3D with equal elastic grains: docs/engines.md)"
    enum: [lammps, liggghts, yade]
    default: lammps
  geometry:
    description: "'lees-edwards' (default: periodic simple shear in a tilting box) or 'walls' (plane shear between rough walls of frozen grains, periodic in x (and z), top wall driven)"
    enum: [lees-edwards, walls]
  walls:
    description: "settings of geometry 'walls' (docs/physics.md symbols; lengths in d); filled with defaults for geometry 'walls' only"
    type: object
    additionalProperties: false
    properties:
      aspect: {type: number, minimum: 0.25, maximum: 20, default: 2.0, description: "gap height / L_x of the flowing layer, 0.25 to 20 (L_x from N at packing 0.8 in 2D, 0.6 in 3D)"}
      layers: {type: integer, minimum: 1, maximum: 5, default: 2, description: "rows of frozen grains in each wall, 1 to 5"}
      core_margin: {type: number, minimum: 0, maximum: 1000, description: "distance in d from each wall's inner surface excluded from the core; default: found from the packing-fraction profile (at least 2 d)"}
      bin_width: {type: number, exclusiveMinimum: 0, maximum: 100, default: 1.0, description: "bin width of the profiles across the gap, in d"}
      inertia: {enum: [disk, sphere], description: "2D moment of inertia: 'disk' (m r^2/2, the default; LIGGGHTS 3.8's only choice in 2D) or 'sphere' (2 m r^2/5, LAMMPS only)"}
  observables:
    description: "what the analysis should measure; decides the deck's computes, fixes and dumps"
    type: array
    uniqueItems: true
    default: [rheology]
    items:
      enum: [rheology, structure, decomposition, accelerations, correlations, force_distribution, virial_check, collisions]
  correlation:
    description: "settings of the force-correlation analysis (observable 'correlations')"
    type: object
    additionalProperties: false
    default: {}
    properties:
      l_max: {type: number, exclusiveMinimum: 0, maximum: 1000, default: 10, description: "largest distance in d (clipped to half the smallest box height)"}
      dl: {type: number, exclusiveMinimum: 0, maximum: 100, default: 0.25, description: "shell width in d"}
      sectors: {type: integer, minimum: 0, maximum: 360, default: 8, description: "angular sectors for xi(theta); 0: none"}
      force: {enum: [normal, total], default: normal, description: "'normal' or 'total' force magnitude"}
      unnormalised: {type: boolean, default: false, description: "also keep the talk's unnormalised sum"}
  collisions:
    description: "fine-resolution windows of the observable 'collisions' (contact onsets and ends; Lois's binary-collision reference)"
    type: object
    additionalProperties: false
    default: {}
    properties:
      windows: {type: integer, minimum: 1, maximum: 1000, default: 2, description: "windows spread evenly over the sampling stage, 1 to 1000"}
      duration: {type: number, exclusiveMinimum: 0, maximum: 1.0e+7, default: 100, description: "length of each window in contact times t_c of the smallest pair"}
      every: {type: number, exclusiveMinimum: 0, maximum: 0.5, default: 0.1, description: "sampling interval in t_c of the smallest pair, at most 0.5 (rounded to whole steps, at least 1)"}
  guards:
    description: "run-time sanity bounds; the run stops when one is left"
    type: object
    additionalProperties: false
    default: {}
    properties:
      every: {type: integer, minimum: 1, maximum: 1000000, default: 100, description: "steps between checks"}
      temperature_factor: {type: number, exclusiveMinimum: 0, default: 1000, description: "stop when T > factor * T_scale (see deck)"}
      height_ratio_max: {type: number, exclusiveMinimum: 1, description: "stop when L_y / L_y(shear start) exceeds this; default max(3, 1.5 (1 + I)): dilute flows at high I are tall (about 3 at I = 2)"}
      height_ratio_min: {type: number, exclusiveMinimum: 0, exclusiveMaximum: 1, default: 0.5, description: "stop when L_y / L_y(shear start) falls below this"}
      energy_error_max: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.05, description: "undamped runs at fixed volume (e = 1, mu_p = 0): stop when |E - E(0) - W| / (E(0) + |W|) exceeds this (W: shear work)"}
      overlap_max: {type: number, exclusiveMinimum: 0, maximum: 1, default: 0.25, description: "stop when the largest overlap / d_min (the smallest grain) exceeds this"}
