"""Compiled kernels of the right-hand side (numba): the body chain and the pointwise tether loads.

The equations: docs/model/equations.md; the residual form: docs/model/solver.md#the-residual-form.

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

from . import oml as OML
from . import records as R
from . import state as S
from . import vec3 as V
from ._jit import jit
from .atmosphere import log_density
from .frames import C_EO_t, omega_EO_t, quat_rate_t, quat_to_dcm_t, rot3_t
from .gravity import zonal_acceleration_t
from .igrf import main_field_t
from .orbit import gauss_equations_t, kepler_frame_t
from .orbit_cartesian import cartesian_frame_t, cartesian_rates_t, perturbation_from_rates_t
from .tether.tension import axial_force, tension_t
from .tether.windows import window_dot, window_products, window_transpose_product

ZERO3 = (0.0, 0.0, 0.0)


@jit
def frames_t(elements, libration, mu):
    """Tuple form of :func:`tether_frame`."""
    l, h, r, C_ON, w, wdot = kepler_frame_t(elements, mu)
    return _tether_frames(l, h, r, C_ON, w, wdot, libration)


@jit
def orbit_frames_t(orbit, libration, p):
    """:func:`frames_t` for the model's orbit state: classical elements, or (r_N, v_N) with ``p.cartesian_orbit``
    (:func:`edt_dynamics.orbit_cartesian.cartesian_frame_t`, docs/model/orbit-state.md)."""
    if p.cartesian_orbit:
        l, h, r, C_ON, w, wdot = cartesian_frame_t(orbit, p.mu)
        return _tether_frames(l, h, r, C_ON, w, wdot, libration)
    return frames_t(orbit, libration, p.mu)


@jit
def _tether_frames(l, h, r, C_ON, w, wdot, libration):
    """:func:`frames_t`'s outputs from an orbit frame ``(l, h, r, C_ON, w, wdot)`` (either orbit state's)."""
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
def tether_frame_cartesian(rv, libration, mu):
    """:func:`tether_frame` for the Cartesian orbit state ``rv = (r_N, v_N)``."""
    l, h, r, C_ON, w, wdot = cartesian_frame_t(rv, mu)
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = _tether_frames(l, h, r, C_ON, w, wdot, libration)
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
def body_chain(r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, qA, wA, qB, wB, r_L, r_L_dot, T0, TL, p,
               osculating_frame, a_body):
    """End-body chain: eqs. (1), (3), (4) and B_L of eq. (16), for the parameters ``p`` (:data:`ModelParams`).

    With ``osculating_frame`` the orbital frame's rates get the disturbance
    terms the paper drops (docs/model/paper-notes.md, item 6): ``omega_ON += (r a_D2 / h) o3``
    and ``omega_ON' += (a_D1 / r) o2``. The derivative of the o3 term needs
    ``a_D2'`` (the rate of the end tension) and is still left out.

    The zonal gravity (docs/model/equations.md#zonal-gravity) adds its
    acceleration ``a_J`` to G_A's and G_B's gravity; on A it is part of the
    disturbance of Gauss's equations and of the osculating frame terms, not
    of the tether's ``a_D``. ``a_body``: the drag accelerations of G_A and
    G_B (:func:`body_drag`), added to the same places as the zonal gravity.

    Returns
    -------
    tuple
        ``(r_A, a_D, omega_dot_A, omega_dot_B, C_EA, p_A, p_A_ddot, r_B, B_L,
        omega_ON, omega_dot_ON, omega_EN, a_J_A)``: G_A position (m), tether
        acceleration of A T(0)/m_A (m/s^2), body angular accelerations
        (rad/s^2, body axes), A's body-to-F_E DCM, p_A (m) and p_A''
        (m/s^2), G_B position (m), B_L (m/s^2), the frame rates used, and
        the environment's acceleration of G_A, zonal gravity and drag (m/s^2); all tuples.
    """
    mu, mB = p.mu, p.mB
    IA, IB, pA_body, pB_body = V.vec(p.IA), V.vec(p.IB), V.vec(p.pA), V.vec(p.pB)
    o3 = V.col(C_EO, 2)
    r_A = V.scale(r, o3)
    a_D = V.div(T0, p.mA) if p.force_on_orbit else ZERO3
    a_J_A = zonal_gravity(r_A, C_EN, p)
    if p.atmosphere != 0:
        a_J_A = V.add(a_J_A, a_body[0])
    a_pert = V.add(a_D, a_J_A) if environment_on_A(p) else a_D  # what Gauss's equations see
    r_A_ddot = V.add(V.scale(-mu / (r * r), o3), a_pert)
    if osculating_frame:
        w_ON, wd_ON, w_EN = osculating_correction(C_EO, C_EN, w_ON, wd_ON, w_EO, V.tmv(C_EO, a_pert), r,
                                                  math.sqrt(V.dot(w_ON, w_ON)) * r * r, p)

    C_EA = V.mm(C_EN, quat_to_dcm_t(qA))
    wdA = euler_rate(IA, wA, V.tmv(C_EA, r_A), V.cross(pA_body, V.tmv(C_EA, T0)), mu, p.gravity_gradient,
                     p.tether_torques)
    p_A = V.mv(C_EA, pA_body)
    pA_dd = attachment_acceleration(C_EA, wdA, wA, pA_body)

    C_EB = V.mm(C_EN, quat_to_dcm_t(qB))
    r_B = V.sub(V.add(r_A, p_A), V.mv(C_EB, pB_body))
    r_B = (r_B[0], r_B[1], r_B[2] + r_L)
    wdB = euler_rate(IB, wB, V.tmv(C_EB, r_B), V.scale(-1.0, V.cross(pB_body, V.tmv(C_EB, TL))), mu,
                     p.gravity_gradient, p.tether_torques)
    pB_dd = attachment_acceleration(C_EB, wdB, wB, pB_body)

    # eq. (16), term by term in the paper's order
    rB2 = V.dot(r_B, r_B)
    rL_vec = (0.0, 0.0, r_L)
    g_B = V.scale(-mu / (rB2 * math.sqrt(rB2)), r_B)
    if p.zonal_degree >= 2:
        g_B = V.add(g_B, zonal_gravity(r_B, C_EN, p))
    if p.atmosphere != 0:
        g_B = V.add(g_B, a_body[1])
    B_L = V.sub(V.sub(g_B, V.div(TL, mB)), r_A_ddot)
    B_L = V.add(V.sub(B_L, pA_dd), pB_dd)
    B_L = V.sub(B_L, V.cross(V.add(wd_ON, V.cross(w_ON, w_EO)), rL_vec))
    B_L = V.sub(B_L, V.cross(w_EN, V.cross(w_EN, rL_vec)))
    B_L = V.sub(B_L, V.scale(2.0, V.cross(w_EN, (0.0, 0.0, r_L_dot))))
    return r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN, a_J_A


@jit
def zonal_gravity(x, C_EN, p):
    """The zonal part of gravity a_J at ``x`` (F_E tuples, m/s^2): the polar axis n3 in F_E is column 3 of C_EN."""
    return zonal_acceleration_t(x, V.col(C_EN, 2), p.mu, p.zonal_radius, p.zonal_J, p.zonal_degree)


@jit
def end_tensions(slope0, slopeL, rate0, rateL, EA, c, slack):
    """T(0, t) and T(L, t) from the end slopes ``r' - e3`` and their rates (tuples, N)."""
    T0 = tension_t(EA, c, slope0[0], slope0[1], slope0[2], rate0[0], rate0[1], rate0[2], slack)
    TL = tension_t(EA, c, slopeL[0], slopeL[1], slopeL[2], rateL[0], rateL[1], rateL[2], slack)
    return T0[:3], TL[:3]


@jit
def global_rates(y, T0, TL, r_L, r_L_dot, f_L_O, p):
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
        Extra specific force on B in F_O (the manufactured f_L / m_B; zero for the physical model) (m/s^2).
    p : ModelParams

    Returns
    -------
    tuple
        ``(g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L)``:
        g_dot a (24,) array, the rest tuples.
    """
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = orbit_frames_t(y[S.ORBIT], y[S.LIBRATION_STATE], p)
    a_body = body_drag(y, C_EO, C_EN, w_EN, r_L, r_L_dot, p)
    return rates_in_frames(y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, T0, TL, r_L, r_L_dot, f_L_O, p,
                           p.osculating_frame, a_body)


@jit
def rates_in_frames(y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, T0, TL, r_L, r_L_dot, f_L_O, p,
                    osculating_frame, a_body):
    """:func:`global_rates` for frames already evaluated (``frames_t``'s outputs) and the bodies' drag ``a_body``."""
    r_A, a_D, wdA, wdB, C_EA, p_A, pA_dd, r_B, B_L, w_ON, wd_ON, w_EN, a_J_A = body_chain(
        r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, y[S.QUAT_A], y[S.OMEGA_A], y[S.QUAT_B], y[S.OMEGA_B], r_L,
        r_L_dot, T0, TL, p, osculating_frame, a_body,
    )
    B_L = V.add(B_L, V.mv(C_EO, f_L_O))
    a_pert = V.add(a_D, a_J_A) if environment_on_A(p) else a_D
    g = np.empty(S.N_GLOBAL)
    g[0], g[1], g[2], g[3], g[4], g[5] = orbit_rates_t(y[S.ORBIT], C_EO, C_EN, a_pert, l, h, r, p)
    g[6], g[7], g[8], g[9] = quat_rate_t(y[S.QUAT_A], y[S.OMEGA_A])
    g[10], g[11], g[12] = wdA
    g[13], g[14], g[15], g[16] = quat_rate_t(y[S.QUAT_B], y[S.OMEGA_B])
    g[17], g[18], g[19] = wdB
    g[20], g[21] = y[S.ALPHA_DOT], y[S.BETA_DOT]
    g[22], g[23] = libration_accelerations(y[S.LIBRATION_STATE], r_L, B_L)
    return g, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L


@jit
def orbit_rates_t(orbit, C_EO, C_EN, a_pert, l, h, r, p):
    """Rates of the orbit state under the perturbation ``a_pert`` (F_E): Gauss's equations (7)-(12) for the
    classical elements, eq. (1) for (r_N, v_N) with ``p.cartesian_orbit`` (docs/model/orbit-state.md)."""
    if p.cartesian_orbit:
        return cartesian_rates_t(orbit, V.tmv(C_EN, a_pert), p.mu)
    return gauss_equations_t(orbit, V.tmv(C_EO, a_pert), l, h, r)


@jit
def orbit_perturbation_t(orbit, orbit_rates, C_EO, C_EN, l, h, r, p):
    """The perturbation of A's orbit in F_O components from the orbit state's rates (m/s^2): Gauss's
    equations read backwards (:func:`disturbance_from_element_rates`), or ``C_ON (v' + mu r / r^3)`` for
    (r_N, v_N) with ``p.cartesian_orbit``."""
    if p.cartesian_orbit:
        return V.tmv(C_EO, V.mv(C_EN, perturbation_from_rates_t(orbit, orbit_rates, p.mu)))
    return disturbance_from_element_rates(orbit, orbit_rates, l, h, r, p.mu)


@jit
def osculating_correction(C_EO, C_EN, w_ON, wd_ON, w_EO, a_D_O, r, h, p):
    """F_O's rates with the disturbance terms the paper drops (docs/model/paper-notes.md, item 6).

    ``omega_ON += lambda o3`` with ``lambda = r a_D2 / h`` and ``omega_ON' += (a_D1 / r) o2``
    for the disturbance of A's orbit in F_O components ``a_D_O`` (the tether's
    and the zonal gravity's), from the Keplerian ``omega_ON``, ``omega_ON'``.
    The derivative ``lambda' o3`` is added for the zonal part of lambda
    (:func:`zonal_frame_rate`); for the tether's part it is left out
    (docs/model/end-coupling.md, condition 1).

    Returns
    -------
    tuple
        ``(omega_ON, omega_dot_ON, omega_EN)`` (rad/s, rad/s^2, rad/s), F_E tuples.
    """
    o3 = V.col(C_EO, 2)
    lam = r * a_D_O[1] / h
    if p.zonal_degree >= 2:
        wd_ON = V.add(wd_ON, V.scale(zonal_frame_rate(C_EO, C_EN, wd_ON, a_D_O, lam, r, h, p), o3))
    w_ON = V.add(w_ON, V.scale(lam, o3))
    wd_ON = V.add(wd_ON, V.scale(a_D_O[0] / r, V.col(C_EO, 1)))
    return w_ON, wd_ON, V.add(w_ON, w_EO)


@jit
def zonal_frame_turn(orbit, C_EO, C_EN, p):
    """lambda_J = r a_J2 / h: F_O's turn about o3 under the zonal gravity alone (rad/s), from the orbit state.

    The part of the osculating frame's rates that the state fixes without
    the tether's reaction: what the diagnostics add to the Keplerian rates.
    """
    if p.cartesian_orbit:
        l, h, r, _, _, _ = cartesian_frame_t(orbit, p.mu)
    else:
        l, h, r, _, _, _ = kepler_frame_t(orbit, p.mu)
    return r * V.dot(zonal_gravity(V.scale(r, V.col(C_EO, 2)), C_EN, p), V.col(C_EO, 1)) / h


#: Time step of the directional difference of the zonal gravity along A's velocity (s): 8 m at 7.7 km/s,
#: a truncation of (8 m / r)^2 ~ 1e-12 relative and a rounding of ~1e-10 relative
ZONAL_RATE_STEP = 1e-3


@jit
def zonal_frame_rate(C_EO, C_EN, wd_ON_kepler, a_D_O, lam, r, h, p):
    """lambda_J': the rate of the zonal gravity's part ``lambda_J = r a_J2 / h`` of F_O's turn about o3 (rad/s^2).

    ``lambda_J' = [r' a_J2 + r (a_J' . o2) - r lambda (a_J . o1)] / h - lambda_J h' / h``
    with ``o2' = -lambda o1``, ``h' = r a_D1`` and ``r' = -omega_ON2' r^3 / (2 h)``
    (eq. 6: ``omega_ON2' = -2 mu e sin(nu) / r^3``, ``r' = mu e sin(nu) / h``). The
    rate of the field along A's path, ``a_J' = (grad a_J) v_A`` with
    ``v_A = (h / r) o1 + r' o3``, is a central difference of step
    :data:`ZONAL_RATE_STEP` (docs/model/equations.md#zonal-gravity).
    """
    o1, o2, o3 = V.col(C_EO, 0), V.col(C_EO, 1), V.col(C_EO, 2)
    r_dot = -V.dot(wd_ON_kepler, o2) * r * r * r / (2.0 * h)
    r_A = V.scale(r, o3)
    v_A = V.add(V.scale(h / r, o1), V.scale(r_dot, o3))
    a_J = zonal_gravity(r_A, C_EN, p)
    dt = ZONAL_RATE_STEP
    a_J_dot = V.scale(0.5 / dt, V.sub(zonal_gravity(V.add(r_A, V.scale(dt, v_A)), C_EN, p),
                                      zonal_gravity(V.sub(r_A, V.scale(dt, v_A)), C_EN, p)))
    aJ2 = V.dot(a_J, o2)
    return (r_dot * aJ2 + r * V.dot(a_J_dot, o2) - r * lam * V.dot(a_J, o1)) / h - r * aJ2 / h * (r * a_D_O[0]) / h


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
def end_reactions(g, yp, tether, p):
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
    tether : TetherArrays
        Reads ``end_phi``, ``end_dphi`` ((2, 3, P): the ends' test functions by
        component at the quadrature points, -, 1/m), ``end_mass`` ((2, 3, n_q):
        ``int phi psi_j ds``, m) and ``end_gamma`` ((2, 3): ``int phi ds``, m).
    p : ModelParams

    Returns
    -------
    R0, RL, a_D : tuples
        F_E components (N, N, m/s^2).
    """
    end_phi, end_dphi, end_mass, end_gamma = tether.end_phi, tether.end_dphi, tether.end_mass, tether.end_gamma
    mass_span, point_span = tether.end_mass_span, tether.end_point_span
    rho, mA, n_q = p.rho, p.mA, tether.n_q
    P = end_phi.shape[2]
    qdd = S.N_GLOBAL + n_q  # q'' = (q_dot)' in yp
    G = np.empty(6)
    for e in range(2):
        for k in range(3):  # each sum over the span of its non-zeros only: the rest are exact zeros
            acc = 0.0
            for j in range(mass_span[3 * e + k, 0], mass_span[3 * e + k, 1]):
                acc += end_mass[e, k, j] * yp[qdd + j]
            for j in range(point_span[3 * e + k, 0], point_span[3 * e + k, 1]):
                acc -= end_phi[e, k, j] * g[k * P + j] + end_dphi[e, k, j] * g[(3 + k) * P + j]
            G[3 * e + k] = acc
    if p.force_on_orbit:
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
def end_fields(tether, y):
    """``r' - e3`` at s = 0 and s = L, their rates, w(L) and its rate, from the tether part of ``y``.

    The rows are the ends' row windows of :meth:`TetherDiscretisation.kernel_arrays`
    (rows 0-5: the slopes, row 6: the tip); the rates use the same rows on q_dot.
    """
    u0, u0_dot = end_row(tether, 0, y)
    v0, v0_dot = end_row(tether, 1, y)
    w0, w0_dot = end_row(tether, 2, y)
    uL, uL_dot = end_row(tether, 3, y)
    vL, vL_dot = end_row(tether, 4, y)
    wL, wL_dot = end_row(tether, 5, y)
    w_tip, w_tip_dot = end_row(tether, 6, y)
    return ((u0, v0, w0), (uL, vL, wL), (u0_dot, v0_dot, w0_dot), (uL_dot, vL_dot, wL_dot), w_tip,
            w_tip_dot)


@jit
def end_row(tether, i, y):
    """Row i of the ends' windows times q and times q_dot, both read from ``y``."""
    return (window_dot(tether.ends_start, tether.ends_win, i, y, S.N_GLOBAL),
            window_dot(tether.ends_start, tether.ends_win, i, y, S.N_GLOBAL + tether.n_q))


@jit
def basis_fields(tether, y):
    """All rows of the basis times q and times q_dot (both read from ``y``): two (6P,) arrays.

    Row ``k P + p`` is field k (u, v, w, u', v', w') at point p (m, -) and its
    rate (m/s, 1/s), in one pass over the basis' row windows.
    """
    return window_products(tether.b_start, tether.b_win, y, S.N_GLOBAL, tether.n_q)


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
def field_at(R, RR, u_E, C_EF, fld, t):
    """B at the F_E position ``R`` (``RR = |R|^2``) at time t (F_E tuple, T).

    The dipole of eq. (23) about ``u_E`` (F_E) when ``fld.sh_degree`` is 0;
    else the IGRF main field (:func:`edt_dynamics.igrf.main_field_t`) in the
    Earth-fixed axes that ``C_EF`` (ECEF -> F_E) turns into F_E.
    """
    if fld.sh_degree == 0:
        return dipole_field_t(fld.mu_M, u_E, R, RR)
    B = main_field_t(V.tmv(C_EF, R), fld.sh_g, fld.sh_h, fld.sh_g_rate, fld.sh_h_rate, t, fld.sh_radius,
                     fld.sh_degree)
    return V.mv(C_EF, B)


@jit
def pointwise_loads(y, tether, p, fld, t, r_A, p_A, uniform, w_EN, wd_EN, C_EN, u_E, C_EF, k_lorentz, C_EO,
                    f_T_O, has_load):
    """Integrand of the tether rows at the quadrature points, weighted, in the basis layout.

    ``f = g(R_T) - g(r_A) - uniform + k r' x B - (w' x r + w x (w x r) + 2 w x r_dot) [+ f_T]``
    with ``uniform = T(0)/m_A + p_A''`` and ``k = i / rho``; and ``T / rho``.
    g is the point mass plus the zonal terms (:func:`zonal_gravity`) and B
    the field of :func:`field_at` (``u_E``, ``C_EF``: :func:`_lorentz`).
    The point mass and the dipole are evaluated in the main loop; the zonal
    terms and the IGRF field, when on, in a second pass
    (:func:`_environment_loads`): kept out of the main loop, their code would
    make the paper profile's loop twice as slow (measured: 33 against 16 us
    per residual at N_e = 32).

    Parameters
    ----------
    y : (N,) array
        State; the fields come from its tether part through the basis.
    tether : TetherArrays
        Reads the basis CSR ``b_ptr, b_idx, b_val`` ((6P, n_q)), the points
        ``s`` and the quadrature ``weights`` (m).
    p : ModelParams
    C_EO, f_T_O :
        DCM F_O -> F_E and an extra specific load on the tether in F_O, (3, P)
        (the manufactured f_T), used if ``has_load`` (m/s^2).

    Returns
    -------
    (6 P,) array
        ``[W f_1, W f_2, W f_3, -W T_1/rho, -W T_2/rho, -W T_3/rho]``, ready for
        the transpose of the basis.
    """
    s, weights = tether.s, tether.weights
    EA, c, rho, mu, slack = p.EA, p.c, p.rho, p.mu, p.slack
    P = s.size
    out = np.empty(6 * P)
    fields, rates = basis_fields(tether, y)
    W, A = rotating_frame_terms(w_EN, wd_EN)
    rA2 = V.dot(r_A, r_A)
    gA = V.scale(mu / (rA2 * math.sqrt(rA2)), r_A)  # -g(r_A)
    dA = V.add(r_A, p_A)
    dipole = k_lorentz != 0.0 and fld.sh_degree == 0
    for j in range(P):  # quadrature point j
        pos = (fields[j], fields[P + j], fields[2 * P + j], fields[3 * P + j], fields[4 * P + j], fields[5 * P + j])
        vel = (rates[j], rates[P + j], rates[2 * P + j], rates[3 * P + j], rates[4 * P + j], rates[5 * P + j])
        r = (pos[0], pos[1], s[j] + pos[2])
        R = V.add(dA, r)
        RR = V.dot(R, R)
        f = V.sub(V.sub(gA, V.scale(mu / (RR * math.sqrt(RR)), R)), uniform)
        f = V.sub(V.sub(f, V.mv(A, r)), V.scale(2.0, V.mv(W, vel[:3])))
        du, dv, dw = pos[3], pos[4], pos[5]
        if dipole:
            f = V.add(f, V.scale(k_lorentz, V.cross((du, dv, 1.0 + dw), dipole_field_t(fld.mu_M, u_E, R, RR))))
        if has_load:
            f = V.add(f, V.mv(C_EO, (f_T_O[0, j], f_T_O[1, j], f_T_O[2, j])))
        force, norm, _ = axial_force(EA, c, du, dv, dw, vel[3], vel[4], vel[5], slack)
        wp = weights[j]
        k = -wp * force / (norm * rho)  # -W T / rho, T = force r' / |r'|
        out[j], out[P + j], out[2 * P + j] = wp * f[0], wp * f[1], wp * f[2]
        out[3 * P + j], out[4 * P + j], out[5 * P + j] = k * du, k * dv, k * (1.0 + dw)
    if p.zonal_degree >= 2 or (k_lorentz != 0.0 and fld.sh_degree != 0):
        _environment_loads(out, fields, tether, p, fld, t, dA, r_A, C_EN, C_EF, k_lorentz)
    return out


@jit
def _environment_loads(out, fields, tether, p, fld, t, dA, r_A, C_EN, C_EF, k_lorentz):
    """Add the zonal gravity difference ``a_J(R_T) - a_J(r_A)`` and the IGRF Lorentz force to ``out`` (weighted)."""
    s, weights = tether.s, tether.weights
    P = s.size
    zonal, igrf = p.zonal_degree >= 2, k_lorentz != 0.0 and fld.sh_degree != 0
    aJ_A = zonal_gravity(r_A, C_EN, p) if zonal else ZERO3
    for j in range(P):
        R = V.add(dA, (fields[j], fields[P + j], s[j] + fields[2 * P + j]))
        f = V.sub(zonal_gravity(R, C_EN, p), aJ_A) if zonal else ZERO3
        if igrf:
            r1 = (fields[3 * P + j], fields[4 * P + j], 1.0 + fields[5 * P + j])
            f = V.add(f, V.scale(k_lorentz, V.cross(r1, field_at(R, V.dot(R, R), ZERO3, C_EF, fld, t))))
        wp = weights[j]
        out[j] += wp * f[0]
        out[P + j] += wp * f[1]
        out[2 * P + j] += wp * f[2]


# ------------------------------------------------------------------ the plasma and the air (issue 15, items 4-5)
# docs/model/equations.md#bare-tether-oml-current and #atmospheric-drag. Off in the paper profile: then none of
# this runs (the models call plasma_and_air_loads only with current.mode: oml or an atmosphere).

@jit
def environment_on_A(p):
    """Whether G_A feels more than the point mass and the tether: zonal gravity or drag."""
    return p.zonal_degree >= 2 or p.atmosphere != 0


@jit
def orbit_state_t(y, C_EO, C_EN, p):
    """G_A's position and inertial velocity in F_E.

    The Cartesian orbit state holds them (in F_N: turned by ``C_EN``); from the classical
    elements they are ``r o3`` and ``(h / r) o1 + (mu e sin(nu) / h) o3``.
    """
    if p.cartesian_orbit:
        o = S.ORBIT.start
        return (V.mv(C_EN, (y[o], y[o + 1], y[o + 2])), V.mv(C_EN, (y[o + 3], y[o + 4], y[o + 5])))
    mu = p.mu
    a, e, nu = y[S.ORBIT.start], y[S.ORBIT.start + 1], y[S.ORBIT.start + 5]
    l = a * (1.0 - e * e)
    h = math.sqrt(mu * l)
    r = l / (1.0 + e * math.cos(nu))
    o1, o3 = V.col(C_EO, 0), V.col(C_EO, 2)
    return V.scale(r, o3), V.add(V.scale(h / r, o1), V.scale(mu * e * math.sin(nu) / h, o3))


@jit
def air_velocity(R, v, C_EN, p):
    """``v - omega_E x R``: the velocity relative to the co-rotating air and plasma (F_E, m/s)."""
    return V.sub(v, V.cross(V.scale(p.air_rotation, V.col(C_EN, 2)), R))


@jit
def air_log_density(R, C_EN, p):
    """``(ln rho, d ln rho / dh)`` of the atmosphere at the F_E position R (:func:`edt_dynamics.atmosphere.log_density`)."""
    return log_density(R, V.col(C_EN, 2), V.col(C_EN, 0), V.col(C_EN, 1), p.atmosphere, p.atm_rho_ref, p.atm_h_ref,
                       p.atm_H, p.atm_table, p.atm_grid)


@jit
def drag_acceleration(R, v, C_EN, p, k):
    """``-(1/2) rho k |v_rel| v_rel`` at R with inertial velocity v (F_E) for ``k = C_D A / m`` (m/s^2)."""
    vr = air_velocity(R, v, C_EN, p)
    return V.scale(-0.5 * math.exp(air_log_density(R, C_EN, p)[0]) * k * math.sqrt(V.dot(vr, vr)), vr)


@jit
def body_drag(y, C_EO, C_EN, w_EN, r_L, r_L_dot, p):
    """The drag accelerations of G_A and G_B (F_E tuples, m/s^2); zeros without an atmosphere.

    B is taken at ``r_A + r_L e3`` with velocity ``v_A + omega_EN x r_L e3 + r_L' e3``:
    the attachment offsets (about 1 m) and the bodies' rotation are left out
    of B's position and wind (a relative density change of 2e-5, a wind of
    mm/s against 7.7 km/s).
    """
    if p.atmosphere == 0:
        return ZERO3, ZERO3
    r_A, v_A = orbit_state_t(y, C_EO, C_EN, p)
    rL = (0.0, 0.0, r_L)
    v_B = V.add(V.add(v_A, V.cross(w_EN, rL)), (0.0, 0.0, r_L_dot))
    return drag_acceleration(r_A, v_A, C_EN, p, p.drag_A), drag_acceleration(V.add(r_A, rL), v_B, C_EN, p, p.drag_B)


@jit
def tether_density_profile(R0, R1, C_EN, p):
    """``(ln rho(R0), k, |R0|)``: ln rho along the tether as ``ln rho(R0) + k (|R| - |R0|)``.

    Exponential in radius between the tether's first and last quadrature
    points R0, R1, exact at both (the density's horizontal change over the
    tether's few km of horizontal extent is below its vertical change by the
    ratio of the scale lengths); k is the model's vertical gradient where the
    tether is within 1 km of horizontal.
    """
    ln0, k0 = air_log_density(R0, C_EN, p)
    r0, r1 = math.sqrt(V.dot(R0, R0)), math.sqrt(V.dot(R1, R1))
    if p.atmosphere == 1 or abs(r1 - r0) < 1e3:
        return ln0, k0, r0
    return ln0, (air_log_density(R1, C_EN, p)[0] - ln0) / (r1 - r0), r0


@jit
def oml_current(E_mean, n_e, fld, L):
    """``(q, q_OML, L*, I_sc, d)``: the tether's OML state for the mean field ``E_mean`` along +s (V/m).

    d = +1 with the cathode at A (the current flows along +s when E_mean > 0), -1 at B. The regulator's limit is
    the commanded current's magnitude.
    """
    d = fld.oml_cathode
    q, q_oml, Ls, I_sc = OML.solve(L, d * E_mean, n_e, fld.oml_sigma_A, fld.oml_perimeter, fld.oml_bias,
                                   abs(fld.current))
    return q, q_oml, Ls, I_sc, d


@jit
def mean_electron_density(R0, Rm, R1, C_EN, p, fld):
    """The tether's mean n_e (m^-3): Simpson's rule on its first, middle and last quadrature points."""
    n3, sun = V.col(C_EN, 2), V.mv(C_EN, V.vec(p.sun_N))
    total = 0.0
    for X, w in ((R0, 1.0), (Rm, 4.0), (R1, 1.0)):
        total += w * OML.electron_density(X, n3, sun, fld.iono, fld.ne_uniform, fld.ne_day, fld.ne_night,
                                          fld.iono_h, fld.iono_H)
    return total / 6.0


@jit
def plasma_and_air_loads(g, y, tether, p, fld, t, r_A, p_A, C_EO, w_EN, C_EN, C_EF, u_E):
    """Add the OML current's Lorentz force and the drag to the weighted integrand ``g`` of :func:`pointwise_loads`.

    Called by the models after :func:`pointwise_loads`, and only in the residual entries of such models
    (:func:`residual_env_packed`, :func:`equations_env_packed`): its code in the paper profile's compiled
    residual, even unexecuted, made that 5 % slower at N_e = 10 (measured). It evaluates the fields and rates
    at the points again (one pass over the basis) and runs :func:`_plasma_and_air_loads`.
    """
    fields, rates = basis_fields(tether, y)
    _plasma_and_air_loads(g, fields, rates, tether, p, fld, t, V.add(r_A, p_A), r_A, y, C_EO, w_EN, C_EN, C_EF, u_E)


@jit
def _plasma_and_air_loads(out, fields, rates, tether, p, fld, t, dA, r_A, y, C_EO, w_EN, C_EN, C_EF, u_E):
    """Add the OML current's Lorentz force and the drag to the weighted integrand ``out`` (a second pass).

    At each quadrature point: the inertial velocity ``V = v_A + omega_EN x (p_A + r) + r_dot``,
    the wind ``V - omega_E x R``; drag ``-(1/2) rho (C_D d / rho_bar) |r'| |v_n| v_n`` with v_n the wind across
    the tether, minus G_A's drag acceleration (part of r_A'', as a_J(r_A) is); and for the OML current the field
    B, ``r' x B`` and the motional field ``(v_rel x B) . r'``, whose quadrature mean over the tether, with the
    mean electron density, gives the profile i(s) (:mod:`edt_dynamics.oml`): ``+ (i(s) / rho_bar) r' x B``.
    """
    s, weights = tether.s, tether.weights
    P = s.size
    L = p.L
    v_A = orbit_state_t(y, C_EO, C_EN, p)[1]
    p_A = V.sub(dA, r_A)
    w_air = V.scale(p.air_rotation, V.col(C_EN, 2))
    drag, oml = p.atmosphere != 0, fld.oml and fld.mu_M != 0.0
    R0 = V.add(dA, (fields[0], fields[P], s[0] + fields[2 * P]))
    R1 = V.add(dA, (fields[P - 1], fields[2 * P - 1], s[P - 1] + fields[3 * P - 1]))
    a_A, ln0, k_rho, r0 = ZERO3, 0.0, 0.0, 0.0
    if drag:
        a_A = drag_acceleration(r_A, v_A, C_EN, p, p.drag_A)
        ln0, k_rho, r0 = tether_density_profile(R0, R1, C_EN, p)
    work = np.empty(5 * P) if oml else np.empty(0)
    E_sum = 0.0
    for j in range(P):
        r = (fields[j], fields[P + j], s[j] + fields[2 * P + j])
        r1 = (fields[3 * P + j], fields[4 * P + j], 1.0 + fields[5 * P + j])
        R = V.add(dA, r)
        vel = V.add(V.add(v_A, V.cross(w_EN, V.add(p_A, r))), (rates[j], rates[P + j], rates[2 * P + j]))
        vr = V.sub(vel, V.cross(w_air, R))
        wp = weights[j]
        if drag:
            rr = math.sqrt(V.dot(R, R))
            tn = math.sqrt(V.dot(r1, r1))
            vn = V.sub(vr, V.scale(V.dot(vr, r1) / (tn * tn), r1))
            k = -0.5 * math.exp(ln0 + k_rho * (rr - r0)) * p.drag_T * tn * math.sqrt(V.dot(vn, vn))
            f = V.sub(V.scale(k, vn), a_A)
            out[j] += wp * f[0]
            out[P + j] += wp * f[1]
            out[2 * P + j] += wp * f[2]
        if oml:
            B = field_at(R, V.dot(R, R), u_E, C_EF, fld, t)
            c = V.cross(r1, B)
            work[3 * j], work[3 * j + 1], work[3 * j + 2] = c[0], c[1], c[2]
            E_sum += wp * V.dot(V.cross(vr, B), r1)
    if not oml:
        return
    Rm = V.add(dA, (fields[P // 2], fields[P + P // 2], s[P // 2] + fields[2 * P + P // 2]))
    q, q_oml, Ls, I_sc, d = oml_current(E_sum / L, mean_electron_density(R0, Rm, R1, C_EN, p, fld), fld, L)
    if q >= 1.0:
        return
    x, i_n = work[3 * P:4 * P], work[4 * P:5 * P]
    for k in range(P):  # distances from the anodic end, ascending
        x[k] = L - s[P - 1 - k] if d > 0 else s[k]
    OML.profile(x, q, Ls, i_n)
    scale = d * I_sc / p.rho
    for k in range(P):
        j = P - 1 - k if d > 0 else k
        kj = weights[j] * scale * i_n[k]
        out[j] += kj * work[3 * j]
        out[P + j] += kj * work[3 * j + 1]
        out[2 * P + j] += kj * work[3 * j + 2]


@jit
def _lorentz(t, C_EN, p, fld):
    """``(k, u_E, C_EF)``: the Lorentz coefficient i / rho (A m / kg; 0 with the field off), the dipole axis in
    F_E, and the DCM from Earth-fixed axes to F_E (``C_EN rot3(theta_G)^T``; the identity for the dipole path)."""
    k_lorentz = fld.current / p.rho if fld.mu_M != 0.0 and not fld.oml else 0.0  # OML: _plasma_and_air_loads
    u_E = V.mv(C_EN, dipole_axis_N(fld.u_ECEF, fld.rotation_rate, fld.greenwich_angle, t))
    if fld.sh_degree == 0:
        return k_lorentz, u_E, ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))
    G = rot3_t(fld.greenwich_angle + fld.rotation_rate * t)  # F_N -> ECEF
    return k_lorentz, u_E, V.mm(C_EN, (V.col(G, 0), V.col(G, 1), V.col(G, 2)))


@jit
def _model(t, y, yp, use_yp, tether, p, fld, f_T_O, f_L_O, has_load, env):
    """What :func:`equations` and :func:`residual` share (paper coupling): ``(g_dot, weighted integrand, B_L3, T(L))``.

    ``env``: None, or True for the models with the OML current or an atmosphere (:func:`plasma_and_air_loads`);
    with None numba prunes that branch, so the paper profile's compiled residual holds none of its code.
    """
    slope0, slopeL, rate0, rateL, w_L, w_L_dot = end_fields(tether, y)
    T0, TL = end_tensions(slope0, slopeL, rate0, rateL, p.EA, p.c, p.slack)
    g_dot, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, r_A, a_D, C_EA, p_A, B_L = global_rates(
        y, T0, TL, p.L + w_L, w_L_dot, f_L_O, p)
    src = yp if use_yp else g_dot
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, y[S.LIBRATION_STATE], src[S.ALPHA_DOT], src[S.BETA_DOT])
    pA_dd = attachment_acceleration(C_EA, V.vec(src[S.OMEGA_A]), V.vec(y[S.OMEGA_A]), V.vec(p.pA))
    k_lorentz, u_E, C_EF = _lorentz(t, C_EN, p, fld)
    g = pointwise_loads(y, tether, p, fld, t, r_A, p_A, V.add(a_D, pA_dd), w_EN, wd_EN, C_EN, u_E, C_EF, k_lorentz,
                        C_EO, f_T_O, has_load)
    if env is not None:
        plasma_and_air_loads(g, y, tether, p, fld, t, r_A, p_A, C_EO, w_EN, C_EN, C_EF, u_E)
    return g_dot, g, B_L[2], TL


@jit
def residual_frames_t(y, yp, p):
    """The frames and F_O's rates of the residual form, from ``(y, y')``: ``frames_t``'s outputs and ``a_D_O``.

    ``a_D_O`` is the perturbation of A's orbit in F_O, read from the orbit state's rates in ``y'``
    (:func:`orbit_perturbation_t`; R0 / m_A plus the zonal gravity at the solution); with the
    osculating frame F_O's rates take its terms (:func:`osculating_correction`).
    """
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN = orbit_frames_t(y[S.ORBIT], y[S.LIBRATION_STATE], p)
    a_D_O = orbit_perturbation_t(y[S.ORBIT], yp[S.ORBIT], C_EO, C_EN, l, h, r, p)  # = R0 / m_A at the solution
    if p.osculating_frame:
        w_ON, wd_ON, w_EN = osculating_correction(C_EO, C_EN, w_ON, wd_ON, w_EO, a_D_O, r, h, p)
    return l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, a_D_O


@jit
def residual_frames(y, yp, p):
    """:func:`residual_frames_t` as arrays: ``(C_EO, C_EN, omega_ON, omega_dot_ON, a_D_O)`` (F_E; a_D_O in F_O)."""
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, a_D_O = residual_frames_t(y, yp, p)
    return V.matrix(C_EO), V.matrix(C_EN), V.array(w_ON), V.array(wd_ON), V.array(a_D_O)


@jit
def _model_consistent(t, y, yp, tether, p, fld, f_T_O, f_L_O, has_load, env):
    """The residual form's model with the consistent end coupling (docs/model/end-coupling.md).

    The end forces are the reactions of :func:`end_reactions`, which contain
    the tether accelerations, so everything is evaluated from ``(y, y')``:
    alpha'', beta'', omega_A' and q'' come from ``y'``, and so does the a_D
    of the osculating frame terms (:func:`osculating_correction`).
    The integrand is built without the uniform term T(0)/m_A, which
    :func:`residual` adds to the tether rows once the reaction is known.

    The tether rows' uniform term ``-a_D int N_i ds`` takes a_D from the
    element rates in ``y'`` (:func:`disturbance_from_element_rates`), which
    equal Gauss's with ``a_D = R0 / m_A`` at the solution (plus the zonal
    gravity at G_A, which is subtracted: it is paired with the tether's own
    zonal gravity in the integrand, docs/model/equations.md#zonal-gravity): so the tether rows
    depend on the global states only, not on the coordinates of the first
    element that R0 depends on, and the Newton matrix keeps a border of the
    24 globals.

    Returns
    -------
    tuple
        ``(g_dot, weighted integrand, B_L3, RL, a_D for the tether rows)``.
    """
    w_L, w_L_dot = end_row(tether, 6, y)
    l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, a_D_O = residual_frames_t(y, yp, p)
    wd_EN = omega_dot_EN_t(wd_ON, w_ON, w_EO, y[S.LIBRATION_STATE], yp[S.ALPHA_DOT], yp[S.BETA_DOT])
    pA_body = V.vec(p.pA)
    C_EA = V.mm(C_EN, quat_to_dcm_t(y[S.QUAT_A]))
    p_A = V.mv(C_EA, pA_body)
    pA_dd = attachment_acceleration(C_EA, V.vec(yp[S.OMEGA_A]), V.vec(y[S.OMEGA_A]), pA_body)
    r_A = V.scale(r, V.col(C_EO, 2))
    k_lorentz, u_E, C_EF = _lorentz(t, C_EN, p, fld)
    g = pointwise_loads(y, tether, p, fld, t, r_A, p_A, pA_dd, w_EN, wd_EN, C_EN, u_E, C_EF, k_lorentz, C_EO,
                        f_T_O, has_load)
    if env is not None:  # the OML current and drag (see _model)
        plasma_and_air_loads(g, y, tether, p, fld, t, r_A, p_A, C_EO, w_EN, C_EN, C_EF, u_E)
    R0, RL, a_D = end_reactions(g, yp, tether, p)
    a_body = body_drag(y, C_EO, C_EN, w_EN, p.L + w_L, w_L_dot, p)
    g_dot, _, _, _, _, _, _, _, _, _, _, B_L = rates_in_frames(
        y, l, h, r, C_EO, C_EN, w_ON, wd_ON, w_EO, w_EN, R0, RL, p.L + w_L, w_L_dot, f_L_O, p, False, a_body)
    if not p.force_on_orbit:
        return g_dot, g, B_L[2], RL, ZERO3
    a_D_E = V.mv(C_EO, a_D_O)
    if p.zonal_degree >= 2:  # the element rates hold the whole disturbance: the tether's part is the rest
        a_D_E = V.sub(a_D_E, zonal_gravity(r_A, C_EN, p))
    if p.atmosphere != 0:
        a_D_E = V.sub(a_D_E, a_body[0])
    return g_dot, g, B_L[2], RL, a_D_E


@jit
def equations(t, y, yp, use_yp, tether, p, fld, f_T_O, f_L_O, has_load, env):
    """The whole model at one instant: derivatives of the globals and the tether rows' load.

    Parameters
    ----------
    t : float
        Time (s).
    y, yp : (N,) arrays
        State and, if ``use_yp``, its derivative: the tether rows then take
        alpha'', beta'' and omega_A' from ``yp`` (residual form); otherwise
        from the chain (explicit form).
    tether, p, fld : TetherArrays, ModelParams, FieldParams
        The model's records (:mod:`edt_dynamics.records`); the consistent end
        coupling's arrays of ``tether`` are used by :func:`residual` only.
    f_T_O, f_L_O : (3, P) and (3,) arrays
        Extra specific loads, used if ``has_load``: on the tether at the
        quadrature points and on body B, in F_O (m/s^2). The hook through
        which the manufactured solutions (:mod:`edt_dynamics.mms`) force the model.

    Returns
    -------
    g_dot : (24,) array
    load : (n_q,) array
        Right-hand side of the tether rows, the tip row holding B_L3 (eq. 38).
    """
    g_dot, g, B_L3, T_L = _model(t, y, yp, use_yp, tether, p, fld, f_T_O, f_L_O, has_load, env)
    return g_dot, tether_load(tether, g, B_L3, T_L, p.rho)  # the paper's chain (see EDTModel.rhs)


@jit
def tether_load(tether, g, B_L3, T_L, rho):
    """Right-hand side of the tether rows: the weak form's test rows (basis^T) applied to the weighted
    integrand ``g`` of :func:`pointwise_loads`, the tip row holding B_L3 (eq. 38).

    Where a test function does not vanish at s = L (the AMM's longitudinal
    modes) the integration by parts of the tension term leaves the boundary
    term ``N_i(L) T(L) / rho``: ``end_test`` holds those values (zero for the
    FEM). The tip row is scaled by ``tip_scale`` like its row of the mass matrix.
    """
    end_test = tether.end_test
    load = window_transpose_product(tether.t_start, tether.t_win, g, tether.n_q)
    for i in range(tether.n_q):
        boundary = end_test[i, 0] * T_L[0] + end_test[i, 1] * T_L[1] + end_test[i, 2] * T_L[2]
        load[i] = load[i] + boundary / rho
    load[tether.tip_row] = tether.tip_scale * B_L3
    return load


@jit
def residual(t, y, yp, res, tether, p, fld, f_T_O, f_L_O, has_load, env):
    """Residual form ``0 = R(t, y, y')`` written into ``res`` (arguments as :func:`equations`).

    ``tether.consistent`` selects the end coupling: the paper's pointwise
    tensions (:func:`_model`) or the consistent reactions
    (:func:`_model_consistent`), whose uniform term ``-a_D int N_i ds``
    (``tether.gamma``) is added to the tether rows here.
    """
    n_q, tip_row = tether.n_q, tether.tip_row
    if tether.consistent:
        g_dot, g, B_L3, T_L, a_D = _model_consistent(t, y, yp, tether, p, fld, f_T_O, f_L_O, has_load, env)
        load = tether_load(tether, g, B_L3, T_L, p.rho)
        gamma = tether.gamma
        for i in range(n_q):
            if i != tip_row:
                load[i] -= gamma[i, 0] * a_D[0] + gamma[i, 1] * a_D[1] + gamma[i, 2] * a_D[2]
    else:
        g_dot, g, B_L3, T_L = _model(t, y, yp, True, tether, p, fld, f_T_O, f_L_O, has_load, env)
        load = tether_load(tether, g, B_L3, T_L, p.rho)
    q, q_dot = S.N_GLOBAL, S.N_GLOBAL + n_q
    for i in range(S.N_GLOBAL):
        res[i] = yp[i] - g_dot[i]
    for i in range(n_q):
        res[q + i] = yp[q + i] - y[q_dot + i]
        res[q_dot + i] = window_dot(tether.m_start, tether.m_win, i, yp, q_dot) - load[i]


# ------------------------------------------------------------------ packed model
# One call of a compiled function costs numba ~70 ns per array argument and ~1 us per tuple of
# arrays to type its arguments: more than the whole residual of a small model. The packed form
# (edt_dynamics.records) holds every constant of a model in one float64 and one int32 array,
# which these entry points unpack into the named records (free at run time).

@jit
def _no_load(tether):
    return np.zeros((3, tether.s.size)), np.zeros(3)


@jit
def residual_packed(t, y, yp, res, fb, ib):
    """:func:`residual` of a packed model (:func:`edt_dynamics.records.pack`), no extra load."""
    p, fld, tether = R.unpack(fb, ib)
    f_T_O, f_L_O = _no_load(tether)
    residual(t, y, yp, res, tether, p, fld, f_T_O, f_L_O, False, None)


@jit
def residual_loaded(t, y, yp, res, fb, ib, f_T_O, f_L_O):
    """:func:`residual` of a packed model with extra specific loads ``f_T_O`` (3, P) and ``f_L_O`` (3,) in F_O (m/s^2)."""
    p, fld, tether = R.unpack(fb, ib)
    residual(t, y, yp, res, tether, p, fld, f_T_O, f_L_O, True, None)


@jit
def equations_packed(t, y, fb, ib):
    """:func:`equations` of a packed model in the explicit form (``use_yp`` False), no extra load."""
    p, fld, tether = R.unpack(fb, ib)
    f_T_O, f_L_O = _no_load(tether)
    return equations(t, y, y, False, tether, p, fld, f_T_O, f_L_O, False, None)


@jit
def equations_loaded(t, y, fb, ib, f_T_O, f_L_O):
    """:func:`equations_packed` with extra specific loads, as :func:`residual_loaded`."""
    p, fld, tether = R.unpack(fb, ib)
    return equations(t, y, y, False, tether, p, fld, f_T_O, f_L_O, True, None)


@jit
def residual_env_packed(t, y, yp, res, fb, ib):
    """:func:`residual_packed` for a model with the OML current or an atmosphere (:func:`plasma_and_air_loads`)."""
    p, fld, tether = R.unpack(fb, ib)
    f_T_O, f_L_O = _no_load(tether)
    residual(t, y, yp, res, tether, p, fld, f_T_O, f_L_O, False, True)


@jit
def equations_env_packed(t, y, fb, ib):
    """:func:`equations_packed` for a model with the OML current or an atmosphere."""
    p, fld, tether = R.unpack(fb, ib)
    f_T_O, f_L_O = _no_load(tether)
    return equations(t, y, y, False, tether, p, fld, f_T_O, f_L_O, False, True)
