"""HDF5 output of ``radarcli process``: radar images, target lists and ground truth.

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
    L = 0, so the spectrum is exactly 1, 0 dB, everywhere) is NaN, the
    ``_FillValue``: 93-96 % of the bins of a typical cycle.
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
    ``cluster_size`` (int64, >= 1) over dimension ``target``, each with
    ``units`` and ``long_name``.
``/truth``
    When the input has ground truth (simulations): one row per cycle and
    object over dimension ``truth_point``: ``cycle``, ``time``, ``object_id``
    (string), ``range``, ``azimuth``, ``x``, ``y``, ``radial_velocity``.

With ``image=False`` the root holds only the ``time``, ``cycle`` and
``cycles_averaged`` variables and the axes, and the groups.
"""

from __future__ import annotations

import functools
import json
import os
import zlib
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import h5py
import numpy as np
from numpy.typing import NDArray

from radarcli import __version__
from radarcli.io.precision import IMAGE_MANTISSA_BITS, round_mantissa
from radarcli.io.products import ProductWriter
from radarcli.products import TARGET_FIELDS, TARGET_UNITS, CycleResult

#: Chunks are filled with the default fill value when allocated, so the unwritten
#: part of a partly written chunk (the last chunk of a growing 1-D variable) is
#: defined rather than left to HDF5's default policy ("ifset", no fill value set).
FILL_TIME = "alloc"

#: Cycles buffered in memory between two writes (a 256 x 401 image is 0.4 MB).
FLUSH_CYCLES = 64

#: zlib strategy for each byte plane of a shuffled float32 image chunk, least
#: significant byte first. Z_RLE only codes runs of the previous byte, with no
#: match search. On the 256 x 401 highway images with 12 mantissa bits (plane 0
#: all zero, plane 3 the exponent) it takes 1.2 ms per image instead of 2.35 ms
#: for level 1 over the whole chunk, for 1.12x the size; level 1 on plane 2
#: would give 0.93x the size for 0.4 ms more.
PLANE_STRATEGIES: tuple[int, ...] = (zlib.Z_RLE, zlib.Z_RLE, zlib.Z_RLE, zlib.Z_RLE)

#: RFC 1950 header: deflate with a 32 KiB window, no dictionary, level "fastest"
#: (the level field is informational).
_ZLIB_HEADER = b"\x78\x01"

_TARGET_DTYPES = {"cycle": np.int64, "cluster_size": np.int64}

#: Units of the target variables, as UDUNITS-2 parses them (cf-units, cfunits): UDUNITS
#: knows no "dB" or "deg"; "0.1 lg(re X)" is its spelling of "dB re X".
DB_RE_1 = "0.1 lg(re 1)"
DB_RE_1_V2 = "0.1 lg(re 1 V2)"
_TARGET_HDF5_UNITS = {
    **TARGET_UNITS,
    "power": DB_RE_1_V2,
    "snr": DB_RE_1,
}
_REFERENCES = {"power": "1 V^2", "snr": "1 (the CFAR noise estimate of the bin)"}

#: Ground-truth variables of the ``truth`` group: name -> (TruthObject field, units, long name).
TRUTH_VARIABLES = {
    "range": ("range_m", "m", "true range of the object"),
    "azimuth": ("azimuth_deg", "degree", "true azimuth, positive to the left (ROS REP 103)"),
    "x": ("x_m", "m", "true x, forward (ROS REP 103)"),
    "y": ("y_m", "m", "true y, left (ROS REP 103)"),
    "radial_velocity": ("radial_velocity_mps", "m/s", "true range rate, positive receding"),
}


def time_units(first_time_s: float | None) -> tuple[str, float]:
    """CF time units ``seconds since <ISO 8601 UTC>`` of the first cycle, and that origin (s).

    The origin is the first cycle's log time rounded down to the microsecond
    (ISO 8601 with microseconds), so stored times are exact offsets from it.
    """
    import datetime as dt

    if first_time_s is None:
        return "seconds since 1970-01-01T00:00:00Z", 0.0
    us = int(np.floor(first_time_s * 1e6))
    origin = dt.datetime(1970, 1, 1, tzinfo=dt.UTC) + dt.timedelta(microseconds=us)
    text = origin.strftime("%Y-%m-%dT%H:%M:%S")
    if us % 1_000_000:
        text += f".{origin.microsecond:06d}"
    return f"seconds since {text}Z", us / 1e6


