"""DCA1000 raw-data UDP packets from libpcap (tcpdump) or pcapng (Wireshark) files.

Pure Python (``struct``): both byte orders, microsecond and nanosecond
libpcap, pcapng Enhanced/Simple Packet Blocks; link layers Ethernet (with
VLAN tags), raw IPv4, Linux cooked (SLL, SLL2) and BSD loopback; IPv4/UDP.

A DCA1000 data packet (UDP, destination port 4098 by default) carries a 4-byte
little-endian sequence number (from 1), a 6-byte little-endian count of the
ADC bytes sent before it, then the samples. Lost packets show as a jump in
the byte count: the gap is zero-filled, and the number of packets missing
(from the sequence numbers) is counted. Configuration packets (port 4096)
and any other traffic are ignored.
"""

from __future__ import annotations

import struct
from collections.abc import Generator, Iterator
from pathlib import Path
from typing import BinaryIO

from radarcli.capture.reassembly import PacketStats, Reassembler
from radarcli.errors import CaptureError

__all__ = [
    "DCA_DATA_PORT",
    "PacketStats",
    "PcapStream",
    "is_pcap_header",
    "is_pcap_magic",
    "iter_dca_chunks",
    "iter_packets",
    "scan",
]

DCA_DATA_PORT = 4098
_DCA_HEADER = 10
_MAX_PACKET = 262_144  # largest snapshot length tcpdump/Wireshark write
_MAX_BLOCK = 16 * 1024 * 1024  # largest pcapng block Wireshark reads


#: libpcap magic number, read little-endian -> (byte order of the file, seconds per tick)
LIBPCAP_MAGICS: dict[int, tuple[str, float]] = {
    0xA1B2C3D4: ("<", 1e-6),
    0xA1B23C4D: ("<", 1e-9),
    0xD4C3B2A1: (">", 1e-6),
    0x4D3CB2A1: (">", 1e-9),
}
#: pcapng Section Header Block type (a palindrome: the same in either byte order)
PCAPNG_MAGIC = 0x0A0D0D0A
#: pcapng byte-order magic, read little-endian: little- or big-endian section
PCAPNG_BYTE_ORDER = (0x1A2B3C4D, 0x4D3C2B1A)


def _u32_le(data: bytes) -> int:
    return int(struct.unpack("<I", data)[0])


def is_pcap_magic(head: bytes) -> bool:
    """True if ``head`` starts with a libpcap or pcapng magic number (nothing else checked)."""
    return len(head) >= 4 and _u32_le(head[:4]) in (*LIBPCAP_MAGICS, PCAPNG_MAGIC)


def is_pcap_header(head: bytes) -> bool:
    """True if ``head`` (the first 12 bytes of a file) starts a libpcap or pcapng capture.

    libpcap: one of the four magic numbers (either byte order, micro- or
    nanoseconds) followed by major version 2; pcapng: a Section Header Block
    type followed, after the block length, by the byte-order magic. Checking
    the second field too keeps raw ADC data that happens to start with a magic
    number from being mistaken for a capture.
    """
    if not is_pcap_magic(head):
        return False
    magic = _u32_le(head[:4])
    if magic in LIBPCAP_MAGICS:
        endian = LIBPCAP_MAGICS[magic][0]
        return len(head) >= 6 and struct.unpack(endian + "H", head[4:6])[0] == 2
    return len(head) >= 12 and _u32_le(head[8:12]) in PCAPNG_BYTE_ORDER


def _read_exact(fh: BinaryIO, n: int) -> bytes | None:
    data = fh.read(n)
    return data if len(data) == n else None


def _iter_libpcap(fh: BinaryIO, head: bytes, source: str) -> Iterator[tuple[float, int, bytes]]:
    endian, tick = LIBPCAP_MAGICS[_u32_le(head[:4])]
    rest = _read_exact(fh, 20)
    if rest is None:
        raise CaptureError(f"{source}: truncated pcap global header")
    snaplen = struct.unpack(endian + "I", rest[12:16])[0]
    linktype = struct.unpack(endian + "I", rest[16:20])[0] & 0x0FFFFFFF
    rec = struct.Struct(endian + "IIII")
    count = 0
    while True:
        hdr = _read_exact(fh, 16)
        if hdr is None:
            return
        count += 1
        sec, frac, caplen, _ = rec.unpack(hdr)
        if caplen > max(snaplen, _MAX_PACKET):
            raise CaptureError(
                f"{source}: malformed pcap: packet {count} claims {caplen} captured bytes"
            )
        data = _read_exact(fh, caplen)
        if data is None:
            return  # truncated last packet: ignore it
        yield sec + frac * tick, linktype, data


