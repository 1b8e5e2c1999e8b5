"""Zonal gravity of the Earth: the J2..J6 part beyond the point mass (docs/model/equations.md#zonal-gravity).

The potential energy per unit mass of an axially symmetric Earth is

    Phi(x) = -mu / r [1 - sum_n J_n (R_E / r)^n P_n(s)],    s = (x . k) / r,

with k the unit polar axis (n3 of F_N) and P_n the Legendre polynomials. The
paper's model is the first term; this module gives the rest, the perturbing
potential ``Phi_J = (mu / r) sum_n J_n (R_E / r)^n P_n(s)`` and its
acceleration ``-grad Phi_J``. With ``grad r = x / r`` and
``grad s = (k - s x / r) / r``, and the Legendre identity
``P'_{n+1}(s) = s P'_n(s) + (n + 1) P_n(s)``,

    a_J(x) = sum_n mu J_n R_E^n / r^(n+2) [P'_{n+1}(s) x / r - P'_n(s) k].

Only x . k and r enter, so the same function serves any frame in which k is
known (F_N: k = (0, 0, 1); F_E: k = C_EN n3).

The constants are EGM2008's (Pavlis, Holmes, Kenyon & Factor, JGR 117,
B04406, 2012, doi:10.1029/2011JB008916; the tide-free, fully normalised
coefficients of the ICGEM file EGM2008.gfc): ``J_n = -sqrt(2n + 1) C_n0``
with the reference radius 6,378,136.3 m. The model's mu
(``environment.mu``, WGS 84's 3.986004418e14 m^3/s^2) differs from
EGM2008's 3.986004415e14 by 8e-10 relative, far below the J_n's own
uncertainty of the time-varying Earth.
"""

from __future__ import annotations

import math

import numpy as np

from . import vec3 as V
from ._jit import jit

#: EGM2008 tide-free fully normalised zonal coefficients C_n0, n = 2..6 (EGM2008.gfc)
EGM2008_C_N0 = {2: -0.484165143790815e-03, 3: 0.957161207093473e-06, 4: 0.539965866638991e-06,
                5: 0.686702913736681e-07, 6: -0.149953927978527e-06}
#: Reference radius of EGM2008 (m)
EGM2008_RADIUS = 6_378_136.3
#: Highest zonal degree offered
MAX_ZONAL_DEGREE = 6


def zonal_coefficients(degree: int) -> np.ndarray:
    """``J`` of length 7: ``J[n] = -sqrt(2n + 1) C_n0`` for 2 <= n <= degree, zero elsewhere (0 = point mass).

    Parameters
    ----------
    degree : int
        Highest degree kept (0: none, the point-mass Earth; 2: J2 only; up to 6).
    """
    if degree not in (0, *range(2, MAX_ZONAL_DEGREE + 1)):
        raise ValueError(f"zonal degree must be 0 or 2..{MAX_ZONAL_DEGREE}, got {degree}")
    J = np.zeros(MAX_ZONAL_DEGREE + 1)
    for n in range(2, degree + 1):
        J[n] = -math.sqrt(2 * n + 1) * EGM2008_C_N0[n]
    return J


def degree_of(environment) -> int:
    """The zonal degree of ``environment.gravity`` (0 = point mass, 2 = J2, or ``zonal_degree``)."""
    return {"point_mass": 0, "j2": 2, "zonal": environment.zonal_degree}[environment.gravity]


@jit
def zonal_acceleration_t(x, k, mu, radius, J, degree):
    """a_J(x): the zonal part of gravity at position ``x`` for the unit polar axis ``k`` (tuples, m/s^2).

    Parameters
    ----------
    x, k : tuples
        Position relative to Earth's centre (m) and unit polar axis, same frame.
    mu, radius : float
        Gravitational parameter (m^3/s^2) and reference radius of J (m).
    J : (7,) array
        Zonal coefficients by degree (:func:`zonal_coefficients`).
    degree : int
        Highest degree summed; below 2 the result is zero.
    """
    if degree < 2:
        return (0.0, 0.0, 0.0)
    rr = V.dot(x, x)
    r = math.sqrt(rr)
    s = V.dot(x, k) / r
    # Legendre recursions: P_{n+1} = ((2n + 1) s P_n - n P_{n-1}) / (n + 1), P'_{n+1} = P'_{n-1} + (2n + 1) P_n
    p_prev, p = 1.0, s  # P_0, P_1
    dp_prev, dp = 0.0, 1.0  # P'_0, P'_1
    q = radius / r
    qn = q  # (R / r)^n
    radial = axial = 0.0
    for n in range(1, degree + 1):
        p_next = ((2 * n + 1) * s * p - n * p_prev) / (n + 1)
        dp_next = dp_prev + (2 * n + 1) * p
        if n >= 2:
            radial += J[n] * qn * dp_next  # J_n (R/r)^n P'_{n+1}
            axial += J[n] * qn * dp  # J_n (R/r)^n P'_n
        p_prev, p, dp_prev, dp = p, p_next, dp, dp_next
        qn *= q
    scale = mu / rr
    return V.sub(V.scale(scale * radial / r, x), V.scale(scale * axial, k))


@jit
def zonal_potential(x, k, mu, radius, J, degree):
    """Phi_J(x) = (mu / r) sum_n J_n (R / r)^n P_n(s): the zonal part of the potential energy per unit mass (J/kg)."""
    if degree < 2:
        return 0.0
    r = math.sqrt(V.dot(x, x))
    s = V.dot(x, k) / r
    p_prev, p = 1.0, s
    q = radius / r
    qn = q * q
    total = 0.0
    for n in range(1, degree):
        p_prev, p = p, ((2 * n + 1) * s * p - n * p_prev) / (n + 1)  # P_{n+1}
        total += J[n + 1] * qn * p
        qn *= q
    return mu / r * total


@jit
def zonal_potential_N(R_N, mu, radius, J, degree):
    """:func:`zonal_potential` at the columns of ``R_N`` ((3, n) array, F_N, m): an (n,) array (J/kg)."""
    n = R_N.shape[1]
    out = np.empty(n)
    for j in range(n):
        out[j] = zonal_potential((R_N[0, j], R_N[1, j], R_N[2, j]), (0.0, 0.0, 1.0), mu, radius, J, degree)
    return out


@jit
def zonal_acceleration_N(R_N, mu, radius, J, degree):
    """:func:`zonal_acceleration_t` at the columns of ``R_N`` ((3, n) array, F_N, m): a (3, n) array (m/s^2)."""
    n = R_N.shape[1]
    out = np.empty((3, n))
    for j in range(n):
        out[0, j], out[1, j], out[2, j] = zonal_acceleration_t((R_N[0, j], R_N[1, j], R_N[2, j]), (0.0, 0.0, 1.0),
                                                               mu, radius, J, degree)
    return out
