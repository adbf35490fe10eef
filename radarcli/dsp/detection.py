"""Range–azimuth detection: beam maps, their time average and CFAR thresholds from the looks.

Pure functions; the pipeline's detection stage (:mod:`radarcli.detector`) strings
them together. Conventions:

- Beam map of one cycle, ``(beams, bins)`` float64: ``P[j, b] = (1/N) sum_n
  |w_j^H x_n[b]|^2`` with ``w_j = a(theta_j) / sqrt(K)`` (paper eq. 13), the
  Bartlett (delay-and-sum) power of range bin ``b`` in beam ``j``. Noise of
  per-element power ``s2`` gives ``E P = s2`` (the map is in per-element
  units, like the CFAR noise), a point echo of per-element power ``p`` in the
  beam centre adds ``K p``.
- Noise in one cell of one cycle: ``P / s2 ~ Gamma(N, 1/N)`` (``N`` chirps, each an
  independent complex Gaussian look); forward–backward averaging does not
  change a centro-symmetric beam's power, so this holds for every pipeline.
- The detection average (eq. 23 applied to the map): ``M(t) = alpha M(t-1) +
  (1 - alpha) P(t)``, ``M = P`` on the first cycle after a (re)start. Its noise
  is a weighted sum of independent gamma variables; its distribution is
  modelled by a shifted gamma with the sum's first three cumulants
  (:func:`cell_cumulants`), which keeps the false-alarm rate of the thresholds
  below within about 20 % of the configured one at 1e-5 (a two-moment gamma,
  i.e. "effective looks", would give 2.3x too many false alarms).
"""

from __future__ import annotations

import functools
import math
from typing import Any, get_args

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, special

from radarcli.dsp._rows import row_product
from radarcli.dsp.covariance import unitary_matrix
from radarcli.dsp.steering import steering_matrix
from radarcli.errors import DspError
from radarcli.options import CfarKind

#: Squared correlation of the noise power of two range bins below which they count as
#: independent training cells (Hann: 0.44 one bin apart, 0.028 two bins apart).
INDEPENDENT_POWER_CORRELATION = 0.05


def beam_grid(
    num_channels: int, spacing_wavelengths: float, limit_deg: float, oversampling: float = 3.0
) -> tuple[NDArray[np.float64], NDArray[np.complex128]]:
    """Detection beams evenly spaced in ``sin(theta)`` over ``+-limit_deg``.

    The spacing is ``1 / (K d oversampling)`` in ``sin(theta)``: the beam's
    null-to-null width over ``2 oversampling``; at ``oversampling = 3`` a
    uniform array loses at most 0.4 dB between two beams.

    Returns
    -------
    azimuth_deg : (J,) float64, increasing, symmetric about 0.
    weights : (K, J) complex128, ``a(theta_j) / sqrt(K)`` (unit norm).
    """
    if not 0 < limit_deg <= 90:
        raise DspError(f"limit_deg = {limit_deg!r} must be in (0, 90]")
    if not oversampling >= 1:
        raise DspError(f"oversampling = {oversampling!r} must be >= 1")
    du = 1.0 / (num_channels * spacing_wavelengths * oversampling)
    u_max = math.sin(math.radians(limit_deg))
    half = math.floor(u_max / du + 1e-9)
    u = np.arange(-half, half + 1) * du
    az: NDArray[np.float64] = np.degrees(np.arcsin(np.clip(u, -1.0, 1.0)))
    a = steering_matrix(num_channels, az, spacing_wavelengths)
    w = np.asarray(a, dtype=np.complex128) / math.sqrt(num_channels)
    return az, w


