"""The radial-velocity stage: two waves in one range bin, separated by the least-squares filter."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.dsp import doppler
from radarcli.radar import RadarConfig
from radarcli.velocity import MIN_LAG_SNR, VelocityBlock, VelocityEstimator, VelocityState

AZ_DEG = (0.0, 4.0)  # inside one beam of K = 8 (null-to-null 29 deg)
V_MPS = (3.0, -5.0)
BINS, B0 = 12, 5


def _two_waves(radar: RadarConfig, amplitudes: np.ndarray) -> np.ndarray:
    """(B, N, K, bins) cube: in bin B0, x[n, k] = sum_i A_i e^{j 4 pi v_i n T_c / lambda} a_k.

    ``a_k = e^{-j k mu}``, ``mu = 2 pi d sin(theta)`` (the signal model of radarcli.radar),
    written out here rather than taken from steering_matrix. ``amplitudes``: (B, 2).
    """
    b = amplitudes.shape[0]
    n = np.arange(radar.chirps_per_cycle)[:, None]
    k = np.arange(radar.num_channels)[None, :]
    cube = np.zeros((b, n.size, k.size, BINS), np.complex128)
    for i, (az, v) in enumerate(zip(AZ_DEG, V_MPS, strict=True)):
        mu = 2 * np.pi * radar.element_spacing_wavelengths * np.sin(np.deg2rad(az))
        doppler_phase = 4 * np.pi * v * n * radar.chirp_period_s / radar.wavelength_m
        wave = np.exp(1j * doppler_phase) * np.exp(-1j * k * mu)  # (N, K)
        cube[:, :, :, B0] += amplitudes[:, i, None, None] * wave
    return cube


def _fading(rng: np.random.Generator, cycles: int) -> np.ndarray:
    """(cycles, 2) Swerling-1 amplitudes, unit mean power."""
    return (rng.standard_normal((cycles, 2)) + 1j * rng.standard_normal((cycles, 2))) / math.sqrt(2)


def _both_waves(
    est: VelocityEstimator, cube: np.ndarray, block: VelocityBlock, noise: float = 1e-12
) -> np.ndarray:
    """(B, 2) velocities of the waves at 0 and 4 deg of every cycle's bin B0.

    ``noise``: the per-element noise power the estimator is told (tiny: noiseless cubes).
    """
    b = cube.shape[0]
    rows = np.repeat(np.arange(b), 2)
    az = np.tile(np.array(AZ_DEG), (2 * b, 1))
    col = np.tile([0, 1], b)
    nse = np.full(2 * b, noise)
    return est.velocities(cube, block, rows, np.full(2 * b, B0), az, col, nse).reshape(b, 2)


@pytest.mark.parametrize("alpha", [0.0, 0.8])
def test_least_squares_filter_separates_two_waves_noiseless(alpha: float) -> None:
    radar = RadarConfig()  # K = 8, N = 3
    assert (radar.num_channels, radar.chirps_per_cycle) == (8, 3)
    est = VelocityEstimator(radar, alpha)
    assert est.pulse_pair
    amps = _fading(np.random.default_rng(0), 4)
    cube = _two_waves(radar, amps)
    lag, states = est.step_block(cube, [True, False, False, False], VelocityState())
    assert lag.lag is not None and lag.lag.shape == (4, 8, 8, BINS) and len(states) == 4
    assert [s.cycles_averaged for s in states] == [1, 2, 3, 4]
    v = _both_waves(est, cube, lag)
    # The filter of each wave nulls the other exactly, so the Doppler phase is exact (the task
    # asks 0.05 m/s; it holds to 1e-6).
    np.testing.assert_allclose(v, np.tile(V_MPS, (4, 1)), atol=1e-6)


def test_complex64_cube_keeps_its_precision_and_the_answer() -> None:
    radar = RadarConfig()
    est = VelocityEstimator(radar, 0.8)
    cube = _two_waves(radar, _fading(np.random.default_rng(4), 3)).astype(np.complex64)
    lag, states = est.step_block(cube, [True, False, False], VelocityState())
    assert lag.lag is not None and lag.lag.dtype == np.complex64
    assert states[-1].lag is not None and states[-1].lag.dtype == np.complex64
    v = _both_waves(est, cube, lag)
    assert v.dtype == np.float64
    np.testing.assert_allclose(v, np.tile(V_MPS, (3, 1)), atol=1e-3)


def test_wave_column_and_order_of_azimuths() -> None:
    radar = RadarConfig()
    est = VelocityEstimator(radar, 0.0)
    cube = _two_waves(radar, np.array([[1.0, 0.8 * np.exp(1.3j)]]))
    lag, _ = est.step_block(cube, [True], VelocityState())
    # Waves listed as (4, 0) deg, NaN-padded: column 0 is now the 4 deg wave.
    az = np.array([[4.0, 0.0, np.nan], [4.0, 0.0, np.nan]])
    rows, bins, nse = np.array([0, 0]), np.array([B0, B0]), np.full(2, 1e-12)
    v = est.velocities(cube, lag, rows, bins, az, np.array([0, 1]), nse)
    np.testing.assert_allclose(v, [V_MPS[1], V_MPS[0]], atol=1e-6)


def test_one_wave_filter_is_biased_by_the_other() -> None:
    # The contrast: with only its own wave in the filter (a^H / K, a beamformer), the 0 deg wave
    # picks up the 4 deg one (|a1^H a2| / K = 0.88) and its velocity is metres per second off.
    radar = RadarConfig()
    est = VelocityEstimator(radar, 0.0)
    cube = _two_waves(radar, np.array([[1.0, 0.8 * np.exp(1.3j)]]))
    lag, _ = est.step_block(cube, [True], VelocityState())
    az = np.array([[0.0, np.nan]])
    v = est.velocities(cube, lag, np.array([0]), np.array([B0]), az, np.array([0]), np.ones(1))
    assert abs(v[0] - V_MPS[0]) > 1.0


def test_time_average_converges_on_fading_noisy_waves() -> None:
    # 150 cycles of Swerling-1 waves at 10 dB per element and chirp. One cycle's three chirps
    # give velocities metres per second off (RMSE ~2.5 m/s, weak cycles NaN); the average with
    # alpha = 0.9 (~19 cycles) brings the RMSE after the first 50 cycles to ~0.25 m/s.
    radar = RadarConfig()
    rng = np.random.default_rng(1)
    cycles = 150
    cube = _two_waves(radar, _fading(rng, cycles))
    noise = rng.standard_normal(cube.shape) + 1j * rng.standard_normal(cube.shape)
    cube += math.sqrt(0.1 / 2) * noise
    fresh = [True] + [False] * (cycles - 1)
    rmse = {}
    for alpha in (0.0, 0.9):
        est = VelocityEstimator(radar, alpha)
        lag, _ = est.step_block(cube, fresh, VelocityState())
        v = _both_waves(est, cube, lag, noise=0.1)[50:]
        # one cycle's weak estimates are NaN (unknown); the average keeps nearly all
        known = np.isfinite(v)
        if alpha == 0.9:
            assert known.mean() > 0.95
        err = np.where(known, v, np.nan) - np.array(V_MPS)
        rmse[alpha] = np.sqrt(np.nanmean(err**2, axis=0))
    assert np.all(rmse[0.9] < 0.4), rmse
    assert np.all(rmse[0.9] < 0.25 * rmse[0.0]), rmse


def test_step_block_state_carries_and_fresh_restarts() -> None:
    radar = RadarConfig()
    rng = np.random.default_rng(2)
    cube = _two_waves(radar, _fading(rng, 8))
    cube += 0.3 * (rng.standard_normal(cube.shape) + 1j * rng.standard_normal(cube.shape))
    est = VelocityEstimator(radar, 0.8)
    fresh = [True, False, False, False, False, True, False, False]
    block, states = est.step_block(cube, fresh, VelocityState())
    whole = block.lag
    assert whole is not None
    first, s1 = est.step_block(cube[:3], fresh[:3], VelocityState())
    second, s2 = est.step_block(cube[3:], fresh[3:], s1[-1])
    assert first.lag is not None and second.lag is not None
    np.testing.assert_array_equal(np.concatenate((first.lag, second.lag)), whole)
    np.testing.assert_array_equal(
        np.concatenate((first.weight_sumsq, second.weight_sumsq)), block.weight_sumsq
    )
    np.testing.assert_array_equal(s2[-1].lag, states[-1].lag)
    assert [s.cycles_averaged for s in states] == [1, 2, 3, 4, 5, 1, 2, 3]
    # A fresh cycle is its own lag-one covariance; the next one averages it in.
    np.testing.assert_array_equal(whole[5], doppler.lag_covariance(cube[5:6])[0])
    np.testing.assert_allclose(
        whole[6], 0.8 * whole[5] + 0.2 * doppler.lag_covariance(cube[6:7])[0], rtol=1e-14
    )


def test_many_chirps_take_the_doppler_fft_and_agree() -> None:
    assert VelocityEstimator(RadarConfig(chirps_per_cycle=16), 0.8).pulse_pair
    radar = RadarConfig(chirps_per_cycle=64)
    est = VelocityEstimator(radar, 0.8)
    assert not est.pulse_pair
    amps = _fading(np.random.default_rng(3), 3)
    cube = _two_waves(radar, amps)
    state = VelocityState()
    lag, states = est.step_block(cube, [True, False, False], state)
    assert lag.lag is None and states == [state] * 3
    v = _both_waves(est, cube, lag)
    # Doppler bin 0.77 m/s; the FFT's interpolation error is < 5e-4 bins (tests/dsp/test_doppler).
    np.testing.assert_allclose(v, np.tile(V_MPS, (3, 1)), atol=2e-3)
    # The same answer as the pulse pair of the first 3 chirps.
    short = RadarConfig()
    est3 = VelocityEstimator(short, 0.8)
    lag3, _ = est3.step_block(cube[:, :3], [True, False, False], VelocityState())
    np.testing.assert_allclose(v, _both_waves(est3, cube[:, :3], lag3), atol=2e-3)


def test_one_chirp_gives_nan() -> None:
    radar = RadarConfig(chirps_per_cycle=1)
    est = VelocityEstimator(radar, 0.8)
    cube = _two_waves(radar, np.ones((2, 2), complex))
    lag, _ = est.step_block(cube, [True, False], VelocityState())
    assert lag.lag is None
    v = _both_waves(est, cube, lag)
    assert v.shape == (2, 2) and np.all(np.isnan(v))


def test_no_targets_gives_empty() -> None:
    radar = RadarConfig()
    est = VelocityEstimator(radar, 0.8)
    cube = _two_waves(radar, np.ones((1, 2), complex))
    lag, _ = est.step_block(cube, [True], VelocityState())
    empty = np.zeros(0, np.int64)
    v = est.velocities(cube, lag, empty, empty, np.zeros((0, 2)), empty, np.zeros(0))
    assert v.shape == (0,)


def test_noise_alone_gives_unknown_velocity() -> None:
    """Where the averaged lag product is within MIN_LAG_SNR sigma of noise: NaN, not +-v_max."""
    radar = RadarConfig()
    rng = np.random.default_rng(5)
    cycles, s2 = 400, 0.5
    cube = np.sqrt(s2 / 2) * (
        rng.standard_normal((cycles, 3, 8, BINS)) + 1j * rng.standard_normal((cycles, 3, 8, BINS))
    )
    est = VelocityEstimator(radar, 0.8)
    block, _ = est.step_block(cube, [True] + [False] * (cycles - 1), VelocityState())
    v = _both_waves(est, cube, block, noise=s2)
    # |rho| of noise is about Rayleigh with sigma/sqrt(2) per component: P(> 4 sigma) ~ 1e-7
    assert np.mean(np.isfinite(v)) < 0.01
    assert MIN_LAG_SNR == 4.0
    # the same noise with a 10 dB (per element) wave at 0 deg: known, and right
    strong = cube + _two_waves(radar, np.tile([[np.sqrt(10 * s2), 0.0]], (cycles, 1)))
    block, _ = est.step_block(strong, [True] + [False] * (cycles - 1), VelocityState())
    v0 = _both_waves(est, strong, block, noise=s2)[20:, 0]
    assert np.all(np.isfinite(v0))
    assert np.sqrt(np.mean((v0 - V_MPS[0]) ** 2)) < 0.5  # the bound for the scenes
