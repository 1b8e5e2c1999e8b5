"""The IGRF-14 main field at an epoch (edt_dynamics.igrf, docs/model/equations.md#igrf-main-field):
against ppigrf (an independent implementation), degree 1 against the dipole of eq. (23), the Greenwich
sidereal angle against Vallado's example, and the field the kernels apply along the tether."""

import datetime
import math

import numpy as np
import ppigrf
import pytest

from edt_dynamics import kernels as K
from edt_dynamics import state as S
from edt_dynamics import vec3 as V
from edt_dynamics.frames import rot3
from edt_dynamics.igrf import IGRF_RADIUS, MainField, gmst_1982, main_field
from edt_dynamics.magnetic import Dipole, dipole_field
from edt_dynamics.model import EDTModel, make_frames
from edt_dynamics.parameters import EnvironmentParameters, ParameterError, SimulationConfig

UTC = datetime.timezone.utc
EPOCHS = [datetime.datetime(1965, 7, 2, 6, tzinfo=UTC), datetime.datetime(2003, 3, 1, tzinfo=UTC),
          datetime.datetime(2026, 12, 18, tzinfo=UTC), datetime.datetime(2029, 11, 30, 18, tzinfo=UTC)]


def _points(n=150, seed=7):
    """Geocentric r (m), colatitude and east longitude (deg) from 200 to 2000 km altitude, near both poles too."""
    rng = np.random.default_rng(seed)
    r = IGRF_RADIUS + rng.uniform(200e3, 2000e3, n)
    theta = np.degrees(np.arccos(rng.uniform(-1.0, 1.0, n)))
    theta[:2] = 1e-4, 180.0 - 1e-4  # ppigrf divides by sin(theta): not at the poles themselves
    phi = rng.uniform(-180.0, 180.0, n)
    return r, theta, phi


def _ecef(r, theta, phi):
    t, p = np.radians(theta), np.radians(phi)
    return np.array([r * np.sin(t) * np.cos(p), r * np.sin(t) * np.sin(p), r * np.cos(t)])


def _ppigrf_ecef(r, theta, phi, when, degree=13):
    Br, Bt, Bp = (b[0] * 1e-9 for b in ppigrf.igrf_gc(r / 1e3, theta, phi, when.replace(tzinfo=None),
                                                          max_degree=degree))
    t, p = np.radians(theta), np.radians(phi)
    return np.array([np.sin(t) * np.cos(p) * Br + np.cos(t) * np.cos(p) * Bt - np.sin(p) * Bp,
                     np.sin(t) * np.sin(p) * Br + np.cos(t) * np.sin(p) * Bt + np.cos(p) * Bp,
                     np.cos(t) * Br - np.sin(t) * Bt])


@pytest.mark.parametrize("when", EPOCHS, ids=lambda d: d.date().isoformat())
def test_main_field_matches_ppigrf_at_150_points(when):
    r, theta, phi = _points()
    B = main_field(MainField.at(when, 13), _ecef(r, theta, phi))
    want = _ppigrf_ecef(r, theta, phi, when)
    err = np.linalg.norm(B - want, axis=0) / np.linalg.norm(want, axis=0)
    assert err.max() < 1e-6  # 2e-15 measured


def test_truncated_degrees_match_ppigrf():
    r, theta, phi = _points(40, seed=3)
    for degree in (1, 2, 5, 10):
        B = main_field(MainField.at(EPOCHS[2], degree), _ecef(r, theta, phi))
        want = _ppigrf_ecef(r, theta, phi, EPOCHS[2], degree)
        assert (np.linalg.norm(B - want, axis=0) / np.linalg.norm(want, axis=0)).max() < 1e-6


def test_secular_variation_is_linear_from_the_epoch():
    """B(t) from the epoch's coefficients and rates equals ppigrf at the later date (same 5-year interval)."""
    r, theta, phi = _points(30, seed=5)
    start, days = EPOCHS[2], 400.0
    B = main_field(MainField.at(start, 13), _ecef(r, theta, phi), t=days * 86400.0)
    want = _ppigrf_ecef(r, theta, phi, start + datetime.timedelta(days=days))
    assert (np.linalg.norm(B - want, axis=0) / np.linalg.norm(want, axis=0)).max() < 1e-6
    still = main_field(MainField.at(start, 13), _ecef(r, theta, phi))
    assert np.abs(still - want).max() > 1e-9  # T: the field did change by tens of nT


def test_the_pole_is_regular():
    """At the poles B_phi needs no division by sin(theta): the value is the limit of nearby points."""
    field = MainField.at(EPOCHS[2], 13)
    for z in (7e6, -7e6):
        at_pole = main_field(field, np.array([0.0, 0.0, z]))
        near = main_field(field, np.array([1e-3, 2e-3, z]))
        assert np.all(np.isfinite(at_pole))
        np.testing.assert_allclose(at_pole, near, rtol=0, atol=1e-8 * np.linalg.norm(near))  # 2e-3 m off the axis


def test_degree_1_is_the_dipole_of_eq_23():
    field = MainField.at(EPOCHS[2], 1)
    env = EnvironmentParameters(igrf_g10_nT=field.g[1, 0] * 1e9, igrf_g11_nT=field.g[1, 1] * 1e9,
                                igrf_h11_nT=field.h[1, 1] * 1e9)
    dip = Dipole.from_environment(env)
    r, theta, phi = _points(50, seed=11)
    x = _ecef(r, theta, phi)
    np.testing.assert_allclose(main_field(field, x), dipole_field(dip.mu_M, dip.u_ECEF, x), rtol=1e-13, atol=1e-19)


