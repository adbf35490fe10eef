"""Atomic output files: write to a temporary file beside the target, rename on success."""

from __future__ import annotations

import contextlib
import errno
import os
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from radarcli.errors import OutputError, OutputExistsError, RadarcliError, UsageError

StrPath = str | os.PathLike[str]

#: errno of a link(2) the file system does not support (FAT, some network and FUSE mounts)
_NO_HARD_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.ENOSYS}


def check_output(path: str | os.PathLike[str], *, force: bool) -> Path:
    """Refuse an existing output unless ``force``; return the path."""
    p = Path(path)
    if p.exists() and not force:
        raise OutputExistsError(f"{p}: output exists (use --force to overwrite)")
    if p.exists() and p.is_dir():
        raise OutputExistsError(f"{p}: output is a directory")
    return p


def file_key(path: StrPath) -> tuple[object, ...]:
    """What identifies the file ``path`` names: device and inode when it exists (hard links
    and symbolic links to one file give the same key), else its resolved path."""
    try:
        st = os.stat(path)
    except OSError:
        return ("path", os.path.realpath(path))
    return ("inode", st.st_dev, st.st_ino)


def first_same(
    paths: Iterable[StrPath], others: Iterable[StrPath]
) -> tuple[StrPath, StrPath] | None:
    """The first ``(path, other)`` naming the same file (see :func:`file_key`), or None."""
    keys = {file_key(o): o for o in others}
    for p in paths:
        other = keys.get(file_key(p))
        if other is not None:
            return p, other
    return None


def check_not_input(output: StrPath, inputs: Iterable[StrPath]) -> None:
    """Refuse an output that is one of ``inputs`` (also through links), even with --force."""
    same = first_same([output], inputs)
    if same is not None:
        raise UsageError(
            f"{output}: output is an input ({same[1]}: the same file); choose another name"
        )


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str], *, force: bool = False) -> Iterator[Path]:
    """Yield a temporary path in the target's directory; rename it to ``path`` on success.

    On any exception (including KeyboardInterrupt) the temporary file is removed
    and nothing appears under ``path``. An existing ``path`` is left alone unless
    ``force``, also one that appeared while the temporary was written (another
    run): without ``force`` the temporary is hard-linked to ``path``, which fails
    if the name exists, instead of renamed over it.
    """
    target = check_output(path, force=force)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{target}: output directory {parent} does not exist")
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".part", dir=parent)
    except OSError as err:
        raise RadarcliError(
            f"{target}: cannot create the output in {parent}: {err.strerror}"
        ) from None
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        os.chmod(tmp, 0o644)
        if force:
            os.replace(tmp, target)
        else:
            _link_new(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise


def _link_new(tmp: Path, target: Path) -> None:
    """Give ``tmp`` the new name ``target`` (then drop ``tmp``); never replace a file there."""
    try:
        os.link(tmp, target)
    except FileExistsError:
        raise OutputError(
            f"{target} appeared while this run was writing it; not replaced (use --force)"
        ) from None
    except OSError as err:
        if err.errno not in _NO_HARD_LINKS:
            raise
        raise OutputError(
            f"{target}: the file system cannot hard-link ({os.strerror(err.errno)}), which "
            "writing a new output without replacing one needs; use --force"
        ) from None
    tmp.unlink()
