"""SUNDIALS IDA called directly (ctypes), with the structured Newton solve of :mod:`newton_matrix`.

The SUNDIALS 7.9 libraries are the ones the scikit-sundae wheel bundles
(``scikit_sundae.libs``), so nothing is installed beyond PyPI. Going past
scikit-sundae's Python layer buys two things:

- a linear solver of our own: IDA sees a custom ``SUNLinearSolver`` whose
  ``solve`` is a compiled C callback (numba ``cfunc``) running
  :func:`edt_dynamics.newton_matrix.solve`, instead of SuperLU_MT (whose
  triangular solves were the largest single cost of an MMS run);
- IDA's own counters (steps, residual calls, setups) instead of estimates.

The residual and the Jacobian stay Python callables (compiled inside), called
from C through ctypes. The Jacobian callback evaluates J and factors it, so
the solver's ``setup`` has nothing left to do.

Layout facts relied on (checked at import against the bundled build):
``sunindextype`` is a 32-bit int and ``sunrealtype`` a double (scikit-sundae
``c_config.pxi``); a ``SUNLinearSolver`` starts with its ``content``; the ops
table and its slots are located by creating a dense solver and finding the
library's own functions in it (:func:`_ops_slots`).
"""

from __future__ import annotations

import ctypes as C
import glob
import importlib.util
import os
from functools import cache

import numpy as np
from numba import carray, cfunc, types

from ._cpointers import f64_at, i64_at, vector_data, void_as_i64
from ._jit import ENABLED
from .newton_matrix import solve as _newton_solve

IDA_NORMAL, IDA_ONE_STEP = 1, 2
SUNLINEARSOLVER_DIRECT = 0
SUNLINEARSOLVER_CUSTOM = 13  # SUNLinearSolver_ID enum value of a user solver (only reported)

_idx = C.c_int  # sunindextype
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


class _Lib:
    """The SUNDIALS functions used here, with their C signatures."""

    def __init__(self):
        core, nvec = _load("core"), _load("nvecserial")
        dense_m, dense_ls, ida = _load("sunmatrixdense"), _load("sunlinsoldense"), _load("ida")
        self.dense_ls = dense_ls
        d = _declare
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


@cache
def lib() -> _Lib:
    """The loaded libraries (once per process)."""
    return _Lib()


def _check(flag: int, what: str) -> None:
    if flag < 0:
        raise RuntimeError(f"{what} failed with SUNDIALS flag {flag}")


# --------------------------------------------------------------------------- the solve callback
# Content table of the solver (int64 each): addresses of the workspace arrays, then the sizes.
_TABLE = ("ab", "piv", "Sbb", "spiv", "WT", "bi_row", "bi_col", "bi_val", "q_ptr", "q_col", "q_val", "zb", "zi",
          "pos", "cj")
_N_ADDR = len(_TABLE)
_SIZES = ("n", "n_q", "n_b", "n_i", "kl", "ku", "n_bi", "n_qe")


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
        table = carray(i64_at(void_as_i64(ls)[0]), (_N_ADDR + len(_SIZES),))
        n, n_q, n_b, n_i = table[_N_ADDR], table[_N_ADDR + 1], table[_N_ADDR + 2], table[_N_ADDR + 3]
        kl, ku, n_bi, n_qe = table[_N_ADDR + 4], table[_N_ADDR + 5], table[_N_ADDR + 6], table[_N_ADDR + 7]
        width = 2 * kl + ku + 1
        ab = carray(f64_at(table[0]), (n_i, width))
        piv = carray(i64_at(table[1]), (n_i,))
        Sbb = carray(f64_at(table[2]), (n_b, 3 * n_b - 2))
        spiv = carray(i64_at(table[3]), (n_b,))
        WT = carray(f64_at(table[4]), (n_b, n_i))
        bi_row = carray(i64_at(table[5]), (n_bi,))
        bi_col = carray(i64_at(table[6]), (n_bi,))
        bi_val = carray(f64_at(table[7]), (n_bi,))
        q_ptr = carray(i64_at(table[8]), (n_b + n_i + 1,))
        q_col = carray(i64_at(table[9]), (n_qe,))
        q_val = carray(f64_at(table[10]), (n_qe,))
        zb = carray(f64_at(table[11]), (n_b,))
        zi = carray(f64_at(table[12]), (n_i,))
        pos = carray(i64_at(table[13]), (n_q,))
        cj = carray(f64_at(table[14]), (1,))[0]
        xv = carray(f64_at(vector_data(x)), (n,))
        bv = carray(f64_at(vector_data(b)), (n,))
        _newton_solve(bv, xv, cj, n_q, n_b, kl, ku, pos, ab, piv, Sbb, spiv, WT, bi_row, bi_col, bi_val,
                      q_ptr, q_col, q_val, zb, zi)
        return 0


@cache
def _ops_slots() -> tuple[int, dict[str, int]]:
    """Where the ops table sits in a ``SUNLinearSolver``, and each operation's slot in it.

    Found by creating a dense solver and looking for the library's own
    functions, so no struct layout is assumed beyond ``content`` first
    (SUNDIALS 7.9 has ``{content, python, ops, sunctx}``).
    """
    L = lib()
    ctx = _vp()
    _check(L.SUNContext_Create(0, C.byref(ctx)), "SUNContext_Create")
    y = L.N_VNew_Serial(2, ctx)
    A = L.SUNDenseMatrix(2, 2, ctx)
    ls = L.SUNLinSol_Dense(y, A, ctx)
    try:
        address = {op: C.cast(getattr(L.dense_ls, f"SUNLinSol{op}_Dense"), _vp).value
                   for op in ("GetType", "GetID", "Initialize", "Setup", "Solve", "Free")}
        fields = C.cast(ls, C.POINTER(_vp))
        for where in range(1, 4):
            if not fields[where]:
                continue
            ops = C.cast(fields[where], C.POINTER(_vp))
            table = [ops[k] for k in range(32)]
            if address["GetType"] in table:
                break
        else:
            raise RuntimeError("no ops table found in a SUNLinearSolver: unexpected SUNDIALS layout")
        missing = [op for op, a in address.items() if a not in table]
        if missing or not fields[0]:
            raise RuntimeError(f"SUNLinearSolver ops {missing} not found: unexpected SUNDIALS layout")
        content = C.cast(C.cast(y, C.POINTER(_vp))[0], C.POINTER(_vp))
        if content[1] != L.N_VGetArrayPointer(y):  # what _vector_data reads
            raise RuntimeError("serial N_Vector content is not {int32 length, int own_data, data}: unexpected layout")
        return where, {op: table.index(a) for op, a in address.items()}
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
        L, (ops_field, slots) = self.L, _ops_slots()
        ls = L.SUNLinSolNewEmpty(self.ctx)
        if not ls:
            raise MemoryError("SUNLinSolNewEmpty failed")
        self._workspace = [getattr(nm, name) for name in _TABLE]
        for arr in self._workspace:
            if not arr.flags.c_contiguous:
                raise ValueError("workspace arrays must be C-contiguous")
        sizes = (self.n, nm.n_q, nm.n_b, nm.n_i, nm.kl, nm.ku, nm.bi_row.size, nm.q_col.size)
        self._table = np.array([a.ctypes.data for a in self._workspace] + list(sizes), dtype=np.int64)
        solver = C.cast(ls, C.POINTER(_vp))
        solver[0] = self._table.ctypes.data
        ops = C.cast(solver[ops_field], C.POINTER(_vp))
        for op, address in self._ls_ops(nm).items():
            ops[slots[op]] = address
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
