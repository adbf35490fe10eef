"""McapWriter: what both mcap readers read back, consistent indexes, and mcap's own bytes."""

from __future__ import annotations

import io
import struct
import zlib
from collections.abc import Callable
from pathlib import Path
from typing import Any

import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.reader import NonSeekingReader, SeekingReader, make_reader
from mcap.records import Chunk, Footer, Message, MessageIndex, Metadata, SummaryOffset
from mcap.stream_reader import StreamReader
from mcap.writer import CompressionType, Writer

from radarcli.io.mcap_writer import MCAP_MAGIC, McapWriter

_HEAD = struct.Struct("<BQ")


def _payload(i: int) -> bytes:
    """Message ``i``'s data: sizes from 0 bytes to a few kB, partly compressible."""
    return (b"%d," % i) * (i % 7) * 50 + bytes(range(i % 256))


def _fill(w: Any, messages: int) -> list[tuple[int, int, bytes, int]]:
    """Write a small file through ``w`` (McapWriter or mcap's Writer).

    Returns what was added: (channel id, log time ns, data, sequence) in order.
    """
    w.start(profile="test", library="tests")
    s1 = w.register_schema(name="a.Point", encoding="jsonschema", data=b'{"type":"object"}')
    s2 = w.register_schema(name="b.Blob", encoding="", data=b"")
    channels = [
        w.register_channel(topic="/a", message_encoding="json", schema_id=s1),
        w.register_channel(
            topic="/b", message_encoding="json", schema_id=s2, metadata={"k": "v", "kk": "é"}
        ),
        w.register_channel(topic="/none", message_encoding="raw", schema_id=0),
    ]
    w.add_metadata("first", {"x": "1", "y": "two"})
    w.add_attachment(0, 5, "scene.toml", "application/toml", b'name = "x"\n')
    added = []
    for i in range(messages):
        ch = channels[0] if i % 3 == 0 else channels[1 + i % 2]
        t = 1_000_000 * (i // 2) + 7  # pairs share a time
        added.append((ch, t, _payload(i), i))
        w.add_message(channel_id=ch, log_time=t, data=_payload(i), publish_time=t + 1, sequence=i)
        if i == messages // 2:
            w.add_metadata("middle", {})
            w.add_attachment(123, t, "blob.bin", "application/octet-stream", bytes(range(256)) * 3)
    w.finish()
    return added


def _ours(messages: int, chunk_size_bytes: int, zstd_level: int = 1) -> bytes:
    buf = io.BytesIO()
    _fill(McapWriter(buf, chunk_size_bytes=chunk_size_bytes, zstd_level=zstd_level), messages)
    return buf.getvalue()


def _mcaps(messages: int, chunk_size_bytes: int) -> bytes:
    buf = io.BytesIO()
    _fill(Writer(buf, chunk_size=chunk_size_bytes, compression=CompressionType.ZSTD), messages)
    return buf.getvalue()


@pytest.mark.parametrize(
    ("messages", "chunk_size_bytes"),
    [(0, 1024), (1, 1024), (40, 1024), (40, 1 << 20), (60, 1)],
)
def test_equals_the_mcap_library_at_level_3(messages: int, chunk_size_bytes: int) -> None:
    """Same records, same order, same indexes: at mcap's zstd level, the same bytes."""
    ours = _ours(messages, chunk_size_bytes, zstd_level=3)
    assert ours == _mcaps(messages, chunk_size_bytes)


def _messages(reader: Any) -> list[tuple[int, int, bytes, int]]:
    got = []
    for schema, channel, message in reader.iter_messages():
        assert message.channel_id == channel.id
        assert message.publish_time == message.log_time + 1
        if channel.schema_id:
            assert schema is not None and schema.id == channel.schema_id
        got.append((channel.id, message.log_time, message.data, message.sequence))
    return got


def _metadata(reader: Any) -> dict[str, dict[str, str]]:
    return {m.name: m.metadata for m in reader.iter_metadata()}


@pytest.mark.parametrize("messages", [0, 1, 40])
def test_round_trip_through_both_readers(tmp_path: Path, messages: int) -> None:
    path = tmp_path / "f.mcap"
    with open(path, "wb") as f:
        added = _fill(McapWriter(f, chunk_size_bytes=2000), messages)
    expected_meta = {"first": {"x": "1", "y": "two"}}
    if messages:
        expected_meta["middle"] = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True)
        assert isinstance(reader, SeekingReader)
        assert reader.get_header().profile == "test"
        assert reader.get_header().library == "tests"
        assert _messages(reader) == added
        assert _metadata(reader) == expected_meta
        summary = reader.get_summary()
    assert summary is not None
    assert {s.id: (s.name, s.encoding, s.data) for s in summary.schemas.values()} == {
        1: ("a.Point", "jsonschema", b'{"type":"object"}'),
        2: ("b.Blob", "", b""),
    }
    assert {c.id: (c.topic, c.schema_id, c.metadata) for c in summary.channels.values()} == {
        1: ("/a", 1, {}),
        2: ("/b", 2, {"k": "v", "kk": "é"}),
        3: ("/none", 0, {}),
    }
    stats = summary.statistics
    assert stats is not None
    assert stats.message_count == messages
    assert (stats.schema_count, stats.channel_count) == (2, 3)
    assert (stats.metadata_count, stats.attachment_count) == (
        len(expected_meta),
        len(expected_meta),
    )
    with open(path, "rb") as f:
        attachments = list(make_reader(f, validate_crcs=True).iter_attachments())
    assert [(a.name, a.media_type, a.create_time) for a in attachments] == [
        ("scene.toml", "application/toml", 0),
        ("blob.bin", "application/octet-stream", 123),
    ][: len(expected_meta)]
    assert attachments[0].data == b'name = "x"\n' and attachments[0].log_time == 5
    assert stats.chunk_count == len(summary.chunk_indexes)
    assert stats.channel_message_counts == {
        ch: n for ch in (1, 2, 3) if (n := sum(1 for a in added if a[0] == ch))
    }
    if messages:
        assert stats.message_start_time == added[0][1]
        assert stats.message_end_time == added[-1][1]
    # 40 messages fill several chunks of 2000 bytes; no message, no chunk
    assert (stats.chunk_count > 1) if messages == 40 else (stats.chunk_count == messages)
    # A non-seeking reader answers one query per pass over the file.
    with open(path, "rb") as f:
        assert _messages(NonSeekingReader(f, validate_crcs=True)) == added
    with open(path, "rb") as f:
        assert _metadata(NonSeekingReader(f, validate_crcs=True)) == expected_meta
    with open(path, "rb") as f:
        streamed = NonSeekingReader(f, validate_crcs=True).get_summary()
    assert streamed is not None and streamed.statistics == stats


