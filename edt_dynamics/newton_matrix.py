"""Structured LU of IDA's Newton matrix ``J = dR/dy + cj dR/dy'`` for the EDT residual form.

The residual (:meth:`EDTModel.residual`) has three blocks of rows: the 24
global equations, ``q' - q_dot = 0`` and ``M q_dot' = load``. In ``J`` the
middle block is exactly ``[0, cj I, -I]``, so ``dq = (b_q + dq_dot) / cj``
eliminates it, leaving a system in ``(dg, dq_dot)`` whose tether-tether part
``A = J_vv + J_vq / cj`` couples only neighbouring coordinates (FEM) except
for a few dense rows and columns: the global states, which reach every row
through the frames; with the paper's coupling also the coordinates of the end
tension T(0, t), which reach every tether row through r_A''; with the
consistent coupling the tip row, whose reactions couple both end elements
(:attr:`EDTModel.border_coordinates`).

Those dense rows and columns form a *border* ``b``; the rest, the
*interior* ``i``, is reordered by reverse Cuthill-McKee into a band. The
reduced system ``[[A_bb, A_bi], [A_ib, A_ii]]`` is solved by block
elimination: band LU of ``A_ii``, ``W = A_ii^-1 A_ib``, dense LU of the
Schur complement ``S = A_bb - A_bi W`` (size of the border). Where no
band is worth having (the AMM's global modes), everything is border and
this is a dense LU.

At N_e = 32 (n = 410) the border has 25 unknowns with the consistent
coupling (27 with the paper's) and the band half-width is 11; one
factorisation takes ~0.11 ms and one solve ~15 us called from Python (less
from C: the Python call passes 21 arguments). SuperLU_MT's general sparse
LU, which this replaces, was the largest single cost of an MMS run
(docs/model/solver.md#border-and-band).

All routines are compiled; :class:`NewtonMatrix` holds the workspace that
both the factorisation (after each Jacobian) and the solve (each Newton
iteration, called from C by :mod:`edt_dynamics.sundials`) work on.
"""

from __future__ import annotations

from collections import namedtuple

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import reverse_cuthill_mckee

from . import state as S
from ._jit import jit_reassociate
from .tether.windows import windows


# --------------------------------------------------------------------------- band LU
@jit_reassociate
def band_lu(ab, kl, ku, piv):
    """LU with partial pivoting of a band matrix, in place (LINPACK ``dgbfa`` order).

    Parameters
    ----------
    ab : (n, 2 kl + ku + 1) array
        Row-window storage: ``A[i, j]`` at ``ab[i, j - i + kl]`` for
        ``-kl <= j - i <= ku + kl`` (the extra ``kl`` diagonals take the
        fill of row interchanges; zero on entry).
    piv : (n,) int array
        Out: the row swapped with row k at step k.

    Returns
    -------
    int
        0, or k + 1 if the pivot of column k is zero or NaN (singular matrix).

    The column offsets are never negative; made unsigned, numba tests no
    negative index and the row updates vectorise (31 against 51 us at N_e = 32).
    """
    n = ab.shape[0]
    width = kl + ku
    ukl, one = np.uint64(kl), np.uint64(1)
    for k in range(n):
        uk = np.uint64(k)
        last = min(k + kl, n - 1)
        p, big = k, abs(ab[uk, ukl])
        for i in range(k + 1, last + 1):
            v = abs(ab[np.uint64(i), np.uint64(k - i + kl)])
            if v > big:
                p, big = i, v
        piv[k] = p
        if not big > 0.0:  # zero, or not finite (NaN in J): singular, IDA retries with a smaller step
            return k + 1
        right = min(k + width, n - 1)
        if p != k:
            up = np.uint64(p)
            for j in range(k, right + 1):
                ck, cp = np.uint64(j - k + kl), np.uint64(j - p + kl)
                ab[uk, ck], ab[up, cp] = ab[up, cp], ab[uk, ck]
        inv = 1.0 / ab[uk, ukl]
        row_k = ab[uk]
        for i in range(k + 1, last + 1):
            ui, c = np.uint64(i), np.uint64(k - i + kl)
            l_ik = ab[ui, c] * inv
            ab[ui, c] = l_ik
            if l_ik != 0.0:
                row_i = ab[ui]
                for d in range(right - k):
                    ud = np.uint64(d)
                    row_i[c + one + ud] -= l_ik * row_k[ukl + one + ud]
    return 0


