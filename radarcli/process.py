"""``radarcli process`` as typed library functions (the CLI is a thin layer on top).

:func:`process_recording` streams one recording through a :class:`Pipeline`
into one HDF5 or MCAP output; memory stays constant whatever the length.
"""

from __future__ import annotations

import os
import time
import warnings
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from radarcli.errors import RecordingError, UsageError
from radarcli.options import OutputKind
from radarcli.pipeline import Pipeline, PipelineState
from radarcli.pipeline_config import PipelineConfig
from radarcli.products import CycleResult

_SUFFIXES: dict[str, OutputKind] = {".h5": "h5", ".hdf5": "h5", ".mcap": "mcap"}


@dataclass(frozen=True)
class ProcessSummary:
    """What one ``process`` run of one input did."""

    input: str
    output: str
    cycles: int
    targets: int
    seconds: float
    truncated: bool
    resets: int


def output_kind(path: str | Path) -> OutputKind:
    """The output kind from the file extension (``.mcap``, ``.h5``, ``.hdf5``)."""
    suffix = Path(path).suffix.lower()
    if suffix not in _SUFFIXES:
        raise UsageError(
            f"{path}: output extension {suffix or '(none)'!r} is not .mcap, .h5 or .hdf5"
        )
    return _SUFFIXES[suffix]


def output_for(
    input_path: str | Path, out_dir: str | Path, kind: OutputKind, root: str | Path | None = None
) -> Path:
    """Output path for one of several inputs: ``drive_01.mcap`` -> ``OUT/drive_01.h5``.

    With ``root`` (``--keep-tree``) the input's folder below ``root`` is kept:
    ``ROOT/day1/drive_01.mcap`` -> ``OUT/day1/drive_01.h5``.
    """
    name = Path(input_path).stem + "." + kind
    if root is None:
        return Path(out_dir) / name
    below = Path(os.path.abspath(input_path)).parent.relative_to(os.path.abspath(root))
    return Path(out_dir) / below / name


def common_root(paths: list[str]) -> Path:
    """The deepest folder holding every one of ``paths`` (their common parent)."""
    return Path(os.path.commonpath([os.path.dirname(os.path.abspath(p)) for p in paths]))


def check_output_directory(output: Path) -> None:
    """``-o DIR`` for several inputs: an existing directory, or one that ``mkdir DIR`` can
    create (UsageError otherwise); creates nothing.

    Only the last component may be missing, as for ``mkdir``: a missing parent is
    more likely a typo than a wish for a new tree.
    """
    if output.is_dir():
        return
    if output.exists():
        raise UsageError(f"-o {output}: exists and is not a directory (several inputs)")
    if output.suffix.lower() in _SUFFIXES:
        raise UsageError(
            f"-o {output}: with several inputs, -o is a directory, not a {output.suffix} file"
        )
    parent = output.parent if str(output.parent) else Path(".")
    if not parent.is_dir():
        raise UsageError(f"-o {output}: its parent folder {parent} does not exist")


def run_pipeline(
    pipeline: Pipeline,
    cycles: Iterator[Any],
    state: PipelineState | None = None,
    *,
    block_cycles: int | None = None,
) -> Iterator[tuple[CycleResult, Any, PipelineState]]:
    """Run ``pipeline`` over an iterator of recording cycles.

    Yields ``(result, truth, state)`` per cycle, the state being the one after
    that cycle, so a caller can stop anywhere and resume with it. Cycles are
    processed ``block_cycles`` at a time (default ``pipeline.block_cycles``)
    with :meth:`Pipeline.step_block`, which gives the same numbers as one at a
    time but shares the per-call cost; memory stays bounded by one block. A
    block ends early at a cycle of another dtype or shape (the latter raises
    after the cycles before it are yielded).
    """
    size = pipeline.block_cycles if block_cycles is None else int(block_cycles)
    if size < 1:
        raise ValueError(f"block_cycles = {size} must be >= 1")
    return _run_blocks(pipeline, cycles, pipeline.initial_state() if state is None else state, size)


def _run_blocks(
    pipeline: Pipeline, cycles: Iterator[Any], state: PipelineState, size: int
) -> Iterator[tuple[CycleResult, Any, PipelineState]]:
    import numpy as np

    st = state
    pending: list[Any] = []

    def run_block() -> list[tuple[CycleResult, Any, PipelineState]]:
        nonlocal st
        results, states = pipeline.step_block(
            [c.index for c in pending],
            [c.time_s for c in pending],
            np.stack([c.adc for c in pending]),
            st,
            [c.time_ns for c in pending],
        )
        st = states[-1]
        out = [(res, c.truth, s) for res, c, s in zip(results, pending, states, strict=True)]
        pending.clear()
        return out

    for cyc in cycles:
        if np.shape(cyc.adc) != pipeline.adc_shape:
            yield from run_block() if pending else []
            result, st = pipeline.step(cyc.index, cyc.time_s, cyc.adc, st, cyc.time_ns)
            yield result, cyc.truth, st
            continue
        if pending and np.asarray(cyc.adc).dtype != np.asarray(pending[0].adc).dtype:
            yield from run_block()  # a block has one dtype (its precision follows it)
        pending.append(cyc)
        if len(pending) >= size:
            yield from run_block()
    if pending:
        yield from run_block()


