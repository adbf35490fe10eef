"""JSON encoding of the small Foxglove channels of a process output, fast.

``/radar/targets/points`` (foxglove.PointCloud), ``/ground_truth/scene``
(foxglove.SceneUpdate) and ``/tf`` (foxglove.FrameTransform) are written every cycle, so
their constant parts are encoded once: :func:`points_message` and :func:`with_data` put
base64 payloads into JSON without passing them through ``json``, and :class:`JsonTemplate`
fills a message's varying values into its pre-encoded text. Each function here gives the
bytes of ``dumps`` of the message dict (the tests check it byte for byte); the dicts
themselves come from :func:`truth_scene`, :func:`host_transform` and
:mod:`radarcli.io.foxglove_scene`.
"""

from __future__ import annotations

import base64
import functools
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.io import foxglove_scene as scene
from radarcli.io.json_fast import JsonTemplate, dumps, number_texts, string_text
from radarcli.products import TruthObject

FRAME_ID = "radar"
_FLOAT32 = 7  # foxglove.NumericType.FLOAT32
POINT_NAMES = ("x", "y", "z", "power", "snr", "radial_velocity")
_POINT_FIELDS = [
    {"name": name, "offset": 4 * i, "type": _FLOAT32} for i, name in enumerate(POINT_NAMES)
]
POINT_STRIDE = 4 * len(POINT_NAMES)
#: Ground-truth box: length (x), width (y), height (z) in m, a car's size.
TRUTH_BOX_M = (4.5, 1.8, 1.5)
#: Ground-truth colour (RGBA, 0..1): translucent green (the tracks have their own colour).
TRUTH_RGBA = (0.2, 0.9, 0.3, 0.5)
#: Lifetime of a ground-truth entity, in cycle periods.
TRUTH_LIFETIME_CYCLES = 1.5

#: The constant part of every point cloud message, as JSON (after the timestamp).
_POINTS_TAIL = dumps(
    {
        "frame_id": FRAME_ID,
        "pose": scene.pose(0.0, 0.0),
        "point_stride": POINT_STRIDE,
        "fields": _POINT_FIELDS,
    }
)[1:-1]


def points_message(stamp: dict[str, int], points: NDArray[np.float32]) -> tuple[bytes, ...]:
    """The foxglove.PointCloud JSON of (n, 6) little-endian float32 ``points`` (x, y, z,
    power, snr, radial_velocity), in pieces: the bytes of :func:`with_data` of the message
    dict, with its constant part encoded once."""
    head = b'{"timestamp":{"sec":%d,"nsec":%d},' % (stamp["sec"], stamp["nsec"])
    return (head + _POINTS_TAIL + b',"data":"', base64.b64encode(points.data), b'"}')


def with_data(message: dict[str, Any], data: bytes | memoryview) -> tuple[bytes, ...]:
    """The JSON of ``message`` plus a last field ``"data"`` (base64 of ``data``), in pieces
    to concatenate (:meth:`McapWriter.add_message` takes them as they are).

    The same bytes as ``dumps`` of the message with ``data`` added, built without
    passing the base64 string through ``json``: base64's alphabet (``A-Z a-z 0-9 + / =``)
    needs no escaping in a JSON string, so neither json nor a concatenation scans it.
    """
    head = dumps(message)
    sep = b',"data":"' if message else b'"data":"'
    return (head[:-1] + sep, base64.b64encode(data), b'"}')


def host_transform(stamp: dict[str, int], x_m: float) -> dict[str, Any]:
    """The foxglove.FrameTransform ``map`` -> ``radar`` of a host ``x_m`` along map's +x."""
    return {
        "timestamp": stamp,
        "parent_frame_id": "map",
        "child_frame_id": FRAME_ID,
        "translation": {"x": float(x_m), "y": 0.0, "z": 0.0},
        "rotation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
    }


def _truth_label(o: Any) -> str:
    return f"{o.object_id} {o.range_m:.1f} m"


