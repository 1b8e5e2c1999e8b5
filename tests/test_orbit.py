"""Osculating-element orbit of G_A (edt_dynamics.orbit): eqs. (5)-(12) of Ellis & Hall 2009.

References: vis-viva and h = sqrt(mu a (1 - e^2)) (two-body problem, e.g. Vallado,
Fundamentals of Astrodynamics, ch. 2); Gauss's variational equations are checked
against finite differences of osculating elements of a Cartesian two-body +
constant-acceleration propagation, converted with an independent rv -> elements
routine (Vallado, Alg. 9, RV2COE).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from edt_dynamics.orbit import gauss_rates, orbit_kinematics, orbital_period, position_velocity_N

MU = 3.986004418e14  # m^3/s^2, docs/model/paper-notes.md

DEFAULT = np.array([6_778_137.0, 0.001, 0.0, math.radians(51.6), 0.0, 0.0])  # docs/model/paper-notes.md default orbit
GENERIC = np.array([7.4e6, 0.08, 0.7, 0.9, 2.1, 1.3])  # elliptic, inclined, all angles generic
CASES = [DEFAULT, GENERIC, np.array([1.2e7, 0.3, -1.0, 2.6, 4.0, 3.5])]


def rv_to_elements(r: np.ndarray, v: np.ndarray, mu: float = MU) -> np.ndarray:
    """Classical elements (a, e, Omega, I, omega, nu) of a Cartesian state (Vallado Alg. 9)."""
    rn = np.linalg.norm(r)
    h_vec = np.cross(r, v)
    h = np.linalg.norm(h_vec)
    e_vec = np.cross(v, h_vec) / mu - r / rn
    e = np.linalg.norm(e_vec)
    a = 1.0 / (2.0 / rn - v @ v / mu)
    inc = math.acos(h_vec[2] / h)
    n_vec = np.array([-h_vec[1], h_vec[0], 0.0])  # z x h, toward the ascending node
    raan = math.atan2(n_vec[1], n_vec[0])
    # Angles in the orbit plane measured with the orbit normal as the positive sense.
    h_hat = h_vec / h

    def angle(x, y):
        return math.atan2(np.cross(x, y) @ h_hat, x @ y)

    argp = angle(n_vec, e_vec)
    nu = angle(e_vec, r)
    return np.array([a, e, raan, inc, argp, nu])


def _wrap(x):
    return (x + math.pi) % (2 * math.pi) - math.pi


@pytest.mark.parametrize("elements", CASES)
def test_rv_to_elements_inverts_position_velocity(elements):
    # Self-check of the test's converter (it is the reference for the Gauss check below).
    r, v = position_velocity_N(elements, MU)
    back = rv_to_elements(r, v)
    np.testing.assert_allclose(back[:2], elements[:2], rtol=1e-12)
    np.testing.assert_allclose(_wrap(back[2:] - elements[2:]), 0.0, atol=1e-10)


def test_zero_disturbance_gives_only_mean_motion_of_nu():
    # Eq. (12) with a_D = 0: nu_dot = h / r^2; eqs. (7)-(11) vanish.
    for el in CASES:
        kin = orbit_kinematics(el, MU)
        rates = gauss_rates(el, np.zeros(3), kin)
        np.testing.assert_array_equal(rates[:5], 0.0)
        a, e, nu = el[0], el[1], el[5]
        l = a * (1 - e * e)
        r = l / (1 + e * math.cos(nu))
        assert rates[5] == pytest.approx(math.sqrt(MU * l) / r**2, rel=1e-15)


def test_kinematics_eqs_5_6():
    # Eq. (5): omega_ON = h / r^2 o2; eq. (6): its rate -2 mu e sin(nu) / r^3 o2, which is
    # d/dt (h / r^2) along the Keplerian orbit (checked by a central difference in nu).
    el = GENERIC
    kin = orbit_kinematics(el, MU)
    a, e, nu = el[0], el[1], el[5]
    l = a * (1 - e * e)
    assert kin.l == pytest.approx(l, rel=1e-15)
    assert kin.h == pytest.approx(math.sqrt(MU * l), rel=1e-15)
    assert kin.r == pytest.approx(l / (1 + e * math.cos(nu)), rel=1e-15)
    np.testing.assert_allclose(kin.omega_ON_O, [0.0, kin.h / kin.r**2, 0.0], rtol=1e-15)
    d = 1e-5

    def w(nu_):
        return orbit_kinematics(np.r_[el[:5], nu_], MU).omega_ON_O[1]

    wdot_fd = (w(nu + d) - w(nu - d)) / (2 * d) * (kin.h / kin.r**2)
    np.testing.assert_allclose(kin.omega_dot_ON_O, [0.0, wdot_fd, 0.0], rtol=1e-8)


@pytest.mark.parametrize("elements", CASES)
def test_two_body_invariants(elements):
    # Vis-viva: v^2/2 - mu/r = -mu/(2a); |r x v| = h = sqrt(mu a (1 - e^2)).
    r, v = position_velocity_N(elements, MU)
    a, e = elements[0], elements[1]
    energy = 0.5 * v @ v - MU / np.linalg.norm(r)
    assert energy == pytest.approx(-MU / (2 * a), rel=1e-13)
    kin = orbit_kinematics(elements, MU)
    assert np.linalg.norm(np.cross(r, v)) == pytest.approx(math.sqrt(MU * a * (1 - e * e)), rel=1e-13)
    assert np.linalg.norm(np.cross(r, v)) == pytest.approx(kin.h, rel=1e-13)
    assert np.linalg.norm(r) == pytest.approx(kin.r, rel=1e-15)
    # Eccentricity vector magnitude (Laplace-Runge-Lenz).
    e_vec = np.cross(v, np.cross(r, v)) / MU - r / np.linalg.norm(r)
    assert np.linalg.norm(e_vec) == pytest.approx(e, rel=1e-9, abs=1e-12)


def test_along_track_disturbance_raises_semi_major_axis():
    # Eq. (7): a_dot = 2 a^2 / h [(e sin nu) a_D3 + (l / r) a_D1]: a prograde push raises a
    # (this is how a thrusting EDT boosts its orbit), a retrograde one (drag) lowers it.
    kin = orbit_kinematics(DEFAULT, MU)
    up = gauss_rates(DEFAULT, np.array([1e-6, 0.0, 0.0]), kin)
    down = gauss_rates(DEFAULT, np.array([-1e-6, 0.0, 0.0]), kin)
    assert up[0] > 0 > down[0]
    # Near-circular: a_dot ~ 2 a_D1 / n (= 2 a^2 a_D1 / h for e -> 0).
    n = math.sqrt(MU / DEFAULT[0] ** 3)
    assert up[0] == pytest.approx(2e-6 / n, rel=3e-3)
    # An out-of-plane push leaves a and e unchanged.
    side = gauss_rates(DEFAULT, np.array([0.0, 1e-6, 0.0]), kin)
    assert side[0] == 0.0 and side[1] == 0.0


def test_normal_disturbance_turns_the_plane():
    # Eqs. (9)-(10) at the ascending node (omega + nu = 0): only I changes, by r a_D2 / h.
    el = DEFAULT
    kin = orbit_kinematics(el, MU)
    rates = gauss_rates(el, np.array([0.0, 1e-6, 0.0]), kin)
    assert rates[3] == pytest.approx(kin.r * 1e-6 / kin.h, rel=1e-14)
    assert rates[2] == pytest.approx(0.0, abs=1e-25)


def _propagate_elements(elements, a_D_N, times):
    """Osculating elements along r'' = -mu r / |r|^3 + a_D_N (constant inertial a_D_N)."""
    r0, v0 = position_velocity_N(elements, MU)

    def rhs(_t, y):
        r = y[:3]
        return np.concatenate([y[3:], -MU * r / np.linalg.norm(r) ** 3 + a_D_N])

    out = []
    for t in times:
        if t == 0.0:
            y = np.concatenate([r0, v0])
        else:
            sol = solve_ivp(rhs, (0.0, t), np.concatenate([r0, v0]), method="DOP853",
                            rtol=1e-13, atol=1e-12)
            assert sol.success
            y = sol.y[:, -1]
        out.append(rv_to_elements(y[:3], y[3:]))
    out = np.array(out)
    out[:, 2:] = np.unwrap(out[:, 2:], axis=0)
    return out


def _fd_rates(elements, a_D_N, h):
    """Five-point central difference (error O(h^4)) of the osculating elements at t = 0."""
    E = _propagate_elements(elements, a_D_N, [-2 * h, -h, 0.0, h, 2 * h])
    return (E[0] - 8 * E[1] + 8 * E[3] - E[4]) / (12 * h)


@pytest.mark.parametrize("elements", [GENERIC, CASES[2]], ids=["generic", "high-e-retrograde"])
def test_gauss_rates_match_cartesian_finite_difference(elements):
    # Gauss's equations are exact instantaneous rates for any disturbance, so they must match
    # d/dt of the osculating elements of the perturbed Cartesian motion. To isolate the
    # disturbance part (and cancel the FD truncation of the large Keplerian nu_dot), subtract
    # the same finite difference of the undisturbed motion.
    kin = orbit_kinematics(elements, MU)
    a_D_O = np.array([2.0e-3, -1.5e-3, 1.0e-3])  # m/s^2: along-track, normal, radial; all nonzero
    a_D_N = kin.C_ON.T @ a_D_O
    h = 5.0  # s
    fd = _fd_rates(elements, a_D_N, h) - _fd_rates(elements, np.zeros(3), h)
    gauss = gauss_rates(elements, a_D_O, kin) - gauss_rates(elements, np.zeros(3), kin)
    # Every component is exercised (no accidental zero).
    assert np.all(np.abs(gauss) > 1e-12)
    np.testing.assert_allclose(fd, gauss, rtol=1e-7, atol=0)  # observed ~1e-9


def test_gauss_total_nu_rate_matches_finite_difference():
    # The full nu_dot (Keplerian h/r^2 plus eq. (12)'s disturbance terms) against the FD.
    el = GENERIC
    kin = orbit_kinematics(el, MU)
    a_D_O = np.array([-1.0e-3, 5.0e-4, 2.0e-3])
    fd = _fd_rates(el, kin.C_ON.T @ a_D_O, 5.0)
    np.testing.assert_allclose(fd[5], gauss_rates(el, a_D_O, kin)[5], rtol=1e-9)


def test_orbital_period():
    # Kepler's third law; docs/model/paper-notes.md default orbit: T ~ 5553.6 s (scenario.duration default).
    assert orbital_period(DEFAULT[0], MU) == pytest.approx(2 * math.pi * math.sqrt(DEFAULT[0] ** 3 / MU))
    assert orbital_period(DEFAULT[0], MU) == pytest.approx(5553.6, abs=0.1)
