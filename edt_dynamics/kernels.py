"""Compiled kernels of the right-hand side (numba): the body chain and the pointwise tether loads.

These are the hot path: IDA calls the residual about once per step, and a
2 pi s verification run at rtol = 1e-12 takes over a thousand steps. The
kernels take and return plain arrays so that numba compiles them; the model
(:mod:`edt_dynamics.model`) documents what they compute and calls them. All
vectors are F_E components unless stated otherwise.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from .frames import C_EO_from_libration, cross, omega_EO_in_E, quat_rate, quat_to_dcm, skew
from .orbit import gauss_equations, kepler_frame
from .tether.discretisation import csr_matvec, csr_matvec2
from .tether.tension import tension


@jit
def tether_frame(elements, libration, mu):
    """Orbit kinematics (5)-(6) and the tether frame (13).

    Returns
    -------
    tuple
        ``(l, h, r, C_EO, C_EN, omega_ON, omega_dot_ON, omega_EO, omega_EN)``
        (m, m^2/s, m, -, -, rad/s, rad/s^2, rad/s, rad/s).
    """
    l, h, r, C_ON, w, wdot = kepler_frame(elements, mu)
    C_EO = C_EO_from_libration(libration[0], libration[1])
    w_ON = C_EO[:, 1] * w  # omega_{O/N} = w o2
    wd_ON = C_EO[:, 1] * wdot
    w_EO = omega_EO_in_E(libration[1], libration[2], libration[3])
    return l, h, r, C_EO, C_EO @ C_ON, w_ON, wd_ON, w_EO, w_ON + w_EO


@jit
def omega_dot_EN(wd_ON, w_ON, w_EO, libration, alpha_ddot, beta_ddot):
    """omega_{E/N}' = omega_ON' + (d/dt)_E omega_EO + omega_ON x omega_EO (rad/s^2)."""
    beta, ad, bd = libration[1], libration[2], libration[3]
    cb, sb = math.cos(beta), math.sin(beta)
    d_EO = np.array([-beta_ddot, alpha_ddot * cb - ad * bd * sb, alpha_ddot * sb + ad * bd * cb])
    return wd_ON + d_EO + cross(w_ON, w_EO)


@jit
def euler_rate(I, w, r_body, tether_torque, mu, gravity_gradient, tether_torques):
    """Euler's equations (3)-(4) with first-order gravity-gradient torque (rad/s^2, body axes)."""
    torque = np.zeros(3)
    if gravity_gradient:
        rr = r_body[0] ** 2 + r_body[1] ** 2 + r_body[2] ** 2
        torque += 3.0 * mu / (rr * rr * math.sqrt(rr)) * cross(r_body, I * r_body)
    if tether_torques:
        torque += tether_torque
    return (torque - cross(w, I * w)) / I


