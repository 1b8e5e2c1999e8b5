"""The node reports a run that leaves physics: /diagnostics, a log line, the log's metadata, edt-analyze.

The diverging run is the paper's pointwise coupling at N_e = 10 (issue 10: slack and tumbling in the third
orbit); with ``health.policy: stop`` the node ends it at the first error with exit code 3, and its log stays
readable by rosbags and the analyzer.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from edt_ros.analyze.cli import main as analyze

BIN = Path(sys.executable).parent
ORBIT = 5553.6


def run_node(tmp: Path, *params: str) -> subprocess.CompletedProcess:
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", ROS_LOG_DIR=str(tmp / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    args = [str(BIN / "edt-sim"), "--ros-args", "-p", "sim.progress_every:=0.0", "-p", "sim.publish_every:=10"]
    for p in params:
        args += ["-p", p]
    return subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)


def physics_statuses(log: Path) -> list:
    from edt_ros.mcap_log import read_log

    return [(t, s) for t, msg in read_log(log)["/diagnostics"] for s in msg.status if s.name == "edt_sim: physics"]


def test_a_diverging_run_is_stopped_and_reported(tmp_path, rclpy_module):
    log = tmp_path / "diverging.mcap"
    proc = run_node(tmp_path, f"sim.log_path:={log}", f"scenario.duration:={3 * ORBIT}",
                    "model.end_coupling:=paper", "health.policy:=stop")
    assert proc.returncode == 3, proc.stderr
    assert "physics error at t =" in proc.stderr or "left physics at t =" in proc.stderr
    assert "WARNING: the run left physics (error)" in proc.stderr
    statuses = physics_statuses(log)
    levels = [int.from_bytes(s.level, "little") if isinstance(s.level, bytes) else int(s.level) for _, s in statuses]
    assert levels[0] == 0 and levels[-1] == 2  # physical at the start, the error in the last status
    from mcap.reader import make_reader

    with open(log, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["health"]["level"] == "error" and meta["health"]["stopped"] == "true"
    stopped_at = float(meta["health"]["sim_time_s"])
    assert 1.5 * ORBIT < stopped_at < 2.5 * ORBIT
    out = tmp_path / "analysis"
    assert analyze([str(log), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["health"]["level"] == "error" and summary["health"]["stopped"] is True
    assert "energy_error" in summary["health"]["first"]
    assert any("left physics" in w for w in summary["warnings"])


def test_a_healthy_run_says_so(tmp_path, rclpy_module):
    log = tmp_path / "healthy.mcap"
    proc = run_node(tmp_path, f"sim.log_path:={log}", "scenario.duration:=600.0")
    assert proc.returncode == 0, proc.stderr
    assert "left physics" not in proc.stderr
    statuses = physics_statuses(log)
    assert statuses and all(s.message == "physical" for _, s in statuses)
    values = {kv.key: kv.value for kv in statuses[-1][1].values}
    assert values["worst"] == "ok" and 2.0 < float(values["tension_min"]) < float(values["tension_max"]) < 6.0
    out = tmp_path / "analysis"
    assert analyze([str(log), "--out", str(out), "--no-progress"]) == 0
    assert json.loads((out / "summary.json").read_text())["health"]["level"] == "ok"
