import math

import numpy as np
import pytest

from radarcli.compare.matching import Gate, in_gate
from radarcli.compare.metrics import (
    agreement,
    agreement_cycle,
    detected_by_all,
    evaluate_cycle,
    longest_run,
    truth_metrics,
)
from radarcli.errors import DspError

GATE = Gate(range_m=2.0, azimuth_deg=2.0)


def _two_object_cycles(n: int, miss_b: set[int], az_off_deg: float = 1.0) -> list:
    """Objects a (50 m, 0 deg) and b (50.3 m, -4 deg); targets 1 deg to the left of a."""
    evs = []
    for i in range(n):
        tr = [50.0] + ([] if i in miss_b else [50.3])
        ta = [az_off_deg] + ([] if i in miss_b else [-4.0])
        tr.append(80.0)  # a clutter target far from both: one false target per cycle
        ta.append(10.0)
        evs.append(evaluate_cycle(i, ["a", "b"], [50.0, 50.3], [0.0, -4.0], tr, ta, GATE))
    return evs


def test_one_degree_offset_gives_one_degree_bias_and_rmse() -> None:
    m = truth_metrics(_two_object_cycles(10, set()), range_resolution_m=0.75)
    a = m.objects[0]
    assert a.object_id == "a"
    assert a.azimuth_bias_deg == pytest.approx(1.0)
    assert a.azimuth_rmse_deg == pytest.approx(1.0)
    assert a.range_rmse_m == pytest.approx(0.0)
    assert m.objects[1].azimuth_bias_deg == pytest.approx(0.0)
    # pooled over both objects: errors 1 and 0 -> bias 0.5, rmse sqrt(0.5)
    assert m.azimuth_bias_deg == pytest.approx(0.5)
    assert m.azimuth_rmse_deg == pytest.approx(math.sqrt(0.5))
    assert m.false_targets_per_cycle == pytest.approx(1.0)


def test_missed_cycles_lower_detection_rate_and_break_runs() -> None:
    m = truth_metrics(_two_object_cycles(20, {4, 5, 12}), range_resolution_m=0.75)
    a, b = m.objects
    assert a.detection_rate == 1.0 and a.longest_run_cycles == 20
    assert b.cycles_present == 20 and b.cycles_detected == 17
    assert b.detection_rate == pytest.approx(17 / 20)
    assert b.longest_run_cycles == 7  # cycles 13..19 (6..11 is only 6)
    assert m.detection_rate == pytest.approx(37 / 40)
    # a and b are 0.3 m apart (< 0.75 m): a pair at the same range every cycle
    assert m.pair_cycles == 20
    assert m.pair_resolution_rate == pytest.approx(17 / 20)


def test_common_rmse_takes_every_pipeline_on_the_same_object_cycles() -> None:
    # pipeline A misses b in cycles 0-1 (the hard ones), where B reports it 1.9 deg off
    # (inside the 2 deg gate); B is 0.5 deg off on a everywhere, A 1 deg off on a and
    # exact on b
    n = 6
    a_runs = _two_object_cycles(n, {0, 1})
    b_runs = []
    for i in range(n):
        b_az = -4.0 + (1.9 if i < 2 else 0.0)
        b_runs.append(
            evaluate_cycle(
                i, ["a", "b"], [50.0, 50.3], [0.0, -4.0], [50.0, 50.3], [0.5, b_az], GATE
            )
        )
    common = detected_by_all([a_runs, b_runs])
    assert [m.tolist() for m in common] == [[True, False]] * 2 + [[True, True]] * 4
    ma = truth_metrics(a_runs, 0.75, common)
    mb = truth_metrics(b_runs, 0.75, common)
    assert ma.common_object_cycles == mb.common_object_cycles == 10
    # over all matches B is worse (its 1.9 deg errors count), on the common cases better
    assert mb.azimuth_rmse_deg == pytest.approx(math.sqrt((6 * 0.25 + 2 * 1.9**2) / 12))
    assert ma.azimuth_rmse_deg == pytest.approx(math.sqrt(6 / 10))
    assert mb.azimuth_rmse_deg > ma.azimuth_rmse_deg
    assert ma.azimuth_rmse_common_deg == pytest.approx(math.sqrt(6 / 10))
    assert mb.azimuth_rmse_common_deg == pytest.approx(math.sqrt(6 * 0.25 / 10))
    # alone, a pipeline's common set is its matches
    alone = truth_metrics(b_runs, 0.75)
    assert alone.common_object_cycles == 12
    assert alone.azimuth_rmse_common_deg == alone.azimuth_rmse_deg
    with pytest.raises(DspError, match="same cycles"):
        detected_by_all([a_runs, b_runs[:-1]])
    with pytest.raises(DspError, match="common"):
        truth_metrics(a_runs, 0.75, [np.ones(2, bool)] * n)  # b is missed in cycles 0-1


