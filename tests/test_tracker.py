"""The tracking stage: ids through crossings and misses, no tracks on noise, explicit state."""

from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from numpy.typing import ArrayLike

from radarcli.dsp import kalman
from radarcli.errors import ConfigError
from radarcli.products import (
    TRACK_COASTING,
    TRACK_CONFIRMED,
    TRACK_FIELDS,
    TRACK_TENTATIVE,
    TargetList,
    TrackList,
)
from radarcli.tracker import Tracker, TrackerState, TrackingConfig

DT = 0.05  # s, the built-in scenes' cycle period (about 49 ms)
CFG = TrackingConfig()


def targets(r: ArrayLike, az_deg: ArrayLike, vr: ArrayLike) -> TargetList:
    """A TargetList with the fields the tracker reads (range, azimuth, radial velocity)."""
    ra, aa, va = (np.asarray(v, np.float64) for v in (r, az_deg, vr))
    n = ra.size
    i, f = np.zeros(n, np.int64), np.zeros(n)
    th = np.radians(aa)
    return TargetList(i, f, ra, aa, ra * np.cos(th), ra * np.sin(th), f, f, va, i + 1, i - 1)


def observe(states: np.ndarray, rng: np.random.Generator, cfg: TrackingConfig = CFG) -> TargetList:
    """Noisy targets of objects ``states`` (n, 4) with the configuration's noise."""
    x, y, vx, vy = states.T
    r = np.hypot(x, y)
    az = np.degrees(np.arctan2(y, x))
    vr = (x * vx + y * vy) / r
    n = r.size
    return targets(
        r + cfg.range_std_m * rng.standard_normal(n),
        az + cfg.azimuth_std_deg * rng.standard_normal(n),
        vr + cfg.radial_velocity_std_mps * rng.standard_normal(n),
    )


def ids_of(results: list[TrackList], obj: int, order: list[np.ndarray]) -> list[int]:
    """Confirmed track id holding object ``obj`` in each cycle (-1 when none).

    ``order[k]``: object index of each target of cycle k.
    """
    out = []
    for res, o in zip(results, order, strict=True):
        hit = [
            int(tid)
            for tid, st, ti in zip(res.track_id, res.status, res.target_index, strict=True)
            if ti >= 0 and o[ti] == obj and st == TRACK_CONFIRMED
        ]
        out.append(hit[0] if hit else -1)
    return out


def test_crossing_targets_keep_their_ids() -> None:
    """Two cars cross at the same point and time at different speeds (vr -1 and +1 m/s there)."""
    rng = np.random.default_rng(5)
    v = np.array([[-1.0, -3.0], [1.0, 2.0]])  # m/s
    cycles = 80
    t_cross = 40 * DT
    lists, order, times = [], [], []
    for k in range(cycles):
        t = k * DT
        pos = np.array([40.0, 0.0]) + v * (t - t_cross)
        perm = rng.permutation(2)  # target order must not matter
        lists.append(observe(np.hstack([pos, v])[perm], rng))
        order.append(perm)
        times.append(t)
    res, _ = Tracker(CFG).step_block(lists, times, TrackerState())
    a, b = ids_of(res, 0, order), ids_of(res, 1, order)
    # confirmed after M cycles, then one id each, every cycle, through the crossing
    m = CFG.confirm_hits
    assert a[: m - 1] == b[: m - 1] == [-1] * (m - 1)
    assert len(set(a[m - 1 :])) == 1 and -1 not in a[m - 1 :]
    assert len(set(b[m - 1 :])) == 1 and -1 not in b[m - 1 :]
    assert a[m - 1] != b[m - 1]
    # and the velocities are the truth's within a few tenths of a m/s once converged
    last = res[-1]
    for obj, tid in ((0, a[-1]), (1, b[-1])):
        j = int(np.flatnonzero(last.track_id == tid)[0])
        assert math.hypot(last.vx[j] - v[obj, 0], last.vy[j] - v[obj, 1]) < 0.5


