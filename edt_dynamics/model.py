"""The EDT equations of motion (paper Sec. II) in explicit and residual form.

Evaluation follows the explicit chain of NOTES.md item 9: the end tensions
T(0, t), T(L, t) depend only on tether positions and velocities; they give
r_A'' (eq. 1), omega_A', omega_B' (eqs. 3-4), hence p_A'', p_B'', B_L (eq. 16),
alpha'', beta'' (eqs. 14-15) and w''(L) (eq. 38), hence omega_{E/N}'; the
tether rows are then the weak form (46) written with the rotating-frame
acceleration of eq. (25) assembled pointwise (NOTES.md item 5):

    M q'' = int f . N_i ds - (1/rho) int T . N_i' ds,
    f = g(R_T) - g(r_A) - T(0)/m_A - p_A'' + (i/rho) r' x B
        - (omega_EN' x r + omega_EN x (omega_EN x r) + 2 omega_EN x r_dot) [+ f_T].

All tether vectors are in F_E components. Two forms are offered:

- :meth:`EDTModel.rhs` ``y' = F(t, y)`` (the mass matrix solved inside);
- :meth:`EDTModel.residual` ``0 = R(t, y, y')`` for IDA, which keeps the
  mass matrix on the left and takes alpha'', beta'' and omega_A' from ``y'``,
  so that every tether row couples only to its neighbours and a few global
  states: the Jacobian is sparse (:meth:`EDTModel.jacobian_sparsity`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from . import state as S
from .frames import C_EO_from_libration, cross, omega_EO_in_E, quat_rate, quat_to_dcm, skew
from .magnetic import Dipole, dipole_field
from .orbit import OrbitKinematics, gauss_rates, orbit_kinematics
from .parameters import SimulationConfig
from .tether import fem
from .tether.discretisation import TetherDiscretisation
from .tether.tension import tension

E3 = np.array([0.0, 0.0, 1.0])

#: Tether discretisations by name (``discretization.method``).
DISCRETISATIONS = {
    "fem": lambda cfg: fem.build_fem(
        cfg.tether.length, cfg.discretization.num_elements,
        cfg.discretization.quadrature, cfg.discretization.points,
    ),
}


@dataclass
class Frames:
    """Orbit and tether frame kinematics at one instant (F_E components).

    Attributes
    ----------
    kin : OrbitKinematics
    C_EO, C_EN : (3, 3) arrays
    omega_ON, omega_dot_ON, omega_EO, omega_EN : (3,) arrays
        omega_{O/N}, its derivative (eqs. 5-6), omega_{E/O} (eq. 13) and
        omega_{E/N} = omega_{O/N} + omega_{E/O} (rad/s, rad/s^2).
    libration : (4,) array
        alpha, beta, alpha', beta' (rad, rad/s).
    """

    kin: OrbitKinematics
    C_EO: np.ndarray
    C_EN: np.ndarray
    omega_ON: np.ndarray
    omega_dot_ON: np.ndarray
    omega_EO: np.ndarray
    omega_EN: np.ndarray
    libration: np.ndarray

    def omega_dot_EN(self, alpha_ddot: float, beta_ddot: float) -> np.ndarray:
        """omega_{E/N}' in F_E: omega_ON' + (d/dt)_E omega_EO + omega_ON x omega_EO (rad/s^2)."""
        _, beta, ad, bd = self.libration
        cb, sb = math.cos(beta), math.sin(beta)
        d_EO = np.array([-beta_ddot, alpha_ddot * cb - ad * bd * sb, alpha_ddot * sb + ad * bd * cb])
        return self.omega_dot_ON + d_EO + cross(self.omega_ON, self.omega_EO)


def make_frames(elements: np.ndarray, libration: np.ndarray, mu: float) -> Frames:
    """Orbit kinematics and the tether frame F_E for given elements and libration."""
    kin = orbit_kinematics(elements, mu)
    alpha, beta, ad, bd = libration
    C_EO = C_EO_from_libration(alpha, beta)
    w_ON = C_EO @ kin.omega_ON_O
    w_EO = omega_EO_in_E(beta, ad, bd)
    return Frames(
        kin=kin, C_EO=C_EO, C_EN=C_EO @ kin.C_ON, omega_ON=w_ON,
        omega_dot_ON=C_EO @ kin.omega_dot_ON_O, omega_EO=w_EO, omega_EN=w_ON + w_EO,
        libration=np.asarray(libration, dtype=float),
    )


@dataclass
class BodyDynamics:
    """Output of the end-body chain (F_E components unless noted).

    Attributes
    ----------
    r_A : (3,) array
        Position of G_A (m).
    r_A_ddot : (3,) array
        Inertial acceleration of G_A, eq. (1) (m/s^2).
    a_D : (3,) array
        Its tether part T(0, t)/m_A (m/s^2).
    a_D_O : (3,) array
        Disturbance acceleration of A in F_O for Gauss's equations (m/s^2).
    C_EA, C_EB : (3, 3) arrays
        Body-to-F_E DCMs.
    omega_dot_A, omega_dot_B : (3,) arrays
        Body angular accelerations, body components, eqs. (3)-(4) (rad/s^2).
    p_A, p_B : (3,) arrays
        Attachment vectors (m).
    p_A_ddot, p_B_ddot : (3,) arrays
        Their inertial second derivatives (m/s^2).
    r_B : (3,) array
        Position of G_B (m).
    B_L : (3,) array
        Eq. (16) (m/s^2).
    """

    r_A: np.ndarray
    r_A_ddot: np.ndarray
    a_D: np.ndarray
    a_D_O: np.ndarray
    C_EA: np.ndarray
    C_EB: np.ndarray
    omega_dot_A: np.ndarray
    omega_dot_B: np.ndarray
    p_A: np.ndarray
    p_B: np.ndarray
    p_A_ddot: np.ndarray
    p_B_ddot: np.ndarray
    r_B: np.ndarray
    B_L: np.ndarray


class EDTModel:
    """Equations of motion of the two-body tether system for one configuration.

    Parameters
    ----------
    config : SimulationConfig
        Validated parameters.
    forcing : object, optional
        Manufactured-solution forcing with ``forcing(t, model, frames, y)``
        returning ``(f_T, f_L_over_mB)`` in F_E components (see
        :mod:`edt_dynamics.mms`); None for the physical model.
    """

    def __init__(self, config: SimulationConfig, forcing=None):
        self.config = config
        self.tether: TetherDiscretisation = DISCRETISATIONS[config.discretization.method](config)
        self.layout = S.StateLayout(self.tether.n_q)
        self.dipole = Dipole.from_environment(config.environment)
        self.forcing = forcing
        self.current = config.scenario.current
        tp = config.tether
        self.L = tp.length
        self.EA = tp.axial_stiffness
        self.c = tp.damping
        self.rho = tp.linear_density
        self.mu = config.environment.mu
        self.opts = config.model
        self.I_A = np.array(config.body_a.inertia)
        self.I_B = np.array(config.body_b.inertia)
        self.pA_body = np.array(config.body_a.attachment)
        self.pB_body = np.array(config.body_b.attachment)
        self.s_quad = self.tether.s
        self.n_rhs = 0  # work counter: right-hand-side / residual evaluations

    # ------------------------------------------------------------------ pieces
    def end_tensions(self, q: np.ndarray, q_dot: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """T(0, t) and T(L, t) in F_E (N), eqs. (20)-(22) at the tether ends."""
        d = self.tether.end_slopes @ q  # (2 ends, 3)
        dd = self.tether.end_slopes @ q_dot
        T1, T2, T3, _ = tension(self.EA, self.c, d[:, 0], d[:, 1], d[:, 2], dd[:, 0], dd[:, 1], dd[:, 2])
        T = np.stack([T1, T2, T3], axis=1)
        return T[0], T[1]

    def _euler(self, I: np.ndarray, w: np.ndarray, r_body: np.ndarray,
               tether_torque: np.ndarray) -> np.ndarray:
        """Euler's equations (3)-(4) in body components (rad/s^2)."""
        torque = np.zeros(3)
        if self.opts.gravity_gradient_torque:
            rr = float(r_body @ r_body)
            torque += 3.0 * self.mu / (rr * rr * math.sqrt(rr)) * cross(r_body, I * r_body)
        if self.opts.tether_torques:
            torque += tether_torque
        return (torque - cross(w, I * w)) / I

    def body_chain(self, fr: Frames, y_glob: np.ndarray, r_L: float, r_L_dot: float,
                   T0: np.ndarray, TL: np.ndarray, omega_dot_A: np.ndarray | None = None) -> BodyDynamics:
        """End-body accelerations and B_L, eqs. (1), (3), (4), (16).

        Parameters
        ----------
        fr : Frames
            Orbit and tether-frame kinematics.
        y_glob : (24,) array
            Global part of the state (attitudes are read from it).
        r_L, r_L_dot : float
            Distance P_A-P_B, L + w(L, t), and its rate (m, m/s).
        T0, TL : (3,) arrays
            End tensions in F_E (N).
        omega_dot_A : (3,) array, optional
            Use this omega_A' instead of evaluating eq. (3) (residual form).
        """
        mu = self.mu
        r = fr.kin.r
        o3_E = fr.C_EO[:, 2]
        r_A = r * o3_E
        a_D = T0 / self.config.body_a.mass if self.opts.tether_force_on_orbit else np.zeros(3)
        r_A_ddot = -mu / (r * r) * o3_E + a_D

        C_EA = fr.C_EN @ quat_to_dcm(y_glob[S.QUAT_A])
        wA = y_glob[S.OMEGA_A]
        if omega_dot_A is None:
            omega_dot_A = self._euler(self.I_A, wA, C_EA.T @ r_A,
                                      cross(self.pA_body, C_EA.T @ T0))
        pA_dd = C_EA @ (cross(omega_dot_A, self.pA_body) + cross(wA, cross(wA, self.pA_body)))
        p_A = C_EA @ self.pA_body

        C_EB = fr.C_EN @ quat_to_dcm(y_glob[S.QUAT_B])
        wB = y_glob[S.OMEGA_B]
        p_B = C_EB @ self.pB_body
        r_B = r_A + p_A + r_L * E3 - p_B
        omega_dot_B = self._euler(self.I_B, wB, C_EB.T @ r_B,
                                  -cross(self.pB_body, C_EB.T @ TL))
        pB_dd = C_EB @ (cross(omega_dot_B, self.pB_body) + cross(wB, cross(wB, self.pB_body)))

        rB2 = float(r_B @ r_B)
        w_EN = fr.omega_EN
        rL_vec = r_L * E3
        B_L = (
            -mu / (rB2 * math.sqrt(rB2)) * r_B - TL / self.config.body_b.mass - r_A_ddot - pA_dd + pB_dd
            - cross(fr.omega_dot_ON + cross(fr.omega_ON, fr.omega_EO), rL_vec)
            - cross(w_EN, cross(w_EN, rL_vec)) - 2.0 * r_L_dot * cross(w_EN, E3)
        )
        return BodyDynamics(
            r_A=r_A, r_A_ddot=r_A_ddot, a_D=a_D, a_D_O=fr.C_EO.T @ a_D, C_EA=C_EA, C_EB=C_EB,
            omega_dot_A=omega_dot_A, omega_dot_B=omega_dot_B, p_A=p_A, p_B=p_B,
            p_A_ddot=pA_dd, p_B_ddot=pB_dd, r_B=r_B, B_L=B_L,
        )

    @staticmethod
    def libration_accelerations(libration: np.ndarray, r_L: float, B_L: np.ndarray) -> tuple[float, float]:
        """alpha'' and beta'' from eqs. (14)-(15) (rad/s^2)."""
        _, beta, ad, bd = libration
        alpha_dd = (B_L[0] / r_L + ad * bd * math.sin(beta)) / math.cos(beta)
        return alpha_dd, B_L[1] / r_L

    def distributed_load(self, t: float, fr: Frames, body: BodyDynamics, q: np.ndarray,
                         q_dot: np.ndarray, omega_dot_EN: np.ndarray, f_T: np.ndarray | None) -> np.ndarray:
        """Weak-form right-hand side of the tether rows (m^2/s^2 per row), eq. (46)."""
        F6 = self.tether.fields(np.column_stack([q, q_dot]))  # (6, P, 2)
        pos, vel = F6[..., 0], F6[..., 1]
        r = pos[0:3].copy()
        r[2] += self.s_quad
        r_dot = vel[0:3]
        d = body.p_A[:, None] + r  # position relative to G_A
        R = body.r_A[:, None] + d
        R2 = R[0] * R[0] + R[1] * R[1] + R[2] * R[2]
        rA2 = float(body.r_A @ body.r_A)
        # tidal gravity g(R_T) - g(r_A), eq. (17), minus the rest of r_A'' and p_A''
        f = -self.mu * (R / (R2 * np.sqrt(R2)) - body.r_A[:, None] / (rA2 * math.sqrt(rA2)))
        f -= (body.a_D + body.p_A_ddot)[:, None]
        W = skew(fr.omega_EN)
        A = skew(omega_dot_EN) + W @ W
        f -= A @ r + 2.0 * (W @ r_dot)
        du, dv, dw = pos[3], pos[4], pos[5]
        T1, T2, T3, _ = tension(self.EA, self.c, du, dv, dw, vel[3], vel[4], vel[5])
        if self.current != 0.0 and self.dipole.mu_M != 0.0:
            B = dipole_field(self.dipole.mu_M, fr.C_EN @ self.dipole.axis_N(t), R)
            k = self.current / self.rho
            dr3 = 1.0 + dw
            f[0] += k * (dv * B[2] - dr3 * B[1])
            f[1] += k * (dr3 * B[0] - du * B[2])
            f[2] += k * (du * B[1] - dv * B[0])
        if f_T is not None:
            f += f_T
        return self.tether.project(f, np.stack([T1, T2, T3]) / self.rho)

    # ------------------------------------------------------------------ forms
    def _globals(self, t: float, y: np.ndarray, omega_dot_A: np.ndarray | None = None):
        """Shared part of both forms: frames, body chain and global derivatives."""
        self.n_rhs += 1
        lay = self.layout
        q, q_dot = y[lay.q], y[lay.q_dot]
        fr = make_frames(y[S.ORBIT], y[S.LIBRATION_STATE], self.mu)
        r_L = self.L + float(self.tether.tip @ q)
        r_L_dot = float(self.tether.tip @ q_dot)
        T0, TL = self.end_tensions(q, q_dot)
        body = self.body_chain(fr, y[: S.N_GLOBAL], r_L, r_L_dot, T0, TL, omega_dot_A)
        f_T = None
        if self.forcing is not None:
            f_T, f_L = self.forcing(t, self, fr, y)
            body.B_L = body.B_L + f_L
        alpha_dd, beta_dd = self.libration_accelerations(fr.libration, r_L, body.B_L)
        g_dot = np.empty(S.N_GLOBAL)
        g_dot[S.ORBIT] = gauss_rates(y[S.ORBIT], body.a_D_O, fr.kin)
        g_dot[S.QUAT_A] = quat_rate(y[S.QUAT_A], y[S.OMEGA_A])
        g_dot[S.OMEGA_A] = body.omega_dot_A
        g_dot[S.QUAT_B] = quat_rate(y[S.QUAT_B], y[S.OMEGA_B])
        g_dot[S.OMEGA_B] = body.omega_dot_B
        g_dot[S.LIBRATION] = y[S.LIBRATION_RATE]
        g_dot[S.LIBRATION_RATE] = (alpha_dd, beta_dd)
        return fr, body, f_T, g_dot, q, q_dot

    def rhs(self, t: float, y: np.ndarray) -> np.ndarray:
        """Explicit form ``y' = F(t, y)``."""
        fr, body, f_T, g_dot, q, q_dot = self._globals(t, y)
        w_dot = fr.omega_dot_EN(g_dot[S.ALPHA_DOT], g_dot[S.BETA_DOT])
        load = self.distributed_load(t, fr, body, q, q_dot, w_dot, f_T)
        load[self.tether.tip_row] = body.B_L[2]  # eq. (38)
        out = np.empty_like(y)
        out[: S.N_GLOBAL] = g_dot
        out[self.layout.q] = q_dot
        out[self.layout.q_dot] = self.tether.solve_mass(load)
        return out

    def residual(self, t: float, y: np.ndarray, yp: np.ndarray, res: np.ndarray) -> None:
        """Implicit form ``0 = R(t, y, y')``, written into ``res`` (IDA's convention)."""
        lay = self.layout
        fr, body, f_T, g_dot, q, q_dot = self._globals(t, y)
        # The tether rows take alpha'', beta'' and omega_A' from y' rather than
        # from the chain, so that they do not depend on the end coordinates.
        wA, pA = y[S.OMEGA_A], self.pA_body
        body.p_A_ddot = body.C_EA @ (cross(yp[S.OMEGA_A], pA) + cross(wA, cross(wA, pA)))
        w_dot = fr.omega_dot_EN(yp[S.ALPHA_DOT], yp[S.BETA_DOT])
        load = self.distributed_load(t, fr, body, q, q_dot, w_dot, f_T)
        load[self.tether.tip_row] = body.B_L[2]
        res[: S.N_GLOBAL] = yp[: S.N_GLOBAL] - g_dot
        res[lay.q] = yp[lay.q] - q_dot
        res[lay.q_dot] = self.tether.mass @ yp[lay.q_dot] - load

    # ------------------------------------------------------------- structure
    def jacobian_sparsity(self) -> sp.csc_matrix:
        """Structural non-zeros of ``dR/dy + c dR/dy'`` for the residual form.

        Global rows (and the boundary-condition row) couple to all globals and
        to the tether coordinates of the end tensions and w(L); tether rows
        couple to their neighbours through shared elements, to all globals,
        and to the coordinates of T(0, t) (through r_A'').
        """
        disc, n_g = self.tether, S.N_GLOBAL
        N = self.layout.size
        q0, qd0 = self.layout.q.start, self.layout.q_dot.start
        ends = np.nonzero(np.any(disc.end_slopes != 0, axis=(0, 1)) | (disc.tip != 0))[0]
        start = np.nonzero(np.any(disc.end_slopes[0] != 0, axis=0))[0]
        P = disc.n_points
        pts = abs(disc.basis).tocsr()
        any_field = sum(pts[k * P:(k + 1) * P] for k in range(6))
        local = (any_field.T @ any_field + abs(disc.mass)).tocoo()
        g = np.arange(n_g)
        tether_rows = qd0 + np.arange(disc.n_q)
        global_rows = np.append(g, qd0 + disc.tip_row)
        global_cols = np.concatenate([g, q0 + ends, qd0 + ends])
        rows, cols = [], []

        def block(r, c):
            rr, cc = np.meshgrid(r, c, indexing="ij")
            rows.append(rr.ravel())
            cols.append(cc.ravel())

        block(global_rows, global_cols)
        block(tether_rows, np.concatenate([g, q0 + start, qd0 + start]))
        for off in (q0, qd0):
            rows.append(qd0 + local.row)
            cols.append(off + local.col)
            idx = np.arange(disc.n_q)
            rows.append(q0 + idx)  # q' - q_dot rows
            cols.append(off + idx)
        rows, cols = np.concatenate(rows), np.concatenate(cols)
        J = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(N, N)).tocsc()
        J.data[:] = 1.0
        return J
