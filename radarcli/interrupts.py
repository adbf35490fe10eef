"""Ctrl-C, SIGTERM and SIGHUP: stop cleanly, between cycles.

The CLI installs :func:`install`: SIGINT, SIGTERM (``timeout``, Slurm) and
SIGHUP (a closed terminal) raise :class:`Interrupted`, a ``KeyboardInterrupt``,
so every atomic writer removes its temporary file. Inside
:func:`deferred` (the per-cycle loops) a signal only sets a flag that
:func:`check` turns into the exception at the next cycle boundary: raised at an
arbitrary point, the exception can land inside a library callback (h5py's
weakref clean-up), where Python prints "Exception ignored" and carries on.
"""

from __future__ import annotations

import contextlib
import signal
import threading
from collections.abc import Iterator
from types import FrameType

_pending: list[int] = []
_depth = 0
_shield = 0


class Interrupted(KeyboardInterrupt):
    """A signal asked radarcli to stop; ``signum`` is the signal number."""

    def __init__(self, signum: int) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = signum

    @property
    def exit_code(self) -> int:
        return 128 + self.signum


def _handler(signum: int, frame: FrameType | None) -> None:
    if _shield > 0:
        if not _pending:
            _pending.append(signum)
        return
    if _depth > 0 and not _pending:
        _pending.append(signum)
        return
    raise Interrupted(signum)


def install() -> None:
    """Route SIGINT, SIGTERM and SIGHUP to :class:`Interrupted` (main thread only)."""
    if threading.current_thread() is not threading.main_thread():
        return
    for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
        signal.signal(sig, _handler)


@contextlib.contextmanager
def deferred() -> Iterator[None]:
    """Within the block, a first signal waits for :func:`check`; a second one acts at once."""
    global _depth
    _depth += 1
    try:
        yield
    finally:
        _depth -= 1
    check()


@contextlib.contextmanager
def shielded() -> Iterator[None]:
    """Within the block no signal interrupts: each is only noted for :func:`take_pending`
    (a live recording stops on the first and must still finish its file when a second one
    comes while it does). Signals not taken by the end of the block are dropped."""
    global _shield
    _shield += 1
    try:
        yield
    finally:
        _shield -= 1
        if not _shield:
            _pending.clear()


def take_pending() -> int | None:
    """The signal that arrived since the last check, consumed (None if none): for a loop
    that stops cleanly on a signal (a live recording keeps what it received)."""
    return _pending.pop() if _pending else None


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived since the last check."""
    if _pending:
        raise Interrupted(_pending.pop())


def start_resource_tracker() -> None:
    """Start multiprocessing's resource tracker now, with SIGHUP blocked in it (POSIX).

    The tracker is a child process that frees the shared memory and semaphores of
    processes that die; it ignores SIGINT and SIGTERM but not SIGHUP, which a closed
    terminal sends to the whole process group. Killed by it, it was relaunched
    without what had been registered, and every release then printed a KeyError
    traceback (``record --live``: one per shared-memory block and semaphore). A
    blocked signal stays blocked across fork and exec, so the tracker never gets it;
    this process blocks it only while the tracker starts, and gets it afterwards (not
    lost). A no-op when the tracker runs already, off the main thread, and where there
    is no SIGHUP. Call it before the first shared memory, semaphore or ``spawn`` process.
    """
    if not hasattr(signal, "SIGHUP") or threading.current_thread() is not threading.main_thread():
        return
    from multiprocessing import resource_tracker

    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGHUP})
    try:
        resource_tracker.ensure_running()
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def leave_to_main_process() -> None:
    """In a helper process (receiver, emulated board): ignore Ctrl-C (SIGINT) and a closed
    terminal (SIGHUP). Both reach the whole process group; the main process stops on them
    and then stops its helpers."""
    for name in ("SIGINT", "SIGHUP"):
        if hasattr(signal, name):
            signal.signal(getattr(signal, name), signal.SIG_IGN)
