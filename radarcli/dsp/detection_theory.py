"""Exact Pd and threshold of the ideal square-law detector on the detection statistic.

The statistic is the one the detection stage tests (:mod:`radarcli.dsp.detection`):
the beam power of one range–beam cell averaged over the ``N`` chirps of a cycle,
then over cycles by eq. 23 with weights ``w_c`` (newest first, sum 1),

    T = sum_c w_c P_c,    P_c = (1/N) sum_n |y_{c,n}|^2,

in units of the noise power of the cell (the per-element noise power: the beam
weights have unit norm). ``y_{c,n} = a_{c,n} + n_{c,n}`` with unit-power
circular Gaussian noise ``n`` independent over chirps and cycles and the echo
``a`` of *beam SNR* ``s = K snr`` (``snr`` the per-element SNR, the echo in the
beam centre):

- Swerling 0: ``|a| = sqrt(s)`` fixed; ``P_c`` is a noncentral chi-square with
  ``2N`` degrees of freedom and noncentrality ``2Ns``, scaled ``1/(2N)``:
  ``phi_P(v) = (1 - iv/N)^-N exp(i v s / (1 - iv/N))``.
- Swerling 1: ``a_c ~ CN(0, s)`` common to the ``N`` chirps of cycle ``c``
  (coherent over a cycle), independent across cycles. The chirp mean
  ``a_c + nbar_c ~ CN(0, s + 1/N)`` and the residual about it are independent:
  ``P_c = |a_c + nbar_c|^2 + Gamma(N-1, 1/N)``,
  ``phi_P(v) = (1 - iv/N)^-(N-1) / (1 - iv (s + 1/N))``.

Noise alone (``s = 0``) gives ``P_c ~ Gamma(N, 1/N)`` in both. The cycles are
independent, so ``phi_T(u) = prod_c phi_P(w_c u)``, inverted by Gil-Pelaez,

    P(T > t) = 1/2 + (1/pi) int_0^inf Im[exp(-iut) phi_T(u)] / u du,

with a fixed Gauss–Legendre quadrature: panels of half a period of the fastest
oscillation of the integrand (``t + E[T]``), 16 nodes each, up to where a
bound on the rest of the integral (from the noise-only ``|phi|``, which bounds
both models) is below :data:`TAIL_TOLERANCE`. Accurate to about 1e-12 absolute
(tested against the closed forms of one cycle and a Monte Carlo of eq. 23).

The ideal detector knows the noise power and the echo's beam: its threshold
gives ``pfa`` exactly (:func:`ideal_threshold`), and it has no CFAR loss, no
``pfa`` split between tests and no range or azimuth straddle. Steady-state
weights: :func:`steady_state_weights`. Pure functions: no I/O.
"""

from __future__ import annotations

import math
from typing import Literal, get_args

import numpy as np
from numpy.typing import NDArray
from scipy import optimize, special, stats

from radarcli.errors import DspError
from radarcli.options import CfarKind

Swerling = Literal[0, 1]

#: Cycles of the eq. 23 average whose weight ``alpha^c`` is below this are dropped.
WEIGHT_FLOOR = 1e-12
#: Bound on the part of the Gil-Pelaez integral beyond the last node (absolute, on P).
TAIL_TOLERANCE = 1e-13
_NODES = 16
_MAX_NODES = 4_000_000
_GL_X, _GL_W = np.polynomial.legendre.leggauss(_NODES)


def steady_state_weights(alpha: float, floor: float = WEIGHT_FLOOR) -> NDArray[np.float64]:
    """Eq. 23 weights of the steady state, newest first: ``(1 - alpha) alpha^c``.

    Cycles with ``alpha^c < floor`` are dropped (their mass is below ``floor``);
    ``alpha = 0`` gives ``[1.0]`` (one cycle).
    """
    if not 0 <= alpha < 1:
        raise DspError(f"alpha = {alpha!r} must satisfy 0 <= alpha < 1")
    if alpha == 0:
        return np.ones(1)
    cycles = math.floor(math.log(floor) / math.log(alpha)) + 1
    w: NDArray[np.float64] = (1.0 - alpha) * alpha ** np.arange(cycles, dtype=np.float64)
    return w


