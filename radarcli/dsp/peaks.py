"""Peak picking and off-grid refinement for :class:`radarcli.dsp.DoaPlan` spectra."""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

if TYPE_CHECKING:
    from radarcli.dsp.doa import DoaPlan

_NEWTON_STEPS = 2


def select_peaks(
    P: NDArray[Any], num_peaks: NDArray[np.int64], max_peaks: int
) -> tuple[NDArray[np.intp], NDArray[np.bool_]]:
    """The strongest interior local maxima of every row of ``P``.

    Parameters
    ----------
    P : ndarray, shape (bins, A), float
        Spectrum on the grid.
    num_peaks : ndarray, shape (bins,), int
        Peaks wanted per bin (<= ``max_peaks``).
    max_peaks : int
        Output columns.

    Returns
    -------
    index : ndarray, shape (bins, max_peaks), intp
        Grid indices in ``1..A-2``, strongest first (1 where invalid).
    valid : ndarray, shape (bins, max_peaks), bool
        A real local maximum ranked below ``num_peaks``.
    """
    B, A = P.shape
    want = np.asarray(num_peaks)
    need = np.flatnonzero(want > 0)  # only bins that want peaks are searched
    Ps = P[need]
    inner = Ps[:, 1:-1]
    flat = np.flatnonzero((inner > Ps[:, :-2]) & (inner >= Ps[:, 2:]))
    local, cols = np.divmod(flat, A - 2)
    rows = need[local]
    vals = inner.reshape(-1)[flat]
    order = np.lexsort((-vals, rows))  # by bin, then strongest first
    rows, cols = rows[order], cols[order]
    rank = np.arange(rows.size) - np.searchsorted(rows, rows)
    keep = rank < np.minimum(want[rows], max_peaks)
    index = np.ones((B, max_peaks), dtype=np.intp)
    valid = np.zeros((B, max_peaks), dtype=bool)
    index[rows[keep], rank[keep]] = cols[keep] + 1
    valid[rows[keep], rank[keep]] = True
    return index, valid


def _terms(z: NDArray[np.complex128], mu: NDArray[np.float64]) -> NDArray[np.complex128]:
    """``z_m e^{j m mu}``, (n, P, K-1): the polynomial of :meth:`DoaPlan.coefficients`.

    With ``z_m = cr_m + j ci_m`` (one row of coefficients per point),
    ``f(mu) = c0 + 2 sum_m (cr_m cos m mu - ci_m sin m mu) = c0 + 2 Re sum_m terms``.
    """
    m = np.arange(1, z.shape[1] + 1, dtype=np.float64)
    return z[:, None, :] * np.exp(1j * (mu[:, :, None] * m))


def _value(c0: NDArray[np.float64], z: NDArray[np.complex128], mu: NDArray[np.float64]) -> Any:
    """``f(mu)``, (n, P); ``c0`` is the (n, 1) constant coefficient."""
    return c0 + 2 * _terms(z, mu).real.sum(axis=2)


def _slopes(z: NDArray[np.complex128], mu: NDArray[np.float64]) -> tuple[Any, Any]:
    """``f'(mu)`` and ``f''(mu)``, each (n, P)."""
    t = _terms(z, mu)
    m = np.arange(1, z.shape[1] + 1, dtype=np.float64)
    return -2 * (t.imag @ m), -2 * (t.real @ (m * m))


def refine_peaks(
    plan: DoaPlan,
    P: NDArray[Any],
    c: NDArray[Any],
    index: NDArray[np.intp],
    valid: NDArray[np.bool_] | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Refine grid peaks to the exact extremum of the quadratic form, in ``mu``.

    Start from parabolic interpolation of the dB spectrum over the three grid
    points, then take guarded Newton steps on ``f(mu) = a^H C a`` (minimised
    for MUSIC and Capon, maximised for BF) clipped to the neighbouring grid
    points. The best of grid point, parabolic start and Newton result is kept,
    so refinement never does worse than the grid.

    Parameters
    ----------
    plan : DoaPlan
    P : ndarray, shape (bins, A)
        Grid spectrum.
    c : ndarray, shape (bins, 2K-1)
        Trigonometric coefficients of ``a^H C a``.
    index : ndarray, shape (bins, Lmax), intp
        Grid peaks from :func:`select_peaks` (interior indices).
    valid : ndarray, shape (bins, Lmax), bool, optional
        Only these entries are refined (others are NaN); default all.

    Returns
    -------
    mu_rad : ndarray, shape (bins, Lmax), float64
    f : ndarray, shape (bins, Lmax), float64
        ``a^H C a`` at ``mu_rad``.
    """
    if valid is None:
        valid = np.ones(index.shape, dtype=bool)
    mu_out = np.full(index.shape, np.nan)
    f_out = np.full(index.shape, np.nan)
    rows, cols = np.nonzero(valid)
    if rows.size == 0:
        return mu_out, f_out
    sign = -1.0 if plan.method == "bf" else 1.0
    idx = index[rows, cols][:, None] + np.array([-1, 0, 1])  # (n, 3) grid neighbours
    K = (c.shape[1] + 1) // 2
    cr = c[rows].astype(np.float64)
    z = cr[:, 1:K] + 1j * cr[:, K:]
    # Parabola through the dB spectrum (the common 10 cancels in the offset).
    y = np.log10(np.maximum(P[rows[:, None], idx].astype(np.float64), np.finfo(np.float64).tiny))
    ym, y0, yp = y[:, 0:1], y[:, 1:2], y[:, 2:3]
    curv = ym - 2 * y0 + yp
    delta = np.zeros_like(curv)
    np.divide(0.5 * (ym - yp), curv, out=delta, where=curv < 0)
    delta = np.minimum(np.maximum(delta, -0.5), 0.5)
    g3 = plan.mu_rad[idx]
    lo, mid, hi = g3[:, 0:1], g3[:, 1:2], g3[:, 2:3]
    start = mid + delta * np.where(delta >= 0, hi - mid, mid - lo)
    mu = start
    for _ in range(_NEWTON_STEPS):
        g, h = _slopes(z, mu)
        step = np.zeros_like(g)
        np.divide(-g, h, out=step, where=sign * h > 0)
        mu = np.minimum(np.maximum(mu + step, lo), hi)
    cands = np.concatenate((mid, start, mu), axis=1)
    fc = _value(cr[:, 0:1], z, cands)
    best = np.argmin(sign * fc, axis=1)
    pick = np.arange(rows.size)
    mu_out[rows, cols] = cands[pick, best]
    f_out[rows, cols] = fc[pick, best]
    return mu_out, f_out
