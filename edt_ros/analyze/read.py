"""Read a node log into time-history arrays, with an independent decoder (rosbags, no ROS).

Messages are decoded by ``rosbags.highlevel.AnyReader`` with no typestore: the
types come from the ``ros2msg`` schemas embedded in the log, so this works
for anyone holding the file, without this project's message code and without
rclpy. The metadata records (software version, configuration, node settings)
and the diagnosis of damaged files use mcap's own readers. The point cloud is
decoded from its ``PointField`` descriptions (names, offsets, types, byte
order), not from a layout assumed here.

Times are the log times, which the node sets to the simulation time: ``t_ns``
(int64, ns) and ``t`` (float64, s) in every series. A topic without messages
gives a series of length 0.
"""

from __future__ import annotations

import math
import os
import struct
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from edt_dynamics.config import DEFAULT_NODE_NAME, config_from_flat, ros_parameters_block
from edt_dynamics.orbit import position_velocity_N
from edt_dynamics.parameters import ParameterError, SimulationConfig
from edt_ros.topics import topic_names as all_topic_names

__all__ = [
    "LogError",
    "Readability",
    "RunHistory",
    "orbital_frames",
    "read_history",
    "scan_readable",
    "tether_in_orbital_frame",
    "tether_samples",
    "topic_names",
]

MCAP_MAGIC = b"\x89MCAP0\r\n"
DEFAULT_NODE = "/" + DEFAULT_NODE_NAME

#: Cloud fields the analysis needs (``strain`` is optional).
CLOUD_REQUIRED = ("x", "y", "z", "s", "u", "v", "w", "tension")

#: sensor_msgs/PointField datatype -> numpy type code.
_POINT_TYPES = {1: "i1", 2: "u1", 3: "i2", 4: "u2", 5: "i4", 6: "u4", 7: "f4", 8: "f8"}


class LogError(Exception):
    """A log that cannot be analysed; ``str()`` is a one-line explanation for the user."""


def topic_names(node: str = DEFAULT_NODE) -> dict[str, str]:
    """Topic of each logged series for a node with fully qualified name ``node``.

    Keys: ``clock``, ``pose_a``, ``pose_b``, ``cloud``, ``libration``, ``orbit``,
    ``current``, ``tip``, ``diagnostics``, ``command``.
    """
    names = all_topic_names(node)  # edt_ros.topics: the one place topic names are written
    return {key: names[key] for key in _SERIES_KEYS}


#: The topics read into series (markers and /tf are for viewers: not read here).
_SERIES_KEYS = ("clock", "pose_a", "pose_b", "cloud", "libration", "orbit", "current", "tip", "diagnostics", "command")

#: The node's own topics (not the global /clock and /diagnostics): a log without any is not an EDT log.
_EDT_KEYS = ("pose_a", "pose_b", "cloud", "libration", "orbit", "current", "tip", "command")


# --------------------------------------------------------------------------- series

def _times(t_ns: list[int]) -> np.ndarray:
    return np.asarray(t_ns, dtype=np.int64)


@dataclass
class _Series:
    t_ns: np.ndarray  # (n,) int64 log time (ns) = sim time

    @property
    def t(self) -> np.ndarray:
        """Sample times (s)."""
        return self.t_ns / 1e9

    def __len__(self) -> int:
        return int(self.t_ns.size)


@dataclass
class OrbitHistory(_Series):
    """Osculating elements of G_A (``~/orbit``).

    Attributes
    ----------
    a : (n,) array
        Semi-major axis (m).
    e : (n,) array
        Eccentricity (-).
    raan, inc, argp, nu : (n,) arrays
        Right ascension of the node Ω, inclination I, argument of periapsis ω,
        true anomaly ν (rad).
    """

    a: np.ndarray
    e: np.ndarray
    raan: np.ndarray
    inc: np.ndarray
    argp: np.ndarray
    nu: np.ndarray

    @property
    def elements(self) -> np.ndarray:
        """(n, 6) array in the core's order (a, e, Ω, I, ω, ν) (m, -, rad, rad, rad, rad)."""
        return np.column_stack([self.a, self.e, self.raan, self.inc, self.argp, self.nu])


@dataclass
class LibrationHistory(_Series):
    """In-plane and out-of-plane libration (``~/libration``): alpha, beta (rad), their rates (rad/s)."""

    alpha: np.ndarray
    beta: np.ndarray
    alpha_dot: np.ndarray
    beta_dot: np.ndarray


