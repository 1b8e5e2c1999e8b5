"""Row windows (edt_dynamics.tether.windows): the stored rows are the matrix's, and the products are its products."""

import numpy as np
import pytest
import scipy.sparse as sp

from edt_dynamics.model import EDTModel
from edt_dynamics.parameters import SimulationConfig
from edt_dynamics.tether.windows import spans, window_dot, window_products, window_transpose_product, windows


def _dense(start, values, n_cols):
    out = np.zeros((start.size, n_cols))
    for i, s in enumerate(start):
        out[i, s:s + values.shape[1]] = values[i]
    return out


def _random(rng, n, m, density):
    return sp.random(n, m, density=density, random_state=rng, format="csr") * 10.0


@pytest.mark.parametrize("seed", range(20))
def test_the_windows_hold_the_matrix_and_stay_inside_it(seed):
    rng = np.random.default_rng(seed)
    n, m = rng.integers(1, 40, 2)
    a = _random(rng, n, m, rng.uniform(0.0, 0.4))
    start, values = windows(a)
    assert np.array_equal(_dense(start, values, m), a.toarray())
    assert np.all(start >= 0) and np.all(start + values.shape[1] <= m)
    dense_start, dense_values = windows(a.toarray())  # a dense array takes its own path: the same windows
    assert np.array_equal(dense_start, start) and np.array_equal(dense_values, values)


@pytest.mark.parametrize("seed", range(10))
def test_the_products_are_the_matrix_products(seed):
    rng = np.random.default_rng(100 + seed)
    n, m = rng.integers(2, 60, 2)
    a = _random(rng, n, m, 0.2)
    start, values = windows(a)
    offset, stride = 7, m + 3
    y = rng.standard_normal(offset + stride + m)
    x, z = y[offset:offset + m], y[offset + stride:offset + stride + m]
    fields, rates = window_products(start, values, y, offset, stride)
    np.testing.assert_allclose(fields, a @ x, rtol=1e-13, atol=1e-13 * np.abs(a).sum())
    np.testing.assert_allclose(rates, a @ z, rtol=1e-13, atol=1e-13 * np.abs(a).sum())
    for i in range(n):
        assert window_dot(start, values, i, y, offset) == pytest.approx((a @ x)[i], rel=1e-13, abs=1e-12)
    g = rng.standard_normal(n)
    np.testing.assert_allclose(window_transpose_product(start, values, g, m), a.T @ g, rtol=1e-13,
                               atol=1e-13 * np.abs(a).sum())


def test_spans_bound_the_non_zeros():
    rows = np.array([[0.0, 0.0, 1.0, 0.0, 2.0, 0.0], [0.0] * 6, [3.0, 0.0, 0.0, 0.0, 0.0, 4.0]])
    assert spans(rows).tolist() == [[2, 5], [0, 0], [0, 6]]
    assert spans(rows.reshape(1, 3, 6)).tolist() == [[2, 5], [0, 0], [0, 6]]


@pytest.mark.parametrize("method", ["fem", "amm"])
def test_the_residual_reads_narrow_windows(method):
    """A Hermite element's basis rows span 8 columns and its mass rows 14; the AMM's rows a component's modes."""
    cfg = SimulationConfig().replace(discretization={"method": method, "num_elements": 16})
    tether = EDTModel(cfg).tether
    arrays = tether.kernel_arrays()
    if method == "fem":
        assert arrays.b_win.shape[1] == 8 and arrays.m_win.shape[1] == 14 and arrays.ends_win.shape[1] <= 6
    else:
        assert arrays.b_win.shape[1] < tether.n_q
    assert np.array_equal(_dense(arrays.b_start, arrays.b_win, tether.n_q), tether.basis.toarray())
    assert np.array_equal(_dense(arrays.m_start, arrays.m_win, tether.n_q), sp.csr_matrix(tether.mass).toarray())
