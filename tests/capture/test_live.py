"""``radarcli record --live`` against the emulated board: the same cycles as ``record``,
exact loss accounting, reordering, raw copy (issue 17)."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from _capture_synth import dca_packets, write_pcap
from _live_helpers import (
    FRAME_BYTES,
    FRAMES,
    PAYLOAD,
    address,
    board,
    cycles,
    make_capture,
    packet_frames,
)

from radarcli.capture import CaptureWarning
from radarcli.capture.convert import record_capture
from radarcli.capture.live import LiveOptions, record_live


def _live(tmp_path: Path, source: Path, cfg: Path, frames: int, **board_changes: object):
    addr = address()
    out = tmp_path / "live.mcap"
    with board(source, addr, **board_changes):
        result = record_live(cfg, out, LiveOptions(address=addr, frames=frames))
    return result, out


@pytest.mark.parametrize("kind", ["bin", "pcap"])
def test_live_recording_equals_record_of_the_same_capture(tmp_path: Path, kind: str) -> None:
    """Cycle for cycle, sample for sample: the emulator plays a .bin or a .pcap capture."""
    source, cfg = make_capture(tmp_path)
    if kind == "pcap":
        pcap = tmp_path / "capture.pcap"
        write_pcap(pcap, dca_packets(source.read_bytes()))
        source = pcap
    result, out = _live(tmp_path, source, cfg, FRAMES, repeat=False)
    want = tmp_path / "file.mcap"
    record_capture([source], want, config_path=cfg)  # warnings are errors: no loss
    idx, got, meta = cycles(out)
    widx, wanted, _ = cycles(want)
    assert idx == widx == list(range(FRAMES))
    assert got.dtype == wanted.dtype and np.array_equal(got, wanted)
    # packets of 1456 bytes straddle the 32 KiB frames: the pcap import agrees with the .bin
    _, exact, _ = cycles(_exact_recording(tmp_path, tmp_path / "capture.bin", cfg))
    assert np.array_equal(wanted, exact)
    assert result.num_cycles == FRAMES and result.lost_packets == 0
    assert result.received_packets == -(-FRAMES * FRAME_BYTES // PAYLOAD)  # 901, all of them
    assert result.stream_bytes == FRAMES * FRAME_BYTES
    assert meta["source_format"] == "live" and meta["fpga_version"] == "2.8"
    assert meta["zero_filled_cycles"] == "none" and meta["lost_packets"] == "0"


def _drops(seed: int, packets: int) -> set[int]:
    """1 % of the packets at random plus a burst of 50, never the first one."""
    rng = np.random.default_rng(seed)
    random = {int(s) for s in np.flatnonzero(rng.random(packets) < 0.01) + 1 if s > 1}
    return random | set(range(301, 351))


def test_injected_loss_is_counted_zero_filled_and_flagged_like_the_pcap_import(
    tmp_path: Path,
) -> None:
    source, cfg = make_capture(tmp_path)
    raw = source.read_bytes()
    packets = -(-len(raw) // PAYLOAD)
    drop = _drops(3, packets - 2)  # the stream goes on (repeat): the last ones are found too
    assert 55 <= len(drop) <= 70
    result, out = _live(tmp_path, source, cfg, FRAMES, drop=frozenset(drop))
    assert result.lost_packets == len(drop)
    assert result.lost_bytes == len(drop) * PAYLOAD
    assert result.reordered_packets == 0 and result.late_packets == 0
    flagged = sorted(packet_frames(drop))
    idx, got, meta = cycles(out)
    assert idx == list(range(FRAMES))
    # the pcap import of the same packets, lost ones missing: the same cycles and flags
    pcap = tmp_path / "lossy.pcap"
    write_pcap(pcap, dca_packets(raw, drop=tuple(drop)))
    want = tmp_path / "lossy_file.mcap"
    with pytest.warns(CaptureWarning, match=f"{len(drop)} DCA1000 data packets lost"):
        record_capture([pcap], want, config_path=cfg)
    _, wanted, wmeta = cycles(want)
    assert np.array_equal(got, wanted)
    assert meta["zero_filled_cycles"] == wmeta["zero_filled_cycles"]
    assert _run_list(meta["zero_filled_cycles"]) == flagged
    # the samples of the lost packets are zeros, all others are the capture's
    _, exact, _ = cycles(_exact_recording(tmp_path, source, cfg))
    differ = np.flatnonzero(np.any(got != exact, axis=(1, 2, 3)))
    assert set(differ) <= set(flagged) and len(differ) > 0
    assert np.all(got[got != exact] == 0)


def _run_list(text: str) -> list[int]:
    out: list[int] = []
    for part in text.split():
        a, _, b = part.partition("-")
        out.extend(range(int(a), int(b or a) + 1))
    return out


def _exact_recording(tmp_path: Path, source: Path, cfg: Path) -> Path:
    out = tmp_path / "exact.mcap"
    record_capture([source], out, config_path=cfg)
    return out


def test_reordered_packets_are_placed_right(tmp_path: Path) -> None:
    source, cfg = make_capture(tmp_path)
    swap = frozenset(range(5, 800, 37))
    result, out = _live(tmp_path, source, cfg, FRAMES, swap=swap)
    assert result.lost_packets == 0 and result.late_packets == 0
    assert result.reordered_packets == len(swap)
    _, got, meta = cycles(out)
    _, exact, _ = cycles(_exact_recording(tmp_path, source, cfg))
    assert np.array_equal(got, exact)
    assert meta["reordered_packets"] == str(len(swap))


def test_raw_copy_is_the_byte_stream_of_the_recorded_cycles(tmp_path: Path) -> None:
    source, cfg = make_capture(tmp_path, frames=10)
    addr = address()
    raw_copy = tmp_path / "adc_data.bin"
    with board(source, addr):  # repeats the 10 frames: 25 frames asked
        record_live(
            cfg, tmp_path / "live.mcap", LiveOptions(address=addr, frames=25, raw_copy=raw_copy)
        )
    data = source.read_bytes()
    assert raw_copy.read_bytes() == data + data + data[: 5 * FRAME_BYTES]


def test_duration_stops_the_capture_with_complete_cycles(tmp_path: Path) -> None:
    source, cfg = make_capture(tmp_path, frames=10)
    addr = address()
    out = tmp_path / "live.mcap"
    with board(source, addr, rate_bytes_per_s=2e6):  # 61 frames/s
        result = record_live(cfg, out, LiveOptions(address=addr, duration_s=0.5))
    assert result.stop_reason.endswith(" s") and 0.5 <= result.duration_s < 2.0
    assert 5 <= result.num_cycles <= 40, result.num_cycles  # 61 frames/s, a shared machine
    idx, got, _ = cycles(out)
    assert idx == list(range(result.num_cycles))
    _, exact, _ = cycles(_exact_recording(tmp_path, source, cfg))
    assert all(np.array_equal(got[i], exact[i % 10]) for i in range(len(idx)))  # repeated
