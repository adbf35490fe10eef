"""Sample covariance, the unitary transform, forward-backward averaging, smoothing, averaging."""

from __future__ import annotations

import numpy as np
import pytest
from _wavesim import plane_waves

from radarcli import dsp
from radarcli.dsp import (
    effective_snapshots,
    forward_backward,
    sample_covariance,
    should_reset,
    snapshots,
    spatial_smoothing,
    steering_matrix,
    time_average,
    unitary_covariance,
    unitary_matrix,
    unitary_sample_covariance,
)
from radarcli.errors import DspError


def _random_cov(rng: np.random.Generator, bins: int, K: int, N: int) -> np.ndarray:
    x = rng.standard_normal((bins, K, N)) + 1j * rng.standard_normal((bins, K, N))
    return sample_covariance(x)


def test_snapshots_layout() -> None:
    cube = np.arange(3 * 4 * 5).reshape(3, 4, 5).astype(complex)
    x = snapshots(cube)
    assert x.shape == (5, 4, 3)
    assert x[2, 1, 0] == cube[0, 1, 2]
    np.testing.assert_array_equal(snapshots(cube, bins=[4, 1]), x[[4, 1]])


def test_sample_covariance_is_eq5() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((6, 4, 3)) + 1j * rng.standard_normal((6, 4, 3))
    R = sample_covariance(x)
    for b in range(6):
        ref = sum(np.outer(x[b, :, i], x[b, :, i].conj()) for i in range(3)) / 3
        np.testing.assert_allclose(R[b], ref, atol=1e-12)


@pytest.mark.parametrize("K", [2, 3, 4, 5, 7, 8, 9])
def test_q_is_unitary_and_maps_centred_steering_to_real(K: int) -> None:
    Q = unitary_matrix(K)
    np.testing.assert_allclose(Q.conj().T @ Q, np.eye(K), atol=1e-14)
    az = np.linspace(-60, 60, 13)
    mu = np.pi * np.sin(np.deg2rad(az))
    centred = np.exp(-1j * np.outer(np.arange(K) - (K - 1) / 2, mu))
    d = Q.conj().T @ centred
    assert np.max(np.abs(d.imag)) < 1e-13
    np.testing.assert_allclose(steering_matrix(K, az, 0.5, unitary=True), d.real, atol=1e-13)
    np.testing.assert_allclose(np.sum(d.real**2, axis=0), K, rtol=1e-12)


def test_q_odd_matches_paper_eq20() -> None:
    Q = unitary_matrix(5) * np.sqrt(2)
    expected = np.array(
        [
            [1, 0, 0, 1j, 0],
            [0, 1, 0, 0, 1j],
            [0, 0, np.sqrt(2), 0, 0],
            [0, 1, 0, 0, -1j],
            [1, 0, 0, -1j, 0],
        ]
    )
    np.testing.assert_allclose(Q, expected, atol=1e-15)


@pytest.mark.parametrize("K", [4, 7, 8])
def test_real_part_equals_forward_backward_mapped(K: int) -> None:
    rng = np.random.default_rng(K)
    R = _random_cov(rng, 5, K, 3)
    Q = unitary_matrix(K)
    mapped = Q.conj().T @ forward_backward(R) @ Q
    assert np.max(np.abs(mapped.imag)) < 1e-12
    np.testing.assert_allclose(unitary_covariance(R), mapped.real, atol=1e-12)


def test_unitary_sample_covariance_equals_two_step() -> None:
    rng = np.random.default_rng(3)
    x = rng.standard_normal((7, 8, 3)) + 1j * rng.standard_normal((7, 8, 3))
    np.testing.assert_allclose(
        unitary_sample_covariance(x), unitary_covariance(sample_covariance(x)), atol=1e-12
    )
    x32 = x.astype(np.complex64)
    assert unitary_sample_covariance(x32).dtype == np.float32
    assert unitary_covariance(sample_covariance(x32)).dtype == np.float32


def test_forward_backward_doubles_rank() -> None:
    """One snapshot has rank 1; its forward-backward average has rank 2 (twice the snapshots)."""
    rng = np.random.default_rng(4)
    x = rng.standard_normal((1, 8, 1)) + 1j * rng.standard_normal((1, 8, 1))
    assert np.linalg.matrix_rank(sample_covariance(x)[0]) == 1
    assert np.linalg.matrix_rank(forward_backward(sample_covariance(x))[0]) == 2
    assert np.linalg.matrix_rank(unitary_sample_covariance(x)[0]) == 2


