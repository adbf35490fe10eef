"""Low-level MCAP access for recordings: file checks, summary, chunks and a linear scan.

:func:`overview` opens a file and decides how it can be read: through its summary
section (indexed: chunks are read one at a time by offset, with
:func:`read_chunk`) or, for a file without one (cut short, no footer), by a
linear pass (:func:`iter_records`) that yields every complete record and stops
at the end of the last one. A chunk cut short by the end of the file is
stream-decompressed, and its complete records are yielded too.

Nothing here hands a half record, a failed decompression or a bad CRC to the
caller: damaged chunks raise :class:`CorruptChunkError` (a RecordingError naming
the file, the chunk's number and byte offset, and the reason), other damage
a RecordingError.

The summary is not trusted: before it is used, :func:`verify_summary` checks it
against the data section (every chunk index points at a chunk record inside the
data section, with the same header fields, chunks do not overlap and every chunk
record is indexed; the Statistics message counts equal the message indexes').
When anything disagrees, or the summary cannot be read, the file is read by a
linear scan instead, with one :class:`SummaryMismatchWarning` naming the file
and what disagreed.

Limits (the idea of the mcap library's ``record_size_limit``, smaller): a chunk
may decompress to at most :data:`MAX_CHUNK_BYTES` (128 MiB) and a record
outside chunks that is parsed may be at most :data:`MAX_RECORD_BYTES` (128
MiB); larger ones are damage, refused before they are allocated. Chunks are
stream-decompressed, stopping as soon as the output exceeds the size their
header declares (a zstd frame whose own header declares exactly that size, as
radarcli's and mcap's writers make them, is decompressed in one call into one
buffer of that size: half the time). Memory is thus bounded by one chunk of at
most 128 MiB. A run of zero bytes (opcode 0 is not a record) is skipped in 1 MiB
reads: at the end of the file it is a file cut short, otherwise damage.
"""

from __future__ import annotations

import struct
import warnings
import zlib
from collections.abc import Generator, Iterator, Mapping
from dataclasses import dataclass, field
from io import BytesIO
from pathlib import Path
from typing import IO, Any, Protocol

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import SeekingReader
from mcap.records import (
    Channel,
    ChunkIndex,
    DataEnd,
    Footer,
    Message,
    MessageIndex,
    Metadata,
    Schema,
)
from mcap.summary import Summary

from radarcli.errors import RecordingError

MCAP_MAGIC = b"\x89MCAP0\r\n"
_RECORD_HEAD = struct.Struct("<BQ")  # opcode, body length
_FOOTER_RECORD_SIZE = 1 + 8 + 8 + 8 + 4  # opcode, length, summary_start, summary_offset_start, crc
_FOOTER_OPCODE = 0x02
_CHUNK_FIXED = struct.Struct("<QQQI")  # start time, end time, uncompressed size, uncompressed crc
_FEED_BYTES = 64 * 1024  # compressed bytes per step when stream-decompressing a partial chunk
_SKIP_BYTES = 1024 * 1024  # bytes per read when skipping a record's body

#: Largest uncompressed chunk accepted (bytes). radarcli closes chunks at 1 MiB
#: plus at most one message (a cycle within the radar limits is at most ~45 MB of
#: JSON); other writers use a few MiB.
MAX_CHUNK_BYTES = 128 * 1024 * 1024
#: Largest record outside a chunk that is read into memory (schema, channel,
#: message, metadata, summary records); records that are only skipped (attachments)
#: may be larger.
MAX_RECORD_BYTES = 128 * 1024 * 1024

#: What a damaged record can raise inside mcap's record parsers.
STREAM_ERRORS: tuple[type[BaseException], ...] = (
    McapError,
    struct.error,
    UnicodeDecodeError,
    ValueError,
    KeyError,
    IndexError,
    OverflowError,
    MemoryError,
)

#: Record types of the data section a scan needs; every other record is skipped.
_PARSED_OPCODES: dict[int, Any] = {
    Opcode.SCHEMA: Schema,
    Opcode.CHANNEL: Channel,
    Opcode.METADATA: Metadata,
    Opcode.DATA_END: DataEnd,
    Opcode.FOOTER: Footer,
}


class CorruptChunkError(RecordingError):
    """An MCAP chunk cannot be decompressed, fails its CRC, or holds malformed records.

    Attributes
    ----------
    where : str
        ``"chunk <number> at byte <offset>"`` (number: position in the file, from 0).
    reason : str
        What is wrong with it.
    """

    def __init__(self, path: Path, where: str, reason: str) -> None:
        super().__init__(f"{path}: {where} is corrupt: {reason}")
        self.path, self.where, self.reason = path, where, reason


class SummaryMismatchWarning(UserWarning):
    """An MCAP summary section disagrees with the data (or cannot be read): the file
    was read by a linear scan instead, which does not depend on it."""


class _Readable(Protocol):
    def read(self, n: int, /) -> bytes: ...


class _Malformed(Exception):
    """Internal: the reason a chunk's content is unusable."""


def open_binary(path: Path) -> IO[bytes]:
    """Open ``path`` for reading, turning OS errors into one-line RecordingErrors."""
    try:
        if path.is_dir():
            raise RecordingError(f"{path}: is a directory, not an MCAP recording")
        return path.open("rb")
    except FileNotFoundError:
        raise RecordingError(f"{path}: no such file") from None
    except PermissionError:
        raise RecordingError(f"{path}: permission denied") from None
    except OSError as err:
        raise RecordingError(f"{path}: cannot open: {err.strerror}") from None


def _size(stream: IO[bytes]) -> int:
    pos = stream.tell()
    size = stream.seek(0, 2)
    stream.seek(pos)
    return size


def check_magic(path: Path, stream: IO[bytes]) -> int:
    """Check the MCAP magic at the start of ``stream``; return the file size in bytes."""
    size = _size(stream)
    if size == 0:
        raise RecordingError(f"{path}: empty file (0 bytes), not an MCAP recording")
    stream.seek(0)
    head = stream.read(len(MCAP_MAGIC))
    if head != MCAP_MAGIC[: len(head)] or len(head) < len(MCAP_MAGIC):
        raise RecordingError(
            f"{path}: not an MCAP file (starts with {head!r}, expected {MCAP_MAGIC!r})"
        )
    return size


