# Sizing the libration-damping controller: the node's control law (edt_dynamics.control.DampingLaw) run in
# closed loop in-process, over its gain and the noise on its commands, two orbits each on the default
# scenario (N_e = 10, nominal 1 A, a command every 10 s of sim time, as edt-controller gives them).
#   edt-sweep config/sweeps/controller_gains.yaml --out results/sweeps/controller_gains
name: controller_gains
base: ../default.yaml
seed: 11
run:
  orbits: 2
  output_interval: 10.0
program:
  kind: damping
  period: 10.0
  current_min: 0.0
  current_max: 2.0
grid:
  program.k_alpha: [0.0, 2500.0, 5000.0, 10000.0]
  program.noise_std: [0.0, 0.2]
