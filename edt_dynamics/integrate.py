"""Time integration: SUNDIALS IDA on the residual form (fast), scipy on the explicit form (reference).

Structure and restarts: docs/model/solver.md#integrators, docs/model/solver.md#restarts.

The fast path keeps the mass matrix on the left (``M q'' = f``); the
Jacobian is built by coloured finite differences on the structural sparsity
of the residual (:meth:`EDTModel.jacobian_sparsity`) and factored by a
structured LU that knows the problem's blocks (:mod:`newton_matrix`). IDA
runs on one of two paths (:func:`ida_path`): scikit-sundae's public API,
which works wherever scikit-sundae installs (:mod:`edt_dynamics.ida_public`),
or the direct binding that calls the compiled residual and solve from C
(:mod:`edt_dynamics.sundials`), 3-6x faster over an orbit, used only
where its guard passes. The reference path is what one would write first: scipy's
``solve_ivp``-family BDF/Radau on ``y' = F(t, y)`` with a dense
finite-difference Jacobian.

Both integrators advance to any time and continue from there without a
restart, so a caller (the ROS node) can stop at tick boundaries without
losing accuracy; :meth:`Integrator.restart` re-initialises at a discontinuity
(a new current command).
"""

from __future__ import annotations

import logging
import os
import time
from dataclasses import dataclass, field
from functools import cache

import numpy as np
from scipy.integrate import BDF, Radau

from .newton_matrix import NewtonMatrix

_log = logging.getLogger(__name__)

#: environment variable that forces the IDA path: ``public``, ``direct`` or ``auto`` (the default)
IDA_PATH_ENV = "EDT_IDA_PATH"
IDA_PATHS = ("auto", "public", "direct")


class IntegrationError(RuntimeError):
    """The integrator failed (message from the solver, with the time reached)."""


@dataclass
class WorkCounts:
    """Work done by an integrator since it was created.

    Attributes
    ----------
    nfev : int
        Right-hand-side or residual evaluations, including those made to
        build finite-difference Jacobians.
    njev : int
        Jacobian evaluations.
    nsteps : int
        Internal steps taken.
    nrestarts : int
        Re-initialisations (discontinuities).
    wall_s : float
        Wall time spent inside the integrator (s).
    """

    nfev: int = 0
    njev: int = 0
    nsteps: int = 0
    nrestarts: int = 0
    wall_s: float = 0.0

    def as_dict(self) -> dict:
        return dict(nfev=self.nfev, njev=self.njev, nsteps=self.nsteps,
                    nrestarts=self.nrestarts, wall_s=self.wall_s)


class Integrator:
    """Common interface: ``restart(t, y)``, ``advance(t) -> y``, ``work``."""

    name = "base"
    #: If set, ``advance`` raises :class:`IntegrationError` once this many steps have been taken, or
    #: once ``time.perf_counter()`` passes ``wall_deadline`` (work budgets for studies whose runs
    #: may stall, e.g. the AMM conditioning study).
    step_budget: int | None = None
    wall_deadline: float | None = None

    def __init__(self, model, rtol: float, atol: float, max_step: float = 0.0):
        self.model = model
        self.rtol, self.atol, self.max_step = rtol, atol, max_step
        self.work = WorkCounts()
        self.t = None
        self.y = None

    def restart(self, t: float, y: np.ndarray) -> None:
        raise NotImplementedError

    def _check_budget(self) -> None:
        over_steps = self.step_budget is not None and self.work.nsteps >= self.step_budget
        if over_steps or (self.wall_deadline is not None and time.perf_counter() > self.wall_deadline):
            self._collect()
            what = f"step budget of {self.step_budget} steps" if over_steps else "wall-time budget"
            raise IntegrationError(f"{what} exhausted after t = {self.t:g} s ({self.work.nsteps} steps)")

    def _collect(self) -> None:
        """Bring the work counts up to date (solvers that count elsewhere override this)."""

    def advance(self, t: float) -> np.ndarray:
        raise NotImplementedError


@cache
def _direct_path_problem() -> str | None:
    """Why the direct path cannot run here (None: its guard passed); checked once per process."""
    try:
        from .sundials import direct_path_problem
    except Exception as err:  # noqa: BLE001 - any failure to load the binding means "use the public path"
        return f"the direct binding does not load ({type(err).__name__}: {err})"
    return direct_path_problem()


@cache
def _notice(reason: str) -> None:
    """The one-line notice that the public path runs instead of the direct one (once per reason)."""
    _log.warning("edt_dynamics: IDA runs through scikit-sundae's public API (portable, slower): %s", reason)


