"""Manufactured solutions and the forcing terms f_T, f_L that make them exact, eqs. (67)-(68).

A manufactured solution prescribes the tether displacements as separable
fields ``u*(s, t) = a_u(t) S_u(s)`` (likewise v, w) and the libration angles
``alpha*(t)``, ``beta*(t)``. The forcing is evaluated at run time from the
current *non-tether* state (orbit, attitudes of A and B, read from y) and
the manufactured fields' exact derivatives, as docs/model/paper-notes.md describes:

- ``f_T`` makes ``r*`` satisfy the tether equation (67) exactly;
- ``f_L`` makes body B's equation (68) produce ``alpha*``, ``beta*`` and
  ``w*(L, t)`` through eqs. (14), (15) and (38).

Both are vectors: they are built in the manufactured tether frame F_E* (from
alpha*, beta*) and handed to the model in the discrete frame F_E.

The FEM solution (eqs. 74-78, docs/model/paper-notes.md) uses a constant libration frequency
``n = sqrt(mu l) / r_A^2`` taken at t = 0; any smooth solution is a valid
manufactured solution, so freezing n only simplifies its derivatives.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .. import state as S
from ..initial import initial_elements, initial_globals
from ..model import CompiledForcing
from ..orbit import orbit_kinematics
from . import callback
from . import kernels as MK

# f(t) -> (value, first derivative, second derivative)
TimeFunction = Callable[[float], tuple[float, float, float]]
# S(s) -> (value, d/ds, d2/ds2), arrays shaped like s
SpaceFunction = Callable[[np.ndarray], tuple[np.ndarray, np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Harmonic:
    """``A sin(omega t)`` (``phase == "sin"``) or ``A cos(omega t)`` with its derivatives: a TimeFunction.

    A class rather than a closure so that :class:`ManufacturedForcing` can
    hand its parameters to the compiled forcing.
    """

    amplitude: float
    omega: float
    phase: str

    def value(self, t: float) -> float:
        """The first entry of ``self(t)`` alone."""
        if self.phase == "sin":
            return self.amplitude * math.sin(self.omega * t)
        return self.amplitude * math.cos(self.omega * t)

    def __call__(self, t: float) -> tuple[float, float, float]:
        A, w = self.amplitude, self.omega
        if self.phase == "sin":
            return A * math.sin(w * t), A * w * math.cos(w * t), -A * w**2 * math.sin(w * t)
        return A * math.cos(w * t), -A * w * math.sin(w * t), -A * w**2 * math.cos(w * t)


def harmonic(amplitude: float, omega: float, phase: str) -> TimeFunction:
    """``A sin(omega t)`` or ``A cos(omega t)`` with its derivatives."""
    return Harmonic(amplitude, omega, phase)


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

    def displacement_history(self, times: np.ndarray, s: np.ndarray) -> np.ndarray:
        """``(len(times), 3, len(s))``: u*, v*, w* (m) at every time, the spatial functions evaluated once."""
        space = np.array([f(np.asarray(s, dtype=float))[0] for f in self.space])
        values = [f.value if isinstance(f, Harmonic) else (lambda t, f=f: f(t)[0]) for f in self.time]
        amplitude = np.array([[value(t) for value in values] for t in times])
        return amplitude[:, :, None] * space[None]

    def initial_state(self, model) -> np.ndarray:
        """State at t = 0 on the manufactured solution (tether and libration)."""
        lib, _, _ = self.libration(0.0)
        y = np.zeros(model.layout.size)
        y[: S.N_GLOBAL] = initial_globals(model.config, libration=lib)
        y[model.layout.q] = model.tether.fit(self.displacement_fields(0.0, 0))
        y[model.layout.q_dot] = model.tether.fit(self.displacement_fields(0.0, 1))
        return y


def fem_solution(config, A=(50.0, 25.0, 10.0, 2 * math.pi / 180, math.pi / 180)) -> ManufacturedSolution:
    """The FEM manufactured solution, eqs. (74)-(78) with item 2 of docs/model/paper-notes.md."""
    L = config.tether.length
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
    """The forcing ``(f_T, f_L / m_B)`` for a manufactured solution, in F_O components.

    Called by the model as ``forcing(t, model, y)``; returns f_T at the
    model's quadrature points, (3, P), and f_L / m_B, (3,) (m/s^2). Only the
    orbit and attitude parts of ``y`` are read. The vectors are built in the
    manufactured tether frame F_E* and returned in F_O, which F_E* and the
    discrete F_E share.
    """

    def __init__(self, solution: ManufacturedSolution):
        self.solution = solution
        self._tables: dict[int, tuple] = {}
        funcs = (*solution.time, solution.alpha, solution.beta)
        # harmonic time functions are evaluated inside one compiled call (no Python per evaluation)
        self._harmonics = (np.array([(f.amplitude, f.omega, f.phase == "sin") for f in funcs], dtype=float)
                           if all(isinstance(f, Harmonic) for f in funcs) else None)

    def _spatial_tables(self, model):
        """S, S', S'' at the quadrature points and S, S' at the ends (cached per model)."""
        key = id(model.tether)
        if key not in self._tables:
            sp = [f(model.s_quad) for f in self.solution.space]
            ends = [f(np.array([0.0, model.L])) for f in self.solution.space]
            quad = tuple(np.ascontiguousarray([x[k] for x in sp]) for k in range(3))
            end = tuple(np.ascontiguousarray([x[k] for x in ends]) for k in range(2))
            self._tables[key] = quad + end
        return self._tables[key]

    def compiled(self, model):
        """The compiled form of this forcing for ``model`` (:class:`edt_dynamics.model.CompiledForcing`), or None.

        With harmonic time functions the forcing is evaluated inside the
        residual call and from C (:mod:`edt_dynamics.mms.kernels`,
        :mod:`edt_dynamics.mms.callback`: exactly what :meth:`__call__` does).
        None if the time functions are not all :class:`Harmonic` or if a
        subclass changes :meth:`__call__`: the model then calls the forcing
        from Python.
        """
        if self._harmonics is None or type(self).__call__ is not ManufacturedForcing.__call__:
            return None
        return CompiledForcing(residual=MK.residual, equations=MK.equations, c_residual=callback.address,
                               tables=MK.pack_tables(self._harmonics, *self._spatial_tables(model)))

    def __call__(self, t: float, model, y: np.ndarray):
        if self._harmonics is not None:
            return MK.harmonic_forcing(t, self._harmonics, *self._spatial_tables(model), model.s_quad, y,
                                       model.params, model.field)
        sol = self.solution
        lib, alpha_dd, beta_dd = sol.libration(t)
        a = np.array([f(t) for f in sol.time])
        k_lorentz = model.current / model.rho if model.dipole.mu_M != 0.0 else 0.0
        return MK.manufactured_forcing(
            a, lib, np.array([alpha_dd, beta_dd]), *self._spatial_tables(model), model.s_quad,
            y[: S.N_GLOBAL], model.dipole.axis_N(t), k_lorentz, model.params, model.dipole.mu_M,
        )


def amm_solution(config, A=(50.0, 25.0, 10.0, 2 * math.pi / 180, math.pi / 180)) -> ManufacturedSolution:
    """The AMM manufactured solution, eqs. (82)-(84), with the FEM's libration (77)-(78).

    ``u* = A1 sin 2t [sin(pi s/L) + sin(3 pi s/L)]``,
    ``v* = A2 sin t [sin(pi s/L) + sin(2 pi s/L)]``,
    ``w* = A3 cos t [(s/L) - (s/L)^2 + (s/L)^3]``: in the span of the assumed
    modes for N_T, N_L >= 3, so the discrete solution is exactly the
    manufactured one (coordinates (85)-(90)).
    """
    fem = fem_solution(config, A)
    L = config.tether.length
    A1, A2, A3 = A[:3]
    return ManufacturedSolution(
        time=(harmonic(A1, 2.0, "sin"), harmonic(A2, 1.0, "sin"), harmonic(A3, 1.0, "cos")),
        space=(sine_modes(L, (1, 3)), sine_modes(L, (1, 2)), polynomial(L, {1: 1.0, 2: -1.0, 3: 1.0})),
        alpha=fem.alpha,
        beta=fem.beta,
    )


#: Manufactured solutions by name (the node's ``sim.mms``, the log scorer).
SOLUTIONS = {"fem": fem_solution, "amm": amm_solution}
