"""Spatial covariance over every range bin at once: sample (eq. 5), unitary (eq. 19-22), smoothing.

Shapes follow the array contract of :mod:`radarcli.radar`: snapshots are
``(bins, K, N)`` and covariances ``(bins, K, K)``. Element-space covariances
are complex; unitary-domain covariances ``Re{Q^H R Q}`` are real symmetric.
Units are those of the range spectrum squared (V^2).
"""

from __future__ import annotations

from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._validate import as_array, check_channels, check_covariance, complex_dtype
from radarcli.errors import DspError


def snapshots(cube: Any, bins: Any = None) -> NDArray[np.complexfloating[Any, Any]]:
    """Snapshot matrices of each range bin.

    Parameters
    ----------
    cube : array_like, shape (N, K, bins), complex
        Range spectrum from :func:`radarcli.dsp.range_fft`.
    bins : array_like of int, shape (nbins,), optional
        Range bins to keep (default: all).

    Returns
    -------
    x : ndarray, shape (nbins, K, N), same dtype as ``cube``, C-contiguous
        ``x[b]`` holds the N snapshot column vectors of bin ``b``.
    """
    c = as_array("cube", cube, ndim=3)
    if bins is not None:
        idx = as_array("bins", bins, ndim=(0, 1)).reshape(-1)
        if not np.issubdtype(idx.dtype, np.integer):
            raise DspError(f"bins: expected integer bin indices, got dtype {idx.dtype}")
        if idx.size and (idx.min() < -c.shape[2] or idx.max() >= c.shape[2]):
            raise DspError(f"bins: index out of range 0..{c.shape[2] - 1}: {idx.tolist()}")
        c = c[:, :, idx]
    return np.ascontiguousarray(c.transpose(2, 1, 0))


def sample_covariance(x: Any) -> NDArray[np.complexfloating[Any, Any]]:
    """Sample covariance ``R = (1/N) sum_i x_i x_i^H`` of every bin (paper eq. 5).

    Parameters
    ----------
    x : array_like, shape (bins, K, N)
        Snapshots (complex; real input is promoted).

    Returns
    -------
    R : ndarray, shape (bins, K, K), complex64 or complex128 (follows ``x``)
        Hermitian to round-off.
    """
    xs = as_array("x", x, ndim=3)
    if xs.shape[1] < 2 or xs.shape[2] < 1:
        raise DspError(f"x: expected shape (bins, K >= 2, N >= 1), got {xs.shape}")
    xs = xs.astype(complex_dtype(xs), copy=False)
    R = np.matmul(xs, np.ascontiguousarray(xs.conj().transpose(0, 2, 1)))
    R /= xs.shape[2]
    return R


@lru_cache(maxsize=32)
def _unitary_matrix(K: int) -> NDArray[np.complex128]:
    M = K // 2
    Q = np.zeros((K, K), dtype=np.complex128)
    eye = np.eye(M)
    exch = eye[::-1]
    Q[:M, :M] = eye
    Q[:M, K - M :] = 1j * eye
    Q[K - M :, :M] = exch
    Q[K - M :, K - M :] = -1j * exch
    if K % 2:
        Q[M, M] = np.sqrt(2.0)
    Q /= np.sqrt(2.0)
    Q.setflags(write=False)
    return Q


def unitary_matrix(K: int) -> NDArray[np.complex128]:
    """The sparse centro-Hermitian unitary matrix Q of paper eq. 20 (odd K) or its even-K form.

    For ``K = 2M``: ``Q = [[I, jI], [Pi, -jPi]] / sqrt(2)``; for ``K = 2M + 1``
    the middle row and column ``[0, sqrt(2), 0]`` are inserted. ``Q^H a`` is
    real for any steering vector ``a`` with its phase reference at the array
    centre.

    Returns
    -------
    Q : ndarray, shape (K, K), complex128 (read-only)
    """
    return _unitary_matrix(check_channels("K", K))


def forward_backward(R: Any) -> NDArray[np.complexfloating[Any, Any]]:
    """Forward-backward average ``(R + Pi conj(R) Pi) / 2`` of every bin.

    Parameters
    ----------
    R : array_like, shape (bins, K, K), complex

    Returns
    -------
    R_fb : ndarray, shape (bins, K, K), same dtype as ``R``
    """
    Rc = check_covariance("R", R)
    return 0.5 * (Rc + Rc[:, ::-1, ::-1].conj())


def unitary_covariance(R: Any) -> NDArray[np.floating[Any]]:
    """Real unitary-domain covariance ``R_yy = Re{Q^H R Q}`` (paper eq. 22-23).

    Equals ``Q^H R_fb Q`` with ``R_fb`` the forward-backward average of ``R``.

    Parameters
    ----------
    R : array_like, shape (bins, K, K), complex
        Element-space covariance.

    Returns
    -------
    R_yy : ndarray, shape (bins, K, K), float32 (complex64 input) or float64, symmetric
    """
    Rc = check_covariance("R", R)
    cdt = complex_dtype(Rc)
    Q = unitary_matrix(Rc.shape[1]).astype(cdt)
    Ryy = np.matmul(np.matmul(Q.conj().T, Rc.astype(cdt, copy=False)), Q).real
    return np.ascontiguousarray(0.5 * (Ryy + Ryy.transpose(0, 2, 1)))


