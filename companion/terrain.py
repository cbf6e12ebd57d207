"""The ``terrain`` setting: the height map a policy reads (bayes), in the companion's frame.

Two kinds of source: SRTM ``.hgt`` tiles (a tile or a folder, ``sitl.world.dem``), placed
around the vehicle's home once the autopilot has given it; or a sitl scenario (a built-in name or
a TOML file), whose terrain is the map as it is. ``check`` is what the config's validation asks
before any vehicle is known; ``for_context`` is the map itself, for the mission, the preflight
check and replay alike.
"""

from __future__ import annotations

import functools
import math
from typing import Any


class TerrainSettingError(ValueError):
    """The ``terrain`` (or ``terrain_seed``) setting cannot give a map; ``key`` names which."""

    def __init__(self, key: str, message: str) -> None:
        super().__init__(message)
        self.key = key


@functools.lru_cache(maxsize=4)
def load_scenario_terrain(source: str, seed: int | None = None):
    """A sitl scenario's terrain (cached)."""
    from sitl.world.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(source)
    except (ScenarioError, FileNotFoundError, OSError) as exc:
        raise TerrainSettingError("terrain", f"cannot load the scenario {source!r} for its terrain: {exc}") from exc
    if seed is not None:
        sc = sc.with_seed(int(seed))
    return sc.build_terrain()


def check(source: str, seed: int | None) -> None:
    """Whether the setting can give a map: tiles that read (placed later, around home), or a
    scenario that loads; a ``TerrainSettingError`` naming the key at fault."""
    from sitl.world.dem import DemError, is_dem, tiles

    if not is_dem(source):
        load_scenario_terrain(source, seed)
        return
    if seed is not None:
        raise TerrainSettingError("terrain_seed", "is the seed of a scenario's terrain, not of SRTM tiles")
    try:
        tiles(source)
    except DemError as exc:
        raise TerrainSettingError("terrain", str(exc)) from exc


def for_context(source: str | None, seed: int | None, home_latlon: tuple[float, float] | None,
                fence_center_en_m: tuple[float, float], fence_radius_m: float) -> Any:
    """The map of the setting in the companion's frame (None without one): a scenario's terrain
    as it is, or the tiles placed around ``home_latlon`` (a ``sitl.world.dem.DemError`` when it
    is not known or the tiles do not cover the area)."""
    if not source:
        return None
    from sitl.world.dem import is_dem, placed

    if is_dem(source):
        lat, lon = home_latlon if home_latlon is not None else (math.nan, math.nan)
        return placed(source, float(lat), float(lon), tuple(fence_center_en_m), float(fence_radius_m))
    return load_scenario_terrain(source, seed)
