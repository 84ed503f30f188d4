# 3D companion of config/paper.yaml: spheres with the same contact choices (kappa = k_n/(P d) = 1e4,
# e = 0.5, mu_p = 0.5, k_t = 2/7 k_n), five inertial numbers from 0.05 to 1 (below 0.05 a box
# free of finite-size effects, height >= 5 d/sqrt(I) as `shearcell check` asks, needs > 5e4
# spheres), and the binary-collision reference state (elastic, dilute) for xi/xi_el. The paper's laws are
# 2D: docs/validation.md compares the 3D runs with them as a companion, not as a reproduction.
# 12000 spheres make a box about 22.4 d high (5 d/sqrt(0.05)): l_max = 8 stays below half of it.
#   shearcell plan config/paper3d.yaml
results: results/paper3d
mpi_ranks: 1
timeout: 0
target_error: {mu: 0.02}
reference: paper3d-el

defaults:
  dimension: 3
  N: 12000
  polydispersity: {distribution: uniform, width: 0.2}
  seed: 2019
  contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5, kt_over_kn: 0.2857142857142857}
  loading: {protocol: pressure, P: 1.0}
  strain: {compression: 20, preparation: 2, transient: 2, sampling: 10}
  output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
  observables: [rheology, structure, decomposition, accelerations, correlations, force_distribution]
  correlation: {l_max: 8, dl: 0.25, sectors: 12}

sweeps:
  - name: paper3d
    product:
      loading.I: [0.05, 0.1, 0.2, 0.5, 1.0]

scenes:
  - name: paper3d-el
    contact: {kappa: 1.0e+4, e: 0.99, mu_p: 0.5}
    loading: {protocol: volume, nu: 0.2, gamma_dot: 0.1}
    strain: {compression: 5, preparation: 2, transient: 2, sampling: 10}
