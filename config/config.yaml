# Default sweep: the demo (2D, 1000 disks, five inertial numbers), about 6 CPU minutes.
# Every scene field is documented in config/scene.schema.yaml; run names are <sweep>-<key><value>.
results: results
mpi_ranks: 1
timeout: 1800

defaults:
  dimension: 2
  N: 1000
  polydispersity: {distribution: uniform, width: 0.2}
  seed: 2026
  contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5, kt_over_kn: 0.2857142857142857}
  loading: {protocol: pressure, P: 1.0}
  strain: {compression: 20, preparation: 1, transient: 1, sampling: 4}
  output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
  observables: [rheology, structure, decomposition, accelerations, correlations, force_distribution]
  correlation: {l_max: 8, dl: 0.25, sectors: 8}

sweeps:
  - name: demo
    product:
      loading.I: [0.02, 0.05, 0.1, 0.2, 0.5]
