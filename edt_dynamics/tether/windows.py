"""Row windows: the discretisation's sparse maps as one run of consecutive columns per row, and their products.

Every map the residual applies to the tether coordinates is local. A Hermite
element touches the coordinates of its two nodes, which lie next to each
other in the node-major layout of :mod:`.fem`, so a row of the basis at a
quadrature point spans at most 8 consecutive columns and a row of the mass
matrix at most 14; the ends' rows span one element. The AMM's rows span one
component's modes. So each row is stored as its first column and the values
of a fixed number K of consecutive columns, zero where the row has no entry
(docs/model/solver.md#the-residuals-sparse-maps).

Against compressed rows (CSR) this removes the column-index loads and the
rows' varying lengths, which were most of the residual's time (measured at
N_e = 32: the basis product 16 us of a 42 us residual). The products sum in
ascending column order, as a CSR row with sorted indices does, and a zero
entry adds an exact zero, so they give the CSR products' numbers bit for bit.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from .._jit import jit


def windows(matrix) -> tuple[np.ndarray, np.ndarray]:
    """The rows of ``matrix`` (sparse or dense, n x m) as ``(start (n,) int64, values (n, K) float64)``.

    Row i is ``values[i]`` at columns ``start[i] ... start[i] + K - 1``. K is the
    widest row's span (1 for a matrix without entries), and ``start`` is kept
    within ``[0, m - K]`` so that every product reads inside its vector.
    """
    if not sp.issparse(matrix):
        return _dense_windows(np.asarray(matrix, dtype=float))
    m = sp.csr_matrix(matrix)
    m.sort_indices()
    n, n_cols = m.shape
    counts = np.diff(m.indptr)
    full = counts > 0
    first = np.zeros(n, dtype=np.int64)
    last = np.full(n, -1, dtype=np.int64)
    first[full] = m.indices[m.indptr[:-1][full]]
    last[full] = m.indices[m.indptr[1:][full] - 1]
    width = int(max(1, np.max(last - first + 1, initial=1)))
    start = np.clip(np.minimum(first, n_cols - width), 0, None).astype(np.int64)
    rows = np.repeat(np.arange(n), counts)
    values = np.zeros((n, width))
    values[rows, m.indices - start[rows]] = m.data
    return start, values


def _dense_windows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """:func:`windows` of a dense (n, m) array (the ends' rows: no sparse conversion)."""
    n_cols = a.shape[1]
    first, stop = spans(a).T
    width = int(max(1, np.max(stop - first, initial=1)))
    start = np.clip(np.minimum(first, n_cols - width), 0, None).astype(np.int64)
    return start, np.ascontiguousarray(np.take_along_axis(a, start[:, None] + np.arange(width), axis=1))


def spans(rows: np.ndarray) -> np.ndarray:
    """``[first, last + 1)`` of the non-zeros of every row of a dense ``(..., m)`` array, as ``(n, 2)`` int64.

    A row without non-zeros gets the empty span ``[0, 0)``. Summing a row over
    its span gives the sum over all its columns bit for bit (the skipped terms
    are exact zeros).
    """
    flat = np.asarray(rows).reshape(-1, np.shape(rows)[-1]) != 0
    full = flat.any(axis=1)
    m = flat.shape[1]
    first = np.where(full, np.argmax(flat, axis=1), 0)
    stop = np.where(full, m - np.argmax(flat[:, ::-1], axis=1), 0)
    return np.stack([first, stop], axis=1).astype(np.int64)


@jit
def window_dot(start, values, i, x, offset):
    """Row i of the windows times ``x[offset:]`` (no slice, no temporary)."""
    acc = 0.0
    o = np.uint64(offset + start[i])  # unsigned: numba then skips its negative-index wrap-around test
    for k in range(values.shape[1]):
        acc += values[i, k] * x[o + np.uint64(k)]
    return acc


@jit
def window_products(start, values, y, offset, stride):
    """Every row of the windows times ``y[offset:]`` and times ``y[offset + stride:]``: two (n,) arrays.

    One pass over the windows gives the fields and their rates from the
    coordinates and their rates (``stride = n_q``).
    """
    n, width = values.shape
    a = np.empty(n)
    b = np.empty(n)
    for i in range(n):
        o = np.uint64(offset + start[i])
        x = z = 0.0
        for k in range(width):
            j = o + np.uint64(k)
            x += values[i, k] * y[j]
            z += values[i, k] * y[j + np.uint64(stride)]
        a[i] = x
        b[i] = z
    return a, b


@jit
def window_transpose_product(start, values, g, n_cols):
    """The windows' transpose times ``g``: ``(n_cols,)``, the sum over rows in ascending order for every column."""
    out = np.zeros(n_cols)
    width = values.shape[1]
    for i in range(start.size):
        gi = g[i]
        o = np.uint64(start[i])
        for k in range(width):
            out[o + np.uint64(k)] += values[i, k] * gi
    return out
