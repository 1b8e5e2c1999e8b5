"""``edt-play``: replay a node log onto ROS topics, as ``ros2 bag play`` would (no rosbag2 from PyPI).

    edt-play results/run.mcap                      # recorded pace, every topic, /clock from the log time
    edt-play run.mcap --rate 0 --topics /edt_sim/libration /edt_sim/orbit
    edt-play run.mcap --rate 10 --start 600 --end 1200 --loop

Each channel is republished as its recorded CDR bytes (``Publisher.publish``
of ``bytes``: nothing is decoded) with the QoS in its ``offered_qos_profiles``
metadata (reliability, durability, depth; the log's default otherwise).
``/clock`` is published from the log time before the messages of each new
log time; the recorded ``/clock`` channel is not replayed then (``--no-clock``
replays it instead). After a reset, log time runs on (see
:mod:`edt_ros.analyze.segments`) while the header stamps restart at 0.

A channel whose message package is not importable is skipped with a note: here
``/tf`` (no ``tf2_msgs`` wheel); a full ROS install replays it.

``--start/--end`` are seconds of log time (the sim time of the first segment).
``--rate R`` plays R log seconds per wall second; 0 plays as fast as possible.
Ctrl-C (rclpy's own SIGINT handling) stops at the next message; the exit code
is 0. A bad argument or file gives one line on stderr and exit code 2.
"""

from __future__ import annotations

import argparse
import sys
import time
from dataclasses import dataclass
from pathlib import Path

import yaml

from .topics import CLOCK, Qos, message_class, qos_profile

PROG = "edt-play"
NS = 1_000_000_000


@dataclass
class _Channel:
    topic: str
    type_name: str
    qos: Qos
    publisher: object = None


def recorded_qos(metadata: dict[str, str]) -> Qos:
    """The first profile of a channel's ``offered_qos_profiles`` (rosbag2 YAML), or the default reliable QoS."""
    try:
        profiles = yaml.safe_load(metadata.get("offered_qos_profiles", "")) or []
        p = profiles[0]
        reliability = {"reliable": "reliable", "best_effort": "best_effort", 1: "reliable", 2: "best_effort"}
        durability = {"volatile": "volatile", "transient_local": "transient_local", 2: "volatile", 1: "transient_local"}
        return Qos(reliability[p["reliability"]], max(int(p.get("depth", 10)), 1), durability[p["durability"]])
    except (yaml.YAMLError, LookupError, TypeError, ValueError, AttributeError):
        return Qos()


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog=PROG, description="Replay an edt_sim MCAP log onto ROS 2 topics.")
    p.add_argument("log", type=Path, metavar="LOG.mcap")
    p.add_argument("--rate", type=float, default=1.0, help="log seconds per wall second; 0 = as fast as possible")
    p.add_argument("--topics", nargs="+", metavar="TOPIC", help="only these topics (default: all)")
    p.add_argument("--start", type=float, default=None, help="first log time to play (s)")
    p.add_argument("--end", type=float, default=None, help="last log time to play (s)")
    p.add_argument("--loop", action="store_true", help="play again from --start when the end is reached")
    p.add_argument("--no-clock", action="store_true", help="do not publish /clock from the log time")
    p.add_argument("--wait-for-subscribers", type=float, default=0.0, metavar="SECONDS",
                   help="before playing, wait up to this long until every topic has a subscriber")
    p.add_argument("--quiet", action="store_true", help="no progress line")
    return p


def _check_args(args: argparse.Namespace) -> str:
    """A one-line reason the arguments are unusable, or ""."""
    if not args.rate >= 0.0:
        return f"--rate must be >= 0 (0 = as fast as possible), got {args.rate}"
    for name in ("start", "end"):
        value = getattr(args, name)
        if value is not None and not value >= 0.0:
            return f"--{name} must be >= 0 s of log time, got {value}"
    if args.start is not None and args.end is not None and args.end < args.start:
        return f"--end ({args.end}) must not be before --start ({args.start})"
    from .mcap_scan import NotALogFile, open_log

    try:  # before rclpy starts: a missing, non-regular (FIFO, directory, device), empty or non-MCAP file
        f, _ = open_log(args.log)
    except NotALogFile as exc:
        return str(exc)
    f.close()
    return ""


