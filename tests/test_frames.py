"""Frames, DCMs and quaternion kinematics (edt_dynamics.frames).

Conventions under test (module docstring): ``v_X = C_XY @ v_Y``; rows of C_XY
are X's axes in Y; quaternions scalar-first, body to inertial, with
``q' = q (x) (0, w_B) / 2``. Frame definitions: Ellis & Hall 2009, Sec. II.A
(F_O: o3 radial, o2 orbit normal; F_E: 2-1 sequence (alpha, -beta), eq. (13)).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.linalg import expm
from scipy.spatial.transform import Rotation

from edt_dynamics.frames import (
    QUATERNION_NORM_GAIN,
    C_EO_from_libration,
    C_ON_from_elements,
    cross,
    dcm_to_quat,
    omega_EO_in_E,
    quat_rate,
    quat_to_dcm,
    rot1,
    rot2,
    rot3,
    skew,
)
from edt_dynamics.orbit import position_velocity_N

MU = 3.986004418e14  # docs/model/paper-notes.md


def _quat_mul(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    """Hamilton product p (x) q, scalar first (written out independently of the code under test)."""
    p0, pv = p[0], np.asarray(p[1:])
    q0, qv = q[0], np.asarray(q[1:])
    return np.concatenate([[p0 * q0 - pv @ qv], p0 * qv + q0 * pv + np.cross(pv, qv)])


def _random_unit_quats(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    q = rng.normal(size=(n, 4))
    return q / np.linalg.norm(q, axis=1, keepdims=True)


# ---------------------------------------------------------------------------
# Elementary rotations
# ---------------------------------------------------------------------------


@pytest.mark.parametrize("rot", [rot1, rot2, rot3])
@pytest.mark.parametrize("angle", [0.0, 0.3, -1.2, 2.9, math.pi])
def test_elementary_rotations_are_proper_orthonormal(rot, angle):
    C = rot(angle)
    np.testing.assert_allclose(C @ C.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(C) == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize(("rot", "axis"), [(rot1, 0), (rot2, 1), (rot3, 2)])
def test_elementary_rotations_are_passive(rot, axis):
    # Passive: the components of a fixed vector in a frame turned by +theta about
    # axis k equal those of the vector actively turned by -theta (scipy's from_rotvec is active).
    theta = 0.7
    rotvec = np.zeros(3)
    rotvec[axis] = -theta
    np.testing.assert_allclose(rot(theta), Rotation.from_rotvec(rotvec).as_matrix(), atol=1e-15)
    # The rotation axis itself is unchanged.
    e = np.eye(3)[axis]
    np.testing.assert_allclose(rot(theta) @ e, e, atol=1e-15)


def test_skew_and_cross_match_numpy():
    rng = np.random.default_rng(1)
    for _ in range(5):
        a, b = rng.normal(size=3), rng.normal(size=3)
        np.testing.assert_allclose(skew(a) @ b, np.cross(a, b), rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(cross(a, b), np.cross(a, b), rtol=1e-14, atol=1e-15)


# ---------------------------------------------------------------------------
# Orbital frame F_O
# ---------------------------------------------------------------------------


def _textbook_rv(a, e, raan, inc, argp, nu):
    """Vallado, Fundamentals of Astrodynamics, Alg. 10 (COE2RV): perifocal -> ECI."""
    p = a * (1 - e * e)
    r_pqw = p / (1 + e * math.cos(nu)) * np.array([math.cos(nu), math.sin(nu), 0.0])
    v_pqw = math.sqrt(MU / p) * np.array([-math.sin(nu), e + math.cos(nu), 0.0])
    # Active rotation of the perifocal frame: R3(-Omega) R1(-I) R3(-omega).
    R = (
        Rotation.from_rotvec([0, 0, raan])
        * Rotation.from_rotvec([inc, 0, 0])
        * Rotation.from_rotvec([0, 0, argp])
    ).as_matrix()
    return R @ r_pqw, R @ v_pqw


ELEMENT_CASES = [
    # (a, e, Omega, I, omega, nu)
    (6_778_137.0, 0.001, 0.0, math.radians(51.6), 0.0, 0.0),  # docs/model/paper-notes.md default orbit
    (7.5e6, 0.1, 0.4, 0.9, 1.1, 2.3),
    (2.0e7, 0.3, -2.0, 2.5, 4.0, -0.7),  # retrograde
]


@pytest.mark.parametrize("elements", ELEMENT_CASES)
def test_C_ON_axes_radial_and_orbit_normal(elements):
    C_ON = C_ON_from_elements(*elements[2:])
    np.testing.assert_allclose(C_ON @ C_ON.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(C_ON) == pytest.approx(1.0, abs=1e-14)

    r, v = _textbook_rv(*elements)
    o1, o2, o3 = C_ON  # rows: axes of F_O in F_N
    np.testing.assert_allclose(o3, r / np.linalg.norm(r), atol=1e-14)
    h = np.cross(r, v)
    np.testing.assert_allclose(o2, h / np.linalg.norm(h), atol=1e-14)
    # o1 = o2 x o3 points along-track (positive projection of v).
    np.testing.assert_allclose(o1, np.cross(o2, o3), atol=1e-14)
    assert o1 @ v > 0

    # The package's own position_velocity_N agrees with the textbook conversion.
    r_pkg, v_pkg = position_velocity_N(np.array(elements), MU)
    np.testing.assert_allclose(r_pkg, r, rtol=1e-13, atol=1e-6)
    np.testing.assert_allclose(v_pkg, v, rtol=1e-13, atol=1e-9)
    np.testing.assert_allclose(np.cross(r_pkg, v_pkg) / np.linalg.norm(h), o2, atol=1e-14)


def test_C_ON_known_polar_case():
    # Omega = 0, I = 90 deg, u = omega + nu = 90 deg: G_A sits over the north pole (+n3),
    # the ascending node is +n1, so the orbit normal is -n2 and the motion is toward -n1.
    C_ON = C_ON_from_elements(0.0, math.pi / 2, 0.0, math.pi / 2)
    np.testing.assert_allclose(C_ON, [[-1, 0, 0], [0, -1, 0], [0, 0, 1]], atol=1e-15)


# ---------------------------------------------------------------------------
# Tether frame F_E
# ---------------------------------------------------------------------------


@pytest.mark.parametrize(("alpha", "beta"), [(0.0, 0.0), (0.3, 0.0), (0.0, 0.4), (-0.7, 0.25), (2.0, -1.1)])
def test_C_EO_third_axis(alpha, beta):
    # Documented: e3 = sin(a)cos(b) o1 + sin(b) o2 + cos(a)cos(b) o3 (frames.C_EO_from_libration).
    C_EO = C_EO_from_libration(alpha, beta)
    np.testing.assert_allclose(C_EO @ C_EO.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(C_EO) == pytest.approx(1.0, abs=1e-15)
    e3 = [math.sin(alpha) * math.cos(beta), math.sin(beta), math.cos(alpha) * math.cos(beta)]
    np.testing.assert_allclose(C_EO[2], e3, atol=1e-15)
    # A 2-1 sequence: e1 has no o2 component (the first turn is about o2).
    assert C_EO[0, 1] == pytest.approx(0.0, abs=1e-15)


@pytest.mark.parametrize(
    ("alpha", "beta", "alpha_dot", "beta_dot"),
    [(0.3, -0.2, 0.7, 0.4), (-1.0, 0.9, -0.3, 1.5), (0.0, 0.0, 1.0, 0.0), (0.0, 0.0, 0.0, 1.0)],
)
def test_omega_EO_matches_finite_difference(alpha, beta, alpha_dot, beta_dot):
    # Poisson: for C_EO (O components -> E components), dC_EO/dt = -[w_EO^E]x C_EO,
    # so [w]x = -Cdot C^T. Central difference, error O(h^2) ~ 1e-12.
    def C(t):
        return C_EO_from_libration(alpha + alpha_dot * t, beta + beta_dot * t)

    h = 1e-6
    W = -(C(h) - C(-h)) / (2 * h) @ C(0.0).T
    np.testing.assert_allclose(W, -W.T, atol=1e-9)  # skew up to FD error
    w_fd = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(omega_EO_in_E(beta, alpha_dot, beta_dot), w_fd, atol=1e-9)


# ---------------------------------------------------------------------------
# Quaternions
# ---------------------------------------------------------------------------


def test_quat_to_dcm_matches_scipy():
    # scipy: scalar-last quaternion; as_matrix() maps body components to reference ones.
    for q in _random_unit_quats(20, seed=2):
        C = quat_to_dcm(q)
        ref = Rotation.from_quat([q[1], q[2], q[3], q[0]]).as_matrix()
        np.testing.assert_allclose(C, ref, atol=1e-14)


def test_quat_to_dcm_normalises():
    q = _random_unit_quats(1, seed=3)[0]
    np.testing.assert_allclose(quat_to_dcm(3.7 * q), quat_to_dcm(q), atol=1e-15)


def test_dcm_quat_round_trip_random():
    for q in _random_unit_quats(200, seed=4):
        C = quat_to_dcm(q)
        q2 = dcm_to_quat(C)
        assert np.linalg.norm(q2) == pytest.approx(1.0, abs=1e-14)
        assert q2[0] >= 0.0
        # q and -q are the same rotation; the code returns the q0 >= 0 one.
        np.testing.assert_allclose(q2, q if q[0] >= 0 else -q, atol=1e-13)
        np.testing.assert_allclose(quat_to_dcm(q2), C, atol=1e-14)


@pytest.mark.parametrize("axis", [0, 1, 2])
@pytest.mark.parametrize("angle", [math.pi, 0.999 * math.pi, 2.5])
def test_dcm_to_quat_near_half_turn(axis, angle):
    # Half turns have trace -1 and exercise the non-scalar branches of Shepperd's method.
    rotvec = np.zeros(3)
    rotvec[axis] = angle
    C = Rotation.from_rotvec(rotvec).as_matrix()
    q = dcm_to_quat(C)
    np.testing.assert_allclose(quat_to_dcm(q), C, atol=1e-14)
    expected = np.zeros(4)
    expected[0] = math.cos(angle / 2)
    expected[1 + axis] = math.sin(angle / 2)
    np.testing.assert_allclose(q, expected, atol=1e-14)


def test_quat_rate_is_half_q_times_omega_for_unit_q():
    rng = np.random.default_rng(5)
    for q in _random_unit_quats(10, seed=6):
        w = rng.normal(size=3)
        expected = 0.5 * _quat_mul(q, np.concatenate([[0.0], w]))
        np.testing.assert_allclose(quat_rate(q, w), expected, atol=1e-15)


def test_quat_rate_norm_stabilisation_term():
    # Off the unit sphere the extra term is -k (|q|^2 - 1) q with k = QUATERNION_NORM_GAIN,
    # which pulls |q| back to 1 (d|q|^2/dt = -2k(|q|^2-1)|q|^2 since q . (q (x) (0,w)) = 0).
    rng = np.random.default_rng(7)
    q = 1.1 * _random_unit_quats(1, seed=8)[0]
    w = rng.normal(size=3)
    n2 = q @ q
    expected = 0.5 * _quat_mul(q, np.concatenate([[0.0], w])) - QUATERNION_NORM_GAIN * (n2 - 1) * q
    qd = quat_rate(q, w)
    np.testing.assert_allclose(qd, expected, atol=1e-15)
    assert 2 * q @ qd == pytest.approx(-2 * QUATERNION_NORM_GAIN * (n2 - 1) * n2, rel=1e-12)
    assert QUATERNION_NORM_GAIN > 0


def test_quat_rate_integrates_to_exponential_map():
    # Constant body rate: C_NB(t) = C_NB(0) expm(t [w]x) (Cdot_NB = C_NB [w_B]x).
    w = np.array([0.3, -0.5, 0.8])  # rad/s
    q0 = _random_unit_quats(1, seed=9)[0]
    t_end = 20.0  # several revolutions
    sol = solve_ivp(
        lambda t, q: quat_rate(q, w), (0.0, t_end), q0,
        method="DOP853", rtol=1e-12, atol=1e-12, dense_output=True,
    )
    assert sol.success
    C0 = quat_to_dcm(q0)
    for t in np.linspace(0.0, t_end, 9):
        q = sol.sol(t)
        assert np.linalg.norm(q) == pytest.approx(1.0, abs=1e-10)
        np.testing.assert_allclose(quat_to_dcm(q), C0 @ expm(t * skew(w)), atol=1e-9)


def test_quat_rate_drift_is_damped():
    # Starting off the unit sphere with w = 0, |q|^2 relaxes to 1 (logistic in |q|^2).
    q0 = np.array([1.2, 0.0, 0.0, 0.0])
    sol = solve_ivp(lambda t, q: quat_rate(q, np.zeros(3)), (0.0, 100.0), q0, rtol=1e-10, atol=1e-12)
    assert abs(np.linalg.norm(sol.y[:, -1]) - 1.0) < 1e-3 * abs(np.linalg.norm(q0) - 1.0)
