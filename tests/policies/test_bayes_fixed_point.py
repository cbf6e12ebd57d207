"""bayes's person at one point of a cell (``los_point_renew`` 0, the default): each cell's posterior over its
LoS sample points, and the LoS prior a report takes from it."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.tasks import make_task


def _coarse(**opts):
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(make_task("canyon").context(simulation=True))
    return pol.coarse


def _track(n: int) -> np.ndarray:
    """n report points 40 m apart, heading east from 1.2 km west and 600 m north of the
    canyon's person."""
    person = make_task("canyon").person_en_m
    return np.column_stack([person[0] - 1200.0 + 40.0 * np.arange(n), np.full(n, person[1] + 600.0)])


def _partly_seen(g, pts: np.ndarray) -> int:
    """A cell whose samples are partly in view, the same ones from every point of ``pts``,
    with the largest hidden share."""
    seen = np.array([g._terrain_excess(pe, pn)[2] for pe, pn in pts])  # (points, samples)
    steady = np.all(seen == seen[0], axis=0)
    w = g.sample_weights()
    share = np.bincount(g.sub_owner, weights=w * seen[0], minlength=g.e.size)
    ok = np.bincount(g.sub_owner, weights=~steady, minlength=g.e.size) == 0
    cand = np.flatnonzero(ok & (share > 0.2) & (share < 0.8))
    assert cand.size, "no partly seen cell along the track"
    return int(cand[np.argmin(share[cand])])


def _los_report(g, c: int, pe: float, pn: float) -> float:
    """The report a person in view in cell ``c`` gives at (pe, pn): the LoS prediction there
    under the middle exponent."""
    pred = g._report_terms(pe, pn)[2]
    return float(pred[0][0, 1, c])


def test_reports_in_view_move_a_cells_posterior_onto_its_points_in_view():
    g = _coarse(los_point_renew=0.0)
    pts = _track(16)
    c = _partly_seen(g, pts)
    rows = np.flatnonzero(g.sub_owner == c)
    seen = g._terrain_excess(*pts[0])[2][rows]
    prior = float(g.sample_weights()[rows][seen].sum())
    for pe, pn in pts:
        g.absorb_one(pe, pn, _los_report(g, c, pe, pn), True)
    post = g.sub_post[:, :, rows]
    np.testing.assert_allclose(np.add.reduceat(g.sub_post, g.sub_starts, axis=-1), 1.0, rtol=1e-9)
    assert prior < 0.8 and post[0, 1][seen].sum() > 0.97, (prior, post[0, 1][seen].sum())
    # and the next report's LoS prior there is the terrain prior of a point in view, not the share's
    pl = np.exp(g._report_terms(*pts[-1])[5][0])
    assert pl[0, 1, c] > 0.88 > (1 - 0.9) + 0.8 * prior


def test_a_partly_seen_cell_is_charged_its_hidden_share_once_not_every_report():
    """Where the reports look in view, the rule before (the share in view under fixed weights)
    charges the cell about log(pl / 0.9) at every report; with the person at one point the charge
    stops once the posterior sits on the points in view, so the gap between the two grows
    with the reports."""
    fixed, plain = _coarse(los_point_renew=0.0), _coarse(los_point_renew=1.0)
    pts = _track(24)
    c = _partly_seen(plain, pts)
    gaps = []
    for pe, pn in pts:
        prx = _los_report(plain, c, pe, pn)
        for g in (fixed, plain):
            g.absorb_one(pe, pn, prx, True)
        gaps.append(float(fixed.score[0, 1, c] - plain.score[0, 1, c]))
    w = plain.sample_weights()
    share = float(w[plain.sub_owner == c][plain._terrain_excess(*pts[0])[2][plain.sub_owner == c]].sum())
    pl = 0.1 + 0.8 * share
    per_report = np.log(0.9 / pl)
    assert gaps[-1] - gaps[11] > 0.6 * 12 * per_report, (gaps, per_report)
    assert gaps[-1] > 0.0