def truth_scene(
    stamp: dict[str, int], truth: Any, lifetime_ns: int, *, label: str | None = None
) -> dict[str, Any]:
    """The foxglove.SceneUpdate of one cycle's ground truth: a box and a label per object
    (``label``: the text of every label instead of "id range")."""
    length, width, height = TRUTH_BOX_M
    return scene.scene_update(
        [
            scene.entity(
                stamp,
                FRAME_ID,
                f"truth/{o.object_id}",
                lifetime_ns=lifetime_ns,
                cubes=[
                    scene.cube(
                        o.x_m,
                        o.y_m,
                        length_m=length,
                        width_m=width,
                        height_m=height,
                        rgba=TRUTH_RGBA,
                    )
                ],
                texts=[
                    scene.text(
                        o.x_m,
                        o.y_m,
                        height + 0.5,
                        _truth_label(o) if label is None else label,
                        rgba=(*TRUTH_RGBA[:3], 1.0),
                    )
                ],
            )
            for o in truth
        ]
    )


# sentinels of the templates' slots: JSON texts that occur nowhere else in the messages
_SEC, _NSEC, _X, _Y = 3_141_592_653, 271_828_182, 1_234_567.125, -7_654_321.375
_ID, _LABEL = "\x01id\x01", "\x01label\x01"
_SLOTS: dict[str, Any] = {"sec": _SEC, "nsec": _NSEC, "id": _ID, "x": _X, "y": _Y, "label": _LABEL}


def truth_entity_template(lifetime_ns: int) -> JsonTemplate | None:
    """The template of one truth entity, or None if a sentinel collides with a constant
    of the message (checked on a probe: the template must give ``dumps``'s bytes)."""
    obj = TruthObject(_ID, _X, _Y, 1.0, 0.0, 0.0)
    (entity,) = truth_scene({"sec": _SEC, "nsec": _NSEC}, [obj], lifetime_ns, label=_LABEL)[
        "entities"
    ]
    template = JsonTemplate(entity, _SLOTS)
    probe = (TruthObject('a "b"', -3.25, 17.0, 17.3, 100.8, 0.0),)
    stamp = {"sec": 12, "nsec": 34}
    ok = truth_scene_json(stamp, probe, template) == dumps(truth_scene(stamp, probe, lifetime_ns))
    return template if ok else None


_TF_TEMPLATE = JsonTemplate(
    host_transform({"sec": _SEC, "nsec": _NSEC}, _X), {"sec": _SEC, "nsec": _NSEC, "x": _X}
)


@functools.lru_cache(maxsize=4096)
def _id_text(object_id: str) -> bytes:
    """:func:`string_text` of an object id (the same few ids every cycle)."""
    return string_text(object_id)


def truth_scene_json(stamp: dict[str, int], truth: Any, template: JsonTemplate) -> bytes:
    """``dumps(truth_scene(stamp, truth, lifetime_ns))``, from the entity ``template`` of
    that lifetime (:func:`truth_entity_template`)."""
    sec, nsec = b"%d" % stamp["sec"], b"%d" % stamp["nsec"]
    xy = number_texts([float(v) for o in truth for v in (o.x_m, o.y_m)])
    entities = []
    for i, o in enumerate(truth):
        ident = _id_text(o.object_id)
        # the label "<id> <range, 1 decimal> m": "%.1f" writes nothing JSON must escape
        label = ident + b" %.1f m" % o.range_m
        values = {"sec": sec, "nsec": nsec, "id": ident, "x": xy[2 * i], "y": xy[2 * i + 1]}
        entities.append(template.fill({**values, "label": label}))
    return b'{"deletions":[],"entities":[' + b",".join(entities) + b"]}"


def host_transform_json(stamp: dict[str, int], x_m: float) -> bytes:
    """``dumps(host_transform(stamp, x_m))``, from a template."""
    (x,) = number_texts([float(x_m)])
    return _TF_TEMPLATE.fill({"sec": b"%d" % stamp["sec"], "nsec": b"%d" % stamp["nsec"], "x": x})
