"""bayes with a height map (SearchContext.terrain) and with or without look feedback."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


def _absorb_all(pol: BayesPolicy, observations) -> None:
    """Reports into the policy's grids as ``act`` takes them (history, tempering, grids)."""
    arrays = pol._record(observations)
    pol._set_tempers()
    pol._absorb(arrays)


def _fly(task, seed, terrain: bool):
    pol = BayesPolicy(seed=0)
    if not terrain:  # the same search, the map withheld
        pol.params = dataclasses.replace(pol.params, grid=dataclasses.replace(pol.params.grid, use_terrain=False))
    return run_episode(pol, task, seed=seed, start_mode="bearing", max_slots=150)


def test_the_canyon_map_makes_bayes_find_the_person_sooner():
    base = make_task("canyon")
    with_map, without = [], []
    for i in range(4):
        task = episode_task(base, 1000, i)
        with_map.append(_fly(task, 1000 + i, True))
        without.append(_fly(task, 1000 + i, False))
    found_map = sum(r.found for r in with_map)
    found_without = sum(r.found for r in without)
    # measured (information-seeking far field): 4 of 4 within 150 slots with the map (66, 92, 45, 106), none without it
    assert found_map >= 2, [r.slots for r in with_map]
    assert found_map > found_without, ([r.slots for r in with_map], [r.slots for r in without])


def test_without_look_feedback_a_look_teaches_nothing():
    task = make_task("plain")
    for feedback, expect_miss in ((True, True), (False, False)):
        ctx = dataclasses.replace(task.context(simulation=True), look_feedback=feedback)
        pol = BayesPolicy(seed=0)
        pol.reset(ctx)
        from policies.api import SlotObservation

        obs = [SlotObservation(slot=0, t_s=0.0, pos_enu_m=(0.0, 0.0, 300.0), received=True, rssi_dbm=-90.0,
                               snr_db=5.0, prx_dbm=-90.0)]
        pol.act(obs)
        pol.looking = True  # as if the last command was a look at the drone's place
        obs.append(dataclasses.replace(obs[0], slot=1, t_s=2.0))
        pol.act(obs)
        assert bool(np.any(pol.coarse.log_miss < 0)) is expect_miss
        assert len(pol.looks) == 1


def test_the_information_score_separates_hypotheses_only_where_their_reports_differ():
    """predictive_at, the planner's view of a report not yet received: two hypotheses 2 km
    apart predict the same report on the line halfway between them and different ones
    near either, so only a leg towards one of them is informative."""
    task = make_task("plain")
    pol = BayesPolicy(seed=0)
    pol.reset(task.context(simulation=True))
    g = pol.grid
    a = int(np.argmin(np.hypot(g.e + 1000.0, g.n)))
    b = int(np.argmin(np.hypot(g.e - 1000.0, g.n)))
    ae, be = g.e[a], g.e[b]
    mid = 0.5 * (ae + be)
    pts = np.array([[mid, 3000.0], [ae + 100.0, 0.0]])
    mu, var = g.predictive_at(pts, np.array([a, b]), np.array([1, 1]), np.array([0, 0]))
    assert mu.shape == var.shape == (2, 2)
    assert abs(mu[0, 0] - mu[0, 1]) < 1e-3  # equidistant (bar the grass's centimetres): nothing to learn there
    assert mu[1, 0] - mu[1, 1] > 10.0  # 300 m slant range against ~2 km: the reports differ by >10 dB
    assert np.all(var > 0)


def test_a_look_is_declared_only_after_braking():
    """From cruise speed the first hover only brakes (no look declared): a multicopter
    overshoots braking from 20 m/s, and a look is judged where the vehicle stops."""
    task = make_task("plain")
    ctx = task.context(simulation=True)
    pol = BayesPolicy(seed=0)
    pol.reset(ctx)
    here = np.array([100.0, 200.0])
    pol.vehicle.vel = np.array([ctx.speed_m_s, 0.0])  # the last command: cruise
    cmd = pol._look({}, here)
    assert cmd.vel_en_m_s == (0.0, 0.0) and not cmd.found and cmd.info.get("brake")
    assert not pol.looking
    pol.vehicle.vel = np.zeros(2)  # the braking slot commanded zero velocity
    cmd = pol._look({}, here)
    assert cmd.found and pol.looking and pol._look_at == (100.0, 200.0)


