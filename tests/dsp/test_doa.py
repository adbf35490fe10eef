"""DoaPlan: exact noiseless directions, batched == per-bin oracle, coherent waves, precision."""

from __future__ import annotations

import numpy as np
import pytest
from _wavesim import plane_waves, resolved

from radarcli.dsp import (
    DoaPlan,
    sample_covariance,
    steering_matrix,
    time_average,
    unitary_covariance,
    unitary_sample_covariance,
)
from radarcli.errors import DspError

GRID = np.arange(-20.0, 20.05, 0.1)


def _noiseless_cov(K: int, az: list[float], N: int = 20, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return sample_covariance(plane_waves(rng, K=K, azimuth_deg=az, snr_db=400, N=N, trials=3))


def _oracle_spectrum(plan: DoaPlan, R: np.ndarray, L: np.ndarray) -> np.ndarray:
    """The plain way: per bin eigh and a steering-matrix product."""
    K = plan.num_channels
    A = steering_matrix(K, plan.azimuth_deg, plan.spacing_wavelengths, unitary=plan.unitary)
    out = np.empty((R.shape[0], A.shape[1]))
    for b in range(R.shape[0]):
        if plan.method == "bf":
            out[b] = np.real(np.einsum("ka,kl,la->a", A.conj(), R[b], A)) / K**2
            continue
        w, V = np.linalg.eigh(R[b])
        if plan.method == "music":
            En = V[:, : K - L[b]]
            out[b] = K / np.sum(np.abs(En.conj().T @ A) ** 2, axis=0)
        else:
            # loaded relative to the smallest eigenvalue the plan's 6 snapshots support
            floor = np.finfo(float).tiny + np.finfo(float).eps * np.abs(w).max()
            load = plan.capon_loading * max(w[K - 6], floor)
            Ri = (V / np.maximum(w + load, floor)) @ V.conj().T
            out[b] = 1.0 / np.real(np.einsum("ka,kl,la->a", A.conj(), Ri, A))
    return out


@pytest.mark.parametrize("unitary", [False, True])
@pytest.mark.parametrize("K", [5, 8])
def test_noiseless_directions_are_exact(unitary: bool, K: int) -> None:
    truth = [-7.33, 4.21]
    R = _noiseless_cov(K, truth)
    if unitary:
        R = unitary_covariance(R)
    plan = DoaPlan(K, GRID, 0.5, unitary=unitary, method="music", sources=2)
    az, power, L = plan.estimate(R)
    np.testing.assert_array_equal(L, 2)
    np.testing.assert_allclose(np.sort(az, axis=1), np.tile(truth, (3, 1)), atol=1e-6)
    assert np.all(power > 1e6)


@pytest.mark.parametrize("method", ["bf", "capon"])
def test_noiseless_single_wave_bf_capon(method: str) -> None:
    R = _noiseless_cov(8, [3.37])
    plan = DoaPlan(8, GRID, 0.5, unitary=False, method=method, sources=1)
    az, power, _ = plan.estimate(R)
    np.testing.assert_allclose(az[:, 0], 3.37, atol=1e-6)
    if method == "bf":  # Bartlett power at the source is the source power (+ sigma^2 / K)
        src_power = np.real(np.trace(R, axis1=1, axis2=2)) / 8
        np.testing.assert_allclose(power[:, 0], src_power, rtol=1e-9)


@pytest.mark.parametrize("method", ["bf", "capon", "music"])
@pytest.mark.parametrize("unitary", [False, True])
def test_batched_equals_plain_loop(method: str, unitary: bool) -> None:
    rng = np.random.default_rng(11)
    x = plane_waves(rng, K=8, azimuth_deg=[-3.0, 2.0, 9.0], snr_db=20, N=3, trials=16)
    R = unitary_sample_covariance(x) if unitary else sample_covariance(x)
    plan = DoaPlan(
        8, GRID, 0.5, unitary=unitary, method=method, sources="mdl", snapshots_effective=6
    )
    P, L = plan.spectrum(R)
    ref = _oracle_spectrum(plan, R, L)
    # compare the quadratic forms a^H C a: 1/P for MUSIC and Capon (P itself is ill-conditioned
    # near a null of the noise subspace), P for BF
    if method == "bf":
        np.testing.assert_allclose(P, ref, rtol=1e-10)
    else:
        np.testing.assert_allclose(1 / P, 1 / ref, rtol=1e-10, atol=1e-13)
    az, pw, L2 = plan.estimate(R)
    np.testing.assert_array_equal(L, L2)
    for b in range(R.shape[0]):
        az1, pw1, _ = plan.estimate(R[b : b + 1], max_peaks=az.shape[1])
        np.testing.assert_allclose(az1[0], az[b], atol=1e-10, equal_nan=True)
        np.testing.assert_allclose(1 / pw1[0], 1 / pw[b], rtol=1e-10, atol=1e-13, equal_nan=True)


def test_unitary_spectrum_equals_forward_backward_spectrum() -> None:
    """Real-domain MUSIC on Re{Q^H R Q} is MUSIC on the FB-averaged complex covariance."""
    rng = np.random.default_rng(12)
    R = sample_covariance(plane_waves(rng, K=7, azimuth_deg=[0, 5], snr_db=20, N=4, trials=5))
    from radarcli.dsp import forward_backward

    Pu, _ = DoaPlan(7, GRID, 0.5, unitary=True, sources=2).spectrum(unitary_covariance(R))
    Pc, _ = DoaPlan(7, GRID, 0.5, unitary=False, sources=2).spectrum(forward_backward(R))
    np.testing.assert_allclose(Pu, Pc, rtol=1e-9)


def test_coherent_waves_resolved_only_with_unitary_transform() -> None:
    rng = np.random.default_rng(13)
    T, truth = 100, [0.0, 2.0]
    phase = np.tile([0.0, np.pi / 2], (T, 1))
    conv = DoaPlan(8, GRID, 0.5, unitary=False, sources=2)
    prop = DoaPlan(8, GRID, 0.5, unitary=True, sources=2)
    Rc = Ru = None
    for _ in range(30):
        x = plane_waves(
            rng, K=8, azimuth_deg=truth, snr_db=30, N=3, trials=T, coherent_phase_rad=phase
        )
        Rc = time_average(Rc, sample_covariance(x), 0.9)
        Ru = time_average(Ru, unitary_sample_covariance(x), 0.9)
    rate_conv = resolved(conv.estimate(Rc)[0], truth).mean()
    rate_prop = resolved(prop.estimate(Ru)[0], truth).mean()
    assert rate_conv <= 0.02
    assert rate_prop >= 0.95


def test_precision_follows_input() -> None:
    rng = np.random.default_rng(14)
    R = sample_covariance(plane_waves(rng, K=8, azimuth_deg=[1.0, 6.0], snr_db=30, N=16, trials=3))
    for unitary in (False, True):
        RR = unitary_covariance(R) if unitary else R
        plan = DoaPlan(8, GRID, 0.5, unitary=unitary, sources=2)
        P64, _ = plan.spectrum(RR)
        single = RR.astype(np.float32 if unitary else np.complex64)
        P32, _ = plan.spectrum(single)
        az32, pw32, _ = plan.estimate(single)
        assert P32.dtype == az32.dtype == pw32.dtype == np.float32
        assert P64.dtype == np.float64
        np.testing.assert_allclose(1 / P32, 1 / P64, rtol=1e-3, atol=1e-5)
        np.testing.assert_allclose(np.sort(az32, 1), np.sort(plan.estimate(RR)[0], 1), atol=2e-3)


def test_num_sources_override_and_padding() -> None:
    R = _noiseless_cov(8, [-5.0, 5.0]) + 1e-4 * np.eye(8)
    plan = DoaPlan(8, GRID, 0.5, unitary=False, sources="mdl", snapshots_effective=20)
    az, _, L = plan.estimate(R)
    assert az.shape == (3, 7)
    np.testing.assert_array_equal(L, 2)
    assert np.all(np.isnan(az[:, 2:]))
    az1, _, L1 = plan.estimate(R, max_peaks=1, num_sources=1)
    assert az1.shape == (3, 1)
    np.testing.assert_array_equal(L1, 1)
    az0, pw0, _ = plan.estimate(R, num_sources=0)
    assert np.all(np.isnan(az0)) and np.all(np.isnan(pw0))
    with pytest.raises(DspError, match="num_sources"):
        plan.estimate(R, num_sources=8)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"num_channels": 1}, "num_channels"),
        ({"azimuth_deg": np.linspace(-95, 0, 10)}, "-95"),
        ({"azimuth_deg": [0.0, 1.0]}, "azimuth_deg"),
        ({"sources": 8}, "sources = 8"),
        ({"sources": -1}, "sources"),
        ({"sources": "bic"}, "bic"),
        ({"sources": "mdl", "snapshots_effective": None}, "snapshots_effective"),
        ({"method": "esprit"}, "esprit"),
        ({"spacing_wavelengths": 0.0}, "spacing_wavelengths"),
    ],
)
def test_bad_plan_arguments(kwargs: dict, match: str) -> None:
    args = {
        "num_channels": 8,
        "azimuth_deg": GRID,
        "spacing_wavelengths": 0.5,
        "unitary": True,
        "sources": 2,
    }
    args.update(kwargs)
    with pytest.raises(DspError, match=match):
        DoaPlan(**args)


