"""``record --live`` failures: one line naming the step, exit 1, no output file; the
DCA1000 protocol against a real board's answers; the radar's serial CLI; Ctrl-C (issue 17)."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from _live_helpers import address, board, cycles, free_port, make_capture
from click.testing import CliRunner

from radarcli.capture.dca_control import (
    Command,
    FpgaVersion,
    decode_command,
    decode_response,
    encode_command,
    fpga_config_payload,
    packet_delay_payload,
)
from radarcli.capture.live import LiveOptions, record_live
from radarcli.capture.pcap import iter_packets, udp_payload
from radarcli.capture.radar_serial import RadarCli, profile_commands
from radarcli.cli import main
from radarcli.errors import CaptureError

DATA = Path(__file__).resolve().parents[2] / ".." / "shared" / "data" / "dca1000-pcap"


def _live_cli(cfg: Path, out: Path, addr, *extra: str) -> tuple[int, str]:
    args = ["record", "--live", "--config", str(cfg), "-o", str(out), "--no-radar-control"]
    args += ["--host-ip", addr.host_ip, "--fpga-ip", addr.fpga_ip, "--timeout", "0.3"]
    args += ["--config-port", str(addr.config_port), "--data-port", str(addr.data_port)]
    result = CliRunner().invoke(main, [*args, *extra])
    return result.exit_code, result.stderr


def _one_line(stderr: str) -> str:
    lines = stderr.strip().splitlines()
    assert len(lines) == 1, stderr
    assert lines[0].startswith("radarcli: error: "), stderr
    return lines[0].removeprefix("radarcli: error: ")


def test_a_board_that_does_not_answer(tmp_path: Path) -> None:
    _, cfg = make_capture(tmp_path, frames=1)
    addr = address()
    out = tmp_path / "out.mcap"
    code, err = _live_cli(cfg, out, addr)
    assert code == 1
    assert _one_line(err).startswith(
        f"DCA1000 at 127.0.0.2:{addr.config_port} did not answer 'system connect' within 0.3 s"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["capture.bin", "profile.cfg"]


def test_an_error_status_names_the_step(tmp_path: Path) -> None:
    source, cfg = make_capture(tmp_path, frames=1)
    addr = address()
    out = tmp_path / "out.mcap"
    with board(source, addr, fail=frozenset({Command.CONFIG_FPGA})):
        code, err = _live_cli(cfg, out, addr)
    assert code == 1
    assert _one_line(err) == (
        f"DCA1000 at 127.0.0.2:{addr.config_port} refused 'configure FPGA' (status 0x0001)"
    )
    assert not out.exists()


def test_a_host_ip_on_no_interface(tmp_path: Path) -> None:
    _, cfg = make_capture(tmp_path, frames=1)
    out = tmp_path / "out.mcap"
    addr = address()
    args = ["record", "--live", "--config", str(cfg), "-o", str(out), "--no-radar-control"]
    args += ["--host-ip", "203.0.113.7", "--data-port", str(addr.data_port)]
    result = CliRunner().invoke(main, args)
    assert result.exit_code == 1
    assert _one_line(result.stderr).startswith("host IP 203.0.113.7 is not on any interface")
    assert not out.exists()


def test_an_old_fpga_image_is_refused(tmp_path: Path) -> None:
    source, cfg = make_capture(tmp_path, frames=1)
    addr = address()
    out = tmp_path / "out.mcap"
    with board(source, addr, fpga_version=FpgaVersion(2, 5, False)):
        code, err = _live_cli(cfg, out, addr)
    assert code == 1
    assert "FPGA version 2.5 is older than 2.8" in _one_line(err)
    assert not out.exists()


def test_no_data_after_record_start(tmp_path: Path) -> None:
    """The board answers but no data reaches the data port (radar not running)."""
    source, cfg = make_capture(tmp_path, frames=2)
    addr = address()
    elsewhere = type(addr)(**{**addr.__dict__, "data_port": free_port()})
    out = tmp_path / "out.mcap"
    with board(source, elsewhere), pytest.raises(CaptureError, match=r"no data packet .* 0\.5 s"):
        record_live(cfg, out, LiveOptions(address=addr, frames=2, data_timeout_s=0.5))
    assert not out.exists()


def test_live_options_need_live(tmp_path: Path) -> None:
    _, cfg = make_capture(tmp_path, frames=1)
    result = CliRunner().invoke(
        main,
        [
            "record",
            str(tmp_path / "capture.bin"),
            "--config",
            str(cfg),
            "-o",
            str(tmp_path / "o.mcap"),
            "--frames",
            "3",
        ],
    )
    assert result.exit_code == 2 and "--frames needs --live" in result.stderr


# --- the protocol against a real board -----------------------------------------------------


def _real_answers() -> list[bytes]:
    path = DATA / "config_commands.pcap"
    if not path.is_file():
        pytest.skip(f"real test data {path} not present (see ../shared/data/README.md)")
    answers = []
    for _, linktype, frame in iter_packets(path):
        udp = udp_payload(linktype, frame)  # the UDP payload, without the Ethernet padding
        assert udp is not None and udp[0] == 4096  # to the host's config port
        answers.append(udp[1])
    return answers


def test_the_real_boards_answers_decode() -> None:
    """config_commands.pcap holds the answers of a DCA1000 (FPGA 2.8) to mmwave-capture-std's
    command tests, in their order: each echoes the command code we send, with status 0."""
    order = [
        Command.RESET_FPGA,
        Command.RESET_AR_DEVICE,
        Command.RECORD_START,
        Command.RECORD_STOP,
        Command.CONFIG_PACKET_DELAY,
        Command.CONFIG_FPGA,
        Command.CONFIG_EEPROM,
        Command.SYSTEM_CONNECT,
        Command.SYSTEM_ERROR,
        Command.READ_FPGA_VERSION,
    ]
    answers = _real_answers()
    assert len(answers) == len(order)
    for code, packet in zip(order, answers, strict=True):
        status = decode_response(packet, code, where="real board")
        if code == Command.READ_FPGA_VERSION:
            assert FpgaVersion.from_status(status) == FpgaVersion(2, 8, False)
            assert FpgaVersion(2, 8, False).to_status() == status
        else:
            assert status == 0
        assert encode_command(code)[2:4] == packet[2:4]  # the same code field
    with pytest.raises(CaptureError, match="answered 'system connect' with header"):
        decode_response(answers[0], Command.SYSTEM_CONNECT, where="real board")


def test_command_packets_are_tis_layout() -> None:
    """The documented TI packets: configure FPGA for a 2-lane device, 25 us packet delay."""
    fpga = encode_command(Command.CONFIG_FPGA, fpga_config_payload(2))
    assert fpga == bytes.fromhex("5aa5 0300 0600 01 02 01 02 03 1e aaee")
    delay = encode_command(Command.CONFIG_PACKET_DELAY, packet_delay_payload(25.0))
    assert delay == bytes.fromhex("5aa5 0b00 0600 be05 350c 0000 aaee")
    assert encode_command(Command.SYSTEM_CONNECT) == bytes.fromhex("5aa5 0900 0000 aaee")
    assert fpga_config_payload(4)[1] == 1
    assert decode_command(delay) == (Command.CONFIG_PACKET_DELAY, packet_delay_payload(25.0))
    with pytest.raises(CaptureError, match="payload size 7"):
        decode_command(delay[:4] + b"\x07" + delay[5:])


# --- the radar's serial CLI ----------------------------------------------------------------


class _FakePort:
    """An SDK demo CLI: echoes, then "Done" (or the scripted answer)."""

    def __init__(self, answers: dict[str, list[bytes]] | None = None) -> None:
        self.sent: list[str] = []
        self.answers = answers or {}
        self.lines: list[bytes] = []
        self.closed = False

    def write(self, data: bytes) -> int:
        cmd = data.decode().strip()
        self.sent.append(cmd)
        self.lines += [data, *self.answers.get(cmd.split()[0], [b"Done\r\n"]), b"mmwDemo:/>"]
        return len(data)

    def readline(self) -> bytes:
        return self.lines.pop(0) if self.lines else b""

    def reset_input_buffer(self) -> None:
        self.lines.clear()

    def close(self) -> None:
        self.closed = True


def test_radar_cli_drops_a_previous_sessions_answers_first(tmp_path: Path) -> None:
    """A stale "Done" in the port must not make each command read the previous answer
    (the last one, sensorStart's error, would then go unread)."""
    _, cfg = make_capture(tmp_path, frames=1)
    port = _FakePort({"sensorStart": [b"Error -1\r\n"]})
    port.lines.append(b"Done\r\n")  # left over from a previous session
    with pytest.raises(CaptureError, match="refused 'sensorStart': Error -1"):
        RadarCli(port, "/dev/fake", 1.0).configure(profile_commands(cfg))


def test_radar_cli_sends_the_profile_and_checks_done(tmp_path: Path) -> None:
    _, cfg = make_capture(tmp_path, frames=1)
    commands = profile_commands(cfg)
    assert commands[0] == "sensorStop" and commands[-1] == "sensorStart"
    assert not any(c.startswith("%") for c in commands)
    port = _FakePort()
    cli = RadarCli(port, "/dev/fake", 1.0)
    cli.configure(commands)
    cli.stop()
    assert port.sent == [*commands, "sensorStop"] and port.closed


def test_radar_cli_errors_name_the_command() -> None:
    port = _FakePort({"frameCfg": [b"Error -1\r\n"], "lowPower": []})
    cli = RadarCli(port, "/dev/fake", 0.5)
    with pytest.raises(CaptureError, match="radar at /dev/fake refused 'frameCfg 0 1': Error -1"):
        cli.send("frameCfg 0 1")
    port.lines.clear()
    with pytest.raises(
        CaptureError, match=r"did not answer 'Done' to 'lowPower 0 0' within 0\.5 s"
    ):
        cli.send("lowPower 0 0")


# --- Ctrl-C and SIGTERM: record stop, every complete cycle kept ----------------------------


def _emulated_live_command(tmp_path: Path) -> tuple[list[str], Path]:
    """``radarcli record --live --emulate`` of a 10-frame capture at 2 MB/s, and its output."""
    source, cfg = make_capture(tmp_path, frames=10)
    addr = address()
    out = tmp_path / "live.mcap"
    cmd = [sys.executable, "-c", "from radarcli.cli import main; main()", "record", "--live"]
    cmd += ["--emulate", str(source)]
    cmd += ["--config", str(cfg), "-o", str(out), "--emulate-rate", "2"]
    cmd += ["--config-port", str(addr.config_port), "--data-port", str(addr.data_port)]
    return cmd, out


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_stops_the_capture_and_keeps_the_cycles(tmp_path: Path, signum: int) -> None:
    cmd, out = _emulated_live_command(tmp_path)
    env = {**os.environ, "PYTHONWARNINGS": "error"}
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, env=env)
    time.sleep(2.5)
    proc.send_signal(signum)
    stdout, stderr = proc.communicate(timeout=20)
    assert proc.returncode == 0, stderr.decode()
    name = signal.Signals(signum).name
    assert f"stop: stopped by {name}" in stdout.decode()
    idx, _, meta = cycles(out)
    assert len(idx) >= 1 and idx == list(range(len(idx)))
    assert meta["stop_reason"] == f"stopped by {name}" and meta["lost_packets"] == "0"


