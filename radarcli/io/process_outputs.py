"""Lazy readers of ``radarcli process`` outputs (HDF5 or MCAP) for ``targets`` and ``plot``.

Each reader yields column blocks: dicts of equal-length 1-D arrays, a block per
HDF5 slice or per MCAP message, so memory stays bounded by one block whatever
the output's length. Columns use the HDF5 variable names (units in
:data:`TARGET_COLUMNS`, :data:`TRACK_COLUMNS`, :data:`TRUTH_COLUMNS`); ``time`` is
in seconds since the output's first cycle in both formats.

The kind of file follows its signature (:func:`radarcli.io.hdf5_info.is_hdf5`),
not its extension.
"""

from __future__ import annotations

import base64
import binascii
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import RecordingError, UsageError
from radarcli.io.hdf5_info import is_hdf5
from radarcli.io.hdf5_products import image_reference

#: Target columns and their units (UDUNITS; "1" = dimensionless count or index).
TARGET_COLUMNS: dict[str, str] = {
    "cycle": "1",
    "time": "s",
    "range": "m",
    "azimuth": "degree",
    "x": "m",
    "y": "m",
    "power": "dB",
    "snr": "dB",
    "radial_velocity": "m/s",
    "cluster_size": "1",
}
#: Track columns (issue 14's layout) and their units.
TRACK_COLUMNS: dict[str, str] = {
    "cycle": "1",
    "time": "s",
    "track_id": "1",
    "status": "1",
    "x": "m",
    "y": "m",
    "vx": "m/s",
    "vy": "m/s",
    "range": "m",
    "azimuth": "degree",
    "radial_velocity": "m/s",
}
#: Ground-truth columns and their units (``object_id`` is text).
TRUTH_COLUMNS: dict[str, str] = {
    "cycle": "1",
    "time": "s",
    "object_id": "",
    "range": "m",
    "azimuth": "degree",
    "x": "m",
    "y": "m",
    "radial_velocity": "m/s",
}
#: Track status codes (``status``), as in the ``flag_meanings`` attribute.
TRACK_STATUS = {0: "tentative", 1: "confirmed", 2: "coasting"}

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
_INT_COLUMNS = {"cycle", "cluster_size", "track_id", "status"}
_HDF5_BLOCK_ROWS = 65536

Columns = dict[str, NDArray[Any]]


class NoImageError(RecordingError):
    """The process output has no radar image (``process --no-image``)."""


@dataclass(frozen=True)
class CycleSelection:
    """Which cycles to read: one cycle index, a time range (s since the first cycle), or all.

    ``time_range_s`` is inclusive at both ends.
    """

    cycle: int | None = None
    time_range_s: tuple[float, float] | None = None

    def __post_init__(self) -> None:
        if self.cycle is not None and self.time_range_s is not None:
            raise UsageError("--cycle and --time-range exclude each other: give one")
        if self.cycle is not None and self.cycle < 0:
            raise UsageError(f"--cycle {self.cycle}: must be >= 0")
        if self.time_range_s is not None:
            a, b = self.time_range_s
            if not (math.isfinite(a) and math.isfinite(b)) or a > b:
                raise UsageError(f"--time-range {a:g}:{b:g}: needs finite A <= B (s)")

    @staticmethod
    def parse(cycle: int | None, time_range: str | None) -> CycleSelection:
        """From ``--cycle N`` and ``--time-range A:B`` (either end may be left out)."""
        if time_range is None:
            return CycleSelection(cycle=cycle)
        parts = time_range.split(":")
        try:
            if len(parts) != 2:
                raise ValueError
            a = float(parts[0]) if parts[0].strip() else -math.inf
            b = float(parts[1]) if parts[1].strip() else math.inf
        except ValueError:
            raise UsageError(
                f"--time-range {time_range!r}: expected A:B in seconds since the first cycle"
            ) from None
        a, b = (max(a, -1e300), min(b, 1e300))
        return CycleSelection(cycle=cycle, time_range_s=(a, b))

    def mask(self, cycle: NDArray[Any], time_s: NDArray[Any]) -> NDArray[np.bool_]:
        if self.cycle is not None:
            return np.asarray(cycle == self.cycle)
        if self.time_range_s is not None:
            a, b = self.time_range_s
            return np.asarray((time_s >= a) & (time_s <= b))
        return np.ones(np.shape(cycle), dtype=bool)