class _BadSummary(Exception):
    """Internal: why the summary section cannot be used."""


def read_summary(path: Path, stream: IO[bytes], size: int) -> tuple[Summary, int] | None:
    """Return the summary section and its start, or None when the file has no footer or no
    summary.

    A file that does not end with a footer record and the closing magic is a
    truncated one; its summary is None. A complete file with an unreadable
    summary (offsets outside the file, a record longer than the section, records
    mcap cannot parse) warns with a :class:`SummaryMismatchWarning` and returns
    None, so the file is scanned.
    """
    try:
        found = _summary_start(stream, size)
        if found is None:
            return None
        start = found
        if start == 0:
            return None
        _walk_summary(stream, start, size - _FOOTER_RECORD_SIZE - len(MCAP_MAGIC))
        stream.seek(0)
        try:
            summary = SeekingReader(stream, record_size_limit=MAX_RECORD_BYTES).get_summary()
        except STREAM_ERRORS as err:
            raise _BadSummary(f"it is unreadable ({_describe(err)})") from None
        return None if summary is None else (summary, start)
    except _BadSummary as err:
        mismatch_warning(path, str(err))
        return None


def _summary_start(stream: IO[bytes], size: int) -> int | None:
    """The footer's summary_start (0: no summary); None without footer and closing magic.

    Raises _BadSummary when it points outside the file.
    """
    if not _has_footer(stream, size):
        return None
    tail_len = _FOOTER_RECORD_SIZE + len(MCAP_MAGIC)
    stream.seek(size - tail_len)
    tail = stream.read(tail_len)
    start, offsets = struct.unpack_from("<QQ", tail, _RECORD_HEAD.size)
    footer_at = size - tail_len
    if start != 0 and not len(MCAP_MAGIC) <= start <= footer_at:
        raise _BadSummary(
            f"the footer's summary_start = {start} is outside the file (footer at byte {footer_at})"
        )
    if offsets != 0 and not start <= offsets <= footer_at:
        raise _BadSummary(
            f"the footer's summary_offset_start = {offsets} is outside the summary section "
            f"(bytes {start}..{footer_at})"
        )
    return start


def _has_footer(stream: IO[bytes], size: int) -> bool:
    """Whether the file ends with a footer record and the closing magic (it was finished)."""
    tail_len = _FOOTER_RECORD_SIZE + len(MCAP_MAGIC)
    if size < len(MCAP_MAGIC) + tail_len:
        return False
    stream.seek(size - tail_len)
    tail = stream.read(tail_len)
    return tail[-len(MCAP_MAGIC) :] == MCAP_MAGIC and tail[0] == _FOOTER_OPCODE


def _walk_summary(stream: IO[bytes], start: int, end: int) -> None:
    """Check that the summary records from ``start`` fit exactly before the footer at ``end``."""
    pos = start
    while pos < end:
        stream.seek(pos)
        head = stream.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size or pos + _RECORD_HEAD.size > end:
            raise _BadSummary(f"its record at byte {pos} is cut short by the footer")
        opcode, length = _RECORD_HEAD.unpack(head)
        if length > end - pos - _RECORD_HEAD.size:
            raise _BadSummary(
                f"its record at byte {pos} (opcode {opcode:#04x}) claims {length} bytes, "
                f"only {end - pos - _RECORD_HEAD.size} follow before the footer"
            )
        if opcode == _FOOTER_OPCODE:
            raise _BadSummary(f"a footer record at byte {pos} is inside it")
        pos += _RECORD_HEAD.size + length


def mismatch_warning(path: Path, reason: str) -> None:
    """Warn that the summary of ``path`` is not used (``reason``), the file is scanned."""
    warnings.warn(
        SummaryMismatchWarning(
            f"{path}: MCAP summary section not used: {reason}; read by a linear scan instead"
        ),
        stacklevel=4,
    )


def _describe(err: BaseException) -> str:
    text = str(err)
    if isinstance(err, McapError) and not text:
        return "cut short" if type(err).__name__ == "EndOfFile" else type(err).__name__
    return f"{type(err).__name__}: {text}" if text else type(err).__name__


# ---- chunks ------------------------------------------------------------------------------


class _Limited:
    """At most ``left`` bytes of ``stream`` (the compressed records of a chunk cut short)."""

    def __init__(self, stream: _Readable, left: int) -> None:
        self.stream, self.left = stream, left

    def read(self, n: int = -1) -> bytes:
        n = self.left if n < 0 else min(n, self.left)
        data = self.stream.read(n) if n > 0 else b""
        self.left -= len(data)
        return data


def _stream_decompress(compression: str, source: _Limited) -> Iterator[bytes]:
    """Decompress ``source`` in pieces of at most ``_FEED_BYTES`` output bytes.

    A source cut short simply ends the output after the last complete block.
    """
    if compression == "":
        while piece := source.read(_FEED_BYTES):
            yield piece
    elif compression == "zstd":
        import zstandard

        reader = zstandard.ZstdDecompressor().stream_reader(source, read_size=_FEED_BYTES)
        while piece := reader.read(_FEED_BYTES):
            yield piece
    elif compression == "lz4":
        try:
            import lz4.frame
        except ImportError:
            raise _Malformed("lz4 compression needs the lz4 package") from None
        decompressor = lz4.frame.LZ4FrameDecompressor()
        while not decompressor.eof:
            if decompressor.needs_input:
                data = source.read(_FEED_BYTES)
                if not data:
                    return
            else:
                data = b""
            yield decompressor.decompress(data, max_length=_FEED_BYTES)
    else:
        raise _Malformed(f"unsupported compression {compression!r}")


