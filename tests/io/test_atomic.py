"""Atomic outputs: never a partial file, never a file replaced without --force (issue 12)."""

from __future__ import annotations

import errno
import os
from pathlib import Path

import pytest

from radarcli.errors import OutputError, OutputExistsError, UsageError
from radarcli.io.atomic import atomic_path, check_not_input, file_key, first_same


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
