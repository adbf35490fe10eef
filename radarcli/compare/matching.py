"""Optimal one-to-one assignment of targets to objects inside a range/azimuth gate.

Used per cycle twice: targets of a pipeline against the true objects of a
simulated recording, and targets of one pipeline against those of another.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from radarcli.errors import ConfigError, DspError

_OUT_OF_GATE = 1.0e6


@dataclass(frozen=True)
class Gate:
    """Largest difference for a target to match an object.

    Attributes
    ----------
    range_m : float
        Largest ``|range difference|`` in metres (> 0).
    azimuth_deg : float
        Largest ``|azimuth difference|`` in degrees (> 0).
    """

    range_m: float = 2.0
    azimuth_deg: float = 2.0

    def __post_init__(self) -> None:
        for name, value in (("range_m", self.range_m), ("azimuth_deg", self.azimuth_deg)):
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise ConfigError(f"gate: {name} = {value!r} is invalid: must be finite and > 0")


@dataclass(frozen=True)
class Matching:
    """Result of matching ``T`` reference objects with ``P`` targets.

    Attributes
    ----------
    reference : ndarray, shape (M,), int64
        Indices of matched reference objects, increasing.
    target : ndarray, shape (M,), int64
        Index of the target matched to each ``reference[i]``.
    target_of_reference : ndarray, shape (T,), int64
        Matched target per reference object, -1 when unmatched.
    unmatched_targets : ndarray, shape (P - M,), int64
        Targets matched to nothing (false targets when the reference is the truth).
    """

    reference: NDArray[np.int64]
    target: NDArray[np.int64]
    target_of_reference: NDArray[np.int64]
    unmatched_targets: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.reference.size)


def _vector(name: str, value: Any) -> NDArray[np.float64]:
    arr = np.asarray(value, dtype=np.float64)
    if arr.ndim != 1:
        raise DspError(f"{name}: expected a 1-D array, got shape {arr.shape}")
    return arr


def _inside(dr: NDArray[np.float64], da: NDArray[np.float64], gate: Gate) -> NDArray[np.bool_]:
    with np.errstate(invalid="ignore"):
        return (np.abs(dr) <= gate.range_m) & (np.abs(da) <= gate.azimuth_deg)


def in_gate(
    reference_range_m: Any,
    reference_azimuth_deg: Any,
    target_range_m: Any,
    target_azimuth_deg: Any,
    gate: Gate,
) -> NDArray[np.bool_]:
    """Which targets lie inside the gate of which reference object.

    Parameters
    ----------
    reference_range_m, reference_azimuth_deg : array_like, shape (T,): m, deg
    target_range_m, target_azimuth_deg : array_like, shape (P,): m, deg
    gate : Gate

    Returns
    -------
    ndarray, shape (T, P), bool
        ``|dr| <= gate.range_m`` and ``|da| <= gate.azimuth_deg``, as in
        :func:`match` (NaN is inside no gate).
    """
    rr = _vector("reference_range_m", reference_range_m)
    ra = _vector("reference_azimuth_deg", reference_azimuth_deg)
    tr = _vector("target_range_m", target_range_m)
    ta = _vector("target_azimuth_deg", target_azimuth_deg)
    return _inside(tr[None, :] - rr[:, None], ta[None, :] - ra[:, None], gate)


def match(
    reference_range_m: Any,
    reference_azimuth_deg: Any,
    target_range_m: Any,
    target_azimuth_deg: Any,
    gate: Gate,
) -> Matching:
    """Match targets to reference objects, one to one, inside ``gate``.

    The cost of a pair is ``(dr / gate.range_m)^2 + (da / gate.azimuth_deg)^2``;
    pairs outside the gate (``|dr| > range_m`` or ``|da| > azimuth_deg``) cost
    more than any set of gated pairs, so the assignment (Hungarian,
    :func:`scipy.optimize.linear_sum_assignment`) first maximises the number of
    gated matches, then minimises their total cost. Out-of-gate pairs are dropped.

    Parameters
    ----------
    reference_range_m, reference_azimuth_deg : array_like, shape (T,)
        Reference objects (true objects, or another pipeline's targets): m, deg.
    target_range_m, target_azimuth_deg : array_like, shape (P,)
        Targets of the pipeline under test: m, deg. NaN never matches.
    gate : Gate

    Returns
    -------
    Matching
    """
    rr = _vector("reference_range_m", reference_range_m)
    ra = _vector("reference_azimuth_deg", reference_azimuth_deg)
    tr = _vector("target_range_m", target_range_m)
    ta = _vector("target_azimuth_deg", target_azimuth_deg)
    if rr.shape != ra.shape:
        raise DspError(f"reference: range shape {rr.shape} differs from azimuth shape {ra.shape}")
    if tr.shape != ta.shape:
        raise DspError(f"target: range shape {tr.shape} differs from azimuth shape {ta.shape}")
    T, P = rr.size, tr.size
    empty = np.zeros(0, dtype=np.int64)
    if T == 0 or P == 0:
        return Matching(empty, empty, np.full(T, -1, dtype=np.int64), np.arange(P, dtype=np.int64))
    dr = tr[None, :] - rr[:, None]
    da = ta[None, :] - ra[:, None]
    inside = _inside(dr, da, gate)
    cost = np.where(inside, (dr / gate.range_m) ** 2 + (da / gate.azimuth_deg) ** 2, _OUT_OF_GATE)
    rows, cols = linear_sum_assignment(cost)
    keep = inside[rows, cols]
    ref = rows[keep].astype(np.int64)
    tgt = cols[keep].astype(np.int64)
    of_ref = np.full(T, -1, dtype=np.int64)
    of_ref[ref] = tgt
    unmatched = np.setdiff1d(np.arange(P, dtype=np.int64), tgt)
    return Matching(ref, tgt, of_ref, unmatched)
