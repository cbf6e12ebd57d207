"""``lost_censored_update``: a lost beacon moves each hypothesis's [P0, shadowing] state as a
report under the demodulation floor would (mixed with a dropout), not only its score. Off by
default: measured null in the canyon (with and without 30 % lost) and in the valley (round 32)."""

from __future__ import annotations

import numpy as np

from policies.bayes import BayesPolicy
from policies.tasks import make_task


def _grid(**opts):
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(make_task("canyon").context(simulation=True))
    return pol._make_grid(make_task("canyon").person_en_m, 3000.0, 150.0)


def _after_a_loss(**opts):
    g = _grid(**opts)
    g.absorb_one(0.0, 0.0, -110.0, True)
    under = g._report_terms(40.0, 0.0)[-2]  # each hypothesis's chance the power is under the floor
    before = g.mz.copy(), g.m0.copy()
    g.absorb_one(40.0, 0.0, 0.0, False)
    return g, before, under


def test_off_a_loss_changes_only_the_scores():
    g, (mz, m0), _ = _after_a_loss()
    rho = np.exp(-40.0 / g.p.decorrelation_m)
    np.testing.assert_allclose(g.mz, rho * mz)  # carried along the path, nothing learnt
    np.testing.assert_array_equal(g.m0, m0)


def test_on_a_loss_pulls_the_state_down_where_the_power_was_near_the_floor():
    on, _, under = _after_a_loss(lost_censored_update=True)
    off, _, _ = _after_a_loss()
    near_floor = (under > 0.3) & (under < 0.9)  # a loss there says the shadowing was low
    strong = under < 1e-4  # a loss there is a dropout
    assert near_floor.sum() > 10 and strong.sum() > 10
    # the power each hypothesis expects of the next report (NLoS: most of the near-floor mass)
    sig = off._report_terms(80.0, 0.0)[4][1]
    drop = (off.m0 + sig * off.mz) - (on.m0 + sig * on.mz)
    assert np.all(drop[near_floor] > 0.0) and np.median(drop[near_floor]) > 0.2
    assert np.all(np.abs(drop[strong]) < 0.01)
    assert np.all(on.pzz <= off.pzz + 1e-12) and np.all(on.pzz > 0.0)
