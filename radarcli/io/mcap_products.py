"""MCAP output of ``radarcli process``.

Channels (JSON messages with their JSON Schema embedded, and two protobuf channels with
their ``FileDescriptorSet`` embedded, so Foxglove and any MCAP reader decode them without
radarcli):

``/radar/pipeline`` (radarcli.Pipeline)
    One message: resolved configuration and the image axes.
``/radar/image`` (foxglove.CompressedImage, protobuf, PNG)
    One per cycle: the spectrum in dB as a colour image that Foxglove's Image panel shows
    as it is: rows = range (far at the top, so range increases upwards as in the paper's
    Fig. 6), columns = azimuth (left, positive, first); an 8-bit indexed PNG whose colours
    are the turbo map over the fixed dB range of ``image_colour_scale`` in
    ``/radar/pipeline`` (:mod:`radarcli.io.foxglove_image`). The exact float values are
    in the HDF5 output; here a colour level is the dB value within half a step
    (``step_db / 2``, 0.1 dB by default).
``/radar/grid`` (foxglove.Grid, protobuf)
    One per cycle: the same image resampled to square Cartesian cells in frame
    ``radar`` for Foxglove's 3D panel, a bird's-eye view (:mod:`radarcli.io.foxglove_grid`;
    geometry in ``grid`` of ``/radar/pipeline``).
``/radar/targets`` (radarcli.TargetList)
    One per cycle: range, azimuth, x, y, power, SNR, radial velocity and
    cluster size of every target. JSON has no NaN, so a radial velocity that
    was not estimated is ``null``.
``/radar/targets/points`` (foxglove.PointCloud)
    The same targets as points for Foxglove's 3D panel, float32 fields ``x``,
    ``y``, ``z`` (0), ``power``, ``snr``, ``radial_velocity`` (NaN when not
    estimated: binary data, so no JSON limit). This repeats the target list on
    purpose: it is a few dozen bytes per target, and the 3D panel only
    understands Foxglove's schemas.
``/ground_truth/targets`` (radarcli.GroundTruth)
    Copied through from a simulated input.
``/tf`` (foxglove.FrameTransform)
    Only when the input knows the host's motion (a simulated recording's
    ``host_speed_mps``): one per cycle, ``map`` -> ``radar``, the radar at
    ``x = host_speed_mps * (t - t0)`` along +x of ``map`` (t0: the first cycle), so that
    with ``map`` as the 3D panel's display frame the road stands still and the host moves.
``/ground_truth/scene`` (foxglove.SceneUpdate)
    The same ground truth for the 3D panel: per object a translucent green box of a car's
    size (:data:`TRUTH_BOX_M`) on the ground at its x, y and a label with its id and range
    (:mod:`radarcli.io.foxglove_scene`). Each entity lives 1.5 cycle periods, so an object
    that leaves the field of view disappears.

Why protobuf for the image and the grid, JSON for the rest: see
:mod:`radarcli.io.foxglove_proto` (base64 in JSON costs a fifth more bytes and time on the
bulk; the small channels stay readable with ``json`` alone).

Chunks are zstd level 1 (:mod:`radarcli.io.mcap_writer`): about 10 % bigger
than the ``mcap`` library's level 3 and 2.5 times faster, which is most of
the writer's time per cycle.
"""

from __future__ import annotations

import base64
import json
import math
import re
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from radarcli import __version__
from radarcli.io import foxglove_scene as scene
from radarcli.io.foxglove_grid import GridPlan, grid_plan
from radarcli.io.foxglove_image import ColourScale, db_to_levels, indexed_png
from radarcli.io.mcap_codec import TruthObject
from radarcli.io.mcap_writer import McapWriter
from radarcli.io.products import ProductWriter
from radarcli.io.schemas import schema_bytes
from radarcli.products import CycleResult

FRAME_ID = "radar"
CHUNK_SIZE_BYTES = 4 * 1024 * 1024
ZSTD_LEVEL = 1
_FLOAT32 = 7  # foxglove.NumericType.FLOAT32
_POINT_NAMES = ("x", "y", "z", "power", "snr", "radial_velocity")
_POINT_FIELDS = [
    {"name": name, "offset": 4 * i, "type": _FLOAT32} for i, name in enumerate(_POINT_NAMES)
]
POINT_STRIDE = 4 * len(_POINT_NAMES)
#: Ground-truth box: length (x), width (y), height (z) in m, a car's size.
TRUTH_BOX_M = (4.5, 1.8, 1.5)
#: Ground-truth colour (RGBA, 0..1): translucent green (the tracks have their own colour).
TRUTH_RGBA = (0.2, 0.9, 0.3, 0.5)
#: Lifetime of a ground-truth entity, in cycle periods.
TRUTH_LIFETIME_CYCLES = 1.5

