"""Decode a recording once and run every pipeline on the same cycles.

:func:`compare_recording` iterates the recording's cycles a single time; in
that loop each pipeline's :meth:`~radarcli.pipeline.Pipeline.step` is called
(and timed) on the same ADC array, its targets are matched to the ground truth
when there is one (range and azimuth inside the gate; the matched pairs'
radial velocities, the TargetList's against the truth's, give the velocity
error), and to the other pipelines' targets. Memory per pipeline is
the per-cycle evaluations and target positions (a few floats per cycle), plus
one radar image per pipeline when pictures are wanted.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.compare.matching import Gate
from radarcli.compare.metrics import (
    Agreement,
    AgreementCycle,
    CycleEvaluation,
    TruthMetrics,
    agreement,
    agreement_cycle,
    detected_by_all,
    evaluate_cycle,
    truth_metrics,
)
from radarcli.compare.track_metrics import TrackingMetrics, TrackScorer
from radarcli.errors import RadarcliError, RecordingError, UsageError, with_context
from radarcli.pipeline_config import PRESETS, PipelineConfig
from radarcli.products import TrackList


def load_pipelines(specs: Sequence[str]) -> tuple[PipelineConfig, ...]:
    """Resolve ``--pipeline`` values (preset names or TOML files) to uniquely named configs.

    A preset keeps its name, a TOML file is named after its stem, so the table
    and the JSON can key by name. Raises UsageError when none is given or two
    share a name, ConfigError for an unknown preset or a bad file.
    """
    from radarcli.pipeline_config import load_pipeline

    if not specs:
        raise UsageError("compare: give at least one --pipeline (e.g. conventional, proposed)")
    out: list[PipelineConfig] = []
    for spec in specs:
        cfg = load_pipeline(spec)
        if spec not in PRESETS:
            cfg = replace(cfg, name=Path(spec).stem)
        if any(c.name == cfg.name for c in out):
            raise UsageError(
                f"--pipeline {spec}: the name {cfg.name!r} is already used by another "
                "--pipeline; pipeline names (preset or file stem) must be unique"
            )
        out.append(cfg)
    return tuple(out)


@dataclass(frozen=True)
class PipelineRun:
    """One pipeline over the recording.

    Attributes
    ----------
    config : PipelineConfig
    cycles, targets : int
    seconds : float
        Total time in ``Pipeline.step`` (s), including the image when kept.
    truth : TruthMetrics or None
        None for a recording without ground truth.
    target_x_m, target_y_m : ndarray, shape (targets,), float64
        Every target of every cycle: forward and left position (m).
    tracking : TrackingMetrics or None
        The tracks against the truth; None without truth or with ``tracker = "none"``.
    tracks : TrackList
        The confirmed and coasting tracks of every cycle (for the Fig. 8 picture).
    target_time_s : ndarray, shape (targets,), float64
        Each target's cycle time (s, as recorded).
    """

    config: PipelineConfig
    cycles: int
    targets: int
    seconds: float
    truth: TruthMetrics | None
    target_x_m: NDArray[np.float64]
    target_y_m: NDArray[np.float64]
    tracking: TrackingMetrics | None = None
    tracks: TrackList | None = None
    target_time_s: NDArray[np.float64] = field(default_factory=lambda: np.zeros(0))

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def seconds_per_cycle(self) -> float:
        return self.seconds / self.cycles if self.cycles else float("nan")

    @property
    def targets_per_cycle(self) -> float:
        return self.targets / self.cycles if self.cycles else float("nan")


@dataclass(frozen=True)
class PlotSnapshot:
    """What the pictures of one cycle need, per pipeline (keyed by name).

    ``image_db[name]``: (bins, A_name) float32 spectrum in dB; ``azimuth_deg[name]``:
    (A_name,) grid; ``range_m``: (bins,) m; ``truth``: tuples (id, range_m,
    azimuth_deg) or None; ``targets[name]``: (range_m, azimuth_deg) arrays.
    """

    index: int
    time_s: float
    range_m: NDArray[np.float64]
    azimuth_deg: dict[str, NDArray[np.float64]]
    image_db: dict[str, NDArray[np.float32]]
    targets: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    truth: tuple[tuple[str, float, float], ...] | None


@dataclass(frozen=True)
class Comparison:
    """The comparison of several pipelines on one recording."""

    recording: str
    cycles: int
    has_truth: bool
    gate: Gate
    range_resolution_m: float
    runs: tuple[PipelineRun, ...]
    agreements: tuple[Agreement, ...]
    truth_tracks: dict[str, tuple[NDArray[np.float64], NDArray[np.float64]]]
    snapshot: PlotSnapshot | None
    time_span_s: tuple[float, float] = (0.0, 0.0)  # first and last cycle time (s)
    #: The cycle times (s) of each true object's positions in ``truth_tracks``.
    truth_times: dict[str, NDArray[np.float64]] = field(default_factory=dict)


def compare_recording(
    path: str | Path,
    configs: Sequence[PipelineConfig],
    gate: Gate | None = None,
    *,
    images: bool = False,
    plot_cycle: int | None = None,
    strict: bool = False,
    on_cycle: Callable[[int, int | None], None] | None = None,
) -> Comparison:
    """Run every pipeline on the cycles of one recording, decoded once.

    Parameters
    ----------
    path : an MCAP recording (``radarcli simulate`` or ``radarcli record``).
    configs : resolved pipelines with unique names (see :func:`load_pipelines`).
    gate : matching gate (default ``Gate()``: 2 m, 2 deg).
    images : keep the radar image of ``plot_cycle`` for the pictures (the
        pipelines then compute the image every cycle, which the timing includes).
    plot_cycle : cycle index of the pictures (default: the last cycle).
    strict : a damaged recording (truncated, a corrupt chunk, a malformed message) is an error
        instead of a warning.
    on_cycle : called as ``on_cycle(done, total)`` after each cycle (progress;
        ``total`` is None for a truncated recording).
    """
    from radarcli.io.recording import open_recording

    gate = Gate() if gate is None else gate
    names = [c.name for c in configs]
    if not configs or len(set(names)) != len(names):
        raise UsageError(f"compare: pipeline names {names} must be non-empty and unique")
    with open_recording(path, strict=strict) as rec:
        radar = rec.config
        runs = _runs(radar, configs, images, gate, path)
        pairs = [(i, j) for i in range(len(runs)) for j in range(i + 1, len(runs))]
        agree: dict[tuple[int, int], list[AgreementCycle]] = {p: [] for p in pairs}
        truth = _TruthLog()
        snapshot: PlotSnapshot | None = None
        times: list[float] = []
        for cyc in rec.cycles():
            results = [run.step(cyc, path) for run in runs]
            times.append(cyc.time_s)
            if cyc.truth is not None:
                truth.add(cyc.index, cyc.time_s, cyc.truth, runs, results, gate)
            for i, j in pairs:
                a, b = results[i].targets, results[j].targets
                agree[(i, j)].append(agreement_cycle(a.range, a.azimuth, b.range, b.azimuth, gate))
            if images and (plot_cycle is None or cyc.index == plot_cycle):
                snapshot = _snapshot(cyc, [run.pipeline for run in runs], results)
            if on_cycle is not None:
                on_cycle(len(times), rec.num_cycles)
    if not times:
        raise RecordingError(f"{path}: the recording has no ADC cycles to compare")
    if images and snapshot is None:
        raise UsageError(f"--plot-cycle = {plot_cycle}: no cycle with that index in {path}")
    return Comparison(
        recording=str(path),
        cycles=len(times),
        has_truth=truth.seen,
        gate=gate,
        range_resolution_m=radar.range_resolution_m,
        runs=_results(runs, len(times), truth.seen, radar.range_resolution_m),
        agreements=tuple(agreement(names[i], names[j], agree[(i, j)]) for i, j in pairs),
        truth_tracks={k: (np.asarray(v[0]), np.asarray(v[1])) for k, v in truth.tracks.items()},
        truth_times={k: np.asarray(v, dtype=np.float64) for k, v in truth.times.items()},
        snapshot=snapshot,
        time_span_s=(times[0], times[-1]),
    )


@dataclass
class _Run:
    """One pipeline over the recording: its state, time and what it gathers per cycle."""

    pipeline: Any
    state: Any
    scorer: TrackScorer
    seconds: float = 0.0
    targets: int = 0
    evals: list[CycleEvaluation] = field(default_factory=list)
    x_m: list[NDArray[np.float64]] = field(default_factory=list)
    y_m: list[NDArray[np.float64]] = field(default_factory=list)
    time_s: list[NDArray[np.float64]] = field(default_factory=list)
    tracks: list[TrackList] = field(default_factory=list)

    def step(self, cyc: Any, path: str | Path) -> Any:
        """Run one cycle (timed) and keep its targets and confirmed tracks."""
        t0 = time.perf_counter()
        try:
            res, self.state = self.pipeline.step(cyc.index, cyc.time_s, cyc.adc, self.state)
        except RadarcliError as err:
            where = f"{path}: cycle {cyc.index}: pipeline {self.pipeline.config.name!r}"
            raise with_context(err, where) from None
        self.seconds += time.perf_counter() - t0
        self.targets += len(res.targets)
        self.x_m.append(res.targets.x)
        self.y_m.append(res.targets.y)
        self.time_s.append(np.full(len(res.targets), cyc.time_s))
        self.tracks.append(res.tracks.confirmed())
        return res

    def result(
        self, cycles: int, range_resolution_m: float, common: list[NDArray[np.bool_]] | None
    ) -> PipelineRun:
        """The run's products; ``common`` (None: no ground truth) the object-cycles that
        every pipeline detected (:func:`~radarcli.compare.metrics.detected_by_all`)."""
        config = self.pipeline.config
        has_truth = common is not None
        return PipelineRun(
            config=config,
            cycles=cycles,
            targets=self.targets,
            seconds=self.seconds,
            truth=truth_metrics(self.evals, range_resolution_m, common) if has_truth else None,
            target_x_m=np.concatenate(self.x_m).astype(np.float64),
            target_y_m=np.concatenate(self.y_m).astype(np.float64),
            tracking=self.scorer.result()
            if has_truth and config.tracking.tracker != "none"
            else None,
            tracks=TrackList.concatenate(self.tracks),
            target_time_s=np.concatenate(self.time_s).astype(np.float64),
        )


def _results(
    runs: list[_Run], cycles: int, has_truth: bool, range_resolution_m: float
) -> tuple[PipelineRun, ...]:
    common = detected_by_all([run.evals for run in runs]) if has_truth else None
    return tuple(run.result(cycles, range_resolution_m, common) for run in runs)


def _runs(
    radar: Any, configs: Sequence[PipelineConfig], images: bool, gate: Gate, path: str | Path
) -> list[_Run]:
    from radarcli.pipeline import Pipeline

    pipes = [Pipeline.for_recording(radar, c, str(path), image=images) for c in configs]
    return [_Run(p, p.initial_state(), TrackScorer(gate)) for p in pipes]


@dataclass
class _TruthLog:
    """The ground truth seen so far: each object's positions and their times; every
    pipeline's targets and tracks scored against it cycle by cycle."""

    seen: bool = False
    tracks: dict[str, tuple[list[float], list[float]]] = field(default_factory=dict)
    times: dict[str, list[float]] = field(default_factory=dict)

    def add(
        self,
        index: int,
        time_s: float,
        truth: Any,
        runs: list[_Run],
        results: list[Any],
        gate: Gate,
    ) -> None:
        self.seen = True
        ids = [o.object_id for o in truth]
        tr = [o.range_m for o in truth]
        ta = [o.azimuth_deg for o in truth]
        tv = [o.radial_velocity_mps for o in truth]
        for o in truth:
            tx, ty = self.tracks.setdefault(o.object_id, ([], []))
            tx.append(o.x_m)
            ty.append(o.y_m)
            self.times.setdefault(o.object_id, []).append(time_s)
        tx_m, ty_m = [o.x_m for o in truth], [o.y_m for o in truth]
        for run, res in zip(runs, results, strict=True):
            run.scorer.add(ids, time_s, tx_m, ty_m, tr, ta, res.tracks)
            t = res.targets
            run.evals.append(
                evaluate_cycle(
                    index,
                    ids,
                    tr,
                    ta,
                    t.range,
                    t.azimuth,
                    gate,
                    truth_radial_velocity_mps=tv,
                    target_radial_velocity_mps=t.radial_velocity,
                )
            )


def _snapshot(cyc: Any, pipes: list[Any], results: list[Any]) -> PlotSnapshot:
    """What the pictures of cycle ``cyc`` need from every pipeline's result."""
    truth = cyc.truth
    return PlotSnapshot(
        index=cyc.index,
        time_s=cyc.time_s,
        range_m=pipes[0].range_m,
        azimuth_deg={p.config.name: p.azimuth_deg for p in pipes},
        image_db={
            p.config.name: r.image_db
            for p, r in zip(pipes, results, strict=True)
            if r.image_db is not None
        },
        targets={
            p.config.name: (r.targets.range, r.targets.azimuth)
            for p, r in zip(pipes, results, strict=True)
        },
        truth=None
        if truth is None
        else tuple((o.object_id, o.range_m, o.azimuth_deg) for o in truth),
    )
