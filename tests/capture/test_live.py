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


def test_datagrams_from_another_address_are_dropped_and_counted(tmp_path: Path) -> None:
    """A stray sender on the data port (here 127.0.0.1; the board is 127.0.0.2) neither
    stops the recording nor adds cycles: its datagrams are dropped and counted."""
    import socket
    import threading

    source, cfg = make_capture(tmp_path)
    addr = address()
    out = tmp_path / "live.mcap"
    stop = threading.Event()
    junk = [bytes(200), (100001).to_bytes(4, "little") + (100000 * 1000).to_bytes(6, "little")]

    def stray() -> None:
        with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
            sock.bind(("127.0.0.1", 0))
            while not stop.is_set():
                for data in junk:
                    sock.sendto(data + bytes(1456), (addr.host_ip, addr.data_port))
                stop.wait(0.002)

    sender = threading.Thread(target=stray, daemon=True)
    with board(source, addr, repeat=False, rate_bytes_per_s=5e6):
        sender.start()
        try:
            result = record_live(cfg, out, LiveOptions(address=addr, frames=FRAMES))
        finally:
            stop.set()
            sender.join(5)
    want = tmp_path / "file.mcap"
    record_capture([source], want, config_path=cfg)
    _, got, meta = cycles(out)
    _, wanted, _ = cycles(want)
    assert np.array_equal(got, wanted)
    assert result.lost_packets == 0 and result.reordered_packets == 0
    assert result.ignored_datagrams > 0 and meta["ignored_datagrams"] == str(
        result.ignored_datagrams
    )


def test_a_signal_while_the_recording_is_finished_keeps_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Ctrl-C or SIGTERM after the loop has stopped (here while the last cycles are
    written) must not delete the recording: the file is finished, every cycle in it."""
    import os
    import signal

    from radarcli import interrupts
    from radarcli.capture import live

    close = live._CycleSink.close

    def close_with_a_signal(self: live._CycleSink) -> None:
        os.kill(os.getpid(), signal.SIGTERM)
        close(self)

    monkeypatch.setattr(live._CycleSink, "close", close_with_a_signal)
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP)}
    interrupts.install()
    try:
        source, cfg = make_capture(tmp_path)
        result, out = _live(tmp_path, source, cfg, FRAMES, repeat=False)
    finally:
        for s, h in handlers.items():
            signal.signal(s, h)
    idx, _, _ = cycles(out)
    assert result.num_cycles == FRAMES and idx == list(range(FRAMES))
    assert interrupts.take_pending() is None  # dropped with the shield


def test_a_ring_that_does_not_fit_in_shared_memory_is_one_line_at_the_start(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import errno
    import os

    from radarcli.errors import CaptureError

    def full(fd: int, offset: int, size: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "posix_fallocate", full)
    source, cfg = make_capture(tmp_path)
    out = tmp_path / "live.mcap"
    with pytest.raises(CaptureError, match=r"receive ring \(\d+ MiB\) does not fit in /dev/shm"):
        _live(tmp_path, source, cfg, FRAMES, repeat=False)
    assert not out.exists()


@pytest.mark.parametrize("delay", [float("nan"), float("inf"), -1.0, 600.0])
def test_an_impossible_packet_delay_is_a_usage_error(delay: float) -> None:
    from radarcli.errors import UsageError

    with pytest.raises(UsageError, match="--packet-delay"):
        LiveOptions(packet_delay_us=delay)


def test_more_frames_than_the_profile_sends_is_a_usage_error(tmp_path: Path) -> None:
    """The radar stops after numFrames; a longer --frames could only be met by repeating
    (the emulator), and its raw copy would not match the profile on import."""
    import dataclasses

    from _live_helpers import SETUP

    from radarcli.errors import UsageError

    cfg = tmp_path / "profile.cfg"
    cfg.write_text(dataclasses.replace(SETUP, frames=8).cfg_text())
    with pytest.raises(UsageError, match=r"--frames 20: the profile .* numFrames = 8"):
        record_live(cfg, tmp_path / "live.mcap", LiveOptions(address=address(), frames=20))
    assert not (tmp_path / "live.mcap").exists()
