"""The direct IDA binding: the structured Newton solve, the compiled residual callback, IDA's counters, the guard.

Tests that build an integrator here force the direct path (``EDT_IDA_PATH=direct``), so they test it
even when the suite runs with the public path forced; tests of both paths are in test_ida_paths.py.
"""

from __future__ import annotations

import ctypes as C

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import spsolve

from edt_dynamics import residual_callback as RC
from edt_dynamics import state as S
from edt_dynamics.mms.manufactured import ManufacturedForcing, amm_solution, fem_solution
from edt_dynamics.mms.study import mms_config
from edt_dynamics.model import EDTModel
from edt_dynamics.newton_matrix import NewtonMatrix, band_lu, band_solve
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.simulation import Simulation
from edt_dynamics.sundials import lib

AMM = {"method": "amm", "transverse_modes": 8, "longitudinal_modes": 6}


@pytest.fixture
def direct(monkeypatch):
    """Integrators built in the test take the direct path (and fail if its guard does not pass)."""
    monkeypatch.setenv("EDT_IDA_PATH", "direct")


def _newton_like(pattern: sp.csc_matrix, n_q: int, cj: float, rng) -> np.ndarray:
    """Random CSC data on ``pattern`` with the exact ``q' - q_dot`` rows [0, cj I, -I] of IDA's J."""
    g = S.N_GLOBAL
    J = sp.csc_matrix((rng.standard_normal(pattern.nnz), pattern.indices, pattern.indptr), shape=pattern.shape)
    rows = J.indices
    cols = np.repeat(np.arange(J.shape[1]), np.diff(J.indptr))
    q_rows = (rows >= g) & (rows < g + n_q)
    J.data[q_rows] = 0.0
    J.data[q_rows & (cols == rows)] = cj
    J.data[q_rows & (cols == rows + n_q)] = -1.0
    diag = (rows == cols) & ~q_rows
    J.data[diag] += 30.0  # keep it comfortably non-singular
    return J.data


@pytest.mark.parametrize("disc", [{"num_elements": 2}, {"num_elements": 8}, {"num_elements": 32}, AMM],
                         ids=["fem2", "fem8", "fem32", "amm"])
def test_newton_matrix_solves_like_a_general_sparse_lu(disc):
    model = EDTModel(SimulationConfig().replace(discretization=disc))
    nm = NewtonMatrix(model.jacobian_sparsity(), model.tether.n_q)
    rng = np.random.default_rng(7)
    cj = 512.0
    data = _newton_like(nm.pattern, model.tether.n_q, cj, rng)
    assert nm.factor(data, cj) == 0
    J = sp.csc_matrix((data, nm.pattern.indices, nm.pattern.indptr), shape=nm.pattern.shape)
    b = rng.standard_normal(J.shape[0])
    expected = spsolve(J, b)
    x = nm.solve(b)
    assert np.max(np.abs(x - expected)) <= 1e-11 * np.max(np.abs(expected))
    in_place = b.copy()
    nm.solve(in_place, in_place)
    np.testing.assert_array_equal(in_place, x)


@pytest.mark.parametrize("coupling", ["consistent", "paper"])
def test_fem_newton_matrix_is_a_narrow_band_with_a_small_border(coupling):
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 32},
                                                model={"end_coupling": coupling}))
    nm = NewtonMatrix(model.jacobian_sparsity(), model.tether.n_q, model.border_coordinates)
    # consistent: the tip coordinate joins the 24 globals in the border; paper: the end-tension coordinates
    if coupling == "consistent":
        assert nm.n_b == S.N_GLOBAL + 1
    else:
        assert S.N_GLOBAL < nm.n_b <= S.N_GLOBAL + 12
    assert nm.n_i == model.tether.n_q - (nm.n_b - S.N_GLOBAL)
    assert max(nm.kl, nm.ku) <= 16  # the rest is a band


