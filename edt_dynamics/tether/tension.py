"""Kelvin-Voigt tension of the tether, eqs. (20)-(22) (docs/model/equations.md#tension).

The strain is computed as ``eps = e2 / (1 + |r'|)`` with
``e2 = u'^2 + v'^2 + w'(2 + w')`` rather than ``|r'| - 1``: both are exact,
but the second subtracts 1 from ``|r'|`` = 1 + 1e-4 and so loses about four
digits at the strains of a 20 km tether. The strain rate is
``eps_dot = tau . d(r')/dt`` with the derivative taken in any frame: the
frame-rotation part ``omega x r'`` (docs/model/paper-notes.md, item 10) is
normal to ``tau`` and drops out of the product.
"""

from __future__ import annotations

import math

import numpy as np

from .._jit import jit


@jit
def axial_force(EA: float, c: float, du: float, dv: float, dw: float, dud: float, dvd: float, dwd: float,
                slack: bool):
    """Kelvin-Voigt force ``EA (eps + c eps')`` at one point (N), ``|r'|`` (-) and the strain eps (-).

    The tension is this force along the unit tangent ``r' / |r'|``
    (:func:`tension`); with ``slack`` a compressive force is zero.
    """
    e2 = du * du + dv * dv + dw * (2.0 + dw)
    norm = math.sqrt(1.0 + e2)
    strain = e2 / (1.0 + norm)
    strain_rate = (du * dud + dv * dvd + (1.0 + dw) * dwd) / norm
    force = EA * (strain + c * strain_rate)
    if slack and force < 0.0:
        force = 0.0
    return force, norm, strain


@jit
def tension_t(EA: float, c: float, du: float, dv: float, dw: float, dud: float, dvd: float, dwd: float,
              slack: bool):
    """Tension at one point, eq. (20): ``(T1, T2, T3, strain)`` (N, N, N, -); see :func:`tension`."""
    force, norm, strain = axial_force(EA, c, du, dv, dw, dud, dvd, dwd, slack)
    k = force / norm
    return k * du, k * dv, k * (1.0 + dw), strain


@jit
def tension(EA: float, c: float, du, dv, dw, dud, dvd, dwd, slack: bool):
    """Tension vector T in F_E components, eq. (20).

    With ``slack`` the tether cannot push: a compressive Kelvin-Voigt force
    ``EA (eps + c eps')`` < 0 is replaced by zero. The paper's law (20) has
    no such limit; compression makes the string equation ill-posed
    (transverse waves grow without bound), which a real tether avoids by
    going slack.

    Parameters
    ----------
    EA : float
        Axial stiffness (N).
    c : float
        Structural damping constant (s).
    du, dv, dw : arrays, one shape
        Slopes du/ds, dv/ds, dw/ds of the displacements (-).
    dud, dvd, dwd : arrays, that shape
        Their time derivatives as seen in F_E (1/s).
    slack : bool
        Clip compression to zero (see above).

    Returns
    -------
    T1, T2, T3, strain : arrays
        Tension components (N) and the strain eps of eq. (21).
    """
    out = np.empty((4, du.size))
    slopes = (du.ravel(), dv.ravel(), dw.ravel(), dud.ravel(), dvd.ravel(), dwd.ravel())
    for i in range(du.size):
        out[0, i], out[1, i], out[2, i], out[3, i] = tension_t(
            EA, c, slopes[0][i], slopes[1][i], slopes[2][i], slopes[3][i], slopes[4][i], slopes[5][i], slack)
    return (out[0].reshape(du.shape), out[1].reshape(du.shape), out[2].reshape(du.shape),
            out[3].reshape(du.shape))
