# The paper's sweep at full scale (Macaulay & Rognon, 2D): about 4000 disks, I from 1e-3 to 0.5,
# kappa = 1e4, e = 0.5, mu_p = 0.5 (the usual choices that give mu_0 ~ 0.26; docs/physics.md), plus the
# binary-collision reference state (elastic, dilute, same grains) for xi/xi_el.
# Meant for a cluster: `shearcell plan config/paper.yaml` prints each run's steps and CPU time.
#   snakemake --configfile config/paper.yaml --cores N   (or --executor slurm ...)
results: results/paper
mpi_ranks: 2
timeout: 0
target_error: {mu: 0.02}
reference: paper-el

defaults:
  dimension: 2
  N: 4000
  polydispersity: {distribution: uniform, width: 0.2}
  seed: 2019
  contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5, kt_over_kn: 0.2857142857142857}
  loading: {protocol: pressure, P: 1.0}
  strain: {compression: 20, preparation: 2, transient: 2, sampling: 10}
  output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
  observables: [rheology, structure, decomposition, accelerations, correlations, force_distribution]
  correlation: {l_max: 10, dl: 0.25, sectors: 12}

sweeps:
  - name: paper
    product:
      loading.I: [0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0]

scenes:
  # binary-collision reference: nearly elastic, dilute, sheared at fixed volume. Its contacts are
  # few (binary collisions): over 10 strain the fullest correlation shell held 106 pairs of the 800
  # that xi needs (docs/validation.md), so it samples 80 strain (contact frames are taken with the
  # grain frames, so denser contact frames alone do not add any)
  - name: paper-el
    contact: {kappa: 1.0e+4, e: 0.99, mu_p: 0.5}
    loading: {protocol: volume, nu: 0.3, gamma_dot: 0.1}
    strain: {compression: 5, preparation: 2, transient: 2, sampling: 80}
