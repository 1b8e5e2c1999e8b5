# Tether length x current, one orbit each, on the default scenario (the Table 1 profile, N_e = 10).
#   edt-sweep config/sweeps/length_current.yaml --out results/sweeps/length_current
# 4 lengths x 5 currents = 20 runs. The figures of merit per run: docs/sweeps.md.
name: length_current
base: ../default.yaml
seed: 1
run:
  orbits: 1
  output_interval: 10.0
program:
  kind: constant            # scenario.current, the grid's value, all run long
grid:
  tether.length: [5000.0, 10000.0, 15000.0, 20000.0]
  scenario.current: {start: 0.0, stop: 2.0, num: 5}