def _headings(pol, task, slots, seed=3):
    res = []
    orig = pol.act

    def act(history):
        cmd = orig(history)
        res.append(np.round(np.array(cmd.vel_en_m_s), 6))
        return cmd

    pol.act = act
    run_episode(pol, task, seed=seed, start_mode="bearing", max_slots=slots)
    return np.array(res)


def test_on_flat_ground_the_first_far_field_leg_is_flown_straight():
    """A bearing comes only from a straight leg's slope on a plain (scripts/bearing_information.py):
    the first leg is one heading for first_leg_fraction of the geofence radius, at full speed."""
    task = episode_task(make_task("plain"), 0, 3)
    frac = 20 * task.step_m / task.fence_radius_m  # a 20-slot first leg
    pol = BayesPolicy(seed=0, first_leg_fraction=frac)
    vel = _headings(pol, task, 30)
    assert pol.first_leg_reports == 20
    assert np.allclose(vel[:20], vel[0])
    assert np.isclose(np.hypot(*vel[0]), task.speed_m_s)
    off = _headings(BayesPolicy(seed=0, first_leg_fraction=0.0), task, 30)
    assert not np.allclose(off[:20], off[0])  # without the rule the legs are re-chosen every few slots


def test_on_flat_ground_a_second_straight_leg_crosses_the_first_towards_the_heavier_side():
    """A straight leg leaves the person's mirror image across its line as likely as the person;
    the second leg flies at right angles to the first, to the side the posterior favours, for
    second_leg_fraction of the geofence radius, then the legs are chosen as before."""
    task = episode_task(make_task("plain"), 0, 3)
    first = 20 * task.step_m / task.fence_radius_m
    second = 15 * task.step_m / task.fence_radius_m
    pol = BayesPolicy(seed=0, first_leg_fraction=first, second_leg_fraction=second)
    sides = []
    mass_ahead = pol._mass_ahead

    def spy(post, here, heading):
        m = mass_ahead(post, here, heading)
        sides.append((np.array(heading), m))
        return m

    pol._mass_ahead = spy
    vel = _headings(pol, task, 50)
    d1 = vel[0] / np.hypot(*vel[0])
    assert np.allclose(vel[:20], vel[0])
    assert np.allclose(vel[20:35], vel[20])  # one heading for the 15 slots of the second leg
    d2 = vel[20] / np.hypot(*vel[20])
    assert abs(float(d1 @ d2)) < 1e-9 and np.isclose(np.hypot(*vel[20]), task.speed_m_s)
    (h_a, m_a), (h_b, m_b) = sides[:2]  # the two sides weighed once, when the first leg ended
    heavier = h_a if m_a >= m_b else h_b
    assert np.allclose(d2, heavier) and not np.isclose(m_a, m_b)
    assert not np.allclose(vel[35:50], vel[35])  # then the legs are re-chosen every few slots
    off = _headings(BayesPolicy(seed=0, first_leg_fraction=first, second_leg_fraction=0.0), task, 50)
    assert np.allclose(off[:20], vel[:20]) and not np.allclose(off[20:35], off[20])
    canyon = make_task("canyon")
    pol = BayesPolicy(seed=0, second_leg_fraction=second)
    pol.reset(canyon.context(simulation=True))
    assert pol.second_leg_reports == 0  # over relief, the walls tell the bearing: no second leg


def _grids_made(pol, task, slots, seed=3):
    made = []
    orig = pol._make_grid

    def spy(*args, **kwargs):
        g = orig(*args, **kwargs)
        made.append(g)
        return g

    pol._make_grid = spy
    run_episode(pol, task, seed=seed, start_mode="bearing", max_slots=slots)
    return made


