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

Cost: with a few dozen tracks and targets the arrays are tiny and the stage's
time is the number of NumPy calls per cycle (each about a microsecond), not
their size. So everything that depends only on the targets (their measurement
vectors, gates, hit flags and the state a track born from each would get) is
computed once per block (:meth:`Tracker._targets`), the tracks are stacked in
two arrays so that keeping, dropping and appending them are two calls, the
prediction is one matrix product and ``S^-1`` is in closed form
(:func:`radarcli.dsp.kalman.inverse_sym3`).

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
from numpy.typing import NDArray

from radarcli.dsp import kalman
from radarcli.errors import ConfigError
from radarcli.pipeline_config import TrackingConfig
from radarcli.products import (
    TRACK_COASTING,
    TRACK_CONFIRMED,
    TRACK_FIELDS,
    TRACK_TENTATIVE,
    TargetList,
    TrackList,
)


def _frozen(a: NDArray[Any]) -> NDArray[Any]:
    a.flags.writeable = False
    return a


#: Columns of :attr:`TrackerState.book`.
ID, STATUS, HITS, AGE, MISSES = range(5)


@dataclass(frozen=True)
class TrackerState:
    """The tracks carried from cycle to cycle, ordered by increasing id.

    For T tracks: ``kinematics`` (T, 20) float64, each track's state
    ``[x, y, vx, vy]`` (m, m/s) followed by its covariance ``P`` row-major
    (:func:`radarcli.dsp.kalman.stack`); ``book`` (T, 5) int64, its columns
    :data:`ID`, :data:`STATUS` (0 tentative, 1 confirmed, 2 coasting),
    :data:`HITS` (hits since birth: a tentative track lives at most N cycles,
    so this is its M-of-N count), :data:`AGE` (cycles since birth, 1 in the
    birth cycle) and :data:`MISSES` (consecutive misses). The properties
    ``ids``, ``status``, ``x``, ``P``, ``hits``, ``age``, ``misses`` are views of
    them; :meth:`of_tracks` builds a state from those arrays.
    ``next_id``: the id the next new track gets; ``cycles``: cycles processed;
    ``time_s``: time of the last cycle (NaN before the first); ``period_s``:
    its ``dt`` (NaN when unknown). Arrays are read-only.

    Why two stacked arrays and not one per quantity: a cycle's bookkeeping
    (keeping, dropping and appending tracks) is then two array operations, not
    seven, and the prediction one matrix product (the tracker's cost is the
    number of NumPy calls per cycle, not their size).
    """

    kinematics: NDArray[np.float64] = field(
        default_factory=lambda: _frozen(np.zeros((0, kalman.STACKED)))
    )
    book: NDArray[np.int64] = field(default_factory=lambda: _frozen(np.zeros((0, 5), np.int64)))
    next_id: int = 0
    cycles: int = 0
    time_s: float = math.nan
    period_s: float = math.nan

    @classmethod
    def of_tracks(
        cls,
        *,
        ids: Any,
        status: Any,
        x: Any,
        P: Any,
        hits: Any,
        age: Any,
        misses: Any,
        **scalars: Any,
    ) -> TrackerState:
        """A state from per-track arrays (shapes as the properties) and the scalar fields."""
        kin = kalman.stack(np.asarray(x, np.float64), np.asarray(P, np.float64))
        book = np.stack([np.asarray(a, np.int64) for a in (ids, status, hits, age, misses)], 1)
        return cls(_frozen(kin), _frozen(book), **scalars)

    def __len__(self) -> int:
        return int(self.book.shape[0])

    @property
    def ids(self) -> NDArray[np.int64]:
        return self.book[:, ID]

    @property
    def status(self) -> NDArray[np.int64]:
        return self.book[:, STATUS]

    @property
    def hits(self) -> NDArray[np.int64]:
        return self.book[:, HITS]

    @property
    def age(self) -> NDArray[np.int64]:
        return self.book[:, AGE]

    @property
    def misses(self) -> NDArray[np.int64]:
        return self.book[:, MISSES]

    @property
    def x(self) -> NDArray[np.float64]:
        return kalman.unstack(self.kinematics)[0]

    @property
    def P(self) -> NDArray[np.float64]:
        return kalman.unstack(self.kinematics)[1]


