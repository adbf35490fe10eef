"""Hostile configuration inputs (issue 12): one line naming the file, exit 1 or 2, no traceback.

Pipeline TOML (``process``, ``compare``), scenario TOML (``simulate``), radar TOML
(``record --from array``), non-finite radar fields, the exit code of a missing input,
and the CLI's last-resort handling of MemoryError and of Ctrl-C outside a command.
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import threading
import time
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from radarcli import cli
from radarcli.cli import main
from radarcli.interrupts import Interrupted
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

BUILTIN = Path(cli.__file__).parent / "sim" / "scenarios"


def run(*args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, list(args))
    return r.exit_code, r.stdout, r.stderr


def one_error_line(err: str, name: str) -> str:
    """The single ``radarcli: error:`` line of ``err``; it names the file ``name``."""
    assert "Traceback" not in err, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("radarcli: error: "), err
    assert name in lines[0], err
    return lines[0]


def nested_toml(depth: int) -> str:
    return "x = " + "[" * depth + "]" * depth + "\n"


@pytest.fixture(scope="module")
def rec(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("rec") / "two-sources.mcap"
    simulate_to_file(load_scenario("two-sources"), path, cycles=3, seed=1)
    return path


def _process_and_compare(rec: Path, pipeline: Path, out: Path) -> Iterator[tuple[int, str]]:
    code, _, err = run("process", str(rec), "--pipeline", str(pipeline), "-o", str(out))
    assert not out.exists()
    yield code, err
    code, _, err = run("compare", str(rec), "--pipeline", str(pipeline))
    yield code, err


def test_pipeline_toml_with_invalid_utf8(rec: Path, tmp_path: Path) -> None:
    bad = tmp_path / "latin1.toml"
    bad.write_bytes(b'name = "fen\xeatre"\n[detection]\npfa = 1e-4\n')
    for code, err in _process_and_compare(rec, bad, tmp_path / "o.h5"):
        assert code == 2
        line = one_error_line(err, "latin1.toml")
        assert "not UTF-8" in line and "byte 11" in line


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_pipeline_toml_nested_too_deeply(rec: Path, tmp_path: Path, depth: int) -> None:
    deep = tmp_path / "deep.toml"
    deep.write_text(nested_toml(depth))
    for code, err in _process_and_compare(rec, deep, tmp_path / "o.h5"):
        assert code == 2
        assert "nested too deeply" in one_error_line(err, "deep.toml")


def test_pipeline_nested_inline_tables(rec: Path, tmp_path: Path) -> None:
    deep = tmp_path / "inline.toml"
    deep.write_text("x = " + "{a = " * 5_000 + "1" + "}" * 5_000 + "\n")
    for code, err in _process_and_compare(rec, deep, tmp_path / "o.h5"):
        assert code == 2
        assert "nested too deeply" in one_error_line(err, "inline.toml")


def test_bogus_detection_profile(rec: Path, tmp_path: Path) -> None:
    bogus = tmp_path / "bogus.toml"
    bogus.write_text('[detection]\nprofile = "bogus"\n')
    for code, err in _process_and_compare(rec, bogus, tmp_path / "o.h5"):
        assert code == 2
        assert "profile = 'bogus'" in one_error_line(err, "bogus.toml")
    code, _, err = run("compare", "--study", "detection", "--pipeline", str(bogus), "--trials", "5")
    assert code == 2
    assert "profile = 'bogus'" in one_error_line(err, "bogus.toml")


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_scenario_toml_nested_too_deeply(tmp_path: Path, depth: int) -> None:
    deep = tmp_path / "scene.toml"
    deep.write_text(nested_toml(depth))
    out = tmp_path / "s.mcap"
    code, _, err = run("simulate", str(deep), "-o", str(out))
    assert code == 2 and not out.exists()
    assert "nested too deeply" in one_error_line(err, "scene.toml")


def _array(tmp_path: Path) -> Path:
    arr = tmp_path / "adc.npy"
    np.save(arr, np.zeros((2, 3, 8, 256), np.int16))
    return arr


@pytest.mark.parametrize("depth", [1_000, 100_000])
def test_radar_toml_nested_too_deeply(tmp_path: Path, depth: int) -> None:
    deep = tmp_path / "radar.toml"
    deep.write_text(nested_toml(depth))
    out = tmp_path / "r.mcap"
    code, _, err = run("record", str(_array(tmp_path)), "--config", str(deep), "-o", str(out))
    assert code == 1 and not out.exists()
    assert "nested too deeply" in one_error_line(err, "radar.toml")


def _with_radar_line(line: str) -> str:
    text = (BUILTIN / "two-sources.toml").read_text()
    return text.replace("[radar]\n", f"[radar]\n{line}\n", 1)


@pytest.mark.parametrize("value", ["inf", "-inf", "nan"])
@pytest.mark.parametrize("key", ["carrier_hz", "bandwidth_hz", "sample_rate_hz", "noise_figure_db"])
def test_non_finite_radar_field_in_scenario(tmp_path: Path, key: str, value: str) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(_with_radar_line(f"{key} = {value}"))
    out = tmp_path / "s.mcap"
    code, _, err = run("simulate", str(scene), "--cycles", "2", "-o", str(out))
    assert code == 2 and not out.exists()
    line = one_error_line(err, "scene.toml")
    assert key in line and ("finite" in line or "must be > 0" in line)


def test_carrier_hz_infinity_in_radar_toml(tmp_path: Path) -> None:
    radar = tmp_path / "radar.toml"
    radar.write_text("[radar]\ncarrier_hz = inf\n")
    out = tmp_path / "r.mcap"
    code, _, err = run("record", str(_array(tmp_path)), "--config", str(radar), "-o", str(out))
    assert code == 1 and not out.exists()
    assert "carrier_hz = inf is invalid: must be a finite number" in one_error_line(
        err, "radar.toml"
    )


def test_missing_input_same_exit_code_everywhere(tmp_path: Path) -> None:
    missing = tmp_path / "missing.mcap"
    codes = {}
    for args in (
        ["info", str(missing)],
        ["process", str(missing), "-o", str(tmp_path / "o.h5")],
        ["compare", str(missing)],
    ):
        code, _, err = run(*args)
        one_error_line(err, "missing.mcap")
        codes[args[0]] = code
    assert set(codes.values()) == {1}, codes


def test_interrupt_while_parsing_the_command_line(monkeypatch: pytest.MonkeyPatch) -> None:
    """A signal outside a command (click turns it into Abort) keeps its exit code."""

    def interrupted(*a: object, **k: object) -> None:
        raise Interrupted(signal.SIGTERM)

    monkeypatch.setattr(cli._Group, "parse_args", interrupted)
    code, _, err = run("info", "x.mcap")
    assert code == 128 + signal.SIGTERM
    assert err.strip().splitlines()[-1] == "radarcli: interrupted (SIGTERM)"
    assert "Traceback" not in err


def test_memory_error_is_one_line(rec: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    import radarcli.io.mcap_info as mcap_info

    def blow_up(*a: object, **k: object) -> None:
        raise MemoryError("Unable to allocate 3.07 EiB for an array with shape (1,)")

    monkeypatch.setattr(mcap_info, "recording_info", blow_up)
    code, _, err = run("info", str(rec))
    assert code == 1 and "Traceback" not in err
    assert err.strip() == (
        "radarcli: error: out of memory: Unable to allocate 3.07 EiB for an array with shape (1,)"
    )


def _http_server() -> tuple[socket.socket, int]:
    """A TCP server on localhost that answers any connection with an HTTP 400."""
    srv = socket.socket()
    srv.bind(("127.0.0.1", 0))
    srv.listen(8)

    def serve() -> None:
        while True:
            try:
                conn, _ = srv.accept()
            except OSError:
                return
            try:
                conn.recv(65536)
                conn.sendall(
                    b"HTTP/1.1 400 Bad Request\r\nContent-Length: 0\r\n"
                    b"Connection: close\r\n\r\n" + b"x" * 100
                )
            except OSError:
                pass
            conn.close()

    threading.Thread(target=serve, daemon=True).start()
    return srv, srv.getsockname()[1]


def _copy(rec: Path, tmp_path: Path) -> Path:
    """A second input (another name, so another output)."""
    copy = tmp_path / "second.mcap"
    copy.write_bytes(rec.read_bytes())
    return copy


def _radarcli(*args: str) -> list[str]:
    return [sys.executable, "-c", "from radarcli.cli import main; main()", *args]


def test_dask_scheduler_that_answers_http(rec: Path, tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    srv, port = _http_server()
    out = tmp_path / "out"
    out.mkdir()
    try:
        proc = subprocess.run(
            _radarcli(
                "process",
                str(rec),
                str(_copy(rec, tmp_path)),
                "-o",
                str(out),
                "--format",
                "mcap",
                "--dask-scheduler",
                f"tcp://127.0.0.1:{port}",
            ),
            capture_output=True,
            text=True,
            timeout=120,
        )
    finally:
        srv.close()
    assert proc.returncode in (1, 2), proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radarcli: error: "), proc.stderr
    # the line names the address and says what is wrong (not just "out of memory")
    assert f"--dask-scheduler tcp://127.0.0.1:{port}: " in lines[0], proc.stderr
    assert "does not answer as a Dask scheduler" in lines[0] or "cannot connect" in lines[0]
    assert not list(out.iterdir())


def _children(pid: int) -> list[str]:
    """Command lines of the processes whose parent is ``pid``."""
    found = []
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            ppid = int(stat.rsplit(")", 1)[1].split()[1])
            if ppid == pid:
                found.append(Path(f"/proc/{entry}/cmdline").read_bytes().decode(errors="replace"))
        except (OSError, ValueError, IndexError):
            continue
    return found


@pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="needs /proc")
def test_ctrl_c_while_the_forkserver_starts(rec: Path, tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen(
        _radarcli(
            "process",
            str(rec),
            str(_copy(rec, tmp_path)),
            "-o",
            str(out),
            "--format",
            "mcap",
            "--jobs",
            "2",
        ),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        start_new_session=True,
    )
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and proc.poll() is None:
        if any("forkserver" in c for c in _children(proc.pid)):
            break
        time.sleep(0.005)
    os.killpg(proc.pid, signal.SIGINT)  # as the terminal does: the whole process group
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "Traceback" not in err, err
    assert err.strip().splitlines() == ["radarcli: interrupted (SIGINT)"]
