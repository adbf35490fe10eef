"""MDL and AIC: exact eigenvalue patterns and sampled covariances."""

from __future__ import annotations

import numpy as np
import pytest
from _wavesim import plane_waves

from radarcli.dsp import (
    effective_snapshots,
    estimate_num_sources,
    sample_covariance,
    time_average,
    unitary_sample_covariance,
)
from radarcli.errors import DspError


@pytest.mark.parametrize("rule", ["mdl", "aic"])
@pytest.mark.parametrize("L", [0, 1, 3, 7])
def test_clear_eigenvalue_gap(rule: str, L: int) -> None:
    ev = np.r_[np.full(L, 100.0) + np.arange(L), np.ones(8 - L)]
    assert estimate_num_sources(ev, 100, rule) == L
    batch = np.stack([ev, ev[::-1]])  # order does not matter
    np.testing.assert_array_equal(estimate_num_sources(batch, 100, rule), [L, L])


def test_mdl_on_sampled_covariances() -> None:
    rng = np.random.default_rng(7)
    x = plane_waves(rng, K=8, azimuth_deg=[-10.0, 0.0, 12.0], snr_db=20, N=64, trials=200)
    ev = np.linalg.eigvalsh(sample_covariance(x))
    L = estimate_num_sources(ev, 64, "mdl")
    assert np.mean(L == 3) >= 0.97
    noise = plane_waves(rng, K=8, azimuth_deg=[0.0], snr_db=-300, N=64, trials=200)
    assert (
        np.mean(estimate_num_sources(np.linalg.eigvalsh(sample_covariance(noise)), 64) == 0) >= 0.95
    )


def test_mdl_with_effective_snapshots_of_the_proposed_method() -> None:
    """N = 3 per cycle cannot support MDL alone; unitary + averaging (alpha 0.9) can."""
    rng = np.random.default_rng(8)
    R = None
    for _ in range(30):
        x = plane_waves(rng, K=8, azimuth_deg=[0.0, 2.0], snr_db=30, N=3, trials=200)
        R = time_average(R, unitary_sample_covariance(x), 0.9)
    n_eff = effective_snapshots(3, unitary=True, alpha=0.9)
    L = estimate_num_sources(np.linalg.eigvalsh(R), n_eff, "mdl")
    assert np.mean(L == 2) >= 0.95


def test_rank_deficient_input_is_clamped() -> None:
    ev = np.array([5.0, 2.0, 0.0, 0.0, -1e-17])
    L = estimate_num_sources(ev, 3, "mdl")
    assert 0 <= L <= 4


def test_bad_arguments() -> None:
    with pytest.raises(DspError, match="rule"):
        estimate_num_sources(np.ones(4), 10, "bic")  # type: ignore[arg-type]
    with pytest.raises(DspError, match="snapshots_effective"):
        estimate_num_sources(np.ones(4), 0, "mdl")
    with pytest.raises(DspError, match="eigenvalues"):
        estimate_num_sources(np.ones((2, 2, 2)), 10, "mdl")


def test_cycle_zero_after_a_reset_is_rank_aware() -> None:
    """Issue 13: one cycle of N = 3 (6 real snapshots < K = 8) gave L = 7 (spurious targets).

    The side-by-side case: two waves 4 deg apart, one signal per cycle (coherent
    within the cycle), 30 dB. Only the 6 supported eigenvalues count, with the
    few-snapshot estimator of Nadakuditi & Edelman.
    """
    rng = np.random.default_rng(21)
    phase = np.zeros((500, 2))
    x = plane_waves(
        rng, K=8, azimuth_deg=[0.0, -4.0], snr_db=30, N=3, trials=500, coherent_phase_rad=phase
    )
    ev = np.linalg.eigvalsh(unitary_sample_covariance(x))
    L = estimate_num_sources(ev, effective_snapshots(3, unitary=True), "mdl", real=True)
    assert np.mean(L == 2) >= 0.8
    assert L.max() <= 5  # at most p - 1 = 5 of the 6 supported eigenvalues
    # the rule of MDL on all K eigenvalues (the floored zeros make them "signal")
    lam = np.sort(ev, axis=1)[:, ::-1]
    assert np.mean(estimate_num_sources(lam, 8.01, "mdl", real=True) >= 5) >= 0.9
    # conventional: 3 complex snapshots, 3 supported eigenvalues
    xc = plane_waves(rng, K=8, azimuth_deg=[0.0, -4.0], snr_db=30, N=3, trials=500)
    Lc = estimate_num_sources(np.linalg.eigvalsh(sample_covariance(xc)), 3, "mdl")
    assert np.mean(Lc == 2) >= 0.9 and Lc.max() <= 2


def test_per_bin_counts_equal_per_bin_calls() -> None:
    """Bins below K snapshots use the few-snapshot rule, the others MDL, in one batch."""
    rng = np.random.default_rng(23)
    few = plane_waves(rng, K=8, azimuth_deg=[0.0, 9.0], snr_db=20, N=3, trials=20)
    many = plane_waves(rng, K=8, azimuth_deg=[0.0, 9.0], snr_db=20, N=40, trials=20)
    ev = np.concatenate(
        [np.linalg.eigvalsh(unitary_sample_covariance(v)) for v in (few, many)], axis=0
    )
    n = np.r_[np.full(20, 6.0), np.full(20, 80.0)]
    L = estimate_num_sources(ev, n, "mdl", real=True)
    for b in range(40):
        assert L[b] == estimate_num_sources(ev[b], n[b], "mdl", real=True)
    assert np.mean(L[:20] == 2) >= 0.7 and L[:20].max() <= 5
    assert np.all(L[20:] == 2)


def test_aic_on_the_unitary_covariance_uses_the_real_model() -> None:
    """Issue 13: AIC on Re{Q^H R Q} with the complex criterion picked the right L in ~75%.

    The unitary covariance is a real Wishart matrix of 2N degrees of freedom: a
    real likelihood (half weight) and k (2K - k + 1) / 2 parameters.
    """
    rng = np.random.default_rng(22)
    x = plane_waves(rng, K=8, azimuth_deg=[0.0, 2.0], snr_db=20, N=64, trials=1000)
    ev = np.linalg.eigvalsh(unitary_sample_covariance(x))
    real = np.mean(estimate_num_sources(ev, 128, "aic", real=True) == 2)
    as_complex = np.mean(estimate_num_sources(ev, 128, "aic") == 2)
    assert real >= 0.8
    assert as_complex <= 0.8 < real
    assert np.mean(estimate_num_sources(ev, 128, "mdl", real=True) == 2) >= 0.99


def test_model_error_floor() -> None:
    """A wave below model_error_db of the larger ones is model-error leakage, not a wave."""
    ev = np.array([1000.0, 50.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0])  # second: -13 dB
    assert estimate_num_sources(ev, 1000, "mdl") == 2
    assert estimate_num_sources(ev, 1000, "mdl", model_error_db=-15.0) == 2
    assert estimate_num_sources(ev, 1000, "mdl", model_error_db=-10.0) == 1
    with pytest.raises(DspError, match="model_error_db"):
        estimate_num_sources(ev, 1000, "mdl", model_error_db=float("nan"))
