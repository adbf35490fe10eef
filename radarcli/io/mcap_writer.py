"""A small, fast, streaming MCAP writer: chunked, zstd-compressed, fully indexed.

It implements the part of ``mcap.writer.Writer`` that radarcli uses (``start``,
``register_schema``, ``register_channel``, ``add_message``, ``add_metadata``,
``add_attachment``, ``finish``) and writes the same records in the same order
(https://mcap.dev/spec). It is radarcli's only MCAP writer: recordings
(:class:`radarcli.io.recording.RecordingWriter`, zstd level 3) and process outputs
(:mod:`radarcli.io.mcap_products`, level 1) both go through it.

- data section: magic, Header, then each chunk as a Chunk record (zstd, with
  the CRC-32 of its uncompressed records) followed by one Message Index per
  channel in it; schemas and channels go into the chunk in progress when they
  are registered, metadata and attachment records straight to the file; then Data
  End (data section CRC 0: not computed);
- summary section: every Schema and Channel again, Statistics, one Chunk Index
  per chunk, the (empty) Attachment Index group, one Metadata Index per
  metadata record, and a Summary Offset per group; Footer (with the summary
  CRC) and magic. (The attachment index group holds one Attachment Index per attachment.)

With ``zstd_level=3`` (what ``mcap`` uses) the file equals the ``mcap``
library's output byte for byte (tests/io/test_mcap_writer.py, mcap 1.6).
Its speed comes from what it does not do: ``mcap`` compresses at level 3 with
no way to change it, and builds every record through a ``BytesIO``; here one
``zstandard.ZstdCompressor`` is reused at level 1 by default (2.5x faster for
about 10 % more bytes on radar images), and a chunk is a list of record
pieces joined once (a message may come in pieces too, such as JSON around a
base64 buffer), so a payload is copied once before compression.

The caller owns the stream: the writer never seeks, flushes or closes it, and
counts offsets from where it started, which must be the file's first byte. It
writes nothing atomic by itself: a writer that is not finished leaves an
invalid file, which is what :class:`radarcli.io.products.ProductWriter`'s
temporary file is for.
"""

from __future__ import annotations

import struct
import zlib
from collections.abc import Mapping, Sequence
from typing import IO

import zstandard

MCAP_MAGIC = b"\x89MCAP0\r\n"

#: Opcodes of the records written here (the MCAP specification's values).
OP_HEADER = 0x01
OP_FOOTER = 0x02
OP_SCHEMA = 0x03
OP_CHANNEL = 0x04
OP_MESSAGE = 0x05
OP_CHUNK = 0x06
OP_MESSAGE_INDEX = 0x07
OP_CHUNK_INDEX = 0x08
OP_ATTACHMENT = 0x09
OP_ATTACHMENT_INDEX = 0x0A
OP_STATISTICS = 0x0B
OP_METADATA = 0x0C
OP_METADATA_INDEX = 0x0D
OP_SUMMARY_OFFSET = 0x0E
OP_DATA_END = 0x0F

DEFAULT_CHUNK_SIZE_BYTES = 1024 * 1024
DEFAULT_ZSTD_LEVEL = 1

_RECORD_HEAD = struct.Struct("<BQ")  # opcode, body length
#: opcode, length, channel id, sequence, log time, publish time
_MESSAGE_HEAD = struct.Struct("<BQHIQQ")
_MESSAGE_FIXED = _MESSAGE_HEAD.size - _RECORD_HEAD.size  # body bytes before the payload
#: opcode, length, start time, end time, uncompressed size, uncompressed CRC,
#: compression (u32 length + b"zstd"), records length
_CHUNK_HEAD = struct.Struct("<BQQQQII4sQ")
_COMPRESSION = b"zstd"
_U16 = struct.Struct("<H")
_U32 = struct.Struct("<I")
_U64 = struct.Struct("<Q")
_ID_U64 = struct.Struct("<HQ")  # a map<uint16, uint64> entry
_MESSAGE_INDEX_HEAD = struct.Struct("<BQHI")  # opcode, length, channel id, entries length
_STATISTICS_FIXED = struct.Struct("<QHIIIIQQ")
_SUMMARY_OFFSET = struct.Struct("<BQBQQ")  # opcode, length, group opcode, start, length
_FOOTER_PREFIX = struct.Struct("<BQQQ")  # opcode, length, summary start, summary offset start


