"""edt-analyze: summary and figures of node logs, read offline (rosbags, no ROS), and its error paths.

The logs are made by the node itself: a subprocess run (60 s of sim time,
N_e = 4, paced so the log has several chunks) and an in-process run that
receives current commands (a valid, a non-finite and a clamped one). The
expected values are read from the logs independently (rosbags through
``edt_ros.mcap_log.read_log``, the cloud bytes decoded here).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from edt_ros.analyze.cli import main

BIN = Path(sys.executable).parent
DURATION, STEP, N_E = 60.0, 1.0, 4
STATE_TOPICS = ("/clock", "/edt_sim/body_a/pose", "/edt_sim/body_b/pose", "/edt_sim/tether/points",
                "/edt_sim/libration", "/edt_sim/orbit", "/edt_sim/current", "/edt_sim/tether/tip")
PNGS = ("libration.png", "orbit_elements.png", "tension_heatmap.png", "tether_shapes.png", "current.png")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"


# --- logs made by the node ---

@pytest.fixture(scope="module")
def node_log(tmp_path_factory, rclpy_module) -> Path:
    """A 60 s run of the node (subprocess, discovery off); at 20x real time it flushes a few chunks."""
    tmp = tmp_path_factory.mktemp("analyze_log")
    log = tmp / "run.mcap"
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", ROS_LOG_DIR=str(tmp / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    args = [str(BIN / "edt-sim"), "--ros-args", "-p", f"sim.log_path:={log}", "-p", f"scenario.duration:={DURATION}",
            "-p", f"discretization.num_elements:={N_E}", "-p", "sim.real_time_factor:=20.0",
            "-p", "sim.progress_every:=0.0"]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=180)
    assert proc.returncode == 0, proc.stderr
    return log


@pytest.fixture(scope="module")
def command_log(tmp_path_factory, rclpy_module) -> Path:
    """An in-process run of 30 s that receives 0.5 A at t = 5 s, NaN at 10 s and 5 A (clamped to 2 A) at 15 s."""
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.parameter import Parameter
    from rclpy.signals import SignalHandlerOptions
    from std_msgs.msg import Float64

    from edt_ros.node import EDTSimNode

    log = tmp_path_factory.mktemp("analyze_cmd") / "commands.mcap"
    ctx = rclpy_module.Context()
    rclpy_module.init(context=ctx, signal_handler_options=SignalHandlerOptions.NO)
    try:
        node = EDTSimNode(context=ctx, parameter_overrides=[
            Parameter("sim.log_path", value=str(log)), Parameter("scenario.duration", value=30.0),
            Parameter("discretization.num_elements", value=N_E), Parameter("sim.progress_every", value=0.0),
            Parameter("sim.real_time_factor", value=200.0), Parameter("sim.current_limit", value=2.0)])
        probe = rclpy_module.create_node("probe", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(probe)
        pub = probe.create_publisher(Float64, "/edt_sim/current_cmd", 10)
        plan = [(5.0, 0.5), (10.0, math.nan), (15.0, 5.0)]
        for _ in range(20000):
            if node.done:
                break
            if plan and node.sim.t >= plan[0][0]:
                pub.publish(Float64(data=plan.pop(0)[1]))
            ex.spin_once(timeout_sec=0.01)
        assert node.done and node.counters["received"] == 3
        node.close()
        node.destroy_node()
        probe.destroy_node()
    finally:
        rclpy_module.try_shutdown(context=ctx)
    return log


@pytest.fixture(scope="module")
def analysed(node_log, tmp_path_factory):
    """``edt-analyze`` run in-process on ``node_log``: (exit code, output dir, summary)."""
    out = tmp_path_factory.mktemp("analyze_out") / "run"
    rc = main([str(node_log), "--out", str(out), "--no-progress"])
    summary = json.loads((out / "summary.json").read_text()) if rc == 0 else None
    return rc, out, summary


def cloud_fields(msg) -> np.ndarray:
    """(n, 9) float64 fields x y z s u v w tension strain of a logged cloud, from its bytes."""
    return np.frombuffer(bytes(msg.data), dtype="<f8").reshape(msg.width, 9)


def assert_one_line_error(capsys, *needles: str) -> str:
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("edt-analyze: error: ")
    for needle in needles:
        assert needle in lines[0], (needle, lines[0])
    return lines[0]


# --- a good log ---

@pytest.mark.ros
def test_summary_matches_the_log(node_log, analysed):
    from edt_ros import __version__
    from edt_ros.mcap_log import read_log

    rc, out, summary = analysed
    assert rc == 0
    data = read_log(node_log)
    n = 1 + round(DURATION / STEP)
    for topic in STATE_TOPICS:
        assert summary["sample_counts"][topic] == len(data[topic]) == n
    assert summary["sample_counts"]["/edt_sim/current_cmd"] == 0
    assert summary["duration_s"] == DURATION
    sc = summary["scenario"]
    assert (sc["num_elements"], sc["current_A"], sc["duration_s"]) == (N_E, 1.0, DURATION)
    assert sc["discretization"] == {"method": "fem", "num_elements": N_E, "transverse_modes": 3, "longitudinal_modes": 3,
                                    "longitudinal_basis": "orthonormal", "quadrature": "gauss", "quadrature_points": 5}
    assert sc["integrator"]["method"] == "ida" and sc["integrator"]["rtol"] == 1e-8
    assert sc["software_version"] == __version__ and sc["step_s"] == STEP

    lib = np.array([m.position for _, m in data["/edt_sim/libration"]])
    assert summary["libration_amplitude_deg"]["alpha"] == pytest.approx(np.degrees(np.abs(lib[:, 0]).max()), rel=1e-12)
    assert summary["libration_amplitude_deg"]["beta"] == pytest.approx(np.degrees(np.abs(lib[:, 1]).max()), rel=1e-12)
    clouds = np.array([cloud_fields(m) for _, m in data["/edt_sim/tether/points"]])
    assert clouds.shape == (n, N_E + 1, 9)
    assert summary["tension"]["min_N"] == clouds[:, :, 7].min()
    assert summary["tension"]["max_N"] == clouds[:, :, 7].max()
    assert summary["max_transverse_deflection"]["max_m"] == pytest.approx(
        np.hypot(clouds[:, :, 4], clouds[:, :, 5]).max(), rel=1e-12)

    a = np.array([m.position[0] for _, m in data["/edt_sim/orbit"]])
    mu = 3.986004418e14  # the default config's environment.mu
    period = 2 * math.pi * math.sqrt(a[0] ** 3 / mu)
    sma = summary["semi_major_axis"]
    assert sma["period_s"] == pytest.approx(period, rel=1e-12)
    assert sma["change_per_orbit_m"] == pytest.approx((a[-1] - a[0]) * period / DURATION, rel=1e-9)
    assert sma["change_per_orbit_m"] < 0  # i = 1 A from A to B (+s̄, upward) drags: the orbit decays

    status = data["/diagnostics"][-1][1].status[0]
    values = {kv.key: kv.value for kv in status.values}
    assert summary["real_time_factor"] == float(values["real_time_factor"]) > 0
    assert summary["commands"] == {"received": 0, "rejected": 0, "clamped": 0, "timeouts": 0, "dropped": 0,
                                   "lost": 0, "logged": 0, "logged_non_finite": 0}
    assert summary["warnings"] == []


@pytest.mark.ros
def test_paper_profile_has_no_environment_topic(node_log, analysed):
    """The paper's profile (commanded current, no air): no ~/environment channel, cloud field or figure (issue 15)."""
    from mcap.reader import make_reader

    with node_log.open("rb") as f:
        topics = {c.topic for c in make_reader(f).get_summary().channels.values()}
    assert "/edt_sim/tether/points" in topics and "/edt_sim/environment" not in topics
    rc, out, summary = analysed
    assert rc == 0 and "environment" not in summary
    assert not (out / "environment.png").exists() and not (out / "current_profile.png").exists()


