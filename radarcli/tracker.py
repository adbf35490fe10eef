"""The tracking stage: per-cycle targets become tracks with identities and velocities.

Not yet part of the pipeline: :meth:`Tracker.step_block` takes the target lists
of consecutive cycles and their times and returns one
:class:`~radarcli.products.TrackList` per cycle.

Per cycle:

1. **Predict** every track to this cycle's time with a constant-velocity model
   in Cartesian (x forward, y left, radar frame; state ``[x, y, vx, vy]``,
   white acceleration ``accel_std_mps2`` held over each step, see
   :mod:`radarcli.dsp.kalman`). ``dt`` is the difference of the cycle times,
   so a varying cycle period is exact.
2. **Gate**: squared Mahalanobis distance ``d2`` of every target (range,
   azimuth and, when finite, radial velocity) to every track's predicted
   measurement, through the EKF's innovation covariance ``S``; a pair is
   allowed when ``d2`` is below the chi-square quantile ``gate_probability``
   of 3 (2 without radial velocity) degrees of freedom.
3. **Assign** by global nearest neighbour: ``scipy.optimize.linear_sum_assignment``
   on ``min(d2 - gate, 0)``, which maximises the summed margin inside the gate,
   equivalently minimises ``sum d2`` over the pairs plus ``gate`` per missed
   track (Stone Soup's ``GNNWith2DAssignment`` with a squared-Mahalanobis
   ``DistanceHypothesiser`` and ``missed_distance = gate``). Confirmed and
   coasting tracks are assigned first, tentative tracks get the targets left
   over, so a track just born from clutter with its wide velocity gate cannot
   take an established track's target.

   Why GNN and not JPDA: after the detection stage's clustering there is one
   target per object, and target lists hold a few dozen targets per cycle;
   GNN's hard one-to-one decision is what a per-object identity needs (JPDA's
   soft, shared updates pull two tracks together exactly when two cars are
   level, the paper's Fig. 8 case), and it is one small assignment per cycle,
   where JPDA's hypothesis enumeration would multiply a cost that is already
   above the 10 % of ``process`` it may take (README, "Speed").
4. **Update** the assigned tracks (EKF); a target without a
   radial velocity updates range and azimuth only.
5. **Manage**: a track is *tentative* (status 0) from its birth until it has
   ``confirm_hits`` (M) hits in its first ``confirm_window`` (N) cycles
   (birth included), then *confirmed* (1); a tentative track that can no
   longer reach M hits within its first N cycles is deleted. A confirmed track
   that misses is *coasting* (2: predicted only, ``target_index = -1``), back
   to confirmed on its next hit, and deleted after more than
   ``max_coast_cycles`` consecutive misses. Every target left unassigned starts
   a tentative track (:func:`radarcli.dsp.kalman.initial_state`). Track ids are
   increasing integers from 0, never reused.

Gaps and resets: when a cycle's time is not after the previous one, or more
than ``max_gap_periods`` cycle periods after it (the period is the previous
``dt``), or the caller flags a reset (``resets``, e.g. the pipeline's
discontinuity reset), all tracks are ended and the cycle's targets start new
tentative tracks (ids keep counting). Coasting through such a gap would
predict a car for seconds on a constant-velocity guess and then join it to
whatever is there.

Why a compact tracker and not Stone Soup as the engine: Stone Soup's EKF with
``GNNWith2DAssignment`` works on Python state objects per track and per
detection, about a hundred times this stage's time per cycle for 15 tracks and
15 targets when it was measured (issue 14, Stone Soup 1.9.1: 14 ms against
0.155 ms), where the budget is a tenth of a millisecond. Stone Soup is the
independent check in ``tests/test_tracker.py`` (same assignments and distances
on a fixed case).

State (:class:`TrackerState`) is explicit: processing a sequence in two pieces
with the state carried across equals processing it whole, bit for bit, and a
block equals its cycles one by one (the block is a loop over cycles).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import scipy.optimize
import scipy.stats
from numpy.typing import NDArray

from radarcli.dsp import kalman
from radarcli.errors import ConfigError
from radarcli.pipeline_config import TrackingConfig
from radarcli.products import (
    TRACK_COASTING,
    TRACK_CONFIRMED,
    TRACK_TENTATIVE,
    TargetList,
    TrackList,
)


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


@dataclass(frozen=True)
class TrackerState:
    """The tracks carried from cycle to cycle, ordered by increasing id.

    For T tracks: ``ids`` (T,) int64; ``status`` (T,) int64 (0 tentative,
    1 confirmed, 2 coasting); ``x`` (T, 4) float64 ``[x, y, vx, vy]`` (m, m/s);
    ``P`` (T, 4, 4) its covariance; ``hits`` (T,) int64, hits since birth (a
    tentative track lives at most N cycles, so this is its M-of-N count);
    ``age`` (T,) cycles since birth (1 in the birth cycle); ``misses`` (T,)
    consecutive misses.
    ``next_id``: the id the next new track gets; ``cycles``: cycles processed;
    ``time_s``: time of the last cycle (NaN before the first); ``period_s``:
    its ``dt`` (NaN when unknown). Arrays are read-only.
    """

    ids: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros(0, np.int64)))
    status: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros(0, np.int64)))
    x: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.zeros((0, 4))))
    P: NDArray[np.float64] = field(default_factory=lambda: _frozen(np.zeros((0, 4, 4))))
    hits: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros(0, np.int64)))
    age: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros(0, np.int64)))
    misses: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros(0, np.int64)))
    next_id: int = 0
    cycles: int = 0
    time_s: float = math.nan
    period_s: float = math.nan

    def __len__(self) -> int:
        return int(self.ids.size)


def _assign(cost: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns of the pairs with negative cost in the optimal assignment."""
    if cost.size == 0:
        e = np.zeros(0, np.intp)
        return e, e
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    keep = cost[rows, cols] < 0
    return rows[keep], cols[keep]


