"""The IGRF-14 main field at an epoch and the Greenwich sidereal angle (docs/model/equations.md#igrf-main-field).

The field is the gradient of the internal potential

    V = a sum_{n=1}^{N} (a / r)^(n+1) sum_{m=0}^{n} (g_nm cos m phi + h_nm sin m phi) P_n^m(cos theta),

``B = -grad V``, with the Schmidt semi-normalised associated Legendre
functions P_n^m, the reference radius a = 6,371.2 km, colatitude theta and
east longitude phi in Earth-fixed (ECEF) axes. The coefficients are those
of IGRF-14 (IAGA Working Group V-MOD, Alken et al., "International
Geomagnetic Reference Field: the fourteenth generation", 2025; coefficient
file doi:10.5281/zenodo.14012302), shipped as ``data/IGRF14.shc`` (the
file distributed with the MIT-licensed ``ppigrf`` package, whose 2030.0
column is the 2025.0 model plus five years of its secular variation). At a
date the coefficients are interpolated linearly in time between the two
5-year models around it, as IGRF prescribes; a run keeps the epoch's
interval's rate, ``g(t) = g(epoch) + g_dot t``.

The kernel :func:`main_field_t` is allocation-free (scalars only) and
nonsingular at the poles: for m >= 1 it carries ``P_n^m / sin(theta)``,
which is regular, so ``B_phi`` needs no division by sin(theta).
"""

from __future__ import annotations

import datetime
import math
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import numpy as np

from ._jit import jit

#: The IGRF-14 coefficient file (IAGA V-MOD, doi:10.5281/zenodo.14012302; see data/README.md)
IGRF14_FILE = Path(__file__).with_name("data") / "IGRF14.shc"
#: Highest degree of the IGRF main field
MAX_DEGREE = 13
#: Reference radius of IGRF (m)
IGRF_RADIUS = 6_371_200.0
_J2000 = datetime.datetime(2000, 1, 1, 12, tzinfo=datetime.timezone.utc)


@lru_cache(maxsize=1)
def read_shc(path: Path = IGRF14_FILE) -> tuple[list[datetime.datetime], np.ndarray, np.ndarray]:
    """The models of a .shc file: their dates and ``g, h`` of shape (n_models, 14, 14) (nT), ``[k, n, m]``."""
    lines = [ln for ln in path.read_text().splitlines() if ln.strip() and not ln.startswith("#")]
    years = [float(v) for v in lines[1].split()]
    dates = [datetime.datetime(int(y), 1, 1, tzinfo=datetime.timezone.utc) for y in years]
    if any(y != int(y) for y in years):
        raise ValueError(f"{path}: model years must be whole years")
    g = np.zeros((len(years), MAX_DEGREE + 1, MAX_DEGREE + 1))
    h = np.zeros_like(g)
    for ln in lines[2:]:
        n, m, *values = ln.split()
        n, m = int(n), int(m)
        (g if m >= 0 else h)[:, n, abs(m)] = [float(v) for v in values]
    return dates, g, h


@dataclass(frozen=True)
class MainField:
    """IGRF coefficients at an epoch and their rates, in tesla, as the kernels read them.

    Attributes
    ----------
    g, h : (14, 14) arrays
        g_nm, h_nm at the epoch (T), ``[n, m]``; zero above ``degree``.
    g_rate, h_rate : (14, 14) arrays
        Their secular variation (T/s).
    degree : int
        Highest degree N.
    """

    g: np.ndarray
    h: np.ndarray
    g_rate: np.ndarray
    h_rate: np.ndarray
    degree: int

    @classmethod
    def at(cls, epoch: datetime.datetime, degree: int) -> MainField:
        """IGRF-14 to ``degree`` at ``epoch`` (aware datetime), with the rate of the 5-year interval holding it."""
        dates, g, h = read_shc()
        k = max(i for i, d in enumerate(dates[:-1]) if d <= epoch) if epoch >= dates[0] else -1
        if k < 0 or epoch >= dates[-1]:
            raise ValueError(f"epoch {epoch.isoformat()} is outside IGRF-14 ({dates[0].year}-{dates[-1].year})")
        span = (dates[k + 1] - dates[k]).total_seconds()
        since = (epoch - dates[k]).total_seconds()
        keep = np.zeros((MAX_DEGREE + 1, MAX_DEGREE + 1))
        keep[1:degree + 1, :] = 1.0
        g_rate, h_rate = (g[k + 1] - g[k]) / span * keep, (h[k + 1] - h[k]) / span * keep
        return cls(g=1e-9 * (g[k] * keep + g_rate * since), h=1e-9 * (h[k] * keep + h_rate * since),
                   g_rate=1e-9 * g_rate, h_rate=1e-9 * h_rate, degree=degree)


def julian_date(when: datetime.datetime) -> float:
    """Julian date of an aware datetime (days)."""
    return 2451545.0 + (when - _J2000).total_seconds() / 86400.0