_TOPICS = {
    "/radar/pipeline": "radarcli.Pipeline",
    "/radar/targets": "radarcli.TargetList",
    "/radar/targets/points": "foxglove.PointCloud",
    "/ground_truth/targets": "radarcli.GroundTruth",
    "/ground_truth/scene": "foxglove.SceneUpdate",
}
_IMAGE_TOPICS = {"/radar/image": "foxglove.CompressedImage", "/radar/grid": "foxglove.Grid"}


def _stamp(time_s: float) -> dict[str, int]:
    return scene.stamp_ns(round(time_s * 1e9))


def _truth_fields(obj: Any) -> dict[str, Any]:
    """A ground-truth object's fields, in order (flat scalars: no deep copy as in
    ``asdict``; a dataclass's ``__dict__`` holds exactly its fields)."""
    return dict(vars(obj))


def _number_or_null(value: float) -> float | None:
    """A float for JSON, None (``null``) for NaN, which JSON cannot hold."""
    return None if math.isnan(value) else value


_ENCODE = json.JSONEncoder(separators=(",", ":"), allow_nan=False).encode


def _dumps(obj: Any) -> bytes:
    """Compact JSON bytes (no NaN: JSON has none); one encoder for every message."""
    return _ENCODE(obj).encode()


#: The constant part of every point cloud message, as JSON (after the timestamp).
_POINTS_TAIL = _dumps(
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

    The same bytes as ``_dumps`` of the message with ``data`` added, built without
    passing the base64 string through ``json``: base64's alphabet (``A-Z a-z 0-9 + / =``)
    needs no escaping in a JSON string, so neither json nor a concatenation scans it.
    """
    head = _dumps(message)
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


def _json_inner(text: str) -> str:
    """JSON text of a string without its quotes (escaped as ``json`` escapes it)."""
    return _ENCODE(text)[1:-1]


class JsonTemplate:
    """The compact JSON of a message dict whose ``slots`` vary per message, encoded once.

    ``message`` holds each slot's sentinel value (from ``slots``: name -> a sentinel
    whose JSON text occurs nowhere else); :meth:`fill` returns the JSON text with every
    occurrence of a sentinel replaced by the given JSON text (``float.__repr__`` of a
    float, :func:`_json_inner` of a string: what ``json`` itself writes), which equals
    ``_dumps`` of the message with those values, at a fraction of the cost.
    """

    def __init__(self, message: dict[str, Any], slots: dict[str, Any]) -> None:
        text = _ENCODE(message)
        # a string slot is matched (and filled) inside its quotes: it may be part of a string
        names = {
            _ENCODE(v)[1:-1] if isinstance(v, str) else _ENCODE(v): k for k, v in slots.items()
        }
        parts = re.split("(" + "|".join(re.escape(t) for t in names) + ")", text)
        self._literals = parts[0::2]
        self._names = [names[p] for p in parts[1::2]]

    def fill(self, values: dict[str, str]) -> str:
        """The JSON text with each slot's JSON ``values[name]``."""
        out = [self._literals[0]]
        for name, literal in zip(self._names, self._literals[1:], strict=True):
            out.append(values[name])
            out.append(literal)
        return "".join(out)


# sentinels of the templates' slots: JSON texts that occur nowhere else in the messages
_SEC, _NSEC, _X, _Y = 3_141_592_653, 271_828_182, 1_234_567.125, -7_654_321.375
_ID, _LABEL = "\x01id\x01", "\x01label\x01"
_SLOTS: dict[str, Any] = {"sec": _SEC, "nsec": _NSEC, "id": _ID, "x": _X, "y": _Y, "label": _LABEL}


def _truth_entity_template(lifetime_ns: int) -> JsonTemplate | None:
    """The template of one truth entity, or None if a sentinel collides with a constant
    of the message (checked on a probe: the template must give ``_dumps``'s bytes)."""
    obj = TruthObject(_ID, _X, _Y, 1.0, 0.0, 0.0)
    (entity,) = truth_scene({"sec": _SEC, "nsec": _NSEC}, [obj], lifetime_ns, label=_LABEL)[
        "entities"
    ]
    template = JsonTemplate(entity, _SLOTS)
    probe = (TruthObject('a "b"', -3.25, 17.0, 17.3, 100.8, 0.0),)
    stamp = {"sec": 12, "nsec": 34}
    ok = truth_scene_json(stamp, probe, template) == _dumps(truth_scene(stamp, probe, lifetime_ns))
    return template if ok else None


