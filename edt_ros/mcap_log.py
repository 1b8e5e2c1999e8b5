"""MCAP logs of the simulation node, in the rosbag2 MCAP layout, readable by independent tools.

A log is one ``.mcap`` file with profile ``ros2``: each topic is a channel with
message encoding ``cdr`` whose schema is the complete ``ros2msg`` definition of
its type (named ``pkg/msg/Type``), as rosbag2's MCAP storage plugin writes it.
``ros2 bag``, ``rosbags`` (``AnyReader`` with no typestore), ``mcap-ros2-support``
and ``rclpy.serialization.deserialize_message`` decode it without this module.
One spelling differs from rosbag2's C++ writer: the dependency lines read
``MSG: pkg/msg/Type`` (rosbag2's ``docs/message_definition_encoding.md`` and the
MCAP spec) where rosbag2 writes the field's own spelling ``MSG: pkg/Type``;
rosbags and mcap-ros2-support accept both.

Durability model
    Messages collect in an in-memory chunk (``chunk_size`` bytes, zstd-compressed).
    A chunk reaches the OS in the same call that completes it: the writer's stream
    is a write-through file, so nothing sits in a user-space buffer between
    chunks. :meth:`McapLog.flush` completes the open chunk early (the node calls it
    about once a second), which bounds what a SIGKILL can lose to the messages
    written since the last ``flush()``. ``flush(fsync=True)`` also survives a power
    loss. A killed run leaves a file without summary and footer; :func:`recover`
    rewrites it into a complete file.

Only :class:`McapLog` (``add_channel``/``write``) needs the ROS 2 wheels
(``rclpy`` to serialise, their share directory for the ``.msg`` files);
``recover`` needs only ``mcap`` and ``read_log`` only ``rosbags``. ``mcap`` is
imported with this module, the others where they are used. Signals are not
handled here: the node closes the log on SIGINT/SIGTERM (``with`` or ``close()``).
"""

from __future__ import annotations

import json
import logging
import operator
import os
import re
import struct
import sys
import threading
from collections.abc import Callable, Iterable, Mapping
from pathlib import Path
from typing import Any

from mcap.exceptions import EndOfFile, McapError, UnsupportedCompressionError
from mcap.records import Attachment, Channel, DataEnd, Header, Message, Metadata, Schema
from mcap.stream_reader import StreamReader
from mcap.writer import LIBRARY_IDENTIFIER

from edt_ros import __version__
from edt_ros.mcap_writer import ChunkedWriter

__all__ = [
    "DEFINITION_SEPARATOR",
    "McapLog",
    "msg_dependencies",
    "qos_profiles_yaml",
    "read_log",
    "recover",
    "ros2msg_definition",
]

_log = logging.getLogger(__name__)

#: The line that precedes each dependency in a ``ros2msg`` schema (rosbag2 and the MCAP spec).
DEFINITION_SEPARATOR = "=" * 80

LIBRARY = f"edt_ros.mcap_log/{__version__} ({LIBRARY_IDENTIFIER})"

#: Compression names accepted by :class:`McapLog`, in order of preference for the fallback.
_FALLBACK = ("zstd", "lz4", "none")

#: Built-in field types of the .msg language (rosidl); everything else names a message.
PRIMITIVE_TYPES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16",
    "int32", "uint32", "int64", "uint64", "string", "wstring",
})

_NAME = r"[A-Za-z][A-Za-z0-9_]*"
# A field's type token: base type (Type, pkg/Type or pkg/msg/Type), an optional string bound
# (string<=N) and an optional array suffix ([], [N], [<=N]). Constants and defaults follow it.
_TYPE_TOKEN = re.compile(rf"(?P<base>{_NAME}(?:/{_NAME}){{0,2}})(?:<=\d+)?(?:\[(?:<=)?\d*\])?")


# --- message definitions (the ros2msg schema text) ---

