"""Faults (issue 12): kill -9, SIGTERM and Ctrl-C at a seeded moment, and a full disk.

Real ``radarcli`` subprocesses are killed once their temporary output appears. After
``kill -9`` the temporary stays (nothing can run), but the next run into the folder
removes it, and leaves alone a temporary whose writer is alive. Batch workers never
outlive the batch, and a stop signal leaves no temporary. Every wait is bounded.
"""

from __future__ import annotations

import os
import random
import shutil
import signal
import subprocess
import sys
import time
import uuid
from collections.abc import Iterator
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.io.atomic import _host
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario

RADARCLI = Path(sys.executable).with_name("radarcli")
MARKER = "RADARCLI_FAULT_TEST"
pytestmark = pytest.mark.skipif(
    not RADARCLI.is_file() or not Path("/proc/self/environ").is_file(),
    reason="needs the radarcli entry point beside the interpreter and /proc (Linux)",
)


@pytest.fixture(scope="module")
def long_recording(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A recording that takes about 1.5 s to process: killed while its output is written."""
    path = tmp_path_factory.mktemp("faults") / "long.mcap"
    simulate_to_file(load_scenario("highway"), path, cycles=100, seed=3)
    return path


@pytest.fixture(scope="module")
def drive(tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """Six short recordings (about 0.25 s each): a batch job."""
    d = tmp_path_factory.mktemp("faults-drive")
    first = d / "drive_00.mcap"
    simulate_to_file(load_scenario("highway"), first, cycles=20, seed=4)
    for i in range(1, 6):
        shutil.copy(first, d / f"drive_{i:02d}.mcap")
    return sorted(d.iterdir())


@pytest.fixture
def live_pid() -> Iterator[int]:
    """A sleeping child process: the writer of a temporary that must not be touched."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        yield child.pid
    finally:
        child.kill()
        child.wait(timeout=10)


def _start(
    args: list[str], log: Path, marker: str = "", *, session: bool = False
) -> subprocess.Popen[bytes]:
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", MARKER: marker}
    with log.open("wb") as err:
        return subprocess.Popen(
            [str(RADARCLI), *args],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=env,
            start_new_session=session,
        )


def _temporaries(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


def _outputs(folder: Path) -> set[str]:
    return {p.name for p in folder.iterdir() if not p.name.startswith(".")}


def _kill_while_writing(
    proc: subprocess.Popen[bytes], folder: Path, sig: int, seed: int
) -> list[str]:
    """Send ``sig`` to ``proc`` at a seeded moment after its first temporary appears."""
    deadline = time.monotonic() + 30
    while not _temporaries(folder):
        if proc.poll() is not None or time.monotonic() > deadline:
            proc.kill()
            pytest.fail(f"no temporary appeared in {folder} (exit {proc.poll()})")
        time.sleep(0.01)
    time.sleep(random.Random(seed).uniform(0.0, 0.3))
    seen = _temporaries(folder)
    proc.send_signal(sig)
    proc.wait(timeout=20)
    return seen


def _marked_pids(marker: str, command: bytes = b"") -> list[int]:
    """Processes (the batch, its forkserver and workers) that carry ``marker``."""
    needle = f"{MARKER}={marker}".encode()
    pids = []
    for env in Path("/proc").glob("[0-9]*/environ"):
        try:
            if needle in env.read_bytes().split(b"\0") and (
                command in (env.parent / "cmdline").read_bytes()
            ):
                pids.append(int(env.parent.name))
        except OSError:  # ended meanwhile, or a zombie
            continue
    return pids


def _run(*args: str) -> tuple[int, str]:
    r = CliRunner().invoke(main, list(args))
    return r.exit_code, r.stderr


def _hand_made_temporary(folder: Path, pid: int) -> Path:
    path = folder / f".other.h5.{pid}@{_host()}.abcdefgh.part"
    path.write_bytes(b"a live writer's half file")
    return path


@pytest.mark.parametrize("command", ["process-h5", "process-mcap", "simulate"])
def test_kill_9_temporary_is_removed_by_the_next_run(
    tmp_path: Path, long_recording: Path, drive: list[Path], live_pid: int, command: str
) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    if command == "simulate":
        out = out_dir / "sim.mcap"
        args = ["simulate", "highway", "-o", str(out), "--cycles", "400"]
    else:
        out = out_dir / ("rec.h5" if command == "process-h5" else "rec.mcap")
        args = ["process", str(long_recording), "-o", str(out)]
    proc = _start(args, tmp_path / "log")
    seen = _kill_while_writing(proc, out_dir, signal.SIGKILL, seed=len(command))
    assert proc.returncode == -signal.SIGKILL and not out.exists()
    assert _temporaries(out_dir) == seen != []  # kill -9: nothing could remove it
    live = _hand_made_temporary(out_dir, live_pid)

    if command == "simulate":  # a later, short run into the same folder
        later = ["simulate", "highway", "-o", str(out_dir / "new.mcap"), "--cycles", "3"]
    else:
        later = ["process", str(drive[0]), "-o", str(out_dir / f"new{out.suffix}")]
    code, err = _run(*later)
    assert code == 0, err
    assert _temporaries(out_dir) == [live.name]
    assert live.read_bytes() == b"a live writer's half file"


def test_kill_9_of_a_serial_batch_then_skip_existing(tmp_path: Path, drive: list[Path]) -> None:
    """--skip-existing redoes the file that was being written, never counts a temporary."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    args = ["process", *map(str, drive), "-o", str(out_dir), "--jobs", "1"]
    proc = _start(args, tmp_path / "log")
    seen = _kill_while_writing(proc, out_dir, signal.SIGKILL, seed=7)
    done = _outputs(out_dir)
    assert _temporaries(out_dir) == seen and len(done) < len(drive)

    code, err = _run(*args, "--skip-existing")
    assert code == 0, err
    assert err.count(": skipped (") == len(done)  # not the summary line's "0 skipped"
    assert _outputs(out_dir) == {p.stem + ".h5" for p in drive}
    assert _temporaries(out_dir) == []


def test_kill_9_of_a_parallel_batch_ends_its_workers(tmp_path: Path, drive: list[Path]) -> None:
    """The forkserver and workers end with the batch and write no more outputs."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    marker = uuid.uuid4().hex
    args = ["process", *map(str, drive), "-o", str(out_dir), "--jobs", "2"]
    proc = _start(args, tmp_path / "log", marker)
    _kill_while_writing(proc, out_dir, signal.SIGKILL, seed=8)
    deadline = time.monotonic() + 5
    while _marked_pids(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _marked_pids(marker) == [], "workers outlived the batch"
    after_kill = _outputs(out_dir)
    time.sleep(0.5)
    assert _outputs(out_dir) == after_kill and len(after_kill) < len(drive)
    assert len(_temporaries(out_dir)) <= 2  # the killed workers', for the next run


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGINT])
def test_stop_signal_of_a_parallel_batch_leaves_no_temporary(
    tmp_path: Path, drive: list[Path], sig: signal.Signals
) -> None:
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    marker = uuid.uuid4().hex
    args = ["process", *map(str, drive), "-o", str(out_dir), "--jobs", "2", "--format", "mcap"]
    proc = _start(args, tmp_path / "log", marker)
    _kill_while_writing(proc, out_dir, sig, seed=int(sig))
    err = (tmp_path / "log").read_text()
    assert proc.returncode == 128 + sig, err
    assert f"radarcli: interrupted ({sig.name})" in err and "Traceback" not in err
    assert _temporaries(out_dir) == []
    assert len(_outputs(out_dir)) < len(drive)
    deadline = time.monotonic() + 5
    while _marked_pids(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _marked_pids(marker) == []


@pytest.mark.parametrize("seed", [1, 2])
def test_ctrl_c_while_the_workers_start(tmp_path: Path, drive: list[Path], seed: int) -> None:
    """Ctrl-C reaches the whole process group, also the forkserver importing radarcli."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    marker = uuid.uuid4().hex
    args = ["process", *map(str, drive), "-o", str(out_dir), "--jobs", "2"]
    proc = _start(args, tmp_path / "log", marker, session=True)
    deadline = time.monotonic() + 20
    while not _marked_pids(marker, b"forkserver"):
        if proc.poll() is not None or time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"no forkserver started (exit {proc.poll()})")
        time.sleep(0.005)
    time.sleep(random.Random(seed).uniform(0.0, 0.4))
    err = _signal_group(proc, signal.SIGINT, tmp_path / "log")
    assert proc.returncode == 130 and "Traceback" not in err, err
    _assert_all_gone(marker, out_dir)


def _signal_group(proc: subprocess.Popen[bytes], sig: int, log: Path) -> str:
    """Send ``sig`` to the process group of ``proc`` (a session leader), wait for it to
    end (SIGKILL after 20 s) and return its stderr."""
    os.killpg(proc.pid, sig)
    try:
        proc.wait(timeout=20)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        raise
    return log.read_text()


def _assert_all_gone(marker: str, out_dir: Path) -> None:
    """No process of the run left (within 5 s) and no temporary in ``out_dir``."""
    deadline = time.monotonic() + 5
    while _marked_pids(marker) and time.monotonic() < deadline:
        time.sleep(0.05)
    assert _marked_pids(marker) == [] and _temporaries(out_dir) == []


def test_a_closed_terminal_during_a_parallel_batch(tmp_path: Path, drive: list[Path]) -> None:
    """SIGHUP to the whole process group while the workers write: exit 129, no temporary
    and no process left, and multiprocessing's resource tracker, in the group too, survives
    (it used to die of it, be relaunched and print a KeyError traceback per semaphore).

    Not asserted: no traceback at all. In 3 of some 90 such runs by hand (the signal at
    other moments) the batch process also got a SIGTERM of unknown origin while it shut
    its pool down and printed an "Exception ignored" traceback from a weakref callback;
    the session note of 2026-12-25 has it as an open defect."""
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    marker = uuid.uuid4().hex
    args = ["process", *map(str, drive), "-o", str(out_dir), "--jobs", "2", "--format", "mcap"]
    proc = _start(args, tmp_path / "log", marker, session=True)
    deadline = time.monotonic() + 30
    while not _temporaries(out_dir):
        if proc.poll() is not None or time.monotonic() > deadline:
            os.killpg(proc.pid, signal.SIGKILL)
            pytest.fail(f"no temporary appeared in {out_dir} (exit {proc.poll()})")
        time.sleep(0.01)
    err = _signal_group(proc, signal.SIGHUP, tmp_path / "log")
    assert proc.returncode == 129 and "radarcli: interrupted (SIGHUP)" in err, err
    assert "resource_tracker" not in err and "KeyError" not in err, err
    _assert_all_gone(marker, out_dir)


@pytest.fixture
def full_disk(tmp_path: Path) -> Iterator[Path]:
    """A 1 MiB tmpfs, filled up (needs root: skipped when mounting is not allowed)."""
    folder = tmp_path / "full"
    folder.mkdir()
    try:
        r = subprocess.run(
            ["mount", "-t", "tmpfs", "-o", "size=1m", "tmpfs", str(folder)],
            capture_output=True,
            timeout=10,
        )
    except (OSError, subprocess.TimeoutExpired) as err:
        pytest.skip(f"cannot mount a small tmpfs to fill up: {err}")
    if r.returncode != 0:
        pytest.skip(f"cannot mount a small tmpfs to fill up: {r.stderr.decode().strip()}")
    try:
        with (folder / "filler").open("wb", buffering=0) as f, pytest.raises(OSError):
            for _ in range(2048):
                f.write(b"\0" * 4096)
        yield folder
    finally:
        subprocess.run(["umount", "-l", str(folder)], capture_output=True, timeout=10)


def test_full_disk_names_the_output(full_disk: Path, drive: list[Path], tmp_path: Path) -> None:
    sim = full_disk / "sim.mcap"
    code, err = _run("simulate", "highway", "-o", str(sim), "--cycles", "3")
    assert code == 1
    assert err == f"radarcli: error: {sim}: cannot write the output: No space left on device\n"

    code, err = _run("process", *map(str, drive[:2]), "-o", str(full_disk))
    assert code == 1
    for rec in drive[:2]:
        out = full_disk / (rec.stem + ".h5")
        assert f"radarcli: error: {out}: cannot write the output: No space left on device" in err

    import numpy as np

    capture = tmp_path / "capture.npy"
    np.save(capture, np.ones((2, 3, 4, 64), dtype=np.complex64))
    toml = tmp_path / "radar.toml"
    toml.write_text(
        "samples_per_chirp = 64\nchirps_per_cycle = 3\nnum_channels = 4\nsample_rate_hz = 10e6\n"
    )
    rec = full_disk / "rec.mcap"
    code, err = _run("record", str(capture), "-o", str(rec), "--config", str(toml))
    assert code == 1
    assert f"radarcli: error: {rec}: cannot write the " in err and "No space left" in err
    assert "file system error" not in err
    assert sorted(p.name for p in full_disk.iterdir()) == ["filler"]


def test_cycles_flagged_zero_filled_by_record_are_named_once_when_processed(
    make_recording, tmp_path
):
    """``record`` flags the cycles it zero-filled for lost packets (metadata
    ``zero_filled_cycles``); ``process`` says so, once, instead of passing them silently."""
    import warnings as _warnings

    from radarcli.pipeline_config import preset
    from radarcli.process import ZeroFilledCyclesWarning, process_recording

    lossy = make_recording("lossy.mcap", extra_metadata={"zero_filled_cycles": "0-1 7"})
    with pytest.warns(ZeroFilledCyclesWarning, match=r"lossy.mcap: cycles 0-1 7 were partly zero"):
        process_recording(lossy.path, tmp_path / "o.h5", preset("bf"), image=False)
    clean = make_recording("clean.mcap", extra_metadata={"zero_filled_cycles": "none"})
    with _warnings.catch_warnings():
        _warnings.simplefilter("error")
        process_recording(clean.path, tmp_path / "c.h5", preset("bf"), image=False)
