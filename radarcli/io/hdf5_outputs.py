"""HDF5 side of :mod:`radarcli.io.process_outputs`: column blocks and images of an HDF5 output."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import RecordingError, UsageError
from radarcli.io.process_outputs import Columns, CycleImage, CycleSelection, NoImageError

#: Rows read per slice of a 1-D variable.
BLOCK_ROWS = 65536


def open_output(path: Path) -> Any:
    """The h5py File of a process output; RecordingError for another HDF5 file."""
    import h5py

    try:
        f = h5py.File(path, "r")
    except OSError as err:
        reason = str(err).splitlines()[0]
        raise RecordingError(f"{path}: not a readable HDF5 file ({reason})") from None
    for name in ("pipeline_config", "radar_config"):
        if name not in f.attrs:
            f.close()
            raise RecordingError(
                f"{path}: attribute {name!r} is missing; not a radarcli process output"
            )
    if "time" not in f or "cycle" not in f:
        f.close()
        raise RecordingError(f"{path}: variable 'time' or 'cycle' is missing")
    return f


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


def time_origin_s(f: Any, time: Any = None) -> float:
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


def group_blocks(
    path: Path, group: str, names: dict[str, str], select: CycleSelection
) -> Iterator[Columns]:
    with open_output(path) as f:
        if group not in f:
            raise RecordingError(f"{path}: group {group!r} is missing")
        g = f[group]
        missing = [n for n in ("cycle", "time") if n not in g]
        if missing:
            raise RecordingError(f"{path}: {group}/{missing[0]} is missing")
        t0 = time_origin_s(f, g["time"])
        present = [n for n in names if n in g]
        extra = [n for n in ("track_id",) if n in g and n not in names]
        rows = int(g["cycle"].shape[0])
        for start in range(0, rows, BLOCK_ROWS):
            stop = min(rows, start + BLOCK_ROWS)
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


def has_group(path: Path, name: str) -> bool:
    """Whether the output has the group ``name`` (``tracks``, ``truth``).

    A ``tracks`` group written with ``tracker = "none"`` (empty) does not count.
    """
    import json

    import h5py

    with open_output(path) as f:
        if name not in f or not isinstance(f[name], h5py.Group):
            return False
        if name != "tracks":
            return True
        try:
            tracking = json.loads(f.attrs["pipeline_config"]).get("tracking") or {}
        except (ValueError, AttributeError):
            tracking = {}
        return tracking.get("tracker") != "none"


def cycles(path: Path) -> NDArray[np.int64]:
    """Every cycle index of the output."""
    with open_output(path) as f:
        return np.asarray(f["cycle"][:], dtype=np.int64)


def _text(value: Any) -> str:
    return value.decode() if isinstance(value, bytes) else str(value)


def _h5_reference(f: Any) -> str:
    img = f["image"]
    for key in ("reference", "long_name"):
        if key in img.attrs:
            return _text(img.attrs[key])
    return "dB"


def image(p: Path, cycle: int | None) -> CycleImage:
    with open_output(p) as f:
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
        t0 = time_origin_s(f)
        return CycleImage(
            cycle=int(cycles[i]),
            time_s=float(f["time"][i]) - t0,
            range_m=f["range"][:].astype(np.float64),
            azimuth_deg=f["azimuth"][:].astype(np.float64),
            image_db=f["image"][i].astype(np.float32),
            reference=_h5_reference(f),
        )