def _one_target_with_gap(gap_start: int, gap: int, cycles: int = 40) -> list[TrackList]:
    rng = np.random.default_rng(9)
    s = np.array([[30.0, 2.0, -2.0, 0.3]])
    lists, times = [], []
    for k in range(cycles):
        truth = s.copy()
        truth[:, :2] += s[:, 2:] * k * DT
        missing = gap_start <= k < gap_start + gap
        lists.append(targets([], [], []) if missing else observe(truth, rng))
        times.append(k * DT)
    res, _ = Tracker(CFG).step_block(lists, times, TrackerState())
    return res


@pytest.mark.parametrize("gap", range(1, CFG.max_coast_cycles + 1))
def test_missed_cycles_up_to_max_coast_keep_the_id(gap: int) -> None:
    res = _one_target_with_gap(15, gap)
    for k in range(15, 15 + gap):
        assert res[k].track_id.tolist() == [0]
        assert res[k].status.tolist() == [TRACK_COASTING]
        assert res[k].target_index.tolist() == [-1]
    assert all(r.track_id.tolist() == [0] for r in res)
    assert res[15 + gap].status.tolist() == [TRACK_CONFIRMED]


def test_longer_miss_deletes_and_a_new_id_comes_back() -> None:
    gap = CFG.max_coast_cycles + 1
    res = _one_target_with_gap(15, gap)
    assert res[15 + gap - 2].track_id.tolist() == [0]  # still coasting
    assert len(res[15 + gap - 1]) == 0  # deleted
    back = res[15 + gap]
    assert back.track_id.tolist() == [1] and back.status.tolist() == [TRACK_TENTATIVE]
    assert res[15 + gap + CFG.confirm_hits - 1].status.tolist() == [TRACK_CONFIRMED]
    assert res[-1].track_id.tolist() == [1]


def test_status_sequence_and_ids_never_reused() -> None:
    m = CFG.confirm_hits
    res = _one_target_with_gap(100, 0, cycles=m + 2)
    assert [r.status.tolist() for r in res] == [[0]] * (m - 1) + [[1]] * 3
    assert [r.target_index.tolist() for r in res] == [[0]] * (m + 2)


@pytest.mark.parametrize("with_vr", [True, False])
def test_noise_alone_gives_no_confirmed_track(with_vr: bool) -> None:
    """5 uniform false targets per cycle (range 1-150 m, +-60 deg, +-30 m/s) over 200 cycles."""
    rng = np.random.default_rng(21)
    lists, times = [], []
    for k in range(200):
        n = 5
        vr = rng.uniform(-30, 30, n) if with_vr else np.full(n, np.nan)
        lists.append(targets(rng.uniform(1, 150, n), rng.uniform(-60, 60, n), vr))
        times.append(k * DT)
    res, states = Tracker(CFG).step_block(lists, times, TrackerState())
    assert sum(int(np.sum(r.status != TRACK_TENTATIVE)) for r in res) == 0
    assert states[-1].next_id >= 0.9 * 5 * 200  # nearly every false target starts a track...
    assert max(len(r) for r in res) <= 5 * CFG.confirm_window  # ...that dies within N cycles


def _scene(seed: int, cycles: int = 60) -> tuple[list[TargetList], np.ndarray]:
    """Three objects, missed detections, false targets, some unknown radial velocities."""
    rng = np.random.default_rng(seed)
    s = np.array([[50.0, 0.0, -1.0, 0.0], [52.0, -3.5, 1.5, 0.2], [20.0, 6.0, -8.0, 0.0]])
    lists = []
    for k in range(cycles):
        truth = s.copy()
        truth[:, :2] += s[:, 2:] * k * DT
        tl = observe(truth[rng.random(3) < 0.85], rng)
        nf = int(rng.integers(0, 3))
        vr = np.where(rng.random(len(tl)) < 0.2, np.nan, tl.radial_velocity)
        lists.append(
            targets(
                np.concatenate([tl.range, rng.uniform(1, 150, nf)]),
                np.concatenate([tl.azimuth, rng.uniform(-60, 60, nf)]),
                np.concatenate([vr, rng.uniform(-30, 30, nf)]),
            )
        )
    times = DT * np.arange(cycles) + 0.002 * rng.standard_normal(cycles)  # jittered periods
    return lists, times


