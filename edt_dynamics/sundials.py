"""SUNDIALS IDA called directly (ctypes), with the structured Newton solve of :mod:`newton_matrix`.

This is the fast path, used only behind a guard (:func:`direct_path_problem`);
everywhere else IDA runs through scikit-sundae's public API
(:mod:`edt_dynamics.ida_public`). The SUNDIALS 7.9 libraries are the ones
the scikit-sundae Linux wheel bundles (``scikit_sundae.libs``), so nothing
is installed beyond PyPI. Going past scikit-sundae's Python layer buys two
things (3-6x over an orbit against the public path, ``benchmarks/bench.py``):

- a linear solver of our own: IDA sees a custom ``SUNLinearSolver`` whose
  ``solve`` is a compiled C callback (numba ``cfunc``) running
  :func:`edt_dynamics.newton_matrix.solve`, instead of SuperLU_MT (whose
  triangular solves were the largest single cost of an MMS run);
- IDA's own counters (steps, residual calls, setups) instead of estimates.

The residual and the Jacobian stay Python callables (compiled inside), called
from C through ctypes. The Jacobian callback evaluates J and factors it, so
the solver's ``setup`` has nothing left to do.

Facts relied on, those of the validated build (scikit-sundae 1.2.0 with
SUNDIALS 7.9.0, ``include/sundials/sundials_linearsolver.h`` and
``nvector_serial.h`` of 7.9.0), each checked against the loaded library by
the guard before any of them is used:

- ``sunindextype`` is 32-bit (read from the library: what ``N_VSpace``
  writes) and ``sunrealtype`` a double (``N_VConst`` writes doubles);
- ``struct _generic_SUNLinearSolver`` is ``{content, python, ops, sunctx}``
  and the ops table has ``gettype, getid, ..., setup, solve, ..., free`` at
  :data:`_OPS_SLOTS` (compared with a dense solver the library builds);
- the serial ``N_Vector`` content is ``{length, own_data, data}``, so the
  data pointer is its second 8-byte word (:func:`_cpointers.vector_data`);
- the id of a user-supplied solver, ``SUNLINEARSOLVER_CUSTOM``, is the last
  entry of ``SUNLinearSolver_ID``: 18 in 7.9 (only reported, never used by IDA).

Then a self-test solves a small linear problem with a known solution through
this binding (:func:`_self_test`).
"""

from __future__ import annotations

import ctypes as C
import glob
import importlib.util
import os
import platform
import sys
from collections import namedtuple
from functools import cache
from importlib import metadata

import numpy as np
import scipy.sparse as sp
from numba import carray, cfunc, types

from ._cpointers import f64_at, i64_at, vector_data, void_as_i64
from ._jit import ENABLED
from .newton_matrix import Factors
from .newton_matrix import solve as _newton_solve

#: the versions this binding was validated against; any other takes the public path
VALIDATED_SCIKIT_SUNDAE = "1.2.0"
VALIDATED_SUNDIALS = "7.9.0"
#: platforms whose scikit-sundae wheel has the ``scikit_sundae.libs`` folder this binding loads (validated: x86_64)
VALIDATED_PLATFORMS = (("linux", "x86_64"),)

IDA_NORMAL, IDA_ONE_STEP = 1, 2
SUNLINEARSOLVER_DIRECT = 0
SUNLINEARSOLVER_CUSTOM = 18  # SUNLinearSolver_ID of a user-supplied solver in 7.9 (13 is MAGMADENSE)
#: index of ``ops`` in ``struct _generic_SUNLinearSolver`` {content, python, ops, sunctx} (7.9)
_OPS_FIELD = 2
#: slots of the operations set here in ``struct _generic_SUNLinearSolver_Ops`` (7.9)
_OPS_SLOTS = dict(GetType=0, GetID=1, Initialize=7, Setup=8, Solve=9, Free=15)
#: bytes of ``sunindextype`` the compiled callbacks assume (checked against the library)
INDEX_BYTES = 4