@jit
def body_chain(r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, qA, wA, qB, wB, r_L, r_L_dot, T0, TL,
               mu, mA, mB, IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient,
               osculating_frame):
    """End-body chain: eqs. (1), (3), (4) and B_L of eq. (16).

    With ``osculating_frame`` the orbital frame's rates get the disturbance
    terms the paper drops (NOTES.md item 6): ``omega_ON += (r a_D2 / h) o3``
    and ``omega_ON' += (a_D1 / r) o2``. The derivative of the o3 term needs
    ``a_D2'`` (the rate of the end tension) and is still left out.

    Returns
    -------
    tuple
        ``(r_A, a_D, omega_dot_A, omega_dot_B, C_EA, p_A, p_A_ddot, r_B, B_L,
        omega_ON, omega_dot_ON, omega_EN)``: G_A position (m), tether
        acceleration of A T(0)/m_A (m/s^2), body angular accelerations
        (rad/s^2, body axes), A's body-to-F_E DCM, p_A (m) and p_A''
        (m/s^2), G_B position (m), B_L (m/s^2), and the frame rates used.
    """
    o3 = C_EO[:, 2]
    r_A = r * o3
    a_D = T0 / mA if force_on_orbit else np.zeros(3)
    r_A_ddot = -mu / (r * r) * o3 + a_D
    if osculating_frame:
        h = math.sqrt(w_ON[0] ** 2 + w_ON[1] ** 2 + w_ON[2] ** 2) * r * r
        a_D_O = C_EO.T @ a_D
        w_ON = w_ON + (r * a_D_O[1] / h) * o3
        wd_ON = wd_ON + (a_D_O[0] / r) * C_EO[:, 1]
        w_EN = w_ON + w_EO

    C_EA = C_EN @ quat_to_dcm(qA)
    wdA = euler_rate(IA, wA, C_EA.T @ r_A, cross(pA_body, C_EA.T @ T0), mu, gravity_gradient, tether_torques)
    p_A = C_EA @ pA_body
    pA_dd = C_EA @ (cross(wdA, pA_body) + cross(wA, cross(wA, pA_body)))

    C_EB = C_EN @ quat_to_dcm(qB)
    p_B = C_EB @ pB_body
    r_B = r_A + p_A - p_B
    r_B[2] += r_L
    wdB = euler_rate(IB, wB, C_EB.T @ r_B, -cross(pB_body, C_EB.T @ TL), mu, gravity_gradient, tether_torques)
    pB_dd = C_EB @ (cross(wdB, pB_body) + cross(wB, cross(wB, pB_body)))

    rB2 = r_B[0] ** 2 + r_B[1] ** 2 + r_B[2] ** 2
    rL_vec = np.array([0.0, 0.0, r_L])
    B_L = (
        -mu / (rB2 * math.sqrt(rB2)) * r_B - TL / mB - r_A_ddot - pA_dd + pB_dd
        - cross(wd_ON + cross(w_ON, w_EO), rL_vec)
        - cross(w_EN, cross(w_EN, rL_vec)) - 2.0 * cross(w_EN, np.array([0.0, 0.0, r_L_dot]))
    )
    return r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN


@jit
def global_rates(y_glob, end_q, end_qd, r_L, r_L_dot, f_L_O, EA, c, slack,
                 mu, mA, mB, IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient,
                 osculating_frame):
    """Derivatives of the 24 global states and what the tether rows need from the chain.

    Parameters
    ----------
    y_glob : (24,) array
        Global states (layout of :mod:`edt_dynamics.state`).
    end_q, end_qd : (2, 3) arrays
        ``r' - e3`` at s = 0 and s = L, and their rates.
    r_L, r_L_dot : float
        L + w(L, t) and its rate (m, m/s).
    f_L_O : (3,) array
        Manufactured forcing f_L / m_B in F_O (zero for the physical model) (m/s^2).

    Returns
    -------
    tuple
        ``(g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L)``.
    """
    elements = y_glob[0:6]
    libration = y_glob[20:24]
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = tether_frame(elements, libration, mu)
    T0, TL = end_tensions(end_q, end_qd, EA, c, slack)
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y_glob[6:10], y_glob[10:13], y_glob[13:17],
        y_glob[17:20], r_L, r_L_dot, T0, TL, mu, mA, mB, IA, IB, pA_body, pB_body,
        force_on_orbit, tether_torques, gravity_gradient, osculating_frame,
    )
    B_L = B_L + C_EO @ f_L_O
    add, bdd = libration_accelerations(libration, r_L, B_L)
    g = np.empty(24)
    g[0:6] = gauss_equations(elements, C_EO.T @ a_D, l, h, r)
    g[6:10] = quat_rate(y_glob[6:10], y_glob[10:13])
    g[10:13] = wdA
    g[13:17] = quat_rate(y_glob[13:17], y_glob[17:20])
    g[17:20] = wdB
    g[20:22] = y_glob[22:24]
    g[22], g[23] = add, bdd
    return g, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L


@jit
def libration_accelerations(libration, r_L, B_L):
    """alpha'' and beta'' of eqs. (14)-(15) (rad/s^2)."""
    beta, ad, bd = libration[1], libration[2], libration[3]
    return (B_L[0] / r_L + ad * bd * math.sin(beta)) / math.cos(beta), B_L[1] / r_L


