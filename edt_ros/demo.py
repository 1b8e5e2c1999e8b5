"""Closed-loop demo: the simulator and the damping controller as two processes, against open loop.

``python examples/closed_loop_demo.py --orbits 2 --out results/closed_loop`` (or
``python -m edt_ros.demo ...``):

1. closed loop: ``edt-controller`` and ``edt-sim`` in their own processes
   (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``, a private ``ROS_DOMAIN_ID``,
   ``ROS_LOG_DIR`` in the output directory), the simulator logging to
   ``OUT/closed_loop.mcap``. The simulator starts at wall-clock pace
   (``sim.real_time_factor`` 1) and is accelerated to ``--rtf`` through its
   parameter service once the graph shows the controller and the simulator
   connected, so discovery (up to a few wall seconds) costs a few sim seconds,
   not hundreds;
2. open loop: the same scenario with the nominal current held, ``OUT/open_loop.mcap``;
3. both logs read back with ``edt_ros.mcap_log.read_log``: ``OUT/libration_comparison.png``
   and ``OUT/comparison.json`` (amplitudes, currents, command rate and lag, wall times).

The helpers are used by ``tests/test_closed_loop.py`` too.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np

from edt_dynamics.parameters import SimulationConfig

from .topics import topic_names

BIN = Path(sys.executable).parent
CMD_TOPIC, LIBRATION_TOPIC, CURRENT_TOPIC = (topic_names()[key] for key in ("command", "libration", "current"))


def orbit_period(config: SimulationConfig | None = None) -> float:
    """Keplerian period of the initial orbit (s); 5553.6 s for the default scenario."""
    cfg = config or SimulationConfig()
    return 2.0 * math.pi * math.sqrt(cfg.orbit.semi_major_axis ** 3 / cfg.environment.mu)


# ---------------------------------------------------------------- processes
def ros_env(log_dir: Path, domain_id: int | None = None, base: dict | None = None) -> dict:
    """Environment for a child ROS process: loopback discovery, own log dir, wheels bootstrap redone."""
    env = dict(os.environ if base is None else base)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    if domain_id is not None:
        env["ROS_DOMAIN_ID"] = str(domain_id)
    env["ROS_LOG_DIR"] = str(log_dir)
    for var in ("_ROS_WHEELS_BOOTSTRAP_COMPLETE", "ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_LOCALHOST_ONLY"):
        env.pop(var, None)
    if env.get("RMW_IMPLEMENTATION", "rmw_fastrtps_cpp") != "rmw_fastrtps_cpp":
        del env["RMW_IMPLEMENTATION"]
    return env


def _ros_value(value) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, float):
        return repr(value) if math.isfinite(value) else str(value)
    return str(value)


def ros_args(params: dict) -> list[str]:
    args = ["--ros-args"]
    for name, value in params.items():
        args += ["-p", f"{name}:={_ros_value(value)}"]
    return args


def start(executable: str, params: dict, env: dict, log_file: Path) -> subprocess.Popen:
    """Start ``BIN/executable`` with ROS parameters; stdout and stderr go to ``log_file``."""
    out = open(log_file, "w")  # closed in finish()
    proc = subprocess.Popen([str(BIN / executable), *ros_args(params)], env=env, stdout=out,
                            stderr=subprocess.STDOUT, text=True)
    proc.log_file = out  # type: ignore[attr-defined]
    return proc


def finish(proc: subprocess.Popen, timeout: float, interrupt: bool = False) -> int:
    """Wait for (or SIGINT and wait for) a process started by :func:`start`; SIGKILL after ``timeout``."""
    if interrupt and proc.poll() is None:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait(timeout=30)
    proc.log_file.close()  # type: ignore[attr-defined]
    return proc.returncode


def accelerate_when_connected(rtf: float, timeout: float = 60.0, context=None, margin: float = 0.5) -> float:
    """Once the graph shows the controller and the simulator, set the simulator's ``sim.real_time_factor``.

    Waits (wall time, at most ``timeout``) until ``/edt_sim/current_cmd`` has a
    publisher and a subscriber, ``/edt_sim/libration`` a subscriber and the
    simulator's parameter service answers, then ``margin`` seconds more (the two
    peers discover each other at about the same time as this process sees them).
    Returns the wall seconds it waited. Raises ``RuntimeError`` on timeout or refusal.
    """
    import rclpy
    from rcl_interfaces.srv import SetParameters
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter

    t0 = time.monotonic()
    node = rclpy.create_node("edt_demo_pacer", context=context)
    executor = SingleThreadedExecutor(context=node.context)
    executor.add_node(node)
    try:
        client = node.create_client(SetParameters, "/edt_sim/set_parameters")
        deadline = t0 + timeout
        while not (node.count_publishers(CMD_TOPIC) >= 1 and node.count_subscribers(CMD_TOPIC) >= 1
                   and node.count_subscribers(LIBRATION_TOPIC) >= 1 and client.service_is_ready()):
            if time.monotonic() > deadline:
                raise RuntimeError(f"controller and simulator not connected after {timeout:g} s")
            executor.spin_once(timeout_sec=0.05)
        end = time.monotonic() + margin
        while time.monotonic() < end:
            executor.spin_once(timeout_sec=0.05)
        request = SetParameters.Request(
            parameters=[Parameter("sim.real_time_factor", value=float(rtf)).to_parameter_msg()])
        future = client.call_async(request)
        executor.spin_until_future_complete(future, timeout_sec=max(1.0, deadline - time.monotonic()))
        if not future.done():
            raise RuntimeError("the simulator did not answer the parameter request")
        result = future.result().results[0]
        if not result.successful:
            raise RuntimeError(f"the simulator refused sim.real_time_factor = {rtf}: {result.reason}")
        return time.monotonic() - t0
    finally:
        executor.shutdown()
        node.destroy_node()


def controller_summary(log_file: Path) -> dict:
    """The JSON summary line ``edt-controller`` prints on exit (empty if missing)."""
    for line in reversed(Path(log_file).read_text().splitlines()):
        if line.startswith("edt_controller: {"):
            return json.loads(line.split(": ", 1)[1])
    return {}


def achieved_rtf(log_file: Path) -> float | None:
    """Real-time factor the simulator reports at the end of its run (since its last pace change)."""
    m = re.search(r"done at t = \S+ s, real-time factor (\S+);", Path(log_file).read_text())
    return float(m.group(1)) if m else None


# ---------------------------------------------------------------- logs
def series(log: dict) -> dict:
    """Time series from a ``read_log`` result: libration, current, commands (sim time, s)."""
    def stamp(msg):
        return msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9

    lib = log.get(LIBRATION_TOPIC, [])
    names = list(lib[0][1].name) if lib else ["alpha", "beta"]
    ia, ib = names.index("alpha"), names.index("beta")
    cur = log.get(CURRENT_TOPIC, [])
    cnames = list(cur[0][1].name) if cur else ["applied", "commanded"]
    cmd = log.get(CMD_TOPIC, [])
    return {
        "t": np.array([stamp(m) for _, m in lib]),
        "alpha": np.array([m.position[ia] for _, m in lib]),
        "beta": np.array([m.position[ib] for _, m in lib]),
        "alpha_dot": np.array([m.velocity[ia] for _, m in lib]),
        "beta_dot": np.array([m.velocity[ib] for _, m in lib]),
        "t_current": np.array([stamp(m) for _, m in cur]),
        "applied": np.array([m.position[cnames.index("applied")] for _, m in cur]),
        "commanded": np.array([m.position[cnames.index("commanded")] for _, m in cur]),
        "t_cmd": np.array([t * 1e-9 for t, _ in cmd]),
        "cmd": np.array([m.data for _, m in cmd]),
    }


def metrics(s: dict, period: float) -> dict:
    """Libration amplitudes and current of one run (rad, A); ``last_orbit_*`` over the final ``period`` s."""
    t, a, b = s["t"], s["alpha"], s["beta"]
    last = t >= t[-1] - period
    return {
        "duration_s": float(t[-1] - t[0]),
        "samples": int(t.size),
        "max_abs_alpha": float(np.max(np.abs(a))),
        "max_abs_beta": float(np.max(np.abs(b))),
        "rms_alpha": float(np.sqrt(np.mean(a ** 2))),
        "rms_beta": float(np.sqrt(np.mean(b ** 2))),
        "mean_alpha": float(np.mean(a)),
        "std_alpha": float(np.std(a)),
        "std_beta": float(np.std(b)),
        "last_orbit_peak_to_peak_alpha": float(np.ptp(a[last])),
        "last_orbit_peak_to_peak_beta": float(np.ptp(b[last])),
        "mean_abs_current": float(np.mean(np.abs(s["applied"]))),
        "min_current": float(np.min(s["applied"])),
        "max_current": float(np.max(s["applied"])),
        "current_changes": int(np.count_nonzero(np.diff(s["applied"]))),
        "commands_received": int(s["cmd"].size),
    }


def command_timing(s: dict, ctl: dict, period: float) -> dict:
    """Commands per sim second and their lag (s): receipt time minus the slot (multiple of ``period``) they were due in.

    The controller computes a command from the libration sample at a multiple of
    ``period`` (its first one excepted) and the node logs it at the sim time it
    arrives, so for lags below ``period`` the lag is the log time modulo ``period``.
    """
    t_cmd = s["t_cmd"]
    out = {"sent": ctl.get("commands"), "received": int(t_cmd.size), "controller_libration_messages": ctl.get("libration"),
           "commands_per_sim_s": float((t_cmd.size - 1) / np.ptp(t_cmd)) if t_cmd.size > 1 else None,
           "first_received_t": float(t_cmd[0]) if t_cmd.size else None}
    if period > 0 and t_cmd.size > 1:
        lag = np.round(np.mod(t_cmd[1:], period), 6)
        values, counts = np.unique(lag, return_counts=True)
        out["lag_s_histogram"] = {f"{v:g}": int(c) for v, c in zip(values, counts, strict=True)}
    return out


def plot(runs: dict, png: Path, period: float) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(3, 1, figsize=(10, 8.5), sharex=True, constrained_layout=True)
    style = {"open_loop": dict(color="0.45", lw=1.2, label="open loop (constant current)"),
             "closed_loop": dict(color="C3", lw=1.2, label="closed loop (edt-controller)")}
    for name, s in runs.items():
        x = s["t"] / period
        axes[0].plot(x, np.degrees(s["alpha"]), **style[name])
        axes[1].plot(x, np.degrees(s["beta"]), **style[name])
        axes[2].plot(s["t_current"] / period, s["applied"], **style[name])
    axes[0].set_ylabel("in-plane α (deg)")
    axes[1].set_ylabel("out-of-plane β (deg)")
    axes[2].set_ylabel("applied current (A)")
    axes[2].set_xlabel(f"sim time (orbits of {period:.1f} s)")
    axes[0].legend(loc="best")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].set_title("EDT libration: current-modulation damping vs constant current")
    fig.savefig(png, dpi=120)
    plt.close(fig)


# ---------------------------------------------------------------- the demo
def parse_params(items: list[str]) -> dict:
    """``name:=value`` strings (ROS syntax) to a dict of typed values."""
    import yaml

    out = {}
    for item in items:
        name, sep, text = item.partition(":=")
        if not sep:
            raise SystemExit(f"expected name:=value, got {item!r}")
        out[name] = yaml.safe_load(text)
    return out


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--orbits", type=float, default=2.0, help="sim duration in orbits (default 2)")
    p.add_argument("--out", type=Path, default=Path("results/closed_loop"))
    p.add_argument("--elements", type=int, default=10, help="N_e (default 10)")
    p.add_argument("--current", type=float, default=1.0, help="nominal current (A, default 1)")
    p.add_argument("--rtf", type=float, default=250.0, help="closed-loop sim.real_time_factor (default 250)")
    p.add_argument("--open-rtf", type=float, default=0.0, help="open-loop sim.real_time_factor (default 0 = max)")
    p.add_argument("--domain-id", type=int, default=10 + os.getpid() % 30, help="ROS_DOMAIN_ID (default 10..39)")
    p.add_argument("--controller-param", "-C", action="append", default=[], metavar="NAME:=VALUE",
                   help="edt-controller parameter, e.g. -C k_alpha:=3000.0 (repeatable)")
    p.add_argument("--sim-param", "-S", action="append", default=[], metavar="NAME:=VALUE",
                   help="extra edt-sim parameter for both runs (repeatable)")
    p.add_argument("--force", action="store_true", help="replace existing logs in OUT")
    args = p.parse_args(argv)

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    logs = {"closed_loop": out / "closed_loop.mcap", "open_loop": out / "open_loop.mcap"}
    for path in logs.values():
        if path.exists():
            if not args.force:
                print(f"{path} exists (use --force to replace it)", file=sys.stderr)
                return 2
            path.unlink()
    cfg = SimulationConfig()
    period = orbit_period(cfg)
    duration = round(args.orbits * period, 1)
    scenario = {"discretization.num_elements": args.elements, "scenario.current": float(args.current),
                "scenario.duration": float(duration), "sim.progress_every": 0.1, **parse_params(args.sim_param)}
    ctl_params = {"nominal_current": float(args.current), **parse_params(args.controller_param)}
    env = ros_env(out / "ros_log", args.domain_id)
    os.environ.update({k: env[k] for k in ("ROS_AUTOMATIC_DISCOVERY_RANGE", "ROS_DOMAIN_ID", "ROS_LOG_DIR")})
    for var in ("ROS_STATIC_PEERS", "ROS_DISCOVERY_SERVER", "ROS_LOCALHOST_ONLY"):
        os.environ.pop(var, None)
    timeout = 600.0 + 20.0 * duration / max(args.rtf, 1.0)
    wall = {}

    import rclpy
    from rclpy.signals import SignalHandlerOptions

    print(f"closed loop: N_e = {args.elements}, {duration:g} s ({args.orbits:g} orbits), real-time factor {args.rtf:g}, "
          f"ROS_DOMAIN_ID {args.domain_id}", flush=True)
    t0 = time.monotonic()
    ctl = start("edt-controller", ctl_params, env, out / "closed_loop.controller.log")
    sim = start("edt-sim", {**scenario, "sim.real_time_factor": 1.0, "sim.log_path": str(logs["closed_loop"])},
                env, out / "closed_loop.sim.log")
    rclpy.init(signal_handler_options=SignalHandlerOptions.NO)
    try:
        wall["discovery_s"] = accelerate_when_connected(args.rtf, timeout=120.0)
        t_acc = time.monotonic()
        rc_sim = finish(sim, timeout)
        wall["closed_loop_accelerated_s"] = time.monotonic() - t_acc
    except BaseException:
        finish(sim, 30.0, interrupt=True)
        finish(ctl, 30.0, interrupt=True)
        raise
    finally:
        rclpy.try_shutdown()
    rc_ctl = finish(ctl, 60.0, interrupt=True)
    wall["closed_loop_s"] = time.monotonic() - t0
    if rc_sim != 0 or rc_ctl != 0:
        print(f"closed loop failed: edt-sim exit {rc_sim}, edt-controller exit {rc_ctl} (see {out}/*.log)",
              file=sys.stderr)
        return 1
    ctl_summary = controller_summary(out / "closed_loop.controller.log")
    rtf_closed = achieved_rtf(out / "closed_loop.sim.log")
    print(f"  done in {wall['closed_loop_s']:.1f} s wall (discovery {wall['discovery_s']:.1f} s), "
          f"achieved real-time factor {rtf_closed}", flush=True)

    print(f"open loop: constant {args.current:g} A, real-time factor {args.open_rtf or 'max'}", flush=True)
    t0 = time.monotonic()
    sim = start("edt-sim", {**scenario, "sim.real_time_factor": float(args.open_rtf),
                            "sim.log_path": str(logs["open_loop"])}, env, out / "open_loop.sim.log")
    rc_sim = finish(sim, timeout)
    wall["open_loop_s"] = time.monotonic() - t0
    if rc_sim != 0:
        print(f"open loop failed: edt-sim exit {rc_sim} (see {out}/open_loop.sim.log)", file=sys.stderr)
        return 1
    print(f"  done in {wall['open_loop_s']:.1f} s wall", flush=True)

    from .mcap_log import read_log

    runs = {name: series(read_log(path)) for name, path in logs.items()}
    plot({"open_loop": runs["open_loop"], "closed_loop": runs["closed_loop"]}, out / "libration_comparison.png", period)
    result = {
        "scenario": {"num_elements": args.elements, "nominal_current_A": args.current, "duration_s": duration,
                     "orbit_period_s": period, "orbits": args.orbits, "extra_sim_params": parse_params(args.sim_param)},
        "controller": {"params": ctl_params, "summary": ctl_summary},
        "runs": {name: metrics(s, period) for name, s in runs.items()},
        "commands": command_timing(runs["closed_loop"], ctl_summary, float(ctl_params.get("period", 10.0))),
        "pacing": {"requested_real_time_factor": args.rtf, "achieved_real_time_factor": rtf_closed,
                   "open_loop_achieved_real_time_factor": achieved_rtf(out / "open_loop.sim.log")},
        "wall_s": {k: round(v, 2) for k, v in wall.items()},
        "files": {"closed_loop": str(logs["closed_loop"]), "open_loop": str(logs["open_loop"]),
                  "figure": str(out / "libration_comparison.png")},
    }
    (out / "comparison.json").write_text(json.dumps(result, indent=2) + "\n")
    cl, ol = result["runs"]["closed_loop"], result["runs"]["open_loop"]
    print(f"{'':32s}{'open loop':>12s}{'closed loop':>13s}")
    for key in ("max_abs_alpha", "max_abs_beta", "rms_alpha", "std_alpha", "last_orbit_peak_to_peak_alpha",
                "last_orbit_peak_to_peak_beta", "mean_abs_current"):
        print(f"{key:32s}{ol[key]:12.4f}{cl[key]:13.4f}")
    c = result["commands"]
    print(f"commands: {c['received']} received of {c['sent']} sent, {c['commands_per_sim_s']:.3f} per sim s; "
          f"wrote {out / 'comparison.json'} and {out / 'libration_comparison.png'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
