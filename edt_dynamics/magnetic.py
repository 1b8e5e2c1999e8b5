"""Tilted dipole geomagnetic field fixed to the rotating Earth, eq. (23).

See docs/model/equations.md#magnetic-field-and-lorentz-force.

The dipole comes from the IGRF degree-1 Gauss coefficients (docs/model/paper-notes.md): with
the potential ``V = R (R/r)^2 [g10 P10 + (g11 cos phi + h11 sin phi) P11]``
the dipole moment points along ``(g11, h11, g10)`` in Earth-fixed axes (to the
south for the real Earth). The paper's eq. (23),
``B = mu_M / |R|^3 [u - 3 (u . R) R / |R|^2]``, is that field with
``u = -(g11, h11, g10) / |g|``, the geomagnetic north pole direction, and
``mu_M = R_E^3 |g|``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ._jit import jit
from .frames import rot3
from .parameters import EnvironmentParameters


@dataclass(frozen=True)
class Dipole:
    """Dipole strength and Earth-fixed axis.

    Attributes
    ----------
    mu_M : float
        Dipole strength mu_M of eq. (23) (T m^3).
    u_ECEF : (3,) array
        Unit dipole axis u in Earth-fixed components.
    rotation_rate : float
        Earth rotation rate (rad/s).
    greenwich_angle : float
        Greenwich angle at t = 0 (rad).
    """

    mu_M: float
    u_ECEF: np.ndarray
    rotation_rate: float
    greenwich_angle: float

    @classmethod
    def from_environment(cls, env: EnvironmentParameters, main_field=None, greenwich_angle=None) -> Dipole:
        """The dipole of ``environment.igrf_*_nT``, or of the degree-1 terms of ``main_field``
        (:class:`edt_dynamics.igrf.MainField`, at its epoch) if given; ``greenwich_angle`` (rad) overrides the
        environment's (the epoch's sidereal angle)."""
        theta = env.greenwich_angle if greenwich_angle is None else greenwich_angle
        if main_field is None:
            g = np.array([env.igrf_g11_nT, env.igrf_h11_nT, env.igrf_g10_nT]) * 1e-9
        else:
            g = np.array([main_field.g[1, 1], main_field.h[1, 1], main_field.g[1, 0]])
        norm = float(np.linalg.norm(g))
        if norm == 0.0 or not env.magnetic_field:
            return cls(0.0, np.array([0.0, 0.0, 1.0]), env.rotation_rate, theta)
        return cls(env.earth_radius**3 * norm, -g / norm, env.rotation_rate, theta)

    @property
    def tilt(self) -> float:
        """Angle between the dipole axis and the spin axis (rad)."""
        return math.acos(abs(self.u_ECEF[2]))

    def axis_N(self, t: float) -> np.ndarray:
        """Dipole axis u in inertial components at time ``t`` (s)."""
        theta = self.greenwich_angle + self.rotation_rate * t
        return rot3(theta).T @ self.u_ECEF


@jit
def dipole_field(mu_M: float, u: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Eq. (23) at positions ``R``.

    Parameters
    ----------
    mu_M : float
        Dipole strength (T m^3).
    u : (3,) array
        Unit dipole axis, same frame as ``R``.
    R : (3, ...) array
        Positions relative to Earth's centre (m); first axis holds components.

    Returns
    -------
    (3, ...) array
        Field B (T), same frame and shape as ``R``.
    """
    r2 = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
    inv_r3 = 1.0 / (r2 * np.sqrt(r2))
    uR = u[0] * R[0] + u[1] * R[1] + u[2] * R[2]
    k = 3.0 * uR / r2
    B = np.empty(R.shape)  # float even for integer positions
    B[0] = mu_M * inv_r3 * (u[0] - k * R[0])
    B[1] = mu_M * inv_r3 * (u[1] - k * R[1])
    B[2] = mu_M * inv_r3 * (u[2] - k * R[2])
    return B