@dataclass
class PoseHistory(_Series):
    """A body's pose in ``eci`` (``~/body_a/pose``, ``~/body_b/pose``).

    Attributes
    ----------
    position : (n, 3) array
        Mass centre in F_N (m).
    quaternion : (n, 4) array
        Attitude, scalar first ``(q0, q1, q2, q3)``, body -> F_N (the core's convention).
    """

    position: np.ndarray
    quaternion: np.ndarray


@dataclass
class TetherHistory(_Series):
    """The tether cloud (``~/tether/points``), ``m`` points per sample (NaN-padded if the count changes).

    Attributes
    ----------
    s : (n, m) array
        Unstretched arc length of each point (m).
    points : (n, m, 3) array
        Positions relative to the attachment point P_A, ``eci`` axes (m).
    u, v, w : (n, m) arrays
        Displacements in the tether frame F_E (m): u, v transverse (e1, e2), w axial (e3).
    tension : (n, m) array
        Tension magnitude (N; negative only in compression with ``tether.slack: false``).
    strain : (n, m) array
        Axial strain (-); NaN if the log has no ``strain`` field.
    """

    s: np.ndarray
    points: np.ndarray
    u: np.ndarray
    v: np.ndarray
    w: np.ndarray
    tension: np.ndarray
    strain: np.ndarray

    @property
    def num_points(self) -> int:
        """Points per sample ``m``."""
        return int(self.s.shape[1]) if self.s.ndim == 2 else 0


@dataclass
class CurrentHistory(_Series):
    """Tether current (``~/current``): ``applied`` and ``commanded`` (A)."""

    applied: np.ndarray
    commanded: np.ndarray


@dataclass
class CommandHistory(_Series):
    """Current commands as received (``~/current_cmd``), rejected and clamped ones included: ``value`` (A)."""

    value: np.ndarray


@dataclass
class TipHistory(_Series):
    """Tip displacement (``~/tether/tip``): ``w_L`` = w(L) (m) and its rate ``w_L_dot`` (m/s)."""

    w_L: np.ndarray
    w_L_dot: np.ndarray


#: Name of the node's physics-health status in /diagnostics (the other is the integrator's)
HEALTH_STATUS = "edt_sim: physics"


@dataclass
class DiagnosticSample:
    """One ``/diagnostics`` status of the node: level (0 OK, 1 WARN, 2 ERROR), message, key/value strings."""

    t_ns: int
    level: int
    message: str
    values: dict[str, str]


@dataclass
class RunHistory:
    """Everything a node log holds, as arrays.

    Attributes
    ----------
    path : str
        The log file.
    version : str
        Software version that wrote it (metadata ``edt_sim``; "" if absent).
    node : str
        Fully qualified node name the topics are under (e.g. ``/edt_sim``).
    config : SimulationConfig or None
        The model configuration (metadata ``config``), None if absent or invalid.
    flat_config : dict
        The configuration's ``section.field`` values as stored (also when ``config`` is None).
    node_settings : dict
        The node's ``sim.*`` settings as stored (strings).
    metadata : dict
        Every metadata record: name -> {key: value}.
    topic_counts : dict
        Messages per topic (every channel of the log, EDT or not).
    orbit, libration, body_a, body_b, tether, current, commands, tip
        The time histories (see the series classes).
    clock_t_ns : (n,) int64 array
        ``/clock`` log times (ns).
    diagnostics : list of DiagnosticSample
        The node's ``/diagnostics`` integrator statuses in time order.
    health : list of DiagnosticSample
        Its ``edt_sim: physics`` statuses (the physics checks, :mod:`edt_dynamics.health`) in time order.
    segment : Segment or None
        Set by :func:`edt_ros.analyze.segments.split_segments`: the part of the log
        between two resets this history holds, times from the segment's start.
    warnings : list of str
        What was missing or odd (the analysis continued without it).
    """

    path: str
    version: str
    node: str
    config: SimulationConfig | None
    flat_config: dict[str, Any]
    node_settings: dict[str, str]
    metadata: dict[str, dict[str, str]]
    topic_counts: dict[str, int]
    orbit: OrbitHistory
    libration: LibrationHistory
    body_a: PoseHistory
    body_b: PoseHistory
    tether: TetherHistory
    current: CurrentHistory
    commands: CommandHistory
    tip: TipHistory
    clock_t_ns: np.ndarray
    diagnostics: list[DiagnosticSample] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    health: list[DiagnosticSample] = field(default_factory=list)
    #: the log segment this history covers (:mod:`edt_ros.analyze.segments`); None: the whole log
    segment: Any = None

    @property
    def mu(self) -> float:
        """Gravitational parameter of the run (m^3/s^2): from the config, else the default."""
        value = self.flat_config.get("environment.mu")
        try:
            return float(value) if value is not None else SimulationConfig().environment.mu
        except (TypeError, ValueError):
            return SimulationConfig().environment.mu

    def setting(self, name: str, default: float = math.nan) -> float:
        """A numeric node setting ``sim.<name>`` (e.g. ``step``, s), ``default`` if absent."""
        try:
            return float(self.node_settings[name])
        except (KeyError, ValueError):
            return default

    @property
    def state_times_ns(self) -> np.ndarray:
        """Sample times (ns) of the state outputs: the longest of the state series."""
        series = (self.orbit, self.libration, self.body_a, self.tether, self.current, self.tip)
        return max(series, key=len).t_ns


