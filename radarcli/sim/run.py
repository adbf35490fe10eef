"""Run a scenario: per-cycle ADC synthesis with ground truth, and writing it to a recording.

Cycle ``i`` starts at ``time_s = i * cycle_period_s`` of scene time; scatterer positions are
taken at that time and the motion within the cycle appears as the chirp-to-chirp phase. A
recording written by :func:`simulate_to_file` stamps cycle ``i`` at ``start_time_s + time_s``
(Unix time): by default :data:`SIM_EPOCH_S`, 2007-01-01T00:00:00Z (the paper's year), so
Foxglove shows a plausible date instead of 1970 and the same seed still gives the same bytes.
Cycle ``i`` draws its randomness from ``numpy.random.default_rng([seed, i])``, so any cycle
is reproducible on its own and the same seed gives identical bytes.

Objects are visible while they are ahead, inside the scene's field of view and nearer than
the radar's ``max_range_m`` (:mod:`radarcli.sim.scene`); the others are silent and left out
of the cycle's truth, so a scene can run for any number of cycles.
"""

from __future__ import annotations

import math
import os
import warnings
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from radarcli import __version__
from radarcli.errors import UsageError
from radarcli.io.recording import RecordingWriter
from radarcli.products import TruthObject
from radarcli.sim.scenario import MAX_CYCLES, Scenario
from radarcli.sim.synth import ClippingWarning, sample_components, synthesize_cycle_counted

#: Unix time (s) of a simulated recording's first cycle: 2007-01-01T00:00:00Z.
SIM_EPOCH_S = 1_167_609_600.0
#: Latest start time accepted (s): 2100-01-01T00:00:00Z.
MAX_START_TIME_S = 4_102_444_800.0


@dataclass(frozen=True)
class SimCycle:
    """One simulated cycle.

    ``adc``: (N, K, S) complex64 / float32 volts; ``truth``: the visible targets;
    ``clipped_components``: real sample components clipped at the ADC full scale.
    """

    index: int
    time_s: float
    adc: NDArray[np.complex64] | NDArray[np.float32]
    truth: tuple[TruthObject, ...]
    clipped_components: int = 0


@dataclass(frozen=True)
class SimulationResult:
    """What :func:`simulate_to_file` wrote.

    ``clipped_cycles``: runs ``(first, last)`` of consecutive cycle indices with ADC
    clipping; ``clipped_components``: real sample components clipped over the run.
    """

    path: Path
    scenario: str
    cycles: int
    seed: int
    duration_s: float
    clipped_cycles: tuple[tuple[int, int], ...] = ()
    clipped_components: int = 0


def _check_counts(cycles: int, seed: int) -> None:
    if isinstance(cycles, bool) or not isinstance(cycles, int) or not 1 <= cycles <= MAX_CYCLES:
        raise UsageError(f"--cycles = {cycles!r} is invalid: must be an integer in 1..{MAX_CYCLES}")
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise UsageError(f"--seed = {seed!r} is invalid: must be an integer >= 0")


def simulate_cycles(
    scenario: Scenario, cycles: int | None = None, seed: int | None = None, *, start: int = 0
) -> Iterator[SimCycle]:
    """Yield cycles ``start .. start + cycles - 1`` of ``scenario`` (lazy, constant memory).

    ``cycles`` and ``seed`` default to the scenario's. ADC clipping is reported in
    ``SimCycle.clipped_components``, not warned (:func:`simulate_to_file` warns once).
    """
    n = scenario.cycles if cycles is None else cycles
    s = scenario.seed if seed is None else seed
    _check_counts(n, s)
    cfg = scenario.radar
    for i in range(start, start + n):
        time_s = i * cfg.cycle_period_s
        scat = scenario.scene.scatterers(time_s, max_range_m=cfg.max_range_m)
        rng = np.random.default_rng([s, i])
        adc, clipped = synthesize_cycle_counted(cfg, scat, rng, noise_dbfs=scenario.noise_dbfs)
        truth = scenario.scene.truth(time_s, max_range_m=cfg.max_range_m)
        yield SimCycle(i, time_s, adc, truth, clipped)


def parse_start_time(text: str) -> float:
    """Unix time (s) of an ISO 8601 date-time (``2024-05-01T12:00:00Z``; no zone: UTC).

    Raises
    ------
    UsageError
        If ``text`` is not ISO 8601 or is outside 1970..2100.
    """
    from datetime import UTC, datetime

    try:
        when = datetime.fromisoformat(text)
    except ValueError:
        raise UsageError(
            f"--start-time = {text!r} is invalid: give an ISO 8601 date-time such as "
            "2024-05-01T12:00:00Z"
        ) from None
    if when.tzinfo is None:
        when = when.replace(tzinfo=UTC)
    seconds = when.timestamp()
    if not 0.0 <= seconds < MAX_START_TIME_S:
        raise UsageError(f"--start-time = {text!r} is invalid: must be in 1970..2099 (UTC)")
    return seconds


