"""``radarcli process``: recordings in, radar images and target lists out."""

from __future__ import annotations

import contextlib
import os
import sys
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any, get_args

import click

from radarcli.options import OutputKind


def check_not_inputs(items: Any) -> None:
    """Refuse an output that is one of the inputs (even with --force: it would be lost).

    The same file also through hard or symbolic links (:func:`radarcli.io.atomic.first_same`).
    """
    from radarcli.errors import UsageError
    from radarcli.io.atomic import first_same

    same = first_same([it.output for it in items], [it.input for it in items])
    if same is not None:
        raise UsageError(
            f"{same[0]}: output is an input ({same[1]}: the same file); choose another name"
        )


def check_report(report: str, items: Any, other_inputs: list[str]) -> None:
    """Refuse a ``--report`` file that is an input or an output (same file, also through links).

    ``other_inputs``: files read besides the recordings (pipeline TOML, --from-list).
    """
    from radarcli.errors import UsageError
    from radarcli.io.atomic import first_same

    for what, paths in (
        ("an input", [it.input for it in items] + other_inputs),
        ("an output", [it.output for it in items]),
    ):
        same = first_same([report], paths)
        if same is not None:
            raise UsageError(
                f"--report {report}: is {what} ({same[1]}: the same file); choose another name"
            )


def resolve_config(spec: str, alpha: float | None, sources: str | None) -> Any:
    """The pipeline ``spec`` (preset or TOML) with command-line overrides applied."""
    from radarcli.pipeline_config import apply_overrides, load_pipeline

    cfg = load_pipeline(spec)
    over: dict[str, Any] = {}
    if alpha is not None:
        over["alpha"] = alpha
    if sources is not None:
        over["sources"] = int(sources) if sources.isdigit() else sources
    return apply_overrides(cfg, over, "command line (--alpha/--sources)") if over else cfg


def batch_summary(results: list[Any], seconds: float) -> str:
    """One line at the end of a batch: inputs ok / skipped / failed, cycles, targets, time."""
    count = {k: sum(r.status == k for r in results) for k in ("ok", "skipped", "failed")}
    cycles = sum(r.cycles for r in results if r.status == "ok")
    targets = sum(r.targets for r in results if r.status == "ok")
    rate = f", {cycles / seconds:.1f} cycles/s" if seconds > 0 and cycles else ""
    return (
        f"batch: {len(results)} inputs: {count['ok']} ok, {count['skipped']} skipped, "
        f"{count['failed']} failed; {cycles} cycles, {targets} targets, {seconds:.2f} s{rate}"
    )


def _directory_items(paths: list[str], output: Path, fmt: str, keep_tree: bool) -> list[Any]:
    """One item per input into the directory ``output``; two inputs of one name need --keep-tree."""
    from radarcli.batch import BatchItem
    from radarcli.errors import UsageError
    from radarcli.process import common_root, output_for

    root = common_root(paths) if keep_tree else None
    items = [BatchItem(p, str(output_for(p, output, fmt, root))) for p in paths]  # type: ignore[arg-type]
    seen: dict[str, str] = {}
    for it in items:
        if it.output in seen:
            apart = Path(seen[it.output]).parent != Path(it.input).parent
            hint = "; --keep-tree keeps their folders apart" if apart and not keep_tree else ""
            raise UsageError(
                f"process: two inputs would both write {it.output} ({seen[it.output]}, "
                f"{it.input}){hint}"
            )
        seen[it.output] = it.input
    return items


def _db_range(
    value: tuple[float, float] | None, outputs: list[str], image: bool
) -> tuple[float, float] | None:
    """``--image-db-range`` checked: two finite dB values, low < high, for MCAP outputs with
    images (UsageError otherwise: the option would be ignored)."""
    if value is None:
        return None
    from radarcli.errors import ConfigError, UsageError
    from radarcli.io.foxglove_image import ColourScale
    from radarcli.process import output_kind

    try:
        ColourScale(*value)
    except ConfigError:
        raise UsageError(
            f"--image-db-range = {value[0]:g} {value[1]:g} is invalid: needs two finite dB "
            "values, LOW < HIGH"
        ) from None
    hdf5 = next((o for o in outputs if output_kind(o) == "h5"), None)
    if hdf5 is not None:
        raise UsageError(
            f"--image-db-range: {hdf5} is HDF5, whose image is stored in dB without a colour "
            "scale (the option sets an MCAP output's colour image)"
        )
    if not image:
        raise UsageError("--image-db-range with --no-image: the output has no image to colour")
    return value


