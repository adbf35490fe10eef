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
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp import doppler
from radarcli.dsp.detection import average_maps
from radarcli.dsp.steering import steering_matrix
from radarcli.radar import RadarConfig


@dataclass(frozen=True)
class VelocityState:
    """``lag``: (bins, K, K) time-averaged lag-one covariance (the cube's precision), or None."""

    lag: NDArray[np.complexfloating] | None = None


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
    ) -> tuple[NDArray[np.complexfloating] | None, list[VelocityState]]:
        """The (B, bins, K, K) averaged lag covariances of a block (None: not used) and states."""
        if not self.pulse_pair:
            return None, [state] * len(fresh)
        lag = average_maps(state.lag, doppler.lag_covariance(cube), self.alpha, fresh)
        return lag, [VelocityState(lag[j]) for j in range(len(fresh))]

    def velocities(
        self,
        cube: NDArray[np.complexfloating],
        lag: NDArray[np.complexfloating] | None,
        rows: NDArray[np.int64],
        bins: NDArray[np.int64],
        az: NDArray[np.floating[Any]],
        col: NDArray[np.int64],
    ) -> NDArray[np.float64]:
        """Velocity (m/s) of wave ``az[i, col[i]]`` of block cycle ``rows[i]``, bin ``bins[i]``.

        ``az[i]``: all waves of that bin (deg, NaN-padded), for the spatial filter.
        """
        out = np.full(rows.size, np.nan)
        if rows.size == 0 or self.radar.chirps_per_cycle < 2:
            return out
        valid = np.isfinite(az)
        nl = valid.sum(axis=1)
        for lcount in np.unique(nl):
            sel = np.flatnonzero(nl == lcount)
            filt = self._filters(az[sel], valid[sel], col[sel], int(lcount))
            if lag is not None:
                c1 = lag[rows[sel], bins[sel]]  # (n, K, K)
                rho = np.einsum("wk,wkl,wl->w", filt, c1, np.conj(filt))
                out[sel] = doppler.pulse_pair_velocity_mps(
                    rho, self.radar.wavelength_m, self.radar.chirp_period_s
                )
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
        valid: NDArray[np.bool_],
        col: NDArray[np.int64],
        lcount: int,
    ) -> NDArray[np.complex128]:
        """(n, K) least-squares filter rows passing wave ``col`` of each bin's ``lcount`` waves."""
        k = self.radar.num_channels
        n = az.shape[0]
        cols = np.argsort(np.where(valid, az, np.inf), axis=1, kind="stable")[:, :lcount]
        angles = np.take_along_axis(az, cols, 1)
        a = steering_matrix(k, angles.ravel(), self.radar.element_spacing_wavelengths)
        a = np.ascontiguousarray(a.reshape(k, n, lcount).transpose(1, 0, 2))  # (n, K, L)
        pinv = np.linalg.pinv(a)  # (n, L, K)
        which = np.argmax(cols == col[:, None], axis=1)
        filt: NDArray[np.complex128] = pinv[np.arange(n), which]
        return filt
