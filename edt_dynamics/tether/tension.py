"""Kelvin-Voigt tension of the tether, eqs. (20)-(22).

The strain is computed as ``eps = e2 / (1 + |r'|)`` with
``e2 = u'^2 + v'^2 + w'(2 + w')`` rather than ``|r'| - 1``: both are exact,
but the second loses about four digits to cancellation at the tiny strains of
a 20 km tether (PERFORMANCE-NOTES.md). The strain rate is
``eps_dot = tau . d(r')/dt`` with the derivative taken in any frame: the
frame-rotation part ``omega x r'`` of NOTES.md item 10 is normal to ``tau``
and drops out of the product.
"""

from __future__ import annotations

import numpy as np

from .._jit import jit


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
    du, dv, dw : array_like
        Slopes du/ds, dv/ds, dw/ds of the displacements (-).
    dud, dvd, dwd : array_like
        Their time derivatives as seen in F_E (1/s).
    slack : bool
        Clip compression to zero (see above).

    Returns
    -------
    T1, T2, T3, strain : arrays
        Tension components (N) and the strain eps of eq. (21).
    """
    e2 = du * du + dv * dv + dw * (2.0 + dw)
    norm = np.sqrt(1.0 + e2)
    strain = e2 / (1.0 + norm)
    strain_rate = (du * dud + dv * dvd + (1.0 + dw) * dwd) / norm
    k = EA * (strain + c * strain_rate) / norm
    if slack:
        k = np.maximum(k, 0.0)
    return k * du, k * dv, k * (1.0 + dw), strain


@jit
def tension_gradient(EA: float, c: float, r1, r2, rd1, rd2):
    """Tension T and its arc-length derivative dT/ds for a smooth field.

    Used by the manufactured-solution forcing, which needs dT/ds of the
    exact fields (the discretisation integrates T by parts instead).

    Parameters
    ----------
    EA, c : float
        Axial stiffness (N) and damping constant (s).
    r1, r2 : (3, ...) arrays
        dr/ds and d2r/ds2 in F_E components.
    rd1, rd2 : (3, ...) arrays
        Their time derivatives as seen in F_E.

    Returns
    -------
    T, dT_ds : (3, ...) arrays
        Tension (N) and its derivative (N/m).
    """
    e2 = r1[0] ** 2 + r1[1] ** 2 + (r1[2] - 1.0) * (r1[2] + 1.0)
    norm = np.sqrt(1.0 + e2)
    strain = e2 / (1.0 + norm)
    tau = r1 / norm
    strain_s = tau[0] * r2[0] + tau[1] * r2[1] + tau[2] * r2[2]
    tau_s = (r2 - tau * strain_s) / norm
    rate = tau[0] * rd1[0] + tau[1] * rd1[1] + tau[2] * rd1[2]
    rate_s = (tau_s[0] * rd1[0] + tau_s[1] * rd1[1] + tau_s[2] * rd1[2]
              + tau[0] * rd2[0] + tau[1] * rd2[1] + tau[2] * rd2[2])
    mag = EA * (strain + c * rate)
    mag_s = EA * (strain_s + c * rate_s)
    return mag * tau, mag_s * tau + mag * tau_s
