"""The colour-mapped radar image: dB to colour levels, the turbo palette, indexed PNG bytes.

The colour scale (:class:`ColourScale`) is fixed for a whole file, so a colour means the
same dB in every frame: a pixel of ``p`` dB gets the level

    ``level = clip(floor((p - low_db) * 255 / (high_db - low_db) + 1/2), 0, 255)``  (uint8)

and the colour ``TURBO_PALETTE[level]``: Google's turbo colour map (its published
polynomial approximation, the one Foxglove's 3D panel uses for ``colormap``/``turbo``):
near black (35, 23, 27) at ``low_db``, then blue, cyan (level 64), green (128), orange (192)
and dark red (144, 13, 0) at ``high_db``. Below ``low_db`` is level 0, above ``high_db``
level 255. A level back in dB is
``low_db + level * (high_db - low_db) / 255`` (within half a step, ``step_db / 2``).

The image is written as an 8-bit indexed PNG (colour type 3) with this palette: one byte
per pixel, which any PNG decoder (browsers, Foxglove, Pillow) turns into RGB.
"""

from __future__ import annotations

import math
import struct
import zlib
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from radarcli.errors import ConfigError

LEVELS = 256
#: Default dB range of the colour scale. The image is the spatial spectrum in dB above its
#: weakest cell: over the reference drives (highway 1000 cycles, overtake and side-by-side
#: 200, 401 and 1201 angles) the median pixel is 0 dB, the 99th percentile 12-30 dB, the
#: 99.9th 31-57 dB, a cycle's strongest echo 36-69 dB; 0..50 dB keeps the noise floor dark
#: and shows the guard rails and every car, saturating only the strongest echoes
#: (docs/process.md, "Colour scale").
DEFAULT_LOW_DB = 0.0
DEFAULT_HIGH_DB = 50.0
#: zlib level of the PNG: 0, "stored" (deflate blocks without compression): in radarcli's
#: MCAP output the chunk's zstd compresses the PNG better and much faster than deflate
#: would (:mod:`radarcli.io.foxglove_proto`); any PNG decoder reads it.
PNG_ZLIB_LEVEL = 0
_PNG_MAGIC = b"\x89PNG\r\n\x1a\n"

# Turbo, polynomial approximation (A. Mikhailov, Google, 2019): colour channel c at x in
# 0..1 is sum_k COEFFS[c][k] * x**k, clipped to 0..1.
_TURBO_COEFFS = np.array(
    [
        [0.13572138, 4.61539260, -42.66032258, 132.13108234, -152.94239396, 59.28637943],
        [0.09140261, 2.19418839, 4.84296658, -14.18503333, 4.27729857, 2.82956604],
        [0.10667330, 12.64194608, -60.58204836, 110.36276771, -89.90310912, 27.34824973],
    ]
)


def turbo(x: NDArray[np.float64]) -> NDArray[np.float64]:
    """Turbo colours of ``x`` (any shape, dimensionless, clipped to 0..1): shape + (3,), 0..1."""
    t = np.clip(np.asarray(x, dtype=np.float64), 0.0, 1.0)[..., None]
    powers = t ** np.arange(6)
    return np.clip(powers @ _TURBO_COEFFS.T, 0.0, 1.0)


#: (256, 3) uint8 RGB of each colour level.
TURBO_PALETTE: NDArray[np.uint8] = np.rint(turbo(np.linspace(0.0, 1.0, LEVELS)) * 255).astype(
    np.uint8
)


@dataclass(frozen=True)
class ColourScale:
    """The dB range mapped onto the 256 colour levels (``low_db`` < ``high_db``, finite)."""

    low_db: float = DEFAULT_LOW_DB
    high_db: float = DEFAULT_HIGH_DB

    def __post_init__(self) -> None:
        lo, hi = self.low_db, self.high_db
        if not (math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise ConfigError(
                f"image colour scale: low_db = {lo!r}, high_db = {hi!r} is invalid: "
                "needs two finite dB values with low_db < high_db"
            )

    @property
    def step_db(self) -> float:
        """dB per colour level."""
        return (self.high_db - self.low_db) / (LEVELS - 1)

    def to_dict(self) -> dict[str, object]:
        """The scale as written into ``/radar/pipeline`` (``image_colour_scale``)."""
        return {
            "low_db": self.low_db,
            "high_db": self.high_db,
            "levels": LEVELS,
            "step_db": self.step_db,
            "colour_map": "turbo",
        }


def db_to_levels(image_db: NDArray[np.floating], scale: ColourScale) -> NDArray[np.uint8]:
    """Colour levels (same shape, uint8) of an image in dB: ``floor((p - low_db) / step_db
    + 1/2)`` (rounded half up) clipped to 0..255, in float32; NaN becomes level 0."""
    gain = np.float32((LEVELS - 1) / (scale.high_db - scale.low_db))
    x = np.multiply(image_db, gain, dtype=np.float32)
    x += np.float32(0.5) - np.float32(scale.low_db) * gain
    np.fmax(x, np.float32(0.0), out=x)  # fmax: NaN -> 0
    np.fmin(x, np.float32(LEVELS - 1), out=x)
    return x.astype(np.uint8)  # x >= 0: truncation is floor


def levels_to_db(levels: NDArray[np.integer], scale: ColourScale) -> NDArray[np.float64]:
    """The dB value at the centre of each colour level (inverse of :func:`db_to_levels`)."""
    return scale.low_db + np.asarray(levels, dtype=np.float64) * scale.step_db


def _chunk(kind: bytes, body: bytes) -> bytes:
    return struct.pack(">I", len(body)) + kind + body + struct.pack(">I", zlib.crc32(kind + body))


def indexed_png(
    levels: NDArray[np.uint8],
    palette: NDArray[np.uint8] = TURBO_PALETTE,
    zlib_level: int = PNG_ZLIB_LEVEL,
) -> bytes:
    """PNG bytes (8-bit indexed colour, ``palette`` rows as RGB) of a (rows, cols) uint8 image.

    Every row uses PNG filter 1 (Sub: each byte minus its left neighbour), which makes
    the smooth spectrum about 20 % smaller once compressed than no filter;
    ``zlib_level`` 0 (the default) stores the rows uncompressed.
    """
    if levels.dtype != np.uint8 or levels.ndim != 2:
        raise ValueError(f"levels must be a 2-D uint8 array, got {levels.dtype} {levels.shape}")
    h, w = levels.shape
    rows = np.empty((h, w + 1), dtype=np.uint8)
    rows[:, 0] = 1
    if w:
        rows[:, 1] = levels[:, 0]
        np.subtract(levels[:, 1:], levels[:, :-1], out=rows[:, 2:])
    header = struct.pack(">IIBBBBB", w, h, 8, 3, 0, 0, 0)
    return b"".join(
        (
            _PNG_MAGIC,
            _chunk(b"IHDR", header),
            _chunk(b"PLTE", np.ascontiguousarray(palette, dtype=np.uint8).tobytes()),
            _chunk(b"IDAT", zlib.compress(rows.data, zlib_level)),
            _chunk(b"IEND", b""),
        )
    )
