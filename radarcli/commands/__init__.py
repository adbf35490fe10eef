"""Click commands, one module each. Modules import only click at top level."""

from __future__ import annotations

import importlib

import click

_NAMES = ["simulate", "info", "process", "compare", "record", "targets", "plot", "foxglove_layout"]


def _load() -> list[click.Command]:
    cmds = []
    for name in _NAMES:
        try:
            mod = importlib.import_module(f"radarcli.commands.{name}")
        except ModuleNotFoundError as err:
            if err.name == f"radarcli.commands.{name}":
                continue  # command not built yet
            raise
        cmds.append(mod.command)
    return cmds


COMMANDS = _load()
