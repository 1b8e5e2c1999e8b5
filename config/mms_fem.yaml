# The FEM manufactured-solution run of paper Sec. III.A as a node run (sim.mms: fem):
# the settings of `edt-mms fem` (e = 0.01, rtol = atol = 1e-12, the law (20) as
# written), 2 pi s in 64 steps, the tether cloud on the 201-point error grid.
# Score the log with `edt-analyze`; set discretization.num_elements per level.
edt_sim:
  ros__parameters:
    orbit:
      eccentricity: 0.01
    tether:
      slack: false
    discretization:
      num_elements: 8
    integrator:
      rtol: 1.0e-12
      atol: 1.0e-12
    scenario:
      duration: 6.283185307179586
    sim:
      mms: fem
      step: 0.09817477042468103
      tether_points: 201
      progress_every: 0.0
