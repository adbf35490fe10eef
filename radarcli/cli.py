"""The ``radarcli`` command line: a thin click layer.

Each subcommand lives in ``radarcli/commands/<name>.py``, imports only click at
module level, and calls a typed library function. This module turns the
package's errors into one line on stderr and an exit code; ``--debug`` shows
the traceback instead.
"""

from __future__ import annotations

import contextlib
import io
import os
import sys
import warnings
from collections.abc import Iterator
from typing import Any

import click

from radarcli import __version__, interrupts
from radarcli.errors import STDOUT, RadarcliError, describe_os_error
from radarcli.interrupts import Interrupted

# One BLAS/OpenMP thread per process, set before numpy is first imported (the
# commands import it lazily). radarcli works on many small matrices (8 x 8
# covariances, 256 x 401 images), where BLAS threads only contend (measured: the
# README's "Speed" section). Parallelism comes from --jobs, one recording
# per worker; one thread also makes every output bit-identical whatever runs it
# (in process, a worker pool, a Dask worker). Set the variables to override.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


class _Group(click.Group):
    """Click group that reports errors as one line on stderr with an exit code.

    - the package's errors (:class:`RadarcliError`): their message, their code;
    - file-system errors (permission, disk full, ...): the path and reason, exit 1
      ("cannot write to standard output" for stdout, see :func:`_named_stdout`);
    - MemoryError (a size no check caught): "out of memory" and the reason, exit 1;
    - click's own usage errors: one line, exit 2 (not click's four-line form);
    - SIGINT/SIGTERM/SIGHUP: "interrupted", exit 128 + signal (130 for Ctrl-C).
    ``--debug`` re-raises instead, for the traceback.
    """

    def main(self, *args: Any, standalone_mode: bool = True, **kwargs: Any) -> Any:
        base = super().main
        if not standalone_mode:
            return base(*args, standalone_mode=False, **kwargs)  # type: ignore[call-overload]
        try:
            rv = base(*args, standalone_mode=False, **kwargs)  # type: ignore[call-overload]
        except click.UsageError as err:
            hint = f" (see '{err.ctx.command_path} --help')" if err.ctx is not None else ""
            click.echo(f"radarcli: error: {err.format_message()}{hint}", err=True)
            sys.exit(err.exit_code)
        except click.ClickException as err:
            click.echo(f"radarcli: error: {err.format_message()}", err=True)
            sys.exit(err.exit_code)
        except click.Abort as err:
            # click turns a KeyboardInterrupt outside a command (while parsing, or
            # while starting one) into Abort; a signal keeps its own exit code.
            cause = err.__cause__
            if isinstance(cause, Interrupted):
                click.echo(f"radarcli: interrupted ({cause})", err=True)
                sys.exit(cause.exit_code)
            click.echo("radarcli: interrupted", err=True)
            sys.exit(130)
        except KeyboardInterrupt as err:  # a second Ctrl-C while reporting the first
            code = err.exit_code if isinstance(err, Interrupted) else 130
            click.echo("radarcli: interrupted", err=True)
            sys.exit(code)
        sys.exit(rv if isinstance(rv, int) else 0)

    def invoke(self, ctx: click.Context) -> Any:
        def debug() -> bool:  # set by the group callback, which runs inside super().invoke
            return bool(ctx.obj and ctx.obj.get("debug"))

        try:
            with warnings.catch_warnings():
                # radarcli's warnings (truncated recording, grating lobes, clipping) are
                # UserWarnings meant for the person at the terminal: one line each.
                warnings.showwarning = _showwarning
                warnings.filterwarnings("always", category=UserWarning)
                with _named_stdout():
                    return super().invoke(ctx)
        except RadarcliError as err:
            if debug():
                raise
            click.echo(f"radarcli: error: {err}", err=True)
            ctx.exit(err.exit_code)
        except OSError as err:
            if debug():
                raise
            if (
                isinstance(err, BrokenPipeError)
                and err.filename == STDOUT
                and ctx.invoked_subcommand in _STDOUT_IS_THE_PRODUCT
            ):
                # `radarcli info x.mcap | head -1`: the reader has what it wanted; stop
                # quietly (and keep the interpreter's final flush from failing again).
                # Elsewhere (process --report -) work was left undone: an error.
                devnull = os.open(os.devnull, os.O_WRONLY)
                os.dup2(devnull, sys.stdout.fileno())
                os.close(devnull)
                ctx.exit(0)
            click.echo(f"radarcli: error: {describe_os_error(err)}", err=True)
            ctx.exit(1)
        except MemoryError as err:
            # Last resort: a size taken from a damaged or hostile input that no check
            # caught (the library's own checks name the file and the limit).
            if debug():
                raise
            reason = str(err).splitlines()[0] if str(err) else "cannot allocate memory"
            click.echo(f"radarcli: error: out of memory: {reason}", err=True)
            ctx.exit(1)
        except Interrupted as err:
            click.echo(f"radarcli: interrupted ({err})", err=True)
            ctx.exit(err.exit_code)
        except KeyboardInterrupt:
            click.echo("radarcli: interrupted", err=True)
            ctx.exit(130)