def _same(a: TrackList, b: TrackList) -> bool:
    return all(np.array_equal(getattr(a, f), getattr(b, f), equal_nan=True) for f in TRACK_FIELDS)


def _same_state(a: TrackerState, b: TrackerState) -> bool:
    for f in fields(TrackerState):
        va, vb = getattr(a, f.name), getattr(b, f.name)
        if isinstance(va, np.ndarray):
            if not np.array_equal(va, vb):
                return False
        elif not (va == vb or (math.isnan(va) and math.isnan(vb))):
            return False
    return True


def test_split_in_two_equals_whole_and_cycle_by_cycle() -> None:
    lists, times = _scene(2)
    tracker = Tracker(CFG)
    whole, ws = tracker.step_block(lists, times, TrackerState())
    assert any(np.any(r.status == TRACK_CONFIRMED) for r in whole)
    cut = 23
    first, fs = tracker.step_block(lists[:cut], times[:cut], TrackerState())
    second, ss = tracker.step_block(lists[cut:], times[cut:], fs[-1])
    assert all(_same(a, b) for a, b in zip(whole, first + second, strict=True))
    assert all(_same_state(a, b) for a, b in zip(ws, fs + ss, strict=True))
    state = TrackerState()
    for k in range(len(lists)):
        (one,), (state,) = tracker.step_block(lists[k : k + 1], times[k : k + 1], state)
        assert _same(one, whole[k])
        assert _same_state(state, ws[k])


def test_three_objects_are_tracked_with_their_velocities() -> None:
    lists, times = _scene(4, cycles=100)
    res, _ = Tracker(CFG).step_block(lists, times, TrackerState())
    last = res[-1]
    conf = last.status != TRACK_TENTATIVE
    assert int(conf.sum()) == 3
    truth_v = np.array([[-1.0, 0.0], [1.5, 0.2], [-8.0, 0.0]])
    v = np.stack([last.vx[conf], last.vy[conf]], 1)
    for tv in truth_v:
        assert np.min(np.hypot(*(v - tv).T)) < 0.5
    np.testing.assert_allclose(np.hypot(last.x, last.y), last.range)
    np.testing.assert_allclose(np.degrees(np.arctan2(last.y, last.x)), last.azimuth)


def test_gap_and_reset_restart_the_tracks() -> None:
    rng = np.random.default_rng(1)
    s = np.array([[30.0, 0.0, 0.0, 0.0]])
    lists = [observe(s, rng) for _ in range(12)]
    times = [*(DT * np.arange(10)), 15 * DT, 16 * DT]  # gap of 6 periods
    res, _ = Tracker(CFG).step_block(lists, times, TrackerState())
    assert res[9].track_id.tolist() == [0] and res[9].status.tolist() == [TRACK_CONFIRMED]
    assert res[10].track_id.tolist() == [1] and res[10].status.tolist() == [TRACK_TENTATIVE]
    # a gap of 4 periods coasts through (predicts over dt = 4 periods)
    times = [*(DT * np.arange(10)), 13 * DT, 14 * DT]
    res, _ = Tracker(CFG).step_block(lists, times, TrackerState())
    assert res[11].track_id.tolist() == [0]
    # the caller's reset flag
    resets = [False] * 12
    resets[6] = True
    res, _ = Tracker(CFG).step_block(lists, DT * np.arange(12), TrackerState(), resets)
    assert res[5].track_id.tolist() == [0] and res[6].track_id.tolist() == [1]
    # time going backwards
    res, _ = Tracker(CFG).step_block(lists[:4], [0.0, DT, 2 * DT, DT], TrackerState())
    assert res[3].track_id.tolist() == [1]


def test_tracker_none_gives_no_tracks() -> None:
    lists, times = _scene(3, cycles=10)
    res, states = Tracker(TrackingConfig(tracker="none")).step_block(lists, times, TrackerState())
    assert all(len(r) == 0 for r in res)
    assert states[-1].cycles == 10 and len(states[-1]) == 0


