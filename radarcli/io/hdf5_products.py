"""HDF5 output of ``radarcli process``: radar images, targets, tracks and ground truth.

Layout (netCDF-4 and CF-1.8 compatible, so ``xarray.open_dataset(path,
engine="h5netcdf")`` or ``engine="netcdf4"`` gives named dimensions,
coordinates, decoded datetimes and units; MATLAB's ``h5read`` reads it too).
Every ``units`` string parses in UDUNITS-2 (cf-units, cfunits): ``m``, ``s``,
``m/s``, ``degree``, ``1``; UDUNITS has no ``dB``, so decibels are written in
its logarithmic form, ``0.1 lg(re 1)`` (dB re 1) and ``0.1 lg(re 1 V2)`` (dB re
1 V^2), with the reference spelt out in a ``reference`` attribute.

``/``
    ``image`` float32 (time, range, azimuth), dB (MUSIC: re 1, the
    pseudo-spectrum; BF, Capon: re 1 V^2), chunked one cycle per chunk, with
    the standard filters shuffle + deflate, so any HDF5 reader decodes it (the
    writer encodes the chunks itself, see :func:`encode_shuffle_deflate`);
    grown as cycles arrive (written every ``FLUSH_CYCLES`` cycles); values keep
    12 mantissa bits (attribute ``mantissa_bits``; error below 0.008 dB, see
    :mod:`radarcli.io.precision`). A MUSIC range bin with no wave (MDL/AIC found
    L = 0, so the spectrum is 1, 0 dB, everywhere) is NaN, the ``_FillValue``:
    93-96 % of the bins of a typical cycle.
    ``time`` (CF time coordinate: ``seconds since`` the first cycle's log time,
    ISO 8601 UTC; ``axis = "T"``, ``standard_name = "time"``), ``range`` (m),
    ``azimuth`` (degree, positive left) are HDF5 dimension scales with
    ``units`` (CF has no standard name for a sensor's range or azimuth);
    ``cycle`` (time) is the recording's cycle index; ``cycles_averaged`` (time)
    the cycles in the time average: the warm-up after a (re)start has fewer,
    and MUSIC there can show spikes in noise-only bins (the image's
    ``warmup`` attribute says so). Root attributes: ``radar_config`` and
    ``pipeline_config`` (JSON), ``source``, ``radarcli_version``, ``Conventions``.
``/targets``
    1-D variables ``cycle``, ``time`` (the same CF units), ``range``,
    ``azimuth``, ``x``, ``y``, ``power`` (dB re 1 V^2), ``snr`` (dB),
    ``radial_velocity`` (m/s, positive receding, NaN when not estimated),
    ``cluster_size`` (int64, >= 1), ``track_id`` (int64, the track the target
    was assigned to, -1 none) over dimension ``target``, each with ``units``
    and ``long_name``.
``/tracks``
    The tracker's state after every cycle, one row per (cycle, track):
    ``cycle``, ``time``, ``track_id``, ``status`` (int8, ``flag_values`` 0 1 2
    = ``flag_meanings`` tentative confirmed coasting), ``x``, ``y`` (m),
    ``vx``, ``vy`` (m/s), ``range`` (m), ``azimuth`` (degree),
    ``radial_velocity`` (m/s), ``target_index`` (the row of ``/targets``
    assigned this cycle, -1 when coasting) over dimension ``track_point``
    (:data:`radarcli.products.TRACK_UNITS`). Empty with ``tracker = "none"``.
``/truth``
    When the input has ground truth (simulations): one row per cycle and
    object over dimension ``truth_point``: ``cycle``, ``time``, ``object_id``
    (string), ``range``, ``azimuth``, ``x``, ``y``, ``radial_velocity``.

With ``image=False`` the root holds only the ``time``, ``cycle`` and
``cycles_averaged`` variables and the axes, and the groups.

The tables' rows are buffered and written in whole chunks of ``TABLE_CHUNK_ROWS``
(the rest when the file is closed) and written directly: integer columns deflated once
by the writer (a chunk written in part at every flush was deflated again each time),
float columns without a filter (:func:`_table_deflate`).
A table's variables are made at its first write, so a table shorter than one
chunk is one chunk of exactly its rows (no padding deflated and stored). The
file is only renamed into place when complete, so nothing reads it in between.
Datasets and attributes are made with :mod:`radarcli.io.hdf5_lowlevel` (the
same objects as h5py's high-level calls, at a third of the cost).
"""

from __future__ import annotations

