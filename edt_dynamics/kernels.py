"""Compiled kernels of the right-hand side (numba): the body chain and the pointwise tether loads.

These are the hot path: IDA calls the residual about once per step, and a
2 pi s verification run at rtol = 1e-12 takes over a thousand steps. The
kernels take and return plain arrays so that numba compiles them; the model
(:mod:`edt_dynamics.model`) documents what they compute and calls them. All
vectors are F_E components unless stated otherwise.

Inside, 3-vectors and 3x3 matrices are tuples (:mod:`edt_dynamics.vec3`) and
every loop works on scalars: a residual allocates only its few outputs of
the tether's size, none per vector (see the ``_t`` functions of
:mod:`edt_dynamics.frames` and :mod:`edt_dynamics.orbit`).
"""

from __future__ import annotations

import math

import numpy as np

from . import vec3 as V
from ._jit import jit
from .frames import C_EO_t, omega_EO_t, quat_rate_t, quat_to_dcm_t, rot3_t
from .orbit import gauss_equations_t, kepler_frame_t
from .tether.tension import axial_force, tension_t

ZERO3 = (0.0, 0.0, 0.0)


@jit
def frames_t(elements, libration, mu):
    """Tuple form of :func:`tether_frame`."""
    l, h, r, C_ON, w, wdot = kepler_frame_t(elements, mu)
    C_EO = C_EO_t(libration[0], libration[1])
    o2 = V.col(C_EO, 1)
    w_ON = V.scale(w, o2)  # omega_{O/N} = w o2
    w_EO = omega_EO_t(libration[1], libration[2], libration[3])
    return l, h, r, C_EO, V.mm(C_EO, C_ON), w_ON, V.scale(wdot, o2), w_EO, V.add(w_ON, w_EO)


@jit
def tether_frame(elements, libration, mu):
    """Orbit kinematics (5)-(6) and the tether frame (13).

    Returns
    -------
    tuple
        ``(l, h, r, C_EO, C_EN, omega_ON, omega_dot_ON, omega_EO, omega_EN)``
        (m, m^2/s, m, -, -, rad/s, rad/s^2, rad/s, rad/s), as arrays.
    """
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = frames_t(elements, libration, mu)
    return (l, h, r, V.matrix(C_EO), V.matrix(C_EN), V.array(w_ON), V.array(wd_ON), V.array(w_EO),
            V.array(w_EN))


@jit
def omega_dot_EN_t(wd_ON, w_ON, w_EO, libration, alpha_ddot, beta_ddot):
    """Tuple form of :func:`omega_dot_EN`."""
    beta, ad, bd = libration[1], libration[2], libration[3]
    cb, sb = math.cos(beta), math.sin(beta)
    d_EO = (-beta_ddot, alpha_ddot * cb - ad * bd * sb, alpha_ddot * sb + ad * bd * cb)
    return V.add(V.add(wd_ON, d_EO), V.cross(w_ON, w_EO))


@jit
def omega_dot_EN(wd_ON, w_ON, w_EO, libration, alpha_ddot, beta_ddot):
    """omega_{E/N}' = omega_ON' + (d/dt)_E omega_EO + omega_ON x omega_EO (rad/s^2)."""
    return V.array(omega_dot_EN_t(wd_ON, w_ON, w_EO, libration, alpha_ddot, beta_ddot))


@jit
def euler_rate(I, w, r_body, tether_torque, mu, gravity_gradient, tether_torques):
    """Euler's equations (3)-(4) with first-order gravity-gradient torque (rad/s^2, body axes)."""
    torque = ZERO3
    if gravity_gradient:
        rr = V.dot(r_body, r_body)
        torque = V.scale(3.0 * mu / (rr * rr * math.sqrt(rr)), V.cross(r_body, V.mul(I, r_body)))
    if tether_torques:
        torque = V.add(torque, tether_torque)
    net = V.sub(torque, V.cross(w, V.mul(I, w)))
    return (net[0] / I[0], net[1] / I[1], net[2] / I[2])


@jit
def attachment_acceleration(C_EX, w_dot, w, p_body):
    """``p''`` of an attachment point at ``p_body`` on a body with rates ``w``, ``w_dot`` (body axes), in F_E."""
    return V.mv(C_EX, V.add(V.cross(w_dot, p_body), V.cross(w, V.cross(w, p_body))))


