# Finite-size and run-length check of config/paper.yaml: the same scenes at half and double N, and
# at half the sampled strain, for three inertial numbers. The reference (N = 4000, 10 strain sampled)
# is the paper sweep itself (results/paper/runs/paper-I{0.01,0.1,0.5}); docs/validation.md compares
# each run here with it in units of the combined standard error.
#   shearcell plan config/finite-size.yaml
results: results/finite-size
mpi_ranks: 1
timeout: 0
target_error: {mu: 0.02}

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
  # half and double N (2000 disks: a box about 40 d high, so l_max = 10 stays below half of it)
  - name: fs
    product:
      N: [2000, 8000]
      loading.I: [0.01, 0.1, 0.5]
  # half the sampled strain at the paper's N
  - name: short
    scene: {strain: {sampling: 5}}
    product:
      loading.I: [0.01, 0.1, 0.5]