import functools
import json
import os
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from dataclasses import field as dataclass_field
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from radarcli import __version__
from radarcli.io.hdf5_lowlevel import attach_scale, new_dataset, set_attrs
from radarcli.io.precision import IMAGE_MANTISSA_BITS, round_mantissa
from radarcli.io.products import ProductWriter
from radarcli.products import (
    TARGET_FIELDS,
    TARGET_UNITS,
    TRACK_COASTING,
    TRACK_CONFIRMED,
    TRACK_FIELDS,
    TRACK_TENTATIVE,
    TRACK_UNITS,
    CycleResult,
)

#: Chunks are filled with the default fill value when allocated, so the unwritten
#: part of a partly written chunk (the last chunk of a growing 1-D variable) is
#: defined rather than left to HDF5's default policy ("ifset", no fill value set).
FILL_TIME = "alloc"

#: Cycles buffered in memory between two writes (a 256 x 401 image is 0.4 MB).
FLUSH_CYCLES = 64

#: Rows of a table's variable per chunk; table rows are written in whole chunks (the
#: rest at the end), so each chunk is deflated once instead of again at every flush.
TABLE_CHUNK_ROWS = 4096

#: Rows per chunk of the root variables over time (not filtered); written in whole
#: chunks as the tables' are (whose index variables have the tables' chunks).
ROOT_CHUNK_ROWS = 1024
_ROOT_DTYPES = {"time": np.dtype(np.float64), "cycle": np.dtype(np.int64)}
_ROOT_DTYPES["cycles_averaged"] = np.dtype(np.int64)

#: zlib strategy for each byte plane of a shuffled float32 image chunk, least
#: significant byte first. Z_RLE only codes runs of the previous byte, with no
#: match search: with 12 mantissa bits plane 0 is all zero and plane 3 (the
#: exponent) is mostly runs, so it is about twice as fast as level 1 over the
#: whole chunk for a slightly larger file (measured: README, "Speed";
#: docs/process.md).
PLANE_STRATEGIES: tuple[int, ...] = (zlib.Z_RLE, zlib.Z_RLE, zlib.Z_RLE, zlib.Z_RLE)

#: RFC 1950 header: deflate with a 32 KiB window, no dictionary, level "fastest"
#: (the level field is informational).
_ZLIB_HEADER = b"\x78\x01"


#: Units of the target variables, as UDUNITS-2 parses them (cf-units, cfunits): UDUNITS
#: knows no "dB" or "deg"; "0.1 lg(re X)" is its spelling of "dB re X".
DB_RE_1 = "0.1 lg(re 1)"
DB_RE_1_V2 = "0.1 lg(re 1 V2)"
_TARGET_HDF5_UNITS = {**TARGET_UNITS, "power": DB_RE_1_V2, "snr": DB_RE_1}
_TARGET_ATTRS = {
    "power": {"reference": "1 V^2"},
    "snr": {"reference": "1 (the CFAR noise estimate of the bin)"},
}

#: Ground-truth variables of the ``truth`` group: name -> (TruthObject field, units, long name).
TRUTH_VARIABLES = {
    "range": ("range_m", "m", "true range of the object"),
    "azimuth": ("azimuth_deg", "degree", "true azimuth, positive to the left (ROS REP 103)"),
    "x": ("x_m", "m", "true x, forward (ROS REP 103)"),
    "y": ("y_m", "m", "true y, left (ROS REP 103)"),
    "radial_velocity": ("radial_velocity_mps", "m/s", "true range rate, positive receding"),
}


def time_units(first_ns: int | None) -> tuple[str, int]:
    """CF time units ``seconds since <ISO 8601 UTC>`` of the first cycle, and that origin
    (ns since 1970).

    The origin is the first cycle's log time (``first_ns``) rounded down to the
    microsecond (ISO 8601 with microseconds); a stored time is its cycle's log time minus
    the origin, in integer ns, over 1e9: the float nearest the exact offset.
    """
    import datetime as dt

    if first_ns is None:
        return "seconds since 1970-01-01T00:00:00Z", 0
    us = int(first_ns) // 1000
    origin = dt.datetime(1970, 1, 1, tzinfo=dt.UTC) + dt.timedelta(microseconds=us)
    text = origin.strftime("%Y-%m-%dT%H:%M:%S")
    if us % 1_000_000:
        text += f".{origin.microsecond:06d}"
    return f"seconds since {text}Z", us * 1000


#: Methods whose image is the MUSIC pseudo-spectrum (the grid-free ones draw it too).
MUSIC_IMAGE_METHODS = ("music", "esprit", "root-music")