@jit
def body_chain(r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, qA, wA, qB, wB, r_L, r_L_dot, T0, TL,
               mu, mA, mB, IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient,
               osculating_frame):
    """End-body chain: eqs. (1), (3), (4) and B_L of eq. (16).

    With ``osculating_frame`` the orbital frame's rates get the disturbance
    terms the paper drops (docs/model/paper-notes.md, item 6): ``omega_ON += (r a_D2 / h) o3``
    and ``omega_ON' += (a_D1 / r) o2``. The derivative of the o3 term needs
    ``a_D2'`` (the rate of the end tension) and is still left out.

    Returns
    -------
    tuple
        ``(r_A, a_D, omega_dot_A, omega_dot_B, C_EA, p_A, p_A_ddot, r_B, B_L,
        omega_ON, omega_dot_ON, omega_EN)``: G_A position (m), tether
        acceleration of A T(0)/m_A (m/s^2), body angular accelerations
        (rad/s^2, body axes), A's body-to-F_E DCM, p_A (m) and p_A''
        (m/s^2), G_B position (m), B_L (m/s^2), and the frame rates used;
        all tuples.
    """
    o3 = V.col(C_EO, 2)
    r_A = V.scale(r, o3)
    a_D = V.div(T0, mA) if force_on_orbit else ZERO3
    r_A_ddot = V.add(V.scale(-mu / (r * r), o3), a_D)
    if osculating_frame:
        w_ON, wd_ON, w_EN = osculating_correction(C_EO, w_ON, wd_ON, w_EO, V.tmv(C_EO, a_D), r,
                                                  math.sqrt(V.dot(w_ON, w_ON)) * r * r)

    C_EA = V.mm(C_EN, quat_to_dcm_t(qA))
    wdA = euler_rate(IA, wA, V.tmv(C_EA, r_A), V.cross(pA_body, V.tmv(C_EA, T0)), mu, gravity_gradient,
                     tether_torques)
    p_A = V.mv(C_EA, pA_body)
    pA_dd = attachment_acceleration(C_EA, wdA, wA, pA_body)

    C_EB = V.mm(C_EN, quat_to_dcm_t(qB))
    r_B = V.sub(V.add(r_A, p_A), V.mv(C_EB, pB_body))
    r_B = (r_B[0], r_B[1], r_B[2] + r_L)
    wdB = euler_rate(IB, wB, V.tmv(C_EB, r_B), V.scale(-1.0, V.cross(pB_body, V.tmv(C_EB, TL))), mu,
                     gravity_gradient, tether_torques)
    pB_dd = attachment_acceleration(C_EB, wdB, wB, pB_body)

    # eq. (16), term by term in the paper's order
    rB2 = V.dot(r_B, r_B)
    rL_vec = (0.0, 0.0, r_L)
    B_L = V.sub(V.sub(V.scale(-mu / (rB2 * math.sqrt(rB2)), r_B), V.div(TL, mB)), r_A_ddot)
    B_L = V.add(V.sub(B_L, pA_dd), pB_dd)
    B_L = V.sub(B_L, V.cross(V.add(wd_ON, V.cross(w_ON, w_EO)), rL_vec))
    B_L = V.sub(B_L, V.cross(w_EN, V.cross(w_EN, rL_vec)))
    B_L = V.sub(B_L, V.scale(2.0, V.cross(w_EN, (0.0, 0.0, r_L_dot))))
    return r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN


@jit
def end_tensions(slope0, slopeL, rate0, rateL, EA, c, slack):
    """T(0, t) and T(L, t) from the end slopes ``r' - e3`` and their rates (tuples, N)."""
    T0 = tension_t(EA, c, slope0[0], slope0[1], slope0[2], rate0[0], rate0[1], rate0[2], slack)
    TL = tension_t(EA, c, slopeL[0], slopeL[1], slopeL[2], rateL[0], rateL[1], rateL[2], slack)
    return T0[:3], TL[:3]


@jit
def global_rates(y, T0, TL, r_L, r_L_dot, f_L_O, mu, mA, mB, IA, IB, pA_body, pB_body, force_on_orbit,
                 tether_torques, gravity_gradient, osculating_frame):
    """Derivatives of the 24 global states and what the tether rows need from the chain.

    Parameters
    ----------
    y : (N,) array
        State; only the 24 globals (layout of :mod:`edt_dynamics.state`) are read.
    T0, TL : tuples
        End forces of the tether on A and (with the opposite sign) on B (N):
        the pointwise tensions T(0, t), T(L, t) of the paper's coupling, or
        the consistent reactions of :func:`end_reactions`.
    r_L, r_L_dot : float
        L + w(L, t) and its rate (m, m/s).
    f_L_O : (3,) array
        Manufactured forcing f_L / m_B in F_O (zero for the physical model) (m/s^2).

    Returns
    -------
    tuple
        ``(g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L)``:
        g_dot a (24,) array, the rest tuples.
    """
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = frames_t(y[0:6], y[20:24], mu)
    return rates_in_frames(y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, T0, TL, r_L, r_L_dot, f_L_O, mu,
                           mA, mB, IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient,
                           osculating_frame)


@jit
def rates_in_frames(y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, T0, TL, r_L, r_L_dot, f_L_O, mu, mA, mB,
                    IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient, osculating_frame):
    """:func:`global_rates` for frames already evaluated (``frames_t``'s outputs)."""
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y[6:10], y[10:13], y[13:17], y[17:20], r_L, r_L_dot, T0, TL,
        mu, mA, mB, IA, IB, pA_body, pB_body, force_on_orbit, tether_torques, gravity_gradient,
        osculating_frame,
    )
    B_L = V.add(B_L, V.mv(C_EO, f_L_O))
    g = np.empty(24)
    g[0], g[1], g[2], g[3], g[4], g[5] = gauss_equations_t(y[0:6], V.tmv(C_EO, a_D), l, h, r)
    g[6], g[7], g[8], g[9] = quat_rate_t(y[6:10], y[10:13])
    g[10], g[11], g[12] = wdA
    g[13], g[14], g[15], g[16] = quat_rate_t(y[13:17], y[17:20])
    g[17], g[18], g[19] = wdB
    g[20], g[21] = y[22], y[23]
    g[22], g[23] = libration_accelerations(y[20:24], r_L, B_L)
    return g, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L


@jit
def osculating_correction(C_EO, w_ON, wd_ON, w_EO, a_D_O, r, h):
    """F_O's rates with the disturbance terms the paper drops (docs/model/paper-notes.md, item 6).

    ``omega_ON += (r a_D2 / h) o3`` and ``omega_ON' += (a_D1 / r) o2`` for the
    tether's acceleration of A in F_O components ``a_D_O``; the derivative of
    the o3 term is left out (docs/model/end-coupling.md, condition 1).

    Returns
    -------
    tuple
        ``(omega_ON, omega_dot_ON, omega_EN)`` (rad/s, rad/s^2, rad/s), F_E tuples.
    """
    w_ON = V.add(w_ON, V.scale(r * a_D_O[1] / h, V.col(C_EO, 2)))
    wd_ON = V.add(wd_ON, V.scale(a_D_O[0] / r, V.col(C_EO, 1)))
    return w_ON, wd_ON, V.add(w_ON, w_EO)