_TF_TEMPLATE = JsonTemplate(
    host_transform({"sec": _SEC, "nsec": _NSEC}, _X), {"sec": _SEC, "nsec": _NSEC, "x": _X}
)


def truth_scene_json(stamp: dict[str, int], truth: Any, template: JsonTemplate) -> bytes:
    """``_dumps(truth_scene(stamp, truth, lifetime_ns))``, from the entity ``template`` of
    that lifetime (:func:`_truth_entity_template`)."""
    sec, nsec = str(stamp["sec"]), str(stamp["nsec"])
    entities = [
        template.fill(
            {
                "sec": sec,
                "nsec": nsec,
                "id": _json_inner(o.object_id),
                "x": float.__repr__(float(o.x_m)),
                "y": float.__repr__(float(o.y_m)),
                "label": _json_inner(_truth_label(o)),
            }
        )
        for o in truth
    ]
    return ('{"deletions":[],"entities":[' + ",".join(entities) + "]}").encode()


def host_transform_json(stamp: dict[str, int], x_m: float) -> bytes:
    """``_dumps(host_transform(stamp, x_m))``, from a template."""
    values = {"sec": str(stamp["sec"]), "nsec": str(stamp["nsec"]), "x": float.__repr__(float(x_m))}
    return _TF_TEMPLATE.fill(values).encode()


