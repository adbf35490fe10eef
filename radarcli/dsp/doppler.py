"""Radial velocity from the slow-time (chirp-to-chirp) phase of a target's amplitude.

Signal model (:mod:`radarcli.radar`): a point echo at radial velocity ``v``
(m/s, > 0 receding) advances the phase of chirp ``n`` by ``4 pi v n T_c /
lambda``, so the chirp-to-chirp phase step is ``phi = 4 pi v T_c / lambda``
and ``v = phi lambda / (4 pi T_c)``, unambiguous for ``|v| < lambda / (4 T_c)``.
"""

from __future__ import annotations

import math

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp.detection import average_step
from radarcli.errors import DspError

#: Up to this many chirps the pulse-pair estimator is used, beyond it a Doppler FFT.
PULSE_PAIR_MAX_CHIRPS = 16


def max_unambiguous_velocity_mps(wavelength_m: float, chirp_period_s: float) -> float:
    """``lambda / (4 T_c)``: velocities are estimated in ``[-v_max, v_max)`` (m/s)."""
    return wavelength_m / (4.0 * chirp_period_s)


def radial_velocity_mps(
    amplitudes: NDArray[np.complexfloating], wavelength_m: float, chirp_period_s: float
) -> NDArray[np.float64]:
    """Radial velocity of each target from its complex amplitude on every chirp.

    Parameters
    ----------
    amplitudes : (D, N) complex
        Each target's amplitude on the ``N`` chirps of one cycle (e.g. the
        range-FFT bin through a spatial filter that passes its direction).
    wavelength_m, chirp_period_s : carrier wavelength (m) and chirp period ``T_c`` (s).

    Returns
    -------
    (D,) float64, m/s, > 0 receding, in ``[-v_max, v_max)``; NaN for ``N = 1``.

    Notes
    -----
    ``N <= 16`` (e.g. the paper's 3 chirps): the pulse-pair estimator, the
    phase of ``sum_n s_{n+1} conj(s_n)`` (the maximum-likelihood estimate of a
    single tone's phase step at high SNR, and unbiased by the amplitude).
    ``N > 16`` (TI frames of 64-256 chirps): the peak of a Hann-windowed Doppler
    FFT zero-padded to at least ``4 N`` points, refined by a parabola through
    the log power of the peak and its neighbours; this separates the target
    from a weaker echo at another speed in the same cell, which the pulse
    pair would average.
    """
    s = np.asarray(amplitudes)
    if s.ndim != 2:
        raise DspError(f"amplitudes shape {s.shape} must be (targets, chirps)")
    if not (wavelength_m > 0 and chirp_period_s > 0):
        raise DspError(
            f"wavelength_m = {wavelength_m!r} and chirp_period_s = {chirp_period_s!r} must be > 0"
        )
    d, n = s.shape
    if n < 2 or d == 0:
        return np.full(d, np.nan)
    if n <= PULSE_PAIR_MAX_CHIRPS:
        lag = np.sum(s[:, 1:] * np.conj(s[:, :-1]), axis=1)
        step = np.angle(lag)
    else:
        nfft = 1 << max(2, math.ceil(math.log2(4 * n)))
        spec = np.fft.fft(s * np.hanning(n + 2)[1:-1], n=nfft, axis=1)
        power = np.log(np.maximum(np.abs(spec) ** 2, 1e-300))
        k = np.argmax(power, axis=1)
        rows = np.arange(d)
        y_m, y_0, y_p = power[rows, k - 1], power[rows, k], power[rows, (k + 1) % nfft]
        den = y_m - 2.0 * y_0 + y_p
        with np.errstate(divide="ignore", invalid="ignore"):
            off = np.where(den < 0, 0.5 * (y_m - y_p) / den, 0.0)
        f = (k + np.clip(off, -0.5, 0.5)) / nfft
        step = 2.0 * np.pi * (np.mod(f + 0.5, 1.0) - 0.5)
    v = step * wavelength_m / (4.0 * np.pi * chirp_period_s)
    vmax = max_unambiguous_velocity_mps(wavelength_m, chirp_period_s)
    return np.where(v >= vmax, v - 2 * vmax, v).astype(np.float64)


