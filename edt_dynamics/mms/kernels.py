"""The manufactured forcing f_T, f_L of eqs. (67)-(68), compiled, and the residual it forces.

Verification-only physics: the production kernels (:mod:`edt_dynamics.kernels`)
know nothing of it. They take an extra specific load on the tether and on
body B (the ``f_T_O``, ``f_L_O`` of :func:`edt_dynamics.kernels.residual`);
the entry points here compute the manufactured forcing for the current state
and hand it to them. The forcing is evaluated from the non-tether state
(orbit, attitudes) and the manufactured fields' exact derivatives
(docs/model/paper-notes.md).

The manufactured solution's tables (harmonic time functions, spatial
functions at the quadrature points and the ends) are packed into one float64
array ``mb`` (:func:`pack_tables`) next to the model's ``fb, ib``.
"""

from __future__ import annotations

import math

import numpy as np

from .. import kernels as K
from .. import records as R
from .. import state as S
from .. import vec3 as V
from .._jit import jit
from ..kernels import ZERO3, body_chain, dipole_field_t, end_tensions, frames_t, omega_dot_EN_t, rotating_frame_terms


@jit
def _field(a, table, j, p):
    """``(a_u S_u, a_v S_v, a_w S_w)`` at point p with the time functions' derivative j."""
    return (a[0][j] * table[0, p], a[1][j] * table[1, p], a[2][j] * table[2, p])


@jit
def manufactured_tether_forcing(a, Sv, Ss, Sss, s, w_EN, wd_EN, r_A, p_A, uniform, u_E, mu_M,
                                k_lorentz, EA, c, rho, mu, C_EO):
    """f_T of eq. (67) for separable fields ``a_k(t) S_k(s)``, in F_O components (m/s^2).

    ``f_T = r'' - [g(R_T) - g(r_A)] - (1/rho) dT/ds - (i/rho) r' x B + T(0)/m_A + p_A''``
    with ``r''`` the inertial acceleration of eq. (25) and the tension gradient
    ``dT/ds`` of eq. (20) differentiated analytically along the fields. The
    vectors are built in F_E* and turned to F_O by ``C_EO`` (F_O -> F_E*).

    Parameters
    ----------
    a : (3, 3) array or tuple of rows
        Time functions of u*, v*, w* and their first two derivatives.
    Sv, Ss, Sss : (3, P) arrays
        Spatial functions and their first two arc-length derivatives.
    uniform : tuple
        T*(0)/m_A + p_A''* (m/s^2).

    Returns
    -------
    (3, P) array
    """
    P = s.size
    inv_rho = 1.0 / rho
    W, A = rotating_frame_terms(w_EN, wd_EN)
    rA2 = V.dot(r_A, r_A)
    gA = V.div(r_A, rA2 * math.sqrt(rA2))  # g(r_A) / (-mu)
    dA = V.add(r_A, p_A)
    f_O = np.empty((3, P))
    for p in range(P):
        r = V.add(_field(a, Sv, 0, p), (0.0, 0.0, s[p]))
        r1 = V.add(_field(a, Ss, 0, p), (0.0, 0.0, 1.0))
        r2, rd1, rd2 = _field(a, Sss, 0, p), _field(a, Ss, 1, p), _field(a, Sss, 1, p)
        # dT/ds = EA [(eps_s + c eps_dot_s) tau + (eps + c eps_dot) tau_s]
        e2 = r1[0] * r1[0] + r1[1] * r1[1] + (r1[2] - 1.0) * (r1[2] + 1.0)
        norm = math.sqrt(1.0 + e2)
        inv_norm = 1.0 / norm  # products with 1/|r'|: divisions are most of this loop's time
        strain_s = V.dot(r1, r2) * inv_norm
        rate = V.dot(r1, rd1) * inv_norm
        rate_s = (V.dot(r2, rd1) + V.dot(r1, rd2) - strain_s * rate) * inv_norm
        tau = V.scale(inv_norm, r1)
        tau_s = V.scale(inv_norm, V.sub(r2, V.scale(strain_s, tau)))
        dT = V.add(V.scale(EA * (strain_s + c * rate_s), tau), V.scale(EA * (e2 / (1.0 + norm) + c * rate), tau_s))
        acc = V.add(V.add(_field(a, Sv, 2, p), V.mv(A, r)), V.scale(2.0, V.mv(W, _field(a, Sv, 1, p))))  # eq. (25)
        R = V.add(dA, r)
        RR = V.dot(R, R)
        gravity = V.scale(mu, V.sub(V.scale(1.0 / (RR * math.sqrt(RR)), R), gA))  # -(g(R_T) - g(r_A))
        f = V.add(V.sub(V.add(acc, gravity), V.scale(inv_rho, dT)), uniform)
        if k_lorentz != 0.0:
            f = V.sub(f, V.scale(k_lorentz, V.cross(r1, dipole_field_t(mu_M, u_E, R, RR))))
        f_O[0, p], f_O[1, p], f_O[2, p] = V.tmv(C_EO, f)
    return f_O


