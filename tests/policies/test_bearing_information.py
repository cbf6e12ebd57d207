"""`scripts/bearing_information.py`: the Cramér-Rao bound on the bearing a path can give."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from scripts_testlib import load_script

ROOT = Path(__file__).resolve().parents[2]
SCRIPT = ROOT / "scripts" / "bearing_information.py"
bi = load_script("bearing_information")

FACTS = {"n": 2.2, "sigma0_db": 5.0, "sigma_floor_db": 1.5, "sigma_elevation_deg": 20.0,
         "decorrelation_m": 80.0, "fading_db": 1.08, "rounding_db": 0.29, "altitude_m": 300.0,
         "antenna_m": 1.0, "step_m": 40.0}


def bound(kind, slots, **kw):
    return bi.bearing_bound_deg(bi.flight_path(kind, slots, 40.0, **kw), 6000.0, FACTS)


def test_flying_straight_at_the_person_tells_nothing_about_the_bearing():
    assert bound("toward", 100) == (math.inf, math.inf)


def test_a_longer_leg_across_tells_more_and_unknown_radio_parameters_cost_information():
    short_genie, short_all = bound("across", 25)
    long_genie, long_all = bound("across", 100)
    assert long_genie < 0.5 * short_genie
    assert long_all < short_all
    assert short_all > short_genie and long_all > long_genie


def test_a_second_lap_of_the_same_circle_adds_almost_nothing():
    # the shadowing is a field over the ground: the second lap repeats the first one's
    # shadowing, only the fading is new
    lap = int(round(2 * math.pi * 500.0 / 40.0))
    one, _ = bound("circle", lap, circle_m=500.0)
    two, _ = bound("circle", 2 * lap, circle_m=500.0)
    assert two <= one
    assert two > 0.9 * one


def test_the_fading_spread_is_that_of_the_gamma_power_average():
    rng = np.random.default_rng(0)
    m = 16.6
    sample = 10 * np.log10(rng.gamma(m, 1 / m, 200_000))
    assert 10 / math.log(10) * math.sqrt(bi._trigamma(m)) == pytest.approx(sample.std(), rel=0.01)


def test_entry_point_json_and_a_clear_error():
    out = subprocess.run([sys.executable, str(SCRIPT), "--slots", "50", "--paths", "across,toward", "--json"],
                         capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [(r["path"], r["slots"]) for r in rows] == [("across", 50), ("toward", 50)]
    assert 20.0 < rows[0]["bearing_only_deg"] < rows[0]["all_unknown_deg"]
    assert rows[1]["bearing_only_deg"] is None
    bad = subprocess.run([sys.executable, str(SCRIPT), "--paths", "spiral"], capture_output=True, text=True,
                         cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "spiral" in bad.stderr


def near(kind, slots, size):
    return bi.position_bound_m(bi.near_pattern(kind, slots, 40.0, size), FACTS)


def test_near_patterns_start_on_their_shape_and_step_by_a_slot():
    for kind in bi.NEAR_PATTERNS:
        pts = bi.near_pattern(kind, 30, 40.0, 300.0)
        assert pts.shape == (31, 2)
        steps = np.hypot(*np.diff(pts, axis=0).T)
        assert steps.max() <= 40.0 + 1e-6
        assert np.abs(pts).max() <= 300.0 + 1e-6
    circle = bi.near_pattern("circle", 10, 40.0, 300.0)
    assert np.allclose(np.hypot(*circle.T), 300.0)


def test_the_position_bound_shrinks_with_flight_then_saturates_over_the_same_ground():
    # circling the same ground: after one lap the shadowing there is known and nothing new comes
    lap = int(round(2 * math.pi * 300.0 / 40.0))
    one_genie, one_all = near("circle", lap, 300.0)
    two_genie, _ = near("circle", 2 * lap, 300.0)
    short_genie, short_all = near("circle", 25, 300.0)
    assert short_genie > one_genie and short_all > one_all
    assert one_genie >= two_genie > 0.95 * one_genie
    assert one_all >= one_genie * (1 - 1e-9)  # equal once P0 and n are pinned down too
    # new ground (a wider star) keeps telling more than the same number of slots over a small one
    assert near("star", 400, 800.0)[0] < near("star", 400, 150.0)[0]


def test_entry_point_near_json():
    out = subprocess.run([sys.executable, str(SCRIPT), "--near", "--paths", "star", "--near-size", "300",
                          "--slots", "50,100", "--json"], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert out.returncode == 0, out.stderr
    rows = [json.loads(line) for line in out.stdout.splitlines()]
    assert [(r["pattern"], r["size_m"], r["slots"]) for r in rows] == [("star", 300.0, 50), ("star", 300.0, 100)]
    assert rows[1]["position_only_r95_m"] < rows[0]["position_only_r95_m"]
    assert rows[1]["all_unknown_r95_m"] >= rows[1]["position_only_r95_m"] - 0.01
    bad = subprocess.run([sys.executable, str(SCRIPT), "--near", "--paths", "across"], capture_output=True,
                         text=True, cwd=ROOT, timeout=120)
    assert bad.returncode == 2 and "across" in bad.stderr
