"""The libration-damping law by current modulation, without ROS: feed it libration rates, get the current.

The ROS controller node (``edt_ros.controller``) runs it on the simulator's
topics; the campaign runner (``edt_sweep``) runs it in-process on the state.

``i = clip(i0 - k_alpha * s_alpha * LP(alpha_dot) - k_beta * s_beta * cos(u) * LP(beta_dot), i_min, i_max)``

The electrodynamic force per length is ``i r' x B``. For a near-vertical
tether (``r' ~ o3``) its along-track part is ``-i B.o2`` (the orbit-normal
field, one sign all orbit long in an inclined orbit) and its cross-track
part ``i B.o1`` (the along-track field, ~ cos u: it changes sign twice per
orbit). So the in-plane libration alpha responds to the current with a
fixed sign ``s_alpha = sign(d alpha''/d i)``, the out-of-plane beta with
``s_beta cos(u)``. Modulating the current against the rates takes energy
out of the libration (``dE/dt ~ (d alpha''/d i) * delta_i * alpha_dot < 0``).

Signs, measured with the core (``edt_dynamics.simulation.Simulation``, the
default scenario, N_e = 10, i = 1 A): from states along the first orbit, two
branches advanced 200 s with 0 A and 2 A differ by ``d alpha_dot / d i =
-(8.2 ... 10.8)e-6 rad/s per A`` at every point (so ``s_alpha = -1``: more
current tilts the tether back, against the velocity; the 1 A equilibrium is
alpha ~ -0.03 rad) and by ``d beta_dot / d i`` between +1.1e-5 and -1.1e-5,
positive near u = 0 and negative near u = 180 deg (``s_beta = +1``). The
response is not instantaneous: the force acts on the tether, whose bow
reaches the end body through the tension (it grows ~ quadratically over
the first ~100 s).

``LP`` is a cascade of ``filter_stages`` first-order low-passes with time
constant ``filter_tau`` (sim seconds, exact discretisation for any sample
interval). The tether's first transverse string mode (period about 2 L / c
~ 900 s, 7 mrad/s) shows in the libration rates; unfiltered rate feedback
pumps it (with k_alpha = 5000 A s/rad the run goes unstable in the second
orbit), the filtered one damps the libration (~2 mrad/s).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field


@dataclass
class DampingLaw:
    """The control law, without ROS: feed it samples, get the current (see the module docstring)."""

    nominal: float = 1.0
    k_alpha: float = 5000.0
    k_beta: float = 0.0
    current_min: float = 0.0
    current_max: float = 2.0
    filter_tau: float = 150.0
    filter_stages: int = 2
    alpha_sign: int = -1
    beta_sign: int = 1
    _stages: list[list[float]] | None = field(default=None, repr=False)
    _t: float = field(default=-math.inf, repr=False)

    def reset(self) -> None:
        self._stages, self._t = None, -math.inf

    @property
    def rates(self) -> tuple[float, float]:
        """Filtered (alpha_dot, beta_dot) (rad/s); NaN before the first sample."""
        return (self._stages[-1][0], self._stages[-1][1]) if self._stages else (math.nan, math.nan)

    def update(self, t: float, alpha_dot: float, beta_dot: float, arg_latitude: float | None = None) -> float:
        """Take the sample at sim time ``t`` (s) and return the current to apply from ``t`` on (A).

        ``arg_latitude`` (u = omega + nu, rad) enables the beta term; ``None`` leaves it out.
        """
        x = (float(alpha_dot), float(beta_dot))
        if self._stages is None or t < self._t:
            self._stages = [list(x) for _ in range(max(1, self.filter_stages))]
        else:
            g = 1.0 - math.exp(-(t - self._t) / self.filter_tau) if self.filter_tau > 0 else 1.0
            inp = x
            for st in self._stages:
                st[0] += g * (inp[0] - st[0])
                st[1] += g * (inp[1] - st[1])
                inp = st
        self._t = t
        a_dot, b_dot = self.rates
        delta = -self.k_alpha * self.alpha_sign * a_dot
        if arg_latitude is not None and self.k_beta != 0.0:
            delta -= self.k_beta * self.beta_sign * math.cos(arg_latitude) * b_dot
        return min(self.current_max, max(self.current_min, self.nominal + delta))
