"""Zonal gravity (edt_dynamics.gravity, docs/model/equations.md#zonal-gravity): the field, A's secular
J2 rates against the first-order theory, and the energy of the conservative system with J2..J6."""

import math

import numpy as np
import pytest

from edt_dynamics.diagnostics import total_energy
from edt_dynamics.gravity import (
    EGM2008_RADIUS,
    zonal_acceleration_t,
    zonal_coefficients,
    zonal_potential,
)
from edt_dynamics.orbit import orbital_period
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_dynamics.simulation import Simulation

MU = 3.986004418e14
K = (0.0, 0.0, 1.0)


def test_j_n_are_egm2008():
    # J_n = -sqrt(2n + 1) C_n0 with the tide-free, fully normalised C_n0 of the ICGEM file EGM2008.gfc
    # (Pavlis et al. 2012): -0.484165143790815e-3, 0.957161207093473e-6, 0.539965866638991e-6,
    # 0.686702913736681e-7, -0.149953927978527e-6
    C = [-0.484165143790815e-3, 0.957161207093473e-6, 0.539965866638991e-6, 0.686702913736681e-7,
         -0.149953927978527e-6]
    want = [-math.sqrt(2 * n + 1) * c for n, c in zip(range(2, 7), C, strict=True)]
    J = zonal_coefficients(6)
    np.testing.assert_allclose(J[2:], want, rtol=1e-15)
    assert J[2] == pytest.approx(1.08263e-3, rel=1e-5)  # the textbook J2
    assert EGM2008_RADIUS == 6378136.3
    assert np.all(zonal_coefficients(0) == 0.0) and np.all(zonal_coefficients(2)[3:] == 0.0)


def test_j2_acceleration_is_the_closed_form():
    # the Cartesian J2 acceleration (Vallado, Fundamentals of Astrodynamics and Applications, 4th ed., Sec. 8.7)
    J2 = zonal_coefficients(2)[2]
    rng = np.random.default_rng(3)
    for x in rng.normal(size=(20, 3)):
        x = x / np.linalg.norm(x) * rng.uniform(6.6e6, 8e6)
        r, z = np.linalg.norm(x), x[2]
        k = -1.5 * J2 * MU * EGM2008_RADIUS**2 / r**5
        want = k * np.array([x[0] * (1 - 5 * z * z / r**2), x[1] * (1 - 5 * z * z / r**2), z * (3 - 5 * z * z / r**2)])
        got = np.array(zonal_acceleration_t(tuple(x), K, MU, EGM2008_RADIUS, zonal_coefficients(2), 2))
        np.testing.assert_allclose(got, want, rtol=1e-13, atol=1e-13 * np.linalg.norm(want))


@pytest.mark.parametrize("degree", [2, 3, 6])
def test_acceleration_is_minus_the_gradient_of_the_potential(degree):
    J = zonal_coefficients(degree)
    rng = np.random.default_rng(degree)
    for _ in range(10):
        x = rng.normal(size=3)
        x *= rng.uniform(6.5e6, 8e6) / np.linalg.norm(x)
        a = np.array(zonal_acceleration_t(tuple(x), K, MU, EGM2008_RADIUS, J, degree))
        grad = np.empty(3)
        for i in range(3):
            d = np.zeros(3)
            d[i] = 2.0  # m: central difference, truncation (2 m / 7000 km)^2
            grad[i] = (zonal_potential(tuple(x + d), K, MU, EGM2008_RADIUS, J, degree)
                       - zonal_potential(tuple(x - d), K, MU, EGM2008_RADIUS, J, degree)) / (2 * d[i])
        np.testing.assert_allclose(a, -grad, atol=1e-7 * np.linalg.norm(a))


def test_the_polar_axis_is_any_frame_s():
    """a_J turns with the frame: the same point and axis in rotated components give the rotated acceleration."""
    J = zonal_coefficients(4)
    x = np.array([3.1e6, -4.2e6, 4.6e6])
    c, s = math.cos(0.7), math.sin(0.7)
    C = np.array([[1.0, 0.0, 0.0], [0.0, c, s], [0.0, -s, c]]) @ np.array([[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]])
    a_N = np.array(zonal_acceleration_t(tuple(x), K, MU, EGM2008_RADIUS, J, 4))
    a_X = np.array(zonal_acceleration_t(tuple(C @ x), tuple(C @ np.array(K)), MU, EGM2008_RADIUS, J, 4))
    np.testing.assert_allclose(a_X, C @ a_N, atol=1e-15 * np.linalg.norm(a_N) * 10)


