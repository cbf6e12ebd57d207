"""bayes's refined grids over relief replay the history on their own cells
(``refine_replay``): a canyon floor is narrower than a whole-area cell, and the interpolated
state of the coarser grid smears its evidence onto the walls."""

from __future__ import annotations

import math

import numpy as np
from bayes_testlib import PICKED

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


def _first_refinement(replay: bool):
    """(slot, estimate error m, the refined grid's reports, reports so far) at the first
    refinement of canyon search 7 (seed 0), with the LoS samples it was picked under."""
    task = episode_task(make_task("canyon"), 0, 7)
    pol = BayesPolicy(seed=0, refine_replay=replay, **PICKED)
    seen: list = []
    orig = pol.act

    def act(history):
        cmd = orig(history)
        if not seen and pol.grid is not pol.coarse:
            e = pol.estimate()
            seen.append((len(history), math.dist((e.east_m, e.north_m), task.person_en_m),
                         pol.grid.replayed, len(pol.hist_e)))
        return cmd

    pol.act = act
    run_episode(pol, task, seed=7, start_mode="bearing", max_slots=60)
    assert seen, "the search refined its grid"
    return seen[0]


def test_a_replayed_refined_grid_has_every_report_and_is_nearer_the_person():
    slot_r, err_r, absorbed_r, heard_r = _first_refinement(True)
    slot_i, err_i, absorbed_i, heard_i = _first_refinement(False)
    assert slot_r == slot_i  # the same search up to there
    assert absorbed_r == heard_r and absorbed_i == heard_i  # every report, either way
    # this search's posterior mean was about 170 m from the person before the refinement; the
    # interpolated grid moved it to about 590 m, the replayed one far less
    assert err_r < 0.7 * err_i, (err_r, err_i)


def test_over_flat_ground_refined_grids_interpolate_as_before():
    task = episode_task(make_task("plain"), 0, 0)
    pol = BayesPolicy(seed=0)
    a = run_episode(pol, task, seed=0, start_mode="bearing", max_slots=300)
    assert a.found and pol.grid is not pol.coarse  # (the search refined: it found the person at 254)
    b = run_episode(BayesPolicy(seed=0, refine_replay=False), task, seed=0, start_mode="bearing", max_slots=300)
    np.testing.assert_array_equal(a.pos_en_m, b.pos_en_m)


def _fixed_start_search_58(**opts):
    """Canyon search 58 (seed 0) from the paper's fixed start: a refined grid sure of places
    that looks found nobody at, dropped and built again from the same evidence (with the far
    field's weight of a step closed and the LoS samples it was picked under, ``info_progress``
    0.02 and ``PICKED``, and the policy's stream then, the world's seed)."""
    task = episode_task(make_task("canyon"), 0, 58)
    pol = BayesPolicy(seed=0, **{"info_progress": 0.02, **PICKED, **opts})
    res = run_episode(pol, task, seed=58, policy_seed=58, start_mode="scenario", max_slots=250)
    return res, pol


def test_a_grid_dropped_for_sureness_where_looks_found_nobody_is_rebuilt_weighing_reports_less():
    res, pol = _fixed_start_search_58()
    assert res.found and res.slots < 150, res.slots
    assert pol.fine_temper_scale < 1.0  # it was dropped, and the refined grids after it tempered
    stuck, pol1 = _fixed_start_search_58(looked_temper_factor=1.0)
    assert not stuck.found and pol1.reverts > 50  # dropped and rebuilt, slot after slot