def beam_power(
    cube: NDArray[np.complexfloating], weights: NDArray[np.complexfloating]
) -> NDArray[np.float64]:
    """Beam maps of a block of range cubes.

    Parameters
    ----------
    cube : (B, N, K, bins) complex range cubes (chirps, channels, bins).
    weights : (K, J) beam weights (:func:`beam_grid`).

    Returns
    -------
    (B, J, bins) float64 mean power over the chirps of each beam and bin.
    """
    c = np.asarray(cube)
    if c.ndim != 4 or c.shape[2] != weights.shape[0]:
        raise DspError(f"cube shape {c.shape} must be (B, N, K={weights.shape[0]}, bins)")
    wh = np.ascontiguousarray(weights.conj().T).astype(np.result_type(c.dtype, np.complex64))
    y = np.matmul(wh, c)  # (B, N, J, bins)
    p = y.real.astype(np.float64) ** 2 + y.imag.astype(np.float64) ** 2
    out: NDArray[np.float64] = p.mean(axis=1)
    return out


def beam_power_matrix(
    weights: NDArray[np.complexfloating], *, unitary: bool
) -> NDArray[np.float64]:
    """The linear map ``M`` from a covariance to its beam powers, ``R_flat @ M``.

    The mean chirp power of beam ``w`` is ``w^H R_xx w`` with ``R_xx`` the
    bin's sample covariance over the chirps. For a steering vector ``w``
    (:func:`beam_grid`) it equals ``w^H R_fb w`` for the forward-backward
    average too (``Pi conj(w)`` is ``w`` times a phase), so also
    ``b^H R_yy b`` with ``b = Q^H w`` for the real unitary covariance ``R_yy``
    of the proposed pipeline (eq. 22). Either form is linear in ``R``'s
    entries: ``M[(k, l), j] = Re(conj(b_jk) b_jl)`` for real ``R``; for
    complex ``R`` (viewed as interleaved real and imaginary parts) the rows
    ``(k, l, re) = Re(conj(w_jk) w_jl)`` and ``(k, l, im) = -Im(...)``.

    Parameters
    ----------
    weights : (K, J) beam weights (:func:`beam_grid`).
    unitary : the covariances are real unitary-domain ``R_yy`` (else complex ``R_xx``).

    Returns
    -------
    (K * K, J) float64 (unitary) or (2 * K * K, J) float64 (complex).
    """
    w = np.asarray(weights, dtype=np.complex128)
    k = w.shape[0]
    if unitary:
        w = unitary_matrix(k).conj().T @ w
    outer = np.conj(w)[:, None, :] * w[None, :, :]  # (K, K, J): conj(w_k) w_l
    if unitary:
        return np.ascontiguousarray(outer.real.reshape(k * k, -1))
    parts = np.stack((outer.real, -outer.imag), axis=2)  # (K, K, 2, J)
    return np.ascontiguousarray(parts.reshape(2 * k * k, -1))


def beam_power_from_covariance(
    covariance: NDArray[Any], matrix: NDArray[np.float64]
) -> NDArray[np.float64]:
    """Beam maps (B, J, bins) from per-cycle covariances (B, bins, K, K): no cube needed.

    ``matrix`` from :func:`beam_power_matrix` for the covariances' domain. One
    GEMM in the covariances' precision (a float32 quadratic form of a PSD
    matrix is accurate to about 1e-6 of the bin's total power, far below the
    -13 dB sidelobes of the beam; its rows independent of the block,
    :func:`~radarcli.dsp._rows.row_product`), clipped at 0, returned as float64.
    """
    r = np.asarray(covariance)
    b, nb = r.shape[:2]
    flat = r.reshape(b * nb, -1)
    if np.iscomplexobj(flat):
        flat = flat.view(flat.real.dtype)
    if flat.shape[1] != matrix.shape[0]:
        raise DspError(
            f"covariance {r.shape} does not match a beam matrix of {matrix.shape[0]} rows"
        )
    p = row_product(flat, matrix.astype(flat.dtype, copy=False))  # (B * bins, J)
    np.maximum(p, 0, out=p)
    out: NDArray[np.float64] = p.reshape(b, nb, -1).transpose(0, 2, 1).astype(np.float64)
    return out


def averaged_counts(count: int, started: bool, fresh: list[bool]) -> list[int]:
    """Cycles in an eq. 23 average after each cycle of a block.

    ``count``: cycles in it before the block; ``started``: there is an average
    to continue (False at the start or after a reset); ``fresh[j]``: the
    average restarts at cycle ``j``.
    """
    out = []
    for j, f in enumerate(fresh):
        count = 1 if (f or (j == 0 and not started)) else count + 1
        out.append(count)
    return out


