"""round_mantissa: bit-identical to the first (np.where) version, error bound, no aliasing."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.typing import NDArray

from radarcli.io.precision import IMAGE_MANTISSA_BITS, round_mantissa


def _reference(values: NDArray[np.float32], bits: int) -> NDArray[np.float32]:
    """The first implementation (np.where over an isfinite mask), kept as the oracle."""
    x = np.ascontiguousarray(values, dtype=np.float32)
    if bits == 23:
        return x.copy()
    drop = 23 - bits
    u = x.view(np.uint32)
    finite = np.isfinite(x)
    half = np.uint32(1 << (drop - 1))
    mask = np.uint32((0xFFFFFFFF << drop) & 0xFFFFFFFF)
    out = np.where(finite, (u + half) & mask, u).astype(np.uint32)
    return out.view(np.float32)


def _from_bits(bits: list[int]) -> NDArray[np.float32]:
    return np.array(bits, dtype=np.uint32).view(np.float32)


#: Bit patterns the rounding treats specially: zeros, subnormals, the largest
#: finite values (which round up to infinity), infinities and NaNs whose
#: payload would wrap around or turn into infinity if it were rounded.
_SPECIAL = [
    0x00000000, 0x80000000, 0x00000001, 0x007FFFFF, 0x807FFFFF, 0x00800000,
    0x7F7FFFFF, 0xFF7FFFFF, 0x7F7FF000, 0x7F800000, 0xFF800000,
    0x7F800001, 0x7FC00000, 0x7FFFFFFF, 0xFFFFFFFF, 0xFFC00001, 0x3F800000, 0xBF800000,
]  # fmt: skip


def _halfway(bits: int) -> list[int]:
    """1.0 and -3.0 plus exactly half a unit, and one bit above and below it."""
    if bits == 23:
        return []
    half = 1 << (22 - bits)
    return [base + d for base in (0x3F800000, 0xC0400000) for d in (half - 1, half, half + 1)]


@pytest.mark.parametrize("bits", [0, 1, 8, IMAGE_MANTISSA_BITS, 15, 16, 22, 23])
def test_equals_reference_on_special_and_random_bit_patterns(bits: int) -> None:
    rng = np.random.default_rng(bits)
    patterns = rng.integers(0, 2**32, 20000, dtype=np.uint64).astype(np.uint32).tolist()
    x = _from_bits(_SPECIAL + _halfway(bits) + patterns)
    got, want = round_mantissa(x, bits), _reference(x, bits)
    assert got.dtype == np.float32
    np.testing.assert_array_equal(got.view(np.uint32), want.view(np.uint32))


def test_halfway_rounds_up_on_the_magnitude() -> None:
    # 12 bits keep steps of 2**-12 at 1.0; 1 + 2**-13 is halfway.
    x = np.array([1 + 2**-13, 1 + 2**-13 - 2**-23, -(1 + 2**-13), 3.0 - 2**-13], np.float32)
    np.testing.assert_array_equal(round_mantissa(x), [1 + 2**-12, 1.0, -(1 + 2**-12), 3.0])


def test_error_bound_and_dtypes() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(-64.0, 64.0, (256, 401)).astype(np.float32)
    r = round_mantissa(x)
    assert r.shape == x.shape and r.dtype == np.float32 and r.flags.c_contiguous
    assert np.all(np.abs(r - x) <= np.abs(x) * 2.0 ** -(IMAGE_MANTISSA_BITS + 1))
    assert np.all(r.view(np.uint32) & 0x7FF == 0)
    # float64 in is converted first, as before.
    np.testing.assert_array_equal(round_mantissa(x.astype(np.float64)), r)


@pytest.mark.parametrize("bits", [IMAGE_MANTISSA_BITS, 23])
def test_layouts_and_no_aliasing(bits: int) -> None:
    rng = np.random.default_rng(1)
    x = rng.normal(0.0, 10.0, (32, 41)).astype(np.float32)
    x[3, 4] = np.nan
    before = x.copy()
    for view in (x, x[::-1, ::-1], x.T, x[:, ::3]):
        got = round_mantissa(view, bits)
        assert got.flags.c_contiguous and not np.shares_memory(got, x)
        np.testing.assert_array_equal(got.view(np.uint32), _reference(view, bits).view(np.uint32))
    np.testing.assert_array_equal(x.view(np.uint32), before.view(np.uint32))  # input untouched
    assert round_mantissa(np.float32(1.0 + 2**-13), bits).shape == (1,)  # at least 1-D, as before
    assert round_mantissa(np.zeros((0, 5), np.float32), bits).shape == (0, 5)


def test_bad_bits() -> None:
    with pytest.raises(ValueError, match=r"bits = 24 must be in 0\.\.23"):
        round_mantissa(np.zeros(3, np.float32), 24)
