"""Faults a user can cause on the reading side: damaged, truncated and non-regular logs, recovery, memory.

Every case ends in one line on stderr (``edt-analyze: error: ...``, exit code 1;
``edt-play``: exit code 2), never a traceback or a hang. The damaged files are
made from short logs written by the node (module fixtures: a subprocess run
of 2000 s of sim time at N_e = 4, as fast as possible, which gives about 20
chunks, and one of 500 s for the memory comparison).
"""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import tracemalloc
from pathlib import Path

import numpy as np
import pytest
from test_analyze import assert_one_line_error  # one check of the one-line error, for both files

from edt_ros.analyze.cli import main
from edt_ros.analyze.read import LogError, read_history, scan_readable
from edt_ros.mcap_log import read_log, recover
from edt_ros.mcap_scan import NotALogFile, iter_records, open_log

BIN = Path(sys.executable).parent


def _node_log(tmp: Path, name: str, duration: float) -> Path:
    log = tmp / name
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", ROS_LOG_DIR=str(tmp / "roslog"))
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    args = [str(BIN / "edt-sim"), "--ros-args", "-p", f"sim.log_path:={log}", "-p", f"scenario.duration:={duration}",
            "-p", "discretization.num_elements:=4", "-p", "sim.progress_every:=0.0"]
    proc = subprocess.run(args, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    return log


@pytest.fixture(scope="module")
def long_log(tmp_path_factory, rclpy_module) -> Path:
    """2000 s of sim time, 2001 samples per topic, in about 20 chunks."""
    return _node_log(tmp_path_factory.mktemp("faults_long"), "run.mcap", 2000.0)


@pytest.fixture(scope="module")
def short_log(tmp_path_factory, rclpy_module) -> Path:
    """500 s of sim time: a quarter of ``long_log``."""
    return _node_log(tmp_path_factory.mktemp("faults_short"), "short.mcap", 500.0)


def _chunks(path: Path) -> list:
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return sorted(make_reader(f).get_summary().chunk_indexes, key=lambda c: c.chunk_start_offset)


def _chunk_messages(path: Path) -> list[set[tuple[str, int]]]:
    """(topic, sequence) of the messages of each chunk, in file order (mcap's own stream reader)."""
    from mcap.records import Channel, Chunk, Message
    from mcap.stream_reader import StreamReader, breakup_chunk

    topics: dict[int, str] = {}
    out = []
    with open(path, "rb") as f:
        for record in StreamReader(f, emit_chunks=True).records:
            if isinstance(record, Chunk):
                inner = breakup_chunk(record)
                topics.update({r.id: r.topic for r in inner if isinstance(r, Channel)})
                out.append({(topics[r.channel_id], r.sequence) for r in inner if isinstance(r, Message)})
    return out


def _messages(path: Path) -> set[tuple[str, int]]:
    """(topic, sequence) of every message of a complete file (mcap's indexed reader)."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {(channel.topic, message.sequence) for _, channel, message in make_reader(f).iter_messages()}


def _damaged(src: Path, dst: Path, offsets: list[int], n: int = 64) -> Path:
    data = bytearray(src.read_bytes())
    for offset in offsets:
        for k in range(n):
            data[offset + k] ^= 0xFF
    dst.write_bytes(bytes(data))
    return dst


def _mid_chunk(path: Path, which: int):
    chunk = _chunks(path)[which]
    return chunk, chunk.chunk_start_offset + chunk.chunk_length // 2


# --- a damaged chunk ---

@pytest.mark.ros
def test_damaged_chunk_is_reported_with_what_is_recoverable(long_log, tmp_path, capsys):
    chunks = _chunks(long_log)
    assert len(chunks) >= 6, len(chunks)
    chunk, at = _mid_chunk(long_log, len(chunks) // 2)
    bad = _damaged(long_log, tmp_path / "bad.mcap", [at])
    r = scan_readable(bad)
    assert r.complete and len(r.damaged) == 1 and r.truncated is None
    d = r.damaged[0]
    assert (d.kind, d.offset, d.size) == ("chunk", chunk.chunk_start_offset, chunk.chunk_length)
    assert d.messages == len(_chunk_messages(long_log)[len(chunks) // 2]) > 0  # from its message indexes
    assert (d.start_ns, d.end_ns) == (chunk.message_start_time, chunk.message_end_time)
    assert r.messages == len(_messages(long_log)) - d.messages
    assert main([str(bad), "--out", str(tmp_path / "out")]) == 1
    assert_one_line_error(capsys, str(bad), "damaged MCAP", f"{d.messages} messages lost", f"{r.messages} messages",
              "are recoverable", "--recover", "edt_ros.mcap_log.recover")
    assert not (tmp_path / "out").exists()


@pytest.mark.ros
def test_recover_skips_damaged_chunks_and_keeps_the_rest(long_log, tmp_path, capsys):
    chunks = _chunks(long_log)
    picks = [2, len(chunks) // 2]
    bad = _damaged(long_log, tmp_path / "bad.mcap", [_mid_chunk(long_log, k)[1] for k in picks])
    counts = recover(bad, tmp_path / "fixed.mcap")
    per_chunk = _chunk_messages(long_log)
    expected = _messages(long_log) - per_chunk[picks[0]] - per_chunk[picks[1]]
    assert _messages(tmp_path / "fixed.mcap") == expected  # every message outside the damaged chunks
    assert sum(counts.values()) == len(expected)
    # edt-analyze --recover: the same implementation, the same messages
    out = tmp_path / "out"
    assert main([str(bad), "--out", str(out), "--recover"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["recovered"]["counts"] == counts
    assert "skipped 2 damaged part(s)" in summary["recovered"]["reason"]
    assert summary["sample_counts"]["/edt_sim/libration"] == counts["/edt_sim/libration"]
    assert summary["plots"] and summary["duration_s"] == pytest.approx(2000.0)
    assert "recovered" in capsys.readouterr().out


@pytest.mark.ros
def test_a_damaged_length_field_resynchronises_at_the_next_chunk(long_log, tmp_path):
    chunks = _chunks(long_log)
    k = len(chunks) // 2
    data = bytearray(long_log.read_bytes())
    data[chunks[k].chunk_start_offset + 5] ^= 0x5A  # the chunk record's length: its header is garbage now
    cut = tmp_path / "badlen.mcap"
    cut.write_bytes(bytes(data[: chunks[-1].chunk_start_offset + 100]))  # no footer either: a killed run
    r = scan_readable(cut)
    assert [d.kind for d in r.damage] == ["bytes", "tail"]
    assert r.damage[0].offset == chunks[k].chunk_start_offset
    assert r.damage[0].end == chunks[k + 1].chunk_start_offset  # found again by its structure
    recover(cut, tmp_path / "fixed.mcap")
    per_chunk = _chunk_messages(long_log)
    expected = set().union(*(c for j, c in enumerate(per_chunk[:-1]) if j != k))
    assert _messages(tmp_path / "fixed.mcap") == expected


# --- truncated, too short, not MCAP ---

@pytest.mark.ros
@pytest.mark.parametrize("cut, needle", [
    (0, "empty file"), (5, "truncated to 5 bytes"), (8, "truncated to 8 bytes: the MCAP magic and no header"),
    (12, "truncated to 12 bytes"), (40, "inside its header record"), ("first chunk", "nothing is recoverable"),
    ("mid", "are recoverable")])
def test_truncated_and_too_short_files(long_log, tmp_path, capsys, cut, needle):
    data = long_log.read_bytes()
    if cut == "first chunk":
        first = _chunks(long_log)[0]
        cut = first.chunk_start_offset + first.chunk_length // 2
    elif cut == "mid":
        cut = len(data) // 2
    path = tmp_path / "cut.mcap"
    path.write_bytes(data[:cut])
    assert main([str(path), "--out", str(tmp_path / "out"), "--recover"]) == (0 if needle == "are recoverable" else 1)
    if needle == "are recoverable":
        assert json.loads((tmp_path / "out" / "summary.json").read_text())["recovered"]["messages"] > 0
        assert main([str(path), "--out", str(tmp_path / "out2")]) == 1
    assert_one_line_error(capsys, str(path) if needle != "are recoverable" else "truncated", needle)
    if needle != "are recoverable":
        assert not (tmp_path / "out" / "cut.recovered.mcap").exists()


@pytest.mark.parametrize("content, needle", [
    (b"", "empty file"), (b"\x89MC", "truncated to 3 bytes"), (b"\x89MCAP0\r\n", "the MCAP magic and no header"),
    (b"\x89MCAP0\r\n\x02" + bytes(8), "is not a header"), (b"PK\x03\x04 a zip file", "not an MCAP file")])
def test_files_with_nothing_to_recover(tmp_path, capsys, content, needle):
    path = tmp_path / "bad.mcap"
    path.write_bytes(content)
    assert main([str(path), "--out", str(tmp_path / "out")]) == 1
    assert_one_line_error(capsys, str(path), needle)
    with pytest.raises(NotALogFile, match=needle):
        recover(path, tmp_path / "fixed.mcap")
    assert not (tmp_path / "fixed.mcap").exists()


# --- not a regular file: one line, promptly (a FIFO with no writer must not block) ---

def _special(tmp_path: Path, kind: str) -> Path:
    if kind == "fifo":
        os.mkfifo(tmp_path / "log.mcap")
        return tmp_path / "log.mcap"
    if kind == "directory":
        (tmp_path / "log.mcap").mkdir()
        return tmp_path / "log.mcap"
    if kind == "socket":
        path = tmp_path / "s.mcap"
        with socket.socket(socket.AF_UNIX) as sock:
            sock.bind(str(path))  # the socket file stays after the socket is closed
        return path
    return Path("/dev/null")


@pytest.mark.parametrize("kind, needle", [("fifo", "is a FIFO"), ("directory", "is a directory"),
                                          ("socket", "socket"), ("device", "is a character device")])
def test_non_regular_files_get_one_line(tmp_path, kind, needle):
    path = _special(tmp_path, kind)
    code = ("import sys; from edt_ros.analyze.cli import main; from edt_ros.mcap_log import recover\n"
            f"rc = main([{str(path)!r}, '--out', {str(tmp_path / 'out')!r}, '--recover'])\n"
            f"try:\n    recover({str(path)!r}, {str(tmp_path / 'fixed.mcap')!r})\n"
            "except ValueError as exc:\n    print('recover:', exc)\n"
            "sys.exit(rc)")
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 1, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("edt-analyze: error: ") and needle in lines[0], proc.stderr
    assert needle in proc.stdout and "recover:" in proc.stdout  # recover() refuses it in one line too
    with pytest.raises(NotALogFile, match=needle):
        open_log(path)


@pytest.mark.ros
def test_edt_play_refuses_bad_files_in_one_line(tmp_path, long_log):
    env = dict(os.environ, ROS_AUTOMATIC_DISCOVERY_RANGE="OFF", ROS_LOG_DIR=str(tmp_path / "roslog"))
    chunks = _chunks(long_log)
    bad = _damaged(long_log, tmp_path / "bad.mcap", [_mid_chunk(long_log, len(chunks) // 2)[1]])
    for path, needle in ((_special(tmp_path, "fifo"), "is a FIFO"), (bad, "damaged data after log time")):
        proc = subprocess.run([str(BIN / "edt-play"), str(path), "--rate", "0", "--quiet"], env=env,
                              capture_output=True, text=True, timeout=120)
        assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
        errors = [line for line in proc.stderr.splitlines() if "error:" in line]
        assert len(errors) == 1 and needle in errors[0], errors
        assert "--recover" in errors[0] or path.name != "bad.mcap", errors


# --- recovery onto an existing output ---

@pytest.mark.ros
def test_recover_onto_an_existing_output(short_log, tmp_path, capsys):
    half = tmp_path / "half.mcap"
    half.write_bytes(short_log.read_bytes()[: short_log.stat().st_size // 2])
    dst = tmp_path / "precious.mcap"
    dst.write_bytes(b"precious results")
    with pytest.raises(FileExistsError) as err:
        recover(half, dst)
    assert str(dst) in str(err.value) and "overwrite=True" in str(err.value) and "\n" not in str(err.value)
    assert dst.read_bytes() == b"precious results"
    counts = recover(half, dst, overwrite=True)  # replaced whole (written beside it, then renamed)
    assert sum(len(v) for v in read_log(dst).values()) == sum(counts.values()) > 0
    assert not list(tmp_path.glob("*.partial-*"))
    with pytest.raises(ValueError, match="is the log being recovered"):
        recover(half, half, overwrite=True)

    out = tmp_path / "out"
    assert main([str(half), "--out", str(out), "--recover"]) == 0
    assert main([str(half), "--out", str(out), "--recover"]) == 0  # a rerun replaces its own recovered file
    capsys.readouterr()
    (out / "half.recovered.mcap").write_bytes(b"someone else's file")
    assert main([str(half), "--out", str(out), "--recover"]) == 1
    assert_one_line_error(capsys, "half.recovered.mcap exists and is not a recovery of this log", "not overwritten")
    assert (out / "half.recovered.mcap").read_bytes() == b"someone else's file"


# --- streaming: memory does not grow with the log beyond the kept columns ---

def _peak(path: Path) -> tuple[int, object]:
    tracemalloc.start()
    try:
        history = read_history(path, progress=False, max_cloud_samples=200)
        peak = tracemalloc.get_traced_memory()[1]
    finally:
        tracemalloc.stop()
    return peak, history


@pytest.mark.ros
def test_reading_streams_the_log(short_log, long_log):
    read_history(short_log, progress=False, max_cloud_samples=200)  # imports and caches outside the measure
    small, h_small = _peak(short_log)
    large, h_large = _peak(long_log)
    extra = len(h_large.libration) - len(h_small.libration)
    assert extra >= 1000
    per_sample = (large - small) / extra
    # the full-rate columns (about 340 bytes a sample); decoding every message into objects took about 9 kB
    assert per_sample < 1500, (small, large, per_sample)
    assert len(h_large.tether) <= 202 and h_large.tether.every == 11
    assert len(h_large.tether_extremes) == len(h_large.libration)
    np.testing.assert_array_equal(h_large.tether.t_ns, h_large.tether_extremes.t_ns[::11].tolist()
                                  + ([h_large.tether_extremes.t_ns[-1]] if (len(h_large.libration) - 1) % 11 else []))


@pytest.mark.ros
def test_decimated_cloud_keeps_the_summary_exact(long_log):
    from edt_ros.analyze.summary import summarize

    full, thin = read_history(long_log, progress=False), read_history(long_log, progress=False, max_cloud_samples=50)
    assert thin.tether.every > 1 and full.tether.every == 1
    a, b = summarize(full), summarize(thin)
    for key in ("tension", "max_transverse_deflection", "libration_amplitude_deg", "semi_major_axis", "current_A"):
        assert a[key] == b[key], key
    # the extremes equal those of the full arrays
    th = full.tether
    assert a["tension"]["min_N"] == pytest.approx(np.nanmin(th.tension), abs=0)
    assert a["max_transverse_deflection"]["max_m"] == pytest.approx(np.nanmax(np.hypot(th.u, th.v)), abs=0)
    with pytest.raises(LogError, match="max_cloud_samples=None"):
        from edt_ros.analyze.read import tether_samples

        tether_samples(thin)


@pytest.mark.ros
def test_orbital_frame_matches_the_core(long_log):
    from edt_dynamics.orbit import position_velocity_N
    from edt_ros.analyze.read import orbital_frames

    h = read_history(long_log, progress=False, max_cloud_samples=50)
    t_ns, C_ON = orbital_frames(h)
    for k in (0, len(t_ns) // 2, len(t_ns) - 1):
        j = int(np.flatnonzero(h.orbit.t_ns == t_ns[k])[0])
        r, v = position_velocity_N(h.orbit.elements[j], h.mu)
        r = h.body_a.position[k]
        o2 = np.cross(r, v) / np.linalg.norm(np.cross(r, v))
        np.testing.assert_allclose(C_ON[k, 1], o2, atol=1e-9)
        np.testing.assert_allclose(C_ON[k, 2], r / np.linalg.norm(r), atol=1e-15)


def test_crc_mismatch_in_an_uncompressed_chunk(tmp_path):
    """Bytes flipped in a chunk that still unpacks: its CRC says so; recover() and the diagnosis skip it."""
    from edt_ros.mcap_log import McapLog

    path = tmp_path / "plain.mcap"
    with McapLog(path, compression="none") as log:
        log.add_channel("/a", "std_msgs/msg/Float64")
        for k in range(40):
            log.write_serialized("/a", b"\x00\x01\x00\x00" + np.float64(k).tobytes(), k * 10**9)
            if k % 10 == 9:
                log.flush()
    chunk, at = _mid_chunk(path, 2)
    bad = _damaged(path, tmp_path / "bad.mcap", [at], n=4)
    r = scan_readable(bad)
    assert [(d.kind, d.messages) for d in r.damage] == [("chunk", 10)]
    assert "Chunk checksum mismatch" in r.damage[0].reason
    assert r.counts == {"/a": 30}
    assert recover(bad, tmp_path / "fixed.mcap") == {"/a": 30}
    values = [m.data for _, m in read_log(tmp_path / "fixed.mcap")["/a"]]
    assert values == [float(k) for k in range(40) if not 20 <= k < 30]
    # the first chunk holds the schema and channel records: the summary's copies keep the later chunks readable
    first = _damaged(path, tmp_path / "first.mcap", [_mid_chunk(path, 0)[1]], n=4)
    assert recover(first, tmp_path / "fixed_first.mcap") == {"/a": 30}
    assert [m.data for _, m in read_log(tmp_path / "fixed_first.mcap")["/a"]] == [float(k) for k in range(10, 40)]

    from edt_ros.analyze.read import _describe_damage

    line, recoverable = _describe_damage(bad, "ReaderError: Chunk checksum mismatch.")
    assert recoverable and "\n" not in line
    for needle in ("damaged MCAP (rosbags: ReaderError: Chunk checksum mismatch)", "10 messages lost (log time 20-29 s)",
                   "30 messages on 1 topics (up to 30 samples a topic), log time 0-39 s are recoverable"):
        assert needle in line, (needle, line)


def test_walker_on_a_good_file_yields_no_damage(tmp_path):
    from edt_ros.mcap_log import McapLog

    path = tmp_path / "a.mcap"
    with McapLog(path, metadata={"run": {"k": "v"}}) as log:
        log.add_channel("/a", "std_msgs/msg/Float64")
        for k in range(5):
            log.write_serialized("/a", b"\x00\x01\x00\x00" + np.float64(k).tobytes(), k)
    f, size = open_log(path)
    with f:
        records = list(iter_records(f, size))
    names = [type(r).__name__ for r in records]
    assert "Damage" not in names and names[0] == "Header" and names[-1] == "DataEnd" and names.count("Message") == 5