def test_pairs_farther_than_one_resolution_are_not_counted() -> None:
    m = truth_metrics(_two_object_cycles(5, set()), range_resolution_m=0.2)
    assert m.pair_cycles == 0 and math.isnan(m.pair_resolution_rate)


def test_one_target_cannot_resolve_two_objects() -> None:
    ev = evaluate_cycle(0, ["a", "b"], [50.0, 50.0], [0.0, 1.0], [50.0], [0.5], GATE)
    assert int(ev.detected.sum()) == 1
    m = truth_metrics([ev], range_resolution_m=0.75)
    assert m.pair_resolution_rate == 0.0


def test_longest_run_breaks_on_index_gaps() -> None:
    assert longest_run([0, 1, 2, 5, 6], [True] * 5) == 3
    assert longest_run([0, 1, 2, 3], [False, True, True, False]) == 2
    assert longest_run([], []) == 0


def test_agreement_of_two_pipelines() -> None:
    cyc = [
        agreement_cycle([30.0, 50.0], [0.0, -4.0], [30.0, 50.0, 70.0], [0.5, -3.5, 0.0], GATE),
        agreement_cycle([30.0], [0.0], [], [], GATE),
    ]
    ag = agreement("conventional", "proposed", cyc)
    assert (ag.targets_a, ag.targets_b, ag.matched) == (3, 3, 2)
    assert ag.matched_fraction_a == pytest.approx(2 / 3)
    assert ag.azimuth_diff_mean_deg == pytest.approx(0.5)
    assert ag.azimuth_diff_max_deg == pytest.approx(0.5)
    assert ag.range_diff_rms_m == pytest.approx(0.0)
    assert np.isfinite(ag.azimuth_diff_rms_deg)


def test_two_targets_in_one_gate_are_one_duplicate() -> None:
    """Object a at (50 m, 0 deg) gets two targets, 0.5 and 1.5 deg off; b (70 m) gets one."""
    ev = evaluate_cycle(
        0, ["a", "b"], [50.0, 70.0], [0.0, 5.0], [50.0, 50.2, 70.0], [0.5, 1.5, 5.0], GATE
    )
    assert ev.detected.all()
    assert ev.azimuth_error_deg[0] == pytest.approx(0.5)  # the nearer one is the match
    assert ev.duplicates.tolist() == [1, 0]
    assert ev.num_duplicates == 1 and ev.num_false == 1
    clean = evaluate_cycle(1, ["a", "b"], [50.0, 70.0], [0.0, 5.0], [50.0, 70.0], [0.5, 5.0], GATE)
    m = truth_metrics([ev, clean], range_resolution_m=0.75)
    assert m.duplicate_targets_per_cycle == pytest.approx(1 / 2)
    assert m.false_targets_per_cycle == pytest.approx(1 / 2)
    a, b = m.objects
    assert a.duplicate_targets_per_cycle == pytest.approx(1 / 2)
    assert b.duplicate_targets_per_cycle == 0.0
    only = truth_metrics([ev], range_resolution_m=0.75)
    assert only.duplicate_targets_per_cycle == 1.0


def test_clutter_outside_every_gate_is_false_but_not_duplicate() -> None:
    m = truth_metrics(_two_object_cycles(4, set()), range_resolution_m=0.75)
    assert m.false_targets_per_cycle == 1.0
    assert m.duplicate_targets_per_cycle == 0.0
    assert all(o.duplicate_targets_per_cycle == 0.0 for o in m.objects)


