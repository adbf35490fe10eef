"""Click commands, one module each. Modules import only click at top level."""

from __future__ import annotations

import importlib

import click

_NAMES = ["simulate", "info", "process", "compare", "record", "targets", "plot", "foxglove_layout"]


def _load() -> list[click.Command]:
    return [importlib.import_module(f"radarcli.commands.{name}").command for name in _NAMES]


COMMANDS = _load()