def image_reference(method: str) -> tuple[str, str]:
    """UDUNITS units and the reference of 0 dB of a pipeline's image (its ``method``)."""
    if method in MUSIC_IMAGE_METHODS:
        return DB_RE_1, (
            "1: MUSIC pseudo-spectrum a^H a / (a^H E_N E_N^H a), 1 (0 dB) in a bin with no "
            "wave, which is stored as NaN (_FillValue)"
        )
    return DB_RE_1_V2, "1 V^2 per source at the ADC input"


_CYCLES_AVERAGED = (
    "cycles in the time average of the covariance after this cycle (1: first after a (re)start)"
)
_WARMUP = (
    "cycles whose cycles_averaged is below 1 / (1 - alpha) are the warm-up of the time "
    "average: MUSIC there has few effective snapshots and can show spikes (50-70 dB) in "
    "noise-only bins; they are kept as computed (radarcli plot scales its colour bar from "
    "the cycle it shows)"
)


@dataclass(frozen=True)
class _Table:
    """A group of 1-D variables over one growing dimension (the targets, the tracks)."""

    group: str
    dim: str
    dim_long_name: str
    fields: tuple[str, ...]
    units: dict[str, str]
    long_names: dict[str, str]
    dtypes: dict[str, Any]
    attrs: dict[str, dict[str, Any]] = dataclass_field(default_factory=dict)


_TARGET_DTYPES = {"cycle": np.int64, "cluster_size": np.int64, "track_id": np.int64}
_LONG_NAMES = {
    "cycle": "radar cycle index",
    "time": "cycle time",
    "range": "target range",
    "azimuth": "target azimuth, positive to the left (ROS REP 103)",
    "x": "target x, forward (ROS REP 103)",
    "y": "target y, left (ROS REP 103)",
    "power": "estimated wave power re 1 V^2 (least squares on the covariance)",
    "snr": "wave power over the CFAR noise estimate of its range bin",
    "radial_velocity": "target range rate, positive receding",
    "cluster_size": "peaks of one object merged into this target",
    "track_id": "id of the track the target was assigned to (-1: none)",
}
_TRACK_LONG_NAMES = {
    "cycle": "radar cycle index",
    "time": "cycle time",
    "track_id": "track identity (increasing from 0, never reused)",
    "status": "track status",
    "x": "filtered track x, forward (ROS REP 103)",
    "y": "filtered track y, left (ROS REP 103)",
    "vx": "filtered track velocity along x",
    "vy": "filtered track velocity along y",
    "range": "range of the filtered track position",
    "azimuth": "azimuth of the filtered track position, positive to the left",
    "radial_velocity": "range rate of the filtered track state, positive receding",
    "target_index": "index into /targets of this cycle's assigned target (-1: coasting)",
}
TARGETS_TABLE = _Table(
    "targets",
    "target",
    "target index",
    TARGET_FIELDS,
    _TARGET_HDF5_UNITS,
    _LONG_NAMES,
    _TARGET_DTYPES,
    _TARGET_ATTRS,
)
TRACKS_TABLE = _Table(
    "tracks",
    "track_point",
    "index of a (cycle, track) state",
    TRACK_FIELDS,
    TRACK_UNITS,
    _TRACK_LONG_NAMES,
    {"cycle": np.int64, "track_id": np.int64, "status": np.int8, "target_index": np.int64},
    {
        "status": {
            "flag_values": np.array(
                [TRACK_TENTATIVE, TRACK_CONFIRMED, TRACK_COASTING], dtype=np.int8
            ),
            "flag_meanings": "tentative confirmed coasting",
        }
    },
)


TRUTH_FIELDS = ("cycle", "time", "object_id", *TRUTH_VARIABLES)
TRUTH_TABLE = _Table(
    "truth",
    "truth_point",
    "ground-truth row index",
    TRUTH_FIELDS,
    {"cycle": "1", "time": "s", "object_id": "", **{k: v[1] for k, v in TRUTH_VARIABLES.items()}},
    {
        "cycle": "radar cycle index",
        "time": "cycle time",
        "object_id": "simulated object identifier",
        **{k: v[2] for k, v in TRUTH_VARIABLES.items()},
    },
    {"cycle": np.int64, "object_id": h5py.string_dtype()},
)


def shuffle_bytes(values: NDArray[Any]) -> NDArray[np.uint8]:
    """HDF5's shuffle filter: byte ``k`` of every element, for each ``k`` in turn.

    Returns ``(itemsize, values.size)`` uint8, row ``k`` holding byte ``k`` of
    the elements in C order as stored in memory (little-endian on x86 and ARM).
    """
    b = np.ascontiguousarray(values).view(np.uint8).reshape(-1, values.dtype.itemsize)
    return b.T.copy()


