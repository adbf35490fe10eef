"""Per-pipeline metrics from matched cycles, as frozen dataclasses.

With ground truth, each cycle is first reduced to a :class:`CycleEvaluation`
(:func:`evaluate_cycle`), then a sequence of them to :class:`TruthMetrics`
(:func:`truth_metrics`). Without ground truth, two pipelines' targets are
matched to each other per cycle (:func:`agreement_cycle`) and summarised as
:class:`Agreement` (:func:`agreement`). Undefined values (no matched target,
no pair at the same range) are NaN.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.compare.matching import Gate, in_gate, match
from radarcli.errors import DspError


@dataclass(frozen=True)
class CycleEvaluation:
    """One cycle of one pipeline against the truth (``T`` objects, ``P`` targets).

    Attributes
    ----------
    index : int
        Cycle index from the recording.
    object_ids : tuple of str, length T
    truth_range_m : ndarray, shape (T,), float64, m
    azimuth_error_deg : ndarray, shape (T,), float64
        Target minus true azimuth (deg, positive left); NaN when missed.
    range_error_m : ndarray, shape (T,), float64
        Target minus true range (m); NaN when missed.
    num_targets : int
        P, targets the pipeline reported this cycle.
    num_false : int
        Targets matched to no object.
    radial_velocity_error_mps : ndarray, shape (T,), float64
        Target minus true radial velocity (m/s, positive receding); NaN when
        missed, when the target's velocity is NaN (not estimated) or when no
        velocities were given.
    duplicates : ndarray, shape (T,), int64
        Unmatched targets inside the gate of each object that has a matched
        target (0 for a missed object).
    num_duplicates : int
        Unmatched targets inside the gate of at least one matched object (a
        target in two gates counts once); a subset of ``num_false``.
    """

    index: int
    object_ids: tuple[str, ...]
    truth_range_m: NDArray[np.float64]
    azimuth_error_deg: NDArray[np.float64]
    range_error_m: NDArray[np.float64]
    num_targets: int
    num_false: int
    radial_velocity_error_mps: NDArray[np.float64]
    duplicates: NDArray[np.int64]
    num_duplicates: int

    @property
    def detected(self) -> NDArray[np.bool_]:
        """(T,) bool: object matched to a target."""
        return np.isfinite(self.azimuth_error_deg)


def evaluate_cycle(
    index: int,
    object_ids: Sequence[str],
    truth_range_m: Any,
    truth_azimuth_deg: Any,
    target_range_m: Any,
    target_azimuth_deg: Any,
    gate: Gate,
    *,
    truth_radial_velocity_mps: Any = None,
    target_radial_velocity_mps: Any = None,
) -> CycleEvaluation:
    """Match one cycle's targets to its true objects and keep the errors.

    Matching uses range and azimuth only; the radial velocity of a matched
    pair gives its velocity error, and unmatched targets inside an object's
    gate are counted as duplicates of it.

    Parameters
    ----------
    index : int
    object_ids : sequence of str, length T
    truth_range_m, truth_azimuth_deg : array_like, shape (T,): m, deg
    target_range_m, target_azimuth_deg : array_like, shape (P,): m, deg
    gate : Gate
    truth_radial_velocity_mps : array_like, shape (T,), optional
        True range rate (m/s, positive receding); None: velocity errors are NaN.
    target_radial_velocity_mps : array_like, shape (P,), optional
        Target range rate (m/s, positive receding, NaN when not estimated);
        None: velocity errors are NaN.
    """
    rr = np.asarray(truth_range_m, dtype=np.float64)
    ra = np.asarray(truth_azimuth_deg, dtype=np.float64)
    tr = np.asarray(target_range_m, dtype=np.float64)
    ta = np.asarray(target_azimuth_deg, dtype=np.float64)
    if len(object_ids) != rr.size:
        raise DspError(f"object_ids: {len(object_ids)} ids for {rr.size} true objects")
    m = match(rr, ra, tr, ta, gate)
    az_err = np.full(rr.size, np.nan)
    r_err = np.full(rr.size, np.nan)
    v_err = np.full(rr.size, np.nan)
    az_err[m.reference] = ta[m.target] - ra[m.reference]
    r_err[m.reference] = tr[m.target] - rr[m.reference]
    if truth_radial_velocity_mps is not None and target_radial_velocity_mps is not None:
        rv = np.asarray(truth_radial_velocity_mps, dtype=np.float64)
        tv = np.asarray(target_radial_velocity_mps, dtype=np.float64)
        if rv.shape != rr.shape:
            raise DspError(
                f"truth_radial_velocity_mps: shape {rv.shape} differs from range shape {rr.shape}"
            )
        if tv.shape != tr.shape:
            raise DspError(
                f"target_radial_velocity_mps: shape {tv.shape} differs from range shape {tr.shape}"
            )
        v_err[m.reference] = tv[m.target] - rv[m.reference]
    # Unmatched targets inside the gate of a matched object. (The assignment
    # maximises the number of gated matches, so an unmatched target is never
    # inside the gate of an unmatched object; the mask only states the rule.)
    extra = in_gate(rr, ra, tr, ta, gate)[:, m.unmatched_targets]
    extra &= (m.target_of_reference >= 0)[:, None]
    return CycleEvaluation(
        index=int(index),
        object_ids=tuple(object_ids),
        truth_range_m=rr,
        azimuth_error_deg=az_err,
        range_error_m=r_err,
        num_targets=int(tr.size),
        num_false=int(m.unmatched_targets.size),
        radial_velocity_error_mps=v_err,
        duplicates=extra.sum(axis=1).astype(np.int64),
        num_duplicates=int(extra.any(axis=0).sum()),
    )


@dataclass(frozen=True)
class ObjectMetrics:
    """Metrics of one true object over a recording.

    ``detection_rate`` = ``cycles_detected / cycles_present`` (dimensionless);
    bias and RMSE over the cycles it was detected (deg, m);
    ``longest_run_cycles``: the longest run of consecutive cycles (consecutive
    indices) in which it was detected (paper Fig. 8);
    ``radial_velocity_rmse_mps``: RMS of target minus true radial velocity
    (m/s) over the detections whose target has a velocity (NaN if none);
    ``duplicate_targets_per_cycle``: unmatched targets inside its gate, per
    cycle present.
    """

    object_id: str
    cycles_present: int
    cycles_detected: int
    detection_rate: float
    azimuth_bias_deg: float
    azimuth_rmse_deg: float
    range_rmse_m: float
    longest_run_cycles: int
    radial_velocity_rmse_mps: float
    duplicate_targets_per_cycle: float


@dataclass(frozen=True)
class TruthMetrics:
    """Metrics of one pipeline against the ground truth of a recording.

    Attributes
    ----------
    cycles : int
    objects : tuple of ObjectMetrics, in order of first appearance
    detection_rate : float
        Detected object-cycles over present object-cycles.
    azimuth_bias_deg, azimuth_rmse_deg, range_rmse_m : float
        Over every matched object-cycle (deg, deg, m).
    false_targets_per_cycle : float
        Unmatched targets per cycle.
    pair_cycles : int
        Object pairs whose true ranges are within one range resolution, summed over cycles.
    pair_resolution_rate : float
        Fraction of those pair-cycles with both objects detected (as separate
        targets, which the one-to-one matching guarantees); NaN if none.
    radial_velocity_rmse_mps : float
        RMS of target minus true radial velocity (m/s) over every matched
        object-cycle whose target has a velocity; NaN if none.
    duplicate_targets_per_cycle : float
        Targets not matched but inside the gate of an object that has its
        matched target (a second target of one object), per cycle; these are
        also counted in ``false_targets_per_cycle``.
    common_object_cycles : int
        Object-cycles in ``truth_metrics``'s ``common`` (default: every matched one).
    azimuth_rmse_common_deg : float
        Azimuth RMSE over those object-cycles only (deg). With ``common`` from
        :func:`detected_by_all` the pipelines' errors are taken on the same
        cases: ``azimuth_rmse_deg`` rewards a pipeline for missing the hardest
        cycles (a missed object has no error), this does not.
    """

    cycles: int
    objects: tuple[ObjectMetrics, ...]
    detection_rate: float
    azimuth_bias_deg: float
    azimuth_rmse_deg: float
    range_rmse_m: float
    false_targets_per_cycle: float
    pair_cycles: int
    pair_resolution_rate: float
    radial_velocity_rmse_mps: float
    duplicate_targets_per_cycle: float
    common_object_cycles: int
    azimuth_rmse_common_deg: float


def _finite(x: NDArray[np.float64]) -> NDArray[np.float64]:
    return x[np.isfinite(x)]


def _mean(x: NDArray[np.float64]) -> float:
    return float(np.mean(x)) if x.size else math.nan


def _rms(x: NDArray[np.float64]) -> float:
    return float(np.sqrt(np.mean(x * x))) if x.size else math.nan


def longest_run(indices: Sequence[int], detected: Sequence[bool]) -> int:
    """Longest run of detections at consecutive cycle indices.

    A run breaks on a miss or on a gap in the indices (a cycle without the object).

    Parameters
    ----------
    indices : sequence of int, increasing
    detected : sequence of bool, same length
    """
    best = run = 0
    prev: int | None = None
    for idx, det in zip(indices, detected, strict=True):
        if det:
            run = run + 1 if (prev is not None and idx == prev + 1 and run > 0) else 1
            best = max(best, run)
        else:
            run = 0
        prev = idx
    return best


def detected_by_all(runs: Sequence[Sequence[CycleEvaluation]]) -> list[NDArray[np.bool_]]:
    """Per cycle, the (T,) objects that every run's targets matched.

    ``runs``: each pipeline's evaluations of the same cycles, in cycle order (the
    same cycle indices and object ids in every run).
    """
    if not runs:
        return []
    first = runs[0]
    for evals in runs[1:]:
        if len(evals) != len(first) or any(
            (a.index, a.object_ids) != (b.index, b.object_ids)
            for a, b in zip(first, evals, strict=True)
        ):
            raise DspError("detected_by_all: the runs did not evaluate the same cycles and objects")
    return [np.logical_and.reduce([evals[c].detected for evals in runs]) for c in range(len(first))]


def truth_metrics(
    evaluations: Sequence[CycleEvaluation],
    range_resolution_m: float,
    common: Sequence[NDArray[np.bool_]] | None = None,
) -> TruthMetrics:
    """Summarise a pipeline's cycle evaluations over a recording.

    Parameters
    ----------
    evaluations : sequence of CycleEvaluation, in cycle order
    range_resolution_m : float
        Two objects whose true ranges differ by at most this (m) are a pair at the same range.
    common : per cycle a (T,) mask of object-cycles, each detected in this run, for
        ``azimuth_rmse_common_deg`` (:func:`detected_by_all`); None: every detected one.
    """
    if not (range_resolution_m > 0):
        raise DspError(f"range_resolution_m = {range_resolution_m!r}: must be > 0")
    if common is None:
        common = [e.detected for e in evaluations]
    elif len(common) != len(evaluations) or any(
        np.any(m & ~e.detected) for m, e in zip(common, evaluations, strict=True)
    ):
        raise DspError("truth_metrics: common must mark detected object-cycles of every cycle")
    objects = _object_metrics(evaluations)
    pair_total, pair_resolved = _pairs_at_same_range(evaluations, range_resolution_m)
    all_az = np.concatenate([e.azimuth_error_deg[e.detected] for e in evaluations] or [np.zeros(0)])
    all_r = np.concatenate([e.range_error_m[e.detected] for e in evaluations] or [np.zeros(0)])
    all_v = np.concatenate([e.radial_velocity_error_mps for e in evaluations] or [np.zeros(0)])
    common_az = np.concatenate(
        [e.azimuth_error_deg[m] for e, m in zip(evaluations, common, strict=True)] or [np.zeros(0)]
    )
    present = sum(o.cycles_present for o in objects)
    n = len(evaluations)
    return TruthMetrics(
        cycles=n,
        objects=objects,
        detection_rate=(sum(o.cycles_detected for o in objects) / present) if present else math.nan,
        azimuth_bias_deg=_mean(all_az),
        azimuth_rmse_deg=_rms(all_az),
        range_rmse_m=_rms(all_r),
        false_targets_per_cycle=(sum(e.num_false for e in evaluations) / n) if n else math.nan,
        pair_cycles=pair_total,
        pair_resolution_rate=(pair_resolved / pair_total) if pair_total else math.nan,
        radial_velocity_rmse_mps=_rms(_finite(all_v)),
        duplicate_targets_per_cycle=(sum(e.num_duplicates for e in evaluations) / n)
        if n
        else math.nan,
        common_object_cycles=int(common_az.size),
        azimuth_rmse_common_deg=_rms(common_az),
    )


def _object_metrics(evaluations: Sequence[CycleEvaluation]) -> tuple[ObjectMetrics, ...]:
    """Each true object's metrics over the evaluations, in order of first appearance."""
    per: dict[str, dict[str, list[Any]]] = {}
    for ev in evaluations:
        det = ev.detected
        for j, oid in enumerate(ev.object_ids):
            d = per.setdefault(oid, {"idx": [], "det": [], "az": [], "r": [], "v": [], "dup": []})
            d["idx"].append(ev.index)
            d["det"].append(bool(det[j]))
            d["dup"].append(int(ev.duplicates[j]))
            if det[j]:
                d["az"].append(ev.azimuth_error_deg[j])
                d["r"].append(ev.range_error_m[j])
                d["v"].append(ev.radial_velocity_error_mps[j])
    objects = []
    for oid, d in per.items():
        az = np.asarray(d["az"], dtype=np.float64)
        rr = np.asarray(d["r"], dtype=np.float64)
        n_present, n_det = len(d["idx"]), int(sum(d["det"]))
        objects.append(
            ObjectMetrics(
                object_id=oid,
                cycles_present=n_present,
                cycles_detected=n_det,
                detection_rate=n_det / n_present,
                azimuth_bias_deg=_mean(az),
                azimuth_rmse_deg=_rms(az),
                range_rmse_m=_rms(rr),
                longest_run_cycles=longest_run(d["idx"], d["det"]),
                radial_velocity_rmse_mps=_rms(_finite(np.asarray(d["v"], dtype=np.float64))),
                duplicate_targets_per_cycle=sum(d["dup"]) / n_present,
            )
        )
    return tuple(objects)


