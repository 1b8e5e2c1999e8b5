"""Reference frames, direction cosine matrices and unit quaternions (docs/model/frames-and-state.md#frames).

Conventions (used everywhere in the package):

- ``C_XY`` is the direction cosine matrix that takes components in frame Y to
  components in frame X: ``v_X = C_XY @ v_Y``. Its rows are the unit axes of X
  expressed in Y.
- ``rot1``, ``rot2``, ``rot3`` are the elementary (passive) DCMs of a frame
  rotated by ``angle`` about its 1, 2 or 3 axis.
- Quaternions are scalar-first ``(q0, q1, q2, q3)`` and take body components
  to inertial ones: ``v_N = C_NB(q) @ v_B``; kinematics ``q' = q (x) (0, w_B)/2``.

Frames: F_N inertial (ECI, n3 = Earth's spin axis); F_O the osculating
orbital frame of G_A (o3 radial outward, o2 along the orbit normal, o1 = o2 x o3
along-track); F_E the tether frame (e3 from P_A to P_B), from F_O by the
2-1 sequence (alpha, -beta); F_A, F_B the end-body frames.

Each function ending in ``_t`` is the tuple form (:mod:`edt_dynamics.vec3`)
that the compiled right-hand side uses; the function of the same name without
it returns numpy arrays.
"""

from __future__ import annotations

import math

import numpy as np

from . import vec3 as V
from ._jit import jit


@jit
def rot1_t(angle: float):
    """Tuple form of :func:`rot1`."""
    c, s = math.cos(angle), math.sin(angle)
    return (1.0, 0.0, 0.0), (0.0, c, s), (0.0, -s, c)


@jit
def rot2_t(angle: float):
    """Tuple form of :func:`rot2`."""
    c, s = math.cos(angle), math.sin(angle)
    return (c, 0.0, -s), (0.0, 1.0, 0.0), (s, 0.0, c)


@jit
def rot3_t(angle: float):
    """Tuple form of :func:`rot3`."""
    c, s = math.cos(angle), math.sin(angle)
    return (c, s, 0.0), (-s, c, 0.0), (0.0, 0.0, 1.0)


@jit
def rot1(angle: float) -> np.ndarray:
    """Passive DCM for a rotation by ``angle`` (rad) about axis 1."""
    return V.matrix(rot1_t(angle))


@jit
def rot2(angle: float) -> np.ndarray:
    """Passive DCM for a rotation by ``angle`` (rad) about axis 2."""
    return V.matrix(rot2_t(angle))


@jit
def rot3(angle: float) -> np.ndarray:
    """Passive DCM for a rotation by ``angle`` (rad) about axis 3."""
    return V.matrix(rot3_t(angle))


@jit
def C_ON_t(raan: float, inc: float, argp: float, nu: float):
    """Tuple form of :func:`C_ON_from_elements`."""
    M = V.mm(rot3_t(argp + nu), V.mm(rot1_t(inc), rot3_t(raan)))
    # Rows [theta_hat, h_hat, r_hat] of the 3-1-3 frame are o1, o2, o3 (Sec. II.A).
    return M[1], M[2], M[0]


@jit
def C_ON_from_elements(raan: float, inc: float, argp: float, nu: float) -> np.ndarray:
    """DCM from F_N to F_O: 3-1-3 rotation (Omega, I, omega + nu), then permutation.

    Parameters
    ----------
    raan, inc, argp, nu : float
        Right ascension of the node, inclination, argument of periapsis and
        true anomaly (rad).
    """
    return V.matrix(C_ON_t(raan, inc, argp, nu))


@jit
def C_EO_t(alpha: float, beta: float):
    """Tuple form of :func:`C_EO_from_libration`."""
    return V.mm(rot1_t(-beta), rot2_t(alpha))


@jit
def C_EO_from_libration(alpha: float, beta: float) -> np.ndarray:
    """DCM from F_O to F_E: rotation alpha about o2, then -beta about the new 1 axis.

    With this sequence e3 = sin(alpha) cos(beta) o1 + sin(beta) o2 + cos(alpha) cos(beta) o3,
    so positive alpha tilts the tether toward the along-track direction and
    positive beta toward the orbit normal.
    """
    return V.matrix(C_EO_t(alpha, beta))


@jit
def omega_EO_t(beta: float, alpha_dot: float, beta_dot: float):
    """Tuple form of :func:`omega_EO_in_E`."""
    return (-beta_dot, alpha_dot * math.cos(beta), alpha_dot * math.sin(beta))