def deflate_planes(planes: NDArray[np.uint8], strategies: Sequence[int], level: int = 1) -> bytes:
    """One zlib stream (RFC 1950) of ``planes.tobytes()``, each row coded with its own strategy.

    ``planes`` : (P, n) uint8, C-contiguous; ``strategies`` : P zlib strategies.
    Every row is a fresh raw deflate stream that ends on a full flush (byte
    aligned, no reference to earlier rows) except the last, which ends the
    stream; one header and the Adler-32 of all bytes make it a single zlib
    stream that ``zlib.decompress`` (and HDF5's deflate filter) reads back.
    An all-zero row (byte 0 of a float32 with at most 15 mantissa bits) takes
    its code from a cache and its checksum in closed form: the same bytes, faster.
    """
    if len(strategies) != planes.shape[0]:
        raise ValueError(f"{len(strategies)} strategies for {planes.shape[0]} byte planes")
    n = planes.shape[1]
    parts = [_ZLIB_HEADER]
    adler = 1
    last = planes.shape[0] - 1
    for k, strategy in enumerate(strategies):
        row, mode = planes[k], zlib.Z_FINISH if k == last else zlib.Z_FULL_FLUSH
        if row.any():
            c = zlib.compressobj(level, zlib.DEFLATED, -15, 8, strategy)
            parts += (c.compress(row), c.flush(mode))
            adler = zlib.adler32(row, adler)
        else:
            parts.append(_deflate_zeros(n, strategy, level, mode))
            adler = _adler32_zeros(n, adler)
    parts.append(adler.to_bytes(4, "big"))
    return b"".join(parts)


@functools.lru_cache(maxsize=32)
def _deflate_zeros(n: int, strategy: int, level: int, mode: int) -> bytes:
    """Raw deflate of ``n`` zero bytes ending with flush ``mode``, as in :func:`deflate_planes`."""
    c = zlib.compressobj(level, zlib.DEFLATED, -15, 8, strategy)
    return c.compress(bytes(n)) + c.flush(mode)


def _adler32_zeros(n: int, adler: int) -> int:
    """``zlib.adler32(bytes(n), adler)``: zeros keep sum A and add ``n * A`` to sum B."""
    a, b = adler & 0xFFFF, adler >> 16
    return (((b + n * a) % 65521) << 16) | a


def encode_shuffle_deflate(
    values: NDArray[Any], strategies: Sequence[int] = PLANE_STRATEGIES, level: int = 1
) -> bytes:
    """The stored bytes of one HDF5 chunk ``values`` under the filters shuffle + deflate.

    For ``Dataset.id.write_direct_chunk(offset, data, filter_mask=0)`` on a
    dataset declared with ``shuffle=True, compression="gzip"``, whose reads go
    through HDF5's own filters. ``values`` must be the whole chunk, in the
    dataset's dtype; ``strategies`` : one zlib strategy per byte of the dtype.
    """
    return deflate_planes(shuffle_bytes(values), strategies, level)


class _GuardedFile:
    """The output file as HDF5 sees it (h5py's file-object driver): writes never fail.

    After a failed HDF5 write (disk full, quota, file-size limit) the HDF5
    library is left in a state where releasing or closing the file crashes
    the process (h5py: segmentation fault), which in a batch job would take
    every other recording with it. So HDF5 writes through this object, which
    keeps the first OS error instead of passing it on, skips every later write
    (keeping the file position right), and :meth:`check` raises the error
    between HDF5 calls; the writer then closes the file normally and
    :class:`~radarcli.io.products.ProductWriter` deletes it. :meth:`discard`
    stops all writes: nothing more reaches a file that is about to be deleted.
    """

    def __init__(self, path: Path) -> None:
        self._raw = open(path, "w+b", buffering=0)  # closed in close()
        self.error: OSError | None = None
        self._discarded = False

    def write(self, data: Any) -> int:
        view = memoryview(data).cast("B")
        n = view.nbytes
        if self.error is None and not self._discarded:
            try:
                done = 0
                while done < n:
                    done += self._raw.write(view[done:]) or 0
                return n
            except OSError as err:
                self.error = err
                self._raw.seek(self._raw.tell() - done + n)
                return n
        self._raw.seek(n, os.SEEK_CUR)
        return n

    def read(self, size: int = -1) -> bytes:
        return self._raw.read(size)

    def readinto(self, buf: Any) -> int:
        return self._raw.readinto(buf) or 0

    def seek(self, offset: int, whence: int = os.SEEK_SET) -> int:
        return self._raw.seek(offset, whence)

    def tell(self) -> int:
        return self._raw.tell()

    def truncate(self, size: int | None = None) -> int:
        if self.error is not None or self._discarded:
            return self._raw.tell() if size is None else size
        try:
            return self._raw.truncate(size)
        except OSError as err:
            self.error = err
            return self._raw.tell() if size is None else size

    def flush(self) -> None:
        """Nothing to do: the file is unbuffered (HDF5 flushes its own caches)."""

    def check(self) -> None:
        """Raise the OS error a write met, if any (once per writer: it is the one to report)."""
        if self.error is not None and not self._discarded:
            self._discarded = True
            raise self.error

    def discard(self) -> None:
        self._discarded = True

    def close(self) -> None:
        self._raw.close()


