"""A node log decoded by the parsers the Foxglove app uses (npm: @foxglove/rosmsg, rosmsg2-serialization, @mcap/core).

The JavaScript side is ``tests/js`` (``package.json`` with ``package-lock.json``,
``decode.mjs``); ``npm ci`` installs it once per lock file into a cache
directory (``EDT_JS_CACHE``, default ``~/.cache/edt-sim/js-<lock hash>``). Without
node/npm the test is skipped, except under ``CI=true`` where it fails: CI has
both and registry access.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
from pathlib import Path

import pytest
from conftest import ci_enabled
from test_node_log import run_node

pytestmark = pytest.mark.ros

JS = Path(__file__).parent / "js"
FILES = ("package.json", "package-lock.json", "decode.mjs")


def js_checkout() -> Path:
    """A directory with ``tests/js`` and its ``node_modules`` (``npm ci`` on the first use of a lock file)."""
    missing = [tool for tool in ("node", "npm") if shutil.which(tool) is None]
    if missing:
        reason = f"{' and '.join(missing)} not found"
        if ci_enabled():
            pytest.fail(f"{reason}; CI=true, so the Foxglove parser check must run", pytrace=False)
        pytest.skip(reason)
    lock = hashlib.sha256((JS / "package-lock.json").read_bytes()).hexdigest()[:16]
    default = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "edt-sim" / f"js-{lock}"
    home = Path(os.environ.get("EDT_JS_CACHE", default))
    if not (home / "node_modules" / ".package-lock.json").exists():
        home.mkdir(parents=True, exist_ok=True)
        for name in ("package.json", "package-lock.json"):
            shutil.copy(JS / name, home / name)
        done = subprocess.run(["npm", "ci", "--no-audit", "--no-fund", "--loglevel=error"], cwd=home,
                              capture_output=True, text=True, timeout=600)
        assert done.returncode == 0, f"npm ci failed in {home}:\n{done.stderr}"
    shutil.copy(JS / "decode.mjs", home / "decode.mjs")  # the script may change without the lock
    return home


def foxglove_decode(log: Path) -> dict:
    home = js_checkout()
    done = subprocess.run(["node", str(home / "decode.mjs"), str(log)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_foxglove_parsers_decode_every_message(tmp_path, rclpy_module):
    from edt_ros.mcap_log import read_log

    log = tmp_path / "run.mcap"
    rc, _, err = run_node(tmp_path, log, "scenario.duration:=20.0")
    assert rc == 0, err
    ours = read_log(log)  # rosbags, from the embedded schemas
    got = foxglove_decode(log)
    assert got["errors"] == []
    assert set(got["schemas"].values()) == {"ok"}, got["schemas"]
    assert len(got["schemas"]) == 8  # every type the node logs (JointState shared by four topics)
    assert {topic: v["count"] for topic, v in got["topics"].items()} == {t: len(m) for t, m in ours.items()}
    assert all(v["failed"] == 0 for v in got["topics"].values())
    for topic in ("/edt_sim/body_a/pose", "/edt_sim/markers", "/tf", "/clock"):
        assert got["topics"][topic]["count"] == 21  # t = 0, 1, ..., 20 s
        assert got["topics"][topic]["header_stamps"] == [k * 1_000_000_000 for k in range(21)], topic


def test_decoder_reports_a_schema_foxglove_rejects(tmp_path):
    """The check can fail: the old hand-written ``MSG: pkg/msg/Type`` header is what Foxglove refused."""
    from mcap.writer import Writer

    from edt_ros.mcap_log import ros2msg_definition

    text = ros2msg_definition("geometry_msgs/msg/PoseStamped").replace("MSG: std_msgs/Header", "MSG: std_msgs/msg/Header")
    path = tmp_path / "bad.mcap"
    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2")
        sid = w.register_schema("geometry_msgs/msg/PoseStamped", "ros2msg", text.encode())
        cid = w.register_channel("/p", "cdr", sid)
        w.add_message(cid, 0, b"\x00\x01\x00\x00" + bytes(64), 0)
        w.finish()
    got = foxglove_decode(path)
    assert "std_msgs/Header" in got["schemas"]["geometry_msgs/msg/PoseStamped"]
    assert got["topics"]["/p"] == {"count": 0, "failed": 1, "first_ns": 0, "last_ns": 0, "header_stamps": []}
