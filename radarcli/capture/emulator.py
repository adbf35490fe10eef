"""A DCA1000 board on localhost: answers the control protocol, streams a capture's bytes.

For the tests and for users without hardware (``radarcli record --live
--emulate FILE``). It listens for commands on ``(fpga_ip, config_port)``,
answers each like the real board (status 0, FPGA version 2.8 by default),
and between ``record start`` and ``record stop`` sends the ADC bytes of a
capture (a DCA1000 ``.bin`` or a pcap's reassembled stream, whole frames) as
data packets to ``(host_ip, data_port)``: 4-byte sequence number from 1,
6-byte count of the bytes sent before, then up to ``payload_bytes`` of samples,
paced at ``rate_bytes_per_s``. It can drop and reorder chosen packets and
repeat the capture (byte counts go on growing) until stopped.
"""

from __future__ import annotations

import multiprocessing
import random
import select
import socket
import struct
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from multiprocessing.connection import Connection
from pathlib import Path
from typing import Protocol

from radarcli import interrupts
from radarcli.capture.convert import ti_setup
from radarcli.capture.dca1000 import ByteStream, Readable, split_files
from radarcli.capture.dca_control import (
    Command,
    DcaAddress,
    FpgaVersion,
    bind_udp,
    decode_command,
    encode_response,
)
from radarcli.capture.pcap import PcapStream, scan
from radarcli.checks import invalid
from radarcli.errors import CaptureError, UsageError

_PAYLOAD_BYTES = 1456  # what a real board sends (one_frame.pcap)
_CONTROL_POLL_PACKETS = 64
_MAX_LAG_S = 0.002  # a board sends at its rate: the emulator never catches up in a burst
_RECORD_IMAGE = FpgaVersion(2, 8, False)  # what the real board in the test data reports


@dataclass(frozen=True)
class EmulatorConfig:
    """What the emulated board does.

    Attributes
    ----------
    source : Path
        DCA1000 raw ``.bin`` (split files followed) or a pcap/pcapng capture.
    frame_bytes : int
        Bytes per frame: only whole frames are streamed.
    address : DcaAddress
        ``fpga_ip``/``config_port`` it listens on, ``host_ip``/``data_port`` it sends to.
    rate_bytes_per_s : float
        ADC bytes per second (0: as fast as it can).
    payload_bytes : int
        Samples per data packet.
    repeat : bool
        Start the capture again at its end (until ``record stop``).
    drop, swap : frozenset of int
        Sequence numbers not sent; sequence numbers sent after the next packet.
    loss : float
        Fraction of the other packets dropped at random (``seed``).
    fail : frozenset of int
        Command codes answered with an error status (0x0001).
    fpga_version : FpgaVersion
    """

    source: Path
    frame_bytes: int
    address: DcaAddress = field(default_factory=DcaAddress)
    rate_bytes_per_s: float = 75e6
    payload_bytes: int = _PAYLOAD_BYTES
    repeat: bool = True
    drop: frozenset[int] = frozenset()
    swap: frozenset[int] = frozenset()
    loss: float = 0.0
    seed: int = 0
    fail: frozenset[int] = frozenset()
    fpga_version: FpgaVersion = _RECORD_IMAGE

    def __post_init__(self) -> None:
        if self.frame_bytes < 2 or self.frame_bytes % 2:
            raise invalid(
                CaptureError, "emulator", "frame_bytes", self.frame_bytes, "must be even, >= 2"
            )
        if not 0 < self.payload_bytes <= 8192 or self.payload_bytes % 2:
            raise invalid(
                CaptureError,
                "emulator",
                "payload_bytes",
                self.payload_bytes,
                "must be even, 2..8192",
            )
        if not self.rate_bytes_per_s >= 0:
            raise CaptureError(f"--emulate-rate {self.rate_bytes_per_s}: must be >= 0")
        if not 0 <= self.loss < 1:
            raise CaptureError(f"--emulate-loss {self.loss}: must be in [0, 1)")


def source_frames(source: Path, frame_bytes: int) -> int:
    """Whole frames in a capture (the emulator streams these), checked before streaming."""
    if not source.is_file():
        raise CaptureError(f"--emulate {source}: capture file not found")
    if source.suffix.lower() in (".pcap", ".pcapng", ".cap"):
        total = scan(source).stream_bytes
    else:
        total = sum(p.stat().st_size for p in split_files([source]))
    if total < frame_bytes:
        raise CaptureError(
            f"--emulate {source}: {total} bytes of ADC data, less than one frame of the "
            f"configuration ({frame_bytes} bytes)"
        )
    return total // frame_bytes


def _open(source: Path) -> Readable:
    if source.suffix.lower() in (".pcap", ".pcapng", ".cap"):
        return PcapStream(source)
    return ByteStream(split_files([source]))


def _chunks(cfg: EmulatorConfig) -> Iterator[bytes]:
    """The capture's bytes, whole frames only, in packets' worth; again and again with repeat."""
    total = source_frames(cfg.source, cfg.frame_bytes) * cfg.frame_bytes
    while True:
        stream = _open(cfg.source)
        try:
            left = total
            while left > 0:
                chunk = stream.read(min(cfg.payload_bytes, left))
                left -= len(chunk)
                yield chunk
        finally:
            stream.close()  # type: ignore[attr-defined]
        if not cfg.repeat:
            return


