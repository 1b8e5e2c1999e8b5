"""A campaign specification: the YAML file ``edt-sweep`` reads, validated, and expanded into runs.

The file form (every key but ``base`` optional; docs/sweeps.md gives the reference)::

    name: length_current
    base: ../default.yaml            # a params file, relative to this file (default: Table 1)
    seed: 20261218                   # makes every run's draws and noise reproducible on its own
    set:                             # fixed changes to the base, dotted keys
      discretization.num_elements: 10
    run: {orbits: 1, output_interval: 10.0}      # or duration: (s)
    program: {kind: constant}                    # or schedule / damping; see edt_sweep.program
    grid:                            # the runs are the product of the grid axes ...
      tether.length: [5000.0, 10000.0, 20000.0]
      scenario.current: {start: 0.0, stop: 2.0, num: 5}
    random:                          # ... times ``samples`` random draws of these
      samples: 200
      axes:
        scenario.initial_alpha_deg: {normal: [0.0, 5.0]}
        tether.damping: {log_uniform: [0.01, 0.6]}
    trajectories: false              # per-run samples in DIR/trajectories.zarr

An axis key is a scalar model parameter (``section.field``) or a program
parameter (``program.k_alpha``). Every error is a :class:`ParameterError`
naming the key, raised when the file is read; a draw or a combination the
model rejects fails only its run (recorded with the reason).
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from edt_dynamics.config import _RosLoader, config_from_flat, flatten, load_config
from edt_dynamics.orbit import orbital_period
from edt_dynamics.parameters import ParameterError, SimulationConfig, describe_range

from .program import INTEGER_FIELDS, PROGRAM_PARAMETERS, ProgramSpec, program_from_dict

TOP_KEYS = ("name", "base", "seed", "set", "run", "program", "grid", "random", "trajectories")
DISTRIBUTIONS = ("uniform", "normal", "log_uniform")
RANGE_KEYS = ("start", "stop", "num", "log")
#: Most runs one campaign may expand to (a guard against a typo multiplying the grid).
MAX_RUNS = 1_000_000


@dataclass(frozen=True)
class RandomAxis:
    """A parameter drawn per run: ``uniform`` on [low, high), ``normal`` (mean, std), ``log_uniform`` on [low, high)."""

    key: str
    distribution: str
    a: float
    b: float

    def draw(self, rng: np.random.Generator) -> float:
        if self.distribution == "uniform":
            return float(rng.uniform(self.a, self.b))
        if self.distribution == "normal":
            return float(rng.normal(self.a, self.b))
        return float(math.exp(rng.uniform(math.log(self.a), math.log(self.b))))


@dataclass(frozen=True)
class RunSpec:
    """One run of a campaign, everything a worker needs (picklable, no open files).

    Attributes
    ----------
    index : int
        Position in the campaign (0-based); ``run_id`` is ``r`` and the index in 5 digits.
    values : dict
        The swept values of this run, by axis key (grid and random).
    flat : dict
        The run's model configuration as dotted keys (base, ``set`` and the model axes).
    program : ProgramSpec
        The current program, with the program axes applied.
    duration, output_interval : float
        Simulated time and sample spacing (s).
    seed : tuple of int
        ``(campaign seed, index)``: the entropy of the run's command noise.
    trajectories : str or None
        The campaign's Zarr store path, when trajectories are kept.
    program_error : tuple
        ``(key, message)`` of the ParameterError of a program axis's value (empty if allowed): the run is invalid.
    """

    index: int
    values: dict
    flat: dict
    program: ProgramSpec
    duration: float
    output_interval: float
    seed: tuple[int, int]
    trajectories: str | None = None
    program_error: tuple = ()

    @property
    def run_id(self) -> str:
        return run_id(self.index)

    def config(self) -> SimulationConfig:
        """The validated model configuration (raises ParameterError for a bad combination or program value)."""
        if self.program_error:
            raise ParameterError(*self.program_error)
        return config_from_flat(self.flat)


def run_id(index: int) -> str:
    return f"r{index:05d}"


@dataclass(frozen=True)
class CampaignSpec:
    """A validated campaign (see the module docstring)."""

    name: str
    base_flat: dict
    seed: int
    duration: float
    output_interval: float
    program: ProgramSpec
    grid: dict[str, list]
    random: tuple[RandomAxis, ...]
    samples: int
    trajectories: bool
    source: dict = field(default_factory=dict, repr=False)

    @property
    def axes(self) -> list[str]:
        return list(self.grid) + [ax.key for ax in self.random]

    @property
    def size(self) -> int:
        return math.prod(len(v) for v in self.grid.values()) * self.samples

    def digest(self) -> str:
        """A hash of everything that decides the runs: a resumed campaign must have the same."""
        blob = json.dumps(self.to_json(), sort_keys=True, default=str).encode()
        return hashlib.sha256(blob).hexdigest()[:16]

    def to_json(self) -> dict:
        return {"name": self.name, "base": self.base_flat, "seed": self.seed, "duration": self.duration,
                "output_interval": self.output_interval, "program": dataclasses.asdict(self.program),
                "grid": self.grid, "random": [dataclasses.asdict(a) for a in self.random],
                "samples": self.samples, "trajectories": self.trajectories}

    @classmethod
    def from_json(cls, data: dict) -> CampaignSpec:
        return cls(name=data["name"], base_flat=data["base"], seed=int(data["seed"]), duration=data["duration"],
                   output_interval=data["output_interval"], program=ProgramSpec(**data["program"]),
                   grid=data["grid"], random=tuple(RandomAxis(**a) for a in data["random"]),
                   samples=int(data["samples"]), trajectories=bool(data["trajectories"]))

    def runs(self, store: str | None = None) -> list[RunSpec]:
        """Every run, in index order: grid points (last axis fastest) times random samples."""
        return [self.run(k, store) for k in range(self.size)]

    def run(self, index: int, store: str | None = None) -> RunSpec:
        """Run ``index`` alone: its draws come from ``(seed, index)``, not from the runs before it."""
        if not 0 <= index < self.size:
            raise ParameterError("run", f" = {index} is not in this campaign: must be >= 0 and < {self.size}")
        point = index // self.samples  # the sample number within a point only names the draw
        values = dict(zip(self.grid, _grid_point(list(self.grid.values()), point), strict=True))
        rng = np.random.default_rng(np.random.SeedSequence([self.seed, index, 0]))
        values.update({ax.key: ax.draw(rng) for ax in self.random})
        model = {k: v for k, v in values.items() if not k.startswith("program.")}
        program, error = self.program, ()
        try:  # a draw out of a program parameter's range fails its run, as a model parameter's does
            program = program.with_values({k[len("program."):]: v for k, v in values.items()
                                           if k.startswith("program.")})
        except ParameterError as err:
            error = (err.key, str(err)[len(err.key):])
        return RunSpec(index=index, values=values, flat={**self.base_flat, **model}, program=program,
                       duration=self.duration, output_interval=self.output_interval, seed=(self.seed, index),
                       trajectories=store if self.trajectories else None, program_error=error)


def _grid_point(axes: list[list], point: int) -> tuple:
    """The ``point``-th element of the product of ``axes`` (last axis fastest) without building the product."""
    out = []
    for values in reversed(axes):
        point, k = divmod(point, len(values))
        out.append(values[k])
    return tuple(reversed(out))


# -- reading and validation ---------------------------------------------------------------------------------------


def load_spec(path: str | Path) -> CampaignSpec:
    """Read and validate a campaign file; raises ParameterError (one line, naming the key) or FileNotFoundError."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such campaign file")
    try:
        doc = yaml.load(path.read_text(), Loader=_RosLoader)
    except yaml.YAMLError as err:
        mark = getattr(err, "problem_mark", None)
        where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark else ""
        raise ParameterError(str(path), f" is not valid YAML{where}: {getattr(err, 'problem', err)}") from None
    except UnicodeDecodeError:
        raise ParameterError(str(path), " is not a text file") from None
    return spec_from_dict(doc, path.parent, default_name=path.stem)