@dataclass(frozen=True)
class CycleImage:
    """The radar image of one cycle.

    ``image_db`` : (range bins, azimuths) float32, dB re ``reference`` (NaN: no wave);
    ``range_m`` : (range bins,) ascending; ``azimuth_deg`` : (azimuths,) ascending,
    positive left; ``time_s``: seconds since the first cycle.
    """

    cycle: int
    time_s: float
    range_m: NDArray[np.float64]
    azimuth_deg: NDArray[np.float64]
    image_db: NDArray[np.float32]
    reference: str


def output_format(path: Path) -> str:
    """``"hdf5"`` or ``"mcap"`` from the file's first bytes; RecordingError otherwise."""
    if not path.exists():
        raise RecordingError(f"{path}: no such file")
    if path.is_dir():
        raise RecordingError(f"{path}: is a directory, not a process output")
    if is_hdf5(path):
        return "hdf5"
    try:
        with open(path, "rb") as f:
            head = f.read(8)
    except OSError as err:
        raise RecordingError(f"{path}: cannot open: {err.strerror}") from None
    if head == b"\x89MCAP0\r\n":
        return "mcap"
    raise RecordingError(f"{path}: not an HDF5 or MCAP file (first bytes {head[:8]!r})")


# ---- HDF5 -------------------------------------------------------------------------------


def _open_h5(path: Path) -> Any:
    import h5py

    try:
        return h5py.File(path, "r")
    except OSError as err:
        reason = str(err).splitlines()[0]
        raise RecordingError(f"{path}: not a readable HDF5 file ({reason})") from None


def _units(ds: Any) -> str:
    value = ds.attrs.get("units", "s")
    return value.decode() if isinstance(value, bytes) else str(value)


def _epoch_s(units: str) -> float | None:
    """The origin of CF ``seconds since <ISO 8601>`` units in seconds since 1970 (None: not CF)."""
    import datetime as dt

    if not units.startswith("seconds since "):
        return None
    text = units.removeprefix("seconds since ").strip().replace(" ", "T", 1)
    try:
        origin = dt.datetime.fromisoformat(text)
    except ValueError:
        return None
    if origin.tzinfo is None:
        origin = origin.replace(tzinfo=dt.UTC)
    return origin.timestamp()


def _time_origin_s(f: Any, time: Any = None) -> float:
    """Seconds to subtract from the stored ``time`` (default: the root's) to get seconds
    since the first cycle.

    The root ``time`` with CF units ("seconds since <first cycle>") needs nothing; a
    variable in plain "s" (log time: outputs before the CF layout, or a group written
    so) needs the first cycle's log time, from the root's units or its first value.
    """
    root = f["time"] if "time" in f else None
    var = root if time is None else time
    if var is None:
        return 0.0
    own = _epoch_s(_units(var))
    base = None if root is None else _epoch_s(_units(root))
    if own is not None:
        return 0.0 if base is None else base - own
    if base is not None:
        return base  # plain log time beside a CF root time
    return float(root[0]) if root is not None and root.shape[0] else 0.0


def _h5_group_blocks(
    path: Path, group: str, names: dict[str, str], select: CycleSelection
) -> Iterator[Columns]:
    with _open_h5(path) as f:
        if group not in f:
            raise RecordingError(f"{path}: group {group!r} is missing")
        g = f[group]
        missing = [n for n in ("cycle", "time") if n not in g]
        if missing:
            raise RecordingError(f"{path}: {group}/{missing[0]} is missing")
        t0 = _time_origin_s(f, g["time"])
        present = [n for n in names if n in g]
        extra = [n for n in ("track_id",) if n in g and n not in names]
        rows = int(g["cycle"].shape[0])
        for start in range(0, rows, _HDF5_BLOCK_ROWS):
            stop = min(rows, start + _HDF5_BLOCK_ROWS)
            cyc = g["cycle"][start:stop]
            tim = g["time"][start:stop] - t0
            keep = select.mask(cyc, tim)
            if not keep.any():
                continue
            block: Columns = {}
            for name in (*present, *extra):
                if name == "time":
                    values = tim
                else:
                    values = g[name][start:stop]
                if values.dtype.kind in "SO":
                    values = np.array([_text(v) for v in values], dtype=object)
                block[name] = values[keep]
            yield block


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