# --------------------------------------------------------------------------- damaged files

@dataclass
class Readability:
    """What mcap's sequential reader gets out of a file (see :func:`scan_readable`).

    Attributes
    ----------
    size : int
        File size (bytes).
    good_bytes : int
        End of the last record read whole (bytes).
    complete : bool
        The data-end record was reached (the file is not truncated).
    counts : dict
        Messages per topic readable.
    last_log_time_ns : int or None
        Latest log time among them (ns).
    metadata : list of str
        Names of the readable metadata records.
    reason : str
        Why reading stopped.
    """

    size: int
    good_bytes: int
    complete: bool
    counts: dict[str, int]
    last_log_time_ns: int | None
    metadata: list[str]
    reason: str

    @property
    def messages(self) -> int:
        """Total readable messages."""
        return sum(self.counts.values())


def _stop_errors() -> tuple[type[BaseException], ...]:
    """Exceptions meaning "the rest of the file is truncated or damaged" while reading records."""
    from mcap.exceptions import McapError

    errors: list[type[BaseException]] = [McapError, struct.error, ValueError, EOFError, RuntimeError]
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - zstd chunks then fail as UnsupportedCompressionError
        pass
    return tuple(errors)


def scan_readable(path: str | os.PathLike[str]) -> Readability:
    """Read ``path`` sequentially with mcap's ``StreamReader`` and count what is readable.

    This is what :func:`edt_ros.mcap_log.recover` would keep: every message of every
    complete chunk up to the first incomplete or damaged record. Nothing is decoded.
    """
    from mcap.records import Channel, DataEnd, Message, Metadata
    from mcap.stream_reader import StreamReader

    size = os.path.getsize(path)
    counts: dict[str, int] = {}
    topics: dict[int, str] = {}
    metadata: list[str] = []
    last: int | None = None
    complete = False
    reason = "end of file between records (no data end record)"
    with open(path, "rb") as f:
        records = StreamReader(f, validate_crcs=True, record_size_limit=max(size, 1)).records
        good = 0
        try:
            for record in records:
                good = f.tell()
                if isinstance(record, Channel):
                    topics[record.id] = record.topic
                    counts.setdefault(record.topic, 0)
                elif isinstance(record, Message) and record.channel_id in topics:
                    counts[topics[record.channel_id]] += 1
                    last = record.log_time if last is None else max(last, record.log_time)
                elif isinstance(record, Metadata):
                    metadata.append(record.name)
                elif isinstance(record, DataEnd):
                    complete, reason = True, "complete file (data end record reached)"
                    break
        except _stop_errors() as exc:
            if good < size:
                reason = f"incomplete or damaged record at byte {good} ({type(exc).__name__}: {exc})"
    return Readability(size=size, good_bytes=good, complete=complete, counts=counts, last_log_time_ns=last,
                       metadata=metadata, reason=reason)


