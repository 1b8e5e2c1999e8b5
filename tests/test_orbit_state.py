"""The nonsingular orbit state (model.orbit_state: cartesian; issue 15, item 1; docs/model/orbit-state.md).

A's position and velocity in F_N with eq. (1); F_O and its rates from them and the perturbation. Checked
here: the conversions to and from the classical elements (with their conventions at e = 0 and I = 0); the
frame against the classical one at the same orbit and its kinematics against finite differences of the
frame along a trajectory; the Keplerian orbit against the analytic one; the energy and angular momentum of
the conservative system; the cross-check against the classical elements on the same run; circular and
equatorial runs; the parameter checks; the node's ~/orbit.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from test_orbit import rv_to_elements

from edt_dynamics import kernels as K
from edt_dynamics import state as S
from edt_dynamics.config import load_config
from edt_dynamics.diagnostics import angular_momentum, total_energy
from edt_dynamics.frames import C_ON_from_elements
from edt_dynamics.initial import initial_state
from edt_dynamics.model import EDTModel
from edt_dynamics.orbit import kepler_frame, orbital_period, position_velocity_N
from edt_dynamics.orbit_cartesian import cartesian_frame_t, elements_from_rv
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_dynamics.simulation import Simulation
from edt_dynamics.studies.orbitstate import crosscheck, sampled_run

MU = 3.986004418e14
MISSION = "config/mission.yaml"
CASES = [np.array([6_778_137.0, 0.001, 0.0, math.radians(51.6), 0.0, 0.0]),
         np.array([7.4e6, 0.08, 0.7, 0.9, 2.1, 1.3]), np.array([1.2e7, 0.3, -1.0, 2.6, -2.0, -2.5])]


def _wrap(x):
    return (np.asarray(x) + math.pi) % (2 * math.pi) - math.pi


def cartesian(**sections) -> SimulationConfig:
    """The default scenario in the Cartesian state, with ``sections`` changed (``model`` merged)."""
    model = {"orbit_state": "cartesian", **sections.pop("model", {})}
    return SimulationConfig().replace(model=model, **sections)


# ----------------------------------------------------------------------------- conversions and the frame
@pytest.mark.parametrize("elements", CASES)
def test_elements_from_rv_inverts_position_velocity_and_matches_an_independent_converter(elements):
    rv = np.concatenate(position_velocity_N(elements, MU))
    back = elements_from_rv(rv, MU)
    np.testing.assert_allclose(back[:2], elements[:2], rtol=1e-12)
    np.testing.assert_allclose(_wrap(back[2:] - elements[2:]), 0.0, atol=1e-10)
    np.testing.assert_allclose(_wrap(back - rv_to_elements(rv[:3], rv[3:])), 0.0, atol=1e-10)


@pytest.mark.parametrize("e, inc", [(0.0, 0.9), (0.05, 0.0), (0.0, 0.0), (0.0, math.pi), (1e-9, 1e-12)])
def test_elements_at_e_0_and_i_0_take_conventions_that_keep_position_velocity_their_inverse(e, inc):
    elements = np.array([6.9e6, e, 0.4, inc, 0.7, 1.1])
    rv = np.concatenate(position_velocity_N(elements, MU))
    back = elements_from_rv(rv, MU)
    assert abs(back[1] - e) < 1e-15 and abs(_wrap(back[3] - inc)) < 1e-15 + 1e-3 * inc
    if np.sin(inc) == 0.0:
        assert back[2] == 0.0  # no node: Omega = 0, u = omega + nu is the true longitude
    if e == 0.0:
        assert back[4] == 0.0  # no perigee: omega = 0, nu = u
    np.testing.assert_allclose(np.concatenate(position_velocity_N(back, MU)), rv, rtol=0, atol=1e-7)


def test_elements_of_many_states_at_once():
    rvs = np.array([np.concatenate(position_velocity_N(el, MU)) for el in CASES])
    np.testing.assert_array_equal(elements_from_rv(rvs, MU), np.array([elements_from_rv(rv, MU) for rv in rvs]))


@pytest.mark.parametrize("elements", CASES)
def test_the_cartesian_frame_is_the_classical_frame_of_the_same_orbit(elements):
    """F_O from (r, v) and the Keplerian parts of its rates are the classical ones (eqs. 5-6) to rounding."""
    rv = np.concatenate(position_velocity_N(elements, MU))
    l, h, r, C_ON, w, wdot = cartesian_frame_t(rv, MU)
    l0, h0, r0, C0, w0, wdot0 = kepler_frame(elements, MU)
    np.testing.assert_allclose([l, h, r], [l0, h0, r0], rtol=1e-13)
    np.testing.assert_allclose(np.array(C_ON), C0, atol=1e-14)
    np.testing.assert_allclose(np.array(C_ON), C_ON_from_elements(*elements[2:]), atol=1e-14)
    assert w == pytest.approx(w0, rel=1e-13) and wdot == pytest.approx(wdot0, rel=1e-9, abs=1e-22)


# ----------------------------------------------------------------------------- frame kinematics
def _omega_N(C_ON_minus, C_ON_plus, C_ON, h):
    """omega_{O/N} in F_N from the rate of F_O's axes (the rows of C_ON): [w x] = C_ON'^T C_ON."""
    W = ((C_ON_plus - C_ON_minus) / (2 * h)).T @ C_ON
    return np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]]) / 2


def _rates_N(model, y, yp):
    C_EO, C_EN, w_ON, wd_ON, a_O = K.residual_frames(y, yp, model.params)
    return C_EO.T @ C_EN, C_EN.T @ w_ON, C_EN.T @ wd_ON


@pytest.mark.parametrize("force_on_orbit", [False, True])
def test_frame_rates_match_finite_differences_of_the_frame_along_a_trajectory(force_on_orbit):
    """J2 + tether at 1 A: omega_{O/N} is exact; omega_{O/N}' is exact but for lambda_D' o3, the rate of the
    tether's part of F_O's turn about o3 (r a_D2 / h), which is left out (docs/model/orbit-state.md).

    Differences along the model's own flow, y +- h y' (an O(h^2) error, as on the trajectory)."""
    cfg = cartesian(environment={"gravity": "j2"}, discretization={"num_elements": 4},
                    model={"tether_force_on_orbit": force_on_orbit})
    sim = Simulation(cfg)
    y = sim.advance(700.0).copy()
    model, t = sim.model, sim.t
    yp = model.rhs(t, y)
    C_ON, w, wd = _rates_N(model, y, yp)
    lam = C_ON[2] @ w
    assert abs(lam) > 1e-7  # J2's turn about o3 (1.6e-6 rad/s at most at 400 km, 51.6 deg)
    h = 0.05  # s: a truncation of (|w| h)^2 ~ 3e-9 relative
    Cp, Cm = model.frames(y + h * yp), model.frames(y - h * yp)
    omega = _omega_N(Cm.C_EO.T @ Cm.C_EN, Cp.C_EO.T @ Cp.C_EN, C_ON, h)
    np.testing.assert_allclose(omega, w, rtol=0, atol=1e-8 * np.linalg.norm(w))
    h = 0.5  # s: (|w| h)^2 ~ 3e-7; y' is solved to ~1e-13 of its largest entry, which h must beat
    plus, minus = y + h * yp, y - h * yp
    wp, wm = _rates_N(model, plus, model.rhs(t + h, plus))[1], _rates_N(model, minus, model.rhs(t - h, minus))[1]
    err = C_ON @ ((wp - wm) / (2 * h) - wd)  # in F_O: along-track, normal, radial
    assert np.linalg.norm(wd) > 1e-9
    if not force_on_orbit:  # the perturbation is the zonal gravity, a function of the state: all exact
        assert np.abs(err).max() < 1e-5 * np.linalg.norm(wd)
    else:
        assert np.abs(err[:2]).max() < 1e-5 * np.linalg.norm(wd)  # o1, o2: exact
        # o3: the rate of lambda_D = r a_D2 / h, the tether's part of the turn (a_D2 from the reaction)
        def lam_D(yy, tt):
            C_EO, C_EN, w_ON, _, a_O = K.residual_frames(yy, model.rhs(tt, yy), model.params)
            l, hh, r, *_ = cartesian_frame_t(yy[S.ORBIT], MU)
            return r * (a_O[1] - (C_EO.T @ K.zonal_gravity(r * C_EO[:, 2], C_EN, model.params))[1]) / hh
        lam_D_dot = (lam_D(plus, t + h) - lam_D(minus, t - h)) / (2 * h)
        assert abs(err[2] - lam_D_dot) < 1e-3 * abs(lam_D_dot) + 1e-5 * np.linalg.norm(wd)


# ----------------------------------------------------------------------------- Kepler
def kepler_position(elements: np.ndarray, t: float) -> np.ndarray:
    """Position on the Keplerian orbit of ``elements`` at time t (Kepler's equation by Newton; Vallado Alg. 2)."""
    a, e, raan, inc, argp, nu0 = elements
    n = math.sqrt(MU / a**3)
    E0 = 2 * math.atan2(math.sqrt(1 - e) * math.sin(nu0 / 2), math.sqrt(1 + e) * math.cos(nu0 / 2))
    M = E0 - e * math.sin(E0) + n * t
    E = M
    for _ in range(30):
        E -= (E - e * math.sin(E) - M) / (1 - e * math.cos(E))
    nu = 2 * math.atan2(math.sqrt(1 + e) * math.sin(E / 2), math.sqrt(1 - e) * math.cos(E / 2))
    return position_velocity_N(np.array([a, e, raan, inc, argp, nu]), MU)[0]


@pytest.mark.parametrize("orbit", [{"semi_major_axis": 7.0e6, "eccentricity": 0.05, "raan_deg": 40.0,
                                    "arg_periapsis_deg": 30.0, "true_anomaly_deg": 10.0},
                                   {"eccentricity": 0.0, "inclination_deg": 0.0, "true_anomaly_deg": 0.0}])
def test_keplerian_orbit_without_tether_force_is_the_analytic_orbit(orbit):
    """Tether force off, point mass: G_A follows the two-body orbit; also at e = 0, I = 0."""
    cfg = cartesian(discretization={"num_elements": 2}, model={"tether_force_on_orbit": False},
                    orbit=orbit, integrator={"rtol": 1e-10, "atol": 1e-10})
    sim = Simulation(cfg)
    el0 = sim.model.orbit_elements(sim.y).copy()
    T = orbital_period(cfg.orbit.semi_major_axis, cfg.environment.mu)
    for t in (0.3 * T, 1.0 * T):
        y = sim.advance(t)
        assert np.linalg.norm(y[:3] - kepler_position(el0, t)) < 2e-4  # m (relative 3e-11)
        # the classical elements as outputs: constant but for the fast angle
        el = sim.model.orbit_elements(y)
        assert abs(el[0] - el0[0]) < 1e-3 and abs(el[1] - el0[1]) < 1e-10


# ----------------------------------------------------------------------------- conservation
@pytest.mark.parametrize("gravity", ["point_mass", "j2"])
def test_conservative_system_keeps_energy_and_angular_momentum(gravity):
    """i = 0, c = 0, field off, gravity-gradient torques off (their reaction on the orbits is left out):
    E and H about O (with J2, H . n3) are invariants; 600 s at rtol 1e-10, N_e = 4.

    Measured: |E - E0| <= 2.1e-3 J (1.2e-13 of E; the classical elements 6.5e-5 J), |H - H0| <= 5.9e-14 of
    |H| (classical 1.7e-15): both at the rounding of the state, whose random walk over the ~2e4 steps is larger
    for position and velocity (7e6 m, 7.7 km/s, changing every step) than for elements that barely move.
    The walk depends on the rounding of every step: after a change of the Newton solve's summation order
    (same accuracy: backward error 1e-8 and agreement with spsolve to 1e-11 both before and after) the same
    runs took 25,442 and 30,146 steps instead of 28,746 and 27,222 and |E - E0| reached 5.9e-3 J (3.4e-13 of
    E) with J2. The bound, 6e-13 of E (1e-2 J), is 100 times below the integrator's tolerance (rtol 1e-10 of
    E) and a million below the kilojoules an energy-inconsistent coupling gained (docs/model/end-coupling.md)."""
    cfg = cartesian(discretization={"num_elements": 4}, scenario={"current": 0.0}, tether={"damping": 0.0},
                    environment={"magnetic_field": False, "gravity": gravity},
                    integrator={"rtol": 1e-10, "atol": 1e-10},
                    model={"gravity_gradient_torque": False})
    sim = Simulation(cfg)
    E0, H0 = total_energy(sim.model, sim.y)["total"], angular_momentum(sim.model, sim.y)
    keep = slice(2, 3) if gravity == "j2" else slice(0, 3)
    for t in (200.0, 400.0, 600.0):
        y = sim.advance(t)
        assert abs(total_energy(sim.model, y)["total"] - E0) < 6e-13 * abs(E0)  # 1e-2 J
        assert np.abs(angular_momentum(sim.model, y)[keep] - H0[keep]).max() < 3e-13 * np.linalg.norm(H0)
    if gravity == "j2":  # the zonal torque turns H: the check above is not trivially met
        assert np.linalg.norm(angular_momentum(sim.model, y)[:2] - H0[:2]) > 1e-9 * np.linalg.norm(H0)


# ----------------------------------------------------------------------------- the cross-check
def test_classical_and_cartesian_states_run_the_same_physics():
    """The default scenario (i = 1 A), 600 s at N_e = 4 in both states: the differences are the integrator's
    and fall with its tolerance; the paper's Keplerian frame (eqs. 5-6) differs by a model error instead."""
    base = SimulationConfig().replace(scenario={"duration": 600.0})
    diff = {}
    for tol in (1e-8, 1e-10):
        diff[tol] = crosscheck(base.replace(integrator={"rtol": tol, "atol": tol}), 4, 600.0 / 5553.6, 20.0)
    loose, tight = diff[1e-8], diff[1e-10]
    assert loose["max_dr_A_m"] < 1e-3 and loose["max_dalpha_rad"] < 1e-8 and loose["max_dbeta_rad"] < 1e-8
    assert tight["max_dr_A_m"] < loose["max_dr_A_m"] / 10
    assert tight["max_dalpha_rad"] < loose["max_dalpha_rad"] / 10
    # the paper's frame rates (classical only): their model error is far above the states' difference
    cfg = base.replace(discretization={"num_elements": 4}, integrator={"rtol": 1e-10, "atol": 1e-10})
    eqs56 = sampled_run(cfg.replace(model={"orbital_frame": "paper"}), 600.0 / 5553.6, 20.0)
    exact = sampled_run(cfg.replace(model={"orbit_state": "cartesian"}), 600.0 / 5553.6, 20.0)
    assert np.abs(eqs56["libration"] - exact["libration"]).max() > 100 * tight["max_dalpha_rad"]


# ----------------------------------------------------------------------------- singular orbits
@pytest.mark.parametrize("orbit", [{"eccentricity": 0.0}, {"eccentricity": 0.0, "inclination_deg": 0.0},
                                   {"inclination_deg": 180.0}])
def test_circular_and_equatorial_mission_orbits_run_healthy(orbit):
    """config/mission.yaml (J2..J6, IGRF degree 13, cartesian), 600 s at N_e = 4, through e = 0 / at I = 0."""
    cfg = load_config(MISSION).replace(discretization={"num_elements": 4}, orbit=orbit)
    sim = Simulation(cfg)
    traj = sim.run(600.0, 30.0)
    assert sim.health.worst == "ok", sim.health.summary()
    el = sim.model.orbit_elements(traj.y)
    assert np.all(np.isfinite(el)) and np.all(np.isfinite(traj.y))
    if orbit.get("eccentricity") == 0.0:
        assert el[0, 1] < 1e-12 and el[-1, 1] > 1e-5  # from e = 0 out: J2 moves the osculating e
    if "inclination_deg" in orbit:
        assert abs(np.sin(el[:, 3])).max() < 1e-4  # stays (near) equatorial: prograde or retrograde


def test_the_classical_state_refuses_singular_orbits_and_the_cartesian_takes_them():
    for orbit, key in (({"eccentricity": 0.0}, "orbit.eccentricity"), ({"eccentricity": 5e-5}, "orbit.eccentricity"),
                       ({"inclination_deg": 0.0}, "orbit.inclination_deg"),
                       ({"inclination_deg": 180.0}, "orbit.inclination_deg")):
        with pytest.raises(ParameterError) as err:
            SimulationConfig().replace(orbit=orbit)
        assert err.value.key == key and "model.orbit_state: classical" in str(err.value)
        assert "must be" in str(err.value) and "cartesian" in str(err.value)
        taken = cartesian(orbit=orbit).orbit
        assert all(getattr(taken, k) == v for k, v in orbit.items())
    for orbit, key in (({"eccentricity": -0.1}, "orbit.eccentricity"), ({"inclination_deg": 180.5},
                                                                        "orbit.inclination_deg")):
        with pytest.raises(ParameterError, match="out of range") as err:
            cartesian(orbit=orbit)
        assert err.value.key == key
    with pytest.raises(ParameterError) as err:
        cartesian(model={"orbital_frame": "paper"})
    assert err.value.key == "model.orbital_frame"
    # the order of changes does not matter: a singular orbit with the state that takes it, in one call
    both = SimulationConfig().replace(orbit={"eccentricity": 0.0}, model={"orbit_state": "cartesian"})
    assert both.orbit.eccentricity == 0.0


def test_state_names_and_initial_state():
    model = EDTModel(cartesian(discretization={"num_elements": 2}))
    names = model.layout.names(model.tether.labels)
    assert names[:7] == ["rx", "ry", "rz", "vx", "vy", "vz", "qA0"] and len(names) == model.layout.size
    classical = EDTModel(SimulationConfig().replace(discretization={"num_elements": 2}))
    y, y0 = initial_state(model), initial_state(classical)
    np.testing.assert_allclose(y[S.ORBIT], np.concatenate(position_velocity_N(y0[S.ORBIT], MU)), rtol=1e-15)
    np.testing.assert_array_equal(y[S.N_GLOBAL:], y0[S.N_GLOBAL:])
    np.testing.assert_allclose(y[S.ORBIT.stop:S.N_GLOBAL], y0[S.ORBIT.stop:S.N_GLOBAL], rtol=1e-14, atol=1e-17)
    np.testing.assert_allclose(model.orbit_elements(y), y0[S.ORBIT], rtol=1e-12, atol=1e-15)


def test_the_manufactured_solutions_refuse_the_cartesian_state():
    """The forcing is refused before it is compiled (any forcing object: the check is the model's)."""
    with pytest.raises(ValueError, match="classical orbit state"):
        EDTModel(cartesian(discretization={"num_elements": 2}), forcing=object())


@pytest.mark.ros
def test_the_node_publishes_classical_elements_for_the_cartesian_state(rclpy_module):
    from edt_ros.convert import SampleMessages

    model = EDTModel(cartesian(discretization={"num_elements": 2}, orbit={"eccentricity": 0.01,
                                                                          "true_anomaly_deg": 20.0}))
    y = initial_state(model)
    messages = SampleMessages(model, np.linspace(0.0, model.L, 3))
    messages.serialize(0.0, y, 1.0, 1.0)
    np.testing.assert_allclose(messages._fields["orbit"]["position"], model.orbit_elements(y), rtol=1e-12)
    assert messages._fields["orbit"]["position"][1] == pytest.approx(0.01, rel=1e-12)


# ----------------------------------------------------------------------------- long checks (slow)
@pytest.mark.slow
def test_cross_check_over_three_orbits_at_the_default_mesh():
    """The default scenario, 3 orbits at N_e = 10: the same run in both states (20 orbits measured:
    1.6e-8 rad in alpha and beta, 2e-7 in the per-orbit decay; docs/model/orbit-state.md#verification)."""
    row = crosscheck(SimulationConfig(), 10, 3.0, 55.536)
    print(row)
    assert row["max_dalpha_rad"] < 1e-7 and row["max_dbeta_rad"] < 1e-7 and row["max_dtension_N"] < 1e-3
    assert row["max_rel_ddecay"] < 1e-5 and row["max_dr_A_m"] < 1.0
    for state in ("classical", "cartesian"):
        assert row[state]["health"] == "ok" and row[state]["slack_fraction_max"] == 0.0


@pytest.mark.slow
@pytest.mark.parametrize("elements", [4, 10, 32])
def test_conservative_budgets_over_two_orbits_at_several_meshes(elements):
    """i = 0, c = 0, field off, gravity-gradient torques off, rtol 1e-8: E and H over 2 orbits (5 orbits
    measured: |dE| <= 1.3e-10 of E, |dH| <= 6.7e-11 of |H| at N_e = 4, 10; falling 50-fold at rtol 1e-10)."""
    from edt_dynamics.studies.orbitstate import budget

    row = budget(SimulationConfig(), elements, 2.0, 1e-8, 500.0)
    print(row)
    assert row["max_dE_rel"] < 3e-10 and row["max_dH_rel"] < 3e-10


@pytest.mark.slow
@pytest.mark.parametrize("inclination", [51.6, 0.0])
def test_the_mission_profile_flies_twenty_circular_orbits(inclination):
    """config/mission.yaml at e = 0 (and equatorial), 20 orbits at N_e = 10 through the core: healthy, no slack."""
    cfg = load_config(MISSION).replace(orbit={"inclination_deg": inclination})
    assert cfg.orbit.eccentricity == 0.0 and cfg.discretization.num_elements == 10
    sim = Simulation(cfg)
    traj = sim.run(20 * orbital_period(cfg.orbit.semi_major_axis, cfg.environment.mu), 55.536)
    summary = sim.health.summary()
    print(summary["extremes"])
    assert sim.health.worst == "ok", summary
    assert summary["extremes"]["tension_min"] > 1.0 and summary["extremes"]["slack_fraction"] == 0.0
    assert np.all(np.isfinite(traj.y))
