"""The package's error hierarchy.

Every error radarcli raises on purpose derives from :class:`RadarcliError`.
Messages name the file or argument, the field, the bad value and the limit, so
``cli.py`` can print ``str(err)`` as one line. Library code never prints or exits.
"""

from __future__ import annotations

from typing import TypeVar


class RadarcliError(Exception):
    """Base class of every error radarcli raises on purpose."""

    #: exit code the CLI uses for this kind of error
    exit_code: int = 1
    #: the field (configuration key, option) an error of :func:`radarcli.checks.invalid` is
    #: about, and its message without the ``where:`` prefix; None for other errors
    key: str | None = None
    reason: str | None = None


class UsageError(RadarcliError):
    """The command line itself is wrong (exit code 2)."""

    exit_code = 2


class ConfigError(RadarcliError, ValueError):
    """A configuration (radar, pipeline, scenario) field is invalid."""

    exit_code = 2


class ScenarioError(ConfigError):
    """A scenario (built-in name or TOML file) is unknown, malformed or inconsistent."""


class DspError(RadarcliError, ValueError):
    """A DSP function got an argument of the wrong shape, dtype or value."""


class RecordingError(RadarcliError):
    """A recording file is unreadable, malformed or inconsistent."""


class TruncatedRecordingError(RecordingError):
    """A recording ends before its summary; raised only in strict mode."""


class OutputExistsError(UsageError):
    """The output exists and ``--force`` was not given."""


class OutputError(RadarcliError):
    """An output file cannot be written (disk full, I/O error); nothing is left behind."""


class WriterClosedError(RadarcliError, RuntimeError):
    """A writer was written to outside its ``with`` block (a programming error)."""


class CaptureError(RadarcliError):
    """A real capture (TI DCA1000, pcap, array) cannot be converted."""


E = TypeVar("E", bound=BaseException)

#: ``filename`` the CLI gives an error writing standard output (see ``radarcli.cli``)
STDOUT = "<stdout>"


def with_context(err: E, context: str) -> E:
    """``err`` itself with ``context: `` before its message (``raise with_context(err, path)``).

    The same object, so its type, attributes and exit code stay, whatever its
    constructor takes (``type(err)(message)`` would not).
    """
    err.args = (f"{context}: {err}",)
    return err


def describe_os_error(err: OSError, path: object = None) -> str:
    """One line for a file-system error (permission, disk full, ...): path and reason.

    A temporary output file (``.NAME.PID@HOST.XXXX.part``, see :mod:`radarcli.io.atomic`)
    is named by its directory, which is what the user gave; an error without a file
    name is named by ``path`` (the file being worked on) when given; one writing
    standard output (``filename`` :data:`STDOUT`) says so.
    """
    import os

    name = err.filename or path
    if name == STDOUT:
        return f"cannot write to standard output: {os_error_reason(err)}"
    if isinstance(name, str):
        base = os.path.basename(name)
        if base.startswith(".") and base.endswith(".part"):
            name = os.path.dirname(name) or "."
    reason = os_error_reason(err)
    return f"{name}: cannot read or write: {reason}" if name else f"file system error: {reason}"


def output_error(path: object, err: OSError, what: str = "output") -> OutputError:
    """The :class:`OutputError` for a file-system error while writing ``path``."""
    return OutputError(f"{path}: cannot write the {what}: {os_error_reason(err)}")


def os_error_reason(err: OSError) -> str:
    """The short reason of an OS error: ``strerror`` of its errno when it has one.

    (h5py's errors carry a multi-line HDF5 message as their text.)
    """
    import os

    if err.errno:
        return os.strerror(err.errno)
    return (err.strerror or str(err)).splitlines()[0]
