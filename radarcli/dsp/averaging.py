"""Exponential time averaging of covariances across radar cycles (paper eq. 23).

The state is an explicit value: the previous averaged covariance, or ``None``
to start (or restart) the average. Nothing is kept between calls.
"""

from __future__ import annotations

from collections.abc import Hashable
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.dsp._validate import as_array, check_alpha, check_covariance
from radarcli.errors import DspError


def time_average(state: Any | None, R_new: Any, alpha: float) -> NDArray[Any]:
    """One step of ``R(t) = alpha R(t-1) + (1 - alpha) R_new`` (eq. 23).

    Parameters
    ----------
    state : array_like, shape (bins, K, K), or None
        The previous cycle's averaged covariance; ``None`` starts the average
        (the result is ``R_new``). Pass ``None`` to reset (see :func:`should_reset`).
    R_new : array_like, shape (bins, K, K), real or complex
        This cycle's covariance (e.g. from :func:`unitary_sample_covariance`).
    alpha : float
        Forgetting factor, dimensionless, ``0 <= alpha < 1`` (0: no averaging).

    Returns
    -------
    R : ndarray, shape (bins, K, K), dtype of ``R_new``
        The new state; the input arrays are not modified.
    """
    a = check_alpha(alpha)
    Rn = check_covariance("R_new", R_new)
    if state is None:
        return Rn.copy()
    S = check_covariance("state", state)
    if S.shape != Rn.shape:
        raise DspError(
            f"state: shape {S.shape} differs from R_new shape {Rn.shape}; "
            "the configuration changed, reset with state=None"
        )
    if np.iscomplexobj(S) != np.iscomplexobj(Rn):
        raise DspError(
            f"state: dtype {S.dtype} and R_new dtype {Rn.dtype} are not both real or both "
            "complex (unitary vs conventional domain); reset with state=None"
        )
    return _fold(S, Rn, a)


def _fold(S: NDArray[Any], Rn: NDArray[Any], a: float) -> NDArray[Any]:
    """``alpha S + (1 - alpha) Rn`` in ``Rn``'s dtype, the same operations every time."""
    out = Rn * Rn.dtype.type(1.0 - a)
    out += S.astype(Rn.dtype, copy=False) * Rn.dtype.type(a)
    return out


def warmup_alpha(alpha: float, cycles: int) -> float:
    """Forgetting factor of the normalized average at its ``cycles``-th cycle since a start.

    ``R(c) = b_c R(c-1) + (1 - b_c) R_new(c)`` with ``b_c = alpha (1 - alpha^(c-1)) /
    (1 - alpha^c)`` is ``sum_j alpha^(c-j) R_new(j) / sum_j alpha^(c-j)`` over the c
    cycles since the (re)start: the steady-state window of eq. 23 normalized by the
    weight present, instead of the first cycle standing in for the whole past (weight
    ``alpha^(c-1)``). ``b_1 = 0`` (the start), ``b_c -> alpha``. Dimensionless.
    """
    a = check_alpha(alpha)
    if isinstance(cycles, bool) or not isinstance(cycles, int | np.integer) or cycles < 1:
        raise DspError(f"cycles = {cycles!r}: must be an integer >= 1 (cycles since a start)")
    if a == 0.0 or cycles == 1:
        return 0.0
    return float(a * (1.0 - a ** (cycles - 1)) / (1.0 - a**cycles))