def _check(looks: int, weights: NDArray[np.float64], swerling: int, beam_snr: float) -> None:
    if isinstance(looks, bool) or not isinstance(looks, int | np.integer) or looks < 1:
        raise DspError(f"looks = {looks!r} must be an integer >= 1 (chirps per cycle)")
    if weights.ndim != 1 or weights.size == 0 or not np.all(weights > 0):
        raise DspError(f"weights of shape {weights.shape} must be a non-empty 1-D positive array")
    if swerling not in (0, 1):
        raise DspError(f"swerling = {swerling!r} must be 0 or 1")
    if not (beam_snr >= 0 and math.isfinite(beam_snr)):
        raise DspError(f"beam_snr = {beam_snr!r} must be finite and >= 0 (linear)")


def log_characteristic_function(
    u: NDArray[np.float64],
    looks: int,
    weights: NDArray[np.float64],
    beam_snr: float = 0.0,
    swerling: Swerling = 0,
) -> NDArray[np.complex128]:
    """``log phi_T(u)`` of the statistic (module docstring) at real ``u`` (any shape).

    ``looks``: chirps per cycle ``N``; ``weights``: (C,) cycle weights;
    ``beam_snr``: ``K snr`` (linear, dimensionless); ``swerling``: 0 or 1.
    """
    w = np.asarray(weights, dtype=np.float64)
    _check(looks, w, swerling, beam_snr)
    n = float(looks)
    uu = np.asarray(u, dtype=np.float64)
    flat = uu.reshape(-1)
    out = np.empty(flat.size, dtype=np.complex128)
    step = max(1, 2_000_000 // w.size)
    for lo in range(0, flat.size, step):
        z = 1j * np.multiply.outer(flat[lo : lo + step], w)  # i u w_c
        d = 1.0 - z / n
        if swerling == 0:
            acc = -n * np.log(d).sum(axis=-1)
            if beam_snr:
                acc += beam_snr * (z / d).sum(axis=-1)
        else:
            acc = -(n - 1.0) * np.log(d).sum(axis=-1) - np.log(1.0 - z * (beam_snr + 1.0 / n)).sum(
                axis=-1
            )
        out[lo : lo + step] = acc
    return out.reshape(uu.shape)


def _magnitude(
    v: NDArray[np.float64], looks: int, w: NDArray[np.float64], beam_snr: float, swerling: int
) -> NDArray[np.float64]:
    """``|phi_T(v)|``, decreasing in ``v >= 0`` for both models."""
    n = float(looks)
    x2 = np.multiply.outer(v, w / n) ** 2  # (w_c v / N)^2
    if swerling == 0:
        log_mag = -0.5 * n * np.log1p(x2).sum(axis=-1) - beam_snr * n * (x2 / (1.0 + x2)).sum(
            axis=-1
        )
    else:
        y2 = np.multiply.outer(v, w * (beam_snr + 1.0 / n)) ** 2
        log_mag = -0.5 * (n - 1.0) * np.log1p(x2).sum(axis=-1) - 0.5 * np.log1p(y2).sum(axis=-1)
    out: NDArray[np.float64] = np.exp(log_mag)
    return out


def _tail_bound(
    looks: int, w: NDArray[np.float64], beam_snr: float, swerling: int, u: float
) -> float:
    """Upper bound of ``(1/pi) int_u^inf |phi_T(v)| / v dv``.

    ``|phi|`` decreases in ``v``: on a geometric grid ``v_k = u r^k`` each step adds
    at most ``|phi(v_k)| log r``; beyond the grid the largest weight's noise factor
    alone bounds ``|phi|`` by ``(N / (w_0 v))^N``.
    """
    r = 1.1
    v: NDArray[np.float64] = u * r ** np.arange(400, dtype=np.float64)
    mag = _magnitude(v, looks, w, beam_snr, swerling)
    rest = (looks / (float(w.max()) * v[-1])) ** looks / looks
    return float((mag.sum() * math.log(r) + rest) / math.pi)


def _truncation(looks: int, w: NDArray[np.float64], beam_snr: float, swerling: int) -> float:
    """Smallest ``U`` (doubling from 1) whose tail bound is below :data:`TAIL_TOLERANCE`."""
    u = 1.0
    while _tail_bound(looks, w, beam_snr, swerling, u) > TAIL_TOLERANCE:
        u *= 2.0
        if u > 1e12:
            raise DspError(f"characteristic function of {looks} looks decays too slowly")
    return u


def single_cycle_exceedance(
    thresholds: NDArray[np.float64], looks: int, beam_snr: float, swerling: Swerling
) -> NDArray[np.float64]:
    """Closed form of ``P(P_c > t)`` for one cycle (weights ``[1]``), same shape as ``thresholds``.

    Swerling 0: ``ncx2(2N, 2Ns).sf(2Nt)``. Swerling 1: with ``m = s + 1/N``,
    ``Q(N-1, Nt) + (1 + 1/(Ns))^(N-1) exp(-t/m) P(N-1, Nts/m)`` (``P``, ``Q``
    the regularized incomplete gamma functions; ``exp(-t/(s+1))`` for N = 1).
    """
    t = np.maximum(np.asarray(thresholds, dtype=np.float64), 0.0)
    n = float(looks)
    if beam_snr == 0:
        out: NDArray[np.float64] = special.gammaincc(n, n * t)
        return out
    if swerling == 0:
        return np.asarray(stats.ncx2(2.0 * n, 2.0 * n * beam_snr).sf(2.0 * n * t), np.float64)
    m = beam_snr + 1.0 / n
    decay = np.exp(-t / m)
    if looks == 1:
        return np.asarray(decay, dtype=np.float64)
    rest = (1.0 + 1.0 / (n * beam_snr)) ** (n - 1.0) * special.gammainc(
        n - 1.0, n * t * beam_snr / m
    )
    return np.asarray(special.gammaincc(n - 1.0, n * t) + decay * rest, dtype=np.float64)


def exceedance_probabilities(
    thresholds: NDArray[np.float64],
    looks: int,
    weights: NDArray[np.float64],
    beam_snr: float = 0.0,
    swerling: Swerling = 0,
    *,
    method: Literal["auto", "inversion"] = "auto",
) -> NDArray[np.float64]:
    """``P(T > t)`` for every ``t`` of ``thresholds`` (any shape, noise-power units), float64.

    One characteristic function on one quadrature grid (sized for the largest
    threshold) serves them all; thresholds <= 0 give 1. ``method="auto"`` uses
    :func:`single_cycle_exceedance` for one cycle (its characteristic function
    decays slowly), ``"inversion"`` always inverts.
    """
    w = np.asarray(weights, dtype=np.float64)
    _check(looks, w, swerling, beam_snr)
    t = np.asarray(thresholds, dtype=np.float64)
    if not np.all(np.isfinite(t)):
        raise DspError(f"thresholds must be finite (got {t[~np.isfinite(t)][:3]!r})")
    if method not in ("auto", "inversion"):
        raise DspError(f"method = {method!r} must be 'auto' or 'inversion'")
    out = np.ones(t.shape)
    pos = t > 0
    if not pos.any():
        return out
    tp = t[pos]
    if method == "auto" and w.size == 1:
        out[pos] = single_cycle_exceedance(tp / w[0], looks, beam_snr, swerling)
        return out
    upper = _truncation(int(looks), w, beam_snr, swerling)
    omega = float(tp.max()) + float(w.sum()) * (1.0 + beam_snr)  # fastest phase rate
    width = math.pi / omega
    panels = math.ceil(upper / width)
    if panels * _NODES > _MAX_NODES:
        raise DspError(
            f"{panels * _NODES} quadrature nodes needed for {looks} looks and "
            f"{w.size} cycles (limit {_MAX_NODES})"
        )
    edges = np.arange(panels, dtype=np.float64) * width
    u = (edges[:, None] + 0.5 * width * (_GL_X[None, :] + 1.0)).reshape(-1)
    q = np.tile(0.5 * width * _GL_W, panels) / u
    phi = np.exp(log_characteristic_function(u, looks, w, beam_snr, swerling))
    # Im[exp(-iut) phi] = cos(ut) Im(phi) - sin(ut) Re(phi), one matrix product per part.
    a, b = q * phi.imag, q * phi.real
    integral = np.empty(tp.size)
    step = max(1, 4_000_000 // u.size)
    for lo in range(0, tp.size, step):
        ut = np.multiply.outer(tp[lo : lo + step], u)
        integral[lo : lo + step] = np.cos(ut) @ a - np.sin(ut) @ b
    out[pos] = np.clip(0.5 + integral / math.pi, 0.0, 1.0)
    return out


def exceedance_probability(
    threshold: float,
    looks: int,
    weights: NDArray[np.float64],
    beam_snr: float = 0.0,
    swerling: Swerling = 0,
    *,
    method: Literal["auto", "inversion"] = "auto",
) -> float:
    """``P(T > threshold)`` (Gil-Pelaez, module docstring); ``threshold`` in noise-power units.

    With ``beam_snr = 0`` this is the false-alarm probability, else the
    detection probability of the ideal detector with that threshold.
    """
    t = np.array([float(threshold)])
    return float(exceedance_probabilities(t, looks, weights, beam_snr, swerling, method=method)[0])


def ideal_threshold(pfa: float, looks: int, weights: NDArray[np.float64]) -> float:
    """The threshold (noise-power units) that noise exceeds with probability ``pfa`` exactly."""
    if not 0 < pfa < 1:
        raise DspError(f"pfa = {pfa!r} must be in (0, 1)")
    w = np.asarray(weights, dtype=np.float64)
    _check(looks, w, 0, 0.0)
    k1 = float(w.sum())
    k2 = float(np.sum(w**2)) / looks
    k3 = 2.0 * float(np.sum(w**3)) / looks**2
    scale = k3 / (2.0 * k2)
    shape = k2 / scale**2
    guess = float(stats.gamma(shape, loc=k1 - shape * scale, scale=scale).isf(pfa))
    target = math.log(pfa)

    def f(t: float) -> float:
        p = exceedance_probability(t, looks, w)
        return (math.log(p) if p > 0 else -800.0) - target

    lo, hi = max(1e-9, 0.8 * guess), 1.25 * guess
    while f(lo) < 0:
        lo *= 0.8
    while f(hi) > 0:
        hi *= 1.25
    return float(optimize.brentq(f, lo, hi, xtol=1e-12, rtol=1e-12))


def detection_probability(
    snr_db: float,
    pfa: float,
    looks: int,
    weights: NDArray[np.float64],
    num_channels: int,
    swerling: Swerling,
    *,
    threshold: float | None = None,
) -> float:
    """Pd of the ideal detector at per-element SNR ``snr_db`` (dB), beam SNR ``K snr``.

    ``threshold``: the :func:`ideal_threshold` for ``pfa`` when already known.
    """
    t = ideal_threshold(pfa, looks, weights) if threshold is None else threshold
    s = num_channels * 10.0 ** (snr_db / 10.0)
    return exceedance_probability(t, looks, weights, s, swerling)


def snr_for_pd(
    pd: float,
    pfa: float,
    looks: int,
    weights: NDArray[np.float64],
    num_channels: int,
    swerling: Swerling,
    *,
    threshold: float | None = None,
) -> float:
    """Per-element SNR (dB) at which the ideal detector reaches ``pd`` (root of Pd(snr) = pd)."""
    if not pfa < pd < 1:
        raise DspError(f"pd = {pd!r} must be in (pfa, 1)")
    t = ideal_threshold(pfa, looks, weights) if threshold is None else threshold

    def f(snr_db: float) -> float:
        return (
            detection_probability(snr_db, pfa, looks, weights, num_channels, swerling, threshold=t)
            - pd
        )

    lo, hi = -10.0, 10.0
    while f(lo) > 0:
        lo -= 10.0
    while f(hi) < 0:
        hi += 10.0
    return float(optimize.brentq(f, lo, hi, xtol=1e-6))


def cfar_noise_nodes(
    kind: CfarKind,
    num_training: int,
    rank: int,
    looks: int,
    weights: NDArray[np.float64],
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Quadrature nodes ``z`` and weights ``q`` (sum 1) of a CFAR noise estimate ``Z``.

    ``Z`` is the mean (``"ca"``) or the ``rank``-th smallest (``"os"``) of
    ``num_training`` independent noise cells of the statistic (noise-power
    units). Nodes at the quantiles ``F_Z^-1(Phi(x))`` of a normal grid ``x`` in
    -8..8, weights ``phi(x) dx``, as in :mod:`radarcli.dsp.detection`, but with
    the exact cell distribution (Gil-Pelaez) instead of a shifted gamma.
    """
    w = np.asarray(weights, dtype=np.float64)
    _check(looks, w, 0, 0.0)
    if kind not in get_args(CfarKind):
        raise DspError(f"kind = {kind!r} must be 'ca' or 'os'")
    if not 1 <= rank <= num_training:
        raise DspError(f"rank = {rank} must be in 1..num_training = {num_training}")
    x = np.linspace(-8.0, 8.0, 1601)
    q = stats.norm.pdf(x)
    q /= q.sum()
    u = stats.norm.cdf(x)
    if kind == "os":
        v = stats.beta(rank, num_training - rank + 1).ppf(u)  # F(Z) of the rank-th smallest
        cell = w
    else:
        v = u
        cell = np.repeat(w / num_training, num_training)  # the mean is again such a sum
    if w.size == 1:  # one cycle: Gamma(N, 1/N) cells, their mean Gamma(N M, 1/(N M))
        m = 1 if kind == "os" else num_training
        z = stats.gamma(looks * m, scale=1.0 / (looks * m)).ppf(v)
        return np.asarray(z, dtype=np.float64), q
    sd = math.sqrt(float(np.sum(cell**2)) / looks)
    grid = np.linspace(
        max(1e-6, float(cell.sum()) - 12.0 * sd), float(cell.sum()) + 20.0 * sd, 3001
    )
    cdf = np.maximum.accumulate(1.0 - exceedance_probabilities(grid, looks, cell))
    z = np.interp(v, cdf, grid)
    return z, q


def cfar_exceedance_probability(
    factor: float,
    nodes: tuple[NDArray[np.float64], NDArray[np.float64]],
    looks: int,
    weights: NDArray[np.float64],
    beam_snr: float = 0.0,
    swerling: Swerling = 0,
) -> float:
    """``P(T > factor Z)`` with the CFAR noise estimate ``Z`` of :func:`cfar_noise_nodes`.

    ``beam_snr = 0``: the CFAR test's exact false-alarm probability for
    independent training cells; else its Pd (no straddle, one test).
    """
    z, q = nodes
    p = exceedance_probabilities(factor * z, looks, weights, beam_snr, swerling)
    return float(np.dot(q, p))


def cfar_snr_for_pd(
    pd: float,
    factor: float,
    nodes: tuple[NDArray[np.float64], NDArray[np.float64]],
    looks: int,
    weights: NDArray[np.float64],
    num_channels: int,
    swerling: Swerling,
) -> float:
    """Per-element SNR (dB) at which :func:`cfar_exceedance_probability` reaches ``pd``."""

    def f(snr_db: float) -> float:
        s = num_channels * 10.0 ** (snr_db / 10.0)
        return cfar_exceedance_probability(factor, nodes, looks, weights, s, swerling) - pd

    lo, hi = -10.0, 10.0
    while f(lo) > 0:
        lo -= 10.0
    while f(hi) < 0:
        hi += 10.0
    return float(optimize.brentq(f, lo, hi, xtol=1e-6))
