"""Plain arrays (``.npy``, ``.npz``, HDF5) with a TOML radar configuration.

The path for any vendor or dataset that is not a TI raw capture: complex (or
real) samples in an array whose axes are named by an option, for example
``frame,chirp,channel,sample``; axis names are ``frame`` (optional: one frame
when absent), ``chirp``, ``channel`` and ``sample``. Frames are read one at a
time (memory-mapped ``.npy``, sliced HDF5 datasets; an ``.npz`` member is
loaded whole, as NumPy cannot map it).
"""

from __future__ import annotations

import tomllib
import zipfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal, get_args

import numpy as np

from radarcli.errors import CaptureError, ConfigError, UsageError
from radarcli.radar import RadarConfig

AXIS_NAMES = ("frame", "chirp", "channel", "sample")
ArrayUnits = Literal["auto", "codes", "volts"]


@dataclass(frozen=True)
class ArrayOptions:
    """How to read an array capture.

    Attributes
    ----------
    axes : str
        Comma-separated axis names of the stored array, e.g. ``"frame,chirp,channel,sample"``.
    dataset : str or None
        ``.npz`` member or HDF5 dataset path; None: the only one there is.
    units : {"auto", "codes", "volts"}
        ``codes``: ADC codes, volts = codes * adc_full_scale_v / 2**(adc_bits - 1);
        ``volts``: stored as is; ``auto``: codes for integer dtypes (and with
        ``uint16_wrapped``), volts for float.
    uint16_wrapped : bool
        Real and imaginary parts hold int16 codes stored as unsigned 0..65535
        (as in OpenRadar's sample frames): reinterpret them as signed.
    """

    axes: str = "frame,chirp,channel,sample"
    dataset: str | None = None
    units: ArrayUnits = "auto"
    uint16_wrapped: bool = False

    def __post_init__(self) -> None:
        names = self.axis_list
        unknown = [n for n in names if n not in AXIS_NAMES]
        if unknown:
            raise UsageError(
                f"--axes {self.axes!r}: unknown axis {unknown[0]!r} (the names are "
                f"{', '.join(AXIS_NAMES)})"
            )
        if len(set(names)) != len(names):
            twice = next(n for n in names if names.count(n) > 1)
            raise UsageError(f"--axes {self.axes!r}: axis {twice!r} named twice")
        missing = {"chirp", "channel", "sample"} - set(names)
        if missing:
            raise UsageError(f"--axes {self.axes!r}: missing axis {sorted(missing)[0]!r}")
        if self.units not in get_args(ArrayUnits):
            raise UsageError(f"--units {self.units!r}: must be one of {get_args(ArrayUnits)}")

    @property
    def axis_list(self) -> list[str]:
        return [a.strip() for a in self.axes.split(",") if a.strip()]


def load_toml_config(path: str | Path) -> RadarConfig:
    """Read a RadarConfig from TOML: its fields at top level or in a ``[radar]`` table."""
    p = Path(path)
    try:
        doc = tomllib.loads(p.read_text(encoding="utf-8"))
    except OSError as err:
        raise CaptureError(f"{p}: cannot read radar config: {err.strerror}") from None
    except UnicodeDecodeError as err:
        raise CaptureError(f"{p}: not a TOML file: byte {err.start} is not UTF-8") from None
    except tomllib.TOMLDecodeError as err:
        raise CaptureError(f"{p}: not valid TOML: {err}") from None
    except (RecursionError, MemoryError):
        raise CaptureError(f"{p}: not valid TOML: nested too deeply") from None
    table = doc.get("radar", doc)
    if not isinstance(table, dict):
        raise CaptureError(f"{p}: [radar] must be a table")
    try:
        return RadarConfig.from_dict(table, source=str(p))
    except ConfigError as err:
        raise CaptureError(str(err)) from None


