"""`radarcli process` against the mistakes and accidents of real use."""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main
from radarcli.sim.run import simulate_to_file
from radarcli.sim.scenario import load_scenario


def run(*args: str, stdin: str | None = None) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, list(args), input=stdin)
    return r.exit_code, r.stdout, r.stderr


def test_output_is_input_refused_even_with_force(scenes: dict[str, Path], tmp_path: Path) -> None:
    rec = tmp_path / "same.mcap"
    shutil.copy(scenes["two-sources"], rec)
    before = rec.read_bytes()
    code, _, err = run("process", str(rec), "-o", str(rec), "--force")
    assert code == 2 and "output is an input" in err
    code, _, err = run(
        "process",
        "-o",
        str(tmp_path),
        "--format",
        "mcap",
        "--force",
        "--from-list",
        "-",
        stdin=str(rec) + "\n",
    )
    assert code == 2 and "output is an input" in err
    assert rec.read_bytes() == before


def test_click_usage_errors_are_one_line() -> None:
    for args in (
        ["process", "--alpha", "abc"],
        ["simulate", "highway", "--cycles", "-5", "-o", "x.mcap"],
        ["process", "--format", "xyz"],
    ):
        code, _, err = run(*args)
        assert code == 2, err
        assert len(err.strip().splitlines()) == 1 and err.startswith("radarcli: error: ")


def test_file_system_errors_are_one_line(scenes: dict[str, Path], tmp_path: Path) -> None:
    code, _, err = run("process", str(scenes["two-sources"]), "-o", "/proc/radarcli-test.h5")
    assert code == 1
    assert err.startswith("radarcli: error: /proc/radarcli-test.h5: cannot create the output")
    assert ".part" not in err and "Traceback" not in err
    code, _, err = run("process", str(scenes["two-sources"]), "-o", str(tmp_path / "no" / "x.h5"))
    assert code == 2 and "does not exist" in err
    code, _, err = run(
        "process",
        str(scenes["two-sources"]),
        "-o",
        str(tmp_path / "x.h5"),
        "--report",
        str(tmp_path / "no" / "r.jsonl"),
    )
    assert code == 2 and "--report" in err


def test_bad_values_rejected(scenes: dict[str, Path], tmp_path: Path) -> None:
    code, _, err = run(
        "process", str(scenes["two-sources"]), "-o", str(tmp_path / "x.h5"), "--sources", "0"
    )
    assert code == 2 and "sources = 0" in err
    fine = tmp_path / "fine.toml"
    fine.write_text("azimuth_step_deg = 0.0001\n")
    code, _, err = run(
        "process", str(scenes["two-sources"]), "-o", str(tmp_path / "x.h5"), "--pipeline", str(fine)
    )
    assert code == 2 and "fine.toml" in err and "angles" in err


def test_report_appends_and_single_list_input(scenes: dict[str, Path], tmp_path: Path) -> None:
    rep = tmp_path / "r.jsonl"
    out = tmp_path / "one.h5"
    listing = str(scenes["two-sources"]) + "\n"
    code, _, err = run(
        "process",
        "--from-list",
        "-",
        "-o",
        str(out),
        "--no-image",
        "--report",
        str(rep),
        stdin=listing,
    )
    assert code == 0, err
    assert out.is_file()
    code, _, err = run(
        "process",
        "--from-list",
        "-",
        "-o",
        str(out),
        "--no-image",
        "--skip-existing",
        "--report",
        str(rep),
        stdin=listing,
    )
    assert code == 0, err
    lines = [json.loads(x) for x in rep.read_text().splitlines()]
    assert [ln["status"] for ln in lines] == ["ok", "skipped"]
    assert lines[0]["cycles"] == 60


