"""DCA1000 data packets into the ADC byte stream, and the stream into frames.

One set of rules for a pcap file and for a live capture (``record --live``):

- a packet carries a sequence number (from 1), the count of ADC bytes sent
  before it, and samples; it belongs at that byte offset of the stream;
- a packet ahead of the next expected byte waits (up to ``reorder_window``
  packets) for the ones before it, so reordered packets are placed right;
- when more packets wait than that, or the stream ends, the hole before the
  first waiting one is lost: zero-filled, its packets counted from the
  sequence numbers (at least one), and every frame it touches is flagged;
- a packet behind the next expected byte (a duplicate, or one later than the
  window) is dropped and counted as late;
- a hole larger than the missing sequence numbers can hold (packets of at most
  the largest size seen) is not DCA1000 data: an error.
"""

from __future__ import annotations

from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field

from radarcli.errors import CaptureError

#: Packets a reassembler holds back waiting for a missing one (per stream).
REORDER_WINDOW = 32

#: A piece of the stream: the packet's samples, or the number of zero bytes of a hole.
Piece = tuple[float, bytes | memoryview | int]


@dataclass
class PacketStats:
    """What a pass over DCA1000 packets found (filled while reading).

    Attributes
    ----------
    packets, udp_packets, data_packets : int
        All packets, UDP ones, DCA1000 data packets to the data port (pcap
        files; live: received datagrams in all three).
    lost_packets : int
        Packets missing from the sequence numbers (their bytes were zero-filled).
    lost_bytes : int
        Zero-filled bytes.
    late_packets : int
        Duplicate packets, or packets later than the reorder window (dropped).
    reordered_packets : int
        Packets that arrived after later ones (waiting for them) and were placed right.
    stream_bytes : int
        Length of the reassembled ADC byte stream.
    ports : set of int
        UDP destination ports seen (for error messages).
    """

    packets: int = 0
    udp_packets: int = 0
    data_packets: int = 0
    lost_packets: int = 0
    lost_bytes: int = 0
    late_packets: int = 0
    reordered_packets: int = 0
    stream_bytes: int = 0
    ports: set[int] = field(default_factory=set)


class Reassembler:
    """Packets in arrival order in, stream pieces in stream order out.

    Parameters
    ----------
    stats : PacketStats
        Updated as packets come (``lost_*``, ``late_packets``, ``reordered_packets``,
        ``stream_bytes``).
    source : str
        Named in the error for a packet that is not DCA1000 data.
    port : int
        The UDP data port (named in that error).
    reorder_window : int
        Packets held back waiting for a missing one (0: a hole is lost at once).
    """

    def __init__(
        self,
        stats: PacketStats,
        *,
        source: str,
        port: int,
        reorder_window: int = REORDER_WINDOW,
    ) -> None:
        self.stats = stats
        self.source = source
        self.port = port
        self.window = reorder_window
        self._next_byte = 0
        self._next_seq: int | None = None
        self._largest = 0
        self._waiting: dict[int, tuple[float, int, bytes | memoryview]] = {}

    def push(
        self, time_s: float, seq: int, byte_count: int, data: bytes | memoryview, packet: int = 0
    ) -> list[Piece]:
        """Add one packet (``packet``: its number in a file, for the error); return the pieces
        of the stream it completes (often just itself)."""
        if len(data) > self._largest:
            self._largest = len(data)
        if byte_count == self._next_byte:
            out: list[Piece] = [self._take(time_s, seq, byte_count, data)]
            if self._waiting:  # it came after later packets: they follow it now
                self.stats.reordered_packets += 1
                self._drain(out)
            return out
        if byte_count < self._next_byte or byte_count in self._waiting:
            self.stats.late_packets += 1
            return []
        self._check_jump(seq, byte_count, packet)
        self._waiting[byte_count] = (time_s, seq, bytes(data))  # a copy: buffers are reused
        if len(self._waiting) <= self.window:
            return []
        out = []
        self._fill_hole(out)
        self._drain(out)
        return out

    @property
    def next_byte(self) -> int:
        """The stream offset the next in-order packet starts at."""
        return self._next_byte

    @property
    def waiting(self) -> int:
        """Packets held back, waiting for a missing one."""
        return len(self._waiting)

    def take_run(self, last_seq: int, end_byte: int, packet_bytes: int) -> None:
        """Take a run of packets that continue the stream exactly (the caller checked: the
        first starts at :attr:`next_byte`, each where the one before ends, none waiting),
        as :meth:`push` would one by one, without handling each; the caller copies their
        samples to the stream."""
        if self._waiting or end_byte < self._next_byte:
            raise CaptureError(f"{self.source}: take_run while packets wait or going back")
        self._largest = max(self._largest, packet_bytes)
        self._next_seq = last_seq + 1
        self._next_byte = self.stats.stream_bytes = end_byte

    def flush(self) -> list[Piece]:
        """The end of the stream: every hole before a waiting packet is lost."""
        out: list[Piece] = []
        while self._waiting:
            self._fill_hole(out)
            self._drain(out)
        return out

    def _take(self, time_s: float, seq: int, byte_count: int, data: bytes | memoryview) -> Piece:
        self._next_seq = seq + 1
        self._next_byte = byte_count + len(data)
        self.stats.stream_bytes = self._next_byte
        return time_s, data

    def _drain(self, out: list[Piece]) -> None:
        while self._next_byte in self._waiting:
            time_s, seq, data = self._waiting.pop(self._next_byte)
            out.append(self._take(time_s, seq, self._next_byte, data))

    def _check_jump(self, seq: int, byte_count: int, packet: int) -> None:
        gap = byte_count - self._next_byte
        missing = seq - (self._next_seq if self._next_seq is not None else 1)
        if gap > max(missing, 1) * self._largest:
            which = (
                f"packet {packet} (UDP port {self.port}, "
                if packet
                else f"a packet (UDP port {self.port}, "
            )
            raise CaptureError(
                f"{self.source}: {which}sequence number {seq}) jumps {gap} bytes ahead in the "
                f"ADC stream, more than {max(missing, 0)} missing packets of <= "
                f"{self._largest} bytes can hold: not DCA1000 data (wrong --port?)"
            )

    def _fill_hole(self, out: list[Piece]) -> None:
        first = min(self._waiting)
        time_s, seq, data = self._waiting.pop(first)
        gap = first - self._next_byte
        missing = seq - (self._next_seq if self._next_seq is not None else 1)
        self.stats.lost_bytes += gap
        self.stats.lost_packets += max(missing, 1)
        out.append((time_s, gap))
        out.append(self._take(time_s, seq, first, data))


