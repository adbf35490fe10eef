"""MCAP output of ``radarcli process``.

Channels (all JSON messages with their JSON Schema embedded, so Foxglove and
any MCAP reader decode them without radarcli):

``/radar/pipeline`` (radarcli.Pipeline)
    One message: resolved configuration and the image axes.
``/radar/image`` (foxglove.RawImage, 32FC1)
    One per cycle: the spectrum in dB, rows = range (far at the top), columns
    = azimuth (left first), so Foxglove's Image panel shows a bird's-eye view;
    values keep 12 mantissa bits (:mod:`radarcli.io.precision`).
    This is the only copy of the bulk image: the axes live once in
    ``/radar/pipeline`` instead of a second, radarcli-specific image message.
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

Chunks are zstd level 1 (:mod:`radarcli.io.mcap_writer`): about 10 % bigger
than the ``mcap`` library's level 3 and 2.5 times faster, which is most of
the writer's time per cycle.
"""

from __future__ import annotations

import base64
import dataclasses
import json
import math
from pathlib import Path
from typing import IO, Any

import numpy as np
from numpy.typing import NDArray

from radarcli import __version__
from radarcli.io.mcap_writer import McapWriter
from radarcli.io.precision import round_mantissa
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


def _stamp(time_s: float) -> dict[str, int]:
    ns = round(time_s * 1e9)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def _truth_fields(obj: Any) -> dict[str, Any]:
    """A ground-truth object's fields (flat scalars: no deep copy as in ``asdict``)."""
    return {f.name: getattr(obj, f.name) for f in dataclasses.fields(obj)}


def _number_or_null(value: float) -> float | None:
    """A float for JSON, None (``null``) for NaN, which JSON cannot hold."""
    return None if math.isnan(value) else value


def _dumps(obj: Any) -> bytes:
    return json.dumps(obj, separators=(",", ":"), allow_nan=False).encode()


def image_message(stamp: dict[str, int], image: NDArray[np.float32]) -> tuple[bytes, ...]:
    """The foxglove.RawImage JSON of one (rows, cols) little-endian float32 ``image``,
    in pieces to concatenate (:meth:`McapWriter.add_message` takes them as they are).

    The same bytes as ``_dumps`` of the message dict, built without passing the
    ~550 kB base64 string through ``json``: base64's alphabet (``A-Z a-z 0-9 + /
    =``) needs no escaping in a JSON string, so the encoded bytes go in as they
    are, and neither json nor a concatenation scans or copies them.
    """
    if image.dtype != np.dtype("<f4") or image.ndim != 2 or not image.flags.c_contiguous:
        raise ValueError(
            f"image must be a C-contiguous 2-D little-endian float32 array, "
            f"got {image.dtype} {image.shape}"
        )
    h, w = image.shape
    head = _dumps(
        {
            "timestamp": stamp,
            "frame_id": FRAME_ID,
            "width": w,
            "height": h,
            "encoding": "32FC1",
            "step": 4 * w,
        }
    )
    return (head[:-1] + b',"data":"', base64.b64encode(image.data), b'"}')