def _assign(cost: NDArray[np.float64]) -> tuple[NDArray[np.intp], NDArray[np.intp]]:
    """Rows and columns of the pairs with negative cost in the optimal assignment
    (none to find when no cost is negative: no pair is inside a gate)."""
    if not np.count_nonzero(cost):  # costs are <= 0
        e = np.zeros(0, np.intp)
        return e, e
    rows, cols = scipy.optimize.linear_sum_assignment(cost)
    keep = (cost[rows, cols] < 0).nonzero()[0]
    return rows.take(keep), cols.take(keep)


@dataclass(frozen=True)
class _Targets:
    """What the tracker needs of one cycle's D targets, computed once per block.

    ``z`` (D, 3) ``[range m, azimuth rad, radial velocity m/s or NaN]``;
    ``has_vr`` (D,); ``gates`` (D,): each target's gate (chi-square quantile of
    3 or 2 degrees of freedom); ``counts`` (D + 1,): whether each counts as a
    hit toward confirmation, False last (for "no target", index -1);
    ``born`` (D, 20) and ``born_book`` (D, 5): the stacked state and
    bookkeeping of a track started by each (its id still to set); ``free``
    (D,) all True, for the tracker to clear the targets it assigns.
    """

    z: NDArray[np.float64]
    has_vr: NDArray[np.bool_]
    gates: NDArray[np.float64]
    counts: NDArray[np.bool_]
    born: NDArray[np.float64]
    born_book: NDArray[np.int64]
    free: NDArray[np.bool_]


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
        self.noise_cov = np.diag(self.noise_std**2)
        p = config.gate_probability
        self.gate3 = kalman.gate_threshold(p, 3)
        self.gate2 = kalman.gate_threshold(p, 2)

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
        per_cycle = self._targets(target_lists) if self.config.tracker != "none" else None
        for j in range(len(target_lists)):
            reset = bool(resets[j]) if resets is not None else False
            cycles.append(int(indices[j]) if indices is not None else state.cycles)
            if per_cycle is None:
                a, state = _NO_TRACKS, _untracked(state, float(times[j]))
            else:
                a, state = self._step(per_cycle[j], float(times[j]), state, reset)
            assigned.append(a)
            states.append(state)
        return _track_lists(states, assigned, cycles, times), states

    def _targets(self, target_lists: Sequence[TargetList]) -> list[_Targets]:
        """Each cycle's :class:`_Targets`, computed for the whole block at once (views)."""
        sizes = [len(t) for t in target_lists]
        z = np.empty((sum(sizes), 3))
        for col, name in enumerate(("range", "azimuth", "radial_velocity")):
            if z.shape[0]:
                np.concatenate([getattr(t, name) for t in target_lists], out=z[:, col])
        np.radians(z[:, 1], out=z[:, 1])
        has_vr = np.isfinite(z[:, 2])
        gates = np.where(has_vr, self.gate3, self.gate2)
        counts = self._counts(has_vr)
        # one False after each cycle's targets, for "no target" (index -1) of that cycle
        ends = np.cumsum(sizes)
        padded = np.insert(counts, ends, False)
        xb, pb = kalman.initial_state(z, self.noise_std, self.config.initial_velocity_std_mps)
        born_book = np.zeros((z.shape[0], 5), np.int64)
        born_book[:, HITS] = counts
        born_book[:, AGE] = 1
        born_book[:, STATUS] = (
            np.where(counts, TRACK_CONFIRMED, TRACK_TENTATIVE)
            if self.config.confirm_hits == 1
            else TRACK_TENTATIVE
        )
        born = kalman.stack(xb, pb)
        free = np.ones(z.shape[0], bool)
        out = []
        for j, (lo, hi) in enumerate(zip(ends - sizes, ends, strict=True)):
            out.append(
                _Targets(
                    z[lo:hi],
                    has_vr[lo:hi],
                    gates[lo:hi],
                    padded[lo + j : hi + j + 1],
                    born[lo:hi],
                    born_book[lo:hi],
                    free[lo:hi],
                )
            )
        return out

    def _step(
        self, targets: _Targets, t: float, state: TrackerState, reset: bool
    ) -> tuple[NDArray[np.intp], TrackerState]:
        """One cycle: each resulting track's target (-1 none) and the new state."""
        cfg = self.config
        dt = t - state.time_s
        restart = (
            reset
            or not dt > 0
            or (math.isfinite(state.period_s) and dt > cfg.max_gap_periods * state.period_s)
        )
        free = targets.free
        if restart or not len(state):
            kin, book, assigned = _EMPTY_KIN, _EMPTY_BOOK, _NO_TRACKS
        else:
            tentative = state.book[:, STATUS] == TRACK_TENTATIVE
            kin, assigned = self._associate(state, targets, dt, free, tentative)
            kin, book, assigned = self._manage(kin, state.book, assigned, targets.counts, tentative)
        born = free.nonzero()[0]
        if born.size:
            new_book = targets.born_book.take(born, axis=0)
            new_book[:, ID] = np.arange(state.next_id, state.next_id + born.size)
            kin = np.concatenate([kin, targets.born.take(born, axis=0)])
            book = np.concatenate([book, new_book])
            assigned = np.concatenate([assigned, born])
        new = TrackerState(
            _frozen(kin),
            _frozen(book),
            next_id=state.next_id + born.size,
            cycles=state.cycles + 1,
            time_s=t,
            period_s=dt if math.isfinite(dt) and dt > 0 else math.nan,
        )
        return assigned, new

    def _associate(
        self,
        state: TrackerState,
        targets: _Targets,
        dt: float,
        free: NDArray[np.bool_],
        tentative: NDArray[np.bool_],
    ) -> tuple[NDArray[np.float64], NDArray[np.intp]]:
        """Predict, gate, assign (GNN) and update; ``free`` loses the targets taken
        (``tentative``: which tracks of ``state`` are).

        Returns the stacked tracks predicted and updated, and each one's target (-1 none).
        """
        kin = kalman.predict_stacked(state.kinematics, dt, self.config.accel_std_mps2)
        assigned = np.empty(len(state), np.intp)
        assigned.fill(-1)
        if not targets.z.shape[0]:
            return kin, assigned
        x, P = kalman.unstack(kin)
        z_pred, H = kalman.measure(x)
        g = kalman.gate(targets.z, z_pred, P, H, self.noise_std, targets.has_vr, self.noise_cov)
        cost = g.d2  # in place: the distances are not needed after
        cost -= targets.gates
        np.minimum(cost, 0.0, out=cost)
        self._assign_gnn(cost, tentative, assigned, free)
        rows = (assigned >= 0).nonzero()[0]
        if rows.size:
            cols = assigned.take(rows)
            nu, s_inv = g.pair_innovations(rows, cols), g.pair_inverse(rows, cols)
            kin[rows] = kalman.update_stacked(
                kin.take(rows, axis=0), nu, g.pht.take(rows, axis=0), s_inv
            )
        return kin, assigned

    @staticmethod
    def _assign_gnn(
        cost: NDArray[np.float64],
        tentative: NDArray[np.bool_],
        assigned: NDArray[np.intp],
        free: NDArray[np.bool_],
    ) -> None:
        """GNN on ``cost`` (tracks x targets), established tracks first: fills ``assigned``
        (the target of each track, -1 none) and clears ``free`` of the targets taken."""
        if not np.count_nonzero(tentative):
            r, c = _assign(cost)
            assigned[r], free[c] = c, False
            return
        est, tent = (~tentative).nonzero()[0], tentative.nonzero()[0]
        r, c = _assign(cost.take(est, axis=0))
        assigned[est[r]], free[c] = c, False
        rest = cost.take(tent, axis=0)
        rest *= free  # taken: 0, no better than no target (the pairs kept are < 0)
        r, c = _assign(rest)
        assigned[tent[r]], free[c] = c, False

    def _manage(
        self,
        kin: NDArray[np.float64],
        book: NDArray[np.int64],
        assigned: NDArray[np.intp],
        counts: NDArray[np.bool_],
        tent: NDArray[np.bool_],
    ) -> tuple[NDArray[np.float64], NDArray[np.int64], NDArray[np.intp]]:
        """M-of-N confirmation, coasting, deletion of this cycle's hits and misses
        (``counts``: :attr:`_Targets.counts`; ``tent``: which tracks are tentative);
        the tracks kept and their targets."""
        cfg = self.config
        hit = assigned >= 0
        out = book + _NEXT_CYCLE  # age + 1, misses + 1
        hits, age, misses = out[:, HITS], out[:, AGE], out[:, MISSES]
        hits += counts.take(assigned)
        misses[hit] = 0
        # tentative: confirmed once M hits (0 -> 1); established: confirmed on a hit, else
        # coasting (1 or 2 = 2 - hit); see the status values' check below the class
        out[:, STATUS] = np.where(tent, hits >= cfg.confirm_hits, 2 - hit)
        # a tentative track that cannot reach M hits in its first N cycles, a confirmed
        # one that missed more than max_coast_cycles (a confirmed track has >= M hits)
        drop = np.where(
            tent,
            hits + np.maximum(cfg.confirm_window - age, 0) < cfg.confirm_hits,
            misses > cfg.max_coast_cycles,
        )
        if not np.count_nonzero(drop):
            return kin, out, assigned
        keep = (~drop).nonzero()[0]
        return kin.take(keep, axis=0), out.take(keep, axis=0), assigned.take(keep)

    def _counts(self, has_vr: NDArray[np.bool_]) -> NDArray[np.bool_]:
        """Whether each target counts as a hit toward confirmation.

        With ``confirm_needs_velocity`` and a radar that measures radial
        velocity, only a target with one does: a noise peak, and the trail a
        moving object leaves in the time-averaged covariances, have a lag
        product below the velocity stage's noise threshold (NaN).
        """
        if self.config.confirm_needs_velocity and self.velocity_measured:
            return has_vr
        return np.ones_like(has_vr)


