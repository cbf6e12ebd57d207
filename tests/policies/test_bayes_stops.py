"""bayes plans its stops with the vehicle's response (``SearchContext.vehicle``): its model is
the SITL vehicle's velocity loop, a look is judged where the vehicle will stop, and without
the vehicle facts (the ideal move) nothing changes."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.bayes_stops import VehicleModel
from policies.evaluation import episode_task
from policies.rollout import _Multicopter, run_episode
from policies.tasks import make_task
from sitl.world import kinematics as kin


def test_the_model_flies_like_the_sitl_vehicle():
    model = VehicleModel(_Multicopter.facts(), slot_s=2.0)
    p = kin.MulticopterParams()
    rng = np.random.default_rng(1)
    for _ in range(5):
        v0, cmd = rng.uniform(-20, 20, 2), rng.uniform(-14, 14, 2)
        state = kin.MulticopterState(np.array([[0.0, 0.0, 300.0]]), np.array([[v0[0], v0[1], 0.0]]),
                                     np.array([1e6]), np.array([1e6]))
        for _ in range(40):
            state = kin.step(state, cmd, 0.05, p, alt_sp_m=300.0)
        d, v = model.fly(v0, cmd, 2.0)
        np.testing.assert_allclose(d, state.pos_enu_m[0, :2], atol=1e-6)
        np.testing.assert_allclose(v, state.vel_enu_m_s[0, :2], atol=1e-6)


def test_the_closed_form_flies_the_steps_of_the_velocity_loop():
    model = VehicleModel(_Multicopter.facts(), slot_s=2.0)
    p = kin.MulticopterParams()
    rng = np.random.default_rng(3)
    # the saturation boundary exactly on a step (20 m/s from a hover: 70 saturated steps),
    # a reversal, no error at all, an error below the limit, and random cases (commands within
    # the SITL's 20 m/s speed limit, which the model does not apply)
    cases = [([0.0, 0.0], [20.0, 0.0]), ([20.0, 0.0], [-20.0, 0.0]), ([5.0, 5.0], [5.0, 5.0]),
             ([2.0, 0.0], [0.0, 0.0])]
    cases += [(rng.uniform(-22, 22, 2) * rng.choice([1.0, 0.1]), rng.uniform(-14, 14, 2)) for _ in range(300)]
    v0 = np.array([c[0] for c in cases])
    cmd = np.array([c[1] for c in cases])
    for t_s in (0.05, 1.0, 2.0, 4.0):
        # every case at once through the SITL vehicle's own steps, the reference
        state = kin.MulticopterState(np.column_stack([np.zeros((len(cases), 2)), np.full(len(cases), 300.0)]),
                                     np.column_stack([v0, np.zeros(len(cases))]),
                                     np.full(len(cases), 1e6), np.full(len(cases), 1e6))
        for _ in range(int(round(t_s / kin.STEP_S))):
            state = kin.step(state, cmd, kin.STEP_S, p, alt_sp_m=300.0)
        for i in range(len(cases)):
            d, v = model.fly(v0[i], cmd[i], t_s)
            np.testing.assert_allclose(d, state.pos_enu_m[i, :2], rtol=0, atol=1e-9)
            np.testing.assert_allclose(v, state.vel_enu_m_s[i, :2], rtol=0, atol=1e-9)


def test_a_vehicle_flying_on_at_the_braking_speed_is_not_faster_than_it():
    # commanded 10 m/s (the braking speed at 20 m/s cruise) slot after slot, the model's
    # velocity is 10 m/s to within rounding, on either side of it; a look from there needs no
    # braking slot, whichever side the rounding fell on
    model = VehicleModel(_Multicopter.facts(), slot_s=2.0)
    cmd = np.array([9.672637899844073, -2.537730493669509])  # |cmd| = 10 m/s, a bearing of a search
    model.advance(cmd * 2.0, slots=3)
    model.advance(cmd, slots=6)
    assert math.hypot(*model.vel) == pytest.approx(10.0, abs=1e-9)
    for vel in (model.vel, cmd * (1.0 - 1e-12), cmd * (1.0 + 1e-12)):
        model.vel = vel
        assert not model.faster_than(10.0)
        one_slot = model.fly(model.vel, np.zeros(2), 2.0)[0]
        np.testing.assert_array_equal(model.hover_end(10.0), one_slot)
    model.vel = cmd * 1.001  # 1 cm/s over it: faster, a braking slot first
    assert model.faster_than(10.0)
    np.testing.assert_array_equal(model.hover_end(10.0), model.fly(model.vel, np.zeros(2), 4.0)[0])


def test_a_look_from_cruise_is_judged_about_40_m_ahead_and_the_ideal_move_stops_at_once():
    model = VehicleModel(_Multicopter.facts(), slot_s=2.0)
    model.advance(np.array([20.0, 0.0]), slots=3)
    assert model.vel[0] == pytest.approx(20.0, abs=0.1)
    end = model.hover_end(brake_speed_m_s=10.0)  # a braking slot, then the look
    assert 35.0 < end[0] < 45.0 and abs(end[1]) < 1e-9
    ideal = VehicleModel({}, slot_s=2.0)
    ideal.advance(np.array([20.0, 0.0]))
    assert ideal.ideal and np.array_equal(ideal.vel, [20.0, 0.0])
    assert np.array_equal(ideal.hover_end(10.0), [0.0, 0.0])


def _brakes(policy: BayesPolicy) -> tuple[np.ndarray, list[int]]:
    """A canyon search with the ideal move: its path and the slots bayes spent braking."""
    brakes: list[int] = []
    orig = policy.act

    def act(history):
        cmd = orig(history)
        if cmd.info.get("brake"):
            brakes.append(len(history))
        return cmd

    policy.act = act
    task = episode_task(make_task("canyon"), 0, 7)
    res = run_episode(policy, task, seed=7, start_mode="bearing", max_slots=200)
    return res.pos_en_m, brakes


def test_the_ideal_move_stated_needs_no_braking_slot_before_a_look():
    # the evaluation states its move (accel_m_s2 = inf): a hover stops at once, so a look from
    # cruise is made at once; without plan_stops the policy brakes first as for an unknown vehicle
    planned, none = _brakes(BayesPolicy(seed=0))
    unplanned, brakes = _brakes(BayesPolicy(seed=0, plan_stops=False))
    assert none == [] and brakes  # search 7 makes looks from cruise
    first = brakes[0]
    np.testing.assert_array_equal(planned[:first], unplanned[:first])  # the same until the first brake
    ctx = make_task("canyon").context()
    assert not VehicleModel(ctx.vehicle, 2.0).instant  # an empty context: a response not known
    assert VehicleModel({"accel_m_s2": math.inf}, 2.0).instant


def _looks(plan_stops: bool) -> list[float]:
    """Distance from each look bayes declares to where the vehicle is when it is judged
    (the end of the look slot), in a canyon search flown with the SITL's kinematics."""
    task = episode_task(make_task("canyon"), 0, 2)
    # (the search of the eighteenth round, with its uniform prior, its reports scored at P_rx and
    # the flight altitude above every cell, 24 samples a ray and a cell's LoS share drawn afresh
    # at every report, and one tempering throughout: with the low-ground prior the search without
    # the plan ends in a braking hover over the person before any look is declared)
    pol = BayesPolicy(seed=0, plan_stops=plan_stops, low_ground_prior=0.0, low_snr_signal=False,
                      node_height_from_map=False, terrain_samples=24, los_point_renew=1.0, temper_adaptive=None)
    declared, judged = [], []
    orig = pol.act

    def act(history):
        if len(judged) < len(declared):
            judged.append(history[-1].pos_enu_m[:2])
        cmd = orig(history)
        if cmd.found:
            declared.append(pol.estimate())
        return cmd

    pol.act = act
    res = run_episode(pol, task, seed=2, start_mode="bearing", dynamics="multicopter")
    assert res.found
    if len(judged) < len(declared):
        judged.append(tuple(res.pos_en_m[-1]))
    return [math.dist((e.east_m, e.north_m), at) for e, at in zip(declared, judged, strict=True)]


def test_with_the_vehicle_facts_a_look_is_declared_where_the_vehicle_stops():
    planned, unplanned = _looks(True), _looks(False)
    assert planned and max(planned) < 1.0
    # without the plan the look point is where the vehicle was, and it drifts on from there
    assert unplanned and max(unplanned) > 4.0
