"""Allocation-free 3-vector and 3x3-matrix algebra for the compiled kernels.

A vector is a 3-tuple of floats and a matrix a 3-tuple of rows. numba keeps
tuples in registers, so the right-hand side builds no small arrays: a numpy
3-vector costs a heap allocation (tens of ns) and a 3x3 ``@`` a BLAS call
(~130 ns), while the hand-written products here are a few ns. The same code
runs as plain Python (``EDT_NO_JIT=1``). ``array`` and ``matrix`` convert
back to numpy for the Python-facing functions.
"""

from __future__ import annotations

import numpy as np

from ._jit import jit


@jit
def vec(a):
    """The first three entries of an array (or any sequence) as a vector."""
    return (a[0], a[1], a[2])


@jit
def array(v):
    """A vector as a (3,) array."""
    out = np.empty(3)
    out[0], out[1], out[2] = v[0], v[1], v[2]
    return out


@jit
def matrix(M):
    """A matrix as a (3, 3) array."""
    out = np.empty((3, 3))
    for i in range(3):
        out[i, 0], out[i, 1], out[i, 2] = M[i][0], M[i][1], M[i][2]
    return out


@jit
def add(a, b):
    return (a[0] + b[0], a[1] + b[1], a[2] + b[2])


@jit
def sub(a, b):
    return (a[0] - b[0], a[1] - b[1], a[2] - b[2])


@jit
def scale(k, a):
    """``k a`` for a scalar k."""
    return (k * a[0], k * a[1], k * a[2])


@jit
def div(a, k):
    """``a / k`` for a scalar k (a division per entry, not a product with 1/k)."""
    return (a[0] / k, a[1] / k, a[2] / k)


@jit
def mul(a, b):
    """Element-wise product (a diagonal matrix times a vector)."""
    return (a[0] * b[0], a[1] * b[1], a[2] * b[2])


@jit
def dot(a, b):
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@jit
def cross(a, b):
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@jit
def col(M, j):
    """Column j of a matrix."""
    return (M[0][j], M[1][j], M[2][j])


@jit
def mv(M, v):
    """``M v``."""
    return (dot(M[0], v), dot(M[1], v), dot(M[2], v))


@jit
def tmv(M, v):
    """``M^T v``."""
    return (M[0][0] * v[0] + M[1][0] * v[1] + M[2][0] * v[2],
            M[0][1] * v[0] + M[1][1] * v[1] + M[2][1] * v[2],
            M[0][2] * v[0] + M[1][2] * v[1] + M[2][2] * v[2])


@jit
def mm(A, B):
    """``A B``: row i of the product is ``B^T`` applied to row i of A."""
    return tmv(B, A[0]), tmv(B, A[1]), tmv(B, A[2])


@jit
def madd(A, B):
    return add(A[0], B[0]), add(A[1], B[1]), add(A[2], B[2])


@jit
def skew(w):
    """Cross-product matrix: ``mv(skew(w), v) == cross(w, v)``."""
    return (0.0, -w[2], w[1]), (w[2], 0.0, -w[0]), (-w[1], w[0], 0.0)