def ida_path(requested: str | None = None) -> str:
    """The IDA path to run: ``"direct"`` or ``"public"``.

    Parameters
    ----------
    requested : {"auto", "public", "direct"}, optional
        Default: the environment variable ``EDT_IDA_PATH``, else ``"auto"``.
        ``auto`` takes the direct path where its guard passes
        (:func:`edt_dynamics.sundials.direct_path_problem`: the validated
        scikit-sundae and SUNDIALS versions, the platform and a self-test),
        else the public path with a one-line notice; ``direct`` raises
        :class:`IntegrationError` if the guard fails.
    """
    choice = (requested or os.environ.get(IDA_PATH_ENV) or "auto").strip().lower()
    if choice not in IDA_PATHS:
        raise ValueError(f"{IDA_PATH_ENV} must be one of {', '.join(IDA_PATHS)}, not {choice!r}")
    if choice == "public":
        return "public"
    problem = _direct_path_problem()
    if problem is None:
        return "direct"
    if choice == "direct":
        raise IntegrationError(f"the direct IDA path was requested ({IDA_PATH_ENV}=direct) but {problem}")
    _notice(problem)
    return "public"


class IDAIntegrator(Integrator):
    """SUNDIALS IDA (variable-order BDF) with the structured Newton solve of :mod:`newton_matrix`.

    The Jacobian comes from :class:`ColouredJacobian` (coloured finite
    differences on the model's sparsity, reused across steps) and is factored
    by :class:`NewtonMatrix` when IDA asks for it. On the direct path IDA
    calls the compiled residual and solve from C (:mod:`edt_dynamics.sundials`);
    on the public path (:mod:`edt_dynamics.ida_public`) the structured LU
    preconditions IDA's GMRES through scikit-sundae's API.

    Parameters
    ----------
    path : {"auto", "public", "direct"}, optional
        Which IDA path (:func:`ida_path`); the one taken is :attr:`path`.
    """

    name = "ida"

    def __init__(self, model, rtol: float, atol: float, max_step: float = 0.0, path: str | None = None):
        super().__init__(model, rtol, atol, max_step)

        self.sparsity = model.jacobian_sparsity()
        self.jacobian = model.coloured_jacobian()
        self.jacobian.reset()
        self._njev0 = self.jacobian.n_evaluations  # the model's Jacobian may have served an earlier integrator
        self.newton = NewtonMatrix(self.jacobian.pattern, model.tether.n_q, model.border_coordinates)
        self._J = np.zeros(self.jacobian.pattern.nnz)
        self.path = ida_path(path)
        self._residual_c = None
        self._solver = self._direct_solver() if self.path == "direct" else self._public_solver()
        self._n_rhs0 = model.n_rhs
        self._nsteps0 = self._nres0 = 0

    def _direct_solver(self):
        from .residual_callback import residual_table
        from .sundials import IDASolver

        # IDA calls the compiled residual directly when the model's form allows it (physical or harmonic MMS)
        self._residual_c = residual_table(self.model)
        residual = self.model.residual if self._residual_c is None else self._residual_c[:2]
        return IDASolver(self.model.layout.size, residual, self._factor, self.newton, self.rtol, self.atol,
                         self.max_step, max_num_steps=self.MAX_NUM_STEPS)

    def _public_solver(self):
        from .ida_public import PublicIDASolver

        return PublicIDASolver(self.model.layout.size, self.model.residual, self.jacobian, self.newton, self.rtol,
                               self.atol, self.max_step, max_num_steps=self.MAX_NUM_STEPS)

    #: IDA's limit on the steps of one call (one output interval)
    MAX_NUM_STEPS = 100_000

    def _factor(self, t, y, yp, res, cj) -> int:
        """IDA's Jacobian callback: evaluate J = dR/dy + cj dR/dy' and factor it (> 0: singular)."""
        self.jacobian(t, y, yp, res, cj, self._J)
        return self.newton.factor(self._J, cj)

    def _ida_residuals(self) -> int:
        """Residual calls IDA made to the compiled residual (the Python one counts itself in model.n_rhs)."""
        return 0 if self._residual_c is None else self._solver.counter("NumResEvals")

    def _collect(self) -> None:
        self.work.nfev = self.model.n_rhs - self._n_rhs0 + self._nres0 + self._ida_residuals()
        self.work.njev = self.jacobian.n_evaluations - self._njev0
        self.work.nsteps = self._nsteps0 + self._solver.counter("NumSteps")

    def restart(self, t: float, y: np.ndarray) -> None:
        start = time.perf_counter()
        self._collect()
        self._nsteps0 = self.work.nsteps  # IDAReInit zeroes IDA's counters
        self._nres0 += self._ida_residuals()
        if self._residual_c is not None:  # the inputs (current) may have changed
            from .residual_callback import repack

            self._residual_keep = repack(self.model, self._residual_c[1])
        yp = self.model.rhs(t, y)  # consistent y' from the explicit chain
        self._solver.reinit(t, np.asarray(y, dtype=float), yp)
        self.work.nrestarts += 1
        self.t, self.y = float(t), np.array(y, dtype=float)
        self.work.wall_s += time.perf_counter() - start

    def _fail(self, flag: int, t_reached: float) -> None:
        name = self._solver.flag_name(flag)
        message = f"{self._solver.last_message} ({name})" if self._solver.last_message else name
        raise IntegrationError(f"IDA failed at t = {t_reached:.9g} s: {message}")

    def _step_within_budget(self, t: float) -> None:
        """Step by step up to t, checking the work budget after each step."""
        t_internal = self.t
        while t_internal < t:
            flag, t_internal = self._solver.solve(t, one_step=True)
            if flag < 0:
                self._fail(flag, t_internal)
            self.t = t_internal
            self._collect()
            self._check_budget()

    def advance(self, t: float) -> np.ndarray:
        if t < self.t:
            raise ValueError(f"cannot integrate backwards from {self.t} to {t}")
        start = time.perf_counter()
        if self.step_budget is not None or self.wall_deadline is not None:
            self._step_within_budget(t)
        flag, t_reached = self._solver.solve(t)  # steps past t, then interpolates inside the last step
        if flag < 0:
            self._collect()
            self._fail(flag, t_reached)
        self._collect()
        self.t, self.y = float(t), self._solver.y_view.copy()
        self.work.wall_s += time.perf_counter() - start
        return self.y


