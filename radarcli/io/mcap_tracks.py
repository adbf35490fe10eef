"""The MCAP messages of the tracks.

``/radar/tracks`` (``radarcli.TrackList``, ``schemas/radarcli.TrackList.json``): every live
track of a cycle, by id. ``/radar/tracks/scene`` (``foxglove.SceneUpdate``): the confirmed
tracks (status confirmed or coasting) for Foxglove's 3D panel, per track a translucent
orange box of a car's size (:data:`radarcli.io.foxglove_json.TRUTH_BOX_M`) at its filtered
position, turned to its velocity (relative to the radar), a text label ``track <id>`` and
an arrow from its centre along its velocity, as long as the distance covered in
:data:`ARROW_SECONDS`; a coasting track is drawn fainter. Each message first deletes every
entity, so a deleted track disappears at once. :func:`track_scene` builds the message as a
dict; :class:`TrackSceneEncoder` writes the same bytes from templates,
2-2.5 times faster than ``dumps`` of that dict (6-7 times faster than the stdlib ``json``).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import numpy as np

from radarcli.io import foxglove_scene as scene
from radarcli.io.foxglove_json import TRUTH_BOX_M
from radarcli.io.json_fast import JsonTemplate, dumps, number_texts, require_finite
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
_COLUMNS = ("track_id", "status", *_FLOAT_COLUMNS, "target_index")


def track_list_message(
    index: int, stamp: dict[str, int], frame_id: str, tracks: TrackList
) -> dict[str, Any]:
    """The ``radarcli.TrackList`` message of one cycle's tracks (JSON-ready; raises
    ValueError on a NaN or infinite value, which JSON cannot hold)."""
    cols = {name: getattr(tracks, name).tolist() for name in _COLUMNS}
    require_finite(f"/radar/tracks cycle {index}", **{name: cols[name] for name in _FLOAT_COLUMNS})
    return {
        "cycle_index": int(index),
        "timestamp": stamp,
        "frame_id": frame_id,
        "tracks": [
            {
                "track_id": tid,
                "status": STATUS_NAMES[status],
                "x_m": x,
                "y_m": y,
                "vx_mps": vx,
                "vy_mps": vy,
                "range_m": r,
                "azimuth_deg": az,
                "radial_velocity_mps": v,
                "target_index": target,
            }
            for tid, status, x, y, vx, vy, r, az, v, target in zip(*cols.values(), strict=True)
        ],
    }


def _scene_rows(tracks: TrackList) -> list[tuple[int, int, float, float, float, float]]:
    """(track id, status, x, y, yaw, speed) of each confirmed or coasting track."""
    ids, status = tracks.track_id.tolist(), tracks.status.tolist()
    x, y, vx, vy = (c.tolist() for c in (tracks.x, tracks.y, tracks.vx, tracks.vy))
    return [
        (ids[i], s, x[i], y[i], math.atan2(vy[i], vx[i]), math.hypot(vx[i], vy[i]))
        for i, s in enumerate(status)
        if s in TRACK_RGBA
    ]


def _track_entity(
    stamp: scene.Stamp, frame_id: str, row: tuple[int | str, int, float, float, float, float]
) -> dict[str, Any]:
    """The scene entity of one :func:`_scene_rows` row (box, label, velocity arrow)."""
    tid, status, x, y, yaw, speed = row
    length, width, height = TRUTH_BOX_M
    rgba = TRACK_RGBA[status]
    return scene.entity(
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
        metadata={"status": STATUS_NAMES[status]},
    )


def track_scene(stamp: dict[str, int], frame_id: str, tracks: TrackList) -> dict[str, Any]:
    """The ``foxglove.SceneUpdate`` of one cycle's confirmed and coasting tracks."""
    entities = [_track_entity(stamp, frame_id, row) for row in _scene_rows(tracks)]
    return scene.scene_update(entities, deletions=[scene.deletion(stamp)])


# sentinels of the template's slots: JSON texts that occur nowhere else in an entity
_SEC, _NSEC, _ID = 3_141_592_653, 271_828_182, "\x01id\x01"
_FLOATS = {  # in the order of _slot_values
    "x": 1_234_567.125,
    "y": -7_654_321.375,
    "cube_qz": 2_345_678.25,
    "cube_qw": 3_456_789.5,
    "arrow_qz": 4_567_890.75,
    "arrow_qw": 5_678_901.125,
    "shaft": 6_789_012.25,
    "head": 7_890_123.5,
}


_ORDER = ("sec", "nsec", "id", *_FLOATS)  # the values of an entity, as _encode passes them


