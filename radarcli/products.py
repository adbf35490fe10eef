"""The product types of a processed cycle, shared by the pipeline, the writers and compare.

One record type per product: :class:`TargetList` (the targets of one or more
cycles as parallel arrays), :class:`TrackList` (the tracks of the tracker,
:mod:`radarcli.tracker`, likewise) and :class:`CycleResult` (everything one
cycle produced). Units of the fields are in :data:`TARGET_UNITS` and
:data:`TRACK_UNITS`; :class:`TruthObject` is the ground truth of one object at one
cycle, as the simulator makes it and recordings and outputs carry it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import ConfigError

TARGET_FIELDS = (
    "cycle",
    "time",
    "range",
    "azimuth",
    "x",
    "y",
    "power",
    "snr",
    "radial_velocity",
    "cluster_size",
    "track_id",
)
#: Units of the fields: UDUNITS spellings ("degree", not "deg"); the HDF5 output writes
#: dB in UDUNITS' logarithmic form with its reference (radarcli.io.hdf5_products).
TARGET_UNITS = {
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
    "track_id": "1",
}


@dataclass(frozen=True)
class TargetList:
    """Targets of one or more cycles, as parallel 1-D arrays (units in TARGET_UNITS).

    ``radial_velocity``: range rate, m/s, > 0 receding (NaN when the radar has
    one chirp per cycle); ``cluster_size``: how many peaks of one object in
    neighbouring range bins and azimuths were merged into this target (1 for a
    lone peak; an extended object such as a truck gives one target with a
    larger count); ``track_id``: the id of the track the tracker assigned
    this target to (any status, see :class:`TrackList`), -1 when none (no
    tracker, or the target started no track).
    """

    cycle: NDArray[np.int64]
    time: NDArray[np.float64]
    range: NDArray[np.float64]
    azimuth: NDArray[np.float64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    power: NDArray[np.float64]
    snr: NDArray[np.float64]
    radial_velocity: NDArray[np.float64]
    cluster_size: NDArray[np.int64]
    track_id: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.cycle.size)

    @staticmethod
    def empty() -> TargetList:
        f = np.zeros(0, dtype=np.float64)
        i = np.zeros(0, dtype=np.int64)
        return TargetList(i, f, f, f, f, f, f, f, f, i, i)

    def as_dict(self) -> dict[str, NDArray[np.generic]]:
        return {name: getattr(self, name) for name in TARGET_FIELDS}


@dataclass(frozen=True)
class CycleResult:
    """Products of one cycle.

    ``image_db``: (bins, A) float32 spectrum in dB over the azimuth grid
    (None with ``image=False``); ``targets``: the cycle's targets;
    ``num_sources``: (D,) waves per detected bin; ``detected_bins``: (D,);
    ``tracks``: the tracks after this cycle (empty with ``tracker = "none"``).
    ``image_waves``: (bins,) waves L of every bin's image row (None without
    image): a MUSIC row with L = 0 is flat at 0 dB (within 1e-6 dB), no wave.
    ``cycles_averaged``: cycles in the time average after this one (1 on the
    first cycle after a (re)start: the warm-up, whose few snapshots give MUSIC
    spikes in noise-only bins). ``time_ns``: the input cycle's exact log time (ns since
    1970) when the caller gave it, which the outputs' timestamps then are (``time_s``, a
    float, resolves 0.24 us at today's Unix times); None: ``round(time_s * 1e9)``.
    Arrays from :meth:`Pipeline.step_block` are views into that block's arrays:
    copy ``image_db`` to keep a result without keeping its whole block alive.
    """

    index: int
    time_s: float
    image_db: NDArray[np.float32] | None
    targets: TargetList
    detected_bins: NDArray[np.int64]
    num_sources: NDArray[np.int64]
    reset: bool
    tracks: TrackList = field(default_factory=lambda: TrackList.empty())
    image_waves: NDArray[np.int64] | None = None
    cycles_averaged: int = 1
    time_ns: int | None = None

    @property
    def log_time_ns(self) -> int:
        """The cycle's log time in ns: ``time_ns``, else ``time_s`` rounded to the ns."""
        return self.time_ns if self.time_ns is not None else round(self.time_s * 1e9)


#: Track status codes of :class:`TrackList` (a small integer in every output).
TRACK_TENTATIVE = 0
TRACK_CONFIRMED = 1
TRACK_COASTING = 2

TRACK_FIELDS = (
    "cycle",
    "time",
    "track_id",
    "status",
    "x",
    "y",
    "vx",
    "vy",
    "range",
    "azimuth",
    "radial_velocity",
    "target_index",
)
TRACK_UNITS = {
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
    "target_index": "1",
}