@dataclass(frozen=True)
class _Tracks:
    """The tracks being worked on in one cycle, parallel arrays as in :class:`TrackerState`,
    and ``assigned``: each one's target this cycle (-1 none)."""

    ids: NDArray[np.int64]
    status: NDArray[np.int64]
    x: NDArray[np.float64]
    P: NDArray[np.float64]
    hits: NDArray[np.int64]
    age: NDArray[np.int64]
    misses: NDArray[np.int64]
    assigned: NDArray[np.intp]

    @staticmethod
    def none() -> _Tracks:
        i = np.zeros(0, np.int64)
        return _Tracks(i, i, np.zeros((0, 4)), np.zeros((0, 4, 4)), i, i, i, np.zeros(0, np.intp))

    def take(self, keep: NDArray[np.bool_]) -> _Tracks:
        return _Tracks(*(getattr(self, f)[keep] for f in _TRACKS_FIELDS))

    def concat(self, other: _Tracks) -> _Tracks:
        return _Tracks(
            *(np.concatenate([getattr(self, f), getattr(other, f)]) for f in _TRACKS_FIELDS)
        )


_TRACKS_FIELDS = ("ids", "status", "x", "P", "hits", "age", "misses", "assigned")


class Tracker:
    """Multi-target tracker (see the module docstring).

    Parameters
    ----------
    config : TrackingConfig
    velocity_measured : the targets can have a radial velocity (False for a
        radar with one chirp per cycle: then every hit counts toward
        confirmation, see ``TrackingConfig.confirm_needs_velocity``).
    """

    def __init__(self, config: TrackingConfig, *, velocity_measured: bool = True) -> None:
        self.config = config
        #: The radar measures radial velocity (two or more chirps per cycle).
        self.velocity_measured = velocity_measured
        self.noise_std = np.array(
            [
                config.range_std_m,
                math.radians(config.azimuth_std_deg),
                config.radial_velocity_std_mps,
            ]
        )
        p = config.gate_probability
        self.gate3 = float(scipy.stats.chi2.ppf(p, 3))
        self.gate2 = float(scipy.stats.chi2.ppf(p, 2))

    def step_block(
        self,
        target_lists: Sequence[TargetList],
        times_s: Sequence[float] | NDArray[np.floating[Any]],
        state: TrackerState,
        resets: Sequence[bool] | None = None,
        indices: Sequence[int] | None = None,
    ) -> tuple[list[TrackList], list[TrackerState]]:
        """Track a block of consecutive cycles.

        ``target_lists``: one :class:`TargetList` per cycle (range m, azimuth
        deg, radial velocity m/s or NaN); ``times_s``: the cycle times (s);
        ``resets``: cycles at which to restart the tracks (None: none);
        ``indices``: the cycles' indices for the tracks' ``cycle`` (None: the
        tracker's own count). Returns the per-cycle track lists and the state
        after each cycle.
        """
        times = np.asarray(times_s, dtype=np.float64)
        if times.shape != (len(target_lists),):
            raise ConfigError(
                f"tracker: times_s has shape {times.shape}, expected ({len(target_lists)},)"
            )
        states, assigned, cycles = [], [], []
        for j, targets in enumerate(target_lists):
            reset = bool(resets[j]) if resets is not None else False
            cycles.append(int(indices[j]) if indices is not None else state.cycles)
            a, state = self._step(targets, float(times[j]), state, reset)
            assigned.append(a)
            states.append(state)
        return _track_lists(states, assigned, cycles, times), states

    def _step(
        self, targets: TargetList, t: float, state: TrackerState, reset: bool
    ) -> tuple[NDArray[np.intp], TrackerState]:
        """One cycle: each resulting track's target (-1 none) and the new state."""
        cfg = self.config
        dt = t - state.time_s
        if cfg.tracker == "none":
            new = TrackerState(cycles=state.cycles + 1, time_s=t, period_s=dt)
            return np.zeros(0, np.intp), new
        restart = (
            reset
            or not dt > 0
            or (math.isfinite(state.period_s) and dt > cfg.max_gap_periods * state.period_s)
        )
        z = np.empty((len(targets.range), 3))
        z[:, 0] = targets.range
        z[:, 1] = np.radians(targets.azimuth)
        z[:, 2] = targets.radial_velocity
        free = np.ones(z.shape[0], bool)
        counts = self._counts(z)
        if restart or not len(state):
            live = _Tracks.none()
        else:
            live = self._manage(self._associate(state, z, dt, free), counts)
        live, next_id = self._births(live, z, np.nonzero(free)[0], state.next_id, counts)
        new = TrackerState(
            ids=_frozen(live.ids),
            status=_frozen(live.status),
            x=_frozen(live.x),
            P=_frozen(live.P),
            hits=_frozen(live.hits),
            age=_frozen(live.age),
            misses=_frozen(live.misses),
            next_id=next_id,
            cycles=state.cycles + 1,
            time_s=t,
            period_s=dt if math.isfinite(dt) and dt > 0 else math.nan,
        )
        return live.assigned, new

    def _associate(
        self, state: TrackerState, z: NDArray[np.float64], dt: float, free: NDArray[np.bool_]
    ) -> _Tracks:
        """Predict, gate, assign (GNN) and update; ``free`` loses the targets taken.

        Returns the tracks with their predicted-and-updated state, their
        bookkeeping still that of ``state`` (``_manage`` advances it).
        """
        cfg = self.config
        x, P = kalman.predict(state.x, state.P, dt, cfg.accel_std_mps2)
        assigned = np.full(len(state), -1, np.intp)
        if z.shape[0]:
            z_pred, H = kalman.measure(x)
            g = kalman.gate(z, z_pred, P, H, self.noise_std)
            cost = np.minimum(g.d2 - np.where(g.has_vr, self.gate3, self.gate2), 0.0)
            self._assign_gnn(cost, state.status == TRACK_TENTATIVE, assigned, free)
            rows = np.nonzero(assigned >= 0)[0]
            if rows.size:
                cols = assigned[rows]
                x[rows], P[rows] = kalman.update_pairs(
                    x[rows], P[rows], g.nu[rows, cols], g.pht[rows], g.pair_inverse(rows, cols)
                )
        return _Tracks(state.ids, state.status, x, P, state.hits, state.age, state.misses, assigned)

    @staticmethod
    def _assign_gnn(
        cost: NDArray[np.float64],
        tentative: NDArray[np.bool_],
        assigned: NDArray[np.intp],
        free: NDArray[np.bool_],
    ) -> None:
        """GNN on ``cost`` (tracks x targets), established tracks first: fills ``assigned``
        (the target of each track, -1 none) and clears ``free`` of the targets taken."""
        if not tentative.any():
            r, c = _assign(cost)
            assigned[r], free[c] = c, False
            return
        est, tent = np.nonzero(~tentative)[0], np.nonzero(tentative)[0]
        r, c = _assign(cost[est])
        assigned[est[r]], free[c] = c, False
        left = np.nonzero(free)[0]
        r, c = _assign(cost[tent][:, left])
        assigned[tent[r]], free[left[c]] = left[c], False

    def _manage(self, tr: _Tracks, counts: NDArray[np.bool_]) -> _Tracks:
        """M-of-N confirmation, coasting, deletion of this cycle's hits and misses
        (``counts``: :meth:`_counts` of the cycle's targets)."""
        cfg = self.config
        hit = tr.assigned >= 0
        hits = tr.hits + counts[tr.assigned]
        age = tr.age + 1
        misses = np.where(hit, 0, tr.misses + 1)
        tent = tr.status == TRACK_TENTATIVE
        confirm = tent & (hits >= cfg.confirm_hits)
        status = np.where(
            tent,
            np.where(confirm, TRACK_CONFIRMED, TRACK_TENTATIVE),
            np.where(hit, TRACK_CONFIRMED, TRACK_COASTING),
        )
        hopeless = (
            tent & ~confirm & (hits + np.maximum(cfg.confirm_window - age, 0) < cfg.confirm_hits)
        )
        lost = ~tent & (misses > cfg.max_coast_cycles)
        out = _Tracks(tr.ids, status, tr.x, tr.P, hits, age, misses, tr.assigned)
        drop = hopeless | lost
        return out.take(~drop) if drop.any() else out

    def _births(
        self,
        tr: _Tracks,
        z: NDArray[np.float64],
        born: NDArray[np.intp],
        next_id: int,
        counts: NDArray[np.bool_],
    ) -> tuple[_Tracks, int]:
        """A tentative track for every target left over; the next free id."""
        nb = born.size
        if not nb:
            return tr, next_id
        cfg = self.config
        xb, pb = kalman.initial_state(z[born], self.noise_std, cfg.initial_velocity_std_mps)
        hits = counts[born].astype(np.int64)
        status = np.full(nb, TRACK_TENTATIVE, np.int64)
        if cfg.confirm_hits == 1:
            status = np.where(hits >= 1, TRACK_CONFIRMED, TRACK_TENTATIVE)
        new = _Tracks(
            np.arange(next_id, next_id + nb, dtype=np.int64),
            status,
            xb,
            pb,
            hits,
            np.ones(nb, np.int64),
            np.zeros(nb, np.int64),
            born,
        )
        return tr.concat(new), next_id + nb

    def _counts(self, z: NDArray[np.float64]) -> NDArray[np.bool_]:
        """``(D + 1,)``: whether each target counts as a hit toward confirmation, and
        False last (for "no target", index -1).

        With ``confirm_needs_velocity`` and a radar that measures radial
        velocity, only a target with one does: a noise peak, and the trail a
        moving object leaves in the time-averaged covariances, have a lag
        product below the velocity stage's noise threshold (NaN).
        """
        out = np.zeros(z.shape[0] + 1, dtype=bool)
        if self.config.confirm_needs_velocity and self.velocity_measured:
            np.isfinite(z[:, 2], out=out[:-1])
        else:
            out[:-1] = True
        return out