# ---- MCAP -------------------------------------------------------------------------------


def _mcap_messages(path: Path, topics: set[str]) -> Iterator[tuple[str, Any, int]]:
    """``(topic, decoded JSON, log time ns)`` of ``topics`` in file order (one linear pass)."""
    from radarcli.io import mcap_scan

    with mcap_scan.open_binary(path) as stream:
        for topic, message in mcap_scan.iter_topic_messages(path, stream, topics):
            try:
                obj = json.loads(message.data)
            except (UnicodeDecodeError, json.JSONDecodeError) as err:
                raise RecordingError(
                    f"{path}: {topic}: message is not valid JSON ({err})"
                ) from None
            if not isinstance(obj, dict):
                raise RecordingError(f"{path}: {topic}: message is not a JSON object")
            yield topic, obj, message.log_time


def _mcap_start_ns(path: Path) -> int:
    """Log time of the first ``/radar/targets`` message (the output's first cycle), 0 if none."""
    from radarcli.io import mcap_scan

    view = mcap_scan.overview(path)
    if PIPELINE_TOPIC not in view.topics:
        raise RecordingError(
            f"{path}: channel {PIPELINE_TOPIC} is missing; not a radarcli process output"
        )
    msg = mcap_scan.first_message(view, TARGETS_TOPIC)
    return 0 if msg is None else int(msg.log_time)


def _number(path: Path, topic: str, field: str, value: Any) -> float:
    if value is None:
        return math.nan
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordingError(f"{path}: {topic}: field {field!r} = {value!r} is not a number")
    return float(value)


def _mcap_rows(
    path: Path, topic: str, obj: dict[str, Any], key: str, fields: dict[str, str]
) -> Columns:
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


def _mcap_cycle(path: Path, topic: str, obj: dict[str, Any], log_ns: int) -> int:
    for key in ("cycle_index", "cycle"):
        value = obj.get(key)
        if isinstance(value, int) and not isinstance(value, bool):
            return value
    raise RecordingError(f"{path}: {topic}: field 'cycle_index' is missing or not an integer")


def _mcap_blocks(
    path: Path, topic: str, select: CycleSelection, rows: Any, t0_ns: int | None = None
) -> Iterator[Columns]:
    start = _mcap_start_ns(path) if t0_ns is None else t0_ns
    for _, obj, log_ns in _mcap_messages(path, {topic}):
        cycle = _mcap_cycle(path, topic, obj, log_ns)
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


def _track_rows(path: Path, obj: dict[str, Any]) -> Columns:
    """Columns of one ``radarcli.TrackList`` message: per-cycle arrays named as the columns.

    Also accepts a list of track objects under ``tracks`` (the TargetList style).
    """
    if isinstance(obj.get("tracks"), list):
        fields = {name: name for name in TRACK_COLUMNS if name not in ("cycle", "time")}
        fields.update({f"{n}_m": n for n in ("x", "y", "range")})
        fields.update({"azimuth_deg": "azimuth", "radial_velocity_mps": "radial_velocity"})
        fields.update({"vx_mps": "vx", "vy_mps": "vy"})
        return _mcap_rows(path, TRACKS_TOPIC, obj, "tracks", fields)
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


# ---- public readers ---------------------------------------------------------------------


