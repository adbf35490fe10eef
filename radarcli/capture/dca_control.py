"""The DCA1000 control protocol: command packets over UDP (config port, 4096 by default).

A command is ``header 0xA55A, command code (u16), payload size (u16), payload,
footer 0xEEAA``; the board answers from its config port to the host's with
``header, command code, status (u16), footer`` (8 bytes), status 0 = success.
All fields are little-endian. The FPGA version comes back in the status
field: major in bits 0-6, minor in bits 7-13, bit 14 set by the playback
image (facts from TI's DCA1000EVM CLI documentation and the public DCA1000
clients; the responses of a real board are in the project's test data).

:class:`DcaControl` runs the steps ``radarcli record --live`` needs, each with
a timeout and a one-line :class:`~radarcli.errors.CaptureError` naming the step.
"""

from __future__ import annotations

import enum
import errno
import math
import socket
import struct
from dataclasses import dataclass

from radarcli.capture.devices import Lanes
from radarcli.errors import CaptureError, UsageError

HEADER = 0xA55A
FOOTER = 0xEEAA
RESPONSE_BYTES = 8
#: Bytes per data packet the host asks for (TI's RF_API ``MAX_BYTES_PER_PACKET``).
PACKET_BYTES = 1470
#: The FPGA image this protocol was checked against (the released record image, 2.8).
MIN_FPGA_VERSION = (2, 8)
_FPGA_CLOCK_NS = 8  # packet delay is sent in FPGA clock ticks
_PLAYBACK_BIT = 0x4000


class Command(enum.IntEnum):
    """Command codes (TI DCA1000EVM CLI)."""

    RESET_FPGA = 0x01
    RESET_AR_DEVICE = 0x02
    CONFIG_FPGA = 0x03
    CONFIG_EEPROM = 0x04
    RECORD_START = 0x05
    RECORD_STOP = 0x06
    SYSTEM_CONNECT = 0x09
    SYSTEM_ERROR = 0x0A
    CONFIG_PACKET_DELAY = 0x0B
    READ_FPGA_VERSION = 0x0E


#: How each step is named in messages.
STEP_NAMES: dict[Command, str] = {
    Command.RESET_FPGA: "reset FPGA",
    Command.RESET_AR_DEVICE: "reset radar device",
    Command.CONFIG_FPGA: "configure FPGA",
    Command.CONFIG_EEPROM: "configure EEPROM",
    Command.RECORD_START: "record start",
    Command.RECORD_STOP: "record stop",
    Command.SYSTEM_CONNECT: "system connect",
    Command.SYSTEM_ERROR: "system error status",
    Command.CONFIG_PACKET_DELAY: "config packet delay",
    Command.READ_FPGA_VERSION: "read FPGA version",
}


def step_name(code: int) -> str:
    """The name of command ``code`` in messages ("system connect", ...)."""
    try:
        return STEP_NAMES[Command(code)]
    except ValueError:
        return f"command 0x{code:02x}"


def encode_command(code: int, payload: bytes = b"") -> bytes:
    """One command packet: header, code, payload size, payload, footer (little-endian)."""
    if not 0 <= code <= 0xFFFF or len(payload) > 0xFFFF:
        raise CaptureError(f"DCA1000 command 0x{code:x}: code or payload size out of range")
    return struct.pack("<HHH", HEADER, code, len(payload)) + payload + struct.pack("<H", FOOTER)


def decode_command(packet: bytes) -> tuple[int, bytes]:
    """``(code, payload)`` of a command packet (the emulator's side).

    Raises
    ------
    CaptureError
        Wrong header or footer, or a payload size that disagrees with the packet.
    """
    if len(packet) < 8:
        raise CaptureError(f"DCA1000 command: {len(packet)} bytes, a command has at least 8")
    head, code, size = struct.unpack_from("<HHH", packet)
    (foot,) = struct.unpack_from("<H", packet, len(packet) - 2)
    if head != HEADER or foot != FOOTER or size != len(packet) - 8:
        raise CaptureError(
            f"DCA1000 command: header 0x{head:04x}, footer 0x{foot:04x}, payload size {size} "
            f"in a {len(packet)}-byte packet (expected 0x{HEADER:04x}, 0x{FOOTER:04x})"
        )
    return code, packet[6:-2]


