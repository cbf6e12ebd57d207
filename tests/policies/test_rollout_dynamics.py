"""``run_episode(dynamics="multicopter")``: the slot move flown through the SITL vehicle's
kinematics, so a start from rest, a turn and a stop cost what they cost in the closed loop."""

from __future__ import annotations

import math

import numpy as np
import pytest

import policies
from policies.api import Command
from policies.rollout import run_episode
from policies.tasks import make_task


class _Script:
    """Flies a fixed list of velocities, then hovers."""

    name = "script"

    def __init__(self, vels):
        self.vels = list(vels)

    def reset(self, ctx, seed=None):
        self.i = 0

    def act(self, history):
        v = self.vels[self.i] if self.i < len(self.vels) else (0.0, 0.0)
        self.i += 1
        return Command(v, None, False, {})

    def estimate(self):
        return None


def _flown(vels, dynamics):
    task = make_task("plain", person_en_m=(5000.0, 0.0), start_en_m=(0.0, 0.0))
    return run_episode(_Script(vels), task, seed=0, max_slots=len(vels) + 4, dynamics=dynamics).pos_en_m


def test_ideal_is_the_environments_move_and_multicopter_accelerates_from_rest():
    east = [(20.0, 0.0)] * 6
    ideal, kin = _flown(east, "ideal"), _flown(east, "multicopter")
    np.testing.assert_allclose(np.diff(ideal[:7, 0]), 40.0)
    steps = np.diff(kin[:7, 0])
    # 5 m/s^2 from rest: under 40 m in the first slot, the cruise after a few slots
    assert steps[0] < 15.0 and steps[1] < 40.0
    assert abs(steps[-1] - 40.0) < 0.5
    assert np.all(np.diff(steps) >= -1e-9)


def test_a_reversal_costs_several_slots_in_flight_and_none_ideally():
    vels = [(20.0, 0.0)] * 8 + [(-20.0, 0.0)] * 8
    ideal, kin = _flown(vels, "ideal"), _flown(vels, "multicopter")
    assert ideal[16, 0] == pytest.approx(0.0, abs=1e-9)
    # the vehicle turns at 5 m/s^2: 8 s to go from +20 to -20 m/s, and it overshoots
    turn = np.diff(kin[8:14, 0])  # about +30, +10, -10, -30, -40 m
    assert turn[0] > 0.0 and turn[-1] < -35.0
    assert ideal[:, 0].max() == ideal[8, 0] and kin[:, 0].max() > kin[8, 0] + 35.0  # the overshoot
    assert kin[16, 0] > 60.0


def test_the_oracle_pays_the_start_transient_and_bayes_finds_the_person_in_flight():
    task = make_task("plain", person_en_m=(600.0, -800.0), start_en_m=(0.0, 0.0))
    ideal = run_episode(policies.make("oracle"), task, seed=0)
    kin = run_episode(policies.make("oracle"), task, seed=0, dynamics="multicopter")
    assert ideal.found and kin.found
    assert ideal.slots == math.ceil(1000.0 / 40.0)
    assert 0 < kin.slots - ideal.slots <= 2  # the start from rest and the brake before the hover
    res = run_episode(policies.make("bayes"), make_task("canyon"), seed=3, start_mode="scenario",
                      dynamics="multicopter")
    assert res.found and res.distance_m[-1] <= 50.0


def test_the_geofence_holds_a_vehicle_flying_outward():
    task = make_task("plain", person_en_m=(5000.0, 0.0), start_en_m=(0.0, 0.0), fence_radius_m=300.0)
    pos = run_episode(_Script([(20.0, 0.0)] * 15), task, seed=0, max_slots=15, dynamics="multicopter").pos_en_m
    assert np.hypot(pos[:, 0], pos[:, 1]).max() <= 300.0 + 1e-6


def test_an_unknown_dynamics_is_a_clear_error():
    with pytest.raises(ValueError, match="dynamics must be one of"):
        run_episode(policies.make("oracle"), make_task("plain"), seed=0, dynamics="rocket")
