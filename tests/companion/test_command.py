"""The judgement of a policy's command (``companion.command.CommandMixin._on_command``), without a
vehicle: a move, a look the simulated camera sees nobody at, a look confirmed by it, and a look
judged by the estimate's 95 % radius. A real Supervisor makes the directives."""

import math
from types import SimpleNamespace

import pytest

from companion.command import CommandMixin
from companion.config import Geofence
from companion.safety import Action, Phase, SafetyParams, Supervisor
from policies.api import Command, Estimate


class _Mission(CommandMixin):
    """The parts of a Mission the judgement reads: config, policy, worker, vehicle, supervisor."""

    def __init__(self, est: Estimate | None, look_confirm: str = "simulated-camera",
                 truth=(0.0, 0.0), ground_speed=0.0):
        self.cfg = SimpleNamespace(look_confirm=look_confirm, truth_en_m=truth, found_radius_m=50.0,
                                   found_max_radius95_m=60.0, policy="test_policy")
        self.policy = SimpleNamespace(estimate=lambda: est)
        self.worker = SimpleNamespace(history_len=3)
        self.history = [None] * 3
        self.vehicle = SimpleNamespace(state=SimpleNamespace(home_lat_deg=math.nan, home_lon_deg=math.nan))
        self.sup = Supervisor(SafetyParams(fence=Geofence((0.0, 0.0), 2000.0), speed_m_s=20.0, slot_s=2.0,
                                           max_mission_s=600.0, battery_reserve=0.25, lost_lora_slots=3,
                                           pattern_leg_m=80.0))
        self.sup.begin_offboard()
        self.sup.start(0.0, (500.0, 0.0))
        self.estimate = None
        self.policy_error = None
        self.events = []
        self._speed = ground_speed

    def _ground_speed_m_s(self) -> float:
        return self._speed

    def _event(self, text, **fields):
        self.events.append(text)


def _cmd(found: bool, vel=(0.0, 0.0)) -> Command:
    return Command(vel, None, found, {})


def test_a_move_is_the_supervisors_velocity_and_recorded():
    m = _Mission(est=None, ground_speed=19.5)
    entry = {}
    d = m._on_command(3, _cmd(False, (20.0, 0.0)), (100.0, 0.0), entry)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (20.0, 0.0)
    assert entry["found"] is False and entry["found_accepted"] is False
    assert entry["ground_speed_m_s"] == 19.5 and "look_seen" not in entry
    assert m.sup.phase is Phase.SEARCH and m.estimate is None


def test_a_look_the_camera_sees_nobody_at_hovers_and_the_search_goes_on():
    m = _Mission(est=Estimate(200.0, 0.0, 30.0), truth=(0.0, 0.0), ground_speed=18.0)
    entry = {}
    d = m._on_command(4, _cmd(True), (210.0, 0.0), entry)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0)
    assert entry["look_seen"] is False and entry["found_accepted"] is False
    assert entry["ground_speed_m_s"] == 18.0  # recorded on a look slot too
    assert m.sup.phase is Phase.SEARCH and m.estimate is None
    assert "camera sees nobody" in m.sup.events[-1]


def test_a_look_is_judged_where_the_drone_will_hold_not_where_it_decided():
    # the drone decides 40 m east of the person; the policy's point (inside the footprint) is
    # 40 m further east: the Supervisor would hold there, 80 m from the person, so the camera
    # sees nobody (judged at the drone's position, it would have been a found held 80 m off)
    m = _Mission(est=Estimate(80.0, 0.0, 30.0), truth=(0.0, 0.0))
    entry = {}
    d = m._on_command(5, _cmd(True), (40.0, 0.0), entry)
    assert entry["look_seen"] is False and not entry["found_accepted"]
    assert d.vel_en_m_s == (0.0, 0.0) and m.sup.phase is Phase.SEARCH


def test_a_confirmed_look_holds_at_the_policys_point_within_the_footprint():
    m = _Mission(est=Estimate(20.0, 10.0, 30.0), truth=(0.0, 0.0), ground_speed=0.5)
    entry = {}
    m._on_command(6, _cmd(True), (30.0, 0.0), entry)
    assert entry["look_seen"] is True and entry["found_accepted"] is True
    assert m.sup.phase is Phase.FOUND and m.sup.found_target_en_m == (20.0, 10.0)
    assert m.estimate["east_m"] == 20.0 and m.estimate["north_m"] == 10.0
    assert m.estimate["radius95_m"] == 50.0  # the camera's footprint, not the policy's radius


