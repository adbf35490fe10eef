"""Physics of the ADC synthesis: range bin, array phase, Doppler phase, SNR, quantization."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.radar import SPEED_OF_LIGHT_MPS, RadarConfig
from radarcli.sim.scene import AMPLITUDE_CODES, ScattererSet
from radarcli.sim.synth import (
    ClippingWarning,
    echo_amplitude_v,
    echoes,
    noise_power_v2,
    quantize,
    synthesize_cycle,
    synthesize_cycle_counted,
)


def make_scatterers(
    range_m: list[float],
    azimuth_deg: list[float],
    velocity_mps: list[float] | None = None,
    rcs_dbsm: list[float] | None = None,
    amplitude: str = "constant",
) -> ScattererSet:
    n = len(range_m)
    return ScattererSet(
        range_m=np.asarray(range_m, dtype=np.float64),
        azimuth_rad=np.radians(np.asarray(azimuth_deg, dtype=np.float64)),
        radial_velocity_mps=np.asarray(velocity_mps or [0.0] * n, dtype=np.float64),
        rcs_dbsm=np.asarray(rcs_dbsm or [10.0] * n, dtype=np.float64),
        amplitude_code=np.full(n, AMPLITUDE_CODES[amplitude], dtype=np.int64),
        owner=np.arange(n, dtype=np.int64),
    )


CFG = RadarConfig()
HI_SNR = RadarConfig(snr_ref_db=60.0)  # phase tests: noise phase error ~ 1 mrad


def range_fft(adc: np.ndarray, cfg: RadarConfig) -> np.ndarray:
    """Rectangular-window range FFT over samples: (N, K, bins)."""
    spec = np.fft.fft(adc.astype(np.complex128), axis=-1)
    return spec[..., : cfg.num_range_bins]


def unit_gains(n_scat: int, cfg: RadarConfig) -> np.ndarray:
    return np.ones((n_scat, cfg.chirps_per_cycle), dtype=np.complex128)


def test_echo_matches_signal_model_of_radar_module() -> None:
    """Oracle: x[n,k,t] = A exp(j(2 pi f_b t + 4 pi (R + v n Tc)/lambda - k mu)), summed."""
    cfg = RadarConfig(
        num_channels=6, chirps_per_cycle=4, samples_per_chirp=64, sample_rate_hz=2.5e6
    )
    r, az, v, rcs = [23.7, 61.2], [7.5, -20.0], [3.0, -11.0], [10.0, 4.0]
    scat = make_scatterers(r, az, v, rcs)
    got = echoes(cfg, scat, unit_gains(2, cfg))
    n = np.arange(cfg.chirps_per_cycle)[:, None, None]
    k = np.arange(cfg.num_channels)[None, :, None]
    t = (np.arange(cfg.samples_per_chirp) / cfg.sample_rate_hz)[None, None, :]
    lam = SPEED_OF_LIGHT_MPS / cfg.carrier_hz
    want = np.zeros_like(got)
    for ri, ai, vi, ci in zip(r, az, v, rcs, strict=True):
        amp = echo_amplitude_v(cfg, np.array([ri]), np.array([ci]))[0]
        fb = 2 * ri * cfg.bandwidth_hz / cfg.chirp_duration_s / SPEED_OF_LIGHT_MPS
        mu = 2 * math.pi * 0.5 * math.sin(math.radians(ai))
        want += amp * np.exp(
            1j
            * (
                2 * math.pi * fb * t
                + 4 * math.pi * (ri + vi * n * cfg.chirp_period_s) / lam
                - k * mu
            )
        )
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)


@pytest.mark.parametrize(
    ("adc_kind", "range_m"),
    [
        *[("complex", r) for r in (12.0, 45.3, 150.2, 191.0)],
        *[("real", r) for r in (12.0, 37.5, 45.3, 95.0)],
    ],
)
def test_range_fft_peak_in_expected_bin(adc_kind: str, range_m: float) -> None:
    cfg = RadarConfig(adc_kind=adc_kind)  # type: ignore[arg-type]
    assert range_m < cfg.max_range_m
    adc = synthesize_cycle(cfg, make_scatterers([range_m], [3.0]), np.random.default_rng(1))
    power = (np.abs(range_fft(adc, cfg)) ** 2).mean(axis=(0, 1))
    assert int(np.argmax(power)) == round(range_m / cfg.range_resolution_m)


@pytest.mark.parametrize("azimuth_deg", [-25.0, -4.0, 0.0, 2.0, 30.0])
def test_inter_element_phase_step_matches_azimuth(azimuth_deg: float) -> None:
    adc = synthesize_cycle(HI_SNR, make_scatterers([37.5], [azimuth_deg]), np.random.default_rng(2))
    x = range_fft(adc, HI_SNR)[:, :, 50]  # (N, K) at the target bin
    step = np.angle(np.sum(x[:, 1:] * np.conj(x[:, :-1])))
    mu = 2 * math.pi * CFG.element_spacing_wavelengths * math.sin(math.radians(azimuth_deg))
    # channel k has phase -k mu: a target to the left (azimuth > 0) gives a negative step
    assert step == pytest.approx(-mu, abs=0.01)


@pytest.mark.parametrize("velocity_mps", [-15.0, -2.0, 0.0, 4.0, 20.0])
def test_chirp_to_chirp_phase_matches_radial_velocity(velocity_mps: float) -> None:
    scat = make_scatterers([37.5], [0.0], [velocity_mps])
    adc = synthesize_cycle(HI_SNR, scat, np.random.default_rng(3))
    x = range_fft(adc, HI_SNR)[:, :, 50]
    step = np.angle(np.sum(x[1:] * np.conj(x[:-1])))
    want = 4 * math.pi * velocity_mps * CFG.chirp_period_s / CFG.wavelength_m
    wrapped = (want + math.pi) % (2 * math.pi) - math.pi
    assert step == pytest.approx(wrapped, abs=0.01)


def measured_snr_db(cfg: RadarConfig, range_m: float, rcs_dbsm: float, cycles: int) -> float:
    """Per-element SNR after the range FFT: signal bin power over the mean empty-bin power."""
    scat = make_scatterers([range_m], [0.0], rcs_dbsm=[rcs_dbsm])
    b = round(range_m / cfg.range_resolution_m)
    peak, noise = [], []
    for i in range(cycles):
        spec = range_fft(synthesize_cycle(cfg, scat, np.random.default_rng([7, i])), cfg)
        p = np.abs(spec) ** 2
        peak.append(p[..., b].ravel())
        noise.append(np.delete(p, np.s_[b - 3 : b + 4], axis=-1).ravel())
    n = float(np.mean(np.concatenate(noise)))
    return 10 * math.log10(float(np.mean(np.concatenate(peak))) / n - 1.0)


@pytest.mark.parametrize("adc_kind", ["complex", "real"])
def test_measured_snr_matches_configuration(adc_kind: str) -> None:
    cfg = RadarConfig(adc_kind=adc_kind, snr_ref_db=25.0)  # type: ignore[arg-type]
    assert measured_snr_db(cfg, 30.0, 10.0, cycles=20) == pytest.approx(25.0, abs=1.0)
    # radar equation: 60 m is 40 log10(2) = 12.04 dB weaker; +6 dBsm adds 6 dB
    assert measured_snr_db(cfg, 60.0, 16.0, cycles=20) == pytest.approx(25.0 - 12.04 + 6.0, abs=1.0)


def test_noise_is_circular_gaussian_with_configured_power() -> None:
    cfg = RadarConfig(adc_bits=0)
    adc = np.concatenate(
        [synthesize_cycle(cfg, make_scatterers([], []), np.random.default_rng(i)) for i in range(8)]
    )
    sigma2 = noise_power_v2(cfg)
    assert np.mean(np.abs(adc) ** 2) == pytest.approx(sigma2, rel=0.03)
    assert np.mean(adc.real**2) == pytest.approx(sigma2 / 2, rel=0.04)
    assert abs(np.mean(adc.real * adc.imag)) < 0.03 * sigma2  # real and imaginary independent
    assert abs(np.mean(adc**2)) < 0.03 * sigma2  # circular: E[n^2] = 0


def test_real_adc_keeps_real_part() -> None:
    cfg_c, cfg_r = RadarConfig(adc_bits=0), RadarConfig(adc_bits=0, adc_kind="real")
    scat = make_scatterers([20.0, 80.0], [5.0, -12.0], [1.0, -3.0])
    xc = synthesize_cycle(cfg_c, scat, np.random.default_rng(0), noise_dbfs=-200.0)
    xr = synthesize_cycle(cfg_r, scat, np.random.default_rng(0), noise_dbfs=-200.0)
    assert xc.dtype == np.complex64 and xr.dtype == np.float32
    np.testing.assert_allclose(xr, xc.real, atol=1e-7)


def test_same_seed_identical_bytes_other_seed_differs() -> None:
    scat = make_scatterers([30.0, 31.0], [0.0, 2.0], amplitude="per-chirp")
    a = synthesize_cycle(CFG, scat, np.random.default_rng(42))
    b = synthesize_cycle(CFG, scat, np.random.default_rng(42))
    c = synthesize_cycle(CFG, scat, np.random.default_rng(43))
    assert a.tobytes() == b.tobytes()
    assert a.tobytes() != c.tobytes()


def test_quantization_to_adc_bits_and_negligible_at_16_bits() -> None:
    scat = make_scatterers([30.0], [0.0])
    x16 = synthesize_cycle(CFG, scat, np.random.default_rng(5))
    xf = synthesize_cycle(RadarConfig(adc_bits=0), scat, np.random.default_rng(5))
    lsb = CFG.adc_full_scale_v / 2**15
    codes = np.concatenate([x16.real.ravel(), x16.imag.ravel()]) / lsb
    np.testing.assert_allclose(codes, np.rint(codes), atol=1e-3)  # on the code grid
    q_err = np.mean(np.abs(x16.astype(np.complex128) - xf) ** 2)
    assert q_err == pytest.approx(2 * lsb**2 / 12, rel=0.1)  # uniform rounding noise
    assert 10 * math.log10(q_err / noise_power_v2(CFG)) < -35  # negligible against thermal


def test_clipping_at_full_scale_warns() -> None:
    cfg = RadarConfig(adc_bits=8, snr_ref_db=100.0)
    with pytest.warns(ClippingWarning, match="exceeded full scale"):
        adc = synthesize_cycle(cfg, make_scatterers([30.0], [0.0]), np.random.default_rng(0))
    top = cfg.adc_full_scale_v * 127 / 128
    assert np.max(adc.real) == pytest.approx(top) and np.min(adc.real) == pytest.approx(-1.0)


def test_no_clipping_for_close_strong_target_at_default() -> None:
    # a 20 dBsm target at 5 m is 61 dB above the reference echo: still below full scale
    scat = make_scatterers([5.0], [0.0], rcs_dbsm=[20.0])
    adc, clipped = synthesize_cycle_counted(CFG, scat, np.random.default_rng(0))
    assert clipped == 0
    peak = max(np.max(np.abs(adc.real)), np.max(np.abs(adc.imag)))
    assert 0.1 * CFG.adc_full_scale_v < peak < CFG.adc_full_scale_v  # strong, yet not clipped


def test_quantize_rounds_and_clips_codes() -> None:
    x = np.array([0.0, 0.49, 0.51, -0.51, 5.0, -5.0]) / 4
    q, clipped = quantize(x, 3, 1.0)  # codes -4..3, LSB 0.25 V
    np.testing.assert_allclose(q, [0.0, 0.0, 0.25, -0.25, 0.75, -1.0])
    assert clipped == 2


def _target_bin(adc: np.ndarray, b: int = 40) -> np.ndarray:
    return range_fft(adc, CFG)[:, :, b]  # (N, K)


def test_per_chirp_amplitudes_are_uncorrelated_across_chirps() -> None:
    scat = make_scatterers([30.0], [0.0], amplitude="per-chirp")
    x = np.array(
        [
            _target_bin(synthesize_cycle(CFG, scat, np.random.default_rng(i)))[:, 0]
            for i in range(400)
        ]
    )
    corr = np.mean(x[:, 0] * np.conj(x[:, 1])) / np.mean(np.abs(x[:, 0]) ** 2)
    assert abs(corr) < 0.15
    # mean power equals the radar equation (plus noise, 30 dB below)
    s = CFG.samples_per_chirp
    want = (s * echo_amplitude_v(CFG, np.array([30.0]), np.array([10.0]))[0]) ** 2
    assert np.mean(np.abs(x) ** 2) == pytest.approx(want * 1.001, rel=0.15)


def test_per_cycle_amplitude_constant_within_cycle_new_each_cycle() -> None:
    scat = make_scatterers([30.0], [0.0], amplitude="per-cycle")
    x = np.array(
        [
            _target_bin(synthesize_cycle(CFG, scat, np.random.default_rng(i)))[:, 0]
            for i in range(200)
        ]
    )
    within = np.mean(x[:, 0] * np.conj(x[:, 2])) / np.mean(np.abs(x[:, 0]) ** 2)
    assert abs(within) > 0.99  # coherent over the chirps of one cycle
    across = np.mean(x[1:, 0] * np.conj(x[:-1, 0])) / np.mean(np.abs(x[:, 0]) ** 2)
    assert abs(across) < 0.2  # independent from cycle to cycle
    power = np.abs(x[:, 0]) ** 2 / np.mean(np.abs(x[:, 0]) ** 2)
    assert np.std(power) == pytest.approx(1.0, abs=0.2)  # Swerling 1: exponential power


def test_constant_amplitude_repeats_across_cycles() -> None:
    scat = make_scatterers([30.0], [0.0], amplitude="constant")
    x = np.array(
        [
            _target_bin(synthesize_cycle(CFG, scat, np.random.default_rng(i)))[0, 0]
            for i in range(50)
        ]
    )
    assert np.std(np.abs(x)) / np.mean(np.abs(x)) < 0.1  # only noise (30 dB down) varies it


def test_many_scatterers_chunked_equals_sum_of_singles() -> None:
    rng = np.random.default_rng(9)
    r = list(rng.uniform(5, 180, 2500))
    az = list(rng.uniform(-50, 50, 2500))
    v = list(rng.uniform(-20, 20, 2500))
    whole = echoes(CFG, make_scatterers(r, az, v), unit_gains(2500, CFG))
    parts = sum(
        echoes(
            CFG,
            make_scatterers(r[i : i + 700], az[i : i + 700], v[i : i + 700]),
            unit_gains(len(r[i : i + 700]), CFG),
        )
        for i in range(0, 2500, 700)
    )
    np.testing.assert_allclose(whole, parts, rtol=1e-9, atol=1e-12)