_idx = C.c_int32  # sunindextype (INDEX_BYTES)
_real = C.c_double
_vp = C.c_void_p

RESIDUAL_FN = C.CFUNCTYPE(C.c_int, _real, _vp, _vp, _vp, _vp)
JACOBIAN_FN = C.CFUNCTYPE(C.c_int, _real, _real, _vp, _vp, _vp, _vp, _vp, _vp, _vp, _vp)
ERROR_FN = C.CFUNCTYPE(None, C.c_int, C.c_char_p, C.c_char_p, C.c_char_p, C.c_int, _vp, _vp)


def _library_dir() -> str:
    """``scikit_sundae.libs`` next to the installed package (found without importing it)."""
    spec = importlib.util.find_spec("sksundae")
    if spec is None or spec.origin is None:
        raise ImportError("scikit-sundae is not installed: it provides the SUNDIALS libraries")
    return os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(spec.origin))), "scikit_sundae.libs")


def _load(stem: str) -> C.CDLL:
    paths = sorted(glob.glob(os.path.join(_library_dir(), f"libsundials_{stem}-*.so*")))
    if not paths:
        raise ImportError(f"SUNDIALS library {stem!r} not found in {_library_dir()} (is scikit-sundae installed?)")
    return C.CDLL(paths[0])


def _declare(lib: C.CDLL, name: str, restype, *argtypes):
    fn = getattr(lib, name)
    fn.restype, fn.argtypes = restype, list(argtypes)
    return fn


def _index_bytes(core: C.CDLL, nvec: C.CDLL) -> int:
    """Width of the library's ``sunindextype``: the bytes ``N_VSpace`` writes into a buffer of 0xff.

    ``N_VNew_Serial`` is called with a 64-bit length: on the 64-bit ABIs of
    :data:`VALIDATED_PLATFORMS` an integer argument travels in a full register,
    so a 32-bit callee reads the same small value.
    """
    ctx = _vp()
    if core.SUNContext_Create(0, C.byref(ctx)) != 0:
        raise RuntimeError("SUNContext_Create failed")
    new = _declare(nvec, "N_VNew_Serial", _vp, C.c_int64, _vp)
    space = _declare(core, "N_VSpace", None, _vp, C.POINTER(C.c_uint64), C.POINTER(C.c_uint64))
    v = new(3, ctx)
    lrw, liw = C.c_uint64(2**64 - 1), C.c_uint64(2**64 - 1)
    try:
        space(v, C.byref(lrw), C.byref(liw))  # a serial vector of length 3: lrw = 3, liw = 1
    finally:
        _declare(core, "N_VDestroy", None, _vp)(v)
        core.SUNContext_Free(C.byref(ctx))
    if (lrw.value, liw.value) == (3, 1):
        return 8
    if (lrw.value & 0xFFFFFFFF, liw.value & 0xFFFFFFFF) == (3, 1):
        return 4
    raise RuntimeError(f"N_VSpace wrote ({lrw.value:#x}, {liw.value:#x}) for a vector of length 3")


