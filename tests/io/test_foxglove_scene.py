"""The SceneUpdate builders: what Foxglove's official schema accepts, poses as documented."""

from __future__ import annotations

import math

import pytest
from _foxglove_official import official_decode

from radarcli.io import foxglove_scene as s


def test_a_full_update_is_an_official_scene_update() -> None:
    stamp = s.stamp_ns(1_700_000_000_050_000_000)
    assert stamp == {"sec": 1_700_000_000, "nsec": 50_000_000}
    update = s.scene_update(
        [
            s.entity(
                stamp,
                "radar",
                "track/7",
                lifetime_ns=75_000_000,
                cubes=[
                    s.cube(30.0, -2.0, length_m=4.5, width_m=1.8, height_m=1.5, rgba=(1, 0, 0, 1))
                ],
                texts=[s.text(30.0, -2.0, 2.0, "7 30.1 m")],
                arrows=[s.arrow(30.0, -2.0, math.pi / 2, 5.0, rgba=(0, 0, 1, 1))],
                metadata={"speed_mps": "3.0"},
            )
        ],
        [s.deletion(stamp, "track/6"), s.deletion(stamp)],
    )
    msg = official_decode("foxglove.SceneUpdate", update)
    (e,) = msg.entities
    assert e.id == "track/7" and e.lifetime.ToNanoseconds() == 75_000_000
    assert e.timestamp.ToNanoseconds() == 1_700_000_000_050_000_000
    assert e.cubes[0].pose.position.z == pytest.approx(0.75)  # standing on the ground
    assert e.arrows[0].shaft_length + e.arrows[0].head_length == pytest.approx(5.0)
    assert [d.type for d in msg.deletions] == [0, 1]
    assert e.metadata[0].key == "speed_mps"


@pytest.mark.parametrize("yaw", [0.0, 0.3, -2.0, math.pi])
def test_pose_yaw_is_a_rotation_about_z(yaw: float) -> None:
    q = s.pose(1.0, 2.0, 3.0, yaw)["orientation"]
    assert math.hypot(q["x"], q["y"], q["z"], q["w"]) == pytest.approx(1.0)
    # the pose's x axis after rotation: (1 - 2 z^2, 2 z w)
    heading = math.atan2(2 * q["z"] * q["w"], 1 - 2 * q["z"] ** 2)
    assert math.remainder(heading - yaw, 2 * math.pi) == pytest.approx(0.0, abs=1e-12)