def test_without_the_tip_in_the_border_the_consistent_band_spans_the_tether():
    """Why EDTModel.border_coordinates exists: the tip row couples to both end elements."""
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 32}))
    assert max(NewtonMatrix(model.jacobian_sparsity(), model.tether.n_q).kl, 0) > 16


def test_band_lu_pivots():
    """A band matrix with zeros on the diagonal needs row interchanges; the fill must fit the storage."""
    rng = np.random.default_rng(3)
    n, kl, ku = 40, 3, 2
    A = np.zeros((n, n))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            A[i, j] = rng.standard_normal()
        A[i, i] = 0.0
    ab = np.zeros((n, 2 * kl + ku + 1))
    for i in range(n):
        for j in range(max(0, i - kl), min(n, i + ku + 1)):
            ab[i, j - i + kl] = A[i, j]
    piv = np.zeros(n, dtype=np.int64)
    assert band_lu(ab, kl, ku, piv) == 0
    assert np.any(piv != np.arange(n))
    b = rng.standard_normal(n)
    x = b.copy()
    band_solve(ab, kl, ku, piv, x)
    np.testing.assert_allclose(A @ x, b, rtol=0, atol=1e-10 * np.abs(b).max())


def test_band_lu_reports_a_singular_matrix():
    ab = np.zeros((3, 3))
    ab[:, 1] = [1.0, 0.0, 1.0]
    assert band_lu(ab, 1, 0, np.zeros(3, dtype=np.int64)) == 2
    ab = np.zeros((3, 3))
    ab[:, 1] = [1.0, np.nan, 1.0]  # a NaN pivot is singular too, not a silent NaN solution
    assert band_lu(ab, 1, 0, np.zeros(3, dtype=np.int64)) == 2


def _call_c_residual(address, table, t, y, yp):
    """Call the compiled residual through real N_Vectors, as IDA does."""
    L = lib()
    ctx = C.c_void_p()
    assert L.SUNContext_Create(0, C.byref(ctx)) == 0
    vecs = [L.N_VNew_Serial(y.size, ctx) for _ in range(3)]
    views = [np.ctypeslib.as_array((C.c_double * y.size).from_address(L.N_VGetArrayPointer(v))) for v in vecs]
    views[0][:], views[1][:], views[2][:] = y, yp, np.nan
    fn = C.CFUNCTYPE(C.c_int, C.c_double, C.c_void_p, C.c_void_p, C.c_void_p, C.c_void_p)(address)
    assert fn(t, vecs[0], vecs[1], vecs[2], table.ctypes.data) == 0
    out = views[2].copy()
    for v in vecs:
        L.N_VDestroy(v)
    L.SUNContext_Free(C.byref(ctx))
    return out


@pytest.mark.parametrize("case", ["physical", "fem-mms", "amm-mms", "current"])
def test_compiled_residual_is_the_python_residual_bit_for_bit(case):
    if case in ("physical", "current"):
        model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 6}))
        y0 = Simulation(model.config).y
    else:
        cfg = mms_config(num_elements=5) if case == "fem-mms" else mms_config(
            SimulationConfig().replace(orbit={"eccentricity": 0.01}, discretization={**AMM, "quadrature": "gauss"}))
        solution = (fem_solution if case == "fem-mms" else amm_solution)(cfg)
        model = EDTModel(cfg, ManufacturedForcing(solution))
        y0 = solution.initial_state(model)
    address, table, keep = RC.residual_table(model)
    if case == "current":  # a new current command: the integrator repacks the table at its restart
        model.current = model.current - 1.25
        keep = RC.repack(model, table)
    rng = np.random.default_rng(11)
    for _ in range(3):
        y = y0 * (1 + 1e-3 * rng.standard_normal(y0.size))
        yp = rng.standard_normal(y0.size)
        t = float(rng.uniform(0, 6))
        expected = np.zeros_like(y)
        model.residual(t, y, yp, expected)
        np.testing.assert_array_equal(_call_c_residual(address, table, t, y, yp), expected)
    assert keep