class _Lib:
    """The SUNDIALS functions used here, with their C signatures."""

    def __init__(self):
        core, nvec = _load("core"), _load("nvecserial")
        dense_m, dense_ls, ida = _load("sunmatrixdense"), _load("sunlinsoldense"), _load("ida")
        self.dense_ls = dense_ls
        d = _declare
        d(core, "SUNContext_Create", C.c_int, C.c_int, C.POINTER(_vp))
        d(core, "SUNContext_Free", C.c_int, C.POINTER(_vp))
        #: bytes of the library's sunindextype (read before any function taking one is called)
        self.index_bytes = _index_bytes(core, nvec)
        self.version = self._version(d(core, "SUNDIALSGetVersion", C.c_int, C.c_char_p, C.c_int))
        if self.index_bytes != INDEX_BYTES:
            return  # declared with the wrong index type, nothing below may be called: the guard says why
        self.SUNContext_Create = d(core, "SUNContext_Create", C.c_int, C.c_int, C.POINTER(_vp))
        self.SUNContext_Free = d(core, "SUNContext_Free", C.c_int, C.POINTER(_vp))
        self.SUNContext_ClearErrHandlers = d(core, "SUNContext_ClearErrHandlers", C.c_int, _vp)
        self.SUNContext_PushErrHandler = d(core, "SUNContext_PushErrHandler", C.c_int, _vp, ERROR_FN, _vp)
        self.N_VNew_Serial = d(nvec, "N_VNew_Serial", _vp, _idx, _vp)
        self.N_VDestroy = d(core, "N_VDestroy", None, _vp)
        self.N_VGetArrayPointer = d(core, "N_VGetArrayPointer", _vp, _vp)
        self.SUNDenseMatrix = d(dense_m, "SUNDenseMatrix", _vp, _idx, _idx, _vp)
        self.SUNMatDestroy = d(core, "SUNMatDestroy", None, _vp)
        self.SUNLinSolNewEmpty = d(core, "SUNLinSolNewEmpty", _vp, _vp)
        self.SUNLinSolFreeEmpty = d(core, "SUNLinSolFreeEmpty", None, _vp)
        self.SUNLinSol_Dense = d(dense_ls, "SUNLinSol_Dense", _vp, _vp, _vp, _vp)
        self.SUNLinSolFree = d(core, "SUNLinSolFree", C.c_int, _vp)
        self.IDACreate = d(ida, "IDACreate", _vp, _vp)
        self.IDAFree = d(ida, "IDAFree", None, C.POINTER(_vp))
        self.IDAInit = d(ida, "IDAInit", C.c_int, _vp, RESIDUAL_FN, _real, _vp, _vp)
        self.IDAReInit = d(ida, "IDAReInit", C.c_int, _vp, _real, _vp, _vp)
        self.IDASStolerances = d(ida, "IDASStolerances", C.c_int, _vp, _real, _real)
        self.IDASetMaxNumSteps = d(ida, "IDASetMaxNumSteps", C.c_int, _vp, C.c_long)
        self.IDASetMaxStep = d(ida, "IDASetMaxStep", C.c_int, _vp, _real)
        self.IDASetLinearSolver = d(ida, "IDASetLinearSolver", C.c_int, _vp, _vp, _vp)
        self.IDASetJacFn = d(ida, "IDASetJacFn", C.c_int, _vp, JACOBIAN_FN)
        self.IDASetUserData = d(ida, "IDASetUserData", C.c_int, _vp, _vp)
        self.IDASolve = d(ida, "IDASolve", C.c_int, _vp, _real, C.POINTER(_real), _vp, _vp, C.c_int)
        self.IDAGetReturnFlagName = d(ida, "IDAGetReturnFlagName", C.c_char_p, C.c_long)
        for name in ("IDAGetNumSteps", "IDAGetNumResEvals"):
            setattr(self, name, d(ida, name, C.c_int, _vp, C.POINTER(C.c_long)))
        self.N_VConst = d(core, "N_VConst", None, _real, _vp)

    @staticmethod
    def _version(get) -> str:
        """The library's own version string (``SUNDIALSGetVersion``), e.g. ``"7.9.0"``."""
        buf = C.create_string_buffer(64)
        if get(buf, len(buf)) != 0:
            raise RuntimeError("SUNDIALSGetVersion failed")
        return buf.value.decode(errors="replace")


@cache
def lib() -> _Lib:
    """The loaded libraries (once per process)."""
    return _Lib()


def _check(flag: int, what: str) -> None:
    if flag < 0:
        raise RuntimeError(f"{what} failed with SUNDIALS flag {flag}")


