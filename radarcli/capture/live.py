"""``radarcli record --live``: a TI radar + DCA1000 straight into an MCAP recording.

The steps: check the output and the profile; bind the data port (a host IP on
no interface fails here) and the config port; DCA1000 system connect, FPGA
version, reset, FPGA configuration (raw mode, the device's LVDS lanes, 16-bit)
and packet delay; start the receiver; record start; the profile's commands to
the radar's serial CLI (unless another tool drives it); then receive until
``frames`` cycles, ``duration_s`` or a signal; sensorStop, record stop.

The receiver (:mod:`radarcli.capture.receiver`, its own process) only moves
datagrams from a socket with a large buffer into a preallocated shared ring. The
main process reassembles them by byte count
(:mod:`radarcli.capture.reassembly`, the pcap import's rules: lost packets
zero-filled, counted, their cycles flagged), decodes each whole frame with the
DCA1000 decoder and writes it at once: memory stays constant. Cycle times are
the host's receive clock (UTC seconds) of each frame's first packet. The
recording is atomic and, on a stop by signal, holds every complete cycle.
"""

from __future__ import annotations

import contextlib
import datetime
import queue
import socket
import struct
import threading
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO, Any

import numpy as np

from radarcli import interrupts
from radarcli.capture import CaptureWarning
from radarcli.capture.convert import check_record_output, ti_metadata, ti_setup
from radarcli.capture.dca1000 import DcaLayout, decode_frame_codes, frame_to_cycle
from radarcli.capture.dca_control import (
    Command,
    DcaAddress,
    DcaControl,
    bind_udp,
    packet_delay_payload,
)
from radarcli.capture.devices import VirtualArray
from radarcli.capture.radar_serial import RadarCli, open_serial, profile_commands
from radarcli.capture.reassembly import (
    REORDER_WINDOW,
    FrameAssembler,
    PacketStats,
    Reassembler,
    StreamFrame,
    add_to_runs,
    runs_text,
)
from radarcli.capture.receiver import SLOT_BYTES, Receiver
from radarcli.errors import CaptureError, UsageError
from radarcli.io.atomic import atomic_path, check_not_input, check_output
from radarcli.io.recording import RecordingWriter
from radarcli.radar import RadarConfig

_HEADER = 10
_SEQ = struct.Struct("<I")
# Cycles waiting for the writer thread, at most (about 0.8 s at 80 MB/s): the disk may stall
# (page-cache writeback) while the board goes on sending.
_WRITE_QUEUE_BYTES = 64 * 1024 * 1024
_RUN_PACKETS = 4096  # datagrams looked at at once (about 6 MB)
_EACH_PACKETS = 64  # datagrams taken one by one after a break in the stream


@dataclass(frozen=True)
class LiveOptions:
    """How a live capture runs.

    Attributes
    ----------
    address : DcaAddress
        Host and board addresses, ports, command timeout.
    frames : int or None
        Stop after this many cycles (None: the profile's ``numFrames``, or no limit when 0).
    duration_s : float or None
        Stop after this many seconds of receiving.
    radar_port : str or None
        The radar's serial CLI port (``/dev/ttyACM0``); None: another tool drives the radar.
    baud_rate : int
        Of the CLI port (115200 for the SDK demo).
    packet_delay_us : float
        Delay between data packets the board inserts (us).
    raw_copy : Path or None
        Also write the reassembled byte stream of the recorded cycles here (``adc_data.bin``).
    rcvbuf_bytes : int
        Socket receive buffer asked for (the kernel may cap it at ``net.core.rmem_max``).
    ring_packets : int
        Datagrams the receiver ring holds.
    data_timeout_s : float
        No data packet for this long ends the capture (an error before the first cycle).
    reorder_window : int
        Packets held back waiting for a missing one.
    """

    address: DcaAddress = field(default_factory=DcaAddress)
    frames: int | None = None
    duration_s: float | None = None
    radar_port: str | None = None
    baud_rate: int = 115200
    packet_delay_us: float = 25.0
    raw_copy: Path | None = None
    rcvbuf_bytes: int = 32 * 1024 * 1024
    ring_packets: int = 32768
    data_timeout_s: float = 10.0
    reorder_window: int = REORDER_WINDOW

    def __post_init__(self) -> None:
        if self.frames is not None and self.frames < 1:
            raise UsageError(f"--frames {self.frames}: must be >= 1")
        if self.duration_s is not None and not self.duration_s > 0:
            raise UsageError(f"--duration {self.duration_s}: must be > 0 s")
        packet_delay_payload(self.packet_delay_us)  # a bad delay fails before the board is used
        if not self.data_timeout_s > 0:
            raise UsageError(f"data_timeout_s = {self.data_timeout_s}: must be > 0 s")
        if self.ring_packets < 64 or self.reorder_window < 0:
            raise UsageError(
                f"ring_packets = {self.ring_packets} (>= 64), "
                f"reorder_window = {self.reorder_window} (>= 0)"
            )


