"""Eq. 23 time averaging over a block of cycles equals cycle by cycle, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest

from radarcli.dsp import time_average, time_average_block, warmup_alpha
from radarcli.errors import DspError


def _block(rng: np.random.Generator, cycles: int, complex_: bool) -> np.ndarray:
    x = rng.standard_normal((cycles, 16, 4, 6))
    if complex_:
        x = x + 1j * rng.standard_normal(x.shape)
    return x @ np.conj(np.swapaxes(x, -1, -2))


@pytest.mark.parametrize("complex_", [False, True])
@pytest.mark.parametrize("with_state", [False, True])
def test_block_equals_cycle_by_cycle(complex_: bool, with_state: bool) -> None:
    rng = np.random.default_rng(4)
    r_new = _block(rng, 9, complex_)
    state = _block(rng, 1, complex_)[0] if with_state else None
    restart = np.zeros(9, dtype=bool)
    restart[[4, 5]] = True  # a reset, and one right after it
    out = time_average_block(state, r_new, 0.8, restart)
    prev = state
    for j in range(9):
        prev = time_average(None if restart[j] else prev, r_new[j], 0.8)
        np.testing.assert_array_equal(out[j], prev)
    # After a restart the average is that cycle's covariance alone.
    np.testing.assert_array_equal(out[4], r_new[4])
    assert out.dtype == r_new.dtype
    if not with_state:
        np.testing.assert_array_equal(out[0], r_new[0])


def test_block_arguments_are_checked() -> None:
    rng = np.random.default_rng(0)
    r_new = _block(rng, 3, False)
    with pytest.raises(DspError, match="restart"):
        time_average_block(None, r_new, 0.5, [False, True])
    with pytest.raises(DspError, match="alpha"):
        time_average_block(None, r_new, 1.0, [False] * 3)
    with pytest.raises(DspError, match="does not match"):
        time_average_block(r_new[0, :8], r_new, 0.5, [False] * 3)
    with pytest.raises(DspError, match="does not match"):
        time_average_block(r_new[0].astype(complex), r_new, 0.5, [False] * 3)
    bad = r_new.copy()
    bad[1, 2, 0, 0] = np.nan
    with pytest.raises(DspError):
        time_average_block(None, bad, 0.5, [False] * 3)


@pytest.mark.parametrize("alpha", [0.5, 0.9])
def test_normalized_warmup_is_the_exponential_window_over_its_weight(alpha: float) -> None:
    """cycles= folds cycle c in with warmup_alpha: sum_j alpha^(c-j) R_j / sum_j alpha^(c-j)."""
    rng = np.random.default_rng(7)
    r_new = _block(rng, 7, False)
    restart = np.zeros(7, dtype=bool)
    restart[3] = True
    counts = np.array([1, 2, 3, 1, 2, 3, 4])
    out = time_average_block(None, r_new, alpha, restart, cycles=counts)
    for j, start in ((2, 0), (6, 3)):
        w = alpha ** np.arange(j - start, -1, -1.0)  # oldest first
        want = np.tensordot(w / w.sum(), r_new[start : j + 1], axes=1)
        np.testing.assert_allclose(out[j], want, rtol=1e-12)
    np.testing.assert_array_equal(out[3], r_new[3])
    # Two cycles with alpha = 0.9: weights 0.9 / 1.9 and 1 / 1.9, not 0.9 and 0.1.
    assert warmup_alpha(0.9, 2) == pytest.approx(0.9 / 1.9)
    assert warmup_alpha(0.9, 1) == 0.0 and warmup_alpha(0.0, 5) == 0.0
    assert warmup_alpha(0.9, 2000) == pytest.approx(0.9, rel=1e-12)
    # Split into two blocks with the state in between: the same numbers, bit for bit.
    first = time_average_block(None, r_new[:5], alpha, restart[:5], cycles=counts[:5])
    second = time_average_block(first[-1], r_new[5:], alpha, restart[5:], cycles=counts[5:])
    np.testing.assert_array_equal(np.concatenate((first, second)), out)


def test_warmup_arguments_are_checked() -> None:
    r_new = _block(np.random.default_rng(0), 3, False)
    with pytest.raises(DspError, match="cycles"):
        time_average_block(None, r_new, 0.5, [True, False, False], cycles=[1, 2])
    with pytest.raises(DspError, match="cycles = 0"):
        warmup_alpha(0.5, 0)
