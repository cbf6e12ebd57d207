"""bayes's refined grids over relief sample each cell's line of sight at 2 x 2 points at least
(``terrain_subcell_m`` 22, ``terrain_steep_subcell_m`` 20): the canyon's floor, 40-50 m wide,
is narrower than a refined cell, and one point at a cell's centre often lands on a wall."""

from __future__ import annotations

import numpy as np
import pytest

from policies.api import Estimate
from policies.bayes import BayesPolicy
from policies.tasks import make_task

OLD = {"terrain_subcell_m": 75.0, "terrain_steep_subcell_m": 37.5}
"""the spacings before the twenty-seventh round (a refined cell under 56 m sampled once)"""


def _grids(cell_m: float, **opts):
    task = make_task("canyon")
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(task.context(simulation=True))
    e, n = task.person_en_m
    fine = pol._fine_grid(Estimate(float(e), float(n), 500.0), 12 * cell_m, cell_m, replay=False)
    return pol.coarse, fine


def _floor_cells(g) -> tuple[int, int]:
    """(cells the floor runs through, those of them with a LoS sample point on the floor)."""
    floor = g.cell_heights_m(8).min(axis=1) < 5.0
    h = g.tx_cells[:, 2] - 1.0
    sampled = np.bincount(g.sub_owner, weights=(h < 10.0).astype(float), minlength=g.e.size) > 0
    return int(floor.sum()), int((floor & sampled).sum())


@pytest.mark.parametrize("cell_m", [33.0, 48.0])
def test_a_refined_cell_is_sampled_two_by_two_and_most_floor_cells_see_the_floor(cell_m):
    _, fine = _grids(cell_m)
    assert set(np.unique(fine.sub_n)) == {4.0}
    floor, sampled = _floor_cells(fine)
    assert floor > 40
    assert sampled >= 0.75 * floor, (sampled, floor)
    _, old = _grids(cell_m, **OLD)
    assert set(np.unique(old.sub_n)) == {1.0}
    floor_old, sampled_old = _floor_cells(old)
    assert floor_old == floor and sampled_old < 0.65 * floor_old, (sampled_old, floor_old)


def test_the_whole_area_grid_is_sampled_as_before():
    """Its 150 m cells reach the caps either way: 2 x 2 (``terrain_subcells_max``) and, where
    steep, 4 x 4 (``terrain_steep_subcells_max``)."""
    coarse, fine = _grids(94.0)
    coarse_old, fine_old = _grids(94.0, **OLD)
    np.testing.assert_array_equal(coarse.tx_cells, coarse_old.tx_cells)
    assert set(np.unique(coarse.sub_n)) == {4.0, 16.0}
    assert set(np.unique(fine.sub_n)) == {4.0, 16.0}  # a 94 m refined cell: 2 x 2, 4 x 4 where steep
    assert set(np.unique(fine_old.sub_n)) == {1.0, 9.0}
