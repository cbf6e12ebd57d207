"""A real area's ground: SRTM ``.hgt`` tiles, placed in the local frame around home. The
companion's ``terrain`` setting takes them (placed around the vehicle's home), and so does a
scenario's ``[terrain] kind = "srtm"`` (around the scenario's home), so that a search can be
flown in the SITL over the area a team will fly, with the map the companion will read.

An ``.hgt`` tile is one degree square, named after its south-west corner (``N31E050.hgt``,
``S09W078.hgt``): big-endian signed 16-bit heights in metres above the geoid, row 0 its north
edge and column 0 its west edge, 3601 samples a side at 1 arc-second (SRTM1) or 1201 at 3
(SRTM3), the edge rows and columns shared with the neighbouring tiles; -32768 marks a void.

The ``terrain`` setting names one tile or a folder of them. The map is sampled on a grid of
``cell_m`` around home, over the geofence and a margin beyond it, through the shared tangent
plane (:mod:`sitl.world.geodesy`, the plane the companion's positions are in), bilinearly
between the tile's samples. Its heights are taken relative to the ground at home: the search
altitude is counted from the vehicle's local origin, which is where it took off, so a drone at
300 m over ground 40 m above home is 260 m above that ground.
"""

from __future__ import annotations

import functools
import math
import re
from pathlib import Path

import numpy as np

HGT_SIDES = {3601: 1.0, 1201: 3.0}
"""samples a side of a tile: its spacing in arc-seconds"""
VOID = -32768
DEM_CELL_M = 30.0
"""grid spacing of the placed map (SRTM1's spacing at the equator)"""
DEM_MARGIN_M = 500.0
"""how far beyond the geofence the map reaches (rays to cells near the fence cross it)"""
_NAME = re.compile(r"^([NS])(\d{2})([EW])(\d{3})$", re.IGNORECASE)


class DemError(ValueError):
    """A tile that cannot be read, or an area the tiles do not cover."""


def is_dem(source: str) -> bool:
    """Whether a ``terrain`` setting names SRTM tiles (an ``.hgt`` file or a folder) rather
    than a sitl scenario (a built-in name, which has no "/", or a ``.toml`` file). A path with
    no suffix that does not exist is taken as a folder of tiles, so that its error says so."""
    p = Path(source)
    return p.suffix.lower() == ".hgt" or p.is_dir() or (not p.suffix and "/" in source)


def tile_corner(path: Path) -> tuple[int, int]:
    """(latitude, longitude) of a tile's south-west corner, from its name."""
    m = _NAME.match(path.stem)
    if m is None:
        raise DemError(f"{path}: an SRTM tile is named after its south-west corner, like N31E050.hgt")
    lat = int(m.group(2)) * (1 if m.group(1).upper() == "N" else -1)
    lon = int(m.group(4)) * (1 if m.group(3).upper() == "E" else -1)
    if not (-90 <= lat < 90 and -180 <= lon < 180):
        raise DemError(f"{path}: no tile has its corner at {lat}, {lon}")
    return lat, lon


