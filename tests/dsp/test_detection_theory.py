"""Exact detection theory (Gil-Pelaez inversion) against closed forms and Monte Carlo."""

import math

import numpy as np
import pytest
from scipy import special, stats

from radarcli.dsp import detection as ddet
from radarcli.dsp import detection_theory as dt
from radarcli.errors import DspError

N = 3
ONE = np.ones(1)


def _swerling1_one_cycle(t: float, n: int, s: float) -> float:
    """P(|a + nbar|^2 + Gamma(N-1, 1/N) > t), a + nbar ~ CN(0, s + 1/N): by convolution."""
    m = s + 1.0 / n
    if n == 1:
        return math.exp(-t / m)
    k = n - 1.0 / m  # the exponential's rate against the gamma's: N - 1/m
    return float(
        special.gammaincc(n - 1, n * t)
        + math.exp(-t / m) * (n / k) ** (n - 1) * special.gammainc(n - 1, k * t)
    )


@pytest.mark.parametrize("t", [0.3, 1.0, 2.0, 4.0, 6.0])
def test_one_cycle_of_noise_is_gamma(t: float) -> None:
    p = dt.exceedance_probability(t, N, ONE, method="inversion")
    exact = stats.gamma(N, scale=1 / N).sf(t)
    assert p == pytest.approx(exact, rel=1e-6, abs=1e-12)


@pytest.mark.parametrize("s", [0.5, 2.0, 8.0])
@pytest.mark.parametrize("t", [1.0, 3.0, 6.0])
def test_one_cycle_swerling0_is_noncentral_chi_square(s: float, t: float) -> None:
    p = dt.exceedance_probability(t, N, ONE, s, 0, method="inversion")
    exact = stats.ncx2(2 * N, 2 * N * s).sf(2 * N * t)
    assert p == pytest.approx(exact, abs=1e-9)
    assert dt.exceedance_probability(t, N, ONE, s, 0) == pytest.approx(exact, abs=1e-12)


@pytest.mark.parametrize("s", [0.5, 2.0, 8.0])
@pytest.mark.parametrize("t", [1.0, 3.0, 6.0])
def test_one_cycle_swerling1_matches_its_closed_form(s: float, t: float) -> None:
    exact = _swerling1_one_cycle(t, N, s)
    assert dt.exceedance_probability(t, N, ONE, s, 1, method="inversion") == pytest.approx(
        exact, abs=1e-9
    )
    assert dt.exceedance_probability(t, N, ONE, s, 1) == pytest.approx(exact, abs=1e-12)


def test_one_chirp_swerling1_is_exponential() -> None:
    assert dt.exceedance_probability(5.0, 1, ONE, 3.0, 1) == pytest.approx(math.exp(-5.0 / 4.0))


@pytest.mark.parametrize("pfa", [1e-3, 1e-6])
def test_threshold_of_one_cycle_is_the_gamma_quantile(pfa: float) -> None:
    assert dt.ideal_threshold(pfa, N, ONE) == pytest.approx(
        stats.gamma(N, scale=1 / N).isf(pfa), rel=1e-9
    )


def test_steady_state_weights() -> None:
    w = dt.steady_state_weights(0.9)
    assert w[0] == pytest.approx(0.1) and w[1] == pytest.approx(0.09)
    assert 0.9 ** (w.size - 1) >= dt.WEIGHT_FLOOR > 0.9**w.size
    assert w.sum() == pytest.approx(1.0, abs=1e-11)
    # the cumulants the detector models are those of this sum
    k = ddet.cell_cumulants(N, 0.9, 10_000)
    assert np.sum(w**2) / N == pytest.approx(k[1], rel=1e-9)
    assert ddet.effective_looks(k) == pytest.approx(N * 1.9 / 0.1)
    assert dt.steady_state_weights(0.0).tolist() == [1.0]


def _monte_carlo(
    rng: np.random.Generator, w: np.ndarray, s: float, swerling: int, trials: int
) -> np.ndarray:
    """Samples of T = sum_c w_c P_c, drawn the way the signal model is defined."""
    c = w.size
    if swerling == 0:
        p = rng.noncentral_chisquare(2 * N, 2 * N * s, size=(trials, c)) / (2 * N)
    else:
        p = rng.exponential(s + 1.0 / N, size=(trials, c)) + rng.gamma(
            N - 1, 1.0 / N, size=(trials, c)
        )
    return p @ w