def _decompress(compression: str, data: bytes, uncompressed_size: int) -> bytes | bytearray:
    """The uncompressed records of a complete chunk (exactly ``uncompressed_size`` bytes).

    Stream-decompressed in pieces: output beyond ``uncompressed_size`` (at most
    :data:`MAX_CHUNK_BYTES`, checked by the header reader) stops it, whatever the
    compressed frame claims; a zstd frame that claims exactly ``uncompressed_size``
    is decompressed in one call instead (zstd allocates what the frame claims).
    """
    out: bytes | bytearray = data
    if compression == "zstd" and _zstd_content_size(data) == uncompressed_size:
        out = _zstd_whole(data, uncompressed_size)
    elif compression != "":
        buffer = bytearray()
        try:
            for piece in _stream_decompress(compression, _Limited(BytesIO(data), len(data))):
                buffer += piece
                if len(buffer) > uncompressed_size:
                    raise _Malformed(
                        f"decompresses to more than the {uncompressed_size} bytes its header says"
                    )
        except _Malformed:
            raise
        except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError, ...
            raise _Malformed(f"{compression} decompression failed ({_describe(err)})") from None
        out = buffer
    if len(out) != uncompressed_size:
        raise _Malformed(
            f"decompressed to {len(out)} bytes, the chunk header says {uncompressed_size}"
        )
    return out


def _zstd_content_size(data: bytes) -> int:
    """The content size a zstd frame header declares (-1: none, or not a frame)."""
    import zstandard

    try:
        return int(zstandard.frame_content_size(data))
    except zstandard.ZstdError:
        return -1


def _zstd_whole(data: bytes, size: int) -> bytes:
    """Decompress a zstd frame whose header declares ``size`` bytes (checked by the
    caller, so the one output buffer is the size the chunk header allows), in one call."""
    import zstandard

    try:
        out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
    except zstandard.ZstdError as err:
        raise _Malformed(f"zstd decompression failed ({_describe(err)})") from None
    return bytes(out)


#: channel id, sequence, log time, publish time: the fixed fields of a message record.
_MESSAGE_FIXED = struct.Struct("<HIQQ")


def _parse_message(data: bytes | bytearray, start: int, end: int) -> Message:
    """The message record whose body is ``data[start:end]``, read in place (one copy:
    its payload); the fields of mcap's ``Message.read``."""
    if end - start < _MESSAGE_FIXED.size:
        raise _Malformed(
            f"message record of {end - start} bytes (at least {_MESSAGE_FIXED.size} needed)"
        )
    channel_id, sequence, log_time, publish_time = _MESSAGE_FIXED.unpack_from(data, start)
    return Message(
        channel_id=channel_id,
        sequence=sequence,
        log_time=log_time,
        publish_time=publish_time,
        data=bytes(data[start + _MESSAGE_FIXED.size : end]),
    )


def _parse_body(opcode: int, body: bytes) -> Any:
    """Parse one record body with mcap's record classes; raise _Malformed on damage."""
    stream = ReadDataStream(BytesIO(body))
    try:
        if opcode == Opcode.MESSAGE:
            if len(body) < 22:
                raise _Malformed(f"message record of {len(body)} bytes (at least 22 needed)")
            return Message.read(stream, len(body))
        return _PARSED_OPCODES[opcode].read(stream)
    except _Malformed:
        raise
    except STREAM_ERRORS as err:
        name = Opcode(opcode).name.lower()
        raise _Malformed(f"malformed {name} record ({_describe(err)})") from None


def _split_records(
    data: bytes | bytearray, start: int, *, partial: bool
) -> Iterator[tuple[int, Any]]:
    """Yield ``(end, record)`` for the Schema/Channel/Message records of chunk data.

    ``end`` is the offset after the record. With ``partial`` the data may end
    inside a record: the iteration stops before it. Otherwise that is malformed.
    """
    pos, n = start, len(data)
    while pos < n:
        if n - pos < _RECORD_HEAD.size:
            if partial:
                return
            raise _Malformed(f"record at byte {pos} of the uncompressed chunk is cut short")
        opcode, length = _RECORD_HEAD.unpack_from(data, pos)
        end = pos + _RECORD_HEAD.size + length
        if end > n:
            if partial:
                return
            raise _Malformed(
                f"record at byte {pos} of the uncompressed chunk claims {length} bytes, "
                f"only {n - pos - _RECORD_HEAD.size} follow"
            )
        if opcode == Opcode.MESSAGE:
            yield end, _parse_message(data, pos + _RECORD_HEAD.size, end)
        elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL):
            yield end, _parse_body(opcode, bytes(data[pos + _RECORD_HEAD.size : end]))
        pos = end


@dataclass(frozen=True)
class _ChunkHeader:
    start_time: int
    end_time: int
    uncompressed_size: int
    uncompressed_crc: int
    compression: str
    records_length: int
    header_size: int  # bytes of the chunk body before the compressed records


def _read_chunk_header(stream: _Readable, length: int) -> _ChunkHeader | None:
    """Read a chunk body's fields up to its records; None if the file ends inside them.

    ``length`` is the chunk record's body length; fields that overrun it are malformed.
    """
    fixed = stream.read(_CHUNK_FIXED.size + 4)
    if len(fixed) < _CHUNK_FIXED.size + 4:
        return None
    start, end, usize, crc = _CHUNK_FIXED.unpack_from(fixed)
    (name_len,) = struct.unpack_from("<I", fixed, _CHUNK_FIXED.size)
    if name_len > 64:
        raise _Malformed(f"its header names a compression of {name_len} bytes")
    rest = stream.read(name_len + 8)
    if len(rest) < name_len + 8:
        return None
    try:
        compression = rest[:name_len].decode("utf-8")
    except UnicodeDecodeError:
        raise _Malformed(f"compression name {rest[:name_len]!r} is not UTF-8") from None
    (records_length,) = struct.unpack_from("<Q", rest, name_len)
    size = len(fixed) + len(rest)
    if size + records_length != length:
        raise _Malformed(
            f"its header claims {records_length} bytes of records, "
            f"the chunk record holds {length - size}"
        )
    if usize > MAX_CHUNK_BYTES:
        raise _Malformed(
            f"its header says it decompresses to {usize} bytes, beyond the limit of "
            f"{MAX_CHUNK_BYTES} (radarcli.io.mcap_scan.MAX_CHUNK_BYTES)"
        )
    if compression == "" and records_length != usize:
        raise _Malformed(
            f"it is uncompressed with {records_length} bytes of records, its header says {usize}"
        )
    return _ChunkHeader(start, end, usize, crc, compression, records_length, size)