def _scale(
    group: h5py.Group,
    name: str,
    data: NDArray[Any] | None,
    dtype: Any,
    units: str,
    long_name: str,
    rows: int | None = None,
) -> h5py.Dataset:
    """A dimension scale: ``data``, or growing (None) in unfiltered chunks of ``rows``
    (default :data:`ROOT_CHUNK_ROWS`)."""
    if data is None:
        chunks = (ROOT_CHUNK_ROWS if rows is None else rows,)
        ds = new_dataset(
            group, name, dtype, shape=(0,), maxshape=(None,), chunks=chunks, fill_alloc=True
        )
    else:
        ds = new_dataset(group, name, dtype, data=data)
    ds.make_scale(name)
    set_attrs(ds, {"units": units, "long_name": long_name})
    return ds


def _table_deflate(dtype: np.dtype[Any], level: int) -> int | None:
    """The deflate level of a table column, None (no filter) for a float column.

    Deflate takes a float64 column of full mantissas (positions, powers, times) down by
    only 4-15 % at level 1, for about 0.2 us a value (0.7 ms for the 3600 track rows of
    200 highway cycles: a sixth of the tracker's cost in ``process``); integers (cycles,
    ids, statuses, indices) deflate well. Both are standard HDF5 datasets: a float column
    simply has no filter.
    """
    return None if dtype.kind == "f" else level


def _write_chunks(
    ds: h5py.Dataset, rows: int, dtype: Any, start: int, values: NDArray[Any], level: int | None
) -> None:
    """Write ``values`` to the 1-D ``ds`` (chunks of ``rows``, ``dtype``: given, as h5py
    looks them up at each call) from row ``start`` (a chunk boundary) as whole chunks,
    written directly; the last one is padded with the fill value (0), as HDF5 stores a
    partly written chunk. ``level``: that of the dataset's deflate filter, None without.

    Each chunk of a deflated dataset is deflated here, once (always with filter mask
    0: a float column has no filter at all, :func:`_table_deflate`, rather than
    chunks flagged as unfiltered in a deflated dataset, which a reader ignoring
    filter masks would misread).
    """
    data = np.ascontiguousarray(values, dtype=dtype)
    raw = level is None
    for at in range(0, data.size, rows):
        block = data[at : at + rows]
        if block.size < rows:
            block = np.concatenate([block, np.zeros(rows - block.size, dtype=data.dtype)])
        chunk = block.tobytes() if raw else zlib.compress(block.data, level or 0)
        ds.id.write_direct_chunk((start + at,), chunk, filter_mask=0)