def test_a_policy_point_outside_the_footprint_is_replaced_by_the_drones_position():
    m = _Mission(est=Estimate(300.0, 0.0, 30.0), truth=(0.0, 0.0), ground_speed=0.5)
    entry = {}
    m._on_command(7, _cmd(True), (10.0, 0.0), entry)
    assert entry["found_accepted"] is True
    assert m.sup.found_target_en_m == (10.0, 0.0)
    assert (m.estimate["east_m"], m.estimate["north_m"]) == (10.0, 0.0)


def test_without_a_camera_the_95_radius_decides():
    sure = _Mission(est=Estimate(5.0, 0.0, 40.0), look_confirm="none", truth=None)
    entry = {}
    sure._on_command(8, _cmd(True), (5.0, 0.0), entry)
    # over the estimate and still: held at once, the search ended as found
    assert entry["found_accepted"] is True and sure.sup.found and sure.sup.phase is Phase.ENDED
    assert sure.estimate["radius95_m"] == 40.0

    unsure = _Mission(est=Estimate(5.0, 0.0, 90.0), look_confirm="none", truth=None)
    entry = {}
    d = unsure._on_command(8, _cmd(True), (5.0, 0.0), entry)
    assert entry["found_accepted"] is False and unsure.sup.phase is Phase.SEARCH
    assert d.vel_en_m_s == (0.0, 0.0) and "95% radius of 90 m" in unsure.sup.events[-1]


def test_a_late_decision_carried_over_is_marked():
    m = _Mission(est=None)
    m.history = [None] * 5  # two reports arrived since the decision's history
    entry = {}
    m._on_command(9, _cmd(False, (0.0, 20.0)), (0.0, 0.0), entry)
    assert entry["carried_over"] is True and entry["history_len"] == 3
    assert "late decision" in m.events[-1]


def test_a_velocity_that_is_not_finite_is_a_policy_error_and_holds():
    """A NaN in the policy's velocity went through the fence clip as NaN and on to the vehicle as
    the setpoint; it is the policy's error (exit 2): Hold, with the error named."""
    for vel in ((math.nan, 0.0), (20.0, math.inf)):
        m = _Mission(est=None)
        entry = {}
        d = m._on_command(3, _cmd(False, vel), (100.0, 0.0), entry)
        assert d.action is Action.HOLD and m.sup.phase is Phase.ENDED, d
        assert m.policy_error is not None and "not finite" in m.policy_error


def test_a_found_whose_estimate_is_not_finite_is_not_a_found():
    """Without a camera a found was accepted on a NaN position with a small radius: the search
    ended and PERSON FOUND went out with lat/lon NaN. It is a look (hover, search on) instead."""
    m = _Mission(est=Estimate(math.nan, math.nan, 40.0), look_confirm="none", truth=None)
    entry = {}
    d = m._on_command(8, _cmd(True), (5.0, 0.0), entry)
    assert entry["found_accepted"] is False and m.estimate is None
    assert m.sup.phase is Phase.SEARCH and d.vel_en_m_s == (0.0, 0.0)
    assert "not finite" in m.sup.events[-1]


def test_the_camera_judges_a_look_near_the_fence_where_the_drone_can_hold():
    """The estimate lies in the fence's margin: the drone holds at the nearest point the clip lets
    it reach (40 m short of it), so the camera is asked there, not at the estimate."""
    # fence 2000 m, margin 40 m: the drone can go to 1960 m east; the person 75 m beyond that
    m = _Mission(est=Estimate(1995.0, 0.0, 30.0), truth=(2035.0, 0.0), ground_speed=0.5)
    entry = {}
    d = m._on_command(9, _cmd(True), (1950.0, 0.0), entry)
    assert entry["look_seen"] is False and not entry["found_accepted"], entry
    assert m.sup.phase is Phase.SEARCH and d.vel_en_m_s == (0.0, 0.0)
    seen = _Mission(est=Estimate(1995.0, 0.0, 30.0), truth=(1985.0, 0.0), ground_speed=0.5)
    seen._on_command(9, _cmd(True), (1950.0, 0.0), {})
    assert seen.sup.found and seen.sup.found_target_en_m == pytest.approx((1960.0, 0.0))  # (10 m: held)
    assert seen.estimate["east_m"] == pytest.approx(1960.0)
