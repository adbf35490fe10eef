"""Pure builders of ``foxglove.SceneUpdate`` JSON messages (Foxglove's 3D panel entities).

Every function returns a plain dict in Foxglove's JSON encoding (``schemas/
foxglove.SceneUpdate.json``); nothing here does I/O. Positions in metres in the entity's
frame (radarcli: ``radar``, x forward, y left, z up), yaw in radians counter-clockwise
from +x, colours as RGBA in 0..1, times as ``{"sec", "nsec"}``.

Use: ``scene_update([entity(stamp, "radar", "car-1", cubes=[cube(...)], texts=[text(...)])])``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

Rgba = tuple[float, float, float, float]
Stamp = Mapping[str, int]

#: ``foxglove.SceneEntityDeletionType``: delete the entity with this id / every entity.
DELETE_MATCHING_ID = 0
DELETE_ALL = 1


def stamp_ns(time_ns: int) -> dict[str, int]:
    """A Foxglove time (``sec``, ``nsec``) of integer nanoseconds (>= 0)."""
    return {"sec": time_ns // 1_000_000_000, "nsec": time_ns % 1_000_000_000}


def color(rgba: Rgba) -> dict[str, float]:
    """A ``foxglove.Color`` of (r, g, b, a) in 0..1."""
    r, g, b, a = (float(c) for c in rgba)
    return {"r": r, "g": g, "b": b, "a": a}


def pose(x_m: float, y_m: float, z_m: float = 0.0, yaw_rad: float = 0.0) -> dict[str, Any]:
    """A ``foxglove.Pose``: position and a rotation of ``yaw_rad`` about +z."""
    half = 0.5 * float(yaw_rad)
    return {
        "position": {"x": float(x_m), "y": float(y_m), "z": float(z_m)},
        "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(half), "w": math.cos(half)},
    }


def cube(
    x_m: float,
    y_m: float,
    *,
    length_m: float,
    width_m: float,
    height_m: float,
    rgba: Rgba,
    yaw_rad: float = 0.0,
) -> dict[str, Any]:
    """A ``foxglove.CubePrimitive`` centred at (x, y, height/2): a box standing on z = 0."""
    return {
        "pose": pose(x_m, y_m, 0.5 * height_m, yaw_rad),
        "size": {"x": float(length_m), "y": float(width_m), "z": float(height_m)},
        "color": color(rgba),
    }


def text(
    x_m: float,
    y_m: float,
    z_m: float,
    label: str,
    *,
    rgba: Rgba = (1.0, 1.0, 1.0, 1.0),
    font_size_px: float = 14.0,
) -> dict[str, Any]:
    """A ``foxglove.TextPrimitive``: ``label`` facing the camera, ``font_size_px`` on screen."""
    return {
        "pose": pose(x_m, y_m, z_m),
        "billboard": True,
        "font_size": float(font_size_px),
        "scale_invariant": True,
        "color": color(rgba),
        "text": str(label),
    }


def arrow(
    x_m: float,
    y_m: float,
    yaw_rad: float,
    length_m: float,
    *,
    rgba: Rgba,
    z_m: float = 0.0,
    shaft_diameter_m: float = 0.2,
) -> dict[str, Any]:
    """A ``foxglove.ArrowPrimitive`` from (x, y, z) pointing at ``yaw_rad``, ``length_m`` long
    in all (shaft 80 %, head 20 %; a velocity arrow: yaw of the velocity, length speed * dt)."""
    length = max(float(length_m), 0.0)
    return {
        "pose": pose(x_m, y_m, z_m, yaw_rad),
        "shaft_length": 0.8 * length,
        "shaft_diameter": float(shaft_diameter_m),
        "head_length": 0.2 * length,
        "head_diameter": 2.0 * float(shaft_diameter_m),
        "color": color(rgba),
    }


def entity(
    stamp: Stamp,
    frame_id: str,
    entity_id: str,
    *,
    lifetime_ns: int = 0,
    cubes: Sequence[dict[str, Any]] = (),
    texts: Sequence[dict[str, Any]] = (),
    arrows: Sequence[dict[str, Any]] = (),
    metadata: Mapping[str, str] | None = None,
) -> dict[str, Any]:
    """A ``foxglove.SceneEntity``; it replaces an earlier entity of the same id, and
    disappears ``lifetime_ns`` after ``stamp`` (0: stays until replaced or deleted)."""
    return {
        "timestamp": dict(stamp),
        "frame_id": frame_id,
        "id": entity_id,
        "lifetime": stamp_ns(int(lifetime_ns)),
        "frame_locked": False,
        "metadata": [{"key": k, "value": v} for k, v in (metadata or {}).items()],
        "arrows": list(arrows),
        "cubes": list(cubes),
        "spheres": [],
        "cylinders": [],
        "lines": [],
        "triangles": [],
        "texts": list(texts),
        "models": [],
    }


def deletion(stamp: Stamp, entity_id: str | None = None) -> dict[str, Any]:
    """A ``foxglove.SceneEntityDeletion``: of ``entity_id``, or of every entity (None)."""
    return {
        "timestamp": dict(stamp),
        "type": DELETE_ALL if entity_id is None else DELETE_MATCHING_ID,
        "id": "" if entity_id is None else entity_id,
    }


def scene_update(
    entities: Sequence[dict[str, Any]], deletions: Sequence[dict[str, Any]] = ()
) -> dict[str, Any]:
    """A ``foxglove.SceneUpdate`` message: entities to add or replace, deletions to apply."""
    return {"deletions": list(deletions), "entities": list(entities)}