@jit_reassociate
def band_solve(ab, kl, ku, piv, x):
    """Solve ``A x = b`` in place with the factors of :func:`band_lu` (``x`` holds b on entry)."""
    n = ab.shape[0]
    width = kl + ku
    for k in range(n):
        p = piv[k]
        if p != k:
            x[k], x[p] = x[p], x[k]
        xk = x[k]
        if xk != 0.0:
            for i in range(k + 1, min(k + kl, n - 1) + 1):
                x[i] -= ab[i, k - i + kl] * xk
    for k in range(n - 1, -1, -1):
        acc = x[k]
        for j in range(k + 1, min(k + width, n - 1) + 1):
            acc -= ab[k, j - k + kl] * x[j]
        x[k] = acc / ab[k, kl]


@jit_reassociate
def band_lower(ab, kl, ku, lt, ut, dinv):
    """Copy the factors of :func:`band_lu` into the layout :func:`band_solve_factored` reads.

    ``lt[k, d]`` is the multiplier of row ``k + 1 + d`` at step k and ``ut[k, d]``
    the entry of U in row ``k - 1 - d`` of column k: both contiguous by
    column, where ``ab`` holds L by column and U by row; ``dinv[k]`` is the
    inverse of U's diagonal. The solve then runs two column sweeps of
    contiguous updates and no division.
    """
    n = ab.shape[0]
    width = kl + ku
    for k in range(n):
        dinv[k] = 1.0 / ab[k, kl]
        for d in range(kl):
            i = k + 1 + d
            lt[k, d] = ab[i, kl - 1 - d] if i < n else 0.0
        for d in range(width):
            i = k - 1 - d
            ut[k, d] = ab[i, kl + 1 + d] if i >= 0 else 0.0


@jit_reassociate
def band_solve_factored(kl, ku, piv, lt, ut, dinv, x):
    """:func:`band_solve` from the copies of :func:`band_lower`, in place (``x`` holds b on entry).

    Both sweeps go by columns: each unknown, once final, updates the ones
    after (L) or before (U) it. Indices are unsigned, so numba tests no
    negative index. 2.6 times faster than :func:`band_solve` at N_e = 32
    (n = 192, kl = ku = 11: 4.3 against 11.2 us).
    """
    n = piv.size
    width = kl + ku
    one = np.uint64(1)
    for k in range(n):
        uk = np.uint64(k)
        p = np.uint64(piv[k])
        if p != uk:
            x[uk], x[p] = x[p], x[uk]
        xk = x[uk]
        for d in range(min(kl, n - 1 - k)):
            ud = np.uint64(d)
            x[uk + one + ud] -= lt[uk, ud] * xk
    for k in range(n - 1, -1, -1):
        uk = np.uint64(k)
        xk = x[uk] * dinv[uk]
        x[uk] = xk
        for d in range(min(width, k)):
            ud = np.uint64(d)
            x[uk - one - ud] -= ut[uk, ud] * xk


@jit_reassociate
def band_solve_many(ab, kl, ku, piv, X):
    """Solve ``A X = B`` in place for the columns of ``X`` (n, m), B on entry (rows updated whole: SIMD)."""
    n, m = X.shape
    width = kl + ku
    for k in range(n):
        p = piv[k]
        if p != k:
            for c in range(m):
                X[k, c], X[p, c] = X[p, c], X[k, c]
        for i in range(k + 1, min(k + kl, n - 1) + 1):
            l_ik = ab[i, k - i + kl]
            if l_ik != 0.0:
                for c in range(m):
                    X[i, c] -= l_ik * X[k, c]
    for k in range(n - 1, -1, -1):
        for j in range(k + 1, min(k + width, n - 1) + 1):
            u_kj = ab[k, j - k + kl]
            if u_kj != 0.0:
                for c in range(m):
                    X[k, c] -= u_kj * X[j, c]
        inv = 1.0 / ab[k, kl]
        for c in range(m):
            X[k, c] *= inv


