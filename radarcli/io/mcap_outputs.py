"""MCAP side of :mod:`radarcli.io.process_outputs`: column blocks and images of an MCAP output.

One linear pass over the file per call (:func:`radarcli.io.mcap_scan.iter_topic_messages`):
the target lists share their chunks with the images, so an index would not save reading.
"""

from __future__ import annotations

import json
import math
import struct
import zlib
from collections.abc import Callable, Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import RadarcliError, RecordingError, UsageError
from radarcli.io.hdf5_products import image_reference
from radarcli.io.process_outputs import (
    TRACK_COLUMNS,
    TRACK_STATUS,
    Columns,
    CycleImage,
    CycleSelection,
    NoImageError,
)

TARGETS_TOPIC = "/radar/targets"
TRACKS_TOPIC = "/radar/tracks"
IMAGE_TOPIC = "/radar/image"
TRUTH_TOPIC = "/ground_truth/targets"
PIPELINE_TOPIC = "/radar/pipeline"

#: MCAP TargetList field -> column.

_MCAP_TARGET_FIELDS = {
    "range_m": "range",
    "azimuth_deg": "azimuth",
    "x_m": "x",
    "y_m": "y",
    "power_db": "power",
    "snr_db": "snr",
    "radial_velocity_mps": "radial_velocity",
    "cluster_size": "cluster_size",
    "track_id": "track_id",
}
_MCAP_TRUTH_FIELDS = {
    "object_id": "object_id",
    "range_m": "range",
    "azimuth_deg": "azimuth",
    "x_m": "x",
    "y_m": "y",
    "radial_velocity_mps": "radial_velocity",
}
_INT_COLUMNS = {"cycle", "cluster_size", "track_id", "status", "target_index"}


def _messages(
    path: Path, topics: set[str], raw: frozenset[str] = frozenset()
) -> Iterator[tuple[str, Any, int]]:
    """``(topic, decoded JSON, log time ns)`` of ``topics`` in file order (one linear pass);
    the messages of ``raw`` topics (protobuf) come as their bytes."""
    from radarcli.io import mcap_scan

    with mcap_scan.open_binary(path) as stream:
        for topic, message in mcap_scan.iter_topic_messages(path, stream, topics):
            if topic in raw:
                yield topic, bytes(message.data), message.log_time
                continue
            try:
                obj = json.loads(message.data)
            except (UnicodeDecodeError, json.JSONDecodeError) as err:
                raise RecordingError(
                    f"{path}: {topic}: message is not valid JSON ({err})"
                ) from None
            if not isinstance(obj, dict):
                raise RecordingError(f"{path}: {topic}: message is not a JSON object")
            yield topic, obj, message.log_time


def start_ns(path: Path) -> int:
    """Log time of the first ``/radar/targets`` message (the output's first cycle), 0 if none.

    Warns (TruncatedRecordingWarning) when the file is cut short: what is read is
    what was complete.
    """
    from radarcli.io import mcap_scan
    from radarcli.io.mcap_info import warn_if_truncated_output

    view = mcap_scan.overview(path)
    if PIPELINE_TOPIC not in view.topics:
        raise RecordingError(
            f"{path}: channel {PIPELINE_TOPIC} is missing; not a radarcli process output"
        )
    warn_if_truncated_output(view, stacklevel=3)
    msg = mcap_scan.first_message(view, TARGETS_TOPIC)
    return 0 if msg is None else int(msg.log_time)


def has_topic(path: Path, topic: str) -> bool:
    """Whether the output has messages on ``topic`` (a channel without any does not count)."""
    from radarcli.io import mcap_scan

    return mcap_scan.overview(path).message_counts.get(topic, 0) > 0


def has_tracks(path: Path) -> bool:
    """Whether the output has ``/radar/tracks`` messages from a tracker (not ``"none"``)."""
    from radarcli.io import mcap_scan

    view = mcap_scan.overview(path)
    if view.message_counts.get(TRACKS_TOPIC, 0) == 0:
        return False
    first = mcap_scan.first_message(view, PIPELINE_TOPIC)
    try:
        pipe = json.loads(first.data) if first is not None else {}
        tracking = (pipe.get("pipeline") or {}).get("tracking") or {}
    except (AttributeError, ValueError):
        tracking = {}
    return tracking.get("tracker") != "none"