def read_channels(path: Path) -> tuple[dict[int, _Channel], tuple[int, int]]:
    """Channels of a complete log (id -> channel) and its (first, last) log time in ns.

    Raises
    ------
    ValueError
        Not a complete MCAP file (one line; ``edt-analyze --recover`` repairs a killed run's log).
    """
    from mcap.reader import make_reader

    from .mcap_scan import open_log

    f, _ = open_log(path)  # one line (ValueError) for a FIFO, directory, device, empty or non-MCAP file
    try:
        with f:
            summary = make_reader(f).get_summary()
    except Exception as exc:  # noqa: BLE001 - mcap raises several types on a damaged summary
        raise ValueError(f"{path}: not a readable MCAP log ({type(exc).__name__}: {exc}); "
                         f"repair it with `edt-analyze {path} --out DIR --recover`") from None
    if summary is None or summary.statistics is None:
        raise ValueError(f"{path}: no summary (a killed run?); repair it with `edt-analyze {path} --out DIR --recover`")
    channels = {cid: _Channel(ch.topic, summary.schemas[ch.schema_id].name, recorded_qos(ch.metadata))
                for cid, ch in summary.channels.items() if ch.schema_id in summary.schemas}
    stats = summary.statistics
    return channels, (stats.message_start_time, stats.message_end_time)


def _checked(path: Path, messages):
    """``messages`` with a read error (a damaged chunk) turned into a one-line ValueError."""
    last = None
    while True:
        try:
            item = next(messages)
        except StopIteration:
            return
        except Exception as exc:  # noqa: BLE001 - CRC mismatch, bad compressed data, bad records
            after = f" after log time {last / NS:g} s" if last is not None else ""
            raise ValueError(f"{path}: damaged data{after} ({type(exc).__name__}: {exc}); the messages before "
                             f"were published; repair the log with `edt-analyze {path} --out DIR --recover`") from None
        last = item[2].log_time
        yield item


