"""Range processing: window and FFT over the fast-time samples of every chirp and channel."""

from __future__ import annotations

from typing import Any, get_args

import numpy as np
import scipy.fft
from numpy.typing import NDArray

from radarcli.dsp._validate import as_array, complex_dtype, float_dtype
from radarcli.dsp.windows import get_window
from radarcli.errors import DspError
from radarcli.options import AdcKind


def range_fft(
    adc: Any,
    *,
    window: Any = "hann",
    adc_kind: AdcKind = "complex",
    remove_dc: bool = False,
) -> NDArray[np.complexfloating[Any, Any]]:
    """Range FFT of one ADC cycle (or of a block of cycles).

    Parameters
    ----------
    adc : array_like, shape (N, K, S) or (cycles, N, K, S)
        Chirps x channels x fast-time samples (volts). complex64/complex128 for
        complex ADC, float32/float64 for real ADC.
    window : str, tuple or float
        A :func:`scipy.signal.get_window` spec (``"boxcar"`` for none). The
        window is normalised to coherent gain 1, so a tone centred on a bin of
        complex amplitude ``A`` gives ``A`` in that bin (real ADC: the one-sided
        spectrum is doubled so ``A cos(...)`` also gives ``|A|``).
    adc_kind : {"complex", "real"}
        Complex ADC gives ``S`` bins (beat 0..fs); real ADC the ``S // 2``
        positive-frequency bins (beat 0..fs/2).
    remove_dc : bool
        Subtract each chirp's mean over samples (per channel) before windowing:
        removes DC offset and the zero-beat leakage.

    Returns
    -------
    cube : ndarray, shape (N, K, bins) or (cycles, N, K, bins)
        complex64 (single-precision input) or complex128.
        Beat-frequency spectrum, bin ``b`` at ``b * fs / S`` Hz, i.e. range
        ``b * range_resolution_m`` (see :func:`range_axis_m`).
    """
    if adc_kind not in get_args(AdcKind):
        raise DspError(f"adc_kind = {adc_kind!r}: must be one of {get_args(AdcKind)}")
    x = as_array("adc", adc, ndim=(3, 4))
    S = x.shape[-1]
    if S < 2:
        raise DspError(f"adc: S = {S} samples per chirp, need >= 2 (shape (N, K, S) = {x.shape})")
    if adc_kind == "real" and np.iscomplexobj(x):
        raise DspError(f"adc: adc_kind = 'real' but adc has complex dtype {x.dtype}")
    fdt = float_dtype(x) if np.issubdtype(x.dtype, np.inexact) else np.float64
    try:
        w = get_window(window, S)
    except (ValueError, TypeError) as err:
        raise DspError(f"window = {window!r}: not a scipy.signal.get_window spec ({err})") from None
    w = np.asarray(w, dtype=np.float64)
    w = (w / w.sum()).astype(fdt)
    if adc_kind == "complex":
        x = x.astype(complex_dtype(np.empty(0, fdt)), copy=False)
        if remove_dc:
            x = x - x.mean(axis=-1, keepdims=True)
        return scipy.fft.fft(x * w, axis=-1)
    x = x.astype(fdt, copy=False)
    if remove_dc:
        x = x - x.mean(axis=-1, keepdims=True)
    spec = scipy.fft.rfft(x * w, axis=-1)[..., : S // 2]
    return spec * fdt(2.0)


def range_axis_m(num_bins: int, range_resolution_m: float) -> NDArray[np.float64]:
    """Range of each bin in metres.

    Parameters
    ----------
    num_bins : int
        Number of range bins (``S`` complex, ``S // 2`` real ADC).
    range_resolution_m : float
        Bin spacing ``c / (2 B_sampled)`` in metres (``RadarConfig.range_resolution_m``).

    Returns
    -------
    range_m : ndarray, shape (num_bins,), float64
        ``b * range_resolution_m`` for ``b = 0..num_bins-1``.
    """
    if isinstance(num_bins, bool) or not isinstance(num_bins, int | np.integer) or num_bins < 1:
        raise DspError(f"num_bins = {num_bins!r}: must be an integer >= 1")
    res = float(range_resolution_m)
    if not (res > 0 and np.isfinite(res)):
        raise DspError(f"range_resolution_m = {range_resolution_m!r}: must be finite and > 0")
    return np.arange(int(num_bins), dtype=np.float64) * res
