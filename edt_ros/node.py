"""The EDT simulation node: timer-stepped core, current commands in, state out, MCAP log.

Run it with ``edt-sim --ros-args --params-file config/default.yaml`` (pip
install) or ``ros2 run edt_ros edt_sim`` (ROS install). Topics, frames, QoS
and parameters are listed in the README.
"""

from __future__ import annotations

import datetime as _dt
import math
import sys
import time
from pathlib import Path

import numpy as np
import rclpy
from rcl_interfaces.msg import SetParametersResult
from rclpy.clock import Clock, ClockType
from rclpy.exceptions import InvalidParameterTypeException, InvalidParameterValueException
from rclpy.executors import ExternalShutdownException
from rclpy.node import Node
from rclpy.serialization import serialize_message
from std_msgs.msg import Float64
from std_srvs.srv import SetBool, Trigger

from edt_dynamics.config import dump_config
from edt_dynamics.health import PhysicsError
from edt_dynamics.integrate import IntegrationError
from edt_dynamics.mms import SOLUTIONS, ManufacturedForcing
from edt_dynamics.parameters import ParameterError
from edt_dynamics.simulation import Simulation

from . import __version__
from . import convert as C
from .params import NODE_SECTION, RUNTIME_CHANGEABLE, NodeParameters, declarations, split, usage, wants_help
from .runtime import spin_until_stopped
from .topics import BY_KEY, TOPICS, message_class, qos_profile, qos_yaml

NODE_NAME = "edt_sim"


