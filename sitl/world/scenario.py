"""Scenarios: TOML files that say where the person is, what the ground and radio are like.

Built-ins live in ``sitl/scenarios/*.toml``; users pass a path instead of a name. Every
key is checked: an unknown key, a wrong type or an out-of-range value raises
``ScenarioError`` naming the file and the dotted key. The radio's LoRa settings must be the
firmware's (``lora.FIRMWARE_RADIO``: SF9, 125 kHz, CR 4/5, 8-symbol preamble, 8-byte beacon).

Frame: east/north metres around home (the launch point); heights, ``altitude_m`` and the
vehicle's z are above the terrain's datum (about the lowest ground), not above the ground at
home, which is 138 m up in canyon (docs/ARCHITECTURE.md, "Frames"); an ``srtm`` terrain (a real
area's .hgt tiles, ``sitl.world.dem``) counts its heights from the ground at home, as PX4's local
frame does. The terrain must cover the
search area, the circle of radius ``area_radius_m`` around home; the person is placed either
by ``person.east_m``/``north_m`` or by ``person.distance_fraction`` (of the area radius,
the paper's 0.4 R and 0.8 R) and ``person.bearing_deg`` from the search start.
"""

from __future__ import annotations

import functools
import math
import operator
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from sitl.wire.codec import REPORT_FRAME_LEN
from sitl.world import lora
from sitl.world.channel import Channel, RadioParams, radio_range_error
from sitl.world.dem import DEM_CELL_M, DEM_MARGIN_M, DemError
from sitl.world.dem import tiles as dem_tiles
from sitl.world.geodesy import dms_to_deg
from sitl.world.terrain import GENERATORS, FrozenParams, Terrain, TerrainSpec, build_terrain

SCENARIO_DIR = Path(__file__).resolve().parent.parent / "scenarios"

#: near the paper's canyon, 31°35'18"N 50°01'37"E (Mongasht, Khuzestan)
DEFAULT_HOME_LAT_DEG = dms_to_deg(31, 35, 18)
DEFAULT_HOME_LON_DEG = dms_to_deg(50, 1, 37)


class ScenarioError(ValueError):
    """A scenario file is missing, unreadable, or has a bad key."""


SEED_MAX = 2**63 - 1
"""The largest seed (a scenario file's ``seed``, or ``Scenario.with_seed``); the smallest is 0."""


@dataclass(frozen=True)
class Scenario:
    name: str
    description: str = ""
    seed: int = 0
    terrain: TerrainSpec = field(default_factory=TerrainSpec)
    person_en_m: tuple[float, float] = (1000.0, 0.0)
    start_en_m: tuple[float, float] = (0.0, 0.0)
    station_en_m: tuple[float, float] = (0.0, 0.0)
    """the rescue station with the GL gateway (ground mode)"""
    area_radius_m: float = 4000.0
    altitude_m: float = 300.0
    speed_m_s: float = 20.0
    slot_s: float = 2.0
    found_radius_m: float = 50.0
    max_slots: int = 600
    radio: RadioParams = field(default_factory=RadioParams)
    loss_probability: float = 0.0
    """extra random beacon loss on top of the channel's own"""
    home_lat_deg: float = DEFAULT_HOME_LAT_DEG
    home_lon_deg: float = DEFAULT_HOME_LON_DEG
    source: str = "<builtin>"

    @property
    def person_distance_m(self) -> float:
        return float(math.dist(self.person_en_m, self.start_en_m))

    @property
    def oracle_slots(self) -> int:
        """Straight flight at v until within the found radius, plus the hover slot."""
        step = self.speed_m_s * self.slot_s
        return int(math.ceil(max(self.person_distance_m - self.found_radius_m, 0.0) / step)) + 1

    def with_seed(self, seed: int) -> Scenario:
        """This scenario with another seed, in the range a scenario file's ``seed`` allows."""
        try:
            value = operator.index(seed)
        except TypeError:
            raise ScenarioError(f"seed must be a whole number, got {seed!r}") from None
        if isinstance(seed, bool) or not 0 <= value <= SEED_MAX:
            raise ScenarioError(f"seed {seed!r} is out of range [0, {SEED_MAX}]")
        return replace(self, seed=value)

    def build_terrain(self) -> Terrain:
        return _cached_terrain(self.terrain, self.person_en_m, self.seed)

    def build_channel(self, altitude_m: float | None = None) -> Channel:
        """The person's node -> drone channel, deterministic from the seed (cached)."""
        return _cached_channel(self, self.altitude_m if altitude_m is None else altitude_m, "person")

    def build_station_channel(self) -> Channel:
        """The station <-> drone link of the ground gateway (same model, other endpoint)."""
        return _cached_channel(self, self.altitude_m, "station")


