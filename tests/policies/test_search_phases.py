"""`scripts/search_phases.py`: cutting a search into approach phases, and its entry point."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
from scripts_testlib import load_script

from policies.rollout import EpisodeResult

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "search_phases.py"
sp = load_script("search_phases")


def episode(distances, found: bool, slots: int) -> EpisodeResult:
    d = np.asarray(distances, dtype=float)
    return EpisodeResult(found=found, slots=slots, pos_en_m=np.zeros((d.size, 2)), prx_dbm=np.zeros(d.size),
                         distance_m=d, estimate_error_m=float("nan"), estimate_radius95_m=float("nan"))


def test_marks_are_first_crossings_and_a_failed_search_spends_the_battery_where_it_stuck():
    # 1000 m away; half (500 m) first at slot 3, 200 m at slot 5, found at slot 7
    ep = episode([1000, 900, 600, 480, 450, 150, 60, 40], True, 7)
    names, cuts = sp.phase_marks(ep, [400.0, 200.0], budget=20)
    assert names == ["to half the start distance", "to within 400 m", "to within 200 m", "to found (the look)"]
    assert cuts == [3, 5, 5, 7]
    # never closer than 450 m, not found: the rest of the battery (20 + 1) is spent going to 400 m
    lost = episode([1000, 800, 450, 470], False, 21)
    _, spent = sp.phases([lost], [400.0, 200.0], budget=20)
    assert spent.tolist() == [[2, 19, 0, 0]] and spent.sum() == 21
    # a mark above half the start distance does not cut the search
    names, _ = sp.phase_marks(ep, [800.0], budget=20)
    assert names == ["to half the start distance", "to found (the look)"]


def test_entry_point_phases_add_up_to_the_searches(tmp_path):
    proc = subprocess.run([sys.executable, str(SCRIPT), "--policy", "greedy", "--episodes", "2", "--json",
                           "--no-progress", "--out", str(tmp_path)], cwd=ROOT, capture_output=True, text=True,
                          timeout=240)
    assert proc.returncode == 0, proc.stderr[-2000:]
    (row,) = [json.loads(line) for line in proc.stdout.splitlines() if line.startswith("{")]
    assert row["policy"] == "greedy" and row["scenario"] == "canyon" and row["episodes"] == 2
    assert abs(sum(p["slots_mean"] for p in row["phases"]) - row["slots_mean"]) < 1e-9
    # the canyon's oracle flies straight to the person: 31 slots, the find included
    assert abs(sum(p["oracle_slots_mean"] for p in row["phases"]) - 31.0) < 1e-9
    assert (tmp_path / "search_phases.png").stat().st_size > 10_000
    bad = subprocess.run([sys.executable, str(SCRIPT), "--policy", "oracle", "--episodes", "1"], cwd=ROOT,
                         capture_output=True, text=True, timeout=60)
    assert bad.returncode == 2 and "oracle" in bad.stderr
