"""bayes's adaptive tempering over relief (``temper_adaptive``): the prequential log score each
tempering's posterior earns, and the grids taking the tempering that leads."""

from __future__ import annotations

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


def _flown_reports(task, seed: int, slots: int):
    """The policy and (east, north, P_rx, received) of the reports one default canyon search received."""
    pol = BayesPolicy(seed=0)
    run_episode(pol, task, seed=seed, start_mode="bearing", max_slots=slots)
    return pol, (np.array(pol.hist_e), np.array(pol.hist_n), np.array(pol.hist_prx), np.array(pol.hist_rec))


def _logsumexp(x: np.ndarray) -> float:
    m = float(np.max(x))
    return m + float(np.log(np.exp(x - m).sum()))


def test_the_prequential_score_at_temper_one_is_the_log_evidence_and_tracking_changes_no_score():
    """At tempering 1 each report's density under the posterior of the reports before it
    multiplies out to the marginal likelihood of them all (the chain rule), so the summed
    score is log sum_h prior(h) L_h over the hypotheses; a lower tempering's posterior, wider,
    earns a different score; and keeping the scores leaves the grid's own state as it was."""
    task = episode_task(make_task("canyon"), 0, 1)
    flown, (e, n, prx, rec) = _flown_reports(task, 1, 30)
    assert len(e) >= 25 and rec.sum() >= 20
    grids = []
    for track in (True, False):
        pol = BayesPolicy(seed=0, temper_adaptive=None)
        pol.reset(flown.ctx)
        g = pol.coarse
        if track:
            g.track_tempers((0.5, 1.0))
        base = g.log_prior + np.where(g.inside, g.log_miss + g.log_place, -np.inf)
        start = g._scores().copy()
        g.absorb(e, n, prx, rec)
        grids.append(g)
    tracked, plain = grids
    np.testing.assert_array_equal(tracked._scores(), plain._scores())
    np.testing.assert_array_equal(tracked.m0, plain.m0)
    evidence = _logsumexp(base + tracked._scores()) - _logsumexp(base + start)
    assert tracked.preq_score[1] == pytest.approx(evidence, rel=1e-9, abs=1e-6)
    assert abs(tracked.preq_score[0] - tracked.preq_score[1]) > 0.05
    assert plain.preq_score is None


@pytest.mark.parametrize("opts, refined", [({"temper_adaptive": 0.85, "temper_adaptive_refined": True}, True),
                                           ({"temper_adaptive": 0.85, "temper_adaptive_refined": False}, False),
                                           ({}, False)])  # (the default: 0.85, the whole-area grid alone)
def test_the_grids_take_the_adaptive_tempering_only_while_its_score_leads_by_the_margin(opts, refined):
    """The whole-area grid's tempering is ``temper_adaptive`` while its score leads, ``temper``
    otherwise; the refined grids follow it, or with ``temper_adaptive_refined`` False keep
    ``temper`` (each over its own factor, ``fine_temper_scale``)."""
    task = episode_task(make_task("canyon"), 0, 1)
    pol = BayesPolicy(seed=0, **opts)
    chosen: list[tuple[float, float, float | None]] = []
    orig = pol._set_tempers

    def set_tempers():
        lead = float(pol.coarse.preq_score[1] - pol.coarse.preq_score[0])
        orig()
        fine = pol.grid.temper / pol.fine_temper_scale if pol.grid is not pol.coarse else None
        chosen.append((lead, pol.coarse.temper, fine))

    pol._set_tempers = set_tempers
    run_episode(pol, task, seed=1, start_mode="bearing", max_slots=60)
    assert pol.coarse.preq_tempers.tolist() == [0.5, 0.85]
    assert len(chosen) >= 40 and {c[1] for c in chosen} == {0.5, 0.85}  # (this search takes both)
    assert sum(c[2] is not None for c in chosen) >= 10  # (and refines)
    for lead, coarse_t, fine_t in chosen:
        want = 0.85 if lead > 0.0 else 0.5
        assert coarse_t == want
        if fine_t is not None:
            assert fine_t == pytest.approx(want if refined else 0.5)
    # a margin no search can reach leaves every decision of the search without it as it was
    paths = []
    for opts in ({"temper_adaptive": None}, {"temper_adaptive": 0.85, "temper_adaptive_margin": 1e9}):
        res = run_episode(BayesPolicy(seed=0, **opts), task, seed=1, start_mode="bearing", max_slots=40)
        paths.append(np.asarray(res.distance_m))
    np.testing.assert_array_equal(paths[0], paths[1])


def test_on_a_plain_the_tempering_follows_the_beacons_heard_not_the_score():
    plain = episode_task(make_task("plain"), 0, 1)
    pol = BayesPolicy(seed=0, temper_adaptive=1.0, temper_flat=0.25)
    run_episode(pol, plain, seed=1, start_mode="bearing", max_slots=30)
    assert pol.coarse.preq_tempers is None and pol.coarse.temper == 0.25


@pytest.mark.parametrize("key, value", [("temper_adaptive", 0.0), ("temper_adaptive", 1.5),
                                        ("temper_adaptive", "high"), ("temper_adaptive_margin", -1.0),
                                        ("temper_adaptive_refined", "no")])
def test_a_bad_adaptive_tempering_is_refused_by_name(key, value):
    with pytest.raises(ValueError, match=key):
        BayesPolicy(seed=0, **{key: value})


def test_a_refined_grid_is_never_weighed_past_one():
    """``temper_refined`` over ``temper`` times an adaptive tempering would pass 1: it is held there."""
    pol = BayesPolicy(seed=0, temper_adaptive=0.85, temper_adaptive_refined=True, temper_refined=0.9)
    pol.reset(make_task("canyon").context(simulation=True))
    assert pol.fine_temper_scale == pytest.approx(1.8)
    pol.coarse.temper = 0.85
    assert pol._refined_temper() == 1.0
    pol.coarse.temper = 0.5
    assert pol._refined_temper() == pytest.approx(0.9)