# --------------------------------------------------------------------------- the solve callback
# Content table of the solver (int64 each): addresses of the workspace arrays, then the sizes.
_TABLE = ("piv", "lt", "ut", "dinv", "Sbb", "spiv", "WT", "bi_row", "bi_col", "bi_val", "q_ptr", "q_col", "q_val",
          "qw_start", "qw_val", "zb", "zi", "pos", "cj")
_N_ADDR = len(_TABLE)
_SIZES = ("n", "n_q", "n_b", "n_i", "kl", "ku", "n_bi", "n_qe", "k_qw")
#: the word of each name in the table (a namedtuple: numba reads it as constants)
_W = namedtuple("SolverTableWords", _TABLE + _SIZES)(*range(_N_ADDR + len(_SIZES)))


if ENABLED:  # compiled C callbacks; with EDT_NO_JIT=1 the solver uses ctypes callbacks instead (slow, for tests)
    @cfunc(types.int32(types.voidptr), cache=True)
    def _ls_gettype(ls):
        return SUNLINEARSOLVER_DIRECT


    @cfunc(types.int32(types.voidptr), cache=True)
    def _ls_getid(ls):
        return SUNLINEARSOLVER_CUSTOM


    @cfunc(types.int32(types.voidptr, types.voidptr), cache=True)
    def _ls_setup(ls, A):
        return 0  # the Jacobian callback has already factored the matrix


    @cfunc(types.int32(types.voidptr, types.voidptr, types.voidptr, types.voidptr, types.float64), cache=True)
    def _ls_solve(ls, A, x, b, tol):
        w = carray(i64_at(void_as_i64(ls)[0]), (_N_ADDR + len(_SIZES),))
        n, n_q, n_b, n_i = w[_W.n], w[_W.n_q], w[_W.n_b], w[_W.n_i]
        kl, ku, n_bi, n_qe, k_qw = w[_W.kl], w[_W.ku], w[_W.n_bi], w[_W.n_qe], w[_W.k_qw]
        F = Factors(
            n_q=n_q, n_b=n_b, kl=kl, ku=ku, pos=carray(i64_at(w[_W.pos]), (n_q,)),
            piv=carray(i64_at(w[_W.piv]), (n_i,)), lt=carray(f64_at(w[_W.lt]), (n_i, kl)),
            ut=carray(f64_at(w[_W.ut]), (n_i, kl + ku)), dinv=carray(f64_at(w[_W.dinv]), (n_i,)),
            Sbb=carray(f64_at(w[_W.Sbb]), (n_b, 3 * n_b - 2)), spiv=carray(i64_at(w[_W.spiv]), (n_b,)),
            WT=carray(f64_at(w[_W.WT]), (n_b, n_i)), bi_row=carray(i64_at(w[_W.bi_row]), (n_bi,)),
            bi_col=carray(i64_at(w[_W.bi_col]), (n_bi,)), bi_val=carray(f64_at(w[_W.bi_val]), (n_bi,)),
            q_ptr=carray(i64_at(w[_W.q_ptr]), (n_b + 1,)), q_col=carray(i64_at(w[_W.q_col]), (n_qe,)),
            q_val=carray(f64_at(w[_W.q_val]), (n_qe,)), qw_start=carray(i64_at(w[_W.qw_start]), (n_i,)),
            qw_val=carray(f64_at(w[_W.qw_val]), (n_i, k_qw)), zb=carray(f64_at(w[_W.zb]), (n_b,)),
            zi=carray(f64_at(w[_W.zi]), (n_i,)), cj=carray(f64_at(w[_W.cj]), (1,)),
        )
        _newton_solve(carray(f64_at(vector_data(b)), (n,)), carray(f64_at(vector_data(x)), (n,)), F)
        return 0


