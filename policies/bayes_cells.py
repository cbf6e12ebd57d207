"""bayes's square grids: where a grid's cells lie (``square_grid``) and the posterior mass
over a box of cells around each of them (``box_sum``, the looks' ``P_look``). The layout is the
planner's; the likelihood over the cells is :class:`policies.bayes_grid.LikelihoodGrid`'s."""

from __future__ import annotations

import math

import numpy as np


def square_grid(center_en_m: tuple[float, float], half_span_m: float, cell_m: float,
                fence_center_en_m: tuple[float, float], fence_radius_m: float):
    """Cell centres of a square grid clipped to the search circle: (east, north, inside, shape)."""
    side = int(math.ceil(2.0 * half_span_m / cell_m)) + 1
    off = (np.arange(side) - (side - 1) / 2.0) * cell_m
    east, north = np.meshgrid(center_en_m[0] + off, center_en_m[1] + off)
    inside = np.hypot(east - fence_center_en_m[0], north - fence_center_en_m[1]) <= fence_radius_m + 0.5 * cell_m
    return east, north, inside, (side, side)


def box_sum(p2d: np.ndarray, half: int) -> np.ndarray:
    """Sum of ``p2d`` over the (2 half + 1)^2 box around every cell (zero padding)."""
    if half <= 0:
        return p2d
    pad = np.pad(p2d, ((half + 1, half), (half + 1, half)))
    c = pad.cumsum(0).cumsum(1)
    k = 2 * half + 1
    return c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