def test_bad_covariances() -> None:
    plan = DoaPlan(8, GRID, 0.5, unitary=True, sources=2)
    with pytest.raises(DspError, match="num_channels"):
        plan.spectrum(np.eye(4)[None])
    with pytest.raises(DspError, match="complex"):
        plan.spectrum(np.eye(8, dtype=complex)[None])
    with pytest.raises(DspError, match="shape"):
        plan.spectrum(np.eye(8))
    bad = np.eye(8)[None].copy()
    bad[0, 1, 1] = np.inf
    with pytest.raises(DspError, match="non-finite"):
        plan.spectrum(bad)


def test_per_bin_snapshots_and_peaks_of_a_subset() -> None:
    # Per-bin effective snapshots equal one plan per snapshot count, and peaks()
    # on any subset of analyse()'s rows equals estimate() on those bins.
    rng = np.random.default_rng(3)
    K = 8
    x = plane_waves(rng, K=K, azimuth_deg=[0.0, 3.0], snr_db=15, N=4, trials=6)
    R = unitary_sample_covariance(x)
    az_grid = GRID
    n_eff = np.array([6.0, 12.0, 20.0, 40.0, 80.0, 160.0])
    plan = DoaPlan(K, az_grid, 0.5, unitary=True, snapshots_effective=10.0)
    P, L, c, w = plan.analyse(R, snapshots_effective=n_eff)
    assert w is not None and w.shape == (6, K)
    for i, n in enumerate(n_eff):
        own = DoaPlan(K, az_grid, 0.5, unitary=True, snapshots_effective=float(n))
        az_i, pw_i, L_i = own.estimate(R[i : i + 1])
        assert L_i[0] == L[i]
        az_s, pw_s = plan.peaks(P[i : i + 1], c[i : i + 1], L[i : i + 1], plan.max_sources)
        np.testing.assert_array_equal(az_s, az_i)
        np.testing.assert_array_equal(pw_s, pw_i)
    with pytest.raises(DspError, match="does not match"):
        plan.analyse(R, snapshots_effective=n_eff[:3])
    with pytest.raises(DspError, match="finite and > 0"):
        plan.analyse(R, snapshots_effective=-n_eff)


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
@pytest.mark.parametrize("k, n", [(64, 15), (15, 401), (128, 15), (15, 81)])
def test_row_product_does_not_depend_on_the_batch(k: int, n: int, dtype: type) -> None:
    # The spectra of a bin must not depend on which bins are computed with it
    # (block processing equals cycle by cycle, bit for bit); BLAS alone does not
    # guarantee that (gemv for one row, other kernels for large products).
    from radarcli.dsp._rows import row_product as _row_product

    rng = np.random.default_rng(0)
    a = rng.standard_normal((3000, k)).astype(dtype)
    b = rng.standard_normal((k, n)).astype(dtype)
    whole = _row_product(a, b)
    assert whole.dtype == dtype
    tol = 1e-12 if dtype == np.float64 else 1e-4
    np.testing.assert_allclose(whole, a @ b, rtol=tol, atol=tol)
    for start, size in [(0, 1), (5, 1), (3, 2), (7, 63), (1, 64), (100, 65), (0, 256), (11, 2049)]:
        np.testing.assert_array_equal(
            _row_product(a[start : start + size], b), whole[start : start + size]
        )
    assert _row_product(a[:0], b).shape == (0, n)


