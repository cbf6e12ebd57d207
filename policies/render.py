"""The environment's ``rgb_array`` frames: the search area seen from above, in numpy alone.

A frame is ``RENDER_PX`` square and north-up, centred on the fence and spanning its circle with
a small border (``RENDER_BORDER``): the terrain's hillshade in grey, the fence (white ring), the
found radius around the person (red ring, to scale but never under ``MIN_RING_PX``), the person
(red cross), the path flown so far (yellow) and the drone (a blue disc; outlined in white while
the last slot's beacon was lost). The background depends on the task only and is drawn once per
task; a frame costs the overlays (well under a millisecond for a 600-slot path).
"""

from __future__ import annotations

import numpy as np

RENDER_PX = 256
RENDER_BORDER = 1.06
"""half-width of the view over the fence radius"""
MIN_RING_PX = 2.0

PERSON = np.array([220, 30, 30], dtype=np.uint8)
PATH = np.array([250, 210, 40], dtype=np.uint8)
DRONE = np.array([40, 110, 255], dtype=np.uint8)
WHITE = np.array([255, 255, 255], dtype=np.uint8)


class FrameGeometry:
    """World east/north (m) to pixel (row, col) for one task's view."""

    def __init__(self, task, px: int = RENDER_PX):
        self.px = int(px)
        self.center = np.asarray(task.fence_center_en_m, dtype=float)
        self.half_m = float(task.fence_radius_m) * RENDER_BORDER
        self.m_per_px = 2.0 * self.half_m / self.px

    def to_px(self, en_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """(rows, cols) as floats: row 0 is the north edge."""
        en = np.atleast_2d(np.asarray(en_m, dtype=float))
        col = (en[:, 0] - self.center[0] + self.half_m) / self.m_per_px - 0.5
        row = (self.center[1] + self.half_m - en[:, 1]) / self.m_per_px - 0.5
        return row, col

    def pixel(self, en_m) -> tuple[int, int]:
        """The (row, col) of the pixel holding one point (halves round up, as every overlay does)."""
        r, c = self.to_px(en_m)
        return int(np.floor(r[0] + 0.5)), int(np.floor(c[0] + 0.5))

    def pixel_centres_en_m(self) -> tuple[np.ndarray, np.ndarray]:
        idx = (np.arange(self.px) + 0.5) * self.m_per_px
        east = self.center[0] - self.half_m + idx
        north = self.center[1] + self.half_m - idx
        return np.meshgrid(east, north)


def background(task, px: int = RENDER_PX) -> np.ndarray:
    """The terrain's hillshade over the view, grey (outside the map: dark grey)."""
    from sitl.world.render import hillshade

    g = FrameGeometry(task, px)
    terrain = task.channel.terrain
    east, north = g.pixel_centres_en_m()
    e0, e1, n0, n1 = terrain.extent_m
    ny, nx = terrain.shape
    col = np.rint((east - e0) / terrain.cell_m).astype(int)
    row = np.rint((north - n0) / terrain.cell_m).astype(int)
    inside = (col >= 0) & (col < nx) & (row >= 0) & (row < ny)
    h = terrain.heights_m[np.clip(row, 0, ny - 1), np.clip(col, 0, nx - 1)]
    shade = hillshade(h, g.m_per_px)
    span = float(np.ptp(h[inside])) if inside.any() else 0.0
    height = (h - h[inside].min()) / span if span > 1e-6 else np.zeros_like(h)
    grey = np.where(inside, 70.0 + 110.0 * shade + 50.0 * height, 40.0)
    img = np.repeat(np.clip(grey, 0, 255).astype(np.uint8)[:, :, None], 3, axis=2)
    _ring(img, g, g.center, float(task.fence_radius_m), WHITE)
    return img


def frame(task, path_en_m: np.ndarray, received: bool, bg: np.ndarray) -> np.ndarray:
    """One frame: ``bg`` (from :func:`background`) with the person, the path and the drone."""
    img = bg.copy()
    g = FrameGeometry(task, img.shape[0])
    person = np.asarray(task.person_en_m, dtype=float)
    _ring(img, g, person, max(float(task.found_radius_m), MIN_RING_PX * g.m_per_px), PERSON)
    r, c = g.pixel(person)
    for d in range(-4, 5):
        _put(img, np.array([r + d, r + d]), np.array([c + d, c - d]), PERSON)
    path = np.atleast_2d(np.asarray(path_en_m, dtype=float))
    if len(path) > 1:
        seg = np.linalg.norm(np.diff(path, axis=0), axis=1) / g.m_per_px
        pts = [path[:1]]
        for a, b, n in zip(path[:-1], path[1:], np.ceil(seg * 2.0).astype(int), strict=True):
            t = np.linspace(0.0, 1.0, max(n, 1) + 1)[1:, None]
            pts.append(a + t * (b - a))
        r, c = g.to_px(np.concatenate(pts))
        _put(img, r, c, PATH)
    r, c = g.pixel(path[-1])
    dr, dc = np.mgrid[-3:4, -3:4]
    disc = dr**2 + dc**2 <= 9
    edge = disc & (dr**2 + dc**2 >= 5)
    _put(img, r + dr[disc], c + dc[disc], DRONE)
    if not received:
        _put(img, r + dr[edge], c + dc[edge], WHITE)
    return img


def _put(img: np.ndarray, rows: np.ndarray, cols: np.ndarray, colour: np.ndarray) -> None:
    r = np.floor(np.asarray(rows, dtype=float) + 0.5).astype(int)
    c = np.floor(np.asarray(cols, dtype=float) + 0.5).astype(int)
    ok = (r >= 0) & (r < img.shape[0]) & (c >= 0) & (c < img.shape[1])
    img[r[ok], c[ok]] = colour


def _ring(img: np.ndarray, g: FrameGeometry, center_en_m: np.ndarray, radius_m: float, colour: np.ndarray) -> None:
    n = max(int(2.0 * np.pi * radius_m / g.m_per_px * 2.0), 16)
    th = np.linspace(0.0, 2.0 * np.pi, n, endpoint=False)
    pts = np.asarray(center_en_m, dtype=float) + radius_m * np.stack([np.cos(th), np.sin(th)], axis=1)
    r, c = g.to_px(pts)
    _put(img, r, c, colour)
