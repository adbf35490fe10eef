"""One target per object: peaks close in range, lateral metres and velocity share a label."""

from __future__ import annotations

import numpy as np
import pytest

from radarcli.dsp.cluster import cluster_labels
from radarcli.errors import DspError

GAPS = {"range_gap_m": 1.0, "lateral_gap_m": 1.5, "velocity_gap_mps": 1.0}


def _at(range_m: float, lateral_m: list[float]) -> tuple[np.ndarray, np.ndarray]:
    """Peaks at one range, ``lateral_m`` across the line of sight (arc = range * azimuth)."""
    lat = np.asarray(lateral_m, dtype=np.float64)
    return np.full(lat.size, range_m), np.rad2deg(lat / range_m)


def test_truck_scatterers_chain_into_one_object() -> None:
    # Three scatterers 1 m apart at 40 m: the outer two are 2 m apart (> 1.5 m), but each is
    # within 1.5 m of the middle one.
    r, az = _at(40.0, [-1.0, 0.0, 1.0])
    labels = cluster_labels(r, az, np.full(3, -4.0), **GAPS)
    np.testing.assert_array_equal(labels, [0, 0, 0])
    assert labels.dtype == np.int64
    # Without the middle scatterer the outer two are separate objects.
    np.testing.assert_array_equal(cluster_labels(r[::2], az[::2], np.full(2, -4.0), **GAPS), [0, 1])


def test_long_chains_in_any_order() -> None:
    # Two guard rails of 12 scatterers 1 m apart each, 5 m apart laterally, peaks shuffled:
    # each rail is one object however far its chain reaches; labels follow first appearance.
    r, az = _at(40.0, [*np.arange(12.0), *(np.arange(12.0) + 16)])
    order = np.random.default_rng(0).permutation(24)
    labels = cluster_labels(r[order], az[order], np.zeros(24), **GAPS)
    rail = (order >= 12).astype(np.int64)
    np.testing.assert_array_equal(labels, rail if rail[0] == 0 else 1 - rail)


def test_two_cars_side_by_side_are_two_objects() -> None:
    r, az = _at(50.0, [-1.75, 1.75])  # 3.5 m apart: one lane
    np.testing.assert_array_equal(cluster_labels(r, az, np.zeros(2), **GAPS), [0, 1])


def test_range_gap_and_velocity_gap_separate() -> None:
    az = np.zeros(2)
    assert list(cluster_labels(np.array([40.0, 40.9]), az, np.zeros(2), **GAPS)) == [0, 0]
    assert list(cluster_labels(np.array([40.0, 41.2]), az, np.zeros(2), **GAPS)) == [0, 1]
    r = np.full(2, 40.0)
    assert list(cluster_labels(r, az, np.array([3.0, 3.9]), **GAPS)) == [0, 0]
    assert list(cluster_labels(r, az, np.array([3.0, -5.0]), **GAPS)) == [0, 1]


def test_nan_velocity_is_close_to_any() -> None:
    r, az = _at(30.0, [0.0, 0.5])
    assert list(cluster_labels(r, az, np.array([np.nan, 12.0]), **GAPS)) == [0, 0]
    assert list(cluster_labels(r, az, np.array([np.nan, np.nan]), **GAPS)) == [0, 0]
    # Still separated by range or lateral distance.
    assert list(cluster_labels(r + np.array([0.0, 5.0]), az, np.array([np.nan, 12.0]), **GAPS)) == [
        0,
        1,
    ]


@pytest.mark.parametrize("gap", ["range_gap_m", "lateral_gap_m", "velocity_gap_mps"])
def test_zero_gap_gives_every_peak_its_own_label(gap: str) -> None:
    r, az = _at(40.0, [-1.0, 0.0, 1.0, 1.0])
    labels = cluster_labels(r, az, np.zeros(4), **{**GAPS, gap: 0.0})
    np.testing.assert_array_equal(labels, [0, 1, 2, 3])


def test_labels_in_order_of_first_appearance() -> None:
    # Objects B, A, B, C, A in that order of peaks.
    r = np.array([60.0, 20.0, 60.3, 80.0, 20.2])
    labels = cluster_labels(r, np.zeros(5), np.zeros(5), **GAPS)
    np.testing.assert_array_equal(labels, [0, 1, 0, 2, 1])


