"""Lazy readers of ``radarcli process`` outputs (HDF5 or MCAP) for ``targets`` and ``plot``.

Each reader yields column blocks: dicts of equal-length 1-D arrays, a block per
HDF5 slice or per MCAP message, so memory stays bounded by one block whatever
the output's length. Columns use the HDF5 variable names (units in
:data:`TARGET_COLUMNS`, :data:`TRACK_COLUMNS`, :data:`TRUTH_COLUMNS`); ``time`` is
in seconds since the output's first cycle in both formats.

The kind of file follows its signature (:func:`radarcli.io.hdf5_info.is_hdf5`),
not its extension; :mod:`radarcli.io.hdf5_outputs` and :mod:`radarcli.io.mcap_outputs`
read each kind, this module holds the shared types and picks one.
"""

from __future__ import annotations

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
from radarcli.products import TARGET_UNITS, TRACK_UNITS

#: Target columns and their units (UDUNITS; "1" = dimensionless count or index): the
#: product's fields, ``track_id`` only when the output has it.
TARGET_COLUMNS: dict[str, str] = {k: v for k, v in TARGET_UNITS.items() if k != "track_id"}
#: Track columns (issue 14's layout) and their units.
TRACK_COLUMNS: dict[str, str] = dict(TRACK_UNITS)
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
#: Slack of ``--time-range`` bounds (s): times are seconds since the HDF5 origin, the first
#: cycle's log time rounded down to the microsecond (a capture's first cycle reads up to
#: 1 us), and outputs written before radarcli carried log times in integer ns computed them
#: from float64 Unix times (0.24 us apart in 2007).
TIME_TOLERANCE_S = 1e-6
#: Track status codes (``status``), as in the ``flag_meanings`` attribute.

TRACK_STATUS = {0: "tentative", 1: "confirmed", 2: "coasting"}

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
            # to the microsecond: the origin is rounded down to it (and older outputs' times
            # carry float64 round-off, 0.24 us)
            return np.asarray((time_s >= a - TIME_TOLERANCE_S) & (time_s <= b + TIME_TOLERANCE_S))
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


# ---- public readers, one backend per format ---------------------------------------------


def _blocks(path: Path, group: str, columns: Any, select: CycleSelection) -> Iterator[Columns]:
    """The columns of one product (HDF5 group ``group``, its MCAP channel), in blocks."""
    from radarcli.io import hdf5_outputs, mcap_outputs

    if output_format(path) == "hdf5":
        return hdf5_outputs.group_blocks(path, group, columns, select)
    mcap_reader = {
        "targets": mcap_outputs.targets,
        "tracks": mcap_outputs.tracks,
        "truth": mcap_outputs.truth,
    }[group]
    return mcap_reader(path, select)


def _has(path: Path, group: str) -> bool:
    """Whether the output holds the product ``group`` (``tracks`` or ``truth``)."""
    from radarcli.io import hdf5_outputs, mcap_outputs

    if output_format(path) == "hdf5":
        return hdf5_outputs.has_group(path, group)
    if group == "tracks":
        return mcap_outputs.has_tracks(path)
    return mcap_outputs.has_topic(path, mcap_outputs.TRUTH_TOPIC)


def read_targets(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The target list of a process output, in blocks (see the module docstring).

    Columns: :data:`TARGET_COLUMNS`, plus ``track_id`` when the output has it.
    """
    return _blocks(Path(path), "targets", TARGET_COLUMNS, select)


def has_tracks(path: str | os.PathLike[str]) -> bool:
    """Whether the output holds tracks (HDF5 group ``tracks``, MCAP channel /radar/tracks)."""
    return _has(Path(path), "tracks")


def read_tracks(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The tracks of a process output, in blocks; columns :data:`TRACK_COLUMNS` (those present).

    Raises
    ------
    UsageError
        When the output has no tracks (check first with :func:`has_tracks`).
    """
    from radarcli.io import mcap_outputs

    p = Path(path)
    if not has_tracks(p):
        raise UsageError(
            f'{p}: has no tracks: it was processed with tracker = "none" (or by a radarcli '
            f"without {mcap_outputs.TRACKS_TOPIC}); process it with tracking"
        )
    return _blocks(p, "tracks", TRACK_COLUMNS, select)


def has_truth(path: str | os.PathLike[str]) -> bool:
    """Whether the output carries ground truth (HDF5 group ``truth``, MCAP ground-truth channel)."""
    return _has(Path(path), "truth")


def read_truth(path: str | os.PathLike[str], select: CycleSelection) -> Iterator[Columns]:
    """The ground truth carried by a process output, in blocks; columns :data:`TRUTH_COLUMNS`."""
    return _blocks(Path(path), "truth", TRUTH_COLUMNS, select)


def cycles_of(path: str | os.PathLike[str]) -> NDArray[np.int64]:
    """Every cycle index of a process output (HDF5: the ``cycle`` variable; MCAP: one pass)."""
    from radarcli.io import hdf5_outputs, mcap_outputs

    p = Path(path)
    return hdf5_outputs.cycles(p) if output_format(p) == "hdf5" else mcap_outputs.cycles(p)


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


def read_image(path: str | os.PathLike[str], cycle: int | None) -> CycleImage:
    """The radar image of cycle index ``cycle`` (None: the last cycle) of a process output.

    Raises
    ------
    NoImageError
        When the output has no image (``process --no-image``).
    UsageError
        When it has no cycle ``cycle``.
    """
    from radarcli.io import hdf5_outputs, mcap_outputs

    p = Path(path)
    if output_format(p) == "hdf5":
        return hdf5_outputs.image(p, cycle)
    return mcap_outputs.image(p, cycle)