def msg_dependencies(text: str, package: str) -> set[str]:
    """Message types a ``.msg`` definition refers to, as ``pkg/msg/Type``.

    Parameters
    ----------
    text
        Contents of one ``.msg`` file (comments, constants, defaults, bounded and
        array types allowed).
    package
        Package of the definition: a bare ``Type`` resolves to ``package/msg/Type``.

    Raises
    ------
    ValueError
        A field line whose type cannot be parsed (names the line).
    """
    deps: set[str] = set()
    for lineno, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue
        token = stripped.split(maxsplit=1)[0]
        match = _TYPE_TOKEN.fullmatch(token)
        if match is None:
            raise ValueError(f"line {lineno} of a {package} definition: cannot parse field type {token!r}")
        base = match["base"]
        if base in PRIMITIVE_TYPES:
            continue
        parts = base.split("/")
        if len(parts) == 1:
            deps.add(f"{package}/msg/{base}")
        elif len(parts) == 2:
            deps.add(f"{parts[0]}/msg/{parts[1]}")
        else:
            deps.add(base)
    return deps


def _split_type_name(type_name: str) -> tuple[str, str, str]:
    parts = type_name.split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(re.fullmatch(_NAME, p) for p in parts):
        raise ValueError(f"type name {type_name!r} is not of the form pkg/msg/Type")
    return parts[0], parts[1], parts[2]


def _package_share(package: str) -> Path:
    """Share directory of ``package``: the ament index on ``AMENT_PREFIX_PATH``, else the interpreter's prefix."""
    if os.environ.get("AMENT_PREFIX_PATH"):
        from ament_index_python.packages import PackageNotFoundError, get_package_share_directory

        try:
            return Path(get_package_share_directory(package))
        except PackageNotFoundError:
            pass
    # The ros-jazzy PyPI wheels install share/ and the ament index under the venv prefix
    # without setting AMENT_PREFIX_PATH: look there, as if it were on the path.
    prefix = Path(sys.prefix)
    if (prefix / "share" / "ament_index" / "resource_index" / "packages" / package).is_file():
        return prefix / "share" / package
    raise LookupError(f"package {package!r} is not in the ament index (AMENT_PREFIX_PATH or {prefix})")


def _share_file(type_name: str, suffix: str) -> Path:
    package, interface, name = _split_type_name(type_name)
    return _package_share(package) / interface / f"{name}{suffix}"


def _read_msg_file(type_name: str) -> str:
    path = _share_file(type_name, ".msg")
    try:
        return path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise FileNotFoundError(f"no .msg definition for {type_name} (looked for {path})") from None