def lag_covariance(cube: NDArray[np.complexfloating]) -> NDArray[np.complexfloating]:
    """Chirp-to-chirp (lag one) covariance of every range bin of a block of cycles.

    ``C1[b] = 1/(N-1) sum_n x_{n+1}[b] x_n[b]^H`` over the chirps of each cycle:
    (B, N, K, bins) range cubes in, (B, K, K, bins) out (bins last, as in the
    cube) in the cube's complex precision (N >= 2).
    Noise averages out of it (independent chirps); a wave of steering ``a`` and
    velocity ``v`` contributes ``p e^{j phi} a a^H`` with ``phi`` the Doppler
    phase step, so ``w C1 w^H`` for a filter ``w`` that passes only that wave
    has the phase ``phi``.
    """
    return averaged_lag_covariance(None, cube, 0.0, [True] * np.shape(cube)[0])


def averaged_lag_covariance(
    previous: NDArray[np.complexfloating] | None,
    cube: NDArray[np.complexfloating],
    alpha: float,
    fresh: list[bool],
) -> NDArray[np.complexfloating]:
    """Eq. 23 over the :func:`lag_covariance` of each cycle of a block, ``(B, K, K, bins)``.

    Bit-identical to ``average_maps(previous, lag_covariance(cube), alpha, fresh)``
    (:func:`radarcli.dsp.detection.average_maps`), computed cycle by cycle: one
    cycle's (K, K, bins) products (128 KB in complex64 for K = 8, 256 bins)
    stay in cache while they are averaged, where a block's worth of them
    (several MB) went through memory twice.

    Each cycle is summed as N - 1 broadcast outer products over whole
    (K, K, bins) planes rather than a batched matmul: each product is
    (K x (N-1)) @ ((N-1) x K) with N - 1 = 2 on the reference radar, far too
    small for BLAS, and the batched matmul's per-matrix loop took twice as long.
    """
    c = np.asarray(cube)
    if c.ndim != 4 or c.shape[1] < 2:
        raise DspError(f"cube shape {c.shape} must be (B, N >= 2, K, bins)")
    b, n, k, nb = c.shape
    cc = np.conj(c)
    out = np.empty((b, k, k, nb), dtype=c.dtype)
    lag = np.empty((k, k, nb), dtype=c.dtype)
    # 1 / (N - 1) on the real and imaginary parts: the values of ``lag /= N - 1`` (NumPy
    # divides a complex by a real-valued one as a product with the reciprocal; only the
    # sign of an exact zero can differ), without its complex division per element, which
    # was 8 % of the instructions of `process` without images
    lag_parts = lag.view(lag.real.dtype)
    scale = lag_parts.dtype.type(1) / lag_parts.dtype.type(n - 1)
    prev = previous
    for j in range(b):
        np.multiply(c[j, 1, :, None, :], cc[j, 0, None, :, :], out=lag)
        for i in range(1, n - 1):
            lag += c[j, i + 1, :, None, :] * cc[j, i, None, :, :]
        lag_parts *= scale
        average_step(None if fresh[j] else prev, lag, alpha, out[j])
        prev = out[j]
    return out


def pulse_pair_velocity_mps(
    lag_product: NDArray[np.complexfloating], wavelength_m: float, chirp_period_s: float
) -> NDArray[np.float64]:
    """Radial velocity (m/s, > 0 receding) from lag-one products ``s_{n+1} conj(s_n)`` (any shape).

    ``v = angle(product) lambda / (4 pi T_c)``, in ``[-v_max, v_max)``.
    """
    v = np.angle(lag_product) * wavelength_m / (4.0 * np.pi * chirp_period_s)
    vmax = max_unambiguous_velocity_mps(wavelength_m, chirp_period_s)
    return np.where(v >= vmax, v - 2 * vmax, v).astype(np.float64)
