"""Grid-free direction finding over every range bin at once: unitary ESPRIT and root-MUSIC.

Both take the covariance stack ``(bins, K, K)`` the pipelines already have,
real ``Re{Q^H R Q}`` (unitary domain, paper eq. 22) or complex (element
space), and a number of waves per bin, and return the azimuths without an
angle grid (no grid bias, no peak search that merges two close waves).

Unitary ESPRIT (Haardt & Nossek, IEEE Trans. SP 43(5), 1995), least-squares
solution. With the phase reference at the array centre the two subarrays of
K - 1 elements (``J1``: the first, ``J2``: the last) satisfy
``J2 a(mu) = e^{-j mu} J1 a(mu)``. With ``G = Q_{K-1}^H J2 Q_K = K1 + j K2``
(``K1``, ``K2`` real) and the real steering vector ``d = Q_K^H a`` this is

    K2 d(mu) = -tan(mu / 2) K1 d(mu),

so for the real signal subspace ``E_S`` (``K x L``, eigenvectors of the L
largest eigenvalues of the real covariance) the real ``L x L`` matrix
``Psi = (K1 E_S)^+ (K2 E_S)`` (least squares) has eigenvalues
``-tan(mu_l / 2)``: every step is real. In element space the same invariance
gives the standard LS-ESPRIT ``Phi = (J1 E_S)^+ (J2 E_S)`` with eigenvalues
``e^{-j mu_l}``.

Root-MUSIC (Barabell 1983): the MUSIC denominator
``a^H E_N E_N^H a = t_0 + 2 Re sum_{m>0} t_m e^{j m mu}`` (``t_m``: sums of
the subdiagonals of the noise projector in element space, see
:mod:`radarcli.dsp.doa`) is, with ``z = e^{j mu}``, the polynomial
``p(z) = sum_{m=-(K-1)}^{K-1} t_m z^{m + K - 1}`` (``t_{-m} = conj(t_m)``) of
degree 2K - 2, whose roots come in pairs ``z, 1/conj(z)``. Of the K - 1 roots
inside the unit circle the L closest to it are the waves, ``mu = arg z``.
The roots are the eigenvalues of the companion matrices, batched over bins.
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._rows import row_product
from radarcli.dsp._validate import check_covariance, check_num_sources, check_spacing, float_dtype
from radarcli.dsp.covariance import unitary_matrix
from radarcli.errors import DspError


@lru_cache(maxsize=64)
def _unitary_selection(K: int, shift: int = 1) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Real ``(K1, K2)``, each ``(K-shift, K)``: ``Q_{K-shift}^H J2 Q_K = K1 + j K2``.

    ``J2`` selects the last ``K - shift`` elements (``J1`` the first ones).
    """
    J2 = np.eye(K)[shift:]
    G = unitary_matrix(K - shift).conj().T @ J2 @ unitary_matrix(K)
    k1, k2 = np.ascontiguousarray(G.real), np.ascontiguousarray(G.imag)
    k1.setflags(write=False)
    k2.setflags(write=False)
    return k1, k2


def _columns(L: NDArray[np.int64], max_sources: int | None) -> int:
    if max_sources is None:
        return max(int(L.max(initial=0)), 1)
    if isinstance(max_sources, bool) or not isinstance(max_sources, int | np.integer):
        raise DspError(f"max_sources = {max_sources!r}: must be an integer >= 1")
    if max_sources < 1:
        raise DspError(f"max_sources = {max_sources!r}: must be an integer >= 1")
    return int(max_sources)


def _to_azimuth(mu: NDArray[Any], spacing_wavelengths: float, dtype: Any) -> NDArray[Any]:
    """Azimuths (deg) of electrical angles ``mu`` (rad), sorted per row, NaN last."""
    arg = np.clip(mu / (2 * np.pi * spacing_wavelengths), -1.0, 1.0)
    az = np.rad2deg(np.arcsin(arg))
    return np.sort(az, axis=1).astype(dtype, copy=False)