@jit
def end_tensions(slopes, rates, EA, c, slack):
    """T(0, t) and T(L, t) from the end slopes ``(2, 3)`` and their rates (N)."""
    T1, T2, T3, _ = tension(EA, c, slopes[:, 0], slopes[:, 1], slopes[:, 2],
                            rates[:, 0], rates[:, 1], rates[:, 2], slack)
    return np.array([T1[0], T2[0], T3[0]]), np.array([T1[1], T2[1], T3[1]])


@jit
def pointwise_loads(pos, vel, s, weights, r_A, p_A, uniform, w_EN, wd_EN, u_E, mu_M, k_lorentz,
                    EA, c, rho, mu, f_T, has_forcing, slack):
    """Integrand of the tether rows at the quadrature points, weighted, in the basis layout.

    ``f = g(R_T) - g(r_A) - uniform + k r' x B - (w' x r + w x (w x r) + 2 w x r_dot) [+ f_T]``
    with ``uniform = T(0)/m_A + p_A''`` and ``k = i / rho``; and ``T / rho``.

    Parameters
    ----------
    pos, vel : (6, P) arrays
        u, v, w, u', v', w' and their rates at the points.
    s, weights : (P,) arrays
        Points and quadrature weights (m).

    Returns
    -------
    (6 P,) array
        ``[W f_1, W f_2, W f_3, -W T_1/rho, -W T_2/rho, -W T_3/rho]``, ready for
        the transpose of the basis.
    """
    P = s.size
    out = np.empty(6 * P)
    W = skew(w_EN)
    A = skew(wd_EN) + W @ W
    rA2 = r_A[0] ** 2 + r_A[1] ** 2 + r_A[2] ** 2
    gA = mu / (rA2 * math.sqrt(rA2)) * r_A
    dA = r_A + p_A
    for p in range(P):
        r0, r1, r2 = pos[0, p], pos[1, p], s[p] + pos[2, p]
        v0, v1, v2 = vel[0, p], vel[1, p], vel[2, p]
        R0, R1, R2 = dA[0] + r0, dA[1] + r1, dA[2] + r2
        RR = R0 * R0 + R1 * R1 + R2 * R2
        g = mu / (RR * math.sqrt(RR))
        f0 = -(g * R0 - gA[0]) - uniform[0] - (A[0, 0] * r0 + A[0, 1] * r1 + A[0, 2] * r2) \
            - 2.0 * (W[0, 0] * v0 + W[0, 1] * v1 + W[0, 2] * v2)
        f1 = -(g * R1 - gA[1]) - uniform[1] - (A[1, 0] * r0 + A[1, 1] * r1 + A[1, 2] * r2) \
            - 2.0 * (W[1, 0] * v0 + W[1, 1] * v1 + W[1, 2] * v2)
        f2 = -(g * R2 - gA[2]) - uniform[2] - (A[2, 0] * r0 + A[2, 1] * r1 + A[2, 2] * r2) \
            - 2.0 * (W[2, 0] * v0 + W[2, 1] * v1 + W[2, 2] * v2)
        du, dv, dw = pos[3, p], pos[4, p], pos[5, p]
        if k_lorentz != 0.0:
            uR = u_E[0] * R0 + u_E[1] * R1 + u_E[2] * R2
            kk = 3.0 * uR / RR
            b = mu_M / (RR * math.sqrt(RR))
            B0, B1, B2 = b * (u_E[0] - kk * R0), b * (u_E[1] - kk * R1), b * (u_E[2] - kk * R2)
            dr3 = 1.0 + dw
            f0 += k_lorentz * (dv * B2 - dr3 * B1)
            f1 += k_lorentz * (dr3 * B0 - du * B2)
            f2 += k_lorentz * (du * B1 - dv * B0)
        if has_forcing:
            f0 += f_T[0, p]
            f1 += f_T[1, p]
            f2 += f_T[2, p]
        e2 = du * du + dv * dv + dw * (2.0 + dw)
        norm = math.sqrt(1.0 + e2)
        strain = e2 / (1.0 + norm)
        rate = (du * vel[3, p] + dv * vel[4, p] + (1.0 + dw) * vel[5, p]) / norm
        mag = EA * (strain + c * rate)
        if slack and mag < 0.0:
            mag = 0.0  # a tether cannot push (see tension())
        k = -weights[p] * mag / (norm * rho)
        wp = weights[p]
        out[p], out[P + p], out[2 * P + p] = wp * f0, wp * f1, wp * f2
        out[3 * P + p], out[4 * P + p], out[5 * P + p] = k * du, k * dv, k * (1.0 + dw)
    return out