def _describe_damage(path: Path, rosbags_error: str) -> str:
    """One line: why rosbags refused ``path`` and what mcap's stream reader can still read."""
    rosbags_error = rosbags_error.rstrip(".")
    try:
        r = scan_readable(path)
    except Exception as exc:  # the diagnosis must not hide the original error
        return f"{path}: cannot be read (rosbags: {rosbags_error}; mcap stream reader: {type(exc).__name__}: {exc})"
    if r.complete:
        return (f"{path}: rosbags cannot read it ({rosbags_error}), although mcap's stream reader reads it whole "
                f"({r.messages} messages on {len(r.counts)} topics)")
    head = (f"{path}: truncated or damaged MCAP (rosbags: {rosbags_error}; no summary/footer, as after a killed run); "
            f"mcap's stream reader reads {r.good_bytes} of {r.size} bytes")
    if r.messages == 0:
        return f"{head}, 0 messages (the first chunk is incomplete): nothing is recoverable"
    with_messages = sum(1 for n in r.counts.values() if n)
    when = f" up to sim time {r.last_log_time_ns / 1e9:g} s" if r.last_log_time_ns is not None else ""
    return (f"{head}: {r.messages} messages on {with_messages} topics{when} are recoverable; rewrite them into a "
            f"complete file with edt_ros.mcap_log.recover('{path}', '{path.stem}.recovered.mcap') "
            "or rerun edt-analyze with --recover")


def check_file(path: Path) -> None:
    """Raise :class:`LogError` if ``path`` is missing, not a regular file, empty or not MCAP."""
    if not path.exists():
        raise LogError(f"{path}: no such file")
    if path.is_dir():
        raise LogError(f"{path}: is a directory, not an MCAP file")
    try:
        with open(path, "rb") as f:
            head = f.read(len(MCAP_MAGIC))
    except OSError as exc:
        raise LogError(f"{path}: cannot be opened ({exc.strerror or exc})") from None
    if not head:
        raise LogError(f"{path}: empty file, not an MCAP log; nothing is recoverable")
    if head != MCAP_MAGIC:
        raise LogError(f"{path}: not an MCAP file (it does not start with the MCAP magic bytes); "
                       "nothing is recoverable")


# --------------------------------------------------------------------------- metadata and config

def read_metadata(path: Path) -> dict[str, dict[str, str]]:
    """Metadata records of a complete MCAP file (name -> {key: value})."""
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        return {m.name: dict(m.metadata) for m in make_reader(f).iter_metadata()}


def parse_config(text: str) -> tuple[dict[str, Any], SimulationConfig | None, str]:
    """``(flat values, validated config or None, problem)`` of the ``config`` metadata's parameter-file text."""
    try:
        document = yaml.safe_load(text) or {}
        flat = ros_parameters_block(document, DEFAULT_NODE_NAME)
        if not flat and isinstance(document, dict) and document:  # another node name: take its block
            first = next(iter(document))
            flat = ros_parameters_block(document, str(first).lstrip("/"))
    except (yaml.YAMLError, ParameterError) as exc:
        return {}, None, f"the config metadata is not a parameter file ({exc})"
    try:
        return flat, config_from_flat(flat), ""
    except (ParameterError, TypeError, ValueError) as exc:
        return flat, None, f"the config metadata does not validate ({exc}); using its values as stored"


# --------------------------------------------------------------------------- decoding

def _cloud_dtype(msg: Any) -> np.dtype:
    """Structured dtype of one cloud point, from the message's PointField list."""
    order = ">" if msg.is_bigendian else "<"
    names, formats, offsets = [], [], []
    for f in msg.fields:
        code = _POINT_TYPES.get(int(f.datatype))
        if code is None:
            raise LogError(f"tether cloud field {f.name!r} has unknown PointField datatype {f.datatype}")
        names.append(f.name)
        formats.append(np.dtype(order + code) if int(f.count) <= 1 else (np.dtype(order + code), int(f.count)))
        offsets.append(int(f.offset))
    return np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": int(msg.point_step)})


def decode_cloud(msg: Any) -> np.ndarray:
    """Points of a sensor_msgs/PointCloud2 (rosbags message) as a structured array (``width * height``)."""
    dtype = _cloud_dtype(msg)
    n = int(msg.width) * int(msg.height)
    data = np.asarray(msg.data, dtype=np.uint8)
    if n * dtype.itemsize > data.size:
        raise LogError(f"tether cloud of {n} points needs {n * dtype.itemsize} bytes, has {data.size}")
    return np.frombuffer(data.tobytes(), dtype=dtype, count=n)


def _named(msg: Any) -> tuple[dict[str, float], dict[str, float]]:
    """JointState name -> position, name -> velocity (NaN where absent)."""
    names = list(msg.name)
    pos, vel = np.asarray(msg.position, float), np.asarray(msg.velocity, float)
    position = {n: float(pos[k]) if k < pos.size else math.nan for k, n in enumerate(names)}
    velocity = {n: float(vel[k]) if k < vel.size else math.nan for k, n in enumerate(names)}
    return position, velocity