@jit
def disturbance_from_element_rates(elements, element_rates, l, h, r, mu):
    """a_D in F_O components from the elements' rates: Gauss's equations (7)-(12) read backwards (m/s^2).

    ``a_D1 = h' / r`` with ``h' = (mu / 2h)(a' (1 - e^2) - 2 a e e')``,
    ``a_D2 = h (I' cos u + Omega' sin I sin u) / r`` and
    ``l a_D3 = sin(nu) (e' h - X a_D1) + cos(nu) ((nu' - h / r^2) h e + Y a_D1)``
    with ``X = (l + r) cos(nu) + r e``, ``Y = (l + r) sin(nu)``: each a
    combination whose weights sum in squares to one, so none is singular
    where a single equation is (sin(nu) = 0, cos(u) = 0). Exact wherever
    the rates are Gauss's (at the solution of the residual form).
    """
    a, e, inc, u, nu = elements[0], elements[1], elements[3], elements[4] + elements[5], elements[5]
    a_dot, e_dot, raan_dot, inc_dot, nu_dot = (element_rates[0], element_rates[1], element_rates[2],
                                                element_rates[3], element_rates[5])
    aD1 = mu / (2.0 * h) * (a_dot * (1.0 - e * e) - 2.0 * a * e * e_dot) / r
    aD2 = h * (inc_dot * math.cos(u) + raan_dot * math.sin(inc) * math.sin(u)) / r
    snu, cnu = math.sin(nu), math.cos(nu)
    X, Y = (l + r) * cnu + r * e, (l + r) * snu
    aD3 = (snu * (e_dot * h - X * aD1) + cnu * ((nu_dot - h / (r * r)) * h * e + Y * aD1)) / l
    return aD1, aD2, aD3


@jit
def end_reactions(g, yp, n_q, end_phi, end_dphi, end_mass, end_gamma, rho, mA, force_on_orbit):
    """Consistent end reactions of the discretised tether (docs/model/end-coupling.md, eqs. C4-C6).

    The weak form of eq. (17) tested with a function phi that is 1 at one
    end and 0 at the other leaves the boundary term of the integration by
    parts: the end force. With the test rows' residual
    ``G_k(phi) = int phi r_k'' ds - int f_k phi ds + (1/rho) int T_k phi' ds``
    (``f`` without the uniform term T(0)/m_A of r_A''), the force of the
    tether on A is ``R0 = -rho [G(phi_0) + gamma_0 a_D]`` and the force it
    takes from B is ``RL = rho [G(phi_L) + gamma_L a_D]`` with
    ``a_D = R0 / m_A`` (so ``R0 (1 + rho gamma_0 / m_A) = -rho G(phi_0)``).

    Parameters
    ----------
    g : (6 P,) array
        Weighted integrand of :func:`pointwise_loads` computed with ``uniform = p_A''``.
    yp : (N,) array
        State derivative; its tether accelerations q'' are read.
    end_phi, end_dphi : (2, 3, P) arrays
        Test functions of the two ends by component at the quadrature points (-, 1/m).
    end_mass : (2, 3, n_q) array
        ``int phi psi_j ds`` for every coordinate's component field (m).
    end_gamma : (2, 3) array
        ``int phi ds`` (m).

    Returns
    -------
    R0, RL, a_D : tuples
        F_E components (N, N, m/s^2).
    """
    P = end_phi.shape[2]
    G = np.empty(6)
    for e in range(2):
        for k in range(3):
            acc = 0.0
            for j in range(n_q):
                acc += end_mass[e, k, j] * yp[24 + n_q + j]
            for p in range(P):
                acc -= end_phi[e, k, p] * g[k * P + p] + end_dphi[e, k, p] * g[(3 + k) * P + p]
            G[3 * e + k] = acc
    if force_on_orbit:
        R0 = (-rho * G[0] / (1.0 + rho * end_gamma[0, 0] / mA), -rho * G[1] / (1.0 + rho * end_gamma[0, 1] / mA),
              -rho * G[2] / (1.0 + rho * end_gamma[0, 2] / mA))
        a_D = V.div(R0, mA)
    else:
        R0 = (-rho * G[0], -rho * G[1], -rho * G[2])
        a_D = ZERO3
    RL = (rho * (G[3] + end_gamma[1, 0] * a_D[0]), rho * (G[4] + end_gamma[1, 1] * a_D[1]),
          rho * (G[5] + end_gamma[1, 2] * a_D[2]))
    return R0, RL, a_D


@jit
def libration_accelerations(libration, r_L, B_L):
    """alpha'' and beta'' of eqs. (14)-(15) (rad/s^2)."""
    beta, ad, bd = libration[1], libration[2], libration[3]
    return (B_L[0] / r_L + ad * bd * math.sin(beta)) / math.cos(beta), B_L[1] / r_L


@jit
def csr_row_dot(indptr, indices, data, i, x, offset):
    """Row i of a CSR matrix times ``x[offset:]`` (no slice, no temporary).

    The index is made unsigned (CSR indices are never negative): numba then
    skips its negative-index wrap-around test, a quarter of this loop's time.
    """
    acc = 0.0
    for k in range(indptr[i], indptr[i + 1]):
        acc += data[k] * x[np.uint64(offset + indices[k])]
    return acc


