"""Osculating classical elements of G_A: kinematics (5)-(6) and Gauss's equations (7)-(12).

See docs/model/equations.md#the-orbit and #orbital-frame-rates.

Element order everywhere: ``(a, e, Omega, I, omega, nu)`` (m, -, rad, rad, rad, rad),
the paper's ``e = {a e Omega I omega nu}``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from . import vec3 as V
from ._jit import jit
from .frames import C_ON_t


@dataclass(frozen=True)
class OrbitKinematics:
    """Quantities of the osculating orbit at one instant.

    Attributes
    ----------
    l : float
        Orbit parameter (semi-latus rectum) a(1 - e^2) (m).
    h : float
        Specific angular momentum sqrt(mu l) (m^2/s).
    r : float
        Orbital radius r_A (m).
    C_ON : (3, 3) array
        DCM from F_N to F_O.
    omega_ON_O : (3,) array
        omega_{O/N} in F_O, eq. (5) (rad/s).
    omega_dot_ON_O : (3,) array
        Its derivative, eq. (6) (rad/s^2). Eqs. (5)-(6) are the paper's
        Keplerian kinematics: the disturbance terms of docs/model/paper-notes.md, item 6, are
        omitted, as in the paper.
    """

    l: float
    h: float
    r: float
    C_ON: np.ndarray
    omega_ON_O: np.ndarray
    omega_dot_ON_O: np.ndarray


@jit
def kepler_frame_t(elements, mu: float):
    """Compiled core of :func:`orbit_kinematics`: ``(l, h, r, C_ON, w, w_dot)``, C_ON a tuple of rows.

    ``w = h / r^2`` (eq. 5) and ``w_dot = -2 mu e sin(nu) / r^3`` (eq. 6) are
    the o2 components of omega_{O/N} and its derivative.
    """
    a, e, raan, inc, argp, nu = elements[0], elements[1], elements[2], elements[3], elements[4], elements[5]
    l = a * (1.0 - e * e)
    h = math.sqrt(mu * l)
    r = l / (1.0 + e * math.cos(nu))
    return l, h, r, C_ON_t(raan, inc, argp, nu), h / (r * r), -2.0 * mu * e * math.sin(nu) / r**3


@jit
def kepler_frame(elements: np.ndarray, mu: float):
    """:func:`kepler_frame_t` with C_ON as a (3, 3) array."""
    l, h, r, C_ON, w, wdot = kepler_frame_t(elements, mu)
    return l, h, r, V.matrix(C_ON), w, wdot


def orbit_kinematics(elements: np.ndarray, mu: float) -> OrbitKinematics:
    """Evaluate eqs. (5)-(6) and the F_O attitude for ``elements``."""
    l, h, r, C_ON, w, wdot = kepler_frame(np.asarray(elements, dtype=float), mu)
    return OrbitKinematics(
        l=l, h=h, r=r, C_ON=C_ON,
        omega_ON_O=np.array([0.0, w, 0.0]),
        omega_dot_ON_O=np.array([0.0, wdot, 0.0]),
    )


def gauss_rates(elements: np.ndarray, a_D_O: np.ndarray, kin: OrbitKinematics) -> np.ndarray:
    """Gauss's variational equations (7)-(12); see :func:`gauss_equations`."""
    return gauss_equations(np.asarray(elements, dtype=float), np.asarray(a_D_O, dtype=float),
                           kin.l, kin.h, kin.r)


@jit
def gauss_equations_t(elements, a_D_O, l: float, h: float, r: float):
    """Tuple form of :func:`gauss_equations` (``a_D_O`` any 3-sequence)."""
    a, e, inc, argp, nu = elements[0], elements[1], elements[3], elements[4], elements[5]
    aD1, aD2, aD3 = a_D_O[0], a_D_O[1], a_D_O[2]
    snu, cnu = math.sin(nu), math.cos(nu)
    su, cu = math.sin(argp + nu), math.cos(argp + nu)
    sI = math.sin(inc)
    a_dot = 2.0 * a * a / h * (e * snu * aD3 + l / r * aD1)
    e_dot = (l * snu * aD3 + ((l + r) * cnu + r * e) * aD1) / h
    inc_dot = r * cu * aD2 / h
    raan_dot = r * su * aD2 / (h * sI)
    in_plane = (-l * cnu * aD3 + (l + r) * snu * aD1) / (h * e)
    argp_dot = in_plane - r * su * math.cos(inc) * aD2 / (h * sI)
    nu_dot = h / (r * r) - in_plane
    return a_dot, e_dot, raan_dot, inc_dot, argp_dot, nu_dot


@jit
def gauss_equations(elements: np.ndarray, a_D_O: np.ndarray, l: float, h: float, r: float) -> np.ndarray:
    """Gauss's variational equations (7)-(12).

    Parameters
    ----------
    elements : (6,) array
        ``(a, e, Omega, I, omega, nu)``.
    a_D_O : (3,) array
        Disturbance acceleration in F_O (m/s^2): 1 along-track, 2 normal, 3 radial.
    l, h, r : float
        Orbit parameter (m), specific angular momentum (m^2/s) and radius (m)
        of the same elements.

    Returns
    -------
    (6,) array
        Time derivatives of the elements.
    """
    out = np.empty(6)
    out[0], out[1], out[2], out[3], out[4], out[5] = gauss_equations_t(elements, a_D_O, l, h, r)
    return out


def position_velocity_N(elements: np.ndarray, mu: float) -> tuple[np.ndarray, np.ndarray]:
    """Inertial position (m) and velocity (m/s) of G_A from its elements."""
    kin = orbit_kinematics(elements, mu)
    e, nu = elements[1], elements[5]
    o = kin.C_ON  # rows o1 (along-track), o2 (normal), o3 (radial) in F_N
    r_N = kin.r * o[2]
    v_radial = mu / kin.h * e * math.sin(nu)
    v_track = kin.h / kin.r
    return r_N, v_radial * o[2] + v_track * o[0]


def orbital_period(a: float, mu: float) -> float:
    """Keplerian period 2 pi sqrt(a^3 / mu) (s)."""
    return 2.0 * math.pi * math.sqrt(a**3 / mu)