def encode_response(code: int, status: int) -> bytes:
    """The board's answer: header, code, status, footer."""
    return struct.pack("<HHHH", HEADER, code, status, FOOTER)


def decode_response(packet: bytes, code: int, *, where: str) -> int:
    """The status of the answer to command ``code``.

    Raises
    ------
    CaptureError
        Not an 8-byte response with the header, the same command code and the footer.
    """
    step = step_name(code)
    if len(packet) != RESPONSE_BYTES:
        raise CaptureError(
            f"{where} answered '{step}' with {len(packet)} bytes, not an 8-byte response"
        )
    head, got, status, foot = struct.unpack("<HHHH", packet)
    if head != HEADER or foot != FOOTER or got != code:
        raise CaptureError(
            f"{where} answered '{step}' with header 0x{head:04x}, command 0x{got:02x}, footer "
            f"0x{foot:04x} (expected 0x{HEADER:04x}, 0x{code:02x}, 0x{FOOTER:04x})"
        )
    return status


@dataclass(frozen=True)
class FpgaVersion:
    """The FPGA image version the board reports."""

    major: int
    minor: int
    playback: bool

    @classmethod
    def from_status(cls, status: int) -> FpgaVersion:
        return cls(status & 0x7F, (status >> 7) & 0x7F, bool(status & _PLAYBACK_BIT))

    def to_status(self) -> int:
        return self.major | self.minor << 7 | (_PLAYBACK_BIT if self.playback else 0)

    def __str__(self) -> str:
        return f"{self.major}.{self.minor}" + (" (playback)" if self.playback else "")


def fpga_config_payload(lanes: Lanes) -> bytes:
    """CONFIG_FPGA payload: raw logging, the device's LVDS lanes, LVDS capture, Ethernet
    streaming, 16-bit data (the only format the decoder reads), LVDS timeout 30 s."""
    lvds_mode = {4: 1, 2: 2}[lanes]
    return bytes((1, lvds_mode, 1, 2, 3, 30))


def packet_delay_payload(delay_us: float) -> bytes:
    """CONFIG_PACKET_DELAY payload: packet size, delay in 8 ns FPGA ticks, reserved."""
    limit_us = 0xFFFF * _FPGA_CLOCK_NS / 1000
    if not (math.isfinite(delay_us) and 0 <= delay_us * 1000 / _FPGA_CLOCK_NS < 0xFFFF + 0.5):
        raise UsageError(f"--packet-delay {delay_us} us: must be 0..{limit_us:g} us")
    ticks = round(delay_us * 1000 / _FPGA_CLOCK_NS)
    return struct.pack("<HHH", PACKET_BYTES, ticks, 0)


@dataclass(frozen=True)
class DcaAddress:
    """Where the host and the board are.

    Attributes
    ----------
    host_ip : str
        The host's address on the board's link (192.168.33.30 for a factory board).
    fpga_ip : str
        The board's address (192.168.33.180).
    config_port, data_port : int
        UDP ports of commands (on both sides) and of data (on the host).
    timeout_s : float
        How long a command waits for its answer.
    """

    host_ip: str = "192.168.33.30"
    fpga_ip: str = "192.168.33.180"
    config_port: int = 4096
    data_port: int = 4098
    timeout_s: float = 1.0

    def __post_init__(self) -> None:
        for name in ("config_port", "data_port"):
            port = getattr(self, name)
            if not 1 <= port <= 65535:
                raise UsageError(f"--{name.replace('_', '-')} {port}: must be 1..65535")
        for name in ("host_ip", "fpga_ip"):
            try:
                socket.inet_aton(getattr(self, name))
            except OSError:
                raise UsageError(
                    f"--{name.replace('_', '-')} {getattr(self, name)!r}: not an IPv4 address"
                ) from None
        if not self.timeout_s > 0:
            raise UsageError(f"DCA1000 timeout_s = {self.timeout_s}: must be > 0")

    @property
    def board(self) -> str:
        return f"DCA1000 at {self.fpga_ip}:{self.config_port}"


