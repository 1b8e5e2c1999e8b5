"""Cubic Hermite finite elements for the tether, eqs. (53)-(66) (docs/model/tether.md#finite-elements).

Each of the N_e uniform elements has two nodes with displacement and slope
DOF for u, v and w. Per docs/model/paper-notes.md (items 1 and 3) the third shape function is
``N3 = 3 xi^2 - 2 xi^3`` and the slope DOF are physical slopes ``du/ds_bar``,
so the slope shape functions are multiplied by the element length ell_e.

Coordinate layout (node-major, so the mass matrix is banded): node k holds
``(u, du, v, dv, w, dw)``; the boundary conditions of docs/model/paper-notes.md, item 9, remove
u, v, w at node 0 and u, v at node N_e. What is left is ``6 N_e + 1``
coordinates, among them ``w(L)``, whose row is replaced by eq. (38).
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from . import quadrature
from .discretisation import TetherDiscretisation

_COMPONENTS = ("u", "v", "w")
_KINDS = ("", "d")  # displacement, slope


def hermite(xi: np.ndarray, ell: float) -> tuple[np.ndarray, np.ndarray]:
    """Shape functions with physical slopes and their s_bar-derivatives, eqs. (62)-(65).

    Parameters
    ----------
    xi : (G,) array
        Natural coordinates in [0, 1], eq. (61).
    ell : float
        Element length ell_e (m).

    Returns
    -------
    N, dN : (4, G) arrays
        ``[N1, ell N2, N3, ell N4]`` and their derivatives with respect to s_bar (1/m).
    """
    x2, x3 = xi * xi, xi * xi * xi
    N = np.array([1 - 3 * x2 + 2 * x3, ell * (xi - 2 * x2 + x3), 3 * x2 - 2 * x3, ell * (x3 - x2)])
    dN = np.array([(-6 * xi + 6 * x2) / ell, 1 - 4 * xi + 3 * x2, (6 * xi - 6 * x2) / ell, 3 * x2 - 2 * xi])
    return N, dN


class HermiteMesh:
    """Uniform mesh and the map from full nodal DOF to free coordinates."""

    def __init__(self, length: float, num_elements: int):
        self.length = float(length)
        self.num_elements = int(num_elements)
        self.ell = self.length / self.num_elements
        n_nodes = self.num_elements + 1
        free = np.ones((n_nodes, 3, 2), dtype=bool)  # node, component, (value, slope)
        free[0, :, 0] = False  # r(0, t) = 0, eq. (18)
        free[-1, 0:2, 0] = False  # u(L) = v(L) = 0, eq. (19)
        self.free = free
        self.index = -np.ones(free.shape, dtype=int)
        self.index[free] = np.arange(int(free.sum()))
        self.n_q = int(free.sum())
        self.tip_row = int(self.index[-1, 2, 0])
        suffix = [f"{_KINDS[j]}{_COMPONENTS[c]}" for c in range(3) for j in range(2)]
        node, dof = np.nonzero(free.reshape(n_nodes, 6))  # free DOF in (node, component, kind) order
        self.labels = [f"node{k}.{suffix[d]}" for k, d in zip(node.tolist(), dof.tolist(), strict=True)]
        # columns of the four shape functions of every element by component, -1 where constrained:
        # node e + a // 2, DOF kind a % 2 for shape function a (eqs. 62-65)
        self.element_columns = self.index[np.arange(self.num_elements)[:, None, None] + np.array([0, 0, 1, 1]),
                                          np.arange(3)[:, None], np.array([0, 1, 0, 1])]  # (N_e, 3, 4)

    def locate(self, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Element of each point ``s`` (the last for s = L) and its natural coordinate xi, eq. (61)."""
        elem = np.clip((s / self.ell).astype(int), 0, self.num_elements - 1)
        return elem, s / self.ell - elem

    def node_positions(self) -> np.ndarray:
        """s_bar of the nodes (m)."""
        return np.linspace(0.0, self.length, self.num_elements + 1)

    def basis_at(self, s: np.ndarray) -> sp.csr_matrix:
        """Sparse ``(6 len(s), n_q)`` map to u, v, w, u', v', w' at points ``s``.

        Row ``k P + p`` holds field k (u, v, w, u', v', w') at point p: the
        four shape functions (62)-(65) of the element containing ``s[p]`` on the
        free coordinates of its two nodes, in increasing column order. Built in
        one vectorised pass straight into CSR arrays; entries whose shape
        function vanishes at the point (element ends) are kept as explicit zeros.
        """
        s = np.asarray(s, dtype=float)
        elem, xi = self.locate(s)
        P = s.size
        N, dN = hermite(xi, self.ell)  # (4, P): shape function a at point p
        cols = self.element_columns[elem].transpose(1, 0, 2)  # (component, point, shape function)
        vals = np.stack([N.T, dN.T])  # (deriv, P, 4)
        ok = np.broadcast_to(cols >= 0, (2, 3, P, 4))
        counts = ok.sum(axis=3).ravel()  # entries per row, rows (deriv, component, point) = 6P rows
        indptr = np.zeros(6 * P + 1, dtype=np.int32)
        np.cumsum(counts, out=indptr[1:])
        indices = np.broadcast_to(cols, (2, 3, P, 4))[ok].astype(np.int32)
        data = np.broadcast_to(vals[:, None], (2, 3, P, 4))[ok]
        return sp.csr_matrix((data, indices, indptr), shape=(6 * P, self.n_q))

    def element_points(self, xi: np.ndarray) -> np.ndarray:
        """s_bar of the points ``xi`` in every element, element-major, (N_e * G,)."""
        starts = self.node_positions()[:-1]
        return (starts[:, None] + self.ell * xi[None, :]).ravel()