@jit
def omega_EO_in_E(beta: float, alpha_dot: float, beta_dot: float) -> np.ndarray:
    """Angular velocity of F_E relative to F_O in F_E components, eq. (13) (rad/s)."""
    return V.array(omega_EO_t(beta, alpha_dot, beta_dot))


@jit
def skew(w: np.ndarray) -> np.ndarray:
    """Cross-product matrix: ``skew(w) @ v == cross(w, v)``."""
    return V.matrix(V.skew(w))


@jit
def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (faster than ``np.cross`` for one pair)."""
    return V.array(V.cross(a, b))


@jit
def quat_to_dcm_t(q):
    """Tuple form of :func:`quat_to_dcm` (``q`` any 4-sequence)."""
    norm = math.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    q0, q1, q2, q3 = q[0] / norm, q[1] / norm, q[2] / norm, q[3] / norm
    return (
        (1 - 2 * (q2 * q2 + q3 * q3), 2 * (q1 * q2 - q0 * q3), 2 * (q1 * q3 + q0 * q2)),
        (2 * (q1 * q2 + q0 * q3), 1 - 2 * (q1 * q1 + q3 * q3), 2 * (q2 * q3 - q0 * q1)),
        (2 * (q1 * q3 - q0 * q2), 2 * (q2 * q3 + q0 * q1), 1 - 2 * (q1 * q1 + q2 * q2)),
    )


@jit
def quat_to_dcm(q: np.ndarray) -> np.ndarray:
    """DCM ``C_NB`` (body to inertial) of a scalar-first quaternion, normalised first."""
    return V.matrix(quat_to_dcm_t(q))


def dcm_to_quat(C_NB: np.ndarray) -> np.ndarray:
    """Scalar-first unit quaternion of a body-to-inertial DCM (Shepperd's method)."""
    tr = np.trace(C_NB)
    cands = np.array([tr, C_NB[0, 0], C_NB[1, 1], C_NB[2, 2]])
    k = int(np.argmax(cands))
    if k == 0:
        q0 = 0.5 * math.sqrt(1.0 + tr)
        q = [q0, (C_NB[2, 1] - C_NB[1, 2]) / (4 * q0), (C_NB[0, 2] - C_NB[2, 0]) / (4 * q0),
             (C_NB[1, 0] - C_NB[0, 1]) / (4 * q0)]
    else:
        i = k - 1
        j, m = (i + 1) % 3, (i + 2) % 3
        qi = 0.5 * math.sqrt(1.0 + 2 * C_NB[i, i] - tr)
        q = [0.0, 0.0, 0.0, 0.0]
        q[0] = (C_NB[m, j] - C_NB[j, m]) / (4 * qi)
        q[1 + i] = qi
        q[1 + j] = (C_NB[j, i] + C_NB[i, j]) / (4 * qi)
        q[1 + m] = (C_NB[m, i] + C_NB[i, m]) / (4 * qi)
    q = np.array(q)
    return q if q[0] >= 0 else -q


#: Gain (1/s) pulling |q| back to 1 in the quaternion kinematics; the exact
#: solution keeps |q| = 1, so the term only damps the integrator's drift.
QUATERNION_NORM_GAIN = 1.0


@jit
def quat_rate_t(q, w_B):
    """Tuple form of :func:`quat_rate` (``q``, ``w_B`` any 4- and 3-sequences)."""
    q0, q1, q2, q3 = q[0], q[1], q[2], q[3]
    w1, w2, w3 = w_B[0], w_B[1], w_B[2]
    norm_err = q0 * q0 + q1 * q1 + q2 * q2 + q3 * q3 - 1.0
    k = QUATERNION_NORM_GAIN * norm_err
    return (
        0.5 * (-q1 * w1 - q2 * w2 - q3 * w3) - k * q0,
        0.5 * (q0 * w1 + q2 * w3 - q3 * w2) - k * q1,
        0.5 * (q0 * w2 + q3 * w1 - q1 * w3) - k * q2,
        0.5 * (q0 * w3 + q1 * w2 - q2 * w1) - k * q3,
    )


@jit
def quat_rate(q: np.ndarray, w_B: np.ndarray) -> np.ndarray:
    """Quaternion kinematics ``q' = q (x) (0, w_B) / 2`` plus norm stabilisation.

    Parameters
    ----------
    q : (4,) array
        Scalar-first quaternion, body to inertial.
    w_B : (3,) array
        Angular velocity of the body relative to F_N in body components (rad/s).
    """
    out = np.empty(4)
    out[0], out[1], out[2], out[3] = quat_rate_t(q, w_B)
    return out
