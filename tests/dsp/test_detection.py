"""Range-azimuth detection: beam maps, their time average, looks and CFAR thresholds."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from numpy.typing import NDArray
from scipy import stats

from radarcli import dsp
from radarcli.dsp import detection as ddet
from radarcli.errors import DspError

K, D = 8, 0.5


def _cube(rng: np.random.Generator, shape: tuple[int, ...]) -> NDArray[np.complex128]:
    out: NDArray[np.complex128] = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    return out / math.sqrt(2)


def _plane_wave(azimuth_deg: float, n: int) -> np.ndarray:
    """(N, K) unit per-element power wave, x[n, k] = e^{j phi_n} e^{-j k mu} (radarcli.radar)."""
    mu = 2 * np.pi * D * np.sin(np.deg2rad(azimuth_deg))
    phase = np.random.default_rng(0).uniform(0, 2 * np.pi, n)
    return np.exp(1j * phase)[:, None] * np.exp(-1j * np.arange(K) * mu)[None, :]


# ---- beam_grid / beam_power ---------------------------------------------------------


@pytest.mark.parametrize("oversampling", [1.0, 3.0, 4.5])
@pytest.mark.parametrize("limit_deg", [20.0, 60.0, 90.0])
def test_beam_grid_even_in_sine_symmetric_unit_norm(limit_deg: float, oversampling: float) -> None:
    az, w = ddet.beam_grid(K, D, limit_deg, oversampling)
    du = 1.0 / (K * D * oversampling)
    u = np.sin(np.deg2rad(az))
    assert az.dtype == np.float64 and w.shape == (K, az.size) and w.dtype == np.complex128
    np.testing.assert_allclose(az, -az[::-1], atol=1e-12)  # symmetric, includes 0 (odd count)
    assert az.size % 2 == 1 and np.all(np.diff(az) > 0)
    np.testing.assert_allclose(np.diff(u), du, rtol=1e-9)
    u_max = math.sin(math.radians(limit_deg))
    assert np.max(np.abs(u)) <= u_max + 1e-12 < np.max(np.abs(u)) + du  # no room for one more
    np.testing.assert_allclose(np.linalg.norm(w, axis=0), 1.0, rtol=1e-12)
    # The weights are the array response / sqrt(K): w_j = a(theta_j) / sqrt(K).
    mu = 2 * np.pi * D * u
    np.testing.assert_allclose(w, np.exp(-1j * np.outer(np.arange(K), mu)) / math.sqrt(K))


def test_beam_grid_rejects_bad_limits() -> None:
    with pytest.raises(DspError, match="limit_deg"):
        ddet.beam_grid(K, D, 0.0)
    with pytest.raises(DspError, match="limit_deg"):
        ddet.beam_grid(K, D, 91.0)
    with pytest.raises(DspError, match="oversampling"):
        ddet.beam_grid(K, D, 60.0, 0.5)


def test_plane_wave_from_a_beam_gives_k_p_there_and_its_maximum() -> None:
    az, w = ddet.beam_grid(K, D, 60.0)
    p, n, bins, b0 = 0.37, 4, 3, 1
    for j in (0, az.size // 2, az.size // 2 + 3, az.size - 1):
        cube = np.zeros((1, n, K, bins), np.complex128)
        cube[0, :, :, b0] = math.sqrt(p) * _plane_wave(az[j], n)
        maps = ddet.beam_power(cube, w)
        assert maps.shape == (1, az.size, bins)
        assert maps[0, j, b0] == pytest.approx(K * p, rel=1e-12)
        assert int(np.argmax(maps[0, :, b0])) == j
        assert np.all(maps[0][:, [0, 2]] == 0)


def test_beam_power_of_noise_plus_wave_is_k_p_plus_noise_power() -> None:
    # Per-element noise power s2 gives E P = s2 in every beam (per-element units); a wave of
    # per-element power p in the beam centre adds K p. P per chirp and bin has variance
    # s2^2 + 2 K p s2 = 9 here, so the mean over 64 x 2000 values has a standard error 0.008.
    rng = np.random.default_rng(5)
    az, w = ddet.beam_grid(K, D, 60.0)
    j, n, bins, p, s2 = az.size // 2 + 2, 64, 2000, 0.5, 1.0
    noise = math.sqrt(s2) * _cube(rng, (1, n, K, bins))
    wave = math.sqrt(p) * _plane_wave(az[j], n)[None, :, :, None]
    maps = ddet.beam_power(noise + wave, w)
    assert maps[0, j].mean() == pytest.approx(K * p + s2, abs=0.05)
    assert ddet.beam_power(noise, w)[0].mean(axis=1) == pytest.approx(
        np.full(az.size, s2), abs=0.02
    )


def test_beam_power_equals_direct_loop() -> None:
    rng = np.random.default_rng(1)
    _, w = ddet.beam_grid(K, D, 60.0)
    cube = _cube(rng, (3, 5, K, 17))
    maps = ddet.beam_power(cube, w)
    ref = np.zeros(maps.shape)
    for b in range(3):
        for j in range(w.shape[1]):
            for r in range(17):
                ref[b, j, r] = np.mean(
                    [abs(np.vdot(w[:, j], cube[b, n, :, r])) ** 2 for n in range(5)]
                )
    np.testing.assert_allclose(maps, ref, rtol=1e-12)


def test_beam_power_complex64_and_batches() -> None:
    rng = np.random.default_rng(2)
    _, w = ddet.beam_grid(K, D, 60.0)
    cube = _cube(rng, (4, 3, K, 32)).astype(np.complex64)
    maps = ddet.beam_power(cube, w)
    assert maps.dtype == np.float64
    np.testing.assert_allclose(maps, ddet.beam_power(cube.astype(np.complex128), w), rtol=1e-5)
    for b in range(4):  # batched equals per cycle, bit for bit
        np.testing.assert_array_equal(maps[b], ddet.beam_power(cube[b : b + 1], w)[0])
    with pytest.raises(DspError, match="cube shape"):
        ddet.beam_power(cube[0], w)


# ---- average_maps / average_weights / cell_cumulants --------------------------------


@pytest.mark.parametrize("complex_", [False, True])
def test_average_maps_is_the_recursion(complex_: bool) -> None:
    rng = np.random.default_rng(3)
    maps = rng.standard_normal((7, 2, 5)) + (1j * rng.standard_normal((7, 2, 5)) if complex_ else 0)
    prev = rng.standard_normal((2, 5)) + (1j * rng.standard_normal((2, 5)) if complex_ else 0)
    alpha = 0.7
    out = ddet.average_maps(prev, maps, alpha, [False] * 7)
    m = prev
    for j in range(7):
        m = alpha * m + (1 - alpha) * maps[j]
        np.testing.assert_allclose(out[j], m, rtol=1e-14)
    assert out.dtype == maps.dtype


def test_average_maps_restarts_and_edge_cases() -> None:
    rng = np.random.default_rng(4)
    maps = rng.standard_normal((6, 3))
    prev = rng.standard_normal(3)
    out = ddet.average_maps(prev, maps, 0.8, [False, False, False, True, False, False])
    np.testing.assert_array_equal(out[3], maps[3])
    np.testing.assert_allclose(out[4], 0.8 * maps[3] + 0.2 * maps[4], rtol=1e-15)
    np.testing.assert_allclose(out[0], 0.8 * prev + 0.2 * maps[0], rtol=1e-15)
    # No previous average: the first cycle starts it.
    none = ddet.average_maps(None, maps, 0.8, [False] * 6)
    np.testing.assert_array_equal(none[0], maps[0])
    # alpha = 0: this cycle only.
    np.testing.assert_array_equal(ddet.average_maps(prev, maps, 0.0, [False] * 6), maps)
    with pytest.raises(DspError, match="alpha"):
        ddet.average_maps(prev, maps, 1.0, [False] * 6)
    with pytest.raises(DspError, match="alpha"):
        ddet.average_maps(prev, maps, -0.1, [False] * 6)
    with pytest.raises(DspError, match="fresh flags"):
        ddet.average_maps(prev, maps, 0.5, [False] * 5)


@pytest.mark.parametrize("split", [1, 4, 6, 9])
def test_average_maps_in_two_pieces_equals_whole(split: int) -> None:
    rng = np.random.default_rng(5)
    maps = rng.exponential(size=(10, 4, 16))
    fresh = [True, False, False, False, False, False, True, False, False, False]
    whole = ddet.average_maps(None, maps, 0.9, fresh)
    first = ddet.average_maps(None, maps[:split], 0.9, fresh[:split])
    second = ddet.average_maps(first[-1], maps[split:], 0.9, fresh[split:])
    np.testing.assert_array_equal(np.concatenate((first, second)), whole)


@pytest.mark.parametrize("alpha", [0.0, 0.5, 0.9])
@pytest.mark.parametrize("cycles", [1, 2, 10, 50])
def test_average_weights_sum_to_one_and_are_the_recursion(alpha: float, cycles: int) -> None:
    w = ddet.average_weights(alpha, cycles)
    assert w.sum() == pytest.approx(1.0, rel=1e-12)
    # Average unit impulses: cycle c's map is e_c, so the last average holds each cycle's weight.
    impulses = np.eye(cycles)
    last = ddet.average_maps(None, impulses, alpha, [True] + [False] * (cycles - 1))[-1]
    newest_first = last[::-1]
    np.testing.assert_allclose(newest_first[: w.size], w, rtol=1e-12)
    assert np.all(newest_first[w.size :] == 0)  # alpha = 0: only the newest cycle
    with pytest.raises(DspError, match="cycles"):
        ddet.average_weights(alpha, 0)


def test_cell_cumulants_closed_forms() -> None:
    # alpha = 0: Gamma(N, 1/N) itself.
    assert ddet.cell_cumulants(3, 0.0, 100) == pytest.approx((1.0, 1 / 3, 2 / 9), rel=1e-14)
    # Steady state: var = (1 - alpha) / ((1 + alpha) N), third = 2 (1-a)^3 / ((1 - a^3) N^2).
    a, n = 0.9, 3
    k = ddet.cell_cumulants(n, a, 10**6)
    assert k[1] == pytest.approx((1 - a) / ((1 + a) * n), rel=1e-8)
    assert k[2] == pytest.approx(2 * (1 - a) ** 3 / ((1 - a**3) * n**2), rel=1e-8)
    with pytest.raises(DspError, match="looks_per_cycle"):
        ddet.cell_cumulants(0, 0.5, 3)


@pytest.mark.parametrize(("alpha", "cycles"), [(0.0, 1), (0.9, 60)])
def test_cell_cumulants_match_monte_carlo(alpha: float, cycles: int) -> None:
    n, samples = 3, 200_000
    rng = np.random.default_rng(6)
    w = ddet.average_weights(alpha, cycles)
    x = (rng.standard_gamma(n, size=(samples, w.size)) / n) @ w
    c = x - x.mean()
    measured = (x.mean(), np.mean(c**2), np.mean(c**3))
    stderr = (x.std(), np.std(c**2), np.std(c**3))
    for m, k, s in zip(measured, ddet.cell_cumulants(n, alpha, cycles), stderr, strict=True):
        assert abs(m - k) < 4 * s / math.sqrt(samples)


# ---- training cells and CFAR noise --------------------------------------------------


def test_training_stride_boxcar_and_hann() -> None:
    assert ddet.training_stride(scipy.signal.get_window("boxcar", 256), 256) == 1
    assert ddet.training_stride(scipy.signal.get_window("hann", 256), 256) == 2


def test_hann_adjacent_bins_power_correlation_monte_carlo() -> None:
    # The reason for stride 2: the noise power of adjacent Hann-windowed bins has correlation
    # (2/3)^2 = 0.44 (periodic Hann), two bins apart (1/6)^2 = 0.028 < the 0.05 limit.
    rng = np.random.default_rng(7)
    win = scipy.signal.get_window("hann", 256)
    power = np.abs(np.fft.fft(_cube(rng, (2000, 256)) * win, axis=1)) ** 2
    corr = [np.corrcoef(power.ravel(), np.roll(power, -s, axis=1).ravel())[0, 1] for s in (1, 2)]
    assert corr[0] == pytest.approx(4 / 9, abs=0.015)
    assert corr[1] == pytest.approx(1 / 36, abs=0.01)
    assert corr[1] < ddet.INDEPENDENT_POWER_CORRELATION < corr[0]


def test_training_table_interior_and_edges() -> None:
    n, guard, t, stride = 40, 1, 3, 2
    table = ddet.training_table(n, guard, t, stride)
    assert table.shape == (n, 2 * t) and table.dtype == np.int64
    # interior: the nearest t cells each side beyond the guard, every stride bins
    np.testing.assert_array_equal(table[20], [18, 16, 14, 22, 24, 26])
    for r in range(n):
        row = table[r]
        assert np.unique(row).size == 2 * t  # distinct cells, also at the ends
        assert np.all((row >= 0) & (row < n))
        assert np.all(np.abs(row - r) > guard)  # never the cell or its guard cells
        same_side = np.sort(row[row < r]), np.sort(row[row > r])
        for side in same_side:  # every stride bins: independent noise
            assert np.all(np.diff(side) == stride)
    # the first bin has no left neighbours: all 2t cells on the right
    np.testing.assert_array_equal(table[0], [2, 4, 6, 8, 10, 12])
    np.testing.assert_array_equal(table[-1], [37, 35, 33, 31, 29, 27])
    # bin 2: one cell on the left (bin 0), five on the right
    np.testing.assert_array_equal(table[2], [0, 4, 6, 8, 10, 12])


def test_training_table_short_profile_reuses_cells_and_too_short_is_an_error() -> None:
    table = ddet.training_table(10, 1, 3, 2)  # 9 cells beside a bin at most
    assert np.all((table >= 0) & (table < 10))
    assert np.all(np.abs(table - np.arange(10)[:, None]) > 1)
    with pytest.raises(DspError, match="beyond a profile of 6"):
        ddet.training_table(6, 1, 3, 2)  # reaches 1 + 1 + 2 * 2 = 6 bins


def test_cfar_noise_map_by_hand() -> None:
    maps = np.array([1.0, 2, 4, 8, 16, 32, 64, 128, 256, 512])
    table = ddet.training_table(10, 0, 2, 2)  # interior: r-1, r-3, r+1, r+3
    ca = ddet.cfar_noise_map(maps, table, "ca", 1)
    assert ca[4] == (8 + 2 + 32 + 128) / 4  # cells 3, 1, 5, 7
    assert ca[0] == (2 + 8 + 32 + 128) / 4  # cells 1, 3, 5, 7: all on the right
    assert ca[9] == (256 + 64 + 16 + 4) / 4  # cells 8, 6, 4, 2
    os2 = ddet.cfar_noise_map(maps, table, "os", 2)
    os3 = ddet.cfar_noise_map(maps, table, "os", 3)
    assert (os2[4], os3[4]) == (8.0, 32.0)
    np.testing.assert_allclose(ca, maps[table].mean(axis=-1), rtol=1e-15)
    np.testing.assert_array_equal(os3, np.sort(maps[table], axis=-1)[:, 2])
    with pytest.raises(DspError, match="training table for 10 bins"):
        ddet.cfar_noise_map(maps[:4], table, "ca", 1)


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_cfar_noise_map_bit_identical_whatever_the_batch(kind: ddet.CfarKind) -> None:
    rng = np.random.default_rng(8)
    maps = rng.exponential(size=(5, 7, 64))
    table = ddet.training_table(64, 2, 8, 2)
    full = ddet.cfar_noise_map(maps, table, kind, 12)
    for b in range(5):
        for j in range(7):
            one = ddet.cfar_noise_map(maps[b, j], table, kind, 12)
            np.testing.assert_array_equal(full[b, j], one)
    np.testing.assert_array_equal(ddet.cfar_noise_map(maps[2:3], table, kind, 12), full[2:3])


@pytest.mark.parametrize("kind", ["ca", "os"])
def test_cfar_noise_cells_equal_the_map_at_those_cells(kind: ddet.CfarKind) -> None:
    rng = np.random.default_rng(10)
    maps = rng.exponential(size=(3, 5, 40))
    table = ddet.training_table(40, 1, 6, 2)  # one-sided within 12 bins of the ends
    cells = np.nonzero(ddet.local_maxima(maps))
    assert np.any(cells[2] < 12) and np.any(cells[2] >= 40 - 12)
    got = ddet.cfar_noise_cells(maps, table, kind, 9, cells)
    np.testing.assert_array_equal(got, ddet.cfar_noise_map(maps, table, kind, 9)[cells])
    with pytest.raises(DspError, match="training table for 40 bins"):
        ddet.cfar_noise_cells(maps[..., :12], table, kind, 9, cells)


# ---- CFAR factors ---------------------------------------------------------------


def test_ca_factor_alpha0_is_the_f_distribution_quantile() -> None:
    # Gamma(N, 1/N) cell over the mean of M such cells is F(2N, 2NM).
    n, m, pfa = 3, 16, 1e-4
    f = ddet.cfar_factor("ca", m, 1, ddet.cell_cumulants(n, 0.0, 1), pfa)
    assert stats.f.sf(f, 2 * n, 2 * n * m) == pytest.approx(pfa, rel=1e-4)


def test_os_factor_one_look_matches_closed_form() -> None:
    # Exponential cells: Pfa = prod_{i<k} (M - i) / (M - i + T) (Rohling's OS-CFAR).
    m, rank, pfa = 16, 12, 1e-4
    t = ddet.cfar_factor("os", m, rank, ddet.cell_cumulants(1, 0.0, 1), pfa)
    i = np.arange(rank)
    assert np.prod((m - i) / (m - i + t)) == pytest.approx(pfa, rel=1e-4)


def _independent_cells(
    rng: np.random.Generator, alpha: float, shape: tuple[int, int]
) -> tuple[NDArray[np.float64], tuple[float, float, float]]:
    """Noise cells of the averaged map: sum_c w_c G_c, G_c ~ Gamma(3, 1/3) (steady state)."""
    n = 3
    if alpha == 0:
        return rng.standard_gamma(n, size=shape) / n, ddet.cell_cumulants(n, 0.0, 1)
    cap = math.ceil(math.log(1e-9) / math.log(alpha))  # cell_cumulants' own steady-state cap
    w = ddet.average_weights(alpha, cap)
    cells = np.empty(shape)
    for r in range(shape[0]):
        cells[r] = (rng.standard_gamma(n, size=(shape[1], w.size)) / n) @ w
    return cells, ddet.cell_cumulants(n, alpha, 10**6)


@pytest.mark.parametrize("alpha", [0.0, 0.9])
def test_cfar_false_alarm_rate_monte_carlo(alpha: float) -> None:
    # Every cell of 100 independent rows is tested against 2 x 8 training cells next to it
    # (guard 1) with cfar_noise_map, as the detector does, the ends included (one-sided
    # training cells there). 100 x 2048 = 204,800 tests at pfa 1e-3 give ~205 false
    # alarms, a binomial error of 7 %: the factor-1.5 band is > 5 standard errors wide.
    pfa, rows, bins = 1e-3, 100, 2048
    table = ddet.training_table(bins, 1, 8, 1)
    rng = np.random.default_rng(9)
    cells, cumulants = _independent_cells(rng, alpha, (rows, bins))
    assert cells.var() == pytest.approx(cumulants[1], rel=0.02)
    cases: tuple[tuple[ddet.CfarKind, int], ...] = (("ca", 1), ("os", 12))
    for kind, rank in cases:
        factor = ddet.cfar_factor(kind, table.shape[1], rank, cumulants, pfa)
        z = ddet.cfar_noise_map(cells, table, kind, rank)
        rate = float(np.mean(cells > factor * z))
        edges = float(np.mean((cells > factor * z)[:, np.r_[0:100, bins - 100 : bins]]))
        assert edges < 2.5 * pfa, (kind, edges)  # the ends no worse (3x with reflection)
        assert pfa / 1.5 < rate < 1.5 * pfa, (kind, rate)


@pytest.mark.parametrize(("kind", "rank"), [("ca", 1), ("os", 18)])
def test_cfar_factor_decreases_with_looks(kind: ddet.CfarKind, rank: int) -> None:
    by_chirps = [
        ddet.cfar_factor(kind, 24, rank, ddet.cell_cumulants(n, 0.0, 1), 1e-5)
        for n in (1, 2, 3, 8, 16)
    ]
    assert np.all(np.diff(by_chirps) < 0)
    by_alpha = [
        ddet.cfar_factor(kind, 24, rank, ddet.cell_cumulants(3, a, 10**6), 1e-5)
        for a in (0.0, 0.5, 0.8, 0.95)
    ]
    assert np.all(np.diff(by_alpha) < 0)
    assert by_alpha[-1] > 1.0  # still above the noise level


def test_cfar_factor_errors() -> None:
    cum = ddet.cell_cumulants(3, 0.0, 1)
    for pfa in (0.0, 1.0):
        with pytest.raises(DspError, match="pfa"):
            ddet.cfar_factor("ca", 16, 1, cum, pfa)
    for rank in (0, 17):
        with pytest.raises(DspError, match="rank"):
            ddet.cfar_factor("os", 16, rank, cum, 1e-3)
    with pytest.raises(DspError, match="kind"):
        ddet.cfar_factor("x", 16, 1, cum, 1e-3)


# ---- local maxima -----------------------------------------------------------------


def test_local_maxima_by_hand() -> None:
    m = np.array(
        [
            [1, 1, 2, 1, 0, 0],
            [1, 2, 9, 4, 1, 0],
            [0, 1, 2, 1, 1, 1],
            [0, 0, 1, 1, 5, 5],
        ],
        dtype=np.float64,
    )
    expected = np.zeros(m.shape, bool)
    expected[1, 2] = True  # the peak; its shoulder (1, 3) is not
    expected[3, 4] = expected[3, 5] = True  # a plateau at the edge: both cells
    # A second, much stronger map in the batch does not leak into the first.
    got = ddet.local_maxima(np.stack((m, 100 + m[::-1])))
    np.testing.assert_array_equal(got[0], expected)
    np.testing.assert_array_equal(got[1], expected[::-1])


@pytest.mark.parametrize("unitary", [True, False])
def test_beam_power_from_covariance_equals_the_cube_maps(unitary: bool) -> None:
    # Steering weights see the forward-backward (and so the unitary) covariance as the
    # forward one: the maps from either covariance equal the chirp-power maps of the cube.
    rng = np.random.default_rng(8)
    az, w = ddet.beam_grid(8, 0.5, 60.0, 3.0)
    shape = (3, 4, 8, 20)
    cube = rng.standard_normal(shape) + 1j * rng.standard_normal(shape)
    cube[:, :, :, 5] += 30 * dsp.steering_matrix(8, [17.0], 0.5)[:, 0][None, None, :]
    ref = ddet.beam_power(cube, w)
    if unitary:
        r = dsp.unitary_cube_covariance(cube)
    else:
        x = cube.transpose(0, 3, 2, 1).reshape(-1, 8, 4)
        r = dsp.sample_covariance(x).reshape(3, 20, 8, 8)
    m = ddet.beam_power_matrix(w, unitary=unitary)
    maps = ddet.beam_power_from_covariance(r, m)
    assert maps.shape == ref.shape == (3, az.size, 20) and maps.dtype == np.float64
    np.testing.assert_allclose(maps, ref, rtol=1e-12, atol=1e-12 * ref.max())
    # The wave at 17 deg peaks in the beam nearest 17 deg.
    assert abs(az[np.argmax(maps[0, :, 5])] - 17.0) < 4.0
    # float32 covariances: float32 round-off of the bin's power.
    m32 = ddet.beam_power_from_covariance(r.astype(np.float32 if unitary else np.complex64), m)
    np.testing.assert_allclose(m32, ref, rtol=0, atol=1e-5 * ref.max())
    with pytest.raises(DspError, match="beam matrix"):
        ddet.beam_power_from_covariance(r[:, :, :4, :4], m)