class _Board:
    """One emulated board: its sockets and streaming state."""

    def __init__(self, cfg: EmulatorConfig) -> None:
        self.cfg = cfg
        addr = cfg.address
        self.control = bind_udp(addr.fpga_ip, addr.config_port, "emulator config")
        self.data = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.data.bind((addr.fpga_ip, 0))  # data comes from the board's address, as a real one's
        self.data.setsockopt(socket.SOL_SOCKET, socket.SO_SNDBUF, 4 * 1024 * 1024)
        self.target = (addr.host_ip, addr.data_port)
        self.chunks: Iterator[bytes] | None = None
        self.packet = bytearray(10 + cfg.payload_bytes)
        self.rng = random.Random(cfg.seed)
        self.held: bytes | None = None

    def close(self) -> None:
        self.control.close()
        self.data.close()

    def answer(self) -> None:
        """Answer every command waiting on the control socket."""
        while select.select([self.control], [], [], 0)[0]:
            packet, sender = self.control.recvfrom(2048)
            try:
                code, _ = decode_command(packet)
            except CaptureError:
                continue  # the real board ignores garbage too
            status = 0x0001 if code in self.cfg.fail else 0
            if code == Command.READ_FPGA_VERSION and not status:
                status = self.cfg.fpga_version.to_status()
            if code == Command.RECORD_START and not status:
                self.start()
            elif code == Command.RECORD_STOP:
                self.chunks = None
            self.control.sendto(encode_response(code, status), sender)

    def start(self) -> None:
        self.chunks = _chunks(self.cfg)
        self.seq, self.sent_bytes = 1, 0
        self.t0 = time.perf_counter()

    def send_some(self) -> None:
        """Up to a few dozen data packets, paced; ends the stream at the capture's end."""
        assert self.chunks is not None
        rate = self.cfg.rate_bytes_per_s
        for _ in range(_CONTROL_POLL_PACKETS):
            if rate:
                ahead = self.sent_bytes / rate - (time.perf_counter() - self.t0)
                if ahead > 0.001:
                    time.sleep(ahead)
                elif ahead < -_MAX_LAG_S:  # behind (no CPU): go on at the rate, no burst
                    self.t0 += -ahead - _MAX_LAG_S
            chunk = next(self.chunks, None)
            if chunk is None:
                self.chunks = None
                self._release_held()
                return
            self._send(chunk)

    def _send(self, chunk: bytes) -> None:
        seq, cfg = self.seq, self.cfg
        n = 10 + len(chunk)
        struct.pack_into("<I", self.packet, 0, seq)
        self.packet[4:10] = self.sent_bytes.to_bytes(6, "little")
        self.packet[10:n] = chunk
        self.seq += 1
        self.sent_bytes += len(chunk)
        if seq in cfg.drop or (cfg.loss and self.rng.random() < cfg.loss):
            return
        if seq in cfg.swap and self.held is None:
            self.held = bytes(self.packet[:n])
            return
        self.data.sendto(memoryview(self.packet)[:n], self.target)
        self._release_held()

    def _release_held(self) -> None:
        if self.held is not None:
            self.data.sendto(self.held, self.target)
            self.held = None


class _Flag(Protocol):
    def is_set(self) -> bool: ...


def serve(
    cfg: EmulatorConfig, stop: _Flag | None = None, ready: Callable[[], None] | None = None
) -> None:
    """Run the board until ``stop`` is set (a thread's or a process's event).

    ``ready`` is called once the control port is bound.
    """
    board = _Board(cfg)
    if ready is not None:
        ready()
    try:
        while stop is None or not stop.is_set():
            if board.chunks is None:
                select.select([board.control], [], [], 0.05)
            else:
                board.send_some()
            board.answer()
    finally:
        board.close()


class EmulatorProcess:
    """The emulator in its own process (its own interpreter and GIL); a context manager.

    The process is started with ``spawn`` and ignores SIGINT and SIGHUP, so Ctrl-C or a
    closed terminal stops the recording, which then stops the board.
    """

    def __init__(self, cfg: EmulatorConfig) -> None:
        source_frames(cfg.source, cfg.frame_bytes)  # errors here, not in the child
        interrupts.start_resource_tracker()  # before its semaphores: survives a SIGHUP
        ctx = multiprocessing.get_context("spawn")
        self._stop = ctx.Event()
        self._reply, child_end = ctx.Pipe(duplex=False)
        self._proc = ctx.Process(target=_child, args=(cfg, self._stop, child_end), daemon=True)

    def __enter__(self) -> EmulatorProcess:
        self._proc.start()
        if not self._reply.poll(30):
            self.__exit__()
            raise CaptureError("emulator: the board process did not start within 30 s")
        try:
            message = self._reply.recv()
        except EOFError:
            message = "emulator: the board process ended before it was ready"
        if message:
            self.__exit__()
            raise CaptureError(message)
        return self

    def __exit__(self, *exc: object) -> None:
        self._stop.set()
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.terminate()
            self._proc.join()


def _child(cfg: EmulatorConfig, stop: _Flag, reply: Connection) -> None:
    interrupts.leave_to_main_process()  # the recording stops on Ctrl-C, then stops this board
    try:
        serve(cfg, stop, ready=lambda: reply.send(""))
    except CaptureError as err:
        reply.send(f"emulator: {err}")


def emulator_config(
    source: Path,
    config_path: Path,
    address: DcaAddress,
    *,
    device: str | None = None,
    rate_bytes_per_s: float = 75e6,
    loss: float = 0.0,
    seed: int = 0,
) -> EmulatorConfig:
    """The emulator for ``record --live --emulate``: frames of the profile's size."""
    if not config_path.is_file():
        raise UsageError(f"--config {config_path}: configuration file not found")
    layout = ti_setup(config_path, device, False)[4]
    return EmulatorConfig(
        source=source,
        frame_bytes=layout.bytes_per_frame,
        address=address,
        rate_bytes_per_s=rate_bytes_per_s,
        loss=loss,
        seed=seed,
    )
