"""Manufactured solutions and the forcing terms f_T, f_L that make them exact, eqs. (67)-(68).

A manufactured solution prescribes the tether displacements as separable
fields ``u*(s, t) = a_u(t) S_u(s)`` (likewise v, w) and the libration angles
``alpha*(t)``, ``beta*(t)``. The forcing is evaluated at run time from the
current *non-tether* state (orbit, attitudes of A and B, read from y) and
the manufactured fields' exact derivatives, as NOTES.md prescribes:

- ``f_T`` makes ``r*`` satisfy the tether equation (67) exactly;
- ``f_L`` makes body B's equation (68) produce ``alpha*``, ``beta*`` and
  ``w*(L, t)`` through eqs. (14), (15) and (38).

Both are vectors: they are built in the manufactured tether frame F_E* (from
alpha*, beta*) and handed to the model in the discrete frame F_E.

The FEM solution (eqs. 74-78, NOTES.md) uses a constant libration frequency
``n = sqrt(mu l) / r_A^2`` taken at t = 0; any smooth solution is a valid
manufactured solution, so freezing n only simplifies its derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import state as S
from ..initial import initial_globals
from ..magnetic import dipole_field
from ..model import make_frames
from ..orbit import orbit_kinematics
from ..tether.tension import tension, tension_gradient

# f(t) -> (value, first derivative, second derivative)
TimeFunction = Callable[[float], tuple[float, float, float]]
# S(s) -> (value, d/ds, d2/ds2), arrays shaped like s
SpaceFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


def harmonic(amplitude: float, omega: float, phase: str) -> TimeFunction:
    """``A sin(omega t)`` or ``A cos(omega t)`` with its derivatives."""
    if phase == "sin":
        return lambda t: (amplitude * math.sin(omega * t), amplitude * omega * math.cos(omega * t),
                          -amplitude * omega**2 * math.sin(omega * t))
    return lambda t: (amplitude * math.cos(omega * t), -amplitude * omega * math.sin(omega * t),
                      -amplitude * omega**2 * math.cos(omega * t))


def sine_modes(L: float, modes: tuple[int, ...]) -> SpaceFunction:
    """``sum_j sin(j pi s / L)`` over ``modes`` with its derivatives."""
    def f(s):
        k = [j * math.pi / L for j in modes]
        return (sum(np.sin(kj * s) for kj in k), sum(kj * np.cos(kj * s) for kj in k),
                sum(-kj * kj * np.sin(kj * s) for kj in k))
    return f


def polynomial(L: float, coefficients: dict[int, float]) -> SpaceFunction:
    """``sum_j c_j (s / L)^j`` with its derivatives."""
    def f(s):
        x = s / L
        val = sum(c * x**j for j, c in coefficients.items())
        d1 = sum(c * j * x ** (j - 1) / L for j, c in coefficients.items() if j >= 1)
        d2 = sum(c * j * (j - 1) * x ** (j - 2) / L**2 for j, c in coefficients.items() if j >= 2)
        return val + 0 * s, d1 + 0 * s, d2 + 0 * s
    return f


@dataclass(frozen=True)
class ManufacturedSolution:
    """Separable manufactured tether fields and libration angles.

    Attributes
    ----------
    time : tuple of 3 TimeFunction
        a_u, a_v, a_w (m).
    space : tuple of 3 SpaceFunction
        S_u, S_v, S_w (-).
    alpha, beta : TimeFunction
        Libration angles (rad).
    """

    time: tuple
    space: tuple
    alpha: TimeFunction
    beta: TimeFunction

    def fields(self, t: float, s: np.ndarray) -> dict[str, np.ndarray]:
        """All derivatives needed, each ``(3, len(s))``, keys ``r, r_t, r_tt, r_s, r_ss, r_st, r_sst``.

        ``r`` is the position relative to P_A in F_E* components,
        ``(u*, v*, s + w*)``; ``_t`` are time derivatives seen in F_E*,
        ``_s`` arc-length derivatives.
        """
        a = np.array([f(t) for f in self.time])  # (3 comps, 3 derivs)
        sp = [f(s) for f in self.space]
        Sv = np.array([x[0] for x in sp])
        Ss = np.array([x[1] for x in sp])
        Sss = np.array([x[2] for x in sp])
        r = a[:, 0:1] * Sv
        r[2] += s
        r_s = a[:, 0:1] * Ss
        r_s[2] += 1.0
        return dict(
            r=r, r_t=a[:, 1:2] * Sv, r_tt=a[:, 2:3] * Sv, r_s=r_s, r_ss=a[:, 0:1] * Sss,
            r_st=a[:, 1:2] * Ss, r_sst=a[:, 1:2] * Sss,
        )

    def displacement_fields(self, t: float, derivative: int = 0) -> Callable:
        """``fields(s) -> (6, n)``: u, v, w and slopes (or their time derivative) at time t."""
        def fields(s):
            s = np.asarray(s, dtype=float)
            a = np.array([f(t)[derivative] for f in self.time])
            sp = [f(s) for f in self.space]
            return np.concatenate([a[:, None] * np.array([x[0] for x in sp]),
                                   a[:, None] * np.array([x[1] for x in sp])])
        return fields

    def libration(self, t: float) -> tuple[np.ndarray, float, float]:
        """``(alpha, beta, alpha', beta')`` and ``alpha''``, ``beta''`` at time t."""
        a, b = self.alpha(t), self.beta(t)
        return np.array([a[0], b[0], a[1], b[1]]), a[2], b[2]

    def displacements(self, t: float, s: np.ndarray) -> np.ndarray:
        """``(3, len(s))``: u*, v*, w* (m)."""
        return self.displacement_fields(t)(s)[0:3]

    def initial_state(self, model) -> np.ndarray:
        """State at t = 0 on the manufactured solution (tether and libration)."""
        lib, _, _ = self.libration(0.0)
        y = np.zeros(model.layout.size)
        y[: S.N_GLOBAL] = initial_globals(model.config, libration=lib)
        y[model.layout.q] = model.tether.fit(self.displacement_fields(0.0, 0))
        y[model.layout.q_dot] = model.tether.fit(self.displacement_fields(0.0, 1))
        return y


def fem_solution(config, A=(50.0, 25.0, 10.0, 2 * math.pi / 180, math.pi / 180)) -> ManufacturedSolution:
    """The FEM manufactured solution, eqs. (74)-(78) with erratum 2 of NOTES.md."""
    L = config.tether.length
    from ..initial import initial_elements

    kin = orbit_kinematics(initial_elements(config), config.environment.mu)
    n = kin.h / kin.r**2
    A1, A2, A3, A4, A5 = A
    return ManufacturedSolution(
        time=(harmonic(A1, 2.0, "sin"), harmonic(A2, 1.0, "sin"), harmonic(A3, 1.0, "cos")),
        space=(sine_modes(L, (1,)), sine_modes(L, (1,)), polynomial(L, {3: 1.0})),
        alpha=harmonic(A4, n, "cos"),
        beta=harmonic(A5, 2.0 * n, "cos"),
    )


class ManufacturedForcing:
    """The forcing ``(f_T, f_L / m_B)`` for a manufactured solution, in F_E components.

    Called by the model as ``forcing(t, model, frames, y)``; returns f_T at the
    model's quadrature points, (3, P) (m/s^2), and f_L / m_B (3,) (m/s^2).
    """

    def __init__(self, solution: ManufacturedSolution):
        self.solution = solution

    def __call__(self, t: float, model, fr, y: np.ndarray):
        sol = self.solution
        lib, alpha_dd, beta_dd = sol.libration(t)
        fr_star = make_frames(y[S.ORBIT], lib, model.mu)
        ends = sol.fields(t, np.array([0.0, model.L]))
        T0, TL = self._end_tensions(model, ends)
        r_L, r_L_dot, r_L_ddot = ends["r"][2, 1], ends["r_t"][2, 1], ends["r_tt"][2, 1]
        body = model.body_chain(fr_star, y[: S.N_GLOBAL], r_L, r_L_dot, T0, TL)

        _, beta, ad, bd = lib
        B_L_required = np.array([
            r_L * (alpha_dd * math.cos(beta) - ad * bd * math.sin(beta)), r_L * beta_dd, r_L_ddot,
        ])  # NOTES.md item 8
        f_L = B_L_required - body.B_L

        f_T = self._tether_forcing(t, model, fr_star, body, alpha_dd, beta_dd)
        C = fr.C_EO @ fr_star.C_EO.T  # F_E* -> F_E
        return C @ f_T, C @ f_L

    @staticmethod
    def _end_tensions(model, ends):
        d, dd = ends["r_s"].copy(), ends["r_st"]
        d[2] -= 1.0
        T1, T2, T3, _ = tension(model.EA, model.c, d[0], d[1], d[2], dd[0], dd[1], dd[2])
        T = np.stack([T1, T2, T3], axis=1)
        return T[0], T[1]

    def _tether_forcing(self, t, model, fr_star, body, alpha_dd, beta_dd):
        """f_T of eq. (67) at the quadrature points, F_E* components."""
        F = self.solution.fields(t, model.s_quad)
        w = fr_star.omega_EN
        W = np.array([[0.0, -w[2], w[1]], [w[2], 0.0, -w[0]], [-w[1], w[0], 0.0]])
        wd = fr_star.omega_dot_EN(alpha_dd, beta_dd)
        Wd = np.array([[0.0, -wd[2], wd[1]], [wd[2], 0.0, -wd[0]], [-wd[1], wd[0], 0.0]])
        r_ddot = F["r_tt"] + (Wd + W @ W) @ F["r"] + 2.0 * W @ F["r_t"]  # eq. (25)

        R = body.r_A[:, None] + body.p_A[:, None] + F["r"]
        R2 = np.sum(R * R, axis=0)
        rA2 = float(body.r_A @ body.r_A)
        tidal = -model.mu * (R / (R2 * np.sqrt(R2)) - body.r_A[:, None] / (rA2 * math.sqrt(rA2)))
        _, dT_ds = tension_gradient(model.EA, model.c, F["r_s"], F["r_ss"], F["r_st"], F["r_sst"])
        f = r_ddot - tidal - dT_ds / model.rho + (body.a_D + body.p_A_ddot)[:, None]
        if model.current != 0.0 and model.dipole.mu_M != 0.0:
            B = dipole_field(model.dipole.mu_M, fr_star.C_EN @ model.dipole.axis_N(t), R)
            f -= model.current / model.rho * np.cross(F["r_s"], B, axis=0)
        return f
