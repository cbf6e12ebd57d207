import numpy as np
import pytest

from sitl.world.scenario import load_scenario
from sitl.world.terrain import Terrain, TerrainSpec, build_terrain, knife_edge_loss_db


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


@pytest.mark.parametrize("kind, independent", [("hills", True), ("valley", False)])
def test_which_maps_are_drawn_without_the_person(kind, independent):
    """The held-out hills are the same map wherever the person is, so the ground under them
    tells nothing; the valley's bowl is carved around the person (its known bias)."""
    spec = TerrainSpec(kind=kind, size_m=3000.0, cell_m=20.0)
    a = build_terrain(spec, (0.0, 0.0), np.random.default_rng(5)).heights_m
    b = build_terrain(spec, (900.0, -600.0), np.random.default_rng(5)).heights_m
    assert np.array_equal(a, b) == independent


def test_hills_span_their_height_with_low_ground_and_shadow():
    sc = load_scenario("hills")
    t = sc.build_terrain()
    h = t.heights_m
    assert h.min() == pytest.approx(0.0, abs=1e-6) and h.max() == pytest.approx(180.0, abs=1e-3)
    assert np.median(h) < 0.5 * h.max()  # relief_power 1.5 widens the low ground
    assert t.extra_loss_db == pytest.approx(4.0)  # canopy
    ch = sc.build_channel()
    assert 0.3 < ch.los_map.mean() < 0.95  # hills hide part of the area from the person at 300 m
    assert 300.0 - t.max_height_m >= 100.0  # the flight clears every hill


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


# -- FresnelFan: the bayes grid's fixed-transmitter, fixed-altitude form -----------------------
def _canyon_cells(n: int, seed: int = 0):
    sc = load_scenario("canyon")
    t = sc.build_terrain()
    rng = np.random.default_rng(seed)
    cells = np.column_stack([rng.uniform(-3000, 3000, n), rng.uniform(-3000, 3000, n), np.zeros(n)])
    cells[:, 2] = t.height_at(cells[:, 0], cells[:, 1]) + 1.0
    return sc, t, cells, rng


def test_fan_matches_the_general_geometric_form():
    sc, t, cells, rng = _canyon_cells(800)
    fan = t.fresnel_fan(cells, 300.0, 0.692, samples=24, geometric_from_m=5.0)
    assert len(fan) == 800
    hidden = 0
    for pe, pn in rng.uniform(-3500, 3500, (12, 2)):
        ref = t.fresnel_nu(cells, np.array([[pe, pn, 300.0]]), 0.692, max_samples=24, geometric_from_m=5.0)
        got = fan.nu(pe, pn)
        assert got.shape == ref.shape
        np.testing.assert_allclose(got, ref, atol=2e-3)  # float32 rounding, nothing else
        sure = np.abs(ref) > 2e-3
        assert np.array_equal(got[sure] > 0, ref[sure] > 0)
        hidden += int((ref > 0).sum())
    assert hidden > 500  # the canyon hides many of these cells: the comparison is not all-clear


def test_fan_takes_one_receiver_per_path_and_clamps_at_the_map_edge():
    sc, t, cells, rng = _canyon_cells(50, seed=1)
    fan = t.fresnel_fan(cells, 300.0, 0.692)
    rx = rng.uniform(-3500, 3500, (50, 2))
    rx[:5] = [[9000.0, 0.0], [-9000.0, 200.0], [0.0, 9000.0], [100.0, -9000.0], [9000.0, 9000.0]]  # off the map
    per_path = fan.nu(rx[:, 0], rx[:, 1])
    for i in range(50):
        ref = t.fresnel_nu(cells[i], np.array([[rx[i, 0], rx[i, 1], 300.0]]), 0.692, max_samples=24,
                           geometric_from_m=5.0)
        assert per_path[i] == pytest.approx(float(ref[0]), abs=2e-3)
        assert per_path[i] == pytest.approx(float(fan.nu(rx[i, 0], rx[i, 1])[i]), abs=1e-9)


def test_fan_answers_chosen_paths_each_to_its_own_receiver_as_the_whole_fan_does():
    sc, t, cells, rng = _canyon_cells(60, seed=4)
    fan = t.fresnel_fan(cells, 300.0, 0.692)
    pts = rng.uniform(-3000, 3000, (5, 2))
    paths = np.array([3, 7, 7, 41, 0, 59])  # repeats allowed, any order
    got = fan.nu_of(np.tile(paths, len(pts)), np.repeat(pts[:, 0], paths.size), np.repeat(pts[:, 1], paths.size))
    want = np.concatenate([fan.nu(q[0], q[1])[paths] for q in pts])
    np.testing.assert_array_equal(got, want)  # the same float32 code: to the bit
    assert np.any(want > 0) and np.any(want <= 0)  # blocked and clear paths among them