def test_a_target_in_two_gates_is_one_duplicate_but_counts_for_each_object() -> None:
    # a (50, 0) and b (50, 2) are matched exactly; the third target at 1 deg is in both gates
    ev = evaluate_cycle(
        0, ["a", "b"], [50.0, 50.0], [0.0, 2.0], [50.0, 50.0, 50.0], [0.0, 2.0, 1.0], GATE
    )
    assert ev.duplicates.tolist() == [1, 1] and ev.num_duplicates == 1
    m = truth_metrics([ev], range_resolution_m=0.75)
    assert m.duplicate_targets_per_cycle == 1.0
    assert [o.duplicate_targets_per_cycle for o in m.objects] == [1.0, 1.0]


def test_a_missed_object_has_no_duplicates() -> None:
    ev = evaluate_cycle(0, ["a"], [50.0], [0.0], [80.0], [0.0], GATE)
    assert not ev.detected.any() and ev.duplicates.tolist() == [0] and ev.num_duplicates == 0


def _velocity_cycles() -> list:
    """Object a (truth 5 m/s) and b (truth -3 m/s, receding positive) over three cycles.

    Target velocity errors: a +0.3, -0.4, NaN (not estimated); b +1.0, +1.0, +1.0.
    """
    tv_a = [5.3, 4.6, math.nan]
    evs = []
    for i, va in enumerate(tv_a):
        evs.append(
            evaluate_cycle(
                i,
                ["a", "b"],
                [30.0, 60.0],
                [0.0, -5.0],
                [60.0, 30.0],  # in the other order: the velocity follows the matching
                [-5.0, 0.0],
                GATE,
                truth_radial_velocity_mps=[5.0, -3.0],
                target_radial_velocity_mps=[-2.0, va],
            )
        )
    return evs


def test_known_velocity_errors_give_the_exact_rmse_and_nan_is_ignored() -> None:
    evs = _velocity_cycles()
    np.testing.assert_allclose(evs[0].radial_velocity_error_mps, [0.3, 1.0], atol=1e-12)
    assert math.isnan(evs[2].radial_velocity_error_mps[0])
    m = truth_metrics(evs, range_resolution_m=0.75)
    a, b = m.objects
    assert a.cycles_detected == 3  # a NaN velocity does not make a miss
    assert a.radial_velocity_rmse_mps == pytest.approx(math.sqrt((0.09 + 0.16) / 2))
    assert b.radial_velocity_rmse_mps == pytest.approx(1.0)
    assert m.radial_velocity_rmse_mps == pytest.approx(math.sqrt((0.09 + 0.16 + 3.0) / 5))
    assert m.azimuth_rmse_deg == pytest.approx(0.0)


def test_velocity_rmse_is_nan_without_velocities() -> None:
    nan_only = evaluate_cycle(
        0,
        ["a"],
        [30.0],
        [0.0],
        [30.0],
        [0.0],
        GATE,
        truth_radial_velocity_mps=[1.0],
        target_radial_velocity_mps=[math.nan],
    )
    not_given = evaluate_cycle(0, ["a"], [30.0], [0.0], [30.0], [0.0], GATE)
    missed = evaluate_cycle(
        0,
        ["a"],
        [30.0],
        [0.0],
        [90.0],
        [0.0],
        GATE,
        truth_radial_velocity_mps=[1.0],
        target_radial_velocity_mps=[1.0],
    )
    for ev in (nan_only, not_given, missed):
        m = truth_metrics([ev], range_resolution_m=0.75)
        assert math.isnan(m.radial_velocity_rmse_mps)
        assert math.isnan(m.objects[0].radial_velocity_rmse_mps)


def test_velocity_shapes_are_checked() -> None:
    with pytest.raises(DspError, match=r"target_radial_velocity_mps: shape \(2,\)"):
        evaluate_cycle(
            0,
            ["a"],
            [30.0],
            [0.0],
            [30.0],
            [0.0],
            GATE,
            truth_radial_velocity_mps=[1.0],
            target_radial_velocity_mps=[1.0, 2.0],
        )


def test_in_gate_is_the_matching_gate() -> None:
    inside = in_gate([50.0], [0.0], [52.0, 52.1, 50.0, math.nan], [2.0, 0.0, -2.1, 0.0], GATE)
    assert inside.tolist() == [[True, False, False, False]]