def test_times_must_match_the_lists() -> None:
    with pytest.raises(ConfigError, match="times_s"):
        Tracker(CFG).step_block([targets([], [], [])], [0.0, 1.0], TrackerState())


@pytest.mark.parametrize(
    ("key", "value"),
    [
        ("tracker", "jpda"),
        ("confirm_hits", 7),
        ("confirm_hits", 0),
        ("confirm_window", 0),
        ("confirm_hits", 2.5),
        ("max_coast_cycles", -1),
        ("gate_probability", 1.0),
        ("gate_probability", 0.0),
        ("accel_std_mps2", -1.0),
        ("range_std_m", -0.1),
        ("azimuth_std_deg", 0.0),
        ("radial_velocity_std_mps", math.nan),
        ("initial_velocity_std_mps", math.inf),
        ("max_gap_periods", 1.0),
    ],
)
def test_bad_config_names_the_key(key: str, value: object) -> None:
    with pytest.raises(ConfigError, match=f"tracking: {key} = {value!r} is invalid") as err:
        TrackingConfig(**{key: value})  # type: ignore[arg-type]
    assert "\n" not in str(err.value)


def test_config_validate_names_the_source() -> None:
    cfg = TrackingConfig()
    object.__setattr__(cfg, "confirm_hits", 9)  # as a TOML loader would validate it
    with pytest.raises(ConfigError, match=r"^my\.toml: tracking: confirm_hits = 9 is invalid"):
        cfg.validate("my.toml")