def _large_rcvbuf(sock: socket.socket, size: int) -> None:
    """Ask for a receive buffer of ``size`` bytes: beyond ``net.core.rmem_max`` where the
    process may (SO_RCVBUFFORCE, CAP_NET_ADMIN), else up to it."""
    force = getattr(socket, "SO_RCVBUFFORCE", None)
    if force is not None:
        try:
            sock.setsockopt(socket.SOL_SOCKET, force, size)
            return
        except OSError:
            pass
    sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size)


def bind_udp(ip: str, port: int, what: str, *, rcvbuf_bytes: int = 0) -> socket.socket:
    """A UDP socket bound to ``(ip, port)``; a host IP on no interface is one clear line."""
    sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    try:
        if rcvbuf_bytes:
            _large_rcvbuf(sock, rcvbuf_bytes)
        sock.bind((ip, port))
    except OSError as err:
        sock.close()
        if err.errno == errno.EADDRNOTAVAIL:
            raise CaptureError(
                f"host IP {ip} is not on any interface (give the address of the network card "
                "the DCA1000 is plugged into with --host-ip)"
            ) from None
        if err.errno == errno.EADDRINUSE:
            raise CaptureError(
                f"{what} port {ip}:{port} is in use (another DCA1000 client running?)"
            ) from None
        raise CaptureError(f"cannot bind the {what} port {ip}:{port}: {err.strerror}") from None
    return sock


class DcaControl:
    """The host side of the control protocol (a context manager owning its socket)."""

    def __init__(self, address: DcaAddress) -> None:
        self.address = address
        self._sock = bind_udp(address.host_ip, address.config_port, "config")
        self._sock.settimeout(address.timeout_s)

    def close(self) -> None:
        self._sock.close()

    def __enter__(self) -> DcaControl:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def command(self, code: Command, payload: bytes = b"") -> int:
        """Send one command, return the status of its answer (stale answers are skipped)."""
        addr = self.address
        where = addr.board
        try:
            self._sock.sendto(encode_command(code, payload), (addr.fpga_ip, addr.config_port))
            while True:
                packet, _ = self._sock.recvfrom(64)
                if len(packet) == RESPONSE_BYTES and packet[2:4] != struct.pack("<H", code):
                    continue  # the late answer to an earlier command
                return decode_response(packet, code, where=where)
        except TimeoutError:
            raise CaptureError(
                f"{where} did not answer '{step_name(code)}' within {addr.timeout_s:g} s "
                "(board powered, cable in, host IP right, firewall open for UDP?)"
            ) from None
        except OSError as err:
            raise CaptureError(f"{where}: '{step_name(code)}' failed: {err.strerror}") from None

    def step(self, code: Command, payload: bytes = b"") -> None:
        """Run a command whose status must be 0."""
        status = self.command(code, payload)
        if status != 0:
            raise CaptureError(
                f"{self.address.board} refused '{step_name(code)}' (status 0x{status:04x})"
            )

    def connect(self, lanes: Lanes, packet_delay_us: float) -> FpgaVersion:
        """System connect, FPGA version check, reset, FPGA configuration, packet delay."""
        self.step(Command.SYSTEM_CONNECT)
        version = FpgaVersion.from_status(self.command(Command.READ_FPGA_VERSION))
        if version.playback:
            raise CaptureError(
                f"{self.address.board} runs the FPGA playback image {version}: flash the "
                "record image (DCA1000 user's guide, FPGA reflashing)"
            )
        if (version.major, version.minor) < MIN_FPGA_VERSION:
            want = ".".join(map(str, MIN_FPGA_VERSION))
            raise CaptureError(
                f"{self.address.board}: FPGA version {version} is older than {want}, the "
                f"version this protocol was checked against: flash the {want} record image "
                "shipped with mmWave Studio"
            )
        self.step(Command.RESET_FPGA)
        self.step(Command.CONFIG_FPGA, fpga_config_payload(lanes))
        self.step(Command.CONFIG_PACKET_DELAY, packet_delay_payload(packet_delay_us))
        return version
