"""`scripts/other_worlds.py`: other geometries of a scenario, the person moved off the
generator's place, and the paired table."""

from __future__ import annotations

import math

import numpy as np
import pytest
from scripts_testlib import load_script

ow = load_script("other_worlds")


def test_a_moved_person_keeps_the_terrain_and_is_heard_from_the_new_place():
    base = ow.world("canyon", 3)
    moved = ow.world("canyon", 3, person_off_m=300.0)
    assert moved.channel.terrain is base.channel.terrain
    assert moved.person_en_m == pytest.approx((base.person_en_m[0], base.person_en_m[1] + 300.0))
    # on the canyon floor before, on the plateau after (the canyon's walls are 150 m)
    t = base.channel.terrain
    assert float(t.height_at(*base.person_en_m)) < 5.0 < 100.0 < float(t.height_at(*moved.person_en_m))
    above = np.array([[moved.person_en_m[0], moved.person_en_m[1], moved.altitude_m]])
    assert moved.peak_dbm == pytest.approx(float(moved.channel.mean_power_dbm(above)[0]))
    other = ow.world("canyon", 4)
    assert not np.array_equal(other.channel.terrain.height_at(0.0, np.linspace(-2000, 2000, 41)),
                              t.height_at(0.0, np.linspace(-2000, 2000, 41)))


def test_the_table_pairs_every_arm_with_the_first():
    rows = [{"geometry": 1, "search": 0, "oracle": 31, "a": 50, "b": 40},
            {"geometry": 1, "search": 1, "oracle": 31, "a": 601, "b": 61},
            {"geometry": 2, "search": 0, "oracle": 31, "a": 70, "b": 80}]
    text = ow.table(rows, ["a", "b"])
    lines = text.splitlines()
    assert lines[2].startswith("| 1 | 31 | 50 %, median 325.5") and "100 %, median 50.5, mean 50.5, Δ -275.0 ± 265.0" in lines[2]
    d = np.array([-10, -540, 10])
    assert lines[4].startswith("| all |") and f"Δ {d.mean():+.1f} ± {d.std(ddof=1) / math.sqrt(3):.1f}" in lines[4]


def test_the_entry_point_flies_each_arm_on_the_same_searches(capsys):
    assert ow.main(["--geometries", "2", "--episodes", "1", "--jobs", "1", "--arm", "default=",
                    "--arm", "again=", "--arm", "uniform=low_ground_prior=0", "--json"]) == 0
    out = [ln for ln in capsys.readouterr().out.splitlines() if ln.startswith("{")]
    assert len(out) == 1
    import json
    row = json.loads(out[0])
    assert row["geometry"] == 2 and row["oracle"] == 31 and 1 <= row["default"] <= 601 and 1 <= row["uniform"] <= 601
    # the same search for every arm: an arm repeated under another name flies it again to the slot,
    # and both are the search the script's world and seeds define, flown here independently
    from policies.registry import make
    from policies.rollout import run_episode

    task = ow.world("canyon", 2).with_shadow_seed(2 * 100003 + 0)
    alone = run_episode(make("bayes"), task, seed=0, start_mode="bearing").slots
    assert row["again"] == row["default"] == alone
    with pytest.raises(SystemExit):
        ow.main(["--arm", "bad=nope=1"])
