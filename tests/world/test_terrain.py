import numpy as np
import pytest

from sitl.world.scenario import load_scenario
from sitl.world.terrain import Terrain, knife_edge_loss_db


def test_flat_terrain_is_line_of_sight_and_a_wall_blocks():
    flat = Terrain(np.zeros((101, 101)), 10.0, (-500.0, -500.0))
    tx = np.array([0.0, 0.0, 1.0])
    rx = np.array([[400.0, 0.0, 300.0], [0.0, -450.0, 50.0]])
    assert flat.line_of_sight(tx, rx).all()
    h = np.zeros((101, 101))
    h[:, 52:54] = 200.0  # a wall 20-30 m east of the transmitter
    wall = Terrain(h, 10.0, (-500.0, -500.0))
    los = wall.line_of_sight(tx, np.array([[400.0, 0.0, 300.0], [-400.0, 0.0, 300.0]]))
    assert list(los) == [False, True]


def test_knife_edge_loss_values():
    # ITU-R P.526: J(0) = 6.03 dB, J(-0.78) ~ 0, grows with nu
    assert float(knife_edge_loss_db(0.0)) == pytest.approx(6.03, abs=0.05)
    assert float(knife_edge_loss_db(-1.0)) == 0.0
    j = knife_edge_loss_db(np.array([0.5, 1.0, 2.0, 5.0]))
    assert np.all(np.diff(j) > 0) and j[-1] == pytest.approx(6.9 + 20 * np.log10(np.sqrt(4.9**2 + 1) + 4.9), abs=1e-9)


def test_canyon_blocks_low_elevation_and_clears_from_above():
    sc = load_scenario("canyon")
    t = sc.build_terrain()
    pe, pn = sc.person_en_m
    assert t.height_at(pe, pn) < 5.0  # the person is on the floor
    assert t.max_height_m > 140.0  # 150 m walls
    tx = np.array([pe, pn, t.height_at(pe, pn) + 1.0])
    above = np.array([[pe + 10.0, pn + 10.0, 300.0]])
    assert t.line_of_sight(tx, above).all()
    # low elevation across the canyon axis (north/south of a roughly east-west canyon) is blocked
    rng = np.random.default_rng(0)
    ang = rng.uniform(0, 2 * np.pi, 400)
    far = np.column_stack([pe + 2500 * np.cos(ang), pn + 2500 * np.sin(ang), np.full(400, 300.0)])
    assert t.line_of_sight(tx, far).mean() < 0.15


def test_plain_is_line_of_sight_nearly_everywhere():
    sc = load_scenario("plain")
    ch = sc.build_channel()
    assert ch.los_map.mean() > 0.99


def test_many_transmitters_to_one_receiver_match_the_single_path_form():
    sc = load_scenario("canyon")
    t = sc.build_terrain()
    rng = np.random.default_rng(0)
    cells = np.column_stack([rng.uniform(-1500, 2500, 60), rng.uniform(-1500, 2500, 60), np.zeros(60)])
    cells[:, 2] = t.height_at(cells[:, 0], cells[:, 1]) + 1.0
    drone = np.array([[800.0, 300.0, 300.0]])
    many = t.fresnel_nu(cells, drone, 0.692, max_samples=192)
    one_by_one = np.array([t.fresnel_nu(c, drone, 0.692, max_samples=192)[0] for c in cells])
    # the shared sample count differs from the per-path one, so compare the verdicts and the size
    assert np.mean((many > 0) == (one_by_one > 0)) >= 0.95
    assert np.median(np.abs(many - one_by_one)) < 0.5
    # geometric spacing (dense near the node) is a cheap stand-in with the same verdicts mostly
    geo = t.fresnel_nu(cells, drone, 0.692, max_samples=24, geometric_from_m=5.0)
    assert np.mean((geo > 0) == (one_by_one > 0)) >= 0.9
    # a cell on the canyon floor under a wall is hidden; the drone right above it sees it
    floor = np.array([[sc.person_en_m[0], sc.person_en_m[1], 1.0]])
    assert t.fresnel_nu(floor, np.array([[sc.person_en_m[0] + 1500.0, sc.person_en_m[1], 300.0]]), 0.692,
                        max_samples=24, geometric_from_m=5.0)[0] > 0
    assert t.fresnel_nu(floor, np.array([[sc.person_en_m[0], sc.person_en_m[1], 300.0]]), 0.692,
                        max_samples=24, geometric_from_m=5.0)[0] <= 0
