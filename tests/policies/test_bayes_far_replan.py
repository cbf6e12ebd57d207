"""bayes's far field flies a chosen leg for ``info_replan_slots`` slots (or until it is two steps
from the leg's target), then chooses again."""

from __future__ import annotations

import pytest

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


def _far_leg_ages(opts: dict, slots: int = 30) -> list[int]:
    """The age of the leg under way (slots since it was chosen) after each far-field heading of
    one canyon search."""
    task = episode_task(make_task("canyon"), 0, 1)
    pol = BayesPolicy(seed=0, **opts)
    ages: list[int] = []
    orig = pol._far_heading

    def far_heading(post, here):
        heading = orig(post, here)
        ages.append(pol.far_age)
        return heading

    pol._far_heading = far_heading
    run_episode(pol, task, seed=1, start_mode="bearing", max_slots=slots)
    return ages


@pytest.mark.parametrize("every", [6, 2, 1])
def test_a_far_field_leg_is_flown_for_info_replan_slots_then_chosen_again(every):
    """No leg is flown older than ``info_replan_slots`` - 1 slots, each runs that long unless it
    arrives first (so at least one leg in ``every`` headings is a new choice), and the legs do
    run that long in this search."""
    ages = _far_leg_ages({} if every == 6 else {"info_replan_slots": every})
    assert len(ages) >= 15  # (the search's first 15 slots are far field)
    assert max(ages) == every - 1
    assert sum(a == 0 for a in ages) >= len(ages) // every
    for before, after in zip(ages[:-1], ages[1:], strict=True):
        assert after in (0, before + 1)  # (a leg ages a slot at a time, or a new one starts)
