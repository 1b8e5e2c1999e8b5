"""Cubic Hermite elements, eqs. (61)-(66) with items 1 and 3 of docs/model/paper-notes.md."""

import numpy as np
import pytest

from edt_dynamics.tether import fem, quadrature


def test_shape_functions_interpolate_nodal_values_and_physical_slopes():
    ell = 625.0
    N, dN = fem.hermite(np.array([0.0, 1.0]), ell)
    # N1(0)=1, N3(1)=1 (erratum 1: N3 = 3 xi^2 - 2 xi^3), slope functions carry ell (erratum 3)
    np.testing.assert_allclose(N[:, 0], [1, 0, 0, 0], atol=1e-15)
    np.testing.assert_allclose(N[:, 1], [0, 0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(dN[:, 0], [0, 1, 0, 0], atol=1e-15)
    np.testing.assert_allclose(dN[:, 1], [0, 0, 0, 1], atol=1e-15)


def test_shape_function_derivatives_match_finite_differences():
    ell, xi, h = 300.0, np.linspace(0.05, 0.95, 7), 1e-6
    N_p, _ = fem.hermite(xi + h, ell)
    N_m, _ = fem.hermite(xi - h, ell)
    _, dN = fem.hermite(xi, ell)
    np.testing.assert_allclose(dN, (N_p - N_m) / (2 * h * ell), rtol=1e-7, atol=1e-10)


def test_mass_matrix_matches_textbook_hermite_element():
    # Consistent mass of a Hermite beam element with physical slopes:
    # ell/420 [[156, 22l, 54, -13l], ...] (e.g. Cook et al., Concepts and Applications of FEA, 4th ed.).
    L, ne = 1000.0, 1
    mesh = fem.HermiteMesh(L, ne)
    xi, w = quadrature.gauss_legendre(5)
    B = mesh.basis_at(mesh.element_points(xi)).toarray()
    P = xi.size
    Bw = B[2 * P:3 * P]  # w component: free DOF are w'(0), w(L), w'(L)
    M = Bw.T @ np.diag(w * L) @ Bw
    cols = [mesh.index[0, 2, 1], mesh.index[1, 2, 0], mesh.index[1, 2, 1]]
    l = L
    ref = l / 420 * np.array([[4 * l * l, 13 * l, -3 * l * l], [13 * l, 156, -22 * l], [-3 * l * l, -22 * l, 4 * l * l]])
    np.testing.assert_allclose(M[np.ix_(cols, cols)], ref, rtol=1e-12)


def test_cubics_are_represented_exactly():
    L = 20_000.0
    disc = fem.build_fem(L, 4, "gauss", 5)

    def field(s):
        x = s / L
        out = np.zeros((6, s.size))
        out[0] = 3.0 * x * (1 - x)  # u(0) = u(L) = 0
        out[3] = 3.0 * (1 - 2 * x) / L
        out[2] = 2.0 * x**3 - x**2
        out[5] = (6.0 * x**2 - 2.0 * x) / L
        return out

    q = disc.fit(field)
    s = np.linspace(0, L, 37)
    np.testing.assert_allclose(disc.evaluate(s, q), field(s), atol=1e-12)


@pytest.mark.parametrize("ne", [1, 3, 16])
def test_free_coordinate_count_and_tip_row(ne):
    mesh = fem.HermiteMesh(20_000.0, ne)
    assert mesh.n_q == 6 * ne + 1  # 6(N_e+1) minus u,v,w at node 0 and u,v at node N_e
    assert mesh.labels[mesh.tip_row] == f"node{ne}.w"


def test_simpson_and_gauss_rules_integrate_polynomials():
    for n in (5, 101):
        x, w = quadrature.simpson(n)
        assert np.isclose(np.sum(w * x**3), 0.25, rtol=1e-14)
    x, w = quadrature.gauss_legendre(5)
    assert np.isclose(np.sum(w * x**9), 0.1, rtol=1e-13)
    with pytest.raises(ValueError, match="odd number"):
        quadrature.simpson(100)
    with pytest.raises(ValueError, match="unknown quadrature rule 'trapz'"):
        quadrature.rule("trapz", 3)


def _reference_basis(mesh, s):
    """The basis point by point: element, natural coordinate, the four shape functions (62)-(65)."""
    P = s.size
    B = np.zeros((6 * P, mesh.n_q))
    for p, sp_ in enumerate(s):
        e = min(int(sp_ / mesh.ell), mesh.num_elements - 1)
        N, dN = fem.hermite(np.array([sp_ / mesh.ell - e]), mesh.ell)
        for a in range(4):
            for c in range(3):
                col = mesh.index[e + a // 2, c, a % 2]
                if col >= 0:
                    B[c * P + p, col] = N[a, 0]
                    B[(3 + c) * P + p, col] = dN[a, 0]
    return B


@pytest.mark.parametrize("ne", [1, 3, 7])
def test_vectorised_basis_matches_the_pointwise_construction(ne):
    mesh = fem.HermiteMesh(1000.0, ne)
    xi, _ = quadrature.simpson(5)  # element ends included: points on the element boundaries
    s = np.concatenate([mesh.element_points(xi), [0.0, 1000.0, 433.3]])
    B = mesh.basis_at(s)
    np.testing.assert_array_equal(B.toarray(), _reference_basis(mesh, s))
    assert B.has_sorted_indices


@pytest.mark.parametrize("ne", [1, 2, 5, 16])
def test_assembled_mass_matrix_matches_dense_quadrature(ne):
    """Straight CSC assembly = B^T diag(W) B per component with the tip row replaced by eq. (38)."""
    mesh = fem.HermiteMesh(20_000.0, ne)
    xi, w = quadrature.gauss_legendre(5)
    s = mesh.element_points(xi)
    B, W, P = _reference_basis(mesh, s), np.tile(w * mesh.ell, ne), s.size
    ref = sum(B[c * P:(c + 1) * P].T @ np.diag(W) @ B[c * P:(c + 1) * P] for c in range(3))
    ref[mesh.tip_row] = 0.0
    ref[mesh.tip_row, mesh.tip_row] = 1.0
    M = fem._mass_matrix(mesh)
    assert M.format == "csc" and M.has_sorted_indices
    np.testing.assert_allclose(M.toarray(), ref, rtol=1e-13, atol=1e-13 * np.abs(ref).max())
    np.testing.assert_array_equal(M.toarray() != 0, ref != 0)  # no missing and no spurious entries
