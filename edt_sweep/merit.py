"""Figures of merit of one run, from its output samples.

Every figure is in SI units (angles in degrees); the column names and types
are :data:`FIGURES`. What each figure is:

- ``alpha_max_abs_deg``, ``beta_max_abs_deg``: largest |alpha|, |beta| at the samples;
- ``da_total_m``: osculating semi-major axis at the last sample minus at the
  first; ``da_per_orbit_m``: its change over each whole orbit of the initial
  period P (a(kP) - a((k-1)P), the same orbital phase each time, so the
  short-period oscillation of the osculating a cancels); ``da_per_orbit_mean_m``
  their mean (NaN for a run shorter than one orbit);
- ``tension_min_N``, ``tension_max_N``: Kelvin-Voigt tension at the nodes and
  element midpoints over the samples (as on the simulator's tether topic;
  zero where slack with ``tether.slack``, negative in compression without);
- ``slack_time_s``: sim time during which some of those points is slack
  (tension <= 0), sample-and-hold over the output interval;
- ``transverse_max_m``: largest transverse deflection hypot(u, v) from the
  tether frame's e3 axis;
- ``body_rate_max_rad_s``: largest |omega_A|, |omega_B| (inertial rates);
- ``current_mean_A``: time average of the applied current; ``commands``: commands given;
- the health monitor's worst level, first firings and largest energy-balance
  error (docs/model/health.md), and the integrator's work counts.
"""

from __future__ import annotations

import math

import numpy as np

from edt_dynamics import state as S
from edt_dynamics.diagnostics import tension_of_states

#: (column, pyarrow type name) of every figure of merit, in table order.
FIGURES = (
    ("t_end_s", "float64"), ("alpha_max_abs_deg", "float64"), ("beta_max_abs_deg", "float64"),
    ("da_total_m", "float64"), ("da_per_orbit_mean_m", "float64"), ("da_per_orbit_m", "list<float64>"),
    ("tension_min_N", "float64"), ("tension_max_N", "float64"), ("slack_time_s", "float64"),
    ("transverse_max_m", "float64"), ("body_rate_max_rad_s", "float64"), ("current_mean_A", "float64"),
    ("commands", "int64"), ("health", "string"), ("health_first", "string"), ("energy_error_max_J", "float64"),
    ("nsteps", "int64"), ("nfev", "int64"), ("njev", "int64"), ("nrestarts", "int64"),
)


class Figures:
    """The output samples of one run, and the figures of merit computed from them in one pass at the end.

    Call :meth:`sample` at every output time in order and :meth:`orbit_mark` at t = 0, P, 2P, ...
    """

    def __init__(self, model, period: float):
        self.model, self.period = model, period
        self.t: list[float] = []
        self.y: list[np.ndarray] = []
        self.current: list[float] = []
        self.marks: list[float] = []  # a at t = 0, P, 2P, ... (m)

    def sample(self, t: float, y: np.ndarray, current: float) -> None:
        """The state at output time ``t`` (s) and the current applied over the interval ending there (A)."""
        self.t.append(t)
        self.y.append(np.array(y))
        self.current.append(current)

    def orbit_mark(self, y: np.ndarray) -> None:
        self.marks.append(float(self.model.orbit_elements(y)[0]))

    def result(self, health: dict, work: dict, commands: int) -> dict:
        """The figures (see the module docstring); call after at least one sample."""
        model, cfg = self.model, self.model.config
        t, Y, current = np.array(self.t), np.array(self.y), np.array(self.current)
        s = np.linspace(0.0, cfg.tether.length, 2 * cfg.discretization.num_elements + 1)
        displacement, tension = tension_of_states(model, s, Y[:, model.layout.q].T, Y[:, model.layout.q_dot].T)
        tension_min = tension.min(axis=0)
        dt = np.diff(t)
        span = t[-1] - t[0]
        elements = model.orbit_elements(Y[[0, -1]])
        per_orbit = np.diff(self.marks)
        first = ", ".join(f"{k} at {v:g} s" for k, v in sorted(health["first"].items(), key=lambda kv: kv[1]))
        rates = np.concatenate([np.linalg.norm(Y[:, S.OMEGA_A], axis=1), np.linalg.norm(Y[:, S.OMEGA_B], axis=1)])
        return {
            "t_end_s": float(t[-1]),
            "alpha_max_abs_deg": math.degrees(float(np.abs(Y[:, S.LIBRATION][:, 0]).max())),
            "beta_max_abs_deg": math.degrees(float(np.abs(Y[:, S.LIBRATION][:, 1]).max())),
            "da_total_m": float(elements[1, 0] - elements[0, 0]),
            "da_per_orbit_mean_m": float(per_orbit.mean()) if per_orbit.size else math.nan,
            "da_per_orbit_m": [float(v) for v in per_orbit],
            "tension_min_N": float(tension_min.min()), "tension_max_N": float(tension.max()),
            "slack_time_s": float(np.sum(dt[tension_min[1:] <= 0.0])),
            "transverse_max_m": float(np.sqrt((displacement[0] ** 2 + displacement[1] ** 2).max())),
            "body_rate_max_rad_s": float(rates.max()),
            "current_mean_A": float(np.sum(current[1:] * dt) / span) if span > 0 else math.nan,
            "commands": int(commands), "health": health["level"], "health_first": first,
            "energy_error_max_J": float(health["extremes"].get("energy_error", math.nan)),
            **{k: int(work.get(k, 0)) for k in ("nsteps", "nfev", "njev", "nrestarts")},
        }