def ros2msg_definition(type_name: str, read_msg: Callable[[str], str] = _read_msg_file) -> str:
    """Complete ``ros2msg`` definition of a message type, as rosbag2 stores it in an MCAP schema.

    The type's own ``.msg`` text comes first, verbatim; then each message type it
    uses, recursively and once each (depth first, dependencies of one definition in
    sorted order, as rosbag2's ``LocalMessageDefinitionSource`` does), each preceded
    by ``"\\n"``, a line of 80 ``=`` and a line ``MSG: pkg/msg/Type``.

    Parameters
    ----------
    type_name
        ``pkg/msg/Type`` (or ``pkg/Type``).
    read_msg
        Returns the ``.msg`` text of a ``pkg/msg/Type``; default: the file under the
        package's share directory (ament index).
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth > 50:  # rosbag2 stops at the same depth: a cycle, not a real definition
            raise ValueError(f"definition of {type_name} nests deeper than 50 levels")
        text = read_msg(name)
        for dep in sorted(msg_dependencies(text, _split_type_name(name)[0])):
            if dep not in seen:
                seen.add(dep)
                text += f"\n{DEFINITION_SEPARATOR}\nMSG: {dep}\n" + append(dep, depth + 1)
        return text

    package, interface, name = _split_type_name(type_name)
    return append(f"{package}/{interface}/{name}", 0)


def _type_name(msg_type: type) -> str:
    """``pkg/msg/Type`` of a rosidl-generated Python message class."""
    module = getattr(msg_type, "__module__", "")
    parts = module.split(".")
    if not (isinstance(msg_type, type) and hasattr(msg_type, "get_fields_and_field_types")
            and len(parts) >= 2 and parts[1] == "msg"):
        raise TypeError(f"msg_type must be a rosidl message class (e.g. std_msgs.msg.Float64), got {msg_type!r}")
    return f"{parts[0]}/msg/{msg_type.__name__}"


def _type_hash(type_name: str) -> str:
    """RIHS type hash from the type-description ``.json`` next to the ``.msg``; ``""`` if unknown."""
    try:
        doc = json.loads(_share_file(type_name, ".json").read_text(encoding="utf-8"))
    except (OSError, LookupError, ValueError):
        return ""
    for entry in doc.get("type_hashes", []):
        if entry.get("type_name") == type_name:
            return str(entry.get("hash_string", ""))
    return ""


def qos_profiles_yaml(profiles: Iterable[Any]) -> str:
    """``offered_qos_profiles`` channel metadata for rclpy ``QoSProfile`` objects (rosbag2 Jazzy form).

    Policies are lower-case names (``keep_last``, ``reliable``, ``transient_local``),
    durations ``{sec, nsec}``: the form Jazzy's rosbag2 writes (bag metadata version 9).
    Humble's rosbag2 expects integer policies instead; ``rosbags`` reads both. Not
    checked here against ``ros2 bag play`` (no rosbag2 in the PyPI wheels).
    """
    def duration(d: Any) -> str:
        ns = int(d.nanoseconds)
        return f"\n    sec: {ns // 1_000_000_000}\n    nsec: {ns % 1_000_000_000}"

    items = []
    for p in profiles:
        items.append(
            f"- history: {p.history.name.lower()}\n"
            f"  depth: {int(p.depth)}\n"
            f"  reliability: {p.reliability.name.lower()}\n"
            f"  durability: {p.durability.name.lower()}\n"
            f"  deadline:{duration(p.deadline)}\n"
            f"  lifespan:{duration(p.lifespan)}\n"
            f"  liveliness: {p.liveliness.name.lower()}\n"
            f"  liveliness_lease_duration:{duration(p.liveliness_lease_duration)}\n"
            f"  avoid_ros_namespace_conventions: {'true' if p.avoid_ros_namespace_conventions else 'false'}\n"
        )
    return "".join(items) if items else "[]\n"


# --- writing ---

class _WriteThroughFile:
    """The stream handed to the MCAP writer: every ``write`` reaches the OS before it returns.

    The writer keeps the open chunk in memory and calls ``write`` only to emit whole
    records (header, metadata, a finished chunk and its message indexes, the summary),
    so write-through costs a few system calls per chunk and makes every finished chunk
    survive the death of the process.
    """

    def __init__(self, raw: Any) -> None:
        self._raw = raw
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data).cast("B")
        size = len(view)
        while view:
            n = self._raw.write(view)  # a raw file may write less than asked
            view = view[n:]
        self._pos += size
        return size

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing to do: no user-space buffer."""

    def fsync(self) -> None:
        os.fsync(self._raw.fileno())

    def close(self) -> None:
        self._raw.close()


def _create_exclusive(path: str) -> Any:
    """Create ``path`` for writing, failing with ``FileExistsError`` (naming it) if it exists."""
    return open(path, "xb", buffering=0)  # "x": never overwrite; closed by the owner


