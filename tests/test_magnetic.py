"""Tilted, Earth-fixed dipole field (edt_dynamics.magnetic), eq. (23) of Ellis & Hall 2009.

Independent references: the IGRF-14 coefficient file shipped with ppigrf
(IGRF14.shc, epoch 2025.0 column) and ppigrf's own field evaluation truncated to
degree 1; the closed-form dipole results at the geomagnetic equator and pole
derived from eq. (23); Maxwell's equations (div B = 0, curl B = 0 outside the
source).
"""

from __future__ import annotations

import math
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from edt_dynamics.frames import rot3
from edt_dynamics.magnetic import Dipole, dipole_field
from edt_dynamics.parameters import EnvironmentParameters

try:
    import ppigrf
except ImportError:  # optional test dependency (pyproject [test] extra)
    ppigrf = None

needs_ppigrf = pytest.mark.skipif(ppigrf is None, reason="ppigrf is not installed")

ENV = EnvironmentParameters()
DIPOLE = Dipole.from_environment(ENV)


def _shc_coefficients(path: Path, epoch: float) -> dict[tuple[int, int], float]:
    """Read one epoch column of a .shc file.

    Format (IGRF .shc, as read by ppigrf.read_shc): '#' comment lines, then a line
    'N_MIN N_MAX NTIMES SP_ORDER N_STEPS [start end]', then a line of the NTIMES
    epochs, then one row per coefficient 'n m value(epoch_1) ... value(epoch_NTIMES)'
    with m < 0 denoting h_n^|m| and m >= 0 denoting g_n^m (nT).
    """
    lines = path.read_text().splitlines()
    rows = [line.split() for line in lines if line.strip() and not line.startswith("#")]
    ntimes = int(rows[0][2])
    epochs = [float(x) for x in rows[1]]
    assert len(epochs) == ntimes
    col = epochs.index(epoch)
    out = {}
    for row in rows[2:]:
        assert len(row) == 2 + ntimes
        out[(int(row[0]), int(row[1]))] = float(row[2 + col])
    return out


@pytest.fixture(scope="module")
def igrf14_2025():
    path = Path(ppigrf.__file__).parent / "IGRF14.shc"
    return _shc_coefficients(path, 2025.0)


@needs_ppigrf
def test_default_coefficients_are_igrf14_2025(igrf14_2025):
    # docs/model/paper-notes.md: dipole from IGRF degree-1 coefficients at epoch 2025.0.
    assert ENV.igrf_g10_nT == igrf14_2025[(1, 0)]
    assert ENV.igrf_g11_nT == igrf14_2025[(1, 1)]
    assert ENV.igrf_h11_nT == igrf14_2025[(1, -1)]


def test_default_tilt_and_strength():
    # docs/model/paper-notes.md: tilt about 9-10 deg; mu_M = R^3 sqrt(g10^2 + g11^2 + h11^2).
    assert 9.0 < math.degrees(DIPOLE.tilt) < 10.0
    g = math.sqrt(ENV.igrf_g10_nT**2 + ENV.igrf_g11_nT**2 + ENV.igrf_h11_nT**2) * 1e-9
    assert DIPOLE.mu_M == pytest.approx(ENV.earth_radius**3 * g, rel=1e-14)
    # About 7.7e15 T m^3 (8e22 A m^2 times mu0/4pi = 1e-7).
    assert 7e15 < DIPOLE.mu_M < 8.5e15
    assert np.linalg.norm(DIPOLE.u_ECEF) == pytest.approx(1.0, abs=1e-15)


def test_axis_points_to_geomagnetic_north_pole():
    # u is the geomagnetic north pole direction (northern hemisphere); for epoch 2025 the
    # north geomagnetic pole is at about 80.8 N, 72.7 W (from -(g11, h11, g10)).
    u = DIPOLE.u_ECEF
    assert u[2] > 0
    lat = math.degrees(math.asin(u[2]))
    lon = math.degrees(math.atan2(u[1], u[0]))
    g11, h11, g10 = ENV.igrf_g11_nT, ENV.igrf_h11_nT, ENV.igrf_g10_nT
    assert lat == pytest.approx(90.0 - math.degrees(math.acos(-g10 / math.hypot(g10, g11, h11))), abs=1e-12)
    assert lon == pytest.approx(math.degrees(math.atan2(-h11, -g11)), abs=1e-12)
    assert 80.0 < lat < 81.5 and -74.0 < lon < -71.0


