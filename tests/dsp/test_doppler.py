"""Radial velocity from the chirp-to-chirp phase: pulse pair, Doppler FFT, lag-one covariance."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.dsp import detection as ddet
from radarcli.dsp import doppler
from radarcli.dsp.steering import steering_matrix
from radarcli.errors import DspError
from radarcli.radar import RadarConfig

RADAR = RadarConfig()  # 76.5 GHz, T_c = 40 us: v_max = 24.49 m/s
LAM, TC = RADAR.wavelength_m, RADAR.chirp_period_s
VMAX = doppler.max_unambiguous_velocity_mps(LAM, TC)


def _tones(velocity_mps: np.ndarray, n: int, amplitude: complex = 0.3 * np.exp(1.1j)) -> np.ndarray:
    """(D, N) noiseless echoes: phase step 4 pi v T_c / lambda per chirp (radarcli.radar)."""
    step = 4 * np.pi * np.asarray(velocity_mps, dtype=np.float64) * TC / LAM
    return amplitude * np.exp(1j * np.outer(step, np.arange(n)))


def test_max_unambiguous_velocity() -> None:
    assert VMAX == pytest.approx(LAM / (4 * TC), rel=1e-15)
    assert VMAX == pytest.approx(RADAR.max_velocity_mps, rel=1e-15)
    assert VMAX == pytest.approx(24.4928, abs=1e-4)


@pytest.mark.parametrize("n", [2, 3, 8, 16])
def test_pulse_pair_exact_on_a_noiseless_tone(n: int) -> None:
    v = np.array([-24.4, -17.0, -10.0, -0.5, 0.0, 0.01, 3.0, 17.3, 24.4])
    est = doppler.radial_velocity_mps(_tones(v, n), LAM, TC)
    assert est.dtype == np.float64 and est.shape == v.shape
    np.testing.assert_allclose(est, v, rtol=0, atol=1e-9)


def test_sign_convention_phase_growing_with_chirp_is_receding() -> None:
    s = np.exp(0.5j * np.arange(3))[None, :]  # phase grows with n
    v = doppler.radial_velocity_mps(s, LAM, TC)[0]
    assert v > 0
    assert v == pytest.approx(0.5 * LAM / (4 * np.pi * TC), rel=1e-12)
    assert doppler.radial_velocity_mps(np.conj(s), LAM, TC)[0] == pytest.approx(-v, rel=1e-12)


@pytest.mark.parametrize("n", [3, 64])
def test_velocities_beyond_vmax_wrap(n: int) -> None:
    v = np.array([VMAX + 2.0, -VMAX - 3.0, 3 * VMAX + 1.0])
    expected = np.array([-VMAX + 2.0, VMAX - 3.0, -VMAX + 1.0])
    est = doppler.radial_velocity_mps(_tones(v, n), LAM, TC)
    np.testing.assert_allclose(est, expected, atol=1e-9 if n == 3 else 1e-3)
    assert np.all((est >= -VMAX) & (est < VMAX))


def test_one_chirp_gives_nan_and_bad_input_raises() -> None:
    est = doppler.radial_velocity_mps(np.ones((4, 1), np.complex64), LAM, TC)
    assert est.shape == (4,) and np.all(np.isnan(est))
    assert doppler.radial_velocity_mps(np.ones((0, 3), complex), LAM, TC).shape == (0,)
    with pytest.raises(DspError, match="amplitudes shape"):
        doppler.radial_velocity_mps(np.ones(3, complex), LAM, TC)
    with pytest.raises(DspError, match="must be > 0"):
        doppler.radial_velocity_mps(np.ones((1, 3), complex), 0.0, TC)


@pytest.mark.parametrize("n", [64, 128])
def test_doppler_fft_on_a_noiseless_tone_off_the_bin_grid(n: int) -> None:
    # 1001 velocities at arbitrary fractions of a Doppler bin (2 v_max / N) over the whole span.
    # The Hann main lobe's log power is nearly a parabola and the FFT is zero-padded 4x, so the
    # interpolation error is tiny: measured at most 2.0e-4 of a bin for N = 64 and 128 (about
    # 1.5e-4 m/s at N = 64). The bound 5e-4 bins leaves a margin of 2.5 over the measured worst.
    dv = 2 * VMAX / n
    v = np.linspace(-n / 2 + 0.5, n / 2 - 1.5, 1001) * dv + 0.123 * dv
    est = doppler.radial_velocity_mps(_tones(v, n), LAM, TC)
    err_bins = np.abs(est - v) / dv
    assert np.max(err_bins) < 5e-4


def test_doppler_fft_not_biased_by_a_weaker_echo_at_another_speed() -> None:
    # An echo 10 dB weaker 6 bins away: the FFT peak stays within 0.005 bins (measured 0.0009);
    # the pulse pair of the same amplitudes averages the two (0.46 bins off).
    n = 64
    dv = 2 * VMAX / n
    v1, v2 = 3.3 * dv, 9.3 * dv
    s = _tones(np.array([v1]), n, 1.0) + _tones(np.array([v2]), n, 0.3 * np.exp(1j))
    assert abs(doppler.radial_velocity_mps(s, LAM, TC)[0] - v1) < 0.005 * dv
    pair = doppler.pulse_pair_velocity_mps(np.sum(s[0, 1:] * np.conj(s[0, :-1])), LAM, TC)
    assert abs(pair - v1) > 0.3 * dv


@pytest.mark.parametrize("n", [64, 128])
def test_doppler_fft_rmse_near_cramer_rao_bound(n: int) -> None:
    # 0 dB per chirp (18 and 21 dB over the frame, far above the threshold SNR). The tone
    # frequency CRB is var(f) = 6 / ((2 pi)^2 SNR N (N^2 - 1)) cycles/chirp; v = f lambda / (2 T_c).
    # The Hann window spends some of the SNR: the RMSE is measured at 1.4-1.7 x the bound over
    # six seeds; at 200 trials the RMSE itself scatters by ~5 %.
    rng = np.random.default_rng(12)
    trials, snr = 200, 1.0
    v = rng.uniform(-0.8 * VMAX, 0.8 * VMAX, trials)
    phase0 = rng.uniform(0, 2 * np.pi, (trials, 1))
    s = _tones(v, n, 1.0) * np.exp(1j * phase0)
    noise = (rng.standard_normal((trials, n)) + 1j * rng.standard_normal((trials, n))) / math.sqrt(
        2
    )
    est = doppler.radial_velocity_mps(s + noise / math.sqrt(snr), LAM, TC)
    rmse = float(np.sqrt(np.mean((est - v) ** 2)))
    crb_f = 6.0 / ((2 * np.pi) ** 2 * snr * n * (n**2 - 1))
    crb_v = math.sqrt(crb_f) * LAM / (2 * TC)
    assert 0.9 * crb_v < rmse < 2.0 * crb_v, (rmse, crb_v)


# ---- lag-one covariance ---------------------------------------------------------


def test_lag_covariance_equals_explicit_sum() -> None:
    rng = np.random.default_rng(3)
    shape = (2, 4, 3, 5)  # (B, N, K, bins)
    cube = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    c1 = doppler.lag_covariance(cube)
    assert c1.shape == (2, 3, 3, 5) and c1.dtype == np.complex128
    for b in range(2):
        for r in range(5):
            ref = sum(np.outer(cube[b, i + 1, :, r], np.conj(cube[b, i, :, r])) for i in range(3))
            np.testing.assert_allclose(c1[b, :, :, r], ref / 3, rtol=1e-12)
    # Out in the cube's complex precision.
    c64 = doppler.lag_covariance(cube.astype(np.complex64))
    assert c64.dtype == np.complex64
    np.testing.assert_allclose(c64, c1, rtol=1e-5, atol=1e-5)
    # Batched over B equals per cycle.
    for b in range(2):
        np.testing.assert_allclose(doppler.lag_covariance(cube[b : b + 1])[0], c1[b], rtol=1e-14)
    with pytest.raises(DspError, match="N >= 2"):
        doppler.lag_covariance(cube[:, :1])


@pytest.mark.parametrize("dtype", [np.complex64, np.complex128])
def test_averaged_lag_covariance_is_the_average_of_the_lags_bit_for_bit(dtype: type) -> None:
    rng = np.random.default_rng(4)
    shape = (7, 3, 4, 6)  # (B, N, K, bins)
    cube = (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(dtype)
    prev = doppler.lag_covariance(cube[:1])[0] * 2
    fresh = [False, False, True, False, False, False, True]
    for previous in (prev, None):
        ref = ddet.average_maps(previous, doppler.lag_covariance(cube), 0.8, fresh)
        out = doppler.averaged_lag_covariance(previous, cube, 0.8, fresh)
        assert out.dtype == dtype
        np.testing.assert_array_equal(out, ref)
    # and by hand: the recursion of eq. 23 from the previous average
    one = doppler.lag_covariance(cube)
    np.testing.assert_allclose(
        doppler.averaged_lag_covariance(prev, cube, 0.8, [False] * 7)[1],
        0.8 * (0.8 * prev + 0.2 * one[0]) + 0.2 * one[1],
        rtol=1e-5 if dtype == np.complex64 else 1e-13,
        atol=1e-5 if dtype == np.complex64 else 0.0,
    )


@pytest.mark.parametrize("v", [-20.0, -3.0, 7.5, 24.0])
def test_lag_covariance_of_a_wave_has_its_doppler_phase(v: float) -> None:
    k, n, amp = 8, 3, 0.7 * np.exp(0.4j)
    a = steering_matrix(k, [12.0], 0.5)[:, 0]
    phi = 4 * np.pi * v * TC / LAM
    cube = np.zeros((1, n, k, 4), complex)
    cube[0, :, :, 2] = amp * np.exp(1j * phi * np.arange(n))[:, None] * a[None, :]
    c1 = doppler.lag_covariance(cube)[0, :, :, 2]
    rho = np.vdot(a, c1 @ a)  # a^H C1 a = |A|^2 K^2 e^{j phi}
    assert abs(rho) == pytest.approx(abs(amp) ** 2 * k**2, rel=1e-12)
    assert np.angle(rho) == pytest.approx(np.angle(np.exp(1j * phi)), abs=1e-12)
    assert doppler.pulse_pair_velocity_mps(rho, LAM, TC) == pytest.approx(v, abs=1e-9)
    assert np.all(doppler.lag_covariance(cube)[0][..., [0, 1, 3]] == 0)


def test_pulse_pair_velocity_any_shape_and_wraps() -> None:
    v = np.array([[-10.0, 0.0], [5.0, VMAX + 1.0]])
    prod = 2.5 * np.exp(1j * 4 * np.pi * v * TC / LAM)
    est = doppler.pulse_pair_velocity_mps(prod, LAM, TC)
    assert est.shape == (2, 2) and est.dtype == np.float64
    np.testing.assert_allclose(est, [[-10.0, 0.0], [5.0, -VMAX + 1.0]], atol=1e-9)