def _string(value: str) -> bytes:
    """An MCAP ``String``: uint32 byte length, UTF-8 bytes."""
    raw = value.encode()
    return _U32.pack(len(raw)) + raw


def _string_map(entries: Mapping[str, str]) -> bytes:
    """An MCAP ``Map<string, string>``: uint32 byte length, then key/value strings."""
    body = b"".join(_string(k) + _string(v) for k, v in entries.items())
    return _U32.pack(len(body)) + body


def _id_map(entries: Mapping[int, int]) -> bytes:
    """An MCAP ``Map<uint16, uint64>`` (channel id to offset or count)."""
    body = b"".join(_ID_U64.pack(k, v) for k, v in entries.items())
    return _U32.pack(len(body)) + body


def _record(opcode: int, body: bytes) -> bytes:
    return _RECORD_HEAD.pack(opcode, len(body)) + body


class McapWriter:
    """Streams one MCAP file to ``stream``: call ``start``, register, add, ``finish``.

    Parameters
    ----------
    stream : a binary stream positioned at the file's start (it stays the caller's).
    chunk_size_bytes : a chunk is closed as soon as its uncompressed records exceed
        this many bytes (so a chunk holds at least one message).
    zstd_level : zstandard compression level of the chunks, 1 (fast) to 22; 3 is
        ``mcap``'s (and zstd's) default. (zstd's negative levels are not offered:
        on radar images level -1 is 9 % faster than 1 and 60 % bigger.)
    """

    def __init__(
        self,
        stream: IO[bytes],
        *,
        chunk_size_bytes: int = DEFAULT_CHUNK_SIZE_BYTES,
        zstd_level: int = DEFAULT_ZSTD_LEVEL,
    ) -> None:
        if chunk_size_bytes < 1:
            raise ValueError(f"chunk_size_bytes = {chunk_size_bytes} must be >= 1")
        if not 1 <= zstd_level <= zstandard.MAX_COMPRESSION_LEVEL:
            raise ValueError(
                f"zstd_level = {zstd_level} must be in 1..{zstandard.MAX_COMPRESSION_LEVEL}"
            )
        self._stream = stream
        self._chunk_size_bytes = chunk_size_bytes
        self._compressor = zstandard.ZstdCompressor(level=zstd_level)
        self._offset = 0  # bytes written to the stream
        self._started = self._finished = False
        self._schemas: list[bytes] = []  # Schema records, id = position + 1
        self._channels: list[bytes] = []  # Channel records, id = position + 1
        # the chunk in progress: record pieces, their length, message index entries
        self._parts: list[bytes | bytearray | memoryview] = []
        self._chunk_bytes = 0
        self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._chunk_index_entries: dict[int, list[int]] = {}  # channel -> [time, offset, ...]
        # the summary
        self._chunk_indexes: list[bytes] = []
        self._metadata_indexes: list[bytes] = []
        self._attachment_indexes: list[bytes] = []
        self._message_counts: dict[int, int] = {}  # per channel, in order of first message
        self._message_count = self._metadata_count = self._chunk_count = 0
        self._start_ns = self._end_ns = 0

    # -- the mcap.writer.Writer API ------------------------------------------
    def start(self, profile: str = "", library: str = "radarcli") -> None:
        """Write the magic and the Header record."""
        if self._started:
            raise ValueError("start() was already called")
        self._started = True
        self._write(MCAP_MAGIC)
        self._write(_record(OP_HEADER, _string(profile) + _string(library)))

    def register_schema(self, name: str, encoding: str, data: bytes) -> int:
        """Add a schema; returns its id (1, 2, ...)."""
        self._check_open()
        schema_id = len(self._schemas) + 1
        body = b"".join(
            (_U16.pack(schema_id), _string(name), _string(encoding), _U32.pack(len(data)), data)
        )
        record = _record(OP_SCHEMA, body)
        self._schemas.append(record)
        self._append(record)
        return schema_id

    def register_channel(
        self,
        topic: str,
        message_encoding: str,
        schema_id: int,
        metadata: Mapping[str, str] | None = None,
    ) -> int:
        """Add a channel (``schema_id`` 0: no schema); returns its id (1, 2, ...)."""
        self._check_open()
        if not 0 <= schema_id <= len(self._schemas):
            raise ValueError(f"schema_id = {schema_id} is not registered")
        channel_id = len(self._channels) + 1
        body = b"".join(
            (
                _U16.pack(channel_id),
                _U16.pack(schema_id),
                _string(topic),
                _string(message_encoding),
                _string_map(metadata or {}),
            )
        )
        record = _record(OP_CHANNEL, body)
        self._channels.append(record)
        self._append(record)
        return channel_id

    def add_message(
        self,
        channel_id: int,
        log_time: int,
        data: bytes | bytearray | memoryview | Sequence[bytes | bytearray | memoryview],
        publish_time: int,
        sequence: int = 0,
    ) -> None:
        """Add one message (times in ns) to the chunk in progress.

        ``data`` is the payload, or its pieces in order: pieces are joined only
        with the whole chunk, which saves a copy of a large payload built around
        an existing buffer. Everything is kept by reference until the chunk is
        written: do not change a mutable buffer after passing it.
        """
        if not self._started or self._finished:
            self._check_open()
        if not 1 <= channel_id <= len(self._channels):
            raise ValueError(f"channel_id = {channel_id} is not registered")
        if isinstance(data, bytes):  # the common case: one piece
            size = len(data)
        else:
            if isinstance(data, bytearray | memoryview):
                data = (data,)
            size = sum(len(p) if isinstance(p, bytes) else memoryview(p).nbytes for p in data)
        if self._message_count == 0 or log_time < self._start_ns:
            self._start_ns = log_time
        if log_time > self._end_ns:
            self._end_ns = log_time
        self._message_count += 1
        counts = self._message_counts
        counts[channel_id] = counts.get(channel_id, 0) + 1
        if self._chunk_messages == 0 or log_time < self._chunk_start_ns:
            self._chunk_start_ns = log_time
        if log_time > self._chunk_end_ns:
            self._chunk_end_ns = log_time
        self._chunk_messages += 1
        entries = self._chunk_index_entries.get(channel_id)
        if entries is None:
            entries = self._chunk_index_entries[channel_id] = []
        entries += (log_time, self._chunk_bytes)
        parts = self._parts
        parts.append(
            _MESSAGE_HEAD.pack(
                OP_MESSAGE, _MESSAGE_FIXED + size, channel_id, sequence, log_time, publish_time
            )
        )
        if isinstance(data, bytes):
            parts.append(data)
        else:
            parts.extend(data)
        self._chunk_bytes += _MESSAGE_HEAD.size + size
        if self._chunk_bytes > self._chunk_size_bytes:
            self._write_chunk()

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        """Write a Metadata record (outside any chunk) and index it."""
        self._check_open()
        record = _record(OP_METADATA, _string(name) + _string_map(data))
        offset = self._offset
        self._write(record)
        self._metadata_count += 1
        self._metadata_indexes.append(
            _record(OP_METADATA_INDEX, _U64.pack(offset) + _U64.pack(len(record)) + _string(name))
        )

    def add_attachment(
        self, create_time: int, log_time: int, name: str, media_type: str, data: bytes
    ) -> None:
        """Write an Attachment record (outside any chunk, with its CRC) and index it."""
        self._check_open()
        head = _U64.pack(log_time) + _U64.pack(create_time) + _string(name) + _string(media_type)
        body = head + _U64.pack(len(data)) + data
        record = _record(OP_ATTACHMENT, body + _U32.pack(zlib.crc32(body)))
        offset = self._offset
        self._write(record)
        self._attachment_indexes.append(
            _record(
                OP_ATTACHMENT_INDEX,
                b"".join(
                    (
                        _U64.pack(offset),
                        _U64.pack(len(record)),
                        _U64.pack(log_time),
                        _U64.pack(create_time),
                        _U64.pack(len(data)),
                        _string(name),
                        _string(media_type),
                    )
                ),
            )
        )

    def finish(self) -> None:
        """Write the last chunk, Data End, the summary section, Footer and magic."""
        self._check_open()
        self._write_chunk()
        self._write(_record(OP_DATA_END, _U32.pack(0)))
        self._finished = True
        summary_start = self._offset
        statistics = _record(
            OP_STATISTICS,
            _STATISTICS_FIXED.pack(
                self._message_count,
                len(self._schemas),
                len(self._channels),
                len(self._attachment_indexes),
                self._metadata_count,
                self._chunk_count,
                self._start_ns,
                self._end_ns,
            )
            + _id_map(self._message_counts),
        )
        # mcap writes a Summary Offset for every group, an empty one too
        groups: tuple[tuple[int, list[bytes]], ...] = (
            (OP_SCHEMA, self._schemas),
            (OP_CHANNEL, self._channels),
            (OP_STATISTICS, [statistics]),
            (OP_CHUNK_INDEX, self._chunk_indexes),
            (OP_ATTACHMENT_INDEX, self._attachment_indexes),
            (OP_METADATA_INDEX, self._metadata_indexes),
        )
        parts: list[bytes] = []
        offsets: list[bytes] = []
        position = summary_start
        for opcode, records in groups:
            length = sum(len(r) for r in records)
            offsets.append(_SUMMARY_OFFSET.pack(OP_SUMMARY_OFFSET, 17, opcode, position, length))
            parts.extend(records)
            position += length
        summary_offset_start = position
        summary = b"".join(parts + offsets)
        footer_prefix = _FOOTER_PREFIX.pack(OP_FOOTER, 20, summary_start, summary_offset_start)
        crc = zlib.crc32(footer_prefix, zlib.crc32(summary))
        self._write(summary)
        self._write(footer_prefix + _U32.pack(crc) + MCAP_MAGIC)

    # -- internals ------------------------------------------------------------
    def _check_open(self) -> None:
        if not self._started:
            raise ValueError("start() must be called first")
        if self._finished:
            raise ValueError("the file is already finished")

    def _write(self, data: bytes) -> None:
        self._stream.write(data)
        self._offset += len(data)

    def _append(self, record: bytes) -> None:
        """Add a schema or channel record to the chunk in progress."""
        self._parts.append(record)
        self._chunk_bytes += len(record)
        if self._chunk_bytes > self._chunk_size_bytes:
            self._write_chunk()

    def _write_chunk(self) -> None:
        """Compress and write the chunk in progress and its message indexes, if it has a
        message (schemas and channels alone wait for the next chunk, as in ``mcap``)."""
        if self._chunk_messages == 0:
            return
        records = b"".join(self._parts)
        compressed = self._compressor.compress(records)
        chunk_offset = self._offset
        head = _CHUNK_HEAD.pack(
            OP_CHUNK,
            _CHUNK_HEAD.size - _RECORD_HEAD.size + len(compressed),
            self._chunk_start_ns,
            self._chunk_end_ns,
            len(records),
            zlib.crc32(records),
            len(_COMPRESSION),
            _COMPRESSION,
            len(compressed),
        )
        self._write(head)
        self._write(compressed)
        chunk_length = len(head) + len(compressed)
        index_offsets: dict[int, int] = {}
        index_start = self._offset
        for channel_id, entries in self._chunk_index_entries.items():
            index_offsets[channel_id] = self._offset
            n = len(entries)
            self._write(
                _MESSAGE_INDEX_HEAD.pack(OP_MESSAGE_INDEX, 6 + 8 * n, channel_id, 8 * n)
                + struct.pack(f"<{n}Q", *entries)
            )
        self._chunk_indexes.append(
            _record(
                OP_CHUNK_INDEX,
                b"".join(
                    (
                        _U64.pack(self._chunk_start_ns),
                        _U64.pack(self._chunk_end_ns),
                        _U64.pack(chunk_offset),
                        _U64.pack(chunk_length),
                        _id_map(index_offsets),
                        _U64.pack(self._offset - index_start),
                        _string(_COMPRESSION.decode()),
                        _U64.pack(len(compressed)),
                        _U64.pack(len(records)),
                    )
                ),
            )
        )
        self._chunk_count += 1
        self._parts = []
        self._chunk_bytes = self._chunk_messages = 0
        self._chunk_start_ns = self._chunk_end_ns = 0
        self._chunk_index_entries = {}
