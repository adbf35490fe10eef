"""Tracks against the ground truth: identities kept, coverage, velocity error, GOSPA.

Per cycle, the true objects are matched one to one to the *confirmed* tracks
(status confirmed or coasting, :class:`~radarcli.products.TrackList`) with
the target gate of ``compare`` (:func:`radarcli.compare.matching.match` on
the tracks' filtered range and azimuth). From these matches, per object:

- ``track_ids``: the ids of the confirmed tracks that covered it;
- ``id_switches``: how often the id matched to it differs from the id it
  last had (a gap without a match is not a switch by itself; coming back
  under another id is);
- ``longest_track_cycles``: the longest run of consecutive present cycles
  held by one track id (the paper's Fig. 8 question: was the car followed
  through the pass?);
- ``track_coverage``: matched cycles over present cycles;
- ``velocity_rmse_mps``: RMS of the track's (vx, vy) minus the true velocity
  over the matched cycles, the truth's velocity being the time derivative of
  its positions (central differences, :func:`numpy.gradient`).

Per pipeline:

- ``gospa``: the mean over cycles of GOSPA (Rahmathullah, Garcia-Fernandez
  and Svensson, 2017) between the true positions and the confirmed tracks'
  positions (x, y, m) with cut-off ``c = gate.range_m``, ``p = 2``,
  ``alpha = 2``: ``(min_assignment sum min(d, c)^2 + c^2 / 2 (|X| + |Y| - 2 |assigned|))^(1/2)``,
  metres; a missed object and a false track each cost ``c / sqrt(2)`` alone;
- ``false_tracks``: confirmed track ids never matched to any object.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from radarcli.compare.matching import Gate, match
from radarcli.products import TRACK_COASTING, TRACK_CONFIRMED, TrackList


@dataclass(frozen=True)
class ObjectTracking:
    """How one true object was tracked (see the module docstring)."""

    object_id: str
    present_cycles: int
    track_ids: tuple[int, ...]
    id_switches: int
    longest_track_cycles: int
    track_coverage: float
    velocity_rmse_mps: float


@dataclass(frozen=True)
class TrackingMetrics:
    """Tracks of one pipeline against the ground truth of a recording.

    ``gospa``: mean GOSPA (m); ``gospa_missed``, ``gospa_false``: mean number of
    missed objects and false confirmed tracks per cycle in its assignment;
    ``confirmed_tracks``: distinct confirmed track ids; ``false_tracks``: those
    never matched to an object.
    """

    cycles: int
    objects: tuple[ObjectTracking, ...]
    gospa: float
    gospa_missed: float
    gospa_false: float
    confirmed_tracks: int
    false_tracks: int


def gospa(
    truth_xy: NDArray[np.float64], track_xy: NDArray[np.float64], cutoff_m: float
) -> tuple[float, int, int]:
    """GOSPA (p = 2, alpha = 2) of two point sets (n, 2), (m, 2) in metres.

    Returns ``(distance, missed, false)``: the metric and the unassigned truth
    points and track points of the optimal assignment (pairs further apart
    than ``cutoff_m`` count as one missed and one false).
    """
    n, m = len(truth_xy), len(track_xy)
    if n == 0 or m == 0:
        return math.sqrt(0.5 * cutoff_m**2 * (n + m)), n, m
    d = np.hypot(*(truth_xy[:, None, :] - track_xy[None, :, :]).transpose(2, 0, 1))
    cost = np.minimum(d, cutoff_m) ** 2
    rows, cols = linear_sum_assignment(cost)
    real = d[rows, cols] < cutoff_m
    assigned = int(real.sum())
    total = float(cost[rows, cols][real].sum()) + 0.5 * cutoff_m**2 * (n + m - 2 * assigned)
    return math.sqrt(total), n - assigned, m - assigned


@dataclass
class _ObjectLog:
    times: list[float] = field(default_factory=list)
    xy: list[tuple[float, float]] = field(default_factory=list)
    track: list[int] = field(default_factory=list)  # matched confirmed track id, -1 none
    track_v: list[tuple[float, float]] = field(default_factory=list)


class TrackScorer:
    """Accumulates one pipeline's tracks against the truth, cycle by cycle."""

    def __init__(self, gate: Gate) -> None:
        self.gate = gate
        self._objects: dict[str, _ObjectLog] = {}
        self._cycles = 0
        self._gospa: list[tuple[float, int, int]] = []
        self._confirmed: set[int] = set()
        self._matched: set[int] = set()

    def add(
        self,
        object_ids: Sequence[str],
        time_s: float,
        truth_x_m: Sequence[float],
        truth_y_m: Sequence[float],
        truth_range_m: Sequence[float],
        truth_azimuth_deg: Sequence[float],
        tracks: TrackList,
    ) -> None:
        """One cycle: its true objects and the tracks after it."""
        self._cycles += 1
        confirmed = (tracks.status == TRACK_CONFIRMED) | (tracks.status == TRACK_COASTING)
        sel = np.flatnonzero(confirmed)
        self._confirmed.update(tracks.track_id[sel].tolist())
        m = match(
            truth_range_m, truth_azimuth_deg, tracks.range[sel], tracks.azimuth[sel], self.gate
        )
        for i, oid in enumerate(object_ids):
            log = self._objects.setdefault(oid, _ObjectLog())
            log.times.append(time_s)
            log.xy.append((float(truth_x_m[i]), float(truth_y_m[i])))
            k = int(m.target_of_reference[i])
            if k >= 0:
                row = sel[k]
                tid = int(tracks.track_id[row])
                self._matched.add(tid)
                log.track.append(tid)
                log.track_v.append((float(tracks.vx[row]), float(tracks.vy[row])))
            else:
                log.track.append(-1)
                log.track_v.append((math.nan, math.nan))
        truth_xy = np.column_stack([np.asarray(truth_x_m, float), np.asarray(truth_y_m, float)])
        track_xy = np.column_stack([tracks.x[sel], tracks.y[sel]])
        self._gospa.append(gospa(truth_xy.reshape(-1, 2), track_xy, self.gate.range_m))

    def result(self) -> TrackingMetrics:
        g = np.array(self._gospa, dtype=np.float64).reshape(-1, 3)
        mean = g.mean(axis=0) if len(g) else np.full(3, math.nan)  # gospa, missed, false
        return TrackingMetrics(
            cycles=self._cycles,
            objects=tuple(_object(oid, log) for oid, log in self._objects.items()),
            gospa=float(mean[0]),
            gospa_missed=float(mean[1]),
            gospa_false=float(mean[2]),
            confirmed_tracks=len(self._confirmed),
            false_tracks=len(self._confirmed - self._matched),
        )


