"""Vectorised FMCW ADC synthesis: echoes, thermal noise, quantization and clipping.

Implements the signal model of :mod:`radarcli.radar` exactly: a scatterer at range ``R``
(m), radial velocity ``v`` (m/s, > 0 receding) and azimuth ``theta`` contributes, on chirp
``n``, channel ``k``, fast-time sample ``t = s / sample_rate_hz``,

    A g[n] exp(j (2 pi f_b t + 4 pi (R + v n T_c) / lambda - k mu)),

``f_b = 2 R |slope| / c``, ``mu = 2 pi d sin(theta) / lambda``, ``T_c = chirp_period_s``;
``g[n]`` is the amplitude model's unit-power gain (1, per chirp or per cycle).

Amplitude (radar equation). The thermal noise is complex Gaussian with total power
``sigma^2 = (adc_full_scale_v * 10**(noise_dbfs / 20))**2`` per sample (default
``noise_dbfs = -60``: 1 mV rms at 1 V full scale, i.e. about 33 LSB rms at 16 bits, so
quantization noise is about 38 dB below it; a target would need about 60 dB more power
than the noise floor per sample to clip). After a rectangular-window range FFT over ``S``
samples a tone of amplitude ``A`` has per-element SNR ``S A**2 / sigma**2``; the reference
amplitude is chosen so that a target of ``ref_rcs_dbsm`` at ``ref_range_m`` has
``snr_ref_db``, and ``A**2`` scales as ``rcs / R**4`` from there.

Real ADC keeps the real part of the echo; its real noise has variance ``sigma**2 / 4`` so
that the one-sided range FFT gives the same per-element SNR, ``S (A/2)**2 / (S sigma**2 /
4)``, as the complex ADC.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
from numpy.typing import NDArray

from radarcli.radar import SPEED_OF_LIGHT_MPS, RadarConfig
from radarcli.sim.scene import AMPLITUDE_CODES, ScattererSet

DEFAULT_NOISE_DBFS = -60.0
_CHUNK = 2048  # scatterers per matrix product: bounds memory at ~ _CHUNK * S * 16 bytes


class ClippingWarning(UserWarning):
    """Some ADC samples exceeded full scale and were clipped."""


def noise_power_v2(config: RadarConfig, noise_dbfs: float = DEFAULT_NOISE_DBFS) -> float:
    """Complex thermal noise power per sample, E|n|^2 (V^2), before any real-part selection."""
    return (config.adc_full_scale_v * 10.0 ** (noise_dbfs / 20.0)) ** 2


def reference_amplitude_v(config: RadarConfig, noise_dbfs: float = DEFAULT_NOISE_DBFS) -> float:
    """Tone amplitude (V) of the reference target: ``S A^2 / sigma^2 = 10**(snr_ref_db/10)``."""
    snr = 10.0 ** (config.snr_ref_db / 10.0)
    return math.sqrt(snr * noise_power_v2(config, noise_dbfs) / config.samples_per_chirp)


def echo_amplitude_v(
    config: RadarConfig,
    range_m: NDArray[np.float64],
    rcs_dbsm: NDArray[np.float64],
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> NDArray[np.float64]:
    """Mean echo amplitude (V) by the radar equation, shape of ``range_m``.

    ``A = A_ref * 10**((rcs_dbsm - ref_rcs_dbsm) / 20) * (ref_range_m / range_m)**2``.
    """
    a_ref = reference_amplitude_v(config, noise_dbfs)
    rcs_gain = 10.0 ** ((np.asarray(rcs_dbsm, dtype=np.float64) - config.ref_rcs_dbsm) / 20.0)
    return a_ref * rcs_gain * (config.ref_range_m / np.asarray(range_m, dtype=np.float64)) ** 2


def _unit_gaussian(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.complex128]:
    """Unit-power circular complex Gaussian, E|g|^2 = 1."""
    z = rng.standard_normal((2, *shape))
    return (z[0] + 1j * z[1]) / math.sqrt(2.0)


def amplitude_gains(
    codes: NDArray[np.int64], num_chirps: int, rng: np.random.Generator
) -> NDArray[np.complex128]:
    """Per-chirp complex gains of each scatterer, shape (P, N), unit mean power.

    The draws do not depend on the mix of models (both sets are always drawn), so adding a
    constant scatterer does not change another scatterer's fluctuation for the same seed.
    """
    p = codes.shape[0]
    per_chirp = _unit_gaussian(rng, (p, num_chirps))
    per_cycle = _unit_gaussian(rng, (p, 1))
    gains = np.ones((p, num_chirps), dtype=np.complex128)
    sel = codes == AMPLITUDE_CODES["per-chirp"]
    gains[sel] = per_chirp[sel]
    sel = codes == AMPLITUDE_CODES["per-cycle"]
    gains[sel] = np.broadcast_to(per_cycle[sel], (int(sel.sum()), num_chirps))
    return gains


def echoes(
    config: RadarConfig,
    scat: ScattererSet,
    gains: NDArray[np.complex128],
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> NDArray[np.complex128]:
    """Noise-free complex echo sum, shape (N, K, S), complex128, volts.

    A matrix product over scatterers: ``C[p, (n, k)] @ F[p, t]`` with the chirp/channel
    factor ``C`` and the fast-time tone ``F``, in chunks of scatterers.
    """
    n_ch, k_ch, s = config.chirps_per_cycle, config.num_channels, config.samples_per_chirp
    out = np.zeros((n_ch * k_ch, s), dtype=np.complex128)
    if len(scat) == 0:
        return out.reshape(n_ch, k_ch, s)
    lam = config.wavelength_m
    t = np.arange(s, dtype=np.float64) / config.sample_rate_hz
    n = np.arange(n_ch, dtype=np.float64)
    k = np.arange(k_ch, dtype=np.float64)
    amp = echo_amplitude_v(config, scat.range_m, scat.rcs_dbsm, noise_dbfs)
    f_beat = 2.0 * scat.range_m * abs(config.slope_hz_per_s) / SPEED_OF_LIGHT_MPS
    mu = 2.0 * math.pi * config.element_spacing_wavelengths * np.sin(scat.azimuth_rad)
    for lo in range(0, len(scat), _CHUNK):
        sl = slice(lo, lo + _CHUNK)
        r = scat.range_m[sl, None, None]
        v = scat.radial_velocity_mps[sl, None, None]
        phase = (
            4.0 * math.pi * (r + v * n[None, :, None] * config.chirp_period_s) / lam
            - k[None, None, :] * mu[sl, None, None]
        )
        c = (amp[sl, None, None] * gains[sl, :, None]) * np.exp(1j * phase)  # (P, N, K)
        f = np.exp(2j * math.pi * f_beat[sl, None] * t[None, :])  # (P, S)
        out += c.reshape(c.shape[0], n_ch * k_ch).T @ f
    return out.reshape(n_ch, k_ch, s)


def quantize(
    x: NDArray[np.float64] | NDArray[np.complex128], bits: int, full_scale_v: float
) -> tuple[NDArray[np.float64] | NDArray[np.complex128], int]:
    """Round to ``bits``-bit two's-complement codes, clip at full scale, return volts.

    Codes are ``clip(round(x / full_scale_v * 2**(bits-1)), -2**(bits-1), 2**(bits-1) - 1)``;
    real and imaginary parts separately. Returns ``(codes * full_scale_v / 2**(bits-1),
    number of clipped real components)``. ``bits == 0`` returns ``x`` unchanged.
    """
    if bits == 0:
        return x, 0
    scale = 2.0 ** (bits - 1)
    lo, hi = -scale, scale - 1.0

    def _q(part: NDArray[np.float64]) -> tuple[NDArray[np.float64], int]:
        codes = np.rint(part * (scale / full_scale_v))
        clipped = int(np.count_nonzero((codes < lo) | (codes > hi)))
        return np.clip(codes, lo, hi) * (full_scale_v / scale), clipped

    if np.iscomplexobj(x):
        re, c_re = _q(np.real(x))
        im, c_im = _q(np.imag(x))
        return re + 1j * im, c_re + c_im
    return _q(np.asarray(x, dtype=np.float64))


def synthesize_cycle(
    config: RadarConfig,
    scat: ScattererSet,
    rng: np.random.Generator,
    *,
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> NDArray[np.complex64] | NDArray[np.float32]:
    """One ADC cycle, shape (N, K, S): complex64 (complex ADC) or float32 (real ADC), volts.

    Parameters
    ----------
    config : RadarConfig
    scat : ScattererSet
        Scatterers at the cycle time (ranges must be below ``config.max_range_m``).
    rng : numpy.random.Generator
        Source of the amplitude fluctuations and the noise; draws happen in a fixed order.
    noise_dbfs : float
        Thermal noise power relative to full scale (dB), see the module docstring.

    Warns
    -----
    ClippingWarning
        When any sample exceeds the ADC full scale (it is clipped). Use
        :func:`synthesize_cycle_counted` to get the count instead.
    """
    out, clipped = synthesize_cycle_counted(config, scat, rng, noise_dbfs=noise_dbfs)
    if clipped:
        warnings.warn(
            f"ADC clipping: {clipped} of {out.size * (2 if np.iscomplexobj(out) else 1)} "
            f"sample components exceeded full scale {config.adc_full_scale_v} V",
            ClippingWarning,
            stacklevel=2,
        )
    return out


def sample_components(config: RadarConfig) -> int:
    """Real sample components of one cycle: ``N K S`` (real ADC) or ``2 N K S`` (complex)."""
    n = config.chirps_per_cycle * config.num_channels * config.samples_per_chirp
    return 2 * n if config.adc_kind == "complex" else n


def synthesize_cycle_counted(
    config: RadarConfig,
    scat: ScattererSet,
    rng: np.random.Generator,
    *,
    noise_dbfs: float = DEFAULT_NOISE_DBFS,
) -> tuple[NDArray[np.complex64] | NDArray[np.float32], int]:
    """:func:`synthesize_cycle` without the warning: ``(adc, clipped)``.

    ``clipped`` is the number of real sample components (real and imaginary parts count
    separately) that exceeded full scale and were clipped; the same random draws give the
    same ``adc`` as :func:`synthesize_cycle`.
    """
    shape = (config.chirps_per_cycle, config.num_channels, config.samples_per_chirp)
    gains = amplitude_gains(scat.amplitude_code, config.chirps_per_cycle, rng)
    x = echoes(config, scat, gains, noise_dbfs)
    sigma = math.sqrt(noise_power_v2(config, noise_dbfs))
    noisy: NDArray[np.float64] | NDArray[np.complex128]
    if config.adc_kind == "complex":
        noisy = x + sigma * _unit_gaussian(rng, shape)
    else:
        noisy = x.real + (sigma / 2.0) * rng.standard_normal(shape)
    out, clipped = quantize(noisy, config.adc_bits, config.adc_full_scale_v)
    if config.adc_kind == "complex":
        return out.astype(np.complex64), clipped
    return np.real(out).astype(np.float32), clipped