@pytest.mark.ros
def test_plots_are_valid_pngs(analysed):
    import matplotlib.image

    rc, out, summary = analysed
    assert rc == 0
    assert summary["plots"] == list(PNGS)
    for name in PNGS:
        path = out / name
        assert path.read_bytes()[:8] == PNG_SIGNATURE, name
        image = matplotlib.image.imread(path)
        assert image.shape[0] >= 400 and image.shape[1] >= 800, (name, image.shape)
        assert image[..., :3].std() > 0.05, name  # not blank


@pytest.mark.ros
def test_history_and_mms_hook(node_log):
    from edt_ros.analyze import read_history, tether_samples
    from edt_ros.mcap_log import read_log

    h = read_history(node_log)
    data = read_log(node_log)
    t, s, u, v, w = tether_samples(h)
    clouds = np.array([cloud_fields(m) for _, m in data["/edt_sim/tether/points"]])
    np.testing.assert_array_equal(t, [t_ns / 1e9 for t_ns, _ in data["/edt_sim/tether/points"]])
    np.testing.assert_array_equal(s, np.linspace(0.0, 20000.0, N_E + 1))
    for k, field in enumerate((u, v, w)):
        np.testing.assert_array_equal(field, clouds[:, :, 4 + k])
    # attitudes: unit quaternions, scalar first, as logged (x y z w in the message)
    q = h.body_a.quaternion
    np.testing.assert_allclose(np.linalg.norm(q, axis=1), 1.0, atol=1e-12)
    o = data["/edt_sim/body_a/pose"][-1][1].pose.orientation
    np.testing.assert_array_equal(q[-1], [o.w, o.x, o.y, o.z])
    np.testing.assert_array_equal(h.tip.w_L, [m.position[0] for _, m in data["/edt_sim/tether/tip"]])
    assert h.config is not None and h.config.discretization.num_elements == N_E