@pytest.mark.parametrize(("sig", "code"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_cleanly(tmp_path: Path, sig: signal.Signals, code: int) -> None:
    """Ctrl-C or SIGTERM mid-run: exit 128 + signal, no output, no temporary file."""
    rec = tmp_path / "in" / "long.mcap"
    rec.parent.mkdir()
    simulate_to_file(load_scenario("side-by-side"), rec, cycles=600, seed=2)
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    env = dict(os.environ, PYTHONUNBUFFERED="1")
    proc = subprocess.Popen(
        [
            sys.executable,
            "-c",
            "from radarcli.cli import main; main()",
            "process",
            str(rec),
            "-o",
            str(out_dir / "long.h5"),
        ],
        stderr=subprocess.PIPE,
        text=True,
        env=env,
    )
    # Wait until the temporary output exists, i.e. processing has started.
    deadline = time.monotonic() + 60
    while not list(out_dir.iterdir()) and time.monotonic() < deadline and proc.poll() is None:
        time.sleep(0.05)
    time.sleep(0.3)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(out_dir.iterdir()) == []


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics")
@pytest.mark.parametrize(
    ("suffix", "limit_kib"),
    # the whole output: HDF5 1.75 MB, MCAP 299 KiB (so 290 fails in its last chunk or summary)
    [(".h5", 60), (".h5", 400), (".h5", 700), (".mcap", 60), (".mcap", 200), (".mcap", 290)],
)
def test_output_that_cannot_be_written_is_one_line_and_nothing_left(
    scenes: dict[str, Path], tmp_path: Path, suffix: str, limit_kib: int
) -> None:
    """A full disk, mid-run or at the final flush: one line naming the output, exit 1, no files.

    The file-size limit makes every write past it fail (EFBIG) like a full disk
    does (ENOSPC): in the middle of the image chunks, in the targets, in the
    metadata HDF5 writes when the file closes. (h5py used to crash with a
    segmentation fault when those last writes failed.)
    """
    import resource

    out_dir = tmp_path / "out"
    out_dir.mkdir()
    out = out_dir / f"sbs{suffix}"
    limit = limit_kib * 1024

    def small_files() -> None:  # in the child; Python ignores SIGXFSZ, so writes fail
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    proc = subprocess.run(
        [
            sys.executable,
            "-c",
            "from radarcli.cli import main; main()",
            "process",
            str(scenes["side-by-side"]),
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        preexec_fn=small_files,
        timeout=120,
    )
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 1, proc.stderr
    assert len(lines) == 1 and "Traceback" not in proc.stderr
    assert lines[0] == f"radarcli: error: {out}: cannot write the output: File too large"
    assert list(out_dir.iterdir()) == []


# --- issue 12: no input or output is ever lost --------------------------------------------


def _snapshot(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (temporaries included) and its bytes."""
    return {
        str(p.relative_to(folder)): p.read_bytes()
        for p in sorted(folder.rglob("*"))
        if p.is_file() and not p.is_symlink()
    }


def _one_error(err: str) -> str:
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("radarcli: error: "), err
    return lines[0].removeprefix("radarcli: error: ")


@pytest.mark.parametrize("link", ["hard", "symlink"])
def test_output_that_is_the_input_through_a_link_is_refused(
    scenes: dict[str, Path], tmp_path: Path, link: str
) -> None:
    rec = tmp_path / "rec.mcap"
    shutil.copy(scenes["two-sources"], rec)
    out = tmp_path / "out.mcap"
    if link == "hard":
        os.link(rec, out)
    else:
        out.symlink_to(rec.name)
    before = _snapshot(tmp_path)
    code, _, err = run("process", str(rec), "-o", str(out), "--force")
    assert code == 2
    assert (
        _one_error(err) == f"{out}: output is an input ({rec}: the same file); choose another name"
    )
    assert _snapshot(tmp_path) == before
    # a batch whose output folder holds the inputs under another name (a linked folder)
    (tmp_path / "outdir").mkdir()
    shutil.copy(scenes["two-sources"], tmp_path / "outdir" / "drive.mcap")
    (tmp_path / "indir").symlink_to("outdir")
    before = _snapshot(tmp_path)
    code, _, err = run(
        "process", str(tmp_path / "indir" / "drive.mcap"), str(rec), "-o", str(tmp_path / "outdir"),
        "--format", "mcap", "--force",
    )  # fmt: skip
    assert code == 2 and "output is an input" in _one_error(err)
    assert _snapshot(tmp_path) == before


@pytest.mark.parametrize("case", ["input", "input-symlink", "output", "output-hardlink", "list"])
def test_report_that_is_an_input_or_an_output_is_refused(
    scenes: dict[str, Path], tmp_path: Path, case: str
) -> None:
    rec = tmp_path / "rec.mcap"
    shutil.copy(scenes["two-sources"], rec)
    out = tmp_path / "out.h5"
    listing = tmp_path / "inputs.txt"
    listing.write_text(f"{rec}\n")
    report = {"input": rec, "output": out, "list": listing}.get(case, tmp_path / "r.jsonl")
    if case == "input-symlink":
        report.symlink_to(rec.name)
    if case == "output-hardlink":
        out.write_bytes(b"an earlier output")
        os.link(out, report)
    what, target = ("an output", out) if case.startswith("output") else ("an input", rec)
    if case == "list":
        target = listing
    before = _snapshot(tmp_path)
    code, stdout, err = run(
        "process", "--from-list", str(listing), "-o", str(out), "--no-image", "--force",
        "--report", str(report),
    )  # fmt: skip
    assert code == 2 and stdout == ""
    assert _one_error(err) == (
        f"--report {report}: is {what} ({target}: the same file); choose another name"
    )
    assert _snapshot(tmp_path) == before  # no line appended, no 221-byte output, no temporary
    assert out.exists() == (case == "output-hardlink")


def test_output_appearing_during_the_run_is_not_replaced(
    scenes: dict[str, Path], tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Two runs to one output without --force: the one finishing second says so (exit 1)."""
    import radarcli.process

    out = tmp_path / "out.h5"
    real_run = radarcli.process.run_pipeline

    def other_run_finishes_first(*args: object, **kwargs: object) -> object:
        for i, item in enumerate(real_run(*args, **kwargs)):  # type: ignore[arg-type]
            if i == 3:
                out.write_bytes(b"the other run's output")
            yield item

    monkeypatch.setattr(radarcli.process, "run_pipeline", other_run_finishes_first)
    code, stdout, err = run("process", str(scenes["two-sources"]), "-o", str(out), "--no-image")
    assert code == 1 and stdout == ""
    assert _one_error(err) == (
        f"{out} appeared while this run was writing it; not replaced (use --force)"
    )
    assert out.read_bytes() == b"the other run's output"
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]  # no temporary left
    code, _, err = run(
        "process", str(scenes["two-sources"]), "-o", str(out), "--no-image", "--force"
    )
    assert code == 0, err
    assert out.read_bytes()[:8] == b"\x89HDF\r\n\x1a\n"  # --force replaces what appeared
    assert [p.name for p in tmp_path.iterdir()] == ["out.h5"]


def _empty_recording(path: Path) -> Path:
    """A recording with its configuration and no cycle (as another tool might write)."""
    from radarcli.io.recording import RecordingWriter
    from radarcli.radar import RadarConfig

    with RecordingWriter(path, RadarConfig()):
        pass
    return path


@pytest.mark.parametrize("suffix", [".mcap", ".h5"])
def test_recording_with_no_cycles_is_refused(tmp_path: Path, suffix: str) -> None:
    """0 cycles used to give exit 0 and an output that ``info`` (MCAP) or ``plot`` refuse:
    one line naming the input, exit 1 (a data error, as other unusable recordings), nothing
    written."""
    rec = _empty_recording(tmp_path / "empty.mcap")
    out = tmp_path / f"out{suffix}"
    code, stdout, err = run("process", str(rec), "-o", str(out))
    assert code == 1, err
    assert err.strip().splitlines() == [
        f"radarcli: error: {rec}: holds no radar cycles (/radar/adc has no readable message)"
    ]
    assert stdout == ""
    assert sorted(p.name for p in tmp_path.iterdir()) == ["empty.mcap"]


def test_recording_whose_cycles_all_prove_unreadable_leaves_no_output(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """Cycles counted at open but none yielded (every chunk skipped as damaged): the same
    error, raised inside the writer, so the partial output is discarded."""
    from radarcli.errors import RecordingError
    from radarcli.io.recording import Recording
    from radarcli.pipeline_config import PipelineConfig
    from radarcli.process import process_recording

    rec = tmp_path / "rec.mcap"
    simulate_to_file(load_scenario("two-sources"), rec, cycles=2, seed=1)
    monkeypatch.setattr(Recording, "cycles", lambda self, **kw: iter(()))
    for suffix in (".mcap", ".h5"):
        with pytest.raises(RecordingError, match="holds no radar cycles"):
            process_recording(rec, tmp_path / f"out{suffix}", PipelineConfig())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rec.mcap"]


# --- a --report file or stdout that cannot be written ---------------------------------------

needs_dev_full = pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")


def _radarcli(*args: str, stdout: object = None, preexec_fn: object = None) -> tuple[int, str]:
    """``radarcli ARGS`` in a child process (its real stdout, file-size limit): code, stderr."""
    proc = subprocess.run(
        [sys.executable, "-c", "from radarcli.cli import main; main()", *args],
        stdout=stdout,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=preexec_fn,  # type: ignore[arg-type]
        timeout=120,
    )
    assert "Traceback" not in proc.stderr, proc.stderr
    return proc.returncode, proc.stderr


@needs_dev_full
def test_report_that_cannot_be_written_is_named_after_the_output_line(
    scenes: dict[str, Path], tmp_path: Path
) -> None:
    """The output is written and said so; then one error line naming the report, exit 1."""
    rec, out = scenes["two-sources"], tmp_path / "o.h5"
    code, err = _radarcli(
        "process", str(rec), "-o", str(out), "--no-image", "--report", "/dev/full"
    )
    assert code == 1
    done, error = err.splitlines()
    assert done.startswith(f"{rec} -> {out}: 60 cycles, ")
    assert error == "radarcli: error: --report /dev/full: cannot write: No space left on device"
    assert out.is_file()


@needs_dev_full
@pytest.mark.parametrize("command", ["info", "process"])
def test_stdout_that_cannot_be_written_is_named(
    scenes: dict[str, Path], tmp_path: Path, command: str
) -> None:
    rec, out = scenes["two-sources"], tmp_path / "o.h5"
    args = ["info", str(rec)]
    if command == "process":  # the report on stdout
        args = ["process", str(rec), "-o", str(out), "--no-image", "--report", "-"]
    with open("/dev/full", "w") as full:
        code, err = _radarcli(*args, stdout=full)
    assert code == 1
    assert err.splitlines()[-1] == (
        "radarcli: error: cannot write to standard output: No space left on device"
    )
    assert len(err.splitlines()) == (2 if command == "process" else 1)
    assert out.is_file() == (command == "process")


def _with_stdout_closed(*args: str) -> tuple[int, str]:
    """``radarcli ARGS`` in a child whose stdout pipe is closed before its first line (every
    write meets a closed pipe, as under ``| head -0``): exit code, stderr."""
    with subprocess.Popen(
        [sys.executable, "-c", "from radarcli.cli import main; main()", *args],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
    ) as proc:
        assert proc.stdout is not None and proc.stderr is not None
        proc.stdout.close()
        err = proc.stderr.read().decode()
        return proc.wait(timeout=300), err


@pytest.mark.parametrize("command", ["info", "targets"])
def test_reader_that_closes_the_pipe_stops_it_quietly(
    scenes: dict[str, Path], tmp_path: Path, command: str
) -> None:
    """`radarcli ... | head -1`: exit 0, nothing on stderr (not "Broken pipe", exit 1)."""
    rec, out = scenes["two-sources"], tmp_path / "o.h5"
    args = ["info", "--verify", str(rec)]
    if command == "targets":
        assert _radarcli("process", str(rec), "-o", str(out), "--no-image")[0] == 0
        args = ["targets", str(out), "--format", "json"]
    code, err = _with_stdout_closed(*args)
    assert code == 0 and err == "", err


def test_closed_pipe_under_a_batch_report_is_an_error(
    scenes: dict[str, Path], tmp_path: Path
) -> None:
    """`process A B -o d/ --report - | true`: inputs left unprocessed must not exit 0."""
    recs = [str(scenes["two-sources"]), str(scenes["side-by-side"])]
    args = ["process", *recs, "-o", f"{tmp_path}/d/", "--no-image", "--report", "-"]
    code, err = _with_stdout_closed(*args)
    assert code == 1, err
    assert err.splitlines()[-1] == "radarcli: error: cannot write to standard output: Broken pipe"


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="RLIMIT_FSIZE semantics")
@pytest.mark.parametrize("earlier", [0, 1000])
def test_report_line_that_does_not_fit_is_taken_back(
    scenes: dict[str, Path], tmp_path: Path, earlier: int
) -> None:
    """A full disk part-way through a report line: no partial line, no new empty file.

    The file-size limit stops the line 40 bytes in (EFBIG, like ENOSPC on a full disk).
    ``earlier``: bytes of an earlier run's lines, which stay.
    """
    import resource

    rec, out = scenes["two-sources"], tmp_path / "o.h5"
    out.write_bytes(b"an earlier output")  # skipped: the run writes only the report line
    report = tmp_path / "r.jsonl"
    if earlier:
        report.write_text("x" * (earlier - 1) + "\n")
    limit = earlier + 40

    def small_files() -> None:
        resource.setrlimit(resource.RLIMIT_FSIZE, (limit, limit))

    code, err = _radarcli(
        "process", str(rec), "-o", str(out), "--skip-existing", "--report", str(report),
        preexec_fn=small_files,
    )  # fmt: skip
    assert code == 1
    assert (
        err.splitlines()[-1] == f"radarcli: error: --report {report}: cannot write: File too large"
    )
    if earlier:
        assert report.read_text() == "x" * (earlier - 1) + "\n"
    else:
        assert not report.exists()
