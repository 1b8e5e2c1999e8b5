"""Load and save :class:`SimulationConfig` as a ROS 2 parameter file.

The file form is the one ``--ros-args --params-file`` reads::

    edt_sim:
      ros__parameters:
        tether:
          length: 20000.0
        discretization:
          num_elements: 10

Nested mappings and dotted keys (``tether.length: 20000.0``) are equivalent,
as they are for ROS. Blocks for other nodes are ignored; a ``/**`` block
applies to every node, and, as in ROS, a later block overrides an earlier one.
Unknown sections or fields are errors naming the key.
"""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path
from typing import Any

import yaml

from .parameters import ParameterError, SimulationConfig

DEFAULT_NODE_NAME = "edt_sim"


class _RosLoader(yaml.SafeLoader):
    """YAML loader that reads ``70e9`` and ``1e-8`` as floats, as ROS's parser does.

    PyYAML follows YAML 1.1, where a float needs a dot (``7.0e10``); rcl's
    parameter parser accepts any C float literal.
    """


_RosLoader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9]+\.?[0-9]*|\.[0-9]+)(?:[eE][-+]?[0-9]+)$"),
    list("-+0123456789."),
)


def flatten(tree: dict, prefix: str = "") -> dict[str, Any]:
    """Flatten nested mappings to dotted keys."""
    flat: dict[str, Any] = {}
    for key, value in tree.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, dict):
            flat.update(flatten(value, name))
        else:
            flat[name] = value
    return flat


def config_from_flat(
    flat: dict[str, Any],
    base: SimulationConfig | None = None,
    ignore: tuple[str, ...] = ("use_sim_time",),
) -> SimulationConfig:
    """Build a config from dotted ``section.field`` keys over ``base`` (default: Table 1).

    Keys whose first component is in ``ignore`` (node-level settings such as
    ``use_sim_time``) are skipped; any other unknown key is an error.
    """
    base = base or SimulationConfig()
    sections: dict[str, dict[str, Any]] = {}
    for key, value in flat.items():
        section, _, name = key.partition(".")
        if section in ignore:
            continue
        if section not in SimulationConfig.SECTIONS or not name:
            raise ParameterError(key, f" is not a model parameter: sections are {SimulationConfig.SECTIONS}")
        allowed = {f.name for f in dataclasses.fields(getattr(base, section))}
        if name not in allowed:
            raise ParameterError(key, f" is not a parameter of '{section}': allowed are {sorted(allowed)}")
        sections.setdefault(section, {})[name] = value
    return base.replace(**sections)


def ros_parameters_block(document: dict, node_name: str) -> dict[str, Any]:
    """Merge the ``ros__parameters`` blocks of a params file that apply to ``node_name``."""
    if not isinstance(document, dict):
        raise ParameterError("<file>", " must be a mapping of node names to ros__parameters")
    merged: dict[str, Any] = {}
    for node, block in document.items():
        name = str(node).lstrip("/")
        if name not in ("**", node_name):
            continue
        if not isinstance(block, dict) or "ros__parameters" not in block:
            raise ParameterError(str(node), " must contain a 'ros__parameters' mapping")
        merged.update(flatten(block["ros__parameters"] or {}))
    return merged


def load_config(
    path: str | Path,
    node_name: str = DEFAULT_NODE_NAME,
    ignore: tuple[str, ...] = ("use_sim_time",),
) -> SimulationConfig:
    """Read a ROS 2 parameter file into a validated :class:`SimulationConfig`.

    Raises
    ------
    ParameterError
        A key is unknown or a value is invalid; the message names the key.
    FileNotFoundError
        The file does not exist.
    """
    text = Path(path).read_text()
    try:
        document = yaml.load(text, Loader=_RosLoader) or {}
    except yaml.YAMLError as err:
        raise ParameterError(str(path), f": not valid YAML ({err})") from None
    return config_from_flat(ros_parameters_block(document, node_name), ignore=ignore)


def dump_config(config: SimulationConfig, node_name: str = DEFAULT_NODE_NAME) -> str:
    """The config as parameter-file YAML text (floats kept floats for ROS typing)."""
    return yaml.safe_dump({node_name: {"ros__parameters": config.to_dict()}}, sort_keys=False)