def _mean_rates(inclination_deg: float, orbits: int = 3, samples: int = 200):
    """Mean RAAN and perigee rates of A's orbit (tether force off, J2 only): averages of the osculating
    elements over whole orbits, and the first-order theory's rates at the mean a, e, I."""
    a0 = 7.0e6
    cfg = SimulationConfig().replace(
        discretization={"num_elements": 2}, model={"tether_force_on_orbit": False},
        orbit={"semi_major_axis": a0, "eccentricity": 0.05, "inclination_deg": inclination_deg,
               "arg_periapsis_deg": 30.0, "raan_deg": 40.0},
        environment={"gravity": "j2", "magnetic_field": False},
        integrator={"rtol": 1e-10, "atol": 1e-10},
    )
    sim = Simulation(cfg)
    T = orbital_period(a0, MU)
    traj = sim.run(orbits * T, T / samples)
    t, el = traj.t, traj.y[:, :6]

    def orbit_mean(x, k):
        window = slice(k * samples, (k + 1) * samples + 1)
        return np.trapezoid(x[window], t[window]) / T

    a, e, inc = (np.mean([orbit_mean(el[:, j], k) for k in range(orbits)]) for j in (0, 1, 3))
    measured = [(orbit_mean(x, orbits - 1) - orbit_mean(x, 0)) / ((orbits - 1) * T)
                for x in (np.unwrap(el[:, 2]), np.unwrap(el[:, 4]))]
    # Vallado eqs. 9-41 and 9-42: dOmega/dt = -3/2 n J2 (R/p)^2 cos I, domega/dt = 3/4 n J2 (R/p)^2 (5 cos^2 I - 1)
    n, p, J2 = math.sqrt(MU / a**3), a * (1 - e * e), zonal_coefficients(2)[2]
    theory = [-1.5 * n * J2 * (EGM2008_RADIUS / p) ** 2 * math.cos(inc),
              0.75 * n * J2 * (EGM2008_RADIUS / p) ** 2 * (5 * math.cos(inc) ** 2 - 1)]
    return measured, theory


@pytest.mark.parametrize("inclination_deg", [51.6, 97.0])
def test_nodal_regression_and_apsidal_rates_follow_secular_j2_theory(inclination_deg):
    """3 orbits, a = 7000 km, e = 0.05: within 0.5 % (0.08 % and 0.11 % measured at 51.6 deg)."""
    (raan_rate, argp_rate), (raan_theory, argp_theory) = _mean_rates(inclination_deg)
    assert raan_rate == pytest.approx(raan_theory, rel=5e-3)
    assert argp_rate == pytest.approx(argp_theory, rel=5e-3)
    assert abs(raan_theory) * 86400 > math.radians(0.5)  # per day: the effect is not too small to see


def _conservative(gravity: str, tol: float, frame: str = "osculating") -> SimulationConfig:
    return SimulationConfig().replace(
        discretization={"num_elements": 4}, scenario={"current": 0.0}, tether={"damping": 0.0},
        integrator={"rtol": tol, "atol": tol}, model={"orbital_frame": frame},
        environment={"gravity": gravity, "zonal_degree": 6, "magnetic_field": False},
    )


def _drift(cfg: SimulationConfig, duration: float = 600.0) -> tuple[float, float]:
    sim = Simulation(cfg)
    traj = sim.run(duration, duration / 10)
    E = np.array([total_energy(sim.model, y)["total"] for y in traj.y])
    return float(np.abs(E - E[0]).max()), float(abs(E[0]))


def test_energy_with_the_zonal_potential_is_conserved_and_its_drift_follows_the_tolerance():
    """Undamped, unpowered, field off, J2..J6: E (with the zonal potential) is constant to the integrator's
    error, which falls with rtol. Without the zonal potential in E, or with the paper's Keplerian frame
    rates (which miss the zonal turn of F_O about o3), the same runs drift by joules to kilojoules."""
    loose, scale = _drift(_conservative("zonal", 1e-6))
    tight, _ = _drift(_conservative("zonal", 1e-10))
    assert tight < 1e-12 * scale  # 6.7e-4 J of 1.8e10 J measured at rtol 1e-10 (J2 alone)
    assert tight < loose / 3
    paper_frame, _ = _drift(_conservative("zonal", 1e-10, frame="paper"))
    assert paper_frame > 1e4 * tight  # 4.6 kJ measured (J2 alone)