def _open_writer(sink: _WriteThroughFile, compression: str, chunk_size: int) -> tuple[ChunkedWriter, str]:
    """A chunked MCAP writer with the first available compression, starting at ``compression``."""
    if compression not in _FALLBACK:
        raise ValueError(f"`compression` must be one of {sorted(_FALLBACK)}, got {compression!r}")
    for name in _FALLBACK[_FALLBACK.index(compression):]:
        try:
            writer = ChunkedWriter(sink, chunk_size, name)
        except UnsupportedCompressionError:
            continue
        if name != compression:
            _log.warning("MCAP %s compression is not available (package missing); writing %s chunks", compression, name)
        return writer, name
    raise AssertionError("uncompressed chunks are always available")  # pragma: no cover


def _check_str_map(name: str, data: Mapping[str, str]) -> dict[str, str]:
    if not isinstance(data, Mapping):
        raise TypeError(f"metadata {name!r} must be a dict of str to str, got {type(data).__name__}")
    for key, value in data.items():
        if not isinstance(key, str) or not isinstance(value, str):
            raise TypeError(f"metadata {name!r}: key {key!r} -> {value!r} is not str -> str")
    return dict(data)


def _check_time(name: str, value: int) -> int:
    value = operator.index(value)
    if not 0 <= value < 2**64:
        raise ValueError(f"`{name}` must be in [0, 2**64) ns, got {value}")
    return value


