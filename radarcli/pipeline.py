"""The processing pipeline: range FFT, CFAR, covariance, time averaging, DOA.

:class:`Pipeline` is built once for a radar and a pipeline configuration
(it precomputes the angle grid, steering vectors and the DOA plan) and then
called cycle by cycle (:meth:`Pipeline.step`) or on a block of consecutive
cycles (:meth:`Pipeline.step_block`, the same numbers bit for bit with the
per-call cost shared). The time-averaging state is an explicit value,
:class:`PipelineState`, passed in and returned, so processing a recording in
two pieces with the state carried across equals processing it whole.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli import dsp
from radarcli.detector import BinDetections, Detector, DetectorState
from radarcli.dsp.cluster import cluster_labels, representatives
from radarcli.dsp.detection import weight_power_sum
from radarcli.dsp.steering import steering_pinv, wave_steering
from radarcli.errors import ConfigError, DspError, RadarcliError, RecordingError, with_context
from radarcli.options import Warmup
from radarcli.pipeline_config import GRID_FREE_METHODS, PipelineConfig
from radarcli.products import CycleResult, TargetList, TrackList
from radarcli.radar import RadarConfig
from radarcli.tracker import Tracker, TrackerState
from radarcli.velocity import VelocityBlock, VelocityEstimator, VelocityState

#: Working memory of one block of cycles in :meth:`Pipeline.step_block` (bytes).
BLOCK_BYTES = 64 * 1024 * 1024


@dataclass(frozen=True)
class PipelineState:
    """What carries from one cycle to the next.

    Attributes
    ----------
    covariance : (bins, M, M) float64 (unitary) or complex128, or None
        The time-averaged covariance of every range bin (eq. 23); None at the
        start or after a reset.
    last_index, last_time_s : the previous cycle's index and time (s).
    cycles_averaged : cycles folded into ``covariance`` since the last reset.
    resets : number of resets (gaps) so far.
    detection : the detection stage's own time average (:class:`DetectorState`).
    velocity : the velocity stage's averaged lag-one covariance (:class:`VelocityState`).
    tracking : the tracker's tracks (:class:`~radarcli.tracker.TrackerState`).
    """

    covariance: NDArray[np.generic] | None = None
    last_index: int | None = None
    last_time_s: float | None = None
    cycles_averaged: int = 0
    resets: int = 0
    detection: DetectorState = field(default_factory=DetectorState)
    velocity: VelocityState = field(default_factory=VelocityState)
    tracking: TrackerState = field(default_factory=TrackerState)


@dataclass(frozen=True)
class _Waves:
    """The targets of a block before clustering: parallel (W,) arrays, cycle-major."""

    cycle: NDArray[np.int64]
    range_m: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]
    power_db: NDArray[np.float64]
    snr_db: NDArray[np.float64]
    velocity_mps: NDArray[np.float64]
    now_power: NDArray[np.float64]


@dataclass(frozen=True)
class _Candidates:
    """A block's detections (D,) and the candidate bins (C,) that get a DOA.

    ``cand``: row keys ``cycle * bins + bin`` into the block's covariances;
    ``parent``: each candidate's nearest detection of its cycle; ``det_pos``:
    each detection's candidate row; ``is_det``: the candidate is a detected bin.
    """

    det_row: NDArray[np.int64]
    det_bin: NDArray[np.int64]
    det_noise: NDArray[np.float64]
    det_beam: NDArray[np.int64]
    cand: NDArray[np.int64]
    cand_row: NDArray[np.int64]
    cand_bin: NDArray[np.int64]
    parent: NDArray[np.int64]
    det_pos: NDArray[np.int64]
    is_det: NDArray[np.bool_]


def warmup_snapshots(
    n_per_cycle: float, alpha: float, cycles: int, warmup: Warmup = "first-cycle"
) -> float:
    """Effective snapshots of the eq. 23 average after ``cycles`` cycles since a reset.

    ``"first-cycle"``: the average starts from the first cycle's covariance, so
    its weights are ``alpha**(c-1)`` for the first cycle and ``(1 - alpha)
    alpha**(c-j)`` for cycle ``j >= 2``. ``"normalized"``: the weights are
    ``alpha**(c-j)`` over their sum. The effective count is ``n / sum(w**2)``
    (Kish), which grows from ``n`` to ``n (1 + alpha) / (1 - alpha)``; for the
    normalized weights it is ``n (1 + alpha)(1 - alpha^c) / ((1 - alpha)(1 + alpha^c))``.
    MDL/AIC given the steady-state count during warm-up would over-estimate the
    number of waves.
    """
    if alpha == 0 or cycles < 1:
        return float(n_per_cycle)
    if warmup == "normalized":
        a_c = alpha**cycles
        return float(n_per_cycle * (1 + alpha) * (1 - a_c) / ((1 - alpha) * (1 + a_c)))
    return float(n_per_cycle / weight_power_sum(alpha, cycles, 2))


def _cycle_results(
    idx: list[int],
    tim: list[float],
    times_ns: Sequence[int] | None,
    image_db: NDArray[np.float32] | None,
    waves: NDArray[np.int64] | None,
    per_cycle: tuple[list[Any], ...],
) -> list[CycleResult]:
    """One :class:`CycleResult` per cycle of a block: its index and times, its row of the
    block's image and waves (None without image), and ``per_cycle``: the lists of targets,
    detected bins, waves per detected bin, resets, tracks and cycles averaged."""
    return [
        CycleResult(
            index=idx[j],
            time_s=tim[j],
            image_db=None if image_db is None else image_db[j],
            targets=targets,
            detected_bins=bins,
            num_sources=sources,
            reset=reset,
            tracks=tracks,
            image_waves=None if waves is None else waves[j],
            cycles_averaged=averaged,
            time_ns=None if times_ns is None else int(times_ns[j]),
        )
        for j, (targets, bins, sources, reset, tracks, averaged) in enumerate(
            zip(*per_cycle, strict=True)
        )
    ]


def _with_track_ids(targets: TargetList, tracks: TrackList) -> TargetList:
    """``targets`` with the id of the track each was assigned to (-1: none)."""
    ids = np.full(len(targets), -1, dtype=np.int64)
    hit = tracks.target_index >= 0
    ids[tracks.target_index[hit]] = tracks.track_id[hit]
    return dataclasses.replace(targets, track_id=ids)


def _parabolic_offset(
    y_m1: NDArray[np.float64], y0: NDArray[np.float64], y_p1: NDArray[np.float64]
) -> NDArray[np.float64]:
    den = y_m1 - 2.0 * y0 + y_p1
    with np.errstate(divide="ignore", invalid="ignore"):
        off = np.where(den < 0, 0.5 * (y_m1 - y_p1) / den, 0.0)
    return np.clip(off, -0.5, 0.5)


class Pipeline:
    """A configured pipeline for one radar.

    Parameters
    ----------
    radar : RadarConfig
    config : PipelineConfig
    image : bool
        Compute the full radar image (spectrum of every range bin). When False,
        only the detected bins get a DOA estimate; the time average is still
        kept for every bin, so targets are the same either way.
    """

    @classmethod
    def for_recording(
        cls, radar: RadarConfig, config: PipelineConfig, recording: str, *, image: bool = True
    ) -> Pipeline:
        """The pipeline for the radar of the file ``recording``, named in its errors.

        A configuration this radar rules out is the configuration's error: the message
        names its TOML file first, then the recording (:meth:`PipelineConfig.check_for_radar`).
        Any other error in building it is prefixed with the recording.
        """
        config.check_for_radar(radar, recording)
        try:
            return cls(radar, config, image=image)
        except RadarcliError as err:
            raise with_context(err, recording) from None

    def __init__(self, radar: RadarConfig, config: PipelineConfig, *, image: bool = True) -> None:
        config.check_for_radar(radar)  # again after for_recording: microseconds, once a job
        config = config.for_radar(
            radar.azimuth_limit_deg, array_model_error_db=radar.array_model_error_db
        )
        self.radar = radar
        #: The configuration resolved for this radar (azimuth grid, order-rule floor).
        self.config = config
        self.image = image
        self.num_bins = radar.num_range_bins
        self.range_m = dsp.range_axis_m(self.num_bins, radar.range_resolution_m)
        az_lo, az_hi = config.azimuth_limits_deg()
        self.azimuth_deg = np.linspace(az_lo, az_hi, config.num_azimuths)
        self.array_size = config.spatial_smoothing or radar.num_channels
        subarrays = (
            radar.num_channels - config.spatial_smoothing + 1 if config.spatial_smoothing else 1
        )
        n = radar.chirps_per_cycle
        self._snapshots_per_cycle = subarrays * dsp.effective_snapshots(n, unitary=config.unitary)
        # Steady state, the limit of warmup_snapshots.
        self.snapshots_effective = subarrays * dsp.effective_snapshots(
            n, unitary=config.unitary, alpha=config.alpha
        )
        # the image's spectrum: MUSIC for the grid-free methods (their targets: _directions)
        spectrum: dsp.Method = "music"
        if config.method == "bf" or config.method == "capon":
            spectrum = config.method
        try:
            self.plan = dsp.DoaPlan(
                self.array_size,
                self.azimuth_deg,
                radar.element_spacing_wavelengths,
                unitary=config.unitary,
                method=spectrum,
                sources=config.sources,
                snapshots_effective=self.snapshots_effective,
                model_error_db=config.model_error_db,
            )
        except DspError as err:
            raise ConfigError(f"pipeline {config.name!r}: {err}") from None
        # Effective snapshots during warm-up, by cycles averaged (see warmup_snapshots).
        self._warmup_cache: dict[int, float] = {}
        self.first_bin = int(np.ceil(config.detection.min_range_m / radar.range_resolution_m))
        self.detector = Detector(radar, config, az_lo, az_hi, self.first_bin)
        self.velocity = VelocityEstimator(radar, config.detection.velocity_alpha)
        self.tracker = Tracker(config.tracking, velocity_measured=radar.chirps_per_cycle >= 2)
        #: Half the null-to-null width of a detection beam, in sin(azimuth).
        self._half_lobe_u = 1.0 / (radar.num_channels * radar.element_spacing_wavelengths)
        #: Memory of the time averages (s): a moving object's trail in them is merged with it.
        memory = max(config.alpha, config.detection.alpha)
        self.trail_s = (
            config.detection.cluster_trail_time_constants * radar.cycle_period_s / (1 - memory)
        )
        #: (N, K, S) of one ADC cycle.
        self.adc_shape = (radar.chirps_per_cycle, radar.num_channels, radar.samples_per_chirp)
        #: Cycles per :meth:`step_block` call in :func:`radarcli.process.run_pipeline`:
        #: enough to share numpy's per-call cost over the block (the gain flattens
        #: beyond about 16 cycles with images; without them the arrays are small),
        #: at most 16 with images and 64 without, and no more than fit in
        #: ``BLOCK_BYTES`` of working arrays (a TI frame of 128 chirps x 8 channels
        #: x 512 samples is a block of one or two cycles).
        self.block_cycles = max(1, min(16 if image else 64, BLOCK_BYTES // self.bytes_per_cycle()))

    def bytes_per_cycle(self) -> int:
        """Working memory of one cycle in :meth:`step_block` (an upper estimate, bytes).

        ADC samples and the range cube with their temporaries (complex128),
        covariances and their average, and with images the spectrum (float64,
        plus the float32 image).
        """
        n, k, s = self.adc_shape
        m = self.array_size
        adc = 4 * n * k * s * 16
        cov = 4 * self.num_bins * m * m * 16
        image = 3 * self.num_bins * self.azimuth_deg.size * 8 if self.image else 0
        return adc + cov + image

    def snapshots_for(self, cycles_averaged: NDArray[np.int64]) -> NDArray[np.float64] | None:
        """Effective snapshots for the order rule per cycle, from the cycles averaged so far.

        None when the plan's own count applies to every cycle (a fixed number of
        waves, or no time averaging); cycles past the warm-up (within 1 % of the
        steady state) get the steady-state count.
        """
        if not isinstance(self.config.sources, str) or self.config.alpha == 0:
            return None
        steady = self.snapshots_effective
        out = np.empty(len(cycles_averaged))
        for j, c in enumerate(np.asarray(cycles_averaged).tolist()):
            n = self._warmup_cache.get(c)
            if n is None:
                n = warmup_snapshots(
                    self._snapshots_per_cycle, self.config.alpha, c, self.config.warmup
                )
                n = steady if n >= 0.99 * steady else n
                self._warmup_cache[c] = n
            out[j] = n
        return out

    # ---- state -----------------------------------------------------------
    def initial_state(self) -> PipelineState:
        return PipelineState()

    def _needs_reset(
        self,
        averaging: bool,
        last_index: int | None,
        last_time_s: float | None,
        index: int,
        time_s: float,
    ) -> bool:
        """Whether a running average restarts at cycle ``index`` (index jump or time gap)."""
        if not averaging or last_index is None or last_time_s is None:
            return False
        if index != last_index + 1:
            return True
        return dsp.should_reset(
            last_time_s,
            time_s,
            self.radar.cycle_period_s,
            max_gap_factor=self.config.reset_gap_factor,
        )

    # ---- cycles --------------------------------------------------------
    def _check_adc(self, adc: NDArray[np.generic], block: bool) -> None:
        expected = self.adc_shape
        shape = adc.shape[1:] if block else adc.shape
        if adc.ndim != len(expected) + int(block) or shape != expected:
            raise RecordingError(
                f"ADC cycle shape {shape} does not match the radar config {expected}"
            )

    def _covariance(
        self, adc: NDArray[np.generic]
    ) -> tuple[NDArray[np.complexfloating], NDArray[np.generic]]:
        """Range cubes (B, N, K, bins) and covariances (B, bins, M, M) of a block of cycles."""
        cube = dsp.range_fft(
            adc,
            window=self.config.window,
            adc_kind=self.radar.adc_kind,
            remove_dc=self.config.remove_dc,
        )
        b, n, k, nb = cube.shape
        if self.config.unitary and not self.config.spatial_smoothing:
            return cube, dsp.unitary_cube_covariance(cube)  # eq. 22 in real arithmetic
        # Snapshots (B * bins, K, N): bin-major, then channels, then chirps.
        x = np.ascontiguousarray(cube.transpose(0, 3, 2, 1)).reshape(b * nb, k, n)
        r: NDArray[np.generic] = dsp.sample_covariance(x)
        if self.config.spatial_smoothing:
            r = dsp.spatial_smoothing(r, self.config.spatial_smoothing, forward_backward=False)
        if self.config.unitary:
            r = dsp.unitary_covariance(r)
        return cube, r.reshape(b, nb, *r.shape[1:])

    def covariance(
        self, adc: NDArray[np.generic]
    ) -> tuple[NDArray[np.complexfloating], NDArray[np.generic]]:
        """Range cube (N, K, bins) and this cycle's covariance (bins, M, M) per the pipeline."""
        adc = np.asarray(adc)
        self._check_adc(adc, block=False)
        cube, r = self._covariance(adc[None])
        return cube[0], r[0]

    def step(
        self,
        index: int,
        time_s: float,
        adc: NDArray[np.generic],
        state: PipelineState,
        time_ns: int | None = None,
    ) -> tuple[CycleResult, PipelineState]:
        """Process one ADC cycle (N, K, S) and return its products and the new state."""
        adc = np.asarray(adc)
        self._check_adc(adc, block=False)
        times_ns = None if time_ns is None else [time_ns]
        results, states = self.step_block([index], [time_s], adc[None], state, times_ns)
        return results[0], states[0]

    def step_block(
        self,
        indices: Any,
        times_s: Any,
        adc: NDArray[np.generic],
        state: PipelineState,
        times_ns: Sequence[int] | None = None,
    ) -> tuple[list[CycleResult], list[PipelineState]]:
        """Process consecutive cycles at once: the same products as :meth:`step` cycle by cycle.

        Parameters
        ----------
        indices, times_s : (B,) cycle indices and times (s), in recording order.
        adc : (B, N, K, S) the cycles' ADC samples.
        state : the state before the first of them.
        times_ns : (B,) the same times as exact log times (ns), carried to the results'
            ``time_ns`` (the outputs' timestamps; ``times_s``, the float, is what the
            stages use: gaps, the tracker's steps); None: none known.

        Returns
        -------
        results : one :class:`CycleResult` per cycle.
        states : the state after each cycle (the last one carries on).

        Every range bin of every cycle is computed on its own (batching only
        shares the per-call cost), so any split of a recording into blocks gives
        the same numbers; the time average is the only link between cycles.
        """
        idx, tim, adc = self._block_inputs(indices, times_s, adc, times_ns)
        if not idx:
            return [], []
        cube, r_new = self._covariance(adc)
        B = len(idx)
        # Time averaging (eq. 23): resets first (a gap or a jump in the cycle
        # index restarts the average), then the recursion over the block.
        fresh, det_fresh, averaged, resets = self._restarts(state, idx, tim)
        r = self._time_average(state, r_new, fresh, averaged)
        # The cycle's own covariance gives the beam maps unless it is spatially smoothed.
        own = None if self.config.spatial_smoothing else r_new
        dets, det_states, beam_maps = self.detector.step_block(
            cube, det_fresh, state.detection, own
        )
        lag, vel_states = self.velocity.step_block(cube, det_fresh, state.velocity)
        snaps = self.snapshots_for(np.array(averaged))

        r_rows = r.reshape(B * self.num_bins, *r.shape[2:])
        analysed, image_db = self._image(r_rows, snaps, B) if self.image else (None, None)
        targets, num_sources = self._targets(
            idx, tim, r_rows, cube, lag, beam_maps, dets, snaps, analysed
        )
        tracks, trk_states = self.tracker.step_block(
            targets, tim, state.tracking, resets=resets, indices=idx
        )
        targets = [_with_track_ids(t, tr) for t, tr in zip(targets, tracks, strict=True)]
        states = self._states_after(
            state, r if self.config.alpha > 0 else None, idx, tim, averaged, resets,
            (det_states, vel_states, trk_states),
        )  # fmt: skip
        waves = None if analysed is None else np.asarray(analysed[1]).reshape(B, self.num_bins)
        per_cycle = (targets, [d.bins for d in dets], num_sources, resets, tracks, averaged)
        return _cycle_results(idx, tim, times_ns, image_db, waves, per_cycle), states

    def _time_average(
        self,
        state: PipelineState,
        r_new: NDArray[Any],
        fresh: list[bool],
        averaged: list[int],
    ) -> NDArray[Any]:
        """The block's covariances averaged over time (eq. 23, restarted where ``fresh``);
        the cycles' own ``r_new`` without time averaging (alpha 0)."""
        alpha = self.config.alpha
        if not alpha > 0:
            return r_new
        counts = averaged if self.config.warmup == "normalized" else None
        out: NDArray[Any] = dsp.time_average_block(
            state.covariance, r_new, alpha, fresh, cycles=counts
        )
        return out

    @staticmethod
    def _states_after(
        state: PipelineState,
        r: NDArray[Any] | None,
        idx: list[int],
        tim: list[float],
        averaged: list[int],
        resets: list[bool],
        stage_states: tuple[list[DetectorState], list[VelocityState], list[TrackerState]],
    ) -> list[PipelineState]:
        """The pipeline state after each cycle of a block: its averaged covariance
        ``r[j]`` (None without time averaging), counters and each stage's state."""
        states: list[PipelineState] = []
        total_resets = state.resets
        for j, (det, vel, trk) in enumerate(zip(*stage_states, strict=True)):
            total_resets += resets[j]
            states.append(
                PipelineState(
                    covariance=None if r is None else r[j],
                    last_index=idx[j],
                    last_time_s=tim[j],
                    cycles_averaged=averaged[j],
                    resets=total_resets,
                    detection=det,
                    velocity=vel,
                    tracking=trk,
                )
            )
        return states

    def _block_inputs(
        self,
        indices: Any,
        times_s: Any,
        adc: NDArray[np.generic],
        times_ns: Sequence[int] | None = None,
    ) -> tuple[list[int], list[float], NDArray[np.generic]]:
        """A block's indices and times as lists and its ADC array, checked against each other
        (``times_ns``, when given: one per cycle, each ``times_s`` within 1 us of it)."""
        idx = [int(i) for i in np.asarray(indices).reshape(-1)]
        tim = [float(t) for t in np.asarray(times_s, dtype=np.float64).reshape(-1)]
        adc = np.asarray(adc)
        self._check_adc(adc, block=True)
        if not len(idx) == len(tim) == adc.shape[0]:
            raise ValueError(
                f"{len(idx)} indices, {len(tim)} times and {adc.shape[0]} ADC cycles differ"
            )
        if times_ns is not None:
            if len(times_ns) != len(idx):
                raise ValueError(f"{len(idx)} indices and {len(times_ns)} times_ns differ")
            for t, ns in zip(tim, times_ns, strict=True):
                if not abs(t - ns / 1e9) <= 1e-6:  # the same time, in seconds and in ns
                    raise ValueError(f"time_s = {t!r} is not times_ns = {ns} (ns) / 1e9")
        return idx, tim, adc

    def _restarts(
        self, state: PipelineState, idx: list[int], tim: list[float]
    ) -> tuple[list[bool], list[bool], list[int], list[bool]]:
        """Per cycle of a block: the pipeline's average restarts (``fresh``), the detection
        stage's does (``det_fresh``), cycles in the pipeline's average, and resets (gaps
        that restarted a running pipeline average)."""
        alpha = self.config.alpha
        resets: list[bool] = []
        fresh: list[bool] = []
        det_fresh: list[bool] = []
        averaged: list[int] = []
        averaging, count = state.covariance is not None, state.cycles_averaged
        last_index, last_time_s = state.last_index, state.last_time_s
        for j in range(len(idx)):
            gap = self._needs_reset(True, last_index, last_time_s, idx[j], tim[j])
            reset = gap and averaging
            fresh.append(reset or not averaging)
            det_fresh.append(gap or (j == 0 and state.detection.average is None))
            count = 1 if fresh[-1] else count + 1
            averaged.append(count)
            resets.append(reset)
            averaging, last_index, last_time_s = alpha > 0, idx[j], tim[j]
        return fresh, det_fresh, averaged, resets

    def _image(
        self, r_rows: NDArray[Any], snaps: NDArray[np.float64] | None, cycles: int
    ) -> tuple[tuple[Any, ...], NDArray[np.float32]]:
        """The plan's analysis of every bin and the radar image (cycles, bins, A) in dB."""
        nb = self.num_bins
        rows_snaps = None if snaps is None else np.repeat(snaps, nb)
        analysed = self.plan.analyse(r_rows, snapshots_effective=rows_snaps)
        p32 = np.maximum(analysed[0], 1e-30).astype(np.float32, copy=False)  # fresh array
        image_db = np.log10(p32, out=p32)
        image_db *= np.float32(10.0)
        return analysed, image_db.reshape(cycles, nb, -1)

    def _targets(
        self,
        index: list[int],
        time_s: list[float],
        r: NDArray[np.generic],
        cube: NDArray[np.complexfloating],
        lag: VelocityBlock,
        beam_maps: NDArray[np.float64],
        dets: list[BinDetections],
        snaps: NDArray[np.float64] | None,
        analysed: tuple[Any, ...] | None,
    ) -> tuple[list[TargetList], list[NDArray[np.int64]]]:
        """Waves of the detected bins (and their neighbours) as targets, per cycle.

        ``r``: (B * bins, M, M) averaged covariances, cycle-major; ``cube``:
        (B, N, K, bins) range cubes; ``lag``: the velocity stage's block (its
        averaged lag covariances); ``beam_maps``: (B, J, bins) this cycle's
        detection beam maps; ``dets``: each cycle's detections; ``analysed``:
        the output of ``plan.analyse`` for all of ``r`` when the image was computed.

        An object between two range bins leaks into both, and two objects a
        bin apart share a detection; so the DOA runs on each detected bin and
        its ``neighbour_bins`` neighbours, and a wave seen in adjacent bins at
        (almost) the same azimuth counts once, the strongest copy kept.
        """
        B = len(dets)
        counts = [len(d) for d in dets]
        if sum(counts) == 0:
            return [TargetList.empty() for _ in range(B)], [
                np.zeros(0, dtype=np.int64) for _ in range(B)
            ]
        cd = self._candidates(dets)
        rc = r[cd.cand]
        az, num_src, ev = self._candidate_doa(rc, cd, snaps, analysed)
        cand_range = self._sub_bin_ranges(cd, beam_maps)
        powers = self._source_powers(rc, az, ev)
        noise = cd.det_noise[cd.parent]
        rows, cols = self._select_waves(rc, cd, az, powers, noise)
        vel = self.velocity.velocities(
            cube, lag, cd.cand_row[rows], cd.cand_bin[rows], az[rows], cols, noise[rows]
        )
        pw = powers[rows, cols]
        with np.errstate(divide="ignore"):
            p_db = 10.0 * np.log10(np.maximum(pw, 1e-30))
            snr_db = 10.0 * np.log10(np.maximum(pw, 1e-30) / noise[rows])
        azv = az[rows, cols].astype(np.float64)
        waves = _Waves(
            cycle=cd.cand_row[rows],
            range_m=cand_range[rows],
            azimuth_deg=azv,
            power_db=p_db,
            snr_db=snr_db,
            velocity_mps=vel,
            now_power=self._map_power(beam_maps, cd.cand_row[rows], cd.cand_bin[rows], azv),
        )
        det_bounds = np.concatenate(([0], np.cumsum(counts)))
        src_det = num_src[cd.det_pos]
        targets = self._objects(waves, index, time_s)
        sources = [src_det[det_bounds[j] : det_bounds[j + 1]] for j in range(B)]
        return targets, sources

    def _candidates(self, dets: list[BinDetections]) -> _Candidates:
        """The bins that get a DOA: each detected bin and its ``neighbour_bins`` neighbours."""
        nbins = self.num_bins
        counts = [len(d) for d in dets]
        n_det = sum(counts)
        det_row = np.repeat(np.arange(len(dets)), counts)
        det_bin = np.concatenate([d.bins for d in dets]).astype(np.int64)
        det_key = det_row * nbins + det_bin  # increasing: cycles in order, bins sorted
        nb = self.config.detection.neighbour_bins
        offsets = np.arange(-nb, nb + 1)
        near = np.clip(det_bin[:, None] + offsets[None, :], 0, nbins - 1)
        cand = np.unique(det_row[:, None] * nbins + near)  # row keys into r
        cand_row, cand_bin = np.divmod(cand, nbins)
        # Each candidate bin belongs to its nearest detection of the same cycle
        # (the lower one on a tie).
        pos = np.searchsorted(det_key, cand)
        left, right = np.clip(pos - 1, 0, n_det - 1), np.clip(pos, 0, n_det - 1)
        far = 2 * nbins
        d_left = np.where((pos > 0) & (det_row[left] == cand_row), cand_bin - det_bin[left], far)
        d_right = np.where(
            (pos < n_det) & (det_row[right] == cand_row), det_bin[right] - cand_bin, far
        )
        det_pos = np.searchsorted(cand, det_key)  # each detection's row in cand
        is_det = np.zeros(cand.size, dtype=bool)
        is_det[det_pos] = True
        return _Candidates(
            det_row=det_row,
            det_bin=det_bin,
            det_noise=np.concatenate([d.noise for d in dets]),
            det_beam=np.concatenate([d.beams for d in dets]).astype(np.int64),
            cand=cand,
            cand_row=cand_row,
            cand_bin=cand_bin,
            parent=np.where(d_left <= d_right, left, right),
            det_pos=det_pos,
            is_det=is_det,
        )

    def _candidate_doa(
        self,
        rc: NDArray[np.generic],
        cd: _Candidates,
        snaps: NDArray[np.float64] | None,
        analysed: tuple[Any, ...] | None,
    ) -> tuple[NDArray[np.floating[Any]], NDArray[np.int64], NDArray[np.float64] | None]:
        """Wave azimuths (C, Lmax), NaN-padded, waves per candidate bin (C,), and the
        bins' ascending float64 eigenvalues (C, M) when the DOA computed them.

        The spectrum's refined peaks, or for ``esprit`` / ``root-music`` the
        grid-free directions (inside the azimuth grid) with the same L. A
        detected bin holds at least one wave even when the order rule says 0.
        """
        plan = self.plan
        lmax = max(plan.max_sources, 1)
        if analysed is not None:
            P, L, c, ev = analysed
            P, c, num_src = P[cd.cand], c[cd.cand], L[cd.cand]
            ev = None if ev is None else ev[cd.cand]
        else:
            n_cand = None if snaps is None else snaps[cd.cand_row]
            P, num_src, c, ev = plan.analyse(rc, snapshots_effective=n_cand)
        num_src = np.asarray(num_src, dtype=np.int64)
        az = self._directions(rc, P, c, num_src, lmax)
        need = cd.is_det & (np.isnan(az[:, 0]) if az.shape[1] else True)
        if np.any(need):
            rn = rc[need]
            P1, _, c1, _ = plan.analyse(rn, num_sources=1)
            az1 = self._directions(rn, P1, c1, np.ones(len(rn), dtype=np.int64), 1)
            if az.shape[1] == 0:
                az = np.full((cd.cand.size, 1), np.nan)
            az[need, 0] = az1[:, 0]
            num_src = np.where(need, 1, num_src)
        if ev is not None and ev.dtype != np.float64:
            ev = None  # only double-precision eigenvalues give the noise level
        return az, num_src, ev

    def _directions(
        self,
        rc: NDArray[np.generic],
        P: NDArray[Any],
        c: NDArray[Any],
        num_src: NDArray[np.int64],
        lmax: int,
    ) -> NDArray[np.floating[Any]]:
        """(C, lmax) wave azimuths of bins with covariances ``rc`` and their plan analysis."""
        method = self.config.method
        if method not in GRID_FREE_METHODS:
            return self.plan.peaks(P, c, num_src, lmax)[0]
        d = self.plan.spacing_wavelengths
        if method == "esprit":
            az = dsp.esprit(rc, num_src, d, max_sources=lmax)
        else:
            az = dsp.root_music(c, num_src, d, max_sources=lmax)
        grid = self.azimuth_deg
        with np.errstate(invalid="ignore"):
            outside = (az < grid[0]) | (az > grid[-1])
        return np.where(outside, np.nan, az)

    def _sub_bin_ranges(
        self, cd: _Candidates, beam_maps: NDArray[np.float64]
    ) -> NDArray[np.float64]:
        """Range (m) of each candidate bin; a detected bin's refined by a parabola through
        the log power of this cycle's beam map in the detection's beam."""
        res = self.radar.range_resolution_m
        around = np.clip(cd.det_bin[:, None] + np.array([-1, 0, 1]), 0, self.num_bins - 1)
        lp = np.log(
            np.maximum(beam_maps[cd.det_row[:, None], cd.det_beam[:, None], around], 1e-300)
        )
        frac = _parabolic_offset(lp[:, 0], lp[:, 1], lp[:, 2])
        cand_range = cd.cand_bin.astype(np.float64) * res
        cand_range[cd.det_pos] = (cd.det_bin + frac) * res
        return cand_range

    def _select_waves(
        self,
        rc: NDArray[np.generic],
        cd: _Candidates,
        az: NDArray[np.floating[Any]],
        powers: NDArray[np.float64],
        noise: NDArray[np.float64],
    ) -> tuple[NDArray[np.int64], NDArray[np.int64]]:
        """(row, column) of the waves that become targets, by cycle, bin and azimuth.

        A wave needs ``min_wave_snr_db``, except the strongest of a detected bin
        inside the main lobe of the beam that detected it (the detection already
        found an object there; elsewhere it is not that object, e.g. the DOA of one
        cycle's noise where the detection came from the time average). Per cycle
        the waves of detected bins go first, strongest first; a wave more than
        ``wave_dynamic_range_db`` below its detection's strongest, or a copy of a
        kept wave in an adjacent bin (the time-averaged covariance of the bin a
        moving object just left can hold more of its power than the bin it is in),
        is dropped.
        """
        det_cfg = self.config.detection
        with np.errstate(divide="ignore", invalid="ignore"):
            wave_snr_db = 10.0 * np.log10(powers / noise[:, None])
            power_db = 10.0 * np.log10(powers)
        ok = np.isfinite(az) & (wave_snr_db >= det_cfg.min_wave_snr_db)
        det_rows = np.flatnonzero(cd.is_det)
        if det_rows.size and az.shape[1]:
            finite = np.isfinite(powers[det_rows])
            best = np.argmax(np.where(finite, powers[det_rows], -np.inf), axis=1)
            has = finite[np.arange(det_rows.size), best]
            beam_deg = self.detector.beam_azimuth_deg[cd.det_beam[cd.parent[det_rows]]]
            best_deg = az[det_rows, best]
            with np.errstate(invalid="ignore"):
                lobe = np.abs(np.sin(np.deg2rad(best_deg)) - np.sin(np.deg2rad(beam_deg)))
                has &= lobe <= self._half_lobe_u
            ok[det_rows[has], best[has]] = True
        rows, cols = np.nonzero(ok)
        order = np.lexsort((-powers[rows, cols], ~cd.is_det[rows], cd.cand_row[rows]))
        rows, cols = rows[order], cols[order]
        own = self._peaks_here_all(
            rc, cd.cand_bin, az, rows, cols, cd.is_det, cd.det_pos[cd.parent]
        )
        keep: list[int] = []
        kept_az: dict[tuple[int, int], list[float]] = {}  # (cycle, bin): azimuths kept
        strongest: dict[int, float] = {}
        w_bin = cd.cand_bin[rows].tolist()
        w_az = az[rows, cols].tolist()
        w_db = power_db[rows, cols].tolist()
        w_parent = cd.parent[rows].tolist()
        w_cycle = cd.cand_row[rows].tolist()
        w_det = cd.is_det[rows].tolist()
        merge_deg = det_cfg.merge_azimuth_deg
        floor_db = det_cfg.wave_dynamic_range_db
        for i in range(rows.size):
            pi, c, b, a = w_parent[i], w_cycle[i], w_bin[i], w_az[i]
            if pi in strongest and w_db[i] < strongest[pi] - floor_db:
                continue
            dup = False
            for n in (b - 1, b, b + 1):  # most waves have no kept wave near: no generator
                kept = kept_az.get((c, n))
                if kept is not None and any(abs(k - a) < merge_deg for k in kept):
                    dup = True
                    break
            if not dup and not w_det[i]:
                dup = not own[i]
            if not dup:
                kept_az.setdefault((c, b), []).append(a)
                keep.append(i)
                strongest.setdefault(pi, w_db[i])
        keep.sort(key=lambda k: (w_cycle[k], w_bin[k], w_az[k]))
        sel = np.array(keep, dtype=np.int64)
        return rows[sel], cols[sel]

    def _objects(self, waves: _Waves, index: list[int], time_s: list[float]) -> list[TargetList]:
        """Each cycle's waves as targets, one per object (all cycles of a block in one pass).

        Of each cluster the wave strongest in this cycle's beam map near the
        cluster's leading edge is kept (:func:`radarcli.dsp.cluster.representatives`):
        the time-averaged covariance of a bin that a moving object has just
        left can give a stronger wave than the bin it is in now, and when its
        echo fades this cycle, its trail must not stand for it.
        """
        det_cfg = self.config.detection
        gap_m = det_cfg.cluster_range_bins * self.radar.range_resolution_m
        labels = cluster_labels(
            waves.range_m,
            waves.azimuth_deg,
            waves.velocity_mps,
            range_gap_m=gap_m,
            lateral_gap_m=det_cfg.cluster_lateral_m,
            velocity_gap_mps=det_cfg.cluster_velocity_mps,
            trail_s=self.trail_s,
            group=waves.cycle,
        )
        keep = representatives(
            labels,
            waves.range_m,
            waves.velocity_mps,
            waves.now_power,
            range_gap_m=gap_m,
            moving_mps=det_cfg.cluster_velocity_mps,
        )  # in the waves' order: by cycle, bin, then azimuth
        size = np.bincount(labels)[labels[keep]].astype(np.int64)
        rng, azv = waves.range_m[keep], waves.azimuth_deg[keep]
        rad = np.deg2rad(azv)
        x, y = rng * np.cos(rad), rng * np.sin(rad)
        bounds = np.searchsorted(waves.cycle[keep], np.arange(len(index) + 1))
        out = []
        for j, (lo, hi) in enumerate(itertools.pairwise(bounds)):
            k = keep[lo:hi]
            out.append(
                TargetList(
                    cycle=np.full(hi - lo, index[j], dtype=np.int64),
                    time=np.full(hi - lo, time_s[j], dtype=np.float64),
                    range=rng[lo:hi],
                    azimuth=azv[lo:hi],
                    x=x[lo:hi],
                    y=y[lo:hi],
                    power=waves.power_db[k],
                    snr=waves.snr_db[k],
                    radial_velocity=waves.velocity_mps[k],
                    cluster_size=size[lo:hi],
                    track_id=np.full(hi - lo, -1, dtype=np.int64),
                )
            )
        return out

    def _map_power(
        self,
        beam_maps: NDArray[np.float64],
        rows: NDArray[np.int64],
        bins: NDArray[np.int64],
        azimuth_deg: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """This cycle's beam-map power at each wave: its bin, the beam nearest its azimuth."""
        beams = self.detector.beam_azimuth_deg
        j = np.clip(np.searchsorted(beams, azimuth_deg), 1, max(1, beams.size - 1))
        if beams.size > 1:
            j = np.where(
                np.abs(beams[j - 1] - azimuth_deg) <= np.abs(beams[j] - azimuth_deg), j - 1, j
            )
        else:
            j = np.zeros_like(j)
        out: NDArray[np.float64] = beam_maps[rows, j, bins]
        return out

    def _peaks_here_all(
        self,
        r: NDArray[np.generic],
        cand_bin: NDArray[np.int64],
        az: NDArray[np.floating[Any]],
        rows: NDArray[np.int64],
        cols: NDArray[np.int64],
        is_det: NDArray[np.bool_],
        parent_row: NDArray[np.int64],
    ) -> list[bool]:
        """For each wave ``(rows[i], cols[i])`` of a neighbour bin: its own object along range?

        Its least-squares power (jointly with the other waves of each bin, as
        already estimated, NaN-padded in ``az``) must be at least as large in
        the neighbour bin as in the detected bin (candidate row
        ``parent_row[rows[i]]``): an object whose range peak is the detected bin
        only leaks into the neighbour, and a different azimuth estimated there
        is a copy. Waves of detected bins get True (not asked). All waves are
        evaluated in one batch.
        """
        out = np.ones(rows.size, dtype=bool)
        todo = np.flatnonzero(~is_det[rows])
        if todo.size == 0:
            return out.tolist()
        merge_deg = self.config.detection.merge_azimuth_deg
        here_row = rows[todo]
        here = az[here_row, cols[todo]]
        pairs = np.stack((here_row, parent_row[here_row]), axis=1).reshape(-1)  # (2T,)
        waves = az[pairs]  # (2T, Lmax): the waves of the neighbour bin, then of the detected bin
        h = np.repeat(here, 2)[:, None]
        with np.errstate(invalid="ignore"):
            other = np.isfinite(waves) & (np.abs(waves - h) >= merge_deg)
        # This wave first, then the bin's other waves; NaN padding at the end.
        order = np.argsort(~other, axis=1, kind="stable")
        rest = np.where(
            np.take_along_axis(other, order, 1), np.take_along_axis(waves, order, 1), np.nan
        )
        p = self._source_powers(r[pairs], np.concatenate((h, rest), axis=1))
        out[todo] = p[0::2, 0] >= p[1::2, 0]
        return out.tolist()

    def _source_powers(
        self,
        r: NDArray[np.generic],
        az: NDArray[np.floating[Any]],
        eigenvalues: NDArray[np.float64] | None = None,
    ) -> NDArray[np.float64]:
        """Least-squares power of each wave: diag(A+ (R - s2 I) A+^H), (D, L), linear.

        ``s2`` is the mean of the K - L smallest eigenvalues of each bin's
        covariance (the noise level), in float64: ``eigenvalues`` (D, M)
        ascending when the DOA has them, else computed here. Batched over the
        bins with the same number L of waves; waves whose direction is NaN get NaN.
        """
        d, m, _ = r.shape
        out = np.full(az.shape, np.nan)
        if d == 0 or az.shape[1] == 0:
            return out
        dtype = np.complex128 if np.iscomplexobj(r) else np.float64
        rr = np.asarray(r, dtype=dtype)
        ev = np.linalg.eigvalsh(rr) if eigenvalues is None else eigenvalues  # ascending, (D, M)
        valid = np.isfinite(az)
        nl = valid.sum(axis=1)
        eye = np.eye(m)
        for lcount in np.unique(nl):
            if lcount == 0:
                continue
            rows = np.flatnonzero(nl == lcount)
            cols, a = wave_steering(
                m,
                az[rows],
                int(lcount),
                self.radar.element_spacing_wavelengths,
                unitary=self.config.unitary,
            )
            a = np.asarray(a, dtype=dtype)  # (n, M, L)
            s2 = ev[rows, : max(1, m - int(lcount))].mean(axis=1)
            pinv = steering_pinv(a)  # (n, L, M)
            s = pinv @ (rr[rows] - s2[:, None, None] * eye) @ np.conj(np.swapaxes(pinv, 1, 2))
            p = np.maximum(np.real(np.diagonal(s, axis1=1, axis2=2)), 0.0)  # (n, L)
            out[rows[:, None], cols] = p
        return out
