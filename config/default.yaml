# Default edt_sim parameters: the Table 1 scenario of Ellis & Hall (2009), plus the
# defaults of docs/model/paper-notes.md where the paper is silent (orbit,
# Earth, IGRF-14 2025.0 dipole, discretisation, integrator, run settings).
# Equal to SimulationConfig(); generated with edt_dynamics.config.dump_config.
# The model runs the consistent end coupling and osculating frame rates (docs/model/end-coupling.md);
# model.end_coupling: paper with model.orbital_frame: paper is the paper's equations as written.
# discretization.num_elements: 10 is healthy over 20 orbits with the lowest body rates of all meshes (tension
# 2.65-5.36 N, body rates <= 0.003 rad/s, per-orbit decay within 0.03 % of N_e = 32; README "Long runs").
# current.mode: commanded and atmosphere.model: none are the paper's (config/mission.yaml turns the OML current and drag on).
# Use with:  --ros-args --params-file config/default.yaml
# Keep floats written as floats (20000.0, not 20000): ROS parameter types are strict.
edt_sim:
  ros__parameters:
    tether:
      length: 20000.0
      youngs_modulus: 70000000000.0
      diameter: 0.001
      linear_density: 0.0025
      damping: 0.06
      slack: true
      drag_coefficient: 2.2
    body_a:
      mass: 500.0
      inertia:
      - 300.0
      - 400.0
      - 200.0
      attachment:
      - 0.0
      - 0.0
      - 1.0
      drag_area: 2.0
      drag_coefficient: 2.2
    body_b:
      mass: 50.0
      inertia:
      - 30.0
      - 40.0
      - 20.0
      attachment:
      - 0.0
      - 0.0
      - -0.1
      drag_area: 0.5
      drag_coefficient: 2.2
    orbit:
      semi_major_axis: 6778137.0
      eccentricity: 0.001
      inclination_deg: 51.6
      raan_deg: 0.0
      arg_periapsis_deg: 0.0
      true_anomaly_deg: 0.0
    environment:
      mu: 398600441800000.0
      earth_radius: 6371200.0
      rotation_rate: 7.2921159e-05
      greenwich_angle: 0.0
      igrf_g10_nT: -29350.0
      igrf_g11_nT: -1410.3
      igrf_h11_nT: 4545.5
      magnetic_field: true
      gravity: point_mass
      zonal_degree: 6
      gravity_radius: 6378136.3
      field_degree: 1
      epoch: ''
    discretization:
      method: fem
      num_elements: 10
      transverse_modes: 3
      longitudinal_modes: 3
      longitudinal_basis: orthonormal
      quadrature: gauss
      quadrature_points: 0
    integrator:
      method: ida
      rtol: 1.0e-08
      atol: 1.0e-08
      max_step: 0.0
    scenario:
      current: 1.0
      duration: 5553.6
      output_interval: 10.0
      initial_tether: stretched
      initial_alpha_deg: 0.0
      initial_beta_deg: 0.0
      initial_alpha_rate: 0.0
      initial_beta_rate: 0.0
    model:
      orbit_state: classical
      tether_force_on_orbit: true
      tether_torques: true
      gravity_gradient_torque: true
      orbital_frame: osculating
      end_coupling: consistent
    health:
      check_interval: 30.0
      slack_warn: 0.0
      slack_error: 0.5
      body_rate_warn: 0.05
      body_rate_error: 0.5
      tension_error: 235.0
      libration_warn_deg: 45.0
      energy_warn: 1.0e-06
      energy_error: 1.0e-05
      policy: report
    current:
      mode: commanded
      conductivity: 35000000.0
      cathode_end: a
      cathode_bias: 20.0
      ionosphere: chapman
      electron_density: 500000000000.0
      peak_density_day: 1000000000000.0
      peak_density_night: 100000000000.0
      peak_altitude: 300000.0
      scale_height: 60000.0
    atmosphere:
      model: none
      f107: 150.0
      f107a: 150.0
      ap: 15.0
      density: 3.725e-12
      reference_altitude: 400000.0
      scale_height: 58515.0
