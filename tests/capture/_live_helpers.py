"""Helpers of the live-capture tests: free ports, an emulated board in a thread, recordings."""

from __future__ import annotations

import contextlib
import dataclasses
import socket
import threading
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from _capture_synth import TiSetup, pack, simulate_frames

from radarcli.capture.dca_control import DcaAddress
from radarcli.capture.emulator import EmulatorConfig, serve
from radarcli.io.recording import open_recording

#: A profile with 32 KiB frames (16 loops x 2 chirps x 4 RX x 64 complex samples).
SETUP = TiSetup(frames=0, loops=16, samples=64)
FRAMES = 40
FRAME_BYTES = 16 * 2 * 4 * 64 * 2 * 2
PAYLOAD = 1456  # bytes of samples per data packet, as the real board sends


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        sock.bind(("127.0.0.1", 0))
        return int(sock.getsockname()[1])


def address(timeout_s: float = 1.0) -> DcaAddress:
    return DcaAddress(
        host_ip="127.0.0.1",
        fpga_ip="127.0.0.2",
        config_port=free_port(),
        data_port=free_port(),
        timeout_s=timeout_s,
    )


def make_capture(folder: Path, frames: int = FRAMES, seed: int = 0) -> tuple[Path, Path]:
    """A DCA1000 ``.bin`` capture of ``frames`` frames and its profile."""
    setup = dataclasses.replace(SETUP, frames=frames)
    raw = pack(setup, simulate_frames(setup, 20.0, 10.0, seed=seed))
    assert len(raw) == frames * FRAME_BYTES
    cfg = folder / "profile.cfg"
    cfg.write_text(dataclasses.replace(SETUP, frames=0).cfg_text())
    source = folder / "capture.bin"
    source.write_bytes(raw)
    return source, cfg


@contextlib.contextmanager
def board(source: Path, addr: DcaAddress, **changes: Any) -> Iterator[EmulatorConfig]:
    """The emulator in a thread of this process, bound before the block starts."""
    cfg = EmulatorConfig(
        source=source,
        frame_bytes=FRAME_BYTES,
        address=addr,
        rate_bytes_per_s=changes.pop("rate_bytes_per_s", 50e6),
        **changes,
    )
    stop, ready = threading.Event(), threading.Event()
    thread = threading.Thread(target=serve, args=(cfg, stop, ready.set), daemon=True)
    thread.start()
    assert ready.wait(5), "emulator did not start"
    try:
        yield cfg
    finally:
        stop.set()
        thread.join(5)


def cycles(path: Path) -> tuple[list[int], np.ndarray, dict[str, str]]:
    """Cycle indices, all samples ``(cycles, N, K, S)`` and the metadata of a recording."""
    with open_recording(path) as rec:
        got = list(rec.cycles())
        meta = dict(rec.metadata)
    return [c.index for c in got], np.stack([c.adc for c in got]), meta


def packet_frames(
    seqs: set[int], payload: int = PAYLOAD, frame_bytes: int = FRAME_BYTES
) -> set[int]:
    """The frames (from 0) that the bytes of packets ``seqs`` (from 1) fall in."""
    out: set[int] = set()
    for s in seqs:
        first, last = (s - 1) * payload, s * payload - 1
        out.update(range(first // frame_bytes, last // frame_bytes + 1))
    return out