class McapLog:
    """An MCAP log file in the rosbag2 layout; a context manager that always finishes the file.

    Parameters
    ----------
    path
        File to create. It must not exist: an existing file is never overwritten
        (``FileExistsError`` naming the path).
    metadata
        Metadata records to write first: ``{record name: {key: value}}``, strings only
        (e.g. the simulation configuration).
    compression
        ``"zstd"`` (default), ``"lz4"`` or ``"none"``. If the package for it is missing
        the next one in that order is used; :attr:`compression` tells which.
    chunk_size
        Uncompressed bytes after which a chunk is finished and written (bytes).
        :meth:`flush` finishes it earlier.
    profile
        MCAP header profile; ``"ros2"`` is what rosbag2 and rosbags require.

    Examples
    --------
    >>> with McapLog("run.mcap", metadata={"config": {"orbit_km": "400"}}) as log:  # doctest: +SKIP
    ...     log.add_channel("/edt/tension", Float64)
    ...     log.write("/edt/tension", Float64(data=1.5e-3), log_time_ns=sim_time_ns)

    Thread safety: all methods take one lock, so a timer calling :meth:`flush` and
    callbacks calling :meth:`write` may run in different executor threads.
    """

    def __init__(
        self,
        path: str | os.PathLike[str],
        metadata: Mapping[str, Mapping[str, str]] | None = None,
        compression: str = "zstd",
        chunk_size: int = 256 * 1024,
        profile: str = "ros2",
    ) -> None:
        chunk_size = operator.index(chunk_size)
        if chunk_size <= 0:
            raise ValueError(f"`chunk_size` must be positive, got {chunk_size}")
        records = {name: _check_str_map(name, data) for name, data in (metadata or {}).items()}
        self.path = os.fspath(path)
        self._lock = threading.RLock()  # write() calls write_serialized() under the lock
        self._closed = True  # until the file is started, so close() from a failed __init__ is a no-op
        self._raw = _create_exclusive(self.path)
        try:
            self._sink = _WriteThroughFile(self._raw)
            self._writer, self.compression = _open_writer(self._sink, compression, chunk_size)
            self._writer.start(profile=profile, library=LIBRARY)
            for name, data in records.items():
                self._writer.add_metadata(name, data)
        except BaseException:
            self._raw.close()
            os.unlink(self.path)  # created above by this call (exclusive create), so ours to remove
            raise
        self._closed = False
        self._schemas: dict[str, int] = {}  # pkg/msg/Type -> schema id
        self._channels: dict[str, tuple[int, type]] = {}  # topic -> (channel id, message class)
        self._sequence: dict[int, int] = {}  # channel id -> last sequence number written
        self._serialize: Callable[[Any], bytes] | None = None

    # -- context manager --

    def __enter__(self) -> McapLog:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    # -- state --

    @property
    def closed(self) -> bool:
        """True once :meth:`close` has run."""
        return self._closed

    @property
    def message_counts(self) -> dict[str, int]:
        """Messages written so far per topic."""
        with self._lock:
            return {topic: self._sequence[cid] for topic, (cid, _) in self._channels.items()}

    def _check_open(self, what: str) -> None:
        if self._closed:
            raise ValueError(f"{what} on a closed McapLog ({self.path})")

    # -- writing --

    def add_channel(self, topic: str, msg_type: type, qos_profile_yaml: str | None = None) -> int:
        """Register ``topic`` with message class ``msg_type``; return its channel id.

        The schema (one per type) is the type's complete ``ros2msg`` definition.
        Channel metadata: ``topic_type_hash`` (RIHS01, from the type description,
        as rosbag2 Jazzy writes it; empty when unknown) and, if given,
        ``offered_qos_profiles`` (rosbag2 YAML, see :func:`qos_profiles_yaml`).
        Registering a topic again with the same type returns the same id.

        Raises
        ------
        ValueError
            ``topic`` is already registered with another type, or the log is closed.
        TypeError
            ``msg_type`` is not a rosidl message class.
        """
        type_name = _type_name(msg_type)
        if qos_profile_yaml is not None and not isinstance(qos_profile_yaml, str):
            raise TypeError(f"`qos_profile_yaml` must be a str, got {type(qos_profile_yaml).__name__}")
        with self._lock:
            self._check_open("add_channel")
            if topic in self._channels:
                channel_id, known = self._channels[topic]
                if known is not msg_type:
                    raise ValueError(f"topic {topic!r} is already logged as {_type_name(known)}, not {type_name}")
                return channel_id
            if self._serialize is None:
                from rclpy.serialization import serialize_message

                self._serialize = serialize_message
            schema_id = self._schemas.get(type_name)
            if schema_id is None:
                text = ros2msg_definition(type_name)
                schema_id = self._writer.register_schema(type_name, "ros2msg", text.encode("utf-8"))
                self._schemas[type_name] = schema_id
            channel_metadata = {"topic_type_hash": _type_hash(type_name)}
            if qos_profile_yaml is not None:
                channel_metadata["offered_qos_profiles"] = qos_profile_yaml
            channel_id = self._writer.register_channel(topic, "cdr", schema_id, channel_metadata)
            self._channels[topic] = (channel_id, msg_type)
            self._sequence[channel_id] = 0
            return channel_id

    def write(self, topic: str, msg: Any, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Log ``msg`` on ``topic`` at ``log_time_ns`` (the simulation time, ns).

        ``publish_time_ns`` defaults to ``log_time_ns``. Sequence numbers count the
        messages of each channel from 1.

        Raises
        ------
        ValueError
            Unknown topic (call :meth:`add_channel` first), time out of range, or closed log.
        TypeError
            ``msg`` is not of the topic's message class.
        """
        with self._lock:
            self._check_open("write")
            msg_type = self._channels.get(topic, (None, None))[1]
            if msg_type is not None and type(msg) is not msg_type:
                raise TypeError(f"topic {topic!r} logs {_type_name(msg_type)}, got {type(msg).__name__}")
            data = self._serialize(msg) if msg_type is not None else b""
            self.write_serialized(topic, data, log_time_ns, publish_time_ns)

    def write_serialized(self, topic: str, data: bytes, log_time_ns: int, publish_time_ns: int | None = None) -> None:
        """Log an already CDR-serialized message (what a publisher sent), skipping a second serialization."""
        self.write_serialized_many([(topic, data)], log_time_ns, publish_time_ns)

    def write_serialized_many(self, messages: Iterable[tuple[str, bytes]], log_time_ns: int,
                              publish_time_ns: int | None = None) -> None:
        """Log ``(topic, data)`` pairs of serialized messages that share a time (e.g. one output sample).

        The same as :meth:`write_serialized` for each pair, for one check of the
        times and one lock. Nothing is written if a topic has no channel.
        """
        log_time_ns = _check_time("log_time_ns", log_time_ns)
        publish_time_ns = log_time_ns if publish_time_ns is None else _check_time("publish_time_ns", publish_time_ns)
        with self._lock:
            self._check_open("write")
            try:
                resolved = [(self._channels[topic][0], data) for topic, data in messages]
            except KeyError as err:
                raise ValueError(f"topic {err.args[0]!r} has no channel; call add_channel first") from None
            sequence = self._sequence
            for k, (channel_id, data) in enumerate(resolved):
                sequence[channel_id] += 1
                resolved[k] = (channel_id, sequence[channel_id], data)
            self._writer.add_messages(log_time_ns, publish_time_ns, resolved)

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write an MCAP Metadata record ``name`` with string keys and values (written at once)."""
        data = _check_str_map(name, data)
        with self._lock:
            self._check_open("add_metadata")
            self._writer.add_metadata(name, data)

    def flush(self, fsync: bool = False) -> None:
        """Finish the open chunk and hand it to the OS; with ``fsync`` also to the disk.

        After this returns, every message written so far survives a SIGKILL
        (``fsync=True``: a power loss too). Each call ends a chunk, so calling it
        much more often than chunks fill lowers the compression ratio.
        """
        with self._lock:
            self._check_open("flush")
            self._writer.flush()  # public API: ends the chunk in progress and writes it (no private hooks)
            if fsync:
                self._sink.fsync()

    def close(self) -> None:
        """Write the last chunk, the summary (schemas, channels, statistics, indexes) and the footer.

        Idempotent. The file is closed even if finishing it fails.
        """
        with self._lock:
            if self._closed:
                return
            self._closed = True
            try:
                self._writer.finish()
            finally:
                self._sink.close()


# --- recovery and reading ---

def _stop_errors() -> tuple[type[BaseException], ...]:
    """Exceptions that mean "the rest of the file is truncated or damaged" while reading records."""
    errors: list[type[BaseException]] = [McapError, struct.error, ValueError]
    try:
        import zstandard

        errors.append(zstandard.ZstdError)
    except ImportError:  # pragma: no cover - zstd chunks then fail as UnsupportedCompressionError
        pass
    errors.append(RuntimeError)  # lz4.frame reports a truncated frame as RuntimeError
    return tuple(errors)


def recover(src: str | os.PathLike[str], dst: str | os.PathLike[str]) -> dict[str, int]:
    """Rewrite a truncated MCAP log (e.g. of a killed run) into a complete file; return messages per topic.

    ``src`` is read sequentially with mcap's ``StreamReader`` (CRCs checked, chunks
    unpacked only when whole), so everything up to the first incomplete or damaged
    record is kept: schemas, channels, metadata, attachments and every message of
    every complete chunk, with their log/publish times and sequence numbers. A
    half-written last chunk is dropped. ``dst`` gets a fresh summary and footer, and
    a metadata record ``recovery`` saying where the data came from and why reading
    stopped. A complete ``src`` is copied whole.

    Returns
    -------
    dict
        Topic -> number of messages recovered (0 for a channel whose messages were lost).

    Raises
    ------
    FileExistsError
        ``dst`` exists (it is never overwritten).
    ValueError
        ``src`` does not start with an MCAP header.
    """
    src, dst = os.fspath(src), os.fspath(dst)
    if os.path.lexists(dst):
        raise FileExistsError(17, "refusing to overwrite", dst)
    size = os.path.getsize(src)
    with open(src, "rb") as f:
        # A record cannot be longer than the file: bounds what a damaged length field makes us allocate.
        records = StreamReader(f, validate_crcs=True, record_size_limit=max(size, 1)).records
        try:
            header = next(records)
        except (StopIteration, *_stop_errors()) as exc:
            raise ValueError(f"{src} is not an MCAP file ({type(exc).__name__}: {exc})") from None
        if not isinstance(header, Header):
            raise ValueError(f"{src} does not start with an MCAP header record")

        sink = _WriteThroughFile(_create_exclusive(dst))
        try:
            writer, _ = _open_writer(sink, "zstd", 256 * 1024)
            writer.start(profile=header.profile, library=f"{header.library}; recovered by {LIBRARY}")
            schemas: dict[int, int] = {}  # source id -> destination id
            channels: dict[int, tuple[int, str]] = {}  # source id -> (destination id, topic)
            counts: dict[str, int] = {}
            orphans = 0
            stop = _stop_errors()
            good = f.tell()  # end of the last record read whole (a chunk's records come out together)
            while True:
                # Only reading may fail for "the file ends here"; errors while writing propagate.
                try:
                    record = next(records)
                except StopIteration:  # pragma: no cover - the reader raises EndOfFile instead
                    reason = "end of file between records (no data end record)"
                    break
                except stop as exc:
                    if isinstance(exc, EndOfFile) and good == size:
                        reason = "end of file between records (no data end record)"
                    else:
                        reason = (f"dropped the last {size - good} bytes: incomplete or damaged record at byte {good}"
                                  f" ({type(exc).__name__}: {exc})")
                    break
                good = f.tell()
                if isinstance(record, Schema):
                    if record.id not in schemas:
                        schemas[record.id] = writer.register_schema(record.name, record.encoding, record.data)
                elif isinstance(record, Channel):
                    if record.id not in channels and (record.schema_id == 0 or record.schema_id in schemas):
                        cid = writer.register_channel(record.topic, record.message_encoding,
                                                      schemas.get(record.schema_id, 0), dict(record.metadata))
                        channels[record.id] = (cid, record.topic)
                        counts.setdefault(record.topic, 0)
                elif isinstance(record, Message):
                    if record.channel_id not in channels:
                        orphans += 1
                        continue
                    cid, topic = channels[record.channel_id]
                    writer.add_message(cid, record.log_time, record.data, record.publish_time, record.sequence)
                    counts[topic] += 1
                elif isinstance(record, Metadata):
                    writer.add_metadata(record.name, dict(record.metadata))
                elif isinstance(record, Attachment):
                    writer.add_attachment(record.create_time, record.log_time, record.name,
                                          record.media_type, record.data)
                elif isinstance(record, DataEnd):
                    reason = "complete file (data end record reached)"
                    break  # the summary section follows; finish() writes a new one
            total = sum(counts.values())
            writer.add_metadata("recovery", {
                "source": src, "source_bytes": str(size), "messages": str(total),
                "messages_without_channel": str(orphans), "reason": reason, "library": LIBRARY,
            })
            writer.finish()
        except BaseException:
            sink.close()
            os.unlink(dst)
            raise
        sink.close()
    _log.info("recovered %d messages from %s into %s (%s)", total, src, dst, reason)
    return counts


def read_log(path: str | os.PathLike[str]) -> dict[str, list[tuple[int, Any]]]:
    """Every message of a finished log, decoded by an independent reader: ``{topic: [(log_time_ns, msg)]}``.

    Uses ``rosbags.highlevel.AnyReader`` with no typestore, so types come from the
    schemas embedded in the file (what a user without this project's code sees).
    Messages are rosbags dataclasses, in log-time order; topics without messages map
    to an empty list.
    """
    from rosbags.highlevel import AnyReader

    out: dict[str, list[tuple[int, Any]]] = {}
    with AnyReader([Path(path)]) as reader:
        for connection in reader.connections:
            out.setdefault(connection.topic, [])
        for connection, timestamp, raw in reader.messages():
            out[connection.topic].append((timestamp, reader.deserialize(raw, connection.msgtype)))
    return out
