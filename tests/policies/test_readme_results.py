"""`scripts/readme_results.py`: the README's table keeps a half-slot median (336.5 had read 336:
`:.0f` rounds a half to even) and shows a whole one without a decimal."""

from __future__ import annotations

from scripts_testlib import load_script

rr = load_script("readme_results")


def _row(median, p90):
    return {"scenario": "plain", "policy": "bayes", "episodes": 200, "success_rate": 0.985,
            "slots_median": median, "slots_p90": p90, "oracle_ratio_median": 2.24, "trajectory_gap_m": 900.0,
            "estimate_error_m": 30.0, "paper_slots": None, "paper_gap_m": None}


def test_half_slot_medians_are_kept_and_whole_ones_have_no_decimal():
    line = rr.markdown_table([_row(336.5, 452.5)]).splitlines()[-1]
    cells = [c.strip() for c in line.split("|")]
    assert "336.5" in cells and "452.5" in cells
    line = rr.markdown_table([_row(43.0, 56.0)]).splitlines()[-1]
    cells = [c.strip() for c in line.split("|")]
    assert "43" in cells and "56" in cells and "43.0" not in cells