class ScipyIntegrator(Integrator):
    """scipy BDF or Radau on the explicit form with a dense finite-difference Jacobian."""

    def __init__(self, model, rtol: float, atol: float, max_step: float = 0.0, method: str = "bdf"):
        super().__init__(model, rtol, atol, max_step)
        self._cls = {"bdf": BDF, "radau": Radau}[method]
        self.name = f"scipy-{method}"
        self._solver = None

    def restart(self, t: float, y: np.ndarray) -> None:
        self._fold()
        self._solver = self._cls(
            self.model.rhs, t, np.array(y, dtype=float), np.inf, rtol=self.rtol, atol=self.atol,
            max_step=self.max_step or np.inf,
        )
        self.work.nrestarts += 1
        self.t, self.y = float(t), np.array(y, dtype=float)

    def _fold(self) -> None:
        if self._solver is not None:
            self.work.nfev += self._solver.nfev
            self.work.njev += self._solver.njev
            self._solver.nfev = self._solver.njev = 0

    def advance(self, t: float) -> np.ndarray:
        start = time.perf_counter()
        s = self._solver
        while s.t < t:
            msg = s.step()
            self.work.nsteps += 1
            self._check_budget()
            if s.status == "failed":
                raise IntegrationError(f"{self.name} failed at t = {s.t:.9g} s: {msg}")
        self.y = s.dense_output()(t) if s.t > t else s.y.copy()
        self.t = float(t)
        self._fold()
        self.work.wall_s += time.perf_counter() - start
        return self.y


def make_integrator(model, method: str, rtol: float, atol: float, max_step: float = 0.0) -> Integrator:
    """Integrator by name: ``ida`` (on the path of :func:`ida_path`), ``scipy-bdf`` or ``scipy-radau``."""
    if method == "ida":
        return IDAIntegrator(model, rtol, atol, max_step)
    if method.startswith("scipy-"):
        return ScipyIntegrator(model, rtol, atol, max_step, method=method.split("-", 1)[1])
    raise ValueError(f"unknown integrator method {method!r}: must be ida, scipy-bdf or scipy-radau")


@dataclass
class Trajectory:
    """Sampled states of a run.

    Attributes
    ----------
    t : (n,) array
        Sample times (s).
    y : (n, N) array
        States in the layout of :mod:`edt_dynamics.state`.
    current : (n,) array
        Current applied over the step ending at each sample (A).
    work : dict
        Integrator work counts and wall time.
    """

    t: np.ndarray
    y: np.ndarray
    current: np.ndarray
    work: dict = field(default_factory=dict)