@dataclass(frozen=True)
class LiveProgress:
    """A progress report (about twice a second)."""

    cycles: int
    stream_bytes: int
    elapsed_s: float
    lost_packets: int

    @property
    def mb_per_s(self) -> float:
        return self.stream_bytes / 1e6 / self.elapsed_s if self.elapsed_s > 0 else 0.0


@dataclass(frozen=True)
class LiveResult:
    """What :func:`record_live` wrote.

    Attributes
    ----------
    output : Path
    device : str
    config : RadarConfig
    num_cycles : int
    stream_bytes : int
        ADC bytes reassembled (lost ones included).
    received_packets, lost_packets, lost_bytes, late_packets, reordered_packets : int
    ignored_datagrams : int
        Datagrams on the data port from another address than the board's, or there
        before record start (a previous session's), dropped.
    zero_filled_cycles : str
        Flagged cycles as runs (``"3 5-7"``, ``"none"``).
    fpga_version : str
    duration_s : float
        From record start to the stop.
    stop_reason : str
    """

    output: Path
    device: str
    config: RadarConfig
    num_cycles: int
    stream_bytes: int
    received_packets: int
    lost_packets: int
    lost_bytes: int
    late_packets: int
    reordered_packets: int
    ignored_datagrams: int
    zero_filled_cycles: str
    fpga_version: str
    duration_s: float
    stop_reason: str

    @property
    def mb_per_s(self) -> float:
        return self.stream_bytes / 1e6 / self.duration_s if self.duration_s > 0 else 0.0