def average_maps(
    previous: NDArray[Any] | None,
    maps: NDArray[Any],
    alpha: float,
    fresh: list[bool],
) -> NDArray[Any]:
    """Eq. 23 on beam maps over consecutive cycles: ``M_j = alpha M_{j-1} + (1 - alpha) P_j``.

    ``previous``: the average before the first cycle (None: none); ``maps``:
    (B, ...) (beam maps (B, J, bins), or any per-cycle array, real or
    complex); ``fresh[j]``: the average restarts at cycle ``j`` (``M_j = P_j``).
    """
    if not 0 <= alpha < 1:
        raise DspError(f"alpha = {alpha!r} must satisfy 0 <= alpha < 1")
    if len(fresh) != maps.shape[0]:
        raise DspError(f"{len(fresh)} fresh flags for {maps.shape[0]} maps")
    out = np.empty_like(maps)
    prev = previous
    for j in range(maps.shape[0]):
        average_step(None if fresh[j] else prev, maps[j], alpha, out[j])
        prev = out[j]
    return out


def average_step(
    previous: NDArray[Any] | None, new: NDArray[Any], alpha: float, out: NDArray[Any]
) -> None:
    """One step of eq. 23 into ``out``: ``alpha previous + (1 - alpha) new``, or ``new``
    when there is no ``previous`` (a restart) or ``alpha`` is 0 (``new`` may be ``out``)."""
    if previous is None or alpha == 0:
        if new is not out:
            out[...] = new
        return
    scaled = (1.0 - alpha) * new
    np.multiply(previous, alpha, out=out)
    out += scaled


def average_weights(alpha: float, cycles: int) -> NDArray[np.float64]:
    """Weights of the eq. 23 average ``cycles`` cycles after a restart, newest first (sum 1)."""
    if cycles < 1:
        raise DspError(f"cycles = {cycles!r} must be >= 1")
    if alpha == 0:
        return np.ones(1)
    k = np.arange(cycles, dtype=np.float64)
    w: NDArray[np.float64] = (1.0 - alpha) * alpha**k
    w[-1] = alpha ** (cycles - 1)  # the first cycle starts the average
    return w


def weight_power_sum(alpha: float, cycles: int, power: int) -> float:
    """``sum_c w_c^power`` of :func:`average_weights`, in closed form (any ``cycles``).

    ``alpha^(p (C-1)) + (1 - alpha)^p (1 - alpha^(p (C-1))) / (1 - alpha^p)``: the
    first cycle's weight plus the geometric series of the others. ``power = 2``
    gives the Kish factor: ``n / weight_power_sum(alpha, C, 2)`` effective
    snapshots of an average of ``n`` per cycle.
    """
    if cycles < 1:
        raise DspError(f"cycles = {cycles!r} must be >= 1")
    first = alpha ** (power * (cycles - 1))
    if power == 2:  # (1 - a)^2 / (1 - a^2), simplified
        return float(first + (1.0 - alpha) / (1.0 + alpha) * (1.0 - first))
    return float(first + (1.0 - alpha) ** power * (1.0 - first) / (1.0 - alpha**power))


def cell_cumulants(looks_per_cycle: int, alpha: float, cycles: int) -> tuple[float, float, float]:
    """First three cumulants of one noise cell of the averaged map, in units of the noise power.

    Cycle ``c`` of the average contributes ``w_c G_c`` with ``G_c ~ Gamma(N, 1/N)``
    independent across cycles (cumulants ``(r-1)! / N^(r-1)``), so
    ``kappa_r = (r-1)! sum_c w_c^r / N^(r-1)`` (:func:`weight_power_sum`).
    """
    n = int(looks_per_cycle)
    if n < 1:
        raise DspError(f"looks_per_cycle = {n} must be >= 1")
    c = max(1, cycles)
    return 1.0, weight_power_sum(alpha, c, 2) / n, 2.0 * weight_power_sum(alpha, c, 3) / n**2


