"""Batch processing: workers, skip-existing, report lines, list input, Dask."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import jsonschema
import pytest
from click.testing import CliRunner

from radarcli.batch import BatchItem, BatchOptions, read_list, run_batch
from radarcli.cli import main
from radarcli.pipeline_config import preset

REPORT_SCHEMA = json.loads(
    (Path(__file__).resolve().parents[2] / "schemas" / "radarcli.BatchReport.json").read_text()
)


@pytest.fixture(scope="module")
def drive(scenes: dict[str, Path], tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    """A small 'test drive': four recordings, one of them not a recording at all."""
    d = tmp_path_factory.mktemp("drive")
    files = []
    for i, name in enumerate(["two-sources", "side-by-side", "two-sources"]):
        p = d / f"drive_{i:02d}.mcap"
        shutil.copy(scenes[name], p)
        files.append(p)
    bad = d / "drive_03.mcap"
    bad.write_bytes(b"\x89MCAP0\r\n but then garbage")
    files.append(bad)
    return files


def _run(*args: str, stdin: str | None = None) -> tuple[int, str, str]:
    r = CliRunner().invoke(main, list(args), input=stdin)
    return r.exit_code, r.stdout, r.stderr


def _bytes(d: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted(d.glob("*.h5"))}


def test_jobs_give_identical_outputs_and_report(drive: list[Path], tmp_path: Path) -> None:
    outs = {}
    for jobs in ("1", "2"):
        out = tmp_path / f"j{jobs}"
        out.mkdir()
        report = out / "report.jsonl"
        code, _, err = _run(
            "process",
            *map(str, drive),
            "-o",
            str(out),
            "--jobs",
            jobs,
            "--no-image",
            "--report",
            str(report),
        )
        assert code == 1, err  # one input failed, the others succeeded
        assert "drive_03.mcap" in err and "1 of 4 inputs failed" in err
        lines = [json.loads(ln) for ln in report.read_text().splitlines()]
        assert len(lines) == 4
        for ln in lines:
            jsonschema.validate(ln, REPORT_SCHEMA)
        status = {Path(ln["input"]).name: ln["status"] for ln in lines}
        assert status == {
            "drive_00.mcap": "ok",
            "drive_01.mcap": "ok",
            "drive_02.mcap": "ok",
            "drive_03.mcap": "failed",
        }
        failed = next(ln for ln in lines if ln["status"] == "failed")
        assert "drive_03.mcap" in failed["error"]
        assert all(ln["cycles"] == 60 for ln in lines if ln["status"] == "ok")
        outs[jobs] = _bytes(out)
        assert sorted(outs[jobs]) == ["drive_00.h5", "drive_01.h5", "drive_02.h5"]
    assert outs["1"] == outs["2"]  # byte for byte, whatever the number of workers


def test_skip_existing_and_from_list(drive: list[Path], tmp_path: Path) -> None:
    good = drive[:3]
    listing = "\n".join(map(str, good)) + "\n"
    code, _, err = _run(
        "process", "--from-list", "-", "-o", str(tmp_path), "--no-image", stdin=listing
    )
    assert code == 0, err
    first = _bytes(tmp_path)
    (tmp_path / "drive_01.h5").unlink()
    code, out, err = _run(
        "process",
        "--from-list",
        "-",
        "-o",
        str(tmp_path),
        "--no-image",
        "--skip-existing",
        "--report",
        "-",
        stdin=listing,
    )
    assert code == 0, err
    lines = [json.loads(ln) for ln in out.splitlines()]
    status = {Path(ln["input"]).name: ln["status"] for ln in lines}
    assert status == {"drive_00.mcap": "skipped", "drive_01.mcap": "ok", "drive_02.mcap": "skipped"}
    assert _bytes(tmp_path) == first


def test_list_file_and_usage_errors(drive: list[Path], tmp_path: Path) -> None:
    lst = tmp_path / "inputs.txt"
    lst.write_text("# a test drive\n\n" + str(drive[0]) + "\n")
    assert read_list(str(lst)) == [str(drive[0])]
    code, _, err = _run("process", "--from-list", str(tmp_path / "nope.txt"), "-o", str(tmp_path))
    assert code == 2 and "nope.txt" in err
    code, _, err = _run("process", str(drive[0]), str(drive[1]), "-o", str(tmp_path / "x.h5"))
    assert code == 2 and "directory" in err
    code, _, err = _run(
        "process", str(drive[1]), "-o", str(tmp_path), "--jobs", "-1", "--from-list", str(lst)
    )
    assert code == 2 and "--jobs" in err


def test_dask_local_cluster_identical(drive: list[Path], tmp_path: Path) -> None:
    pytest.importorskip("distributed")
    items_local = [BatchItem(str(p), str(tmp_path / "a" / (p.stem + ".h5"))) for p in drive[:2]]
    items_dask = [BatchItem(str(p), str(tmp_path / "b" / (p.stem + ".h5"))) for p in drive[:2]]
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    opts = BatchOptions(config=preset("proposed"), image=False)
    ra = run_batch(items_local, opts, jobs=1)
    rb = run_batch(items_dask, opts, jobs=2, dask_scheduler="local")
    assert [r.status for r in ra] == [r.status for r in rb] == ["ok", "ok"]
    if _bytes(tmp_path / "a") != _bytes(tmp_path / "b"):
        import h5py
        import numpy as np

        diffs = []
        for name in ("drive_00.h5", "drive_01.h5"):
            with h5py.File(tmp_path / "a" / name) as fa, h5py.File(tmp_path / "b" / name) as fb:

                def walk(g, fa=fa, fb=fb, name=name):
                    for k in g:
                        o = g[k]
                        if isinstance(o, h5py.Dataset):
                            x, y = o[()], fb[o.name][()]
                            if x.shape != y.shape or not np.array_equal(x, y):
                                diffs.append((name, o.name, x[:6], y[:6]))
                        else:
                            walk(o)

                walk(fa)
                for k in fa.attrs:
                    if str(fa.attrs[k]) != str(fb.attrs[k]):
                        diffs.append((name, "attr", k, fa.attrs[k], fb.attrs[k]))
        raise AssertionError(diffs)


def test_bad_dask_address(drive: list[Path], tmp_path: Path) -> None:
    code, _, err = _run(
        "process", str(drive[0]), "-o", str(tmp_path / "o.h5"), "--dask-scheduler", "localhost:1"
    )
    assert code == 2 and "tcp://HOST:PORT" in err


def test_skip_existing_removes_dead_writers_temporaries(drive: list[Path], tmp_path: Path) -> None:
    """A batch killed with kill -9 leaves a temporary: never an output, gone on the next run."""
    import subprocess
    import sys

    from radarcli.io.atomic import _host

    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(timeout=10)
    stale = tmp_path / f".drive_00.h5.{child.pid}@{_host()}.k2j4_x9q.part"
    stale.write_bytes(b"half an output")
    done = tmp_path / "drive_01.h5"
    done.write_bytes(b"an output")
    items = [BatchItem(str(p), str(tmp_path / (p.stem + ".h5"))) for p in drive[1:2]]
    results = run_batch(items, BatchOptions(config=preset("proposed")), skip_existing=True)
    assert [r.status for r in results] == ["skipped"]  # no output written, still swept
    assert not stale.exists() and done.read_bytes() == b"an output"


def test_a_killed_worker_fails_its_inputs_in_one_line(tmp_path: Path) -> None:
    from concurrent.futures import Future
    from concurrent.futures.process import BrokenProcessPool

    from radarcli.batch import BatchResult, _pool_result

    fut: Future[BatchResult] = Future()
    fut.set_exception(BrokenProcessPool("A child process terminated abruptly"))
    res = _pool_result(fut, BatchItem("in.mcap", "out.h5"))
    assert (res.status, res.exit_code) == ("failed", 1)
    assert res.error == "in.mcap: not processed: a worker process ended unexpectedly (killed?)"


_MAPPED = """
import ctypes, sys
import numpy as np
libc = ctypes.CDLL("libc.so.6")
if not hasattr(libc, "mallinfo2"):
    print("skip"); sys.exit()