def test_capon_loading_is_relative_to_the_noise() -> None:
    """Issue 13: 1e-3 of the mean eigenvalue (about 2 sigma^2 at 30 dB) resolved 0-0.2%.

    0 and 2 deg, 30 dB, N = 15: loaded with 1% of the smallest eigenvalue (which is
    about 0.2 sigma^2 here) Capon keeps its resolution (45.6% unloaded over 5000
    trials, see the bench); loaded with 10 times it (about 2 sigma^2) it loses it.
    """
    rng = np.random.default_rng(31)
    x = plane_waves(rng, K=8, azimuth_deg=[0.0, 2.0], snr_db=30, N=15, trials=2000)
    R = sample_covariance(x)
    grid = np.arange(-30.0, 30.05, 0.1)
    rate = {}
    for load in (0.0, 0.01, 10.0):
        plan = DoaPlan(8, grid, 0.5, unitary=False, method="capon", sources=2, capon_loading=load)
        az, _, _ = plan.estimate(R)
        rate[load] = resolved(az, [0.0, 2.0]).mean()
    assert DoaPlan(8, grid, 0.5, unitary=False, method="capon", sources=2).capon_loading == 0.01
    assert rate[0.01] >= 0.45
    assert rate[0.01] >= rate[0.0] - 0.01
    assert rate[10.0] <= 0.05
    # old rule: 1e-3 x mean eigenvalue
    w = np.linalg.eigvalsh(R)
    old = R + (1e-3 * w.mean(axis=1))[:, None, None] * np.eye(8)
    az, _, _ = DoaPlan(8, grid, 0.5, unitary=False, method="capon", sources=2).estimate(old)
    assert resolved(az, [0.0, 2.0]).mean() <= 0.02


def test_capon_on_a_rank_deficient_covariance() -> None:
    """N = 3 < K: the load from the smallest supported eigenvalue makes R invertible."""
    rng = np.random.default_rng(32)
    x = plane_waves(rng, K=8, azimuth_deg=[5.0], snr_db=20, N=3, trials=50)
    plan = DoaPlan(
        8, GRID, 0.5, unitary=False, method="capon", sources="mdl", snapshots_effective=3
    )
    az, power, _ = plan.estimate(sample_covariance(x))
    assert np.all(np.isfinite(power[:, 0])) and np.all(power[:, 0] > 0)
    assert np.sqrt(np.mean((az[:, 0] - 5.0) ** 2)) < 1.0