@functools.lru_cache(maxsize=16)
def _cached_terrain(spec: TerrainSpec, person_en_m: tuple[float, float], seed: int) -> Terrain:
    rng = np.random.default_rng(np.random.SeedSequence([seed, 1]))
    return build_terrain(spec, person_en_m, rng)


@functools.lru_cache(maxsize=16)
def _cached_channel(sc: Scenario, altitude_m: float, end: str) -> Channel:
    terrain = sc.build_terrain()
    if end == "person":
        return Channel(terrain, sc.person_en_m, sc.radio, altitude_m, np.random.SeedSequence([sc.seed, 2]),
                       sc.loss_probability)
    return Channel(terrain, sc.station_en_m, replace(sc.radio, antenna_height_m=3.0), altitude_m,
                   np.random.SeedSequence([sc.seed, 3]))


# ------------------------------------------------------------------------ loading

_TOP_KEYS = {"name", "description", "seed", "terrain", "person", "start", "station", "flight", "radio",
             "loss", "home"}
_TERRAIN_KEYS = {"kind", "size_m", "cell_m"}
_PERSON_KEYS = {"east_m", "north_m", "distance_fraction", "distance_m", "bearing_deg"}
_EN_KEYS = {"east_m", "north_m"}
_FLIGHT_KEYS = {"area_radius_m", "altitude_m", "speed_m_s", "slot_s", "found_radius_m", "max_slots"}
_LOSS_KEYS = {"probability"}
_HOME_KEYS = {"lat_deg", "lon_deg"}


def builtin_scenarios() -> dict[str, str]:
    """Built-in scenario names and their one-line descriptions."""
    out = {}
    for path in sorted(SCENARIO_DIR.glob("*.toml")):
        try:
            out[path.stem] = load_scenario(path).description
        except ScenarioError as exc:  # a broken built-in must be loud, not hidden
            out[path.stem] = f"BROKEN: {exc}"
    return out


def load_scenario(name_or_path: str | Path, **overrides) -> Scenario:
    """Load a built-in by name or a TOML file by path; keyword overrides replace fields."""
    path = Path(name_or_path)
    if not path.suffix and not path.is_file():  # a folder of that name must not hide the built-in
        path = SCENARIO_DIR / f"{name_or_path}.toml"
        if not path.is_file():
            known = ", ".join(sorted(p.stem for p in SCENARIO_DIR.glob("*.toml")))
            raise ScenarioError(f"no built-in scenario {str(name_or_path)!r} (built-ins: {known})")
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise ScenarioError(f"{path}: file not found") from None
    except tomllib.TOMLDecodeError as exc:
        raise ScenarioError(f"{path}: not valid TOML: {exc}") from None
    except (OSError, UnicodeDecodeError) as exc:  # a folder, no permission, not UTF-8 text
        raise ScenarioError(f"{path}: cannot read: {exc}") from None
    sc = parse_scenario(data, source=str(path), default_name=path.stem)
    return replace(sc, **overrides) if overrides else sc