# _manage computes the new status arithmetically from these values.
assert (TRACK_TENTATIVE, TRACK_CONFIRMED, TRACK_COASTING) == (0, 1, 2)
#: Added to every track's bookkeeping each cycle (age and misses; a hit resets misses).
_NEXT_CYCLE = _frozen(np.array([0, 0, 0, 1, 1], np.int64))
_NO_TRACKS = _frozen(np.zeros(0, np.intp))
_EMPTY_KIN = _frozen(np.zeros((0, kalman.STACKED)))
_EMPTY_BOOK = _frozen(np.zeros((0, 5), np.int64))


def _untracked(state: TrackerState, t: float) -> TrackerState:
    """The state after a cycle with ``tracker = "none"``: counters and time only."""
    dt = t - state.time_s
    return TrackerState(cycles=state.cycles + 1, time_s=t, period_s=dt)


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
    x = np.concatenate([st.kinematics[:, :4] for st in states])
    book = np.concatenate([st.book for st in states])
    rng, az, vr = kalman.polar(x)
    cols = {
        "cycle": np.repeat(np.asarray(cycles, dtype=np.int64), sizes),
        "time": np.repeat(times, sizes),
        "track_id": book[:, ID],
        "status": book[:, STATUS],
        "x": x[:, 0],
        "y": x[:, 1],
        "vx": x[:, 2],
        "vy": x[:, 3],
        "range": rng,
        "azimuth": np.degrees(az),
        "radial_velocity": vr,
        "target_index": np.concatenate(assigned).astype(np.int64),
    }
    for a in (x, book, *cols.values()):
        a.flags.writeable = False
    ends = np.cumsum(sizes).tolist()
    columns = [cols[name] for name in TRACK_FIELDS]
    return [
        TrackList(*(c[lo:hi] for c in columns))
        for lo, hi in zip([0, *ends[:-1]], ends, strict=True)
    ]