@jit
def manufactured_forcing(a, lib, lib_dd, Sv, Ss, Sss, Sv_end, Ss_end, s, y_glob, u_N, k_lorentz, p, mu_M):
    """The MMS forcing (f_T, f_L / m_B) of eqs. (67)-(68), both in F_O components (m/s^2).

    Evaluated from the non-tether state in ``y_glob`` (orbit, attitudes) and
    the manufactured fields: ``a`` (3 components x value/rate/acceleration),
    the libration ``lib = (alpha*, beta*, alpha*', beta*')`` with
    ``lib_dd = (alpha*'', beta*'')``, spatial tables at the quadrature points
    (``Sv, Ss, Sss``: (3, P)) and at s = 0, L (``Sv_end, Ss_end``: (3, 2)); the
    parameters ``p`` (:data:`edt_dynamics.records.ModelParams`), the dipole
    axis ``u_N`` in F_N and strength ``mu_M`` and ``k_lorentz = i / rho``.
    """
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = frames_t(y_glob[S.ORBIT], lib, p.mu)
    T0, TL = end_tensions(_field(a, Ss_end, 0, 0), _field(a, Ss_end, 0, 1), _field(a, Ss_end, 1, 0),
                          _field(a, Ss_end, 1, 1), p.EA, p.c, False)
    r_L = p.L + a[2][0] * Sv_end[2, 1]
    r_L_dot = a[2][1] * Sv_end[2, 1]
    r_L_ddot = a[2][2] * Sv_end[2, 1]
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN, _ = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y_glob[S.QUAT_A], y_glob[S.OMEGA_A], y_glob[S.QUAT_B],
        y_glob[S.OMEGA_B], r_L, r_L_dot, T0, TL, p, p.osculating_frame, (ZERO3, ZERO3),
    )
    beta, ad, bd = lib[1], lib[2], lib[3]
    B_L_required = (r_L * (lib_dd[0] * math.cos(beta) - ad * bd * math.sin(beta)), r_L * lib_dd[1],
                    r_L_ddot)  # docs/model/paper-notes.md, item 8
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, lib, lib_dd[0], lib_dd[1])
    f_T_O = manufactured_tether_forcing(a, Sv, Ss, Sss, s, w_EN, wd_EN, r_A, p_A, V.add(a_D, pA_dd),
                                        V.mv(C_EN, u_N), mu_M, k_lorentz, p.EA, p.c, p.rho, p.mu, C_EO)
    return f_T_O, V.array(V.tmv(C_EO, V.sub(B_L_required, B_L)))


@jit
def harmonic_t(h, t):
    """``A sin(omega t)`` (``h = (A, omega, 1)``) or ``A cos(omega t)`` (``h = (A, omega, 0)``) and its two rates."""
    A, w = h[0], h[1]
    if h[2] != 0.0:
        return A * math.sin(w * t), A * w * math.cos(w * t), -A * w**2 * math.sin(w * t)
    return A * math.cos(w * t), -A * w * math.sin(w * t), -A * w**2 * math.cos(w * t)