def format_runs(runs: Iterable[tuple[int, int]], max_runs: int = 8) -> str:
    """``"3-5, 9, 12-20"``; beyond ``max_runs`` runs the first ones, ``...`` and the last."""
    text = [f"{a}" if a == b else f"{a}-{b}" for a, b in runs]
    if len(text) > max_runs:
        text = [*text[: max_runs - 1], "...", text[-1]]
    return ", ".join(text)


def clipping_message(
    runs: tuple[tuple[int, int], ...], components: int, cycles: int, per_cycle: int, fs_v: float
) -> str:
    """The one-line summary of a run's ADC clipping (see :func:`simulate_to_file`)."""
    n = sum(b - a + 1 for a, b in runs)
    return (
        f"ADC clipping in {n} of {cycles} cycles (cycle {format_runs(runs)}): {components} "
        f"sample components exceeded full scale {fs_v:g} V (of {per_cycle} per cycle)"
    )


def _metadata(scenario: Scenario, cycles: int, seed: int, start_time_s: float) -> dict[str, str]:
    """The recording's metadata record: what made it, so it can be made again."""
    return {
        "scenario": scenario.name,
        "seed": str(seed),
        "cycles": str(cycles),
        "source": scenario.source,
        "simulator": f"radarcli.sim {__version__}",
        "noise_dbfs": repr(scenario.noise_dbfs),
        "start_time_s": repr(float(start_time_s)),
        "host_speed_mps": repr(float(scenario.scene.host_speed_mps)),
        "time_source": "simulated (start_time_s + cycle index * cycle_period_s)",
    }


def _add_to_runs(runs: list[tuple[int, int]], index: int) -> None:
    """Add cycle ``index`` to runs ``(first, last)`` of consecutive indices (in place)."""
    if runs and runs[-1][1] == index - 1:
        runs[-1] = (runs[-1][0], index)
    else:
        runs.append((index, index))


def simulate_to_file(
    scenario: Scenario,
    path: str | os.PathLike[str],
    *,
    cycles: int | None = None,
    seed: int | None = None,
    force: bool = False,
    on_cycle: Callable[[int], None] | None = None,
    start_time_s: float = SIM_EPOCH_S,
) -> SimulationResult:
    """Simulate ``scenario`` and write it atomically to the MCAP recording ``path``.

    Parameters
    ----------
    scenario : Scenario
    path : path-like
        Output ``.mcap``; nothing appears there if anything fails.
    cycles, seed : int, optional
        Default to the scenario's.
    force : bool
        Overwrite an existing ``path``.
    on_cycle : callable, optional
        Called with the cycle index after each cycle is written (progress reporting).
    start_time_s : float
        Unix time (s) of cycle 0, to the microsecond: cycle ``i`` is logged at
        ``start_time_s + i * cycle_period_s``, exact to the ns (default
        :data:`SIM_EPOCH_S`; see :func:`parse_start_time`).

    Raises
    ------
    OutputExistsError, UsageError

    Warns
    -----
    ClippingWarning
        Once, after the recording is written, if any ADC sample was clipped: the number of
        cycles, which (runs of cycle indices) and how many sample components.
    """
    n = scenario.cycles if cycles is None else cycles
    s = scenario.seed if seed is None else seed
    _check_counts(n, s)
    metadata = _metadata(scenario, n, s, start_time_s)
    runs: list[tuple[int, int]] = []  # cycles with clipping, as runs (first, last)
    clipped = 0
    with RecordingWriter(path, scenario.radar, force=force, metadata=metadata) as writer:
        if scenario.toml_text is not None:
            writer.add_attachment(
                f"{scenario.name}.toml", scenario.toml_text.encode(), "application/toml"
            )
        start_ns = round(start_time_s * 1e6) * 1000  # to the us, as parse_start_time's
        for cyc in simulate_cycles(scenario, n, s):
            if cyc.clipped_components:
                clipped += cyc.clipped_components
                _add_to_runs(runs, cyc.index)
            # exact ns: a float Unix time resolves only 0.24 us, so the periods would jitter
            stamp = np.datetime64(start_ns + round(cyc.time_s * 1e9), "ns")
            writer.write_cycle(cyc.index, stamp, cyc.adc)
            writer.write_truth(cyc.index, stamp, cyc.truth)
            if on_cycle is not None:
                on_cycle(cyc.index)
    cfg = scenario.radar
    if runs:
        warnings.warn(
            clipping_message(tuple(runs), clipped, n, sample_components(cfg), cfg.adc_full_scale_v),
            ClippingWarning,
            stacklevel=2,
        )
    duration = (n - 1) * cfg.cycle_period_s
    return SimulationResult(
        Path(path),
        scenario.name,
        n,
        s,
        duration if math.isfinite(duration) else 0.0,
        tuple(runs),
        clipped,
    )