def spec_from_dict(doc: Any, root: Path = Path("."), default_name: str = "campaign") -> CampaignSpec:
    """Validate a campaign mapping (``base`` paths relative to ``root``)."""
    if not isinstance(doc, dict):
        raise ParameterError("<campaign>", f" must be a mapping with keys {', '.join(TOP_KEYS)}")
    for key in doc:
        if key not in TOP_KEYS:
            raise ParameterError(str(key), f" is not a campaign key: allowed are {', '.join(TOP_KEYS)}")
    base = _base_config(doc.get("base"), root)
    fixed = _mapping(doc.get("set"), "set")
    base_flat = flatten(base.to_dict())
    for name in fixed:
        _field_meta(name, base, "set")
    base_flat.update(fixed)
    cfg = _config(base_flat, "set")
    duration, interval = _run_block(doc.get("run"), cfg)
    program = program_from_dict(doc.get("program"), cfg)
    grid = _grid(_axes_mapping(doc.get("grid", {}), "grid", RANGE_KEYS), cfg, program)
    random_axes, samples = _random(doc.get("random"), cfg, program)
    seed = doc.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise ParameterError("seed", f" = {seed!r} must be an integer >= 0")
    both = set(grid) & {ax.key for ax in random_axes}
    if both:
        raise ParameterError(sorted(both)[0], " is both a grid axis and a random axis")
    spec = CampaignSpec(name=str(doc.get("name", default_name)), base_flat=base_flat, seed=seed, duration=duration,
                        output_interval=interval, program=program, grid=grid, random=random_axes, samples=samples,
                        trajectories=_bool(doc.get("trajectories", False), "trajectories"), source=doc)
    if spec.size > MAX_RUNS:
        raise ParameterError("grid", f": the campaign expands to {spec.size} runs: must be <= {MAX_RUNS}")
    return spec