def _host_speed_mps(metadata: dict[str, str]) -> float | None:
    """The host's speed (m/s) a simulated recording's metadata names, or None (unknown)."""
    import math

    try:
        speed = float(metadata.get("host_speed_mps", "nan"))
    except ValueError:
        return None
    return speed if math.isfinite(speed) else None


def _writer(
    kind: OutputKind, metadata: dict[str, str], image_db_range: tuple[float, float] | None
) -> tuple[Any, dict[str, Any]]:
    """The product writer class of ``kind`` and its own arguments."""
    if kind == "h5":
        from radarcli.io.hdf5_products import Hdf5ProductWriter

        return Hdf5ProductWriter, {}
    from radarcli.io.foxglove_image import ColourScale
    from radarcli.io.mcap_products import McapProductWriter

    scale = ColourScale() if image_db_range is None else ColourScale(*image_db_range)
    return McapProductWriter, {"colour_scale": scale, "host_speed_mps": _host_speed_mps(metadata)}


class ZeroFilledCyclesWarning(UserWarning):
    """The recording flags cycles whose samples were partly zero-filled (lost packets)."""


def _warn_zero_filled(path: str | Path, metadata: dict[str, str]) -> None:
    """One warning when ``record`` flagged zero-filled cycles (its ``zero_filled_cycles``):
    their spectra and targets are not to be trusted, and nothing else in the output says so."""
    runs = metadata.get("zero_filled_cycles", "none")
    if runs and runs != "none":
        warnings.warn(
            f"{path}: cycles {runs} were partly zero-filled when recorded (lost packets); "
            "their targets may be spurious",
            ZeroFilledCyclesWarning,
            stacklevel=3,
        )


def _no_cycles(path: str | Path) -> RecordingError:
    from radarcli.io.mcap_codec import ADC_TOPIC

    return RecordingError(f"{path}: holds no radar cycles ({ADC_TOPIC} has no readable message)")


def _write_cycles(
    pipeline: Pipeline,
    rec: Any,
    out: Any,
    on_cycle: Callable[[int, int | None], None] | None,
) -> tuple[int, int, PipelineState | None]:
    """Run ``pipeline`` over the cycles of the recording ``rec`` into the writer ``out``
    (Ctrl-C / SIGTERM stop between cycles); cycles and targets written, the last state."""
    from radarcli import interrupts

    n_cycles = n_targets = 0
    state: PipelineState | None = None
    with interrupts.deferred():
        cycles = rec.cycles(truth=True)  # both outputs carry the ground truth
        for result, truth, st in run_pipeline(pipeline, cycles):
            interrupts.check()
            state = st
            out.write(result, truth)
            n_cycles += 1
            n_targets += len(result.targets)
            if on_cycle is not None:
                on_cycle(n_cycles, rec.num_cycles)
    return n_cycles, n_targets, state


def process_recording(
    input_path: str | Path,
    output_path: str | Path,
    config: PipelineConfig,
    *,
    image: bool = True,
    force: bool = False,
    strict: bool = False,
    on_cycle: Callable[[int, int | None], None] | None = None,
    image_db_range: tuple[float, float] | None = None,
) -> ProcessSummary:
    """Process one recording into one output file (written atomically).

    Parameters
    ----------
    input_path : an MCAP recording (``radarcli simulate`` or ``radarcli record``).
    output_path : ``.h5``/``.hdf5`` or ``.mcap``.
    config : the resolved pipeline.
    image : write the radar image (spectrum of every range bin) per cycle.
    strict : a damaged recording (truncated, a corrupt chunk, a malformed message) is an error
        instead of a warning.
    on_cycle : called as ``on_cycle(done, total)`` after each cycle (progress).
    image_db_range : (low, high) dB of the MCAP output's colour image and grid
        (:class:`radarcli.io.foxglove_image.ColourScale`; None: its default). HDF5 keeps
        the float image and ignores it.

    Raises
    ------
    RecordingError
        Among others: the recording holds no radar cycles (nothing is written).
    """
    from radarcli.io.atomic import check_not_input
    from radarcli.io.recording import open_recording

    kind = output_kind(output_path)
    check_not_input(output_path, [input_path])
    t0 = time.perf_counter()
    with open_recording(input_path, strict=strict) as rec:
        if rec.recovered_cycles == 0:  # an output of no cycles is one info and plot refuse
            raise _no_cycles(input_path)
        _warn_zero_filled(input_path, rec.metadata)
        pipeline = Pipeline.for_recording(rec.config, config, str(input_path), image=image)
        writer_cls, extra = _writer(kind, rec.metadata, image_db_range)
        with writer_cls(
            output_path,
            range_m=pipeline.range_m,
            azimuth_deg=pipeline.azimuth_deg,
            radar_config=rec.config.to_dict(),
            pipeline_config=pipeline.config.to_dict(),  # the grid resolved for this radar
            source=Path(input_path).name,
            image=image,
            force=force,
            **extra,
        ) as out:
            n_cycles, n_targets, state = _write_cycles(pipeline, rec, out, on_cycle)
            if n_cycles == 0:  # every chunk skipped as unreadable: the output is discarded
                raise _no_cycles(input_path)
        truncated = rec.num_cycles is None
    return ProcessSummary(
        input=str(input_path),
        output=str(output_path),
        cycles=n_cycles,
        targets=n_targets,
        seconds=time.perf_counter() - t0,
        truncated=truncated,
        resets=0 if state is None else state.resets,
    )
