"""ROS 2 parameter-file loading and saving (edt_dynamics.config).

The file layout (``<node>: ros__parameters: ...``, ``/**`` wildcard, nested ==
dotted keys, later blocks override earlier ones) is the one documented for
``--ros-args --params-file`` (ROS 2 docs, "Understanding parameters" /
rcl_yaml_param_parser README) and restated in the module docstring.
"""

from __future__ import annotations

import dataclasses
import textwrap
from pathlib import Path

import pytest
import yaml

from edt_dynamics.config import config_from_flat, dump_config, flatten, load_config
from edt_dynamics.parameters import ParameterError, SimulationConfig

DEFAULT_YAML = Path(__file__).resolve().parents[1] / "config" / "default.yaml"


def _write(tmp_path: Path, text: str, name: str = "params.yaml") -> Path:
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def test_load_ros_style_params_file(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tether:
              length: 1000.0
            discretization:
              num_elements: 4
              quadrature: simpson
              quadrature_points: 11
            body_b:
              inertia: [3.0, 4.0, 2.0]
            model:
              tether_torques: false
        """,
    )
    cfg = load_config(path)
    expected = SimulationConfig().replace(
        tether={"length": 1000.0},
        discretization={"num_elements": 4, "quadrature": "simpson", "quadrature_points": 11},
        body_b={"inertia": (3.0, 4.0, 2.0)},
        model={"tether_torques": False},
    )
    assert cfg == expected
    # Fields not in the file keep their Table 1 defaults.
    assert cfg.tether.youngs_modulus == 70e9
    assert cfg.body_b.mass == 50.0


def test_nested_and_dotted_keys_are_equivalent(tmp_path):
    nested = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tether:
              length: 1500.0
              damping: 0.1
            integrator:
              rtol: 1.0e-10
        """,
        "nested.yaml",
    )
    dotted = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tether.length: 1500.0
            tether.damping: 0.1
            integrator.rtol: 1.0e-10
        """,
        "dotted.yaml",
    )
    a, b = load_config(nested), load_config(dotted)
    assert a == b
    assert a.tether.length == 1500.0 and a.integrator.rtol == 1e-10
    assert a != SimulationConfig()


def test_flatten_gives_dotted_keys():
    assert flatten({"a": {"b": 1, "c": {"d": 2}}, "e": [1, 2]}) == {"a.b": 1, "a.c.d": 2, "e": [1, 2]}


def test_wildcard_block_applies(tmp_path):
    path = _write(
        tmp_path,
        """
        /**:
          ros__parameters:
            use_sim_time: true
            scenario:
              current: 2.5
        """,
    )
    assert load_config(path).scenario.current == 2.5


def test_blocks_for_other_nodes_are_ignored(tmp_path):
    path = _write(
        tmp_path,
        """
        other_node:
          ros__parameters:
            tether:
              length: -5.0
            not_a_section:
              x: 1
        /edt_sim:
          ros__parameters:
            tether:
              length: 3000.0
        """,
    )
    cfg = load_config(path)
    assert cfg.tether.length == 3000.0
    # The same file read for the other node is rejected, proving the block was skipped above.
    with pytest.raises(ParameterError):
        load_config(path, node_name="other_node")


def test_later_block_overrides_earlier(tmp_path):
    wildcard_first = _write(
        tmp_path,
        """
        /**:
          ros__parameters:
            tether:
              length: 1000.0
              damping: 0.5
        edt_sim:
          ros__parameters:
            tether:
              length: 2000.0
        """,
        "a.yaml",
    )
    cfg = load_config(wildcard_first)
    assert cfg.tether.length == 2000.0  # from the later, node-specific block
    assert cfg.tether.damping == 0.5  # only set in the earlier block

    node_first = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tether:
              length: 2000.0
        /**:
          ros__parameters:
            tether:
              length: 1000.0
        """,
        "b.yaml",
    )
    assert load_config(node_first).tether.length == 1000.0


def test_empty_file_gives_defaults(tmp_path):
    assert load_config(_write(tmp_path, "")) == SimulationConfig()


def test_use_sim_time_is_ignored(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            use_sim_time: true
        """,
    )
    assert load_config(path) == SimulationConfig()


def test_unknown_section_raises_naming_the_key(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tethers:
              length: 1000.0
        """,
    )
    with pytest.raises(ParameterError) as info:
        load_config(path)
    assert info.value.key == "tethers.length"
    assert str(info.value).startswith("tethers.length")
    assert "not a model parameter" in str(info.value)


def test_unknown_field_raises_naming_the_key(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            tether:
              lenght: 1000.0
        """,
    )
    with pytest.raises(ParameterError) as info:
        load_config(path)
    assert info.value.key == "tether.lenght"
    msg = str(info.value)
    assert msg.startswith("tether.lenght")
    assert "'length'" in msg  # the allowed names are listed


def test_invalid_value_raises_naming_section_and_field(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          ros__parameters:
            discretization:
              num_elements: 0
        """,
    )
    with pytest.raises(ParameterError) as info:
        load_config(path)
    assert info.value.key == "discretization.num_elements"
    assert str(info.value).startswith("discretization.num_elements = 0 is out of range")


def test_invalid_yaml_raises_parameter_error(tmp_path):
    path = _write(tmp_path, "edt_sim: [unclosed\n")
    with pytest.raises(ParameterError) as info:
        load_config(path)
    assert "not valid YAML" in str(info.value)


def test_node_block_without_ros_parameters_raises(tmp_path):
    path = _write(
        tmp_path,
        """
        edt_sim:
          tether:
            length: 1000.0
        """,
    )
    with pytest.raises(ParameterError) as info:
        load_config(path)
    assert "ros__parameters" in str(info.value)


def test_missing_file_raises(tmp_path):
    with pytest.raises(FileNotFoundError):
        load_config(tmp_path / "nope.yaml")


def test_config_from_flat_over_base():
    base = SimulationConfig().replace(tether={"length": 10.0})
    cfg = config_from_flat({"tether.damping": 0.2}, base=base)
    assert cfg.tether.length == 10.0 and cfg.tether.damping == 0.2


def _non_default_config() -> SimulationConfig:
    """A config in which every section differs from the defaults."""
    return SimulationConfig().replace(
        tether={"length": 1000.0, "damping": 0.0},
        body_a={"inertia": (3.0, 4.0, 2.0), "attachment": (0.1, -0.2, 0.5)},
        body_b={"mass": 7.0},
        orbit={"eccentricity": 0.01, "raan_deg": 12.5},
        environment={"magnetic_field": False, "greenwich_angle": 1.0},
        discretization={"num_elements": 3, "quadrature": "simpson", "quadrature_points": 21},
        integrator={"method": "scipy-radau", "rtol": 1e-12, "max_step": 2.0},
        scenario={"current": -0.5, "initial_tether": "unstretched"},
        model={"gravity_gradient_torque": False},
    )


@pytest.mark.parametrize("cfg", [SimulationConfig(), _non_default_config()], ids=["default", "changed"])
def test_dump_load_round_trip(tmp_path, cfg):
    path = tmp_path / "dumped.yaml"
    path.write_text(dump_config(cfg))
    assert load_config(path) == cfg


def test_dump_uses_node_name(tmp_path):
    text = dump_config(SimulationConfig(), node_name="my_edt")
    assert list(yaml.safe_load(text)) == ["my_edt"]
    path = tmp_path / "p.yaml"
    path.write_text(text)
    assert load_config(path, node_name="my_edt") == SimulationConfig()


def _assert_types_match(params: dict, cfg: SimulationConfig) -> None:
    """Every YAML value has the Python type of its field's default (float stays float)."""
    for section in SimulationConfig.SECTIONS:
        obj = getattr(cfg, section)
        for f in dataclasses.fields(obj):
            value = params[section][f.name]
            default = f.default
            if isinstance(default, tuple):
                assert isinstance(value, list), f"{section}.{f.name}"
                assert all(type(v) is float for v in value), f"{section}.{f.name} = {value!r}"
            else:
                assert type(value) is type(default), f"{section}.{f.name} = {value!r}"


def test_dump_keeps_floats_floats():
    # Integral floats (1000.0, 0.0, 2.0) must not be written as YAML ints: ROS would type them integer.
    text = dump_config(_non_default_config())
    params = yaml.safe_load(text)["edt_sim"]["ros__parameters"]
    _assert_types_match(params, _non_default_config())
    assert "length: 1000.0" in text


# ---------------------------------------------------------------------------
# config/default.yaml
# ---------------------------------------------------------------------------


def test_default_yaml_loads_to_defaults():
    assert load_config(DEFAULT_YAML) == SimulationConfig()


def test_default_yaml_lists_every_field_with_its_type():
    document = yaml.safe_load(DEFAULT_YAML.read_text())
    assert list(document) == ["edt_sim"]
    params = document["edt_sim"]["ros__parameters"]
    cfg = SimulationConfig()
    assert list(params) == list(SimulationConfig.SECTIONS)
    for section in SimulationConfig.SECTIONS:
        fields = [f.name for f in dataclasses.fields(getattr(cfg, section))]
        assert list(params[section]) == fields, section
    _assert_types_match(params, cfg)
    assert params == cfg.to_dict()


def test_default_yaml_has_header_comment():
    first = DEFAULT_YAML.read_text().splitlines()[0]
    assert first.startswith("#") and "Table 1" in first