@click.command("process")
@click.argument("inputs", nargs=-1, type=click.Path(dir_okay=False, readable=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    "output_arg",
    type=click.Path(),  # a str: Path("out/") would drop the trailing slash
    help="Output file (.h5/.hdf5 or .mcap) for one input; a directory for several inputs or "
    "when it ends with '/' (created if missing, its parent must exist).",
)
@click.option(
    "--keep-tree",
    is_flag=True,
    help="With a directory -o: keep each input's folder below the inputs' common folder "
    "(a/drive.mcap, b/drive.mcap -> OUT/a/drive.h5, OUT/b/drive.h5) instead of refusing "
    "two inputs of the same name.",
)
@click.option(
    "--pipeline",
    "pipeline_spec",
    default="proposed",
    show_default=True,
    help="Preset (proposed, conventional, bf, capon, proposed-esprit, proposed-root-music) "
    "or a pipeline TOML file.",
)
@click.option(
    "--alpha",
    type=float,
    default=None,
    help="Time-averaging forgetting factor, dimensionless, 0 <= alpha < 1; overrides the "
    "pipeline's (proposed and its grid-free variants: 0.9; conventional, bf, capon: 0 = no "
    "averaging).",
)
@click.option(
    "--sources",
    default=None,
    help="Number of waves per range bin: an integer >= 1, 'mdl' or 'aic'; overrides the "
    "pipeline's (every preset: mdl).",
)
@click.option(
    "--no-image",
    is_flag=True,
    help="Skip the radar image (the spectrum in dB of every range bin, float32 with 12 "
    "mantissa bits); DOA on detected bins only, same targets.",
)
@click.option(
    "--image-db-range",
    type=float,
    nargs=2,
    default=None,
    metavar="LOW HIGH",
    help="dB range of the MCAP colour image and grid (turbo colour map, fixed for the "
    "file)  [default: 0 50]",
)
@click.option(
    "--format",
    "fmt",
    type=click.Choice(get_args(OutputKind)),
    default="h5",
    show_default=True,
    help="Output kind when -o is a directory (several inputs).",
)
@click.option("--force", is_flag=True, help="Overwrite existing outputs.")
@click.option(
    "--strict",
    is_flag=True,
    help="A damaged recording (truncated, a corrupt chunk, a malformed message) is an error, "
    "not a warning.",
)
@click.option(
    "--show-config", is_flag=True, help="Print the resolved pipeline configuration (JSON)."
)
@click.option(
    "--jobs",
    "-j",
    type=int,
    default=1,
    show_default=True,
    help="Local worker processes, one recording each at a time (0 = one per CPU).",
)
@click.option(
    "--skip-existing",
    is_flag=True,
    help="Do not redo an output that exists (outputs are atomic, so it is complete).",
)
@click.option(
    "--report",
    type=click.Path(dir_okay=False, allow_dash=True),
    default=None,
    help="Append one JSON line per input (input, output, status, error, cycles, targets, "
    "seconds, truncated, warnings) to FILE, or '-' for stdout; FILE must be no input or output.",
)
@click.option(
    "--from-list",
    "from_list",
    default=None,
    help="Read input paths from FILE, one per line ('-' = stdin), in addition to INPUTS.",
)
@click.option(
    "--dask-scheduler",
    default=None,
    help="Run one task per recording on a Dask cluster: tcp://HOST:PORT, or 'local' "
    "for a LocalCluster (needs the dask extra).",
)
@click.pass_context
def command(
    ctx: click.Context,
    inputs: tuple[Path, ...],
    output_arg: str | None,
    keep_tree: bool,
    pipeline_spec: str,
    alpha: float | None,
    sources: str | None,
    no_image: bool,
    image_db_range: tuple[float, float] | None,
    fmt: str,
    force: bool,
    strict: bool,
    show_config: bool,
    jobs: int,
    skip_existing: bool,
    report: str | None,
    from_list: str | None,
    dask_scheduler: str | None,
) -> None:
    """Process recordings through a conventional or proposed MUSIC pipeline.

    Each INPUT is an MCAP recording (from `radarcli simulate` or `radarcli
    record`). The output kind follows the extension of -o: HDF5 (.h5, .hdf5;
    opens in xarray with dims time, range, azimuth) or MCAP (.mcap; opens in
    Foxglove). With several inputs, or -o ending in '/', -o is a directory
    (created if missing) and each output is named after its input
    (drive_01.mcap -> drive_01.h5, kind from --format; --keep-tree keeps the
    inputs' folders). A batch ends with a summary line on stderr.

    Batch jobs: `find drive/ -name '*.mcap' | radarcli process --from-list -
    -o out/ --jobs 0 --skip-existing --report out/report.jsonl` processes a
    whole drive and can simply be run again after it was killed.

    \b
    Exit codes:
      0  every input processed (or skipped)
      1  some input failed (the others are still processed)
      2  usage error (bad option, unknown pipeline, existing output without --force)
    """
    import json

    from radarcli.batch import BatchOptions, check_dask_scheduler, default_jobs, read_list
    from radarcli.errors import UsageError

    cfg = resolve_config(pipeline_spec, alpha, sources)
    default_jobs(jobs)  # validate before any work
    if show_config:
        click.echo(json.dumps(cfg.to_dict(), indent=2))
    paths = [str(p) for p in inputs] + ([] if from_list is None else read_list(from_list))
    if not paths:
        if show_config:
            return
        raise UsageError("process: no INPUT recording given")
    items, folders = _plan_outputs(paths, output_arg, fmt, keep_tree)
    if report is not None and report != "-":
        read = [p for p in (pipeline_spec, from_list) if p is not None and Path(p).is_file()]
        check_report(report, items, read)
    db_range = _db_range(image_db_range, [it.output for it in items], not no_image)
    check_dask_scheduler(dask_scheduler)
    options = BatchOptions(
        cfg, image=not no_image, force=force, strict=strict, image_db_range=db_range
    )
    # every usage check is above: only now are folders created
    with _made_folders(folders, output_arg):
        _run(ctx, items, options, report, jobs=jobs, skip_existing=skip_existing,
             dask_scheduler=dask_scheduler)  # fmt: skip


def _run(
    ctx: click.Context,
    items: list[Any],
    options: Any,
    report: str | None,
    *,
    jobs: int,
    skip_existing: bool,
    dask_scheduler: str | None,
) -> None:
    """Run the batch with its terminal feedback and ``--report``; then the summary line and
    the exit code."""
    from radarcli.batch import run_batch

    with contextlib.ExitStack() as stack:
        feedback = _Feedback(stack, items, _open_report(stack, report))
        results = run_batch(
            items,
            options,
            on_result=feedback.on_result,
            on_cycle=feedback.on_cycle if len(items) == 1 else None,
            jobs=jobs,
            skip_existing=skip_existing,
            dask_scheduler=dask_scheduler,
            reraise=bool(ctx.obj and ctx.obj.get("debug")),
        )
        _finish(ctx, results, len(items), time.perf_counter() - feedback.t0)


def _finish(ctx: click.Context, results: list[Any], inputs: int, seconds: float) -> None:
    """A batch's summary line, and the exit code when an input failed."""
    single = inputs == 1
    failed = [r for r in results if r.status == "failed"]
    if not single:
        click.echo(batch_summary(results, seconds), err=True)
    if failed:
        if not single:
            click.echo(f"radarcli: {len(failed)} of {inputs} inputs failed", err=True)
        ctx.exit(failed[0].exit_code if single else 1)


def _plan_outputs(
    paths: list[str], output_arg: str | None, fmt: str, keep_tree: bool
) -> tuple[list[Any], list[Path]]:
    """The batch items: one output file for one input, else one per input in a directory;
    and the folders to create (-o DIR, and those below it for --keep-tree). Creates nothing;
    refuses an output that is an input."""
    from radarcli.batch import BatchItem
    from radarcli.errors import UsageError
    from radarcli.process import check_output_directory, output_kind

    if output_arg is None:
        raise UsageError("process: -o/--output is required")
    if not output_arg.strip():
        raise UsageError("process: -o/--output '' is empty (an unset shell variable?)")
    output = Path(output_arg)
    to_dir = len(paths) > 1 or output.is_dir() or output_arg.endswith(("/", os.sep))
    if not to_dir:
        output_kind(output)
        items = [BatchItem(paths[0], str(output))]
    else:
        items = _directory_items(paths, output, fmt, keep_tree)
    check_not_inputs(items)
    if not to_dir:
        return items, []
    check_output_directory(output)
    below = {Path(it.output).parent for it in items} - {output}  # --keep-tree
    return items, [output, *sorted(below)]


@contextlib.contextmanager
def _made_folders(folders: list[Path], output_arg: str | None) -> Iterator[None]:
    """Create ``folders`` (the first is -o, whose parent exists; then folders below it) for
    the block; on leaving it, remove those it created that are still empty (the report
    could not be opened, the scheduler did not answer, every input failed). ``rmdir``
    never removes a folder with content, nor one that existed before."""
    from radarcli.errors import UsageError

    created: list[Path] = []
    try:
        for folder in folders:
            for path in [*reversed(folder.parents), folder]:
                if path.is_dir():
                    continue
                try:
                    path.mkdir()
                except FileExistsError:  # another run, just now
                    continue
                except OSError as err:
                    raise UsageError(
                        f"-o {output_arg}: cannot create the directory {path}: {err.strerror}"
                    ) from None
                created.append(path)
        yield
    finally:
        for path in reversed(created):
            with contextlib.suppress(OSError):
                path.rmdir()


def _open_report(stack: contextlib.ExitStack, report: str | None) -> _Report | None:
    """The --report stream (stdout for '-', a file appended to, closed with ``stack``) or None."""
    if report is None:
        return None
    return stack.enter_context(_Report(report))


class _Report:
    """The --report lines: appended to a file (a resumed batch job keeps the lines of its
    earlier runs), or written to stdout for '-'.

    A line that cannot be written is taken back: the file is cut to its size before the
    line, and removed when this run created it and it is empty again. The error names
    the file; the terminal lines of the result were printed before.
    """

    def __init__(self, path: str) -> None:
        from radarcli.errors import UsageError

        self.path = path
        self.file: Any = None
        if path == "-":
            self.file, self.created = sys.stdout, False
            return
        self.created = not os.path.lexists(path)
        try:
            self.file = open(path, "a", encoding="utf-8")
        except OSError as err:
            raise UsageError(f"{path}: cannot write the --report file: {err.strerror}") from None

    def __enter__(self) -> _Report:
        return self

    def __exit__(self, *exc: object) -> None:
        if self.file is not None and self.path != "-":
            self.file.close()  # every line was flushed: nothing left to fail

    def write(self, line: str) -> None:
        """Write the line ``line`` (newline included) completely, or not at all."""
        from radarcli.errors import OutputError, os_error_reason

        if self.path == "-":  # an error names standard output (radarcli.cli)
            self.file.write(line)
            self.file.flush()
            return
        before = os.fstat(self.file.fileno()).st_size
        try:
            self.file.write(line)
            self.file.flush()
        except OSError as err:
            self._take_back(before)
            raise OutputError(
                f"--report {self.path}: cannot write: {os_error_reason(err)}"
            ) from None

    def _take_back(self, size: int) -> None:
        """Close the file, cut it to ``size`` (no partial line); remove it if new and empty."""
        with contextlib.suppress(OSError):  # its last flush may fail again (and append again)
            self.file.close()
        self.file = None
        with contextlib.suppress(OSError):
            if os.path.isfile(self.path):  # not /dev/full: nothing to cut there
                os.truncate(self.path, size)
                if self.created and size == 0:
                    os.unlink(self.path)


class _Feedback:
    """What a batch shows while it runs: a cycle bar (one input) or a file bar (several),
    one line per result on stderr, the --report lines. The bars close with ``stack``."""

    def __init__(
        self, stack: contextlib.ExitStack, items: list[Any], report: _Report | None
    ) -> None:
        self.items, self.report = items, report
        self.tty = sys.stderr.isatty()
        self.t0 = time.perf_counter()
        self.cycles = 0
        self.cycle_bar: Any = None
        self.cycle_bar_stack = stack.enter_context(contextlib.ExitStack())
        self.file_bar: Any = None
        if self.tty and len(items) > 1:
            self.file_bar = stack.enter_context(
                click.progressbar(
                    length=len(items),
                    label="files",
                    file=sys.stderr,
                    item_show_func=lambda _: self._rate(),
                )
            )

    def _rate(self) -> str:
        el = max(time.perf_counter() - self.t0, 1e-9)
        return f"{self.cycles / el:.0f} cycles/s"

    def on_cycle(self, done: int, total: int | None) -> None:  # one file, in this process
        if not self.tty:
            return
        if self.cycle_bar is None:
            label = Path(self.items[0].input).name
            self.cycle_bar = self.cycle_bar_stack.enter_context(
                click.progressbar(length=total or 0, label=label, file=sys.stderr)
            )
        self.cycle_bar.update(1)

    def on_result(self, res: Any) -> None:
        from radarcli.commands._feedback import warning_line

        self.cycles += res.cycles
        for text in res.warnings:
            warning_line(text)
        if res.status == "failed":
            click.echo(f"radarcli: error: {res.error}", err=True)
        elif res.status == "skipped":
            click.echo(f"{res.input}: skipped ({res.output} exists)", err=True)
        else:
            self.cycle_bar_stack.close()  # the bar ends before its line
            self.cycle_bar = None
            rate = res.cycles / res.seconds if res.seconds > 0 else float("inf")
            click.echo(
                f"{res.input} -> {res.output}: {res.cycles} cycles, {res.targets} targets, "
                f"{res.seconds:.2f} s, {rate:.1f} cycles/s"
                + (" (truncated input)" if res.truncated else ""),
                err=True,
            )
        if self.file_bar is not None:
            self.file_bar.update(1)
        if self.report is not None:  # last: a failure to write it ends the batch
            self.report.write(res.to_json() + "\n")