def unitary_sample_covariance(x: Any) -> NDArray[np.floating[Any]]:
    """``Re{Q^H R_xx Q}`` straight from snapshots, in real arithmetic (the bracket of eq. 23).

    With ``y = Q^H x`` and ``Z = [Re y, Im y]`` (K x 2N), ``R_yy = Z Z^T / N``:
    the 2N real columns are the forward and backward snapshots.

    Parameters
    ----------
    x : array_like, shape (bins, K, N), complex

    Returns
    -------
    R_yy : ndarray, shape (bins, K, K), float32 (complex64 input) or float64
        Equal to ``unitary_covariance(sample_covariance(x))`` to round-off.
    """
    xs = as_array("x", x, ndim=3)
    if xs.shape[1] < 2 or xs.shape[2] < 1:
        raise DspError(f"x: expected shape (bins, K >= 2, N >= 1), got {xs.shape}")
    cdt = complex_dtype(xs)
    QH = unitary_matrix(xs.shape[1]).conj().T.astype(cdt)
    y = np.matmul(QH, xs.astype(cdt, copy=False))
    z = y.view(y.real.dtype)  # (bins, K, 2N): Re and Im columns interleaved; order is immaterial
    R = np.matmul(z, np.ascontiguousarray(z.transpose(0, 2, 1)))
    R /= xs.shape[2]
    return R


def unitary_cube_covariance(cube: Any) -> NDArray[np.floating[Any]]:
    """:func:`unitary_sample_covariance` of every range bin of a block of range cubes.

    Parameters
    ----------
    cube : array_like, shape (B, N, K, bins), complex
        Chirps x channels x range bins of each cycle (:func:`radarcli.dsp.range_fft`).

    Returns
    -------
    R_yy : ndarray, shape (B, bins, K, K), float32 (complex64 input) or float64
        :func:`unitary_sample_covariance` of each bin's (K, N) snapshots, to
        round-off (bit-identical where BLAS sums the K products in the same order).

    ``Q^H`` is applied to the cube as it is, K x K times K x bins per chirp
    (a GEMM each, not one tiny product per bin), and then each bin's (K, N)
    complex snapshots are gathered, whose bytes are its real (K, 2N) snapshot
    matrix (Re and Im interleaved). Gathering complex values (8 or 16 bytes,
    NumPy's fixed-size copy loop) is 3.7x faster than gathering the same bytes
    as pairs of reals, which NumPy copies with one ``memcpy`` per pair.
    """
    c = as_array("cube", cube, ndim=4)
    b, n, k, nb = c.shape
    if k < 2 or n < 1:
        raise DspError(f"cube: expected shape (B, N >= 1, K >= 2, bins), got {c.shape}")
    cdt = complex_dtype(c)
    QH = unitary_matrix(k).conj().T.astype(cdt)
    y = np.matmul(QH, c.astype(cdt, copy=False))  # (B, N, K, bins)
    snaps = np.ascontiguousarray(y.transpose(0, 3, 2, 1))  # (B, bins, K, N) complex
    z = snaps.view(y.real.dtype).reshape(b * nb, k, 2 * n)  # Re, Im of each value
    # A contiguous copy of the transpose: NumPy then makes one GEMM call per bin, 1.6x
    # faster for these 8 x 6 products than the SYRK (and triangle copy) it picks for
    # z @ z.T (the same sums in the same order; the result is bit-identical here).
    R = np.matmul(z, np.ascontiguousarray(z.transpose(0, 2, 1)))
    R /= n
    out: NDArray[np.floating[Any]] = R.reshape(b, nb, k, k)
    return out


def spatial_smoothing(
    R: Any, subarray_size: int, *, forward_backward: bool = False
) -> NDArray[Any]:
    """Spatial smoothing: average the covariances of the ``K - m + 1`` overlapping subarrays.

    Decorrelates up to ``K - m + 1`` coherent waves (twice that with
    ``forward_backward``), at the price of an aperture of ``m`` elements. Works
    in element space (apply it before :func:`unitary_covariance`); the DOA plan
    for the result has ``num_channels = subarray_size``.

    Parameters
    ----------
    R : array_like, shape (bins, K, K), complex
        Element-space covariance.
    subarray_size : int
        Subarray length ``m``, ``2 <= m <= K``.
    forward_backward : bool
        Also average with the mirrored array (``Pi conj(R) Pi``).

    Returns
    -------
    R_ss : ndarray, shape (bins, m, m), same dtype as ``R``
    """
    Rc = check_covariance("R", R)
    K = Rc.shape[1]
    if isinstance(subarray_size, bool) or not isinstance(subarray_size, int | np.integer):
        raise DspError(f"subarray_size = {subarray_size!r}: must be an integer in 2..{K}")
    m = int(subarray_size)
    if not 2 <= m <= K:
        raise DspError(f"subarray_size = {m}: must be in 2..K = {K}")
    J = K - m + 1
    out = Rc[:, 0:m, 0:m].copy()
    for j in range(1, J):
        out += Rc[:, j : j + m, j : j + m]
    out /= J
    if forward_backward:
        out = 0.5 * (out + out[:, ::-1, ::-1].conj())
    return out
