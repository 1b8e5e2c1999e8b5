"""Defaults and validation of the frozen parameter objects (edt_dynamics.parameters).

Reference values: Ellis & Hall 2009, Table 1 (tether and end bodies), and
docs/model/paper-notes.md, "Defaults the paper leaves open" (orbit, Earth,
EA = E pi d^2 / 4 ~ 54,978 N).
"""

from __future__ import annotations

import dataclasses
import math

import pytest

from edt_dynamics.parameters import (
    DiscretizationParameters,
    EndBodyParameters,
    EnvironmentParameters,
    OrbitParameters,
    ParameterError,
    SimulationConfig,
    TetherParameters,
)

# ---------------------------------------------------------------------------
# Defaults
# ---------------------------------------------------------------------------


def test_tether_defaults_are_table_1():
    # Ellis & Hall 2009, Table 1: L = 20 km, E = 70 GPa, d = 1 mm,
    # rho_bar = 0.0025 kg/m, c = 0.06 s.
    t = SimulationConfig().tether
    assert t.length == 20_000.0
    assert t.youngs_modulus == 70e9
    assert t.diameter == 1e-3
    assert t.linear_density == 0.0025
    assert t.damping == 0.06


def test_end_body_defaults_are_table_1():
    # Ellis & Hall 2009, Table 1: m_A = 500 kg, I_A = diag(300, 400, 200) kg m^2,
    # p_A = [0 0 1] m; m_B = 50 kg, I_B = diag(30, 40, 20) kg m^2, p_B = [0 0 -0.1] m.
    cfg = SimulationConfig()
    assert cfg.body_a.mass == 500.0
    assert cfg.body_a.inertia == (300.0, 400.0, 200.0)
    assert cfg.body_a.attachment == (0.0, 0.0, 1.0)
    assert cfg.body_b.mass == 50.0
    assert cfg.body_b.inertia == (30.0, 40.0, 20.0)
    assert cfg.body_b.attachment == (0.0, 0.0, -0.1)


def test_vectors_are_stored_as_float_tuples():
    # Tuples keep the frozen object hashable and immutable; ints are promoted.
    body = EndBodyParameters(inertia=[3, 4, 2], attachment=[0, 0, 1])
    assert body.inertia == (3.0, 4.0, 2.0)
    assert all(type(v) is float for v in body.inertia + body.attachment)


def test_axial_stiffness_matches_notes():
    # docs/model/paper-notes.md: A = pi d^2 / 4 with d = 1 mm -> EA ~ 54,978 N.
    t = TetherParameters()
    assert t.area == pytest.approx(math.pi * 1e-3**2 / 4.0, rel=1e-15)
    assert t.axial_stiffness == pytest.approx(54_978.0, abs=0.5)
    # Independent arithmetic: 70e9 * pi * 0.25e-6 = 17.5e3 pi.
    assert t.axial_stiffness == pytest.approx(17_500.0 * math.pi, rel=1e-14)


def test_orbit_and_environment_defaults_are_notes():
    # docs/model/paper-notes.md defaults table: a = 6,778,137 m, e = 0.001, I = 51.6 deg, Omega = omega = nu = 0;
    # mu = 3.986004418e14, R = 6,371,200 m, Earth rate 7.2921159e-5 rad/s, Greenwich angle 0.
    o = OrbitParameters()
    assert (o.semi_major_axis, o.eccentricity, o.inclination_deg) == (6_778_137.0, 0.001, 51.6)
    assert (o.raan_deg, o.arg_periapsis_deg, o.true_anomaly_deg) == (0.0, 0.0, 0.0)
    env = EnvironmentParameters()
    assert env.mu == 3.986004418e14
    assert env.earth_radius == 6_371_200.0
    assert env.rotation_rate == 7.2921159e-5
    assert env.greenwich_angle == 0.0


# ---------------------------------------------------------------------------
# Bad parameters: one test per class; the message names the key and what is allowed
# ---------------------------------------------------------------------------


def _replace_error(**sections) -> ParameterError:
    with pytest.raises(ParameterError) as info:
        SimulationConfig().replace(**sections)
    return info.value


def test_negative_tether_length():
    err = _replace_error(tether={"length": -1.0})
    assert err.key == "tether.length"
    msg = str(err)
    assert msg.startswith("tether.length")
    assert "-1.0" in msg
    assert "> 0" in msg and "(m)" in msg


def test_zero_elements():
    err = _replace_error(discretization={"num_elements": 0})
    assert err.key == "discretization.num_elements"
    msg = str(err)
    assert msg.startswith("discretization.num_elements")
    assert ">= 1" in msg and "<= 1024" in msg


def test_non_integer_elements():
    err = _replace_error(discretization={"num_elements": 2.5})
    assert err.key == "discretization.num_elements"
    assert "integer" in str(err)


@pytest.mark.parametrize(
    ("section", "name", "bad", "allowed"),
    [
        ("discretization", "method", "spectral", ("'fem'", "'amm'")),
        ("discretization", "quadrature", "trapezoid", ("'gauss'", "'simpson'")),
        ("integrator", "method", "rk45", ("'ida'", "'scipy-bdf'", "'scipy-radau'")),
    ],
)
def test_unknown_method_name(section, name, bad, allowed):
    err = _replace_error(**{section: {name: bad}})
    key = f"{section}.{name}"
    assert err.key == key
    msg = str(err)
    assert msg.startswith(key)
    assert repr(bad) in msg
    for choice in allowed:
        assert choice in msg


