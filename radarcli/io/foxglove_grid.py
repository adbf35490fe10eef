"""Bird's-eye view of the radar image: polar pixels resampled to Cartesian cells (foxglove.Grid).

Geometry (frame ``radar``, x forward, y left, ROS REP 103): square cells of ``cell_m`` (by
default the range bin spacing, made coarser if a side would exceed
:data:`MAX_CELLS_PER_SIDE` cells) covering x in ``0 .. max range`` and y from
``max range * sin(min azimuth)`` to ``max range * sin(max azimuth)`` (azimuths clipped to
+-90 deg). The grid's corner (``pose``) is at ``(0, y_min, GRID_Z_M)`` (just below the
targets); column ``i`` is ``x = (i + 1/2) cell_m``, row ``j`` is ``y = y_min + (j + 1/2)
cell_m`` (Foxglove's row-major, y-major order).

Each cell holds the **largest** colour level of the image pixels whose centre
``(r cos az, r sin az)`` falls into it (so a car's peak pixel survives however many pixels
share its cell), and a cell of the field of view that no pixel centre falls into (near
range, where cells are finer than the azimuth grid) takes its nearest pixel. The other
cells (centre outside the field of view or the range, and no pixel centre) are level 0.

Cells are one byte, the uint8 field ``level``: the colour level of
:class:`~radarcli.io.foxglove_image.ColourScale` (dB = ``low_db + level * step_db``), 0 outside
the field of view. Foxglove's 3D panel colours a grid's first field with its turbo colour map
over the field type's range, 0..255 for uint8, by default: the same colours as the Image
panel's PNG (:data:`~radarcli.io.foxglove_image.TURBO_PALETTE`), without settings. (Cells of
red, green, blue, alpha and level, shown in the panel's ``rgba-fields`` mode, would make the
outside transparent, but cost five times the bytes: 1 ms a cycle more to write.)
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

MAX_CELLS_PER_SIDE = 1024
#: Height of the grid's plane, m: just below the targets' and boxes' z = 0, so that the 3D
#: panel draws them on top of it.
GRID_Z_M = -0.05
_UINT8 = 1  # foxglove.NumericType.UINT8
GRID_FIELDS = [{"name": "level", "offset": 0, "type": _UINT8}]
CELL_STRIDE = 1


@dataclass(frozen=True)
class GridPlan:
    """Precomputed resampling of (bins, A) images onto a (rows, columns) grid.

    ``y_min_m``: y of the grid's corner; ``pixel_order``: flat pixel indices grouped by
    cell; ``group_starts``: where each cell's group starts; ``group_cells``: the flat
    cell of each group; ``fill_cells``/``fill_pixels``: cells without a pixel centre and
    their nearest pixel; ``inside``: (rows, columns) bool, the cells with image data (of the
    field of view, or with a pixel centre); the others are 0.
    """

    cell_m: float
    y_min_m: float
    rows: int
    columns: int
    image_shape: tuple[int, int]
    pixel_order: NDArray[np.intp]
    group_starts: NDArray[np.intp]
    group_cells: NDArray[np.intp]
    fill_cells: NDArray[np.intp]
    fill_pixels: NDArray[np.intp]
    inside: NDArray[np.bool_]

    def to_dict(self) -> dict[str, Any]:
        """The geometry as written into ``/radar/pipeline`` (``grid``)."""
        return {
            "cell_m": self.cell_m,
            "x_min_m": 0.0,
            "y_min_m": self.y_min_m,
            "z_m": GRID_Z_M,
            "rows": self.rows,
            "columns": self.columns,
            "fields": [f["name"] for f in GRID_FIELDS],
        }

    def levels(self, image_levels: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """(rows, columns) uint8 levels of one (bins, A) level image (unflipped axes)."""
        if image_levels.shape != self.image_shape:
            raise ValueError(f"image shape {image_levels.shape} != plan's {self.image_shape}")
        flat = image_levels.reshape(-1)
        grid = np.zeros(self.rows * self.columns, dtype=np.uint8)
        if len(self.group_starts):
            grid[self.group_cells] = np.maximum.reduceat(flat[self.pixel_order], self.group_starts)
        grid[self.fill_cells] = flat[self.fill_pixels]
        return grid.reshape(self.rows, self.columns)

    def cells(self, image_levels: NDArray[np.uint8]) -> NDArray[np.uint8]:
        """(rows, columns, 1) uint8 cell data (``level``) of one (bins, A) level image."""
        return self.levels(image_levels)[..., None]


def _extent(range_m: NDArray[np.float64], azimuth_deg: NDArray[np.float64]) -> tuple[float, ...]:
    r_max = float(range_m.max()) if range_m.size else 0.0
    lo, hi = np.radians(np.clip([azimuth_deg.min(), azimuth_deg.max()], -90.0, 90.0))
    return r_max, r_max * min(math.sin(lo), 0.0), r_max * max(math.sin(hi), 0.0)


def grid_plan(
    range_m: NDArray[np.float64], azimuth_deg: NDArray[np.float64], cell_m: float | None = None
) -> GridPlan:
    """The plan of the image axes ``range_m`` (bins,) m and ``azimuth_deg`` (A,) deg, both
    increasing; ``cell_m`` defaults to the range bin spacing (see the module docstring)."""
    range_m, azimuth_deg = np.asarray(range_m, float), np.asarray(azimuth_deg, float)
    x_max, y_min, y_max = _extent(range_m, azimuth_deg)
    spacing = float(np.median(np.diff(range_m))) if range_m.size > 1 else 1.0
    side = max(x_max, y_max - y_min, 1e-9)
    cell = max(spacing if cell_m is None else float(cell_m), side / MAX_CELLS_PER_SIDE)
    columns, rows = max(1, math.ceil(x_max / cell)), max(1, math.ceil((y_max - y_min) / cell))
    # every pixel's cell, by its centre
    az = np.radians(azimuth_deg)
    px = (range_m[:, None] * np.cos(az)[None, :]).ravel()
    py = (range_m[:, None] * np.sin(az)[None, :]).ravel()
    ix, iy = np.floor(px / cell).astype(np.intp), np.floor((py - y_min) / cell).astype(np.intp)
    ok = (ix >= 0) & (ix < columns) & (iy >= 0) & (iy < rows)
    pixels = np.flatnonzero(ok)
    cell_of = iy[ok] * columns + ix[ok]
    order = np.argsort(cell_of, kind="stable")
    sorted_cells = cell_of[order]
    starts = (
        np.flatnonzero(np.r_[True, sorted_cells[1:] != sorted_cells[:-1]]) if order.size else order
    )
    # the field of view, by cell centre
    cx = (np.arange(columns) + 0.5) * cell
    cy = y_min + (np.arange(rows) + 0.5) * cell
    cr = np.hypot(cx[None, :], cy[:, None])
    caz = np.degrees(np.arctan2(cy[:, None], cx[None, :]))
    inside = (cr <= x_max) & (caz >= azimuth_deg.min()) & (caz <= azimuth_deg.max())
    has_pixel = np.zeros(rows * columns, dtype=bool)
    has_pixel[sorted_cells] = True
    fill = np.flatnonzero(inside.ravel() & ~has_pixel)
    inside |= has_pixel.reshape(rows, columns)  # edge cells with a pixel centre show too
    ri = _nearer(range_m, cr.ravel()[fill], np.searchsorted(range_m, cr.ravel()[fill]))
    ai = _nearer(azimuth_deg, caz.ravel()[fill], np.searchsorted(azimuth_deg, caz.ravel()[fill]))
    return GridPlan(
        cell_m=cell,
        y_min_m=y_min,
        rows=rows,
        columns=columns,
        image_shape=(len(range_m), len(azimuth_deg)),
        pixel_order=pixels[order],
        group_starts=starts,
        group_cells=sorted_cells[starts],
        fill_cells=fill,
        fill_pixels=ri * len(azimuth_deg) + ai,
        inside=inside,
    )


def _nearer(axis: NDArray[np.float64], values: NDArray[np.float64], upper: Any) -> Any:
    """Index of the nearest ``axis`` value, from ``searchsorted``'s insertion points."""
    hi = np.clip(upper, 0, len(axis) - 1)
    lo = np.clip(hi - 1, 0, len(axis) - 1)
    return np.where(np.abs(axis[lo] - values) <= np.abs(axis[hi] - values), lo, hi)