def test_field_off_gives_zero_strength():
    dip = Dipole.from_environment(EnvironmentParameters(magnetic_field=False))
    assert dip.mu_M == 0.0
    B = dipole_field(dip.mu_M, dip.axis_N(0.0), np.array([7e6, 0.0, 0.0]))
    np.testing.assert_array_equal(B, 0.0)


# ---------------------------------------------------------------------------
# Eq. (23): B = mu_M / |R|^3 [u - 3 (u . R) R / |R|^2]
# ---------------------------------------------------------------------------


def _perpendicular(u: np.ndarray, angle: float) -> np.ndarray:
    a = np.cross(u, [1.0, 0.0, 0.0])
    a /= np.linalg.norm(a)
    b = np.cross(u, a)
    return math.cos(angle) * a + math.sin(angle) * b


@pytest.mark.parametrize("angle", [0.0, 1.0, 2.5, 4.0])
def test_field_on_geomagnetic_equator(angle):
    # R . u = 0 in eq. (23): B = mu_M / R^3 u (points geomagnetic north, as on Earth).
    u = DIPOLE.u_ECEF
    R = 6.9e6 * _perpendicular(u, angle)
    B = dipole_field(DIPOLE.mu_M, u, R)
    np.testing.assert_allclose(B, DIPOLE.mu_M / 6.9e6**3 * u, rtol=1e-13, atol=1e-20)


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_field_at_geomagnetic_poles(sign):
    # R = +-|R| u in eq. (23): u - 3 u = -2 u at both poles, i.e. the field points
    # into the Earth at the north geomagnetic pole and out of it at the south one.
    u = DIPOLE.u_ECEF
    r = 7.2e6
    B = dipole_field(DIPOLE.mu_M, u, sign * r * u)
    np.testing.assert_allclose(B, -2.0 * DIPOLE.mu_M / r**3 * u, rtol=1e-13, atol=1e-20)


def test_field_magnitude_at_400_km():
    # Dipole field at 400 km altitude: 25 uT (equator) to 50 uT (poles); physical range 20-50 uT.
    rng = np.random.default_rng(10)
    dirs = rng.normal(size=(3, 500))
    dirs /= np.linalg.norm(dirs, axis=0)
    R = (ENV.earth_radius + 400e3) * dirs
    B = np.linalg.norm(dipole_field(DIPOLE.mu_M, DIPOLE.u_ECEF, R), axis=0)
    assert B.shape == (500,)
    assert np.all(B > 20e-6) and np.all(B < 50e-6)
    # A dipole's magnitude varies by exactly a factor 2 between equator and pole.
    b_eq = DIPOLE.mu_M / (ENV.earth_radius + 400e3) ** 3
    assert np.all(B >= b_eq * (1 - 1e-12)) and np.all(B <= 2 * b_eq * (1 + 1e-12))


def test_vectorised_matches_pointwise():
    rng = np.random.default_rng(11)
    R = rng.normal(size=(3, 4, 5)) * 7e6
    B = dipole_field(DIPOLE.mu_M, DIPOLE.u_ECEF, R)
    assert B.shape == R.shape
    for i in range(4):
        for j in range(5):
            np.testing.assert_allclose(B[:, i, j], dipole_field(DIPOLE.mu_M, DIPOLE.u_ECEF, R[:, i, j]),
                                       rtol=1e-15, atol=0)


@pytest.mark.parametrize("point", [[7.0e6, 1.0e6, -2.0e6], [-3.0e6, 5.5e6, 4.0e6], [1.0e5, -2.0e5, 6.9e6]])
def test_field_is_divergence_and_curl_free(point):
    R0 = np.array(point)
    h = 10.0  # m; central differences, truncation ~ (h/|R|)^2, round-off ~ eps |B| / h
    J = np.empty((3, 3))  # J[i, j] = dB_i / dR_j
    for j in range(3):
        dR = np.zeros(3)
        dR[j] = h
        J[:, j] = (dipole_field(DIPOLE.mu_M, DIPOLE.u_ECEF, R0 + dR)
                   - dipole_field(DIPOLE.mu_M, DIPOLE.u_ECEF, R0 - dR)) / (2 * h)
    scale = np.linalg.norm(J)
    assert scale > 1e-12  # gradients are ~ 3 |B| / |R| ~ 1e-11 T/m
    assert abs(np.trace(J)) < 1e-8 * scale
    curl = np.array([J[2, 1] - J[1, 2], J[0, 2] - J[2, 0], J[1, 0] - J[0, 1]])
    assert np.linalg.norm(curl) < 1e-8 * scale


