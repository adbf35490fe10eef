"""Atomic output files: write to a temporary file beside the target, rename on success."""

from __future__ import annotations

import contextlib
import errno
import os
import re
import socket
import tempfile
from collections.abc import Iterable, Iterator
from pathlib import Path

from radarcli.errors import (
    OutputError,
    OutputExistsError,
    RadarcliError,
    UsageError,
    output_error,
)

StrPath = str | os.PathLike[str]

#: errno of a link(2) the file system does not support (FAT, some network and FUSE mounts)
_NO_HARD_LINKS = {errno.EPERM, errno.ENOTSUP, errno.EOPNOTSUPP, errno.EXDEV, errno.ENOSYS}

#: errno of a write that failed for lack of room: the output's fault, whatever the call
_NO_ROOM = {errno.ENOSPC, errno.EDQUOT, errno.EFBIG}

#: a temporary output: ``.NAME.PID@HOST.RANDOM.part`` (HOST: see :func:`_host`)
_TEMPORARY = re.compile(r"\.(?P<name>.+)\.(?P<pid>[0-9]+)@(?P<host>[A-Za-z0-9-]+)\.\w+\.part")


def _host() -> str:
    """This host's name as it appears in temporary names (letters, digits, ``-``)."""
    return re.sub(r"[^A-Za-z0-9-]", "-", socket.gethostname())[:63] or "localhost"


def pid_alive(pid: int) -> bool:
    """Whether process ``pid`` exists on this host (one of another user counts)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OverflowError):
        return True
    return True


def remove_stale_temporaries(folder: StrPath) -> list[Path]:
    """Remove the temporaries in ``folder`` of writers that died (``kill -9``); return them.

    Only a name that is radarcli's exactly, written on this host by a process
    that no longer exists, is removed: a temporary of a live writer, of another
    host (a shared file system) or of another program is left alone.
    """
    host, removed = _host(), []
    try:
        names = [n for n in os.listdir(folder) if n.endswith(".part")]
    except OSError:
        return []
    for name in names:
        m = _TEMPORARY.fullmatch(name)
        if m is None or m["host"] != host or pid_alive(int(m["pid"])):
            continue
        path = Path(folder, name)
        with contextlib.suppress(FileNotFoundError, PermissionError):
            path.unlink()
            removed.append(path)
    return removed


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
    and nothing appears under ``path``; a disk-full error names ``path``. An
    existing ``path`` is left alone unless ``force``, also one that appeared
    while the temporary was written (another run): without ``force`` the
    temporary is hard-linked to ``path``, which fails if the name exists,
    instead of renamed over it. The temporary's name carries this process's id
    and host, so a later run removes it if this one is killed
    (:func:`remove_stale_temporaries`).
    """
    target = check_output(path, force=force)
    parent = target.parent if str(target.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"{target}: output directory {parent} does not exist")
    remove_stale_temporaries(parent)
    prefix = f".{target.name}.{os.getpid()}@{_host()}."
    try:
        fd, tmp_name = tempfile.mkstemp(prefix=prefix, suffix=".part", dir=parent)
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
    except BaseException as err:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        if isinstance(err, OSError) and err.errno in _NO_ROOM and err.filename in (None, tmp_name):
            raise output_error(target, err) from err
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
