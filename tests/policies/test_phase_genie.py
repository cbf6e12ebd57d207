"""`scripts/phase_genie.py`: bayes with the oracle standing in for one phase of the search."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest
from scripts_testlib import load_script

from policies.bayes import BayesPolicy
from policies.evaluation import episode_task
from policies.rollout import run_episode
from policies.tasks import make_task

pg = load_script("phase_genie")


@pytest.fixture(scope="module")
def canyon():
    return episode_task(make_task("canyon"), 0, 0)


def test_the_near_genie_flies_bayes_until_the_near_field_then_straight_to_the_person(canyon):
    ref = run_episode(BayesPolicy(seed=0), canyon, seed=0, start_mode="bearing")
    genie = pg.PhaseGenie(near=True, seed=0)
    res = run_episode(genie, canyon, seed=0, start_mode="bearing")
    k = genie.switch_slot
    assert k is not None and 0 < k < ref.slots
    # bayes's own far field, command for command, up to the slot it left it
    np.testing.assert_array_equal(res.pos_en_m[: k + 1], ref.pos_en_m[: k + 1])
    # then the oracle: a full step closer every slot until the last one, and found
    step = canyon.speed_m_s * canyon.slot_s
    d = res.distance_m[k:]
    assert res.found and res.slots == k + math.ceil((d[0] - canyon.found_radius_m) / step) + 1
    assert np.all(np.diff(d[:-2]) == pytest.approx(-step))


def test_an_approach_genie_to_zero_metres_is_the_oracle_and_one_to_the_start_is_bayes(canyon):
    oracle = run_episode(pg.OraclePolicy(), canyon, seed=0, start_mode="bearing")
    ref = run_episode(BayesPolicy(seed=0), canyon, seed=0, start_mode="bearing")
    zero = run_episode(pg.PhaseGenie(approach_m=0.0, seed=0), canyon, seed=0, start_mode="bearing")
    start = run_episode(pg.PhaseGenie(approach_m=1e5, seed=0), canyon, seed=0, start_mode="bearing")
    assert zero.slots == oracle.slots and zero.found
    np.testing.assert_array_equal(zero.pos_en_m, oracle.pos_en_m)
    assert start.slots == ref.slots
    np.testing.assert_array_equal(start.pos_en_m, ref.pos_en_m)


def test_genies_are_parsed_and_a_bad_one_is_named():
    assert pg.parse_genie("near") == {"near": True}
    assert pg.parse_genie("approach:250") == {"approach_m": 250.0}
    for bad in ("far", "approach:", "approach:-5", "approach:x"):
        with pytest.raises(ValueError, match="expected near or approach"):
            pg.parse_genie(bad)
    with pytest.raises(ValueError, match="one of them"):
        pg.PhaseGenie()


def test_the_entry_point_prints_one_row_per_variant(capsys):
    assert pg.main(["--episodes", "2", "--genie", "approach:0", "--json", "--no-progress"]) == 0
    rows = [json.loads(x) for x in capsys.readouterr().out.splitlines()]
    assert [r["variant"] for r in rows] == ["oracle", "bayes", "approach:0"]
    by = {r["variant"]: r for r in rows}
    assert by["approach:0"]["slots_mean"] == by["oracle"]["slots_mean"]
    assert by["approach:0"]["oracle_ratio_median"] == 1.0 and by["bayes"]["delta_mean_vs_bayes"] == 0.0
    with pytest.raises(SystemExit) as exc:
        pg.main(["--genie", "sideways", "--no-progress"])
    assert exc.value.code == 2