def _chunk_records(header: _ChunkHeader, compressed: bytes) -> Iterator[Any]:
    """The records of a complete chunk, lazily; decompressed and CRC checked first."""
    data = _decompress(header.compression, compressed, header.uncompressed_size)
    del compressed
    if header.uncompressed_crc != 0:
        crc = zlib.crc32(data)
        if crc != header.uncompressed_crc:
            raise _Malformed(
                f"CRC of the uncompressed records is {crc:#010x}, "
                f"the chunk header says {header.uncompressed_crc:#010x}"
            )
    for _, record in _split_records(data, 0, partial=False):
        yield record


def _partial_chunk_records(header: _ChunkHeader, stream: _Readable, length: int) -> Iterator[Any]:
    """Stream-decompress the first ``length`` compressed bytes of a chunk cut short.

    Yields its complete records; memory holds one record plus one decompressed piece.
    """
    buffer = bytearray()
    produced = 0
    pieces = _stream_decompress(header.compression, _Limited(stream, length))
    while True:
        try:
            out = next(pieces, None)
        except _Malformed:
            raise
        except Exception as err:  # zstandard.ZstdError, lz4's RuntimeError, ...
            raise _Malformed(
                f"{header.compression} decompression failed ({_describe(err)})"
            ) from None
        if out is None:
            return
        produced += len(out)
        if produced > header.uncompressed_size:
            raise _Malformed(
                f"decompresses to more than the {header.uncompressed_size} bytes its header says"
            )
        buffer += out
        end = 0
        for end, record in _split_records(buffer, 0, partial=True):  # noqa: B007
            yield record
        del buffer[:end]  # the records before ``end`` are done


def _where(number: int | None, offset: int) -> str:
    return f"chunk at byte {offset}" if number is None else f"chunk {number} at byte {offset}"


def chunks_in_order(summary: Summary) -> list[tuple[int, ChunkIndex]]:
    """``(number, chunk_index)`` in message-time order; number = position in the file."""
    by_offset = sorted(summary.chunk_indexes, key=lambda ci: ci.chunk_start_offset)
    numbered = list(enumerate(by_offset))
    return sorted(numbered, key=lambda item: (item[1].message_start_time, item[0]))


def chunk_has_channels(chunk_index: ChunkIndex, channel_ids: set[int]) -> bool:
    """Whether the chunk may hold messages of ``channel_ids`` (True without message index)."""
    offsets = chunk_index.message_index_offsets
    return not offsets or not channel_ids.isdisjoint(offsets)


def read_chunk(
    path: Path,
    stream: IO[bytes],
    chunk_index: ChunkIndex,
    number: int | None = None,
    *,
    channels: Mapping[int, Channel] | None = None,
) -> Iterator[Any]:
    """Yield the Schema, Channel and Message records of the chunk ``chunk_index`` points to.

    The chunk is read, decompressed and CRC checked before the first record;
    records are then parsed one by one (memory: one chunk). With ``channels``
    (the summary's), a message on an unknown channel counts as damage.

    Raises
    ------
    CorruptChunkError
        The record at the offset is not a chunk, is cut short, fails to
        decompress, fails its CRC, or holds malformed records.
    """
    offset = chunk_index.chunk_start_offset
    where = _where(number, offset)
    try:
        size = _size(stream)
        stream.seek(offset)
        head = stream.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size:
            raise _Malformed(f"the file ends at byte {size}")
        opcode, length = _RECORD_HEAD.unpack(head)
        if opcode != Opcode.CHUNK:
            raise _Malformed(f"the record there has opcode {opcode:#04x}, not a chunk (0x06)")
        body_end = offset + _RECORD_HEAD.size + length
        if body_end > size:
            raise _Malformed(f"it claims {length} bytes, the file ends at byte {size}")
        header = _read_chunk_header(stream, length)
        if header is None:
            raise _Malformed(f"the file ends at byte {size}")
        known = None if channels is None else set(channels)
        for record in _chunk_records(header, stream.read(header.records_length)):
            if known is not None:
                if isinstance(record, Channel):
                    known.add(record.id)
                elif isinstance(record, Message) and record.channel_id not in known:
                    raise _Malformed(f"a message on unknown channel id {record.channel_id}")
            yield record
    except _Malformed as err:
        raise CorruptChunkError(path, where, str(err)) from None


def count_chunk_messages(stream: IO[bytes], chunk_index: ChunkIndex, channel_id: int) -> int | None:
    """Messages of ``channel_id`` in a chunk, from its message index (None if unknown)."""
    offsets = chunk_index.message_index_offsets
    if not offsets:
        return None
    if channel_id not in offsets:
        return 0
    try:
        stream.seek(offsets[channel_id])
        head = stream.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size:
            return None
        opcode, length = _RECORD_HEAD.unpack(head)
        if opcode != Opcode.MESSAGE_INDEX or length > chunk_index.message_index_length:
            return None
        body = stream.read(length)
        index = MessageIndex.read(ReadDataStream(BytesIO(body)))
    except (McapError, struct.error, ValueError, KeyError, IndexError, OSError):
        return None
    return len(index.records) if index.channel_id == channel_id else None


# ---- linear pass -------------------------------------------------------------------------