def _track_lists(
    states: list[TrackerState],
    assigned: list[NDArray[np.intp]],
    cycles: list[int],
    times: NDArray[np.float64],
) -> list[TrackList]:
    """The track list of each cycle of a block from the states after it (one pass over
    the block's tracks; each list's arrays are read-only views)."""
    sizes = [len(st) for st in states]
    if not sum(sizes):
        return [TrackList.empty() for _ in states]
    x = np.concatenate([st.x for st in states])
    rng, az, vr = kalman.polar(x)
    cols = {
        "cycle": np.repeat(np.asarray(cycles, dtype=np.int64), sizes),
        "time": np.repeat(times, sizes),
        "track_id": np.concatenate([st.ids for st in states]),
        "status": np.concatenate([st.status for st in states]),
        "x": x[:, 0],
        "y": x[:, 1],
        "vx": x[:, 2],
        "vy": x[:, 3],
        "range": rng,
        "azimuth": np.degrees(az),
        "radial_velocity": vr,
        "target_index": np.concatenate(assigned).astype(np.int64),
    }
    for a in (x, *cols.values()):
        a.flags.writeable = False
    ends = np.cumsum(sizes).tolist()
    return [
        TrackList(**{k: v[lo:hi] for k, v in cols.items()})
        for lo, hi in zip([0, *ends[:-1]], ends, strict=True)
    ]