def _pairs_at_same_range(
    evaluations: Sequence[CycleEvaluation], range_resolution_m: float
) -> tuple[int, int]:
    """Object pairs within ``range_resolution_m`` summed over cycles, and of them those
    with both objects detected."""
    total = resolved = 0
    for ev in evaluations:
        det, r = ev.detected, ev.truth_range_m
        i, k = np.triu_indices(r.size, 1)
        same = np.abs(r[i] - r[k]) <= range_resolution_m
        total += int(same.sum())
        resolved += int((same & det[i] & det[k]).sum())
    return total, resolved


@dataclass(frozen=True)
class AgreementCycle:
    """Two pipelines' targets matched in one cycle.

    ``azimuth_diff_deg`` / ``range_diff_m``: (M,) second minus first, per matched pair.
    """

    num_a: int
    num_b: int
    azimuth_diff_deg: NDArray[np.float64]
    range_diff_m: NDArray[np.float64]


def agreement_cycle(
    a_range_m: Any, a_azimuth_deg: Any, b_range_m: Any, b_azimuth_deg: Any, gate: Gate
) -> AgreementCycle:
    """Match pipeline B's targets to pipeline A's in one cycle (m, deg arrays of shape (P,))."""
    ar = np.asarray(a_range_m, dtype=np.float64)
    aa = np.asarray(a_azimuth_deg, dtype=np.float64)
    br = np.asarray(b_range_m, dtype=np.float64)
    ba = np.asarray(b_azimuth_deg, dtype=np.float64)
    m = match(ar, aa, br, ba, gate)
    return AgreementCycle(
        num_a=int(ar.size),
        num_b=int(br.size),
        azimuth_diff_deg=ba[m.target] - aa[m.reference],
        range_diff_m=br[m.target] - ar[m.reference],
    )


