"""The radial-velocity stage: each target's range rate from the chirp-to-chirp phase.

A target's amplitude on each chirp is taken through a least-squares spatial
filter of all the waves estimated in its range bin (row of ``pinv(A)``), so
another car at the same range does not bias its Doppler phase. Then:

- few chirps (``2 <= N <= 16``, the paper's radar has 3): the pulse-pair phase
  of the filtered lag-one chirp covariance ``C1`` of the bin (see
  :func:`radarcli.dsp.doppler.lag_covariance`), time-averaged with
  ``detection.velocity_alpha`` (eq. 23 applied to ``C1``; state in
  :class:`VelocityState`). One cycle of a fading (Swerling 1) echo gives a
  phase that is mostly noise in its weak cycles, and with 3 chirps a noise
  phase maps to any velocity in ``+-lambda / (4 T_c)``; the average keeps the
  estimate on the strong cycles. Noise does not bias ``C1``.
- many chirps (TI frames of 64-256): the Doppler FFT of this cycle's filtered
  amplitudes (:func:`radarcli.dsp.doppler.radial_velocity_mps`), which has the
  looks already and separates echoes at different speeds.
- one chirp: NaN.

An estimate the data cannot support is NaN ("unknown") rather than a random
number in ``+-v_max``: with few chirps, when ``|f C1 f^H|`` is below
:data:`MIN_LAG_SNR` standard deviations of its value on noise alone,
``|f|^2 s2 sqrt(sum_c w_c^2 / (N - 1))`` (``s2`` the CFAR noise of the
target's bin, ``w_c`` the weights of the average; the lag products of
different chirp pairs and cycles are uncorrelated on noise).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp import doppler
from radarcli.dsp.detection import averaged_counts, weight_power_sum
from radarcli.dsp.steering import steering_pinv, wave_steering
from radarcli.radar import RadarConfig

#: Lag-product magnitude, in standard deviations of its noise, below which a velocity is NaN.
MIN_LAG_SNR = 4.0


@dataclass(frozen=True)
class VelocityState:
    """``lag``: (K, K, bins) time-averaged lag-one covariance (the cube's precision), or
    None; ``cycles_averaged``: cycles in it since the last restart."""

    lag: NDArray[np.complexfloating] | None = None
    cycles_averaged: int = 0


@dataclass(frozen=True)
class VelocityBlock:
    """What :meth:`VelocityEstimator.velocities` needs of a block of cycles.

    ``lag``: (B, K, K, bins) averaged lag covariances (None: not used);
    ``weight_sumsq``: (B,) ``sum_c w_c^2`` of each cycle's average.
    """

    lag: NDArray[np.complexfloating] | None
    weight_sumsq: NDArray[np.float64]


class VelocityEstimator:
    """Radial velocity of targets for one radar.

    Parameters
    ----------
    radar : RadarConfig
    alpha : forgetting factor of the lag-one covariance average (0 = this cycle only).
    """

    def __init__(self, radar: RadarConfig, alpha: float) -> None:
        self.radar = radar
        self.alpha = alpha
        n = radar.chirps_per_cycle
        self.pulse_pair = 2 <= n <= doppler.PULSE_PAIR_MAX_CHIRPS

    def step_block(
        self, cube: NDArray[np.complexfloating], fresh: list[bool], state: VelocityState
    ) -> tuple[VelocityBlock, list[VelocityState]]:
        """The block's averaged lag covariances and the state after each cycle."""
        b = len(fresh)
        if not self.pulse_pair:
            return VelocityBlock(None, np.ones(b)), [state] * b
        lag = doppler.averaged_lag_covariance(state.lag, cube, self.alpha, fresh)
        counts = averaged_counts(state.cycles_averaged, state.lag is not None, fresh)
        sumsq = np.array([weight_power_sum(self.alpha, c, 2) for c in counts])
        states = [VelocityState(lag[j], counts[j]) for j in range(b)]
        return VelocityBlock(lag, sumsq), states

    def velocities(
        self,
        cube: NDArray[np.complexfloating],
        block: VelocityBlock,
        rows: NDArray[np.int64],
        bins: NDArray[np.int64],
        az: NDArray[np.floating[Any]],
        col: NDArray[np.int64],
        noise: NDArray[np.float64],
    ) -> NDArray[np.float64]:
        """Velocity (m/s) of wave ``az[i, col[i]]`` of block cycle ``rows[i]``, bin ``bins[i]``.

        ``az[i]``: all waves of that bin (deg, NaN-padded), for the spatial filter;
        ``noise[i]``: the bin's per-element noise power (CFAR estimate).
        """
        out = np.full(rows.size, np.nan)
        if rows.size == 0 or self.radar.chirps_per_cycle < 2:
            return out
        valid = np.isfinite(az)
        nl = valid.sum(axis=1)
        for lcount in np.unique(nl):
            sel = np.flatnonzero(nl == lcount)
            filt = self._filters(az[sel], col[sel], int(lcount))
            if block.lag is not None:
                c1 = block.lag[rows[sel], :, :, bins[sel]]  # (n, K, K)
                rho = np.einsum("wk,wkl,wl->w", filt, c1, np.conj(filt))
                v = doppler.pulse_pair_velocity_mps(
                    rho, self.radar.wavelength_m, self.radar.chirp_period_s
                )
                pairs = self.radar.chirps_per_cycle - 1
                sigma = np.sum(np.abs(filt) ** 2, axis=1) * noise[sel]
                sigma = sigma * np.sqrt(block.weight_sumsq[rows[sel]] / pairs)
                out[sel] = np.where(np.abs(rho) >= MIN_LAG_SNR * sigma, v, np.nan)
            else:
                x = cube[rows[sel], :, :, bins[sel]]  # (n, N, K)
                s = np.einsum("wk,wnk->wn", filt, x)
                out[sel] = doppler.radial_velocity_mps(
                    s, self.radar.wavelength_m, self.radar.chirp_period_s
                )
        return out

    def _filters(
        self,
        az: NDArray[np.floating[Any]],
        col: NDArray[np.int64],
        lcount: int,
    ) -> NDArray[np.complex128]:
        """(n, K) least-squares filter rows passing wave ``col`` of each bin's ``lcount`` waves."""
        n = az.shape[0]
        cols, a = wave_steering(
            self.radar.num_channels, az, lcount, self.radar.element_spacing_wavelengths
        )  # (n, K, L)
        pinv = steering_pinv(a)  # (n, L, K)
        which = np.argmax(cols == col[:, None], axis=1)
        filt: NDArray[np.complex128] = pinv[np.arange(n), which]
        return filt
