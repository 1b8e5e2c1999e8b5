"""Libration damping by current modulation: a controller node for the EDT simulator.

Run it next to the simulator (``edt-controller``, or ``python -m edt_ros.controller``)::

    edt-sim --ros-args -p sim.real_time_factor:=300.0 &
    edt-controller --ros-args -p k_alpha:=5000.0

It subscribes to ``/edt_sim/libration`` (sensor_msgs/JointState, ``alpha``,
``beta`` and their rates) and, optionally, ``/edt_sim/orbit`` (for the argument
of latitude), and publishes the current command on ``/edt_sim/current_cmd``
(std_msgs/Float64, A). Remap the topics with ``--ros-args -r``.

Control law
    :class:`edt_dynamics.control.DampingLaw` (the law without ROS; its docstring gives the
    derivation and the measured signs).

Time
    ``use_sim_time`` is true by default (the simulator publishes ``/clock``); the
    law runs on the libration messages' stamps (sim time), never on wall time.
    A stamp earlier than the last one (a simulator reset) restarts the filter.
    Commands go out at the first libration sample of every ``period`` slot of
    stamp time (t = 0, 10, 20, ... s for period 10; a lost message delays one
    command, not the grid), or one per message with ``period`` 0; the
    simulator holds each (zero-order hold) and applies it at its next tick.

Robustness
    Messages without ``alpha``/``beta``, with mismatched arrays or non-finite
    values are ignored (counted, throttled warning); so are non-finite orbit
    elements. The last command stays in force (the simulator holds it).
"""

from __future__ import annotations

import json
import math
import sys

import rclpy
from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor, SetParametersResult
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.parameter import Parameter
from sensor_msgs.msg import JointState
from std_msgs.msg import Float64

from edt_dynamics.control import DampingLaw

from .topics import BY_KEY, qos_profile, topic_names

NODE_NAME = "edt_controller"
#: An orbit sample older (in stamp time) than this is not used for the beta term (s).
ORBIT_STALE_S = 60.0


def _float(lo: float, hi: float, doc: str) -> ParameterDescriptor:
    return ParameterDescriptor(description=doc, floating_point_range=[FloatingPointRange(from_value=lo, to_value=hi)])


def _int(lo: int, hi: int, doc: str, step: int = 1) -> ParameterDescriptor:
    return ParameterDescriptor(description=doc, integer_range=[IntegerRange(from_value=lo, to_value=hi, step=step)])


#: (name, default, descriptor) of every parameter; names match :class:`DampingLaw` fields plus ``period``.
PARAMETERS = (
    ("nominal_current", 1.0, _float(-100.0, 100.0, "Nominal current i0 (A)")),
    ("k_alpha", 5000.0, _float(0.0, 1e7, "Gain on the filtered alpha rate (A s/rad)")),
    ("k_beta", 0.0, _float(0.0, 1e7, "Gain on cos(u) times the filtered beta rate (A s/rad); needs the orbit topic")),
    ("current_min", 0.0, _float(-100.0, 100.0, "Lowest current commanded (A)")),
    ("current_max", 2.0, _float(-100.0, 100.0, "Highest current commanded (A)")),
    ("filter_tau", 150.0, _float(0.0, 1e5, "Time constant of each low-pass stage on the rates (sim s); 0 = no filter")),
    ("filter_stages", 2, _int(1, 4, "Number of first-order low-pass stages")),
    ("alpha_sign", -1, _int(-1, 1, "Sign of d(alpha'')/d(i): -1 for a prograde inclined orbit (measured)", step=2)),
    ("beta_sign", 1, _int(-1, 1, "Sign of d(beta'')/d(i) at u = 0 (measured: +1)", step=2)),
    ("period", 10.0, _float(0.0, 1e4, "Sim seconds between commands (slots of stamp time); 0 = every libration message")),
)