def _iter_pcapng(fh: BinaryIO, head: bytes, source: str) -> Iterator[tuple[float, int, bytes]]:
    endian = "<"
    links: list[tuple[int, float]] = []
    pending = head
    while True:
        hdr = pending if pending else _read_exact(fh, 8)
        pending = b""
        if hdr is None or len(hdr) < 8:
            return
        btype = struct.unpack(endian + "I", hdr[:4])[0]
        if btype == PCAPNG_MAGIC:
            bom = _read_exact(fh, 4)
            if bom is None:
                return
            endian = "<" if _u32_le(bom) == PCAPNG_BYTE_ORDER[0] else ">"
            length = struct.unpack(endian + "I", hdr[4:8])[0]
            if length < 28 or length % 4 or length > _MAX_BLOCK:
                raise CaptureError(f"{source}: malformed pcapng section header (length {length})")
            body = _read_exact(fh, length - 12)
            if body is None:
                return
            links = []
            continue
        length = struct.unpack(endian + "I", hdr[4:8])[0]
        if length < 12 or length % 4 or length > _MAX_BLOCK:
            raise CaptureError(f"{source}: malformed pcapng block (type {btype}, length {length})")
        body = _read_exact(fh, length - 8)
        if body is None:
            return
        body = body[:-4]
        if btype == 1:  # interface description
            if len(body) < 8:
                raise CaptureError(f"{source}: malformed pcapng interface block (length {length})")
            linktype = struct.unpack(endian + "H", body[:2])[0]
            links.append((linktype, _tsresol(body[8:], endian)))
        elif btype == 6 and len(body) >= 20:  # enhanced packet
            iface, hi, lo, caplen, _ = struct.unpack(endian + "IIIII", body[:20])
            if iface < len(links):
                linktype, tick = links[iface]
                yield ((hi << 32) | lo) * tick, linktype, body[20 : 20 + caplen]
        elif btype == 3 and links:  # simple packet, no timestamp
            yield 0.0, links[0][0], body[4:]


def _tsresol(options: bytes, endian: str) -> float:
    pos = 0
    while pos + 4 <= len(options):
        code, size = struct.unpack(endian + "HH", options[pos : pos + 4])
        if code == 0:
            break
        if pos + 4 + size > len(options):
            break  # malformed option: keep the default resolution
        if code == 9 and size >= 1:
            v = options[pos + 4]
            return 2.0 ** -(v & 0x7F) if v & 0x80 else 10.0**-v
        pos += 4 + (size + 3) // 4 * 4
    return 1e-6


def iter_packets(path: str | Path) -> Iterator[tuple[float, int, bytes]]:
    """Yield ``(time_s, linktype, frame_bytes)`` for every captured packet, lazily.

    Raises
    ------
    CaptureError
        The file is not a libpcap or pcapng capture.
    """
    p = Path(path)
    try:
        fh = p.open("rb")
    except OSError as err:
        raise CaptureError(f"{p}: cannot read pcap: {err.strerror}") from None
    with fh:
        head = fh.read(4)
        if len(head) < 4:
            raise CaptureError(f"{p}: not a pcap file ({len(head)} bytes)")
        magic = _u32_le(head)
        if magic in LIBPCAP_MAGICS:
            yield from _iter_libpcap(fh, head, str(p))
        elif magic == PCAPNG_MAGIC:
            rest = fh.read(4)
            yield from _iter_pcapng(fh, head + rest, str(p))
        else:
            raise CaptureError(f"{p}: not a pcap or pcapng file (magic 0x{magic:08x})")


def udp_payload(linktype: int, frame: bytes) -> tuple[int, bytes] | None:
    """``(destination_port, payload)`` of an IPv4/UDP packet, or None for anything else."""
    if linktype == 1:  # Ethernet
        off, ethertype = 14, struct.unpack(">H", frame[12:14])[0] if len(frame) >= 14 else 0
        while ethertype in (0x8100, 0x88A8) and len(frame) >= off + 4:
            ethertype = struct.unpack(">H", frame[off + 2 : off + 4])[0]
            off += 4
        if ethertype != 0x0800:
            return None
    elif linktype in (101, 12, 228):  # raw IPv4
        off = 0
    elif linktype == 113:  # Linux cooked SLL
        if len(frame) < 16 or struct.unpack(">H", frame[14:16])[0] != 0x0800:
            return None
        off = 16
    elif linktype == 276:  # SLL2
        if len(frame) < 20 or struct.unpack(">H", frame[0:2])[0] != 0x0800:
            return None
        off = 20
    elif linktype == 0:  # BSD loopback, host-order family
        off = 4
    else:
        return None
    ip = frame[off:]
    if len(ip) < 20 or ip[0] >> 4 != 4 or ip[9] != 17:
        return None
    frag = struct.unpack(">H", ip[6:8])[0]
    if frag & 0x3FFF:  # a fragment: DCA1000 packets fit one frame
        return None
    ihl = (ip[0] & 0x0F) * 4
    total = struct.unpack(">H", ip[2:4])[0]
    udp = ip[ihl : max(total, ihl + 8)]
    if len(udp) < 8:
        return None
    dport, ulen = struct.unpack(">HH", udp[2:6])
    return dport, udp[8:ulen] if ulen >= 8 else udp[8:]


