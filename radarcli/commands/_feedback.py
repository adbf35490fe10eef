"""Feedback on the terminal shared by the commands: progress bars and warning lines."""

from __future__ import annotations

import contextlib
import sys
from collections.abc import Callable, Iterator
from typing import Any

import click

#: Erase the terminal line (a progress bar drawn with a carriage return and no newline).
_CLEAR_LINE = "\r\x1b[K"


def warning_line(text: str) -> None:
    """``radarcli: warning: TEXT`` on stderr, on its own line even while a progress bar is drawn.

    On a terminal the line a bar is drawing is erased first (the bar draws itself
    again on its next update); elsewhere bars draw nothing between lines.
    """
    lead = _CLEAR_LINE if sys.stderr.isatty() else ""
    click.echo(f"{lead}radarcli: warning: {text}", err=True)


@contextlib.contextmanager
def progress(label: str) -> Iterator[Callable[[int, int | None], None]]:
    """An ``on_cycle(done, total)`` that draws a progress bar on stderr when it is a terminal.

    For runs that take over a second: a recording's cycles, the detection study's points.
    """
    with contextlib.ExitStack() as stack:
        bar: Any = None

        def on_cycle(done: int, total: int | None) -> None:
            nonlocal bar
            if not sys.stderr.isatty():
                return
            if bar is None:
                bar = stack.enter_context(
                    click.progressbar(length=total or 0, label=label, file=sys.stderr)
                )
            bar.update(done - bar.pos)

        yield on_cycle
