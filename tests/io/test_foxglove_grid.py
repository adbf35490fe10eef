"""The bird's-eye grid: geometry from the image axes, a pixel's level in its cell."""

from __future__ import annotations

import math

import numpy as np
import pytest

from radarcli.io.foxglove_grid import MAX_CELLS_PER_SIDE, grid_plan

RANGE_M = np.arange(256) * 0.75
AZIMUTH_DEG = np.linspace(-20.0, 20.0, 401)


def test_geometry_from_range_and_field_of_view() -> None:
    plan = grid_plan(RANGE_M, AZIMUTH_DEG)
    assert plan.cell_m == pytest.approx(0.75)
    y_max = RANGE_M[-1] * math.sin(math.radians(20.0))
    assert plan.y_min_m == pytest.approx(-y_max)
    assert plan.columns == math.ceil(RANGE_M[-1] / 0.75)
    assert plan.rows == math.ceil(2 * y_max / 0.75)
    # the wedge: about its area over the rectangle's
    wedge = math.radians(40.0) / 2 * RANGE_M[-1] ** 2
    assert plan.inside.mean() == pytest.approx(wedge / (RANGE_M[-1] * 2 * y_max), rel=0.02)


def test_a_side_never_exceeds_the_cell_limit() -> None:
    plan = grid_plan(np.arange(8192) * 0.1, np.linspace(-60.0, 60.0, 121))
    assert max(plan.rows, plan.columns) <= MAX_CELLS_PER_SIDE
    assert plan.cell_m == pytest.approx(819.1 * 2 * math.sin(math.radians(60)) / 1024)


@pytest.mark.parametrize(("bin_", "angle"), [(67, 200), (200, 0), (30, 400), (255, 123)])
def test_a_hot_pixel_lands_in_its_cell(bin_: int, angle: int) -> None:
    plan = grid_plan(RANGE_M, AZIMUTH_DEG)
    levels = np.full((256, 401), 3, dtype=np.uint8)
    levels[bin_, angle] = 250
    grid = plan.levels(levels)
    az = math.radians(AZIMUTH_DEG[angle])
    x, y = RANGE_M[bin_] * math.cos(az), RANGE_M[bin_] * math.sin(az)
    cx, cy = int(x // plan.cell_m), int((y - plan.y_min_m) // plan.cell_m)
    assert grid[cy, cx] == 250
    assert (grid == 250).sum() <= 2  # its own cell, and a near cell without pixel at most
    assert set(np.unique(grid[plan.inside])) <= {3, 250}  # every cell of the view is filled
    assert (grid[~plan.inside] == 0).all()


def test_cells_are_the_levels_zero_outside() -> None:
    plan = grid_plan(RANGE_M[:40], AZIMUTH_DEG[::10])
    levels = np.random.default_rng(0).integers(1, 256, plan.image_shape).astype(np.uint8)
    cells = plan.cells(levels)
    assert cells.shape == (plan.rows, plan.columns, 1) and cells.flags.c_contiguous
    np.testing.assert_array_equal(cells[..., 0], plan.levels(levels))
    assert (cells[..., 0][plan.inside] > 0).all() and (cells[..., 0][~plan.inside] == 0).all()
    with pytest.raises(ValueError, match="image shape"):
        plan.levels(levels[1:])