def read_targets(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The target list of a process output, in blocks (see the module docstring).

    Columns: :data:`TARGET_COLUMNS`, plus ``track_id`` when the output has it.
    """
    p = Path(path)
    if output_format(p) == "hdf5":
        return _h5_group_blocks(p, "targets", TARGET_COLUMNS, select)
    return _mcap_blocks(
        p,
        TARGETS_TOPIC,
        select,
        lambda obj: _mcap_rows(p, TARGETS_TOPIC, obj, "targets", _MCAP_TARGET_FIELDS),
    )


def has_tracks(path: str | os.PathLike[str]) -> bool:
    """Whether the output holds tracks (HDF5 group ``tracks``, MCAP channel /radar/tracks)."""
    p = Path(path)
    if output_format(p) == "hdf5":
        with _open_h5(p) as f:
            return "tracks" in f and isinstance(f["tracks"], _h5_group_type())
    from radarcli.io import mcap_scan

    return TRACKS_TOPIC in mcap_scan.overview(p).topics


def _h5_group_type() -> Any:
    import h5py

    return h5py.Group


def read_tracks(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The tracks of a process output, in blocks; columns :data:`TRACK_COLUMNS` (those present).

    Raises
    ------
    UsageError
        When the output has no tracks (check first with :func:`has_tracks`).
    """
    p = Path(path)
    if not has_tracks(p):
        raise UsageError(
            f"{p}: has no tracks (no HDF5 group 'tracks' / MCAP channel {TRACKS_TOPIC}): "
            "process it with tracking"
        )
    if output_format(p) == "hdf5":
        return _h5_group_blocks(p, "tracks", TRACK_COLUMNS, select)
    return _mcap_blocks(p, TRACKS_TOPIC, select, lambda obj: _track_rows(p, obj))


def has_truth(path: str | os.PathLike[str]) -> bool:
    """Whether the output carries ground truth (HDF5 group ``truth``, MCAP ground-truth channel)."""
    p = Path(path)
    if output_format(p) == "hdf5":
        with _open_h5(p) as f:
            return "truth" in f
    from radarcli.io import mcap_scan

    view = mcap_scan.overview(p)
    return view.message_counts.get(TRUTH_TOPIC, 0) > 0


def read_truth(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The ground truth carried by a process output, in blocks; columns :data:`TRUTH_COLUMNS`."""
    p = Path(path)
    if output_format(p) == "hdf5":
        return _h5_group_blocks(p, "truth", TRUTH_COLUMNS, select)
    return _mcap_blocks(
        p,
        TRUTH_TOPIC,
        select,
        lambda obj: _mcap_rows(p, TRUTH_TOPIC, obj, "objects", _MCAP_TRUTH_FIELDS),
    )


def cycles_of(path: str | os.PathLike[str]) -> NDArray[np.int64]:
    """Every cycle index of a process output (HDF5: the ``cycle`` variable; MCAP: one pass)."""
    p = Path(path)
    if output_format(p) == "hdf5":
        with _open_h5(p) as f:
            if "cycle" not in f:
                raise RecordingError(f"{p}: variable 'cycle' is missing")
            return np.asarray(f["cycle"][:], dtype=np.int64)
    found = [_mcap_cycle(p, t, obj, ns) for t, obj, ns in _mcap_messages(p, {TARGETS_TOPIC})]
    return np.asarray(found, dtype=np.int64)


def check_cycle(path: str | os.PathLike[str], cycle: int) -> None:
    """Raise a UsageError naming the cycles there are when ``cycle`` is not one of them."""
    cycles = cycles_of(path)
    if cycle not in cycles:
        span = f"cycles {cycles.min()}..{cycles.max()}" if cycles.size else "no cycles"
        raise UsageError(f"{path}: --cycle {cycle}: no such cycle ({span})")


def concat(blocks: Iterator[Columns]) -> Columns:
    """All blocks as one set of columns (for a selection small enough to hold)."""
    parts: dict[str, list[NDArray[Any]]] = {}
    for block in blocks:
        for name, values in block.items():
            parts.setdefault(name, []).append(values)
    return {name: np.concatenate(values) for name, values in parts.items()}


# ---- images -----------------------------------------------------------------------------


def _h5_reference(f: Any) -> str:
    img = f["image"]
    for key in ("reference", "long_name"):
        if key in img.attrs:
            return _text(img.attrs[key])
    return "dB"


def read_image(path: str | os.PathLike[str], cycle: int | None) -> CycleImage:
    """The radar image of cycle index ``cycle`` (None: the last cycle) of a process output.

    Raises
    ------
    RecordingError
        When the output has no image (``process --no-image``) or not that cycle.
    """
    p = Path(path)
    if output_format(p) == "hdf5":
        return _h5_image(p, cycle)
    return _mcap_image(p, cycle)


def _h5_image(p: Path, cycle: int | None) -> CycleImage:
    with _open_h5(p) as f:
        if "image" not in f:
            raise NoImageError(f"{p}: has no radar image (processed with --no-image)")
        cycles = f["cycle"][:]
        if cycles.size == 0:
            raise RecordingError(f"{p}: has no cycles")
        if cycle is None:
            i = cycles.size - 1
        else:
            hits = np.flatnonzero(cycles == cycle)
            if hits.size == 0:
                raise UsageError(
                    f"{p}: --cycle {cycle}: no such cycle (cycles {cycles[0]}..{cycles[-1]})"
                )
            i = int(hits[0])
        t0 = _time_origin_s(f)
        return CycleImage(
            cycle=int(cycles[i]),
            time_s=float(f["time"][i]) - t0,
            range_m=f["range"][:].astype(np.float64),
            azimuth_deg=f["azimuth"][:].astype(np.float64),
            image_db=f["image"][i].astype(np.float32),
            reference=_h5_reference(f),
        )


def _mcap_image(p: Path, cycle: int | None) -> CycleImage:
    pipe: dict[str, Any] | None = None
    start: int | None = None
    pending: tuple[int, dict[str, Any]] | None = None  # an image waiting for its cycle
    found: tuple[int, int, dict[str, Any]] | None = None  # (cycle, log time, image)
    for topic, obj, log_ns in _mcap_messages(p, {PIPELINE_TOPIC, IMAGE_TOPIC, TARGETS_TOPIC}):
        if topic == PIPELINE_TOPIC:
            pipe = obj
        elif topic == IMAGE_TOPIC:
            pending = (log_ns, obj)
        else:
            # A cycle's image precedes its target list, at the same log time.
            start = log_ns if start is None else start
            if pending is not None and pending[0] == log_ns:
                found = (_mcap_cycle(p, topic, obj, log_ns), *pending)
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
    p: Path, pipe: dict[str, Any], found: tuple[int, int, dict[str, Any]], start_ns: int
) -> CycleImage:
    cycle, log_ns, msg = found
    rows = np.asarray(pipe.get("image_rows_range_m") or [], dtype=np.float64)
    cols = np.asarray(pipe.get("image_cols_azimuth_deg") or [], dtype=np.float64)
    encoding = msg.get("encoding")
    if encoding != "32FC1":
        raise RecordingError(f"{p}: {IMAGE_TOPIC}: encoding {encoding!r} is not 32FC1")
    try:
        data = base64.b64decode(msg.get("data", ""), validate=True)
    except (binascii.Error, TypeError) as err:
        raise RecordingError(f"{p}: {IMAGE_TOPIC}: data is not base64 ({err})") from None
    h, w = msg.get("height"), msg.get("width")
    if (h, w) != (rows.size, cols.size) or len(data) != 4 * rows.size * cols.size:
        raise RecordingError(
            f"{p}: {IMAGE_TOPIC}: image {h} x {w} ({len(data)} bytes) does not match the "
            f"axes of {PIPELINE_TOPIC} ({rows.size} x {cols.size})"
        )
    img = np.frombuffer(data, dtype="<f4").reshape(rows.size, cols.size)
    # Rows far first, columns left first: reorder to ascending range and azimuth.
    order_r, order_a = np.argsort(rows), np.argsort(cols)
    method = (pipe.get("pipeline") or {}).get("method", "")
    return CycleImage(
        cycle=cycle,
        time_s=(log_ns - start_ns) / 1e9,
        range_m=rows[order_r],
        azimuth_deg=cols[order_a],
        image_db=np.ascontiguousarray(img[order_r][:, order_a]).astype(np.float32),
        reference=image_reference(str(method))[1],
    )
