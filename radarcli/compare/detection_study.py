"""Detection study: Pd against per-element SNR of a pipeline's detector and of the ideal one.

Scene: one static point target at a range-bin centre (bin :attr:`DetectionStudyConfig.
target_bin`) and azimuth 0 deg, which is the centre of a detection beam; range and
azimuth straddle losses are excluded on purpose (they belong to the scene, not to the
detector). A small radar for speed (:func:`study_radar`: 128 range bins, K = 8, N = 3,
complex ADC, no quantization). Built with the simulator's API (:mod:`radarcli.sim`),
synthesized cycle by cycle with a seeded generator.

- **Per-element SNR**: the target's power over the noise power per element in its
  range bin at the output of the range FFT *with the pipeline's window* (not the
  simulator's rectangular-window ``snr_ref_db``): ``A^2 (sum w)^2 / (sigma^2 sum
  w^2)`` for a tone of amplitude ``A`` at a bin centre and complex noise of power
  ``sigma^2`` per sample (:func:`per_element_snr_db`; the Hann window costs
  ``10 log10(1.5)`` = 1.76 dB against the rectangular one).
- **Swerling 0**: constant amplitude (``"constant"``); **Swerling 1**: a new complex
  Gaussian amplitude every cycle, coherent over the chirps of the cycle
  (``"per-cycle"``).
- **Pipeline Pd**: the real :class:`~radarcli.pipeline.Pipeline` (``image=False``);
  the fraction of steady-state cycles (after ``5 / (1 - detection.alpha)`` warm-up
  cycles) whose ``detected_bins`` contain the target's bin +-1. Consecutive cycles
  are correlated through the time average, so ``pd_stderr`` is from batch means
  (batches of the warm-up length).
- **Ideal Pd** (:mod:`radarcli.dsp.detection_theory`, exact): square law on the same
  statistic (beam power of the target's cell, mean over the N chirps, the
  steady-state eq. 23 weights of ``detection.alpha``, or one cycle when the detector
  has no average), known noise power, threshold for the configured pfa exactly.
- **Measured Pfa**: noise-only cycles through the pipeline's detector (range FFT as
  in the pipeline, :meth:`~radarcli.detector.Detector.step_block`), the fraction of
  steady-state range–beam cells (bins >= ``first_bin``) above threshold in any of
  the detector's tests (:meth:`~radarcli.detector.Detector.exceedances`, OR-ed; no
  local-maximum condition).
- **SNR at Pd 0.9**: the pipeline's from its measured curve made non-decreasing
  (pool adjacent violators), by linear interpolation of ``probit(Pd)`` between the
  two SNR points around 0.9; the ideal's by root finding (exact).
- **Loss budget** (exact, no Monte Carlo): the ideal detector at the pfa of one
  test (the cost of ``profile = "both"`` splitting pfa), and the detector's test
  of the ideal's statistic with its CFAR multiplier and independent training cells
  of the exact distribution (adds the CFAR loss); what the pipeline loses beyond
  that comes from correlated training cells, the profile edges, the
  local-maximum condition (and what it gains from the other test and the +-1
  bin acceptance). ``pfa_model_per_test`` is the exact Pfa of each test's
  threshold for independent training cells: how far the detector's shifted-gamma
  model is from its own target.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.signal
from numpy.typing import NDArray
from scipy import stats

from radarcli import dsp
from radarcli.detector import Detector, DetectorState
from radarcli.dsp import detection as ddet
from radarcli.dsp import detection_theory as theory
from radarcli.errors import UsageError
from radarcli.pipeline import Pipeline
from radarcli.pipeline_config import PipelineConfig
from radarcli.radar import RadarConfig
from radarcli.sim.scene import (
    AmplitudeModel,
    ConstantVelocity,
    ScattererSet,
    ScatterPoint,
    Scene,
    Target,
)
from radarcli.sim.synth import (
    DEFAULT_NOISE_DBFS,
    echo_amplitude_v,
    noise_power_v2,
    synthesize_cycle,
)

#: Pd at which the SNR of the pipeline and of the ideal detector are compared.
PD_REFERENCE = 0.9
#: Issue 11: at Pd 0.9 the pipeline may need at most this much more SNR than the ideal (dB).
MAX_SNR_LOSS_DB = 1.5
#: Issue 11: the measured Pfa must be within this factor of the configured one.
MAX_PFA_RATIO = 2.0
#: Most noise-only cells of the default Pfa measurement (about 11000 cycles of the study radar).
MAX_NOISE_CELLS = 30_000_000
#: Cycles per ``step_block`` call: small blocks keep the CFAR's working arrays in cache.
_BLOCK = 8
_LABELS = {0: "Swerling 0 (constant)", 1: "Swerling 1 (per cycle)"}


def study_radar(num_range_bins: int = 128) -> RadarConfig:
    """The study's radar: complex ADC, ``num_range_bins`` bins, K = 8, N = 3, 60 deg FOV.

    No ADC quantization (``adc_bits = 0``), so the noise is exactly the
    simulator's thermal noise.
    """
    return RadarConfig(
        samples_per_chirp=num_range_bins,
        chirps_per_cycle=3,
        num_channels=8,
        adc_bits=0,
        field_of_view_deg=60.0,
    )


def per_element_snr_db(
    radar: RadarConfig,
    window: str,
    range_m: float,
    rcs_dbsm: float,
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> float:
    """Per-element SNR (dB) of a point echo at a range-bin centre after the windowed range FFT.

    ``A^2 (sum w)^2 / (sigma^2 sum w^2)``: ``A`` the simulator's echo amplitude
    (V, radar equation), ``sigma^2`` its complex noise power per sample (V^2),
    ``w`` the ``window`` (a :func:`scipy.signal.get_window` name) over the
    samples of a chirp. The same holds for a real ADC (the one-sided spectrum).
    """
    a = float(echo_amplitude_v(radar, np.array([range_m]), np.array([rcs_dbsm]), noise_dbfs)[0])
    w = np.asarray(scipy.signal.get_window(window, radar.samples_per_chirp), dtype=np.float64)
    snr = a**2 * w.sum() ** 2 / (noise_power_v2(radar, noise_dbfs) * np.sum(w**2))
    return 10.0 * math.log10(snr)


def rcs_for_snr_dbsm(
    radar: RadarConfig,
    window: str,
    range_m: float,
    snr_db: float,
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> float:
    """RCS (dBsm) that gives per-element SNR ``snr_db`` (:func:`per_element_snr_db`)."""
    ref = per_element_snr_db(radar, window, range_m, radar.ref_rcs_dbsm, noise_dbfs)
    return radar.ref_rcs_dbsm + snr_db - ref


def target_scene(radar: RadarConfig, range_m: float, rcs_dbsm: float, swerling: int) -> Scene:
    """One static point target at ``range_m`` ahead (azimuth 0), Swerling 0 or 1."""
    amplitude: AmplitudeModel = "constant" if swerling == 0 else "per-cycle"
    target = Target(
        "target",
        ConstantVelocity(x_m=range_m, y_m=0.0),
        points=(ScatterPoint(rcs_dbsm=rcs_dbsm),),
        amplitude=amplitude,
    )
    return Scene(targets=(target,), fov_deg=radar.azimuth_limit_deg)


@dataclass(frozen=True)
class DetectionStudyConfig:
    """What the detection study runs.

    Attributes
    ----------
    pipeline : PipelineConfig
        The pipeline whose detector is measured.
    swerling : tuple of int
        Target models, 0 and/or 1.
    pfa : float or None
        False-alarm probability per range–beam cell; None keeps the pipeline's
        ``detection.pfa``.
    cycles : int
        Steady-state cycles per SNR point (after the warm-up).
    seed : int
        SNR point ``j`` of Swerling ``m`` draws from ``default_rng([seed, m, j])``,
        the noise-only run from ``default_rng([seed, 2])``.
    snr_db : tuple of float or None
        Per-element SNR points (dB); None: :func:`default_snr_grid` per curve.
    snr_offsets_db : tuple of float or None
        Instead of ``snr_db``: points relative to each curve's ideal SNR at Pd
        0.9 (dB), e.g. ``(0.0, 1.5)`` to test the 1.5 dB requirement directly.
    noise_cells : int or None
        Steady-state range–beam cells of the Pfa measurement (at least 20
        warm-up lengths of cycles are run, for the batch-means error); None:
        :func:`default_noise_cells`.
    num_range_bins : int
        Range bins of :func:`study_radar`.
    target_bin : int
        Range bin of the target (at its centre).
    """

    pipeline: PipelineConfig
    swerling: tuple[int, ...] = (0, 1)
    pfa: float | None = None
    cycles: int = 1000
    seed: int = 0
    snr_db: tuple[float, ...] | None = None
    snr_offsets_db: tuple[float, ...] | None = None
    noise_cells: int | None = None
    num_range_bins: int = 128
    target_bin: int = 40

    def __post_init__(self) -> None:
        if not self.swerling or any(s not in (0, 1) for s in self.swerling):
            raise UsageError(f"--swerling = {self.swerling!r} is invalid: must be 0 or 1")
        if self.pfa is not None and not 0 < self.pfa < 0.1:
            raise UsageError(f"--pfa = {self.pfa!r} is invalid: must be in (0, 0.1)")
        for name, flag in (("cycles", "--trials"), ("noise_cells", "--noise-cells")):
            v = getattr(self, name)  # cycles: compare's --trials
            if v is not None and (isinstance(v, bool) or not isinstance(v, int) or v < 1):
                raise UsageError(f"{flag} = {v!r} is invalid: must be >= 1")
        if isinstance(self.seed, bool) or not isinstance(self.seed, int) or self.seed < 0:
            raise UsageError(f"--seed = {self.seed!r} is invalid: must be an integer >= 0")
        for pts in (self.snr_db, self.snr_offsets_db):
            if pts is not None and (not pts or any(not math.isfinite(s) for s in pts)):
                raise UsageError(f"--snr = {pts!r} is invalid: need finite values (dB)")
        if self.snr_db is not None and self.snr_offsets_db is not None:
            raise UsageError("give SNR points (snr_db) or offsets (snr_offsets_db), not both")
        if not 32 <= self.num_range_bins <= 4096:
            raise UsageError(f"num_range_bins = {self.num_range_bins!r} must be in 32..4096")
        if not 0 < self.target_bin < self.num_range_bins:
            raise UsageError(
                f"target_bin = {self.target_bin!r} must be in 1..{self.num_range_bins - 1}"
            )

    def resolved_pipeline(self) -> PipelineConfig:
        """The pipeline with ``pfa`` applied."""
        if self.pfa is None:
            return self.pipeline
        det = dataclasses.replace(self.pipeline.detection, pfa=self.pfa)
        return dataclasses.replace(self.pipeline, detection=det)


@dataclass(frozen=True)
class DetectionCurve:
    """Pd against per-element SNR for one target model (one value per SNR point).

    ``pd``: the pipeline's, with ``pd_stderr`` from batch means; ``pd_ideal``: the
    ideal detector's (exact). SNR at Pd 0.9 (dB): the pipeline's
    (``snr_at_pd90_db``, NaN when its curve does not cross 0.9), the ideal's at
    the configured pfa, the ideal's at the pfa of one test
    (``ideal_split_snr_at_pd90_db``: the cost of splitting pfa between tests) and
    the model of the detector's test on the ideal's statistic with its CFAR
    (``cfar_model_snr_at_pd90_db``: independent training cells, exact
    distributions, one test, no straddle, no local-maximum condition).
    """

    label: str
    swerling: int
    snr_db: tuple[float, ...]
    pd: tuple[float, ...]
    pd_stderr: tuple[float, ...]
    pd_ideal: tuple[float, ...]
    snr_at_pd90_db: float
    ideal_snr_at_pd90_db: float
    ideal_split_snr_at_pd90_db: float
    cfar_model_snr_at_pd90_db: float

    @property
    def loss_at_pd90_db(self) -> float:
        """Extra SNR the pipeline needs at Pd 0.9 over the ideal detector (dB); NaN if unknown."""
        return self.snr_at_pd90_db - self.ideal_snr_at_pd90_db

    @property
    def loss_ok(self) -> bool:
        """The pipeline needs at most :data:`MAX_SNR_LOSS_DB` more SNR than the ideal at Pd 0.9.

        With a crossing: ``loss_at_pd90_db <= MAX_SNR_LOSS_DB``; without (the curve
        starts above 0.9 or never gets there): some point no more than that above
        the ideal's SNR has Pd >= 0.9.
        """
        if math.isfinite(self.loss_at_pd90_db):
            return self.loss_at_pd90_db <= MAX_SNR_LOSS_DB
        limit = self.ideal_snr_at_pd90_db + MAX_SNR_LOSS_DB + 1e-9
        return any(
            p >= PD_REFERENCE for x, p in zip(self.snr_db, self.pd, strict=True) if x <= limit
        )


@dataclass(frozen=True)
class DetectionStudy:
    """The result of :func:`detection_study`; Pfa values are per range–beam cell.

    ``pfa_measured`` (all tests OR-ed) with ``pfa_measured_stderr`` (batch means),
    ``pfa_measured_per_test`` and ``pfa_measured_interior`` (only the bins whose
    training cells all lie inside the profile); ``pfa_model_per_test``: each
    test's false-alarm probability computed exactly for independent training
    cells (what the detector's shifted-gamma thresholds really give);
    ``looks``: effective looks ``kappa_1^2 / kappa_2`` of the statistic of the
    ideal detector in steady state; ``ideal_threshold``: its threshold in
    units of the noise power.
    """

    config: DetectionStudyConfig
    pipeline: PipelineConfig
    radar: RadarConfig
    beams: int
    tests: tuple[str, ...]
    pfa_configured: float
    pfa_per_test: float
    pfa_measured: float
    pfa_measured_stderr: float
    pfa_measured_per_test: dict[str, float]
    pfa_measured_interior: float
    pfa_model_per_test: dict[str, float]
    false_detections_per_cycle: float
    noise_cells: int
    noise_cycles: int
    looks_per_cycle: int
    looks: float
    ideal_threshold: float
    cycles: int
    warmup_cycles: int
    curves: tuple[DetectionCurve, ...]
    seconds: float = field(default=0.0, compare=False)

    @property
    def target_range_m(self) -> float:
        return self.config.target_bin * self.radar.range_resolution_m

    @property
    def pfa_ratio(self) -> float:
        """Measured over configured Pfa."""
        return self.pfa_measured / self.pfa_configured

    @property
    def pfa_ok(self) -> bool:
        """The measured Pfa is within :data:`MAX_PFA_RATIO` of the configured one."""
        return 1.0 / MAX_PFA_RATIO <= self.pfa_ratio <= MAX_PFA_RATIO

    @property
    def snr_loss_ok(self) -> bool:
        """Every curve needs at most :data:`MAX_SNR_LOSS_DB` more SNR than the ideal at Pd 0.9."""
        return all(c.loss_ok for c in self.curves)


def _warmup(alpha: float) -> int:
    """Warm-up cycles: ``5 / (1 - alpha)`` (the average's start weight is then ``alpha^50``)."""
    return 1 if alpha == 0 else math.ceil(5.0 / (1.0 - alpha) - 1e-9)


def ideal_statistic(pipe: Pipeline) -> tuple[str, NDArray[np.float64]]:
    """The test the ideal detector is compared with and its eq. 23 weights.

    The detector's averaged map when it tests one (steady-state weights of
    ``detection.alpha``), else this cycle's map (one cycle).
    """
    det = pipe.detector
    if "averaged" in det.tests:
        return "averaged", theory.steady_state_weights(det.config.alpha)
    return "cycle", np.ones(1)


def _cycles(
    radar: RadarConfig, scat: ScattererSet, rng: np.random.Generator, count: int
) -> NDArray[np.complexfloating]:
    return np.stack([synthesize_cycle(radar, scat, rng) for _ in range(count)])


def pipeline_hits(
    pipe: Pipeline,
    scene: Scene,
    rng: np.random.Generator,
    warmup: int,
    cycles: int,
    target_bin: int,
) -> NDArray[np.bool_]:
    """(cycles,) whether each steady-state cycle's ``detected_bins`` has ``target_bin`` +-1."""
    radar = pipe.radar
    scat = scene.scatterers(0.0, max_range_m=radar.max_range_m)  # static: every cycle
    state = pipe.initial_state()
    hits: list[bool] = []
    total = warmup + cycles
    block = min(pipe.block_cycles, _BLOCK)
    for lo in range(0, total, block):
        idx = np.arange(lo, min(total, lo + block))
        adc = _cycles(radar, scat, rng, idx.size)
        results, states = pipe.step_block(idx, idx * radar.cycle_period_s, adc, state)
        state = states[-1]
        hits += [bool(np.any(np.abs(r.detected_bins - target_bin) <= 1)) for r in results]
    return np.array(hits[warmup:], dtype=bool)


@dataclass(frozen=True)
class FalseAlarms:
    """Noise-only threshold exceedances of a detector in steady state.

    ``per_cycle``: (cycles,) exceedances (any test) of each steady-state cycle;
    ``per_test``: exceedances of each test; ``interior``/``interior_cells``: those
    of the bins whose training cells lie inside the profile; ``detections``:
    detected bins (what the pipeline would report) over the cycles.
    """

    cells: int
    per_cycle: NDArray[np.int64]
    per_test: dict[str, int]
    interior: int
    interior_cells: int
    detections: int

    @property
    def cycles(self) -> int:
        return int(self.per_cycle.size)

    @property
    def pfa(self) -> float:
        return float(self.per_cycle.sum()) / self.cells


def false_alarms(
    pipe: Pipeline,
    rng: np.random.Generator,
    warmup: int,
    cells: int,
    *,
    min_cycles: int = 1,
    block: int = 16,
) -> FalseAlarms:
    """Count threshold exceedances on noise-only cycles (module docstring, "Measured Pfa").

    The range FFT is the pipeline's (window, ADC kind, DC removal); the
    detector's state runs from the first cycle; the first ``warmup`` cycles are
    not counted. At least ``cells`` range–beam cells and ``min_cycles`` cycles
    are counted.
    """
    radar, cfg, det = pipe.radar, pipe.config, pipe.detector
    bins = radar.num_range_bins
    per_cycle_cells = det.beam_azimuth_deg.size * (bins - det.first_bin)
    steady = max(min_cycles, math.ceil(cells / per_cycle_cells))
    total = warmup + steady
    # interior bins: training cells on both sides (training_table), and tested
    left = np.sum(det.table < np.arange(bins)[:, None], axis=1)
    inner = (left == det.config.training_cells) & (np.arange(bins) >= det.first_bin)
    scat = Scene(fov_deg=radar.azimuth_limit_deg).scatterers(0.0)
    state = DetectorState()
    counts_per_cycle: list[int] = []
    per_test = dict.fromkeys(det.tests, 0)
    interior = detections = 0
    for lo in range(0, total, block):
        n = min(total, lo + block) - lo
        adc = _cycles(radar, scat, rng, n)
        cube = dsp.range_fft(
            adc, window=cfg.window, adc_kind=radar.adc_kind, remove_dc=cfg.remove_dc
        )
        dets, states, maps = det.step_block(cube, [lo == 0 and j == 0 for j in range(n)], state)
        state = states[-1]
        keep = np.arange(lo, lo + n) >= warmup
        if not keep.any():
            continue
        counts = [s.cycles_averaged for s in states]
        union = np.zeros(maps.shape, dtype=bool)
        for test in det.tests:
            m = maps if test == "cycle" else _averages(states)
            above, _ = det.exceedances(m, test, counts)
            per_test[test] += int(above[keep].sum())
            union |= above
        counts_per_cycle += union[keep].sum(axis=(1, 2)).tolist()
        interior += int(union[keep][..., inner].sum())
        detections += sum(len(d) for d, k in zip(dets, keep, strict=True) if k)
    return FalseAlarms(
        cells=steady * per_cycle_cells,
        per_cycle=np.array(counts_per_cycle, dtype=np.int64),
        per_test=per_test,
        interior=interior,
        interior_cells=steady * det.beam_azimuth_deg.size * int(inner.sum()),
        detections=detections,
    )


def _averages(states: list[DetectorState]) -> NDArray[np.float64]:
    maps = [s.average for s in states]
    if any(m is None for m in maps):
        raise RuntimeError("the detector kept no average although it tests one")
    return np.stack([m for m in maps if m is not None])


def _monotone(p: NDArray[np.float64]) -> NDArray[np.float64]:
    """Least-squares non-decreasing fit (pool adjacent violators, equal weights)."""
    blocks: list[list[float]] = []  # [sum, count]
    for v in p.tolist():
        blocks.append([v, 1.0])
        while len(blocks) > 1 and blocks[-2][0] / blocks[-2][1] > blocks[-1][0] / blocks[-1][1]:
            s, c = blocks.pop()
            blocks[-1][0] += s
            blocks[-1][1] += c
    return np.concatenate([np.full(int(c), s / c) for s, c in blocks])


def snr_at_pd(
    snr_db: tuple[float, ...], pd: tuple[float, ...], cycles: int, level: float = PD_REFERENCE
) -> float:
    """SNR (dB) where a measured Pd curve reaches ``level``; NaN when it does not cross it.

    The curve is made non-decreasing in SNR (pool adjacent violators: Monte
    Carlo noise can make it dip), clipped to ``[0.5 / cycles, 1 - 0.5 / cycles]``
    and interpolated linearly in ``probit(Pd)`` between the two points around ``level``.
    """
    x = np.asarray(snr_db, dtype=np.float64)
    order = np.argsort(x)
    x = x[order]
    p = _monotone(np.asarray(pd, dtype=np.float64)[order])
    p = np.clip(p, 0.5 / cycles, 1.0 - 0.5 / cycles)
    above = np.flatnonzero(p >= level)
    if above.size == 0 or above[0] == 0:
        return math.nan
    i = int(above[0])
    z0, z1, zl = stats.norm.ppf(p[i - 1]), stats.norm.ppf(p[i]), stats.norm.ppf(level)
    return float(x[i - 1] + (x[i] - x[i - 1]) * (zl - z0) / (z1 - z0))


def batch_stderr(values: NDArray[np.generic], batch: int) -> float:
    """Standard error of the mean of a correlated sequence from means of ``batch``-long batches."""
    n = values.size // batch
    if n < 2:
        return math.nan
    means = np.asarray(values[: n * batch], dtype=np.float64).reshape(n, batch).mean(axis=1)
    return float(means.std(ddof=1) / math.sqrt(n))


def default_snr_grid(ideal_snr_at_pd90_db: float) -> tuple[float, ...]:
    """Every 0.5 dB from 2 dB below to 2.5 dB above the ideal's SNR at Pd 0.9 (rounded to 0.5)."""
    base = 0.5 * round(2.0 * ideal_snr_at_pd90_db)
    return tuple(base + 0.5 * i for i in range(-4, 6))


@dataclass(frozen=True)
class _Setup:
    """The study's pipeline and the ideal detector's numbers, shared by every SNR point."""

    pcfg: PipelineConfig
    radar: RadarConfig
    pipe: Pipeline
    warmup: int
    test: str
    weights: NDArray[np.float64]
    threshold: float
    split: float
    nodes: tuple[NDArray[np.float64], NDArray[np.float64]]

    @property
    def det(self) -> Detector:
        return self.pipe.detector

    @property
    def looks(self) -> int:
        return self.radar.chirps_per_cycle


#: Cycles averaged of the detector's steady-state factor.
_STEADY = 10**6


def _setup(cfg: DetectionStudyConfig) -> _Setup:
    pcfg = cfg.resolved_pipeline()
    radar = study_radar(cfg.num_range_bins)
    pipe = Pipeline(radar, pcfg, image=False)
    det = pipe.detector
    n = radar.chirps_per_cycle
    test, weights = ideal_statistic(pipe)
    return _Setup(
        pcfg=pcfg,
        radar=radar,
        pipe=pipe,
        warmup=_warmup(det.config.alpha),
        test=test,
        weights=weights,
        threshold=theory.ideal_threshold(det.config.pfa, n, weights),
        split=theory.ideal_threshold(det.pfa_per_test, n, weights),
        nodes=theory.cfar_noise_nodes(det.config.cfar, det.num_training, det.rank, n, weights),
    )


def _cfar_model(su: _Setup) -> dict[str, float]:
    """Each test's exceedance probability of the CFAR model in noise (steady state)."""
    det, n = su.det, su.looks
    model: dict[str, float] = {}
    for t in det.tests:
        w_t = su.weights if t == su.test else np.ones(1)
        nodes_t = (
            su.nodes
            if t == su.test
            else theory.cfar_noise_nodes(det.config.cfar, det.num_training, det.rank, n, w_t)
        )
        model[t] = theory.cfar_exceedance_probability(det.factor(t, _STEADY), nodes_t, n, w_t)
    return model


def _snr_grids(
    cfg: DetectionStudyConfig, su: _Setup
) -> tuple[dict[int, tuple[float, ...]], dict[int, float]]:
    """Per Swerling model: the SNR points (dB) and the ideal detector's SNR at Pd 0.9."""
    grids: dict[int, tuple[float, ...]] = {}
    ideal90s: dict[int, float] = {}
    pfa, n, k = su.det.config.pfa, su.looks, su.radar.num_channels
    for m in cfg.swerling:
        sw: theory.Swerling = 0 if m == 0 else 1
        ideal90 = theory.snr_for_pd(PD_REFERENCE, pfa, n, su.weights, k, sw, threshold=su.threshold)
        if cfg.snr_db is not None:
            grids[m] = tuple(cfg.snr_db)
        elif cfg.snr_offsets_db is not None:
            grids[m] = tuple(ideal90 + o for o in cfg.snr_offsets_db)
        else:
            grids[m] = default_snr_grid(ideal90)
        ideal90s[m] = ideal90
    return grids, ideal90s


def _curve(
    cfg: DetectionStudyConfig,
    su: _Setup,
    m: int,
    grid: tuple[float, ...],
    ideal90: float,
    step: Callable[[], None],
) -> DetectionCurve:
    """The pipeline's Pd over ``grid`` for Swerling model ``m``, beside the ideal's."""
    sw: theory.Swerling = 0 if m == 0 else 1
    det, pfa, n, k, weights = su.det, su.det.config.pfa, su.looks, su.radar.num_channels, su.weights
    range_m = cfg.target_bin * su.radar.range_resolution_m
    pd, err, ideal = [], [], []
    for j, snr in enumerate(grid):
        rcs = rcs_for_snr_dbsm(su.radar, su.pcfg.window, range_m, snr)
        scene = target_scene(su.radar, range_m, rcs, sw)
        rng = np.random.default_rng([cfg.seed, m, j])
        hits = pipeline_hits(su.pipe, scene, rng, su.warmup, cfg.cycles, cfg.target_bin)
        pd.append(float(hits.mean()))
        err.append(batch_stderr(hits, su.warmup))
        ideal.append(
            theory.detection_probability(snr, pfa, n, weights, k, sw, threshold=su.threshold)
        )
        step()
    return DetectionCurve(
        label=_LABELS[m],
        swerling=m,
        snr_db=grid,
        pd=tuple(pd),
        pd_stderr=tuple(err),
        pd_ideal=tuple(ideal),
        snr_at_pd90_db=snr_at_pd(grid, tuple(pd), cfg.cycles),
        ideal_snr_at_pd90_db=ideal90,
        ideal_split_snr_at_pd90_db=theory.snr_for_pd(
            PD_REFERENCE, det.pfa_per_test, n, weights, k, sw, threshold=su.split
        ),
        cfar_model_snr_at_pd90_db=theory.cfar_snr_for_pd(
            PD_REFERENCE, det.factor(su.test, _STEADY), su.nodes, n, weights, k, sw
        ),
    )


def detection_study(
    cfg: DetectionStudyConfig, on_step: Callable[[int, int], None] | None = None
) -> DetectionStudy:
    """Run the study (module docstring); seeded, so the same config gives the same numbers.

    ``on_step(done, total)`` is called after each SNR point and after the
    false-alarm run (progress: the study takes tens of seconds).
    """
    t0 = time.perf_counter()
    su = _setup(cfg)
    det, pfa, warmup = su.det, su.det.config.pfa, su.warmup
    model = _cfar_model(su)
    grids, ideal90s = _snr_grids(cfg, su)
    total, done = sum(len(g) for g in grids.values()) + 1, 0

    def step() -> None:
        nonlocal done
        done += 1
        if on_step is not None:
            on_step(done, total)

    curves = [_curve(cfg, su, m, grids[m], ideal90s[m], step) for m in cfg.swerling]
    cells = cfg.noise_cells if cfg.noise_cells is not None else default_noise_cells(pfa)
    fa = false_alarms(
        su.pipe, np.random.default_rng([cfg.seed, 2]), warmup, cells, min_cycles=20 * warmup
    )
    if on_step is not None:
        on_step(total, total)
    alpha = det.config.alpha if su.test == "averaged" else 0.0
    return DetectionStudy(
        config=cfg,
        pipeline=su.pcfg,
        radar=su.radar,
        beams=int(det.beam_azimuth_deg.size),
        tests=tuple(det.tests),
        pfa_configured=pfa,
        pfa_per_test=det.pfa_per_test,
        pfa_measured=fa.pfa,
        pfa_measured_stderr=batch_stderr(fa.per_cycle, warmup) * fa.cycles / fa.cells,
        pfa_measured_per_test={t: c / fa.cells for t, c in fa.per_test.items()},
        pfa_measured_interior=fa.interior / fa.interior_cells if fa.interior_cells else math.nan,
        pfa_model_per_test=model,
        false_detections_per_cycle=fa.detections / fa.cycles,
        noise_cells=fa.cells,
        noise_cycles=fa.cycles,
        looks_per_cycle=su.looks,
        looks=ddet.effective_looks(ddet.cell_cumulants(su.looks, alpha, _STEADY)),
        ideal_threshold=su.threshold,
        cycles=cfg.cycles,
        warmup_cycles=warmup,
        curves=tuple(curves),
        seconds=time.perf_counter() - t0,
    )


def default_noise_cells(pfa: float) -> int:
    """Noise-only cells of the Pfa measurement: ``100 / pfa``, at most :data:`MAX_NOISE_CELLS`."""
    return min(MAX_NOISE_CELLS, math.ceil(100.0 / pfa))