class _Collector:
    """Accumulates decoded messages per series, then builds the arrays."""

    def __init__(self, topics: dict[str, str]):
        self.by_topic = {topic: key for key, topic in topics.items()}
        self.t: dict[str, list[int]] = {key: [] for key in topics}
        self.rows: dict[str, list[Any]] = {key: [] for key in topics}
        self.diagnostics: list[DiagnosticSample] = []
        self.health: list[DiagnosticSample] = []

    def add(self, key: str, t_ns: int, msg: Any) -> None:
        if key == "clock":
            self.t[key].append(t_ns)
        elif key in ("pose_a", "pose_b"):
            p, q = msg.pose.position, msg.pose.orientation
            self.t[key].append(t_ns)
            self.rows[key].append((p.x, p.y, p.z, q.w, q.x, q.y, q.z))
        elif key == "cloud":
            self.t[key].append(t_ns)
            self.rows[key].append(decode_cloud(msg))
        elif key in ("libration", "orbit", "current", "tip"):
            self.t[key].append(t_ns)
            self.rows[key].append(_named(msg))
        elif key == "command":
            self.t[key].append(t_ns)
            self.rows[key].append(float(msg.data))
        elif key == "diagnostics":
            for status in msg.status:
                if status.hardware_id == "edt_sim" or str(status.name).startswith("edt_sim"):
                    values = {kv.key: kv.value for kv in status.values}
                    level = status.level
                    level = int.from_bytes(level, "little") if isinstance(level, (bytes, bytearray)) else int(level)
                    sample = DiagnosticSample(t_ns, level, str(status.message), values)
                    (self.health if status.name == HEALTH_STATUS else self.diagnostics).append(sample)

    # -- building --

    def _joint(self, key: str, names: tuple[str, ...], rates: bool) -> list[np.ndarray]:
        rows = self.rows[key]
        out = []
        for name in names:
            out.append(np.array([pos.get(name, math.nan) for pos, _ in rows], dtype=float))
        if rates:
            for name in names:
                out.append(np.array([vel.get(name, math.nan) for _, vel in rows], dtype=float))
        return out

    def build(self) -> dict[str, Any]:
        t = {key: _times(v) for key, v in self.t.items()}
        poses = {}
        for key in ("pose_a", "pose_b"):
            arr = np.array(self.rows[key], dtype=float).reshape(-1, 7)
            poses[key] = PoseHistory(t[key], arr[:, 0:3], arr[:, 3:7])
        return {
            "orbit": OrbitHistory(t["orbit"], *self._joint("orbit", ("a", "e", "raan", "inc", "argp", "nu"), False)),
            "libration": LibrationHistory(t["libration"], *self._joint("libration", ("alpha", "beta"), True)),
            "body_a": poses["pose_a"], "body_b": poses["pose_b"],
            "tether": self._tether(t["cloud"]),
            "current": CurrentHistory(t["current"], *self._joint("current", ("applied", "commanded"), False)),
            "commands": CommandHistory(t["command"], np.array(self.rows["command"], dtype=float)),
            "tip": TipHistory(t["tip"], *self._joint("tip", ("w_L",), True)),
            "clock_t_ns": t["clock"],
        }

    def _tether(self, t_ns: np.ndarray) -> TetherHistory:
        clouds = self.rows["cloud"]
        n = len(clouds)
        m = max((c.size for c in clouds), default=0)
        if clouds:
            missing = [name for name in CLOUD_REQUIRED if name not in clouds[0].dtype.names]
            if missing:
                raise LogError(f"the tether cloud lacks the fields {missing} (has {list(clouds[0].dtype.names)})")

        def field_of(name: str) -> np.ndarray:
            out = np.full((n, m), math.nan)
            for k, c in enumerate(clouds):
                if c.dtype.names and name in c.dtype.names:
                    out[k, :c.size] = c[name]
            return out

        points = np.stack([field_of("x"), field_of("y"), field_of("z")], axis=-1) if n else np.zeros((0, 0, 3))
        return TetherHistory(t_ns, field_of("s"), points, field_of("u"), field_of("v"), field_of("w"),
                             field_of("tension"), field_of("strain"))