def tiles(source: str) -> dict[tuple[int, int], Path]:
    """The tiles a ``terrain`` setting names, by south-west corner."""
    p = Path(source)
    if p.is_dir():
        files = sorted(f for f in p.iterdir() if f.suffix.lower() == ".hgt")
        if not files:
            raise DemError(f"{p}: no .hgt tiles in this folder")
    elif p.is_file():
        files = [p]
    else:
        raise DemError(f"{p}: no such file or folder")
    out: dict[tuple[int, int], Path] = {}
    for f in files:
        corner = tile_corner(f)
        size = f.stat().st_size
        side = math.isqrt(size // 2)
        if side not in HGT_SIDES or side * side * 2 != size:
            raise DemError(f"{f}: {size} bytes is not an SRTM tile (3601 x 3601 or 1201 x 1201 16-bit samples)")
        if corner in out:
            raise DemError(f"{f} and {out[corner]} are the same tile")
        out[corner] = f
    return out


def _read(path: Path) -> np.ndarray:
    st = path.stat()
    return _read_cached(path, st.st_size, st.st_mtime_ns)


@functools.lru_cache(maxsize=8)
def _read_cached(path: Path, size: int, mtime_ns: int) -> np.ndarray:
    """A tile's samples, cached while the file stays as it was (size and time)."""
    del mtime_ns
    side = math.isqrt(size // 2)
    return np.fromfile(path, dtype=">i2").reshape(side, side)


def heights_at(source: str, lat_deg: np.ndarray, lon_deg: np.ndarray) -> np.ndarray:
    """Heights (m above the geoid) at points, bilinear between the tiles' samples; a void among
    a point's four samples takes the mean of the others (an error where all four are void)."""
    lat = np.asarray(lat_deg, dtype=float)
    lon = np.asarray(lon_deg, dtype=float)
    have = tiles(source)
    out = np.full(lat.shape, np.nan)
    corner_lat, corner_lon = np.floor(lat).astype(int), np.floor(lon).astype(int)
    # a point on a tile's north or east edge (or its north-east corner) lies in that tile too:
    # the edge rows are shared
    for key in {k for k in zip(corner_lat.ravel().tolist(), corner_lon.ravel().tolist(), strict=True)
                if k not in have}:
        sel = (corner_lat == key[0]) & (corner_lon == key[1])
        on_lat, on_lon = sel & (lat == key[0]), sel & (lon == key[1])
        if (key[0] - 1, key[1] - 1) in have:
            both = on_lat & on_lon
            corner_lat[both] -= 1
            corner_lon[both] -= 1
            on_lat, on_lon = on_lat & ~both, on_lon & ~both
        if (key[0] - 1, key[1]) in have:
            corner_lat[on_lat] -= 1
        if (key[0], key[1] - 1) in have:
            corner_lon[on_lon] -= 1
    for key in sorted(set(zip(corner_lat.ravel().tolist(), corner_lon.ravel().tolist(), strict=True))):
        sel = (corner_lat == key[0]) & (corner_lon == key[1])
        if key not in have:
            la, lo = key
            name = f"{'N' if la >= 0 else 'S'}{abs(la):02d}{'E' if lo >= 0 else 'W'}{abs(lo):03d}.hgt"
            raise DemError(f"{source}: the search area reaches the tile {name}, which is not there "
                           f"(latitude {la}..{la + 1}, longitude {lo}..{lo + 1})")
        grid = _read(have[key])
        n = grid.shape[0] - 1
        row = (key[0] + 1 - lat[sel]) * n  # row 0: the north edge
        col = (lon[sel] - key[1]) * n
        r0 = np.clip(np.floor(row).astype(int), 0, n - 1)
        c0 = np.clip(np.floor(col).astype(int), 0, n - 1)
        fr, fc = row - r0, col - c0
        corners = [(grid[r0, c0], (1 - fr) * (1 - fc)), (grid[r0, c0 + 1], (1 - fr) * fc),
                   (grid[r0 + 1, c0], fr * (1 - fc)), (grid[r0 + 1, c0 + 1], fr * fc)]
        vals = np.stack([v.astype(float) for v, _ in corners])
        wts = np.stack([w for _, w in corners])
        void = vals == VOID
        if void.all(axis=0).any():
            i = int(np.argmax(void.all(axis=0)))
            raise DemError(f"{have[key]}: a void at {lat[sel][i]:.5f}, {lon[sel][i]:.5f} inside the search area "
                           "(use a void-filled tile, such as SRTM v3)")
        wts = np.where(void, 0.0, wts + 1e-12)
        out[sel] = (vals * wts).sum(axis=0) / wts.sum(axis=0)
    return out


def dem_terrain(source: str, home_lat_deg: float, home_lon_deg: float, fence_center_en_m: tuple[float, float],
                fence_radius_m: float, cell_m: float = DEM_CELL_M):
    """The tiles' ground as a :class:`sitl.world.terrain.Terrain` in the companion's frame: east
    and north of home, heights relative to the ground at home."""
    from sitl.world.geodesy import enu_to_geodetic
    from sitl.world.terrain import Terrain

    if not (math.isfinite(home_lat_deg) and math.isfinite(home_lon_deg)):
        raise DemError("a DEM terrain is placed around the vehicle's home, and the home position is not known")
    reach = max(abs(fence_center_en_m[0]), abs(fence_center_en_m[1])) + fence_radius_m + DEM_MARGIN_M
    n = int(math.ceil(reach / cell_m))
    axis = np.arange(-n, n + 1) * cell_m
    east, north = np.meshgrid(axis, axis)
    lat, lon, _ = enu_to_geodetic(np.stack([east, north, np.zeros_like(east)], axis=-1), home_lat_deg, home_lon_deg)
    h = heights_at(source, lat, lon)
    h0 = float(heights_at(source, np.array([home_lat_deg]), np.array([home_lon_deg]))[0])
    return Terrain(h - h0, cell_m, (-n * cell_m, -n * cell_m), "dem")


def placed(source: str, home_lat_deg: float, home_lon_deg: float, fence_center_en_m: tuple[float, float],
           fence_radius_m: float, cell_m: float = DEM_CELL_M):
    """:func:`dem_terrain`, cached (the mission builds its context more than once) while the
    tiles stay as they were (their paths, sizes and times)."""
    stamp = tuple((str(f), f.stat().st_size, f.stat().st_mtime_ns) for f in tiles(source).values())
    return _placed(source, stamp, home_lat_deg, home_lon_deg, tuple(fence_center_en_m), fence_radius_m, cell_m)


@functools.lru_cache(maxsize=4)
def _placed(source: str, stamp: tuple, home_lat_deg: float, home_lon_deg: float,
            fence_center_en_m: tuple[float, float], fence_radius_m: float, cell_m: float):
    del stamp
    return dem_terrain(source, home_lat_deg, home_lon_deg, fence_center_en_m, fence_radius_m, cell_m)