def esprit(
    R: Any,
    num_sources: Any,
    spacing_wavelengths: float,
    *,
    max_sources: int | None = None,
    max_shift: int | None = None,
) -> NDArray[np.floating[Any]]:
    """ESPRIT azimuths of every bin: unitary (real) or element-space LS-ESPRIT.

    Parameters
    ----------
    R : array_like, shape (bins, K, K)
        Real ``Re{Q^H R Q}`` (unitary ESPRIT, real arithmetic throughout) or
        complex element-space covariances (LS-ESPRIT).
    num_sources : int or array_like of int, shape (bins,)
        Waves L per bin, 0..K-1.
    spacing_wavelengths : float
        Element spacing d / lambda (> 0).
    max_sources : int, optional
        Columns of the output (default: the largest L, at least 1); a bin's
        waves beyond it are dropped (its largest-azimuth ones).
    max_shift : int, optional
        Largest subarray shift ``s`` of the multiple invariances used (default
        ``(K - 1) // 2``: subarrays longer than half the array; 1: the classic
        single-invariance ESPRIT). A shift is used
        while its subarrays of ``K - s`` elements have at least L of them.

    Returns
    -------
    azimuth_deg : ndarray, shape (bins, Lmax), float32 or float64 (follows ``R``)
        Directions (deg, positive left), increasing, NaN-padded.

    Notes
    -----
    Each shift ``s`` gives its own least-squares operator ``Psi_s`` whose
    eigenvalues are ``-tan(s mu_l / 2)`` (unitary) or ``e^{-j s mu_l}`` (element
    space), with the eigenvectors of ``Psi_1`` (the same waves). So
    ``diag(W^-1 Psi_s W)``, ``W`` the eigenvectors of ``Psi_1``, pairs them with
    the waves; ``s mu_l`` is unwrapped with the estimate so far, and the
    estimates are combined with weights ``s^2 (K - s)`` (the inverse of each
    shift's variance for one wave: a phase over ``s`` elements, ``K - s``
    pairs). Larger shifts see a longer baseline: for one wave at 64 snapshots
    the RMSE is 1.01-1.03 x sqrt(CRB) against 1.3 x with shift 1 alone.
    A complex pair of ``Psi_1`` (two waves the data cannot separate) gives
    its real part twice.
    """
    Rc = check_covariance("R", R)
    d = check_spacing(spacing_wavelengths)
    B, K = Rc.shape[:2]
    L = check_num_sources(num_sources, B, K)
    cols = _columns(L, max_sources)
    top = _max_shift(max_shift, K)
    fdt = float_dtype(Rc)
    out = np.full((B, cols), np.nan, dtype=fdt)
    if not B or not L.any():
        return out
    _, V = np.linalg.eigh(Rc)  # ascending: signal subspace in the last columns
    unitary = not np.iscomplexobj(Rc)
    for count in np.unique(L[L > 0]).tolist():
        rows = np.flatnonzero(L == count)
        Es = V[rows][:, :, K - count :]  # (n, K, L)
        mu = _esprit_mu(Es, count, K, min(top, K - count), unitary, fdt)
        az = _to_azimuth(mu, d, fdt)
        n = min(count, cols)
        out[rows, :n] = az[:, :n]
    return out