def read_history(path: str | os.PathLike[str], progress: bool | None = None,
                 progress_threshold: int = 20_000) -> RunHistory:
    """Read a node log into a :class:`RunHistory`.

    Parameters
    ----------
    path
        The ``.mcap`` file (a complete one; see :func:`edt_ros.mcap_log.recover` for a killed run's).
    progress
        Show a tqdm progress bar (messages, total from the file's summary): True, False, or
        None = when the log has at least ``progress_threshold`` messages and stderr is a terminal.
    progress_threshold
        Message count from which ``progress=None`` shows the bar.

    Raises
    ------
    LogError
        Missing, non-MCAP, truncated or damaged file, or no EDT topics in it; the message
        is one line and says what is recoverable.
    """
    path = Path(path)
    check_file(path)
    try:
        from rosbags.highlevel import AnyReader, AnyReaderError
    except ImportError as exc:  # pragma: no cover - installed with requirements-ros.txt
        raise LogError(f"rosbags is not installed ({exc}); install requirements-ros.txt") from None
    with tempfile.TemporaryDirectory(prefix="edt-analyze-") as tmp:
        source = path
        if path.suffix != ".mcap":  # rosbags picks the storage by the suffix: read through a .mcap link
            source = Path(tmp) / (path.name + ".mcap")
            source.symlink_to(path.resolve())
        try:
            reader = AnyReader([source])
            reader.open()
        except AnyReaderError as exc:
            raise LogError(_describe_damage(path, str(exc))) from None
        except (OSError, ValueError, struct.error) as exc:
            raise LogError(_describe_damage(path, f"{type(exc).__name__}: {exc}")) from None
        return _read_open(path, reader, progress, progress_threshold)


def _read_open(path: Path, reader: Any, progress: bool | None, progress_threshold: int) -> RunHistory:
    """The body of :func:`read_history` once rosbags has opened the file (closes ``reader``)."""
    try:
        metadata = read_metadata(path)
        node = metadata.get("edt_sim", {}).get("node", DEFAULT_NODE) or DEFAULT_NODE
        topics = topic_names(node)
        counts: dict[str, int] = {}
        for c in reader.connections:
            counts[c.topic] = counts.get(c.topic, 0) + int(c.msgcount)
        edt_topics = {topics[k] for k in _EDT_KEYS}
        if not any(counts.get(t, 0) for t in edt_topics - {topics["command"]}):
            found = ", ".join(f"{t} ({n} message{'s' * (n != 1)})" for t, n in sorted(counts.items())) or "no topics"
            what = "no messages on the EDT topics" if edt_topics & set(counts) else "no EDT topics"
            raise LogError(f"{path}: {what} ({node}/...) in this MCAP log; it has {found}; "
                           "nothing to analyse")
        wanted = [c for c in reader.connections if c.topic in set(topics.values())]
        total = sum(int(c.msgcount) for c in wanted)
        collector = _Collector(topics)
        show = progress if progress is not None else (total >= progress_threshold and _stderr_is_tty())
        from tqdm import tqdm

        with tqdm(total=total, unit="msg", desc=f"reading {path.name}", disable=not show, leave=False) as bar:
            for connection, t_ns, raw in reader.messages(connections=wanted):
                key = collector.by_topic[connection.topic]
                try:
                    msg = reader.deserialize(raw, connection.msgtype)
                except Exception as exc:  # rosbags raises several types for bad CDR
                    raise LogError(f"{path}: message on {connection.topic} at log time {t_ns} ns cannot be decoded "
                                   f"({type(exc).__name__}: {exc})") from None
                try:
                    collector.add(key, t_ns, msg)
                except LogError as exc:
                    raise LogError(f"{path}: {connection.topic} at log time {t_ns} ns: {exc}") from None
                bar.update()
    finally:
        reader.close()

    warnings: list[str] = []
    flat, config, problem = ({}, None, "the log has no config metadata record")
    if "config" in metadata and "yaml" in metadata["config"]:
        flat, config, problem = parse_config(metadata["config"]["yaml"])
    if problem:
        warnings.append(problem + f"; mu = {SimulationConfig().environment.mu:g} m^3/s^2 assumed where needed"
                        if not flat else problem)
    for key in ("orbit", "libration", "pose_a", "cloud", "current", "tip"):
        if not counts.get(topics[key], 0):
            warnings.append(f"no messages on {topics[key]}")
    try:
        series = collector.build()
    except LogError as exc:
        raise LogError(f"{path}: {exc}") from None
    return RunHistory(path=str(path), version=metadata.get("edt_sim", {}).get("version", ""), node=node,
                      config=config, flat_config=flat, node_settings=dict(metadata.get("node_settings", {})),
                      metadata=metadata, topic_counts=counts, diagnostics=collector.diagnostics,
                      health=collector.health,
                      warnings=warnings, **series)