class Info(ctypes.Structure):
    _fields_ = [(n, ctypes.c_size_t) for n in (
        "arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks", "fsmblks", "uordblks",
        "fordblks", "keepcost")]
libc.mallinfo2.restype = Info
if sys.argv[1] == "tuned":
    from radarcli.batch import tune_malloc
    tune_malloc()
before = libc.mallinfo2().hblkhd  # bytes in blocks glibc mapped for themselves
a = np.ones(1 << 19)  # 4 MiB, as a block's covariances or beam maps
print(libc.mallinfo2().hblkhd - before)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_tune_malloc_keeps_arrays_on_the_heap() -> None:
    """With Dask's ``MALLOC_TRIM_THRESHOLD_=65536`` glibc maps every array of 128 KiB or
    more by itself (and unmaps it when freed: page faults at every reuse); after
    :func:`tune_malloc` a 4 MiB array comes from the heap, whose memory is reused."""
    env = {**os.environ, "MALLOC_TRIM_THRESHOLD_": "65536"}

    def mapped(mode: str) -> str:
        run = subprocess.run(
            [sys.executable, "-c", _MAPPED, mode], env=env, capture_output=True, text=True
        )
        assert run.returncode == 0, run.stderr
        return run.stdout.strip()

    plain, tuned = mapped("plain"), mapped("tuned")
    if plain == "skip":
        pytest.skip("glibc without mallinfo2")
    assert int(plain) >= 4 << 20  # the array is a block of its own
    assert int(tuned) == 0