def _max_shift(max_shift: Any, K: int) -> int:
    if max_shift is None:
        return max((K - 1) // 2, 1)
    if isinstance(max_shift, bool) or not isinstance(max_shift, int | np.integer):
        raise DspError(f"max_shift = {max_shift!r}: must be an integer in 1..K-1 = {K - 1}")
    if not 1 <= max_shift <= K - 1:
        raise DspError(f"max_shift = {max_shift!r}: must be an integer in 1..K-1 = {K - 1}")
    return int(max_shift)


def _psi(Es: NDArray[Any], shift: int, K: int, unitary: bool, fdt: Any) -> NDArray[Any]:
    """Least-squares ESPRIT operator of one shift, ``(n, L, L)``."""
    if unitary:
        k1, k2 = (m.astype(fdt) for m in _unitary_selection(K, shift))
        return _lstsq(k1 @ Es, k2 @ Es)
    return _lstsq(Es[:, :-shift], Es[:, shift:])


def _phase(ev: NDArray[Any], unitary: bool) -> NDArray[Any]:
    """``s mu`` (rad, wrapped) of the eigenvalues of a shift-``s`` operator."""
    return -2.0 * np.arctan(ev.real) if unitary else -np.angle(ev)


def _esprit_mu(
    Es: NDArray[Any], count: int, K: int, top: int, unitary: bool, fdt: Any
) -> NDArray[Any]:
    """``mu`` (rad) of the L waves of each bin's signal subspace ``Es`` (n, K, L)."""
    if count == 1:
        lams = _single_wave_operators(Es, K, top, unitary, fdt)
        phases = _phase(lams, unitary)  # (n, top): s mu for s = 1..top, wrapped
        mu = phases[:, :1]
    else:
        ev, W = _eig_vectors(_psi(Es, 1, K, unitary, fdt))
        mu = _phase(ev, unitary)
    if top < 2:
        return mu
    num: Any = mu * (K - 1.0)
    den: Any = K - 1.0
    for s in range(2, top + 1):
        if count == 1:
            phi = phases[:, s - 1 : s]
        else:
            psi = _psi(Es, s, K, unitary, fdt)
            lam = np.diagonal(_solve_rows(W, psi), axis1=1, axis2=2)  # diag(W^-1 Psi_s W)
            phi = _phase(lam, unitary)
        ms = (phi + 2.0 * np.pi * np.round((s * (num / den) - phi) / (2.0 * np.pi))) / s
        w = np.where(np.isfinite(ms), s * s * (K - s), 0.0)  # a defective Psi_1: shift 1 only
        num, den = num + w * np.where(w > 0, ms, 0.0), den + w
    return num / den


@lru_cache(maxsize=64)
def _stacked_selection(
    K: int, top: int, unitary: bool
) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
    """``[K1_1; ..; K1_top; K2_1; ..; K2_top]`` (unitary) or ``[J1_1; ..; J2_top]``
    (element space), ``(2 S, K)`` with ``S = sum_s (K - s)``, and each block's first row."""
    if unitary:
        pairs = [_unitary_selection(K, s) for s in range(1, top + 1)]
    else:
        I = np.eye(K)
        pairs = [(I[:-s], I[s:]) for s in range(1, top + 1)]
    M = np.ascontiguousarray(np.concatenate([p[0] for p in pairs] + [p[1] for p in pairs]))
    starts = np.cumsum([0] + [K - s for s in range(1, top)]).astype(np.intp)
    M.setflags(write=False)
    starts.setflags(write=False)
    return M, starts


def _single_wave_operators(
    Es: NDArray[Any], K: int, top: int, unitary: bool, fdt: Any
) -> NDArray[Any]:
    """One wave: the scalar least-squares operators ``psi_s`` of shifts 1..top, ``(n, top)``.

    ``psi_s = a_s^H b_s / a_s^H a_s`` with ``a_s``, ``b_s`` the two subarrays'
    parts of the signal vector; NaN where ``a_s = 0``. Row by row (no BLAS over
    bins), so a bin's result does not depend on the batch.
    """
    M, starts = _stacked_selection(K, top, unitary)
    AB = (M.astype(Es.dtype) @ Es)[:, :, 0]  # (n, 2 S)
    half = AB.shape[1] // 2
    A, Bm = AB[:, :half], AB[:, half:]
    Ac = np.conj(A)
    G = np.add.reduceat((Ac * A).real, starts, axis=1)
    H = np.add.reduceat(Ac * Bm, starts, axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(G != 0, H / np.where(G != 0, G, 1), np.nan)


def _eig_vectors(psi: NDArray[Any]) -> tuple[NDArray[Any], NDArray[Any]]:
    """Eigenvalues and vectors of a stack ``(n, L, L)``; NaN for a NaN matrix."""
    bad = ~np.all(np.isfinite(psi), axis=(1, 2))
    ev, W = np.linalg.eig(np.where(bad[:, None, None], 0, psi))
    return np.where(bad[:, None], np.nan, ev), W


def _solve_rows(W: NDArray[Any], P: NDArray[Any]) -> NDArray[Any]:
    """``W^-1 P W`` per bin (n, L, L); NaN where ``W`` is singular (a defective ``Psi_1``)."""
    PW = P @ W
    try:
        return np.linalg.solve(W, PW)
    except np.linalg.LinAlgError:
        return _solve_each(W, PW, PW.dtype)


def _lstsq(A: NDArray[Any], B: NDArray[Any]) -> NDArray[Any]:
    """Batched least squares ``A X = B``, ``A`` (n, m, L): ``(A^H A)^-1 A^H B``.

    A bin whose ``A^H A`` is singular (a degenerate covariance, e.g. all zero)
    gets NaN; each bin is solved on its own, so rows do not depend on the batch.
    """
    AH = np.conj(np.swapaxes(A, 1, 2))
    G, H = AH @ A, AH @ B
    if A.shape[2] == 1:
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(G != 0, H / np.where(G != 0, G, 1), np.nan)
    try:
        return np.linalg.solve(G, H)
    except np.linalg.LinAlgError:  # rare: solve bin by bin, NaN where singular
        return _solve_each(G, H, np.result_type(G, H))


def _solve_each(A: NDArray[Any], B: NDArray[Any], dtype: Any) -> NDArray[Any]:
    """``A X = B`` solved bin by bin (``A`` (n, L, L)), NaN where a bin's ``A`` is singular:
    the fallback when a batched solve meets one singular bin."""
    out = np.full(B.shape, np.nan, dtype=dtype)
    for i in range(A.shape[0]):
        try:
            out[i] = np.linalg.solve(A[i : i + 1], B[i : i + 1])[0]
        except np.linalg.LinAlgError:
            pass
    return out


@lru_cache(maxsize=32)
def _tan_half_map(K: int) -> NDArray[np.float64]:
    """Real ``(2K-1, 2K-1)`` map from ``[t_0, Re t_m, Im t_m]`` to ``f (1 + u^2)^(K-1)`` in u.

    With ``u = tan(mu / 2)``, ``e^{j m mu} = (1 + j u)^(2m) / (1 + u^2)^m``, so
    ``f(mu) (1 + u^2)^(K-1)`` is a real polynomial of degree 2K - 2 in u;
    columns are its coefficients, highest power first.
    """
    P = np.polynomial.polynomial
    one_u2 = np.array([1.0, 0.0, 1.0])
    M = np.zeros((2 * K - 1, 2 * K - 1))
    M[0, : 2 * K - 1] = P.polypow(one_u2, K - 1)
    for m in range(1, K):
        e = P.polymul(P.polypow([1.0, 1j], 2 * m), P.polypow(one_u2, K - 1 - m))
        M[m, : e.size] = 2 * e.real  # 2 Re(t_m e): Re t_m row ...
        M[K - 1 + m, : e.size] = -2 * e.imag  # ... and Im t_m row
    out = np.ascontiguousarray(M[:, ::-1])
    out.setflags(write=False)
    return out


def root_music(
    coefficients: Any,
    num_sources: Any,
    spacing_wavelengths: float,
    *,
    max_sources: int | None = None,
) -> NDArray[np.floating[Any]]:
    """Root-MUSIC azimuths of every bin from the noise projector's trigonometric coefficients.

    Parameters
    ----------
    coefficients : array_like, shape (bins, 2K-1), real
        ``[t_0, Re t_1 .. Re t_{K-1}, Im t_1 .. Im t_{K-1}]`` of the MUSIC
        denominator ``a^H E_N E_N^H a`` (element space, phase reference at
        the array centre): :meth:`radarcli.dsp.DoaPlan.analyse` of a MUSIC
        plan returns them (third output), in either domain.
    num_sources : int or array_like of int, shape (bins,)
        Waves L per bin, 0..K-1 (the L used for the projector).
    spacing_wavelengths : float
        Element spacing d / lambda (> 0).
    max_sources : int, optional
        Columns of the output (default: the largest L, at least 1).

    Returns
    -------
    azimuth_deg : ndarray, shape (bins, Lmax), float32 or float64 (follows ``coefficients``)
        Directions (deg, positive left), increasing, NaN-padded (also for a
        bin whose polynomial is degenerate: a root at ``mu = pi``, endfire).

    Notes
    -----
    The roots are found in real arithmetic: with ``u = tan(mu / 2)`` the
    polynomial ``p(z)`` becomes the real ``f(mu) (1 + u^2)^(K-1)`` of degree
    2K - 2 in u (a fixed linear map of the coefficients), whose roots come in
    conjugate pairs ``u, conj(u)`` (the pairs ``z, 1/conj(z)``, with
    ``z = (1 + j u) / (1 - j u)``); the eigenvalues of its real companion
    matrices are the roots.
    """
    c = np.asarray(coefficients)
    if c.ndim != 2 or c.shape[1] < 3 or c.shape[1] % 2 == 0 or np.iscomplexobj(c):
        raise DspError(f"coefficients: expected real shape (bins, 2K-1), got {c.shape} {c.dtype}")
    if c.size and not np.isfinite(c).all():
        raise DspError("coefficients: non-finite values")
    d = check_spacing(spacing_wavelengths)
    B = c.shape[0]
    K = (c.shape[1] + 1) // 2
    L = check_num_sources(num_sources, B, K)
    cols = _columns(L, max_sources)
    fdt = float_dtype(c)
    out = np.full((B, cols), np.nan, dtype=fdt)
    rows = np.flatnonzero(L)
    if not rows.size:
        return out
    # (r, 2K-1), highest power first; each row's product independent of the batch
    poly = row_product(np.ascontiguousarray(c[rows], dtype=np.float64), _tan_half_map(K))
    size = np.abs(poly)
    ok = size[:, 0] > 1e3 * np.finfo(np.float64).eps * size.max(axis=1)
    if not ok.all():
        if not ok.any():
            return out
        rows, poly = rows[ok], poly[ok]
    comp = np.empty((rows.size, 2 * K - 2, 2 * K - 2))
    comp[:] = _shift_matrix(2 * K - 2)
    np.divide(poly[:, 1:], -poly[:, :1], out=comp[:, 0, :])
    u = np.linalg.eigvals(comp)  # (r, 2K-2)
    mu = _nearest_pairs(u, L[rows])  # (r, max L)
    n = min(cols, mu.shape[1])
    out[rows, :n] = _to_azimuth(mu, d, fdt)[:, :n]
    return out


@lru_cache(maxsize=32)
def _shift_matrix(n: int) -> NDArray[np.float64]:
    """``(n, n)`` ones on the subdiagonal: a companion matrix without its first row."""
    out = np.eye(n, k=-1)
    out.setflags(write=False)
    return out


def _nearest_pairs(u: NDArray[Any], L: NDArray[np.int64]) -> NDArray[np.float64]:
    """``mu`` (rad) of each row's L root pairs nearest the unit circle, ``(r, max L)``,
    NaN-padded.

    The roots of a real polynomial come in exact conjugate pairs ``u, conj(u)``
    (``z, 1/conj(z)``); a pair on the unit circle (a double real root, since the
    polynomial is >= 0 on the real axis) is split by round-off either way. A pair's
    distance from the circle is ``1 - |z|^2 = 4 |y| / (x^2 + (1 + |y|)^2)`` of its
    root inside (``u = x + j y``), the same for both roots, so the ranking key is
    ``|y| / (x^2 + (1 + |y|)^2)`` (in ``[0, 1/4]``: no division by zero for
    ``u = -j``, ``z`` at infinity). The pair with the smallest key is taken and
    its partner, the other root nearest its conjugate, removed, L times.
    """
    r = u.shape[0]
    x, y = u.real, np.abs(u.imag)
    key = y / (x * x + (1.0 + y) ** 2)
    rows = np.arange(r)
    steps = int(L.max(initial=0))
    if steps == 1:  # the common case: no partner to remove
        return 2.0 * np.arctan(x[rows, np.argmin(key, axis=1)])[:, None]
    mu = np.full((r, steps), np.nan)
    for step in range(steps):
        i = np.argmin(key, axis=1)
        best = u[rows, i]
        key[rows, i] = np.inf
        j = np.argmin(np.where(np.isinf(key), np.inf, np.abs(u - np.conj(best)[:, None])), axis=1)
        key[rows, j] = np.inf
        mu[:, step] = np.where(step < L, 2.0 * np.arctan(best.real), np.nan)
    return mu
