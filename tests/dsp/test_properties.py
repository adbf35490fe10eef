"""Property tests: shapes, dtypes and edge cases of alpha and K."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from radarcli.dsp import (
    DoaPlan,
    range_fft,
    sample_covariance,
    snapshots,
    spatial_smoothing,
    steering_matrix,
    time_average,
    unitary_covariance,
    unitary_cube_covariance,
    unitary_matrix,
    unitary_sample_covariance,
)
from radarcli.errors import DspError, RadarcliError

PRECISIONS = st.sampled_from([(np.complex64, np.float32), (np.complex128, np.float64)])


def _data(seed: int, shape: tuple[int, ...], cdt: type) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return (rng.standard_normal(shape) + 1j * rng.standard_normal(shape)).astype(cdt)


@settings(max_examples=30, deadline=None)
@given(
    N=st.integers(1, 6),
    K=st.integers(2, 10),
    S=st.integers(4, 40),
    prec=PRECISIONS,
    seed=st.integers(0, 2**16),
)
def test_chain_shapes_and_precision(N: int, K: int, S: int, prec: tuple, seed: int) -> None:
    cdt, fdt = prec
    cube = range_fft(_data(seed, (N, K, S), cdt))
    assert cube.shape == (N, K, S) and cube.dtype == cdt
    x = snapshots(cube)
    assert x.shape == (S, K, N) and x.dtype == cdt
    R = sample_covariance(x)
    assert R.shape == (S, K, K) and R.dtype == cdt
    Ru = unitary_sample_covariance(x)
    assert Ru.shape == (S, K, K) and Ru.dtype == fdt
    tol = 1e-4 if fdt == np.float32 else 1e-10
    scale = float(np.abs(Ru).max())
    np.testing.assert_allclose(Ru, unitary_covariance(R), atol=tol * scale)
    np.testing.assert_allclose(Ru, Ru.transpose(0, 2, 1), atol=tol * scale)
    assert np.all(np.linalg.eigvalsh(Ru.astype(np.float64)) > -tol * scale * K)


@settings(max_examples=25, deadline=None)
@given(
    K=st.integers(2, 9),
    bins=st.integers(1, 5),
    unitary=st.booleans(),
    method=st.sampled_from(["bf", "capon", "music"]),
    prec=PRECISIONS,
    seed=st.integers(0, 2**16),
)
def test_plan_shapes_and_precision(
    K: int, bins: int, unitary: bool, method: str, prec: tuple, seed: int
) -> None:
    cdt, fdt = prec
    x = _data(seed, (bins, K, 4), cdt)
    R = unitary_sample_covariance(x) if unitary else sample_covariance(x)
    grid = np.linspace(-60, 60, 61)
    plan = DoaPlan(
        K, grid, 0.5, unitary=unitary, method=method, sources="aic", snapshots_effective=8
    )
    P, L = plan.spectrum(R)
    assert P.shape == (bins, 61) and P.dtype == fdt
    assert np.all(P > 0) and np.all(np.isfinite(P))
    assert L.shape == (bins,) and np.all((L >= 0) & (L <= K - 1))
    az, pw, L2 = plan.estimate(R)
    assert az.shape == pw.shape == (bins, K - 1) and az.dtype == pw.dtype == fdt
    np.testing.assert_array_equal(L, L2)
    found = np.isfinite(az)
    assert np.all(found.sum(axis=1) <= L)
    assert np.all(np.abs(az[found]) <= 60.0)
    # strongest first, NaN after
    for b in range(bins):
        n = int(found[b].sum())
        assert np.all(found[b, :n]) and not np.any(found[b, n:])
        assert np.all(np.diff(pw[b, :n]) <= 0)


@settings(max_examples=40, deadline=None)
@given(alpha=st.floats(0.0, 1.0, exclude_max=True), seed=st.integers(0, 2**16))
def test_time_average_is_a_convex_combination(alpha: float, seed: int) -> None:
    a = unitary_sample_covariance(_data(seed, (3, 4, 2), np.complex128))
    b = unitary_sample_covariance(_data(seed + 1, (3, 4, 2), np.complex128))
    out = time_average(a, b, alpha)
    np.testing.assert_allclose(out, alpha * a + (1 - alpha) * b, rtol=1e-12, atol=1e-14)
    assert time_average(a.astype(np.float32), b.astype(np.float32), alpha).dtype == np.float32


@pytest.mark.parametrize("alpha", [-1e-9, 1.0, 2.0, np.inf, np.nan])
def test_alpha_outside_range_is_rejected(alpha: float) -> None:
    with pytest.raises(DspError, match=r"^alpha = .+ is invalid: must be in \[0, 1\)$") as err:
        time_average(None, np.eye(3)[None], alpha)
    assert isinstance(err.value, ValueError) and isinstance(err.value, RadarcliError)
    assert err.value.key == "alpha"


@pytest.mark.parametrize("K", [0, 1, -3, 2.5, True])
def test_too_few_channels(K: object) -> None:
    with pytest.raises(DspError, match=r"^K = .+ is invalid: must be an integer >= 2$"):
        unitary_matrix(K)  # type: ignore[arg-type]
    with pytest.raises(DspError):
        steering_matrix(K, [0.0], 0.5)  # type: ignore[arg-type]


def test_two_channel_edge_case() -> None:
    x = _data(0, (2, 2, 3), np.complex128)
    R = unitary_sample_covariance(x)
    plan = DoaPlan(2, np.linspace(-80, 80, 161), 0.5, unitary=True, sources=1)
    az, _, L = plan.estimate(R)
    assert az.shape == (2, 1) and np.all(L == 1)
    with pytest.raises(DspError, match="sources = 2"):
        DoaPlan(2, np.linspace(-80, 80, 161), 0.5, unitary=True, sources=2)
    with pytest.raises(DspError, match="subarray_size"):
        spatial_smoothing(sample_covariance(x), 1)


def test_non_finite_samples_are_rejected() -> None:
    x = _data(0, (3, 8, 16), np.complex128)
    x[1, 2, 3] = np.nan
    with pytest.raises(DspError, match=r"adc: non-finite value .* at index \(1, 2, 3\)"):
        range_fft(x)
    with pytest.raises(DspError, match="x: non-finite"):
        sample_covariance(x.transpose(2, 1, 0))
    # a non-finite imaginary part alone, in a contiguous single-precision cube (the test
    # looks at the real and imaginary parts as one real array there)
    cube = _data(1, (2, 3, 8, 16), np.complex128).astype(np.complex64)
    for bad in (complex(0.5, np.inf), complex(0.5, np.nan)):
        c = cube.copy()
        c[1, 0, 7, 15] = bad
        with pytest.raises(DspError, match=r"cube: non-finite value .* at index \(1, 0, 7, 15\)"):
            unitary_cube_covariance(c)