def effective_looks(cumulants: tuple[float, float, float]) -> float:
    """Looks of the gamma with the same mean and variance: ``kappa_1^2 / kappa_2``."""
    return cumulants[0] ** 2 / cumulants[1]


def _shifted_gamma(k1: float, k2: float, k3: float) -> tuple[float, float, float]:
    """(shape, loc, scale) of the shifted gamma with cumulants k1, k2, k3 (k3 > 0)."""
    scale = k3 / (2.0 * k2)
    shape = k2 / scale**2
    return shape, k1 - shape * scale, scale


class _ShiftedGamma:
    """The shifted gamma of :func:`_shifted_gamma` through :mod:`scipy.special` directly
    (``scipy.stats.gamma`` gives the same numbers with ten times the overhead per call,
    which made the 38 factors of a pipeline's warm-up take 0.6 s)."""

    def __init__(self, cumulants: tuple[float, float, float]) -> None:
        self.shape, self.loc, self.scale = _shifted_gamma(*cumulants)

    def sf(self, x: NDArray[np.float64]) -> NDArray[np.float64]:
        t = np.maximum((x - self.loc) / self.scale, 0.0)
        out: NDArray[np.float64] = special.gammaincc(self.shape, t)
        return out

    def ppf(self, u: NDArray[np.float64]) -> NDArray[np.float64]:
        out: NDArray[np.float64] = self.loc + self.scale * special.gammaincinv(self.shape, u)
        return out


def _cell_distribution(cumulants: tuple[float, float, float]) -> _ShiftedGamma:
    return _ShiftedGamma(cumulants)


def _mean_distribution(cumulants: tuple[float, float, float], cells: int) -> _ShiftedGamma:
    k1, k2, k3 = cumulants
    return _cell_distribution((k1, k2 / cells, k3 / cells**2))


@functools.lru_cache(maxsize=64)
def _normal_nodes() -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    # 401 nodes (step 0.04): the rule is a trapezoid over a smooth integrand, which
    # converges geometrically; against 1601 nodes every factor of the presets agrees to
    # 1e-12 (relative), at a quarter of the cost (the inverse CDFs at the nodes are most
    # of a factor's time, paid once per warm-up count in each process)
    s = np.linspace(-8.0, 8.0, 401)
    # the standard normal pdf and cdf as scipy.stats.norm computes them (without importing
    # scipy.stats, 0.25 s: radarcli.dsp.windows)
    weights = np.exp(-(s**2) / 2.0) / np.sqrt(2 * np.pi) * (s[1] - s[0])
    return special.ndtr(s), weights / weights.sum()


