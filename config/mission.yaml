# Mission profile: the paper's Table 1 tether and bodies in the Earth a mission analyst expects (issue 15,
# items 2-5): zonal gravity J2..J6 (EGM2008) on the bodies, along the tether and in F_O's rates, the
# IGRF-14 main field to degree 13 at an epoch (sim t = 0 at 2026-12-18T00:00:00Z; Greenwich angle from the
# epoch's IAU 1982 GMST; linear secular variation; docs/model/equations.md#zonal-gravity and #igrf-main-field),
# and the bare tether's OML current and drag (below).
# config/default.yaml stays the paper's scenario (point-mass Earth, degree-1 dipole, no epoch, classical
# elements, commanded current, no atmosphere).
# Orbit: 400 km, I = 51.6 deg, circular (e = 0), in the nonsingular orbit state (model.orbit_state: cartesian,
# issue 15, item 1: A's position and velocity in F_N, F_O and its rates exact from them and the perturbation;
# docs/model/orbit-state.md). The classical elements are singular at e = 0 and I = 0; this state is not, so
# J2's swing of the osculating e (about 1.4e-3 within each orbit) and an equatorial orbit (inclination_deg: 0)
# are ordinary runs.
# Bare-tether OML current (issue 15, item 4; docs/model/equations.md#bare-tether-oml-current): the current
# profile i(s) the tether collects from a Chapman-layer ionosphere (day/night from the epoch's Sun), cathode
# at A with a 20 V drop; scenario.current (the node's ~/current_cmd) is the limit of a series regulator.
# Drag (item 5, #atmospheric-drag): NRLMSIS 2.1 through pymsis at F10.7 = 150, Ap = 15, tabulated when the
# model is built (no download), on A, B and the tether, co-rotating air.
# Use with:  edt-run --config config/mission.yaml   or   --ros-args --params-file config/mission.yaml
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
      eccentricity: 0.0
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
      gravity: zonal
      zonal_degree: 6
      gravity_radius: 6378136.3
      field_degree: 13
      epoch: '2026-12-18T00:00:00Z'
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
      duration: 27768.0
      output_interval: 10.0
      initial_tether: stretched
      initial_alpha_deg: 0.0
      initial_beta_deg: 0.0
      initial_alpha_rate: 0.0
      initial_beta_rate: 0.0
    model:
      orbit_state: cartesian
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
      mode: oml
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
      model: msis
      f107: 150.0
      f107a: 150.0
      ap: 15.0
      density: 3.725e-12
      reference_altitude: 400000.0
      scale_height: 58515.0
