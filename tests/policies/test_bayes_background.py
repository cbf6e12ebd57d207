"""bayes's ``background()``: the whole-area grid's update under a refined grid is off the
critical path, and the decisions are the same whether anybody calls it or not."""

from __future__ import annotations

import threading

import numpy as np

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
        self._thread: threading.Thread | None = None

    def act(self, history):
        if self._thread is not None:
            self._thread.join()
        cmd = super().act(history)
        self.lag.append(self.grid.replayed - self.coarse.replayed)
        self._thread = threading.Thread(target=self.background)
        self._thread.start()
        return cmd


def test_background_changes_no_decision_and_leaves_the_whole_area_grid_a_slot_behind():
    task = episode_task(make_task("canyon"), 0, 1)
    plain, bg = BayesPolicy(seed=0), _InTheBackground(seed=0)
    a = run_episode(plain, task, seed=1, start_mode="bearing", max_slots=120)
    b = run_episode(bg, task, seed=1, start_mode="bearing", max_slots=120)
    bg._thread.join()
    np.testing.assert_array_equal(a.pos_en_m, b.pos_en_m)
    assert (a.found, a.slots) == (b.found, b.slots)
    lag = np.array(bg.lag)
    # a refined grid was flown (the canyon search narrows), and under it the whole-area grid
    # had every report but the slot's own at each decision; background() then caught it up
    assert (lag > 0).sum() >= 5, lag
    assert set(lag.tolist()) <= {0, 1} or bg.reverts > 0, lag
    assert not bg._coarse_pending


def test_without_background_the_next_act_catches_the_whole_area_grid_up_first():
    pol = BayesPolicy(seed=0)
    task = episode_task(make_task("canyon"), 0, 1)
    res = run_episode(pol, task, seed=1, start_mode="bearing", max_slots=120)
    assert pol.grid is not pol.coarse  # still under a refined grid when the search ended
    assert len(pol._coarse_pending) == 1 and pol.coarse.replayed == pol.grid.replayed - 1, res.slots
    pol.background()
    assert not pol._coarse_pending
    assert pol.coarse.replayed == len(pol.hist_e)