class McapProductWriter(ProductWriter):
    """Streams one ``process`` output to MCAP, atomically (see ProductWriter)."""

    def __init__(self, path: str | Path, **kwargs: Any) -> None:
        super().__init__(path, **kwargs)
        self._stream: IO[bytes] | None = None
        self._writer: McapWriter | None = None
        self._channels: dict[str, int] = {}
        self._seq: dict[str, int] = {}
        self._wrote_pipeline = False

    def _open(self, tmp: Path) -> None:
        self._stream = open(tmp, "wb")  # closed in _close
        w = McapWriter(self._stream, chunk_size_bytes=CHUNK_SIZE_BYTES, zstd_level=ZSTD_LEVEL)
        w.start(profile="", library=f"radarcli {__version__}")
        topics = {
            "/radar/pipeline": "radarcli.Pipeline",
            "/radar/targets": "radarcli.TargetList",
            "/radar/targets/points": "foxglove.PointCloud",
            "/ground_truth/targets": "radarcli.GroundTruth",
        }
        if self.image:
            topics["/radar/image"] = "foxglove.RawImage"
        for topic, schema in topics.items():
            sid = w.register_schema(name=schema, encoding="jsonschema", data=schema_bytes(schema))
            self._channels[topic] = w.register_channel(
                topic=topic, message_encoding="json", schema_id=sid
            )
            self._seq[topic] = 0
        w.add_metadata(
            "radarcli",
            {"radarcli_version": __version__, "source": self.source, "kind": "process"},
        )
        self._writer = w

    def _close(self, ok: bool) -> None:
        try:
            if ok and self._writer is not None:
                self._writer.finish()
        finally:
            if self._stream is not None:
                self._stream.close()
                self._stream = None

    def _add(self, topic: str, time_s: float, payload: dict[str, Any] | tuple[bytes, ...]) -> None:
        """Add one message: a dict to encode as JSON, or the pieces of its JSON bytes."""
        assert self._writer is not None, "write() outside the with block"
        ns = round(time_s * 1e9)
        self._writer.add_message(
            channel_id=self._channels[topic],
            log_time=ns,
            publish_time=ns,
            sequence=self._seq[topic],
            data=payload if isinstance(payload, tuple) else _dumps(payload),
        )
        self._seq[topic] += 1

    def _write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle; ``truth`` is the input's ground truth (TruthObjects) or None."""
        t = result.time_s
        stamp = _stamp(t)
        if not self._wrote_pipeline:
            self._add(
                "/radar/pipeline",
                t,
                {
                    "source": self.source,
                    "radarcli_version": __version__,
                    "pipeline": self.pipeline_config,
                    "radar": self.radar_config,
                    "image_rows_range_m": self.range_m[::-1].tolist(),
                    "image_cols_azimuth_deg": self.azimuth_deg[::-1].tolist(),
                    "image_topic": "/radar/image" if self.image else None,
                    "image_units": "dB",
                },
            )
            self._wrote_pipeline = True
        if self.image:
            if result.image_db is None:
                raise ValueError("image output requested but the result has no image")
            img = round_mantissa(result.image_db[::-1, ::-1]).astype("<f4", copy=False)
            self._add("/radar/image", t, image_message(stamp, img))
        tg = result.targets
        self._add(
            "/radar/targets",
            t,
            {
                "cycle_index": int(result.index),
                "timestamp": stamp,
                "frame_id": FRAME_ID,
                "targets": [
                    {
                        "range_m": float(tg.range[i]),
                        "azimuth_deg": float(tg.azimuth[i]),
                        "x_m": float(tg.x[i]),
                        "y_m": float(tg.y[i]),
                        "power_db": float(tg.power[i]),
                        "snr_db": float(tg.snr[i]),
                        "radial_velocity_mps": _number_or_null(float(tg.radial_velocity[i])),
                        "cluster_size": int(tg.cluster_size[i]),
                        "track_id": int(tg.track_id[i]),
                    }
                    for i in range(len(tg))
                ],
            },
        )
        pts = np.zeros((len(tg), len(_POINT_NAMES)), dtype="<f4")
        pts[:, 0], pts[:, 1], pts[:, 3], pts[:, 4] = tg.x, tg.y, tg.power, tg.snr
        pts[:, 5] = tg.radial_velocity
        self._add(
            "/radar/targets/points",
            t,
            {
                "timestamp": stamp,
                "frame_id": FRAME_ID,
                "pose": {
                    "position": {"x": 0.0, "y": 0.0, "z": 0.0},
                    "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                },
                "point_stride": POINT_STRIDE,
                "fields": _POINT_FIELDS,
                "data": base64.b64encode(pts.tobytes()).decode("ascii"),
            },
        )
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