# --------------------------------------------------------------------------- factor / solve
#: What a solve reads: the sizes, the reduced positions, the factors of :func:`factor` and the q columns' maps
#: (a namedtuple: numba compiles it to a struct; :class:`NewtonMatrix` and the C solve build it from the same arrays).
Factors = namedtuple("Factors", (
    "n_q", "n_b", "kl", "ku", "pos", "piv", "lt", "ut", "dinv", "Sbb", "spiv", "WT", "bi_row", "bi_col", "bi_val",
    "q_ptr", "q_col", "q_val", "qw_start", "qw_val", "zb", "zi", "cj",
))


@jit_reassociate
def factor(J, cj, blocks, to_entry, to_block, to_q_entry, to_q_block, is_q, n_b, kl, ku, Abb, ab, piv, lt, ut,
           dinv, Sbb, spiv, W, WT, bi_row, bi_col, bi_val, bi_entry, q_val, q_entry, qw_val, qw_entry):
    """Scatter the CSC data ``J`` into the reduced blocks and factor them.

    ``W`` (n_i, n_b) receives ``A_ib`` and is overwritten by ``A_ii^-1 A_ib``;
    ``WT`` (n_b, n_i) gets its transpose, the layout the solve reads.
    The q columns' entries go to the border rows' CSR values ``q_val`` and
    to the band rows' windows ``qw_val`` (``qw_entry`` -1: no entry).
    Returns 0, or a positive number if a block is singular (IDA then retries
    with a smaller step).
    """
    blocks[:] = 0.0  # A_bb, A_ib and the band (Abb, W, ab are views of it)
    inv_cj = 1.0 / cj
    for m in range(to_entry.size):
        blocks[to_block[m]] += J[to_entry[m]]
    for m in range(to_q_entry.size):
        blocks[to_q_block[m]] += J[to_q_entry[m]] * inv_cj
    for m in range(bi_entry.size):
        e = bi_entry[m]
        bi_val[m] = J[e] * inv_cj if is_q[e] else J[e]
    for m in range(q_entry.size):
        q_val[m] = J[q_entry[m]] * inv_cj
    n_w, k_w = qw_entry.shape
    for r in range(n_w):
        for k in range(k_w):
            e = qw_entry[r, k]
            qw_val[r, k] = J[e] * inv_cj if e >= 0 else 0.0
    n_i = ab.shape[0]
    if n_i > 0:
        info = band_lu(ab, kl, ku, piv)
        if info != 0:
            return info
        band_lower(ab, kl, ku, lt, ut, dinv)
        band_solve_many(ab, kl, ku, piv, W)
    Sbb[:, :] = 0.0
    for r in range(n_b):
        for c in range(n_b):
            Sbb[r, c + n_b - 1 - r] = Abb[r, c]  # dense LU = band LU with kl = ku = n_b - 1
    for m in range(bi_row.size):  # S = A_bb - A_bi W
        r, ci, v = bi_row[m], bi_col[m], bi_val[m]
        for c in range(n_b):
            Sbb[r, c + n_b - 1 - r] -= v * W[ci, c]
    for r in range(n_i):
        for c in range(n_b):
            WT[c, r] = W[r, c]
    info = band_lu(Sbb, n_b - 1, n_b - 1, spiv)
    return 0 if info == 0 else n_i + info