def _record_at(data: bytes, offset: int) -> tuple[int, bytes]:
    opcode, length = _HEAD.unpack_from(data, offset)
    return opcode, data[offset + 9 : offset + 9 + length]


def _parse(cls: Any, body: bytes) -> Any:
    return cls.read(ReadDataStream(io.BytesIO(body)))


def test_indexes_point_at_their_records() -> None:
    """Chunk, message, metadata indexes and summary offsets match the records they name."""
    data = _ours(60, chunk_size_bytes=3000)
    assert data[:8] == data[-8:] == MCAP_MAGIC
    footer = _parse(Footer, _record_at(data, len(data) - 8 - 29)[1])
    reader = SeekingReader(io.BytesIO(data))
    summary = reader.get_summary()
    assert summary is not None
    # summary CRC: the summary section plus the footer up to its crc field
    crc = zlib.crc32(data[footer.summary_start : len(data) - 8 - 4])
    assert footer.summary_crc == crc
    seen_messages = 0
    for chunk_index in summary.chunk_indexes:
        opcode, body = _record_at(data, chunk_index.chunk_start_offset)
        assert opcode == 0x06 and 9 + len(body) == chunk_index.chunk_length
        chunk = _parse(Chunk, body)
        assert chunk.compression == chunk_index.compression == "zstd"
        assert len(chunk.data) == chunk_index.compressed_size
        records = zstandard.ZstdDecompressor().decompress(chunk.data)
        assert len(records) == chunk.uncompressed_size == chunk_index.uncompressed_size
        assert zlib.crc32(records) == chunk.uncompressed_crc
        assert chunk.message_start_time == chunk_index.message_start_time
        assert chunk.message_end_time == chunk_index.message_end_time
        index_end = chunk_index.chunk_start_offset + chunk_index.chunk_length
        assert min(chunk_index.message_index_offsets.values()) == index_end
        length = 0
        times = []
        for channel_id, offset in chunk_index.message_index_offsets.items():
            opcode, body = _record_at(data, offset)
            assert opcode == 0x07
            length += 9 + len(body)
            index = _parse(MessageIndex, body)
            assert index.channel_id == channel_id and index.records
            for log_time, at in index.records:
                op, msg_body = _record_at(records, at)
                assert op == 0x05
                msg = Message.read(ReadDataStream(io.BytesIO(msg_body)), len(msg_body))
                assert (msg.channel_id, msg.log_time) == (channel_id, log_time)
                times.append(log_time)
                seen_messages += 1
        assert length == chunk_index.message_index_length
        assert min(times) == chunk.message_start_time
        assert max(times) == chunk.message_end_time
    assert seen_messages == 60
    names = []
    for metadata_index in summary.metadata_indexes:
        opcode, body = _record_at(data, metadata_index.offset)
        assert opcode == 0x0C and 9 + len(body) == metadata_index.length
        assert _parse(Metadata, body).name == metadata_index.name
        names.append(metadata_index.name)
    assert names == ["first", "middle"]
    # Summary offsets: one per group, each spanning exactly the records of its opcode.
    groups = []
    at = footer.summary_offset_start
    while at < len(data) - 8 - 29:
        opcode, body = _record_at(data, at)
        assert opcode == 0x0E
        groups.append(_parse(SummaryOffset, body))
        at += 9 + len(body)
    assert [g.group_opcode for g in groups] == [0x03, 0x04, 0x0B, 0x08, 0x0A, 0x0D]
    assert groups[0].group_start == footer.summary_start
    for group in groups:
        at, end = group.group_start, group.group_start + group.group_length
        while at < end:
            opcode, body = _record_at(data, at)
            assert opcode == group.group_opcode
            at += 9 + len(body)
        assert at == end


