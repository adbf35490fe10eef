"""Atomic outputs: never a partial file, never a file replaced without --force (issue 12)."""

from __future__ import annotations

import errno
import os
import subprocess
import sys
from collections.abc import Iterator
from pathlib import Path

import pytest

from radarcli.errors import OutputError, OutputExistsError, UsageError
from radarcli.io.atomic import (
    _host,
    atomic_path,
    check_not_input,
    file_key,
    first_same,
    remove_stale_temporaries,
)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.endswith(".part"))


def test_success_renames_and_leaves_no_temporary(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    with atomic_path(out) as tmp:
        assert tmp.parent == tmp_path and tmp.name.startswith(".out.h5.")
        tmp.write_bytes(b"complete")
        assert not out.exists()
    assert out.read_bytes() == b"complete"
    assert out.stat().st_mode & 0o777 == 0o644
    assert _leftovers(tmp_path) == []


def test_exception_removes_the_temporary_and_writes_nothing(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    with pytest.raises(KeyboardInterrupt), atomic_path(out) as tmp:
        tmp.write_bytes(b"half")
        raise KeyboardInterrupt
    assert not out.exists() and _leftovers(tmp_path) == []


def test_existing_output_refused_before_the_body_runs(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    out.write_bytes(b"first")
    with pytest.raises(OutputExistsError, match="output exists"), atomic_path(out):
        raise AssertionError("body must not run")
    assert out.read_bytes() == b"first" and _leftovers(tmp_path) == []


def test_output_that_appears_meanwhile_is_not_replaced(tmp_path: Path) -> None:
    """The check-then-rename race: another run creates the output while this one writes."""
    out = tmp_path / "out.h5"
    with pytest.raises(OutputError) as info, atomic_path(out) as tmp:
        tmp.write_bytes(b"second run")
        out.write_bytes(b"first run")  # the other run finishes first
    assert (
        str(info.value)
        == f"{out} appeared while this run was writing it; not replaced (use --force)"
    )
    assert out.read_bytes() == b"first run"
    assert _leftovers(tmp_path) == []


def test_with_force_the_output_is_replaced_also_when_it_appears_meanwhile(tmp_path: Path) -> None:
    out = tmp_path / "out.h5"
    with atomic_path(out, force=True) as tmp:
        tmp.write_bytes(b"second run")
        out.write_bytes(b"first run")
    assert out.read_bytes() == b"second run" and _leftovers(tmp_path) == []


@pytest.mark.parametrize("code", [errno.EPERM, errno.EOPNOTSUPP, errno.EXDEV])
def test_file_system_without_hard_links_is_an_error_not_a_replace(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, code: int
) -> None:
    def no_link(src: object, dst: object) -> None:
        raise OSError(code, os.strerror(code), src, None, dst)

    monkeypatch.setattr(os, "link", no_link)
    out = tmp_path / "out.h5"
    with pytest.raises(OutputError) as info, atomic_path(out) as tmp:
        tmp.write_bytes(b"data")
    msg = str(info.value)
    assert msg.startswith(f"{out}: the file system cannot hard-link") and "use --force" in msg
    assert "\n" not in msg and not out.exists() and _leftovers(tmp_path) == []
    with atomic_path(out, force=True) as tmp:  # --force renames, no link needed
        tmp.write_bytes(b"data")
    assert out.read_bytes() == b"data"


def test_same_file_through_hard_and_symbolic_links(tmp_path: Path) -> None:
    rec = tmp_path / "rec.mcap"
    rec.write_bytes(b"recording")
    hard, sym, other = tmp_path / "hard.mcap", tmp_path / "sym.mcap", tmp_path / "other.mcap"
    os.link(rec, hard)
    sym.symlink_to(rec.name)
    other.write_bytes(b"recording")  # equal bytes, another file
    assert file_key(hard) == file_key(rec) == file_key(sym) != file_key(other)
    assert first_same([other, sym], [rec]) == (sym, rec)
    assert first_same([other], [rec]) is None
    new = tmp_path / "sub" / ".." / "new.mcap"  # not yet existing: the resolved path
    assert first_same([new], [tmp_path / "new.mcap"]) == (new, tmp_path / "new.mcap")
    with pytest.raises(UsageError) as info:
        check_not_input(hard, [other, rec])
    assert str(info.value) == (
        f"{hard}: output is an input ({rec}: the same file); choose another name"
    )


@pytest.fixture
def live_pid() -> Iterator[int]:
    """The pid of a sleeping child process (a writer that is still running)."""
    child = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        yield child.pid
    finally:
        child.kill()
        child.wait(timeout=10)


def dead_pid() -> int:
    """The pid of a child process that has exited (a writer killed with kill -9)."""
    child = subprocess.Popen([sys.executable, "-c", "pass"])
    child.wait(timeout=10)
    return child.pid


def test_temporary_names_this_process_and_host(tmp_path: Path) -> None:
    with atomic_path(tmp_path / "out.h5") as tmp:
        assert tmp.name.startswith(f".out.h5.{os.getpid()}@{_host()}.")
        assert tmp.name.endswith(".part")


def test_stale_temporaries_of_dead_writers_are_removed_by_the_next_run(
    tmp_path: Path, live_pid: int
) -> None:
    """kill -9 leaves a temporary: only radarcli's, of a dead process on this host, goes."""
    dead, host = dead_pid(), _host()
    stale = [f".a.h5.{dead}@{host}.k2j4_x9q.part", f".b.mcap.x.{dead}@{host}.abcdefgh.part"]
    kept = [
        f".a.h5.{live_pid}@{host}.abcdefgh.part",  # a live writer
        f".a.h5.{os.getpid()}@{host}.abcdefgh.part",  # this process
        f".a.h5.{dead}@{host}x.abcdefgh.part",  # another host (shared file system)
        f".a.h5.{dead}@other-host.abcdefgh.part",
        ".a.h5.k2j4_x9q.part",  # no pid: cannot be proven dead
        f"a.h5.{dead}@{host}.abcdefgh.part",  # not a hidden temporary
        f".a.h5.{dead}@{host}.abcdefgh.part.bak",
        f".a.h5.{dead}@{host}.abc.def.part",
    ]
    for name in stale + kept:
        (tmp_path / name).write_bytes(b"half")
    with atomic_path(tmp_path / "new.h5") as tmp:
        tmp.write_bytes(b"complete")
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([*kept, "new.h5"])
    assert remove_stale_temporaries(tmp_path) == []
    assert remove_stale_temporaries(tmp_path / "missing") == []


def test_disk_full_names_the_output(tmp_path: Path) -> None:
    """ENOSPC from a write or close has no file name: the error names the output."""
    out = tmp_path / "out.h5"
    with pytest.raises(OutputError) as info, atomic_path(out) as tmp:
        tmp.write_bytes(b"half")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    assert str(info.value) == f"{out}: cannot write the output: No space left on device"
    assert not out.exists() and _leftovers(tmp_path) == []
    with pytest.raises(OSError) as other, atomic_path(out):  # a read error is left as it is
        raise OSError(errno.EIO, "Input/output error", "input.mcap")
    assert not isinstance(other.value, OutputError)
