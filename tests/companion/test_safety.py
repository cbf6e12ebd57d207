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
    sup = searching(assumed_brake_accel_m_s2=None)  # the ideal move: no stop to leave room for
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


@pytest.mark.parametrize("on_found, action", [("hold", Action.HOLD), ("return", Action.RTL)])
def test_a_found_approach_that_cannot_settle_holds_where_it_is_after_its_limit(on_found, action):
    """A vehicle that never settles within the tolerance (gusts, a wandering position) would
    otherwise fly the approach until the mission budget ran out. The limit is the flight at
    cruise speed (50 m: 2.5 s) plus found_settle_s (30 s) from the slot the find was declared in."""
    sup = searching(on_found=on_found, max_mission_s=1000.0)
    assert sup.on_slot(12.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    sup.on_policy((0.0, 0.0), (0.0, 0.0), True, (30.0, 40.0), ground_speed_m_s=0.0)
    for t in range(14, 45, 2):  # 15 m off and drifting: never within the 10 m tolerance
        d = sup.on_slot(float(t), (30.0 - 15.0, 40.0), True, 0.9, ground_speed_m_s=0.5)
        assert d.action is Action.VELOCITY and sup.phase is Phase.FOUND and not sup.found, t
    d = sup.on_slot(46.0, (15.0, 40.0), True, 0.9, ground_speed_m_s=0.5)
    assert d.action is action and sup.found and sup.phase is Phase.ENDED
    assert "did not settle" in sup.end_reason and "15 m off" in sup.end_reason


def test_a_found_approach_without_a_limit_goes_on_until_it_settles():
    sup = searching(on_found="hold", max_mission_s=1000.0, found_settle_s=None)
    sup.on_slot(12.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0)
    sup.on_policy((0.0, 0.0), (0.0, 0.0), True, (30.0, 40.0), ground_speed_m_s=0.0)
    assert sup.on_slot(200.0, (15.0, 40.0), True, 0.9, ground_speed_m_s=0.5).action is Action.VELOCITY
    assert sup.on_slot(202.0, (29.0, 40.0), True, 0.9, ground_speed_m_s=0.5).action is Action.HOLD and sup.found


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
    sup = searching(setpoint_hold_s=hold_s, assumed_brake_accel_m_s2=None)  # the ideal move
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


# -- the review's edge cases -------------------------------------------------------------------------
def _fly_slots(sup, pos, d, slots, t0=12.0, received=True):
    """Fly each directive for one slot (the ideal move) and hand the supervisor the next slot."""
    track = [pos]
    for i in range(slots):
        if d.action is not Action.VELOCITY:
            break
        pos = (pos[0] + d.vel_en_m_s[0] * 2.0, pos[1] + d.vel_en_m_s[1] * 2.0)
        track.append(pos)
        d = sup.on_slot(t0 + 2.0 * i, pos, received, 0.9, ground_speed_m_s=math.hypot(*d.vel_en_m_s))
    return d, pos, track


def test_a_found_just_inside_the_fence_is_held_as_near_as_the_clip_lets_the_drone_go():
    """An estimate in the fence's margin (inside the fence, beyond the disc the clip keeps the drone
    in) could never be reached: the drone stood at the margin, more than the hold tolerance away,
    until the mission budget ran out, and the found was never held nor reported."""
    sup = searching(setpoint_hold_s=5.0, max_mission_s=1e4)  # fence 1000 m, margin 40 m
    d = sup.on_policy((800.0, 0.0), (0.0, 0.0), True, (990.0, 0.0), ground_speed_m_s=0.0)
    d, pos, track = _fly_slots(sup, (800.0, 0.0), d, 60)
    assert d.action is Action.HOLD and sup.found, (d, pos)
    assert all(math.hypot(*p) <= 960.0 + 1e-6 for p in track)
    assert math.dist(pos, (990.0, 0.0)) <= 30.0 + 10.0  # as near as the margin allows


def test_the_lost_lora_pattern_near_the_fence_goes_on_round_the_square():
    """A corner of the expanding square beyond the clip's disc was never reached: the drone stood
    at the margin for the rest of the blackout instead of searching."""
    sup = searching(lost_lora_slots=1, setpoint_hold_s=5.0, max_mission_s=1e4)
    pos = (900.0, 0.0)
    assert sup.on_slot(12.0, pos, True, 0.9, ground_speed_m_s=0.0).action is Action.ASK_POLICY
    d = sup.on_slot(14.0, pos, False, 0.9, ground_speed_m_s=0.0)
    assert sup.phase is Phase.LORA_HOVER
    d, pos, track = _fly_slots(sup, pos, d, 80, t0=16.0, received=False)
    assert sup.phase is Phase.LORA_PATTERN and sup.pattern._index >= 6, (sup.pattern._index, pos)
    assert all(math.hypot(*p) <= 960.0 + 1e-6 for p in track)


def test_a_pilot_mode_seen_during_a_link_loss_releases_at_once():
    """The heartbeats that end a link loss carry the mode: a pilot's (or a failsafe's) mode is a
    release there and then, not ~0.4 s later when the heartbeat watch looks (zero setpoints
    streamed meanwhile)."""
    sup = searching()
    sup.on_link(False, None)
    d = sup.on_mode("POSCTL")
    assert d.action is Action.RELEASE and sup.released and not sup.commanding
    assert "not taking control back" in d.reason
    assert sup.on_link(True, "POSCTL").action is Action.NONE and sup.phase is Phase.ENDED
    still = searching()
    still.on_link(False, None)
    assert still.on_mode("OFFBOARD").action is Action.NONE and still.phase is Phase.LINK_LOST


def test_a_pilot_who_takes_over_while_our_hold_or_return_is_on_its_way_is_left_alone():
    """Once the supervisor has ended (Hold or return asked for), a mode other than the one asked
    for is someone else's: released, so that nothing more is sent (not the Hold, not a retry)."""
    sup = searching()
    sup.stop("operator stop (SIGTERM)")
    assert sup.on_mode("OFFBOARD").action is Action.NONE and not sup.released  # not left it yet
    d = sup.on_mode("POSCTL")
    assert d.action is Action.RELEASE and sup.released and "pilot override" in d.reason
    assert sup.end_reason.startswith("operator stop")  # why the search ended is kept
    sup = searching()
    sup.on_slot(110.0, (0.0, 0.0), True, 0.9, ground_speed_m_s=0.0)  # the budget: return
    assert sup.on_mode("RETURN_TO_LAUNCH").action is Action.NONE and not sup.released
    sup = searching()
    sup.on_late_decision()
    sup.on_late_decision()  # the watchdog's Hold
    assert sup.on_mode("HOLD").action is Action.NONE and not sup.released
    assert sup.on_mode("LAND").action is Action.RELEASE and sup.released  # a failsafe after it


def _furthest_stop(vehicle_accel_m_s2: float, hold_s: float = 5.0, **sup_kw) -> float:
    """Flying east at cruise from 600 m towards a 1000 m fence, slot by slot, until one decision
    is flown for the whole hold horizon (the watchdog's case) and then stopped, on the SITL's
    own kinematics with this acceleration limit: the furthest east the vehicle came to stand,
    over the slots that decision could be."""
    np = pytest.importorskip("numpy")
    from sitl.world.kinematics import STEP_S, MulticopterParams, MulticopterState, step

    def fly(s, vel, secs, p):
        for _ in range(round(secs / STEP_S)):
            s = step(s, np.array([vel]), STEP_S, p, alt_sp_m=300.0)
        return s

    p = MulticopterParams(accel_xy_m_s2=vehicle_accel_m_s2)
    worst = 0.0
    for k in range(4, 24):  # the decision of slot k is the one flown for the whole hold
        sup = searching(setpoint_hold_s=hold_s, **sup_kw)
        s = MulticopterState.at((600.0, 0.0), p, alt_m=300.0)
        s = MulticopterState(s.pos_enu_m, np.array([[20.0, 0.0, 0.0]]), s.battery_j, s.battery_capacity_j)
        for i in range(k + 1):
            pos = (float(s.pos_enu_m[0, 0]), float(s.pos_enu_m[0, 1]))
            d = sup.on_policy(pos, (20.0, 0.0), False, None,
                              ground_speed_m_s=float(np.hypot(*s.vel_enu_m_s[0, :2])))
            s = fly(s, d.vel_en_m_s, 2.0 if i < k else hold_s, p)
        s = fly(s, (0.0, 0.0), 12.0, p)  # then zero velocity until it stands
        worst = max(worst, float(s.pos_enu_m[0, 0]))
    return worst


def test_the_fence_clip_leaves_room_to_brake_from_cruise_speed():
    """The stop must stay inside the margin, left for the lags. The clip left no room for the
    braking distance (40 m from 20 m/s at the SITL's 5 m/s^2, 67 m at PX4's default MPC_ACC_HOR
    of 3 m/s^2): the SITL's own kinematics stopped at 988 m and 1007 m, past the 1000 m fence."""
    hold_s = 5.0
    for accel in (5.0, 3.0):
        worst = _furthest_stop(accel, hold_s, brake_accel_m_s2=accel)
        assert worst <= 1000.0 - 40.0 + 2.0, (accel, worst)
    # far from the fence nothing changes: the policy's cruise is not slowed
    sup = searching(setpoint_hold_s=hold_s, brake_accel_m_s2=3.0)
    assert sup.on_policy((0.0, 0.0), (20.0, 0.0), False, None, ground_speed_m_s=20.0).vel_en_m_s == (20.0, 0.0)


@pytest.mark.parametrize("vehicle_accel", [5.0, 3.0, 2.5])
def test_the_fence_clip_assumes_a_stop_when_the_vehicles_acceleration_is_not_known(vehicle_accel):
    """An autopilot that does not say its acceleration limit (no MPC_ACC_HOR): the clip plans
    the stop with the assumed 2.5 m/s^2, and the vehicle stands inside the margin for any limit
    down to that. Left to the margin alone, the stop from cruise carried a 3 m/s^2 vehicle 7 m
    and a 2.5 m/s^2 one 20 m past the 1000 m fence."""
    assert params().fence_brake_accel_m_s2 == 2.5
    assert _furthest_stop(vehicle_accel, brake_accel_m_s2=None) <= 1000.0 - 40.0 + 2.0
    left_to_margin = _furthest_stop(vehicle_accel, brake_accel_m_s2=None, assumed_brake_accel_m_s2=None)
    if vehicle_accel <= 3.0:
        assert left_to_margin > 1000.0
    # a known limit is used, not the assumption
    assert params(brake_accel_m_s2=4.0, assumed_brake_accel_m_s2=2.5).fence_brake_accel_m_s2 == 4.0


def _in_phase(phase: Phase, **kw) -> Supervisor:
    """A searching supervisor driven into ``phase`` the way a mission gets there."""
    sup = searching(lost_lora_slots=2, **kw)
    if phase is Phase.FOUND:
        sup.on_policy((0.0, 0.0), (0.0, 0.0), True, (300.0, 0.0), ground_speed_m_s=0.0)
    else:
        t = 2.0
        while sup.phase is not phase:
            sup.on_slot(t, (0.0, 0.0), False, 0.9, ground_speed_m_s=0.0)  # beacons lost: hover, then the pattern
            t += 2.0
            assert t < 40.0, f"never reached {phase}"
    assert sup.phase is phase
    return sup


@pytest.mark.parametrize("phase", [Phase.LORA_HOVER, Phase.LORA_PATTERN, Phase.FOUND])
def test_battery_and_budget_return_in_every_flying_phase(phase):
    """The test audit: a reserve or budget checked in the search alone passed every companion
    test; a drone in a long LoRa blackout, or flying to a found, would never have returned."""
    sup = _in_phase(phase)
    d = sup.on_slot(30.0, (10.0, 0.0), False, 0.2, ground_speed_m_s=5.0)
    assert d.action is Action.RTL and "battery" in d.reason
    sup = _in_phase(phase, max_mission_s=100.0)
    d = sup.on_slot(sup.t_start_s + 100.0, (10.0, 0.0), False, 0.9, ground_speed_m_s=5.0)
    assert d.action is Action.RTL and "budget" in d.reason
