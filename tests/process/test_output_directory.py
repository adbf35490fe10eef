"""``process -o DIR/``: the directory is created (last component only); --keep-tree; the summary."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from click.testing import CliRunner

from radarcli.cli import main


def _process(*args: str):
    return CliRunner().invoke(main, ["process", "--pipeline", "bf", "--no-image", *args])


def test_trailing_slash_creates_the_directory(synthetic_recording, tmp_path):
    out = tmp_path / "out"
    res = _process(str(synthetic_recording.path), "-o", f"{out}/")
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in out.iterdir()) == ["synthetic.h5"]


def test_readme_batch_example_works_as_written(make_recording, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    recs = [make_recording(f"drive_{i:02d}.mcap").path for i in range(2)]
    stdin = "".join(f"{p}\n" for p in recs)
    args = ["--from-list", "-", "-o", "out/", "--skip-existing", "--report", "out/report.jsonl"]
    res = CliRunner().invoke(
        main, ["process", "--pipeline", "bf", "--no-image", *args], input=stdin
    )
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in Path("out").iterdir()) == [
        "drive_00.h5",
        "drive_01.h5",
        "report.jsonl",
    ]
    summary = res.stderr.splitlines()[-1]
    assert summary.startswith("batch: 2 inputs: 2 ok, 0 skipped, 0 failed; 24 cycles, ")
    again = CliRunner().invoke(
        main, ["process", "--pipeline", "bf", "--no-image", *args], input=stdin
    )
    assert again.stderr.splitlines()[-1].startswith(
        "batch: 2 inputs: 0 ok, 2 skipped, 0 failed; 0 cycles, 0 targets"
    )


def test_only_the_last_component_is_created(synthetic_recording, tmp_path):
    res = _process(str(synthetic_recording.path), "-o", f"{tmp_path}/a/b/")
    assert res.exit_code == 2
    assert (
        res.stderr
        == f"radarcli: error: -o {tmp_path}/a/b: its parent folder {tmp_path}/a does not exist\n"
    )
    assert not (tmp_path / "a").exists()


def test_several_inputs_without_slash(make_recording, tmp_path):
    a, b = make_recording("one.mcap").path, make_recording("two.mcap").path
    res = _process(str(a), str(b), "-o", str(tmp_path / "out"))
    assert res.exit_code == 0, res.output
    assert sorted(p.name for p in (tmp_path / "out").iterdir()) == ["one.h5", "two.h5"]


def test_same_name_in_two_folders_needs_keep_tree(synthetic_recording, tmp_path):
    for day in ("day1", "day2/late"):
        (tmp_path / "drive" / day).mkdir(parents=True)
        shutil.copy(synthetic_recording.path, tmp_path / "drive" / day / "run.mcap")
    ins = [
        str(tmp_path / "drive" / "day1" / "run.mcap"),
        str(tmp_path / "drive/day2/late/run.mcap"),
    ]
    out = tmp_path / "out"
    res = _process(*ins, "-o", str(out))
    assert res.exit_code == 2 and "--keep-tree keeps their folders apart" in res.stderr
    assert res.stderr.count("\n") == 1 and not out.exists()
    res = _process(*ins, "-o", str(out), "--keep-tree")
    assert res.exit_code == 0, res.output
    got = sorted(str(p.relative_to(out)) for p in out.rglob("*.h5"))
    assert got == ["day1/run.h5", "day2/late/run.h5"]
    assert [p.read_bytes() for p in map(Path, ins)] == [synthetic_recording.path.read_bytes()] * 2


def test_an_empty_output_is_a_usage_error_not_the_current_folder(
    synthetic_recording, tmp_path, monkeypatch
):
    monkeypatch.chdir(tmp_path)
    res = _process(str(synthetic_recording.path), "-o", "")
    assert res.exit_code == 2
    assert (
        res.stderr
        == "radarcli: error: process: -o/--output '' is empty (an unset shell variable?)\n"
    )
    assert not list(tmp_path.glob("*.h5"))


@pytest.mark.parametrize(
    "case", ["report-is-input", "dask-garbage", "db-range", "report-cannot-open", "keep-tree"]
)
def test_usage_error_leaves_no_directory(make_recording, tmp_path, case):
    """Exit 2 before anything is written: also no new (empty) output directory."""
    rec = make_recording("drive.mcap").path
    out = tmp_path / "out"
    args = [str(rec), "-o", f"{out}/"]
    args += {
        "report-is-input": ["--report", str(rec)],
        "dask-garbage": ["--dask-scheduler", "garbage"],
        "db-range": ["--image-db-range", "5", "1"],
        "report-cannot-open": ["--report", f"{out}/no/r.jsonl"],
        "keep-tree": ["--keep-tree", "--report", f"{out}/no/r.jsonl"],
    }[case]
    if case == "keep-tree":  # two folders below -o would be created, then the report fails
        (tmp_path / "a").mkdir()
        (tmp_path / "b").mkdir()
        shutil.copy(rec, tmp_path / "a" / "x.mcap")
        shutil.copy(rec, tmp_path / "b" / "x.mcap")
        args = [str(tmp_path / "a" / "x.mcap"), str(tmp_path / "b" / "x.mcap"), *args[1:]]
    res = _process(*args)
    assert res.exit_code == 2, res.output
    lines = res.stderr.splitlines()
    assert len(lines) == 1 and lines[0].startswith("radarcli: error: "), res.stderr
    assert not out.exists()


def test_directory_that_existed_is_kept(make_recording, tmp_path):
    rec = make_recording("drive.mcap").path
    out = tmp_path / "out"
    out.mkdir()
    res = _process(str(rec), "-o", f"{out}/", "--report", str(rec))
    assert res.exit_code == 2
    assert out.is_dir()


def test_run_that_writes_nothing_leaves_no_directory(tmp_path):
    """Every input failed (exit 1): the directory this run created goes again."""
    bad = tmp_path / "bad.mcap"
    bad.write_bytes(b"not a recording")
    out = tmp_path / "out"
    res = _process(str(bad), "-o", f"{out}/")
    assert res.exit_code == 1
    assert len(res.stderr.splitlines()) == 1 and str(bad) in res.stderr
    assert not out.exists()
