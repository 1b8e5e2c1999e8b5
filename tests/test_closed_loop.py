"""Closed loop across processes: edt-sim and edt-controller talk over loopback and the state changes.

Discovery is limited to this machine (``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``)
and the domain id is the session's own (tests/conftest.py). The simulator starts
at wall-clock pace and is accelerated once both processes are connected
(``edt_ros.demo.accelerate_when_connected``), so the loop is closed from the
first sim seconds whatever discovery takes. Waits are bounded; wall time is
never asserted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

pytestmark = pytest.mark.ros

DURATION = 500.0
NOMINAL = 1.0
PERIOD = 5.0  # sim s between commands
SCENARIO = {"discretization.num_elements": 4, "scenario.current": NOMINAL, "scenario.duration": DURATION,
            "sim.progress_every": 0.0}


def test_damping_law_signs_and_limits(rclpy_module):
    from edt_ros.controller import DampingLaw

    law = DampingLaw(nominal=1.0, k_alpha=1000.0, current_min=0.0, current_max=2.0, filter_tau=0.0)
    # alpha'' decreases with the current (alpha_sign = -1): a positive alpha rate asks for more current
    assert law.update(0.0, 1e-4, 0.0) == pytest.approx(1.1)
    assert law.update(1.0, -1e-4, 0.0) == pytest.approx(0.9)
    assert law.update(2.0, 1.0, 0.0) == 2.0 and law.update(3.0, -1.0, 0.0) == 0.0  # clipped
    law = DampingLaw(k_alpha=0.0, k_beta=1000.0, filter_tau=0.0)
    assert law.update(0.0, 0.0, 1e-4) == 1.0  # no orbit sample: no beta term
    assert law.update(1.0, 0.0, 1e-4, arg_latitude=0.0) == pytest.approx(0.9)
    assert law.update(2.0, 0.0, 1e-4, arg_latitude=math.pi) == pytest.approx(1.1)
    law = DampingLaw(k_alpha=1000.0, filter_tau=100.0, filter_stages=1)
    law.update(0.0, 0.0, 0.0)
    assert law.update(100.0, 1e-4, 0.0) == pytest.approx(1.0 + 0.1 * (1 - math.exp(-1.0)))
    assert law.update(50.0, 1e-4, 0.0) == pytest.approx(1.1)  # time went back: the filter restarts


def test_controller_commands_reach_the_simulator_and_change_its_state(tmp_path, monkeypatch, rclpy_module):
    from rclpy.signals import SignalHandlerOptions

    from edt_dynamics import state as S
    from edt_dynamics.config import load_config
    from edt_dynamics.simulation import Simulation
    from edt_ros.demo import accelerate_when_connected, controller_summary, finish, ros_env, series, start
    from edt_ros.mcap_log import read_log

    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")  # this process's pacer too
    env = ros_env(tmp_path / "roslog")  # the session's ROS_DOMAIN_ID
    log_path = tmp_path / "closed_loop.mcap"
    ctl = start("edt-controller", {"k_alpha": 20000.0, "period": PERIOD}, env, tmp_path / "controller.log")
    sim = start("edt-sim", {**SCENARIO, "sim.real_time_factor": 1.0, "sim.log_path": str(log_path)}, env,
                tmp_path / "sim.log")
    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        accelerate_when_connected(50.0, timeout=90.0, context=ctx)  # 10 s of wall: a slow machine keeps up
    except BaseException:
        finish(sim, 30.0, interrupt=True)
        finish(ctl, 30.0, interrupt=True)
        raise
    finally:
        rclpy_module.try_shutdown(context=ctx)
    rc_sim = finish(sim, 180.0)
    rc_ctl = finish(ctl, 60.0, interrupt=True)
    assert rc_sim == 0, (tmp_path / "sim.log").read_text()
    assert rc_ctl == 0, (tmp_path / "controller.log").read_text()
    summary = controller_summary(tmp_path / "controller.log")
    assert summary["ignored"] == 0 and summary["libration"] >= 0.5 * DURATION  # one per tick; a few lost under load

    s = series(read_log(log_path))
    assert s["t"][-1] == pytest.approx(DURATION)
    # the node logged the controller's commands (one per PERIOD is sent), with values of its own
    assert s["cmd"].size >= 0.5 * DURATION / PERIOD
    assert s["cmd"].size <= summary["commands"]
    assert np.ptp(s["cmd"]) > 0.05
    # ... and applied them: the applied current varies, departs from the nominal, and is always a received value
    applied = s["applied"]
    assert np.ptp(applied) > 0.05 and np.max(np.abs(applied - NOMINAL)) > 0.05
    assert np.all(np.isin(applied, np.append(s["cmd"], NOMINAL)))

    # open loop (constant nominal current) through the core, sampled at the logged times
    cfg = load_config("config/default.yaml").replace(
        discretization={"num_elements": 4}, scenario={"current": NOMINAL, "duration": DURATION})
    core = Simulation(cfg)
    core.set_current(NOMINAL)
    traj = core.run(DURATION, 1.0, times=s["t"])
    alpha_ol = traj.y[:, S.LIBRATION][:, 0]
    assert np.all(np.isfinite(s["alpha"]))
    diff = np.abs(s["alpha"] - alpha_ol)
    same = s["t"] <= s["t_current"][np.argmax(applied != NOMINAL)] - 1.0  # before the first change of current
    if same.any():  # the same scenario while the current is the same
        assert np.max(diff[same]) < 1e-6
    assert np.max(diff) > 1e-4, f"closed loop departs from open loop by only {np.max(diff):.2e} rad"