@jit
def end_fields(ends, tip, y, n_q):
    """``r' - e3`` at s = 0 and s = L, their rates, w(L) and its rate, from the tether part of ``y``.

    ``ends`` is the (6, n_q) map of :meth:`TetherDiscretisation.kernel_arrays`
    and ``tip`` the row of w(L); the rates use the same maps on q_dot.
    """
    u0, u0_dot = _dense_row(ends[0], y, n_q)
    v0, v0_dot = _dense_row(ends[1], y, n_q)
    w0, w0_dot = _dense_row(ends[2], y, n_q)
    uL, uL_dot = _dense_row(ends[3], y, n_q)
    vL, vL_dot = _dense_row(ends[4], y, n_q)
    wL, wL_dot = _dense_row(ends[5], y, n_q)
    w_tip, w_tip_dot = _dense_row(tip, y, n_q)
    return ((u0, v0, w0), (uL, vL, wL), (u0_dot, v0_dot, w0_dot), (uL_dot, vL_dot, wL_dot), w_tip,
            w_tip_dot)


@jit
def _dense_row(row, y, n_q):
    """``row . q`` and ``row . q_dot``, both read from ``y``."""
    x = z = 0.0
    for j in range(n_q):
        x += row[j] * y[24 + j]
        z += row[j] * y[24 + n_q + j]
    return x, z


@jit
def basis_fields(b_ptr, b_idx, b_val, y, n_q):
    """All rows of the basis times q and times q_dot (both read from ``y``): two (6P,) arrays.

    Row ``k P + p`` is field k (u, v, w, u', v', w') at point p (m, -) and its
    rate (m/s, 1/s). One tight pass over the CSR arrays: a fifth faster than six
    short row loops per point, with the same sums.
    """
    n = b_ptr.size - 1
    fields = np.empty(n)
    rates = np.empty(n)
    for i in range(n):
        fields[i], rates[i] = _basis_row(b_ptr, b_idx, b_val, i, y, n_q)
    return fields, rates


@jit
def _basis_row(b_ptr, b_idx, b_val, i, y, n_q):
    """Basis row i times q and times q_dot (both read from ``y``), in one pass over the row."""
    x = z = 0.0
    for k in range(b_ptr[i], b_ptr[i + 1]):
        j = np.uint64(24 + b_idx[k])  # unsigned: see csr_row_dot
        x += b_val[k] * y[j]
        z += b_val[k] * y[j + np.uint64(n_q)]
    return x, z


@jit
def dipole_field_t(mu_M, u, R, RR):
    """Eq. (23) at one position ``R`` with ``RR = |R|^2`` (T)."""
    return V.scale(mu_M / (RR * math.sqrt(RR)), V.sub(u, V.scale(3.0 * V.dot(u, R) / RR, R)))


@jit
def dipole_axis_N(u_ECEF, rotation_rate, greenwich_angle, t):
    """Dipole axis in F_N at time t: Earth-fixed axis turned by the Greenwich angle (-)."""
    return V.tmv(rot3_t(greenwich_angle + rotation_rate * t), u_ECEF)


@jit
def rotating_frame_terms(w_EN, wd_EN):
    """``W = [w x]`` and ``A = [w' x] + W W``: ``A r + 2 W r_dot`` is the frame part of eq. (25)."""
    W = V.skew(w_EN)
    return W, V.madd(V.skew(wd_EN), V.mm(W, W))


@jit
def pointwise_loads(y, n_q, basis, s, weights, r_A, p_A, uniform, w_EN, wd_EN, u_E, mu_M, k_lorentz,
                    EA, c, rho, mu, C_EO, f_T_O, has_forcing, slack):
    """Integrand of the tether rows at the quadrature points, weighted, in the basis layout.

    ``f = g(R_T) - g(r_A) - uniform + k r' x B - (w' x r + w x (w x r) + 2 w x r_dot) [+ f_T]``
    with ``uniform = T(0)/m_A + p_A''`` and ``k = i / rho``; and ``T / rho``.

    Parameters
    ----------
    y : (N,) array
        State; the fields come from its tether part through ``basis``.
    basis : tuple
        CSR arrays ``(indptr, indices, data)`` of the (6P, n_q) basis.
    s, weights : (P,) arrays
        Points and quadrature weights (m).
    C_EO, f_T_O :
        DCM F_O -> F_E and the manufactured f_T in F_O, (3, P), used if ``has_forcing``.

    Returns
    -------
    (6 P,) array
        ``[W f_1, W f_2, W f_3, -W T_1/rho, -W T_2/rho, -W T_3/rho]``, ready for
        the transpose of the basis.
    """
    b_ptr, b_idx, b_val = basis
    P = s.size
    out = np.empty(6 * P)
    fields, rates = basis_fields(b_ptr, b_idx, b_val, y, n_q)
    W, A = rotating_frame_terms(w_EN, wd_EN)
    rA2 = V.dot(r_A, r_A)
    gA = V.scale(mu / (rA2 * math.sqrt(rA2)), r_A)
    dA = V.add(r_A, p_A)
    for p in range(P):
        pos = (fields[p], fields[P + p], fields[2 * P + p], fields[3 * P + p], fields[4 * P + p], fields[5 * P + p])
        vel = (rates[p], rates[P + p], rates[2 * P + p], rates[3 * P + p], rates[4 * P + p], rates[5 * P + p])
        r = (pos[0], pos[1], s[p] + pos[2])
        R = V.add(dA, r)
        RR = V.dot(R, R)
        f = V.sub(V.sub(gA, V.scale(mu / (RR * math.sqrt(RR)), R)), uniform)
        f = V.sub(V.sub(f, V.mv(A, r)), V.scale(2.0, V.mv(W, vel[:3])))
        du, dv, dw = pos[3], pos[4], pos[5]
        if k_lorentz != 0.0:
            f = V.add(f, V.scale(k_lorentz, V.cross((du, dv, 1.0 + dw), dipole_field_t(mu_M, u_E, R, RR))))
        if has_forcing:
            f = V.add(f, V.mv(C_EO, (f_T_O[0, p], f_T_O[1, p], f_T_O[2, p])))
        force, norm, _ = axial_force(EA, c, du, dv, dw, vel[3], vel[4], vel[5], slack)
        wp = weights[p]
        k = -wp * force / (norm * rho)  # -W T / rho, T = force r' / |r'|
        out[p], out[P + p], out[2 * P + p] = wp * f[0], wp * f[1], wp * f[2]
        out[3 * P + p], out[4 * P + p], out[5 * P + p] = k * du, k * dv, k * (1.0 + dw)
    return out


