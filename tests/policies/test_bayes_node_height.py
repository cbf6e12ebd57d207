"""bayes's distance and elevation to a cell are from the node's antenna on the cell's ground, as
the world's channel has them (``node_height_from_map``): on the canyon's plateau, 150 m above
the floor, the drone at 300 m is half as high above the node as above the datum, and a model
that took it for 300 m predicted such a cell 2-7 dB too weak within 300 m of the drone."""

from __future__ import annotations

import numpy as np
import pytest

from policies.api import Estimate
from policies.bayes import BayesPolicy
from policies.tasks import make_task
from sitl.world.channel import Channel


def _refined(task, around_en, **opts):
    pol = BayesPolicy(seed=0, **opts)
    pol.reset(task.context(simulation=True))
    return pol._fine_grid(Estimate(float(around_en[0]), float(around_en[1]), 500.0), 12 * 33.0, 33.0,
                          replay=False)


def _plateau_cell(g) -> int:
    """A cell all on high, even ground (every LoS sample over 100 m, within 5 m of each other)."""
    h = g.tx_cells[:, 2] - 1.0
    lo = np.full(g.e.size, np.inf)
    hi = np.full(g.e.size, -np.inf)
    np.minimum.at(lo, g.sub_owner, h)
    np.maximum.at(hi, g.sub_owner, h)
    ok = np.flatnonzero((lo > 100.0) & (hi - lo < 5.0))
    assert ok.size, "no plateau cell on this grid"
    return int(ok[0])


def _model_distance_m(g, c: int, pe: float, pn: float) -> float:
    """The distance the grid's path loss uses from cell c to the drone at (pe, pn)."""
    a_l = g._report_terms(pe, pn)[1]  # 10 n log10 d, (1, K, C)
    return float(10.0 ** (a_l[0, 0, c] / g.nk10[0, 0, 0]))


@pytest.mark.parametrize("offset_m", [0.0, 100.0, 300.0])
def test_the_distance_to_a_plateau_cell_is_the_worlds(offset_m):
    task = make_task("canyon")
    person = np.asarray(task.person_en_m)
    g = _refined(task, person + np.array([0.0, 400.0]))
    c = _plateau_cell(g)
    pe, pn = g.e[c] + offset_m, g.n[c]
    world = Channel(task.channel.terrain, (g.e[c], g.n[c]), altitude_m=task.altitude_m)
    d_world = float(np.linalg.norm(np.array([pe, pn, task.altitude_m]) - world.tx_enu_m))
    assert world.tx_enu_m[2] > 101.0  # the node stands on the plateau
    assert _model_distance_m(g, c, pe, pn) == pytest.approx(d_world, abs=3.0)
    # the rounds before: the flight altitude above every cell, metres to hundreds too far
    old = _refined(task, person + np.array([0.0, 400.0]), node_height_from_map=False)
    assert _model_distance_m(old, c, pe, pn) - d_world > 20.0
    assert np.all(old.v2 == old.alt2)


def test_a_floor_cell_sees_the_drone_from_the_floor_and_the_elevation_follows():
    task = make_task("canyon")
    person = np.asarray(task.person_en_m)
    g = _refined(task, person)
    c_floor = int(np.argmin(np.hypot(g.e - person[0], g.n - person[1])))
    c_high = _plateau_cell(g)
    # the node's height is its samples' weighed ground + 1 m, under the flight altitude
    v = np.sqrt(g.v2)
    assert v[c_floor] > v[c_high] + 100.0
    assert np.all((v > 0.0) & (v <= task.altitude_m))
    # at the same horizontal distance the plateau cell sees the drone lower: a wider spread
    d2 = np.array([200.0 ** 2 + g.v2[c_floor], 200.0 ** 2 + g.v2[c_high]])
    s_l, _ = g._sigmas(d2, g.v2[[c_floor, c_high]])
    assert s_l[1] > s_l[0] + 0.3