def time_average_block(
    state: Any | None, R_new: Any, alpha: float, restart: Any, *, cycles: Any = None
) -> NDArray[Any]:
    """:func:`time_average` over consecutive cycles: ``R[j]`` for every cycle of a block.

    ``R[j] = R_new[j]`` where ``restart[j]`` (or for the first cycle when
    ``state`` is None), else ``alpha R[j-1] + (1 - alpha) R_new[j]`` with
    ``R[-1] = state``. Bit-identical to calling :func:`time_average` cycle by
    cycle; the arguments are checked once for the block.

    Parameters
    ----------
    state : array_like, shape (bins, K, K), or None
    R_new : array_like, shape (cycles, bins, K, K), real or complex
    alpha : float
        Forgetting factor, ``0 <= alpha < 1``.
    restart : array_like of bool, shape (cycles,)
    cycles : array_like of int, shape (cycles,), optional
        Cycles since the (re)start, this one included (1 where ``restart``): the
        normalized warm-up, cycle j folded in with :func:`warmup_alpha` ``(alpha,
        cycles[j])`` instead of ``alpha``. None: eq. 23 from the first cycle.

    Returns
    -------
    R : ndarray, shape (cycles, bins, K, K), dtype of ``R_new``
    """
    a = check_alpha(alpha)
    Rn: NDArray[Any] = np.asarray(R_new)
    if Rn.ndim != 4:
        raise DspError(f"R_new: expected shape (cycles, bins, K, K), got {Rn.shape}")
    n_cycles = len(Rn)
    Rn = check_covariance("R_new", Rn.reshape(-1, *Rn.shape[2:])).reshape(Rn.shape)
    starts = np.asarray(restart, dtype=bool)
    if starts.shape != (n_cycles,):
        raise DspError(f"restart: shape {starts.shape} does not match {n_cycles} cycles")
    prev = None if state is None else time_average(None, state, a)  # checked copy
    if prev is not None and (
        prev.shape != Rn.shape[1:] or np.iscomplexobj(prev) != np.iscomplexobj(Rn)
    ):
        raise DspError(
            f"state: shape {prev.shape} / dtype {prev.dtype} does not match R_new "
            f"{Rn.shape[1:]} / {Rn.dtype}; reset with state=None"
        )
    factors = [a] * n_cycles if cycles is None else _warmup_factors(a, cycles, n_cycles)
    out = np.empty_like(Rn)
    for j in range(n_cycles):
        out[j] = Rn[j] if prev is None or starts[j] else _fold(prev, Rn[j], factors[j])
        prev = out[j]
    return out


def _warmup_factors(alpha: float, cycles: Any, n_cycles: int) -> list[float]:
    counts = np.asarray(cycles)
    if counts.shape != (n_cycles,) or not np.issubdtype(counts.dtype, np.integer):
        raise DspError(
            f"cycles: expected {n_cycles} integers (cycles since a start), got {cycles!r}"
        )
    return [warmup_alpha(alpha, int(c)) for c in counts.tolist()]


def should_reset(
    prev_time_s: float | None,
    time_s: float,
    expected_period_s: float,
    *,
    max_gap_factor: float = 2.5,
    prev_key: Hashable = None,
    key: Hashable = None,
) -> bool:
    """Whether the time average must restart before folding in the cycle at ``time_s``.

    Resets when there is no previous cycle, time does not increase, the gap
    exceeds ``max_gap_factor * expected_period_s`` (dropped cycles: the scene
    may have moved), or the configuration fingerprint ``key`` changed.

    Parameters
    ----------
    prev_time_s : float or None
        Timestamp (s) of the previous cycle folded into the state.
    time_s : float
        Timestamp (s) of the new cycle.
    expected_period_s : float
        Nominal cycle period (s), > 0.
    max_gap_factor : float
        Largest allowed gap in periods (> 1).
    prev_key, key : hashable
        Configuration fingerprints (e.g. ``(K, bins, unitary)``); any difference resets.
    """
    if not (float(expected_period_s) > 0):
        raise DspError(f"expected_period_s = {expected_period_s!r}: must be > 0")
    if not (float(max_gap_factor) > 1):
        raise DspError(f"max_gap_factor = {max_gap_factor!r}: must be > 1")
    if prev_time_s is None or prev_key != key:
        return True
    dt = float(time_s) - float(prev_time_s)
    return not (0.0 < dt <= max_gap_factor * float(expected_period_s))


def effective_snapshots(N: int, *, unitary: bool, alpha: float = 0.0) -> float:
    """Effective number of snapshots for the order-estimation rules.

    ``N * (2 if unitary else 1) * (1 + alpha) / (1 - alpha)``: forward-backward
    averaging doubles the snapshots; exponential averaging with forgetting
    factor ``alpha`` has an equivalent window of ``(1 + alpha) / (1 - alpha)``
    cycles (the ratio of squared sum to sum of squares of its weights).

    Parameters
    ----------
    N : int
        Snapshots (chirps) per cycle, >= 1.
    unitary : bool
        Forward-backward averaged (unitary) covariance.
    alpha : float
        Forgetting factor in [0, 1).
    """
    n = as_array("N", N, ndim=0)
    if not np.issubdtype(n.dtype, np.integer) or int(n) < 1:
        raise DspError(f"N = {N!r}: must be an integer >= 1")
    a = check_alpha(alpha)
    return float(int(n) * (2 if unitary else 1) * (1.0 + a) / (1.0 - a))
