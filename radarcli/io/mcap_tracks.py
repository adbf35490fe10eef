"""The MCAP messages of the tracks.

``/radar/tracks`` (``radarcli.TrackList``, ``schemas/radarcli.TrackList.json``): every live
track of a cycle, by id. ``/radar/tracks/scene`` (``foxglove.SceneUpdate``): the confirmed
tracks (status confirmed or coasting) for Foxglove's 3D panel, per track a translucent
orange box of a car's size (:data:`radarcli.io.foxglove_json.TRUTH_BOX_M`) at its filtered
position, turned to its velocity (relative to the radar), a text label ``track <id>`` and
an arrow from its centre along its velocity, as long as the distance covered in
:data:`ARROW_SECONDS`; a coasting track is drawn fainter. Each message first deletes every
entity, so a deleted track disappears at once.
"""

from __future__ import annotations

import math
from typing import Any

from radarcli.io import foxglove_scene as scene
from radarcli.io.foxglove_json import TRUTH_BOX_M
from radarcli.io.json_fast import require_finite
from radarcli.products import TRACK_COASTING, TRACK_CONFIRMED, TRACK_TENTATIVE, TrackList

#: Confirmed and coasting tracks' colours (RGBA, 0..1): orange, fainter when coasting.
TRACK_RGBA = {TRACK_CONFIRMED: (1.0, 0.55, 0.0, 0.6), TRACK_COASTING: (1.0, 0.55, 0.0, 0.25)}
#: The velocity arrow covers the distance travelled in this many seconds.
ARROW_SECONDS = 1.0

#: The status names of the schema, by status code.
STATUS_NAMES = {
    TRACK_TENTATIVE: "tentative",
    TRACK_CONFIRMED: "confirmed",
    TRACK_COASTING: "coasting",
}

_FLOAT_COLUMNS = ("x", "y", "vx", "vy", "range", "azimuth", "radial_velocity")


def track_list_message(
    index: int, stamp: dict[str, int], frame_id: str, tracks: TrackList
) -> dict[str, Any]:
    """The ``radarcli.TrackList`` message of one cycle's tracks (JSON-ready; raises
    ValueError on a NaN or infinite value, which JSON cannot hold)."""
    require_finite(
        f"/radar/tracks cycle {index}",
        **{name: getattr(tracks, name) for name in _FLOAT_COLUMNS},
    )
    cols = {
        name: getattr(tracks, name).tolist()
        for name in ("track_id", "status", "x", "y", "vx", "vy", "range", "azimuth")
    }
    cols["radial_velocity"] = tracks.radial_velocity.tolist()
    cols["target_index"] = tracks.target_index.tolist()
    return {
        "cycle_index": int(index),
        "timestamp": stamp,
        "frame_id": frame_id,
        "tracks": [
            {
                "track_id": cols["track_id"][i],
                "status": STATUS_NAMES[cols["status"][i]],
                "x_m": cols["x"][i],
                "y_m": cols["y"][i],
                "vx_mps": cols["vx"][i],
                "vy_mps": cols["vy"][i],
                "range_m": cols["range"][i],
                "azimuth_deg": cols["azimuth"][i],
                "radial_velocity_mps": cols["radial_velocity"][i],
                "target_index": cols["target_index"][i],
            }
            for i in range(len(tracks))
        ],
    }


def track_scene(stamp: dict[str, int], frame_id: str, tracks: TrackList) -> dict[str, Any]:
    """The ``foxglove.SceneUpdate`` of one cycle's confirmed and coasting tracks."""
    length, width, height = TRUTH_BOX_M
    entities = []
    rows = [i for i, s in enumerate(tracks.status.tolist()) if s in TRACK_RGBA]
    for i in rows:
        x, y = float(tracks.x[i]), float(tracks.y[i])
        vx, vy = float(tracks.vx[i]), float(tracks.vy[i])
        speed, yaw = math.hypot(vx, vy), math.atan2(vy, vx)
        rgba = TRACK_RGBA[int(tracks.status[i])]
        tid = int(tracks.track_id[i])
        entities.append(
            scene.entity(
                stamp,
                frame_id,
                f"track-{tid}",
                cubes=[
                    scene.cube(
                        x,
                        y,
                        length_m=length,
                        width_m=width,
                        height_m=height,
                        rgba=rgba,
                        yaw_rad=yaw if speed > 0.5 else 0.0,
                    )
                ],
                texts=[scene.text(x, y, height + 0.5, f"track {tid}", rgba=(1.0, 0.8, 0.5, 1.0))],
                arrows=[scene.arrow(x, y, yaw, speed * ARROW_SECONDS, rgba=rgba, z_m=0.5 * height)],
                metadata={"status": STATUS_NAMES[int(tracks.status[i])]},
            )
        )
    return scene.scene_update(entities, deletions=[scene.deletion(stamp)])
