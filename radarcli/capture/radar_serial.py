"""The mmWave SDK demo's serial CLI: send a profile's commands, check each "Done".

Needs ``pyserial`` (``pip install 'radarcli[live]'``), imported only when a
port is opened. The SDK demo echoes each command and answers ``Done`` or an
``Error ...`` line; a silent port is a timeout naming the command.
"""

from __future__ import annotations

import warnings
from collections.abc import Sequence
from pathlib import Path
from typing import Protocol

from radarcli.capture import CaptureWarning
from radarcli.errors import CaptureError

_MAX_REPLY_LINES = 50


class SerialPort(Protocol):
    """What radarcli needs of a serial port (``serial.Serial`` has it)."""

    def write(self, data: bytes) -> int | None: ...

    def readline(self) -> bytes: ...

    def reset_input_buffer(self) -> None: ...

    def close(self) -> None: ...


def profile_commands(cfg_path: Path) -> list[str]:
    """The CLI commands of an mmWave SDK ``.cfg``: no comments or blank lines, ending in
    ``sensorStart`` (appended when the file does not end with it)."""
    lines = []
    for raw in cfg_path.read_text(encoding="utf-8", errors="replace").splitlines():
        line = raw.split("%", 1)[0].strip()
        if line:
            lines.append(line)
    if not lines or lines[-1].split()[0] != "sensorStart":
        lines.append("sensorStart")
    return lines


def open_serial(port: str, baud_rate: int, timeout_s: float) -> SerialPort:
    """Open the radar's CLI port (pyserial)."""
    try:
        import serial
    except ImportError:
        raise CaptureError(
            f"--radar-port {port}: radar control needs pyserial: pip install 'radarcli[live]' "
            "(or pass --no-radar-control and start the radar with another tool)"
        ) from None
    try:
        return serial.Serial(port, baud_rate, timeout=timeout_s)
    except (serial.SerialException, ValueError) as err:
        raise CaptureError(f"--radar-port {port}: cannot open: {err}") from None


class RadarCli:
    """Commands to the radar over its CLI port, each checked."""

    def __init__(self, port: SerialPort, name: str, timeout_s: float) -> None:
        self.port = port
        self.name = name
        self.timeout_s = timeout_s

    def send(self, command: str) -> None:
        """Send one command and wait for ``Done``.

        Raises
        ------
        CaptureError
            An ``Error`` answer, or no ``Done`` within the timeout.
        """
        self.port.write(command.encode("ascii") + b"\n")
        for _ in range(_MAX_REPLY_LINES):
            raw = self.port.readline()
            if not raw:
                break
            line = raw.decode("ascii", errors="replace").strip()
            if line == "Done":
                return
            if line.startswith("Error") or "not recognized" in line:
                raise CaptureError(f"radar at {self.name} refused '{command}': {line}")
        raise CaptureError(
            f"radar at {self.name} did not answer 'Done' to '{command}' within "
            f"{self.timeout_s:g} s (right port? the SDK demo flashed and running?)"
        )

    def configure(self, commands: Sequence[str]) -> None:
        """Send each command in turn; what the port held before (a previous session's
        answers) is dropped first, so each answer is read after its own command."""
        self.port.reset_input_buffer()
        for command in commands:
            self.send(command)

    def stop(self) -> None:
        """``sensorStop``, then close the port; a failure is a warning (the recording is done)."""
        try:
            self.send("sensorStop")
        except (CaptureError, OSError) as err:
            warnings.warn(
                f"radar at {self.name}: sensorStop failed: {err}", CaptureWarning, stacklevel=2
            )
        finally:
            self.port.close()
