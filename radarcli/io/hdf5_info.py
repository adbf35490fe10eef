"""Summary of an HDF5 output of ``radarcli process`` for ``radarcli info``: a JSON-ready dict.

The same keys as :func:`radarcli.io.mcap_info.process_output_info` (``kind =
"process-output"``), plus ``format = "hdf5"``, ``targets`` (their number) and
``variables`` (each variable's dimensions, shape, dtype and units) instead of
MCAP channels. Reads only attributes, the ``time`` axis and dataset shapes.
"""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from radarcli.errors import RecordingError


def is_hdf5(path: str | os.PathLike[str]) -> bool:
    """Whether ``path`` is an HDF5 file (:func:`h5py.is_hdf5`; False when unreadable)."""
    import h5py

    return bool(h5py.is_hdf5(os.fspath(path)))


def _json_attr(path: Path, attrs: Any, name: str) -> dict[str, Any]:
    if name not in attrs:
        raise RecordingError(
            f"{path}: attribute {name!r} is missing; not a radarcli process output"
        )
    try:
        value = json.loads(_text(attrs[name]) or "")
    except json.JSONDecodeError as err:
        raise RecordingError(f"{path}: attribute {name!r} is not valid JSON ({err})") from None
    if not isinstance(value, dict):
        raise RecordingError(f"{path}: attribute {name!r} is not a JSON object")
    return value


def _text(value: Any) -> str | None:
    if value is None:
        return None
    return value.decode() if isinstance(value, bytes) else str(value)


def _span(ds: Any) -> list[float] | None:
    if ds.shape[0] == 0:
        return None
    return [float(ds[0]), float(ds[-1])]


def hdf5_output_info(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Summarise an HDF5 output of ``radarcli process``.

    Raises
    ------
    RecordingError
        When the file is not a readable HDF5 file or lacks what ``process`` writes
        (the ``pipeline_config`` and ``radar_config`` attributes, the ``time`` axis).
    """
    import h5py

    p = Path(path)
    try:
        f = h5py.File(p, "r")
    except OSError as err:
        reason = str(err).splitlines()[0]
        raise RecordingError(f"{p}: not a readable HDF5 file ({reason})") from None
    with f:
        pipeline = _json_attr(p, f.attrs, "pipeline_config")
        radar = _json_attr(p, f.attrs, "radar_config")
        if "time" not in f:
            raise RecordingError(f"{p}: variable 'time' is missing; not a radarcli process output")
        time = f["time"]
        cycles = int(time.shape[0])
        t = _span(time)
        variables: dict[str, Any] = {}

        def visit(name: str, obj: Any) -> None:
            if isinstance(obj, h5py.Dataset):
                # Dimension names: a coordinate is its own dimension (a dimension scale);
                # other variables name the scales attached to them (netCDF-4 style).
                if h5py.h5ds.is_scale(obj.id):
                    dims = [name.rsplit("/", 1)[-1]]
                else:
                    dims = [(list(d.keys()) or [d.label or ""])[0] for d in obj.dims]
                variables[name] = {
                    "dims": dims,
                    "shape": list(obj.shape),
                    "dtype": str(obj.dtype),
                    "units": _text(obj.attrs.get("units")),
                }

        f.visititems(visit)
        image = None
        if "image" in f:
            img = f["image"]
            image = {
                "topic": "image",
                "units": _text(img.attrs.get("units")),
                "range_bins": int(img.shape[1]),
                "azimuth_bins": int(img.shape[2]),
                "range_m": _span(f["range"]) if "range" in f else None,
                "azimuth_deg": _span(f["azimuth"]) if "azimuth" in f else None,
            }
        targets = int(f["targets/cycle"].shape[0]) if "targets/cycle" in f else 0
        return {
            "kind": "process-output",
            "format": "hdf5",
            "path": str(p),
            "size_bytes": p.stat().st_size,
            "source": _text(f.attrs.get("source")),
            "pipeline": pipeline,
            "radar": radar,
            "image": image,
            "cycles": cycles,
            "targets": targets,
            "variables": dict(sorted(variables.items())),
            "channels": {},
            "duration_s": 0.0 if t is None else t[1] - t[0],
            "start_time_s": None if t is None else t[0],
            "metadata": {},
            "radarcli_version": _text(f.attrs.get("radarcli_version")),
            "truncated": False,
        }
