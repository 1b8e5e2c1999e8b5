"""Sparse Jacobian ``dR/dy + cj dR/dy'`` of the residual form, by coloured finite differences.

IDA asks for ``J = dR/dy + cj dR/dy'`` whenever its step size or order makes
the iteration matrix stale. The residual is affine in ``y'``
(``R = A(y) y' - b(y)``), and for this problem both parts change slowly
along the solution, while ``cj`` changes with every step-size change. So the
two parts are kept separately:

- ``dR/dy`` by finite differences, one residual call per column colour
  (columns that share no row are perturbed together);
- ``dR/dy'``: identity on the global and position rows, the mass matrix on
  the tether rows, and the columns of :attr:`EDTModel.yp_columns`
  (alpha'', beta'', omega_A'; with the consistent end coupling also the
  tether accelerations near the ends and the element rates, whatever the
  frame option) by finite differences of the (linear) dependence on them;

and the pair is reused, with the new ``cj``, until it is ``refresh_every``
calls old or IDA asks twice at the same time (a convergence failure). This
is the Jacobian reuse of scipy's BDF and of MATLAB's ode15s; it changes
only how fast Newton converges, never the accuracy of the solution
(docs/model/solver.md#the-jacobian).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import state as S
from ._ccall import call_residual
from ._jit import ENABLED, jit
from .residual_callback import TABLE, repack


def colour_columns(pattern: sp.csc_matrix) -> np.ndarray:
    """Greedy colouring: columns of one colour have no row in common.

    Returns
    -------
    (n,) int array
        Colour of every column.
    """
    pattern = sp.csc_matrix(pattern)
    order = np.argsort(-np.diff(pattern.indptr), kind="stable").astype(np.int64)  # densest first
    return _greedy_colours(pattern.indptr.astype(np.int64), pattern.indices.astype(np.int64),
                           pattern.shape[0], order)


@jit
def _greedy_colours(indptr, indices, n_rows, order):
    """First-fit colouring of the columns in ``order``: the smallest colour none of whose columns shares a row.

    The colours in use on each row are kept as a bit set (64 per word), so a
    column's first free colour is the lowest clear bit of the OR over its rows.
    """
    max_colours = 1024
    n_words = max_colours // 64
    used = np.zeros((n_rows, n_words), dtype=np.uint64)  # bit c of row r: colour c has a column on row r
    colours = -np.ones(indptr.size - 1, dtype=np.int64)
    n_colours = 0
    for j in order:
        c = -1
        for word in range(n_words):
            taken = np.uint64(0)
            for k in range(indptr[j], indptr[j + 1]):
                taken |= used[indices[k], word]
            if taken != np.uint64(0xFFFFFFFFFFFFFFFF):
                bit = 0
                while (taken >> np.uint64(bit)) & np.uint64(1):
                    bit += 1
                c = 64 * word + bit
                break
        if c < 0:
            raise ValueError("more than 1024 colours needed")
        colours[j] = c
        n_colours = max(n_colours, c + 1)
        mask = np.uint64(1) << np.uint64(c % 64)
        for k in range(indptr[j], indptr[j + 1]):
            used[indices[k], c // 64] |= mask
    return colours


def _split_by(labels: np.ndarray, n: int) -> list[np.ndarray]:
    """Indices of each label 0..n-1, ascending within a label (``np.nonzero(labels == c)[0]`` for every c at once)."""
    order = np.argsort(labels, kind="stable")
    bounds = np.concatenate([[0], np.cumsum(np.bincount(labels, minlength=n))]).tolist()
    return [order[a:b] for a, b in zip(bounds[:-1], bounds[1:], strict=True)]  # np.split's views, less overhead


def _flatten(groups: list[np.ndarray]) -> tuple[np.ndarray, np.ndarray]:
    """``(ptr, idx)``: group k is ``idx[ptr[k]:ptr[k + 1]]``."""
    ptr = np.concatenate([[0], np.cumsum([g.size for g in groups])]).astype(np.int64)
    return ptr, (np.concatenate(groups) if groups else np.zeros(0)).astype(np.int64)


@jit
def _difference(t, y, yp, r0, plain, table, h, hp, g_ptr, g_idx, e_ptr, e_idx, rows, cols,
                yp_cols, yp_ptr, yp_idx, Jy, Jyp, res, pert):
    """The loop of :meth:`ColouredJacobian._evaluate` over colours and y' columns.

    The residual is the model's plain C residual at address ``plain`` with its
    ``table`` (:mod:`edt_dynamics.residual_callback`), whichever model it is.
    """
    for c in range(g_ptr.size - 1):
        pert[:] = y
        for k in range(g_ptr[c], g_ptr[c + 1]):
            j = g_idx[k]
            pert[j] += h[j]
        call_residual(plain, t, pert, yp, res, table)
        for k in range(e_ptr[c], e_ptr[c + 1]):
            e = e_idx[k]
            Jy[e] = (res[rows[e]] - r0[rows[e]]) / h[cols[e]]
    for m in range(yp_cols.size):
        j = yp_cols[m]
        pert[:] = yp
        pert[j] += hp[j]
        call_residual(plain, t, y, pert, res, table)
        for k in range(yp_ptr[m], yp_ptr[m + 1]):
            e = yp_idx[k]
            Jyp[e] = (res[rows[e]] - r0[rows[e]]) / hp[j]


class ColouredJacobian:
    """IDA ``jacfn`` for the model's residual, filling the CSC data of ``pattern``.

    Parameters
    ----------
    model : EDTModel
    pattern : sparse matrix
        Structural sparsity (:meth:`EDTModel.jacobian_sparsity`); its CSC
        index order is the order of IDA's ``JJ`` array.
    refresh_every : int
        Re-evaluate the finite-difference parts after this many calls.
    """

    def __init__(self, model, pattern: sp.csc_matrix, refresh_every: int = 20):
        self.model = model
        #: y' columns differenced in full (:attr:`EDTModel.yp_columns`): the rest of dR/dy' is constant
        self.YP_COLUMNS = model.yp_columns
        self.pattern = sp.csc_matrix(pattern, dtype=float)
        self.pattern.sort_indices()
        self.refresh_every = refresh_every
        self.n = self.pattern.shape[0]
        self.colours = colour_columns(self.pattern)
        self.n_colours = int(self.colours.max()) + 1
        indptr, indices = self.pattern.indptr, self.pattern.indices
        self._col_of_entry = np.repeat(np.arange(self.n), np.diff(indptr))
        self._row_of_entry = indices
        self._groups = _split_by(self.colours, self.n_colours)
        self._entries = _split_by(self.colours[self._col_of_entry], self.n_colours)
        self._Jyp_const = self._constant_yp_part()
        self._Jy = np.zeros(self.pattern.nnz)
        self._Jyp = self._Jyp_const.copy()
        self._age = None
        self._last_t = None
        self.n_evaluations = 0  # finite-difference Jacobian evaluations
        self._res = np.zeros(self.n)
        self._pert = np.zeros(self.n)
        self._table = np.zeros(len(TABLE), dtype=np.int64)  # see _c_table
        self._table_keep = None
        # the same groups and entries as flat CSR-like arrays, for the compiled evaluation
        self._g_ptr, self._g_idx = _flatten(self._groups)
        self._e_ptr, self._e_idx = _flatten(self._entries)
        cols = self._col_of_entry[self._yp_entries]
        self._yp_ptr, self._yp_idx = _flatten([self._yp_entries[cols == j] for j in self.YP_COLUMNS])

    def _entry_lookup(self, matrix: sp.spmatrix | tuple) -> np.ndarray:
        """CSC data of ``matrix`` scattered onto the pattern's entries (must be a subset).

        ``matrix`` is a sparse matrix or its COO triple ``(row, col, data)``.
        """
        row, col, data = matrix if isinstance(matrix, tuple) else self._coo(matrix)
        n = self.n
        keys = self._col_of_entry.astype(np.int64) * n + self._row_of_entry  # increasing in CSC order
        wanted = col.astype(np.int64) * n + row
        pos = np.searchsorted(keys, wanted)
        if np.any(keys[np.minimum(pos, keys.size - 1)] != wanted):
            raise ValueError("matrix has entries outside the sparsity pattern")
        out = np.zeros(self.pattern.nnz)
        np.add.at(out, pos, data)
        return out

    @staticmethod
    def _coo(matrix) -> tuple:
        """``(row, col, data)`` of a sparse matrix (read straight off a CSC matrix's arrays)."""
        if sp.issparse(matrix) and matrix.format == "csc":
            return matrix.indices, np.repeat(np.arange(matrix.shape[1]), np.diff(matrix.indptr)), matrix.data
        coo = sp.coo_matrix(matrix)
        return coo.row, coo.col, coo.data

    def _constant_yp_part(self) -> np.ndarray:
        """dR/dy' without the differenced columns: identity on the global and q rows, the mass on the q_dot rows."""
        lay = self.model.layout
        n_g, n_q = S.N_GLOBAL, self.model.tether.n_q
        n_eye = n_g + n_q
        m_row, m_col, m_data = self._coo(self.model.tether.mass)
        assert n_eye + self.model.tether.mass.shape[0] == lay.size
        eye = np.arange(n_eye)
        data = self._entry_lookup((np.concatenate([eye, n_eye + m_row]), np.concatenate([eye, n_eye + m_col]),
                                   np.concatenate([np.ones(n_eye), m_data])))
        differenced = np.zeros(self.n, dtype=bool)
        differenced[self.YP_COLUMNS] = True
        self._yp_entries = np.nonzero(differenced[self._col_of_entry])[0]
        data[self._yp_entries] = 0.0  # these columns are differenced in full
        return data

    def _step(self, v: np.ndarray) -> np.ndarray:
        return 1e-7 * np.maximum(np.abs(v), 1e-4)

    def _evaluate(self, t: float, y: np.ndarray, yp: np.ndarray, r0: np.ndarray) -> None:
        """Finite-difference dR/dy (coloured) and the y' columns of dR/dy'.

        When the model's residual is one compiled call (no forcing evaluated in
        Python) the whole loop runs compiled (:func:`_difference`); the numbers
        are the same either way.
        """
        h, hp = self._step(y), self._step(yp)
        self._Jyp[:] = self._Jyp_const
        if self._c_table():
            _difference(t, y, yp, r0, self._table[0], self._table.ctypes.data, h, hp, self._g_ptr,
                        self._g_idx, self._e_ptr, self._e_idx, self._row_of_entry, self._col_of_entry,
                        self.YP_COLUMNS, self._yp_ptr, self._yp_idx, self._Jy, self._Jyp, self._res, self._pert)
            self.model.n_rhs += self.n_colours + self.YP_COLUMNS.size
        else:
            self._evaluate_python(t, y, yp, r0, h, hp)
        self.n_evaluations += 1
        self._age = 0

    def _evaluate_python(self, t, y, yp, r0, h, hp) -> None:
        res, rows, cols = self._res, self._row_of_entry, self._col_of_entry
        for group, entries in zip(self._groups, self._entries, strict=True):
            y_pert = y.copy()
            y_pert[group] += h[group]
            self.model.residual(t, y_pert, yp, res)
            self._Jy[entries] = (res[rows[entries]] - r0[rows[entries]]) / h[cols[entries]]
        self._yp_columns_python(t, y, yp, r0, hp, self._Jyp)

    def _yp_columns_python(self, t, y, yp, r0, hp, Jyp) -> None:
        """The differenced y' columns of dR/dy' into ``Jyp`` (CSC data), one residual per column."""
        res, rows = self._res, self._row_of_entry
        for m, j in enumerate(self.YP_COLUMNS):
            yp_pert = yp.copy()
            yp_pert[j] += hp[j]
            self.model.residual(t, y, yp_pert, res)
            entries = self._yp_idx[self._yp_ptr[m]:self._yp_ptr[m + 1]]
            Jyp[entries] = (res[rows[entries]] - r0[rows[entries]]) / hp[j]

    def yp_matrix(self, t: float, y: np.ndarray, step: float = 1e-6) -> sp.csc_matrix:
        """dR/dy' alone at (t, y, y' = 0), as a CSC matrix on the pattern (the IDA Jacobian's parts are untouched).

        The constant part and the differenced y' columns of :meth:`_evaluate`,
        with steps ``step`` (R is affine in y', so any step is exact up to
        rounding): what :meth:`EDTModel.rhs` factors to solve the residual form.
        """
        yp = np.zeros(self.n)
        r0 = np.empty(self.n)
        self.model.residual(t, y, yp, r0)
        hp = np.full(self.n, step)
        Jyp = self._Jyp_const.copy()
        if self._c_table():
            none = np.zeros(1, dtype=np.int64)  # no y colours: only the y' loop of _difference runs
            _difference(t, y, yp, r0, self._table[0], self._table.ctypes.data, hp, hp, none, none,
                        none, none, self._row_of_entry, self._col_of_entry, self.YP_COLUMNS, self._yp_ptr,
                        self._yp_idx, np.empty(0), Jyp, self._res, self._pert)
            self.model.n_rhs += self.YP_COLUMNS.size
        else:
            self._yp_columns_python(t, y, yp, r0, hp, Jyp)
        return sp.csc_matrix((Jyp, self.pattern.indices, self.pattern.indptr), shape=self.pattern.shape)

    def _c_table(self) -> bool:
        """Refresh the C residual's table (:func:`edt_dynamics.residual_callback.repack`); False if there is none.

        Refreshed at every evaluation: the model's arrays are rebuilt if its forcing is replaced.
        """
        self._table_keep = repack(self.model, self._table) if ENABLED else None
        return self._table_keep is not None

    def reset(self) -> None:
        """Forget the finite-difference parts (a new integration): the next :meth:`update` re-evaluates them."""
        self._age = None
        self._last_t = None

    def update(self, t, y, yp, res) -> None:
        """Re-evaluate the finite-difference parts if stale (IDA's setup call)."""
        retry = self._last_t is not None and t == self._last_t
        if self._age is None or retry or self._age >= self.refresh_every:
            self._evaluate(t, np.asarray(y), np.asarray(yp), np.asarray(res))
        self._age += 1
        self._last_t = t

    def __call__(self, t, y, yp, res, cj, JJ) -> None:
        """IDA ``jacfn``: fill the CSC data ``JJ`` with ``dR/dy + cj dR/dy'``."""
        self.update(t, y, yp, res)
        with np.errstate(invalid="ignore", over="ignore"):  # a diverging run: the factorisation rejects it
            np.multiply(self._Jyp, cj, out=JJ)  # JJ = Jy + cj Jyp in place (no temporaries; same rounding)
            JJ += self._Jy