@dataclass(frozen=True)
class TrackList:
    """Tracks of one or more cycles, as parallel 1-D arrays (units in TRACK_UNITS).

    ``track_id``: increasing integers from 0, never reused; ``status``:
    :data:`TRACK_TENTATIVE` (0, not yet M hits in N cycles),
    :data:`TRACK_CONFIRMED` (1, updated this cycle) or :data:`TRACK_COASTING`
    (2, confirmed, missed this cycle, predicted only). ``x, y, vx, vy``: the
    filtered state after this cycle in the radar frame (x forward, y left);
    ``range``, ``azimuth`` (deg, positive left) and ``radial_velocity`` (> 0
    receding) are of that state. ``target_index``: index of the target of the
    cycle's :class:`TargetList` assigned to the track, -1 when none (coasting).
    ``cycle``: the recording's cycle index (the tracker's own count of cycles
    when it is given no indices).
    """

    cycle: NDArray[np.int64]
    time: NDArray[np.float64]
    track_id: NDArray[np.int64]
    status: NDArray[np.int64]
    x: NDArray[np.float64]
    y: NDArray[np.float64]
    vx: NDArray[np.float64]
    vy: NDArray[np.float64]
    range: NDArray[np.float64]
    azimuth: NDArray[np.float64]
    radial_velocity: NDArray[np.float64]
    target_index: NDArray[np.int64]

    def __len__(self) -> int:
        return int(self.track_id.size)

    @staticmethod
    def empty() -> TrackList:
        f = np.zeros(0, dtype=np.float64)
        i = np.zeros(0, dtype=np.int64)
        return TrackList(i, f, i, i, f, f, f, f, f, f, f, i)

    def as_dict(self) -> dict[str, NDArray[np.generic]]:
        return {name: getattr(self, name) for name in TRACK_FIELDS}

    def confirmed(self) -> TrackList:
        """The rows of confirmed and coasting tracks (status >= 1), as copies."""
        keep = self.status >= TRACK_CONFIRMED
        return TrackList(**{name: getattr(self, name)[keep] for name in TRACK_FIELDS})

    @staticmethod
    def concatenate(parts: Sequence[TrackList]) -> TrackList:
        """The rows of ``parts`` one after the other (e.g. the cycles of a recording)."""
        if not parts:
            return TrackList.empty()
        return TrackList(
            **{name: np.concatenate([getattr(p, name) for p in parts]) for name in TRACK_FIELDS}
        )


#: The numeric fields of :class:`TruthObject`, in order.
TRUTH_NUMBERS = ("x_m", "y_m", "range_m", "azimuth_deg", "radial_velocity_mps")


@dataclass(frozen=True)
class TruthObject:
    """Ground truth of one simulated object at one cycle (radar frame, ROS REP 103).

    The simulator makes it (:mod:`radarcli.sim.scene`), recordings and outputs carry it
    (``/ground_truth/targets``, the HDF5 ``truth`` group), compare reads it.

    Attributes
    ----------
    object_id : str
        Identifier, stable across cycles.
    x_m, y_m : float
        Forward and left position, in metres.
    range_m : float
        Distance from the radar, in metres (>= 0).
    azimuth_deg : float
        Azimuth, positive to the left, in degrees (-180..180).
    radial_velocity_mps : float
        Range rate, positive receding, in m/s.
    """

    object_id: str
    x_m: float
    y_m: float
    range_m: float
    azimuth_deg: float
    radial_velocity_mps: float

    def __post_init__(self) -> None:
        if not isinstance(self.object_id, str) or not self.object_id:
            raise ConfigError(
                f"truth object: object_id = {self.object_id!r} must be a non-empty string"
            )
        for name in TRUTH_NUMBERS:
            value = getattr(self, name)
            if (
                isinstance(value, bool)
                or not isinstance(value, int | float)
                or not math.isfinite(value)
            ):
                raise ConfigError(
                    f"truth object {self.object_id!r}: {name} = {value!r} must be a finite number"
                )
        if self.range_m < 0:
            raise ConfigError(
                f"truth object {self.object_id!r}: range_m = {self.range_m} must be >= 0"
            )
        if not -180.0 <= self.azimuth_deg <= 180.0:
            raise ConfigError(
                f"truth object {self.object_id!r}: azimuth_deg = {self.azimuth_deg} "
                "must be in -180..180"
            )

    def as_dict(self) -> dict[str, Any]:
        """The JSON object of ``/ground_truth/targets`` (schema ``radarcli.GroundTruth``)."""
        return {  # TRUTH_NUMBERS, written out: this runs for every object of every cycle
            "object_id": self.object_id,
            "x_m": float(self.x_m),
            "y_m": float(self.y_m),
            "range_m": float(self.range_m),
            "azimuth_deg": float(self.azimuth_deg),
            "radial_velocity_mps": float(self.radial_velocity_mps),
        }