@pytest.mark.ros
def test_log_without_mcap_suffix(node_log, tmp_path):
    """rosbags picks its reader by the file suffix; the analyzer reads any name."""
    from edt_ros.analyze import read_history

    copy = tmp_path / "run.log"
    copy.write_bytes(node_log.read_bytes())
    assert len(read_history(copy).orbit) == 1 + round(DURATION / STEP)


@pytest.mark.ros
def test_orbital_frame_and_tether_shape(node_log):
    """F_O from the poses and velocities equals the core's C_ON of the elements; the tip sits at (L + w_L) e3."""
    from edt_dynamics.frames import C_ON_from_elements
    from edt_ros.analyze import read_history, tether_in_orbital_frame
    from edt_ros.analyze.read import orbital_frames

    h = read_history(node_log)
    _, C_ON = orbital_frames(h)
    reference = np.array([C_ON_from_elements(e[2], e[3], e[4], e[5]) for e in h.orbit.elements])
    np.testing.assert_allclose(C_ON, reference, atol=1e-12)
    t, along, normal, radial = tether_in_orbital_frame(h)
    assert t.size == len(h.tether) and along.shape == (t.size, N_E + 1)
    r = 20000.0 + h.tip.w_L  # u = v = 0 at the tip: P_B is on e3
    alpha, beta = h.libration.alpha, h.libration.beta
    np.testing.assert_allclose(along[:, -1], r * np.sin(alpha) * np.cos(beta), atol=1e-6)
    np.testing.assert_allclose(normal[:, -1], r * np.sin(beta), atol=1e-6)
    np.testing.assert_allclose(radial[:, -1], r * np.cos(alpha) * np.cos(beta), atol=1e-6)
    np.testing.assert_allclose(along[:, 0], 0.0, atol=1e-9)  # positions are relative to P_A


@pytest.mark.ros
def test_commands_applied_and_commanded(command_log, tmp_path, capsys):
    from edt_ros.analyze import read_history

    out = tmp_path / "out"
    assert main([str(command_log), "--out", str(out)]) == 0
    assert str(out) in capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["commands"] == {"received": 3, "rejected": 1, "clamped": 1, "timeouts": 0, "dropped": 0,
                                   "lost": 0, "logged": 3, "logged_non_finite": 1}
    cur = summary["current_A"]
    assert (cur["applied_min"], cur["applied_max"], cur["applied_final"], cur["commanded_final"]) == (0.5, 2.0, 2.0, 2.0)
    h = read_history(command_log)
    np.testing.assert_array_equal(h.commands.value[[0, 2]], [0.5, 5.0])
    assert math.isnan(h.commands.value[1])
    # each command applies from the step after it was received; the NaN changes nothing (the first sample
    # after each: a paced node may make up late ticks, so the next command can come two steps later)
    t = h.current.t
    for t_cmd, expected in ((h.commands.t[0], 0.5), (h.commands.t[1], 0.5), (h.commands.t[2], 2.0)):
        after = t > t_cmd + 1e-9
        assert h.current.applied[after][0] == expected
    assert (out / "current.png").read_bytes()[:8] == PNG_SIGNATURE


@pytest.mark.ros
def test_several_logs_and_a_bad_one(node_log, command_log, tmp_path, capsys):
    out = tmp_path / "cmp"
    rc = main([str(node_log), str(command_log), str(tmp_path / "missing.mcap"), "--out", str(out)])
    assert rc == 1  # one log failed, the others are analysed
    assert_one_line_error(capsys, "missing.mcap", "no such file")
    index = json.loads((out / "index.json").read_text())["runs"]
    assert [("out" in r, "error" in r) for r in index] == [(True, False), (True, False), (False, True)]
    for stem in ("run", "commands"):
        assert json.loads((out / stem / "summary.json").read_text())["plots"] == list(PNGS)
    assert (out / "comparison.png").read_bytes()[:8] == PNG_SIGNATURE
    assert not (out / "missing").exists()


