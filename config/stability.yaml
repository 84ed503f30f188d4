# Stability suite (bench/bench_stability.py; `snakemake stability`): which scenes run stably,
# which a guard stops and why, and what the time step costs in accuracy. Small systems and short
# strains: the reduced set takes minutes on 2 cores; `--full` (the cluster) widens the axes.

jamming:            # phi_J of frictionless grains compressed at P with kappa = 1e5, by width
  dimensions: [2, 3]
  widths: [0.0, 0.2, 0.5, 0.82]
  scene:
    dimension: 2
    N: 400
    contact: {kappa: 1.0e+5, e: 0.5, mu_p: 0}
    loading: {protocol: pressure, I: 0.01}
    strain: {compression: 30, preparation: 0, transient: 0, sampling: 0.005}
    output: {timeseries_every: 0.001}
    observables: []

height:             # healthy dilute flows: how far does L_y grow (the height guard must not stop them)
  I: [0.5, 1, 2, 5, 10]
  I_over_sqrt_kappa: 0.005      # kappa = max(1e4, (I/0.005)^2): collision overlaps ~ I/sqrt(kappa) d
  scene:
    dimension: 2
    N: 200
    contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5}
    loading: {protocol: pressure, I: 1}
    strain: {compression: 10, preparation: 10, transient: 5, sampling: 15}
    output: {timeseries_every: 0.01}
    guards: {height_ratio_max: 1000}
    observables: []

map:
  timeout: 300
  # verdict: degraded when the largest overlap, the control errors or mu, phi against the
  # smallest step of the same kappa (beyond 3 combined standard errors plus this fraction) exceed these
  tolerances: {overlap: 0.05, P_yy: 0.05, gamma_dot: 0.01, mu: 0.1, phi: 0.015, Z: 0.05, A: 0.1}
  scene:
    dimension: 2
    N: 200
    seed: 7
    contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5}
    loading: {protocol: pressure, I: 0.1}
    strain: {compression: 15, preparation: 0.5, transient: 0.2, sampling: 1}
    output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
    observables: [structure, accelerations]
  reduced:
    kappa: [1.0e+3, 1.0e+4, 1.0e+5, 1.0e+6]
    dt_over_tc: [0.01, 0.02, 0.05, 0.1, 0.2, 0.33, 0.5, 1.0]
    others:           # one at a time, at the scene above (kappa = 1e4, dt = t_c/50)
      contact.e: [1.0e-6, 0.1, 1.0]
      contact.mu_p: [0, 10]
      loading.I: [0.001, 1, 5]
  full:
    kappa: [1.0e+3, 1.0e+4, 1.0e+5, 1.0e+6, 1.0e+7]
    dt_over_tc: [0.005, 0.01, 0.02, 0.05, 0.1, 0.15, 0.2, 0.33, 0.5, 1.0]
    others:
      contact.e: [1.0e-6, 1.0e-3, 0.1, 0.5, 0.9, 1.0]
      contact.mu_p: [0, 0.1, 1, 10]
      loading.I: [1.0e-4, 0.001, 0.01, 1, 5, 10]

energy:             # undamped, frictionless, unsheared grains after compression: |E - E0|/E0
  dt_over_tc: [0.005, 0.02, 0.1, 0.2]
  t_c_span: 400
  temperature: 0.05
  scene:
    dimension: 2
    N: 200
    contact: {kappa: 1.0e+4, e: 1.0, mu_p: 0}
    loading: {protocol: volume, nu: 0.8, gamma_dot: 0.1}
    strain: {compression: 5}
    observables: []

multi:              # size ratio 10: 'neighbor multi' against 'bin'
  timeout: 600
  dimensions: [2, 3]
  scene:
    dimension: 2
    N: 1500
    polydispersity: {width: 0.8181818}
    contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5}
    loading: {protocol: pressure, I: 0.1}
    strain: {compression: 3, preparation: 0.05, transient: 0, sampling: 0.1}
    observables: []

convergence:        # bench/bench_convergence.py: mu, phi, Z, C, f, A against dt/t_c and kappa at one I
  dt_over_tc: [0.005, 0.01, 0.02, 0.05, 0.1]
  kappa: [1.0e+3, 1.0e+4, 1.0e+5, 1.0e+6]
  scene:
    dimension: 2
    N: 400
    seed: 11
    contact: {kappa: 1.0e+4, e: 0.5, mu_p: 0.5}
    loading: {protocol: pressure, I: 0.1}
    strain: {compression: 15, preparation: 1, transient: 0.5, sampling: 4}
    output: {timeseries_every: 0.01, grains_every: 0.05, contacts_every: 0.05}
    observables: [rheology, structure, decomposition, accelerations]