def test_over_flat_ground_reports_are_weighed_by_temper_flat_and_over_relief_by_temper():
    """The whole-area grid's ground decides the tempering for the whole search: every grid of a
    plain search, the refined ones included, uses temper_flat; a canyon search's whole-area grid
    uses temper and its refined grids temper_refined, whatever temper_flat says (one tempering
    over relief: temper_adaptive off)."""
    plain = episode_task(make_task("plain"), 0, 1)
    made = _grids_made(BayesPolicy(seed=0, temper=0.5, temper_flat=0.3), plain, 600, seed=1)
    assert len(made) >= 3 and made[-1].cell_m < made[0].cell_m  # refined at least twice
    assert all(g.flat_terrain and g.temper == 0.3 for g in made)
    canyon = episode_task(make_task("canyon"), 0, 1)
    made = _grids_made(BayesPolicy(seed=0, temper=0.5, temper_flat=0.3, temper_refined=0.85, temper_adaptive=None),
                       canyon, 150, seed=1)
    assert len(made) >= 2 and made[0].temper == 0.5 and all(g.temper == 0.85 for g in made[1:])
    same = [BayesPolicy(seed=0, temper_flat=t) for t in (0.3, None)]
    for pol in same:
        run_episode(pol, canyon, seed=1, start_mode="bearing", max_slots=20)
    np.testing.assert_array_equal(same[0].grid.position_posterior(), same[1].grid.position_posterior())
    # on the plain the same reports weighed less leave the posterior wider
    flown = BayesPolicy(seed=0)
    seen = []
    orig = flown.act
    flown.act = lambda history: (seen.append(list(history)), orig(history))[1]
    run_episode(flown, plain, seed=1, start_mode="bearing", max_slots=40)
    pols = [BayesPolicy(seed=0, temper=0.5, temper_flat=t) for t in (0.25, None)]
    for pol in pols:
        pol.reset(flown.ctx)
        _absorb_all(pol, seen[-1])  # the same 40 reports into the whole-area grid
        pol._post = pol.grid.position_posterior()
    assert pols[0].grid.temper == 0.25 and pols[1].grid.temper == 0.5
    post = [pol._post[pol._post > 0] for pol in pols]
    low, high = (float(-(w * np.log(w)).sum()) for w in post)  # entropy, nats
    assert low > high + 0.1
    assert post[0].max() < post[1].max()


def test_over_relief_the_refined_grids_are_tempered_at_temper_refined_and_over_flat_ground_not():
    canyon = episode_task(make_task("canyon"), 0, 1)
    for refined, want in ((None, 0.5), (0.85, 0.85), (1.0, 1.0)):
        made = _grids_made(BayesPolicy(seed=0, temper=0.5, temper_refined=refined, temper_adaptive=None),
                           canyon, 150, seed=1)
        assert len(made) >= 2 and made[1].cell_m < made[0].cell_m
        assert made[0].temper == 0.5 and made[1].temper == pytest.approx(want)
    plain = episode_task(make_task("plain"), 0, 1)
    made = _grids_made(BayesPolicy(seed=0, temper_flat=0.3, temper_refined=0.85), plain, 600, seed=1)
    assert len(made) >= 2 and all(g.temper == 0.3 for g in made)