def test_a_forcing_that_overrides_its_evaluation_keeps_the_python_residual():
    class Scaled(ManufacturedForcing):
        def __call__(self, t, model, y):
            f_T, f_L = super().__call__(t, model, y)
            return 2.0 * f_T, f_L

    cfg = mms_config(num_elements=2)
    solution = fem_solution(cfg)
    assert RC.residual_table(EDTModel(cfg, ManufacturedForcing(solution))) is not None
    assert RC.residual_table(EDTModel(cfg, Scaled(solution))) is None


def test_compiled_and_python_callbacks_take_the_same_steps(monkeypatch, direct):
    cfg = SimulationConfig().replace(discretization={"num_elements": 4})
    fast = Simulation(cfg)
    y_fast = fast.advance(30.0)
    monkeypatch.setattr("edt_dynamics.residual_callback.residual_table", lambda model: None)
    slow = Simulation(cfg)
    assert slow.integrator._residual_c is None
    y_slow = slow.advance(30.0)
    np.testing.assert_array_equal(y_fast, y_slow)
    assert fast.integrator.work.nsteps == slow.integrator.work.nsteps
    assert fast.integrator.work.nfev == slow.integrator.work.nfev  # IDA's count + ours = the Python count


def test_border_and_band_reorders_a_scrambled_band_and_keeps_a_banded_order():
    from edt_dynamics.newton_matrix import _border_and_band

    n = 60
    rows = np.concatenate([np.arange(n), np.arange(n - 1), np.arange(1, n), np.zeros(n, dtype=int)])
    cols = np.concatenate([np.arange(n), np.arange(1, n), np.arange(n - 1), np.arange(n)])  # tridiagonal + a dense row
    none = np.zeros(0, dtype=np.int64)
    border, order = _border_and_band(rows, cols, n, none)
    assert border.tolist() == [0]
    np.testing.assert_array_equal(order, np.arange(1, n))  # already banded: kept
    perm = np.random.default_rng(5).permutation(n)
    border, order = _border_and_band(perm[rows], perm[cols], n, none)
    assert border.tolist() == [perm[0]]
    rank = np.empty(n, dtype=int)
    rank[order] = np.arange(order.size)
    inner = (rows != 0) & (cols != 0)
    assert np.abs(rank[perm[rows[inner]]] - rank[perm[cols[inner]]]).max() <= 2  # RCM found the band again
    border, order = _border_and_band(rows, cols, n, np.array([n - 1]))  # forced into the border
    assert border.tolist() == [0, n - 1] and n - 1 not in order


def test_compiled_and_python_finite_differences_give_the_same_jacobian(direct):
    cfg = mms_config(num_elements=3)
    solution = fem_solution(cfg)
    sim = Simulation(cfg, forcing=ManufacturedForcing(solution), y0=solution.initial_state)
    sim.advance(0.5)
    jac, model = sim.integrator.jacobian, sim.model
    y = sim.y
    yp = model.rhs(0.5, y)
    r0 = np.zeros_like(y)
    model.residual(0.5, y, yp, r0)
    calls = model.n_rhs
    jac._evaluate(0.5, y, yp, r0)
    compiled = (jac._Jy.copy(), jac._Jyp.copy())
    assert model.n_rhs - calls == jac.n_colours + jac.YP_COLUMNS.size
    jac._Jy[:] = np.nan
    jac._Jyp[jac._yp_entries] = np.nan
    jac._evaluate_python(0.5, y, yp, r0, jac._step(y), jac._step(yp))
    np.testing.assert_array_equal(jac._Jy, compiled[0])
    np.testing.assert_array_equal(jac._Jyp, compiled[1])


def test_many_solvers_are_created_and_released(direct):
    """No crash when solvers that were never stepped are released, and the SUNDIALS objects are freed."""
    for _ in range(20):
        sim = Simulation(SimulationConfig().replace(discretization={"num_elements": 2}))
        solver = sim.integrator._solver
    solver.free()
    solver.free()  # idempotent
    assert solver.mem is None and solver.ctx is None