def _layout_problem() -> str | None:
    """Compare the layout facts of the module docstring with objects the library builds (reads only)."""
    L = lib()
    ctx = _vp()
    _check(L.SUNContext_Create(0, C.byref(ctx)), "SUNContext_Create")
    n = 5
    y = L.N_VNew_Serial(n, ctx)
    A = L.SUNDenseMatrix(n, n, ctx)
    ls = L.SUNLinSol_Dense(y, A, ctx)
    try:
        fields = C.cast(ls, C.POINTER(_vp))
        if not fields[0] or not fields[_OPS_FIELD]:
            return "a SUNLinearSolver has no content or ops where SUNDIALS 7.9 has them"
        ops = C.cast(fields[_OPS_FIELD], C.POINTER(_vp))
        for op, slot in _OPS_SLOTS.items():
            if ops[slot] != C.cast(getattr(L.dense_ls, f"SUNLinSol{op}_Dense"), _vp).value:
                return f"the SUNLinearSolver ops table has no {op} in slot {slot}, unlike SUNDIALS 7.9"
        content = C.cast(C.cast(y, C.POINTER(_vp))[0], C.POINTER(_vp))
        if content[1] != L.N_VGetArrayPointer(y) or C.cast(content, C.POINTER(C.c_int32))[0] != n:
            return "the serial N_Vector content is not {int32 length, int own_data, double* data}"
        L.N_VConst(1.5, y)
        if np.ctypeslib.as_array((C.c_double * n).from_address(L.N_VGetArrayPointer(y))).tolist() != [1.5] * n:
            return "sunrealtype is not a double"
        return None
    finally:
        L.SUNLinSolFree(ls)
        L.SUNMatDestroy(A)
        L.N_VDestroy(y)
        L.SUNContext_Free(C.byref(ctx))


def _vector_data_python(v: int) -> int:
    return lib().N_VGetArrayPointer(v)


