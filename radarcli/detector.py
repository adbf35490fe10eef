"""The detection stage: CFAR on range x azimuth beam maps, integrated across cycles.

Why range x azimuth: a car and a guard rail at the same range share one range
bin; on the channel-averaged range profile the car is a few dB above the rail
and a 1-D CFAR loses it whenever its echo fades. In a beam map the two are in
different beams, and the rail, extended along range, is masked by its own
training cells.

Per cycle (:meth:`Detector.step_block`):

1. Beam map ``P`` (:func:`radarcli.dsp.detection.beam_power`), beams evenly
   spaced in ``sin(theta)`` over the pipeline's azimuth grid.
2. Its own time average ``M`` with ``detection.alpha`` (eq. 23 on the map, kept
   in :class:`DetectorState`): a Swerling-1 echo that fades in one cycle
   stays above threshold, whatever the pipeline's own ``alpha`` (the
   pipelines differ in their DOA, not in what they detect).
3. CFAR along range in every beam (CA or OS over ``2 x training_cells``
   training cells spaced so that their noise is independent for the range
   window, :func:`~radarcli.dsp.detection.training_stride`; near the ends of
   the profile all on the side that has them), with the
   multiplier that gives ``pfa`` per range–beam cell for the looks actually in
   the map: ``N`` chirps for one cycle, the eq. 23 weights of the cycles
   averaged so far for ``M`` (:func:`~radarcli.dsp.detection.cfar_factor`).
   ``profile = "both"`` tests ``P`` and ``M`` at ``pfa / 2`` each, so the union
   keeps ``pfa`` (on the first cycle of an average, where ``M = P``, one test
   at ``pfa``).
4. Cells above threshold that are local maxima over 3 x 3 beams x bins; per
   range bin the cell of highest SNR is the bin's detection.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp import detection as ddet
from radarcli.dsp.windows import get_window
from radarcli.errors import ConfigError, DspError
from radarcli.pipeline_config import PipelineConfig
from radarcli.radar import RadarConfig

#: Relative change of the averaged map's noise variance below which the warm-up is over.
_STEADY_TOLERANCE = 0.01


@dataclass(frozen=True)
class DetectorState:
    """The detection average carried from cycle to cycle.

    ``average``: (beams, bins) float64 time-averaged beam map, None at the start
    or after a reset; ``cycles_averaged``: cycles in it since the last (re)start.
    """

    average: NDArray[np.float64] | None = None
    cycles_averaged: int = 0


@dataclass(frozen=True)
class BinDetections:
    """Detected range bins of one cycle, increasing, one per bin.

    ``beams``: beam index of the bin's strongest cell; ``power``: its map power;
    ``noise``: its CFAR noise estimate (per-element power, the units of the
    covariance); ``snr_db``: ``10 log10((power - noise) / (K noise))``, the
    per-element SNR of a point echo in the beam centre.
    """

    bins: NDArray[np.int64]
    beams: NDArray[np.int64]
    power: NDArray[np.float64]
    noise: NDArray[np.float64]
    snr_db: NDArray[np.float64]

    def __len__(self) -> int:
        return int(self.bins.size)


class Detector:
    """Range x azimuth CFAR for one radar and pipeline configuration.

    Parameters
    ----------
    radar : RadarConfig
    config : PipelineConfig (its ``detection`` table and range window).
    azimuth_min_deg, azimuth_max_deg : the pipeline's azimuth grid (deg).
    first_bin : the first range bin tested (``detection.min_range_m``).
    """

    def __init__(
        self,
        radar: RadarConfig,
        config: PipelineConfig,
        azimuth_min_deg: float,
        azimuth_max_deg: float,
        first_bin: int,
    ) -> None:
        det = config.detection
        self.config = det
        self.num_channels = radar.num_channels
        self.looks_per_cycle = radar.chirps_per_cycle
        self.first_bin = first_bin
        limit = max(abs(azimuth_min_deg), abs(azimuth_max_deg))
        az, w = ddet.beam_grid(
            radar.num_channels, radar.element_spacing_wavelengths, limit, det.beam_oversampling
        )
        keep = (az >= azimuth_min_deg - 1e-9) & (az <= azimuth_max_deg + 1e-9)
        if not np.any(keep):  # a grid narrower than one beam spacing: the beam nearest its centre
            keep = np.abs(az - 0.5 * (azimuth_min_deg + azimuth_max_deg)) == np.min(
                np.abs(az - 0.5 * (azimuth_min_deg + azimuth_max_deg))
            )
        #: (J,) beam azimuths (deg) and (K, J) weights.
        self.beam_azimuth_deg = az[keep]
        self.weights = np.ascontiguousarray(w[:, keep])
        samples = radar.samples_per_chirp
        window = get_window(config.window, samples)
        self.stride = ddet.training_stride(window, samples)
        bins = radar.num_range_bins
        try:
            #: (bins, 2 x training_cells) training cells of every range bin.
            self.table = ddet.training_table(bins, det.guard_cells, det.training_cells, self.stride)
        except DspError:
            reach = det.guard_cells + 1 + self.stride * (det.training_cells - 1)
            raise ConfigError(
                f"pipeline {config.name!r}: detection.training_cells = {det.training_cells} "
                f"(guard_cells = {det.guard_cells}, every {self.stride} bins for the "
                f"{config.window!r} window) reaches +-{reach} bins, beyond a profile of {bins} "
                "range bins"
            ) from None
        m = self.table.shape[1]
        self.num_training = m
        self.rank = max(1, min(m, round(det.os_rank_fraction * m)))
        tests = {"cycle": ["cycle"], "averaged": ["averaged"], "both": ["cycle", "averaged"]}
        self.tests = tests[det.profile] if det.alpha > 0 else ["cycle"]
        self.pfa_per_test = det.pfa / len(self.tests)
        self._steady = self._steady_cycles()
        self._factors: dict[tuple[int, float], float] = {}
        self._beam_matrix: dict[bool, NDArray[np.float64]] = {}

    def _steady_cycles(self) -> int:
        """Cycles after which the averaged map's statistics are those of the steady state."""
        a = self.config.alpha
        if a == 0:
            return 1
        steady = self._cumulants(10_000)[1]
        c = 1
        while abs(self._cumulants(c)[1] - steady) > _STEADY_TOLERANCE * steady:
            c += 1
        return c

    def _cumulants(self, cycles: int) -> tuple[float, float, float]:
        return ddet.cell_cumulants(self.looks_per_cycle, self.config.alpha, cycles)

    def factor(self, test: str, cycles_averaged: int) -> float:
        """CFAR multiplier of ``test`` ("cycle" or "averaged") after ``cycles_averaged`` cycles.

        On the first cycle of an average the two tests of ``profile = "both"``
        see the same map, so each gets the whole ``pfa``.
        """
        cycles = 1 if test == "cycle" else min(cycles_averaged, self._steady)
        pfa = self.config.pfa if cycles_averaged == 1 else self.pfa_per_test
        key = (cycles, pfa)
        if key not in self._factors:
            try:
                self._factors[key] = ddet.cfar_factor(
                    self.config.cfar, self.num_training, self.rank, self._cumulants(cycles), pfa
                )
            except DspError as err:
                raise ConfigError(f"detection: {err}") from None
        return self._factors[key]

    def beam_maps(
        self, cube: NDArray[np.complexfloating], covariance: NDArray[Any] | None = None
    ) -> NDArray[np.float64]:
        """(B, J, bins) beam maps of a block of range cubes (B, N, K, bins).

        ``covariance``: the cycles' own (not averaged) covariances (B, bins, K, K),
        when the pipeline has them: real ones are the unitary ``R_yy``, complex
        ones ``R_xx``. The maps then come from them by one product
        (:func:`~radarcli.dsp.detection.beam_power_from_covariance`), the same
        powers to float32 round-off, without touching the cube again.
        """
        if covariance is None:
            return ddet.beam_power(cube, self.weights)
        unitary = not np.iscomplexobj(covariance)
        if unitary not in self._beam_matrix:
            self._beam_matrix[unitary] = ddet.beam_power_matrix(self.weights, unitary=unitary)
        return ddet.beam_power_from_covariance(covariance, self._beam_matrix[unitary])

    def exceedances(
        self, maps: NDArray[np.float64], test: str, cycles_averaged: list[int]
    ) -> tuple[NDArray[np.bool_], NDArray[np.float64]]:
        """Cells above the CFAR threshold (B, J, bins) and the noise estimates, one test.

        Bins before ``first_bin`` never exceed. No local-maximum condition: the
        fraction of noise cells set is the false-alarm rate per cell.
        """
        noise = ddet.cfar_noise_map(maps, self.table, self.config.cfar, self.rank)
        noise = np.maximum(noise, np.finfo(np.float64).tiny)
        f = np.array([self.factor(test, c) for c in cycles_averaged])[:, None, None]
        above = maps > f * noise
        above[..., : self.first_bin] = False
        return above, noise

    def step_block(
        self,
        cube: NDArray[np.complexfloating],
        fresh: list[bool],
        state: DetectorState,
        covariance: NDArray[Any] | None = None,
    ) -> tuple[list[BinDetections], list[DetectorState], NDArray[np.float64]]:
        """Detections of consecutive cycles (B, N, K, bins), the state after each, the beam maps.

        ``fresh[j]``: the detection average restarts at cycle ``j`` (the first
        cycle, or a gap in the recording). The beam maps, (B, J, bins), are this
        cycle's (not averaged). ``covariance``: see :meth:`beam_maps`.
        """
        maps = self.beam_maps(cube, covariance)
        a = self.config.alpha
        counts = ddet.averaged_counts(state.cycles_averaged, state.average is not None, fresh)
        avg = ddet.average_maps(state.average, maps, a, fresh) if a > 0 else maps
        states = [DetectorState(avg[j] if a > 0 else None, counts[j]) for j in range(len(fresh))]
        found = [self._detect(maps if t == "cycle" else avg, t, counts) for t in self.tests]
        return _union(*found).split(len(fresh)), states, maps

    def _detect(
        self,
        maps: NDArray[np.float64],
        test: str,
        counts: list[int],
    ) -> _Cells:
        """One test's detections in a block: local maxima above the threshold.

        The CFAR noise is estimated at the local maxima only (the same values as
        :meth:`exceedances` there, about a ninth of the work).
        """
        peak = ddet.local_maxima(maps)
        peak[..., : self.first_bin] = False
        cyc, beams, bins = np.nonzero(peak)  # cycle-major
        noise = ddet.cfar_noise_cells(
            maps, self.table, self.config.cfar, self.rank, (cyc, beams, bins)
        )
        noise = np.maximum(noise, np.finfo(np.float64).tiny)
        factor = np.array([self.factor(test, c) for c in counts])
        power = maps[cyc, beams, bins]
        hit = power > factor[cyc] * noise
        cyc, beams, bins, power, noise = cyc[hit], beams[hit], bins[hit], power[hit], noise[hit]
        keep = self._one_per_bin(cyc, bins, power / noise)
        with np.errstate(divide="ignore"):
            snr_db = 10.0 * np.log10(
                np.maximum(power[keep] - noise[keep], 0.0) / (self.num_channels * noise[keep])
            )
        return _Cells(cyc[keep], bins[keep], beams[keep], power[keep], noise[keep], snr_db)

    def _one_per_bin(
        self, cyc: NDArray[np.intp], bins: NDArray[np.intp], snr: NDArray[np.float64]
    ) -> NDArray[np.intp]:
        """Indices of the detected cells kept: per cycle and range bin the cell of highest SNR,
        at most ``max_detections`` bins a cycle (highest SNR first); by cycle, then bin."""
        order = np.lexsort((-snr, bins, cyc))
        first = np.ones(order.size, dtype=bool)
        first[1:] = (bins[order][1:] != bins[order][:-1]) | (cyc[order][1:] != cyc[order][:-1])
        keep = order[first]
        counts = np.bincount(cyc[keep]) if keep.size else np.zeros(0, dtype=np.intp)
        limit = self.config.max_detections
        if np.any(counts > limit):  # keep the highest SNR of a crowded cycle
            drop = np.zeros(keep.size, dtype=bool)
            ends = np.cumsum(counts)
            for c in np.flatnonzero(counts > limit):
                lo = ends[c] - counts[c]
                weak = np.argsort(-snr[keep[lo : ends[c]]], kind="stable")[limit:]
                drop[lo + weak] = True
            keep = keep[~drop]
        return keep