def _check_keys(table: dict, allowed: set[str], where: str, src: str) -> None:
    for key in table:
        if key not in allowed:
            raise ScenarioError(f"{src}: unknown key '{where}{key}' (allowed: {', '.join(sorted(allowed))})")


def _num(table: dict, key: str, where: str, src: str, default, lo=-math.inf, hi=math.inf, integer=False):
    if key not in table:
        return default
    v = table[key]
    if isinstance(v, bool) or not isinstance(v, int | float) or (integer and not isinstance(v, int)):
        kind = "an integer" if integer else "a number"
        raise ScenarioError(f"{src}: key '{where}{key}' must be {kind}, got {v!r}")
    if not math.isfinite(v):
        raise ScenarioError(f"{src}: key '{where}{key}' = {v} is not finite")
    if not lo <= v <= hi:
        raise ScenarioError(f"{src}: key '{where}{key}' = {v} is out of range [{lo}, {hi}]")
    return int(v) if integer else float(v)


def _table(data: dict, key: str, src: str) -> dict:
    t = data.get(key, {})
    if not isinstance(t, dict):
        raise ScenarioError(f"{src}: '{key}' must be a table ([{key}])")
    return t


def _srtm_params(params: dict, src: str, home_lat: float, home_lon: float, area_r: float) -> dict:
    """An ``srtm`` terrain's knobs: ``tiles`` (an .hgt tile or a folder, relative to the file's
    folder) and what the generator places them with (home, the search area)."""
    tiles_setting = params.get("tiles")
    if not isinstance(tiles_setting, str) or not tiles_setting:
        raise ScenarioError(f"{src}: key 'terrain.tiles': an srtm terrain names its .hgt tile or a folder of them")
    path = Path(tiles_setting)
    if not path.is_absolute() and src != "<dict>":
        path = Path(src).parent / path
    try:
        dem_tiles(str(path))
    except DemError as exc:
        raise ScenarioError(f"{src}: key 'terrain.tiles': {exc}") from None
    return {**params, "tiles": str(path), "home_lat_deg": home_lat, "home_lon_deg": home_lon,
            "area_radius_m": area_r}


