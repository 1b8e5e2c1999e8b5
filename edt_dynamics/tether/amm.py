"""Assumed modes for the tether, paper Sec. II.B, eqs. (29)-(45) (docs/model/tether.md#assumed-modes).

The displacements are finite sums of generalised coordinates times mode
functions, eqs. (29)-(31): ``u = sum_j C_1j N_1j(s)``, ``v = sum_j C_2j N_2j(s)``
(transverse, ``j = 1..N_T``) and ``w = sum_j C_3j N_3j(s)`` (longitudinal,
``j = 1..N_L``). Coordinate layout: ``[C_11..C_1NT, C_21..C_2NT, C_31..C_3NL]``.

Transverse modes are the paper's sines (43)-(44), ``sqrt(2) sin(j pi s / L)``.
Longitudinal modes span the polynomials of degree <= N_L vanishing at s = 0,
in one of two bases (``discretization.longitudinal_basis``):

- ``monomial``: the paper's ``(s / L)^j``, eq. (45). Their Gram matrix (41)
  is a Hilbert-like matrix whose condition number grows about 40x per mode
  (Sec. IV's "practically useless" integration for large N_L).
- ``orthonormal``: the same space, nested in degree like the monomials, and
  orthonormal under the normalised mass inner product
  ``<f, g> = (1/L) int_0^L f g ds``; built in stable arithmetic from shifted
  Legendre polynomials (see :func:`orthonormal_coefficients`). Its Gram
  matrix is the identity, and its discrete solution is the monomials' one.

Galerkin projection uses the modes themselves as test functions, scaled by
1/L (the normalised inner product), so the mass matrix is dimensionless:
``M_1 = M_2 = I`` (eqs. 34-35) and ``M_3 = (1/L) int N_3i N_3j ds`` (eq. 41).
The forcing integrals (36), (37), (42) contain the tension gradient; the model
integrates it by parts (weak form), which for a longitudinal test function
leaves the boundary term ``T_3(L) N_3i(L) / (rho L)`` (the sines vanish at
both ends): it is handed to the model as ``end_test``. The last longitudinal
row (i = N_L) is replaced by the dynamic boundary condition (40),
``sum_j C_3j'' N_3j(L) = B_L3``, divided by ``|N_3(L)|`` (a row scaling that
leaves the equation unchanged and keeps the row of unit size like the others).
"""

from __future__ import annotations

import math

import numpy as np
import scipy.sparse as sp
from numpy.polynomial import legendre

from . import quadrature
from .discretisation import TetherDiscretisation

BASES = ("monomial", "orthonormal")