class EDTController(Node):
    """Subscribes the libration (and orbit), publishes the damping current."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        # use_sim_time defaults to true here (follow the simulator's /clock) unless given on the command line.
        if "use_sim_time" not in getattr(self, "_parameter_overrides", {}):
            self.set_parameters([Parameter("use_sim_time", Parameter.Type.BOOL, True)])
        for name, default, descriptor in PARAMETERS:
            self.declare_parameter(name, default, descriptor)
        self.law = DampingLaw()
        self.period = 0.0
        self._configure({name: self.get_parameter(name).value for name, _, _ in PARAMETERS})
        self.add_on_set_parameters_callback(self._on_set_parameters)
        self.counts = dict(libration=0, ignored=0, commands=0, resets=0, orbit=0)
        self.last_command = math.nan
        self._last_pub_t = -math.inf
        self._last_t = -math.inf
        self._t_first = math.nan  # sim time of the first command since the start or the last reset
        self._rate_n = 0  # commands sent since then
        self._orbit: tuple[float, float] | None = None  # (stamp, u)
        self._index: tuple[int, int] | None = None
        self._names: list[str] | None = None
        names, qos = topic_names(), {key: qos_profile(BY_KEY[key].qos) for key in ("command", "libration", "orbit")}
        self.pub = self.create_publisher(Float64, names["command"], qos["command"])
        self.create_subscription(JointState, names["libration"], self._on_libration, qos["libration"])
        self.create_subscription(JointState, names["orbit"], self._on_orbit, qos["orbit"])
        self.get_logger().info(f"libration damping: {self.law}, period {self.period:g} s, "
                               f"use_sim_time {self.get_parameter('use_sim_time').value}")

    # ---------------------------------------------------------------- parameters
    def _configure(self, values: dict) -> None:
        if values["current_min"] > values["current_max"]:
            raise ValueError(f"current_min = {values['current_min']} > current_max = {values['current_max']}")
        law = self.law
        law.nominal, law.k_alpha, law.k_beta = values["nominal_current"], values["k_alpha"], values["k_beta"]
        law.current_min, law.current_max = values["current_min"], values["current_max"]
        law.alpha_sign, law.beta_sign = int(values["alpha_sign"]), int(values["beta_sign"])
        if (values["filter_tau"], values["filter_stages"]) != (law.filter_tau, law.filter_stages):
            law.filter_tau, law.filter_stages = values["filter_tau"], int(values["filter_stages"])
            law.reset()
        self.period = values["period"]

    def _on_set_parameters(self, params) -> SetParametersResult:
        values = {name: self.get_parameter(name).value for name, _, _ in PARAMETERS}
        values.update({p.name: p.value for p in params if p.name in values})
        try:
            self._configure(values)
        except ValueError as err:
            return SetParametersResult(successful=False, reason=str(err))
        return SetParametersResult(successful=True)

    # ---------------------------------------------------------------- inputs
    def _stamp(self, msg: JointState) -> float:
        s = msg.header.stamp
        if s.sec == 0 and s.nanosec == 0 and self._last_t > 0:  # unstamped: fall back to the (sim) clock
            return self.get_clock().now().nanoseconds * 1e-9
        return s.sec + s.nanosec * 1e-9

    def _ignore(self, why: str) -> None:
        self.counts["ignored"] += 1
        self.get_logger().warning(f"ignored libration message: {why}", throttle_duration_sec=5.0)

    def _on_orbit(self, msg: JointState) -> None:
        try:
            names = list(msg.name)
            argp, nu = msg.position[names.index("argp")], msg.position[names.index("nu")]
        except (ValueError, IndexError):
            return
        if math.isfinite(argp) and math.isfinite(nu):
            self._orbit = (self._stamp(msg), argp + nu)
            self.counts["orbit"] += 1

    def _on_libration(self, msg: JointState) -> None:
        self.counts["libration"] += 1
        names = list(msg.name)
        if names != self._names:
            try:
                self._index = (names.index("alpha"), names.index("beta"))
            except ValueError:
                self._index = None
            self._names = names
        if self._index is None:
            return self._ignore(f"no alpha/beta in name = {names}")
        ia, ib = self._index
        if len(msg.velocity) <= max(ia, ib):
            return self._ignore("velocity array too short")
        a_dot, b_dot = msg.velocity[ia], msg.velocity[ib]
        if not (math.isfinite(a_dot) and math.isfinite(b_dot)):
            return self._ignore(f"non-finite rates ({a_dot}, {b_dot})")
        t = self._stamp(msg)
        if not math.isfinite(t):
            return self._ignore("non-finite stamp")
        if t < self._last_t:
            self.counts["resets"] += 1
            self.get_logger().info(f"time went back from {self._last_t:g} s to {t:g} s: restarting the filter")
            self.law.reset()
            self._last_pub_t, self._t_first, self._rate_n = -math.inf, math.nan, 0
        self._last_t = t
        u = None
        if self._orbit is not None and abs(t - self._orbit[0]) <= ORBIT_STALE_S:
            u = self._orbit[1]
        i = self.law.update(t, a_dot, b_dot, u)
        if self._due(t):
            self.pub.publish(Float64(data=float(i)))
            self.last_command = i
            self._last_pub_t = t
            self.counts["commands"] += 1
            self._rate_n += 1
            if math.isnan(self._t_first):
                self._t_first = t

    def _due(self, t: float) -> bool:
        """A command is due on the first sample of each ``period`` slot of sim time (multiples of ``period``)."""
        if self.period <= 0 or self._last_pub_t == -math.inf:
            return True
        return math.floor(t / self.period + 1e-9) > math.floor(self._last_pub_t / self.period + 1e-9)

    def summary(self) -> dict:
        """Counters, and the commands' sim-time span and rate (since the last reset)."""
        sent = self._rate_n > 0
        span = self._last_pub_t - self._t_first if self._rate_n > 1 else 0.0
        return dict(self.counts, first_command_t=self._t_first if sent else None,
                    last_command_t=self._last_pub_t if sent else None,
                    commands_per_sim_s=(self._rate_n - 1) / span if span > 0 else None,
                    last_command=self.last_command if sent else None)


def main(argv: list[str] | None = None) -> int:
    """Console entry point (``edt-controller``). Prints a JSON summary line on exit."""
    argv = sys.argv if argv is None else argv
    from .params import wants_help

    if wants_help(argv):
        print(f"usage: edt-controller [--ros-args -p name:=value ...]\n\n{__doc__.strip()}")
        return 0
    rclpy.init(args=argv)
    node = None
    try:
        node = EDTController()
        rclpy.spin(node)  # until rclpy's own SIGINT/SIGTERM handlers shut the context down
        return 0
    except (InvalidParameterValueException, InvalidParameterTypeException, ValueError) as err:
        print(f"edt_controller: invalid parameter: {err}", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            print("edt_controller: " + json.dumps(node.summary()), flush=True)
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
