"""The policy's random stream in ``run_episode`` is its own, not a copy of the world's.

The world's generator is ``seeding.np_random(seed)``; a policy reset with that same integer
would draw the very numbers the world draws (its first would be the start bearing's)."""

import math

import numpy as np

from policies.api import Command
from policies.rollout import policy_seed_for, run_episode
from policies.tasks import make_task


class _Draws:
    """Hovers; records the seed it was reset with and the first uniform its generator gives."""

    name = "draws"

    def reset(self, ctx, seed=None):
        self.seed = seed
        self.first = float(np.random.default_rng(seed).uniform())
        self.start = ctx.start_enu_m

    def act(self, history):
        return Command((0.0, 0.0))

    def estimate(self):
        return None


def _bearing_uniform(task, start) -> float:
    """The uniform the world drew for a 'bearing' start: b / 2 pi, b the person-to-start bearing."""
    de, dn = start[0] - task.person_en_m[0], start[1] - task.person_en_m[1]
    return (math.atan2(dn, de) % (2.0 * math.pi)) / (2.0 * math.pi)


def test_the_policy_does_not_draw_the_worlds_numbers():
    task = make_task("plain", max_slots=1)
    for seed in range(5):
        pol = _Draws()
        run_episode(pol, task, seed=seed, start_mode="bearing", max_slots=1)
        u_world = _bearing_uniform(task, pol.start)
        # the same integer would have made the policy's first draw the bearing's exactly
        same = float(np.random.default_rng(seed).uniform())
        assert math.isclose(same, u_world, abs_tol=1e-9)
        assert pol.seed == policy_seed_for(seed) != seed
        assert abs(pol.first - u_world) > 1e-6


def test_the_policy_seed_is_fixed_by_the_search_seed_and_can_be_given():
    assert policy_seed_for(3) == policy_seed_for(3)
    assert len({policy_seed_for(s) for s in range(1000)}) == 1000
    task = make_task("plain", max_slots=1)
    pol = _Draws()
    run_episode(pol, task, seed=3, start_mode="bearing", max_slots=1, policy_seed=42)
    assert pol.seed == 42
