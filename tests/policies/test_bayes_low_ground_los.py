"""bayes's LoS sample points weighed by the low-ground prior (``los_low_ground``) and the
planner's predicted reports taken from the same points (``predict_subcells``)."""

from __future__ import annotations

import numpy as np
import pytest

from policies.api import Estimate
from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task


def _canyon(**opts) -> BayesPolicy:
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(make_task("canyon").context(simulation=True))
    return pol


def _points(n: int, seed: int) -> np.ndarray:
    return np.random.default_rng(seed).uniform(-2500.0, 2500.0, (n, 2))


def test_a_cells_los_share_weighs_its_samples_by_the_low_ground_prior():
    """Each sample point's share is 1 + weight exp(-(h - lowest) / scale), normalised over
    its cell; the LoS share and the hidden part's loss are the shares' sums. In the cells
    that hold both floor and rim the floor's verdict then counts for more than its count."""
    pol, even = _canyon(los_low_ground=True), _canyon(los_low_ground=False)
    g, g0 = pol.coarse, even.coarse
    lowest, scale, weight = pol._place_prior
    h = g.tx_cells[:, 2] - 1.0
    w = 1.0 + weight * np.exp(-(h - lowest) / scale)
    share = w / np.bincount(g.sub_owner, weights=w)[g.sub_owner]
    np.testing.assert_allclose(g.sub_w, share, rtol=1e-12)
    np.testing.assert_allclose(np.bincount(g.sub_owner, weights=g.sub_w), 1.0, rtol=1e-12)
    mixed = np.flatnonzero(np.array([np.ptp(h[g.sub_owner == c]) > 100.0 for c in range(g.e.size)]))
    assert 10 < mixed.size < 0.2 * g.e.size, mixed.size  # the cells holding floor and rim
    differs = 0
    for pe, pn in _points(8, 1):
        ex, fr, _ = g._terrain_excess(pe, pn)
        ex0, fr0, _ = g0._terrain_excess(pe, pn)
        vis = g._fan.nu(pe, pn, exact_clear=True) <= 0.0
        np.testing.assert_allclose(fr, np.bincount(g.sub_owner, weights=share * vis), atol=1e-12)
        even_cells = np.array([np.ptp(h[g.sub_owner == c]) < 1e-9 for c in range(g.e.size)])
        np.testing.assert_allclose(fr[even_cells], fr0[even_cells], atol=1e-12)  # level cells: as before
        np.testing.assert_allclose(ex[even_cells], ex0[even_cells], rtol=1e-9, atol=1e-9)
        differs += int(np.sum(np.abs(fr[mixed] - fr0[mixed]) > 0.05))
    assert differs > 0  # the floor's verdict moved some mixed cells' LoS share


def test_the_samples_are_weighed_before_the_first_report_and_only_over_relief():
    pol = _canyon(los_low_ground=True)
    g = pol.coarse
    g.absorb(np.array([0.0]), np.array([0.0]), np.array([-110.0]), np.array([True]))
    with pytest.raises(RuntimeError, match="already absorbed"):
        g.weigh_samples(*pol._place_prior)
    plain = BayesPolicy(seed=0, los_low_ground=True)
    plain.reset(make_task("plain").context(simulation=True))
    assert plain._place_prior is None and plain.coarse.sub_w is None  # flat ground: no low-ground prior


def test_a_refined_grid_weighs_its_samples_like_the_whole_area_grid():
    pol = _canyon(los_low_ground=True)
    person = make_task("canyon").person_en_m  # on the canyon's floor: 100 m cells there are steep
    fine = pol._fine_grid(Estimate(float(person[0]), float(person[1]), 500.0), 600.0, 100.0, replay=True)
    assert fine.sub_w is not None
    np.testing.assert_allclose(np.bincount(fine.sub_owner, weights=fine.sub_w), 1.0, rtol=1e-12)
    h = fine.tx_cells[:, 2] - 1.0
    sloped = 0
    for c in range(fine.e.size):
        mine = np.flatnonzero(fine.sub_owner == c)
        if np.ptp(h[mine]) > 20.0:  # the lowest of its points weighs most
            sloped += 1
            assert fine.sub_w[mine[np.argmin(h[mine])]] == fine.sub_w[mine].max()
    assert sloped > 0