class _CycleSink:
    """Whole frames into the recording (and the raw copy): decode, reorder, flag here; the
    recording is written by a writer thread (MCAP compression and checksums release the GIL,
    so they run beside the next frames' reassembly), through a queue of up to 64 MiB."""

    def __init__(
        self,
        writer: RecordingWriter,
        layout: DcaLayout,
        array_: VirtualArray,
        chirps_per_loop: int,
        raw: IO[bytes] | None,
        clock_offset_s: float,
    ) -> None:
        self.writer = writer
        self.layout = layout
        self.array = array_
        self.chirps_per_loop = chirps_per_loop
        self.raw = raw
        self.offset = clock_offset_s  # wall clock - monotonic clock
        self.count = 0
        self.flagged: list[tuple[int, int]] = []
        self._last = 0.0
        depth = max(8, _WRITE_QUEUE_BYTES // layout.bytes_per_frame)
        self._queue: queue.Queue[tuple[int, float, np.ndarray] | None] = queue.Queue(depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._write_all, name="mcap-writer", daemon=True)
        self._thread.start()

    def write(self, frame: StreamFrame) -> None:
        words = np.frombuffer(frame.data, dtype="<i2")
        codes = decode_frame_codes(words, self.layout)
        cycle = frame_to_cycle(codes, self.array, self.chirps_per_loop)
        self._last = max(self._last, frame.time_s + self.offset)
        self._put((self.count, self._last, cycle))
        if self.raw is not None:
            self.raw.write(frame.data)
        if frame.zero_filled_bytes:
            add_to_runs(self.flagged, self.count)
        self.count += 1

    def _put(self, item: tuple[int, float, np.ndarray] | None) -> None:
        while True:
            if self._error is not None:
                raise self._error
            try:
                self._queue.put(item, timeout=0.1)
                return
            except queue.Full:
                continue

    def _write_all(self) -> None:
        while (item := self._queue.get()) is not None:
            try:
                self.writer.write_cycle(*item)
            except BaseException as err:  # handed to the main thread at its next cycle
                self._error = err
                return

    def close(self) -> None:
        """Wait for every cycle to be written; raise the writer thread's error."""
        if self._thread.is_alive():
            self._put(None)
            self._thread.join()
        if self._error is not None:
            raise self._error

    def abandon(self) -> None:
        """Stop the writer thread after an error elsewhere (its cycles are discarded)."""
        if self._thread.is_alive():
            with contextlib.suppress(BaseException):
                while True:
                    self._queue.get_nowait()
            with contextlib.suppress(BaseException):
                self._queue.put_nowait(None)
            self._thread.join(timeout=5)


@dataclass
class _Session:
    """The state of one capture loop."""

    rx: Receiver
    stream: Reassembler
    frames: FrameAssembler
    sink: _CycleSink
    limit: int | None
    deadline: float | None
    start: float
    last_data: float
    stale: int = 0  # datagrams in the socket before record start (discarded)
    end: float = 0.0  # when the loop stopped (the board and radar stop after it)


def _discard_stale(rx: Receiver, quiet_s: float = 0.05, limit_s: float = 1.0) -> int:
    """Drop what reached the data port before record start (a previous session's packets
    still in the socket buffer): wait until nothing arrives for ``quiet_s``, at most
    ``limit_s``; return how many datagrams were dropped."""
    end = time.monotonic() + limit_s
    head = rx.head
    while time.monotonic() < end:
        time.sleep(quiet_s)
        if rx.head == head:
            break
        head = rx.head
    rx.tail = head
    return head


def _drain(s: _Session) -> bool:
    """Consume the datagrams in the ring; True when the cycle limit is reached."""
    rx, head = s.rx, s.rx.head
    tail = rx.tail
    if head != tail:
        s.last_data = time.monotonic()
    while tail < head:
        start = tail % rx.slots
        n = min(head - tail, rx.slots - start, _RUN_PACKETS)  # no wrapping round the ring
        taken, done = _run(s, start, n)
        if not taken:  # a hole, reordering, an odd packet: one by one for a while
            taken, done = _each(s, start, min(n, _EACH_PACKETS))
        s.stream.stats.packets += taken
        tail += taken
        rx.tail = tail
        if done:
            return True
    return False


def _run(s: _Session, start: int, n: int) -> tuple[int, bool]:
    """The common case at once: the longest run of datagrams from ``start`` (of ``n``) of
    one size that continue the stream exactly; ``(packets taken, cycle limit reached)``."""
    rx, stream = s.rx, s.stream
    sizes = rx.sizes[start : start + n]
    size = int(sizes[0])
    if stream.waiting or size <= _HEADER:
        return 0, False
    block = rx.block[start : start + n]
    counts = np.zeros((n, 8), dtype=np.uint8)
    counts[:, :6] = block[:, 4:_HEADER]
    offsets = counts.view("<u8").ravel()
    payload = size - _HEADER
    if offsets[0] != stream.next_byte:
        return 0, False
    breaks = np.flatnonzero((np.diff(offsets) != payload) | (sizes[1:] != size))
    k = int(breaks[0]) + 1 if breaks.size else n
    last_seq = int(block[k - 1, :4].view("<u4")[0])
    stream.take_run(last_seq, int(offsets[k - 1]) + payload, payload)
    data = np.ascontiguousarray(block[:k, _HEADER:size]).reshape(-1).data
    times = rx.times[start : start + k]
    for frame in s.frames.add_run(data, payload, times):  # type: ignore[arg-type]
        s.sink.write(frame)
        if s.limit is not None and s.sink.count >= s.limit:
            return k, True
    return k, False


def _each(s: _Session, start: int, n: int) -> tuple[int, bool]:
    """Datagrams ``start..start+n`` one by one through the reassembler (loss, reordering);
    ``(datagrams taken, cycle limit reached)``."""
    rx, stream, frames, sink = s.rx, s.stream, s.frames, s.sink
    view = rx.view
    for slot in range(start, start + n):
        off, size = slot * SLOT_BYTES, int(rx.sizes[slot])
        if size <= _HEADER:
            continue
        seq = _SEQ.unpack_from(view, off)[0]
        count = int.from_bytes(view[off + 4 : off + _HEADER], "little")
        pieces = stream.push(float(rx.times[slot]), seq, count, view[off + _HEADER : off + size])
        for time_s, piece in pieces:
            for frame in frames.add(time_s, piece):
                sink.write(frame)
                if s.limit is not None and sink.count >= s.limit:
                    return slot - start + 1, True
    return n, False


def _flush(s: _Session) -> None:
    """At a stop: holes before packets still waiting are lost; their frames are written."""
    for time_s, piece in s.stream.flush():
        for frame in s.frames.add(time_s, piece):
            if s.limit is not None and s.sink.count >= s.limit:
                return
            s.sink.write(frame)


def _loop(s: _Session, timeout_s: float, on_progress: Callable[[LiveProgress], None] | None) -> str:
    """Receive until a stop condition; return the reason."""
    next_report = s.start + 0.5
    while True:
        if _drain(s):
            return f"{s.sink.count} cycles"
        if s.rx.error is not None:
            if s.sink.count == 0:
                raise CaptureError(f"data port: receive failed: {s.rx.error}")
            return f"receive failed: {s.rx.error}"  # the cycles so far are kept
        now = time.monotonic()
        signum = interrupts.take_pending()
        if signum is not None:
            import signal

            return f"stopped by {signal.Signals(signum).name}"
        if s.deadline is not None and now >= s.deadline:
            return f"{now - s.start:.1f} s"
        if now - s.last_data > timeout_s:
            if s.sink.count == 0:
                raise CaptureError(
                    f"no data packet on the data port within {timeout_s:g} s of record start "
                    "(radar running? LVDS cable in? with --no-radar-control start the radar "
                    "from the other tool)"
                )
            return f"no data for {timeout_s:g} s"
        if on_progress is not None and now >= next_report:
            stats = s.stream.stats
            on_progress(
                LiveProgress(s.sink.count, stats.stream_bytes, now - s.start, stats.lost_packets)
            )
            next_report = now + 0.5
        if s.rx.head == s.rx.tail:
            time.sleep(0.001)


@contextlib.contextmanager
def _raw_copy(path: Path | None, force: bool) -> Iterator[IO[bytes] | None]:
    """The ``--raw-copy`` file, atomic like the recording (None: no copy)."""
    if path is None:
        yield None
        return
    with atomic_path(path, force=force) as tmp, tmp.open("wb") as fh:
        yield fh


def _check_outputs(output: Path, cfg_path: Path, options: LiveOptions, force: bool) -> None:
    if not cfg_path.is_file():
        raise UsageError(f"--config {cfg_path}: configuration file not found")
    check_record_output(output, force, [cfg_path])
    if options.raw_copy is not None:
        check_not_input(options.raw_copy, [cfg_path, output])
        if options.raw_copy.resolve() == output.resolve():
            raise UsageError(f"--raw-copy {options.raw_copy}: is the output recording")
        check_output(options.raw_copy, force=force)
    if options.radar_port is not None and cfg_path.suffix.lower() == ".json":
        raise UsageError(
            f"--radar-port: radar control sends an mmWave SDK .cfg, {cfg_path} is Studio JSON "
            "(use --no-radar-control and drive the radar from mmWave Studio)"
        )


def _metadata(
    cfg_path: Path, options: LiveOptions, fpga_version: str, base: dict[str, str]
) -> dict[str, str]:
    addr = options.address
    start = datetime.datetime.now(datetime.UTC).isoformat(timespec="milliseconds")
    return {
        "source_format": "live",
        "capture": "live DCA1000 capture (radarcli record --live)",
        "host": socket.gethostname(),
        "host_ip": addr.host_ip,
        "fpga_ip": addr.fpga_ip,
        "data_port": str(addr.data_port),
        "fpga_version": fpga_version,
        "start_time_utc": start,
        "radar_control": options.radar_port or "none (--no-radar-control)",
        "packet_delay_us": repr(options.packet_delay_us),
        **base,
        "time_source": "host receive clock of each frame's first packet (UTC s since the epoch)",
    }


def _session(
    sock: socket.socket,
    options: LiveOptions,
    layout: DcaLayout,
    sink: _CycleSink,
    limit: int | None,
) -> _Session:
    stats = PacketStats()
    addr = options.address
    stream = Reassembler(
        stats,
        source=f"live data on {addr.host_ip}:{addr.data_port}",
        port=addr.data_port,
        reorder_window=options.reorder_window,
    )
    now = time.monotonic()
    deadline = None if options.duration_s is None else now + options.duration_s
    rx = Receiver(sock, options.ring_packets, addr.fpga_ip)
    frames = FrameAssembler(layout.bytes_per_frame)
    return _Session(rx, stream, frames, sink, limit, deadline, now, now)


def _run_capture(
    s: _Session,
    control: DcaControl,
    radar: RadarCli | None,
    commands: list[str],
    options: LiveOptions,
    on_progress: Callable[[LiveProgress], None] | None,
) -> str:
    """Record start, radar start, the loop; radar and record stopped whatever happens."""
    try:
        s.rx.start()
        s.stale = _discard_stale(s.rx)
        control.step(Command.RECORD_START)
        s.start = s.last_data = time.monotonic()  # durations count from record start
        if options.duration_s is not None:
            s.deadline = s.start + options.duration_s
        if radar is not None:
            radar.configure(commands)
        reason = _loop(s, options.data_timeout_s, on_progress)  # signals: see record_live
        s.end = time.monotonic()
        if s.limit is None or s.sink.count < s.limit:
            _flush(s)
    finally:
        if radar is not None:
            radar.stop()
        try:
            control.step(Command.RECORD_STOP)
        except CaptureError as err:
            warnings.warn(f"{err}; the recording is complete", CaptureWarning, stacklevel=2)
        s.rx.stop()
    return reason


def record_live(
    config_path: str | Path,
    output: str | Path,
    options: LiveOptions,
    *,
    device: str | None = None,
    force: bool = False,
    mirror: bool = False,
    on_progress: Callable[[LiveProgress], None] | None = None,
) -> LiveResult:
    """Record a TI radar + DCA1000 live into the MCAP recording ``output``.

    Parameters
    ----------
    config_path : path
        The mmWave SDK ``.cfg`` the radar runs (sent to it with ``radar_port``).
    output : path
        The ``.mcap`` recording (atomic; refused if it exists unless ``force``).
    options : LiveOptions
    device, mirror : as for :func:`~radarcli.capture.convert.record_capture`.
    on_progress : callable, optional
        Called about twice a second with a :class:`LiveProgress`.

    Raises
    ------
    UsageError
        Wrong arguments (exit code 2).
    CaptureError
        A step failed (board not answering, refused command, host IP on no
        interface, no data): one line naming it; nothing is written.
    """
    output, cfg_path = Path(output), Path(config_path)
    _check_outputs(output, cfg_path, options, force)
    family, profile, config, array_, layout = ti_setup(cfg_path, device, mirror)
    if options.frames and profile.num_frames and options.frames > profile.num_frames:
        raise UsageError(
            f"--frames {options.frames}: the profile {cfg_path} has numFrames = "
            f"{profile.num_frames} (the radar stops after them; numFrames 0 runs until stopped)"
        )
    limit = options.frames or (profile.num_frames or None)
    commands = profile_commands(cfg_path) if options.radar_port else []
    # Signals never interrupt from here: the capture loop stops at the first one, and a
    # second one while the board is stopped and the file finished must not lose the file.
    with interrupts.shielded():
        return _record(output, cfg_path, options, (family, profile, config, array_, layout),
                       limit, commands, force, mirror, on_progress)  # fmt: skip


def _record(
    output: Path,
    cfg_path: Path,
    options: LiveOptions,
    setup: tuple[Any, Any, RadarConfig, VirtualArray, DcaLayout],
    limit: int | None,
    commands: list[str],
    force: bool,
    mirror: bool,
    on_progress: Callable[[LiveProgress], None] | None,
) -> LiveResult:
    """:func:`record_live` once the arguments are checked: the board, the loop, the file."""
    family, profile, config, array_, layout = setup
    addr = options.address
    with contextlib.ExitStack() as stack:
        sock = bind_udp(addr.host_ip, addr.data_port, "data", rcvbuf_bytes=options.rcvbuf_bytes)
        stack.callback(sock.close)
        radar = None
        if options.radar_port is not None:  # a wrong port fails before the board is touched
            port = open_serial(options.radar_port, options.baud_rate, addr.timeout_s)
            stack.callback(port.close)
            radar = RadarCli(port, options.radar_port, addr.timeout_s)
        control = stack.enter_context(DcaControl(addr))
        version = control.connect(family.lanes, options.packet_delay_us)
        base = ti_metadata(cfg_path, family, profile, array_, mirror)
        meta = _metadata(cfg_path, options, str(version), base)
        writer = stack.enter_context(
            RecordingWriter(output, config, force=force, metadata=meta, zstd_level=1)
        )
        media = "application/json" if cfg_path.suffix.lower() == ".json" else "text/plain"
        writer.add_attachment(cfg_path.name, cfg_path.read_bytes(), media)
        raw = stack.enter_context(_raw_copy(options.raw_copy, force))
        offset = time.time() - time.monotonic()
        sink = _CycleSink(writer, layout, array_, profile.chirps_per_loop, raw, offset)
        stack.callback(sink.abandon)  # on an error, before the writer removes its file
        s = _session(sock, options, layout, sink, limit)
        reason = _run_capture(s, control, radar, commands, options, on_progress)
        duration = s.end - s.start
        sink.close()
        if sink.count == 0:
            raise CaptureError(f"no complete cycle received ({reason}): nothing written")
        result = _result(output, family.name, config, s, str(version), duration, reason)
        writer.update_metadata(_final_metadata(result))
    return result


def _result(
    output: Path,
    device: str,
    config: RadarConfig,
    s: _Session,
    version: str,
    duration_s: float,
    reason: str,
) -> LiveResult:
    stats = s.stream.stats
    return LiveResult(
        output=output,
        device=device,
        config=config,
        num_cycles=s.sink.count,
        stream_bytes=s.sink.count * s.frames.frame_bytes,
        received_packets=stats.packets,
        lost_packets=stats.lost_packets,
        lost_bytes=stats.lost_bytes,
        late_packets=stats.late_packets,
        reordered_packets=stats.reordered_packets,
        ignored_datagrams=s.stale + s.rx.foreign,
        zero_filled_cycles=runs_text(s.sink.flagged),
        fpga_version=version,
        duration_s=duration_s,
        stop_reason=reason,
    )


def _final_metadata(r: LiveResult) -> dict[str, str]:
    return {
        "stop_reason": r.stop_reason,
        "duration_s": f"{r.duration_s:.3f}",
        "stream_bytes": str(r.stream_bytes),
        "received_packets": str(r.received_packets),
        "lost_packets": str(r.lost_packets),
        "lost_bytes": str(r.lost_bytes),
        "late_packets": str(r.late_packets),
        "reordered_packets": str(r.reordered_packets),
        "ignored_datagrams": str(r.ignored_datagrams),
        "zero_filled_cycles": r.zero_filled_cycles,
    }