def test_empty_and_mismatched_input() -> None:
    labels = cluster_labels(np.array([]), np.array([]), np.array([]), **GAPS)
    assert labels.shape == (0,) and labels.dtype == np.int64
    with pytest.raises(DspError, match="need equal"):
        cluster_labels(np.zeros(2), np.zeros(3), np.zeros(2), **GAPS)


def test_trail_of_a_moving_object_merges_with_it() -> None:
    """A car receding at 3 m/s leaves peaks behind it in the time averages, at its velocity."""
    r = np.array([50.0, 47.5, 44.0, 41.0, 50.0])
    a = np.array([0.0, 0.1, 0.2, 0.3, 4.0])  # the last: a car in the next lane
    v = np.array([3.0, 3.0, 3.1, 2.9, 3.0])
    kw = {"range_gap_m": 2.25, "lateral_gap_m": 2.0, "velocity_gap_mps": 1.0}
    np.testing.assert_array_equal(cluster_labels(r, a, v, **kw), [0, 1, 2, 3, 4])
    # trail_s 3.5 s (7 time constants of alpha 0.9 at 20 Hz): 2.25 + 3 * 3.5 = 12.75 m
    np.testing.assert_array_equal(cluster_labels(r, a, v, trail_s=3.5, **kw), [0, 0, 0, 0, 1])
    # at rest relative to the radar: no trail, the plain gap
    still = np.zeros(5)
    np.testing.assert_array_equal(cluster_labels(r, a, still, trail_s=3.5, **kw), [0, 1, 2, 3, 4])
    # a peak of unknown velocity gets the plain gap only (it could be anything at that range)
    vn = v.copy()
    vn[2] = np.nan
    np.testing.assert_array_equal(cluster_labels(r, a, vn, trail_s=3.5, **kw), [0, 0, 1, 0, 2])


def test_representative_is_at_the_leading_edge_of_a_moving_object() -> None:
    from radarcli.dsp.cluster import representatives

    # one receding object (label 0) with its trail behind it, one object at rest (label 1)
    labels = np.array([0, 0, 0, 1, 1])
    r = np.array([44.0, 47.5, 50.0, 30.0, 30.5])
    v = np.array([3.0, 3.0, np.nan, 0.0, 0.0])
    # this cycle the car faded: its trail peak at 44 m is the strongest now
    score = np.array([5.0, 1.0, 2.0, 1.0, 3.0])
    kw = {"range_gap_m": 2.25, "moving_mps": 1.0}
    np.testing.assert_array_equal(representatives(labels, r, v, score, **kw), [2, 4])
    # approaching (-3 m/s): the leading edge is the nearest peak
    np.testing.assert_array_equal(representatives(labels, r, -v, score, **kw), [0, 4])
    assert representatives(np.zeros(0, np.int64), r[:0], v[:0], score[:0], **kw).size == 0


def test_groups_cluster_apart_with_labels_offset() -> None:
    # A block of cycles in one call: the labels of clustering each cycle alone, offset by
    # the objects before it; identical peaks in two cycles never merge.
    rng = np.random.default_rng(5)
    parts = []
    for n in (5, 0, 9, 1):
        parts.append(
            (rng.uniform(40, 48, n), rng.uniform(-3, 3, n), rng.choice([-4.0, np.nan, 3.0], n))
        )
    group = np.repeat(np.arange(4), [p[0].size for p in parts])
    r, az, v = (np.concatenate([p[i] for p in parts]) for i in range(3))
    gaps = dict(GAPS, trail_s=0.5)
    labels = cluster_labels(r, az, v, group=group, **gaps)
    offset, expected = 0, []
    for p in parts:
        one = cluster_labels(*p, **gaps)
        expected.append(one + offset)
        offset += int(one.max(initial=-1)) + 1
    np.testing.assert_array_equal(labels, np.concatenate(expected))
    twice = cluster_labels(
        np.r_[r[:5], r[:5]],
        np.r_[az[:5], az[:5]],
        np.r_[v[:5], v[:5]],
        group=np.repeat([0, 1], 5),
        **gaps,
    )
    assert set(twice[:5]).isdisjoint(twice[5:])
    with pytest.raises(DspError, match="non-decreasing"):
        cluster_labels(r, az, v, group=group[::-1], **gaps)