def test_over_flat_ground_the_tempering_rises_as_beacons_are_lost():
    """temper_flat while every beacon is heard; with a share f heard, temper_flat / f ** the
    loss exponent, up to max(temper_flat_max, temper_flat), whatever the tempering over relief
    (``temper``); both grids of a search carry the same one."""
    from policies.api import SlotObservation

    plain = make_task("plain")

    def obs(i, heard):
        return SlotObservation(slot=i, t_s=2.0 * i, pos_enu_m=(40.0 * i, 0.0, 300.0), received=heard,
                               rssi_dbm=-110.0 if heard else float("nan"), snr_db=5.0 if heard else float("nan"),
                               prx_dbm=-110.0 if heard else float("nan"))

    def tempering(lost_every, **opts):
        pol = BayesPolicy(seed=0, **{"temper": 0.5, "temper_flat": 0.25, **opts})
        pol.reset(plain.context(simulation=True))
        _absorb_all(pol, [obs(i, i % lost_every != 0) if lost_every else obs(i, True) for i in range(1, 41)])
        assert pol.grid.temper == pol.coarse.temper
        return pol.grid.temper

    assert tempering(0) == 0.25
    assert tempering(10) == pytest.approx(0.25 / 0.9 ** 2)  # 36 of 40 heard
    assert tempering(2) == 0.5  # half heard: 0.25 / 0.25 = 1, held at temper_flat_max
    assert tempering(2, temper=0.9) == 0.5  # the tempering over relief is not the plain's cap
    assert tempering(2, temper_flat_max=0.7) == 0.7
    assert tempering(2, temper_flat=0.8, temper_flat_max=0.7) == 0.8  # never under temper_flat
    assert tempering(2, temper_flat_loss_exponent=0.0) == 0.25
    assert tempering(10, temper_flat_loss_exponent=1.0) == pytest.approx(0.25 / 0.9)
    canyon = BayesPolicy(seed=0, temper=0.5, temper_flat=0.25)
    canyon.reset(make_task("canyon").context(simulation=True))
    _absorb_all(canyon, [obs(i, i % 2 != 0) for i in range(1, 41)])
    assert canyon.grid.temper == 0.5


def test_the_straight_first_leg_is_off_over_relief_and_without_a_map_and_ends_at_the_fence():
    canyon = make_task("canyon")
    pol = BayesPolicy(seed=0)
    pol.reset(canyon.context(simulation=True))
    assert pol.first_leg_reports == 0
    plain = make_task("plain")
    pol.reset(dataclasses.replace(plain.context(simulation=True), terrain=None))
    assert pol.first_leg_reports == 0
    pol.reset(plain.context(simulation=True))
    assert pol.first_leg_reports > 50
    # heading straight out of the area from near its edge: the fence ends the leg
    from policies.api import SlotObservation

    edge = plain.fence_radius_m - 60.0
    def outward(post, here, *a, **k):
        pol.far_target = here + np.array([1000.0, 0.0])
        return np.array([1.0, 0.0])

    pol._info_heading = outward
    obs = [SlotObservation(slot=0, t_s=0.0, pos_enu_m=(edge, 0.0, 300.0), received=True, rssi_dbm=-110.0,
                           snr_db=5.0, prx_dbm=-110.0)]
    pol.act(obs)
    assert pol.first_leg_reports == 0


class _MapOnly:
    """A height map offering only the documented SearchContext.terrain interface (a DEM
    wrapper in the field): height_at and fresnel_nu, no prepared ray fan."""

    def __init__(self, terrain):
        self._t = terrain

    def height_at(self, east_m, north_m):
        return self._t.height_at(east_m, north_m)

    def fresnel_nu(self, *args, **kwargs):
        return self._t.fresnel_nu(*args, **kwargs)