@jit
def harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, s, y, p, fld):
    """:func:`manufactured_forcing` at time t for harmonic time functions, in one compiled call.

    Parameters
    ----------
    t : float
        Time (s).
    harmonics : (5, 3) array
        ``(A, omega, 1 for sin or 0 for cos)`` (m or rad, rad/s, -) of a_u, a_v,
        a_w, alpha* and beta* (see :func:`harmonic_t`).
    Sv, Ss, Sss, Sv_end, Ss_end, s :
        Spatial tables and points as for :func:`manufactured_forcing`.
    y : (N,) array
        State; only its 24 globals are read.
    p, fld : ModelParams, FieldParams
        The model's records (:mod:`edt_dynamics.records`).

    Returns
    -------
    f_T_O : (3, P) array
    f_L_O : (3,) array
        As :func:`manufactured_forcing` (m/s^2).
    """
    a = (harmonic_t(harmonics[0], t), harmonic_t(harmonics[1], t), harmonic_t(harmonics[2], t))
    alpha, beta = harmonic_t(harmonics[3], t), harmonic_t(harmonics[4], t)
    k_lorentz = fld.current / p.rho if fld.mu_M != 0.0 else 0.0
    u_N = K.dipole_axis_N(fld.u_ECEF, fld.rotation_rate, fld.greenwich_angle, t)
    return manufactured_forcing(a, (alpha[0], beta[0], alpha[1], beta[1]), (alpha[2], beta[2]), Sv, Ss, Sss,
                                Sv_end, Ss_end, s, y, u_N, k_lorentz, p, fld.mu_M)


def pack_tables(harmonics: np.ndarray, Sv, Ss, Sss, Sv_end, Ss_end) -> np.ndarray:
    """The forcing tables in one float64 array: harmonics (5, 3), Sv, Ss, Sss (3, P), Sv_end, Ss_end (3, 2)."""
    return np.concatenate([np.asarray(a, dtype=float).ravel() for a in (harmonics, Sv, Ss, Sss, Sv_end, Ss_end)])


@jit
def _tables(mb, P):
    """The views of :func:`pack_tables`' array for P quadrature points."""
    o = 15
    Sv, Ss, Sss = mb[o:o + 3 * P].reshape((3, P)), mb[o + 3 * P:o + 6 * P].reshape((3, P)), \
        mb[o + 6 * P:o + 9 * P].reshape((3, P))
    o += 9 * P
    return mb[0:15].reshape((5, 3)), Sv, Ss, Sss, mb[o:o + 6].reshape((3, 2)), mb[o + 6:o + 12].reshape((3, 2))


@jit
def packed_forcing(t, y, p, fld, tether, mb):
    """``(f_T_O (3, P), f_L_O (3,))`` of a model's records and the forcing tables ``mb`` (m/s^2, F_O)."""
    harmonics, Sv, Ss, Sss, Sv_end, Ss_end = _tables(mb, tether.s.size)
    return harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, tether.s, y, p, fld)


@jit
def residual(t, y, yp, res, fb, ib, mb):
    """The production residual of the packed model, forced by the manufactured solution of ``mb``."""
    p, fld, tether = R.unpack(fb, ib)  # once: the forcing and the residual read the same records
    f_T_O, f_L_O = packed_forcing(t, y, p, fld, tether, mb)
    K.residual(t, y, yp, res, tether, p, fld, f_T_O, f_L_O, True, None)


@jit
def equations(t, y, fb, ib, mb):
    """The production explicit form of the packed model, forced by the manufactured solution of ``mb``."""
    p, fld, tether = R.unpack(fb, ib)
    f_T_O, f_L_O = packed_forcing(t, y, p, fld, tether, mb)
    return K.equations(t, y, y, False, tether, p, fld, f_T_O, f_L_O, True, None)
