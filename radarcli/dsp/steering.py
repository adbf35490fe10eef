"""Steering vectors of the uniform linear array (paper eq. 13-14, 19-22)."""

from __future__ import annotations

from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._validate import check_azimuth, check_channels, check_spacing
from radarcli.dsp.covariance import unitary_matrix


def electrical_angle_rad(azimuth_deg: Any, spacing_wavelengths: float) -> NDArray[np.float64]:
    """``mu = 2 pi d sin(theta) / lambda`` (rad) for azimuths in degrees (eq. 14)."""
    az = check_azimuth("azimuth_deg", azimuth_deg)
    return 2.0 * np.pi * check_spacing(spacing_wavelengths) * np.sin(np.deg2rad(az))


def steering_matrix(
    K: int, azimuth_deg: Any, spacing_wavelengths: float, *, unitary: bool = False
) -> NDArray[Any]:
    """Array response at each azimuth.

    Parameters
    ----------
    K : int
        Number of channels, >= 2.
    azimuth_deg : array_like, shape (A,)
        Azimuths in degrees in [-90, 90], positive to the left.
    spacing_wavelengths : float
        Element spacing d / lambda.
    unitary : bool
        False: the paper's ``a(mu) = [1, e^{-j mu}, ..., e^{-j(K-1) mu}]``
        (channel 0 is the phase reference, the convention of
        :mod:`radarcli.radar`). True: the real ``d = Q^H a_c`` with ``a_c`` referenced
        to the array centre, ``a_c = e^{j (K-1) mu / 2} a``.

    Returns
    -------
    steering : ndarray, shape (K, A)
        complex128 (``unitary=False``) or float64 (``unitary=True``); every
        column has squared norm K.
    """
    k = check_channels("K", K)
    mu = electrical_angle_rad(azimuth_deg, spacing_wavelengths)
    if not unitary:
        return np.exp(-1j * np.outer(np.arange(k), mu))
    centred = np.exp(-1j * np.outer(np.arange(k) - (k - 1) / 2.0, mu))
    return np.ascontiguousarray((unitary_matrix(k).conj().T @ centred).real)


def wave_steering(
    K: int, azimuth_deg: Any, count: int, spacing_wavelengths: float, *, unitary: bool = False
) -> tuple[NDArray[np.intp], NDArray[Any]]:
    """Steering matrices of several bins' waves at once, one matrix per row.

    Parameters
    ----------
    azimuth_deg : (n, Lmax) each row's wave azimuths (deg), NaN-padded; every row
        has exactly ``count`` finite values.
    count : the waves per row, L.

    Returns
    -------
    cols : (n, L) the columns of ``azimuth_deg`` of each row's waves, by increasing azimuth.
    a : (n, K, L) contiguous, ``a[i, :, l]`` the steering vector of wave ``cols[i, l]``
        (:func:`steering_matrix`, complex128 or, unitary, float64).
    """
    az = np.asarray(azimuth_deg, dtype=np.float64)
    n = az.shape[0]
    cols = np.argsort(np.where(np.isfinite(az), az, np.inf), axis=1, kind="stable")[:, :count]
    angles = np.take_along_axis(az, cols, 1)
    flat = steering_matrix(K, angles.ravel(), spacing_wavelengths, unitary=unitary)  # (K, n * L)
    return cols, np.ascontiguousarray(flat.reshape(K, n, count).transpose(1, 0, 2))


def steering_pinv(a: NDArray[Any]) -> NDArray[Any]:
    """Pseudo-inverses ``(n, L, K)`` of steering matrices ``a`` ``(n, K, L)``, ``L <= K``.

    ``(a^H a)^-1 a^H`` (the columns of distinct waves are independent): one wave,
    the common case, in closed form ``a^H / |a|^2``; several by solving the
    L x L normal equations, a fifth of the time of an SVD per matrix. Rows
    whose Gram matrix is singular (two waves at one azimuth) fall back to
    :func:`numpy.linalg.pinv`.
    """
    ah = np.conj(np.swapaxes(a, 1, 2))  # (n, L, K)
    if a.shape[-1] == 1:
        out: NDArray[Any] = ah / np.sum(np.abs(a) ** 2, axis=1, keepdims=True)
        return out
    gram = ah @ a  # (n, L, L)
    try:
        return np.linalg.solve(gram, ah)
    except np.linalg.LinAlgError:
        return np.linalg.pinv(a)