def transverse_modes(s: np.ndarray, L: float, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Sine modes (43)-(44) and their s-derivatives at ``s``: two ``(n_modes, len(s))`` arrays (-, 1/m)."""
    k = np.arange(1, n_modes + 1)[:, None] * math.pi / L
    return math.sqrt(2.0) * np.sin(k * s), math.sqrt(2.0) * k * np.cos(k * s)


def monomial_modes(s: np.ndarray, L: float, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """The paper's longitudinal modes ``(s/L)^j``, eq. (45), and their s-derivatives (-, 1/m)."""
    x = np.asarray(s, dtype=float) / L
    j = np.arange(1, n_modes + 1)[:, None]
    return x ** j, j * x ** (j - 1) / L


def orthonormal_coefficients(n_modes: int) -> np.ndarray:
    """Coefficients ``K`` of the orthonormal longitudinal modes in a shifted-Legendre basis.

    ``phi_k(x) = sum_j K[k, j] psi_j(x)``, ``x = s / L``, with
    ``psi_j(x) = P_j(2x - 1) - (-1)^j`` (j = 1..N_L): degree j, zero at x = 0.
    Their Gram matrix is known in closed form,
    ``int_0^1 psi_i psi_j dx = delta_ij / (2j + 1) + (-1)^(i+j)``, and is
    well conditioned (unlike the monomials'), so the inverse of its Cholesky
    factor gives an orthonormal basis without the cancellation of Gram-Schmidt
    on monomials. ``K`` is lower triangular: ``phi_1..phi_k`` span the same
    space as ``(s/L)^1..(s/L)^k`` for every k, so the rows (39) that remain
    after (40) replaces the last one test the same space as the paper's, and
    the discrete solution is the monomial basis's one, only well conditioned.
    """
    j = np.arange(1, n_modes + 1)
    sign = (-1.0) ** j
    gram = np.diag(1.0 / (2 * j + 1)) + np.outer(sign, sign)
    return np.linalg.inv(np.linalg.cholesky(gram))


def orthonormal_modes(s: np.ndarray, L: float, n_modes: int) -> tuple[np.ndarray, np.ndarray]:
    """Orthonormal longitudinal modes (see :func:`orthonormal_coefficients`) and their s-derivatives."""
    x = 2.0 * np.asarray(s, dtype=float) / L - 1.0
    psi = np.empty((n_modes, x.size))
    dpsi = np.empty((n_modes, x.size))
    for j in range(1, n_modes + 1):
        c = np.zeros(j + 1)
        c[j] = 1.0
        psi[j - 1] = legendre.legval(x, c) - (-1.0) ** j
        dpsi[j - 1] = legendre.legval(x, legendre.legder(c)) * 2.0 / L
    K = orthonormal_coefficients(n_modes)
    return K @ psi, K @ dpsi


LONGITUDINAL = {"monomial": monomial_modes, "orthonormal": orthonormal_modes}


class ModeSet:
    """Mode functions of all three components and the map to the basis layout."""

    def __init__(self, length: float, n_transverse: int, n_longitudinal: int, basis: str):
        if basis not in LONGITUDINAL:
            raise ValueError(f"unknown longitudinal basis {basis!r}: must be one of {BASES}")
        self.length = float(length)
        self.n_t, self.n_l = int(n_transverse), int(n_longitudinal)
        self.basis_name = basis
        self.n_q = 2 * self.n_t + self.n_l
        self.tip_row = self.n_q - 1  # eq. (40) replaces the last longitudinal row, as in the paper
        self.labels = ([f"u.mode{j}" for j in range(1, self.n_t + 1)] + [f"v.mode{j}" for j in range(1, self.n_t + 1)]
                       + [f"w.mode{j}" for j in range(1, self.n_l + 1)])

    def columns(self) -> list[slice]:
        """Coordinate ranges of u, v and w."""
        return [slice(0, self.n_t), slice(self.n_t, 2 * self.n_t), slice(2 * self.n_t, self.n_q)]

    def modes(self, s: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(N, dN/ds)]`` for u, v, w at ``s``, each ``(modes, len(s))``."""
        s = np.asarray(s, dtype=float)
        trans = transverse_modes(s, self.length, self.n_t)
        return [trans, trans, LONGITUDINAL[self.basis_name](s, self.length, self.n_l)]

    def basis_at(self, s: np.ndarray) -> sp.csr_matrix:
        """``(6 len(s), n_q)`` map from coordinates to u, v, w, u', v', w' at ``s``."""
        s = np.asarray(s, dtype=float)
        P = s.size
        B = np.zeros((6 * P, self.n_q))
        for c, (cols, (N, dN)) in enumerate(zip(self.columns(), self.modes(s), strict=True)):
            B[c * P:(c + 1) * P, cols] = N.T
            B[(3 + c) * P:(4 + c) * P, cols] = dN.T
        return sp.csr_matrix(B)


def _exact_rule(length: float) -> tuple[np.ndarray, np.ndarray]:
    """A Gauss rule on [0, L] that integrates products of the modes to round-off (for M and fits)."""
    xi, w = quadrature.gauss_legendre(200)
    return xi * length, w * length


def _gram(N: np.ndarray, w: np.ndarray, length: float) -> np.ndarray:
    """``(1/L) int N_i N_j ds`` for modes ``N`` sampled at the points of weights ``w``."""
    return (N * w) @ N.T / length


def _mass_matrix(modes: ModeSet) -> sp.csc_matrix:
    """Normalised mass ``(1/L) int N_i N_j ds`` per component, eqs. (34), (35), (41), with row (40).

    The boundary-condition row holds ``N_3(L) / |N_3(L)|`` (see the module docstring).
    """
    s, w = _exact_rule(modes.length)
    M = np.zeros((modes.n_q, modes.n_q))
    for cols, (N, _) in zip(modes.columns(), modes.modes(s), strict=True):
        M[cols, cols] = _gram(N, w, modes.length)
    tip = _tip_values(modes)
    M[modes.tip_row] = tip / np.linalg.norm(tip)
    return sp.csc_matrix(M)


def _tip_values(modes: ModeSet) -> np.ndarray:
    """``w(L) = tip @ q``: the longitudinal modes at s = L (eq. 40), zero for u and v."""
    tip = np.zeros(modes.n_q)
    tip[modes.columns()[2]] = modes.modes(np.array([modes.length]))[2][0][:, 0]
    return tip


def longitudinal_matrices(length: float, n_longitudinal: int, basis: str) -> tuple[np.ndarray, np.ndarray]:
    """The longitudinal block of the mass matrix as assembled (rows (41) and (40)) and the Gram matrix (41).

    Both ``(N_L, N_L)``, normalised by 1/L like the model's (see the module
    docstring); the conditioning study (Sec. IV) reports their condition numbers.
    """
    modes = ModeSet(length, 1, n_longitudinal, basis)
    cols = modes.columns()[2]
    assembled = _mass_matrix(modes).toarray()[cols, cols]
    s, w = _exact_rule(length)
    return assembled, _gram(modes.modes(s)[2][0], w, length)


def build_amm(length: float, n_transverse: int, n_longitudinal: int, basis: str, rule: str,
              points: int) -> TetherDiscretisation:
    """Assemble the AMM discretisation of eqs. (29)-(45).

    Parameters
    ----------
    length : float
        Unstretched tether length L (m).
    n_transverse, n_longitudinal : int
        N_T and N_L.
    basis : str
        Longitudinal basis, ``"monomial"`` (eq. 45) or ``"orthonormal"``.
    rule : str
        Quadrature rule name (see :mod:`edt_dynamics.tether.quadrature`).
    points : int
        Quadrature points over the whole tether.
    """
    modes = ModeSet(length, n_transverse, n_longitudinal, basis)
    xi, w = quadrature.rule(rule, points)
    s, weights = xi * length, w * length
    basis_q = modes.basis_at(s)
    at_end = modes.basis_at(np.array([0.0, length])).toarray().reshape(6, 2, modes.n_q)
    end_values = at_end[0:3, 1].T  # (n_q, 3): test functions at s = L, by component
    tip = _tip_values(modes)
    return TetherDiscretisation(
        name="amm", length=length, n_q=modes.n_q, s=s, weights=weights, basis=basis_q,
        mass=_mass_matrix(modes), tip_row=modes.tip_row, tip=tip,
        end_slopes=at_end[3:6].transpose(1, 0, 2), labels=modes.labels, evaluator=modes.basis_at,
        fit=lambda fields: _project(modes, fields),
        end_functions=lambda points: end_functions(modes, points), exact_rule=_exact_rule(length),
        test=sp.csr_matrix(basis_q.T) / length, end_test=end_values / length,
        tip_scale=1.0 / np.linalg.norm(tip),
    )


def end_functions(modes: ModeSet, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Test functions of the end reactions for the AMM (docs/model/end-coupling.md).

    At s = L: ``s / L`` for u and v (outside the sine span, whose modes all
    vanish there) and, for w, the mode of the boundary row (40) scaled to 1
    at L, so that the remaining longitudinal rows (39) with the reaction in
    their boundary term test functions that vanish at L. At s = 0:
    ``1 - phi_L`` for each component.

    Returns
    -------
    phi, dphi : (2, 3, len(s)) arrays
        Values (-) and s-derivatives (1/m).
    """
    s = np.asarray(s, dtype=float)
    L = modes.length
    N, dN = modes.modes(s)[2]
    tip_mode = modes.n_l - 1
    at_L = modes.modes(np.array([L]))[2][0][tip_mode, 0]
    phi_L = np.stack([s / L, s / L, N[tip_mode] / at_L])
    dphi_L = np.stack([np.full(s.size, 1.0 / L), np.full(s.size, 1.0 / L), dN[tip_mode] / at_L])
    return np.stack([1.0 - phi_L, phi_L]), np.stack([-dphi_L, dphi_L])


def _project(modes: ModeSet, fields) -> np.ndarray:
    """Coordinates of a field by least-squares (L2) projection on the modes, component by component.

    ``fields(s) -> (6, len(s))`` as for the FEM; a field in the span of the
    modes is reproduced to round-off (the MMS solutions of eqs. 82-84 are).
    The weighted least-squares solve (QR) avoids forming the Gram matrix,
    whose conditioning is the square of the sampled modes'.
    """
    s, w = _exact_rule(modes.length)
    f = fields(s)
    root = np.sqrt(w)
    q = np.zeros(modes.n_q)
    for c, (cols, (N, _)) in enumerate(zip(modes.columns(), modes.modes(s), strict=True)):
        q[cols] = np.linalg.lstsq(N.T * root[:, None], f[c] * root, rcond=None)[0]
    return q


def to_monomial(basis: str, coordinates: np.ndarray) -> np.ndarray:
    """Longitudinal coordinates in ``basis`` re-expressed on the monomials ``(s/L)^j`` of eq. (45).

    Lets results of either basis be compared with the paper's coordinates
    (85)-(90). ``coordinates``: ``(..., N_L)``.
    """
    coordinates = np.asarray(coordinates, dtype=float)
    n = coordinates.shape[-1]
    if basis == "monomial":
        return coordinates
    power = np.zeros((n, n + 1))  # psi_j in powers of x = s/L
    for j in range(1, n + 1):
        c = legendre.Legendre.basis(j, domain=[0.0, 1.0]).convert(kind=np.polynomial.Polynomial).coef
        power[j - 1, : c.size] = c
        power[j - 1, 0] -= (-1.0) ** j  # psi_j(0) = 0
    phi_power = orthonormal_coefficients(n) @ power[:, 1:]  # the constant terms are zero
    return coordinates @ phi_power