def image_reference(method: str) -> tuple[str, str]:
    """UDUNITS units and the reference of 0 dB of a pipeline's image (method music, bf, capon)."""
    if method == "music":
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
}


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
    maxshape: tuple[int | None, ...] | None = None,
) -> h5py.Dataset:
    if data is None:
        ds = group.create_dataset(
            name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(1024,), fill_time=FILL_TIME
        )
    else:
        ds = group.create_dataset(name, data=data, dtype=dtype, maxshape=maxshape)
    ds.make_scale(name)
    ds.attrs["units"] = units
    ds.attrs["long_name"] = long_name
    return ds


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
        self._n_targets = 0
        self._buf_time: list[float] = []
        self._buf_cycle: list[int] = []
        self._buf_chunks: list[bytes] = []  # encoded image chunks, one per cycle
        self._image_shape = (self.range_m.size, self.azimuth_deg.size)
        self._buf_targets: list[dict[str, NDArray[Any]]] = []
        self._buf_averaged: list[int] = []
        self._buf_truth: list[dict[str, Any]] = []
        self._has_truth = False
        self._n_truth = 0
        self._origin_s: float | None = None  # the first cycle's time, "seconds since" it
        self._method = str(self.pipeline_config.get("method", ""))

    def _open(self, tmp: Path) -> None:
        self._file = _GuardedFile(tmp)
        f = h5py.File(self._file, "w", track_order=True)
        self._f = f
        for k, v in self._attrs.items():
            f.attrs[k] = v
        t = _scale(f, "time", None, np.float64, time_units(None)[0], "cycle time (log time)")
        t.attrs.update({"standard_name": "time", "axis": "T", "calendar": "standard"})
        _scale(f, "range", self.range_m, np.float64, "m", "range of the range-bin centre")
        _scale(
            f,
            "azimuth",
            self.azimuth_deg,
            np.float64,
            "degree",
            "azimuth, positive to the left (ROS REP 103)",
        )
        for name, dtype, long_name in (
            ("cycle", np.int64, "radar cycle index"),
            ("cycles_averaged", np.int64, _CYCLES_AVERAGED),
        ):
            ds = f.create_dataset(
                name, shape=(0,), maxshape=(None,), dtype=dtype, chunks=(1024,), fill_time=FILL_TIME
            )
            ds.attrs["units"] = "1"
            ds.attrs["long_name"] = long_name
            ds.dims[0].attach_scale(t)
        if self.image:
            self._open_image(f)
        g = f.create_group("targets", track_order=True)
        tgt = _scale(g, "target", None, np.int64, "1", "target index")
        for name in TARGET_FIELDS:
            ds = self._column(g, name, _TARGET_DTYPES.get(name, np.float64))
            ds.attrs["units"] = _TARGET_HDF5_UNITS[name]
            ds.attrs["long_name"] = _LONG_NAMES[name]
            if name in _REFERENCES:
                ds.attrs["reference"] = _REFERENCES[name]
            ds.dims[0].attach_scale(tgt)

    def _column(self, group: h5py.Group, name: str, dtype: Any) -> h5py.Dataset:
        return group.create_dataset(
            name,
            fill_time=FILL_TIME,
            shape=(0,),
            maxshape=(None,),
            dtype=dtype,
            chunks=(4096,),
            compression="gzip",
            compression_opts=self.compression_level,
        )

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
        img.attrs["_FillValue"] = np.float32(np.nan)
        img.attrs["units"] = units
        img.attrs["reference"] = reference
        img.attrs["long_name"] = "spatial spectrum (radar image) per range bin, dB (see reference)"
        img.attrs["mantissa_bits"] = IMAGE_MANTISSA_BITS
        img.attrs["warmup"] = _WARMUP
        for i, name in enumerate(("time", "range", "azimuth")):
            img.dims[i].attach_scale(f[name])

    def _open_truth(self) -> None:
        f = self._f
        assert f is not None
        g = f.create_group("truth", track_order=True)
        pt = _scale(g, "truth_point", None, np.int64, "1", "ground-truth row index")
        cols: dict[str, tuple[Any, str, str]] = {
            "cycle": (np.int64, "1", "radar cycle index"),
            "time": (np.float64, f["time"].attrs["units"], "cycle time (log time)"),
            "object_id": (h5py.string_dtype(), "", "simulated object identifier"),
            **{k: (np.float64, u, n) for k, (_, u, n) in TRUTH_VARIABLES.items()},
        }
        for name, (dtype, units, long_name) in cols.items():
            ds = self._column(g, name, dtype)
            if units:
                ds.attrs["units"] = units
            ds.attrs["long_name"] = long_name
            ds.dims[0].attach_scale(pt)
        self._ds.update({f"truth/{n}": g[n] for n in ("truth_point", *cols)})

    def _write(self, result: CycleResult, truth: Any = None) -> None:
        """Append one cycle's products (buffered; flushed every ``FLUSH_CYCLES`` cycles).

        ``truth``: the input's ground truth of this cycle (TruthObjects) or None;
        the ``truth`` group is created at the first cycle that has some.
        """
        if self._f is None:
            raise RuntimeError("use Hdf5ProductWriter as a context manager")
        if self._origin_s is None:
            units, self._origin_s = time_units(result.time_s)
            self._f["time"].attrs["units"] = units
            self._f["targets/time"].attrs["units"] = units
        if self.image:
            self._buf_chunks.append(self._image_chunk(result))
        t = result.time_s - self._origin_s
        self._buf_time.append(t)
        self._buf_cycle.append(result.index)
        self._buf_averaged.append(result.cycles_averaged)
        if len(result.targets):
            cols: dict[str, Any] = result.targets.as_dict()
            self._buf_targets.append({**cols, "time": cols["time"] - self._origin_s})
        if truth is not None:
            self._has_truth = True
            for o in truth:
                row = {k: getattr(o, field) for k, (field, _, _) in TRUTH_VARIABLES.items()}
                self._buf_truth.append(
                    {"cycle": result.index, "time": t, "object_id": o.object_id, **row}
                )
        if len(self._buf_time) >= FLUSH_CYCLES:
            self._flush()
            self._file.check()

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
        if self._method == "music" and result.image_waves is not None:
            empty = np.asarray(result.image_waves) == 0
            if empty.any():
                rounded = np.array(rounded, dtype=np.float32)
                rounded[empty] = np.nan
        return encode_shuffle_deflate(rounded, level=self.compression_level)

    def _flush(self) -> None:
        f = self._f
        assert f is not None
        # One handle per growing variable, held for the writer's lifetime: HDF5 writes
        # a dataset's cached chunks when its last handle closes, and handles looked up
        # per flush close whenever Python collects them, which made the allocation
        # order, and so the file's bytes, differ from run to run.
        if "time" not in self._ds:
            names = ["time", "cycle", "cycles_averaged", *(["image"] if self.image else [])]
            self._ds.update({name: f[name] for name in names})
            self._ds.update({f"targets/{n}": f["targets"][n] for n in ("target", *TARGET_FIELDS)})
        if self._has_truth and "truth/cycle" not in self._ds:
            self._open_truth()
        ds = self._ds
        n = len(self._buf_time)
        if n:
            i = self._n_cycles
            for name, buf in (
                ("time", self._buf_time),
                ("cycle", self._buf_cycle),
                ("cycles_averaged", self._buf_averaged),
            ):
                ds[name].resize((i + n,))
                ds[name][i : i + n] = buf
            if self.image:
                img = ds["image"]
                img.resize((i + n, *img.shape[1:]))
                # Written straight to the file (no chunk cache), in cycle order.
                for j, chunk in enumerate(self._buf_chunks):
                    img.id.write_direct_chunk((i + j, 0, 0), chunk, filter_mask=0)
            self._n_cycles += n
        if self._buf_targets:
            cols = {
                name: np.concatenate([t[name] for t in self._buf_targets]) for name in TARGET_FIELDS
            }
            m = cols["cycle"].size
            j = self._n_targets
            for name in ("target", *TARGET_FIELDS):
                ds[f"targets/{name}"].resize((j + m,))
            ds["targets/target"][j : j + m] = np.arange(j, j + m)
            for name, values in cols.items():
                ds[f"targets/{name}"][j : j + m] = values
            self._n_targets += m
        if self._buf_truth:
            self._flush_truth()
        self._buf_time, self._buf_cycle, self._buf_chunks, self._buf_targets = [], [], [], []
        self._buf_averaged, self._buf_truth = [], []
        f.flush()  # write the cached chunks now, at the same point in every run

    def _flush_truth(self) -> None:
        ds, rows = self._ds, self._buf_truth
        j, m = self._n_truth, len(rows)
        for name in ("truth_point", "cycle", "time", "object_id", *TRUTH_VARIABLES):
            ds[f"truth/{name}"].resize((j + m,))
        ds["truth/truth_point"][j : j + m] = np.arange(j, j + m)
        for name in ("cycle", "time", "object_id", *TRUTH_VARIABLES):
            values = [r[name] for r in rows]
            ds[f"truth/{name}"][j : j + m] = (
                np.array(values, dtype=object) if name == "object_id" else values
            )
        self._n_truth += m

    def _close(self, ok: bool) -> None:
        f, self._f = self._f, None
        if f is None:
            return
        try:
            if ok:
                self._f = f
                self._flush()
                f.attrs["num_cycles"] = self._n_cycles
                f.attrs["num_targets"] = self._n_targets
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