def _noise_estimate_nodes(
    kind: CfarKind, num_training: int, rank: int, cumulants: tuple[float, float, float]
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Quadrature nodes and weights of the CFAR noise estimate's distribution.

    Nodes at the quantiles ``Phi(s)`` of a normal grid ``s`` in -8..8, so both
    tails are covered to 1e-15; weights ``phi(s) ds`` (they sum to 1).
    """
    u, weights = _normal_nodes()
    if kind == "ca":
        z = _mean_distribution(cumulants, num_training).ppf(u)
    else:
        # The rank-th order statistic of M iid cells: F(Z) ~ Beta(rank, M - rank + 1).
        v = special.betaincinv(rank, num_training - rank + 1, u)
        z = _cell_distribution(cumulants).ppf(v)
    return z, weights


def false_alarm_probability(
    factor: float,
    kind: CfarKind,
    num_training: int,
    rank: int,
    cumulants: tuple[float, float, float],
) -> float:
    """Pfa of the test ``X > factor * Z`` on noise (X: the cell, Z: the CFAR noise estimate).

    ``X`` and the ``num_training`` independent training cells follow
    :func:`cell_cumulants`' shifted gamma; ``Z`` is their mean (``"ca"``) or
    their ``rank``-th smallest (``"os"``). ``Pfa = E_Z[ P(X > factor Z) ]``,
    a quadrature over ``Z``'s distribution.
    """
    z, w = _noise_estimate_nodes(kind, num_training, rank, cumulants)
    return float(np.dot(w, _cell_distribution(cumulants).sf(factor * z)))


@functools.lru_cache(maxsize=1024)
def cfar_factor(
    kind: CfarKind,
    num_training: int,
    rank: int,
    cumulants: tuple[float, float, float],
    pfa: float,
) -> float:
    """The CFAR multiplier that gives ``pfa`` (:func:`false_alarm_probability`), by Brent's method.

    Cached: the pipeline asks for the same few factors every cycle (one per
    warm-up count, then the steady state).
    """
    if not 0 < pfa < 1:
        raise DspError(f"pfa = {pfa!r} must be in (0, 1)")
    if kind not in get_args(CfarKind):
        raise DspError(f"kind = {kind!r} must be 'ca' or 'os'")
    if not 1 <= rank <= num_training:
        raise DspError(f"rank = {rank} must be in 1..num_training = {num_training}")
    z, w = _noise_estimate_nodes(kind, num_training, rank, cumulants)
    cell = _cell_distribution(cumulants)

    def log_pfa(factor: float) -> float:
        p = float(np.dot(w, cell.sf(factor * z)))
        return math.log(p) if p > 0 else -math.inf

    target = math.log(pfa)
    lo, hi = 0.0, 2.0
    while log_pfa(hi) > target:
        lo, hi = hi, 2.0 * hi
        if hi > 1e9:
            raise DspError(f"pfa = {pfa} too small for {kind}-CFAR with {num_training} cells")
    # log Pfa is smooth and decreasing in the factor: Brent's method needs about 8
    # evaluations of the quadrature where bisection to the same 1e-9 needed 30.
    return float(optimize.brentq(lambda f: log_pfa(f) - target, lo, hi, rtol=1e-9))


def training_stride(window_power: NDArray[np.floating], fft_size: int) -> int:
    """Spacing (bins) of independent training cells for a range window.

    The noise of two range bins ``s`` apart has squared correlation
    ``|sum_n w_n^2 e^{-j 2 pi s n / F}|^2 / (sum_n w_n^2)^2`` (``F`` the FFT size);
    the stride is the smallest ``s`` from which every lag has less than
    :data:`INDEPENDENT_POWER_CORRELATION` (1 for a rectangular window, 2 for Hann).
    """
    w2 = np.asarray(window_power, dtype=np.float64) ** 2
    n = np.arange(w2.size)
    lags = np.arange(1, 9)
    rho = np.abs(np.exp(-2j * np.pi * np.outer(lags, n) / fft_size) @ w2) ** 2 / np.sum(w2) ** 2
    high = np.flatnonzero(rho >= INDEPENDENT_POWER_CORRELATION)
    return 1 if high.size == 0 else int(lags[high[-1]] + 1)


def training_table(
    num_bins: int, guard_cells: int, training_cells: int, stride: int
) -> NDArray[np.int64]:
    """Training cells of every range bin: (bins, 2 x training_cells) bin indices.

    In the interior, the ``training_cells`` nearest cells either side beyond
    ``guard_cells``, ``stride`` bins apart (``guard + 1 + stride * i``); near
    an end of the profile, the missing cells are taken further out on the
    other side, so every bin has ``2 x training_cells`` distinct, independent
    cells (a reflected window would count cells twice, and its noise estimate
    would vary more than the threshold assumes: measured 3x the configured
    false-alarm rate within 25 bins of the ends). Order: the nearest first,
    left cells, then right. A profile too short for that (fewer than
    ``2 x training_cells`` cells beside a bin) reuses cells there, with a
    higher false-alarm rate than configured; a window that does not fit either
    side of the profile is an error.
    """
    t = training_cells
    i = np.arange(2 * t)
    r = np.arange(num_bins)[:, None]
    left = r - (guard_cells + 1) - stride * i[None, :]
    right = r + (guard_cells + 1) + stride * i[None, :]
    n_left = np.sum(left >= 0, axis=1)
    n_right = np.sum(right <= num_bins - 1, axis=1)
    reach = guard_cells + 1 + stride * (t - 1)
    if reach >= num_bins:
        raise DspError(
            f"CFAR window of {t} training cells each side every {stride} bins beyond "
            f"{guard_cells} guard cells reaches +-{reach} bins, beyond a profile of {num_bins}"
        )
    n_l = np.minimum(n_left, np.maximum(t, 2 * t - n_right))[:, None]
    cols = i[None, :]
    from_left = np.take_along_axis(left, np.minimum(cols, 2 * t - 1), axis=1)
    from_right = np.take_along_axis(right, np.clip(cols - n_l, 0, 2 * t - 1), axis=1)
    table = np.where(cols < n_l, from_left, from_right)
    for row in np.flatnonzero(n_left + n_right < 2 * t):  # a short profile: cells repeat
        have = np.concatenate((left[row, : n_left[row]], right[row, : n_right[row]]))
        table[row] = np.resize(have, 2 * t)
    return table.astype(np.int64)


def _noise_estimate(win: NDArray[np.float64], kind: CfarKind, rank: int) -> NDArray[np.float64]:
    """CFAR noise from training cells ``win`` (..., M): the mean or the ``rank``-th smallest.

    The mean is summed cell by cell in a fixed order: NumPy's own reduction rounds
    differently with the batch shape, and a cell must not depend on its neighbours.
    """
    if kind == "ca":
        acc = win[..., 0].copy()
        for c in range(1, win.shape[-1]):
            acc += win[..., c]
        out: NDArray[np.float64] = acc / win.shape[-1]
        return out
    return np.partition(win, rank - 1, axis=-1)[..., rank - 1]


def _check_table(table: NDArray[np.int64], maps: NDArray[np.float64]) -> None:
    if table.shape[0] != maps.shape[-1]:
        raise DspError(f"training table for {table.shape[0]} bins, maps of {maps.shape[-1]}")


def cfar_noise_map(
    maps: NDArray[np.float64], table: NDArray[np.int64], kind: CfarKind, rank: int
) -> NDArray[np.float64]:
    """CFAR noise estimate of every cell of ``maps`` (..., bins) from the cells in ``table``.

    ``table``: (bins, M) training cells of each bin (:func:`training_table`).
    ``"ca"``: the mean of the training cells, in the table's order (bit-identical
    whatever the batch shape); ``"os"``: the ``rank``-th smallest.
    """
    _check_table(table, maps)
    return _noise_estimate(maps[..., table], kind, rank)


def cfar_noise_cells(
    maps: NDArray[np.float64],
    table: NDArray[np.int64],
    kind: CfarKind,
    rank: int,
    cells: tuple[NDArray[np.intp], ...],
) -> NDArray[np.float64]:
    """:func:`cfar_noise_map` at some cells only: the same values, bit for bit.

    ``maps``: (B, J, bins); ``cells``: index arrays (cycle, beam, bin) of the
    cells to estimate, e.g. the local maxima (a ninth of the cells in noise).
    """
    _check_table(table, maps)
    b, j, r = cells
    nj, nb = maps.shape[1:]
    flat = ((b * nj + j) * nb)[:, None] + table[r]  # one flat gather, not three index arrays
    return _noise_estimate(np.ascontiguousarray(maps).reshape(-1)[flat], kind, rank)


def local_maxima(maps: NDArray[np.float64]) -> NDArray[np.bool_]:
    """Cells of ``maps`` (B, J, bins) that are maxima of their 3 x 3 beam x range neighbourhood.

    The neighbourhood maximum is taken along range, then along beams, with
    shifted slices (an edge cell has no neighbour beyond the edge).
    """
    m = np.asarray(maps)
    along = m.copy()
    np.maximum(along[..., 1:], m[..., :-1], out=along[..., 1:])
    np.maximum(along[..., :-1], m[..., 1:], out=along[..., :-1])
    both = along.copy()
    np.maximum(both[..., 1:, :], along[..., :-1, :], out=both[..., 1:, :])
    np.maximum(both[..., :-1, :], along[..., 1:, :], out=both[..., :-1, :])
    out: NDArray[np.bool_] = m >= both
    return out
