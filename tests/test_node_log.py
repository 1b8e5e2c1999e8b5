"""The node's MCAP log: complete, readable by independent tools, and safe on signals."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

BIN = Path(sys.executable).parent
TOPICS = {"/clock", "/edt_sim/body_a/pose", "/edt_sim/body_b/pose", "/edt_sim/tether/points", "/edt_sim/libration",
          "/edt_sim/orbit", "/edt_sim/current", "/edt_sim/tether/tip", "/diagnostics", "/edt_sim/current_cmd",
          "/edt_sim/markers", "/tf"}


def env(tmp_path):
    e = dict(os.environ)
    e["ROS_LOG_DIR"] = str(tmp_path / "roslog")
    e.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    return e


def run_node(tmp_path, log, *params, wait=True):
    args = [str(BIN / "edt-sim"), "--ros-args", "-p", f"sim.log_path:={log}", "-p", "discretization.num_elements:=4",
            "-p", "sim.progress_every:=0.0"]
    for p in params:
        args += ["-p", p]
    proc = subprocess.Popen(args, env=env(tmp_path), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if wait:
        out, err = proc.communicate(timeout=120)
        return proc.returncode, out, err
    return proc


def test_log_round_trips_through_rosbags_and_mcap_ros2(tmp_path, rclpy_module):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    from edt_dynamics.config import load_config
    from edt_ros.mcap_log import read_log

    log = tmp_path / "run.mcap"
    rc, out, err = run_node(tmp_path, log, "scenario.duration:=12.0")
    assert rc == 0, err
    assert str(log) in out
    data = read_log(log)  # rosbags AnyReader, types from the embedded schemas
    assert TOPICS <= set(data)
    assert all(len(data[t]) == 13 for t in TOPICS - {"/edt_sim/current_cmd", "/diagnostics"})  # t = 0, 1, ..., 12
    assert 1 <= len(data["/diagnostics"]) <= 13  # about 1 Hz of wall time, and at the end
    times = [t for t, _ in data["/edt_sim/body_a/pose"]]
    assert times == [k * 1_000_000_000 for k in range(13)]  # log time = sim time
    stamp = data["/edt_sim/body_a/pose"][5][1].header.stamp
    assert (stamp.sec, stamp.nanosec) == (5, 0)
    lib = data["/edt_sim/libration"][-1][1]
    assert list(lib.name) == ["alpha", "beta"] and len(lib.position) == 2
    # second independent reader
    by_topic = {}
    with open(log, "rb") as f:  # mcap-ros2-support's decoder, also from the embedded schemas
        for _, channel, _, msg in make_reader(f, decoder_factories=[DecoderFactory()]).iter_decoded_messages():
            by_topic.setdefault(channel.topic, []).append(msg)
    assert len(by_topic["/edt_sim/tether/points"]) == 13
    assert by_topic["/edt_sim/tether/points"][-1].width == 5
    # every schema embedded in the log follows rosbag2's definition rules (what Foxglove's parser needs)
    from test_mcap_log import check_rosbag2_rules

    with open(log, "rb") as f:
        summary = make_reader(f).get_summary()
    assert {s.name for s in summary.schemas.values()} >= {"tf2_msgs/msg/TFMessage", "visualization_msgs/msg/MarkerArray"}
    for schema in summary.schemas.values():
        assert schema.encoding == "ros2msg"
        check_rosbag2_rules(schema.name, schema.data.decode())
    # configuration in the metadata record
    with open(log, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    cfg_file = tmp_path / "cfg.yaml"
    cfg_file.write_text(meta["config"]["yaml"])
    assert load_config(cfg_file).discretization.num_elements == 4
    assert meta["edt_sim"]["version"]


def test_commands_received_are_logged(tmp_path, rclpy_module):
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from edt_ros.mcap_log import read_log
    from edt_ros.node import EDTSimNode

    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = EDTSimNode(context=ctx, parameter_overrides=[
            Parameter("sim.log_path", value=str(tmp_path / "c.mcap")), Parameter("scenario.duration", value=0.0),
            Parameter("discretization.num_elements", value=2), Parameter("sim.progress_every", value=0.0)])
        probe = rclpy_module.create_node("probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(probe)
        pub = probe.create_publisher(Float64, "/edt_sim/current_cmd", 10)
        for v in (0.3, float("nan"), 2e3):
            pub.publish(Float64(data=v))
        for _ in range(500):
            ex.spin_once(timeout_sec=0.01)
            if node.counters["received"] == 3:
                break
        node.close()
        node.destroy_node()
        probe.destroy_node()
    finally:
        rclpy_module.try_shutdown(context=ctx)
    cmds = [m.data for _, m in read_log(tmp_path / "c.mcap")["/edt_sim/current_cmd"]]
    assert cmds[0] == 0.3 and cmds[1] != cmds[1] and cmds[2] == 2e3  # logged as received, NaN included


def _wait_for_samples(log, timeout: float = 90.0) -> None:
    """Until the log has grown three times after it appeared: samples flushed (about once a second) after the header."""
    deadline = time.monotonic() + timeout
    sizes = []
    while time.monotonic() < deadline and len(set(sizes)) < 4:
        if log.exists() and log.stat().st_size > 0 and (not sizes or log.stat().st_size != sizes[-1]):
            sizes.append(log.stat().st_size)
        time.sleep(0.05)
    assert len(set(sizes)) >= 4, f"the log did not grow: sizes {sizes}"
    time.sleep(0.5)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_signal_finalises_the_log(tmp_path, rclpy_module, sig):
    from edt_ros.mcap_log import read_log

    log = tmp_path / "sig.mcap"
    proc = run_node(tmp_path, log, "scenario.duration:=0.0", "sim.real_time_factor:=50.0", wait=False)
    _wait_for_samples(log)
    proc.send_signal(sig)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 0, err
    data = read_log(log)
    assert len(data["/edt_sim/body_a/pose"]) > 5


def test_killed_run_leaves_a_recoverable_log(tmp_path, rclpy_module):
    from edt_ros.mcap_log import read_log, recover

    log = tmp_path / "killed.mcap"
    proc = run_node(tmp_path, log, "scenario.duration:=0.0", "sim.real_time_factor:=50.0", wait=False)
    _wait_for_samples(log)
    proc.kill()
    proc.communicate(timeout=60)
    counts = recover(log, tmp_path / "recovered.mcap")
    assert counts.get("/edt_sim/body_a/pose", 0) > 5
    data = read_log(tmp_path / "recovered.mcap")
    assert len(data["/edt_sim/body_a/pose"]) == counts["/edt_sim/body_a/pose"]


def test_existing_log_is_never_overwritten(tmp_path, rclpy_module):
    log = tmp_path / "exists.mcap"
    log.write_bytes(b"precious")
    rc, out, err = run_node(tmp_path, log, "scenario.duration:=2.0")
    assert rc == 2 and "overwrite" in err
    assert log.read_bytes() == b"precious"
