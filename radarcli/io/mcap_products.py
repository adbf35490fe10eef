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
``/radar/tracks`` (radarcli.TrackList)
    One per cycle: every live track (id, status, filtered x, y, vx, vy, range, azimuth,
    radial velocity, the index of its target this cycle); targets carry ``track_id``.
``/radar/tracks/scene`` (foxglove.SceneUpdate)
    The confirmed and coasting tracks for the 3D panel: a box, a ``track <id>`` label and a
    velocity arrow each (:mod:`radarcli.io.mcap_tracks`).
``/ground_truth/targets`` (radarcli.GroundTruth)
    Copied through from a simulated input.
``/tf`` (foxglove.FrameTransform)
    Only when the input knows the host's motion (a simulated recording's
    ``host_speed_mps``): one per cycle, ``map`` -> ``radar``, the radar at
    ``x = host_speed_mps * (t - t0)`` along +x of ``map`` (t0: the first cycle), so that
    with ``map`` as the 3D panel's display frame the road stands still and the host moves.
``/ground_truth/scene`` (foxglove.SceneUpdate)
    The same ground truth for the 3D panel: per object a translucent green box of a car's
    size (:data:`radarcli.io.foxglove_json.TRUTH_BOX_M`) on the ground at its x, y and a
    label with its id and range (:mod:`radarcli.io.foxglove_scene`). Each entity lives 1.5
    cycle periods, so an object that leaves the field of view disappears. The JSON of
    this and of the other small Foxglove channels: :mod:`radarcli.io.foxglove_json`.

Why protobuf for the image and the grid, JSON for the rest: see
:mod:`radarcli.io.foxglove_proto` (base64 in JSON costs a fifth more bytes and time on the
bulk; the small channels stay readable with ``json`` alone).

Chunks are zstd level 1 (:mod:`radarcli.io.mcap_writer`): about 10 % bigger
than the ``mcap`` library's level 3 and 2.5 times faster, which is most of
the writer's time per cycle.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import IO, Any

import numpy as np

from radarcli import __version__
from radarcli.io import foxglove_scene as scene
from radarcli.io.foxglove_grid import GridPlan, grid_plan
from radarcli.io.foxglove_image import ColourScale, db_to_levels, indexed_png
from radarcli.io.foxglove_json import (
    FRAME_ID,
    POINT_NAMES,
    TRUTH_LIFETIME_CYCLES,
    dumps,
    host_transform_json,
    points_message,
    truth_entity_template,
    truth_scene,
    truth_scene_json,
)
from radarcli.io.json_fast import require_finite, require_finite_tree
from radarcli.io.mcap_tracks import TrackSceneEncoder, track_list_message
from radarcli.io.mcap_writer import McapWriter
from radarcli.io.products import ProductWriter
from radarcli.io.schemas import schema_bytes
from radarcli.products import CycleResult, TargetList

CHUNK_SIZE_BYTES = 4 * 1024 * 1024
ZSTD_LEVEL = 1
_TOPICS = {
    "/radar/pipeline": "radarcli.Pipeline",
    "/radar/targets": "radarcli.TargetList",
    "/radar/targets/points": "foxglove.PointCloud",
    "/radar/tracks": "radarcli.TrackList",
    "/radar/tracks/scene": "foxglove.SceneUpdate",
}
#: Registered with the first cycle that has ground truth (a simulated input), so that the
#: output of a real recording has no empty ground-truth channels.
_TRUTH_TOPICS = {
    "/ground_truth/targets": "radarcli.GroundTruth",
    "/ground_truth/scene": "foxglove.SceneUpdate",
}
_IMAGE_TOPICS = {"/radar/image": "foxglove.CompressedImage", "/radar/grid": "foxglove.Grid"}


def _number_or_null(value: float) -> float | None:
    """A float for JSON, None (``null``) for NaN, which JSON cannot hold."""
    return None if math.isnan(value) else value


_TARGET_KEYS = ("range_m", "azimuth_deg", "x_m", "y_m", "power_db", "snr_db")