class Player:
    """Publishes the messages of one log; :meth:`play` runs one pass."""

    def __init__(self, node, path: Path, args: argparse.Namespace):
        self.node, self.path, self.args = node, path, args
        self.channels, (self.first_ns, self.last_ns) = read_channels(path)
        self.clock = None if args.no_clock else node.create_publisher(
            message_class("rosgraph_msgs/msg/Clock"), "/clock", qos_profile(CLOCK))
        wanted = set(args.topics or [ch.topic for ch in self.channels.values()])
        unknown = wanted - {ch.topic for ch in self.channels.values()}
        if unknown:
            raise ValueError(f"{path}: no topic {', '.join(sorted(unknown))} in this log; it has "
                             + ", ".join(sorted({ch.topic for ch in self.channels.values()})))
        for ch in self.channels.values():
            if ch.topic not in wanted or (ch.topic == "/clock" and self.clock is not None):
                continue
            msg_type = message_class(ch.type_name)
            if msg_type is None:
                print(f"{PROG}: note: {ch.topic} ({ch.type_name}) not replayed: its message package is not "
                      "installed", file=sys.stderr)
                continue
            ch.publisher = node.create_publisher(msg_type, ch.topic, qos_profile(ch.qos))
        self.played = 0

    def wait_for_subscribers(self, timeout: float) -> None:
        """Wait (wall time) until every publisher has a subscriber, at most ``timeout`` s."""
        import rclpy

        pubs = [ch.publisher for ch in self.channels.values() if ch.publisher is not None]
        deadline = time.monotonic() + timeout
        while rclpy.ok(context=self.node.context) and time.monotonic() < deadline:
            if all(p.get_subscription_count() > 0 for p in pubs):
                return
            time.sleep(0.05)

    def play(self) -> bool:
        """One pass over the selected time range; False if ROS shut down (SIGINT) before its end."""
        import rclpy
        from mcap.reader import make_reader
        from rosgraph_msgs.msg import Clock

        start = self.first_ns if self.args.start is None else round(self.args.start * NS)
        end = self.last_ns if self.args.end is None else round(self.args.end * NS)
        ids = [cid for cid, ch in self.channels.items() if ch.publisher is not None]
        rate = self.args.rate
        wall0, t0, last_t, next_progress = time.monotonic(), None, None, 0.0
        with open(self.path, "rb") as f:
            reader = make_reader(f, validate_crcs=True)
            for _, channel, message in _checked(self.path, reader.iter_messages(
                    start_time=start, end_time=end + 1, log_time_order=True)):
                if not rclpy.ok(context=self.node.context):
                    return False
                if channel.id not in ids and not (self.clock is not None and message.log_time != last_t):
                    continue
                t0 = message.log_time if t0 is None else t0
                if rate > 0 and not self._sleep_until(wall0 + (message.log_time - t0) / NS / rate):
                    return False
                if self.clock is not None and message.log_time != last_t:
                    sec, nsec = divmod(message.log_time, NS)
                    msg = Clock()
                    msg.clock.sec, msg.clock.nanosec = sec, nsec
                    self.clock.publish(msg)
                last_t = message.log_time
                if channel.id in ids:
                    self.channels[channel.id].publisher.publish(message.data)
                    self.played += 1
                if not self.args.quiet and time.monotonic() >= next_progress:
                    self._progress(message.log_time, start, end)
                    next_progress = time.monotonic() + 0.25
        if not self.args.quiet and last_t is not None:
            self._progress(last_t, start, end)
        return True

    def drain(self, timeout_s: float = 5.0) -> bool:
        """Wait until every reliable subscriber has acknowledged what was published (at most ``timeout_s``).

        Without it the last messages of a pass can still be in flight when the process ends and its
        writers go away with them. True if everything was acknowledged in time.
        """
        from rclpy.duration import Duration

        deadline = time.monotonic() + timeout_s
        publishers = [ch.publisher for ch in self.channels.values() if ch.publisher is not None]
        publishers += [self.clock] if self.clock is not None else []
        ok = True
        for pub in publishers:
            left = max(0.0, deadline - time.monotonic())
            ok = pub.wait_for_all_acked(Duration(nanoseconds=int(left * NS))) and ok
        return ok

    def _sleep_until(self, wall: float) -> bool:
        """Sleep until ``wall`` (monotonic s) in short slices; False if ROS shut down meanwhile."""
        import rclpy

        while (left := wall - time.monotonic()) > 0:
            if not rclpy.ok(context=self.node.context):
                return False
            time.sleep(min(left, 0.05))
        return True

    def _progress(self, t_ns: int, start: int, end: int) -> None:
        span = max(end - start, 1)
        print(f"\r{PROG}: log time {t_ns / NS:.1f} s of {start / NS:.1f}..{end / NS:.1f} s "
              f"({100 * (t_ns - start) / span:.0f} %), {self.played} messages", end="", file=sys.stderr, flush=True)


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``edt-play``; returns the exit code (0 done or stopped by Ctrl-C, 2 bad argument or file)."""
    import rclpy
    from rclpy.utilities import remove_ros_args

    argv = sys.argv if argv is None else argv
    args = _parser().parse_args(remove_ros_args(argv)[1:])
    problem = _check_args(args)
    if problem:
        print(f"{PROG}: error: {problem}", file=sys.stderr)
        return 2
    rclpy.init(args=argv)
    node = rclpy.create_node("edt_play")
    try:
        player = Player(node, args.log, args)
        if args.wait_for_subscribers > 0:
            player.wait_for_subscribers(args.wait_for_subscribers)
        while player.play() and args.loop:
            pass
        stopped = not rclpy.ok()
        if not stopped and not player.drain():
            print(f"\n{PROG}: warning: not every subscriber acknowledged the last messages within 5 s", file=sys.stderr)
        print(f"\n{PROG}: {'stopped' if stopped else 'done'}: {player.played} messages published", file=sys.stderr)
        return 0
    except ValueError as exc:
        print(f"{PROG}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"\n{PROG}: stopped", file=sys.stderr)
        return 0
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