#: Commands whose only product is what they print: a reader that closes the pipe early
#: (`| head`) ends them quietly, exit 0.
_STDOUT_IS_THE_PRODUCT = frozenset({"info", "targets"})


class _Stdout(io.TextIOWrapper):
    """Standard output whose write errors name it (``filename`` :data:`STDOUT`).

    An error writing a stream has no file name; this one's says it was stdout
    (``radarcli info x.mcap > /dev/full``). Never closes the stream it writes to.
    """

    def write(self, s: str) -> int:
        try:
            return super().write(s)
        except OSError as err:
            err.filename = err.filename or STDOUT
            raise

    def flush(self) -> None:
        try:
            super().flush()
        except OSError as err:
            err.filename = err.filename or STDOUT
            raise

    def close(self) -> None:  # also what the finalizer calls: sys.__stdout__ stays open
        with contextlib.suppress(OSError, ValueError):
            super().flush()


@contextlib.contextmanager
def _named_stdout() -> Iterator[None]:
    """While a command runs, ``sys.stdout`` is a :class:`_Stdout` on the same buffer.

    Only the process's own stdout is replaced (not a test's captured one); its
    last flush is inside, so a failure there is reported like any other.
    """
    out = sys.stdout
    if out is not sys.__stdout__ or type(out) is not io.TextIOWrapper:
        yield
        return
    out.flush()
    wrapper = _Stdout(
        out.buffer,
        encoding=out.encoding,
        errors=out.errors,
        newline=None if os.name == "nt" else "\n",
        line_buffering=out.line_buffering,
        write_through=out.write_through,
    )
    sys.stdout = wrapper
    try:
        yield
        wrapper.flush()
    finally:
        sys.stdout = out
        with contextlib.suppress(OSError, ValueError):
            wrapper.detach()


def _showwarning(
    message: Any, category: Any, filename: str, lineno: int, *a: Any, **k: Any
) -> None:
    from radarcli.commands._feedback import warning_line

    warning_line(str(message))  # on its own line, also while a progress bar is drawn


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(__version__, prog_name="radarcli")
@click.option("--debug", is_flag=True, help="Show full tracebacks on errors.")
@click.pass_context
def main(ctx: click.Context, debug: bool) -> None:
    """radarcli: high-resolution direction finding on FMCW radar recordings.

    Records simulated or real ADC cycles to MCAP, replays them through a
    conventional or proposed (unitary transform + time-averaged) MUSIC
    pipeline, and writes radar images and target lists to MCAP or HDF5.
    Azimuth is in degrees, positive to the left (ROS REP 103).
    """
    ctx.ensure_object(dict)
    ctx.obj["debug"] = debug
    interrupts.install()


def _register() -> None:
    from radarcli.commands import COMMANDS

    for cmd in COMMANDS:
        main.add_command(cmd)


_register()