def parse_scenario(data: dict, source: str = "<dict>", default_name: str = "scenario") -> Scenario:
    src = source
    _check_keys(data, _TOP_KEYS, "", src)
    name = data.get("name", default_name)
    desc = data.get("description", "")
    for key, val in (("name", name), ("description", desc)):
        if not isinstance(val, str):
            raise ScenarioError(f"{src}: key '{key}' must be a string")
    seed = _num(data, "seed", "", src, 0, 0, SEED_MAX, integer=True)

    fl = _table(data, "flight", src)
    _check_keys(fl, _FLIGHT_KEYS, "flight.", src)
    area_r = _num(fl, "area_radius_m", "flight.", src, 4000.0, 100.0, 100_000.0)
    flight = dict(
        area_radius_m=area_r,
        altitude_m=_num(fl, "altitude_m", "flight.", src, 300.0, 10.0, 2000.0),
        speed_m_s=_num(fl, "speed_m_s", "flight.", src, 20.0, 0.5, 40.0),
        slot_s=_num(fl, "slot_s", "flight.", src, 2.0, 0.2, 60.0),
        found_radius_m=_num(fl, "found_radius_m", "flight.", src, 50.0, 1.0, 5000.0),
        max_slots=_num(fl, "max_slots", "flight.", src, 600, 1, 100_000, integer=True),
    )

    te = _table(data, "terrain", src)
    kind = te.get("kind", "plain")
    if kind not in GENERATORS:
        raise ScenarioError(f"{src}: key 'terrain.kind' = {kind!r}; expected one of {sorted(GENERATORS)}")
    params = {k: v for k, v in te.items() if k not in _TERRAIN_KEYS}
    home = _table(data, "home", src)
    _check_keys(home, _HOME_KEYS, "home.", src)
    home_lat = _num(home, "lat_deg", "home.", src, DEFAULT_HOME_LAT_DEG, -90.0, 90.0)
    home_lon = _num(home, "lon_deg", "home.", src, DEFAULT_HOME_LON_DEG, -180.0, 180.0)
    if kind == "srtm":
        if "size_m" in te:  # (its start and station bounds are the map the tiles are placed on)
            raise ScenarioError(f"{src}: key 'terrain.size_m': an srtm terrain spans the search area and "
                                f"{DEM_MARGIN_M:.0f} m beyond it; it takes no size_m")
        params = _srtm_params(params, src, home_lat, home_lon, area_r)
    for k, v in params.items():
        if not (kind == "srtm" and k == "tiles") and (isinstance(v, bool) or not isinstance(v, int | float)):
            raise ScenarioError(f"{src}: key 'terrain.{k}' must be a number, got {v!r}")
    terrain = TerrainSpec(
        kind=kind,
        size_m=_num(te, "size_m", "terrain.", src, 2.0 * area_r + 1000.0, 200.0, 200_000.0),
        cell_m=_num(te, "cell_m", "terrain.", src, DEM_CELL_M if kind == "srtm" else 10.0, 1.0, 500.0),
        params=FrozenParams(params),
    )
    if kind == "srtm":
        try:  # placed now: a tile missing for the area, or a void in it, is the file's error
            build_terrain(terrain, (0.0, 0.0), np.random.default_rng(0))
        except DemError as exc:
            raise ScenarioError(f"{src}: key 'terrain.tiles': {exc}") from None
    if terrain.size_m / terrain.cell_m > 4000:
        raise ScenarioError(f"{src}: key 'terrain.cell_m' too small for terrain.size_m (>4000 cells a side)")
    # the grid build_terrain makes: round(size / cell) cells a side, centred on home
    cells = int(round(terrain.size_m / terrain.cell_m))
    if cells < 1:
        raise ScenarioError(f"{src}: key 'terrain.cell_m' = {terrain.cell_m} gives a 1 x 1 height grid for "
                            f"terrain.size_m = {terrain.size_m}; a terrain needs at least 2 x 2 points")
    half = cells * terrain.cell_m / 2.0
    if half < area_r:
        # off the map every lookup (heights, mean power, shadowing) is clamped to the edge
        raise ScenarioError(f"{src}: key 'terrain.size_m' = {terrain.size_m}: the terrain spans east/north "
                            f"-{half:.0f} .. {half:.0f} m around home, smaller than the search area (the "
                            f"companion's geofence), a circle of flight.area_radius_m = {area_r:.0f} m around home "
                            f"(-{area_r:.0f} .. {area_r:.0f} m); terrain.size_m must be at least {2.0 * area_r:.0f} "
                            f"in whole cells of terrain.cell_m")

    st = _table(data, "start", src)
    _check_keys(st, _EN_KEYS, "start.", src)
    start = (_num(st, "east_m", "start.", src, 0.0), _num(st, "north_m", "start.", src, 0.0))
    sta = _table(data, "station", src)
    _check_keys(sta, _EN_KEYS, "station.", src)
    station = (_num(sta, "east_m", "station.", src, 0.0), _num(sta, "north_m", "station.", src, 0.0))
    for key, (e, n) in (("start", start), ("station", station)):
        if max(abs(e), abs(n)) > half:
            raise ScenarioError(f"{src}: key '{key}' = ({e:.0f}, {n:.0f}) m is off the terrain, which spans "
                                f"east/north -{half:.0f} .. {half:.0f} m around home")

    pe = _table(data, "person", src)
    _check_keys(pe, _PERSON_KEYS, "person.", src)
    if "east_m" in pe or "north_m" in pe:
        if "distance_fraction" in pe or "distance_m" in pe:
            raise ScenarioError(f"{src}: key 'person': give east_m/north_m or a distance, not both")
        person = (_num(pe, "east_m", "person.", src, 0.0), _num(pe, "north_m", "person.", src, 0.0))
    else:
        if "distance_m" in pe:
            dist = _num(pe, "distance_m", "person.", src, 0.0, 0.0, 2 * area_r)
        else:
            dist = _num(pe, "distance_fraction", "person.", src, 0.4, 0.0, 2.0) * area_r
        bearing = math.radians(_num(pe, "bearing_deg", "person.", src, 45.0, -360.0, 360.0))
        person = (start[0] + dist * math.sin(bearing), start[1] + dist * math.cos(bearing))
    if math.hypot(*person) > area_r:
        raise ScenarioError(f"{src}: key 'person' places the person {math.hypot(*person):.0f} m from home, "
                            f"outside flight.area_radius_m = {area_r:.0f}")

    ra = _table(data, "radio", src)
    _check_keys(ra, RadioParams.field_names(), "radio.", src)
    radio_kw = {}
    for f in sorted(RadioParams.field_names()):
        if f in ra:
            integer = f in {"sf", "cr", "preamble_symbols", "payload_bytes"}
            radio_kw[f] = v = _num(ra, f, "radio.", src, None, integer=integer)
            why = radio_range_error(f, v)
            if why:
                raise ScenarioError(f"{src}: key 'radio.{f}' = {v} {why}")
    for f, fixed in lora.FIRMWARE_RADIO.items():
        # the link's frame timing and the gateways' firmware exist for one LoRa configuration only
        if f in radio_kw and radio_kw[f] != fixed:
            raise ScenarioError(f"{src}: key 'radio.{f}' = {radio_kw[f]}: the gateways' firmware and the link's "
                                f"timing implement {f} = {fixed} only (SF9, 125 kHz, CR 4/5, 8-symbol preamble, "
                                f"8-byte beacon: firmware/protocol/SPEC.md §1)")
    map_cell = radio_kw.get("map_cell_m", 0.0)
    if map_cell and not 2.0 * half / 4000 <= map_cell <= 2.0 * half:
        raise ScenarioError(f"{src}: key 'radio.map_cell_m' = {map_cell}: must be 0 (automatic) or give the "
                            f"{2.0 * half:.0f} m terrain 1 .. 4000 map cells a side")
    try:
        radio = RadioParams(**radio_kw)
        _ = radio.demod_floor_db, radio.time_on_air_s
    except ValueError as exc:
        raise ScenarioError(f"{src}: bad [radio]: {exc}") from None
    # The FL's radio is half duplex: it must have sent its REPORT before the next beacon comes, also
    # a missed-beacon REPORT, which goes out half a slot after the beacon time (SPEC.md §4).
    beacon_toa = radio.time_on_air_s
    report_toa = lora.time_on_air_s(REPORT_FRAME_LEN, radio.sf, radio.bw_hz, radio.cr, radio.preamble_symbols)
    if 2.0 * (beacon_toa + report_toa) >= flight["slot_s"]:
        raise ScenarioError(f"{src}: key 'flight.slot_s' = {flight['slot_s']} is too short: the beacon "
                            f"({beacon_toa * 1e3:.1f} ms on air) and the FL's REPORT ({report_toa * 1e3:.1f} ms) "
                            f"must fit in half a slot, so slot_s must exceed {2.0 * (beacon_toa + report_toa):.3f} s")

    lo = _table(data, "loss", src)
    _check_keys(lo, _LOSS_KEYS, "loss.", src)
    return Scenario(
        name=name,
        description=desc,
        seed=seed,
        terrain=terrain,
        person_en_m=person,
        start_en_m=start,
        station_en_m=station,
        radio=radio,
        loss_probability=_num(lo, "probability", "loss.", src, 0.0, 0.0, 1.0),
        home_lat_deg=home_lat,
        home_lon_deg=home_lon,
        source=src,
        **flight,
    )