@jit
def _field(a, S, j, p):
    """``(a_u S_u, a_v S_v, a_w S_w)`` at point p with the time functions' derivative j."""
    return (a[0][j] * S[0, p], a[1][j] * S[1, p], a[2][j] * S[2, p])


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
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = frames_t(y_glob[0:6], lib, mu)
    T0, TL = end_tensions(_field(a, Ss_end, 0, 0), _field(a, Ss_end, 0, 1), _field(a, Ss_end, 1, 0),
                          _field(a, Ss_end, 1, 1), EA, c, False)
    r_L = L + a[2][0] * Sv_end[2, 1]
    r_L_dot = a[2][1] * Sv_end[2, 1]
    r_L_ddot = a[2][2] * Sv_end[2, 1]
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y_glob[6:10], y_glob[10:13], y_glob[13:17],
        y_glob[17:20], r_L, r_L_dot, T0, TL, mu, mA, mB, V.vec(IA), V.vec(IB), V.vec(pA_body), V.vec(pB_body),
        force_on_orbit, tether_torques, gravity_gradient, osculating_frame,
    )
    beta, ad, bd = lib[1], lib[2], lib[3]
    B_L_required = (r_L * (lib_dd[0] * math.cos(beta) - ad * bd * math.sin(beta)), r_L * lib_dd[1],
                    r_L_ddot)  # docs/model/paper-notes.md, item 8
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, lib, lib_dd[0], lib_dd[1])
    f_T_O = manufactured_tether_forcing(a, Sv, Ss, Sss, s, w_EN, wd_EN, r_A, p_A, V.add(a_D, pA_dd),
                                        V.mv(C_EN, u_N), mu_M, k_lorentz, EA, c, rho, mu, C_EO)
    return f_T_O, V.array(V.tmv(C_EO, V.sub(B_L_required, B_L)))


@jit
def harmonic_t(h, t):
    """``A sin(omega t)`` (``h = (A, omega, 1)``) or ``A cos(omega t)`` (``h = (A, omega, 0)``) and its two rates."""
    A, w = h[0], h[1]
    if h[2] != 0.0:
        return A * math.sin(w * t), A * w * math.cos(w * t), -A * w**2 * math.sin(w * t)
    return A * math.cos(w * t), -A * w * math.sin(w * t), -A * w**2 * math.cos(w * t)