@jit
def manufactured_tether_forcing(a, Sv, Ss, Sss, s, w_EN, wd_EN, r_A, p_A, uniform, u_E, mu_M,
                                k_lorentz, EA, c, rho, mu):
    """f_T of eq. (67) for separable fields ``a_k(t) S_k(s)``, F_E* components (m/s^2).

    ``f_T = r'' - [g(R_T) - g(r_A)] - (1/rho) dT/ds - (i/rho) r' x B + T(0)/m_A + p_A''``
    with ``r''`` the inertial acceleration of eq. (25) and the tension gradient
    ``dT/ds`` of eq. (20) differentiated analytically along the fields.

    Parameters
    ----------
    a : (3, 3) array
        Time functions of u*, v*, w* and their first two derivatives.
    Sv, Ss, Sss : (3, P) arrays
        Spatial functions and their first two arc-length derivatives.
    uniform : (3,) array
        T*(0)/m_A + p_A''* (m/s^2).
    """
    P = s.size
    W = skew(w_EN)
    A = skew(wd_EN) + W @ W
    rA2 = r_A[0] ** 2 + r_A[1] ** 2 + r_A[2] ** 2
    gA = r_A / (rA2 * math.sqrt(rA2))
    dA = r_A + p_A
    f = np.empty((3, P))
    r, r_t, r1, r2, rd1, rd2 = np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for p in range(P):
        for k in range(3):
            r[k] = a[k, 0] * Sv[k, p]
            r_t[k] = a[k, 1] * Sv[k, p]
            r1[k] = a[k, 0] * Ss[k, p]
            r2[k] = a[k, 0] * Sss[k, p]
            rd1[k] = a[k, 1] * Ss[k, p]
            rd2[k] = a[k, 1] * Sss[k, p]
        r[2] += s[p]
        r1[2] += 1.0
        # dT/ds = EA [(eps_s + c eps_dot_s) tau + (eps + c eps_dot) tau_s], in scalars (no temporaries)
        e2 = r1[0] * r1[0] + r1[1] * r1[1] + (r1[2] - 1.0) * (r1[2] + 1.0)
        norm = math.sqrt(1.0 + e2)
        strain = e2 / (1.0 + norm)
        strain_s = (r1[0] * r2[0] + r1[1] * r2[1] + r1[2] * r2[2]) / norm
        rate = (r1[0] * rd1[0] + r1[1] * rd1[1] + r1[2] * rd1[2]) / norm
        rate_s = (r2[0] * rd1[0] + r2[1] * rd1[1] + r2[2] * rd1[2] + r1[0] * rd2[0] + r1[1] * rd2[1]
                  + r1[2] * rd2[2]) / norm - strain_s * rate / norm
        mag = EA * (strain + c * rate)
        mag_s = EA * (strain_s + c * rate_s)
        R0, R1, R2 = dA[0] + r[0], dA[1] + r[1], dA[2] + r[2]
        RR = R0 * R0 + R1 * R1 + R2 * R2
        g = 1.0 / (RR * math.sqrt(RR))
        R = (R0, R1, R2)
        for k in range(3):
            tau = r1[k] / norm
            tau_s = (r2[k] - tau * strain_s) / norm
            dT = mag_s * tau + mag * tau_s
            acc = (a[k, 2] * Sv[k, p] + A[k, 0] * r[0] + A[k, 1] * r[1] + A[k, 2] * r[2]
                   + 2.0 * (W[k, 0] * r_t[0] + W[k, 1] * r_t[1] + W[k, 2] * r_t[2]))  # eq. (25)
            f[k, p] = acc + mu * (g * R[k] - gA[k]) - dT / rho + uniform[k]
        if k_lorentz != 0.0:
            uR = u_E[0] * R0 + u_E[1] * R1 + u_E[2] * R2
            kk = 3.0 * uR / RR
            b = mu_M * g
            B0, B1, B2 = b * (u_E[0] - kk * R0), b * (u_E[1] - kk * R1), b * (u_E[2] - kk * R2)
            f[0, p] -= k_lorentz * (r1[1] * B2 - r1[2] * B1)
            f[1, p] -= k_lorentz * (r1[2] * B0 - r1[0] * B2)
            f[2, p] -= k_lorentz * (r1[0] * B1 - r1[1] * B0)
    return f