def iter_dca_chunks(
    path: str | Path, stats: PacketStats, *, port: int = DCA_DATA_PORT
) -> Generator[tuple[float, bytes | int], None, None]:
    """Yield ``(time_s, piece)`` of the reassembled ADC stream, in order, lazily.

    A piece is the ``bytes`` of a packet or, for a gap in the byte count, the
    ``int`` number of zero bytes that fill it (with the time of the packet after
    the gap; not allocated here, so a scan stays cheap); ``stats`` is updated as
    the file is read. The rules (reordering, loss, late packets) are
    :mod:`radarcli.capture.reassembly`'s, the same as a live capture's.

    Raises
    ------
    CaptureError
        A byte count that jumps further than the missing sequence numbers can
        explain (packets of at most the largest size seen): not DCA1000 data.
    """
    stream = Reassembler(stats, source=str(path), port=port)
    for time_s, linktype, frame in iter_packets(path):
        stats.packets += 1
        udp = udp_payload(linktype, frame)
        if udp is None:
            continue
        stats.udp_packets += 1
        dport, payload = udp
        stats.ports.add(dport)
        if dport != port or len(payload) <= _DCA_HEADER:
            continue
        stats.data_packets += 1
        seq = struct.unpack("<I", payload[:4])[0]
        byte_count = int.from_bytes(payload[4:10], "little")
        for piece in stream.push(time_s, seq, byte_count, payload[_DCA_HEADER:], stats.packets):
            yield piece  # type: ignore[misc]
    for piece in stream.flush():
        yield piece  # type: ignore[misc]


def scan(path: str | Path, *, port: int = DCA_DATA_PORT) -> PacketStats:
    """One pass over the file: counts and the reassembled stream length.

    Raises
    ------
    CaptureError
        No DCA1000 data packets (names the ports that were seen).
    """
    stats = PacketStats()
    for _ in iter_dca_chunks(path, stats, port=port):
        pass
    if stats.data_packets == 0:
        seen = ", ".join(str(p) for p in sorted(stats.ports)) or "none"
        raise CaptureError(
            f"{path}: no DCA1000 data packets (UDP port {port}) among {stats.packets} packets "
            f"({stats.udp_packets} UDP; destination ports seen: {seen})"
        )
    return stats


class PcapStream:
    """The reassembled ADC stream of a pcap file, read like ``dca1000.ByteStream``.

    ``time_s`` is the capture time of the packet that supplied the first byte
    of the last :meth:`read`.
    """

    def __init__(self, path: str | Path, *, port: int = DCA_DATA_PORT) -> None:
        self.stats = PacketStats()
        self._chunks: Generator[tuple[float, bytes | int], None, None] = iter_dca_chunks(
            path, self.stats, port=port
        )
        self._buf = b""
        self._zeros = 0  # zero-fill bytes still to come before the next packet
        self._buf_time = 0.0
        self.time_s = 0.0

    def read(self, n: int) -> bytes:
        parts: list[bytes] = []
        first_time: float | None = None
        while n > 0:
            if not self._buf and not self._zeros:
                nxt = next(self._chunks, None)
                if nxt is None:
                    break
                self._buf_time, piece = nxt
                if isinstance(piece, int):
                    self._zeros = piece
                else:
                    self._buf = piece
                continue
            if first_time is None:
                first_time = self._buf_time
            if self._zeros:
                take = bytes(min(n, self._zeros))
                self._zeros -= len(take)
            else:
                take = self._buf[:n]
                self._buf = self._buf[n:]
            parts.append(take)
            n -= len(take)
        if first_time is not None:
            self.time_s = first_time
        return b"".join(parts)

    def close(self) -> None:
        self._chunks.close()

    def __enter__(self) -> PcapStream:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()
