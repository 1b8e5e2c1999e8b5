"""SUNDIALS IDA through scikit-sundae's public API (``sksundae.ida.IDA``): the portable path.

This path runs wherever scikit-sundae installs (Linux, macOS, Windows,
conda or source builds): it touches no library file and no C structure,
only the documented options and results of :class:`sksundae.ida.IDA`.
The Jacobian is ours all the same (:class:`ColouredJacobian`, coloured
finite differences on the model's sparsity). Two linear solvers:

- ``"gmres"`` (the default): GMRES multiplies by the Jacobian of IDA's
  last setup and is preconditioned by the structured Newton LU of that
  same matrix (:mod:`newton_matrix`), so it solves IDA's modified-Newton
  system in one Krylov iteration, as a direct solver would
  (:meth:`PublicIDASolver._jtimes`); three Python callbacks per Newton
  iteration.
- ``"sparse"``: IDA factors that Jacobian with SuperLU_MT; the solves run
  in C. Faster (over one orbit of the default scenario 2.7x the direct
  path's wall time at N_e = 10 and 2.3x at N_e = 32, against GMRES's 4.5x
  and 4.4x), but not the default: scikit-sundae 1.2.0 (SUNDIALS 7.9)
  aborts the process (``free(): invalid pointer``) when a SuperLU_MT
  solver is freed before its first factorisation, e.g. a simulation
  created and dropped without a step, or whose first residual raised.
  For benchmarks and runs that always step.

Both repeat the direct path's Newton iterations up to rounding (the same
step counts on the tests' runs; README "Integrator paths").

The solver object has the interface of
:class:`edt_dynamics.sundials.IDASolver` (``reinit``, ``solve``,
``y_view``, ``counter``, ``flag_name``, ``free``), so
:class:`edt_dynamics.integrate.IDAIntegrator` drives either path the same way.

Counters come from the public results: ``nfev`` (IDA's residual calls)
and ``njev`` of :class:`sksundae.ida.IDAResult`; the public API has no step
counter, so the solver advances in IDA's ``onestep`` mode and counts the
steps itself (the same internal steps as ``normal`` mode, which then only
interpolates to the requested time).
"""

from __future__ import annotations

import contextlib
import io
import warnings

import numpy as np

from ._jit import jit

#: linear solvers this path offers, and the default (the faster one measured here)
LINEAR_SOLVERS = ("gmres", "sparse")
DEFAULT_LINEAR_SOLVER = "gmres"

IDA_TOO_MUCH_WORK = -1
#: IDA's return flags by value (``ida.h`` of SUNDIALS 7), for messages
_FLAG_NAMES = {-1: "IDA_TOO_MUCH_WORK", -2: "IDA_TOO_MUCH_ACC", -3: "IDA_ERR_FAIL", -4: "IDA_CONV_FAIL",
               -5: "IDA_LINIT_FAIL", -6: "IDA_LSETUP_FAIL", -7: "IDA_LSOLVE_FAIL", -8: "IDA_RES_FAIL",
               -9: "IDA_REP_RES_ERR", -12: "IDA_FIRST_RES_FAIL", -14: "IDA_NO_RECOVERY", -22: "IDA_ILL_INPUT"}


@jit
def _csc_matvec(indptr, indices, data, v, out):
    """``out = A v`` for the CSC matrix ``(data, indices, indptr)``."""
    out[:] = 0.0
    for j in range(v.size):
        vj = v[j]
        for k in range(indptr[j], indptr[j + 1]):
            out[indices[k]] += data[k] * vj


def _sksundae_ida():
    """``sksundae.ida`` (imported on first use: the core imports without it)."""
    try:
        import sksundae.ida as ida
    except ImportError as err:  # a clear line instead of a traceback from deep inside
        raise ImportError(f"scikit-sundae is needed for integrator.method: ida ({err})") from None
    return ida