@dataclass(frozen=True)
class StreamFrame:
    """One whole frame of the stream.

    Attributes
    ----------
    time_s : float
        Time of the packet that supplied the frame's first byte.
    data : bytearray
        The frame's bytes (a buffer reused for the next frame: decode it first).
    zero_filled_bytes : int
        Bytes of lost packets in this frame (0: complete).
    """

    time_s: float
    data: bytearray
    zero_filled_bytes: int


class FrameAssembler:
    """Stream pieces into whole frames of ``frame_bytes``, in constant memory."""

    def __init__(self, frame_bytes: int) -> None:
        if frame_bytes < 1:
            raise CaptureError(f"frame_bytes = {frame_bytes}: must be >= 1")
        self.frame_bytes = frame_bytes
        self._buf = bytearray(frame_bytes)
        self._zeros = memoryview(bytes(frame_bytes))
        self._fill = 0
        self._zero_filled = 0
        self._time = 0.0

    def add(self, time_s: float, piece: bytes | memoryview | int) -> Iterator[StreamFrame]:
        """Append one piece, yielding each frame it completes as soon as it is complete
        (the frame's buffer is reused by the rest of the piece: use it before the next one)."""
        size = piece if isinstance(piece, int) else len(piece)
        pos = 0
        while pos < size:
            if self._fill == 0:
                self._time = time_s
                self._zero_filled = 0
            n = min(size - pos, self.frame_bytes - self._fill)
            if isinstance(piece, int):
                self._buf[self._fill : self._fill + n] = self._zeros[:n]
                self._zero_filled += n
            else:
                self._buf[self._fill : self._fill + n] = piece[pos : pos + n]
            self._fill += n
            pos += n
            if self._fill == self.frame_bytes:
                self._fill = 0
                yield StreamFrame(self._time, self._buf, self._zero_filled)

    def add_run(
        self, data: memoryview, packet_bytes: int, times: Sequence[float]
    ) -> Iterator[StreamFrame]:
        """Append the samples of a run of whole packets of ``packet_bytes`` each, received at
        ``times``: :meth:`add` of each packet, in one copy per frame."""
        size, pos, frame_bytes = len(data), 0, self.frame_bytes
        while pos < size:
            if self._fill == 0:
                self._time = float(times[pos // packet_bytes])
                self._zero_filled = 0
            n = min(size - pos, frame_bytes - self._fill)
            self._buf[self._fill : self._fill + n] = data[pos : pos + n]
            self._fill += n
            pos += n
            if self._fill == frame_bytes:
                self._fill = 0
                yield StreamFrame(self._time, self._buf, self._zero_filled)


def iter_stream_frames(pieces: Iterable[Piece], frame_bytes: int) -> Iterator[StreamFrame]:
    """Whole frames of a piece stream, lazily (a partial last frame is not yielded)."""
    assembler = FrameAssembler(frame_bytes)
    for time_s, piece in pieces:
        yield from assembler.add(time_s, piece)


def add_to_runs(runs: list[tuple[int, int]], index: int) -> None:
    """Add ``index`` to ``runs`` of consecutive indices ``(first, last)`` (increasing)."""
    if runs and runs[-1][1] == index - 1:
        runs[-1] = (runs[-1][0], index)
    else:
        runs.append((index, index))


def runs_text(runs: Iterable[tuple[int, int]]) -> str:
    """``"3 5-7"`` for runs ``(3, 3), (5, 7)``; ``"none"`` for no runs."""
    parts = [f"{a}" if a == b else f"{a}-{b}" for a, b in runs]
    return " ".join(parts) or "none"
