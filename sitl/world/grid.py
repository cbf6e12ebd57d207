"""Bilinear lookups on a regular east/north grid, shared by every map of the world model."""

from __future__ import annotations

import numpy as np


def bilinear(grid: np.ndarray, origin_en_m: tuple[float, float], cell_m: float, east_m, north_m) -> np.ndarray:
    """``grid[row, col]`` (row = north) at arbitrary points, clamped to the grid's edge.

    ``origin_en_m`` is the east/north of cell [0, 0]'s centre.
    """
    ny, nx = grid.shape
    fx = np.clip((np.asarray(east_m, dtype=float) - origin_en_m[0]) / cell_m, 0, nx - 1.000001)
    fy = np.clip((np.asarray(north_m, dtype=float) - origin_en_m[1]) / cell_m, 0, ny - 1.000001)
    ix = fx.astype(np.intp)
    iy = fy.astype(np.intp)
    tx = fx - ix
    ty = fy - iy
    return (grid[iy, ix] * (1 - tx) + grid[iy, ix + 1] * tx) * (1 - ty) + (
        grid[iy + 1, ix] * (1 - tx) + grid[iy + 1, ix + 1] * tx
    ) * ty