@dataclass
class ScanResult:
    """What a linear pass over a (possibly truncated) MCAP file found.

    Attributes
    ----------
    channels : dict[int, Channel]
        Channel records by id.
    schemas : dict[int, Schema]
        Schema records by id.
    message_counts : dict[str, int]
        Complete messages per topic.
    first_messages : dict[str, Message]
        The first message of every topic.
    metadata : list[Metadata]
        Metadata records in file order.
    start_time_ns, end_time_ns : int | None
        Smallest and largest message log time.
    complete : bool
        True when the footer and the closing magic were read (file intact).
    cut_short : bool
        True when the file ended inside a record or before the closing magic.
    partial_chunk_messages : int
        Messages recovered from a chunk cut short by the end of the file.
    data_end : bool
        True when the pass ended at the DataEnd record (``until_data_end``).
    overlong_at : int or None
        Byte offset of a record whose length runs past the end of the file (the pass
        stopped there: a cut file, or a damaged length field in a whole one).
    """

    channels: dict[int, Channel] = field(default_factory=dict)
    schemas: dict[int, Schema] = field(default_factory=dict)
    message_counts: dict[str, int] = field(default_factory=dict)
    first_messages: dict[str, Message] = field(default_factory=dict)
    metadata: list[Metadata] = field(default_factory=list)
    start_time_ns: int | None = None
    end_time_ns: int | None = None
    complete: bool = False
    cut_short: bool = False
    partial_chunk_messages: int = 0
    data_end: bool = False
    overlong_at: int | None = None


class _Linear:
    """Sequential reads of the data section with its running CRC."""

    def __init__(self, stream: IO[bytes], size: int) -> None:
        self.stream, self.size = stream, size
        self.pos = stream.tell()
        self.crc = zlib.crc32(MCAP_MAGIC)  # the data section CRC covers the leading magic

    def read(self, n: int) -> bytes:
        data = self.stream.read(n)
        self.pos += len(data)
        self.crc = zlib.crc32(data, self.crc)
        return data

    def skip(self, n: int) -> bool:
        """Read past ``n`` bytes (constant memory); False if the file ends first."""
        while n > 0:
            data = self.read(min(n, _SKIP_BYTES))
            if not data:
                return False
            n -= len(data)
        return True

    def skip_zeros(self) -> bool:
        """Read past zero bytes in 1 MiB reads; True if a non-zero byte follows (next to read)."""
        while True:
            block = self.stream.read(_SKIP_BYTES)
            if not block:
                return False
            rest = block.lstrip(b"\0")
            zeros = len(block) - len(rest)
            self.crc = zlib.crc32(memoryview(block)[:zeros], self.crc)
            self.pos += zeros
            if rest:
                self.stream.seek(self.pos)
                return True


def iter_records(
    path: Path,
    stream: IO[bytes],
    result: ScanResult | None = None,
    *,
    until_data_end: bool = False,
) -> Iterator[Any]:
    """Yield the complete records of ``stream`` from its start, stopping at a cut-off end.

    With ``until_data_end`` the iteration ends after the DataEnd record (the
    summary section, not trusted, is not read), which counts as complete.

    Records inside chunks are yielded one by one (one chunk in memory at a time).
    Only Schema, Channel, Message, Metadata, DataEnd and Footer records are
    yielded. The iteration ends without error at the end of the last complete
    record, setting ``result.cut_short`` when the file ended inside a record or
    before the closing magic; a chunk cut short is stream-decompressed and its
    complete messages are yielded (counted in ``result.partial_chunk_messages``).

    Raises
    ------
    CorruptChunkError
        A chunk fails to decompress, fails its CRC or holds malformed records.
    RecordingError
        Any other damage (malformed record, data section CRC mismatch).
    """
    size = _size(stream)
    stream.seek(0)
    if stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
        raise RecordingError(f"{path}: not an MCAP file")
    lin = _Linear(stream, size)
    number = 0  # chunks seen
    while True:
        start = lin.pos
        crc_before = lin.crc
        head = lin.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size:
            return _cut(result)
        if head == bytes(_RECORD_HEAD.size):  # zeros, not a record: a zero-filled tail?
            if not lin.skip_zeros():
                return _cut(result)
            raise RecordingError(
                f"{path}: corrupt MCAP data: {lin.pos - start} zero bytes at byte {start} "
                "(not a record)"
            )
        opcode, length = _RECORD_HEAD.unpack(head)
        if opcode == Opcode.CHUNK:
            number += 1
            if (yield from _chunk_at(path, lin, length, _where(number - 1, start), result)):
                return None
        elif (yield from _record_at(path, lin, opcode, length, start, crc_before, result,
                                    until_data_end)):  # fmt: skip
            return None


def _cut(result: ScanResult | None) -> None:
    """Note in ``result`` that the file ended inside a record or before its closing magic."""
    if result is not None:
        result.cut_short = True


def _chunk_at(
    path: Path, lin: _Linear, length: int, where: str, result: ScanResult | None
) -> Generator[Any, None, bool]:
    """:func:`iter_records` for the chunk record of ``length`` bytes whose body ``lin`` is at:
    yield its records; True when the iteration ends (the file ends in or right after it)."""
    size = lin.size
    try:
        header = _read_chunk_header(lin, length)
        if header is None:
            _cut(result)
            return True
        if header.records_length > size - lin.pos:  # cut inside the chunk
            _cut(result)
            for record in _partial_chunk_records(header, lin, size - lin.pos):
                if isinstance(record, Message) and result is not None:
                    result.partial_chunk_messages += 1
                yield record
            return True
        yield from _chunk_records(header, lin.read(header.records_length))
    except _Malformed as err:
        raise CorruptChunkError(path, where, str(err)) from None
    if not lin.skip(length - header.header_size - header.records_length):
        _cut(result)
        return True
    return False


def _record_at(
    path: Path,
    lin: _Linear,
    opcode: int,
    length: int,
    start: int,
    crc_before: int,
    result: ScanResult | None,
    until_data_end: bool,
) -> Generator[Any, None, bool]:
    """:func:`iter_records` for a record other than a chunk (``crc_before``: the data
    section's CRC before it); True when the iteration ends."""
    if length > lin.size - lin.pos:
        lin.skip(lin.size - lin.pos)
        _cut(result)
        if result is not None:
            result.overlong_at = start
        return True
    if not (opcode == Opcode.MESSAGE or opcode in _PARSED_OPCODES):
        if lin.skip(length):
            return False
        _cut(result)
        return True
    if length > MAX_RECORD_BYTES:
        raise RecordingError(
            f"{path}: corrupt MCAP data at byte {start}: a record of {length} bytes "
            f"(opcode {opcode:#04x}), beyond the limit of {MAX_RECORD_BYTES} "
            "(radarcli.io.mcap_scan.MAX_RECORD_BYTES)"
        )
    try:
        record = _parse_body(opcode, lin.read(length))
    except _Malformed as err:
        raise RecordingError(f"{path}: corrupt MCAP data at byte {start}: {err}") from None
    if isinstance(record, DataEnd) and record.data_section_crc not in (0, crc_before):
        raise RecordingError(
            f"{path}: corrupt MCAP data: data section CRC is {crc_before:#010x}, "
            f"the data end record at byte {start} says {record.data_section_crc:#010x}"
        )
    yield record
    if isinstance(record, Footer):
        if lin.stream.read(len(MCAP_MAGIC)) != MCAP_MAGIC:
            _cut(result)
        return True
    if isinstance(record, DataEnd) and until_data_end:
        if result is not None:
            result.data_end = True
        return True
    return False


