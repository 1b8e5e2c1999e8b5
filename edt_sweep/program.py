"""The current program of a campaign's runs: constant, a schedule of steps, or the damping law in closed loop.

``program:`` in a campaign file::

    program: {kind: constant}                            # scenario.current all run long
    program: {kind: schedule, steps: [[0, 1.0], [2000, 0.0], [4000, 2.0]]}   # (t s, i A), held
    program: {kind: damping, k_alpha: 5000.0, period: 10.0}                   # edt_dynamics.control.DampingLaw

Each kind takes ``noise_std`` (A, default 0): Gaussian noise added to every
command, drawn from the run's own generator (seeded by the campaign seed and
the run index), so a run with noise is reproducible alone. Commands are given
every ``period`` s of sim time (the damping law's sample interval; with noise
on a constant or scheduled current, the interval at which the noise changes).
The damping law reads the libration rates off the state and the argument of
latitude u = omega + nu off the osculating elements, as the ROS controller
reads them off the simulator's topics; its ``nominal`` defaults to
``scenario.current``.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from edt_dynamics import state as S
from edt_dynamics.control import DampingLaw
from edt_dynamics.parameters import ParameterError

KINDS = ("constant", "schedule", "damping")
#: The damping law's fields a campaign may set or sweep (``program.<name>``), with their allowed ranges.
LAW_FIELDS = {
    "nominal": (-100.0, 100.0), "k_alpha": (0.0, 1e7), "k_beta": (0.0, 1e7), "current_min": (-100.0, 100.0),
    "current_max": (-100.0, 100.0), "filter_tau": (0.0, 1e5), "filter_stages": (1, 4), "alpha_sign": (-1, 1),
    "beta_sign": (-1, 1),
}
COMMON = {"period": (1e-3, 1e5), "noise_std": (0.0, 100.0)}
#: The scalar parameters of each kind, sweepable as ``program.<name>``.
PROGRAM_PARAMETERS = {
    "constant": tuple(COMMON), "schedule": tuple(COMMON), "damping": tuple(COMMON) + tuple(LAW_FIELDS),
}
INTEGER_FIELDS = ("filter_stages", "alpha_sign", "beta_sign")


@dataclass(frozen=True)
class ProgramSpec:
    """A validated current program (see the module docstring); plain data, picklable and JSON-able."""

    kind: str = "constant"
    steps: tuple = ()
    period: float = 10.0
    noise_std: float = 0.0
    law: dict = field(default_factory=dict)

    def with_values(self, values: dict[str, Any]) -> ProgramSpec:
        """A copy with some scalar parameters changed (validated; errors name ``program.<name>``)."""
        if not values:
            return self
        common = {k: v for k, v in values.items() if k in COMMON}
        law = {k: v for k, v in values.items() if k not in COMMON}
        for name, value in values.items():
            _check_scalar(self.kind, name, value)
        new = dataclasses.replace(self, **{k: float(v) for k, v in common.items()},
                                  law={**self.law, **{k: _typed(k, v) for k, v in law.items()}})
        _check_law(new)
        return new

    def command_times(self, duration: float) -> np.ndarray:
        """Sim times (s) at which the program gives a command, in [0, duration)."""
        times: list[float] = [0.0]
        if self.kind == "schedule":
            times += [float(t) for t, _ in self.steps]
        if (self.kind == "damping" or self.noise_std > 0):
            times += list(np.arange(0.0, duration, self.period))
        return np.unique(np.array([t for t in times if 0.0 <= t < duration]))

    def controller(self, base_current: float, seed: tuple[int, int]) -> Controller:
        return Controller(self, base_current, np.random.default_rng(np.random.SeedSequence([*seed, 1])))


class Controller:
    """The program running on one simulation: ``command(t, y, model)`` gives the current from t on (A)."""

    def __init__(self, spec: ProgramSpec, base_current: float, rng: np.random.Generator):
        self.spec, self.rng, self.base = spec, rng, base_current
        self.law = DampingLaw(**{"nominal": base_current, **spec.law}) if spec.kind == "damping" else None
        self.commands = 0

    def command(self, t: float, y: np.ndarray, model) -> float:
        spec = self.spec
        if self.law is not None:
            el = model.orbit_elements(y)
            u = float(el[4] + el[5])  # argument of latitude omega + nu (rad)
            current = self.law.update(t, y[S.LIBRATION_RATE][0], y[S.LIBRATION_RATE][1], u)
        elif spec.kind == "schedule":
            current = self.base
            for t_k, i_k in spec.steps:
                if t_k <= t:
                    current = float(i_k)
        else:
            current = self.base
        if spec.noise_std > 0:
            current += float(self.rng.normal(0.0, spec.noise_std))
            if self.law is not None:  # the law's limits hold for what is commanded
                current = min(self.law.current_max, max(self.law.current_min, current))
        self.commands += 1
        return current


def program_from_dict(block: Any, cfg) -> ProgramSpec:
    """Validate ``program:`` of a campaign file (None: constant ``scenario.current``)."""
    if block is None:
        return ProgramSpec()
    if not isinstance(block, dict):
        raise ParameterError("program", f" = {block!r} must be a mapping with kind: one of {', '.join(KINDS)}")
    kind = block.get("kind", "constant")
    if kind not in KINDS:
        raise ParameterError("program.kind", f" = {kind!r} is not allowed: must be one of {', '.join(KINDS)}")
    allowed = set(PROGRAM_PARAMETERS[kind]) | {"kind"} | ({"steps"} if kind == "schedule" else set())
    for key in block:
        if key not in allowed:
            raise ParameterError(f"program.{key}", f" is not a parameter of program kind '{kind}': allowed are "
                                 f"{sorted(allowed)}")
    steps = _steps(block.get("steps"), cfg) if kind == "schedule" else ()
    spec = ProgramSpec(kind=kind, steps=steps)
    return spec.with_values({k: v for k, v in block.items() if k not in ("kind", "steps")})


def _steps(steps: Any, cfg) -> tuple:
    if not isinstance(steps, list) or not steps:
        raise ParameterError("program.steps", f" = {steps!r} must be a non-empty list of [t (s), i (A)] pairs")
    out, last = [], -math.inf
    for k, pair in enumerate(steps):
        key = f"program.steps[{k}]"
        if (not isinstance(pair, list) or len(pair) != 2
                or any(isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v) for v in pair)):
            raise ParameterError(key, f" = {pair!r} must be [t (s), i (A)], two finite numbers")
        t, i = float(pair[0]), float(pair[1])
        if t < 0 or t <= last:
            raise ParameterError(key, f" = {pair!r}: times must be >= 0 and increasing")
        if abs(i) > 100.0:
            raise ParameterError(key, f" = {pair!r}: the current is out of range: must be >= -100 and <= 100 (A)")
        out.append((t, i))
        last = t
    return tuple(out)


def _typed(name: str, value: Any):
    return int(value) if name in INTEGER_FIELDS else float(value)


def _check_scalar(kind: str, name: str, value: Any) -> None:
    if name not in PROGRAM_PARAMETERS[kind]:
        raise ParameterError(f"program.{name}", f" is not a parameter of program kind '{kind}': allowed are "
                             f"{sorted(PROGRAM_PARAMETERS[kind])}")
    low, high = {**COMMON, **LAW_FIELDS}[name]
    units = {"period": " (s)", "noise_std": " (A)"}.get(name, "")
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ParameterError(f"program.{name}", f" = {value!r} must be a finite number")
    if name in INTEGER_FIELDS and not float(value).is_integer():
        raise ParameterError(f"program.{name}", f" = {value!r} must be an integer")
    if not low <= value <= high or (name in ("alpha_sign", "beta_sign") and value == 0):
        extra = ", not 0" if name.endswith("_sign") else ""
        raise ParameterError(f"program.{name}", f" = {value!r} is out of range: must be >= {low:g} and "
                             f"<= {high:g}{units}{extra}")


def _check_law(spec: ProgramSpec) -> None:
    low, high = spec.law.get("current_min", 0.0), spec.law.get("current_max", 2.0)
    if spec.kind == "damping" and low > high:
        raise ParameterError("program.current_min", f" = {low:g} exceeds program.current_max = {high:g}")