def gmst_1982(when: datetime.datetime) -> float:
    """Greenwich mean sidereal time, IAU 1982 (Aoki et al. 1982), of a UTC datetime, in [0, 2 pi) (rad).

    ``GMST = 67310.54841 s + (876600 h + 8640184.812866 s) T + 0.093104 s T^2 - 6.2e-6 s T^3``
    with T the Julian centuries of UT1 from J2000 (Vallado, *Fundamentals of
    Astrodynamics and Applications*, 4th ed., eq. 3-47). UT1 is taken as UTC:
    |UT1 - UTC| < 0.9 s, at most 6.6e-5 rad.
    """
    T = (julian_date(when) - 2451545.0) / 36525.0
    seconds = 67310.54841 + (876600.0 * 3600.0 + 8640184.812866) * T + 0.093104 * T * T - 6.2e-6 * T**3
    return (seconds % 86400.0) * (2.0 * math.pi / 86400.0)


def _recursion_coefficients() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The constants of the Schmidt recursions: ``(2n - 1) / sqrt(n^2 - m^2)``, ``sqrt((n - 1)^2 - m^2) / sqrt(n^2 - m^2)``
    for n > m, and ``sqrt((2m - 1) / (2m))`` for the diagonal (m >= 2)."""
    a1, a2, diag = np.zeros((MAX_DEGREE + 1,) * 2), np.zeros((MAX_DEGREE + 1,) * 2), np.zeros(MAX_DEGREE + 1)
    for m in range(MAX_DEGREE + 1):
        if m >= 2:
            diag[m] = math.sqrt((2.0 * m - 1.0) / (2.0 * m))
        for n in range(m + 1, MAX_DEGREE + 1):
            a1[n, m] = (2.0 * n - 1.0) / math.sqrt(n * n - m * m)
            a2[n, m] = math.sqrt((n - 1.0) ** 2 - m * m) / math.sqrt(n * n - m * m)
    return a1, a2, diag


#: compiled in as constants: the square roots are most of the recursion's cost
_A1, _A2, _DIAG = _recursion_coefficients()


@jit
def main_field_t(x, g, h, g_rate, h_rate, t, radius, degree):
    """B = -grad V at the Earth-fixed position ``x`` at sim time ``t``, Earth-fixed components (tuples, T).

    Parameters
    ----------
    x : tuple
        Position in ECEF axes (m).
    g, h, g_rate, h_rate : (14, 14) arrays
        Coefficients at t = 0 (T) and their rates (T/s), ``[n, m]``.
    t : float
        Time since the epoch (s).
    radius : float
        Reference radius a (m).
    degree : int
        Highest degree N.
    """
    rho = math.sqrt(x[0] * x[0] + x[1] * x[1])
    r = math.sqrt(rho * rho + x[2] * x[2])
    ct, st = x[2] / r, rho / r
    cp, sp = (x[0] / rho, x[1] / rho) if rho > 0.0 else (1.0, 0.0)
    q = radius / r
    B_r = B_t = B_p = 0.0
    diag, d_diag = 1.0, 0.0  # P_m^m (m = 0), or P_m^m / sin(theta) (m >= 1); and dP_m^m / dtheta
    q_m = q * q  # (a / r)^(m + 2)
    c_m, s_m = 1.0, 0.0  # cos(m phi), sin(m phi)
    for m in range(degree + 1):
        if m == 1:
            diag, d_diag = 1.0, ct  # P_1^1 = sin(theta)
        elif m >= 2:
            k = _DIAG[m]
            diag, d_diag = k * st * diag, k * (ct * diag * st + st * d_diag)  # P_m^m = k sin P_{m-1}^{m-1}
        pr = st if m >= 1 else 1.0  # P = pr * (carried value)
        Q2 = dP2 = 0.0  # degree n - 2
        Q1, dP1 = diag, d_diag  # degree n - 1 (starts at n = m)
        q_n = q_m
        for n in range(m, degree + 1):
            if n == m:
                Q, dP = diag, d_diag
            else:
                a1, a2 = _A1[n, m], _A2[n, m]
                Q = a1 * ct * Q1 - a2 * Q2
                dP = a1 * (ct * dP1 - st * pr * Q1) - a2 * dP2
                Q2, dP2, Q1, dP1 = Q1, dP1, Q, dP
            if n >= 1:
                gnm, hnm = g[n, m] + g_rate[n, m] * t, h[n, m] + h_rate[n, m] * t
                cos_part = gnm * c_m + hnm * s_m
                B_r += (n + 1.0) * q_n * cos_part * pr * Q
                B_t -= q_n * cos_part * dP
                B_p += q_n * m * (gnm * s_m - hnm * c_m) * Q  # (1 / sin) P = Q for m >= 1; m = 0 adds nothing
            q_n *= q
        q_m *= q
        c_m, s_m = c_m * cp - s_m * sp, s_m * cp + c_m * sp
    # spherical (r, theta, phi) -> ECEF
    return (st * cp * B_r + ct * cp * B_t - sp * B_p, st * sp * B_r + ct * sp * B_t + cp * B_p, ct * B_r - st * B_t)


def main_field(field: MainField, x_ecef: np.ndarray, t: float = 0.0) -> np.ndarray:
    """:func:`main_field_t` at the columns of ``x_ecef`` ((3, n), m): B in ECEF components ((3, n), T)."""
    x = np.asarray(x_ecef, dtype=float).reshape(3, -1)
    out = np.empty(x.shape)
    for j in range(x.shape[1]):
        out[:, j] = main_field_t((x[0, j], x[1, j], x[2, j]), field.g, field.h, field.g_rate, field.h_rate, t,
                                 IGRF_RADIUS, field.degree)
    return out.reshape(np.shape(x_ecef))
