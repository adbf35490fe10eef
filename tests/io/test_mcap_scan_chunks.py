"""Chunk decompression and message records: the one-call paths give what mcap and the stream
decompression give, and refuse the same damage."""

from __future__ import annotations

import struct
from io import BytesIO
from typing import Any

import pytest
import zstandard
from mcap.data_stream import ReadDataStream
from mcap.records import Message

from radarcli.io import mcap_scan

RECORDS = bytes(range(256)) * 40 + b"radar" * 1000


def test_zstd_frame_with_its_size_is_decompressed_in_one_call() -> None:
    frame = zstandard.ZstdCompressor().compress(RECORDS)
    assert mcap_scan._zstd_content_size(frame) == len(RECORDS)
    assert mcap_scan._decompress("zstd", frame, len(RECORDS)) == RECORDS


def test_zstd_frame_without_size_is_stream_decompressed() -> None:
    frame = zstandard.ZstdCompressor(write_content_size=False).compress(RECORDS)
    assert mcap_scan._zstd_content_size(frame) == -1
    assert mcap_scan._decompress("zstd", frame, len(RECORDS)) == RECORDS
    with pytest.raises(mcap_scan._Malformed, match="more than the 100 bytes its header says"):
        mcap_scan._decompress("zstd", frame, 100)


def test_zstd_frame_claiming_another_size_is_refused_as_before() -> None:
    frame = zstandard.ZstdCompressor().compress(RECORDS)
    with pytest.raises(mcap_scan._Malformed, match="more than the 100 bytes its header says"):
        mcap_scan._decompress("zstd", frame, 100)
    with pytest.raises(mcap_scan._Malformed, match="the chunk header says"):
        mcap_scan._decompress("zstd", frame, len(RECORDS) + 1)


@pytest.mark.parametrize("cut", [10, 100])
def test_damaged_zstd_frame_with_its_size_is_malformed(cut: int) -> None:
    frame = zstandard.ZstdCompressor().compress(RECORDS)
    with pytest.raises(mcap_scan._Malformed, match="zstd decompression failed"):
        mcap_scan._decompress("zstd", frame[:-cut], len(RECORDS))
    damaged = bytearray(frame)
    damaged[len(frame) // 2] ^= 0xFF
    try:
        out = mcap_scan._decompress("zstd", bytes(damaged), len(RECORDS))
    except mcap_scan._Malformed as err:
        assert "zstd decompression failed" in str(err)
    else:  # zstd's checksum is off by default: then the chunk CRC catches it
        assert len(out) == len(RECORDS)


def test_message_record_parsed_in_place_equals_mcaps() -> None:
    body = struct.pack("<HIQQ", 3, 7, 123456789, 987654321) + b'{"cycle_index": 1}'
    data = b"\0" * 5 + body + b"\0" * 4
    ours = mcap_scan._parse_message(data, 5, 5 + len(body))
    theirs = Message.read(ReadDataStream(BytesIO(body)), len(body))
    assert ours == theirs
    assert type(ours.data) is bytes
    with pytest.raises(mcap_scan._Malformed, match="message record of 21 bytes"):
        mcap_scan._parse_message(body, 0, 21)


def test_first_messages_of_one_chunk_are_read_once(
    synthetic_recording: Any, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Opening reads the first ``/radar/config`` and ``/radar/adc`` messages: one chunk read."""
    fresh = {
        topic: mcap_scan.first_message(mcap_scan.overview(synthetic_recording.path), topic)
        for topic in ("/radar/adc", "/ground_truth/targets", "/radar/config")
    }
    reads = []
    real = mcap_scan.read_chunk

    def counted(*args: Any, **kwargs: Any) -> Any:
        reads.append(args[3])
        return real(*args, **kwargs)

    monkeypatch.setattr(mcap_scan, "read_chunk", counted)
    view = mcap_scan.overview(synthetic_recording.path)
    assert view.summary is not None
    for topic in ("/radar/config", "/radar/adc", "/ground_truth/targets"):
        assert mcap_scan.first_message(view, topic) == fresh[topic]
    assert reads == [0]
