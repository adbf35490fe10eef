"""Unitary ESPRIT and root-MUSIC: exact noiseless directions, batching, precision, statistics."""

from __future__ import annotations

import numpy as np
import pytest
from _wavesim import plane_waves, resolved

from radarcli.dsp import (
    DoaPlan,
    crb_stochastic_deg,
    sample_covariance,
    time_average,
    unitary_covariance,
    unitary_sample_covariance,
)
from radarcli.dsp.gridfree import esprit, root_music
from radarcli.errors import DspError

GRID = np.arange(-30.0, 30.05, 0.1)


def _estimate(method: str, R: np.ndarray, L: int | np.ndarray, **kw: int) -> np.ndarray:
    if method == "esprit":
        return esprit(R, L, 0.5, **kw)
    K = R.shape[1]
    plan = DoaPlan(K, GRID, 0.5, unitary=not np.iscomplexobj(R), method="music", sources=K - 1)
    _, Ls, c, _ = plan.analyse(R, num_sources=L)
    return root_music(c, Ls, 0.5, **kw)


@pytest.mark.parametrize("method", ["esprit", "root-music"])
@pytest.mark.parametrize("unitary", [False, True])
@pytest.mark.parametrize("K", [5, 8])
def test_noiseless_directions_are_exact(method: str, unitary: bool, K: int) -> None:
    truth = [-37.1, -7.33, 4.21]  # one of them outside any azimuth grid: grid-free
    rng = np.random.default_rng(0)
    R = sample_covariance(plane_waves(rng, K=K, azimuth_deg=truth, snr_db=300, N=20, trials=3))
    if unitary:
        R = unitary_covariance(R)
    az = _estimate(method, R, 3)
    np.testing.assert_allclose(az, np.tile(truth, (3, 1)), atol=1e-6)


@pytest.mark.parametrize("method", ["esprit", "root-music"])
def test_batched_equals_per_bin_and_padding(method: str) -> None:
    rng = np.random.default_rng(1)
    x = plane_waves(rng, K=8, azimuth_deg=[-3.0, 5.0], snr_db=15, N=6, trials=6)
    R = unitary_sample_covariance(x)
    L = np.array([0, 1, 2, 3, 2, 1])
    az = _estimate(method, R, L, max_sources=3)
    assert az.shape == (6, 3)
    for b in range(6):
        one = _estimate(method, R[b : b + 1], L[b : b + 1], max_sources=3)
        np.testing.assert_array_equal(az[b], one[0])
        assert np.sum(np.isfinite(az[b])) == L[b]
        fin = az[b][np.isfinite(az[b])]
        assert np.all(np.diff(fin) >= 0)  # increasing, NaN last


@pytest.mark.parametrize("method", ["esprit", "root-music"])
def test_precision_follows_input(method: str) -> None:
    rng = np.random.default_rng(2)
    x = plane_waves(rng, K=8, azimuth_deg=[-3.0, 5.0], snr_db=30, N=16, trials=4)
    R = unitary_sample_covariance(x.astype(np.complex64))
    assert R.dtype == np.float32
    az32 = _estimate(method, R, 2)
    az64 = _estimate(method, R.astype(np.float64), 2)
    assert az32.dtype == np.float32 and az64.dtype == np.float64
    np.testing.assert_allclose(az32, az64, atol=2e-3)


def _proposed(coherent: bool, alpha: float, trials: int, seed: int) -> np.ndarray:
    """Eq. 23 average of 30 cycles of N = 3, 0 and 2 deg at 30 dB (the snapshot study's case)."""
    rng = np.random.default_rng(seed)
    # the snapshot study's coherent case: one signal, in phase at channel 0
    phase = np.zeros((trials, 2)) if coherent else None
    R = None
    for _ in range(30):
        x = plane_waves(
            rng,
            K=8,
            azimuth_deg=[0.0, 2.0],
            snr_db=30,
            N=3,
            trials=trials,
            coherent_phase_rad=phase,
        )
        R = time_average(R, unitary_sample_covariance(x), alpha)
    assert R is not None
    return R


def test_coherent_waves_on_the_proposed_covariance() -> None:
    """Issue 13: the spectral search, not the averaging, lost the coherent pair (alpha 0.9)."""
    R = _proposed(coherent=True, alpha=0.9, trials=300, seed=3)
    music, _, _ = DoaPlan(8, GRID, 0.5, unitary=True, method="music", sources=2).estimate(R)
    p_music = resolved(music, [0.0, 2.0]).mean()
    p_esprit = resolved(esprit(R, 2, 0.5), [0.0, 2.0]).mean()
    p_root = resolved(_estimate("root-music", R, 2), [0.0, 2.0]).mean()
    assert p_esprit >= 0.98 and p_root >= 0.98
    assert p_music <= 0.9  # the same covariances: spectral MUSIC merges the peaks


def test_coherent_waves_alpha_08() -> None:
    R = _proposed(coherent=True, alpha=0.8, trials=300, seed=4)
    assert resolved(esprit(R, 2, 0.5), [0.0, 2.0]).mean() >= 0.95
    assert resolved(_estimate("root-music", R, 2), [0.0, 2.0]).mean() >= 0.95


