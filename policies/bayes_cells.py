"""bayes's square grids: where a grid's cells lie (``square_grid``) and the posterior mass a
look would cover, the looks' ``P_look``: within the found radius's disc, each cell counted by
its share of it (``disc_share``; around every cell's centre, ``disc_kernel`` and ``disc_sum``),
or, the rule before, over a box of whole cells (``box_sum``). The layout is the planner's; the
likelihood over the cells is :class:`policies.bayes_grid.LikelihoodGrid`'s."""

from __future__ import annotations

import functools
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


def disc_share(east: np.ndarray, north: np.ndarray, cell_m: float, at_e: float, at_n: float,
               radius_m: float, sub: int = 5) -> np.ndarray:
    """The share of each cell (centres ``east``, ``north``, side ``cell_m``) within ``radius_m``
    of (``at_e``, ``at_n``), measured on a ``sub`` x ``sub`` grid of points in the cell."""
    s = (np.arange(sub) - (sub - 1) / 2.0) / sub * cell_m
    se = east[..., None, None] + s[None, None, :]
    sn = north[..., None, None] + s[None, :, None]
    return (np.hypot(se - at_e, sn - at_n) <= radius_m).mean(axis=(-2, -1))


def disc_points(cell_m: float, radius_m: float) -> int:
    """Points a side of a cell for its share in a disc of ``radius_m``: at least 8, and no more
    than a sixteenth of the radius apart (the shares then add up to the disc's area within 1 %)."""
    return max(8, int(math.ceil(16.0 * cell_m / radius_m)))


@functools.lru_cache(maxsize=64)
def disc_kernel(cell_m: float, radius_m: float) -> np.ndarray:
    """Weights of the cells around a cell's centre for the mass within ``radius_m`` of it:
    each neighbour's share inside the disc (``disc_share``), a (2 h + 1)^2 array (read-only:
    one per cell size, shared)."""
    h = int(math.ceil(radius_m / cell_m + 0.5))
    off = np.arange(-h, h + 1) * cell_m
    e, n = np.meshgrid(off, off)
    k = disc_share(e, n, cell_m, 0.0, 0.0, radius_m, disc_points(cell_m, radius_m))
    while k.shape[0] > 1 and not k[0].any():  # trim rings that the disc does not reach
        k = k[1:-1, 1:-1]
    k.flags.writeable = False
    return k


def disc_sum(p2d: np.ndarray, kernel: np.ndarray) -> np.ndarray:
    """Sum of ``p2d`` weighted by the symmetric ``kernel`` around every cell (zero padding):
    with ``disc_kernel``, the mass within a disc around each cell's centre."""
    h = kernel.shape[0] // 2
    if h == 0:
        return p2d * kernel[0, 0]
    pad = np.pad(p2d, h)
    ny, nx = p2d.shape
    out = np.zeros_like(p2d)
    for dy, dx in zip(*np.nonzero(kernel), strict=True):
        out += kernel[dy, dx] * pad[dy:dy + ny, dx:dx + nx]
    return out


def box_sum(p2d: np.ndarray, half: int) -> np.ndarray:
    """Sum of ``p2d`` over the (2 half + 1)^2 box around every cell (zero padding)."""
    if half <= 0:
        return p2d
    pad = np.pad(p2d, ((half + 1, half), (half + 1, half)))
    c = pad.cumsum(0).cumsum(1)
    k = 2 * half + 1
    return c[k:, k:] - c[:-k, k:] - c[k:, :-k] + c[:-k, :-k]