@jit
def manufactured_forcing(a, lib, lib_dd, Sv, Ss, Sss, Sv_end, Ss_end, s, y_glob, L, u_N, mu_M, k_lorentz,
                         EA, c, rho, mu, mA, mB, IA, IB, pA_body, pB_body,
                         force_on_orbit, tether_torques, gravity_gradient, osculating_frame):
    """The MMS forcing (f_T, f_L / m_B) of eqs. (67)-(68), both in F_O components (m/s^2).

    Evaluated from the non-tether state in ``y_glob`` (orbit, attitudes) and
    the manufactured fields: ``a`` (3 components x value/rate/acceleration),
    the libration ``lib = (alpha*, beta*, alpha*', beta*')`` with
    ``lib_dd = (alpha*'', beta*'')``, spatial tables at the quadrature points
    (``Sv, Ss, Sss``: (3, P)) and at s = 0, L (``Sv_end, Ss_end``: (3, 2)).
    """
    elements = y_glob[0:6]
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = tether_frame(elements, lib, mu)
    end_q = (a[:, 0:1] * Ss_end).T.copy()
    end_qd = (a[:, 1:2] * Ss_end).T.copy()
    T0, TL = end_tensions(end_q, end_qd, EA, c, False)
    r_L = L + a[2, 0] * Sv_end[2, 1]
    r_L_dot = a[2, 1] * Sv_end[2, 1]
    r_L_ddot = a[2, 2] * Sv_end[2, 1]
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y_glob[6:10], y_glob[10:13], y_glob[13:17],
        y_glob[17:20], r_L, r_L_dot, T0, TL, mu, mA, mB, IA, IB, pA_body, pB_body,
        force_on_orbit, tether_torques, gravity_gradient, osculating_frame,
    )
    beta, ad, bd = lib[1], lib[2], lib[3]
    B_L_required = np.array([
        r_L * (lib_dd[0] * math.cos(beta) - ad * bd * math.sin(beta)), r_L * lib_dd[1], r_L_ddot,
    ])  # NOTES.md item 8
    wd_EN = omega_dot_EN(wd_ON, w_ON, w_EO, lib, lib_dd[0], lib_dd[1])
    f_T = manufactured_tether_forcing(a, Sv, Ss, Sss, s, w_EN, wd_EN, r_A, p_A, a_D + pA_dd,
                                      C_EN @ u_N, mu_M, k_lorentz, EA, c, rho, mu)
    return C_EO.T @ f_T, C_EO.T @ (B_L_required - B_L)