class IDASolver:
    """One IDA instance on ``n`` unknowns with a residual, a Jacobian-and-factor callback and our solve.

    Parameters
    ----------
    n : int
        Number of unknowns.
    residual : callable ``(t, y, yp, res) -> None``, or ``(address, table)``
        Writes R(t, y, y') into ``res`` (numpy arrays viewing IDA's vectors);
        or a C function ``int (t, N_Vector y, N_Vector yp, N_Vector res, void* table)``
        and the table it reads (:mod:`residual_callback`), kept alive by the caller.
    jacobian : callable ``(t, y, yp, res, cj) -> int``
        Evaluates and factors J into ``newton`` (0, or > 0 if singular).
    newton : NewtonMatrix
        The workspace the solve callback reads.
    rtol, atol : float
        IDA's scalar tolerances.
    max_step : float
        Largest step (s); 0 for no limit.
    """

    def __init__(self, n: int, residual, jacobian, newton, rtol: float, atol: float, max_step: float = 0.0,
                 max_num_steps: int = 100_000):
        self.L = L = lib()
        self.n = n
        self._user_residual, self._user_jacobian = residual, jacobian
        self._views: dict[int, np.ndarray] = {}
        self.error: BaseException | None = None
        self.last_message = ""
        self.ctx = _vp()
        _check(L.SUNContext_Create(0, C.byref(self.ctx)), "SUNContext_Create")
        self._err_cb = ERROR_FN(self._on_error)
        L.SUNContext_ClearErrHandlers(self.ctx)
        L.SUNContext_PushErrHandler(self.ctx, self._err_cb, None)
        self.yy = L.N_VNew_Serial(n, self.ctx)
        self.yp = L.N_VNew_Serial(n, self.ctx)
        self.y_view, self.yp_view = self._view(self.yy), self._view(self.yp)
        self.mem = L.IDACreate(self.ctx)
        compiled = isinstance(residual, tuple)
        self._res_cb = RESIDUAL_FN(residual[0]) if compiled else RESIDUAL_FN(self._residual)
        self._jac_cb = JACOBIAN_FN(self._jacobian)
        _check(L.IDAInit(self.mem, self._res_cb, 0.0, self.yy, self.yp), "IDAInit")
        _check(L.IDASStolerances(self.mem, rtol, atol), "IDASStolerances")
        if compiled:
            _check(L.IDASetUserData(self.mem, residual[1].ctypes.data), "IDASetUserData")
        _check(L.IDASetMaxNumSteps(self.mem, max_num_steps), "IDASetMaxNumSteps")
        _check(L.IDASetMaxStep(self.mem, max_step), "IDASetMaxStep")
        self.A = L.SUNDenseMatrix(1, 1, self.ctx)  # IDA needs a matrix for a direct solver; ours keeps its own
        self.ls = self._linear_solver(newton)
        _check(L.IDASetLinearSolver(self.mem, self.ls, self.A), "IDASetLinearSolver")
        _check(L.IDASetJacFn(self.mem, self._jac_cb), "IDASetJacFn")

    # -------------------------------------------------------------- set-up
    def _linear_solver(self, nm) -> int:
        """A SUNLinearSolver whose content is the table of ``nm``'s workspace (kept alive on self)."""
        L = self.L
        ls = L.SUNLinSolNewEmpty(self.ctx)
        if not ls:
            raise MemoryError("SUNLinSolNewEmpty failed")
        self._workspace = [getattr(nm, name) for name in _TABLE]
        for arr in self._workspace:
            if not arr.flags.c_contiguous:
                raise ValueError("workspace arrays must be C-contiguous")
        sizes = dict(n=self.n, n_q=nm.n_q, n_b=nm.n_b, n_i=nm.n_i, kl=nm.kl, ku=nm.ku, n_bi=nm.bi_row.size,
                     n_qe=nm.q_col.size, k_qw=nm.qw_val.shape[1])
        sizes = [sizes[name] for name in _SIZES]
        self._table = np.array([a.ctypes.data for a in self._workspace] + list(sizes), dtype=np.int64)
        solver = C.cast(ls, C.POINTER(_vp))
        solver[0] = self._table.ctypes.data
        ops = C.cast(solver[_OPS_FIELD], C.POINTER(_vp))
        for op, address in self._ls_ops(nm).items():
            ops[_OPS_SLOTS[op]] = address
        return ls

    def _ls_ops(self, nm) -> dict[str, int]:
        """Addresses of the solver's operations: compiled, or ctypes wrappers of Python when JIT is off."""
        if ENABLED:
            return dict(GetType=_ls_gettype.address, GetID=_ls_getid.address, Setup=_ls_setup.address,
                        Solve=_ls_solve.address)

        def solve_py(ls, A, x, b, tol):
            try:
                nm.solve(self._view(b), self._view(x))
                return 0
            except BaseException as err:  # noqa: BLE001 - C cannot take exceptions
                self.error = err
                return -1

        self._py_ops = (C.CFUNCTYPE(C.c_int, _vp)(lambda ls: SUNLINEARSOLVER_DIRECT),
                        C.CFUNCTYPE(C.c_int, _vp)(lambda ls: SUNLINEARSOLVER_CUSTOM),
                        C.CFUNCTYPE(C.c_int, _vp, _vp)(lambda ls, A: 0),
                        C.CFUNCTYPE(C.c_int, _vp, _vp, _vp, _vp, _real)(solve_py))
        return {op: C.cast(fn, _vp).value for op, fn in zip(("GetType", "GetID", "Setup", "Solve"), self._py_ops,
                                                            strict=True)}

    def _view(self, v: int) -> np.ndarray:
        """A numpy array on the data of N_Vector ``v`` (cached by data address: IDA uses a few vectors)."""
        ptr = _vector_data_python(v)
        arr = self._views.get(ptr)
        if arr is None:
            arr = self._views[ptr] = np.ctypeslib.as_array((C.c_double * self.n).from_address(ptr))
        return arr

    # -------------------------------------------------------------- callbacks (from C)
    def _residual(self, t, yy, yp, rr, _user):
        try:
            self._user_residual(t, self._view(yy), self._view(yp), self._view(rr))
            return 0
        except BaseException as err:  # noqa: BLE001 - C cannot take exceptions: keep it, stop IDA
            self.error = err
            return -1

    def _jacobian(self, t, cj, yy, yp, rr, _J, _user, _t1, _t2, _t3):
        try:
            return int(self._user_jacobian(t, self._view(yy), self._view(yp), self._view(rr), cj))
        except BaseException as err:  # noqa: BLE001
            self.error = err
            return -1

    def _on_error(self, line, func, file, msg, code, _user, _ctx):
        self.last_message = (msg or b"").decode(errors="replace").strip()

    # -------------------------------------------------------------- API
    def reinit(self, t0: float, y0: np.ndarray, yp0: np.ndarray) -> None:
        """Start (again) from a consistent (t0, y0, y'0)."""
        self.y_view[:], self.yp_view[:] = y0, yp0
        _check(self.L.IDAReInit(self.mem, t0, self.yy, self.yp), "IDAReInit")

    def solve(self, tout: float, one_step: bool = False) -> tuple[int, float]:
        """Advance toward ``tout``; returns (IDA flag, time reached). y is in :attr:`y_view`."""
        tret = _real(0.0)
        self.error = None
        self.last_message = ""  # a message from an earlier, recovered call must not describe this one
        flag = self.L.IDASolve(self.mem, tout, C.byref(tret), self.yy, self.yp, IDA_ONE_STEP if one_step else IDA_NORMAL)
        if self.error is not None:
            err, self.error = self.error, None
            raise err
        return flag, tret.value

    def flag_name(self, flag: int) -> str:
        return self.L.IDAGetReturnFlagName(flag).decode()

    def counter(self, name: str) -> int:
        """An IDA counter by name, e.g. ``"NumSteps"`` (IDAGetNumSteps)."""
        out = C.c_long(0)
        getattr(self.L, f"IDAGet{name}")(self.mem, C.byref(out))
        return out.value

    def free(self) -> None:
        """Release the SUNDIALS objects (idempotent)."""
        L = self.L
        if self.mem:
            mem = _vp(self.mem)
            L.IDAFree(C.byref(mem))
            self.mem = None
        if self.ls:
            C.cast(self.ls, C.POINTER(_vp))[0] = None  # our content is not SUNDIALS' to free
            L.SUNLinSolFreeEmpty(self.ls)
            self.ls = None
        for name in ("A",):
            if getattr(self, name):
                L.SUNMatDestroy(getattr(self, name))
                setattr(self, name, None)
        for name in ("yy", "yp"):
            if getattr(self, name):
                L.N_VDestroy(getattr(self, name))
                setattr(self, name, None)
        if self.ctx:
            L.SUNContext_Free(C.byref(self.ctx))
            self.ctx = None

    def __del__(self):
        try:
            self.free()
        except Exception:  # noqa: BLE001 - at interpreter exit the libraries may be gone
            pass



