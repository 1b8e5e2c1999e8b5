"""What the model needs from a tether discretisation (the FEM of :mod:`.fem`, the AMM of :mod:`.amm`).

A discretisation represents the displacements ``(u, v, w)(s_bar, t)`` of
eq. (24) as linear maps of the tether coordinates ``q`` (FEM nodal values and
slopes, or AMM generalised coordinates), and tests the tether equation (17)
with its own weighting functions. Everything the model does with the tether
goes through the matrices of :class:`TetherDiscretisation`:

- ``basis`` (6P x n_q, sparse) gives ``u, v, w, du/ds, dv/ds, dw/ds`` at the P
  quadrature points: rows ``[k*P:(k+1)*P]`` hold field k in that order.
- the transpose of ``basis`` applied to the weighted integrand at the points
  is the weak form's right-hand side
  ``F_i = int f . N_i ds - (1/rho) int T . dN_i/ds ds`` for every test row i,
  the element integrals done by the configured quadrature rule (see
  :func:`edt_dynamics.kernels.equations`, which gets the arrays from
  :meth:`TetherDiscretisation.kernel_arrays`).
- ``mass`` is the Galerkin mass matrix ``int N_i N_j ds`` (eq. 59 without the
  B terms, which only enter the rows that the boundary conditions replace),
  with the tip row replaced by the dynamic boundary condition (38)/(40):
  ``row . q'' = B_L3``.
- ``tip`` gives ``w(L) = tip @ q`` and ``end_slopes`` give ``r'(0)``, ``r'(L)``,
  from which the model takes the end tensions T(0, t) and T(L, t).
- ``end_functions`` give the test functions of the consistent end
  reactions (one per end and component, 1 at its own end and 0 at the
  other; docs/model/end-coupling.md), and ``exact_rule`` a quadrature rule
  exact for their products with the fields (as for ``mass``): from them the
  discretisation precomputes ``end_phi``/``end_dphi`` at the quadrature
  points, ``end_mass`` (``int phi psi_j ds``), ``end_gamma`` (``int phi ds``)
  and ``gamma`` (``int`` of every test row, the uniform term's weights).
- optionally, ``test`` replaces ``basis`` transposed as the weak form's test
  rows (the AMM scales its test functions by 1/L), ``end_test`` adds the
  boundary term ``end_test @ T(L) / rho`` of the integration by parts for
  test functions that do not vanish at s = L (the AMM's longitudinal modes),
  and ``tip_scale`` scales the right-hand side B_L3 of the boundary row to
  match a scaled row of ``mass``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla

from .._jit import jit
from ..records import TetherArrays
from .windows import spans, windows


@jit
def csr_matvec(indptr, indices, data, x):
    """``A @ x`` for a CSR matrix given by its arrays (avoids scipy's per-call overhead)."""
    n = indptr.size - 1
    out = np.zeros(n)
    for i in range(n):
        acc = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            acc += data[k] * x[indices[k]]
        out[i] = acc
    return out


@jit
def csr_matvec2(indptr, indices, data, x, z):
    """``A @ x`` and ``A @ z`` in one pass."""
    n = indptr.size - 1
    out_x = np.zeros(n)
    out_z = np.zeros(n)
    for i in range(n):
        ax = 0.0
        az = 0.0
        for k in range(indptr[i], indptr[i + 1]):
            ax += data[k] * x[indices[k]]
            az += data[k] * z[indices[k]]
        out_x[i] = ax
        out_z[i] = az
    return out_x, out_z


@jit
def basis_coupling(indptr, indices, data, n_points):
    """Pairs of coordinates whose basis functions are both non-zero, in any fields, at one point.

    The structure of ``A^T A`` where ``A[p, j] != 0`` if coordinate j enters any
    field at quadrature point p: the couplings of the tether rows through the
    pointwise integrand. ``(indptr, indices, data)`` is the CSR basis, field k
    of point p in row ``k n_points + p``; explicit zeros do not couple.

    Returns
    -------
    rows, cols : int64 arrays
        Each coupled pair ``(i, j)`` once (both orders), grouped by row.
    """
    n_q = 0
    for k in range(indices.size):
        n_q = max(n_q, indices[k] + 1)
    n_fields = (indptr.size - 1) // n_points
    # A by points, duplicates across fields removed
    mark = -np.ones(n_q, dtype=np.int64)
    a_ptr = np.zeros(n_points + 1, dtype=np.int64)
    a_idx = np.empty(indices.size, dtype=np.int64)
    nnz = 0
    for p in range(n_points):
        for f in range(n_fields):
            r = f * n_points + p
            for k in range(indptr[r], indptr[r + 1]):
                j = indices[k]
                if data[k] != 0.0 and mark[j] != p:
                    mark[j] = p
                    a_idx[nnz] = j
                    nnz += 1
        a_ptr[p + 1] = nnz
    # A^T: the points of every coordinate
    t_ptr = np.zeros(n_q + 1, dtype=np.int64)
    for k in range(nnz):
        t_ptr[a_idx[k] + 1] += 1
    for j in range(n_q):
        t_ptr[j + 1] += t_ptr[j]
    t_idx = np.empty(nnz, dtype=np.int64)
    fill = t_ptr[:-1].copy()
    for p in range(n_points):
        for k in range(a_ptr[p], a_ptr[p + 1]):
            t_idx[fill[a_idx[k]]] = p
            fill[a_idx[k]] += 1
    # symbolic product A^T A, row by row
    bound = 0
    for p in range(n_points):
        bound += (a_ptr[p + 1] - a_ptr[p]) ** 2
    rows = np.empty(bound, dtype=np.int64)
    cols = np.empty(bound, dtype=np.int64)
    mark[:] = -1
    n = 0
    for i in range(n_q):
        for k in range(t_ptr[i], t_ptr[i + 1]):
            p = t_idx[k]
            for kk in range(a_ptr[p], a_ptr[p + 1]):
                j = a_idx[kk]
                if mark[j] != i:
                    mark[j] = i
                    rows[n] = i
                    cols[n] = j
                    n += 1
    return rows[:n], cols[:n]


class _CSR:
    """A CSR matrix's arrays, for the compiled products."""

    def __init__(self, matrix):
        m = sp.csr_matrix(matrix)
        m.sort_indices()
        self.indptr, self.indices, self.data = m.indptr, m.indices, m.data.astype(float)
        self.shape = m.shape

    def __matmul__(self, x):
        return csr_matvec(self.indptr, self.indices, self.data, x)


@dataclass
class TetherDiscretisation:
    """Linear maps between tether coordinates and fields (see module docstring).

    Attributes
    ----------
    name : str
        ``"fem"`` or ``"amm"``.
    length : float
        Unstretched tether length L (m).
    n_q : int
        Number of tether coordinates.
    s : (P,) array
        Quadrature points in s_bar (m).
    weights : (P,) array
        Quadrature weights (m), element lengths included.
    basis : sparse (6P, n_q)
        Fields at the quadrature points (see module docstring).
    mass : sparse (n_q, n_q)
        System mass matrix, tip row replaced by the boundary condition.
    tip_row : int
        Index of the boundary-condition row in ``mass``.
    tip : (n_q,) array
        ``w(L) = tip @ q``.
    end_slopes : (2, 3, n_q) array
        ``r'(0) - e3 = end_slopes[0] @ q`` and ``r'(L) - e3 = end_slopes[1] @ q``
        (components of du/ds, dv/ds, dw/ds).
    labels : list of str
        Name of each coordinate, e.g. ``"node3.du"``.
    evaluator : callable
        ``evaluator(s_points) -> sparse (6 len(s), n_q)``, the ``basis`` layout
        at arbitrary points.
    fit : callable
        ``fit(fields) -> q``: coordinates representing a smooth field given as
        ``fields(s) -> (6, len(s))`` (FEM: nodal interpolation; AMM: L2 projection).
    test : sparse (n_q, 6P), optional
        Weak-form test rows; default ``basis.T``.
    end_test : (n_q, 3) array, optional
        Test functions at s = L by component (boundary term, see above); default zero.
    tip_scale : float
        The boundary row of ``mass`` is ``tip_scale * tip``; its right-hand side is ``tip_scale * B_L3``.
    end_functions : callable
        ``end_functions(s) -> (phi, dphi)``, both ``(2, 3, len(s))``: the test
        functions of the end reactions at s = 0 and s = L by component, and
        their s-derivatives (-, 1/m).
    exact_rule : tuple of arrays
        ``(points, weights)`` on [0, L] integrating products of end functions
        and fields exactly (m, m).
    """

    name: str
    length: float
    n_q: int
    s: np.ndarray
    weights: np.ndarray
    basis: sp.csr_matrix
    mass: sp.csc_matrix
    tip_row: int
    tip: np.ndarray
    end_slopes: np.ndarray
    labels: list[str]
    evaluator: object
    fit: object
    end_functions: object = None
    exact_rule: tuple = None
    test: sp.csr_matrix = None
    end_test: np.ndarray = None
    tip_scale: float = 1.0
    end_phi: np.ndarray = field(default=None, repr=False)
    end_dphi: np.ndarray = field(default=None, repr=False)
    end_mass: np.ndarray = field(default=None, repr=False)
    end_gamma: np.ndarray = field(default=None, repr=False)
    gamma: np.ndarray = field(default=None, repr=False)
    _lu: object = field(default=None, repr=False)
    _mass: _CSR = field(default=None, repr=False)
    _windows: dict = field(default=None, repr=False)
    _eval_cache: dict = field(default_factory=dict, repr=False)
    _support: dict = field(default_factory=dict, repr=False)

    def __post_init__(self) -> None:
        if self.end_test is None:
            self.end_test = np.zeros((self.n_q, 3))
        self._mass = _CSR(self.mass)
        self._end_arrays()

    def _end_arrays(self) -> None:
        """The consistent coupling's constant arrays (see the class docstring)."""
        self.end_phi, self.end_dphi = (np.ascontiguousarray(a) for a in self.end_functions(self.s))
        points, w = self.exact_rule
        phi_x, _ = self.end_functions(points)
        fields = sp.csr_matrix(self.evaluator(points))  # sparse: a dense copy is ~1 GB at N_e = 1024
        n = points.size
        self.end_mass = np.empty((2, 3, self.n_q))
        for k in range(3):  # u, v, w rows of the field map
            field_T = fields[k * n:(k + 1) * n].T
            for end in range(2):
                self.end_mass[end, k] = field_T @ (phi_x[end, k] * w)
        self.end_gamma = (phi_x * w).sum(axis=2)
        P = self.n_points
        uniform = np.zeros((6 * P, 3))
        for k in range(3):
            uniform[k * P:(k + 1) * P, k] = self.weights
        test = self.basis.T if self.test is None else self.test
        self.gamma = np.ascontiguousarray(sp.csr_matrix(test) @ uniform)

    def end_support(self, end: int) -> np.ndarray:
        """Coordinates the reaction at ``end`` (0: s = 0, 1: s = L) depends on (computed once)."""
        if end not in self._support:
            self._support[end] = self._end_support(end)
        return self._support[end]

    def _end_support(self, end: int) -> np.ndarray:
        in_mass = np.any(self.end_mass[end] != 0.0, axis=0)
        at = np.any((self.end_phi[end] != 0.0) | (self.end_dphi[end] != 0.0), axis=0)  # (P,) points used
        B = sp.csr_matrix(self.basis)
        rows = np.concatenate([k * self.n_points + np.nonzero(at)[0] for k in range(6)])
        used = np.zeros(self.n_q, dtype=bool)
        sub = B[rows]
        used[sub.indices[sub.data != 0.0]] = True
        return np.nonzero(in_mass | used)[0]

    @property
    def n_points(self) -> int:
        """Number of quadrature points P."""
        return self.s.size

    def kernel_arrays(self, consistent: bool = True) -> TetherArrays:
        """What the compiled residual needs, as the named record :data:`edt_dynamics.records.TetherArrays`.

        ``consistent`` selects the end coupling (``model.end_coupling``). The
        maps are row windows (:mod:`.windows`), built once per discretisation.
        """
        if self._windows is None:
            test_T = self.basis if self.test is None else sp.csr_matrix(self.test).T
            ends = np.vstack([self.end_slopes.reshape(6, -1), self.tip[None, :]])
            self._windows = dict(zip(("ends", "b", "t", "m"),
                                     (windows(a) for a in (ends, self.basis, test_T, self.mass)), strict=True))
        w = self._windows
        c = np.ascontiguousarray
        return TetherArrays(
            n_q=self.n_q, tip_row=self.tip_row, ends_start=w["ends"][0], ends_win=w["ends"][1],
            b_start=w["b"][0], b_win=w["b"][1], t_start=w["t"][0], t_win=w["t"][1],
            s=c(self.s), weights=c(self.weights), end_test=c(self.end_test, dtype=float),
            tip_scale=float(self.tip_scale), end_phi=self.end_phi, end_dphi=self.end_dphi, end_mass=c(self.end_mass),
            end_gamma=c(self.end_gamma), gamma=self.gamma, consistent=bool(consistent),
            m_start=w["m"][0], m_win=w["m"][1], end_mass_span=spans(self.end_mass),
            end_point_span=spans((self.end_phi != 0.0) | (self.end_dphi != 0.0)),
        )

    def tip_displacement(self, q: np.ndarray) -> np.ndarray:
        """w(L) = ``tip @ q`` (m), for coordinates or their rates, ``(n_q,)`` or ``(k, n_q)``."""
        return np.asarray(q) @ self.tip

    def mass_times(self, x: np.ndarray) -> np.ndarray:
        """``mass @ x``."""
        return self._mass @ x

    def solve_mass(self, rhs: np.ndarray) -> np.ndarray:
        """Solve ``mass @ x = rhs`` (the LU is built at the first call: the residual form never needs it)."""
        if self._lu is None:
            self._lu = spla.splu(sp.csc_matrix(self.mass))
        return self._lu.solve(rhs)

    def evaluate(self, s_points: np.ndarray, q: np.ndarray) -> np.ndarray:
        """u, v, w, u', v', w' at arbitrary points: ``(6, len(s))`` or ``(6, len(s), k)``."""
        s_points = np.asarray(s_points, dtype=float)
        key = s_points.tobytes()
        matrix = self._eval_cache.get(key)
        if matrix is None:  # output grids repeat (every publish, every error time): build once
            if len(self._eval_cache) > 16:
                self._eval_cache.clear()
            matrix = self._eval_cache[key] = sp.csr_matrix(self.evaluator(s_points))
        out = matrix @ q
        return out.reshape((6, s_points.size) + out.shape[1:])