def test_spatial_smoothing_restores_rank_of_coherent_waves() -> None:
    rng = np.random.default_rng(5)
    ph = np.zeros((1, 3))
    x = plane_waves(
        rng, K=8, azimuth_deg=[-10, 5, 20], snr_db=300, N=50, trials=1, coherent_phase_rad=ph
    )
    R = sample_covariance(x)
    assert np.linalg.matrix_rank(R[0], tol=1e-8) == 1
    Rs = spatial_smoothing(R, 6)
    assert Rs.shape == (1, 6, 6)
    assert np.linalg.matrix_rank(Rs[0], tol=1e-8) == 3
    manual = sum(R[0, j : j + 6, j : j + 6] for j in range(3)) / 3
    np.testing.assert_allclose(Rs[0], manual, atol=1e-12)
    fb = spatial_smoothing(R, 6, forward_backward=True)
    np.testing.assert_allclose(fb, forward_backward(Rs), atol=1e-12)
    with pytest.raises(DspError, match="subarray_size"):
        spatial_smoothing(R, 9)


def test_time_average_is_eq23_and_state_is_explicit() -> None:
    rng = np.random.default_rng(6)
    Rs = [unitary_covariance(_random_cov(rng, 4, 8, 3)) for _ in range(5)]
    alpha = 0.8
    state = None
    for R in Rs:
        prev = None if state is None else state.copy()
        state = time_average(state, R, alpha)
        if prev is not None:
            np.testing.assert_allclose(state, alpha * prev + (1 - alpha) * R, atol=1e-14)
    expected = Rs[0]
    for R in Rs[1:]:
        expected = alpha * expected + (1 - alpha) * R
    np.testing.assert_allclose(state, expected, atol=1e-14)
    # two pieces equal the whole: the state is the only carry-over
    piece = None
    for R in Rs[:2]:
        piece = time_average(piece, R, alpha)
    saved = piece.copy()
    for R in Rs[2:]:
        saved = time_average(saved, R, alpha)
    np.testing.assert_array_equal(saved, state)
    np.testing.assert_array_equal(time_average(state, Rs[0], 0.0), Rs[0])


def test_time_average_rejects_mismatched_state() -> None:
    R8 = np.eye(8)[None].repeat(2, 0)
    with pytest.raises(DspError, match="state"):
        time_average(np.eye(4)[None], R8, 0.5)
    with pytest.raises(DspError, match="state"):
        time_average(R8.astype(complex), R8, 0.5)
    for alpha in (-0.1, 1.0, 1.5, float("nan")):
        with pytest.raises(DspError, match="alpha"):
            time_average(None, R8, alpha)


def test_should_reset() -> None:
    assert should_reset(None, 0.0, 0.05)
    assert not should_reset(1.0, 1.05, 0.05)
    assert not should_reset(1.0, 1.12, 0.05)  # one dropped cycle is tolerated
    assert should_reset(1.0, 1.2, 0.05)  # gap of 4 periods
    assert should_reset(1.0, 1.0, 0.05)  # time did not advance
    assert should_reset(1.0, 0.9, 0.05)
    assert should_reset(1.0, 1.05, 0.05, prev_key=(8, 256), key=(8, 128))
    assert should_reset(1.0, 1.3, 0.05, max_gap_factor=10) is False
    with pytest.raises(DspError, match="expected_period_s"):
        should_reset(0.0, 1.0, 0.0)


def test_effective_snapshots() -> None:
    assert effective_snapshots(3, unitary=False) == 3
    assert effective_snapshots(3, unitary=True) == 6
    assert effective_snapshots(3, unitary=True, alpha=0.9) == pytest.approx(6 * 19)
    with pytest.raises(DspError, match="N"):
        effective_snapshots(0, unitary=True)
    with pytest.raises(DspError, match="alpha"):
        effective_snapshots(3, unitary=True, alpha=1.0)


def test_unitary_cube_covariance_equals_per_bin_snapshots() -> None:
    rng = np.random.default_rng(11)
    for dtype, tol in ((np.complex64, 1e-6), (np.complex128, 1e-13)):
        cube = (rng.standard_normal((3, 4, 6, 5)) + 1j * rng.standard_normal((3, 4, 6, 5))).astype(
            dtype
        )
        r = dsp.unitary_cube_covariance(cube)
        assert r.shape == (3, 5, 6, 6) and r.dtype == np.real(cube).dtype
        x = cube.transpose(0, 3, 2, 1).reshape(15, 6, 4)
        ref = dsp.unitary_sample_covariance(x).reshape(3, 5, 6, 6)
        np.testing.assert_allclose(r, ref, rtol=tol, atol=tol * np.abs(ref).max())
        # Blocks do not mix: one cycle alone gives its rows.
        np.testing.assert_array_equal(dsp.unitary_cube_covariance(cube[1:2])[0], r[1])
    with pytest.raises(DspError, match="K >= 2"):
        dsp.unitary_cube_covariance(np.zeros((1, 2, 1, 4), complex))
