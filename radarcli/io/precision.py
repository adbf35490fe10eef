"""Precision of stored radar images.

The radar image is a spectrum in dB; its noise floor fluctuates by about a dB
from cycle to cycle, so the last mantissa bits of a float32 carry no
information but defeat compression. Writers keep ``IMAGE_MANTISSA_BITS`` of
the 23: the largest rounding error is ``|value| * 2**-(bits + 1)``, below
0.008 dB for values up to 64 dB, and the compressed image is about half the
size and twice as fast to write.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray

IMAGE_MANTISSA_BITS = 12


def round_mantissa(
    values: NDArray[np.float32], bits: int = IMAGE_MANTISSA_BITS
) -> NDArray[np.float32]:
    """Round float32 ``values`` to ``bits`` mantissa bits (round half up on the magnitude).

    Returns a new C-contiguous float32 array of the same shape (at least 1-D);
    NaN and infinities are kept bit for bit; a magnitude that rounds up past the
    largest float32 becomes infinity.
    """
    if not 0 <= bits <= 23:
        raise ValueError(f"bits = {bits} must be in 0..23")
    x = np.asarray(values, dtype=np.float32)
    if x.ndim == 0:
        x = x.reshape(1)
    if bits == 23:
        return np.array(x, order="C")
    drop = 23 - bits
    u = x.view(np.uint32)  # same item size, so any strides (a flipped view) are fine
    out = np.empty(x.shape, dtype=np.uint32)
    # Adding half a unit carries into the exponent where it should (and never past
    # bit 31 for a finite value), so the integer sum rounds every finite value.
    # Infinities have an empty mantissa and come through unchanged; only NaN
    # payloads would change (or wrap around), so NaNs are put back afterwards.
    np.add(u, np.uint32(1 << (drop - 1)), out=out)
    np.bitwise_and(out, np.uint32((0xFFFFFFFF << drop) & 0xFFFFFFFF), out=out)
    if x.size and np.isnan(x.min()):  # min propagates NaN: one pass, no mask array
        np.copyto(out, u, where=np.isnan(x))
    return out.view(np.float32)