@jit
def harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, s, y, prm, dip):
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
    prm, dip : tuples
        The model's parameters, as for :func:`equations`.

    Returns
    -------
    f_T_O : (3, P) array
    f_L_O : (3,) array
        As :func:`manufactured_forcing` (m/s^2).
    """
    a = (harmonic_t(harmonics[0], t), harmonic_t(harmonics[1], t), harmonic_t(harmonics[2], t))
    alpha, beta = harmonic_t(harmonics[3], t), harmonic_t(harmonics[4], t)
    L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, force_on_orbit, tether_torques, gravity_gradient, osc = prm
    mu_M, u_ECEF, rot_rate, greenwich, current = dip
    k_lorentz = current / rho if mu_M != 0.0 else 0.0
    return manufactured_forcing(
        a, (alpha[0], beta[0], alpha[1], beta[1]), (alpha[2], beta[2]), Sv, Ss, Sss, Sv_end, Ss_end, s, y, L,
        dipole_axis_N(u_ECEF, rot_rate, greenwich, t), mu_M, k_lorentz, EA, c, rho, mu, mA, mB, IA, IB, pA, pB,
        force_on_orbit, tether_torques, gravity_gradient, osc,
    )


@jit
def _model(t, y, yp, use_yp, disc, prm, dip, f_T_O, f_L_O, has_forcing):
    """What :func:`equations` and :func:`residual` share (paper coupling): ``(g_dot, weighted integrand, B_L3, T(L))``."""
    n_q, ends, tip, tip_row, b_ptr, b_idx, b_val, bt_ptr, bt_idx, bt_val, s, weights = disc[:12]
    L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, force_on_orbit, tether_torques, gravity_gradient, osc = prm
    mu_M, u_ECEF, rot_rate, greenwich, current = dip
    slope0, slopeL, rate0, rateL, w_L, w_L_dot = end_fields(ends, tip, y, n_q)
    T0, TL = end_tensions(slope0, slopeL, rate0, rateL, EA, c, slack)
    pA_body = V.vec(pA)
    g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L = global_rates(
        y, T0, TL, L + w_L, w_L_dot, f_L_O, mu, mA, mB, V.vec(IA), V.vec(IB), pA_body, V.vec(pB),
        force_on_orbit, tether_torques, gravity_gradient, osc,
    )
    src = yp if use_yp else g_dot
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, y[20:24], src[22], src[23])
    pA_dd = attachment_acceleration(C_EA, (src[10], src[11], src[12]), (y[10], y[11], y[12]), pA_body)
    k_lorentz = current / rho if mu_M != 0.0 else 0.0
    u_E = V.mv(C_EN, dipole_axis_N(u_ECEF, rot_rate, greenwich, t))
    g = pointwise_loads(y, n_q, (b_ptr, b_idx, b_val), s, weights, r_A, p_A, V.add(a_D, pA_dd), w_EN, wd_EN,
                        u_E, mu_M, k_lorentz, EA, c, rho, mu, C_EO, f_T_O, has_forcing, slack)
    return g_dot, g, B_L[2], TL


@jit
def _model_consistent(t, y, yp, disc, prm, dip, f_T_O, f_L_O, has_forcing):
    """The residual form's model with the consistent end coupling (docs/model/end-coupling.md).

    The end forces are the reactions of :func:`end_reactions`, which contain
    the tether accelerations, so everything is evaluated from ``(y, y')``:
    alpha'', beta'', omega_A' and q'' come from ``y'``, and so does the a_D
    of the osculating frame terms (:func:`osculating_correction`).
    The integrand is built without the uniform term T(0)/m_A, which
    :func:`residual` adds to the tether rows once the reaction is known.

    The tether rows' uniform term ``-a_D int N_i ds`` takes a_D from the
    element rates in ``y'`` (:func:`disturbance_from_element_rates`), which
    equal Gauss's with ``a_D = R0 / m_A`` at the solution: so the tether rows
    depend on the global states only, not on the coordinates of the first
    element that R0 depends on, and the Newton matrix keeps a border of the
    24 globals.

    Returns
    -------
    tuple
        ``(g_dot, weighted integrand, B_L3, RL, a_D for the tether rows)``.
    """
    n_q, ends, tip, tip_row, b_ptr, b_idx, b_val, bt_ptr, bt_idx, bt_val, s, weights = disc[:12]
    end_phi, end_dphi, end_mass, end_gamma = disc[14], disc[15], disc[16], disc[17]
    L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, force_on_orbit, tether_torques, gravity_gradient, osc = prm
    mu_M, u_ECEF, rot_rate, greenwich, current = dip
    w_L, w_L_dot = _dense_row(tip, y, n_q)
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = frames_t(y[0:6], y[20:24], mu)
    a_D_O = disturbance_from_element_rates(y[0:6], yp[0:6], l, h, r, mu)  # = R0 / m_A at the solution
    if osc:
        w_ON, wd_ON, w_EN = osculating_correction(C_EO, w_ON, wd_ON, w_EO, a_D_O, r, h)
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, y[20:24], yp[22], yp[23])
    pA_body = V.vec(pA)
    C_EA = V.mm(C_EN, quat_to_dcm_t((y[6], y[7], y[8], y[9])))
    p_A = V.mv(C_EA, pA_body)
    pA_dd = attachment_acceleration(C_EA, (yp[10], yp[11], yp[12]), (y[10], y[11], y[12]), pA_body)
    r_A = V.scale(r, V.col(C_EO, 2))
    k_lorentz = current / rho if mu_M != 0.0 else 0.0
    u_E = V.mv(C_EN, dipole_axis_N(u_ECEF, rot_rate, greenwich, t))
    g = pointwise_loads(y, n_q, (b_ptr, b_idx, b_val), s, weights, r_A, p_A, pA_dd, w_EN, wd_EN,
                        u_E, mu_M, k_lorentz, EA, c, rho, mu, C_EO, f_T_O, has_forcing, slack)
    R0, RL, a_D = end_reactions(g, yp, n_q, end_phi, end_dphi, end_mass, end_gamma, rho, mA, force_on_orbit)
    g_dot, _, _, _, _, _, _, _, _, _, _, B_L = rates_in_frames(
        y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, R0, RL, L + w_L, w_L_dot, f_L_O, mu, mA, mB, V.vec(IA),
        V.vec(IB), pA_body, V.vec(pB), force_on_orbit, tether_torques, gravity_gradient, False,
    )
    return g_dot, g, B_L[2], RL, V.mv(C_EO, a_D_O) if force_on_orbit else ZERO3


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
        weights (P,), end_test (n_q, 3), tip_scale, end_phi (2, 3, P), end_dphi (2, 3, P),
        end_mass (2, 3, n_q), end_gamma (2, 3), gamma (n_q, 3), consistent)``
        (:meth:`TetherDiscretisation.kernel_arrays`; the last six are the
        consistent end coupling's, which only :func:`residual` uses).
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
    g_dot, g, B_L3, T_L = _model(t, y, yp, use_yp, disc, prm, dip, f_T_O, f_L_O, has_forcing)
    return g_dot, tether_load(disc, g, B_L3, T_L, prm[3])  # the paper's chain (see EDTModel.rhs)


@jit
def tether_load(disc, g, B_L3, T_L, rho):
    """Right-hand side of the tether rows: the weak form's test rows (basis^T) applied to the weighted
    integrand ``g`` of :func:`pointwise_loads`, the tip row holding B_L3 (eq. 38).

    Where a test function does not vanish at s = L (the AMM's longitudinal
    modes) the integration by parts of the tension term leaves the boundary
    term ``N_i(L) T(L) / rho``: ``end_test`` holds those values (zero for the
    FEM). The tip row is scaled by ``tip_scale`` like its row of the mass matrix.
    """
    n_q, tip_row, bt_ptr, bt_idx, bt_val = disc[0], disc[3], disc[7], disc[8], disc[9]
    end_test, tip_scale = disc[12], disc[13]
    load = np.empty(n_q)
    for i in range(n_q):
        boundary = end_test[i, 0] * T_L[0] + end_test[i, 1] * T_L[1] + end_test[i, 2] * T_L[2]
        load[i] = csr_row_dot(bt_ptr, bt_idx, bt_val, i, g, 0) + boundary / rho
    load[tip_row] = tip_scale * B_L3
    return load


@jit
def residual(t, y, yp, res, disc, mass, prm, dip, f_T_O, f_L_O, has_forcing):
    """Residual form ``0 = R(t, y, y')`` written into ``res``; ``mass`` is the CSR triple of M.

    ``disc[19]`` selects the end coupling: the paper's pointwise tensions
    (:func:`_model`) or the consistent reactions (:func:`_model_consistent`),
    whose uniform term ``-a_D int N_i ds`` (``gamma = disc[18]``) is added
    to the tether rows here.
    """
    n_q, tip_row = disc[0], disc[3]
    if disc[19]:
        g_dot, g, B_L3, T_L, a_D = _model_consistent(t, y, yp, disc, prm, dip, f_T_O, f_L_O, has_forcing)
        load = tether_load(disc, g, B_L3, T_L, prm[3])
        gamma = disc[18]
        for i in range(n_q):
            if i != tip_row:
                load[i] -= gamma[i, 0] * a_D[0] + gamma[i, 1] * a_D[1] + gamma[i, 2] * a_D[2]
    else:
        g_dot, g, B_L3, T_L = _model(t, y, yp, True, disc, prm, dip, f_T_O, f_L_O, has_forcing)
        load = tether_load(disc, g, B_L3, T_L, prm[3])
    m_ptr, m_idx, m_val = mass
    for i in range(24):
        res[i] = yp[i] - g_dot[i]
    for i in range(n_q):
        res[24 + i] = yp[24 + i] - y[24 + n_q + i]
        res[24 + n_q + i] = csr_row_dot(m_ptr, m_idx, m_val, i, yp, 24 + n_q) - load[i]


# ------------------------------------------------------------------ packed model
# One call of a compiled function costs numba ~70 ns per array argument and ~1 us per tuple of
# arrays to type its arguments: more than the whole residual of a small model. The packed form
# holds every constant of a model (discretisation, parameters, dipole, manufactured forcing tables)
# in one float64 and one int32 array, which the kernels below unpack into the tuples of
# :func:`residual` and :func:`equations` (free at run time) and hand to the same compiled code.

# int32 header: scalars and flags
_N_Q, _TIP_ROW, _SLACK, _ON_ORBIT, _TORQUES, _GG, _OSC, _HARMONICS, _CONSISTENT = range(9)
#: int segments ``(start, length)`` in the header from here: b_ptr, b_idx, bt_ptr, bt_idx, m_ptr, m_idx
_ISEG = 9
_INT_SEGMENTS = 6
#: float segments from here: b_val, bt_val, m_val, s, weights, ends, tip, end_test, IA, IB, pA, pB,
#: u_ECEF, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, end_phi, end_dphi, end_mass, end_gamma, gamma
_FSEG = _ISEG + 2 * _INT_SEGMENTS
_FLOAT_SEGMENTS = 24
_HEADER = _FSEG + 2 * _FLOAT_SEGMENTS
# float64 scalars
_L, _EA, _C, _RHO, _MU, _MA, _MB, _TIP_SCALE, _MU_M, _ROT_RATE, _GREENWICH, _CURRENT = range(12)
_SCALARS = 12
#: position of the current in the float array (:meth:`edt_dynamics.model.EDTModel.current` updates it)
CURRENT_SLOT = _CURRENT


def pack_model(disc: tuple, mass: tuple, prm: tuple, dip: tuple, forcing: tuple | None = None):
    """The packed form ``(fb, ib)`` of a model's kernel arguments (see :func:`residual_packed`).

    Parameters
    ----------
    disc, mass, prm, dip : tuples
        As for :func:`residual` (:meth:`TetherDiscretisation.kernel_arrays` and the model's parameters).
    forcing : tuple, optional
        ``(harmonics (5, 3), Sv, Ss, Sss (3, P), Sv_end, Ss_end (3, 2))`` of a manufactured
        solution with harmonic time functions (see :func:`harmonic_forcing`): the packed kernels
        then add its forcing themselves.

    Returns
    -------
    fb : float64 array
    ib : int32 array
    """
    (n_q, ends, tip, tip_row, b_ptr, b_idx, b_val, bt_ptr, bt_idx, bt_val, s, weights, end_test, tip_scale,
     end_phi, end_dphi, end_mass, end_gamma, gamma, consistent) = disc
    m_ptr, m_idx, m_val = mass
    L, EA, c, rho, slack, mu, mA, mB, IA, IB, pA, pB, on_orbit, torques, gg, osc = prm
    mu_M, u_ECEF, rot_rate, greenwich, current = dip
    ints = [b_ptr, b_idx, bt_ptr, bt_idx, m_ptr, m_idx]
    has_harmonics = forcing is not None
    if forcing is None:
        P = s.size
        forcing = (np.zeros((5, 3)), np.zeros((3, P)), np.zeros((3, P)), np.zeros((3, P)), np.zeros((3, 2)),
                   np.zeros((3, 2)))
    floats = [b_val, bt_val, m_val, s, weights, ends, tip, end_test, IA, IB, pA, pB, u_ECEF, *forcing,
              end_phi, end_dphi, end_mass, end_gamma, gamma]
    assert len(ints) == _INT_SEGMENTS and len(floats) == _FLOAT_SEGMENTS
    header = np.zeros(_HEADER, dtype=np.int64)
    header[[_N_Q, _TIP_ROW, _SLACK, _ON_ORBIT, _TORQUES, _GG, _OSC, _HARMONICS, _CONSISTENT]] = (
        n_q, tip_row, slack, on_orbit, torques, gg, osc, has_harmonics, consistent)
    start = _HEADER
    for k, a in enumerate(ints):
        header[_ISEG + 2 * k], header[_ISEG + 2 * k + 1] = start, a.size
        start += a.size
    start = _SCALARS
    for k, a in enumerate(floats):
        header[_FSEG + 2 * k], header[_FSEG + 2 * k + 1] = start, np.size(a)
        start += np.size(a)
    ib = np.concatenate([header] + [np.asarray(a, dtype=np.int64).ravel() for a in ints]).astype(np.int32)
    scalars = np.array([L, EA, c, rho, mu, mA, mB, tip_scale, mu_M, rot_rate, greenwich, current], dtype=float)
    fb = np.concatenate([scalars] + [np.asarray(a, dtype=float).ravel() for a in floats])
    return fb, ib


@jit
def _iseg(ib, k):
    """Int segment k of a packed model."""
    o = ib[_ISEG + 2 * k]
    return ib[o:o + ib[_ISEG + 2 * k + 1]]


@jit
def _fseg(fb, ib, k):
    """Float segment k of a packed model."""
    o = ib[_FSEG + 2 * k]
    return fb[o:o + ib[_FSEG + 2 * k + 1]]


@jit
def unpack_model(fb, ib):
    """The tuples ``(disc, mass, prm, dip)`` of :func:`residual` from a packed model (views, no copies)."""
    n_q = np.int64(ib[_N_Q])
    P = _fseg(fb, ib, 3).size
    disc = (n_q, _fseg(fb, ib, 5).reshape((6, n_q)), _fseg(fb, ib, 6), np.int64(ib[_TIP_ROW]),
            _iseg(ib, 0), _iseg(ib, 1), _fseg(fb, ib, 0), _iseg(ib, 2), _iseg(ib, 3), _fseg(fb, ib, 1),
            _fseg(fb, ib, 3), _fseg(fb, ib, 4), _fseg(fb, ib, 7).reshape((n_q, 3)), fb[_TIP_SCALE],
            _fseg(fb, ib, 19).reshape((2, 3, P)), _fseg(fb, ib, 20).reshape((2, 3, P)),
            _fseg(fb, ib, 21).reshape((2, 3, n_q)), _fseg(fb, ib, 22).reshape((2, 3)),
            _fseg(fb, ib, 23).reshape((n_q, 3)), ib[_CONSISTENT] != 0)
    mass = (_iseg(ib, 4), _iseg(ib, 5), _fseg(fb, ib, 2))
    prm = (fb[_L], fb[_EA], fb[_C], fb[_RHO], ib[_SLACK] != 0, fb[_MU], fb[_MA], fb[_MB], _fseg(fb, ib, 8),
           _fseg(fb, ib, 9), _fseg(fb, ib, 10), _fseg(fb, ib, 11), ib[_ON_ORBIT] != 0, ib[_TORQUES] != 0,
           ib[_GG] != 0, ib[_OSC] != 0)
    dip = (fb[_MU_M], _fseg(fb, ib, 12), fb[_ROT_RATE], fb[_GREENWICH], fb[_CURRENT])
    forcing = (_fseg(fb, ib, 13).reshape((5, 3)), _fseg(fb, ib, 14).reshape((3, P)),
               _fseg(fb, ib, 15).reshape((3, P)), _fseg(fb, ib, 16).reshape((3, P)),
               _fseg(fb, ib, 17).reshape((3, 2)), _fseg(fb, ib, 18).reshape((3, 2)))
    return disc, mass, prm, dip, forcing


@jit
def packed_forcing(t, y, fb, ib):
    """The manufactured forcing ``(f_T_O (3, P), f_L_O (3,))`` of a packed model, as :func:`harmonic_forcing`."""
    disc, _, prm, dip, (harmonics, Sv, Ss, Sss, Sv_end, Ss_end) = unpack_model(fb, ib)
    return harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, disc[10], y, prm, dip)


@jit
def residual_packed(t, y, yp, res, fb, ib, f_T_O, f_L_O, has_forcing):
    """:func:`residual` of a packed model (:func:`pack_model`), in one call with two arrays of constants.

    If the model was packed with harmonic forcing tables the forcing is computed here
    (:func:`harmonic_forcing`) and ``f_T_O``, ``f_L_O``, ``has_forcing`` are ignored;
    otherwise they are used as in :func:`residual`.
    """
    disc, mass, prm, dip, forcing = unpack_model(fb, ib)
    if ib[_HARMONICS] != 0:
        harmonics, Sv, Ss, Sss, Sv_end, Ss_end = forcing
        f_T, f_L = harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, disc[10], y, prm, dip)
        residual(t, y, yp, res, disc, mass, prm, dip, f_T, f_L, True)
    else:
        residual(t, y, yp, res, disc, mass, prm, dip, f_T_O, f_L_O, has_forcing)


@jit
def equations_packed(t, y, fb, ib, f_T_O, f_L_O, has_forcing):
    """:func:`equations` of a packed model in the explicit form (``use_yp`` False); forcing as :func:`residual_packed`."""
    disc, _, prm, dip, forcing = unpack_model(fb, ib)
    if ib[_HARMONICS] != 0:
        harmonics, Sv, Ss, Sss, Sv_end, Ss_end = forcing
        f_T, f_L = harmonic_forcing(t, harmonics, Sv, Ss, Sss, Sv_end, Ss_end, disc[10], y, prm, dip)
        return equations(t, y, y, False, disc, prm, dip, f_T, f_L, True)
    return equations(t, y, y, False, disc, prm, dip, f_T_O, f_L_O, has_forcing)
