"""Scene geometry: relative positions, azimuth sign, radial velocity, trajectories, rails."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.errors import ScenarioError
from radarcli.sim.scene import (
    ConstantVelocity,
    GuardRail,
    LaneChange,
    ScatterPoint,
    Scene,
    Target,
)


def test_truth_is_relative_to_moving_host() -> None:
    scene = Scene(
        host_speed_mps=20.0,
        targets=(Target("car", ConstantVelocity(50.0, -3.5, 25.0)),),
    )
    (t,) = scene.truth(2.0)
    assert t.x_m == pytest.approx(50.0 + 2.0 * 5.0)  # closes the gap at 5 m/s relative
    assert t.y_m == -3.5
    assert t.range_m == pytest.approx(math.hypot(60.0, 3.5))
    assert t.azimuth_deg == pytest.approx(-math.degrees(math.atan2(3.5, 60.0)))  # right: negative
    assert t.radial_velocity_mps == pytest.approx(5.0 * 60.0 / t.range_m)  # receding: positive


def test_static_object_approaches_moving_host() -> None:
    scene = Scene(host_speed_mps=10.0, targets=(Target("sign", ConstantVelocity(100.0, 4.0)),))
    t0, t1 = scene.truth(0.0)[0], scene.truth(1.0)[0]
    assert t1.range_m < t0.range_m
    assert t1.radial_velocity_mps == pytest.approx(-10.0 * t1.x_m / t1.range_m)
    # finite difference of range equals the radial velocity
    ta, tb = scene.truth(0.5 - 1e-4)[0], scene.truth(0.5 + 1e-4)[0]
    mid = scene.truth(0.5)[0]
    assert (tb.range_m - ta.range_m) / 2e-4 == pytest.approx(mid.radial_velocity_mps, rel=1e-6)
    assert t0.azimuth_deg > 0  # to the left


def test_lane_change_is_smooth_and_ends_in_target_lane() -> None:
    lc = LaneChange(30.0, 0.0, 20.0, to_y_m=-3.5, start_s=1.0, duration_s=4.0)
    assert lc.state(0.0)[1] == 0.0 and lc.state(1.0)[1] == 0.0
    assert lc.state(3.0)[1] == pytest.approx(-1.75)
    assert lc.state(9.0)[1] == pytest.approx(-3.5) and lc.state(9.0)[3] == 0.0
    ts = np.linspace(1.5, 4.5, 7)
    for t in ts:  # vy is the derivative of y
        dy = (lc.state(t + 1e-5)[1] - lc.state(t - 1e-5)[1]) / 2e-5
        assert lc.state(t)[3] == pytest.approx(dy, rel=1e-5)
    with pytest.raises(ScenarioError, match="duration_s"):
        LaneChange(0, 0, 0, 1, 0, 0.0)


def test_vehicle_points_and_rails_in_scatterer_set() -> None:
    car = Target(
        "car",
        ConstantVelocity(40.0, 0.0, 10.0),
        (ScatterPoint(0.0, 0.8, 5.0), ScatterPoint(0.0, -0.8, 5.0)),
        "per-cycle",
    )
    rail = GuardRail("rail", y_m=5.0, x_start_m=0.0, x_end_m=300.0, spacing_m=1.0)
    scene = Scene(host_speed_mps=10.0, targets=(car,), rails=(rail,), fov_deg=60.0)
    s = scene.scatterers(0.0, max_range_m=100.0)
    own = s.owner == 0
    assert own.sum() == 2
    np.testing.assert_allclose(np.degrees(s.azimuth_rad[own]), [1.1458, -1.1458], atol=1e-3)
    np.testing.assert_allclose(s.radial_velocity_mps[own], 0.0, atol=1e-12)
    rails = ~own
    assert np.all(s.range_m[rails] < 100.0)  # beyond the anti-alias filter: dropped
    assert np.all(np.abs(np.degrees(s.azimuth_rad[rails])) <= 60.0)  # field of view
    # x from 5 / tan(60 deg) = 2.9 m to sqrt(100^2 - 25) = 99.87 m in 1 m steps
    assert rails.sum() == len(range(3, 100))
    np.testing.assert_allclose(
        s.radial_velocity_mps[rails], -10.0 * np.cos(s.azimuth_rad[rails]), rtol=1e-12
    )


def test_objects_behind_or_outside_fov_are_silent_and_not_in_truth() -> None:
    behind = Target("behind", ConstantVelocity(-10.0, 0.0))
    wide = Target("wide", ConstantVelocity(10.0, 20.0))  # 63.4 deg left
    near = Target("near", ConstantVelocity(10.0, 5.0))  # 26.6 deg left
    scene = Scene(targets=(behind, wide, near), fov_deg=60.0)
    s = scene.scatterers(0.0)
    assert s.owner.tolist() == [2]
    assert [t.object_id for t in scene.truth(0.0)] == ["near"]
    assert scene.truth(0.0, max_range_m=11.0) == ()  # near is at 11.18 m
    # states() keeps every object, visible or not
    states = scene.states(0.0)
    assert [t.object_id for t in states] == ["behind", "wide", "near"]
    assert states[0].azimuth_deg == pytest.approx(180.0)
    assert states[1].azimuth_deg == pytest.approx(63.43, abs=0.01)


def test_multi_point_vehicle_echoes_only_points_in_view_and_range() -> None:
    car = Target(
        "car",
        ConstantVelocity(2.5, -3.0),  # reference at -50.2 deg: visible
        (ScatterPoint(0.0, 0.0), ScatterPoint(0.0, -2.0), ScatterPoint(200.0, 0.0)),
    )
    scene = Scene(targets=(car,), fov_deg=60.0)
    s = scene.scatterers(0.0, max_range_m=100.0)
    # the point at y = -5 is at -63.4 deg (outside), the one 202.5 m ahead beyond the range
    np.testing.assert_allclose(np.degrees(s.azimuth_rad), [-50.19], atol=0.01)
    assert len(scene.truth(0.0, max_range_m=100.0)) == 1
    # once the reference point is out of view, no point of it echoes
    gone = Scene(targets=(car,), fov_deg=45.0)
    assert len(gone.scatterers(0.0)) == 0 and gone.truth(0.0) == ()


def test_invalid_scene_values_raise() -> None:
    with pytest.raises(ScenarioError, match="amplitude = 'wobbly'"):
        Target("x", ConstantVelocity(1, 0), amplitude="wobbly")  # type: ignore[arg-type]
    with pytest.raises(ScenarioError, match="used more than once"):
        Scene(targets=(Target("a", ConstantVelocity(1, 0)), Target("a", ConstantVelocity(2, 0))))
    with pytest.raises(ScenarioError, match="x_end_m"):
        GuardRail("r", 1.0, 10.0, 5.0)
    with pytest.raises(ScenarioError, match="fov_deg"):
        Scene(fov_deg=120.0)
    with pytest.raises(ScenarioError, match="x_m = nan"):
        ConstantVelocity(float("nan"), 0.0)