def _base_config(base: Any, root: Path) -> SimulationConfig:
    if base is None:
        return SimulationConfig()
    if not isinstance(base, str):
        raise ParameterError("base", f" = {base!r} must be the path of a params file")
    path = (root / base) if not Path(base).is_absolute() else Path(base)
    if not path.is_file():
        raise ParameterError("base", f" = {base!r}: no such params file ({path})")
    try:
        return load_config(path)
    except ParameterError as err:
        raise ParameterError("base", f" = {base!r}: {err}") from None


def _mapping(value: Any, key: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise ParameterError(key, f" = {value!r} must be a mapping of dotted parameter names")
    return flatten(value)


def _bool(value: Any, key: str) -> bool:
    if not isinstance(value, bool):
        raise ParameterError(key, f" = {value!r} must be true or false")
    return value


def _config(flat: dict, key: str) -> SimulationConfig:
    try:
        return config_from_flat(flat)
    except ParameterError as err:
        raise ParameterError(key, f": {err}") from None


def _field_meta(name: str, cfg: SimulationConfig, where: str):
    """The dataclass field of a scalar model parameter ``section.field``, or an error naming ``where.name``."""
    section, _, attr = name.partition(".")
    if section not in SimulationConfig.SECTIONS or not attr:
        raise ParameterError(f"{where}.{name}", " is not a parameter: use section.field (sections "
                             f"{', '.join(SimulationConfig.SECTIONS)}) or program.<name>")
    fields = {f.name: f for f in dataclasses.fields(getattr(cfg, section))}
    if attr not in fields:
        raise ParameterError(f"{where}.{name}", f" is not a parameter of '{section}': allowed are {sorted(fields)}")
    f = fields[attr]
    if isinstance(f.default, tuple):
        raise ParameterError(f"{where}.{name}", " is a vector: a sweep axis must be a scalar parameter")
    return f


def _check_value(name: str, value: Any, cfg: SimulationConfig, program: ProgramSpec, where: str) -> None:
    """One value of an axis alone on the base: a value the parameter never takes is a spec error."""
    try:
        if name.startswith("program."):
            program.with_values({name[len("program."):]: value})
        else:
            _field_meta(name, cfg, where)
            config_from_flat({name: value}, base=cfg)
    except ParameterError as err:
        raise ParameterError(where, f": {err}") from None


def _axis_key(name: str, cfg: SimulationConfig, program: ProgramSpec, where: str) -> None:
    if name.startswith("program."):
        attr = name[len("program."):]
        if attr not in PROGRAM_PARAMETERS.get(program.kind, ()):
            raise ParameterError(f"{where}.{name}", f" is not a parameter of program kind '{program.kind}': allowed "
                                 f"are {sorted(PROGRAM_PARAMETERS.get(program.kind, ()))}")
        if where.startswith("random") and attr in INTEGER_FIELDS:
            raise ParameterError(f"{where}.{name}", " is an integer parameter: random axes draw real numbers")
    else:
        f = _field_meta(name, cfg, where)
        if where.startswith("random") and not isinstance(f.default, float):
            raise ParameterError(f"{where}.{name}", " is not a real parameter: random axes draw real numbers")


def _grid(grid: dict, cfg: SimulationConfig, program: ProgramSpec) -> dict[str, list]:
    out: dict[str, list] = {}
    for name, values in grid.items():
        where = f"grid.{name}"
        _axis_key(name, cfg, program, "grid")
        if isinstance(values, dict):
            values = _range(values, where)
        if not isinstance(values, list) or not values:
            raise ParameterError(where, f" = {values!r} must be a non-empty list or {{start, stop, num}}")
        for k, value in enumerate(values):
            _check_value(name, value, cfg, program, f"{where}[{k}]")
        out[name] = values
    return out


def _range(block: dict, where: str) -> list[float]:
    allowed = set(RANGE_KEYS)
    extra = set(block) - allowed
    if extra:
        raise ParameterError(f"{where}.{sorted(extra)[0]}", f" is not a range key: allowed are {sorted(allowed)}")
    for key in ("start", "stop", "num"):
        if key not in block:
            raise ParameterError(f"{where}.{key}", " is missing: a range is {start, stop, num[, log: true]}")
    start, stop, num, log = block["start"], block["stop"], block["num"], block.get("log", False)
    for key, v in (("start", start), ("stop", stop)):
        if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
            raise ParameterError(f"{where}.{key}", f" = {v!r} must be a finite number")
    if isinstance(num, bool) or not isinstance(num, int) or num < 1:
        raise ParameterError(f"{where}.num", f" = {num!r} must be an integer >= 1")
    if _bool(log, f"{where}.log"):
        if start <= 0 or stop <= 0:
            raise ParameterError(where, f": a log range needs start > 0 and stop > 0 (got {start}, {stop})")
        return [float(v) for v in np.geomspace(start, stop, num)]
    return [float(v) for v in np.linspace(start, stop, num)]


def _random(block: Any, cfg: SimulationConfig, program: ProgramSpec) -> tuple[tuple[RandomAxis, ...], int]:
    if block is None:
        return (), 1
    if not isinstance(block, dict):
        raise ParameterError("random", f" = {block!r} must be a mapping with samples and axes")
    extra = set(block) - {"samples", "axes"}
    if extra:
        raise ParameterError(f"random.{sorted(extra)[0]}", " is not a key of random: allowed are ['axes', 'samples']")
    samples = block.get("samples")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 1:
        raise ParameterError("random.samples", f" = {samples!r} must be an integer >= 1")
    axes = []
    for name, dist in _axes_mapping(block.get("axes"), "random.axes", DISTRIBUTIONS).items():
        where = f"random.axes.{name}"
        _axis_key(name, cfg, program, "random.axes")
        axes.append(_distribution(name, dist, where))
    if not axes:
        raise ParameterError("random.axes", " must name at least one parameter")
    return tuple(axes), samples


def _axes_mapping(value: Any, where: str, leaf_keys) -> dict:
    """Axis names, nested or dotted; a mapping with any of ``leaf_keys`` (a range, a distribution) is a leaf."""
    if not isinstance(value, dict):
        raise ParameterError(where, f" = {value!r} must map parameter names to values")
    out: dict = {}

    def walk(tree: dict, prefix: str) -> None:
        for key, item in tree.items():
            name = f"{prefix}.{key}" if prefix else str(key)
            if isinstance(item, dict) and "." not in name and not (set(item) & set(leaf_keys)):
                walk(item, name)  # a section: its keys are fields (section.field is a whole name)
            else:
                out[name] = item

    walk(value, "")
    return out


def _distribution(name: str, dist: Any, where: str) -> RandomAxis:
    if not isinstance(dist, dict) or len(dist) != 1 or next(iter(dist)) not in DISTRIBUTIONS:
        raise ParameterError(where, f" = {dist!r} must be one of {{uniform: [low, high]}}, {{normal: [mean, std]}}, "
                             "{log_uniform: [low, high]}")
    kind, args = next(iter(dist.items()))
    if (not isinstance(args, list) or len(args) != 2
            or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in args)):
        raise ParameterError(f"{where}.{kind}", f" = {args!r} must be a list of two finite numbers")
    a, b = float(args[0]), float(args[1])
    if kind == "normal" and not b > 0:
        raise ParameterError(f"{where}.normal", f" = {args!r}: the standard deviation must be > 0")
    if kind in ("uniform", "log_uniform") and not b > a:
        raise ParameterError(f"{where}.{kind}", f" = {args!r}: high must be > low")
    if kind == "log_uniform" and not a > 0:
        raise ParameterError(f"{where}.log_uniform", f" = {args!r}: low must be > 0")
    return RandomAxis(key=name, distribution=kind, a=a, b=b)