def test_cells_all_in_view_or_all_hidden_score_as_before():
    """A cell whose points all share each verdict keeps its prior over them, so its score and
    filter state are the rule before's to rounding; over flat ground (one point a cell) there
    is no posterior at all."""
    fixed, plain = _coarse(los_point_renew=0.0), _coarse(los_point_renew=1.0)
    pts = _track(10)
    seen = np.array([plain._terrain_excess(pe, pn)[2] for pe, pn in pts])
    uniform = np.ones(plain.e.size, dtype=bool)
    for row in seen:
        lo = np.minimum.reduceat(row.astype(int), plain.sub_starts)
        hi = np.maximum.reduceat(row.astype(int), plain.sub_starts)
        uniform &= lo == hi
    assert 0.5 * plain.e.size < uniform.sum() < plain.e.size
    rng = np.random.default_rng(2)
    for (pe, pn), prx, got in zip(pts, rng.uniform(-120, -90, len(pts)), rng.random(len(pts)) > 0.2,
                                  strict=True):
        for g in (fixed, plain):
            g.absorb_one(pe, pn, prx, bool(got))
    np.testing.assert_allclose(fixed.score[..., uniform], plain.score[..., uniform], rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(fixed.m0[..., uniform], plain.m0[..., uniform], rtol=1e-9, atol=1e-9)
    assert not np.allclose(fixed.score[..., ~uniform], plain.score[..., ~uniform])
    flat = BayesPolicy(seed=0, los_point_renew=0.0)
    flat.reset(make_task("plain").context(simulation=True))
    flat.coarse.absorb_one(0.0, 0.0, -100.0, True)
    assert flat.coarse.sub_post is None


def test_points_drawn_afresh_every_report_score_as_the_fixed_weights():
    """``los_point_renew`` near 1 keeps a posterior over the points but draws it afresh before
    every report: the scores are then those of the points' fixed weights (1, no posterior kept),
    and a renewal in between lands between the two."""
    pts = _track(12)
    grids = {b: _coarse(los_point_renew=b) for b in (1.0, 1.0 - 1e-9, 0.5, 0.0)}
    c = _partly_seen(grids[1.0], pts)
    for pe, pn in pts:
        prx = _los_report(grids[1.0], c, pe, pn)
        for g in grids.values():
            g.absorb_one(pe, pn, prx, True)
    assert grids[1.0].sub_post is None and grids[1.0 - 1e-9].sub_post is not None
    np.testing.assert_allclose(grids[1.0 - 1e-9].score, grids[1.0].score, rtol=1e-6, atol=1e-6)
    s = [float(grids[b].score[0, 1, c]) for b in (1.0, 0.5, 0.0)]
    assert s[0] < s[1] < s[2], s


def test_lost_beacons_score_each_cell_as_the_exact_sum_over_its_points():
    """With lost beacons only (no state update) and one dropout rate, a cell's score is the
    exact marginal over its points, log sum_s w_s prod_t (eps + (1 - eps) u_t(s)), u_t(s) the
    chance of the power under the floor at the point's own LoS prior."""
    g = _coarse(los_point_renew=0.0, loss_eps_alternatives=())
    w = g.sample_weights()
    tl, eps = g.p.terrain_los_prior, g.p.loss_eps
    g.absorb_one(*_track(1)[0], -95.0, True)  # (a first report heard, so the posterior exists)
    start = g.score.copy()
    logs = np.zeros(g.sub_post.shape)
    for pe, pn in _track(14)[1:]:
        terms = g._report_terms(pe, pn)
        phi, seen = terms[8]
        q = np.where(seen, tl, 1.0 - tl)
        u = q * phi[0][..., g.sub_owner] + (1.0 - q) * phi[1][..., g.sub_owner]
        logs += np.log(eps + (1.0 - eps) * u)
        g.absorb_one(pe, pn, 0.0, False)
    # the points' start: the posterior after the first report, in a grid that took no other
    first = _coarse(los_point_renew=0.0, loss_eps_alternatives=())
    first.absorb_one(*_track(1)[0], -95.0, True)
    prior = first.sub_post
    # per cell: log sum over its points of prior * exp(logs)
    m = np.maximum.reduceat(logs, g.sub_starts, axis=-1)
    exact = m + np.log(np.add.reduceat(prior * np.exp(logs - m[..., g.sub_owner]), g.sub_starts, axis=-1))
    np.testing.assert_allclose(g.score - start, exact, rtol=1e-9, atol=1e-9)
    spread = np.maximum.reduceat(logs, g.sub_starts, axis=-1) - np.minimum.reduceat(logs, g.sub_starts, axis=-1)
    assert (spread > 0.5).sum() > 10  # (cells whose points disagree, where the rule before differs)
    assert w.size == g.sub_post.shape[-1]


def _heard_exact(g, pts, prx) -> tuple[np.ndarray, np.ndarray]:
    """(the cells' score gain, the exact log marginal over their points) over reports heard at
    ``pts`` with powers ``prx``, from the posterior over the points the grid holds now: per point
    the report's likelihood is its class mixture and its chance of being heard, both at the
    point's own LoS prior, under the cell's filter state as the grid carries it."""
    tl, eps, p = g.p.terrain_los_prior, g.p.loss_eps, g.p
    own, half = g.sub_owner, 0.5 * (p.t_dof + 1.0)
    prior, start = g.sub_post.copy(), g.score.copy()
    logs = np.zeros(prior.shape)
    for (pe, pn), x in zip(pts, prx, strict=True):
        terms = g._report_terms(pe, pn)
        pred, var, (phi, seen) = terms[2], terms[3], terms[8]
        q = np.where(seen, tl, 1.0 - tl)
        dens = [np.exp(-0.5 * np.log(v) - half * np.log1p((x - m) ** 2 / (p.t_dof * v)))[..., own]
                for m, v in zip(pred, var, strict=True)]
        heard = 1.0 - (eps + (1.0 - eps) * (q * phi[0][..., own] + (1.0 - q) * phi[1][..., own]))
        logs += np.log(q * dens[0] + (1.0 - q) * dens[1]) + np.log(heard)
        g.absorb_one(pe, pn, x, True)
    m = np.maximum.reduceat(logs, g.sub_starts, axis=-1)
    exact = m + np.log(np.add.reduceat(prior * np.exp(logs - m[..., own]), g.sub_starts, axis=-1))
    return g.score - start, exact


def test_heard_reports_score_each_cell_as_the_exact_sum_over_its_points_with_los_point_exact():
    """``los_point_exact``: heard reports (one dropout rate) add to a cell's score the log of
    the mean over its points of the reports' likelihood, exactly; without it the score misses
    that by more than half a nat at some cells."""
    pts = _track(14)
    gains = {}
    for exact_opt in (True, False):
        rng = np.random.default_rng(3)  # (the same powers in both)
        g = _coarse(los_point_renew=0.0, loss_eps_alternatives=(), los_point_exact=exact_opt)
        c = _partly_seen(g, pts[1:])
        g.absorb_one(*pts[0], _los_report(g, c, *pts[0]), True)  # (the posterior's start)
        prx = [_los_report(g, c, pe, pn) + rng.normal(0.0, 4.0) for pe, pn in pts[1:]]
        gains[exact_opt] = _heard_exact(g, pts[1:], prx)
    got, exact = gains[True]
    np.testing.assert_allclose(got, exact, rtol=1e-9, atol=1e-9)
    got, exact = gains[False]
    assert np.abs(got - exact).max() > 0.5, np.abs(got - exact).max()


def test_predictions_with_predict_point_post_weigh_each_hypothesis_by_its_point_posterior():
    """While the point posterior is the prior the predictions are as without the option; after reports in view the predicted LoS share of a partly seen cell is that of
    the points in view under the hypothesis, not the cell's prior share."""
    g = _coarse(los_point_renew=0.0, predict_point_post=True, predict_samples=0)
    pts = _track(16)
    c = _partly_seen(g, pts)
    cells = np.array([c, c, c + 1])
    s_i, k_i = np.zeros(3, dtype=int), np.array([1, 2, 1])
    ahead = pts[-1:] + np.array([[40.0, 0.0]])
    uniq, back = np.unique(cells, return_inverse=True)
    w = g.sample_weights()
    g.sub_post = np.broadcast_to(w, g.m0.shape[:2] + w.shape).copy()  # (as the first report starts it)
    exc_m, frac_m = g._sampled_excess(ahead, uniq, (s_i, k_i, back))
    exc_u, frac_u = g._sampled_excess(ahead, uniq)
    np.testing.assert_allclose(frac_m, frac_u[:, back], atol=1e-12)
    np.testing.assert_allclose(exc_m, exc_u[:, back], rtol=1e-9, atol=1e-9)
    for pe, pn in pts:
        g.absorb_one(pe, pn, _los_report(g, c, pe, pn), True)
    rows = np.flatnonzero(g.sub_owner == c)
    seen = g._terrain_excess(*ahead[0])[2][rows]
    _, frac_m = g._sampled_excess(ahead, uniq, (s_i, k_i, back))
    _, frac_u = g._sampled_excess(ahead, uniq)
    np.testing.assert_allclose(frac_m[0, 0], g.sub_post[0, 1, rows][seen].sum(), rtol=1e-9)
    assert frac_u[0, back[0]] < 0.8 < 0.97 < frac_m[0, 0], (frac_u[0, back[0]], frac_m[0, 0])
    mu_m, _ = g.predictive_at(ahead, cells, k_i, s_i)
    g.p = dataclasses.replace(g.p, predict_point_post=False)
    mu_u, _ = g.predictive_at(ahead, cells, k_i, s_i)
    assert mu_m[0, 0] > mu_u[0, 0] + 1.0, (mu_m, mu_u)  # more of it in view: a stronger report


def test_los_point_tempered_raises_each_reports_point_ratio_to_the_grids_tempering():
    """After the same report the tempered point posterior is the prior times the untempered
    posterior's ratio to it, raised to ``temper``, normalised again in each cell."""
    pts = _track(2)
    post = {}
    for tempered in (False, True):
        g = _coarse(los_point_renew=0.0, los_point_tempered=tempered)
        c = _partly_seen(g, pts)
        g.absorb_one(*pts[0], _los_report(g, c, *pts[0]), True)
        post[tempered] = g.sub_post.copy()
    prior = g.sample_weights()
    assert 0.0 < g.temper < 1.0
    want = prior * (post[False] / prior) ** g.temper
    want /= np.add.reduceat(want, g.sub_starts, axis=-1)[..., g.sub_owner]
    np.testing.assert_allclose(post[True], want, rtol=1e-9, atol=1e-300)
    assert np.abs(post[True] - post[False]).max() > 0.01


def test_los_point_renew_refined_sets_the_refined_grids_rule_alone():
    pol = BayesPolicy(seed=0, los_point_renew_refined=1.0)
    pol.reset(make_task("canyon").context(simulation=True))
    person = make_task("canyon").person_en_m
    fine = pol._make_grid(person, 300.0, 30.0, refined=True)
    pe, pn = _track(1)[0]
    for g in (pol.coarse, fine):
        g.absorb_one(pe, pn, -100.0, True)
    assert fine.sub_k2 != 1 and pol.coarse.sub_k2 != 1  # both grids have cells of several points
    assert fine.sub_post is None and pol.coarse.sub_post is not None


def test_a_beacon_mostly_dropped_does_not_move_the_posterior_off_the_points_in_view():
    """Nine beacons in ten dropped, the rest heard as a person in view: the dropout rates
    weighed by the reports say dropouts, so the losses do not read as the power under the
    floor, and the cell's posterior stays on its points in view."""
    g = _coarse(los_point_renew=0.0)
    pts = _track(60)
    c = _partly_seen(g, pts)
    rows = np.flatnonzero(g.sub_owner == c)
    heard = np.arange(len(pts)) % 10 == 0
    for (pe, pn), got in zip(pts, heard, strict=True):
        g.absorb_one(pe, pn, _los_report(g, c, pe, pn) if got else 0.0, bool(got))
    seen = g._terrain_excess(*pts[-1])[2][rows]
    assert g.sub_post[0, 1, rows][seen].sum() > 0.9, g.sub_post[0, 1, rows]


def test_a_report_no_point_could_give_keeps_the_prior_not_nan():
    g = _coarse(los_point_renew=0.0)
    pts = _track(3)
    g.absorb_one(*pts[0], -95.0, True)
    g.m0[0, 2] -= 400.0  # one exponent predicts every cell far under the floor
    g.p00[0, 2] = 0.5
    g.absorb_one(*pts[1], -90.0, True)
    assert np.isfinite(g.sub_post).all()
    np.testing.assert_allclose(np.add.reduceat(g.sub_post, g.sub_starts, axis=-1), 1.0, rtol=1e-9)


@pytest.mark.parametrize(("key", "value"), [("terrain_los_prior", 1.0), ("terrain_los_prior", 0.5),
                                            ("los_point_renew", -0.1), ("los_point_renew", 1.5),
                                            ("los_point_renew", float("nan"))])
def test_the_point_options_out_of_range_are_refused_by_name(key, value):
    with pytest.raises(ValueError, match=key):
        BayesPolicy(seed=0, **{key: value})