def test_the_energy_without_the_zonal_potential_is_not_conserved():
    sim = Simulation(_conservative("zonal", 1e-10))
    traj = sim.run(600.0, 60.0)
    E = [total_energy(sim.model, y) for y in traj.y]
    without = np.array([e["total"] - e["gravity_zonal"] for e in E])
    with_ = np.array([e["total"] for e in E])
    assert np.abs(without - without[0]).max() > 1e5 * np.abs(with_ - with_[0]).max()


@pytest.mark.parametrize("changes, key", [
    ({"gravity": "j3"}, "environment.gravity"),
    ({"gravity": "zonal", "zonal_degree": 7}, "environment.zonal_degree"),
    ({"gravity": "zonal", "zonal_degree": 1}, "environment.zonal_degree"),
    ({"gravity_radius": 1.0}, "environment.gravity_radius"),
])
def test_bad_gravity_settings_fail_naming_the_key(changes, key):
    with pytest.raises(ParameterError) as err:
        SimulationConfig().replace(environment=changes)
    assert err.value.key == key and "\n" not in str(err.value)


@pytest.mark.slow
def test_the_energy_floor_with_j2_is_the_work_of_the_tethers_lambda_dot():
    """The tolerance-independent floor (0.061 J per orbit) is the work of the term F_O's rates still leave
    out: the derivative of the tether's part of the turn about o3, lambda_T = r a_D2 / h - lambda_J
    (docs/model/end-coupling.md, condition 1). Its missing fictitious force m (lambda_T' o3) x r on B and the
    tether, integrated along the run (800 samples), accounts for E - E0 (sign aside): peak 0.067 J, within
    0.014 J along the orbit, correlation 0.986 (0.025 J and 0.945 with 200 samples: the difference quotient
    of lambda_T is the limit)."""
    from edt_dynamics import kernels as K
    from edt_dynamics import state as S
    from edt_dynamics.diagnostics import snapshot
    from edt_dynamics.model import make_frames

    cfg = _conservative("j2", 1e-11)
    sim = Simulation(cfg)
    model, n = sim.model, 800
    traj = sim.run(5553.6, 5553.6 / n)
    E = np.array([total_energy(model, y)["total"] for y in traj.y])
    lam_T, power = [], []
    for t, y in zip(traj.t, traj.y, strict=True):
        fr = make_frames(y[S.ORBIT], y[S.LIBRATION_STATE], model.mu)
        a_D = K.disturbance_from_element_rates(y[S.ORBIT], model.rhs(t, y)[S.ORBIT], fr.l, fr.h, fr.r, model.mu)
        lam_T.append(fr.r * a_D[1] / fr.h - K.zonal_frame_turn(y[S.ORBIT], fr.C_EO, fr.C_EN, model.params))
    lam_T_dot = np.gradient(np.array(lam_T), traj.t)
    for k, (t, y) in enumerate(zip(traj.t, traj.y, strict=True)):
        fr = make_frames(y[S.ORBIT], y[S.LIBRATION_STATE], model.mu)
        snap = snapshot(model, y, model.tether.s, yp=model.rhs(t, y))
        d_N = fr.C_EN.T @ (lam_T_dot[k] * fr.C_EO[:, 2])
        p = cfg.body_b.mass * np.cross(d_N, snap.r_B_N - snap.P_A_N) @ snap.v_B_N
        rel = snap.R_T_N - snap.P_A_N[:, None]
        p += model.rho * np.sum(model.tether.weights * np.sum(np.cross(d_N[:, None], rel, axis=0) * snap.V_T_N, axis=0))
        power.append(p)
    power = np.array(power)
    work = np.concatenate([[0.0], np.cumsum(0.5 * (power[1:] + power[:-1]) * np.diff(traj.t))])
    drift = E - E[0]
    assert np.abs(drift).max() > 0.03  # J: the floor is there
    assert np.abs(drift + work).max() < 0.3 * np.abs(drift).max()  # 0.014 J of 0.067 J measured
    assert np.corrcoef(drift, -work)[0, 1] > 0.95  # 0.986 measured