def _mass_matrix(mesh: HermiteMesh) -> sp.csc_matrix:
    """Consistent mass ``int N_i N_j ds`` per component (exact: Gauss-5 on cubics), eq. (59).

    The tip row is replaced by the dynamic boundary condition ``w''(L) = B_L3``, eq. (38).
    Assembled straight into CSC arrays from the shape functions of every element:
    every product ``(W_p N_i(s_p)) N_j(s_p)`` is summed in increasing p, the
    order (and so the rounding) of the sparse product ``B^T diag(W) B`` per
    component with ``B = mesh.basis_at(s)``.
    """
    xi, w = quadrature.gauss_legendre(5)
    s = mesh.element_points(xi)
    W = np.tile(w * mesh.ell, mesh.num_elements)
    n = mesh.n_q
    elem, x = mesh.locate(s)
    N = hermite(x, mesh.ell)[0].T  # (P, 4): the basis values of mesh.basis_at(s), every component
    # products of shape functions a, b at point p on component c, in (c, p, a, b) order: p increasing per entry
    cols = mesh.element_columns[elem].transpose(1, 0, 2)  # (3, P, 4), -1 where constrained
    i = np.broadcast_to(cols[:, :, :, None], cols.shape + (4,))
    j = np.broadcast_to(cols[:, :, None, :], cols.shape + (4,))
    valid = (i >= 0) & (j >= 0)
    i, j = i[valid], j[valid]
    terms = np.broadcast_to((W[:, None] * N)[:, :, None] * N[:, None, :], valid.shape)[valid]
    keep = i != mesh.tip_row  # M[tip_row, :] = 0 ...
    i, j, terms = i[keep], j[keep], terms[keep]
    # entries of the band |i - j| <= bw, numbered in CSC order (column-major, rows increasing)
    bw = int(np.abs(i - j).max(initial=0))
    cell = j * (2 * bw + 1) + (i - j + bw)
    tip = mesh.tip_row * (2 * bw + 1) + bw
    present = np.zeros(n * (2 * bw + 1), dtype=bool)
    present[cell] = True
    present[tip] = True  # ... and M[tip_row, tip_row] = 1
    slot = np.cumsum(present) - 1
    # bincount sums sequentially in the order of ``terms``: the sparse product's rounding
    data = np.bincount(slot[cell], weights=terms, minlength=int(slot[-1]) + 1)
    data[slot[tip]] = 1.0
    cells = np.flatnonzero(present)
    nonzero = data != 0.0  # the sparse product drops exact zeros
    cells, data = cells[nonzero], data[nonzero]
    cols = cells // (2 * bw + 1)
    rows = cols + cells % (2 * bw + 1) - bw
    indptr = np.zeros(n + 1, dtype=np.int32)
    np.cumsum(np.bincount(cols, minlength=n), out=indptr[1:])
    return sp.csc_matrix((data, rows.astype(np.int32), indptr), shape=(n, n))