@pytest.mark.ros
def test_analyzer_does_not_import_rclpy(node_log, tmp_path):
    code = ("import sys; from edt_ros.analyze.cli import main; "
            f"rc = main([{str(node_log)!r}, '--out', {str(tmp_path / 'o')!r}]); "
            "assert rc == 0, rc; assert 'rclpy' not in sys.modules, 'rclpy imported'; "
            "assert not any(m.startswith(('rclpy', 'rosidl', 'std_msgs')) for m in sys.modules)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr


# --- error paths: one line on stderr, exit code 1, no traceback ---

def test_missing_file(tmp_path, capsys):
    assert main([str(tmp_path / "nope.mcap"), "--out", str(tmp_path / "out")]) == 1
    assert_one_line_error(capsys, "nope.mcap", "no such file")
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("content, needle", [(b"this is not a log\n" * 20, "not an MCAP file"),
                                             (b"", "empty file"), (None, "is a directory")])
def test_not_an_mcap_file(tmp_path, capsys, content, needle):
    path = tmp_path / "bad.mcap"
    if content is None:
        path.mkdir()
    else:
        path.write_bytes(content)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 1
    assert_one_line_error(capsys, str(path), needle)


@pytest.mark.ros
def test_truncated_log(node_log, tmp_path, capsys):
    from edt_ros.analyze.read import scan_readable

    half = tmp_path / "half.mcap"
    data = node_log.read_bytes()
    half.write_bytes(data[: len(data) // 2])
    readable = scan_readable(half)
    assert not readable.complete and 0 < readable.messages
    assert main([str(half), "--out", str(tmp_path / "out")]) == 1
    line = assert_one_line_error(capsys, "truncated", f"{readable.messages} messages", "edt_ros.mcap_log.recover",
                                 "--recover")
    assert "File end magic is invalid" in line  # what rosbags said
    assert not (tmp_path / "out").exists()

    # --recover: rewrite the readable part and analyse it
    out = tmp_path / "recovered"
    assert main([str(half), "--out", str(out), "--recover"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recovered"]["messages"] == readable.messages
    assert (out / "half.recovered.mcap").is_file()
    pose = summary["sample_counts"]["/edt_sim/body_a/pose"]
    assert pose == readable.counts["/edt_sim/body_a/pose"] < 1 + DURATION / STEP
    assert summary["plots"] == list(PNGS)


@pytest.mark.ros
def test_truncated_inside_the_first_chunk(node_log, tmp_path, capsys):
    head = tmp_path / "head.mcap"
    head.write_bytes(node_log.read_bytes()[:3000])
    assert main([str(head), "--out", str(tmp_path / "out"), "--recover"]) == 1
    assert_one_line_error(capsys, "truncated", "0 messages", "nothing is recoverable")
    assert not (tmp_path / "out" / "head.recovered.mcap").exists()


@pytest.mark.ros
def test_mcap_without_edt_topics(tmp_path, capsys, rclpy_module):
    from std_msgs.msg import Float64

    from edt_ros.mcap_log import McapLog

    path = tmp_path / "foo.mcap"
    with McapLog(path) as log:
        log.add_channel("/foo", Float64)
        for k in range(3):
            log.write("/foo", Float64(data=float(k)), log_time_ns=k)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 1
    assert_one_line_error(capsys, "no EDT topics", "/foo (3 messages)", "nothing to analyse")


def test_orbit_average_removes_the_osculating_oscillation():
    """The running mean over one period of a(t) = a0 + r t + A sin(n t): a0 + r t at the window centres."""
    from edt_ros.analyze.plots import orbit_average

    mu, a0, rate, amp = 3.986004418e14, 6778137.0, -0.8, 5000.0
    period = 2 * math.pi * math.sqrt(a0**3 / mu)
    t = np.arange(0.0, 3 * period, period / 500)  # 500 samples a period
    a = a0 + rate * t + amp * np.sin(2 * math.pi * t / period)
    t_avg, a_avg = orbit_average(t, a, mu)
    w = t.size - t_avg.size + 1  # the window: one period of the mean a (13 km below a0: 499 samples)
    assert abs(w - 500) <= 1 and t_avg[0] == pytest.approx(t[:w].mean())
    # the residual of a window one sample off the true period: amp / 500 at most, against the 5 km swing
    assert np.abs(a_avg - (a0 + rate * t_avg)).max() < amp / 100
    assert orbit_average(t[:300], a[:300], mu)[0].size == 0  # shorter than a period: nothing
