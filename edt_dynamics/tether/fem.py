"""Cubic Hermite finite elements for the tether, eqs. (53)-(66).

Each of the N_e uniform elements has two nodes with displacement and slope
DOF for u, v and w. Per NOTES.md (errata 1 and 3) the third shape function is
``N3 = 3 xi^2 - 2 xi^3`` and the slope DOF are physical slopes ``du/ds_bar``,
so the slope shape functions are multiplied by the element length ell_e.

Coordinate layout (node-major, so the mass matrix is banded): node k holds
``(u, du, v, dv, w, dw)``; the boundary conditions of NOTES.md item 9 remove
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
        self.labels = [
            f"node{k}.{_KINDS[j]}{_COMPONENTS[c]}"
            for k in range(n_nodes) for c in range(3) for j in range(2) if free[k, c, j]
        ]

    def node_positions(self) -> np.ndarray:
        """s_bar of the nodes (m)."""
        return np.linspace(0.0, self.length, self.num_elements + 1)

    def basis_at(self, s: np.ndarray) -> sp.csr_matrix:
        """Sparse ``(6 len(s), n_q)`` map to u, v, w, u', v', w' at points ``s``."""
        s = np.asarray(s, dtype=float)
        elem = np.clip((s / self.ell).astype(int), 0, self.num_elements - 1)
        xi = s / self.ell - elem
        P = s.size
        rows, cols, vals = [], [], []
        for a in range(4):
            N, dN = hermite(xi, self.ell)
            node = elem + a // 2
            for c in range(3):
                col = self.index[node, c, a % 2]
                ok = col >= 0
                pts = np.nonzero(ok)[0]
                for deriv, table in ((0, N), (1, dN)):
                    rows.append((3 * deriv + c) * P + pts)
                    cols.append(col[ok])
                    vals.append(table[a][ok])
        return sp.csr_matrix(
            (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
            shape=(6 * P, self.n_q),
        )

    def element_points(self, xi: np.ndarray) -> np.ndarray:
        """s_bar of the points ``xi`` in every element, element-major, (N_e * G,)."""
        starts = self.node_positions()[:-1]
        return (starts[:, None] + self.ell * xi[None, :]).ravel()


def _mass_matrix(mesh: HermiteMesh) -> sp.csc_matrix:
    """Consistent mass ``int N_i N_j ds`` per component (exact: Gauss-5 on cubics)."""
    xi, w = quadrature.gauss_legendre(5)
    s = mesh.element_points(xi)
    W = np.tile(w * mesh.ell, mesh.num_elements)
    B = mesh.basis_at(s)
    P = s.size
    M = sp.csr_matrix((mesh.n_q, mesh.n_q))
    for c in range(3):
        Bc = B[c * P:(c + 1) * P]
        M = M + Bc.T @ sp.diags(W) @ Bc
    M = sp.lil_matrix(M)
    M[mesh.tip_row, :] = 0.0
    M[mesh.tip_row, mesh.tip_row] = 1.0  # w''(L) = B_L3, eq. (38)
    return sp.csc_matrix(M)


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
    return TetherDiscretisation(
        name="fem", length=length, n_q=mesh.n_q, s=s, weights=weights,
        basis=mesh.basis_at(s), mass=_mass_matrix(mesh), tip_row=mesh.tip_row, tip=tip,
        end_slopes=end_slopes, labels=mesh.labels, evaluator=mesh.basis_at,
        fit=lambda fields: _interpolate(mesh, fields),
    )


def _interpolate(mesh: HermiteMesh, fields) -> np.ndarray:
    """FEM coordinates that interpolate a field's nodal values and slopes.

    ``fields(s) -> (6, len(s))`` gives u, v, w, u', v', w' (m, -); it must
    satisfy the boundary conditions (values at constrained DOF are dropped).
    """
    f = fields(mesh.node_positions())
    full = np.stack([f[0:3].T, f[3:6].T], axis=-1)  # node, component, (value, slope)
    return full[mesh.free]