@jit
def equations(t, y, yp, use_yp, disc, prm, dip, f_T_O, f_L_O, has_forcing):
    """The whole model at one instant: derivatives of the globals and the tether rows' load.

    Parameters
    ----------
    t : float
        Time (s).
    y, yp : (N,) arrays
        State and, if ``use_yp``, its derivative: the tether rows then take
        alpha'', beta'' and omega_A' from ``yp`` (residual form); otherwise
        from the chain (explicit form).
    disc : tuple
        Discretisation arrays ``(n_q, ends (6, n_q), tip (n_q,), tip_row,
        basis CSR (indptr, indices, data), test CSR (basis^T for the FEM), s (P,),
        weights (P,), end_test (n_q, 3), tip_scale)``.
    prm : tuple
        ``(L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, force_on_orbit,
        tether_torques, gravity_gradient, osculating_frame)``.
    dip : tuple
        ``(mu_M, u_ECEF, rotation_rate, greenwich_angle, current)``.
    f_T_O, f_L_O : arrays
        Manufactured forcing in F_O, used if ``has_forcing``.

    Returns
    -------
    g_dot : (24,) array
    load : (n_q,) array
        Right-hand side of the tether rows, the tip row holding B_L3 (eq. 38).
    """
    n_q, ends, tip, tip_row, b_ptr, b_idx, b_val, bt_ptr, bt_idx, bt_val, s, weights, end_test, tip_scale = disc
    L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, force_on_orbit, tether_torques, gravity_gradient, osc = prm
    mu_M, u_ECEF, rot_rate, greenwich, current = dip
    q = np.ascontiguousarray(y[24:24 + n_q])
    q_dot = np.ascontiguousarray(y[24 + n_q:24 + 2 * n_q])
    end_q = (ends @ q).reshape(2, 3)
    end_qd = (ends @ q_dot).reshape(2, 3)
    r_L = L + tip @ q
    r_L_dot = tip @ q_dot
    g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L = global_rates(
        y[0:24], end_q, end_qd, r_L, r_L_dot, f_L_O, EA, c, slack, mu, mA, mB, IA, IB, pA, pB,
        force_on_orbit, tether_torques, gravity_gradient, osc,
    )
    if use_yp:
        add, bdd, wdA = yp[22], yp[23], yp[10:13]
    else:
        add, bdd, wdA = g_dot[22], g_dot[23], g_dot[10:13]
    wd_EN = omega_dot_EN(wd_ON, w_ON, w_EO, y[20:24], add, bdd)
    wA = y[10:13]
    pA_dd = C_EA @ (cross(wdA, pA) + cross(wA, cross(wA, pA)))

    # fields at the quadrature points: u, v, w, u', v', w' of q and of q_dot
    fq, fqd = csr_matvec2(b_ptr, b_idx, b_val, q, q_dot)
    P = s.size
    theta = greenwich + rot_rate * t
    cth, sth = math.cos(theta), math.sin(theta)
    u_N = np.array([cth * u_ECEF[0] - sth * u_ECEF[1], sth * u_ECEF[0] + cth * u_ECEF[1], u_ECEF[2]])
    k_lorentz = current / rho if mu_M != 0.0 else 0.0
    f_T = C_EO @ f_T_O if has_forcing else f_T_O
    g = pointwise_loads(fq.reshape(6, P), fqd.reshape(6, P), s, weights, r_A, p_A, a_D + pA_dd, w_EN,
                        wd_EN, C_EN @ u_N, mu_M, k_lorentz, EA, c, rho, mu, f_T, has_forcing, slack)
    load = csr_matvec(bt_ptr, bt_idx, bt_val, g)  # weak form: basis^T (weighted integrand)
    if end_test.any():  # AMM: longitudinal test functions are not zero at s = L (integration by parts)
        T_L = end_tensions(end_q, end_qd, EA, c, slack)[1]
        load += (end_test @ T_L) / rho
    load[tip_row] = tip_scale * B_L[2]
    return g_dot, load


@jit
def residual(t, y, yp, res, disc, mass, prm, dip, f_T_O, f_L_O, has_forcing):
    """Residual form ``0 = R(t, y, y')`` written into ``res``; ``mass`` is the CSR triple of M."""
    g_dot, load = equations(t, y, yp, True, disc, prm, dip, f_T_O, f_L_O, has_forcing)
    n_q = disc[0]
    m_ptr, m_idx, m_val = mass
    m_qdd = csr_matvec(m_ptr, m_idx, m_val, np.ascontiguousarray(yp[24 + n_q:24 + 2 * n_q]))
    for i in range(24):
        res[i] = yp[i] - g_dot[i]
    for i in range(n_q):
        res[24 + i] = yp[24 + i] - y[24 + n_q + i]
        res[24 + n_q + i] = m_qdd[i] - load[i]