def test_a_closed_terminal_stops_the_capture_cleanly(tmp_path: Path) -> None:
    """SIGHUP to the whole process group, as a closed terminal sends it: the recording
    stops and keeps its cycles; the helper processes (receiver, emulated board,
    multiprocessing's resource tracker) survive it, so the board is stopped and no
    traceback is printed (the tracker used to die, be relaunched and print a KeyError
    for each shared-memory block and semaphore)."""
    cmd, out = _emulated_live_command(tmp_path)
    proc = subprocess.Popen(
        cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, start_new_session=True
    )
    time.sleep(2.5)
    os.killpg(proc.pid, signal.SIGHUP)
    stdout, stderr = proc.communicate(timeout=20)
    err = stderr.decode()
    assert proc.returncode == 0, err
    assert "stop: stopped by SIGHUP" in stdout.decode()
    assert "Traceback" not in err and "resource_tracker" not in err, err
    assert "did not answer" not in err, err  # the emulated board got 'record stop'
    idx, _, meta = cycles(out)
    assert len(idx) >= 1 and idx == list(range(len(idx)))
    assert meta["stop_reason"] == "stopped by SIGHUP" and meta["lost_packets"] == "0"


def test_a_wrong_radar_port_fails_before_the_board_is_touched(tmp_path: Path) -> None:
    _, cfg = make_capture(tmp_path, frames=1)
    addr = address()
    out = tmp_path / "out.mcap"
    args = ["record", "--live", "--config", str(cfg), "-o", str(out), "--timeout", "0.2"]
    args += ["--host-ip", addr.host_ip, "--fpga-ip", addr.fpga_ip]
    args += ["--config-port", str(addr.config_port), "--data-port", str(addr.data_port)]
    result = CliRunner().invoke(main, [*args, "--radar-port", str(tmp_path / "ttyACM9")])
    assert result.exit_code == 1
    assert _one_line(result.stderr).startswith(f"--radar-port {tmp_path / 'ttyACM9'}: cannot open")
    assert not out.exists()


def test_radar_control_without_pyserial_says_how_to_install_it(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    from radarcli.capture.radar_serial import open_serial

    monkeypatch.setitem(sys.modules, "serial", None)  # import serial -> ImportError
    with pytest.raises(CaptureError, match=r"needs pyserial: pip install 'radarcli\[live\]'"):
        open_serial("/dev/ttyACM0", 115200, 1.0)
