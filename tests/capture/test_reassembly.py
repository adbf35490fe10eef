"""The packet rules shared by the pcap import and ``record --live``: reordering, loss, late
packets, frames with their zero-filled bytes (issue 17)."""

from __future__ import annotations

import pytest

from radarcli.capture.reassembly import (
    FrameAssembler,
    PacketStats,
    Reassembler,
    add_to_runs,
    iter_stream_frames,
    runs_text,
)
from radarcli.errors import CaptureError

P = 10  # bytes per packet in these tests


def _packet(seq: int) -> tuple[int, int, bytes]:
    return seq, (seq - 1) * P, bytes([seq % 256]) * P


def _stream(order: list[int], window: int = 4) -> tuple[bytes, PacketStats]:
    stats = PacketStats()
    r = Reassembler(stats, source="test", port=4098, reorder_window=window)
    out = []
    for seq in order:
        out += r.push(float(seq), *_packet(seq))
    out += r.flush()
    return b"".join(bytes(p) for _, p in out), stats  # bytes(int): that many zeros


def _want(seqs: list[int], lost: set[int] = frozenset()) -> bytes:  # type: ignore[assignment]
    return b"".join(bytes(P) if s in lost else _packet(s)[2] for s in seqs)


def test_reordered_packets_within_the_window_are_placed_right() -> None:
    data, stats = _stream([1, 3, 2, 5, 6, 4, 7])
    assert data == _want(list(range(1, 8)))
    assert stats.lost_packets == 0 and stats.late_packets == 0
    assert stats.reordered_packets == 2  # 2 and 4 came after later ones


def test_a_hole_is_lost_when_the_window_is_full_and_a_late_packet_dropped() -> None:
    data, stats = _stream([1, 3, 4, 5, 6, 7, 2, 8], window=4)  # 2 comes after 5 waited
    assert data == _want(list(range(1, 9)), lost={2})
    assert stats.lost_packets == 1 and stats.lost_bytes == P and stats.late_packets == 1
    assert stats.reordered_packets == 0  # those waiting behind a lost packet were not reordered


def test_window_zero_is_the_strict_rule_and_flush_finds_holes_at_the_end() -> None:
    data, stats = _stream([1, 2, 5, 6], window=0)
    assert data == _want(list(range(1, 7)), lost={3, 4})
    assert stats.lost_packets == 2
    data, stats = _stream([1, 4], window=10)  # nothing after: found at the end
    assert data == _want([1, 2, 3, 4], lost={2, 3}) and stats.lost_packets == 2


def test_duplicates_are_late() -> None:
    data, stats = _stream([1, 2, 2, 4, 4, 3])
    assert data == _want([1, 2, 3, 4]) and stats.late_packets == 2


def test_a_jump_larger_than_the_missing_packets_is_not_dca_data() -> None:
    r = Reassembler(PacketStats(), source="cap.pcap", port=4098)
    r.push(0.0, *_packet(1))
    with pytest.raises(CaptureError, match=r"cap.pcap: packet 7 \(UDP port 4098, sequence"):
        r.push(0.0, 2, 10_000, bytes(P), 7)


def test_frames_record_their_zero_filled_bytes_and_first_packet_time() -> None:
    pieces = [(1.0, b"a" * 6), (2.0, 7), (3.0, b"b" * 11)]  # 24 bytes, frames of 8
    frames = [(f.time_s, bytes(f.data), f.zero_filled_bytes) for f in iter_stream_frames(pieces, 8)]
    assert frames == [
        (1.0, b"aaaaaa\0\0", 2),
        (2.0, b"\0" * 5 + b"bbb", 5),
        (3.0, b"b" * 8, 0),
    ]


def test_a_run_of_packets_gives_the_frames_of_one_by_one() -> None:
    data = bytes(range(60))
    times = [float(t) for t in range(6)]
    one = FrameAssembler(16)
    each = [
        (f.time_s, bytes(f.data))
        for k in range(6)
        for f in one.add(times[k], data[k * 10 : k * 10 + 10])
    ]
    run = [
        (f.time_s, bytes(f.data)) for f in FrameAssembler(16).add_run(memoryview(data), 10, times)
    ]
    assert run == each and len(run) == 3


def test_runs_text() -> None:
    runs: list[tuple[int, int]] = []
    for i in (3, 5, 6, 7, 10):
        add_to_runs(runs, i)
    assert runs_text(runs) == "3 5-7 10" and runs_text([]) == "none"