@dataclass(frozen=True)
class _Cells:
    """Detections of a block of cycles, flat: by cycle, then range bin (as BinDetections)."""

    cycle: NDArray[np.intp]
    bins: NDArray[np.intp]
    beams: NDArray[np.intp]
    power: NDArray[np.float64]
    noise: NDArray[np.float64]
    snr_db: NDArray[np.float64]

    def take(self, sel: NDArray[Any]) -> _Cells:
        return _Cells(*(getattr(self, f)[sel] for f in _CELL_FIELDS))

    def split(self, cycles: int) -> list[BinDetections]:
        """One :class:`BinDetections` per cycle of the block."""
        bounds = np.searchsorted(self.cycle, np.arange(cycles + 1))
        bins, beams = self.bins.astype(np.int64), self.beams.astype(np.int64)
        return [
            BinDetections(
                bins[lo:hi], beams[lo:hi], self.power[lo:hi], self.noise[lo:hi], self.snr_db[lo:hi]
            )
            for lo, hi in itertools.pairwise(bounds)
        ]


_CELL_FIELDS = ("cycle", "bins", "beams", "power", "noise", "snr_db")


def _union(first: _Cells, *later: _Cells, min_separation_bins: int = 2) -> _Cells:
    """Detections of several tests, one per object along range, earlier tests first.

    Every bin of ``first`` is kept; a bin of a later test only when it is at
    least ``min_separation_bins`` from every bin kept so far in its cycle (an
    object seen by both tests in adjacent bins counts once).
    """
    kept = first
    for d in later:
        add = d.take(_gap_to(kept, d) >= min_separation_bins)
        both = _Cells(*(np.concatenate((getattr(kept, f), getattr(add, f))) for f in _CELL_FIELDS))
        kept = both.take(np.lexsort((both.bins, both.cycle)))
    return kept


def _gap_to(kept: _Cells, d: _Cells) -> NDArray[np.int64]:
    """Bins from each detection of ``d`` to the nearest of ``kept`` in its cycle (huge: none)."""
    far = np.iinfo(np.int64).max
    if kept.bins.size == 0:
        return np.full(d.bins.size, far)
    # Sortable keys cycle * stride + bin, a stride wider than any gap inside a cycle.
    stride = 4 * (int(max(kept.bins.max(), d.bins.max(initial=0))) + 1)
    have = np.sort(kept.cycle.astype(np.int64) * stride + kept.bins)
    key = d.cycle.astype(np.int64) * stride + d.bins
    pos = np.searchsorted(have, key)
    lo = have[np.maximum(pos - 1, 0)]
    hi = have[np.minimum(pos, have.size - 1)]
    gap = np.minimum(np.abs(key - lo), np.abs(hi - key))
    out: NDArray[np.int64] = np.where(gap < stride // 2, gap, far)
    return out