def _object(object_id: str, log: _ObjectLog) -> ObjectTracking:
    ids = np.array(log.track, dtype=np.int64)
    held = ids[ids >= 0]
    switches = int(np.count_nonzero(held[1:] != held[:-1]))
    longest, run = 0, 0
    for j, tid in enumerate(ids.tolist()):
        run = run + 1 if tid >= 0 and j > 0 and tid == ids[j - 1] else int(tid >= 0)
        longest = max(longest, run)
    return ObjectTracking(
        object_id=object_id,
        present_cycles=int(ids.size),
        track_ids=tuple(sorted(set(held.tolist()))),
        id_switches=switches,
        longest_track_cycles=longest,
        track_coverage=float(held.size / ids.size) if ids.size else math.nan,
        velocity_rmse_mps=_velocity_rmse(log),
    )


def _velocity_rmse(log: _ObjectLog) -> float:
    """RMS (m/s) of the matched tracks' velocity minus the truth's (position derivative)."""
    if len(log.times) < 2:
        return math.nan
    t = np.asarray(log.times)
    xy = np.asarray(log.xy)
    if np.any(np.diff(t) <= 0):
        return math.nan
    v_true = np.column_stack([np.gradient(xy[:, 0], t), np.gradient(xy[:, 1], t)])
    v = np.asarray(log.track_v)
    ok = np.isfinite(v[:, 0])
    if not np.any(ok):
        return math.nan
    err = v[ok] - v_true[ok]
    return float(np.sqrt(np.mean(np.sum(err**2, axis=1))))
