# Lois's measurements (the talk "Correlation in granular flow", Lois, Lemaitre & Carlson): homogeneous
# shear at fixed packing fraction nu, over nu and the restitution e (2D, 2000 frictionless
# polydisperse disks, rigid grains: kappa = 1e5 at gamma_dot = 0.1, i.e. k_n/(m gamma_dot^2) ~ 1e7),
# plus the binary-collision reference state (nearly elastic, dilute, the same grains) whose xi is
# xi_el. Observables: the talk's force correlations and P(F), the collision windows (contact
# onsets: p^bc, z, G, molecular chaos; Enskog predictions) and the rheology (s, p, T, gamma_dot
# for the STZ fit).
# Price it first: `shearcell plan config/lois.yaml` (README, "Lois's measurements").
#   snakemake --configfile config/lois.yaml --cores N   (or --workflow-profile profiles/slurm ...)
results: results/lois
mpi_ranks: 2
timeout: 0
target_error: {mu: 0.02}
reference: lois-el

defaults:
  dimension: 2
  N: 2000
  polydispersity: {distribution: uniform, width: 0.2}
  seed: 2005
  contact: {kappa: 1.0e+5, e: 0.75, mu_p: 0.0}
  loading: {protocol: volume, nu: 0.7, gamma_dot: 0.1}
  strain: {compression: 5, preparation: 2, transient: 2, sampling: 10}
  output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
  observables: [rheology, structure, correlations, force_distribution, collisions]
  correlation: {l_max: 10, dl: 0.25, sectors: 12}
  # 8 windows of 15 t_c, sampled every 0.2 t_c: 608 frames of grains and contacts (text); errors
  # from the spread between windows (at least 4)
  collisions: {windows: 8, duration: 15, every: 0.2}

sweeps:
  # at constant restitution, towards jamming (phi_J = 0.84 for these disks)
  - name: lois-nu
    scene: {contact: {e: 0.75}}
    product:
      loading.nu: [0.5, 0.6, 0.7, 0.75, 0.78, 0.8, 0.82]
  # at constant packing fraction, over the restitution
  - name: lois-e
    scene: {loading: {protocol: volume, nu: 0.7, gamma_dot: 0.1}}
    product:
      contact.e: [0.3, 0.5, 0.9, 0.99]

scenes:
  # binary-collision reference: nearly elastic, dilute, sheared at fixed volume, the same grains
  # (docs/physics.md's definition of xi_el). Contacts are rare there, so it is sheared 10x faster,
  # longer, and sampled every 0.005 strain (2008 frames). Measured (bench/bench_xi_el.py,
  # README "Lois's measurements"): its xi is NOT DETERMINED - the forces of elastic grains are
  # uncorrelated within the errors (C(l) within 2.2 se of 0, se 0.02-0.05, at l = 0.5-1.5 d
  # here; within 1.9 se, se 0.002-0.003, at nu = 0.7 with 1.4e5-3.1e5 pairs a 0.1-d shell), so
  # no pair count, N or denser elastic state gives xi_el,
  # and the pressure model reports "not tested: xi_el not determined". Kept as the reference so
  # that the sweep says so, not to be replaced by a state that gives a number.
  - name: lois-el
    contact: {kappa: 1.0e+5, e: 0.99, mu_p: 0.0}
    loading: {protocol: volume, nu: 0.3, gamma_dot: 1.0}
    strain: {compression: 5, preparation: 10, transient: 2, sampling: 10}
    output: {timeseries_every: 0.01, grains_every: 0.005, contacts_every: 0.005}
