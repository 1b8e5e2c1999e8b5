# Monte Carlo over the initial libration and the tether's material damping, one orbit each, on the
# default scenario (the Table 1 profile, N_e = 10, i = 1 A): 200 runs, each reproducible on its own
# from the seed (edt-sweep rerun RUN_ID --out DIR).
#   edt-sweep config/sweeps/monte_carlo_libration.yaml --out results/sweeps/monte_carlo_libration
name: monte_carlo_libration
base: ../default.yaml
seed: 20261218
run:
  orbits: 1
  output_interval: 10.0
program:
  kind: constant
random:
  samples: 200
  axes:
    scenario.initial_alpha_deg: {normal: [0.0, 5.0]}     # in-plane libration at t = 0 (deg)
    scenario.initial_beta_deg: {normal: [0.0, 3.0]}      # out-of-plane libration at t = 0 (deg)
    scenario.initial_alpha_rate: {uniform: [-2.0e-4, 2.0e-4]}   # rad/s (the orbit rate is 1.13e-3)
    tether.damping: {log_uniform: [0.01, 0.6]}           # Kelvin-Voigt damping constant c (s)