def test_the_prepared_ray_fan_scores_like_the_general_map_interface():
    task = make_task("canyon")
    ctx = task.context(simulation=True)
    fast, plain = BayesPolicy(seed=0), BayesPolicy(seed=0)
    fast.reset(ctx)
    plain.reset(dataclasses.replace(ctx, terrain=_MapOnly(ctx.terrain)))
    assert fast.grid._fan is not None and plain.grid._fan is None
    rng = np.random.default_rng(3)
    pts = rng.uniform(-2500, 2500, (25, 2))
    prx = rng.uniform(-125.0, -95.0, 25)
    rec = rng.random(25) > 0.2
    # the two paths compute nu in different orders: a sample within rounding of the LoS edge
    # (|nu| ~ 1e-6) may get either verdict, and with 4 x 4 samples a cell a few of them; every
    # nu agrees, and the scores agree but for the cells holding such a sample (the canyon's
    # rough cells are sampled 4 x 4 at the default terrain_steep_m)
    g = fast.grid
    edge = np.zeros(g.e.size, dtype=bool)
    for pe, pn in pts:
        a, b = g._fan.nu(pe, pn, exact_clear=True), g._general_nu(g.tx_cells, pe, pn)
        np.testing.assert_allclose(np.minimum(a, 5.0), np.minimum(b, 5.0), atol=1e-3)
        edge |= np.bincount(g.sub_owner, weights=np.abs(b) < 1e-4, minlength=g.e.size) > 0
    assert edge.sum() <= 0.05 * g.e.size, edge.sum()  # 51 of 1681 cells here
    for pol in (fast, plain):
        pol.grid.absorb(pts[:, 0], pts[:, 1], prx, rec)
    np.testing.assert_allclose(fast.grid.score[..., ~edge], plain.grid.score[..., ~edge], rtol=1e-4, atol=1e-3)
    pf, pp = fast.grid.position_posterior()[~edge], plain.grid.position_posterior()[~edge]
    np.testing.assert_allclose(pf / pf.sum(), pp / pp.sum(), rtol=1e-4, atol=1e-6)  # (the scores agree to 1e-4)
    # the planner's predicted reports take the same path (hypotheses drawn from a posterior
    # repeat cells: each gets its own column)
    cells = np.arange(0, fast.grid.e.size, 37)
    cells = np.concatenate([cells, cells[::-3]])
    k = np.zeros(cells.size, dtype=int)
    mu_f, var_f = fast.grid.predictive_at(pts[:6], cells, k, k)
    mu_p, var_p = plain.grid.predictive_at(pts[:6], cells, k, k)
    np.testing.assert_allclose(mu_f, mu_p, atol=1e-3)
    np.testing.assert_allclose(var_f, var_p, rtol=1e-4)


def test_over_relief_a_coarse_cell_is_sampled_at_more_points_than_a_fine_one():
    """A 150 m cell of the canyon's whole-area grid holds floor, walls and rim: its LoS is
    sampled terrain_subcells_max x terrain_subcells_max times (every cell alike), so more of
    the cells the canyon floor runs through have a sample on the floor than with 2 x 2; a
    plain's cell once (at the defaults: none of its cells is steep)."""
    task = make_task("canyon")
    floor_cells = {}
    for kmax, sub in ((2, 75.0), (4, 37.5)):
        pol = BayesPolicy(seed=0, terrain_subcells_max=kmax, terrain_subcell_m=sub, terrain_steep_m=None)
        pol.reset(task.context(simulation=True))
        g = pol.coarse
        assert g.sub_k2 == kmax * kmax
        ground = g.tx_cells[:, 2].reshape(g.e.size, g.sub_k2)  # ground + 1 m at each sample
        floor_cells[kmax] = int((ground.min(axis=1) < 20.0).sum())
    assert floor_cells[4] > floor_cells[2] > 0, floor_cells
    plain = BayesPolicy(seed=0)
    plain.reset(make_task("plain").context(simulation=True))
    assert plain.coarse.sub_k2 == 1


