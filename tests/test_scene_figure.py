"""The marker scene as a viewer with fixed frame edt_cm sees it, read back from a log without ROS."""

from __future__ import annotations

import numpy as np
import pytest
from test_node_log import run_node

pytestmark = pytest.mark.ros


def test_scene_from_a_log(tmp_path, rclpy_module):
    from edt_ros.analyze.scene_figure import _in_cm, _marker_points, plot_scene, read_scene
    from edt_ros.mcap_log import read_log

    log = tmp_path / "run.mcap"
    rc, _, err = run_node(tmp_path, log, "scenario.duration:=10.0")
    assert rc == 0, err
    scene = read_scene(log)
    assert sorted(scene) == [k * 1_000_000_000 for k in range(11)]  # markers and /tf at every output sample
    poses = dict(read_log(log)["/edt_sim/body_a/pose"])
    for t_ns, entry in scene.items():
        line, box_a, box_b = entry["markers"].markers
        pts = _in_cm(_marker_points(line), entry["cm"])
        # in edt_cm the tether is near the origin (not 6,700 km away) and along the radial axis x
        assert np.abs(pts).max() < 25_000.0
        direction = (pts[-1] - pts[0]) / np.linalg.norm(pts[-1] - pts[0])
        assert abs(direction[0]) > 0.99
        p = poses[t_ns].pose.position
        assert (box_a.pose.position.x, box_a.pose.position.y, box_a.pose.position.z) == (p.x, p.y, p.z)
    out = plot_scene(log, tmp_path / "scene.png")
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 10_000