def _slot_values(row: tuple[int, int, float, float, float, float]) -> list[float]:
    """The float slots of a row, in :data:`_FLOATS`' order, computed as
    :func:`foxglove_scene.pose` and :func:`foxglove_scene.arrow` compute them."""
    _, _, x, y, yaw, speed = row
    cube_half = 0.5 * (yaw if speed > 0.5 else 0.0)
    arrow_half = 0.5 * yaw
    length = max(speed * ARROW_SECONDS, 0.0)
    return [
        x,
        y,
        math.sin(cube_half),
        math.cos(cube_half),
        math.sin(arrow_half),
        math.cos(arrow_half),
        0.8 * length,
        0.2 * length,
    ]


def _probe_tracks() -> TrackList:
    """Tracks of every status, fast and slow (a box along the road), odd coordinates."""
    status = [TRACK_CONFIRMED, TRACK_COASTING, TRACK_TENTATIVE, TRACK_CONFIRMED]
    n = len(status)
    return TrackList(
        cycle=np.zeros(n, dtype=np.int64),
        time=np.zeros(n),
        track_id=np.array([7, 1234, 5, 0], dtype=np.int64),
        status=np.array(status, dtype=np.int64),
        x=np.array([40.0, -0.0, 3.25, 1e-7]),
        y=np.array([-2.5, 123456.789, 0.0, 17.0]),
        vx=np.array([-12.3, 0.1, 1.0, -0.2]),
        vy=np.array([0.7, -0.2, 0.0, 0.0]),
        range=np.ones(n),
        azimuth=np.zeros(n),
        radial_velocity=np.zeros(n),
        target_index=np.full(n, -1, dtype=np.int64),
    )


class TrackSceneEncoder:
    """``dumps(track_scene(stamp, frame_id, tracks))``, from per-status entity templates.

    Each entity is its status's template (:class:`radarcli.io.json_fast.JsonTemplate`)
    filled with the stamp, the id and the 8 numbers of :func:`_slot_values`, formatted in
    one encoder call per message. The templates are checked on probe tracks against the
    dict path; if a sentinel collides with a constant, that path is used instead.
    """

    def __init__(self, frame_id: str) -> None:
        self.frame_id = frame_id
        stamp = {"sec": _SEC, "nsec": _NSEC}
        slots = {"sec": _SEC, "nsec": _NSEC, "id": _ID, **_FLOATS}
        self._entities: dict[int, Callable[[Sequence[bytes]], bytes]] = {}
        for status in TRACK_RGBA:
            entity = _track_entity(stamp, frame_id, (_ID, status, 0.0, 0.0, 0.0, 0.0))
            cube, arrow, text = entity["cubes"][0], entity["arrows"][0], entity["texts"][0]
            for shape in (cube, arrow, text):
                shape["pose"]["position"].update(x=_FLOATS["x"], y=_FLOATS["y"])
            cube["pose"]["orientation"].update(z=_FLOATS["cube_qz"], w=_FLOATS["cube_qw"])
            arrow["pose"]["orientation"].update(z=_FLOATS["arrow_qz"], w=_FLOATS["arrow_qw"])
            arrow.update(shaft_length=_FLOATS["shaft"], head_length=_FLOATS["head"])
            self._entities[status] = JsonTemplate(entity, slots).filler(_ORDER)
        head = {"deletions": [scene.deletion(stamp)]}
        self._head = JsonTemplate(head, {"sec": _SEC, "nsec": _NSEC})
        probe = {"sec": 12, "nsec": 34}, _probe_tracks()
        self._ok = self._encode(*probe) == dumps(track_scene(probe[0], frame_id, probe[1]))

    def __call__(self, stamp: dict[str, int], tracks: TrackList) -> bytes:
        if not self._ok:
            return dumps(track_scene(stamp, self.frame_id, tracks))
        return self._encode(stamp, tracks)

    def _encode(self, stamp: dict[str, int], tracks: TrackList) -> bytes:
        rows = _scene_rows(tracks)
        texts = number_texts([v for row in rows for v in _slot_values(row)])
        sec, nsec = b"%d" % stamp["sec"], b"%d" % stamp["nsec"]
        n = len(_FLOATS)
        entities = [
            self._entities[row[1]]([sec, nsec, b"%d" % row[0], *texts[n * k : n * (k + 1)]])
            for k, row in enumerate(rows)
        ]
        head = self._head.fill({"sec": sec, "nsec": nsec})
        return head[:-1] + b',"entities":[' + b",".join(entities) + b"]}"