def test_wrong_type_string_for_float():
    err = _replace_error(tether={"length": "20000"})
    assert err.key == "tether.length"
    msg = str(err)
    assert msg.startswith("tether.length")
    assert "'20000'" in msg and "must be a number" in msg


def test_bool_is_not_a_number():
    # bool is an int subclass in Python; True must not silently become 1.0.
    err = _replace_error(tether={"damping": True})
    assert err.key == "tether.damping"
    assert "must be a number" in str(err)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf])
def test_non_finite_value(bad):
    # damping has only a lower bound (>= 0), so +inf would pass a pure range check.
    err = _replace_error(tether={"damping": bad})
    assert err.key == "tether.damping"
    assert "must be finite" in str(err)


def test_wrong_vector_length_for_inertia():
    err = _replace_error(body_a={"inertia": (300.0, 400.0)})
    assert err.key == "body_a.inertia"
    msg = str(err)
    assert msg.startswith("body_a.inertia")
    assert "list of 3 numbers" in msg


def test_bad_vector_component_names_the_index():
    err = _replace_error(body_b={"inertia": (30.0, -40.0, 20.0)})
    assert err.key == "body_b.inertia[1]"
    assert "> 0" in str(err) and "kg m^2" in str(err)


@pytest.mark.parametrize("points", [2, 4, 100])
def test_simpson_with_even_number_of_points(points):
    err = _replace_error(discretization={"quadrature": "simpson", "quadrature_points": points})
    assert err.key == "discretization.quadrature_points"
    msg = str(err)
    assert msg.startswith("discretization.quadrature_points")
    assert "odd" in msg and ">= 3" in msg and "simpson" in msg


def test_simpson_odd_points_and_defaults_accepted():
    # The paper uses Simpson's rule with 101 points per element (Sec. III.A).
    d = DiscretizationParameters(quadrature="simpson", quadrature_points=0)
    assert d.points == 101
    assert DiscretizationParameters(quadrature="simpson", quadrature_points=7).points == 7
    assert DiscretizationParameters().points == 5


def test_gauss_with_too_many_points():
    err = _replace_error(discretization={"quadrature": "gauss", "quadrature_points": 65})
    assert err.key == "discretization.quadrature_points"
    assert "<= 64" in str(err)


def test_non_physical_inertia_triangle_inequality():
    # Principal inertias of a rigid body satisfy I1 <= I2 + I3 (and cyclic).
    err = _replace_error(body_b={"inertia": (10.0, 10.0, 30.0)})
    assert err.key == "body_b.inertia"
    msg = str(err)
    assert msg.startswith("body_b.inertia")
    assert "triangle inequality" in msg


def test_flat_body_on_triangle_boundary_is_allowed():
    # A thin plate has I3 = I1 + I2 exactly; that is physical.
    assert EndBodyParameters(inertia=(1.0, 2.0, 3.0)).inertia == (1.0, 2.0, 3.0)


def test_perigee_inside_atmosphere():
    # a (1 - e) < R + 100 km is rejected by the cross-field check.
    err = _replace_error(orbit={"semi_major_axis": 7.0e6, "eccentricity": 0.1})
    assert err.key == "orbit.eccentricity"
    assert "perigee" in str(err)


def test_unknown_section():
    err = _replace_error(tethers={"length": 1.0})
    assert err.key == "tethers"
    assert "not a section" in str(err)


def test_field_only_message_from_direct_construction():
    # Built directly, the section is unknown, so the key is the bare field name.
    with pytest.raises(ParameterError) as info:
        TetherParameters(length=-1.0)
    assert info.value.key == "length"
    assert str(info.value) == "length = -1.0 is out of range: must be > 0 (m)"


def test_parameter_error_is_a_value_error():
    with pytest.raises(ValueError):
        TetherParameters(diameter=0.5)


def test_replace_changes_only_the_requested_field():
    base = SimulationConfig()
    cfg = base.replace(tether={"length": 1000.0}, discretization={"num_elements": 32})
    assert cfg.tether.length == 1000.0
    assert cfg.discretization.num_elements == 32
    assert cfg.tether.diameter == base.tether.diameter
    assert cfg.body_b == base.body_b
    assert base.tether.length == 20_000.0  # the original is untouched


def test_int_for_float_field_is_promoted():
    # YAML/ROS may hand over 20000 for 20000.0; the stored value is a float.
    cfg = SimulationConfig().replace(tether={"length": 20000})
    assert type(cfg.tether.length) is float


# ---------------------------------------------------------------------------
# Frozen
# ---------------------------------------------------------------------------


def test_sections_are_frozen():
    t = TetherParameters()
    with pytest.raises(dataclasses.FrozenInstanceError):
        t.length = 1.0  # type: ignore[misc]


def test_config_is_frozen():
    cfg = SimulationConfig()
    with pytest.raises(dataclasses.FrozenInstanceError):
        cfg.tether = TetherParameters(length=1.0)  # type: ignore[misc]


def test_configs_compare_and_hash_by_value():
    a = SimulationConfig().replace(tether={"length": 123.0})
    b = SimulationConfig().replace(tether={"length": 123.0})
    assert a == b
    assert hash(a) == hash(b)
    assert a != SimulationConfig()