def test_gmst_is_vallados_example_3_5():
    # Vallado, Fundamentals of Astrodynamics and Applications, 4th ed., Example 3-5:
    # 1992 August 20, 12:14 UT1 -> GMST = 152.578787810 deg
    assert math.degrees(gmst_1982(datetime.datetime(1992, 8, 20, 12, 14, tzinfo=UTC))) == pytest.approx(
        152.578787810, abs=1e-8)


def _mission_model(epoch="2026-12-18T00:00:00Z", degree=13):
    return EDTModel(SimulationConfig().replace(discretization={"num_elements": 2},
                                               environment={"epoch": epoch, "field_degree": degree}))


def test_the_epoch_sets_the_greenwich_angle_and_the_kernels_apply_igrf_along_the_tether():
    """The compiled per-point field (kernels.field_at, used in pointwise_loads) is ppigrf's at the
    Earth-fixed position that the epoch's sidereal angle and the Earth's rotation give."""
    model = _mission_model()
    assert model.dipole.greenwich_angle == pytest.approx(gmst_1982(EPOCHS[2]))
    from edt_dynamics.initial import initial_state
    y = initial_state(model)
    fr = make_frames(y[S.ORBIT], y[S.LIBRATION_STATE], model.mu)
    t = 3000.0
    _, u_E, C_EF = K._lorentz(t, V.vec(fr.C_EN), model.params, model.field)
    theta_G = model.dipole.greenwich_angle + model.dipole.rotation_rate * t
    for R_E in (fr.r * fr.C_EO[:, 2], fr.r * fr.C_EO[:, 2] + 2e4 * fr.C_EO[:, 0]):
        B_E = np.array(K.field_at(tuple(R_E), float(R_E @ R_E), u_E, C_EF, model.field, t))
        x = rot3(theta_G) @ fr.C_EN.T @ R_E
        r = np.linalg.norm(x)
        theta, phi = math.degrees(math.acos(x[2] / r)), math.degrees(math.atan2(x[1], x[0]))
        when = EPOCHS[2] + datetime.timedelta(seconds=t)
        want_E = fr.C_EN @ rot3(theta_G).T @ _ppigrf_ecef(np.array([r]), np.array([theta]), np.array([phi]), when)[:, 0]
        np.testing.assert_allclose(B_E, want_E, rtol=0, atol=1e-6 * np.linalg.norm(want_E))
        np.testing.assert_allclose(model.magnetic_field_N(t, (fr.C_EN.T @ R_E)[:, None])[:, 0], fr.C_EN.T @ B_E,
                                   rtol=1e-12, atol=1e-20)


def test_without_an_epoch_the_kernels_take_the_dipole_path():
    model = EDTModel(SimulationConfig().replace(discretization={"num_elements": 2}))
    assert model.field.sh_degree == 0 and model.main_field is None
    assert model.dipole.greenwich_angle == 0.0


@pytest.mark.parametrize("changes, key", [
    ({"epoch": "18 Dec 2026"}, "environment.epoch"),
    ({"epoch": "2026-12-18T00:00:00"}, "environment.epoch"),  # no time zone
    ({"epoch": "2031-01-01T00:00:00Z"}, "environment.epoch"),  # beyond IGRF-14
    ({"field_degree": 13}, "environment.field_degree"),  # no epoch
    ({"field_degree": 14, "epoch": "2026-12-18T00:00:00Z"}, "environment.field_degree"),
    ({"greenwich_angle": 1.0, "epoch": "2026-12-18T00:00:00Z"}, "environment.greenwich_angle"),
    ({"epoch": 2026}, "environment.epoch"),
])
def test_bad_field_settings_fail_in_one_line_naming_the_key(changes, key):
    with pytest.raises(ParameterError) as err:
        SimulationConfig().replace(environment=changes)
    assert err.value.key == key and "\n" not in str(err.value)


def test_a_degree_1_run_at_an_epoch_is_the_dipole_run_with_the_epochs_coefficients_and_angle():
    """End to end: the spherical-harmonic path (degree 1, epoch) against eq. (23)'s path with the epoch's
    degree-1 coefficients and GMST, over 1200 s. They differ by the secular variation (1e-8 of the field
    over the run) and rounding: 1.2e-10 rad in beta (of 0.032 rad) and 5e-6 m in a measured."""
    from edt_dynamics.simulation import Simulation

    field = MainField.at(EPOCHS[2], 1)
    base = SimulationConfig().replace(discretization={"num_elements": 4})
    harmonic = base.replace(environment={"epoch": "2026-12-18T00:00:00Z", "field_degree": 1})
    dipole = base.replace(environment={"igrf_g10_nT": field.g[1, 0] * 1e9, "igrf_g11_nT": field.g[1, 1] * 1e9,
                                       "igrf_h11_nT": field.h[1, 1] * 1e9, "greenwich_angle": gmst_1982(EPOCHS[2])})
    y_h, y_d = (Simulation(c).run(1200.0, 1200.0).y[-1] for c in (harmonic, dipole))
    libration = y_h[S.LIBRATION_STATE][:2]
    assert np.abs(libration).max() > 0.01  # rad: the current has tilted the tether
    assert np.abs(libration - y_d[S.LIBRATION_STATE][:2]).max() < 1e-7 * np.abs(libration).max()
    assert abs(y_h[0] - y_d[0]) < 1e-3  # m