@jit_reassociate
def solve(b, x, F):
    """Solve ``J x = b`` with the factors ``F`` of :func:`factor` (``x`` may be ``b``).

    ``F.pos[k]`` is the reduced position of tether coordinate k: ``< n_b`` in
    the border, else ``n_b +`` its place in the band.
    """
    g, n_q, n_b = S.N_GLOBAL, F.n_q, F.n_b
    q0, v0 = g, g + n_q
    zb, zi, pos = F.zb, F.zi, F.pos
    n_i = zi.size
    for r in range(g):
        zb[r] = b[r]
    for k in range(n_q):
        p = pos[k]
        if p < n_b:
            zb[p] = b[v0 + k]
        else:
            zi[p - n_b] = b[v0 + k]
    # the q columns, through dq = (b_q + dq_dot) / cj: CSR rows for the border, windows for the band rows
    for p in range(n_b):
        acc = 0.0
        for m in range(F.q_ptr[p], F.q_ptr[p + 1]):
            acc += F.q_val[m] * b[q0 + F.q_col[m]]
        zb[p] -= acc
    qw_start, qw_val = F.qw_start, F.qw_val
    k_w = qw_val.shape[1]
    for r in range(qw_start.size):
        o = np.uint64(q0 + qw_start[r])
        acc = 0.0
        for k in range(k_w):
            acc += qw_val[r, k] * b[o + np.uint64(k)]
        zi[r] -= acc
    if n_i > 0:
        band_solve_factored(F.kl, F.ku, F.piv, F.lt, F.ut, F.dinv, zi)
    for m in range(F.bi_row.size):
        zb[F.bi_row[m]] -= F.bi_val[m] * zi[F.bi_col[m]]
    band_solve(F.Sbb, n_b - 1, n_b - 1, F.spiv, zb)
    WT = F.WT
    for c in range(n_b):  # zi -= W zb, by columns of W (rows of WT): contiguous, vectorised
        zc = zb[c]
        if zc != 0.0:
            for r in range(n_i):
                zi[r] -= WT[c, r] * zc
    inv_cj = 1.0 / F.cj[0]
    for r in range(g):
        x_r = zb[r]
        x[r] = x_r
    for k in range(n_q):
        p = pos[k]
        dv = zb[p] if p < n_b else zi[p - n_b]
        x[q0 + k] = (b[q0 + k] + dv) * inv_cj
        x[v0 + k] = dv