class McapProductWriter(ProductWriter):
    """Streams one ``process`` output to MCAP, atomically (see ProductWriter).

    ``colour_scale``: the dB range of the colour image and the grid (default
    :class:`ColourScale`'s 0..50 dB); ``host_speed_mps``: the host's speed along its x,
    m/s, for ``/tf`` (None: unknown, no ``/tf``); the other arguments are ProductWriter's.
    """

    def __init__(
        self,
        path: str | Path,
        *,
        colour_scale: ColourScale | None = None,
        host_speed_mps: float | None = None,
        **kwargs: Any,
    ) -> None:
        super().__init__(path, **kwargs)
        self.colour_scale = ColourScale() if colour_scale is None else colour_scale
        self.host_speed_mps = host_speed_mps
        self._t0_s: float | None = None
        self._stream: IO[bytes] | None = None
        self._writer: McapWriter | None = None
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._wrote_pipeline = False
        self._grid: GridPlan | None = None
        self._grid_encoder: Any = None  # a foxglove_proto.GridEncoder with images
        period_s = self.radar_config.get("cycle_period_s")
        self._truth_lifetime_ns = 0  # no known period: until replaced
        if isinstance(period_s, int | float) and math.isfinite(period_s) and period_s > 0:
            self._truth_lifetime_ns = round(TRUTH_LIFETIME_CYCLES * period_s * 1e9)
        self._truth_template = _truth_entity_template(self._truth_lifetime_ns)

    def _open(self, tmp: Path) -> None:
        self._stream = open(tmp, "wb")  # closed in _close
        w = McapWriter(self._stream, chunk_size_bytes=CHUNK_SIZE_BYTES, zstd_level=ZSTD_LEVEL)
        w.start(profile="", library=f"radarcli {__version__}")
        topics = {**_TOPICS, **(_IMAGE_TOPICS if self.image else {})}
        if self.host_speed_mps is not None:
            topics["/tf"] = "foxglove.FrameTransform"
        for topic, schema in topics.items():
            if topic in _IMAGE_TOPICS:
                from radarcli.io import foxglove_proto  # protobuf: 45 ms to import

                data = foxglove_proto.schema_data(schema)
                sid = w.register_schema(schema, encoding="protobuf", data=data)
                encoding = "protobuf"
            else:
                sid = w.register_schema(schema, encoding="jsonschema", data=schema_bytes(schema))
                encoding = "json"
            self._channels[topic] = w.register_channel(
                topic=topic, message_encoding=encoding, schema_id=sid
            )
            self._seq[topic] = 0
        w.add_metadata(
            "radarcli",
            {"radarcli_version": __version__, "source": self.source, "kind": "process"},
        )
        if self.image:
            from radarcli.io import foxglove_proto

            self._grid = grid_plan(self.range_m, self.azimuth_deg)
            self._grid_encoder = foxglove_proto.GridEncoder(self._grid, FRAME_ID)
        self._writer = w

    def _close(self, ok: bool) -> None:
        try:
            if ok and self._writer is not None:
                self._writer.finish()
        finally:
            if self._stream is not None:
                self._stream.close()
                self._stream = None

    def _add(
        self, topic: str, time_s: float, payload: dict[str, Any] | tuple[bytes, ...] | bytes
    ) -> None:
        """Add one message: a dict to encode as JSON, or its bytes (or their pieces)."""
        assert self._writer is not None, "write() outside the with block"
        ns = round(time_s * 1e9)
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=ns,
            publish_time=ns,
            sequence=self._seq[topic],
            data=_dumps(payload) if isinstance(payload, dict) else payload,
        )
        self._seq[topic] += 1

    def _pipeline_message(self) -> dict[str, Any]:
        return {
            "source": self.source,
            "radarcli_version": __version__,
            "pipeline": self.pipeline_config,
            "radar": self.radar_config,
            "image_rows_range_m": self.range_m[::-1].tolist(),
            "image_cols_azimuth_deg": self.azimuth_deg[::-1].tolist(),
            "image_topic": "/radar/image" if self.image else None,
            "image_units": "dB",
            "image_colour_scale": self.colour_scale.to_dict(),
            "grid_topic": "/radar/grid" if self.image else None,
            "grid": None if self._grid is None else self._grid.to_dict(),
        }

    def _write_image(self, result: CycleResult, t: float) -> None:
        if result.image_db is None:
            raise ValueError("image output requested but the result has no image")
        from radarcli.io.foxglove_proto import compressed_image

        assert self._grid is not None and self._grid_encoder is not None
        ns = round(t * 1e9)
        levels = db_to_levels(result.image_db, self.colour_scale)
        png = indexed_png(levels[::-1, ::-1])
        self._add("/radar/image", t, compressed_image(ns, FRAME_ID, png))
        self._add("/radar/grid", t, self._grid_encoder(ns, self._grid.cells(levels).data))

    def _write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle; ``truth`` is the input's ground truth (TruthObjects) or None."""
        t = result.time_s
        stamp = _stamp(t)
        if not self._wrote_pipeline:
            self._add("/radar/pipeline", t, self._pipeline_message())
            self._wrote_pipeline = True
            self._t0_s = t
        if self.host_speed_mps is not None:
            assert self._t0_s is not None
            x_m = self.host_speed_mps * (t - self._t0_s)
            self._add("/tf", t, host_transform_json(stamp, x_m))
        if self.image:
            self._write_image(result, t)
        self._write_targets(result, t, stamp)
        if truth is not None:
            self._add(
                "/ground_truth/targets",
                t,
                {
                    "cycle_index": int(result.index),
                    "timestamp": stamp,
                    "objects": [_truth_fields(o) for o in truth],
                },
            )
            if self._truth_template is None:
                scene_json = _dumps(truth_scene(stamp, truth, self._truth_lifetime_ns))
            else:
                scene_json = truth_scene_json(stamp, truth, self._truth_template)
            self._add("/ground_truth/scene", t, scene_json)

    def _write_targets(self, result: CycleResult, t: float, stamp: dict[str, int]) -> None:
        tg = result.targets
        self._add(
            "/radar/targets",
            t,
            {
                "cycle_index": int(result.index),
                "timestamp": stamp,
                "frame_id": FRAME_ID,
                "target_count": len(tg),
                "targets": [
                    {
                        "range_m": r,
                        "azimuth_deg": az,
                        "x_m": x,
                        "y_m": y,
                        "power_db": pw,
                        "snr_db": snr,
                        "radial_velocity_mps": _number_or_null(v),
                        "cluster_size": n,
                    }
                    for r, az, x, y, pw, snr, v, n in zip(
                        tg.range.tolist(),
                        tg.azimuth.tolist(),
                        tg.x.tolist(),
                        tg.y.tolist(),
                        tg.power.tolist(),
                        tg.snr.tolist(),
                        tg.radial_velocity.tolist(),
                        tg.cluster_size.tolist(),
                        strict=True,
                    )
                ],
            },
        )
        pts = np.zeros((len(tg), len(_POINT_NAMES)), dtype="<f4")
        pts[:, 0], pts[:, 1], pts[:, 3], pts[:, 4] = tg.x, tg.y, tg.power, tg.snr
        pts[:, 5] = tg.radial_velocity
        self._add("/radar/targets/points", t, points_message(stamp, pts))