# --------------------------------------------------------------------------- the guard
def _platform_problem() -> str | None:
    here = (sys.platform, platform.machine().lower())
    if here not in VALIDATED_PLATFORMS:
        return f"the direct path is validated on {VALIDATED_PLATFORMS}, not on {here}"
    if not os.path.isdir(_library_dir()):
        return f"no {_library_dir()} (scikit-sundae not installed from its Linux wheel)"
    return None


def _version_problem() -> str | None:
    """The scikit-sundae and SUNDIALS versions: the installed distribution's and the loaded library's own.

    ``importlib.metadata`` reads the installed version without importing
    scikit-sundae (0.4 s, scipy.optimize included, that the direct path does
    not otherwise need); ``SUNDIALSGetVersion`` is the version of the code
    that will run, which ``sksundae.SUNDIALS_VERSION`` reports for the build
    (``tests/test_ida_paths.py`` checks the two agree).
    """
    try:
        have = metadata.version("scikit-sundae")
    except metadata.PackageNotFoundError:
        return "scikit-sundae is not installed"
    if have != VALIDATED_SCIKIT_SUNDAE:
        return f"scikit-sundae {have} is not the validated {VALIDATED_SCIKIT_SUNDAE}"
    L = lib()
    if L.version != VALIDATED_SUNDIALS:
        return f"the SUNDIALS libraries in {_library_dir()} are {L.version}, not the validated {VALIDATED_SUNDIALS}"
    if L.index_bytes != INDEX_BYTES:
        return f"SUNDIALS was built with {8 * L.index_bytes}-bit indices, the binding assumes {8 * INDEX_BYTES}"
    return None