def build_fem(length: float, num_elements: int, rule: str, points: int) -> TetherDiscretisation:
    """Assemble the FEM discretisation of eqs. (46)-(66).

    Parameters
    ----------
    length : float
        Unstretched tether length L (m).
    num_elements : int
        Number of uniform elements N_e.
    rule : str
        Quadrature rule name (see :mod:`edt_dynamics.tether.quadrature`).
    points : int
        Quadrature points per element.
    """
    mesh = HermiteMesh(length, num_elements)
    xi, w = quadrature.rule(rule, points)
    s = mesh.element_points(xi)
    weights = np.tile(w * mesh.ell, num_elements)
    tip = np.zeros(mesh.n_q)
    tip[mesh.tip_row] = 1.0
    ends = mesh.basis_at(np.array([0.0, length])).toarray().reshape(6, 2, mesh.n_q)
    end_slopes = ends[3:6].transpose(1, 0, 2)  # (end, component, n_q)
    xi5, w5 = quadrature.gauss_legendre(5)  # exact for the products of cubics, as for the mass matrix
    return TetherDiscretisation(
        name="fem", length=length, n_q=mesh.n_q, s=s, weights=weights,
        basis=mesh.basis_at(s), mass=_mass_matrix(mesh), tip_row=mesh.tip_row, tip=tip,
        end_slopes=end_slopes, labels=mesh.labels, evaluator=mesh.basis_at,
        fit=lambda fields: _interpolate(mesh, fields),
        end_functions=lambda points: end_value_functions(mesh, points),
        exact_rule=(mesh.element_points(xi5), np.tile(w5 * mesh.ell, num_elements)),
    )


def end_value_functions(mesh: HermiteMesh, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Test functions of the end reactions: the value shape functions of the end nodes.

    ``N1`` of the first element (1 at s = 0) and ``N3`` of the last (1 at
    s = L), eqs. (62), (64), the same for u, v and w: the rows of the
    constrained end displacements that the boundary conditions remove
    (docs/model/end-coupling.md).

    Returns
    -------
    phi, dphi : (2, 3, len(s)) arrays
        Values (-) and s-derivatives (1/m).
    """
    s = np.asarray(s, dtype=float)
    ell, L = mesh.ell, mesh.length
    phi, dphi = np.zeros((2, 3, s.size)), np.zeros((2, 3, s.size))
    for end, (xi, a) in enumerate(((s / ell, 0), ((s - (L - ell)) / ell, 2))):
        inside = (xi >= 0.0) & (xi <= 1.0)
        N, dN = hermite(np.clip(xi, 0.0, 1.0), ell)
        phi[end] = np.where(inside, N[a], 0.0)
        dphi[end] = np.where(inside, dN[a], 0.0)
    return phi, dphi


def _interpolate(mesh: HermiteMesh, fields) -> np.ndarray:
    """FEM coordinates that interpolate a field's nodal values and slopes.

    ``fields(s) -> (6, len(s))`` gives u, v, w, u', v', w' (m, -); it must
    satisfy the boundary conditions (values at constrained DOF are dropped).
    """
    f = fields(mesh.node_positions())
    full = np.stack([f[0:3].T, f[3:6].T], axis=-1)  # node, component, (value, slope)
    return full[mesh.free]
