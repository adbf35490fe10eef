"""Range FFT: amplitude, bin placement, one-sided real ADC, DC removal, precision."""

from __future__ import annotations

import numpy as np
import pytest

from radarcli.dsp import range_axis_m, range_fft
from radarcli.errors import DspError


def _tone(S: int, b: float, amp: complex, *, real: bool = False) -> np.ndarray:
    t = np.arange(S)
    z = amp * np.exp(2j * np.pi * b * t / S)
    return (z.real if real else z)[None, None, :]


@pytest.mark.parametrize("window", ["hann", "boxcar", ("kaiser", 8.0), "hamming"])
def test_complex_tone_peak_amplitude_and_bin(window: object) -> None:
    S, b, amp = 256, 37, 0.3 * np.exp(1j * 0.7)
    cube = range_fft(_tone(S, b, amp), window=window)
    assert cube.shape == (1, 1, S)
    assert int(np.argmax(np.abs(cube[0, 0]))) == b
    np.testing.assert_allclose(cube[0, 0, b], amp, rtol=1e-12)


def test_real_tone_is_one_sided_with_amplitude_and_phase() -> None:
    S, b, amp = 128, 21, 0.8 * np.exp(-1j * 1.1)
    cube = range_fft(_tone(S, b, amp, real=True), adc_kind="real")
    assert cube.shape == (1, 1, S // 2)
    assert int(np.argmax(np.abs(cube[0, 0]))) == b
    np.testing.assert_allclose(cube[0, 0, b], amp, rtol=1e-12)


def test_dc_removal_kills_offset_but_keeps_tone() -> None:
    S = 64
    x = _tone(S, 10, 1.0) + 0.5
    with_dc = range_fft(x)
    no_dc = range_fft(x, remove_dc=True)
    assert abs(with_dc[0, 0, 0]) == pytest.approx(0.5, rel=1e-9)
    assert abs(no_dc[0, 0, 0]) < 1e-12
    np.testing.assert_allclose(no_dc[0, 0, 10], 1.0, rtol=1e-12)


def test_precision_follows_input() -> None:
    x = np.ones((3, 4, 32), dtype=np.complex64)
    assert range_fft(x).dtype == np.complex64
    assert range_fft(x.astype(np.complex128)).dtype == np.complex128
    assert range_fft(np.ones((3, 4, 32), np.float32), adc_kind="real").dtype == np.complex64


def test_channel_phase_survives_the_fft() -> None:
    """The per-channel phase -k mu of radarcli.radar is untouched by range processing."""
    S, K, mu = 64, 8, 0.4
    x = _tone(S, 5, 1.0) * np.exp(-1j * mu * np.arange(K))[None, :, None]
    cube = range_fft(x)
    np.testing.assert_allclose(np.angle(cube[0, 1:, 5] / cube[0, :-1, 5]), -mu, atol=1e-12)


def test_range_axis() -> None:
    np.testing.assert_allclose(range_axis_m(4, 0.75), [0.0, 0.75, 1.5, 2.25])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"adc": np.ones((4, 32))}, "adc"),
        ({"adc": np.ones((1, 2, 8)), "window": "no-such-window"}, "window"),
        ({"adc": np.ones((1, 2, 8)), "adc_kind": "iq"}, "adc_kind"),
        ({"adc": np.full((1, 2, 8), np.nan)}, "non-finite"),
        ({"adc": np.ones((1, 2, 8), complex), "adc_kind": "real"}, "complex"),
    ],
)
def test_bad_input(kwargs: dict, match: str) -> None:
    with pytest.raises(DspError, match=match):
        range_fft(**kwargs)
    with pytest.raises(ValueError):
        range_fft(**kwargs)


def test_bad_axis_arguments() -> None:
    with pytest.raises(DspError, match="num_bins"):
        range_axis_m(0, 1.0)
    with pytest.raises(DspError, match="range_resolution_m"):
        range_axis_m(4, -1.0)


def test_block_of_cycles_equals_each_cycle() -> None:
    rng = np.random.default_rng(5)
    adc = rng.standard_normal((4, 3, 2, 64)) + 1j * rng.standard_normal((4, 3, 2, 64))
    for kind, x in (("complex", adc), ("real", adc.real)):
        block = range_fft(x, adc_kind=kind, remove_dc=True)
        for j in range(4):
            np.testing.assert_array_equal(block[j], range_fft(x[j], adc_kind=kind, remove_dc=True))