@dataclass(frozen=True)
class Agreement:
    """How far two pipelines agree over a recording (no ground truth needed).

    Attributes
    ----------
    a, b : str
        Pipeline names; differences are ``b - a``.
    cycles : int
    targets_a, targets_b, matched : int
        Targets of each and matched pairs, summed over cycles.
    matched_fraction_a, matched_fraction_b : float
        ``matched / targets_a`` and ``matched / targets_b`` (NaN when 0 targets).
    azimuth_diff_mean_deg, azimuth_diff_rms_deg, azimuth_diff_max_deg : float
        Over matched pairs (deg; the max of ``|diff|``).
    range_diff_rms_m : float
    """

    a: str
    b: str
    cycles: int
    targets_a: int
    targets_b: int
    matched: int
    matched_fraction_a: float
    matched_fraction_b: float
    azimuth_diff_mean_deg: float
    azimuth_diff_rms_deg: float
    azimuth_diff_max_deg: float
    range_diff_rms_m: float


def agreement(a: str, b: str, cycles: Sequence[AgreementCycle]) -> Agreement:
    """Summarise per-cycle agreements of pipelines ``a`` and ``b``."""
    daz = np.concatenate([c.azimuth_diff_deg for c in cycles] or [np.zeros(0)])
    dr = np.concatenate([c.range_diff_m for c in cycles] or [np.zeros(0)])
    na = sum(c.num_a for c in cycles)
    nb = sum(c.num_b for c in cycles)
    m = int(daz.size)
    return Agreement(
        a=a,
        b=b,
        cycles=len(cycles),
        targets_a=na,
        targets_b=nb,
        matched=m,
        matched_fraction_a=m / na if na else math.nan,
        matched_fraction_b=m / nb if nb else math.nan,
        azimuth_diff_mean_deg=_mean(daz),
        azimuth_diff_rms_deg=_rms(daz),
        azimuth_diff_max_deg=float(np.max(np.abs(daz))) if m else math.nan,
        range_diff_rms_m=_rms(dr),
    )