class EDTSimNode(Node):
    """Simulation node; constructor raises :class:`ParameterError` on invalid parameters."""

    def __init__(self, **kwargs):
        super().__init__(NODE_NAME, **kwargs)
        try:
            for name, default, descriptor in declarations():
                self.declare_parameter(name, default, descriptor)
        except (InvalidParameterValueException, InvalidParameterTypeException) as err:
            name = _param_name(err)
            raise ParameterError(name, f": {str(err).removesuffix(': ' + name)}") from None
        values = {name: self.get_parameter(name).value for name, _, _ in declarations()}
        self.config, self.settings = split(values)
        if self.settings.mms != "none" and self.config.tether.slack:
            # the manufactured forcing is built on eq. (20) as written
            self.get_logger().warning("MMS mode: tether.slack set to false (the paper's tension law)")
            self.config = self.config.replace(tether={"slack": False})
        self.log = self._open_log() if self.settings.log else None  # before the model: fail early on a bad path
        self._s_points = self._cloud_points()
        self._new_simulation()
        self.commanded = self.config.scenario.current
        self.counters = dict(rejected=0, clamped=0, received=0, timeouts=0)
        self.last_error = ""
        self.paused = False
        self.done = False
        self.left_physics = False  # a health error ended the run (health.policy: stop)
        self._health_reported = ("ok", ())
        self._resets = 0
        self._segment_start_ns = self._last_log_ns = 0
        self._last_cmd_t = 0.0
        self._timed_out = False
        self._ticks = 0
        self._wall0 = time.monotonic()
        self._sim0 = 0.0
        self._next_progress = 0.0
        self._last_flush = time.monotonic()
        self._last_diag = -math.inf
        self._make_io()
        self._add_log_channels()
        self._start_segment("start")
        self.add_on_set_parameters_callback(self._on_set_parameters)
        period = self.settings.step / self.settings.real_time_factor if self.settings.real_time_factor > 0 else 1e-3
        # The simulator paces itself by the steady clock: with use_sim_time it would wait for its own /clock.
        self.timer = self.create_timer(period, self._tick, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._publish(self.sim.t)
        self.get_logger().info(
            f"EDT simulation: N_e={self.config.discretization.num_elements}, step {self.settings.step:g} s, "
            f"real-time factor {self.settings.real_time_factor or 'max'}, duration "
            f"{self.config.scenario.duration or 'unbounded'} s, log {self.log_path or 'off'}")

    # ---------------------------------------------------------------- set-up
    def _make_io(self) -> None:
        """Publishers of every output topic (edt_ros.topics) whose message package is installed, the inputs."""
        self.topic = {t.key: self.resolve_topic_name(t.name) for t in TOPICS}
        self.pub = {}
        for t in TOPICS:
            msg_type = message_class(t.type_name)
            if t.key != "command" and msg_type is not None:  # no tf2_msgs from PyPI: /tf goes to the log only
                self.pub[t.key] = self.create_publisher(msg_type, t.name, qos_profile(t.qos))
        # per sample: the publisher (None: log only) and log topic of each serialized message, in their order
        self._sample_out = [(self.pub.get(key), self.topic[key]) for key in self._outputs.keys]
        self._sample_topics = [topic for _, topic in self._sample_out]
        self.cmd_topic = self.topic["command"]
        self.create_subscription(Float64, BY_KEY["command"].name, self._on_command, qos_profile(BY_KEY["command"].qos))
        self.create_service(Trigger, "~/reset", self._on_reset)
        self.create_service(SetBool, "~/pause", self._on_pause)

    def _new_simulation(self) -> None:
        """Start the physical problem, or the manufactured one in MMS mode (sim.mms), at t = 0."""
        if self.settings.mms != "none":
            solution = SOLUTIONS[self.settings.mms](self.config)
            self.sim = Simulation(self.config, forcing=ManufacturedForcing(solution), y0=solution.initial_state)
        else:
            self.sim = Simulation(self.config)
        self._outputs = C.SampleMessages(self.sim.model, self._s_points, self.settings.marker_tension_max)

    def _cloud_points(self) -> np.ndarray:
        d = self.config.discretization
        default = d.num_elements + 1 if d.method == "fem" else 4 * max(d.transverse_modes, d.longitudinal_modes) + 1
        n = self.settings.tether_points or default
        return np.linspace(0.0, self.config.tether.length, n)

    def _open_log(self):
        from .mcap_log import McapLog

        path = Path(self.settings.log_path) if self.settings.log_path else Path("results") / (
            "edt_sim_" + _dt.datetime.now(_dt.timezone.utc).strftime("%Y%m%dT%H%M%SZ") + ".mcap")
        path.parent.mkdir(parents=True, exist_ok=True)
        log = McapLog(path, metadata={
            "edt_sim": {"version": __version__, "node": self.get_fully_qualified_name()},
            "config": {"yaml": dump_config(self.config)},
            "node_settings": {k: str(v) for k, v in vars(self.settings).items()},
            "mms": {"solution": self.settings.mms},
        })
        self.log_path = str(path)
        return log

    def _add_log_channels(self) -> None:
        if self.log is None:
            return
        for t in TOPICS:
            self.log.add_channel(self.topic[t.key], t.type_name, qos_yaml(t.qos))

    log_path = ""

    # ---------------------------------------------------------------- stepping
    def _tick(self) -> None:
        if self.paused or self.done:
            return
        budget_end = time.monotonic() + (0.02 if self.settings.real_time_factor == 0 else 0.0)
        while True:
            if not self._step():
                return
            if time.monotonic() >= budget_end or self.paused or self.done:
                return

    def _step(self) -> bool:
        """Advance one step and publish; False when the run ended or failed."""
        duration = self.config.scenario.duration
        # tick times are multiples of the step from the last reset (no drift from summing steps)
        t_next = (round(self.sim.t / self.settings.step) + 1) * self.settings.step
        if duration > 0 and t_next > duration - 1e-9 * self.settings.step:
            t_next = duration
        try:
            self._apply_current(self.sim.t)
            self.sim.advance(t_next)
        except PhysicsError as err:
            self.last_error = str(err)
            self.left_physics = self.done = True
            self.get_logger().error(f"{err}; run stopped (health.policy: stop)")
            self._publish_diagnostics(self.sim.t)
            return False
        except (IntegrationError, ValueError) as err:
            self.last_error = str(err)
            self.paused = True
            self.get_logger().error(f"integration failed, simulation paused (call ~/reset): {err}")
            self._publish_diagnostics(self.sim.t)
            return False
        self._report_health()
        self._ticks += 1
        if self._ticks % self.settings.publish_every == 0 or (duration > 0 and t_next >= duration):
            self._publish(self.sim.t)
        self._report_progress()
        if duration > 0 and self.sim.t >= duration:
            self.done = True
            self.get_logger().info(f"reached duration {duration:g} s")
            return False
        return True

    def _apply_current(self, t: float) -> None:
        """Zero-order hold of the last valid command; safe current after a timeout."""
        s = self.settings
        target = self.commanded
        if s.command_timeout > 0 and t - self._last_cmd_t > s.command_timeout:
            if not self._timed_out:
                self._timed_out = True
                self.counters["timeouts"] += 1
                self.get_logger().warning(
                    f"no valid current command for {s.command_timeout:g} s: applying safe current {s.safe_current:g} A")
            target = s.safe_current
        self.sim.set_current(target)

    def _report_health(self) -> None:
        """A warning or error line when the physics checks change what they find (not at every check)."""
        last = self.sim.health.last
        if last is None:
            return
        kinds = tuple(sorted(m.split(" ")[0] for m in last.messages))
        if (last.level, kinds) == self._health_reported:
            return
        if last.level != "ok":
            text = f"physics {last.level} at t = {last.t:g} s: " + "; ".join(last.messages)
            (self.get_logger().error if last.level == "error" else self.get_logger().warning)(text)
        elif self._health_reported[0] != "ok":
            self.get_logger().info(f"physics checks clear again at t = {last.t:g} s")
        self._health_reported = (last.level, kinds)

    def _report_progress(self) -> None:
        dur, every = self.config.scenario.duration, self.settings.progress_every
        if dur <= 0 or every <= 0 or self.sim.t + 1e-9 < self._next_progress:
            return
        self.get_logger().info(f"t = {self.sim.t:.1f} s ({100 * self.sim.t / dur:.0f} %), "
                               f"real-time factor {self.achieved_rtf():.0f}")
        self._next_progress += every * dur

    def achieved_rtf(self) -> float:
        wall = time.monotonic() - self._wall0
        return (self.sim.t - self._sim0) / wall if wall > 0 else 0.0

    # ---------------------------------------------------------------- outputs
    def _send(self, key: str, msg, t: float) -> None:
        pub = self.pub[key]
        data = serialize_message(msg)  # once, for the wire and for the log
        pub.publish(data)
        if self.log is not None:
            self.log.write_serialized(pub.topic_name, data, self._log_ns(t))

    def _publish(self, t: float) -> None:
        messages = self._outputs.serialize(t, self.sim.y, self.sim.current, self.commanded)
        for (pub, _), data in zip(self._sample_out, messages, strict=True):
            if pub is not None:
                pub.publish(data)  # serialized once, for the wire and for the log
        if self.log is not None:
            self.log.write_serialized_many(zip(self._sample_topics, messages, strict=True), self._log_ns(t))
        # diagnostics at about 1 Hz of wall time (the ROS convention), and at the end of a run
        if time.monotonic() - self._last_diag >= 1.0 or self.done or self.sim.t >= self.config.scenario.duration > 0:
            self._publish_diagnostics(t)
        if self.log is not None and time.monotonic() - self._last_flush > 1.0:
            self.log.flush()  # a killed run keeps everything up to about a second ago
            self._last_flush = time.monotonic()

    def _publish_diagnostics(self, t: float) -> None:
        work = self.sim.integrator.work
        level = C.ERROR if self.last_error else (C.WARN if self._timed_out else C.OK)
        message = self.last_error or ("command timeout: safe current" if self._timed_out else "running")
        if self.paused and not self.last_error:
            message = "paused"
        values = dict(sim_time_s=f"{t:.6f}", real_time_factor=f"{self.achieved_rtf():.1f}",
                      steps=work.nsteps, residual_evaluations=work.nfev, jacobians=work.njev,
                      restarts=work.nrestarts, current_applied_A=self.sim.current, **{
                          f"commands_{k}": v for k, v in self.counters.items()}, last_error=self.last_error)
        self._send("diagnostics", C.diagnostics(t, "edt_sim: integrator", level, message, values,
                                                more=(C.health_status(self.sim.health),)), t)
        self._last_diag = time.monotonic()

    # ---------------------------------------------------------------- inputs
    def _on_command(self, msg: Float64) -> None:
        t = self.sim.t
        if self.log is not None:
            self.log.write(self.cmd_topic, msg, self._log_ns(t))
        self.counters["received"] += 1
        value, limit = msg.data, self.settings.current_limit
        if not math.isfinite(value):
            self.counters["rejected"] += 1
            self.get_logger().warning(f"rejected non-finite current command {value!r}", throttle_duration_sec=1.0)
            return
        if abs(value) > limit:
            self.counters["clamped"] += 1
            self.get_logger().warning(f"current command {value:g} A clamped to ±{limit:g} A",
                                      throttle_duration_sec=1.0)
            value = math.copysign(limit, value)
        self.commanded = float(value)
        self._last_cmd_t = t
        if self._timed_out:
            self._timed_out = False
            self.get_logger().info("current commands resumed")

    def _log_ns(self, t: float) -> int:
        """Log time (ns) of sim time ``t`` in the current segment: the segment's start plus ``t``."""
        ns = self._segment_start_ns + C.time_ns(t)
        self._last_log_ns = max(self._last_log_ns, ns)
        return ns

    def _start_segment(self, reason: str) -> None:
        """Begin log segment ``self._resets``: a ``segment_<k>`` metadata record saying where its time starts.

        Log time never runs backwards: a reset's segment starts one step after the
        last message logged, and its messages are logged at that start plus their
        sim time (their header stamps are the sim time, from 0 again).
        """
        if self._resets:
            self._segment_start_ns = self._last_log_ns + C.time_ns(self.settings.step)
        if self.log is not None:
            self.log.add_metadata(f"segment_{self._resets}", {
                "index": str(self._resets), "log_time_start_ns": str(self._segment_start_ns), "reason": reason,
                "wall_time_utc": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")})

    def _on_reset(self, request, response):
        if self.log is not None:  # the health of the run so far, before it is replaced
            self.log.add_metadata(f"health_before_reset_{self._resets + 1}", self._health_record())
        self._resets += 1
        self._start_segment("reset")
        self._health_reported = ("ok", ())
        self._new_simulation()
        self.commanded = self.config.scenario.current
        self._last_cmd_t, self._timed_out, self.last_error = 0.0, False, ""
        self.done = False  # the pause state is kept: reset while paused stays paused at t = 0
        self._wall0, self._sim0, self._next_progress = time.monotonic(), 0.0, 0.0
        self._publish(0.0)
        response.success, response.message = True, "simulation reset to t = 0"
        self.get_logger().info(response.message)
        return response

    def _on_pause(self, request, response):
        self.paused = bool(request.data)
        if not self.paused:
            self._wall0, self._sim0 = time.monotonic(), self.sim.t
        response.success, response.message = True, "paused" if self.paused else "running"
        return response

    def _on_set_parameters(self, params) -> SetParametersResult:
        updates = {}
        for p in params:
            if p.name not in RUNTIME_CHANGEABLE:
                return SetParametersResult(
                    successful=False,
                    reason=f"{p.name} is fixed while the node runs (restart the node to change it); "
                           f"changeable now: {sorted(RUNTIME_CHANGEABLE)}")
            updates[p.name.split(".", 1)[1]] = p.value
        try:
            new = NodeParameters(**{**vars(self.settings), **updates})
        except ParameterError as err:
            return SetParametersResult(successful=False, reason=str(err.with_prefix(NODE_SECTION)))
        if new.real_time_factor != self.settings.real_time_factor:
            period = new.step / new.real_time_factor if new.real_time_factor > 0 else 1e-3
            self.timer.timer_period_ns = int(period * 1e9)
            self.timer.reset()
            self._wall0, self._sim0 = time.monotonic(), self.sim.t
        self.settings = new
        return SetParametersResult(successful=True)

    def close(self) -> None:
        """Finish the log (idempotent), with the run's health summary as a ``health`` metadata record."""
        if self.log is not None:
            self.log.add_metadata("health", self._health_record())
            self.log.close()
            self.get_logger().info(f"log written: {self.log_path}")
            self.log = None


    def _health_record(self) -> dict:
        """The run's health summary as MCAP metadata (strings): worst level, first times, extremes."""
        summary = self.sim.health.summary()
        record = {"level": summary["level"], "checks": str(summary["checks"]), "resets": str(self._resets),
                  "stopped": str(self.left_physics).lower(), "sim_time_s": f"{self.sim.t:.6f}"}
        record.update({f"first_{k}_s": f"{v:.6f}" for k, v in summary["first"].items()})
        record.update({("min_" if k == "tension_min" else "max_") + k: f"{v:.6g}"
                       for k, v in summary["extremes"].items()})
        return record


def _param_name(err: Exception) -> str:
    text = str(err)
    for name, _, _ in declarations():
        if name in text:
            return name
    return "parameter"


def main(argv: list[str] | None = None) -> int:
    """Console entry point (``edt-sim`` / ``ros2 run edt_ros edt_sim``)."""
    argv = sys.argv if argv is None else argv
    if wants_help(argv):
        print(usage("edt-sim", __doc__, [(n, d, f"{x.description} ({x.additional_constraints})")
                                        for n, d, x in declarations()]))
        return 0
    rclpy.init(args=argv)
    node = None
    try:
        node = EDTSimNode()
        spin_until_stopped(node, lambda: node.done)  # the log is finished below, whatever ended the loop
        if node.done:
            print(f"edt_sim: done at t = {node.sim.t:g} s, real-time factor {node.achieved_rtf():.0f}; "
                  f"log: {node.log_path or 'off'}", flush=True)
        health = node.sim.health.summary()
        if health["level"] != "ok":
            print(f"edt_sim: WARNING: the run left physics ({health['level']}); first: "
                  + ", ".join(f"{k} at {v:g} s" for k, v in health["first"].items()), file=sys.stderr, flush=True)
        return 3 if node.left_physics else 0
    except ParameterError as err:
        print(f"edt_sim: invalid parameter: {err}", file=sys.stderr)
        return 2
    except FileExistsError as err:
        print(f"edt_sim: refusing to overwrite the log: {err} (set sim.log_path to a new file)", file=sys.stderr)
        return 2
    except (KeyboardInterrupt, ExternalShutdownException):
        return 0
    finally:
        if node is not None:
            node.close()
            node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