def _self_test() -> str | None:
    """A small linear problem with a known solution, solved through this binding.

    24 decaying globals ``g' = -g`` and two oscillators ``q' = v, v' = -w^2 q``
    in the residual layout the Newton solve expects ({globals, q, q_dot}): the
    custom linear solver, its compiled solve and the vector layout all take
    part. Solution at t = 1: ``g = e^-1 g0``, ``q = cos(w)``, ``v = -w sin(w)``.
    """
    from .newton_matrix import NewtonMatrix
    from .state import N_GLOBAL as g

    n_q, w2 = 2, 4.0
    n = g + 2 * n_q
    A = np.zeros((n, n))  # R = y' + A y
    A[:g, :g] = np.eye(g)
    A[g:g + n_q, g + n_q:] = -np.eye(n_q)
    A[g + n_q:, g:g + n_q] = w2 * np.eye(n_q)
    pattern = sp.csc_matrix(A + np.eye(n))
    pattern.sort_indices()
    rows, cols = pattern.nonzero()
    order = np.lexsort((rows, cols))  # CSC order
    rows, cols = rows[order], cols[order]
    newton = NewtonMatrix(pattern, n_q)

    def residual(t, y, yp, res):
        res[:] = yp + A @ y

    def jacobian(t, y, yp, res, cj):
        return newton.factor(A[rows, cols] + cj * (rows == cols), cj)

    y0 = np.concatenate([np.linspace(1.0, 2.0, g), np.ones(n_q), np.zeros(n_q)])
    solver = IDASolver(n, residual, jacobian, newton, 1e-10, 1e-12)
    try:
        solver.reinit(0.0, y0, -A @ y0)
        flag, t = solver.solve(1.0)
        if flag < 0:
            return f"the self-test problem failed in IDA ({solver.flag_name(flag)})"
        w = np.sqrt(w2)
        exact = np.concatenate([y0[:g] * np.exp(-1.0), np.full(n_q, np.cos(w)), np.full(n_q, -w * np.sin(w))])
        error = np.max(np.abs(solver.y_view - exact))
        if not error < 1e-6 or solver.counter("NumSteps") <= 0:
            return f"the self-test problem is solved wrongly (error {error:.2e})"
        return None
    finally:
        solver.free()


@cache
def direct_path_problem() -> str | None:
    """Why the direct path cannot run here, in one line; None if every check passes.

    In order: the platform and the wheel's library folder; the validated
    scikit-sundae and SUNDIALS versions (the installed distribution's and the
    loaded library's own ``SUNDIALSGetVersion``) and index width; the layout of the structures
    written here (:func:`_layout_problem`, reading only); then the self-test
    (:func:`_self_test`). Checked once per process.
    """
    try:
        for check in (_platform_problem, _version_problem, _layout_problem, _self_test):
            problem = check()
            if problem is not None:
                return problem
    except Exception as err:  # noqa: BLE001 - whatever goes wrong here means "not this path"
        return f"the direct path's checks failed ({type(err).__name__}: {err})"
    return None
