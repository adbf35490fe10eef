"""Argument checks shared by the DSP modules (raise :class:`DspError`, never print).

Array checks (shape, dtype, finiteness) are here; a scalar's error is the one of
:func:`radarcli.checks.invalid`, as every configuration field's."""

from __future__ import annotations

from collections.abc import Iterable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.checks import invalid
from radarcli.errors import DspError


def as_array(
    name: str, value: Any, *, ndim: int | Iterable[int], finite: bool = True
) -> NDArray[Any]:
    """Return ``value`` as an ndarray of a numeric dtype, checking ``ndim`` and finiteness.

    Parameters
    ----------
    name : str
        Argument name used in error messages.
    value : array_like
        The argument.
    ndim : int or iterable of int
        Allowed numbers of dimensions.
    finite : bool
        Reject NaN and infinity.
    """
    arr = np.asarray(value)
    allowed = (ndim,) if isinstance(ndim, int) else tuple(ndim)
    if arr.ndim not in allowed:
        raise DspError(
            f"{name}: expected {' or '.join(str(n) for n in allowed)} dimensions, "
            f"got shape {arr.shape}"
        )
    if not (np.issubdtype(arr.dtype, np.number) or arr.dtype == np.bool_):
        raise DspError(f"{name}: expected a numeric array, got dtype {arr.dtype}")
    # a complex array is finite when its parts are: the real view's test is 4x faster
    complex_c = np.iscomplexobj(arr) and arr.ndim > 0 and arr.flags.c_contiguous
    parts = arr.view(arr.real.dtype) if complex_c else arr
    if finite and arr.size and not np.isfinite(parts).all():
        bad = np.argwhere(~np.isfinite(arr))[0]
        raise DspError(
            f"{name}: non-finite value {arr[tuple(bad)]!r} at index {tuple(int(i) for i in bad)}"
        )
    return arr


def float_dtype(arr: NDArray[Any]) -> type[np.floating[Any]]:
    """The real working precision for ``arr``: float32 for (c)float32/16, else float64."""
    if arr.dtype in (np.float32, np.complex64, np.float16):
        return np.float32
    return np.float64


def complex_dtype(arr: NDArray[Any]) -> type[np.complexfloating[Any, Any]]:
    """The complex working precision for ``arr`` (complex64 or complex128)."""
    return np.complex64 if float_dtype(arr) is np.float32 else np.complex128


def check_covariance(name: str, R: Any) -> NDArray[Any]:
    """Validate a covariance stack of shape ``(bins, K, K)`` with ``K >= 2``."""
    arr = as_array(name, R, ndim=3)
    if arr.shape[1] != arr.shape[2]:
        raise DspError(f"{name}: expected shape (bins, K, K), got {arr.shape}")
    if arr.shape[1] < 2:
        raise DspError(f"{name}: K = {arr.shape[1]} channels, need K >= 2")
    if np.issubdtype(arr.dtype, np.integer) or arr.dtype == np.bool_:
        arr = arr.astype(np.float64)
    return arr


def check_channels(name: str, K: Any) -> int:
    """Validate a channel count: an integer >= 2."""
    if isinstance(K, bool) or not isinstance(K, int | np.integer) or int(K) < 2:
        raise invalid(DspError, "", name, K, "must be an integer >= 2")
    return int(K)


def check_alpha(alpha: Any) -> float:
    """Validate a forgetting factor ``0 <= alpha < 1`` (dimensionless)."""
    try:
        a = float(alpha)
    except (TypeError, ValueError):
        raise invalid(DspError, "", "alpha", alpha, "must be a number in [0, 1)") from None
    if not (0.0 <= a < 1.0):
        raise invalid(DspError, "", "alpha", alpha, "must be in [0, 1)")
    return a


def check_azimuth(name: str, azimuth_deg: Any) -> NDArray[np.float64]:
    """Validate a 1-D azimuth grid in degrees within [-90, 90]."""
    az = as_array(name, azimuth_deg, ndim=(0, 1)).astype(np.float64).reshape(-1)
    if az.size == 0:
        raise DspError(f"{name}: empty azimuth grid")
    if np.any(np.abs(az) > 90.0):
        worst = az[np.argmax(np.abs(az))]
        raise DspError(f"{name}: azimuth {worst!r} deg is outside [-90, 90]")
    return az


def check_spacing(spacing_wavelengths: Any) -> float:
    """Validate an element spacing in wavelengths (> 0)."""
    try:
        d = float(spacing_wavelengths)
    except (TypeError, ValueError):
        limit = "must be a number > 0"
        raise invalid(DspError, "", "spacing_wavelengths", spacing_wavelengths, limit) from None
    if not (d > 0 and np.isfinite(d)):
        limit = "must be finite and > 0"
        raise invalid(DspError, "", "spacing_wavelengths", spacing_wavelengths, limit)
    return d


def check_num_sources(num_sources: Any, bins: int, K: int) -> NDArray[np.int64]:
    """A wave count per bin, ``(bins,)`` int64 in ``0..K-1`` (an int is used for every bin)."""
    L = np.asarray(num_sources)
    if not np.issubdtype(L.dtype, np.integer) or L.ndim > 1:
        raise DspError(f"num_sources = {num_sources!r}: must be an int or int array (bins,)")
    L = np.broadcast_to(L, (bins,)) if L.ndim == 0 else L
    if L.shape != (bins,):
        raise DspError(f"num_sources: shape {L.shape} does not match {bins} bins")
    if L.size and (L.min() < 0 or L.max() > K - 1):
        raise DspError(f"num_sources: values {L.min()}..{L.max()} outside 0..K-1 = {K - 1}")
    return L.astype(np.int64)