def test_chunks_keep_whole_messages_and_the_size_limit() -> None:
    """A chunk closes once its records exceed chunk_size_bytes, never splitting a message."""
    size = 5000
    data = _ours(80, chunk_size_bytes=size)
    summary = SeekingReader(io.BytesIO(data)).get_summary()
    assert summary is not None
    sizes = [c.uncompressed_size for c in summary.chunk_indexes]
    assert len(sizes) > 3
    biggest_record = 31 + max(len(_payload(i)) for i in range(80))
    assert all(s <= size + biggest_record for s in sizes)
    assert all(s > size for s in sizes[:-1])


def test_deterministic_bytes() -> None:
    assert _ours(40, 2000) == _ours(40, 2000)


def test_message_in_pieces_equals_it_whole() -> None:
    """A payload given as pieces is written as their concatenation, sizes and indexes too."""
    files = []
    for split in (False, True):
        buf = io.BytesIO()
        w = McapWriter(buf, chunk_size_bytes=3000)
        w.start()
        ch = w.register_channel(topic="/p", message_encoding="json", schema_id=0)
        for i in range(30):
            data = _payload(i)
            k = len(data) // 3
            pieces = (data[:k], b"", data[k : 2 * k], data[2 * k :]) if split else data
            w.add_message(channel_id=ch, log_time=i, data=pieces, publish_time=i, sequence=i)
        w.finish()
        files.append(buf.getvalue())
    assert files[0] == files[1]
    messages = [m.data for _, _, m in make_reader(io.BytesIO(files[1])).iter_messages()]
    assert messages == [_payload(i) for i in range(30)]


def test_level_changes_only_the_compressed_bytes() -> None:
    """Level 1 and 19 compress differently, yet read back to the same messages."""
    fast, small = _ours(40, 1 << 20, zstd_level=1), _ours(40, 1 << 20, zstd_level=19)
    assert fast != small
    assert len(small) < len(fast)
    a, b = (
        [m.data for _, _, m in make_reader(io.BytesIO(f)).iter_messages()] for f in (fast, small)
    )
    assert a == b and len(a) == 40


def test_empty_file_is_complete() -> None:
    """No messages: no chunk, the schemas and channels live in the summary alone."""
    data = _ours(0, 1024)
    records = list(StreamReader(io.BytesIO(data), validate_crcs=True).records)
    kinds = [type(r).__name__ for r in records]
    assert kinds[:4] == ["Header", "Metadata", "Attachment", "DataEnd"]
    assert kinds.count("AttachmentIndex") == 1
    assert "Chunk" not in kinds and kinds[-1] == "Footer"
    assert kinds.count("Schema") == 2 and kinds.count("Channel") == 3
    assert list(make_reader(io.BytesIO(data)).iter_messages()) == []


@pytest.mark.parametrize(
    ("call", "match"),
    [
        (lambda w: w.add_message(1, 0, b"", 0), "start"),
        (lambda w: (w.start(), w.start()), "already called"),
        (lambda w: (w.start(), w.add_message(1, 0, b"", 0)), "channel_id = 1"),
        (lambda w: (w.start(), w.register_channel("/x", "json", 3)), "schema_id = 3"),
        (lambda w: (w.start(), w.finish(), w.add_metadata("m", {})), "finished"),
    ],
)
def test_misuse_is_refused(call: Callable[[McapWriter], object], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        call(McapWriter(io.BytesIO()))


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [({"chunk_size_bytes": 0}, "chunk_size_bytes = 0"), ({"zstd_level": 99}, "zstd_level = 99")],
)
def test_bad_arguments(kwargs: dict[str, int], match: str) -> None:
    with pytest.raises(ValueError, match=match):
        McapWriter(io.BytesIO(), **kwargs)


def test_payload_may_be_any_buffer() -> None:
    import numpy as np

    buf = io.BytesIO()
    w = McapWriter(buf)
    w.start(profile="", library="t")
    sid = w.register_schema(name="s", encoding="jsonschema", data=b"{}")
    cid = w.register_channel(topic="/t", message_encoding="json", schema_id=sid)
    a = np.arange(4, dtype=np.float32)
    w.add_message(channel_id=cid, log_time=1, data=memoryview(a), publish_time=1)
    w.add_message(channel_id=cid, log_time=2, data=[b"ab", memoryview(a)], publish_time=2)
    w.add_message(channel_id=cid, log_time=3, data=bytearray(b"xyz"), publish_time=3)
    w.finish()
    buf.seek(0)
    got = [m.data for _, _, m in make_reader(buf).iter_messages()]
    assert got == [a.tobytes(), b"ab" + a.tobytes(), b"xyz"]
