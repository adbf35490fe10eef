"""GOSPA and the per-object track metrics on hand-made cases, GOSPA against Stone Soup's."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.compare.matching import Gate
from radarcli.compare.track_metrics import TrackScorer, gospa
from radarcli.products import TRACK_COASTING, TRACK_CONFIRMED, TRACK_TENTATIVE, TrackList

C = 2.0


def test_gospa_hand_computed() -> None:
    truth = np.array([[10.0, 0.0], [20.0, 5.0], [30.0, -5.0]])
    tracks = np.array([[10.3, 0.4], [20.0, 9.0]])  # one near, one 4 m off (beyond c), one missing
    d, missed, false = gospa(truth, tracks, C)
    # 0.5^2 for the near pair; the far pair is a miss and a false track; one more miss.
    assert d == pytest.approx(math.sqrt(0.25 + C**2 / 2 * 3))
    assert (missed, false) == (2, 1)
    assert gospa(truth, np.zeros((0, 2)), C) == (pytest.approx(math.sqrt(3 * C**2 / 2)), 3, 0)
    assert gospa(np.zeros((0, 2)), np.zeros((0, 2)), C) == (0.0, 0, 0)


def test_gospa_equals_stone_soup() -> None:
    pytest.importorskip("stonesoup")
    from datetime import datetime

    from stonesoup.metricgenerator.ospametric import GOSPAMetric
    from stonesoup.types.state import State

    rng = np.random.default_rng(4)
    metric = GOSPAMetric(c=C, p=2)
    now = datetime(2026, 1, 1)
    for _ in range(30):
        n, m = rng.integers(0, 6, size=2)
        if n + m == 0:
            continue  # Stone Soup needs a timestamp; the empty case is checked by hand above
        truth = rng.uniform(0, 8, size=(n, 2))
        tracks = truth[: min(n, m)] + rng.normal(0, 1.0, size=(min(n, m), 2))
        tracks = np.vstack([tracks, rng.uniform(0, 8, size=(m - min(n, m), 2))])
        ours, _, _ = gospa(truth, tracks, C)
        ss, _ = metric.compute_gospa_metric(
            [State(np.r_[x, 0.0].reshape(-1, 1), timestamp=now) for x in tracks],
            [State(np.r_[x, 0.0].reshape(-1, 1), timestamp=now) for x in truth],
        )
        assert ours == pytest.approx(ss.value["distance"], rel=1e-9, abs=1e-12)


def _tracks(ids: list[int], status: list[int], xy: list[tuple[float, float]]) -> TrackList:
    n = len(ids)
    x = np.array([p[0] for p in xy], dtype=np.float64)
    y = np.array([p[1] for p in xy], dtype=np.float64)
    z = np.zeros(n)
    return TrackList(
        cycle=np.zeros(n, np.int64),
        time=z,
        track_id=np.array(ids, np.int64),
        status=np.array(status, np.int64),
        x=x,
        y=y,
        vx=np.full(n, 2.0),
        vy=z,
        range=np.hypot(x, y),
        azimuth=np.degrees(np.arctan2(y, x)),
        radial_velocity=z,
        target_index=np.zeros(n, np.int64),
    )


def test_switches_coverage_longest_run_and_false_tracks() -> None:
    """An object at 40 m moving 2 m/s forward: tracked by id 3, lost, taken up by id 8."""
    scorer = TrackScorer(Gate())
    held = [3, 3, 3, -1, 8, 8, 3, 3]  # 3 comes back after 8: two switches
    for k, tid in enumerate(held):
        x = 40.0 + 2.0 * 0.05 * k
        tracks = _tracks([99], [TRACK_CONFIRMED], [(80.0, 10.0)])  # far away: a false track
        if tid >= 0:
            tracks = _tracks([tid, 99], [TRACK_CONFIRMED, TRACK_CONFIRMED], [(x, 0.2), (80, 10)])
        if k == 2:  # coasting counts as confirmed; a tentative track never covers
            tracks = _tracks([3, 7], [TRACK_COASTING, TRACK_TENTATIVE], [(x, 0.2), (x, 0.0)])
        scorer.add(["car"], 0.05 * k, [x], [0.0], [x], [0.0], tracks)
    res = scorer.result()
    (car,) = res.objects
    assert car.present_cycles == 8 and car.track_ids == (3, 8)
    assert car.id_switches == 2
    assert car.longest_track_cycles == 3
    assert car.track_coverage == pytest.approx(7 / 8)
    assert car.velocity_rmse_mps == pytest.approx(0.0, abs=1e-9)  # tracks have the true 2 m/s
    assert res.confirmed_tracks == 3 and res.false_tracks == 1  # 99 never matched; 7 tentative
    # GOSPA per cycle: 0.2 m off plus the false track; the missed cycle: a miss and a false.
    per = [math.sqrt(0.04 + C**2 / 2)] * 7 + [math.sqrt(C**2 / 2 * 2)]
    per[2] = 0.2  # cycle 2: only the coasting track, at 0.2 m
    assert res.gospa == pytest.approx(np.mean(per))
