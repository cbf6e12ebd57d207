"""The safety state machine, without a vehicle."""

import math

import pytest

from companion.config import Geofence
from companion.safety import Action, ExpandingSquare, Phase, SafetyParams, Supervisor, clip_to_fence


def params(**kw):
    base = dict(fence=Geofence((0.0, 0.0), 1000.0), speed_m_s=20.0, slot_s=2.0, max_mission_s=100.0,
                battery_reserve=0.25, lost_lora_slots=3, pattern_leg_m=80.0)
    base.update(kw)
    return SafetyParams(**base)


def searching(**kw) -> Supervisor:
    sup = Supervisor(params(**kw))
    sup.begin_offboard()
    sup.start(10.0, (0.0, 0.0))
    return sup


def test_clip_keeps_inside_and_scales_outward_moves():
    fence = Geofence((0.0, 0.0), 1000.0)
    vel, clipped = clip_to_fence(fence, (950.0, 0.0), (20.0, 0.0), 2.0, 40.0)
    assert clipped
    assert vel[0] == pytest.approx(5.0)  # 950 + 5 * 2 = 960 = radius - margin
    vel, clipped = clip_to_fence(fence, (0.0, 0.0), (20.0, 0.0), 2.0, 40.0)
    assert not clipped and vel == (20.0, 0.0)
    # outside the allowed disc: any move becomes a return toward the centre
    vel, clipped = clip_to_fence(fence, (0.0, 990.0), (20.0, 0.0), 2.0, 40.0)
    assert clipped and vel[1] == pytest.approx(-15.0) and vel[0] == pytest.approx(0.0)  # 30 m in 2 s
    vel, clipped = clip_to_fence(fence, (0.0, 3000.0), (20.0, 0.0), 2.0, 40.0)
    assert clipped and vel[1] == pytest.approx(-20.0)  # far outside: back at the commanded speed


def test_always_east_never_leaves_the_fence():
    sup = searching()
    pos = (0.0, 0.0)
    for _ in range(200):
        d = sup.on_policy(pos, (20.0, 0.0), False, None, ground_speed_m_s=20.0)
        assert d.action is Action.VELOCITY
        pos = (pos[0] + d.vel_en_m_s[0] * 2.0, pos[1] + d.vel_en_m_s[1] * 2.0)
        assert math.hypot(*pos) <= 1000.0 - 40.0 + 1e-6
    assert pos[0] > 900.0  # it did go east, up to the margin


def test_a_failsafe_hold_is_not_called_a_pilot_override():
    sup = searching()
    d = sup.on_mode("HOLD")
    assert d.action is Action.RELEASE and "pilot override" not in d.reason and "autopilot" in d.reason


def test_unrequested_mode_change_releases_for_good():
    sup = searching()
    assert sup.on_mode("OFFBOARD").action is Action.NONE
    d = sup.on_mode("POSCTL")
    assert d.action is Action.RELEASE and "pilot override" in d.reason
    assert not sup.commanding and sup.phase is Phase.ENDED
    # nothing afterwards brings commanding back
    assert sup.on_mode("OFFBOARD").action is Action.NONE
    assert sup.on_slot(20.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0).action is Action.NONE
    assert sup.on_policy((0.0, 0.0), (20.0, 0.0), False, None, ground_speed_m_s=0.0).action is Action.NONE
    assert not sup.commanding


def test_requested_hold_is_not_an_override():
    sup = searching()
    d = sup.stop("operator stop (SIGTERM)")
    assert d.action is Action.HOLD
    assert sup.on_mode("HOLD").action is Action.NONE
    assert sup.end_reason.startswith("operator stop")


def test_watchdog_zero_then_hold_and_reset_on_time():
    sup = searching()
    d = sup.on_late_decision()
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0)
    sup.on_decided()
    assert sup.on_late_decision().action is Action.VELOCITY  # count restarted
    d = sup.on_late_decision()
    assert d.action is Action.HOLD and sup.phase is Phase.ENDED