class Hdf5ProductWriter(ProductWriter):
    """Writes one ``process`` output to HDF5, incrementally and atomically (see ProductWriter)."""

    compression_level = 1

    def __init__(self, path: str | Path, **kwargs: Any) -> None:
        super().__init__(path, **kwargs)
        self._attrs = {
            "radar_config": json.dumps(self.radar_config, sort_keys=True),
            "pipeline_config": json.dumps(self.pipeline_config, sort_keys=True),
            "source": self.source,
            "radarcli_version": __version__,
            "title": f"radarcli process output of {self.source}",
            "Conventions": "CF-1.8",
        }
        self._f: h5py.File | None = None
        self._ds: dict[str, h5py.Dataset] = {}
        self._n_cycles = 0
        self._tables: tuple[_Table, ...] = (TARGETS_TABLE, TRACKS_TABLE)
        self._rows = {t.group: 0 for t in self._tables}  # rows written per table
        self._targets_seen = 0  # targets received, written or buffered
        # The cycles' target and track lists (with the targets before them), made into
        # columns once per flush (_table_columns), as the ground truth.
        self._buf_targets: list[tuple[float, Any]] = []  # (time from the origin, targets)
        self._buf_tracks: list[tuple[float, int, Any]] = []  # (time, targets before, tracks)
        # The root variables over time: rows not yet written (whole chunks, the rest at the end).
        self._root: dict[str, list[Any]] = {name: [] for name in _ROOT_DTYPES}
        self._root_rows = 0  # rows written
        self._pending = 0  # cycles since the last flush
        self._buf_chunks: list[bytes] = []  # encoded image chunks, one per cycle
        self._image_shape = (self.range_m.size, self.azimuth_deg.size)
        self._buf_rows: dict[str, list[dict[str, NDArray[Any]]]] = {
            t.group: [] for t in (*self._tables, TRUTH_TABLE)
        }
        self._rows["truth"] = 0
        self._has_truth = False  # the truth table is created at the first cycle with truth
        self._buf_truth: list[tuple[int, float, tuple[Any, ...]]] = []  # (index, time, objects)
        self._origin_ns: int | None = None  # the first cycle's time, "seconds since" it
        self._time_units = time_units(None)[0]
        self._chunk_rows: dict[str, int] = {}  # rows per chunk of the tables made so far
        self._method = str(self.pipeline_config.get("method", ""))

    def _open(self, tmp: Path) -> None:
        self._file = _GuardedFile(tmp)
        f = h5py.File(self._file, "w", track_order=True)
        self._f = f
        set_attrs(f, self._attrs)
        t = _scale(f, "time", None, np.float64, self._time_units, "cycle time (log time)")
        set_attrs(t, {"standard_name": "time", "axis": "T", "calendar": "standard"})
        self._ds["time"] = t
        _scale(f, "range", self.range_m, np.float64, "m", "range of the range-bin centre")
        _scale(
            f,
            "azimuth",
            self.azimuth_deg,
            np.float64,
            "degree",
            "azimuth, positive to the left (ROS REP 103)",
        )
        for name, long_name in (
            ("cycle", "radar cycle index"),
            ("cycles_averaged", _CYCLES_AVERAGED),
        ):
            ds = new_dataset(
                f,
                name,
                np.int64,
                shape=(0,),
                maxshape=(None,),
                chunks=(ROOT_CHUNK_ROWS,),
                fill_alloc=True,
            )
            set_attrs(ds, {"units": "1", "long_name": long_name})
            attach_scale(ds, t, 0)
            self._ds[name] = ds
        if self.image:
            self._open_image(f)
        for table in self._tables:
            f.create_group(table.group, track_order=True)  # its variables: _create_table

    def _open_image(self, f: h5py.File) -> None:
        nb, na = self.range_m.size, self.azimuth_deg.size
        img = f.create_dataset(
            "image",
            fill_time=FILL_TIME,
            fillvalue=np.float32(np.nan),
            shape=(0, nb, na),
            maxshape=(None, nb, na),
            dtype=np.float32,
            chunks=(1, nb, na),
            compression="gzip",
            compression_opts=self.compression_level,
            shuffle=True,
        )
        units, reference = image_reference(self._method)
        set_attrs(
            img,
            {
                "_FillValue": np.float32(np.nan),
                "units": units,
                "reference": reference,
                "long_name": "spatial spectrum (radar image) per range bin, dB (see reference)",
                "mantissa_bits": IMAGE_MANTISSA_BITS,
                "warmup": _WARMUP,
            },
        )
        for i, name in enumerate(("time", "range", "azimuth")):
            attach_scale(img, f[name], i)
        self._ds["image"] = img

    def _create_table(self, table: _Table, chunk_rows: int) -> None:
        """The variables of ``table`` (its group exists), chunked ``chunk_rows`` rows.

        Made when its first rows are written, or at the end: a table shorter than
        :data:`TABLE_CHUNK_ROWS` is then one chunk of exactly its rows, so no
        padding is deflated and stored.
        """
        assert self._f is not None
        self._chunk_rows[table.group] = chunk_rows
        g = self._f[table.group]
        index = _scale(g, table.dim, None, np.int64, "1", table.dim_long_name, chunk_rows)
        self._ds[f"{table.group}/{table.dim}"] = index
        for name in table.fields:
            dtype = np.dtype(table.dtypes.get(name, np.float64))
            ds = new_dataset(
                g,
                name,
                dtype,
                shape=(0,),
                maxshape=(None,),
                chunks=(chunk_rows,),
                deflate=_table_deflate(dtype, self.compression_level),
                fill_alloc=True,
            )
            attrs: dict[str, Any] = {"units": table.units[name]} if table.units[name] else {}
            if name == "time":
                attrs["units"] = self._time_units
            attrs["long_name"] = table.long_names[name]
            set_attrs(ds, {**attrs, **table.attrs.get(name, {})})
            attach_scale(ds, index, 0)
            self._ds[f"{table.group}/{name}"] = ds

    def _write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle's products (buffered; flushed every ``FLUSH_CYCLES`` cycles).

        ``truth``: the input's ground truth of this cycle (TruthObjects) or None;
        the ``truth`` group is created at the first cycle that has some.
        """
        assert self._f is not None  # write() checked require_open()
        ns = result.log_time_ns
        if self._origin_ns is None:
            self._time_units, self._origin_ns = time_units(ns)
            self._ds["time"].attrs["units"] = self._time_units  # the tables' are made with it
        if self.image:
            self._buf_chunks.append(self._image_chunk(result))
        t = (ns - self._origin_ns) / 1e9  # exact in ns, then one rounding
        self._root["time"].append(t)
        self._root["cycle"].append(result.index)
        self._root["cycles_averaged"].append(result.cycles_averaged)
        self._pending += 1
        if len(result.targets):
            self._buf_targets.append((t, result.targets))
        if len(result.tracks):
            self._buf_tracks.append((t, self._targets_seen, result.tracks))
        self._targets_seen += len(result.targets)
        if truth is not None:
            self._has_truth = True
            if truth:
                self._buf_truth.append((result.index, t, tuple(truth)))
        if self._pending >= FLUSH_CYCLES:
            self._flush()
            self._file.check()

    @staticmethod
    def _truth_columns(cycles: list[tuple[int, float, tuple[Any, ...]]]) -> dict[str, NDArray[Any]]:
        """The truth table's columns of the buffered ``(index, time_s, objects)`` cycles
        (made once per flush: one array per column, not per cycle)."""
        rows = [(index, t, o) for index, t, objects in cycles for o in objects]
        cols: dict[str, NDArray[Any]] = {
            "cycle": np.array([r[0] for r in rows], dtype=np.int64),
            "time": np.array([r[1] for r in rows], dtype=np.float64),
            "object_id": np.array([r[2].object_id for r in rows], dtype=object),
        }
        for name, (field, _, _) in TRUTH_VARIABLES.items():
            cols[name] = np.array([getattr(r[2], field) for r in rows], dtype=np.float64)
        return cols

    def _table_columns(self) -> None:
        """The buffered cycles' targets and tracks as one set of columns each: times
        from the origin, ``target_index`` as the row in ``/targets`` (-1: none)."""
        if self._buf_targets:
            parts = [p for _, p in self._buf_targets]
            cols = {n: np.concatenate([getattr(p, n) for p in parts]) for n in TARGET_FIELDS}
            cols["time"] = np.repeat([t for t, _ in self._buf_targets], [len(p) for p in parts])
            self._buf_rows["targets"].append(cols)
            self._buf_targets = []
        if self._buf_tracks:
            tracks = [tr for _, _, tr in self._buf_tracks]
            sizes = [len(tr) for tr in tracks]
            cols = {n: np.concatenate([getattr(tr, n) for tr in tracks]) for n in TRACK_FIELDS}
            seen = np.repeat([s for _, s, _ in self._buf_tracks], sizes)
            ti = cols["target_index"]  # of each cycle's targets
            cols["target_index"] = np.where(ti >= 0, ti + seen, -1)
            cols["time"] = np.repeat([t for t, _, _ in self._buf_tracks], sizes)
            self._buf_rows["tracks"].append(cols)
            self._buf_tracks = []

    def _image_chunk(self, result: CycleResult) -> bytes:
        """The encoded chunk of one cycle's image; MUSIC rows with no wave become NaN."""
        if result.image_db is None:
            raise ValueError("image output requested but the result has no image")
        if result.image_db.shape != self._image_shape:
            raise ValueError(
                f"cycle {result.index}: image shape {result.image_db.shape} is not "
                f"(range bins, azimuths) = {self._image_shape}"
            )
        rounded = round_mantissa(result.image_db)
        if self._method in MUSIC_IMAGE_METHODS and result.image_waves is not None:
            empty = np.asarray(result.image_waves) == 0
            if empty.any():
                rounded = np.array(rounded, dtype=np.float32)
                rounded[empty] = np.nan
        return encode_shuffle_deflate(rounded, level=self.compression_level)

    def _flush(self, final: bool = False) -> None:
        """Write the buffered cycles, and the tables' buffered rows in whole chunks
        (``final``: all of them)."""
        f = self._f
        assert f is not None
        # One handle per growing variable (self._ds, filled as they are made), held for the
        # writer's lifetime: HDF5 writes a dataset's cached chunks when its last handle
        # closes, and handles looked up per flush close whenever Python collects them,
        # which made the allocation order, and so the file's bytes, differ from run to run.
        if self._has_truth and TRUTH_TABLE not in self._tables:
            f.create_group(TRUTH_TABLE.group, track_order=True)
            self._tables = (*self._tables, TRUTH_TABLE)
        if self._buf_truth:
            self._buf_rows["truth"].append(self._truth_columns(self._buf_truth))
            self._buf_truth = []
        self._table_columns()
        n = self._pending
        if n and self.image:
            img = self._ds["image"]
            img.resize((self._n_cycles + n, *img.shape[1:]))
            # Written straight to the file (no chunk cache), in cycle order.
            for j, chunk in enumerate(self._buf_chunks):
                img.id.write_direct_chunk((self._n_cycles + j, 0, 0), chunk, filter_mask=0)
        self._n_cycles += n
        self._pending, self._buf_chunks = 0, []
        self._flush_root(final)
        for t in self._tables:
            self._flush_table(t, final)
        f.flush()  # write the cached chunks now, at the same point in every run

    def _flush_root(self, final: bool) -> None:
        """Write the whole chunks of the buffered root variables (``final``: all rows)."""
        total = len(self._root["time"])
        m = total if final else total - total % ROOT_CHUNK_ROWS
        if not m:
            return
        j = self._root_rows
        for name, dtype in _ROOT_DTYPES.items():
            ds = self._ds[name]
            ds.resize((j + m,))
            _write_chunks(ds, ROOT_CHUNK_ROWS, dtype, j, np.array(self._root[name][:m]), None)
            del self._root[name][:m]
        self._root_rows = j + m

    def _flush_table(self, table: _Table, final: bool) -> None:
        """Write the whole chunks of the buffered rows of ``table`` (``final``: all rows),
        each deflated here once; its variables are made at the first write."""
        buf = self._buf_rows[table.group]
        if not final and sum(b[table.fields[0]].size for b in buf) < TABLE_CHUNK_ROWS:
            return  # no whole chunk yet
        cols = {name: np.concatenate([b[name] for b in buf]) for name in table.fields if buf}
        total = cols[table.fields[0]].size if cols else 0
        m = total if final else total - total % TABLE_CHUNK_ROWS
        rest = {name: values[m:] for name, values in cols.items()}
        self._buf_rows[table.group] = [rest] if m < total else []
        if table.group not in self._chunk_rows and (m or final):
            exact = final and self._rows[table.group] == 0 and 0 < total < TABLE_CHUNK_ROWS
            self._create_table(table, total if exact else TABLE_CHUNK_ROWS)
        if not m:
            return
        j = self._rows[table.group]
        ds = {name: self._ds[f"{table.group}/{name}"] for name in (table.dim, *table.fields)}
        for d in ds.values():
            d.resize((j + m,))
        rows = self._chunk_rows[table.group]
        index = np.arange(j, j + m)
        _write_chunks(ds[table.dim], rows, np.dtype(np.int64), j, index, None)
        for name, values in cols.items():
            dtype = np.dtype(table.dtypes.get(name, np.float64))
            if h5py.check_string_dtype(dtype) is None:
                level = _table_deflate(dtype, self.compression_level)
                _write_chunks(ds[name], rows, dtype, j, values[:m], level)
            else:  # variable-length strings live in the heap: HDF5 writes them
                ds[name][j : j + m] = values[:m]
        self._rows[table.group] = j + m

    def _close(self, ok: bool) -> None:
        f, self._f = self._f, None
        if f is None:
            return
        try:
            if ok:
                self._f = f
                self._flush(final=True)
                counts = {
                    "num_cycles": self._n_cycles,
                    "num_targets": self._rows["targets"],
                    "num_track_points": self._rows["tracks"],
                }
                set_attrs(f, counts)
                self._file.check()
                self._f = None
            else:
                self._file.discard()  # an error is on its way: write nothing more
        except BaseException:
            self._f = None
            self._file.discard()
            raise
        finally:
            self._ds = {}
            try:
                f.close()
            finally:
                self._file.close()
        self._file.check()  # the writes HDF5 made while closing