def test_only_the_cells_the_canyon_runs_through_are_sampled_densely():
    """With terrain_steep_m a cell whose ground spans more than that (the canyon's walls) is
    sampled like terrain_steep_subcell_m / _max would sample every cell, the rest like the
    defaults: each cell's LoS fraction and knife-edge excess are then those of the uniform
    grid that samples it alike, the floor is found in about as many cells as with dense
    sampling everywhere, for a fraction of the rays."""
    task = make_task("canyon")
    ctx = task.context(simulation=True)
    grids = {}
    for name, opts in (("sparse", dict(terrain_steep_m=None)),
                       ("dense", dict(terrain_subcells_max=4, terrain_subcell_m=37.5, terrain_steep_m=None)),
                       ("mixed", dict(terrain_steep_m=20.0))):
        pol = BayesPolicy(seed=0, **opts)
        pol.reset(ctx)
        grids[name] = pol.coarse
    g = grids["mixed"]
    assert g.sub_k2 is None and grids["sparse"].sub_k2 == 4 and grids["dense"].sub_k2 == 16
    steep = g.cell_relief_m() > 20.0
    assert 0 < steep.sum() < 0.1 * g.e.size
    np.testing.assert_array_equal(g.sub_n, np.where(steep, 16, 4))
    assert np.all(np.diff(g.sub_owner) >= 0)  # each cell's samples together
    rng = np.random.default_rng(5)
    for pe, pn in rng.uniform(-2500, 2500, (6, 2)):
        ex, fr, _ = g._terrain_excess(pe, pn)
        for name, cells in (("dense", steep), ("sparse", ~steep)):
            ex_u, fr_u, _ = grids[name]._terrain_excess(pe, pn)
            np.testing.assert_allclose(fr[cells], fr_u[cells], atol=1e-12)
            np.testing.assert_allclose(ex[cells], ex_u[cells], rtol=1e-9, atol=1e-9)

    def floor_cells(grid):
        low = grid.tx_cells[:, 2] < 20.0  # ground + 1 m at each sample
        return int((np.bincount(grid.sub_owner, weights=low, minlength=grid.e.size) > 0).sum())
    assert floor_cells(g) >= floor_cells(grids["dense"]) - 2 and floor_cells(g) > floor_cells(grids["sparse"])
    assert len(g.tx_cells) < 1.25 * len(grids["sparse"].tx_cells) < 0.4 * len(grids["dense"].tx_cells)


def test_a_refined_grid_sure_of_a_place_where_looks_failed_is_dropped():
    """With looks judged, a refined grid holding more than looked_revert_mass where looks found
    nobody is a wrong lock (the place is never looked at again, and the search stalls): the
    whole-area grid takes over. Without look feedback a look teaches nothing, and nothing is
    dropped."""
    task = make_task("canyon")
    fake = type("E", (), {"east_m": 900.0, "north_m": 600.0, "radius95_m": 200.0})()
    outcome = {}
    for feedback, x in ((True, 0.5), (True, 0.0), (False, 0.5)):
        pol = BayesPolicy(seed=0, looked_revert_mass=x)
        pol.reset(dataclasses.replace(task.context(simulation=True), look_feedback=feedback))
        real_estimate = pol._estimate_on
        pol._estimate_on = lambda *_: fake
        assert pol._maybe_refine()
        pol._estimate_on = real_estimate
        fine, coarse = pol.grid, pol.coarse
        # the whole-area grid puts nearly all its mass inside the refined one ...
        coarse.log_miss[np.hypot(coarse.e - 900.0, coarse.n - 600.0) < 300.0] += 30.0
        # ... and the refined grid nearly all of it on one cell, where a look was made
        c = int(np.argmin(np.hypot(fine.e - 950.0, fine.n - 620.0)))
        fine.log_miss[c] += 60.0
        pol.looks.append((float(fine.e[c]), float(fine.n[c])))
        pol._maybe_revert()
        outcome[feedback, x] = (pol.grid is coarse, pol.reverts)
    assert outcome == {(True, 0.5): (True, 1), (True, 0.0): (False, 0), (False, 0.5): (False, 0)}


