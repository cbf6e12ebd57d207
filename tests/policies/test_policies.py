"""The non-learned policies: oracle, greedy (the paper's phases), bayes (our localiser)."""

from __future__ import annotations

import math

import numpy as np
import pytest

import policies
from policies.api import Move, SearchContext, SlotObservation
from policies.bayes import BayesPolicy
from policies.greedy import GreedyPolicy
from policies.oracle import OracleUnavailable
from policies.rollout import run_episode
from policies.tasks import make_task


def test_registry_lists_and_builds_the_builtin_policies():
    assert {"oracle", "greedy", "bayes"} <= set(policies.available())
    for name in ("oracle", "greedy", "bayes"):
        assert policies.make(name).name == name
    with pytest.raises(policies.PolicyUnavailable, match="unknown policy 'nope'"):
        policies.make("nope")


@pytest.mark.parametrize("distance_m", [1000.0, 2210.0, 6000.0])
def test_oracle_reaches_the_person_in_ceil_d_over_v_tau_slots(distance_m):
    task = make_task("plain", person_en_m=(0.6 * distance_m, -0.8 * distance_m), start_en_m=(0.0, 0.0))
    res = run_episode(policies.make("oracle"), task, seed=0)
    assert res.found
    ideal = math.ceil(distance_m / (task.speed_m_s * task.slot_s))
    assert abs(res.slots - ideal) <= 1  # the hover slot vs the last partial step
    assert res.slots == task.oracle_slots
    assert res.distance_m[-1] <= task.found_radius_m


def test_oracle_refuses_outside_simulation():
    oracle = policies.make("oracle")
    with pytest.raises(OracleUnavailable, match="outside simulation"):
        oracle.reset(SearchContext(simulation=False, truth_en_m=(1.0, 2.0)))
    with pytest.raises(OracleUnavailable, match="truth_en_m"):
        oracle.reset(SearchContext(simulation=True))


def _obs(slot: int, pos, prx: float) -> SlotObservation:
    return SlotObservation(slot=slot, t_s=2.0 * slot, pos_enu_m=(pos[0], pos[1], 300.0), received=True,
                           prx_dbm=prx, rssi_dbm=prx, snr_db=10.0)


def _drive_greedy(power_of, n_slots: int, seed: int, p_sense: float = 0.1):
    """Run greedy against a synthetic world where P_rx depends on the position only."""
    ctx = SearchContext(simulation=True)
    pol = GreedyPolicy(seed=seed, p_sense=p_sense, target_dbm=1e9)
    pol.reset(ctx, seed=seed)
    pos = np.zeros(2)
    hist = [_obs(0, pos, power_of(pos))]
    moves, powers = [], []
    for slot in range(1, n_slots + 1):
        cmd = pol.act(hist)
        moves.append(cmd.move)
        pos = pos + np.asarray(cmd.vel_en_m_s) * ctx.slot_s
        hist.append(_obs(slot, pos, power_of(pos)))
        powers.append(hist[-1].prx_dbm)
    return moves, pol.phase_log, powers


SENSE = [int(m) for m in (Move.N, Move.E, Move.S, Move.W) for _ in range(3)]


def test_greedy_follows_the_papers_sense_and_action_phases():
    # a peak to the north-west: the best leg changes as the drone gets there
    def power_of(p):
        return -60.0 - 0.02 * math.hypot(p[0] + 600.0, p[1] - 900.0)

    moves, phases, powers = _drive_greedy(power_of, 500, seed=3)
    assert moves[:12] == SENSE  # the first decision is always a sense phase
    i, starts, actions, best = 0, 0, 0, None
    seen_best = set()
    while i < len(moves):
        if phases[i] == "sense":
            assert moves[i:i + 12] == SENSE[: len(moves) - i]
            legs = [np.mean(powers[i + 3 * k:i + 3 * k + 3]) for k in range(4)]
            best = SENSE[3 * int(np.argmax(legs))]
            seen_best.add(best)
            starts += 1
            i += 12
        else:
            assert phases[i] == "action" and moves[i] == best
            actions += 1
            i += 1
    frac = starts / (starts + actions)
    assert 0.03 < frac < 0.2, f"sense phases started at {frac:.2f} of decisions, expected ~0.1"
    assert len(seen_best) >= 2  # the action direction followed the sense phases, not a constant


def test_greedy_is_deterministic_under_a_seed_and_differs_across_seeds():
    def power_of(p):
        return -90.0 - 0.02 * p[1]

    a, _, _ = _drive_greedy(power_of, 200, seed=1)
    b, _, _ = _drive_greedy(power_of, 200, seed=1)
    c, _, _ = _drive_greedy(power_of, 200, seed=2)
    assert a == b and a != c
    assert int(Move.S) in a[12:]  # power grows southwards: action moves go S


def test_greedy_declares_found_above_its_target_and_backs_off_after_a_failed_look():
    ctx = SearchContext(simulation=True)
    pol = GreedyPolicy(seed=0, target_dbm=-70.0, cooldown_slots=5)
    pol.reset(ctx)
    hist = [_obs(0, (0.0, 0.0), -60.0)]
    cmds = []
    for slot in range(1, 30):
        cmds.append(pol.act(hist))
        hist.append(_obs(slot, (0.0, 0.0), -60.0))
    found = [i for i, c in enumerate(cmds) if c.found]
    assert found and found[0] >= 12  # never inside the first sense phase
    assert all(b - a >= 5 for a, b in zip(found, found[1:], strict=False))


