# Where does mu(I) at high I depend on the contact choices? The paper scene of config/paper.yaml at
# I = 0.5 (its largest deficit against the published law) and N = 2000, changing one contact choice
# at a time. The reference is the same scene unchanged: results/finite-size/runs/fs-N2000-I0.5.
# docs/validation.md compares each run with it in units of the combined standard error.
#   shearcell plan config/sensitivity.yaml
results: results/sensitivity
mpi_ranks: 1
timeout: 0
target_error: {mu: 0.02}

defaults:
  dimension: 2
  N: 2000
  polydispersity: {distribution: uniform, width: 0.2}
  seed: 2019
  contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5, kt_over_kn: 0.2857142857142857}
  loading: {protocol: pressure, P: 1.0, I: 0.5}
  strain: {compression: 20, preparation: 2, transient: 2, sampling: 10}
  output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
  observables: [rheology, structure, decomposition, accelerations]

sweeps:
  - name: sens
    product:
      contact.e: [0.1, 0.9]
  - name: sens
    product:
      contact.mu_p: [0.25, 1.0]
  - name: sens
    product:
      contact.kappa: [1.0e+3, 1.0e+5]
  - name: sens
    product:
      polydispersity.width: [0.4]

scenes:
  - name: sens-nolimitdamping
    contact: {limit_damping: false}