class ArraySource:
    """An array capture opened for frame-by-frame reading (context manager).

    Parameters
    ----------
    path : str or Path
    options : ArrayOptions
    """

    def __init__(self, path: str | Path, options: ArrayOptions) -> None:
        self.path = Path(path)
        self.options = options
        self._h5: Any = None
        suffix = self.path.suffix.lower()
        if not self.path.is_file():
            raise UsageError(f"{self.path}: array file not found")
        if suffix == ".npy":
            if options.dataset is not None:
                raise UsageError(
                    f"--dataset {options.dataset!r}: {self.path} is a .npy file, which holds "
                    "one array (--dataset names a .npz member or an HDF5 dataset)"
                )
            try:
                self._data: Any = np.load(self.path, mmap_mode="r", allow_pickle=False)
            except (ValueError, OSError) as err:
                raise CaptureError(f"{self.path}: not a readable .npy file: {err}") from None
        elif suffix == ".npz":
            try:
                with self.path.open("rb") as fh, np.load(fh, allow_pickle=False) as npz:
                    keys = list(npz.keys())
                    key = self._pick(keys, "member")
                    self._data = npz[key]
            except (ValueError, OSError, EOFError, zipfile.BadZipFile) as err:
                raise CaptureError(f"{self.path}: not a readable .npz file: {err}") from None
        elif suffix in (".h5", ".hdf5", ".he5", ".nc"):
            import h5py

            try:
                self._h5 = h5py.File(self.path, "r")
            except OSError as err:
                raise CaptureError(f"{self.path}: not a readable HDF5 file: {err}") from None
            names: list[str] = []
            self._h5.visititems(
                lambda n, obj: names.append(n) if isinstance(obj, h5py.Dataset) else None
            )
            self._data = self._h5[self._pick(names, "dataset")]
        else:
            raise UsageError(
                f"{self.path}: unknown array format {suffix!r} (.npy, .npz, .h5, .hdf5, .he5, .nc)"
            )
        axes = options.axis_list
        if len(self._data.shape) != len(axes):
            raise UsageError(
                f"{self.path}: array has shape {tuple(self._data.shape)} ({len(self._data.shape)} "
                f"axes) but --axes {options.axes!r} names {len(axes)}"
            )
        self._dtype = np.dtype(self._data.dtype)
        if self._dtype.names and not {"r", "i"} <= set(self._dtype.names):
            if not {"real", "imag"} <= set(self._dtype.names):
                raise CaptureError(
                    f"{self.path}: compound dtype {self._dtype} needs fields r,i or real,imag"
                )
        parts = [self._dtype[n] for n in self._dtype.names] if self._dtype.names else [self._dtype]
        for part in parts:
            if not (
                np.issubdtype(part, np.integer)
                or np.issubdtype(part, np.floating)
                or np.issubdtype(part, np.complexfloating)
            ):
                raise CaptureError(
                    f"{self.path}: dtype {self._dtype} is not numeric (integer, float or complex)"
                )

    def _pick(self, names: list[str], what: str) -> str:
        want = self.options.dataset
        if want is not None:
            if want.strip("/") not in [n.strip("/") for n in names]:
                raise UsageError(
                    f"--dataset {want!r}: {self.path} has no {what} of that name "
                    f"(has: {', '.join(names) or 'none'})"
                )
            return want.strip("/")
        if len(names) != 1:
            raise UsageError(
                f"{self.path}: {len(names)} {what}s ({', '.join(names) or 'none'}); "
                "choose one with --dataset"
            )
        return names[0]

    def __enter__(self) -> ArraySource:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def close(self) -> None:
        if self._h5 is not None:
            self._h5.close()
            self._h5 = None

    @property
    def stored_shape(self) -> tuple[int, ...]:
        """The array's shape as stored, in the order of ``options.axes``."""
        return tuple(int(n) for n in self._data.shape)

    @property
    def shape(self) -> tuple[int, int, int, int]:
        """``(frames, chirps, channels, samples)``."""
        dims = dict(zip(self.options.axis_list, self._data.shape, strict=True))
        return (dims.get("frame", 1), dims["chirp"], dims["channel"], dims["sample"])

    @property
    def is_complex(self) -> bool:
        return bool(self._dtype.names) or np.issubdtype(self._dtype, np.complexfloating)

    @property
    def stores_codes(self) -> bool:
        if self.options.units != "auto":
            return self.options.units == "codes"
        if self.options.uint16_wrapped:
            return True
        base = self._dtype[self._dtype.names[0]] if self._dtype.names else self._dtype
        return bool(np.issubdtype(base, np.integer))

    def frames(self) -> Iterator[np.ndarray]:
        """Yield frames ``(chirps, channels, samples)``: complex128 or float64, stored units.

        Raises
        ------
        CaptureError
            A frame cannot be read, or holds a NaN or infinity (named by its frame and
            its first such index in the file's own axis order).
        """
        axes = self.options.axis_list
        order = [axes.index(a) for a in ("frame", "chirp", "channel", "sample") if a in axes]
        frame_axis = axes.index("frame") if "frame" in axes else None
        for f in range(self.shape[0]):
            index: list[Any] = [slice(None)] * len(axes)
            if frame_axis is not None:
                index[frame_axis] = f
            try:
                raw = np.asarray(self._data[tuple(index)])
            except OSError as err:  # HDF5 read error (missing filter, damaged file)
                raise CaptureError(f"{self.path}: cannot read frame {f}: {err}") from None
            self._check_finite(raw, f, frame_axis)
            rest = [a for a in order if a != frame_axis]
            remap = [sorted(rest).index(a) for a in rest]
            yield self._values(np.transpose(raw, remap))

    def _check_finite(self, raw: np.ndarray, frame: int, frame_axis: int | None) -> None:
        """CaptureError naming ``frame`` and the first NaN or infinity in it, if any."""
        parts = [raw[n] for n in raw.dtype.names] if raw.dtype.names else [raw]
        bad: np.ndarray | None = None
        for part in parts:
            if np.issubdtype(part.dtype, np.integer):
                continue  # integers are always finite
            nonfinite = ~np.isfinite(part)
            bad = nonfinite if bad is None else bad | nonfinite
        if bad is None or not bad.any():
            return
        where = [int(i) for i in np.unravel_index(int(np.argmax(bad)), bad.shape)]
        value = raw[tuple(where)]
        if frame_axis is not None:
            where.insert(frame_axis, frame)
        index = ", ".join(map(str, where))
        raise CaptureError(
            f"{self.path}: frame {frame}: sample [{index}] ({','.join(self.options.axis_list)}) "
            f"is {value}; samples must be finite (no NaN or infinity)"
        )

    def _values(self, raw: np.ndarray) -> np.ndarray:
        if raw.dtype.names:
            names = ("r", "i") if "r" in raw.dtype.names else ("real", "imag")
            re_part, im_part = raw[names[0]], raw[names[1]]
        elif np.iscomplexobj(raw):
            re_part, im_part = raw.real, raw.imag
        else:
            re_part, im_part = raw, None
        if self.options.uint16_wrapped:
            parts = [re_part] if im_part is None else [re_part, im_part]
            for part in parts:
                if part.min() < 0 or part.max() > 65535 or not np.all(np.mod(part, 1) == 0):
                    raise CaptureError(
                        f"{self.path}: --uint16-wrapped given but values are not 0..65535 integers"
                    )
            re_part = re_part.astype(np.uint16).view(np.int16)
            im_part = None if im_part is None else im_part.astype(np.uint16).view(np.int16)
        if im_part is None:
            return re_part.astype(np.float64)
        return re_part.astype(np.float64) + 1j * im_part.astype(np.float64)
