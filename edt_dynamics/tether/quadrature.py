"""Quadrature rules on the element natural coordinate xi in [0, 1], eq. (61).

Rules are looked up by name in :data:`RULES`; each returns points and weights
with the weights summing to 1 (multiply by the element length ell_e).
"""

from __future__ import annotations

from collections.abc import Callable
from functools import lru_cache

import numpy as np


def gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    """n-point Gauss-Legendre rule on [0, 1]: exact for polynomials of degree 2n - 1.

    Returns fresh copies of a cached rule (numpy's eigenvalue solve costs ~0.1 ms a call).
    """
    x, w = _gauss_legendre(n)
    return x.copy(), w.copy()


@lru_cache(maxsize=64)
def _gauss_legendre(n: int) -> tuple[np.ndarray, np.ndarray]:
    x, w = np.polynomial.legendre.leggauss(n)
    return 0.5 * (x + 1.0), 0.5 * w


def simpson(n: int) -> tuple[np.ndarray, np.ndarray]:
    """Composite Simpson rule with ``n`` (odd) equally spaced points on [0, 1].

    The paper's reference rule uses 101 points per element (Sec. III.A).
    """
    if n < 3 or n % 2 == 0:
        raise ValueError(f"simpson rule needs an odd number of points >= 3, got {n}")
    x = np.linspace(0.0, 1.0, n)
    w = np.ones(n)
    w[1:-1:2] = 4.0
    w[2:-1:2] = 2.0
    return x, w / (3.0 * (n - 1))


RULES: dict[str, Callable[[int], tuple[np.ndarray, np.ndarray]]] = {
    "gauss": gauss_legendre,
    "simpson": simpson,
}


def rule(name: str, n: int) -> tuple[np.ndarray, np.ndarray]:
    """Points and weights of the rule ``name`` with ``n`` points."""
    try:
        return RULES[name](n)
    except KeyError:
        raise ValueError(f"unknown quadrature rule {name!r}: must be one of {sorted(RULES)}") from None