@pytest.mark.parametrize("swerling", [0, 1])
def test_averaged_statistic_matches_monte_carlo(swerling: int) -> None:
    w = dt.steady_state_weights(0.9, floor=1e-6)  # 132 cycles: the MC stays small
    rng = np.random.default_rng([11, swerling])
    trials = 40_000
    t = dt.ideal_threshold(1e-2, N, w)
    noise = _monte_carlo(rng, w, 0.0, 0, trials)
    pfa = np.mean(noise > t)
    assert abs(pfa - 1e-2) < 4 * math.sqrt(1e-2 * 0.99 / trials)
    for s in (0.3, 0.6):  # beam SNR: Pd about 0.3 .. 0.95
        pd = dt.exceedance_probability(t, N, w, s, swerling)
        mc = np.mean(_monte_carlo(rng, w, s, swerling, trials) > t)
        assert 0.1 < pd < 0.99
        assert abs(mc - pd) < 4 * math.sqrt(pd * (1 - pd) / trials), (s, pd, mc)


def test_batch_of_thresholds_equals_one_by_one() -> None:
    w = dt.steady_state_weights(0.8)
    t = np.array([[0.5, 1.0], [1.5, 2.5]])
    batch = dt.exceedance_probabilities(t, N, w, 0.7, 1)
    assert batch.shape == (2, 2)
    for i in np.ndindex(t.shape):
        assert batch[i] == pytest.approx(dt.exceedance_probability(t[i], N, w, 0.7, 1), abs=1e-14)
    assert dt.exceedance_probabilities(np.array([-1.0, 0.0]), N, w).tolist() == [1.0, 1.0]


def test_snr_for_pd_inverts_detection_probability() -> None:
    w = dt.steady_state_weights(0.9)
    t = dt.ideal_threshold(1e-5, N, w)
    s0 = dt.snr_for_pd(0.9, 1e-5, N, w, 8, 0, threshold=t)
    s1 = dt.snr_for_pd(0.9, 1e-5, N, w, 8, 1, threshold=t)
    assert dt.detection_probability(s0, 1e-5, N, w, 8, 0, threshold=t) == pytest.approx(
        0.9, abs=1e-5
    )
    assert dt.detection_probability(s1, 1e-5, N, w, 8, 1, threshold=t) == pytest.approx(
        0.9, abs=1e-5
    )
    assert s1 > s0  # a fluctuating target needs more SNR ...
    assert dt.snr_for_pd(0.9, 1e-5, N, ONE, 8, 0) > s0 + 5  # ... and so does one cycle


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_cfar_of_one_cycle_agrees_with_the_detectors_model(kind: str) -> None:
    # one cycle: the detector's shifted gamma is the exact Gamma(N, 1/N), so both agree
    cum = ddet.cell_cumulants(N, 0.9, 1)
    factor = ddet.cfar_factor(kind, 24, 14, cum, 1e-5)  # type: ignore[arg-type]
    nodes = dt.cfar_noise_nodes(kind, 24, 14, N, ONE)  # type: ignore[arg-type]
    assert dt.cfar_exceedance_probability(factor, nodes, N, ONE) == pytest.approx(1e-5, rel=1e-4)


def test_cfar_of_the_averaged_map_matches_monte_carlo() -> None:
    w = dt.steady_state_weights(0.5, floor=1e-6)  # 20 cycles
    m, rank, trials = 16, 10, 20_000
    cum = ddet.cell_cumulants(N, 0.5, 10_000)
    factor = ddet.cfar_factor("os", m, rank, cum, 1e-2)
    nodes = dt.cfar_noise_nodes("os", m, rank, N, w)
    rng = np.random.default_rng(5)
    cells = np.stack([_monte_carlo(rng, w, 0.0, 0, trials) for _ in range(m)], axis=1)
    z = np.sort(cells, axis=1)[:, rank - 1]
    for s in (0.0, 1.0):
        p = dt.cfar_exceedance_probability(factor, nodes, N, w, s, 1)
        mc = np.mean(_monte_carlo(rng, w, s, 1, trials) > factor * z)
        assert abs(mc - p) < 4 * math.sqrt(p * (1 - p) / trials) + 1e-4, (s, p, mc)


def test_bad_arguments_raise() -> None:
    with pytest.raises(DspError, match="alpha"):
        dt.steady_state_weights(1.0)
    with pytest.raises(DspError, match="swerling"):
        dt.exceedance_probability(1.0, N, ONE, 1.0, 2)  # type: ignore[arg-type]
    with pytest.raises(DspError, match="looks"):
        dt.exceedance_probability(1.0, 0, ONE)
    with pytest.raises(DspError, match="pfa"):
        dt.ideal_threshold(0.0, N, ONE)
    with pytest.raises(DspError, match="beam_snr"):
        dt.exceedance_probability(1.0, N, ONE, -1.0)
