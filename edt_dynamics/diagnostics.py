"""Derived quantities of a state: positions, tension along the tether, total energy, run summary.

Nothing here feeds back into the dynamics; these are for outputs, logs and
verification (the energy of a conservative run, eqs. (1)-(4), (17), (20)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import kernels as K
from . import state as S
from ._jit import jit
from .frames import cross, quat_to_dcm, skew
from .gravity import zonal_acceleration_N, zonal_potential_N
from .tether.discretisation import csr_matvec2
from .tether.tension import tension


@dataclass
class Snapshot:
    """Kinematics of the whole system at one instant.

    Attributes
    ----------
    C_EN : (3, 3) array
        F_N to F_E.
    C_NA, C_NB : (3, 3) arrays
        Body A and body B axes to F_N.
    P_A_N : (3,) array
        Tether attachment point P_A in F_N (m).
    r_A_N, v_A_N : (3,) arrays
        Inertial position and velocity of G_A (m, m/s), F_N components.
    r_B_N, v_B_N : (3,) arrays
        Same for G_B.
    s : (n,) array
        Arc-length points along the tether (m).
    R_T_N, V_T_N : (3, n) arrays
        Inertial positions and velocities of those tether points (F_N).
    r_E : (3, n) array
        Tether points relative to P_A in F_E (m), eq. (24).
    displacement : (3, n) array
        u, v, w at the points (m).
    tension : (n,) array
        Tension magnitude (signed: negative in compression) (N).
    strain : (n,) array
        Strain eps, eq. (21).
    """

    C_EN: np.ndarray
    C_NA: np.ndarray
    C_NB: np.ndarray
    P_A_N: np.ndarray
    r_A_N: np.ndarray
    v_A_N: np.ndarray
    r_B_N: np.ndarray
    v_B_N: np.ndarray
    s: np.ndarray
    R_T_N: np.ndarray
    V_T_N: np.ndarray
    r_E: np.ndarray
    displacement: np.ndarray
    tension: np.ndarray
    strain: np.ndarray


def zonal_frames(model, y: np.ndarray, yp: np.ndarray | None = None):
    """:func:`~edt_dynamics.model.make_frames` of ``y``, with the osculating frame's turn about o3.

    With the osculating frame the model's F_O turns about o3 at
    ``lambda = r a_D2 / h``. Given ``yp`` (y' at ``y``), lambda is the model's,
    from the element rates (:func:`edt_dynamics.kernels.disturbance_from_element_rates`).
    Without, only its zonal part, which the state fixes
    (:func:`edt_dynamics.kernels.zonal_frame_turn`, about 1e-6 rad/s at 400 km),
    is added; the tether's part (below 1e-8 rad/s) is then left out, as it
    always was without zonal gravity.
    """
    fr = model.frames(y)
    if not model.params.osculating_frame:
        return fr
    orbit = np.asarray(y[S.ORBIT], dtype=float)
    if yp is not None:
        a_D = K.orbit_perturbation_t(orbit, np.asarray(yp[S.ORBIT], dtype=float), fr.C_EO, fr.C_EN, fr.l, fr.h,
                                     fr.r, model.params)
        lam = fr.r * a_D[1] / fr.h
    elif model.zonal_degree:
        lam = K.zonal_frame_turn(orbit, fr.C_EO, fr.C_EN, model.params)
    else:
        return fr
    turn = lam * fr.C_EO[:, 2]
    fr.omega_ON, fr.omega_EN = fr.omega_ON + turn, fr.omega_EN + turn
    return fr


def snapshot(model, y: np.ndarray, s: np.ndarray | None = None, yp: np.ndarray | None = None) -> Snapshot:
    """Positions, velocities, tension and strain for state ``y`` at points ``s`` (default: nodes).

    The frame rates are those of :func:`zonal_frames` (``yp``: y' at ``y``, for the model's own osculating
    frame rates).
    """
    cfg = model.config
    tether, lay = model.tether, model.layout
    if s is None:
        s = np.linspace(0.0, model.L, cfg.discretization.num_elements + 1)
    fr = zonal_frames(model, y, yp)
    C_NE = fr.C_EN.T
    r_A_N, v_A_N = model.orbit_position_velocity(y)
    C_NA, C_NB = quat_to_dcm(y[S.QUAT_A]), quat_to_dcm(y[S.QUAT_B])
    pA, pB = np.array(cfg.body_a.attachment), np.array(cfg.body_b.attachment)
    wA, wB = y[S.OMEGA_A], y[S.OMEGA_B]
    P_A_N = r_A_N + C_NA @ pA
    V_PA_N = v_A_N + C_NA @ cross(wA, pA)

    pos = tether.evaluate(s, y[lay.q])
    vel = tether.evaluate(s, y[lay.q_dot])
    r_E = pos[0:3].copy()
    r_E[2] += s
    rdot_E = vel[0:3] + skew(fr.omega_EN) @ r_E  # inertial derivative, in F_E
    T_signed, strain = _signed_tension(model.EA, model.c, cfg.tether.slack, pos, vel)

    r_L = model.L + float(tether.tip @ y[lay.q])
    r_L_dot = float(tether.tip @ y[lay.q_dot])
    PB_E = np.array([0.0, 0.0, r_L])
    VB_rel_E = np.array([0.0, 0.0, r_L_dot]) + cross(fr.omega_EN, PB_E)
    r_B_N = P_A_N + C_NE @ PB_E - C_NB @ pB
    v_B_N = V_PA_N + C_NE @ VB_rel_E - C_NB @ cross(wB, pB)
    return Snapshot(
        C_EN=fr.C_EN, C_NA=C_NA, C_NB=C_NB, P_A_N=P_A_N, r_A_N=r_A_N, v_A_N=v_A_N, r_B_N=r_B_N, v_B_N=v_B_N, s=s,
        R_T_N=P_A_N[:, None] + C_NE @ r_E, V_T_N=V_PA_N[:, None] + C_NE @ rdot_E,
        r_E=r_E, displacement=pos[0:3], tension=T_signed, strain=strain,
    )


def tension_of_states(model, s: np.ndarray, q: np.ndarray, q_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Displacements and tension at points ``s`` for many states at once (what :class:`Sampler` gives, per state).

    Parameters
    ----------
    model : EDTModel
    s : (n,) array
        Arclength points (m).
    q, q_dot : (n_q,) or (n_q, k) arrays
        Tether coordinates of one or ``k`` states and their rates.

    Returns
    -------
    displacement : (3, n) or (3, n, k) array
        u, v, w in F_E components (m).
    tension : (n,) or (n, k) array
        Kelvin-Voigt tension magnitude (N), negative in compression (zero there with ``tether.slack``).
    """
    pos, vel = model.tether.evaluate(s, q), model.tether.evaluate(s, q_dot)
    T, _ = _signed_tension(model.EA, model.c, model.config.tether.slack, np.ascontiguousarray(pos.reshape(6, -1)),
                           np.ascontiguousarray(vel.reshape(6, -1)))
    return pos[0:3], T.reshape(pos.shape[1:])


@jit
def _signed_tension(EA: float, c: float, slack: bool, pos: np.ndarray, vel: np.ndarray):
    """Tension magnitude (negative in compression) and strain from the fields and their rates (rows 3-5: slopes)."""
    T1, T2, T3, strain = tension(EA, c, pos[3], pos[4], pos[5], vel[3], vel[4], vel[5], slack)
    along = T1 * pos[3] + T2 * pos[4] + T3 * (1.0 + pos[5])  # T . r': negative in compression
    return np.copysign(np.sqrt(T1**2 + T2**2 + T3**2), along), strain


@jit
def _unit_quaternion(q):
    """``q / |q|`` with the sign that makes the scalar part >= 0 (q and -q are the same attitude)."""
    q = q / np.sqrt(q[0] ** 2 + q[1] ** 2 + q[2] ** 2 + q[3] ** 2)
    return q if q[0] >= 0 else -q


@jit
def _rotate(C, v):
    """``C @ v`` for 3 x 3 ``C`` (small enough that a loop beats a BLAS call)."""
    out = np.empty(3)
    for i in range(3):
        out[i] = C[i, 0] * v[0] + C[i, 1] * v[1] + C[i, 2] * v[2]
    return out


@jit
def _sample(y, C_EO, C_EN, r, i_qA, i_qB, i_q, n_q, indptr, indices, data, tip, s, pA, pB, L, EA, c, slack):
    """:class:`Sample` fields for state ``y`` and its frames, in one compiled call (see :meth:`Sampler.__call__`)."""
    C_NE = C_EN.T
    # G_A is at r along o3, whose F_N components are row 2 of C_ON = C_EO^T C_EN (cheaper than the orbit's state)
    r_A = r * _rotate(C_NE, C_EO[:, 2])
    quat_A, quat_B = _unit_quaternion(y[i_qA:i_qA + 4]), _unit_quaternion(y[i_qB:i_qB + 4])
    q, q_dot = y[i_q:i_q + n_q], y[i_q + n_q:i_q + 2 * n_q]
    r_L = L + np.sum(tip * q)
    P_A = r_A + _rotate(quat_to_dcm(quat_A), pA)
    r_B = P_A + C_NE[:, 2] * r_L - _rotate(quat_to_dcm(quat_B), pB)
    n = s.size
    pos, vel = csr_matvec2(indptr, indices, data, q, q_dot)
    pos, vel = pos.reshape(6, n), vel.reshape(6, n)
    tension_, strain = _signed_tension(EA, c, slack, pos, vel)
    rel = np.empty((3, n))
    for j in range(n):  # C_NE @ r_E, r_E = (u, v, s + w)
        x, y_, z = pos[0, j], pos[1, j], s[j] + pos[2, j]
        for i in range(3):
            rel[i, j] = C_NE[i, 0] * x + C_NE[i, 1] * y_ + C_NE[i, 2] * z
    return r_A, quat_A, r_B, quat_B, rel, pos[0:3], tension_, strain


@dataclass
class Sample:
    """What an output needs of a state (see :class:`Sampler`); positions in F_N components (m).

    Attributes
    ----------
    r_A_N, r_B_N : (3,) arrays
        Positions of G_A and G_B.
    quat_A, quat_B : (4,) arrays
        Unit scalar-first quaternions body -> F_N, scalar part >= 0 (the state's, normalised).
    points_rel_N : (3, n) array
        Tether points relative to P_A (``Snapshot.R_T_N - Snapshot.P_A_N``).
    displacement, tension, strain
        As in :class:`Snapshot`.
    """

    r_A_N: np.ndarray
    quat_A: np.ndarray
    r_B_N: np.ndarray
    quat_B: np.ndarray
    points_rel_N: np.ndarray
    displacement: np.ndarray
    tension: np.ndarray
    strain: np.ndarray


class Sampler:
    """:func:`snapshot`'s positions, tension and strain at fixed points ``s``, cheap enough for every output step.

    An output stream samples the same points at every step, so the evaluation
    matrix is built once, everything after the frames is one compiled call,
    and no velocity is computed: about a quarter of the cost of
    :func:`snapshot` (14 µs against 52 µs at N_e = 32).
    """

    def __init__(self, model, s: np.ndarray):
        self.model = model
        self.s = np.array(s, dtype=float)
        matrix = sp.csr_matrix(model.tether.evaluator(self.s))
        matrix.sort_indices()
        cfg, lay = model.config, model.layout
        self._constants = (
            S.QUAT_A.start, S.QUAT_B.start, lay.q.start, lay.n_q, matrix.indptr, matrix.indices,
            matrix.data.astype(float), np.ascontiguousarray(model.tether.tip, dtype=float), self.s,
            np.array(cfg.body_a.attachment, dtype=float), np.array(cfg.body_b.attachment, dtype=float),
            model.L, model.EA, model.c, cfg.tether.slack,
        )

    def __call__(self, y: np.ndarray) -> Sample:
        fr = self.model.frames(y)
        return Sample(*_sample(y, fr.C_EO, fr.C_EN, fr.r, *self._constants))


def total_energy(model, y: np.ndarray, snap: Snapshot | None = None) -> dict:
    """Total mechanical energy and its parts (J).

    Kinetic (translation of A and B, rotation of A and B, tether), elastic
    ``EA/2 int eps^2 ds`` (``max(eps, 0)`` for a slack tether) and gravitational: point masses plus MacCullagh's
    term ``-(mu / 2 r^3)(tr I - 3 r.I.r / r^2)`` for each body, whose torque
    is the first-order gravity-gradient torque of eqs. (3)-(4). With zonal
    gravity (``environment.gravity``) the part ``gravity_zonal`` adds the
    zonal potential Phi_J (:func:`edt_dynamics.gravity.zonal_potential`) at
    G_A, G_B and the tether points; an axisymmetric field is steady in F_N,
    so the total stays a constant of the conservative motion. The tether
    integrals use the model's quadrature points (exact for the FEM fields
    with Gauss-5). ``snap`` may pass :func:`snapshot` of ``y`` at those points.
    """
    cfg = model.config
    mu = model.mu
    snap = snapshot(model, y, model.tether.s) if snap is None else snap
    W = model.tether.weights
    mA, mB = cfg.body_a.mass, cfg.body_b.mass
    IA, IB = np.array(cfg.body_a.inertia), np.array(cfg.body_b.inertia)
    wA, wB = y[S.OMEGA_A], y[S.OMEGA_B]

    def maccullagh(I, C_NX, r_N):
        r = float(np.linalg.norm(r_N))
        r_body = C_NX.T @ r_N / r
        return -mu / (2.0 * r**3) * (I.sum() - 3.0 * float(r_body @ (I * r_body)))

    rT = np.linalg.norm(snap.R_T_N, axis=0)
    parts = {
        "kinetic_A": 0.5 * mA * float(snap.v_A_N @ snap.v_A_N),
        "kinetic_B": 0.5 * mB * float(snap.v_B_N @ snap.v_B_N),
        "rotation_A": 0.5 * float(wA @ (IA * wA)),
        "rotation_B": 0.5 * float(wB @ (IB * wB)),
        "kinetic_tether": 0.5 * model.rho * float(np.sum(W * np.sum(snap.V_T_N**2, axis=0))),
        # a slack tether stores no energy in compression (its potential is EA/2 max(eps, 0)^2)
        "elastic": 0.5 * model.EA * float(np.sum(W * (np.maximum(snap.strain, 0.0) if cfg.tether.slack
                                                      else snap.strain) ** 2)),
        "gravity_A": -mu * mA / float(np.linalg.norm(snap.r_A_N))
        + maccullagh(IA, quat_to_dcm(y[S.QUAT_A]), snap.r_A_N),
        "gravity_B": -mu * mB / float(np.linalg.norm(snap.r_B_N))
        + maccullagh(IB, quat_to_dcm(y[S.QUAT_B]), snap.r_B_N),
        "gravity_tether": -mu * model.rho * float(np.sum(W / rT)),
    }
    if model.zonal_degree:
        p = model.params

        def phi(R):
            return zonal_potential_N(np.reshape(R, (3, -1)), mu, p.zonal_radius, p.zonal_J, p.zonal_degree)

        parts["gravity_zonal"] = (mA * float(phi(snap.r_A_N)[0]) + mB * float(phi(snap.r_B_N)[0])
                                  + model.rho * float(np.sum(W * phi(snap.R_T_N))))
    parts["total"] = math.fsum(parts.values())
    return parts


def angular_momentum(model, y: np.ndarray, snap: Snapshot | None = None) -> np.ndarray:
    """Total angular momentum about Earth's centre O (kg m^2/s, F_N components).

    ``H = m_A r_A x v_A + m_B r_B x v_B + int rho R_T x V_T ds + C_NA I_A w_A + C_NB I_B w_B`` with the
    tether at the model's quadrature points (exact for the FEM fields with Gauss-5). Its rate is the
    torque about O of the external forces: zero for point-mass gravity, zero about n3 for a zonal field,
    plus the gravity-gradient torques of eqs. (3)-(4), whose reaction on the orbits the model leaves out
    (docs/model/end-coupling.md, condition 2), and the Lorentz torque.
    """
    cfg = model.config
    snap = snapshot(model, y, model.tether.s) if snap is None else snap
    W = model.tether.weights
    IA, IB = np.array(cfg.body_a.inertia), np.array(cfg.body_b.inertia)
    spin = snap.C_NA @ (IA * y[S.OMEGA_A]) + snap.C_NB @ (IB * y[S.OMEGA_B])
    orbital = (cfg.body_a.mass * cross(snap.r_A_N, snap.v_A_N) + cfg.body_b.mass * cross(snap.r_B_N, snap.v_B_N)
               + model.rho * np.cross(snap.R_T_N, snap.V_T_N, axis=0) @ W)
    return orbital + spin


def energy_rate(model, t: float, y: np.ndarray, h: float = 1e-3) -> float:
    """dE/dt (W) of :func:`total_energy` along the model's own flow at ``(t, y)``.

    A central difference of E along ``y' = F(t, y)`` (``E(y ± h y')``), so it is
    the rate of the semi-discrete system, not of a sampled trajectory. E is of order
    1e10 J, so rounding limits this to about 1e-3 W.
    """
    yp = model.rhs(t, y)
    return (total_energy(model, y + h * yp)["total"] - total_energy(model, y - h * yp)["total"]) / (2.0 * h)


def momentum_defect(model, t: float, y: np.ndarray, h: float = 1e-3) -> dict:
    """How far the discrete system is from conserving linear momentum, and the work that does.

    ``defect = dP/dt - F_gravity`` (N, F_N components), with P = m_A v_A +
    int rho v_T ds + m_B v_B (inertial velocities, the tether at the model's
    quadrature points) and F_gravity the point-mass gravity on all three. For the
    continuum it is zero: the end forces T(0, t) on A and -T(L, t) on B
    balance the tether's own momentum equation. With the paper's coupling
    (``model.end_coupling: paper``) the discrete model applies the *pointwise*
    end tensions, not the Galerkin-consistent reactions of the constrained end
    coordinates, so a defect of the size of the discretisation error remains;
    everything moves at about the orbital speed, so the defect does work
    ``defect . v_A`` on the system: with i = 0 and c = 0 this is the whole of
    dE/dt (:func:`energy_rate`). The default consistent coupling applies the
    reactions, and the defect is at rounding (docs/model/end-coupling.md,
    docs/verification.md#energy-and-momentum).

    Returns
    -------
    dict
        ``defect`` (3,) (N), ``power`` = defect . v_A (W) and ``v_A`` (3,) (m/s).
    """
    yp = model.rhs(t, y)
    s, W = model.tether.s, model.tether.weights
    cfg, mu, rho = model.config, model.mu, model.rho
    mA, mB = cfg.body_a.mass, cfg.body_b.mass
    ahead, behind, now = (snapshot(model, y + k * h * yp, s) for k in (1.0, -1.0, 0.0))

    def rate(field):  # d/dt along the flow
        return (getattr(ahead, field) - getattr(behind, field)) / (2.0 * h)

    p = model.params

    def gravity(r):
        r = np.reshape(r, (3, -1))
        g = -mu * r / np.linalg.norm(r, axis=0) ** 3
        if model.zonal_degree:
            g = g + zonal_acceleration_N(r, mu, p.zonal_radius, p.zonal_J, p.zonal_degree)
        return g

    P_dot = mA * rate("v_A_N") + mB * rate("v_B_N") + rho * rate("V_T_N") @ W
    F_g = mA * gravity(now.r_A_N)[:, 0] + mB * gravity(now.r_B_N)[:, 0] + rho * gravity(now.R_T_N) @ W
    defect = P_dot - F_g
    return {"defect": defect, "power": float(defect @ now.v_A_N), "v_A": now.v_A_N}