def _run_block(block: Any, cfg: SimulationConfig) -> tuple[float, float]:
    block = {} if block is None else block
    if not isinstance(block, dict):
        raise ParameterError("run", f" = {block!r} must be a mapping (orbits or duration, output_interval)")
    extra = set(block) - {"orbits", "duration", "output_interval"}
    if extra:
        raise ParameterError(f"run.{sorted(extra)[0]}", " is not a key of run: allowed are "
                             "['duration', 'orbits', 'output_interval']")
    if "orbits" in block and "duration" in block:
        raise ParameterError("run", ": give orbits or duration, not both")
    period = orbital_period(cfg.orbit.semi_major_axis, cfg.environment.mu)
    duration = cfg.scenario.duration
    if "orbits" in block:
        duration = _positive(block["orbits"], "run.orbits", "orbits", 1e4) * period
    elif "duration" in block:
        duration = _positive(block["duration"], "run.duration", "s", 1e4 * period)
    interval = _positive(block.get("output_interval", cfg.scenario.output_interval), "run.output_interval", "s",
                         duration)
    return float(duration), float(interval)


def _positive(value: Any, key: str, units: str, high: float) -> float:
    meta = {"gt": 0.0, "ge": None, "lt": None, "le": high, "units": units}
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (0 < value <= high):
        raise ParameterError(key, f" = {value!r} is out of range: must be {describe_range(meta)}")
    return float(value)