# --------------------------------------------------------------------------- structure
def _border_and_band(rows: np.ndarray, cols: np.ndarray, n_q: int,
                     forced: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Tether coordinates in the border (dense rows or columns, and ``forced``), and the band order of the rest.

    ``rows``, ``cols`` are the tether-tether couplings (coordinates 0..n_q-1) of
    the reduced system. The given order is kept where it is already banded
    (the FEM's node-major coordinates); otherwise reverse Cuthill-McKee is
    tried and kept if it narrows the band.
    """
    coupled = np.zeros((n_q, n_q), dtype=bool)  # symmetric pattern (n_q <= a few thousand)
    coupled[rows, cols] = True
    coupled |= coupled.T
    r, c = np.nonzero(coupled)
    counts = np.bincount(r, minlength=n_q)
    # dense: well above the typical coupling and over half the tether (FEM: the T(0) coordinates)
    dense = counts > max(2.0 * float(np.median(counts)), 0.5 * n_q)
    dense[forced] = True
    interior = np.nonzero(~dense)[0]
    place = np.full(n_q, -1, dtype=np.int64)
    place[interior] = np.arange(interior.size)
    inner = ~dense[r] & ~dense[c]
    ri, ci = place[r[inner]], place[c[inner]]
    width = int(np.abs(ri - ci).max(initial=0))
    order = interior
    if width > max(16, interior.size // 4):
        sub = sp.csr_matrix((np.ones(ri.size), (ri, ci)), shape=(interior.size, interior.size))
        perm = reverse_cuthill_mckee(sub, symmetric_mode=True)
        rank = np.empty_like(perm)
        rank[perm] = np.arange(perm.size)
        if int(np.abs(rank[ri] - rank[ci]).max(initial=0)) < width:
            order = interior[perm]
    return np.nonzero(dense)[0], order


class NewtonMatrix:
    """Workspace of the structured LU for one model's Jacobian pattern.

    Parameters
    ----------
    pattern : (n, n) sparse matrix
        Structural non-zeros of J (:meth:`EDTModel.jacobian_sparsity`); its
        CSC order is the order of the data passed to :meth:`factor`.
    n_q : int
        Number of tether coordinates (n = 24 + 2 n_q).
    border : sequence of int, optional
        Tether coordinates to put in the border whatever their coupling count:
        rows that couple both ends of the tether, like the tip row with the
        consistent end coupling (:attr:`EDTModel.border_coordinates`).
    """

    def __init__(self, pattern: sp.spmatrix, n_q: int, border=()):
        pattern = sp.csc_matrix(pattern)
        pattern.sort_indices()
        self.n_q = n_q
        g = S.N_GLOBAL
        if pattern.shape != (g + 2 * n_q, g + 2 * n_q):
            raise ValueError(f"pattern shape {pattern.shape} does not match n_q = {n_q}")
        self.pattern = pattern
        rows = pattern.indices.astype(np.int64)
        cols = np.repeat(np.arange(pattern.shape[1]), np.diff(pattern.indptr)).astype(np.int64)
        # reduced indices: globals 0..23, tether coordinate k -> 24 + k (q and q_dot columns merge)
        keep = rows < g
        keep |= rows >= g + n_q
        red_row = np.where(rows < g, rows, rows - n_q)
        red_col = np.where(cols < g, cols, np.where(cols < g + n_q, cols, cols - n_q))
        m = g + n_q
        tt = keep & (red_row >= g) & (red_col >= g)
        border_t, band_t = _border_and_band(red_row[tt] - g, red_col[tt] - g, n_q,
                                            np.asarray(border, dtype=np.int64))
        self.n_b = g + border_t.size
        self.n_i = band_t.size
        # reduced position of every reduced index (globals first, then border coordinates, then band)
        place = np.empty(m, dtype=np.int64)
        place[:g] = np.arange(g)
        place[g + border_t] = g + np.arange(border_t.size)
        place[g + band_t] = self.n_b + np.arange(self.n_i)
        self.pos = place[g:].copy()
        self._build_maps(rows, cols, keep, red_row, red_col, place)

    def _build_maps(self, rows, cols, keep, red_row, red_col, place) -> None:
        g, n_q, n_b = S.N_GLOBAL, self.n_q, self.n_b
        pr, pc = place[red_row], place[red_col]
        in_b_r, in_b_c = pr < n_b, pc < n_b
        is_q = (cols >= g) & (cols < g + n_q)
        band_off = np.where(keep & ~in_b_r & ~in_b_c, (pc - n_b) - (pr - n_b), 0)
        self.kl = int(max(0, -band_off.min(initial=0)))
        self.ku = int(max(0, band_off.max(initial=0)))
        n_i, width = self.n_i, 2 * self.kl + self.ku + 1
        # A_bb, A_ib (into W) and the band are views of one buffer; every entry of J bound for them has
        # its place in it (a q column's entry and its q_dot column's merge: two terms, in either order)
        self._blocks = np.zeros(n_b * n_b + n_i * n_b + n_i * width)
        self.Abb = self._blocks[:n_b * n_b].reshape(n_b, n_b)
        self.W = self._blocks[n_b * n_b:n_b * (n_b + n_i)].reshape(n_i, n_b)  # A_ib, then A_ii^-1 A_ib
        self.ab = self._blocks[n_b * (n_b + n_i):].reshape(n_i, width)
        bb, ib, ii = keep & in_b_r & in_b_c, keep & ~in_b_r & in_b_c, keep & ~in_b_r & ~in_b_c
        bi = keep & in_b_r & ~in_b_c
        dest = np.full(rows.size, -1, dtype=np.int64)
        dest[bb] = pr[bb] * n_b + pc[bb]
        dest[ib] = n_b * n_b + (pr[ib] - n_b) * n_b + pc[ib]
        dest[ii] = n_b * (n_b + n_i) + (pr[ii] - n_b) * width + (pc[ii] - pr[ii] + self.kl)
        self.to_entry = np.nonzero((dest >= 0) & ~is_q)[0]
        self.to_block = dest[self.to_entry]
        self.to_q_entry = np.nonzero((dest >= 0) & is_q)[0]
        self.to_q_block = dest[self.to_q_entry]
        self.is_q = is_q
        e_bi = np.nonzero(bi)[0]
        self.bi_entry, self.bi_row, self.bi_col = e_bi, pr[e_bi], pc[e_bi] - n_b
        e_q = np.nonzero(keep & is_q)[0]
        e_q = e_q[np.lexsort((cols[e_q], pr[e_q]))]  # by reduced row: the solve runs them as CSR rows
        border_q = pr[e_q] < n_b
        self.q_entry, self.q_col = e_q[border_q], cols[e_q[border_q]] - g
        self.q_ptr = np.concatenate([[0], np.cumsum(np.bincount(pr[self.q_entry], minlength=n_b))]).astype(np.int64)
        self.qw_start, self.qw_entry = _entry_windows(pr[e_q[~border_q]] - n_b, cols[e_q[~border_q]] - g,
                                                      e_q[~border_q], self.n_i, n_q)
        self.piv = np.zeros(n_i, dtype=np.int64)
        self.lt = np.zeros((n_i, self.kl))
        self.ut = np.zeros((n_i, self.kl + self.ku))
        self.dinv = np.zeros(n_i)
        self.Sbb = np.zeros((n_b, 3 * n_b - 2))
        self.spiv = np.zeros(n_b, dtype=np.int64)
        self.WT = np.zeros((n_b, n_i))
        self.bi_val = np.zeros(e_bi.size)
        self.q_val = np.zeros(self.q_entry.size)
        self.qw_val = np.zeros(self.qw_entry.shape)
        self.zb = np.zeros(n_b)
        self.zi = np.zeros(n_i)
        self.cj = np.zeros(1)  # the cj of the last factorisation (read by the solve)
        self._factors = None

    def factor(self, J: np.ndarray, cj: float) -> int:
        """Factor J (CSC data in the pattern's order) for IDA's ``cj``; 0 on success."""
        self.cj[0] = cj
        return int(factor(J, cj, self._blocks, self.to_entry, self.to_block, self.to_q_entry, self.to_q_block,
                          self.is_q, self.n_b, self.kl, self.ku, self.Abb,
                          self.ab, self.piv, self.lt, self.ut, self.dinv, self.Sbb, self.spiv, self.W, self.WT, self.bi_row,
                          self.bi_col, self.bi_val, self.bi_entry, self.q_val, self.q_entry, self.qw_val,
                          self.qw_entry))

    def factors(self) -> Factors:
        """The record the solve reads (views of this workspace)."""
        return Factors(**{name: getattr(self, name) for name in Factors._fields})

    def solve(self, b: np.ndarray, x: np.ndarray | None = None) -> np.ndarray:
        """``x = J^-1 b`` with the last factorisation."""
        x = np.empty_like(b) if x is None else x
        if self._factors is None:
            self._factors = self.factors()
        solve(b, x, self._factors)
        return x


def _entry_windows(rows, cols, entries, n_rows: int, n_cols: int) -> tuple[np.ndarray, np.ndarray]:
    """Row windows (:func:`edt_dynamics.tether.windows.windows`) of entry indices: ``(start (n_rows,), entry (n_rows, K))``.

    ``entry[r, k]`` is the index into J of the entry at row r, column
    ``start[r] + k``, or -1 where there is none (the windows of the matrix
    holding ``entry + 1``, exact in float64).
    """
    held = sp.csr_matrix((np.asarray(entries, dtype=float) + 1.0, (rows, cols)), shape=(n_rows, n_cols))
    start, values = windows(held)
    return start, values.astype(np.int64) - 1