def test_the_first_reports_rays_are_traced_at_reset_and_score_alike():
    """reset works out the report expected from the start but its value, its rays among them
    (the first decision of a canyon search then skips them); a report from there, or within
    PREPARED_RAYS_M, scores as if worked out at its own place; one from elsewhere works out its
    own; what was prepared serves once, and only ahead of a grid's first report."""
    from policies import bayes_grid

    task = make_task("canyon")
    ctx = task.context(simulation=True)
    start = np.array(ctx.start_enu_m)
    prepared, cold = BayesPolicy(seed=0), BayesPolicy(seed=0)
    prepared.reset(ctx)
    cold.reset(ctx)
    cold.coarse._report_ready = None
    assert prepared.coarse._report_ready is not None
    calls = []
    fan = prepared.coarse._fan
    real_nu = fan.nu
    fan.nu = lambda *a, **k: calls.append(a) or real_nu(*a, **k)
    prepared.coarse.absorb_one(float(start[0]), float(start[1]), -112.0, True)
    assert calls == []  # the rays came from reset
    cold.coarse.absorb_one(float(start[0]), float(start[1]), -112.0, True)
    np.testing.assert_array_equal(prepared.coarse.score, cold.coarse.score)
    for name in ("m0", "mz", "p00", "p0z", "pzz"):  # the filter's state too
        np.testing.assert_array_equal(getattr(prepared.coarse, name), getattr(cold.coarse, name))
    assert prepared.coarse._report_ready is None
    prepared.coarse.absorb_one(float(start[0]) + 40.0, float(start[1]), -111.0, True)
    assert len(calls) == 1  # once used, a later report traces its own

    def fresh(prepared_rays=True):
        pol = BayesPolicy(seed=0)
        pol.reset(ctx)
        if not prepared_rays:
            pol.coarse._report_ready = None
        return pol

    # a few metres off the start: the start's rays, and a posterior as good as the exact one's
    off = 0.8 * bayes_grid.PREPARED_RAYS_M
    near, exact = fresh(), fresh(prepared_rays=False)
    calls.clear()
    near.coarse._fan.nu = lambda *a, **k: calls.append(a) or real_nu(*a, **k)
    for pol in (near, exact):
        pol.coarse.absorb_one(float(start[0]) + off, float(start[1]), -112.0, True)
    assert calls == []
    pn, pe = near.coarse.position_posterior(), exact.coarse.position_posterior()
    assert 0.5 * np.abs(pn - pe).sum() < 0.01  # total variation
    # farther off: its own rays, exactly as without preparing
    far, cold3 = fresh(), fresh(prepared_rays=False)
    for pol in (far, cold3):
        pol.coarse.absorb_one(float(start[0]) + 3.0 * bayes_grid.PREPARED_RAYS_M, float(start[1]), -112.0, True)
    np.testing.assert_array_equal(far.coarse.score, cold3.coarse.score)
    np.testing.assert_array_equal(far.coarse.m0, cold3.coarse.m0)
    with pytest.raises(ValueError, match="first report"):
        far.coarse.prepare_report(float(start[0]), float(start[1]))


def test_a_refined_grid_too_fine_for_more_samples_skips_the_relief_probes(monkeypatch):
    """With terrain_steep_m, a grid whose cells are too small for more LoS samples than the
    rest (at the defaults 33-50 m, 2 x 2 either way, or under 30 m) is sampled alike without
    probing each cell's relief (40,000 height lookups for a 25 x 25 refined grid); a coarser
    one still probes."""
    from policies.bayes_grid import LikelihoodGrid

    task = make_task("canyon")
    pol = BayesPolicy(seed=0)
    pol.reset(task.context(simulation=True))
    probed = []
    real = LikelihoodGrid.cell_relief_m
    monkeypatch.setattr(LikelihoodGrid, "cell_relief_m", lambda self, *a: probed.append(self.cell_m) or real(self, *a))
    fine = pol._make_grid((0.0, 0.0), 500.0, 40.0)
    assert probed == [] and fine.sub_k2 == 1
    uniform = BayesPolicy(seed=0, terrain_steep_m=None)
    uniform.reset(task.context(simulation=True))
    np.testing.assert_array_equal(fine.tx_cells, uniform._make_grid((0.0, 0.0), 500.0, 40.0).tx_cells)
    coarse = pol._make_grid((0.0, 0.0), 800.0, 70.0)
    assert probed == [70.0] and coarse.sub_k2 is None