@pytest.mark.parametrize("weighed", [False, True])
def test_the_planners_predictions_see_a_cell_as_its_reports_are_scored(weighed):
    """With ``predict_subcells`` the LoS share and hidden loss a predicted report is given
    are those ``_terrain_excess`` scores a report with, at the same point; without it, the
    ray from the cell's centre."""
    pol = _canyon(los_low_ground=weighed, predict_subcells=True, predict_samples=0, predict_rays_max=0)
    g = pol.coarse
    cells = np.unique(np.arange(0, g.e.size, 7))
    pts = _points(5, 2)
    ex, fr = g._sampled_excess(pts, cells)
    for p, (pe, pn) in enumerate(pts):
        ex_r, fr_r, _ = g._terrain_excess(pe, pn)
        np.testing.assert_allclose(fr[p], fr_r[cells], atol=1e-12)
        np.testing.assert_allclose(ex[p], ex_r[cells], rtol=1e-9, atol=1e-9)
    # the predictions change where a cell's samples disagree with its centre
    centre = _canyon(los_low_ground=weighed, predict_subcells=False)
    k = np.zeros(cells.size, dtype=int)
    mu_s, _ = g.predictive_at(pts, cells, k, k)
    mu_c, _ = centre.coarse.predictive_at(pts, cells, k, k)
    assert np.any(np.abs(mu_s - mu_c) > 1.0)


def test_on_flat_ground_the_sampled_predictions_are_the_centres():
    task = make_task("plain")
    a, b = BayesPolicy(seed=0, predict_subcells=True), BayesPolicy(seed=0, predict_subcells=False)
    for pol in (a, b):
        pol.reset(task.context(simulation=True))
    assert a.coarse.sub_k2 == 1
    cells = np.arange(0, a.coarse.e.size, 11)
    k, s = np.ones(cells.size, dtype=int), np.zeros(cells.size, dtype=int)
    pts = _points(4, 3) * 2.0
    for x, y in zip(a.coarse.predictive_at(pts, cells, k, s), b.coarse.predictive_at(pts, cells, k, s), strict=True):
        np.testing.assert_allclose(x, y, rtol=1e-12, atol=1e-9)


def test_predict_samples_keeps_each_cells_heaviest_points():
    pol = _canyon(los_low_ground=True, predict_subcells=True, predict_samples=2)
    g = pol.coarse
    cells = np.arange(g.e.size)
    rows, share, starts = g._predict_rows(cells, 2)
    counts = np.diff(np.append(starts, rows.size))
    np.testing.assert_array_equal(counts, np.minimum(2, g.sub_n).astype(int))
    np.testing.assert_allclose(np.add.reduceat(share, starts), 1.0, rtol=1e-12)
    for c in np.flatnonzero(g.sub_n > 2)[:40]:
        kept = rows[starts[c]:starts[c] + 2]
        mine = np.flatnonzero(g.sub_owner == c)
        assert np.all(g.sub_owner[kept] == c)
        assert g.sub_w[kept].min() >= np.sort(g.sub_w[mine])[-2] - 1e-15


def test_bayes_flies_canyon_searches_with_both_options():
    base = make_task("canyon")
    slots = []
    for i in range(2):
        task = episode_task(base, 0, i)
        runs = [run_episode(BayesPolicy(seed=0, los_low_ground=True, predict_subcells=True), task, seed=i,
                            start_mode="bearing", max_slots=150) for _ in range(2)]
        assert runs[0].slots == runs[1].slots  # deterministic under a seed
        assert runs[0].found, runs[0].slots
        slots.append(runs[0].slots)
    assert max(slots) <= 150


def test_a_prediction_over_many_cells_takes_fewer_points_a_cell():
    """``predict_rays_max``: a prediction that would trace more rays than that takes fewer of
    each cell's heaviest points (at least one), the same as asking for that many."""
    cells = np.arange(0, 1600, 9)
    pts = _points(4, 6)
    n = len(cells) * len(pts)
    for cap, points in ((n, 1), (2 * n + 1, 2), (100 * n, 4)):
        capped = _canyon(predict_rays_max=cap).coarse._sampled_excess(pts, cells)
        asked = _canyon(predict_samples=points, predict_rays_max=0).coarse._sampled_excess(pts, cells)
        for a, b in zip(capped, asked, strict=True):
            np.testing.assert_array_equal(a, b)
    one, four = (_canyon(predict_samples=k, predict_rays_max=0).coarse._sampled_excess(pts, cells)[1]
                 for k in (1, 4))
    assert np.any(np.abs(one - four) > 0.1)  # the cap changes what is predicted