def scan(path: Path, stream: IO[bytes], *, until_data_end: bool = False) -> ScanResult:
    """One linear pass over ``stream``: channels, counts, first messages, metadata.

    ``until_data_end``: see :func:`iter_records` (for a finished file whose summary is not used).
    """
    result = ScanResult()
    footer = False
    for record in iter_records(path, stream, result, until_data_end=until_data_end):
        if isinstance(record, Schema):
            result.schemas[record.id] = record
        elif isinstance(record, Channel):
            result.channels[record.id] = record
        elif isinstance(record, Metadata):
            result.metadata.append(record)
        elif isinstance(record, Footer):
            footer = True
        elif isinstance(record, Message):
            channel = result.channels.get(record.channel_id)
            if channel is None:
                raise RecordingError(
                    f"{path}: message on channel id {record.channel_id} before its channel record"
                )
            topic = channel.topic
            result.message_counts[topic] = result.message_counts.get(topic, 0) + 1
            result.first_messages.setdefault(topic, record)
            t = record.log_time
            result.start_time_ns = (
                t if result.start_time_ns is None else min(t, result.start_time_ns)
            )
            result.end_time_ns = t if result.end_time_ns is None else max(t, result.end_time_ns)
    result.complete = (footer or result.data_end) and not result.cut_short
    return result


def iter_topic_messages(
    path: Path, stream: IO[bytes], topics: set[str]
) -> Iterator[tuple[str, Message]]:
    """Yield ``(topic, message)`` in file order from a linear pass (the summary is not read)."""
    channels: dict[int, Channel] = {}
    for record in iter_records(path, stream, until_data_end=True):
        if isinstance(record, Channel):
            channels[record.id] = record
        elif isinstance(record, Message):
            channel = channels.get(record.channel_id)
            if channel is not None and channel.topic in topics:
                yield channel.topic, record


# ---- summary verification ----------------------------------------------------------------


@dataclass
class _DataLayout:
    """The top-level records of a data section, found by hopping from record to record."""

    #: offset -> (record size, header; None when damaged: left to read_chunk to report)
    chunks: dict[int, tuple[int, _ChunkHeader | None]] = field(default_factory=dict)
    message_indexes: dict[int, tuple[int, int]] = field(default_factory=dict)  # -> (id, count)
    metadata: dict[int, int] = field(default_factory=dict)  # offset -> record size


