"""Time integration: SUNDIALS IDA on the residual form (fast), scipy on the explicit form (reference).

The fast path keeps the mass matrix on the left (``M q'' = f``) and hands IDA
the structural sparsity of the residual's Jacobian
(:meth:`EDTModel.jacobian_sparsity`); IDA colours the columns, builds the
Jacobian from one residual call per colour and factors it with sparse LU
(SuperLU_MT). The reference path is what one would write first: scipy's
``solve_ivp``-family BDF/Radau on ``y' = F(t, y)`` with a dense
finite-difference Jacobian.

Both integrators advance to any time and continue from there without a
restart, so a caller (the ROS node) can stop at tick boundaries without
losing accuracy; :meth:`Integrator.restart` re-initialises at a discontinuity
(a new current command).
"""

from __future__ import annotations

import math
import os
import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import BDF, Radau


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


def _import_ida():
    """sksundae's IDA class, with its OpenMP runtime limited to one thread.

    SuperLU_MT runs its factorisation as an OpenMP loop over its ``nthreads``
    (1 here) without a ``num_threads`` clause, so the OpenMP runtime bundled
    with sksundae (libgomp) starts a team of one thread per core anyway; the
    extra threads only join the barrier and then spin. On a busy machine every
    factorisation waits for a descheduled thread: an MMS level at N_e = 2 took
    0.29 s instead of 0.04 s on a loaded 2-core machine. libgomp reads
    ``OMP_NUM_THREADS`` once, when sksundae first loads it; a value the user
    set is kept.
    """
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    from sksundae.ida import IDA

    return IDA


class _StepCounter:
    """The residual that IDA calls, counting IDA's accepted steps from the times it is called at.

    sksundae 1.2 does not report IDA's step count. Counting ``onestep`` calls
    instead costs ~10 us a step in sksundae's glue (a ``normal`` call takes all
    the steps to an output time inside SUNDIALS), and it over-counts: after an
    output time IDA's next ``onestep`` call hands back the step already taken.
    IDA evaluates the residual only at the time t_n + h of the step it
    attempts (the Jacobian's differences use that time too); a rejected
    attempt is retried from t_n with a smaller h, and an accepted one is
    followed by one at a later time. So each rise of the attempted time marks
    one accepted step, and the last attempt before IDA returns successfully
    was accepted.
    """

    def __init__(self, residual):
        self.residual = residual
        self.reset()

    def reset(self) -> None:
        """Forget the attempts (at a restart)."""
        self.rises = 0
        self.last = math.inf

    def __call__(self, t, y, yp, res):
        if t > self.last:
            self.rises += 1
        self.last = t
        self.residual(t, y, yp, res)

    @property
    def attempted(self) -> bool:
        """IDA has attempted a step since the last reset."""
        return self.last < math.inf

    @property
    def accepted(self) -> int:
        """Steps accepted since the last reset, once IDA has returned successfully."""
        return self.rises + self.attempted


#: IDA objects that were initialised but could not be stepped before release.
#: sksundae 1.2 crashes (SuperLU_MT free) when an IDA object that was
#: initialised but never stepped is deallocated; see IDAIntegrator.__del__.
_NEVER_STEPPED: list = []


class IDAIntegrator(Integrator):
    """SUNDIALS IDA (variable-order BDF) with a sparse direct linear solver."""

    name = "ida"
    _fresh = False

    def __del__(self):
        # Work around the sksundae crash above: take one internal step so the
        # linear solver is set up before the object is freed.
        if self._fresh:
            try:
                self._solver.step(self.t + 1.0, method="onestep")
            except Exception:  # noqa: BLE001 - last resort: keep it alive instead
                _NEVER_STEPPED.append(self._solver)

    def __init__(self, model, rtol: float, atol: float, max_step: float = 0.0):
        super().__init__(model, rtol, atol, max_step)
        from .jacobian import ColouredJacobian

        IDA = _import_ida()

        self.sparsity = model.jacobian_sparsity()
        self.jacobian = ColouredJacobian(model, self.sparsity)
        self._steps = _StepCounter(model.residual)
        common = dict(rtol=rtol, atol=atol, max_step=max_step, max_num_steps=100_000)
        with warnings.catch_warnings():
            # sksundae notes that its own sparse FD Jacobian is replaced by ours: intended.
            warnings.filterwarnings("ignore", message="Custom sparse Jacobian", category=UserWarning)
            self._solver = IDA(self._steps, linsolver="sparse", sparsity=self.jacobian.pattern,
                               jacfn=self.jacobian, **common)
        self._n_rhs0 = model.n_rhs
        self._nsteps0 = 0

    def _collect(self) -> None:
        self.work.nfev = self.model.n_rhs - self._n_rhs0
        self.work.njev = self.jacobian.n_evaluations

    def _step_within_budget(self, t: float) -> None:
        """Step by step up to t, checking the work budget after each step (slower: ~10 us a step)."""
        t_internal = self.t
        while t_internal < t:
            res = self._solver.step(t, method="onestep")
            _check_success(res)
            t_internal = float(np.atleast_1d(res.t)[0])
            self._fresh = False
            self.work.nsteps = self._nsteps0 + self._steps.accepted
            self._check_budget()

    def restart(self, t: float, y: np.ndarray) -> None:
        start = time.perf_counter()
        yp = self.model.rhs(t, y)  # consistent y' from the explicit chain
        res = self._solver.init_step(t, np.array(y, dtype=float), yp)
        if not res.success:
            raise IntegrationError(f"IDA could not start at t = {t:g} s: {res.message}")
        self._collect()
        self._fresh = True
        self._steps.reset()
        self._nsteps0 = self.work.nsteps
        self.work.nrestarts += 1
        self.t, self.y = float(t), np.array(y, dtype=float)
        self.work.wall_s += time.perf_counter() - start

    def advance(self, t: float) -> np.ndarray:
        if t < self.t:
            raise ValueError(f"cannot integrate backwards from {self.t} to {t}")
        start = time.perf_counter()
        if self.step_budget is not None or self.wall_deadline is not None:
            self._step_within_budget(t)
        res = self._solver.step(t, method="normal")  # steps past t, then interpolates inside the last step
        self._fresh = not self._steps.attempted
        _check_success(res)
        self.work.nsteps = self._nsteps0 + self._steps.accepted
        self._collect()
        self.t, self.y = float(t), np.array(np.atleast_2d(res.y)[0])
        self.work.wall_s += time.perf_counter() - start
        return self.y


def _check_success(res) -> None:
    """Raise :class:`IntegrationError` with the solver's message if an IDA step failed."""
    if not res.success:
        raise IntegrationError(f"IDA failed at t = {float(np.atleast_1d(res.t)[0]):.9g} s: {res.message}")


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
    """Integrator by name: ``ida``, ``scipy-bdf`` or ``scipy-radau``."""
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