def test_fan_answers_a_hovering_drone_from_its_cache_without_sharing_the_array():
    sc, t, cells, _ = _canyon_cells(40, seed=2)
    fan = t.fresnel_fan(cells, 300.0, 0.692)
    first = fan.nu(500.0, -200.0)
    first[:] = 99.0  # the caller's copy, not the cache
    again = fan.nu(500.0, -200.0)
    assert not np.any(again == 99.0)
    np.testing.assert_array_equal(again, fan.nu(500.0, -200.0))
    assert not np.array_equal(again, fan.nu(1500.0, -200.0))  # a new place is computed anew


def test_fan_on_flat_ground_and_above_every_peak():
    flat = Terrain(np.zeros((101, 101)), 10.0, (-500.0, -500.0))
    tx = np.array([[0.0, 0.0, 1.0], [100.0, 50.0, 1.0], [0.0, 0.0, 5.0]])
    fan = flat.fresnel_fan(tx, 300.0, 0.692)
    nu = fan.nu(400.0, 0.0)
    assert np.all(nu <= 0.0)  # line of sight everywhere
    ref = flat.fresnel_nu(tx, np.array([[400.0, 0.0, 300.0]]), 0.692, max_samples=24, geometric_from_m=5.0)
    np.testing.assert_allclose(nu, ref, atol=2e-3)
    assert np.all(nu == -5.0)  # transmitters above the highest ground: nothing to sample, far clear


def _hummocks(seed: int = 0) -> Terrain:
    """Low relief (hummocks up to 10 m on 20 m cells, 8 km across): the proof of clear paths
    applies, yet paths from hollows to a drone low on the horizon are blocked."""
    rng = np.random.default_rng(seed)
    n = 401
    h = rng.standard_normal((n, n))
    k = np.exp(-0.5 * (np.arange(-9, 10) / 3.0) ** 2)
    for axis in (0, 1):
        h = np.apply_along_axis(lambda r: np.convolve(r, k / k.sum(), mode="same"), axis, h)
    h = 10.0 * (h - h.min()) / np.ptp(h)
    return Terrain(h, 20.0, (-4000.0, -4000.0))


def test_fan_proves_clear_paths_over_low_relief_and_leaves_blocked_ones_exact():
    t = _hummocks()
    rng = np.random.default_rng(3)
    cells = np.column_stack([rng.uniform(-1500, 1500, 3000), rng.uniform(-1500, 1500, 3000), np.zeros(3000)])
    cells[:, 2] = t.height_at(cells[:, 0], cells[:, 1]) + 1.0
    fan = t.fresnel_fan(cells, 300.0, 0.692)
    skipped = blocked = 0
    r, a = rng.uniform(6000, 14000, 9), rng.uniform(0, 2 * np.pi, 9)  # far off, low on the horizon
    far = np.column_stack([r * np.cos(a), r * np.sin(a)])
    for pe, pn in list(rng.uniform(-3900, 3900, (8, 2))) + list(far) + [(0.0, 0.0)]:
        fast = fan.nu(pe, pn, exact_clear=False)
        exact = fan.nu(pe, pn)  # asked second: the cache holds the pruned answer, which is not exact
        hidden = exact > 0
        np.testing.assert_array_equal(fast[hidden], exact[hidden])  # a blocked path: to the bit
        assert np.all(fast[~hidden] <= 0.0)  # a clear one stays clear
        # what is not proved clear is computed exactly, whatever it is
        proved = (fast == -5.0) & (exact != -5.0)
        np.testing.assert_array_equal(fast[~proved], exact[~proved])
        skipped += int(proved.sum())
        blocked += int(hidden.sum())
    assert blocked > 50  # the hollows hide cells from a far drone: not an all-clear comparison
    assert skipped > 0.5 * 18 * 3000  # and most paths are proved clear
    # an exact answer in the cache serves a pruned question too
    np.testing.assert_array_equal(fan.nu(pe, pn, exact_clear=False), exact)


def test_fan_does_not_try_the_proof_over_high_relief():
    sc, t, cells, rng = _canyon_cells(300, seed=4)
    fan = t.fresnel_fan(cells, 300.0, 0.692)
    for pe, pn in rng.uniform(-3000, 3000, (4, 2)):
        np.testing.assert_array_equal(fan.nu(pe, pn, exact_clear=False), fan.nu(pe, pn))
    assert fan._ladder is False  # the canyon's walls: nothing to prove from maxima around a cell


def test_fan_refuses_bad_shapes():
    flat = Terrain(np.zeros((11, 11)), 10.0, (-50.0, -50.0))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        flat.fresnel_fan(np.zeros((4, 2)), 300.0, 0.692)
    with pytest.raises(ValueError, match="2 samples"):
        flat.fresnel_fan(np.zeros((4, 3)), 300.0, 0.692, samples=1)
