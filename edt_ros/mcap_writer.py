"""A chunked MCAP writer with a cheap message path, writing the file ``mcap.writer.Writer`` writes.

mcap's ``Writer`` spends about 3 µs of Python on every message (a ``Message``
dataclass, statistics, a ``BytesIO`` record builder with a seek per record):
in the node at N_e = 32 with ten messages per output sample it took 11-13 %
of the wall time against 5 % for this writer (``benchmarks/bench.py``
measures both in one run; ``McapLog(writer="mcap")`` uses mcap's).
:class:`ChunkedWriter` appends each message record to the open chunk with one
``struct.pack`` and writes every other record with mcap's own record
classes, in the order and with the options of ``Writer``'s defaults: chunks
(schemas and channels go into the chunk being filled, as there), message
indexes after each chunk, then at the end a data end record, a summary
(schemas, channels, statistics, chunk, attachment and metadata indexes),
summary offsets and a footer with the summary CRC. With compression ``none``
the two writers produce the same bytes (tests/test_mcap_log.py checks it).

zstd chunks use the fast level -3, not zstd's default 3: on the node's logs
(mostly float64 clouds, which hardly compress) it is ~5x faster for files ~2 %
larger (ratio 0.63 against 0.62; lz4 is as fast at ratio 0.70).
"""

from __future__ import annotations

import struct
import zlib
from collections import defaultdict
from collections.abc import Callable
from typing import Any

from mcap.data_stream import RecordBuilder
from mcap.exceptions import UnsupportedCompressionError
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    McapRecord,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.writer import MCAP0_MAGIC

try:
    import zstandard
except ImportError:  # pragma: no cover - a dependency of mcap; the fallback is tested by patching
    zstandard = None
try:
    import lz4.frame as lz4_frame
except ImportError:  # pragma: no cover
    lz4_frame = None

#: zstd level of the chunks (see the module docstring).
ZSTD_LEVEL = -3

#: Message record up to its data: opcode, record length, channel id, sequence, log time, publish time.
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE_HEAD.size - 9  # what the record length counts besides the data
#: Message index record up to its entries: opcode, record length, channel id, entries' length in bytes.
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")


def compressor(name: str) -> tuple[str, Callable[[bytes], bytes]]:
    """``(chunk compression field, function)`` for ``"zstd"``, ``"lz4"`` or ``"none"``.

    Raises
    ------
    UnsupportedCompressionError
        The package for ``name`` is not installed.
    """
    if name == "zstd":
        if zstandard is None:
            raise UnsupportedCompressionError("zstandard")
        return "zstd", zstandard.ZstdCompressor(level=ZSTD_LEVEL).compress
    if name == "lz4":
        if lz4_frame is None:
            raise UnsupportedCompressionError("lz4")
        return "lz4", lz4_frame.compress
    if name == "none":
        return "", bytes
    raise ValueError(f"unknown compression {name!r}")


def _record(record: McapRecord) -> bytes:
    builder = RecordBuilder()
    record.write(builder)
    return builder.end()


def _message_index(channel_id: int, entries: list[int]) -> bytes:
    """A MessageIndex record from flat ``[log time, offset, ...]`` (mcap's record class writes them one by one)."""
    body = struct.pack(f"<{len(entries)}Q", *entries)
    return _MESSAGE_INDEX_HEAD.pack(Opcode.MESSAGE_INDEX, 6 + len(body), channel_id, len(body)) + body


