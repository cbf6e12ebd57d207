"""bayes with the beacon's dropout rate weighed by the reports (``loss_eps_alternatives``):
a beacon lost far more often than ``loss_eps`` says is read as a dropout, not as a person
out of range; with every beacon heard the rates change nothing."""

from __future__ import annotations

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.bayes_params import BayesParams
from policies.rollout import _obs
from policies.tasks import make_task

ALTS = {}  # the defaults: loss_eps_alternatives (0.6, 0.9), prior share 0.01
FIXED = {"loss_eps_alternatives": ()}


def _reports(task, slots: int, seed: int):
    """A drone flying a 600 m square around a point 500 m from the person, as the world
    reports it (``task``'s own beacon loss)."""
    rng = np.random.default_rng(seed)
    px, py = task.person_en_m
    corner = np.array([px + 500.0, py - 300.0])
    legs = [np.array(v) for v in ((0.0, 40.0), (-40.0, 0.0), (0.0, -40.0), (40.0, 0.0))]
    pos, out = corner.copy(), []
    for i in range(slots):
        out.append(_obs(i, task, pos, task.observe(pos[None], rng), 4))
        pos = pos + legs[(i // 15) % 4]
    return out


def _posterior(task, observations, **opts):
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(task.context(simulation=True))
    arrays = pol._record(observations)
    pol._set_tempers()
    pol._absorb(arrays)
    post = pol.grid.position_posterior()
    return pol.grid, post


def _mass_near(grid, post, at, radius_m):
    return float(post[np.hypot(grid.e - at[0], grid.n - at[1]) <= radius_m].sum())


def test_a_beacon_mostly_lost_is_read_as_dropouts_not_as_a_person_out_of_range():
    task = make_task("canyon", loss_probability=0.9)
    obs = _reports(task, 120, seed=4)
    assert 6 <= sum(o.received for o in obs) <= 20
    grid, post = _posterior(task, obs, **ALTS)
    rates, weight = grid.loss_rate_posterior(post)
    assert rates.tolist() == [0.2, 0.6, 0.9]
    assert weight.sum() == pytest.approx(1.0)
    assert weight[2] > 0.9  # the reports say 0.9, against a prior of 0.005
    fixed_grid, fixed = _posterior(task, obs, **FIXED)  # loss_eps 0.2 alone
    assert fixed_grid.loss_rate_posterior(fixed)[1].tolist() == [1.0]
    # in the canyon a cell past the walls predicts a beacon under the floor: with 0.2 alone the
    # hundred dropouts put the person there (in this search none of the mass within 300 m)
    near, near_fixed = (_mass_near(g, p, task.person_en_m, 300.0) for g, p in ((grid, post), (fixed_grid, fixed)))
    assert near > 0.8 and near_fixed < 0.1, (near, near_fixed)


def test_with_every_beacon_heard_the_rates_weighed_change_nothing():
    task = make_task("plain", loss_probability=0.0)
    obs = _reports(task, 40, seed=5)
    assert all(o.received for o in obs)
    grid, post = _posterior(task, obs, **ALTS)
    _, fixed = _posterior(task, obs, **FIXED)
    np.testing.assert_array_equal(post, fixed)  # (no beacon lost: no term for the rates at all)
    assert grid.loss_rate_posterior(post)[1][0] > 0.999


def test_a_refined_grid_inherits_the_rates_terms():
    task = make_task("canyon", loss_probability=0.9)
    obs = _reports(task, 60, seed=6)
    grid, post = _posterior(task, obs, **ALTS)
    fine = grid.__class__.__new__(grid.__class__)
    fine.__dict__.update(grid.__dict__)  # the same cells: inherit must reproduce the state
    fine.inherit(grid)
    np.testing.assert_allclose(fine.score, grid.score, rtol=0, atol=1e-4)  # (the lerp at the cells themselves)
    np.testing.assert_allclose(fine.loss_rate_posterior(post)[1], grid.loss_rate_posterior(post)[1], atol=1e-6)


@pytest.mark.parametrize("bad", [{"loss_eps_alternatives": (0.2,)}, {"loss_eps_alternatives": (1.0,)},
                                 {"loss_eps_alternatives": [0.5]}, {"loss_eps_alternatives": ("0.5",)},
                                 {"loss_eps_alternatives_prior": 0.0}, {"loss_eps_alternatives_prior": 1.0}])
def test_a_bad_dropout_option_names_its_key(bad):
    with pytest.raises(ValueError, match="loss_eps_alternatives"):
        BayesParams(**bad)
