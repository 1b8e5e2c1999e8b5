"""MMS runs of the node scored from their logs alone agree with the in-process study."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.ros

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def mms_log(tmp_path: Path, num_elements: int, *extra: str) -> Path:
    log = tmp_path / f"mms_{num_elements}{len(extra)}.mcap"
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    proc = subprocess.run(
        [str(BIN / "edt-sim"), "--ros-args", "--params-file", str(ROOT / "config" / "mms_fem.yaml"),
         "-p", f"discretization.num_elements:={num_elements}", "-p", f"sim.log_path:={log}", *extra],
        env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return log


def test_log_scores_match_the_in_process_study(tmp_path, rclpy_module):
    from edt_dynamics.mms.study import fem_study
    from edt_ros.mms_score import convergence_from_logs, score_log

    logs = [mms_log(tmp_path, n) for n in (2, 4)]
    first = score_log(logs[0])
    assert first["samples"] == 64 and first["points"] == 201  # the study's grid
    from_logs = convergence_from_logs(logs)
    in_process = fem_study([2, 4])
    assert from_logs["elements"] == in_process["elements"] == [2, 4]
    for c in "uvw":
        for a, b in zip(from_logs[c]["error"], in_process[c]["error"], strict=True):
            assert a == pytest.approx(b, rel=0.01)
        assert from_logs[c]["order"][1] == pytest.approx(in_process[c]["order"][1], abs=0.01)


def test_a_physical_log_is_not_scored(tmp_path, rclpy_module):
    from edt_ros.mms_score import score_log

    log = tmp_path / "phys.mcap"
    env = dict(os.environ, ROS_LOG_DIR=str(tmp_path / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    subprocess.run([str(BIN / "edt-sim"), "--ros-args", "-p", "scenario.duration:=3.0",
                    "-p", "discretization.num_elements:=2", "-p", f"sim.log_path:={log}"],
                   env=env, capture_output=True, timeout=300, check=True)
    with pytest.raises(ValueError, match="not a manufactured-solution run"):
        score_log(log)


def test_edt_analyze_writes_the_convergence_table_from_logs(tmp_path, rclpy_module, capsys):
    import json

    from edt_dynamics.mms.study import fem_study
    from edt_ros.analyze.cli import main

    logs = [mms_log(tmp_path, n) for n in (2, 4)]
    assert main([str(p) for p in logs] + ["--out", str(tmp_path / "out"), "--no-progress"]) == 0
    study = json.loads((tmp_path / "out" / "fem_convergence.json").read_text())
    ref = fem_study([2, 4])
    for c in "uvw":
        assert study[c]["error"] == pytest.approx(ref[c]["error"], rel=0.01)
    assert (tmp_path / "out" / "fem_error.png").exists() and (tmp_path / "out" / "fem_order.png").exists()
    assert "order" in capsys.readouterr().out
    per_log = json.loads((tmp_path / "out" / logs[1].stem / "summary.json").read_text())
    assert per_log["mms"]["error"]["u"] == pytest.approx(ref["u"]["error"][1], rel=0.01)


def test_amm_mms_log_reproduces_the_manufactured_solution(tmp_path, rclpy_module):
    """sim.mms: amm with the AMM: the discrete solution is the manufactured one (Sec. III.B), seen from the log."""
    from edt_ros.mms_score import score_log

    log = mms_log(tmp_path, 2, "-p", "discretization.method:=amm", "-p", "sim.mms:=amm")
    score = score_log(log)
    assert score["solution"] == "amm" and score["samples"] == 64
    assert max(score["error"].values()) < 1e-6  # m; the FEM at N_e = 2 is off by metres on the FEM solution