def _number(path: Path, topic: str, field: str, value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordingError(f"{path}: {topic}: field {field!r} = {value!r} is not a number")
    return float(value)


def _rows(path: Path, topic: str, obj: dict[str, Any], key: str, fields: dict[str, str]) -> Columns:
    """Columns of one message whose ``key`` is a list of objects (TargetList, GroundTruth)."""
    items = obj.get(key)
    if not isinstance(items, list):
        raise RecordingError(f"{path}: {topic}: field {key!r} is missing or not a list")
    out: Columns = {}
    for field, column in fields.items():
        if not items or field not in items[0]:
            continue
        values = [it.get(field) if isinstance(it, dict) else None for it in items]
        if column == "object_id":
            out[column] = np.array([str(v) for v in values], dtype=object)
        else:
            nums = [_number(path, topic, field, v) for v in values]
            out[column] = np.array(nums, dtype=np.int64 if column in _INT_COLUMNS else np.float64)
    return out


def _cycle(path: Path, topic: str, obj: dict[str, Any], log_ns: int) -> int:
    for key in ("cycle_index", "cycle"):
        value = obj.get(key)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    raise RecordingError(f"{path}: {topic}: field 'cycle_index' is missing or not an integer")


def blocks(
    path: Path, topic: str, select: CycleSelection, rows: Callable[[dict[str, Any]], Columns]
) -> Iterator[Columns]:
    start = start_ns(path)
    for _, obj, log_ns in _messages(path, {topic}):
        cycle = _cycle(path, topic, obj, log_ns)
        time_s = (log_ns - start) / 1e9
        if not select.mask(np.array([cycle]), np.array([time_s]))[0]:
            continue
        block = rows(obj)
        n = len(next(iter(block.values()))) if block else 0
        if n == 0:
            continue
        yield {
            "cycle": np.full(n, cycle, dtype=np.int64),
            "time": np.full(n, time_s),
            **block,
        }


def cycles(path: Path) -> NDArray[np.int64]:
    """Every cycle index of the output (one pass)."""
    start_ns(path)  # a process output, or one line saying what it is not
    found = [_cycle(path, t, obj, ns) for t, obj, ns in _messages(path, {TARGETS_TOPIC})]
    return np.asarray(found, dtype=np.int64)


def _table(
    path: Path, select: CycleSelection, topic: str, key: str, fields: Any
) -> Iterator[Columns]:
    """The columns of the rows under ``key`` of each ``topic`` message."""
    return blocks(path, topic, select, lambda obj: _rows(path, topic, obj, key, fields))


def targets(path: Path, select: CycleSelection) -> Iterator[Columns]:
    """Target columns of ``/radar/targets``."""
    return _table(path, select, TARGETS_TOPIC, "targets", _MCAP_TARGET_FIELDS)


def truth(path: Path, select: CycleSelection) -> Iterator[Columns]:
    """Ground-truth columns of ``/ground_truth/targets``."""
    return _table(path, select, TRUTH_TOPIC, "objects", _MCAP_TRUTH_FIELDS)


def tracks(path: Path, select: CycleSelection) -> Iterator[Columns]:
    """Track columns of ``/radar/tracks``; ``target_index`` as in the HDF5 output, the row
    of the target in the whole target list (the message has its index in its cycle's)."""
    start = start_ns(path)
    offsets: dict[int, int] = {}  # cycle -> targets of the cycles before it
    seen = 0
    for topic, obj, log_ns in _messages(path, {TARGETS_TOPIC, TRACKS_TOPIC}):
        cycle = _cycle(path, topic, obj, log_ns)
        offset = offsets.setdefault(cycle, seen)
        if topic == TARGETS_TOPIC:
            targets = obj.get("targets")
            seen = offset + (len(targets) if isinstance(targets, list) else 0)
            continue
        time_s = (log_ns - start) / 1e9
        if not select.mask(np.array([cycle]), np.array([time_s]))[0]:
            continue
        block = _track_rows(path, obj)
        n = len(next(iter(block.values()))) if block else 0
        if n == 0:
            continue
        if "target_index" in block:
            ti = block["target_index"]
            block["target_index"] = np.where(ti >= 0, ti + offset, -1)
        yield {"cycle": np.full(n, cycle, dtype=np.int64), "time": np.full(n, time_s), **block}


def _track_rows(path: Path, obj: dict[str, Any]) -> Columns:
    """Columns of one ``radarcli.TrackList`` message.

    The schema's form (:mod:`radarcli.io.mcap_tracks`): a ``tracks`` list of objects
    with unit-suffixed keys and ``status`` by name. Also accepted: per-cycle arrays
    named as the columns (``track_id: [...]``, ``status: [0, 1]``, ...).
    """
    if isinstance(obj.get("tracks"), list):
        items = [_status_code(path, it) for it in obj["tracks"]]
        fields = {name: name for name in TRACK_COLUMNS if name not in ("cycle", "time")}
        fields.update({f"{n}_m": n for n in ("x", "y", "range")})
        fields.update({"azimuth_deg": "azimuth", "radial_velocity_mps": "radial_velocity"})
        fields.update({"vx_mps": "vx", "vy_mps": "vy"})
        return _rows(path, TRACKS_TOPIC, {"tracks": items}, "tracks", fields)
    out: Columns = {}
    for name in TRACK_COLUMNS:
        if name in ("cycle", "time") or name not in obj:
            continue
        values = obj[name]
        if not isinstance(values, list):
            raise RecordingError(f"{path}: {TRACKS_TOPIC}: field {name!r} is not an array")
        nums = [_number(path, TRACKS_TOPIC, name, v) for v in values]
        out[name] = np.array(nums, dtype=np.int64 if name in _INT_COLUMNS else np.float64)
    sizes = {v.size for v in out.values()}
    if len(sizes) > 1:
        raise RecordingError(f"{path}: {TRACKS_TOPIC}: arrays of different lengths {sorted(sizes)}")
    return out


def _status_code(path: Path, item: Any) -> Any:
    """A track object with its ``status`` name (tentative, confirmed, coasting) as the code."""
    if not isinstance(item, dict) or not isinstance(item.get("status"), str):
        return item
    codes = {name: code for code, name in TRACK_STATUS.items()}
    if item["status"] not in codes:
        raise RecordingError(
            f"{path}: {TRACKS_TOPIC}: status {item['status']!r} is not one of {', '.join(codes)}"
        )
    return {**item, "status": codes[item["status"]]}


def image(p: Path, cycle: int | None) -> CycleImage:
    pipe: dict[str, Any] | None = None
    start: int | None = None
    pending: tuple[int, bytes] | None = None  # an image waiting for its cycle
    found: tuple[int, int, bytes] | None = None  # (cycle, log time, image message)
    topics = {PIPELINE_TOPIC, IMAGE_TOPIC, TARGETS_TOPIC}
    for topic, obj, log_ns in _messages(p, topics, raw=frozenset({IMAGE_TOPIC})):
        if topic == PIPELINE_TOPIC:
            pipe = obj
        elif topic == IMAGE_TOPIC:
            pending = (log_ns, obj)
        else:
            # A cycle's image precedes its target list, at the same log time.
            start = log_ns if start is None else start
            if pending is not None and pending[0] == log_ns:
                found = (_cycle(p, topic, obj, log_ns), *pending)
                if found[0] == cycle:
                    break
            pending = None
    if pipe is None:
        raise RecordingError(f"{p}: channel {PIPELINE_TOPIC} is missing; not a process output")
    if not pipe.get("image_topic") or found is None:
        raise NoImageError(f"{p}: has no radar image (processed with --no-image)")
    if cycle is not None and found[0] != cycle:
        raise UsageError(f"{p}: --cycle {cycle}: no such cycle (last cycle {found[0]})")
    return _decode_mcap_image(p, pipe, found, start if start is not None else found[1])


def _decode_mcap_image(
    p: Path, pipe: dict[str, Any], found: tuple[int, int, bytes], start_ns: int
) -> CycleImage:
    """The dB image of a ``foxglove.CompressedImage`` (an indexed PNG of colour levels).

    Each level is the dB value at its centre (within ``step_db / 2``, 0.1 dB by
    default) of the ``image_colour_scale`` in ``/radar/pipeline``; level 0 (at or
    below the scale's low end: MUSIC's 0 dB of a bin with no wave) is NaN, as in
    the HDF5 image.
    """
    from radarcli.io.foxglove_image import ColourScale, levels_to_db
    from radarcli.io.foxglove_proto import MESSAGE_CLASSES

    cycle, log_ns, data = found
    rows = np.asarray(pipe.get("image_rows_range_m") or [], dtype=np.float64)
    cols = np.asarray(pipe.get("image_cols_azimuth_deg") or [], dtype=np.float64)
    try:
        msg = MESSAGE_CLASSES["foxglove.CompressedImage"].FromString(data)
    except Exception as err:  # protobuf's DecodeError
        raise RecordingError(
            f"{p}: {IMAGE_TOPIC}: not a foxglove.CompressedImage ({err})"
        ) from None
    if msg.format != "png":
        raise RecordingError(f"{p}: {IMAGE_TOPIC}: format {msg.format!r} is not png")
    levels = png_levels(bytes(msg.data), source=f"{p}: {IMAGE_TOPIC}")
    if levels.shape != (rows.size, cols.size):
        raise RecordingError(
            f"{p}: {IMAGE_TOPIC}: image {levels.shape[0]} x {levels.shape[1]} does not match "
            f"the axes of {PIPELINE_TOPIC} ({rows.size} x {cols.size})"
        )
    cs = pipe.get("image_colour_scale") or {}
    try:
        scale = ColourScale(float(cs["low_db"]), float(cs["high_db"]))
    except (KeyError, TypeError, ValueError, RadarcliError):
        raise RecordingError(
            f"{p}: {PIPELINE_TOPIC}: image_colour_scale = {cs!r} has no valid low_db, high_db"
        ) from None
    img = levels_to_db(levels, scale).astype(np.float32)
    img[levels == 0] = np.nan
    # Rows far first, columns left first: reorder to ascending range and azimuth.
    order_r, order_a = np.argsort(rows), np.argsort(cols)
    method = (pipe.get("pipeline") or {}).get("method", "")
    return CycleImage(
        cycle=cycle,
        time_s=(log_ns - start_ns) / 1e9,
        range_m=rows[order_r],
        azimuth_deg=cols[order_a],
        image_db=np.ascontiguousarray(img[order_r][:, order_a]),
        reference=image_reference(str(method))[1],
    )


def png_levels(png: bytes, *, source: str) -> NDArray[np.uint8]:
    """The (rows, cols) palette indices of an 8-bit indexed PNG (no interlace; row filters
    None, Sub or Up, as :func:`radarcli.io.foxglove_image.indexed_png` writes Sub)."""
    if png[:8] != b"\x89PNG\r\n\x1a\n":
        raise RecordingError(f"{source}: image data is not a PNG")
    pos, header, idat = 8, b"", []
    while pos + 8 <= len(png):
        (n,) = struct.unpack(">I", png[pos : pos + 4])
        chunk, body = png[pos + 4 : pos + 8], png[pos + 8 : pos + 8 + n]
        pos += 12 + n
        if chunk == b"IHDR":
            header = body
        elif chunk == b"IDAT":
            idat.append(body)
        elif chunk == b"IEND":
            break
    if len(header) != 13:
        raise RecordingError(f"{source}: PNG without an IHDR chunk")
    w, h, depth, colour, _, _, interlace = struct.unpack(">IIBBBBB", header)
    if (depth, colour, interlace) != (8, 3, 0):
        raise RecordingError(
            f"{source}: PNG of bit depth {depth}, colour type {colour}, interlace {interlace}: "
            "expected 8-bit indexed colour (3), not interlaced"
        )
    try:
        raw = np.frombuffer(zlib.decompress(b"".join(idat)), dtype=np.uint8)
    except zlib.error as err:
        raise RecordingError(f"{source}: PNG data does not inflate ({err})") from None
    if raw.size != h * (w + 1):
        raise RecordingError(f"{source}: PNG data of {raw.size} bytes for {h} x {w} pixels")
    rows = raw.reshape(h, w + 1)
    out = np.empty((h, w), dtype=np.uint8)
    for i in range(h):
        row_filter, line = int(rows[i, 0]), rows[i, 1:]
        if row_filter == 0:
            out[i] = line
        elif row_filter == 1:  # Sub: each byte plus its left neighbour, mod 256
            out[i] = np.cumsum(line, dtype=np.uint8)
        elif row_filter == 2:  # Up: plus the byte above
            out[i] = line + (out[i - 1] if i else np.uint8(0))
        else:
            raise RecordingError(
                f"{source}: PNG row {i} uses filter {row_filter} (not None, Sub or Up)"
            )
    return out