def _stderr_is_tty() -> bool:
    import sys

    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):
        return False


# --------------------------------------------------------------------------- derived histories

def tether_samples(history: RunHistory) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Per-sample tether displacement fields: the hook for manufactured-solution scoring.

    Returns
    -------
    t : (n,) array
        Sample times (s), t = 0 included.
    s : (m,) array
        Arc length of the cloud points (m), the same in every sample.
    u, v, w : (n, m) arrays
        Displacements in F_E at those points (m).

    Raises
    ------
    LogError
        No cloud samples, or the points move between samples (e.g. ``sim.tether_points`` changed).
    """
    th = history.tether
    if len(th) == 0:
        raise LogError(f"{history.path}: no tether cloud samples")
    s = th.s[0]
    if not np.array_equal(th.s, np.broadcast_to(s, th.s.shape), equal_nan=True):
        raise LogError(f"{history.path}: the tether cloud points differ between samples")
    return th.t, s.copy(), th.u, th.v, th.w


def orbital_frames(history: RunHistory) -> tuple[np.ndarray, np.ndarray]:
    """The orbital frame F_O at each pose sample of body A.

    o3 = r_A/|r_A| (radial, from the pose of body A), o2 = (r × v)/|r × v| (orbit
    normal), o1 = o2 × o3 (along-track). The velocity comes from the logged elements
    at the same time (:func:`edt_dynamics.orbit.position_velocity_N`, μ from the
    config), else from finite differences of the positions.

    Returns
    -------
    t_ns : (n,) int64 array
        Times of the frames (ns).
    C_ON : (n, 3, 3) array
        Rows o1, o2, o3 in F_N components (takes F_N components to F_O).
    """
    pose, orbit = history.body_a, history.orbit
    r = pose.position
    n = len(pose)
    v = np.full((n, 3), math.nan)
    index = {int(t): k for k, t in enumerate(orbit.t_ns)}
    elements = orbit.elements
    mu = history.mu
    for k, t in enumerate(pose.t_ns):
        j = index.get(int(t))
        if j is not None and np.all(np.isfinite(elements[j])):
            v[k] = position_velocity_N(elements[j], mu)[1]
    missing = ~np.all(np.isfinite(v), axis=1)
    if missing.any() and n >= 2:
        v[missing] = np.gradient(r, pose.t, axis=0)[missing]
    o3 = r / np.linalg.norm(r, axis=1, keepdims=True)
    h = np.cross(r, v)
    o2 = h / np.linalg.norm(h, axis=1, keepdims=True)
    o1 = np.cross(o2, o3)
    return pose.t_ns.copy(), np.stack([o1, o2, o3], axis=1)


def tether_in_orbital_frame(history: RunHistory, return_index: bool = False) -> tuple[np.ndarray, ...]:
    """Tether points relative to P_A in the orbital frame F_O of G_A.

    Only cloud samples with a pose of body A at the same time are returned.

    Parameters
    ----------
    history
        The run.
    return_index
        Also return the indices of the samples used in ``history.tether``.

    Returns
    -------
    t : (k,) array
        Sample times (s).
    along, normal, radial : (k, m) arrays
        o1 (along-track), o2 (orbit-normal) and o3 (radial, up) offsets from P_A (m).
    index : (k,) int array
        Only with ``return_index``: the cloud samples used.
    """
    t_frames, C_ON = orbital_frames(history)
    index = {int(t): k for k, t in enumerate(t_frames)}
    th = history.tether
    rows = [(k, index[int(t)]) for k, t in enumerate(th.t_ns) if int(t) in index]
    if rows:
        ks, js = (np.array(x, dtype=int) for x in zip(*rows, strict=True))
        rel_O = np.einsum("kij,kmj->kmi", C_ON[js], th.points[ks])  # (k, m, 3)
    else:
        ks, rel_O = np.zeros(0, dtype=int), np.zeros((0, th.num_points, 3))
    out = (th.t[ks], rel_O[..., 0], rel_O[..., 1], rel_O[..., 2])
    return (*out, ks) if return_index else out
