"""`radarcli process` through click: outputs, exit codes and one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main


def run(*args: str) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, list(args))
    return r.exit_code, r.stdout, r.stderr


def test_help_lists_options_and_exit_codes() -> None:
    code, out, _ = run("process", "--help")
    assert code == 0
    for word in (
        "--pipeline",
        "--alpha",
        "--sources",
        "--no-image",
        "--image-db-range",
        "--jobs",
        "--report",
        "--skip-existing",
        "--from-list",
        "--dask-scheduler",
        "Exit codes",
    ):
        assert word in out


def test_process_to_h5_and_mcap(scenes: dict[str, Path], tmp_path: Path) -> None:
    for ext in ("h5", "mcap"):
        out = tmp_path / f"o.{ext}"
        code, _, err = run("process", str(scenes["two-sources"]), "-o", str(out))
        assert code == 0, err
        assert out.is_file()
        assert "60 cycles" in err and "cycles/s" in err
    # Refuses to overwrite without --force (usage error, exit 2), and leaves the file.
    before = (tmp_path / "o.h5").stat().st_mtime_ns
    code, _, err = run("process", str(scenes["two-sources"]), "-o", str(tmp_path / "o.h5"))
    assert code == 2 and "exists" in err and "--force" in err
    assert (tmp_path / "o.h5").stat().st_mtime_ns == before
    code, _, err = run(
        "process", str(scenes["two-sources"]), "-o", str(tmp_path / "o.h5"), "--force"
    )
    assert code == 0, err


def test_show_config(tmp_path: Path) -> None:
    code, out, _ = run("process", "--pipeline", "conventional", "--alpha", "0.5", "--show-config")
    assert code == 0
    cfg = json.loads(out)
    assert cfg["name"] == "conventional" and cfg["alpha"] == 0.5 and cfg["unitary"] is False


@pytest.mark.parametrize(
    ("args", "code", "needle"),
    [
        (["--pipeline", "fancy"], 2, "unknown pipeline 'fancy'"),
        (["--alpha", "1.5"], 2, "alpha = 1.5"),
        (["--sources", "8"], 2, "sources = 8"),
        (["--sources", "lots"], 2, "sources = 'lots'"),
        (["--image-db-range", "50", "10"], 2, "--image-db-range = 50 10 is invalid"),
        (["--image-db-range", "0", "inf"], 2, "--image-db-range = 0 inf is invalid"),
        (["--image-db-range", "0"], 2, "requires 2 arguments"),
    ],
)
def test_bad_pipeline_options(
    scenes: dict[str, Path], tmp_path: Path, args: list[str], code: int, needle: str
) -> None:
    out = tmp_path / "o.h5"
    c, _, err = run("process", str(scenes["two-sources"]), "-o", str(out), *args)
    assert c == code, err
    assert needle in err
    assert len(err.strip().splitlines()) == 1
    assert "Traceback" not in err
    assert not out.exists()


@pytest.mark.parametrize(
    ("name", "extra", "needle"),
    [
        ("o.h5", [], "o.h5 is HDF5, whose image is stored in dB without a colour scale"),
        ("o.mcap", ["--no-image"], "--image-db-range with --no-image: the output has no image"),
    ],
)
def test_image_db_range_that_would_be_ignored(
    scenes: dict[str, Path], tmp_path: Path, name: str, extra: list[str], needle: str
) -> None:
    out = tmp_path / name
    args = ("process", str(scenes["two-sources"]), "-o", str(out), "--image-db-range", "0", "40")
    c, _, err = run(*args, *extra)
    assert c == 2 and needle in err and len(err.strip().splitlines()) == 1
    assert not out.exists()


def test_bad_inputs(tmp_path: Path) -> None:
    notmcap = tmp_path / "notes.mcap"
    notmcap.write_text("hello, this is not a recording\n")
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    for bad in (notmcap, empty, tmp_path / "missing.mcap"):
        out = tmp_path / "o.h5"
        c, _, err = run("process", str(bad), "-o", str(out))
        assert c != 0
        assert str(bad.name) in err
        assert "Traceback" not in err
        assert len(err.strip().splitlines()) == 1
        assert not out.exists()
        assert not list(tmp_path.glob(".o.h5*"))  # no temporary left behind


def test_bad_output_extension(scenes: dict[str, Path], tmp_path: Path) -> None:
    c, _, err = run("process", str(scenes["two-sources"]), "-o", str(tmp_path / "o.csv"))
    assert c == 2 and ".csv" in err


def test_truncated_recording(scenes: dict[str, Path], tmp_path: Path) -> None:
    data = scenes["two-sources"].read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    out = tmp_path / "cut.h5"
    c, _, err = run("process", str(cut), "-o", str(out))
    assert c == 0, err
    assert "recovered" in err and "truncated input" in err
    assert out.is_file()
    c, _, err = run("process", str(cut), "-o", str(tmp_path / "strict.h5"), "--strict")
    assert c == 1 and "Traceback" not in err
    assert not (tmp_path / "strict.h5").exists()


def test_debug_shows_traceback(tmp_path: Path) -> None:
    bad = tmp_path / "bad.mcap"
    bad.write_text("nope")
    r = CliRunner().invoke(main, ["--debug", "process", str(bad), "-o", str(tmp_path / "o.h5")])
    assert r.exit_code != 0
    assert r.exception is not None and not isinstance(r.exception, SystemExit)
