"""bayes's ``background()``: the whole-area grid's update (under a refined grid, and in the
far field where the whole-area grid decides from the slot before), the refined grid it
would build and the far field's info legs it would choose among are off the critical path,
and the decisions are the same whether anybody calls it or not."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
from bayes_testlib import PICKED

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


class _InTheBackground(BayesPolicy):
    """Calls background() from another thread after each act(), as the companion does once
    the setpoint is out, and records how far behind the whole-area grid was at each act."""

    def __init__(self, **kw):
        super().__init__(**kw)
        self.lag: list[int] = []
        self.built_in_act = 0
        """refined grids built inside act() rather than prepared by background() (from the
        whole-area grid, or from a refined one: ``refine_replay``, a replay of the history)"""
        self.from_fine = 0
        """refined grids built from a refined grid"""
        self.legs_in_act: list[int] = []
        """slots whose info legs were scored inside act() (the whole-area grid deciding)"""
        self.legs_ahead = 0
        """info legs scored by background() for the next act"""
        self._in_act = False
        self._thread: threading.Thread | None = None

    def _refine_candidate(self, post):
        g = super()._refine_candidate(post)
        self.built_in_act += int(g is not None and self._in_act)
        self.from_fine += int(g is not None and self.grid is not self.coarse)
        return g

    def _best_leg(self, post, here, rng):
        if self._in_act and self.grid is self.coarse:
            self.legs_in_act.append(len(self.hist_e) - 1)
        self.legs_ahead += int(not self._in_act)
        return super()._best_leg(post, here, rng)

    def act(self, history):
        if self._thread is not None:
            self._thread.join()
        self._in_act = True
        cmd = super().act(history)
        self._in_act = False
        self.lag.append(len(self.hist_e) - self.coarse.replayed)
        self._thread = threading.Thread(target=self.background)
        self._thread.start()
        return cmd


def test_background_changes_no_decision_and_leaves_the_whole_area_grid_a_slot_behind():
    # (a search, at the defaults, whose refined grids refine again: search 1 until the
    # thirty-seventh round's point posterior)
    task = episode_task(make_task("canyon"), 0, 4)
    plain, bg = BayesPolicy(seed=0), _InTheBackground(seed=0)
    a = run_episode(plain, task, seed=4, start_mode="bearing", max_slots=120)
    b = run_episode(bg, task, seed=4, start_mode="bearing", max_slots=120)
    bg._thread.join()
    np.testing.assert_array_equal(a.pos_en_m, b.pos_en_m)
    assert (a.found, a.slots) == (b.found, b.slots)
    lag = np.array(bg.lag)
    # the whole-area grid had every report but the slot's own at each decision after the
    # first (the far field decides from the slot before; a refined grid takes the report at
    # once); background() then caught it up
    assert (lag[1:] == 1).all() and lag[0] == 0, lag
    assert bg.grid is not bg.coarse  # a refined grid was flown: the canyon search narrows
    assert bg.built_in_act == 0  # ... prepared by background() from the same posterior
    assert bg.from_fine >= 1  # (a refined grid's own refinement among them)
    # the far field's legs: scored ahead by background(); act scored only the first slot's
    # (nothing to score them from before the first report)
    assert bg.legs_in_act == [0] and bg.legs_ahead >= 3, (bg.legs_in_act, bg.legs_ahead)
    assert not bg._coarse_pending


def test_after_a_failed_look_the_refined_grid_is_still_prepared_in_the_background():
    """A look changes what the next refinement starts from (the miss): background() counts
    the look the last command declared before preparing it, so the grid the slot after a
    failed look refines to (a replay of the history, tens of milliseconds) is not built in
    act, and the search is the same as without background()."""
    task = episode_task(make_task("canyon"), 0, 32)
    # (the far field's weight of a step closed, the cells' LoS samples and the policy's stream,
    # the world's seed, as when this search was picked for its failed looks and refinements;
    # the mechanism does not depend on them)
    picked = dict(info_progress=0.02, **PICKED)
    plain, bg = BayesPolicy(seed=0, **picked), _InTheBackground(seed=0, **picked)
    kw = dict(seed=32, policy_seed=32, start_mode="scenario", dynamics="multicopter")
    a = run_episode(plain, task, **kw)
    b = run_episode(bg, task, **kw)
    bg._thread.join()
    np.testing.assert_array_equal(a.pos_en_m, b.pos_en_m)
    assert plain.looks == bg.looks and len(bg.looks) >= 2  # failed looks were made
    assert bg.from_fine >= 2 and bg.built_in_act == 0, (bg.from_fine, bg.built_in_act)


def test_in_the_far_field_the_slots_own_report_does_not_change_its_command():
    """far_from_slot_before: while the whole-area grid decides in the far field, the heading
    comes from the posterior as of the slot before; off, the same report changes it."""
    task = episode_task(make_task("canyon"), 0, 1)
    flown = BayesPolicy(seed=0, **PICKED)
    seen: list[list] = []
    orig = flown.act
    flown.act = lambda history: (seen.append(list(history)), orig(history))[1]
    run_episode(flown, task, seed=1, start_mode="bearing", max_slots=12)
    history = seen[-1]
    assert flown.grid is flown.coarse and flown._estimate_at(None, None).radius95_m > flown.params.near_field_m
    commands = {}
    for option in (True, False):
        for shift in (0.0, 25.0):
            pol = BayesPolicy(seed=0, far_from_slot_before=option, info_replan_slots=1, **PICKED)
            pol.reset(flown.ctx, seed=0)
            for k in range(1, len(history)):
                pol.act(history[:k])
            last = dataclasses.replace(history[-1], prx_dbm=history[-1].prx_dbm + shift)
            commands[option, shift] = pol.act([*history[:-1], last]).vel_en_m_s
            assert pol.coarse.replayed == len(history) - (1 if option else 0)
    assert commands[True, 0.0] == commands[True, 25.0]
    assert commands[False, 0.0] != commands[False, 25.0]


def test_without_background_the_next_act_catches_the_whole_area_grid_up_first():
    pol = BayesPolicy(seed=0)
    task = episode_task(make_task("canyon"), 0, 1)
    res = run_episode(pol, task, seed=1, start_mode="bearing", max_slots=120)
    assert pol.grid is not pol.coarse  # still under a refined grid when the search ended
    assert len(pol._coarse_pending) == 1 and pol.coarse.replayed == pol.grid.replayed - 1, res.slots
    pol.background()
    assert not pol._coarse_pending
    assert pol.coarse.replayed == len(pol.hist_e)
