"""SRTM ``.hgt`` tiles as the ``terrain`` setting (``sitl.world.dem``): read where the format puts
each sample, placed around the vehicle's home in the companion's frame, refused with the tile
or key named when they cannot serve."""

from __future__ import annotations

import math

import numpy as np
import pytest

from companion.config import CompanionConfig, ConfigError, validate
from companion.policy_loader import make_context
from sitl.world.dem import DemError, dem_terrain, heights_at, is_dem, tiles
from sitl.world.geodesy import geodetic_to_enu

HOME = (31.5, 50.5)
PEAK = (31.51, 50.52)
SIDE = 1201  # SRTM3: 3 arc-seconds


def latlon_grid(corner):
    la, lo = corner
    rows = np.arange(SIDE)
    lat = la + 1.0 - rows / (SIDE - 1)  # row 0: the north edge
    lon = lo + rows / (SIDE - 1)
    return np.meshgrid(lat, lon, indexing="ij")


def hill(lat, lon):
    """1000 m ground rising to a 300 m hill at PEAK (about 1 km wide)."""
    dn = (lat - PEAK[0]) * 111_000.0
    de = (lon - PEAK[1]) * 111_000.0 * math.cos(math.radians(PEAK[0]))
    return 1000.0 + 300.0 * np.exp(-(dn * dn + de * de) / (2 * 500.0**2))


def write_tile(folder, corner, fn=hill, voids=()):
    lat, lon = latlon_grid(corner)
    h = np.round(fn(lat, lon)).astype(">i2")
    for r, c in voids:
        h[r, c] = -32768
    la, lo = corner
    path = folder / f"{'N' if la >= 0 else 'S'}{abs(la):02d}{'E' if lo >= 0 else 'W'}{abs(lo):03d}.hgt"
    h.tofile(path)
    return path


@pytest.fixture(scope="module")
def tile(tmp_path_factory):
    return write_tile(tmp_path_factory.mktemp("srtm"), (31, 50))


def test_samples_lie_where_the_format_puts_them(tmp_path):
    ramp = write_tile(tmp_path, (31, 50), fn=lambda lat, lon: (32.0 - lat) * 1200 + 0 * lon)  # the row index
    assert heights_at(str(ramp), np.array([32.0, 31.0, 31.5]), np.array([50.2, 50.2, 50.7])) == pytest.approx(
        [0.0, 1200.0, 600.0], abs=1e-6)
    (tmp_path / "sw").mkdir()
    east = write_tile(tmp_path / "sw", (-9, -78), fn=lambda lat, lon: (lon + 78.0) * 1200 + 0 * lat)
    assert tiles(str(east)) == {(-9, -78): east}  # S09W078: south and west are negative
    got = heights_at(str(east), np.array([-8.5, -8.5]), np.array([-78.0, -77.0 - 1e-9]))
    assert got == pytest.approx([0.0, 1200.0], abs=1e-3)
    # bilinear between samples: a quarter of the way between columns 10 and 11
    lon = -78.0 + (10.25 / 1200)
    assert heights_at(str(east), np.array([-8.5]), np.array([lon]))[0] == pytest.approx(10.25, abs=1e-6)


def test_the_map_is_placed_around_home_with_heights_from_the_ground_there(tile):
    t = dem_terrain(str(tile), *HOME, (0.0, 0.0), 3000.0)
    assert t.kind == "dem" and t.cell_m == 30.0
    assert t.height_at(0.0, 0.0) == pytest.approx(0.0, abs=1e-6)
    e_peak, n_peak, _ = geodetic_to_enu(PEAK[0], PEAK[1], 0.0, *HOME)
    i = np.unravel_index(np.argmax(t.heights_m), t.shape)
    e0, n0 = t.origin_en_m
    assert math.hypot(e0 + i[1] * t.cell_m - e_peak, n0 + i[0] * t.cell_m - n_peak) < 1.5 * t.cell_m
    h_home = hill(np.array(HOME[0]), np.array(HOME[1]))
    assert t.max_height_m == pytest.approx(1300.0 - float(h_home), abs=3.0)  # the peak above home's ground
    ex = t.extent_m
    assert ex[0] <= -3500.0 and ex[1] >= 3500.0  # the fence and a margin


def test_an_area_over_a_tile_edge_takes_both_tiles_or_names_the_missing_one(tmp_path):
    write_tile(tmp_path, (31, 50))
    home = (31.5, 50.99)  # 950 m west of the E051 tile
    with pytest.raises(DemError, match="N31E051.hgt"):
        dem_terrain(str(tmp_path), *home, (0.0, 0.0), 2000.0)
    write_tile(tmp_path, (31, 51))
    t = dem_terrain(str(tmp_path), *home, (0.0, 0.0), 2000.0)
    step = np.abs(np.diff(t.heights_m, axis=1)).max()
    assert step < 5.0  # no seam at the tiles' shared edge (flat 1000 m ground there)