def test_gnn_assignments_match_stone_soup() -> None:
    """The same GNN decisions as Stone Soup's EKF + GNNWith2DAssignment on a fixed case.

    Tracks 0 and 1 are 1 m apart at 40 m; target 0 is nearer to track 1 but
    the global optimum gives it to track 0 (greedy nearest neighbour would
    not); track 2 takes target 3, track 3 has nothing in its gate, target 2 is
    clutter. Stone Soup gets its own prediction (continuous white-noise
    ConstantVelocity with the same velocity variance per step), Jacobian and
    assignment; the cost is the same squared Mahalanobis distance with the
    chi-square gate as missed distance.
    """
    pytest.importorskip("stonesoup")
    from datetime import datetime, timedelta

    from stonesoup.dataassociator.neighbour import GNNWith2DAssignment
    from stonesoup.hypothesiser.distance import DistanceHypothesiser
    from stonesoup.measures import SquaredMahalanobis
    from stonesoup.models.measurement.nonlinear import CartesianToBearingRangeRate2D
    from stonesoup.models.transition.linear import (
        CombinedLinearGaussianTransitionModel,
        ConstantVelocity,
    )
    from stonesoup.predictor.kalman import ExtendedKalmanPredictor
    from stonesoup.types.angle import Bearing
    from stonesoup.types.array import CovarianceMatrix, StateVector
    from stonesoup.types.detection import Detection
    from stonesoup.types.state import GaussianState
    from stonesoup.types.track import Track
    from stonesoup.updater.kalman import ExtendedKalmanUpdater

    x0 = np.array(
        [[40.0, 0.0, -1.0, 0.0], [40.0, 1.0, -1.0, 0.0], [60.0, -5.0, 2.0, 0.0], [20, 8, 0, 0]]
    )
    p0 = np.tile(np.diag([0.25, 0.25, 0.5, 0.5]), (4, 1, 1))
    tr = Tracker(CFG)
    state = TrackerState.of_tracks(
        ids=np.arange(4),
        status=np.full(4, TRACK_CONFIRMED),
        x=x0,
        P=p0,
        hits=np.full(4, 6),
        age=np.full(4, 10),
        misses=np.zeros(4, np.int64),
        next_id=4,
        cycles=10,
        time_s=0.0,
        period_s=DT,
    )
    xy = np.array([[39.95, 0.6], [39.95, 1.7], [80.0, 10.0], [60.2, -5.1]])
    r = np.hypot(xy[:, 0], xy[:, 1])
    az = np.degrees(np.arctan2(xy[:, 1], xy[:, 0]))
    vr = np.array([-1.0, -1.0, 3.0, 1.9])
    (ours,), _ = tr.step_block([targets(r, az, vr)], [DT], state)
    ours_pairs = dict(zip(ours.track_id[:4].tolist(), ours.target_index[:4].tolist(), strict=True))
    assert ours_pairs == {0: 0, 1: 1, 2: 3, 3: -1}

    t0 = datetime(2026, 1, 1)
    t1 = t0 + timedelta(seconds=DT)
    q = CFG.accel_std_mps2**2 * DT  # velocity variance q dt = accel^2 dt^2, as ours
    motion = CombinedLinearGaussianTransitionModel([ConstantVelocity(q), ConstantVelocity(q)])
    sigma = tr.noise_std
    meas = CartesianToBearingRangeRate2D(
        ndim_state=4,
        mapping=(0, 2),
        velocity_mapping=(1, 3),
        noise_covar=CovarianceMatrix(np.diag([sigma[1] ** 2, sigma[0] ** 2, sigma[2] ** 2])),
    )
    perm = [0, 2, 1, 3]  # ours [x, y, vx, vy] -> Stone Soup [x, vx, y, vy]
    tracks = [
        Track([GaussianState(StateVector(x0[i, perm]), CovarianceMatrix(p0[i][perm][:, perm]), t0)])
        for i in range(4)
    ]
    dets = [
        Detection(
            StateVector([Bearing(math.radians(az[j])), r[j], vr[j]]),
            timestamp=t1,
            measurement_model=meas,
        )
        for j in range(4)
    ]
    hyp = DistanceHypothesiser(
        ExtendedKalmanPredictor(motion),
        ExtendedKalmanUpdater(meas),
        SquaredMahalanobis(),
        missed_distance=tr.gate3,
    )
    assoc = GNNWith2DAssignment(hyp).associate(set(tracks), set(dets), t1)
    theirs = {
        i: (dets.index(assoc[t].measurement) if assoc[t] else -1) for i, t in enumerate(tracks)
    }
    assert theirs == ours_pairs
    # and the same distances: ours from radarcli.dsp.kalman, Stone Soup's of its hypotheses
    xp, pp = kalman.predict(x0, p0, DT, CFG.accel_std_mps2)
    zp, h = kalman.measure(xp)
    z = np.stack([r, np.radians(az), vr], 1)
    d2 = kalman.gate_distances(z, zp, kalman.innovation_covariance(pp, h, sigma))
    for i, t in enumerate(tracks):
        if assoc[t]:
            assert assoc[t].distance == pytest.approx(d2[i, theirs[i]], rel=0.02)
    # greedy nearest neighbour would give target 0 to track 1 (0.54 < 1.22)
    assert d2[1, 0] < d2[0, 0] and d2[0, 1] + d2[1, 0] > d2[0, 0] + d2[1, 1]


def test_state_of_tracks_views() -> None:
    x = np.arange(8.0).reshape(2, 4)
    p = np.stack([np.eye(4), 2 * np.eye(4)])
    st = TrackerState.of_tracks(
        ids=[3, 7], status=[0, 1], x=x, P=p, hits=[1, 4], age=[1, 6], misses=[0, 0], next_id=8
    )
    assert len(st) == 2 and st.next_id == 8
    assert st.ids.tolist() == [3, 7] and st.status.tolist() == [0, 1]
    assert st.hits.tolist() == [1, 4] and st.age.tolist() == [1, 6]
    assert np.array_equal(st.x, x) and np.array_equal(st.P, p)
    with pytest.raises(ValueError):
        st.x[0, 0] = 1.0  # read-only, as every state array


def test_track_fields_are_the_dataclass_order() -> None:
    # _track_lists builds each TrackList positionally in TRACK_FIELDS order
    assert tuple(f.name for f in fields(TrackList)) == tuple(TRACK_FIELDS)