def _noiseless_history(person, p0_dbm, n_exp, path):
    hist = []
    for t, p in enumerate(path):
        d = math.sqrt((p[0] - person[0]) ** 2 + (p[1] - person[1]) ** 2 + 300.0 ** 2)
        hist.append(_obs(t, p, p0_dbm - 10.0 * n_exp * math.log10(d)))
    return hist


def test_bayes_localises_within_one_grid_cell_on_a_noiseless_channel():
    ctx = SearchContext(simulation=True, fence_radius_m=3000.0, radio={"tx_power_dbm": 14.0, "freq_mhz": 433.0})
    pol = BayesPolicy(seed=0, look_threshold=2.0)  # never look: keep collecting
    pol.reset(ctx)
    from policies.greedy import free_space_dbm

    p0 = free_space_dbm(ctx, 1.0)
    person = (850.0, -420.0)
    # a lawnmower over the area: the path alone, not the policy's commands, feeds the filter
    path = [(x, y) for y in np.arange(-1500.0, 1501.0, 500.0) for x in np.arange(-1500.0, 1501.0, 80.0)]
    hist = _noiseless_history(person, p0, pol.params.grid.exponents[1], path)
    for k in range(1, len(hist) + 1):
        pol.act(hist[:k])
        pol.looking = False
    for _ in range(60):  # let a refined grid catch up on the stored reports
        pol.act(hist)
        pol.looking = False
    est = pol.estimate()
    err = math.dist((est.east_m, est.north_m), person)
    assert err <= pol.grid.cell_m, f"error {err:.1f} m with {pol.grid.cell_m:.1f} m cells"
    assert pol.grid.cell_m < 100.0  # the grid was refined below the coarse resolution


def test_bayes_marks_a_failed_look_and_moves_on():
    ctx = SearchContext(simulation=True, fence_radius_m=2000.0, look_feedback=True)  # looks are judged
    pol = BayesPolicy(seed=0)
    pol.reset(ctx)
    hist = [_obs(0, (0.0, 0.0), -80.0)]
    pol.act(hist)
    pol.looking = True  # as if the last command had been a look here
    before = pol.grid.log_miss.copy()
    pol.act(hist + [_obs(1, (0.0, 0.0), -80.0)])
    changed = np.flatnonzero(pol.grid.log_miss != before)
    assert changed.size > 0
    assert np.all(np.hypot(pol.grid.e[changed], pol.grid.n[changed]) <= ctx.found_radius_m + pol.grid.cell_m)
    assert pol.grid.log_miss.min() < 0.0


@pytest.mark.parametrize("name", ["oracle", "greedy", "bayes"])
def test_one_episode_of_every_builtin_policy_is_seeded(name):
    task = make_task("canyon", shadow_seed=5)
    a = run_episode(policies.make(name), task, seed=7, start_mode="bearing", max_slots=80)
    b = run_episode(policies.make(name), task, seed=7, start_mode="bearing", max_slots=80)
    assert np.array_equal(a.pos_en_m, b.pos_en_m) and a.slots == b.slots
    assert a.pos_en_m.shape[0] == a.prx_dbm.shape[0] == a.distance_m.shape[0]
    assert np.all(np.hypot(*np.diff(a.pos_en_m, axis=0).T) <= task.step_m + 1e-6)
    if name == "oracle":
        assert a.found and a.slots == task.oracle_slots
    if name == "bayes":
        est = policies.make(name)
        assert est.estimate() is None
        assert math.isfinite(a.estimate_error_m) and a.estimate_radius95_m > 0


def test_bayes_estimate_is_the_look_point_while_it_declares_found():
    ctx = SearchContext(simulation=True, fence_radius_m=2000.0, radio={"tx_power_dbm": 14.0, "freq_mhz": 433.0})
    pol = BayesPolicy(seed=0)
    pol.reset(ctx)
    from policies.greedy import free_space_dbm

    person = (300.0, 200.0)
    p0 = free_space_dbm(ctx, 1.0)
    pos = np.zeros(2)
    hist = _noiseless_history(person, p0, 2.25, [tuple(pos)])
    for _ in range(400):
        cmd = pol.act(hist)
        if cmd.found:
            est = pol.estimate()
            assert (est.east_m, est.north_m) == pytest.approx(tuple(pos))
            assert math.hypot(*cmd.vel_en_m_s) == 0.0
            return
        pos = pos + np.asarray(cmd.vel_en_m_s) * ctx.slot_s
        hist = hist + _noiseless_history(person, p0, 2.25, [tuple(pos)])
    pytest.fail("bayes never declared found in 400 slots of a noiseless world")


def test_the_planners_cell_draws_follow_the_posterior_and_match_rng_choice():
    from policies.bayes_far import _cdf, _draw

    rng = np.random.default_rng(3)
    p = rng.random(400) ** 6
    p[::7] = 0.0  # cells outside the area carry no mass
    p /= p.sum()
    cdf = _cdf(p)
    # the same stream as Generator.choice(n, p=p): one uniform per draw
    a, b = np.random.default_rng(11), np.random.default_rng(11)
    assert [_draw(cdf, a) for _ in range(50)] == [int(b.choice(p.size, p=p)) for _ in range(50)]
    draws = np.array([_draw(cdf, rng) for _ in range(40000)])
    assert not np.isin(draws, np.flatnonzero(p == 0.0)).any()
    counts = np.bincount(draws, minlength=p.size)
    top = np.argsort(p)[::-1][:20]  # the likeliest cells, drawn hundreds of times each
    assert np.allclose(counts[top] / draws.size, p[top], rtol=0.15)