def test_lost_lora_hover_pattern_resume():
    sup = searching(lost_lora_slots=3)
    pos = (100.0, 50.0)
    assert sup.on_slot(12.0, pos, True, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    assert sup.on_slot(14.0, (120.0, 50.0), False, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    assert sup.on_slot(16.0, (140.0, 50.0), False, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    d = sup.on_slot(18.0, (160.0, 50.0), False, 0.9, ground_speed_m_s=0.0)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0) and sup.phase is Phase.LORA_HOVER
    d = sup.on_slot(20.0, (160.0, 50.0), False, 0.9, ground_speed_m_s=0.0)
    assert sup.phase is Phase.LORA_PATTERN
    assert sup.pattern.center_en_m == (100.0, 50.0)  # around the last good position
    assert d.action is Action.VELOCITY and math.hypot(*d.vel_en_m_s) == pytest.approx(20.0)
    d = sup.on_slot(22.0, (150.0, 60.0), True, 0.9, ground_speed_m_s=0.0)
    assert d.action is Action.ASK_POLICY and sup.phase is Phase.SEARCH and sup.lost_slots == 0


def test_expanding_square_legs_grow():
    sq = ExpandingSquare((0.0, 0.0), 100.0, 10.0)
    corners = [sq.waypoint(k) for k in range(6)]
    assert corners == [(0.0, 100.0), (100.0, 100.0), (100.0, -100.0), (-100.0, -100.0), (-100.0, 200.0),
                       (200.0, 200.0)]
    vel = sq.velocity((0.0, 95.0), 20.0)  # first corner reached: heads for the second (east)
    assert vel[0] > 19.0


def test_link_loss_pauses_and_resumes_only_in_offboard():
    sup = searching()
    d = sup.on_link(False, None)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0) and sup.phase is Phase.LINK_LOST
    assert sup.on_slot(30.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0).action is Action.NONE
    sup.on_link(True, "OFFBOARD")
    assert sup.phase is Phase.SEARCH and sup.commanding
    sup.on_link(False, None)
    d = sup.on_link(True, "HOLD")
    assert d.action is Action.RELEASE and not sup.commanding


def test_battery_and_budget_return():
    sup = searching()
    d = sup.on_slot(20.0, (0.0, 0.0), True, 0.2, ground_speed_m_s=0.0)
    assert d.action is Action.RTL and "battery" in d.reason
    sup = searching(max_mission_s=100.0)
    assert sup.on_slot(109.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    d = sup.on_slot(110.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0)
    assert d.action is Action.RTL and "budget" in d.reason
    assert sup.on_mode("RETURN_TO_LAUNCH").action is Action.NONE


def test_found_flies_to_estimate_then_holds():
    sup = searching(on_found="hold")
    d = sup.on_policy((0.0, 0.0), (0.0, 0.0), True, (30.0, 40.0), ground_speed_m_s=0.0)
    assert sup.phase is Phase.FOUND and d.action is Action.VELOCITY
    assert math.hypot(*d.vel_en_m_s) == pytest.approx(0.35 * 50.0)
    assert d.vel_en_m_s[1] / d.vel_en_m_s[0] == pytest.approx(40.0 / 30.0)
    d = sup.on_slot(14.0, (28.0, 38.0), True, 0.9, ground_speed_m_s=8.0)  # close but still moving fast
    assert d.action is Action.VELOCITY and sup.phase is Phase.FOUND
    d = sup.on_slot(16.0, (29.0, 39.0), True, 0.9, ground_speed_m_s=1.0)
    assert d.action is Action.HOLD and "found" in sup.end_reason


def test_a_found_declared_at_cruise_speed_over_the_estimate_slows_down_before_it_holds():
    """The slot the found is declared on is judged like the next: nearly still, or no Hold yet.
    A Hold entered at 20 m/s brakes to a stop tens of metres on (PX4's Loiter, the SITL's):
    the drone would stand outside the found radius of the person it was over."""
    sup = searching(on_found="hold")
    d = sup.on_policy((30.0, 40.0), (20.0, 0.0), True, (32.0, 41.0), ground_speed_m_s=20.0)
    assert d.action is Action.VELOCITY and sup.phase is Phase.FOUND and not sup.found
    assert math.hypot(*d.vel_en_m_s) < 1.0  # towards the estimate 2 m off, slowly
    d = sup.on_slot(14.0, (33.0, 41.0), True, 0.9, ground_speed_m_s=0.4)
    assert d.action is Action.HOLD and sup.found
    still = searching(on_found="hold")
    assert still.on_policy((30.0, 40.0), (0.0, 0.0), True, (32.0, 41.0), ground_speed_m_s=0.5).action is Action.HOLD


def test_an_unsure_found_is_a_look_and_the_search_goes_on():
    sup = searching()
    d = sup.on_look(400.0, 150.0)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0) and "look" in d.reason
    assert sup.phase is Phase.SEARCH and sup.commanding
    assert sup.on_slot(12.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY


def test_found_is_a_flag_set_by_the_found_hover_not_a_word_in_a_reason():
    sup = searching()
    sup.fail("policy bayes failed on slot 12: RuntimeError('no cell found with finite likelihood')")
    assert not sup.found
    sup = searching(on_found="return")
    sup.on_policy((0.0, 0.0), (0.0, 0.0), True, (30.0, 0.0), ground_speed_m_s=0.0)
    assert not sup.found  # flying to the estimate: not yet
    d = sup.on_slot(14.0, (29.0, 0.0), True, 0.9, ground_speed_m_s=0.5)
    assert d.action is Action.RTL and sup.found


def test_the_clip_horizon_is_the_longest_a_setpoint_is_flown():
    hold_s = 5.0  # 2.5 slots of 2 s
    sup = searching(setpoint_hold_s=hold_s)
    assert sup.p.horizon_s == hold_s and searching().p.horizon_s == 2.0  # default: one slot
    r_lim = 1000.0 - 40.0
    pos = (0.0, 0.0)
    for _ in range(200):  # east for ever, each setpoint flown for the whole hold
        d = sup.on_policy(pos, (20.0, 0.0), False, None, ground_speed_m_s=20.0)
        pos = (pos[0] + d.vel_en_m_s[0] * hold_s, pos[1] + d.vel_en_m_s[1] * hold_s)
        assert math.hypot(*pos) <= r_lim + 1e-6
    assert pos[0] > 900.0
    # the lost-LoRa search pattern and the approach to an estimate are clipped the same way
    d = sup.fence_directive((950.0, 0.0), (20.0, 0.0), "lost LoRa: search pattern")
    assert 950.0 + d.vel_en_m_s[0] * hold_s <= r_lim + 1e-6
