"""bayes with a height map (SearchContext.terrain) and with or without look feedback."""

from __future__ import annotations

import dataclasses

import numpy as np

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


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
    # measured: 3 of 4 within 150 slots with the map (79, 53, -, 126), none without it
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
