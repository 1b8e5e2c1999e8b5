"""A reset starts a new log segment: log time never runs backwards, edt-analyze reports each segment alone."""

from __future__ import annotations

import json

import numpy as np
import pytest
from test_node import ros  # noqa: F401  (the fixture)

pytestmark = pytest.mark.ros


@pytest.fixture
def reset_log(ros, tmp_path):  # noqa: F811
    """A log with a reset after sim time 5 s, then 3 s or more: segments 0 and 1; returns (path, end 0, end 1)."""
    from std_srvs.srv import Trigger

    from edt_ros.mcap_log import read_log


    node = ros.sim(tmp_path, **{"scenario.duration": 0.0})
    probe = ros.node()
    reset = probe.create_client(Trigger, "/edt_sim/reset")
    assert ros.spin_until(lambda: node.sim.t >= 5.0)
    fut = reset.call_async(Trigger.Request())
    assert ros.spin_until(fut.done) and fut.result().success  # the node runs on while the call is handled
    assert ros.spin_until(lambda: 3.0 <= node.sim.t)
    node.done = True
    after = node.sim.t
    node.close()
    stamps = [m.header.stamp.sec for _, m in read_log(tmp_path / "run.mcap")["/edt_sim/body_a/pose"]]
    before = stamps[stamps.index(0, 1) - 1]  # the last sample before the second t = 0
    assert before >= 5
    return tmp_path / "run.mcap", float(before), after


def test_reset_writes_a_segment_record_and_time_runs_forwards(reset_log):
    from mcap.reader import make_reader

    from edt_ros.mcap_log import read_log

    path, before, after = reset_log
    with open(path, "rb") as f:
        meta = {m.name: m.metadata for m in make_reader(f).iter_metadata()}
    assert meta["segment_0"]["log_time_start_ns"] == "0" and meta["segment_0"]["reason"] == "start"
    start1 = int(meta["segment_1"]["log_time_start_ns"])
    assert meta["segment_1"]["reason"] == "reset"
    log = read_log(path)
    poses = log["/edt_sim/body_a/pose"]
    times = [t for t, _ in poses]
    assert all(b > a for a, b in zip(times, times[1:], strict=False))  # strictly increasing, across the reset
    stamps = [m.header.stamp.sec + m.header.stamp.nanosec * 1e-9 for _, m in poses]
    first_after = next(k for k, t in enumerate(times) if t >= start1)
    assert stamps[first_after] == 0.0 and stamps[first_after - 1] == pytest.approx(before)  # sim time restarts
    assert start1 == times[first_after - 1] + 1_000_000_000  # one step after the last message before the reset
    assert all(t == start1 + round(s * 1e9) for t, s in zip(times[first_after:], stamps[first_after:], strict=True))
    assert stamps[-1] == pytest.approx(after)


def test_analyzer_reports_each_segment(reset_log, tmp_path, capsys):
    from edt_ros.analyze.cli import main
    from edt_ros.analyze.read import read_history
    from edt_ros.analyze.segments import split_segments

    path, before, after = reset_log
    parts = split_segments(read_history(path))
    assert [p.segment.index for p in parts] == [0, 1]
    for part, end in zip(parts, (before, after), strict=True):
        for series in (part.libration, part.body_a, part.tether, part.orbit):
            assert series.t[0] == 0.0 and series.t[-1] == pytest.approx(end)
            assert np.all(np.diff(series.t) > 0)
    out = tmp_path / "analysis"
    assert main([str(path), "--out", str(out), "--no-progress"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert [s["segment"]["index"] for s in summary["segments"]] == [0, 1]
    assert [s["duration_s"] for s in summary["segments"]] == pytest.approx([before, after])
    for k in (0, 1):
        assert (out / f"segment_{k}" / "libration.png").stat().st_size > 1000
    text = capsys.readouterr().out
    assert "2 segments" in text and "segment 0 (start" in text and "segment 1 (reset" in text


def test_a_log_without_segment_records_is_one_segment():
    from edt_ros.analyze.segments import segments_of

    assert [s.start_ns for s in segments_of({"config": {"yaml": ""}})] == [0]
    assert [s.index for s in segments_of({"segment_1": {"index": "1", "log_time_start_ns": "9"},
                                          "segment_0": {"index": "0", "log_time_start_ns": "0"},
                                          "segment_2": {"index": "x"}})] == [0, 1]


def test_a_log_from_before_segments_gets_no_mixed_figures(reset_log, tmp_path, capsys):
    """Rewrite the reset log as the old node did (log time from 0 again, no segment records): no figures."""
    from mcap.reader import make_reader
    from mcap.writer import Writer

    from edt_ros.analyze.cli import main

    path, _, _ = reset_log
    old = tmp_path / "old.mcap"
    with open(path, "rb") as f, open(old, "wb") as out:
        reader = make_reader(f)
        summary = reader.get_summary()
        start1 = int({m.name: m.metadata for m in reader.iter_metadata()}["segment_1"]["log_time_start_ns"])
        w = Writer(out)
        w.start(profile="ros2")
        ids = {sid: w.register_schema(s.name, s.encoding, s.data) for sid, s in summary.schemas.items()}
        chans = {cid: w.register_channel(c.topic, c.message_encoding, ids[c.schema_id], dict(c.metadata))
                 for cid, c in summary.channels.items()}
        for m in reader.iter_metadata():
            if not m.name.startswith("segment_"):
                w.add_metadata(m.name, dict(m.metadata))
        for _, ch, msg in reader.iter_messages(log_time_order=False):
            t = msg.log_time - start1 if msg.log_time >= start1 else msg.log_time  # the old rewind
            w.add_message(chans[ch.id], t, msg.data, t, msg.sequence)
        w.finish()
    out_dir = tmp_path / "analysis"
    assert main([str(old), "--out", str(out_dir), "--no-progress"]) == 0
    assert not list(out_dir.glob("*.png"))
    assert "reset(s) in a log written before segment records" in capsys.readouterr().out
