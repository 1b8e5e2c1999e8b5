"""A simulation: model + integrator + state, advanced in time with a commanded current.

This is the API the ROS node and the command-line tools use::

    sim = Simulation(SimulationConfig())
    sim.set_current(0.5)          # amperes, held until changed
    y = sim.advance(60.0)         # integrate to t = 60 s
    traj = sim.run(5553.6, 10.0)  # or sample a whole run

The current is an input held piecewise constant: changing it restarts the
integrator at the current time (a discontinuity in the right-hand side).

Every ``health.check_interval`` s of sim time the run's physical health is
checked (:mod:`edt_dynamics.health`): ``sim.health.last`` is the latest
status and ``sim.health.summary()`` the run's worst; with
``health.policy: stop`` an error raises :class:`~edt_dynamics.health.PhysicsError`.
"""

from __future__ import annotations

import math
from collections.abc import Callable

import numpy as np

from .health import HealthMonitor
from .initial import initial_state
from .integrate import Trajectory, make_integrator
from .model import EDTModel
from .parameters import ParameterError, SimulationConfig


class Simulation:
    """Stateful simulation of one configuration.

    Parameters
    ----------
    config : SimulationConfig
    forcing : callable, optional
        Manufactured-solution forcing (see :mod:`edt_dynamics.mms`).
    y0 : array or callable, optional
        Initial state, or a function of the model returning it; default
        :func:`edt_dynamics.initial.initial_state`.
    integrator : str, optional
        Override ``config.integrator.method``.
    """

    def __init__(self, config: SimulationConfig, forcing=None,
                 y0: np.ndarray | Callable[[EDTModel], np.ndarray] | None = None,
                 integrator: str | None = None):
        self.config = config
        self.model = EDTModel(config, forcing)
        ic = config.integrator
        self.integrator = make_integrator(
            self.model, integrator or ic.method, ic.rtol, ic.atol, ic.max_step
        )
        self.t = 0.0
        if y0 is None:
            y0 = initial_state
        self.y = np.array(y0(self.model) if callable(y0) else y0, dtype=float)
        if self.y.shape != (self.model.layout.size,):
            raise ValueError(f"y0 has shape {self.y.shape}, expected ({self.model.layout.size},)")
        self.integrator.restart(self.t, self.y)
        self.health = HealthMonitor(self.model, config.health)
        self.health.start(self.t, self.y)
        self._next_check = self.t + config.health.check_interval

    @property
    def current(self) -> float:
        """Current applied now (A)."""
        return self.model.current

    def set_current(self, amperes: float) -> None:
        """Hold a new current from now on; restarts the integrator if it changed."""
        if not math.isfinite(amperes):
            raise ParameterError("current", f" = {amperes!r} must be finite")
        if amperes != self.model.current:
            previous = self.model.current
            self.model.current = float(amperes)
            self.health.current_changed(self.t, self.y, previous)
            self.integrator.restart(self.t, self.y)

    def advance(self, t: float) -> np.ndarray:
        """Integrate to time ``t`` (s) and return the state there, checking health on the way.

        The checks stop at their own times (IDA's steps do not depend on
        where it is asked for output, so the solution is the same).
        """
        interval = self.config.health.check_interval
        while self._next_check <= t:
            self.y = self.integrator.advance(self._next_check)
            self.t = self._next_check
            self._next_check += interval
            self.health.check(self.t, self.y)
        if t > self.t:
            self.y = self.integrator.advance(t)
        self.t = float(t)
        return self.y

    def run(self, duration: float, output_interval: float,
            progress: Callable[[float], None] | None = None,
            times: np.ndarray | None = None) -> Trajectory:
        """Advance by ``duration`` s, sampling every ``output_interval`` s (or at ``times``)."""
        if times is None:
            n = max(1, int(round(duration / output_interval)))
            times = self.t + np.linspace(0.0, duration, n + 1)
        times = np.asarray(times, dtype=float)
        ys, cur = [], []
        for tk in times:
            ys.append(self.advance(tk) if tk > self.t else self.y.copy())
            cur.append(self.current)
            if progress is not None:
                progress(tk)
        return Trajectory(t=times, y=np.array(ys), current=np.array(cur),
                          work=self.integrator.work.as_dict())
