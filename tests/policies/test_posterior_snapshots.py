"""`scripts/posterior_snapshots.py`: the whole-area posterior at chosen slots of one search."""

from __future__ import annotations

import numpy as np
import pytest
from scripts_testlib import load_script

ps = load_script("posterior_snapshots")


def test_the_snapshots_are_the_whole_area_posterior_at_the_slots_asked():
    taken, task, found_at = ps.snapshots("canyon", 0, 2, [0, 5, 9999], {})
    assert [t[0] for t in taken] == [0, 5]  # a slot the search never reached is left out
    assert found_at <= task.max_slots
    for slot, grid, post, path in taken:
        assert post.shape == grid.e.shape and post.sum() == pytest.approx(1.0)
        assert np.all(post[~grid.inside] == 0.0)
        assert path.shape == (slot + 1, 2)  # the positions reported up to that slot
    assert not np.allclose(taken[0][2], taken[1][2])  # five reports later it has moved


def test_the_figure_is_written_with_a_row_per_arm(tmp_path, capsys):
    out = tmp_path / "p.png"
    assert ps.main(["--search", "1", "--slots", "0,3", "--arm", "a=", "--arm", "b=los_low_ground=false",
                    "--out", str(out)]) == 0
    assert out.stat().st_size > 10_000
    printed = capsys.readouterr().out
    assert "a: found at slot" in printed and "b: found at slot" in printed


def test_bad_slots_are_refused_with_the_option_named(tmp_path):
    with pytest.raises(SystemExit):
        ps.main(["--slots", "x,1", "--out", str(tmp_path / "p.png")])
