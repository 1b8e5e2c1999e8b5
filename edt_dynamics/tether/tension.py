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