# ---------------------------------------------------------------------------
# Rotation with the Earth
# ---------------------------------------------------------------------------


def test_axis_returns_after_one_sidereal_day():
    period = 2 * math.pi / ENV.rotation_rate
    np.testing.assert_allclose(DIPOLE.axis_N(period), DIPOLE.axis_N(0.0), atol=1e-14)
    np.testing.assert_allclose(DIPOLE.axis_N(0.0), DIPOLE.u_ECEF, atol=1e-15)  # Greenwich angle 0


def test_axis_rotates_eastward_about_n3():
    # After a quarter day the Earth-fixed x axis (Greenwich) points along +n2.
    u = DIPOLE.u_ECEF
    quarter = 0.5 * math.pi / ENV.rotation_rate
    np.testing.assert_allclose(DIPOLE.axis_N(quarter), [-u[1], u[0], u[2]], atol=1e-14)
    # Constant angle to the spin axis at all times.
    for t in np.linspace(0.0, 86_164.0, 7):
        assert DIPOLE.axis_N(t)[2] == pytest.approx(u[2], abs=1e-15)


def test_greenwich_angle_offsets_axis():
    dip = Dipole.from_environment(EnvironmentParameters(greenwich_angle=1.2))
    np.testing.assert_allclose(dip.axis_N(0.0), rot3(1.2).T @ dip.u_ECEF, atol=1e-15)
    np.testing.assert_allclose(dip.axis_N(0.0), DIPOLE.axis_N(1.2 / ENV.rotation_rate), atol=1e-14)


# ---------------------------------------------------------------------------
# Against ppigrf (IGRF-14, degree 1 only)
# ---------------------------------------------------------------------------


def _igrf_degree1_cartesian(R_ecef: np.ndarray) -> np.ndarray:
    """ppigrf.igrf_gc with min_degree = max_degree = 1, converted to Earth-fixed Cartesian (T).

    igrf_gc takes r (km), colatitude theta (deg), east longitude phi (deg) and returns
    (B_r, B_theta, B_phi) in nT, B_theta positive southward (ppigrf docstring).
    """
    x, y, z = R_ecef
    r = math.sqrt(x * x + y * y + z * z)
    theta = math.acos(z / r)
    phi = math.atan2(y, x)
    Br, Bt, Bp = ppigrf.igrf_gc(
        r / 1e3, math.degrees(theta), math.degrees(phi), datetime(2025, 1, 1),
        min_degree=1, max_degree=1,
    )
    e_r = np.array([math.sin(theta) * math.cos(phi), math.sin(theta) * math.sin(phi), math.cos(theta)])
    e_t = np.array([math.cos(theta) * math.cos(phi), math.cos(theta) * math.sin(phi), -math.sin(theta)])
    e_p = np.array([-math.sin(phi), math.cos(phi), 0.0])
    return 1e-9 * (Br.item() * e_r + Bt.item() * e_t + Bp.item() * e_p)


@needs_ppigrf
@pytest.mark.parametrize(
    "R",
    [
        [6_778_137.0, 0.0, 0.0],  # the default orbit's initial position (nu = 0 at the node)
        [3.0e6, -4.0e6, 4.5e6],
        [-5.0e6, 2.0e6, -4.2e6],
        [1.0e5, 2.0e5, 7.5e6],  # near the spin axis
        [-2.0e7, 1.5e7, 3.0e6],
    ],
)
def test_matches_ppigrf_degree_1(R):
    # With the Greenwich angle 0, ECEF = ECI at t = 0, so axis_N(0) is u in Earth-fixed axes.
    R = np.array(R)
    ref = _igrf_degree1_cartesian(R)
    B = dipole_field(DIPOLE.mu_M, DIPOLE.axis_N(0.0), R)
    np.testing.assert_allclose(B, ref, rtol=0, atol=1e-13 * np.linalg.norm(ref))


@needs_ppigrf
def test_matches_ppigrf_in_rotating_earth():
    # At t > 0 the inertial point R_N sits at R_ECEF = rot3(theta) R_N (passive rotation).
    t = 12_345.0
    theta = ENV.rotation_rate * t
    R_N = np.array([4.0e6, 4.0e6, 3.5e6])
    C_FN = rot3(theta)
    B_N = dipole_field(DIPOLE.mu_M, DIPOLE.axis_N(t), R_N)
    ref_F = _igrf_degree1_cartesian(C_FN @ R_N)
    np.testing.assert_allclose(C_FN @ B_N, ref_F, rtol=0, atol=1e-13 * np.linalg.norm(ref_F))