class ChunkedWriter:
    """Writes an MCAP file to ``stream`` (``write``/``tell``/``flush``), in chunks of about ``chunk_size`` bytes.

    The methods are those of ``mcap.writer.Writer`` that :mod:`edt_ros.mcap_log` uses.
    """

    def __init__(self, stream: Any, chunk_size: int, compression: str = "zstd") -> None:
        self._stream = stream
        self._chunk_size = chunk_size
        self._compression, self._compress = compressor(compression)
        self._schemas: dict[int, Schema] = {}
        self._channels: dict[int, Channel] = {}
        self._stats = Statistics(message_count=0, schema_count=0, channel_count=0, attachment_count=0,
                                 metadata_count=0, chunk_count=0, message_start_time=0, message_end_time=0,
                                 channel_message_counts=defaultdict(int))
        self._chunk_indexes: list[ChunkIndex] = []
        self._attachment_indexes: list[AttachmentIndex] = []
        self._metadata_indexes: list[MetadataIndex] = []
        self._new_chunk()

    def _new_chunk(self) -> None:
        self._chunk = bytearray()
        self._chunk_times: list[int] = []  # [start, end] once the chunk has a message
        self._message_index: dict[int, list[int]] = {}  # channel -> [log time, offset in chunk, ...]

    def _write(self, data: bytes) -> int:
        """Write whole records to the stream; return the offset they start at."""
        offset = self._stream.tell()
        self._stream.write(data)
        return offset

    # -- records --

    def start(self, profile: str = "", library: str = "") -> None:
        self._write(MCAP0_MAGIC + _record(Header(profile=profile, library=library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        schema = Schema(id=len(self._schemas) + 1, name=name, encoding=encoding, data=data)
        self._schemas[schema.id] = schema
        self._stats.schema_count += 1
        self._chunk += _record(schema)
        self._finish_full_chunk()
        return schema.id

    def register_channel(self, topic: str, message_encoding: str, schema_id: int,
                         metadata: dict[str, str] | None = None) -> int:
        channel = Channel(id=len(self._channels) + 1, topic=topic, message_encoding=message_encoding,
                          schema_id=schema_id, metadata=dict(metadata or {}))
        self._channels[channel.id] = channel
        self._stats.channel_count += 1
        self._chunk += _record(channel)
        self._finish_full_chunk()
        return channel.id

    def add_message(self, channel_id: int, log_time: int, data: bytes, publish_time: int, sequence: int = 0) -> None:
        self.add_messages(log_time, publish_time, [(channel_id, sequence, data)])

    def add_messages(self, log_time: int, publish_time: int, messages: list[tuple[int, int, bytes]]) -> None:
        """Append ``(channel id, sequence, data)`` messages that share their times to the open chunk.

        The hot path: no record objects, one update of the times per call. The
        chunk is finished once it is full, after the last of these messages.
        """
        if not messages:
            return
        stats, times = self._stats, self._chunk_times
        if stats.message_count == 0:
            stats.message_start_time = stats.message_end_time = log_time
        elif log_time < stats.message_start_time:
            stats.message_start_time = log_time
        elif log_time > stats.message_end_time:
            stats.message_end_time = log_time
        if not times:
            times += (log_time, log_time)
        elif log_time < times[0]:
            times[0] = log_time
        elif log_time > times[1]:
            times[1] = log_time
        chunk, index, counts = self._chunk, self._message_index, stats.channel_message_counts
        for channel_id, sequence, data in messages:
            index.setdefault(channel_id, []).extend((log_time, len(chunk)))
            chunk += _MESSAGE_HEAD.pack(Opcode.MESSAGE, _MESSAGE_FIXED + len(data), channel_id, sequence,
                                        log_time, publish_time)
            chunk += data
            counts[channel_id] += 1
        stats.message_count += len(messages)
        self._finish_full_chunk()

    def add_metadata(self, name: str, data: dict[str, str]) -> None:
        record = _record(Metadata(name=name, metadata=data))
        self._metadata_indexes.append(MetadataIndex(offset=self._write(record), length=len(record), name=name))
        self._stats.metadata_count += 1

    def add_attachment(self, create_time: int, log_time: int, name: str, media_type: str, data: bytes) -> None:
        record = _record(Attachment(create_time=create_time, log_time=log_time, name=name, media_type=media_type,
                                    data=data))
        self._attachment_indexes.append(AttachmentIndex(
            offset=self._write(record), length=len(record), create_time=create_time, log_time=log_time,
            data_size=len(data), name=name, media_type=media_type))
        self._stats.attachment_count += 1

    # -- chunks --

    def _finish_full_chunk(self) -> None:
        if len(self._chunk) > self._chunk_size:
            self._finish_chunk()

    def _finish_chunk(self) -> None:
        """Write the open chunk and its message indexes (a chunk without messages stays open, as in mcap)."""
        if not self._chunk_times:
            return
        data = bytes(self._chunk)
        compressed = self._compress(data)
        start, end = self._chunk_times
        record = _record(Chunk(message_start_time=start, message_end_time=end, uncompressed_size=len(data),
                               uncompressed_crc=zlib.crc32(data), compression=self._compression, data=compressed))
        chunk_at = self._write(record)
        indexes = bytearray()
        offsets = {}
        for channel_id, entries in self._message_index.items():
            offsets[channel_id] = chunk_at + len(record) + len(indexes)
            indexes += _message_index(channel_id, entries)
        self._write(bytes(indexes))
        self._chunk_indexes.append(ChunkIndex(
            message_start_time=start, message_end_time=end, chunk_start_offset=chunk_at, chunk_length=len(record),
            message_index_offsets=offsets, message_index_length=len(indexes), compression=self._compression,
            compressed_size=len(compressed), uncompressed_size=len(data)))
        self._stats.chunk_count += 1
        self._new_chunk()

    def flush(self) -> None:
        """Write the open chunk (if it has messages) and flush the stream."""
        self._finish_chunk()
        self._stream.flush()

    # -- the end --

    def finish(self) -> None:
        """Write the last chunk, the data end record, the summary and the footer (the stream stays open)."""
        self._finish_chunk()
        self._write(_record(DataEnd(data_section_crc=0)))
        summary_start = self._stream.tell()
        summary = bytearray()
        offsets = []
        groups = ((Opcode.SCHEMA, self._schemas.values()), (Opcode.CHANNEL, self._channels.values()),
                  (Opcode.STATISTICS, [self._stats]), (Opcode.CHUNK_INDEX, self._chunk_indexes),
                  (Opcode.ATTACHMENT_INDEX, self._attachment_indexes),
                  (Opcode.METADATA_INDEX, self._metadata_indexes))
        for opcode, records in groups:
            group_start = len(summary)
            for record in records:
                summary += _record(record)
            offsets.append(SummaryOffset(group_opcode=opcode, group_start=summary_start + group_start,
                                         group_length=len(summary) - group_start))
        summary_offset_start = summary_start + len(summary)
        for offset in offsets:
            summary += _record(offset)
        # the footer's CRC covers the summary and the footer's own fields up to the CRC
        crc = zlib.crc32(struct.pack("<BQQQ", Opcode.FOOTER, 20, summary_start, summary_offset_start),
                         zlib.crc32(summary))
        footer = Footer(summary_start=summary_start, summary_offset_start=summary_offset_start, summary_crc=crc)
        self._write(bytes(summary) + _record(footer) + MCAP0_MAGIC)