class PublicIDASolver:
    """One ``sksundae.ida.IDA`` on ``n`` unknowns with our Jacobian and Newton solve.

    Parameters
    ----------
    n : int
        Number of unknowns.
    residual : callable ``(t, y, yp, res) -> None``
        Writes R(t, y, y') into ``res``.
    jacobian : ColouredJacobian
        Fills the CSC data of ``dR/dy + cj dR/dy'`` (``jacobian(t, y, yp, res, cj, JJ)``).
    newton : NewtonMatrix
        Structured LU of that matrix (GMRES's preconditioner; unused by SuperLU_MT).
    rtol, atol : float
        IDA's scalar tolerances.
    max_step : float
        Largest step (s); 0 for no limit.
    max_num_steps : int
        IDA's limit on the steps of one call.
    linsolver : {"gmres", "sparse"}, optional
        GMRES preconditioned by ``newton``, or SuperLU_MT on ``jacobian``
        (see the module's notes); default :data:`DEFAULT_LINEAR_SOLVER`.
    """

    def __init__(self, n: int, residual, jacobian, newton, rtol: float, atol: float, max_step: float = 0.0,
                 max_num_steps: int = 100_000, linsolver: str | None = None):
        linsolver = linsolver or DEFAULT_LINEAR_SOLVER
        if linsolver not in LINEAR_SOLVERS:
            raise ValueError(f"linsolver must be one of {', '.join(LINEAR_SOLVERS)}, not {linsolver!r}")
        ida = _sksundae_ida()
        self.n, self.linsolver, self.max_num_steps = n, linsolver, max_num_steps
        self._jacobian, self._newton = jacobian, newton
        self._J = np.zeros(jacobian.pattern.nnz)
        self._indptr, self._indices = jacobian.pattern.indptr, jacobian.pattern.indices
        self._singular = False
        # scikit-sundae passes read-only views; the compiled kernels get writable copies, else numba
        # compiles (and caches) a second, read-only variant of each: 40 s more on a first run
        self._residual = residual
        self._in = {name: np.zeros(n) for name in ("y", "yp", "res", "v")}
        options = dict(rtol=rtol, atol=atol, max_step=max_step, max_num_steps=max_num_steps,
                       **self._linear_solver_options(ida, linsolver))
        with warnings.catch_warnings():  # "sparsity" is given for SuperLU_MT, not for scikit-sundae's own Jacobian
            warnings.filterwarnings("ignore", message="Custom sparse Jacobian approximation", category=UserWarning)
            self._ida = ida.IDA(self._residual_writable, **options)
        self.y_view = np.zeros(n)
        self.last_message = ""
        self._status = 0
        self._nfev = self._njev = self._nsteps = 0
        self._tn = -np.inf  # IDA's internal time (the end of its last step)

    def _linear_solver_options(self, ida, linsolver: str) -> dict:
        if linsolver == "sparse":
            return dict(linsolver="sparse", sparsity=self._jacobian.pattern, jacfn=self._jacobian_writable, nthreads=1)
        # the Krylov space rarely needs a second vector (the operator is the preconditioner's matrix)
        return dict(linsolver="gmres", krylov_dim=5, precond=ida.IDAPrecond(self._precond_setup, self._precond_solve),
                    jactimes=ida.IDAJacTimes(None, self._jtimes))

    # -------------------------------------------------------------- callbacks (called by IDA)
    def _writable(self, **arrays) -> tuple:
        """Copies of IDA's read-only arrays in this solver's buffers (a few hundred doubles each)."""
        out = []
        for name, a in arrays.items():
            self._in[name][:] = a
            out.append(self._in[name])
        return tuple(out)

    def _residual_writable(self, t, y, yp, res) -> None:
        self._residual(t, *self._writable(y=y, yp=yp), res)

    def _jacobian_writable(self, t, y, yp, res, cj, JJ) -> None:
        self._jacobian(t, *self._writable(y=y, yp=yp, res=res), cj, JJ)

    def _precond_setup(self, t, y, yp, res, cj) -> None:
        """Evaluate J = dR/dy + cj dR/dy' and factor it (IDA's setup)."""
        self._jacobian_writable(t, y, yp, res, cj, self._J)
        # IDAPrecond's setup returns nothing: a singular J makes the solve return NaN, a recoverable
        # failure after which IDA cuts the step (as the direct path's Jacobian callback returning > 0)
        self._singular = self._newton.factor(self._J, cj) != 0

    def _precond_solve(self, t, y, yp, res, rvec, zvec, cj, delta) -> None:
        """``z = c J_s^-1 r``: the structured LU of the setup's matrix, scaled as :meth:`_jtimes` explains."""
        if self._singular:
            zvec[:] = np.nan
            return
        self._newton.solve(*self._writable(v=rvec), zvec)
        zvec *= self._stale_cj_factor(cj)

    def _stale_cj_factor(self, cj: float) -> float:
        """IDA's correction ``c = 2 / (1 + cj / cj_s)`` for a matrix factored at an earlier ``cj_s``."""
        cj_s = self._newton.cj[0]
        return 2.0 * cj_s / (cj_s + cj)

    def _jtimes(self, t, y, yp, res, v, Jv, cj) -> None:
        """GMRES's operator: ``J_s v / c``, the setup's Jacobian ``J_s`` (the one the preconditioner factored).

        With a direct solver IDA solves ``J_s x = b`` and scales ``x`` by
        ``c = 2 / (1 + cj / cj_s)`` to make up for the ``cj`` of the factored
        matrix being older than the current one (IDA's linear solution
        scaling, on for matrix-based solvers only, and not settable through
        scikit-sundae). Here GMRES solves ``(J_s / c) x = b`` preconditioned by
        ``c J_s^-1``: its first Krylov iteration is exact and gives the same
        ``x = c J_s^-1 b``, with no residual call (a difference quotient of the
        current Jacobian costs one per product). Without ``c`` IDA took 9 %
        fewer steps with 6x the global error on test_energy's conservative run;
        with it, the direct path's 46,091 steps and error.
        """
        _csc_matvec(self._indptr, self._indices, self._J, *self._writable(v=v), Jv)
        Jv /= self._stale_cj_factor(cj)

    # -------------------------------------------------------------- API (as IDASolver)
    def reinit(self, t0: float, y0: np.ndarray, yp0: np.ndarray) -> None:
        """Start (again) from a consistent (t0, y0, y'0); IDA's counters restart from zero."""
        result = self._ida.init_step(float(t0), np.asarray(y0, dtype=float), np.asarray(yp0, dtype=float))
        if self._take(result) < 0:
            raise RuntimeError(f"IDA could not start at t = {t0:g} s: {result.message}")
        self._nsteps, self._tn = 0, float(t0)

    def solve(self, tout: float, one_step: bool = False) -> tuple[int, float]:
        """Advance toward ``tout``; returns (IDA flag, time reached). y is in :attr:`y_view`.

        Steps one at a time (counted) until IDA's internal time reaches
        ``tout``, then interpolates there; ``one_step`` returns after one step.
        scikit-sundae prints SUNDIALS' error messages; they are kept as
        :attr:`last_message` (for the one-line error) instead.
        """
        self.last_message = ""
        printed = io.StringIO()
        with contextlib.redirect_stdout(printed):
            flag, t = self._advance(tout, one_step)
        if flag < 0 and printed.getvalue().strip():
            self.last_message = " ".join(printed.getvalue().split())
        return flag, t

    def _advance(self, tout: float, one_step: bool) -> tuple[int, float]:
        # one step per call: IDA's own limit on the steps of a call never trips, so it is applied here
        first = self._nsteps
        while True:
            if self._nsteps - first >= self.max_num_steps and self._tn < tout:
                self.last_message = f"At t = {self._tn:.9g}, {self.max_num_steps} steps taken before reaching tout."
                return IDA_TOO_MUCH_WORK, self._tn
            if self._tn >= tout and not one_step:  # inside the last step: IDA only interpolates
                return self._take(self._ida.step(tout, method="normal")), tout
            result = self._ida.step(tout, method="onestep")
            flag = self._take(result)
            t = float(np.reshape(result.t, -1)[-1])
            if flag < 0:
                return flag, t
            # after an interpolated return, IDA's first onestep call returns its current time
            # without stepping: count only calls that moved it
            if t != self._tn:
                self._nsteps += 1
                self._tn = t
                if one_step:
                    return flag, t

    def _take(self, result) -> int:
        """Keep a result's state, counters and message; returns its status (IDA's flag)."""
        self.y_view[:] = np.reshape(result.y, -1)
        self._nfev, self._njev = int(result.nfev), int(result.njev)
        self._status = int(result.status)
        if self._status < 0:
            self.last_message = str(result.message)
        return self._status

    def flag_name(self, flag: int) -> str:
        return _FLAG_NAMES.get(flag, f"IDA flag {flag}")

    def counter(self, name: str) -> int:
        """``"NumSteps"`` (counted here), ``"NumResEvals"`` or ``"NumJacEvals"`` (IDA's, from the results)."""
        return {"NumSteps": self._nsteps, "NumResEvals": self._nfev, "NumJacEvals": self._njev}[name]

    def free(self) -> None:
        """Drop the solver (scikit-sundae frees the SUNDIALS objects with it); idempotent."""
        self._ida = None