def test_a_void_is_filled_from_its_neighbours_and_a_void_patch_is_refused(tmp_path):
    r, c = 500, 600
    path = write_tile(tmp_path, (31, 50), fn=lambda lat, lon: 800.0 + 0 * lat, voids=[(r, c)])
    lat, lon = 32.0 - r / 1200, 50.0 + c / 1200
    assert heights_at(str(path), np.array([lat]), np.array([lon]))[0] == pytest.approx(800.0)
    patch = [(rr, cc) for rr in (r, r + 1) for cc in (c, c + 1)]
    path = write_tile(tmp_path, (31, 50), fn=lambda lat, lon: 800.0 + 0 * lat, voids=patch)
    with pytest.raises(DemError, match="a void at"):
        heights_at(str(path), np.array([lat - 0.5 / 1200]), np.array([lon + 0.5 / 1200]))


@pytest.mark.parametrize("name, size, match", [("N31E050.hgt", 1000, "not an SRTM tile"),
                                               ("hill.hgt", 2 * 1201 * 1201, "named after its south-west corner")])
def test_a_file_that_is_no_tile_is_refused(tmp_path, name, size, match):
    (tmp_path / name).write_bytes(b"\0" * size)
    with pytest.raises(DemError, match=match):
        tiles(str(tmp_path / name))


def test_config_takes_tiles_and_refuses_a_seed_or_an_empty_folder(tile, tmp_path):
    assert is_dem(str(tile)) and is_dem(str(tile.parent)) and not is_dem("canyon")
    validate(CompanionConfig(terrain=str(tile)), "test")
    with pytest.raises(ConfigError, match="terrain_seed"):
        validate(CompanionConfig(terrain=str(tile), terrain_seed=3), "test")
    (tmp_path / "empty").mkdir()
    with pytest.raises(ConfigError, match="key 'terrain'.*no .hgt tiles"):
        validate(CompanionConfig(terrain=str(tmp_path / "empty")), "test")


def test_the_context_places_the_tiles_at_the_vehicles_home_and_bayes_flies_on_them(tile):
    from policies.api import SlotObservation
    from policies.bayes import BayesPolicy

    cfg = validate(CompanionConfig(terrain=str(tile), search_radius_m=2000.0, policy="bayes"), "test")
    with pytest.raises(DemError, match="home position is not known"):
        make_context(cfg, (0.0, 0.0))
    ctx = make_context(cfg, (0.0, 0.0), home_latlon=HOME)
    assert ctx.terrain.kind == "dem" and ctx.terrain.heights_m.min() < 0.0  # ground under home's: negative
    pol = BayesPolicy(seed=0)
    pol.reset(ctx, seed=0)
    hist = []
    for k in range(4):
        hist.append(SlotObservation(slot=k, t_s=2.0 * k, pos_enu_m=(40.0 * k, 0.0, 300.0), received=True,
                                    rssi_dbm=-95.0 + k, snr_db=5.0, prx_dbm=-95.0 + k, last_move=0))
        cmd = pol.act(hist)
        assert all(math.isfinite(v) for v in cmd.vel_en_m_s)
    assert not pol.grid.flat_terrain  # the hill is seen as relief


def test_a_flight_on_tiles_places_them_at_the_vehicles_home_and_replays(tile, tmp_path, capsys):
    """The mission on the tests' fake vehicle, bayes over the tile's hill: the record names the
    tiles, and replay places them at the recorded home again, to the same decisions."""
    from companion_testlib import Knobs, MissionFactory, fly

    from companion.replay import replay

    factory = MissionFactory()
    try:
        m, _ = factory(Knobs(rate=8.0, home_latlon=HOME), policy="bayes", terrain=str(tile), start="takeoff",
                       search_radius_m=2500.0, max_mission_s=12.0, record=str(tmp_path / "flight"))
        rc, res = fly(m, capsys)
    finally:
        factory.close()
    assert rc == 0 and res["slots"] >= 3, res
    assert m.policy.ctx.terrain.kind == "dem" and not m.policy.grid.flat_terrain
    out = replay(str(tmp_path / "flight"))
    assert out["checked"] >= 3 and out["mismatches"] == []