def test_one_cycle_root_music_on_forward_backward_covariance() -> None:
    """alpha = 0, N = 3, uncorrelated: unitary root-MUSIC >= 85% (spectral MUSIC about 30%)."""
    rng = np.random.default_rng(5)
    x = plane_waves(rng, K=8, azimuth_deg=[0.0, 2.0], snr_db=30, N=3, trials=400)
    R = unitary_sample_covariance(x)
    assert resolved(_estimate("root-music", R, 2), [0.0, 2.0]).mean() >= 0.85
    music, _, _ = DoaPlan(8, GRID, 0.5, unitary=True, method="music", sources=2).estimate(R)
    assert resolved(music, [0.0, 2.0]).mean() <= 0.5


@pytest.mark.parametrize("snr_db", [10.0, 20.0])
@pytest.mark.parametrize(("method", "bound"), [("root-music", 1.1), ("esprit", 1.15)])
def test_single_wave_rmse_near_the_crb(snr_db: float, method: str, bound: float) -> None:
    rng = np.random.default_rng(int(snr_db))
    x = plane_waves(rng, K=8, azimuth_deg=[3.0], snr_db=snr_db, N=64, trials=1500)
    az = _estimate(method, unitary_sample_covariance(x), 1)
    rmse = np.sqrt(np.mean((az[:, 0] - 3.0) ** 2))
    crb = float(crb_stochastic_deg(8, [3.0], snr_db, 64)[0])
    assert rmse <= bound * crb
    assert rmse >= 0.9 * crb  # a sanity check of the test: no estimator beats the bound


@pytest.mark.parametrize("snr_db", [10.0, 20.0])
def test_multiple_invariances_beat_the_single_shift(snr_db: float) -> None:
    """Shifts 1..3 (the default for K = 8): about 1.03 x sqrt(CRB); shift 1 alone about 1.3 x."""
    rng = np.random.default_rng(int(snr_db) + 100)
    x = plane_waves(rng, K=8, azimuth_deg=[3.0], snr_db=snr_db, N=64, trials=1500)
    R = unitary_sample_covariance(x)
    crb = float(crb_stochastic_deg(8, [3.0], snr_db, 64)[0])

    def rmse(az: np.ndarray) -> float:
        return float(np.sqrt(np.mean((az[:, 0] - 3.0) ** 2)))

    single = rmse(esprit(R, 1, 0.5, max_shift=1))
    multiple = rmse(esprit(R, 1, 0.5))
    assert single >= 1.2 * crb
    assert multiple <= 1.1 * crb
    assert multiple <= 0.85 * single


@pytest.mark.parametrize("unitary", [False, True])
@pytest.mark.parametrize("max_shift", [1, 2, 4, 5])
def test_every_shift_is_exact_without_noise(unitary: bool, max_shift: int) -> None:
    """Two and three waves (one at -37 deg: s mu wraps for s >= 2), each shift K - s >= L."""
    truth = [-37.1, -7.33, 4.21]
    rng = np.random.default_rng(7)
    R = sample_covariance(plane_waves(rng, K=8, azimuth_deg=truth, snr_db=300, N=20, trials=2))
    if unitary:
        R = unitary_covariance(R)
    np.testing.assert_allclose(
        esprit(R, 3, 0.5, max_shift=max_shift), np.tile(truth, (2, 1)), atol=1e-6
    )
    R1 = sample_covariance(plane_waves(rng, K=8, azimuth_deg=[-37.1], snr_db=300, N=20, trials=2))
    R1 = unitary_covariance(R1) if unitary else R1
    np.testing.assert_allclose(esprit(R1, 1, 0.5, max_shift=max_shift), -37.1, atol=1e-6)


def test_bad_arguments() -> None:
    R = np.tile(np.eye(4), (2, 1, 1))
    with pytest.raises(DspError, match="num_sources"):
        esprit(R, 4, 0.5)
    with pytest.raises(DspError, match="num_sources"):
        esprit(R, np.array([1, 1, 1]), 0.5)
    with pytest.raises(DspError, match="max_sources"):
        esprit(R, 1, 0.5, max_sources=0)
    with pytest.raises(DspError, match="spacing"):
        esprit(R, 1, -1.0)
    for bad in (0, 4, 1.5, True):
        with pytest.raises(DspError, match="max_shift"):
            esprit(R, 1, 0.5, max_shift=bad)
    with pytest.raises(DspError, match="coefficients"):
        root_music(np.ones((2, 6)), 1, 0.5)
    with pytest.raises(DspError, match="coefficients"):
        root_music(np.ones((2, 7), dtype=complex), 1, 0.5)
    assert np.all(np.isnan(esprit(R, 0, 0.5)))


@pytest.mark.parametrize("method", ["esprit", "root-music"])
def test_degenerate_covariances_give_nan_not_an_error(method: str) -> None:
    """An all-zero bin (a dead capture) or a white one: finite or NaN azimuths, no exception."""
    R = np.stack([np.zeros((8, 8)), np.eye(8), np.ones((8, 8))])
    for L in (1, 2, 7):
        az = _estimate(method, R, L)
        assert az.shape == (3, L)
        assert np.all(np.isnan(az) | (np.abs(az) <= 90))
