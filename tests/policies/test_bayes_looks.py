"""bayes's P_look, the posterior mass a look would cover: each cell weighed by its share of
the found radius's disc (``policies.bayes_cells.disc_kernel``, ``disc_sum``), around every
cell's centre and around the exact point a look from here is judged at."""

from __future__ import annotations

import math

import numpy as np
import pytest

from policies.bayes import BayesPolicy
from policies.bayes_cells import box_sum, disc_kernel, disc_sum
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task

R = 50.0


@pytest.mark.parametrize("cell", [20.0, 33.0, 41.0, 71.0, 150.0])
def test_the_disc_kernel_holds_the_found_radius_disc_whatever_the_cell(cell):
    k = disc_kernel(cell, R)
    np.testing.assert_allclose(k, k.T)
    np.testing.assert_allclose(k, k[::-1, ::-1])
    # the weights add up to the disc's area in cells (points R / 16 apart: within 1 %)
    assert k.sum() * cell**2 == pytest.approx(math.pi * R**2, rel=0.015)
    assert not k.flags.writeable  # shared between policies: nobody may change it


def test_a_41_m_grid_no_longer_counts_a_box_twice_the_disc():
    """The box rule took (2 h + 1)^2 whole cells about the disc's size: for 41 m cells that is
    3 x 3 cells, 123 m a side, 1.9 times the disc's area; the disc's weights are its area."""
    cell = 41.0
    uniform = np.full((9, 9), 1.0)
    old = box_sum(uniform, int(round((1.77 * R / cell - 1.0) / 2.0)))[4, 4]
    new = disc_sum(uniform, disc_kernel(cell, R))[4, 4]
    assert old * cell**2 == pytest.approx(1.92 * math.pi * R**2, rel=0.02)
    assert new * cell**2 == pytest.approx(math.pi * R**2, rel=0.015)


def test_disc_sum_spreads_one_cells_mass_by_the_kernel():
    k = disc_kernel(33.0, R)
    h = k.shape[0] // 2
    p = np.zeros((15, 15))
    p[7, 7] = 1.0
    out = disc_sum(p, k)
    np.testing.assert_allclose(out[7 - h:7 + h + 1, 7 - h:7 + h + 1], k)
    assert out.sum() == pytest.approx(k.sum())


def _policy_on_a_grid(cell, **opts):
    ctx = make_task("plain").context(simulation=True)
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(ctx)
    pol.grid = pol._make_grid((0.0, 0.0), 300.0, cell)
    return pol


def test_a_look_counts_only_the_part_of_a_cell_inside_the_found_radius():
    """All the mass in the diagonal neighbour of the cell under the drone, 41 m cells: its
    centre is 58 m off. The box counted all of it; the disc counts its share within 50 m
    of the drone, as a person spread over the cell would be found (checked by sampling)."""
    cell = 41.0
    disc, box = _policy_on_a_grid(cell), _policy_on_a_grid(cell, look_disc=False)
    g = disc.grid
    i = int(np.argmin(np.hypot(g.e, g.n)))
    here = np.array([g.e[i], g.n[i]])  # the centre of the cell under the drone
    j = int(np.argmin(np.hypot(g.e - here[0] - cell, g.n - here[1] - cell)))
    post = np.zeros(g.e.size)
    post[j] = 1.0
    pts = np.random.default_rng(3).uniform(-0.5, 0.5, (200_000, 2)) * cell + [g.e[j], g.n[j]]
    share = float((np.hypot(*(pts - here).T) <= R).mean())
    assert 0.2 < share < 0.5
    assert disc._p_look_at(post, here) == pytest.approx(share, abs=0.03)
    assert box._p_look(post)[i] == pytest.approx(1.0)
    # over a cell's centre the grid's P_look and the point's agree
    assert disc._p_look(post)[i] == pytest.approx(disc._p_look_at(post, here), abs=0.03)
    # a few metres off the centre the point's own share changes, the box's does not
    off = here + [12.0, 12.0]
    share_off = float((np.hypot(*(pts - off).T) <= R).mean())
    assert share_off - share > 0.15
    assert disc._p_look_at(post, off) == pytest.approx(share_off, abs=0.03)
    assert box._cell_of(off) == i and box._p_look(post)[box._cell_of(off)] == pytest.approx(1.0)


def test_the_kept_estimate_follows_every_new_posterior():
    """``_estimate_on`` keeps its last answer for the same posterior: along a canyon search,
    the estimate after every decision is the one worked out afresh from a copy."""
    task = episode_task(make_task("canyon"), 0, 3)
    checked = []

    class Checked(BayesPolicy):
        def act(self, history):
            cmd = super().act(history)
            est = self.estimate()
            if not self.looking:
                fresh = self._estimate_on(self._post.copy(), None, None)
                assert (est.east_m, est.north_m, est.radius95_m) == \
                    (fresh.east_m, fresh.north_m, fresh.radius95_m)
                checked.append(self.grid is self.coarse)
            return cmd

    res = run_episode(Checked(seed=0), task, seed=3, start_mode="bearing", dynamics="ideal")
    assert res.found
    on_whole_area = sum(checked)
    assert on_whole_area > 0 and len(checked) - on_whole_area > 0  # both kinds of grid were checked