def _walk_data(stream: IO[bytes], end: int) -> _DataLayout:
    """Hop over the data section's records (9 bytes read per record, chunk headers parsed)."""
    layout = _DataLayout()
    pos = len(MCAP_MAGIC)
    while pos < end:
        stream.seek(pos)
        head = stream.read(_RECORD_HEAD.size)
        if len(head) < _RECORD_HEAD.size or pos + _RECORD_HEAD.size > end:
            raise _BadSummary(f"the data section's record at byte {pos} is cut short")
        if head == bytes(_RECORD_HEAD.size):
            raise _BadSummary(f"the data section has zero bytes at byte {pos} (not a record)")
        opcode, length = _RECORD_HEAD.unpack(head)
        if length > end - pos - _RECORD_HEAD.size:
            raise _BadSummary(
                f"the record at byte {pos} (opcode {opcode:#04x}) claims {length} bytes, beyond "
                f"the data section (it ends at byte {end})"
            )
        if opcode == Opcode.CHUNK:
            try:
                header = _read_chunk_header(stream, length)
            except _Malformed:
                header = None  # a damaged chunk, not a summary problem: reading skips it
            layout.chunks[pos] = (_RECORD_HEAD.size + length, header)
        elif opcode == Opcode.MESSAGE_INDEX:
            body = stream.read(6)
            if length < 6 or len(body) < 6:
                raise _BadSummary(f"the message index at byte {pos} is cut short")
            channel_id, records = struct.unpack("<HI", body)
            if records != length - 6 or records % 16:
                raise _BadSummary(
                    f"the message index at byte {pos} holds {records} bytes of entries "
                    f"in a record of {length}"
                )
            layout.message_indexes[pos] = (channel_id, records // 16)
        elif opcode == Opcode.METADATA:
            layout.metadata[pos] = _RECORD_HEAD.size + length
        elif opcode == Opcode.DATA_END:
            break
        pos += _RECORD_HEAD.size + length
    return layout


def verify_summary(stream: IO[bytes], summary: Summary, data_end: int) -> tuple[str | None, bool]:
    """Check ``summary`` against the data section (bytes up to ``data_end``).

    Returns
    -------
    problem : str or None
        What disagrees (None: nothing).
    counts_verified : bool
        Whether the Statistics message counts were checked against message
        indexes (False when a chunk has none).
    """
    try:
        return None, _verify(stream, summary, data_end)
    except _BadSummary as err:
        return str(err), False


def _verify(stream: IO[bytes], summary: Summary, data_end: int) -> bool:
    """True when the summary indexes the data section exactly (a linear walk of it);
    False when it cannot say (no statistics, or chunks without message indexes).
    Raises _BadSummary for an index that contradicts the data."""
    layout = _walk_data(stream, data_end)
    indexed = _verify_chunk_indexes(summary, layout)
    for mi in summary.metadata_indexes:
        if layout.metadata.get(mi.offset) != mi.length:
            raise _BadSummary(
                f"metadata index {mi.name!r} points at byte {mi.offset}, where no "
                f"metadata record of {mi.length} bytes starts"
            )
    return _verify_statistics(summary, indexed)


@dataclass
class _Indexed:
    """What the chunk indexes say: messages per channel and the span of each chunk with
    messages (``complete``: every chunk index lists its message indexes)."""

    complete: bool = True
    counts: dict[int, int] = field(default_factory=dict)
    starts: list[int] = field(default_factory=list)
    ends: list[int] = field(default_factory=list)


def _verify_chunk_indexes(summary: Summary, layout: _DataLayout) -> _Indexed:
    out = _Indexed()
    seen: set[int] = set()
    for number, ci in enumerate(sorted(summary.chunk_indexes, key=lambda c: c.chunk_start_offset)):
        at = ci.chunk_start_offset
        name = f"chunk index {number} (byte {at})"
        if at in seen:
            raise _BadSummary(f"two chunk indexes point at the chunk at byte {at}")
        seen.add(at)
        if at not in layout.chunks:
            raise _BadSummary(f"{name} points where no chunk record starts")
        _verify_chunk_fields(name, ci, *layout.chunks[at])
        if not ci.message_index_offsets:
            out.complete = False
        chunk_messages = 0
        for cid, offset in ci.message_index_offsets.items():
            entry = layout.message_indexes.get(offset)
            if entry is None or entry[0] != cid:
                raise _BadSummary(
                    f"{name} points at a message index of channel {cid} at byte {offset}, "
                    "where there is none"
                )
            if cid not in summary.channels:
                raise _BadSummary(f"{name} has messages on channel {cid}, which it does not list")
            out.counts[cid] = out.counts.get(cid, 0) + entry[1]
            chunk_messages += entry[1]
        if chunk_messages:
            out.starts.append(ci.message_start_time)
            out.ends.append(ci.message_end_time)
    unindexed = sorted(set(layout.chunks) - seen)
    if unindexed:
        raise _BadSummary(f"the chunk at byte {unindexed[0]} is not in its chunk indexes")
    return out


def _verify_chunk_fields(name: str, ci: Any, record_size: int, header: Any) -> None:
    fields: list[tuple[str, object, object]] = [("chunk_length", ci.chunk_length, record_size)]
    if header is not None:
        fields += [
            ("compression", ci.compression, header.compression),
            ("compressed_size", ci.compressed_size, header.records_length),
            ("uncompressed_size", ci.uncompressed_size, header.uncompressed_size),
            ("message_start_time", ci.message_start_time, header.start_time),
            ("message_end_time", ci.message_end_time, header.end_time),
        ]
    for what, indexed, actual in fields:
        if indexed != actual:
            raise _BadSummary(f"{name} says {what} = {indexed!r}, the chunk has {actual!r}")


def _verify_statistics(summary: Summary, indexed: _Indexed) -> bool:
    stats = summary.statistics
    if stats is None:
        return False
    if stats.chunk_count != len(summary.chunk_indexes):
        raise _BadSummary(
            f"its statistics count {stats.chunk_count} chunks, it indexes "
            f"{len(summary.chunk_indexes)}"
        )
    unknown = sorted(set(stats.channel_message_counts) - set(summary.channels))
    if unknown:
        raise _BadSummary(f"its statistics count messages on unknown channel {unknown[0]}")
    total = sum(stats.channel_message_counts.values())
    if stats.message_count != total:
        raise _BadSummary(
            f"its statistics count {stats.message_count} messages, {total} over the channels"
        )
    if not indexed.complete:
        return False
    for cid in sorted(summary.channels):
        said, counted = stats.channel_message_counts.get(cid, 0), indexed.counts.get(cid, 0)
        if said != counted:
            topic = summary.channels[cid].topic
            raise _BadSummary(
                f"its statistics count {said} messages on {topic}, its message indexes {counted}"
            )
    # (every message counted above is in a chunk with messages, so the span exists)
    span = (min(indexed.starts, default=0), max(indexed.ends, default=0))
    if total and (stats.message_start_time, stats.message_end_time) != span:
        raise _BadSummary(
            f"its statistics span {stats.message_start_time}..{stats.message_end_time} ns, "
            f"its chunks {span[0]}..{span[1]} ns"
        )
    return True


# ---- overview ----------------------------------------------------------------------------


@dataclass
class McapOverview:
    """What an MCAP file holds, from its summary section or a linear pass.

    Attributes
    ----------
    path : Path
    size_bytes : int
    summary : Summary or None
        The summary section when it indexes the file (statistics and chunk
        indexes); None when the file was scanned linearly.
    channels : dict[int, Channel]
    schemas : dict[int, Schema]
    message_counts : dict[str, int]
        Messages per topic (0 for a channel without any; complete ones when scanned).
    start_time_ns, end_time_ns : int or None
        First and last message log time (None without messages).
    metadata : list[Metadata]
    truncated : bool
        True when the file ends before its footer and closing magic.
    first_messages : dict[str, Message]
        First message per topic (scanned files only; see :func:`first_message`).
    partial_chunk_messages : int
        Messages recovered from a chunk cut short (scanned files only).
    counts_verified : bool
        False when ``message_counts`` come from a summary that could not be checked
        against message indexes (a writer that wrote none); True when scanned.
    first_read : dict[str, Message]
        Indexed files: the first messages :func:`first_message` found in the chunk
        it read, for topics no earlier chunk holds (so the next call reads none).
    damaged_at : int or None
        Scanned files that end with their footer and closing magic (whole files): the
        byte of a record whose length field runs past the end, where the scan stopped;
        the file is then damaged there, not cut short.
    """

    path: Path
    size_bytes: int
    summary: Summary | None
    channels: dict[int, Channel]
    schemas: dict[int, Schema]
    message_counts: dict[str, int]
    start_time_ns: int | None
    end_time_ns: int | None
    metadata: list[Metadata]
    truncated: bool
    first_messages: dict[str, Message] = field(default_factory=dict)
    partial_chunk_messages: int = 0
    counts_verified: bool = True
    first_read: dict[str, Message] = field(default_factory=dict, repr=False)
    damaged_at: int | None = None

    @property
    def topics(self) -> set[str]:
        """Topics of the file's channels."""
        return {c.topic for c in self.channels.values()}

    def schema_name(self, topic: str) -> str:
        """Schema name of the channel ``topic`` ("" without schema)."""
        for channel in self.channels.values():
            if channel.topic == topic:
                schema = self.schemas.get(channel.schema_id)
                return "" if schema is None else schema.name
        raise KeyError(topic)


def overview(path: Path) -> McapOverview:
    """Read the summary (or, without one, scan the file once) of the MCAP file ``path``.

    Raises
    ------
    RecordingError
        Missing, unreadable, empty or non-MCAP file; unreadable summary; corrupt
        data found by the linear pass.
    """
    with open_binary(path) as stream:
        size = check_magic(path, stream)
        found = read_summary(path, stream, size)
        summary, verified, until_data_end = None, True, False
        if found is not None and found[0].statistics is not None and found[0].chunk_indexes:
            problem, verified = verify_summary(stream, *found)
            if problem is None:
                summary = found[0]
            else:
                mismatch_warning(path, problem)
                until_data_end = True
        elif found is None and _has_footer(stream, size):
            until_data_end = True  # the summary was unreadable (warned)
        if summary is not None and summary.statistics is not None:
            stats = summary.statistics
            counts = {c.topic: 0 for c in summary.channels.values()}
            for cid, n in stats.channel_message_counts.items():
                if cid in summary.channels:
                    counts[summary.channels[cid].topic] = n
            metadata = _indexed_metadata(path, stream, summary)
            has_msgs = stats.message_count > 0
            return McapOverview(
                path=path,
                size_bytes=size,
                summary=summary,
                channels=dict(summary.channels),
                schemas=dict(summary.schemas),
                message_counts=counts,
                start_time_ns=stats.message_start_time if has_msgs else None,
                end_time_ns=stats.message_end_time if has_msgs else None,
                metadata=metadata,
                truncated=False,
                counts_verified=verified,
            )
        result = scan(path, stream, until_data_end=until_data_end)
        whole = result.overlong_at is not None and _has_footer(stream, size)
    counts = {c.topic: 0 for c in result.channels.values()}
    counts.update(result.message_counts)
    return McapOverview(
        path=path,
        size_bytes=size,
        summary=None,
        channels=result.channels,
        schemas=result.schemas,
        message_counts=counts,
        start_time_ns=result.start_time_ns,
        end_time_ns=result.end_time_ns,
        metadata=result.metadata,
        truncated=not result.complete,
        first_messages=result.first_messages,
        partial_chunk_messages=result.partial_chunk_messages,
        damaged_at=result.overlong_at if whole else None,
    )


def _indexed_metadata(path: Path, stream: IO[bytes], summary: Summary) -> list[Metadata]:
    """The metadata records the (verified) summary indexes, in index order.

    What mcap's ``SeekingReader.iter_metadata`` reads, without parsing the summary again.
    """
    out = []
    for mi in summary.metadata_indexes:
        if mi.length > _RECORD_HEAD.size + MAX_RECORD_BYTES:
            raise RecordingError(
                f"{path}: the metadata record at byte {mi.offset} has {mi.length} bytes, beyond "
                f"the limit of {MAX_RECORD_BYTES} (radarcli.io.mcap_scan.MAX_RECORD_BYTES)"
            )
        stream.seek(mi.offset)
        record = stream.read(mi.length)
        try:
            if len(record) < _RECORD_HEAD.size or record[0] != Opcode.METADATA:
                raise _Malformed(f"no metadata record at byte {mi.offset}")
            out.append(_parse_body(Opcode.METADATA, record[_RECORD_HEAD.size :]))
        except _Malformed as err:
            raise RecordingError(f"{path}: a metadata record is unreadable ({err})") from None
    return out


def first_message(view: McapOverview, topic: str) -> Message | None:
    """The first message on ``topic`` (None if there is none).

    For an indexed file this reads the chunks that hold ``topic``, in time order,
    until one has it.

    Raises
    ------
    RecordingError
        When a chunk that may hold it is corrupt (naming ``topic``, the chunk and why).
    """
    if view.summary is None:
        return view.first_messages.get(topic)
    if topic in view.first_read:
        return view.first_read[topic]
    ids = {cid for cid, c in view.channels.items() if c.topic == topic}
    if not ids:
        return None
    order = chunks_in_order(view.summary)
    with open_binary(view.path) as stream:
        for position, (number, ci) in enumerate(order):
            if not chunk_has_channels(ci, ids):
                continue
            try:
                records = read_chunk(view.path, stream, ci, number, channels=view.channels)
                for record in records:
                    if isinstance(record, Message) and record.channel_id in ids:
                        view.first_read[topic] = record
                        _note_first_messages(view, order, position, records)
                        return record
            except CorruptChunkError as err:
                raise RecordingError(
                    f"{view.path}: cannot read {topic}: {err.where} is corrupt: {err.reason}"
                ) from None
    return None


def _note_first_messages(
    view: McapOverview, order: list[tuple[int, ChunkIndex]], position: int, rest: Iterator[Any]
) -> None:
    """Keep in ``view.first_read`` the first message of every topic in the ``rest`` of
    the records of the chunk at ``position`` of ``order`` that no earlier chunk may
    hold: what :func:`first_message` would read again for it. A damaged record
    further on ends this (``first_message`` then reads the chunk again)."""
    earlier = [ci for _, ci in order[:position]]
    wanted: dict[int, str] = {}
    for cid, channel in view.channels.items():
        if channel.topic in view.first_read:
            continue
        ids = {i for i, c in view.channels.items() if c.topic == channel.topic}
        if not any(chunk_has_channels(ci, ids) for ci in earlier):
            wanted[cid] = channel.topic
    try:
        for record in rest:
            if isinstance(record, Message) and record.channel_id in wanted:
                view.first_read.setdefault(wanted[record.channel_id], record)
    except CorruptChunkError:
        pass