def target_list_message(index: int, stamp: dict[str, int], targets: TargetList) -> dict[str, Any]:
    """The ``radarcli.TargetList`` message of one cycle's targets (JSON-ready; a radial
    velocity that was not estimated (NaN) is None; any other NaN or an infinity raises
    ValueError, JSON having neither)."""
    tg = targets
    floats = [c.tolist() for c in (tg.range, tg.azimuth, tg.x, tg.y, tg.power, tg.snr)]
    velocity = [_number_or_null(v) for v in tg.radial_velocity.tolist()]
    require_finite(
        f"/radar/targets cycle {index}",
        **dict(zip(_TARGET_KEYS, floats, strict=True)),
        radial_velocity_mps=[0.0 if v is None else v for v in velocity],
    )
    rows = zip(*floats, velocity, tg.cluster_size.tolist(), tg.track_id.tolist(), strict=True)
    return {
        "cycle_index": int(index),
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
                "radial_velocity_mps": v,
                "cluster_size": n,
                "track_id": k,
            }
            for r, az, x, y, pw, snr, v, n, k in rows
        ],
    }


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
        if host_speed_mps is not None and not math.isfinite(host_speed_mps):
            raise ValueError(f"host_speed_mps = {host_speed_mps!r} must be finite or None")
        self.colour_scale = ColourScale() if colour_scale is None else colour_scale
        self.host_speed_mps = host_speed_mps
        self._t0_ns: int | None = None  # the first cycle's log time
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
        self._truth_template = truth_entity_template(self._truth_lifetime_ns)
        self._track_scene = TrackSceneEncoder(FRAME_ID)

    def _open(self, tmp: Path) -> None:
        self._stream = open(tmp, "wb")  # closed in _close
        w = McapWriter(self._stream, chunk_size_bytes=CHUNK_SIZE_BYTES, zstd_level=ZSTD_LEVEL)
        w.start(profile="", library=f"radarcli {__version__}")
        self._writer = w
        topics = {**_TOPICS, **(_IMAGE_TOPICS if self.image else {})}
        if self.host_speed_mps is not None:
            topics["/tf"] = "foxglove.FrameTransform"
        for topic, schema in topics.items():
            self._register(topic, schema)
        w.add_metadata(
            "radarcli",
            {"radarcli_version": __version__, "source": self.source, "kind": "process"},
        )
        if self.image:
            from radarcli.io import foxglove_proto

            self._grid = grid_plan(self.range_m, self.azimuth_deg)
            self._grid_encoder = foxglove_proto.GridEncoder(self._grid, FRAME_ID)

    def _register(self, topic: str, schema: str) -> None:
        """Add the channel ``topic`` with its schema (protobuf for the image topics)."""
        w = self._writer
        assert w is not None
        if topic in _IMAGE_TOPICS:
            from radarcli.io import foxglove_proto  # protobuf is slow to import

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

    def _close(self, ok: bool) -> None:
        try:
            if ok and self._writer is not None:
                self._writer.finish()
        finally:
            if self._stream is not None:
                self._stream.close()
                self._stream = None

    def _add(
        self, topic: str, ns: int, payload: dict[str, Any] | tuple[bytes, ...] | bytes
    ) -> None:
        """Add one message at ``ns`` (log and publish time, ns): a dict to encode as JSON,
        or its bytes (or their pieces)."""
        assert self._writer is not None  # write() checked require_open()
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=ns,
            publish_time=ns,
            sequence=self._seq[topic],
            data=dumps(payload) if isinstance(payload, dict) else payload,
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

    def _write_image(self, result: CycleResult, ns: int) -> None:
        if result.image_db is None:
            raise ValueError("image output requested but the result has no image")
        from radarcli.io.foxglove_proto import compressed_image

        assert self._grid is not None and self._grid_encoder is not None
        levels = db_to_levels(result.image_db, self.colour_scale)
        png = indexed_png(levels[::-1, ::-1])
        self._add("/radar/image", ns, compressed_image(ns, FRAME_ID, png))
        self._add("/radar/grid", ns, self._grid_encoder(ns, self._grid.cells(levels).data))

    def _write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle; ``truth`` is the input's ground truth (TruthObjects) or None."""
        ns = result.log_time_ns  # the input's log time, exact when the reader gave it
        stamp = scene.stamp_ns(ns)
        if not self._wrote_pipeline:
            pipeline = self._pipeline_message()
            require_finite_tree("/radar/pipeline", pipeline)
            self._add("/radar/pipeline", ns, pipeline)
            self._wrote_pipeline = True
            self._t0_ns = ns
        if self.host_speed_mps is not None:
            assert self._t0_ns is not None
            x_m = self.host_speed_mps * ((ns - self._t0_ns) / 1e9)
            self._add("/tf", ns, host_transform_json(stamp, x_m))
        if self.image:
            self._write_image(result, ns)
        self._write_targets(result, ns, stamp)
        self._add(
            "/radar/tracks", ns, track_list_message(result.index, stamp, FRAME_ID, result.tracks)
        )
        self._add("/radar/tracks/scene", ns, self._track_scene(stamp, result.tracks))
        if truth is not None:
            if "/ground_truth/targets" not in self._channels:  # registered with the first truth
                for topic, schema in _TRUTH_TOPICS.items():
                    self._register(topic, schema)
            self._add(
                "/ground_truth/targets",
                ns,
                {
                    "cycle_index": int(result.index),
                    "timestamp": stamp,
                    "objects": [o.as_dict() for o in truth],
                },
            )
            if self._truth_template is None:
                scene_json = dumps(truth_scene(stamp, truth, self._truth_lifetime_ns))
            else:
                scene_json = truth_scene_json(stamp, truth, self._truth_template)
            self._add("/ground_truth/scene", ns, scene_json)

    def _write_targets(self, result: CycleResult, ns: int, stamp: dict[str, int]) -> None:
        tg = result.targets
        self._add("/radar/targets", ns, target_list_message(result.index, stamp, tg))
        pts = np.zeros((len(tg), len(POINT_NAMES)), dtype="<f4")
        pts[:, 0], pts[:, 1], pts[:, 3], pts[:, 4] = tg.x, tg.y, tg.power, tg.snr
        pts[:, 5] = tg.radial_velocity
        self._add("/radar/targets/points", ns, points_message(stamp, pts))