def test_a_scenario_on_the_same_tiles_is_the_map_the_companion_places(tile, tmp_path):
    """``[terrain] kind = "srtm"``: the SITL's world over the tiles, around the scenario's home,
    is the companion's map from its ``terrain`` setting around the same home, cell for cell;
    and a search is flown on it."""
    from sitl.world.scenario import ScenarioError, load_scenario

    (tmp_path / "srtm").mkdir()
    (tmp_path / "srtm" / tile.name).write_bytes(tile.read_bytes())
    toml = tmp_path / "area.toml"
    toml.write_text(f"""name = "area"
[home]
lat_deg = {HOME[0]}
lon_deg = {HOME[1]}
[flight]
area_radius_m = 2000.0
[terrain]
kind = "srtm"
tiles = "srtm"
[person]
distance_m = 1500.0
bearing_deg = 60.0
""")
    sc = load_scenario(toml)
    world = sc.build_terrain()
    cfg = validate(CompanionConfig(terrain=str(tmp_path / "srtm"), search_radius_m=2000.0), "test")
    mine = make_context(cfg, (0.0, 0.0), home_latlon=HOME).terrain
    assert world.origin_en_m == mine.origin_en_m and np.array_equal(world.heights_m, mine.heights_m)
    assert world.height_at(*sc.person_en_m) > 0.0  # the person on the hill's flank, above home's ground
    from policies.evaluation import evaluate_scenario

    _, runs, oracle = evaluate_scenario(["bayes"], str(toml), episodes=1, seed=0)
    assert oracle.episodes[0].found and len(runs["bayes"].episodes) == 1
    toml.write_text(toml.read_text().replace('tiles = "srtm"', 'tiles = "nowhere"'))
    with pytest.raises(ScenarioError, match="key 'terrain.tiles'"):
        load_scenario(toml)
    toml.write_text(toml.read_text().replace('tiles = "nowhere"', 'tiles = "srtm"').replace("lon_deg = 50.5",
                                                                                         "lon_deg = 50.99"))
    with pytest.raises(ScenarioError, match="N31E051.hgt"):  # the area reaches the next tile east
        load_scenario(toml)


def test_review_mends_corner_cache_missing_folder_and_a_relative_folder(tmp_path, monkeypatch):
    """The thirty-sixth round's review: a point on a tile's north-east corner, a tile replaced
    under a running process, a mistyped folder, and a config file's relative tiles folder."""
    from companion.config import from_args
    from sitl.world.dem import placed

    flat = write_tile(tmp_path, (31, 50), fn=lambda lat, lon: 700.0 + 0 * lat)
    assert heights_at(str(flat), np.array([32.0]), np.array([51.0]))[0] == pytest.approx(700.0)  # N31E050's NE corner
    before = placed(str(tmp_path), *HOME, (0.0, 0.0), 1000.0)
    write_tile(tmp_path, (31, 50), fn=lambda lat, lon: 700.0 + (lon - 50.0) * 1000.0)  # the tile replaced
    after = placed(str(tmp_path), *HOME, (0.0, 0.0), 1000.0)
    assert before.heights_m.max() < 1.0 < after.heights_m.max()
    assert is_dem("/data/no-such-srtm")
    with pytest.raises(DemError, match="no such file or folder"):
        tiles("/data/no-such-srtm")
    site = tmp_path / "site"
    (site / "tiles").mkdir(parents=True)
    (site / "tiles" / flat.name).write_bytes(flat.read_bytes())
    (site / "c.toml").write_text('terrain = "tiles"\n')
    monkeypatch.chdir(tmp_path)  # a service's working directory is elsewhere
    import argparse

    cfg = from_args(argparse.Namespace(config=str(site / "c.toml")))
    assert cfg.terrain == str(site / "tiles")
    (site / "d.toml").write_text('terrain = "canyon"\n')  # a built-in's name stays a name
    assert from_args(argparse.Namespace(config=str(site / "d.toml"))).terrain == "canyon"


def test_an_srtm_scenario_takes_no_size(tile, tmp_path):
    from sitl.world.scenario import ScenarioError, load_scenario

    toml = tmp_path / "a.toml"
    toml.write_text(f'[home]\nlat_deg = {HOME[0]}\nlon_deg = {HOME[1]}\n[flight]\narea_radius_m = 2000.0\n'
                    f'[terrain]\nkind = "srtm"\ntiles = "{tile}"\nsize_m = 20000.0\n[station]\neast_m = 9000.0\n')
    with pytest.raises(ScenarioError, match="terrain.size_m"):
        load_scenario(toml)
    canyon = toml.read_text().replace('kind = "srtm"', 'kind = "canyon"')
    toml.write_text(canyon)
    with pytest.raises(ScenarioError, match="terrain.tiles' must be a number"):  # tiles only for srtm
        load_scenario(toml)
    toml.write_text(toml.read_text().replace('kind = "canyon"', 'kind = "srtm"').replace("size_m = 20000.0\n", ""))
    with pytest.raises(ScenarioError, match="station"):  # off the map the tiles are placed on
        load_scenario(toml)
