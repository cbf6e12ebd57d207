"""The vehicle's flight logic without sockets: modes, setpoints, failsafes, geofence, battery."""

from __future__ import annotations

import math

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.vehicle.autopilot import ACCEPTED, TEMPORARILY_REJECTED, Autopilot
from sitl.vehicle.modes import FlightMode
from sitl.vehicle.params import ParamStore, default_params
from sitl.vehicle.telemetry import Home, TelemetryBuilder

DT_S = 0.05  # the vehicle's physics step (sitl.vehicle.server.PHYSICS_DT_S)
VEL_ONLY = 0b110111000111
POS_ONLY = 0b110111111000
POS_VEL = 0b110111000000


def make(alt_m: float = 30.0, fence_m: float = 0.0) -> Autopilot:
    return Autopilot(ParamStore(default_params(alt_m, 20.0, fence_m)))


def run(ap: Autopilot, seconds: float, setpoint=None) -> None:
    """Step the vehicle, resending ``setpoint`` (frame, mask, pos, vel) every step (20 Hz, like MAVSDK)."""
    steps = int(round(seconds / DT_S))
    for _ in range(steps):
        if setpoint is not None:
            frame, mask, pos, vel = setpoint
            ap.on_setpoint(frame, mask, pos, vel, 0.0, 0.0)
        ap.step(DT_S)


def airborne(alt_m: float = 30.0, **kw) -> Autopilot:
    ap = make(alt_m, **kw)
    assert ap.arm() == ACCEPTED
    assert ap.takeoff() == ACCEPTED
    run(ap, alt_m / 5.0 + 5.0)
    assert ap.mode is FlightMode.HOLD
    return ap


def test_custom_mode_encoding_matches_px4():
    assert FlightMode.OFFBOARD.custom_mode == 6 << 16
    assert FlightMode.POSCTL.custom_mode == 3 << 16
    assert FlightMode.TAKEOFF.custom_mode == (4 << 16) | (2 << 24)
    assert FlightMode.HOLD.custom_mode == (4 << 16) | (3 << 24)
    assert FlightMode.RTL.custom_mode == (4 << 16) | (5 << 24)
    assert FlightMode.LAND.custom_mode == (4 << 16) | (6 << 24)
    for mode in FlightMode:
        assert FlightMode.from_custom_mode(mode.custom_mode) is mode
    assert FlightMode.from_main_sub(4, 4) is None  # AUTO.MISSION: not flown by this vehicle


def test_takeoff_climbs_to_mis_takeoff_alt_then_holds():
    ap = airborne(30.0)
    assert ap.pos_enu_m[2] == pytest.approx(30.0, abs=0.5)
    assert ap.landed_state == mav.MAV_LANDED_STATE_IN_AIR
    run(ap, 10.0)
    assert ap.pos_enu_m[2] == pytest.approx(30.0, abs=0.5)
    assert np.hypot(*ap.pos_enu_m[:2]) < 0.01


def test_takeoff_param7_overrides_and_a_disarmed_takeoff_climbs_once_armed():
    ap = make()
    assert ap.takeoff(12.0) == ACCEPTED and not ap.armed  # PX4: AUTO.TAKEOFF; the arm then climbs
    ap.arm()
    run(ap, 8.0)
    assert ap.pos_enu_m[2] == pytest.approx(12.0, abs=0.5)


def test_offboard_needs_one_second_of_stream_and_times_out_to_hold_then_action():
    ap = airborne()
    sp = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (3.0, 0.0, 0.0))
    run(ap, 0.5, sp)
    assert ap.set_mode(FlightMode.OFFBOARD) == TEMPORARILY_REJECTED  # (PX4's Commander: a state refusal)
    run(ap, 0.6, sp)
    assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
    run(ap, 5.0, sp)
    assert ap.vel_enu_m_s[1] == pytest.approx(3.0, abs=0.05)
    run(ap, 1.2)  # no more setpoints: COM_OF_LOSS_T = 1 s
    assert ap.mode is FlightMode.HOLD
    run(ap, 5.0)  # COM_FAIL_ACT_T later, COM_OBL_RC_ACT = 0: Position mode
    assert ap.mode is FlightMode.POSCTL
    ap.params.set("COM_OBL_RC_ACT", 3)
    run(ap, 1.2, sp)
    assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
    run(ap, 7.0)
    assert ap.mode is FlightMode.RTL


def test_position_setpoint_is_flown_to_and_held():
    ap = airborne()
    sp = (mav.MAV_FRAME_LOCAL_NED, POS_ONLY, (50.0, -20.0, -45.0), (0, 0, 0))
    run(ap, 1.2, sp)
    assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
    run(ap, 30.0, sp)
    np.testing.assert_allclose(ap.pos_enu_m, [-20.0, 50.0, 45.0], atol=0.3)


def test_velocity_with_position_feedforward_and_speed_limit():
    ap = airborne()
    ap.params.set("MPC_XY_VEL_MAX", 10.0)
    alt0_m = ap.pos_enu_m[2]
    sp = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (30.0, 0.0, 0.0))
    run(ap, 1.2, sp)
    ap.set_mode(FlightMode.OFFBOARD)
    run(ap, 10.0, sp)
    assert np.hypot(*ap.vel_enu_m_s[:2]) == pytest.approx(10.0, abs=0.05)
    assert ap.pos_enu_m[2] == pytest.approx(alt0_m, abs=0.05)  # altitude held without a z setpoint
    north_m = ap.pos_enu_m[1]
    both = (mav.MAV_FRAME_LOCAL_NED, POS_VEL, (north_m + 100.0, 0.0, -30.0), (2.0, 0.0, 0.0))
    run(ap, 40.0, both)
    # velocity feed-forward plus position feedback settles where P * error cancels the feed-forward
    assert ap.pos_enu_m[1] == pytest.approx(north_m + 100.0 + 2.0, abs=0.5)


def test_body_frame_velocity_is_rotated_by_yaw():
    ap = airborne()
    ap.yaw_rad = math.pi / 2  # facing east
    sp = (mav.MAV_FRAME_BODY_NED, VEL_ONLY | 1024, (0, 0, 0), (4.0, 0.0, 0.0))
    run(ap, 1.2, sp)
    ap.set_mode(FlightMode.OFFBOARD)
    run(ap, 5.0, sp)
    assert ap.vel_enu_m_s[0] == pytest.approx(4.0, abs=0.05)
    assert abs(ap.vel_enu_m_s[1]) < 0.05


def test_unflyable_setpoints_are_refused():
    ap = airborne()
    assert not ap.on_setpoint(mav.MAV_FRAME_GLOBAL_INT, VEL_ONLY, (0, 0, 0), (1, 0, 0), 0, 0)
    assert not ap.on_setpoint(mav.MAV_FRAME_LOCAL_NED, 0b110000111111, (0, 0, 0), (0, 0, 0), 0, 0)


def test_rtl_climbs_returns_lands_and_disarms():
    ap = airborne(30.0)
    sp = (mav.MAV_FRAME_LOCAL_NED, POS_ONLY, (300.0, 100.0, -30.0), (0, 0, 0))
    run(ap, 1.2, sp)
    ap.set_mode(FlightMode.OFFBOARD)
    run(ap, 40.0, sp)
    assert ap.set_mode(FlightMode.RTL) == ACCEPTED
    peak = 0.0
    for _ in range(200):
        run(ap, 1.0)
        peak = max(peak, ap.pos_enu_m[2])
        if not ap.armed:
            break
    assert peak == pytest.approx(ap.params["RTL_RETURN_ALT"], abs=1.0)
    assert not ap.armed
    assert np.hypot(*ap.pos_enu_m[:2]) < 1.0 and ap.pos_enu_m[2] == 0.0
    assert ap.landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_geofence_breach_triggers_gf_action():
    ap = airborne(30.0, fence_m=100.0)
    sp = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (10.0, 0.0, 0.0))
    run(ap, 1.2, sp)
    ap.set_mode(FlightMode.OFFBOARD)
    run(ap, 20.0, sp)
    assert ap.mode is FlightMode.HOLD  # GF_ACTION = 2
    assert any("Geofence" in text for _, text in ap.events)
    assert np.hypot(*ap.pos_enu_m[:2]) < 130.0


def test_disarm_in_air_denied_unless_forced_and_preflight_auto_disarm():
    ap = airborne()
    assert ap.disarm() == TEMPORARILY_REJECTED and ap.armed
    ground = make()
    ground.arm()
    run(ground, 10.5)
    assert not ground.armed  # COM_DISARM_PRFLT


def test_gps_loss_in_flight_lands_and_blocks_arming():
    ap = airborne()
    ap.params.set("SYS_FAILURE_EN", 1)
    assert ap.inject_failure(mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF) == ACCEPTED
    run(ap, 0.1)
    assert ap.mode is FlightMode.LAND
    run(ap, 40.0)
    assert not ap.armed
    assert ap.arm() == TEMPORARILY_REJECTED


def test_hover_drains_the_battery_in_about_25_minutes_and_critical_level_returns():
    ap = airborne(30.0)
    sp = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (0.0, 0.0, 0.0))
    run(ap, 1.2, sp)
    ap.set_mode(FlightMode.OFFBOARD)
    frac0 = ap.battery_fraction
    run(ap, 60.0, sp)
    per_min = frac0 - ap.battery_fraction
    assert 1.0 / per_min == pytest.approx(25.0, rel=0.1)  # hover draws 400 W of 500 W cruise
    # and it is the battery integration that gives it: the model's own hover power against its capacity
    kp = ap._kin_params()
    assert 1.0 / per_min == pytest.approx(kp.battery_capacity_j / kp.hover_power_w / 60.0, rel=0.02)
    ap.kin_state = type(ap.kin_state)(ap.kin_state.pos_enu_m, ap.kin_state.vel_enu_m_s,
                                      ap.kin_state.battery_capacity_j * 0.05, ap.kin_state.battery_capacity_j)
    run(ap, 0.5, sp)
    assert ap.mode is FlightMode.RTL


def test_gusts_push_a_hovering_vehicle_and_wind_costs_energy():
    calm, gusty = airborne(), Autopilot(ParamStore(default_params(30.0, 20.0, 0.0)), gust_sigma_m_s=3.0,
                                        rng=np.random.default_rng(1))
    gusty.arm()
    gusty.takeoff()
    run(gusty, 20.0)
    drift_m = []
    for _ in range(30):
        run(gusty, 1.0)
        drift_m.append(float(np.hypot(*(gusty.pos_enu_m[:2] - gusty._hold_enu_m[:2]))))
    assert max(drift_m) > 0.2  # the hold loop fights the gusts but they move it
    assert max(drift_m) < 20.0
    windy = Autopilot(ParamStore(default_params(30.0, 20.0, 0.0)), wind_en_m_s=(8.0, 0.0))
    windy.arm()
    windy.takeoff()
    run(calm, 30.0)
    run(windy, 16.0 + 30.0)
    assert windy.power_w() == pytest.approx(calm.power_w() + 100.0 * (8.0 / 20.0) ** 2)
    assert np.hypot(*windy.pos_enu_m[:2]) < 0.01  # the constant wind is trimmed out


# ----- review r29: inputs a companion or a GCS may send, and the modes' sequences ----------------
def _fly_setpoint(ap: Autopilot, mask: int, pos, vel, yaw_rad: float, yaw_rate_rad_s: float, seconds: float,
                  tm=None) -> None:
    """Stream one setpoint at 20 Hz, going OFFBOARD after 1.2 s; builds telemetry each step when tm is given."""
    m = mav.MAVLink(None, 1, 1)
    for i in range(int(round(seconds / DT_S))):
        ap.on_setpoint(mav.MAV_FRAME_LOCAL_NED, mask, pos, vel, yaw_rad, yaw_rate_rad_s)
        if i == int(round(1.2 / DT_S)):
            assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
        ap.step(DT_S)
        if tm is not None:  # what the server does next: this is where a NaN position crashed it
            for msg_id in (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, mav.MAVLINK_MSG_ID_ATTITUDE,
                           mav.MAVLINK_MSG_ID_GPS_RAW_INT, mav.MAVLINK_MSG_ID_VFR_HUD):
                tm.build(m, msg_id).pack(m)


@pytest.mark.parametrize("field", ["x", "z", "vx", "yaw", "yaw_rate"])
def test_a_nan_in_a_used_setpoint_field_leaves_that_axis_uncontrolled(field):
    """PX4's NaN convention: the axis is not controlled (stops, holds its altitude, keeps its heading);
    the vehicle neither takes NaN into its state nor spins."""
    ap = airborne(30.0)
    ap.yaw_rad = 0.3
    here = ap.pos_enu_m.copy()
    nan = math.nan
    yaw_used, yaw_rate_used = POS_ONLY & ~1024, POS_ONLY & ~2048
    cases = {  # mask, (x, y, z), (vx, vy, vz), yaw, yaw rate
        "x": (yaw_used, (nan, here[0], -30.0), (0, 0, 0), 0.3, 0.0),
        "z": (yaw_used, (here[1], here[0], nan), (0, 0, 0), 0.3, 0.0),
        "vx": (VEL_ONLY, (0, 0, 0), (nan, 0.0, 0.0), 0.0, 0.0),
        "yaw": (yaw_used, (here[1], here[0], -30.0), (0, 0, 0), nan, 0.0),
        "yaw_rate": (yaw_rate_used, (here[1], here[0], -30.0), (0, 0, 0), 0.0, nan),
    }
    mask, pos, vel, yaw, yaw_rate = cases[field]
    _fly_setpoint(ap, mask, pos, vel, yaw, yaw_rate, 10.0, tm=TelemetryBuilder(ap, Home(31.5, 50.0), 1.7e9))
    assert ap.mode is FlightMode.OFFBOARD
    assert np.isfinite(ap.pos_enu_m).all() and np.isfinite(ap.vel_enu_m_s).all()
    assert np.hypot(*(ap.pos_enu_m[:2] - here[:2])) < 1.0
    assert ap.pos_enu_m[2] == pytest.approx(30.0, abs=0.5)
    assert ap.yaw_rad == pytest.approx(0.3, abs=1e-9)


@pytest.mark.parametrize("how", ["hold", "pilot"])
def test_hold_entered_at_speed_brakes_to_a_stop_and_holds_there(how):
    """PX4's Loiter (and Position mode with the sticks centred) holds the multicopter's braking
    point: the vehicle stops ahead of where the mode was entered and stays, not overshooting and
    flying back to the entry point."""
    ap = airborne(300.0)
    _fly_setpoint(ap, VEL_ONLY, (0, 0, 0), (0.0, 20.0, 0.0), 0.0, 0.0, 12.0)  # east at 20 m/s
    assert ap.vel_enu_m_s[0] == pytest.approx(20.0, abs=0.1)
    entry_e = float(ap.pos_enu_m[0])
    if how == "hold":
        assert ap.set_mode(FlightMode.HOLD) == ACCEPTED
    else:
        ap.do_pilot_override()
    east = []
    for _ in range(int(25.0 / DT_S)):
        ap.step(DT_S)
        east.append(float(ap.pos_enu_m[0]) - entry_e)
    stop_m = 20.0**2 / (2.0 * ap.params["MPC_ACC_HOR"])  # the shortest stop the vehicle can make
    assert east[-1] >= stop_m  # held ahead, where it stopped
    assert max(east) - east[-1] < 5.0  # no overshoot and return
    assert abs(ap.vel_enu_m_s[0]) < 0.05 and abs(ap.pos_enu_m[1]) < 0.5


def test_the_return_brakes_onto_home_without_overshooting_it():
    ap = airborne(30.0)
    _fly_setpoint(ap, VEL_ONLY, (0, 0, 0), (0.0, 20.0, 0.0), 0.0, 0.0, 30.0)  # about 550 m east
    assert ap.set_mode(FlightMode.RTL) == ACCEPTED
    east = []
    for _ in range(int(80.0 / DT_S)):
        ap.step(DT_S)
        east.append(float(ap.pos_enu_m[0]))
    assert min(east) > -3.0  # (the old proportional approach at cruise speed went 22 m past home)
    assert ap.landed


def test_param_set_outside_its_bounds_is_rejected_and_the_old_value_kept():
    """A zero speed limit or acceleration would stop the kinematics; an int beyond int32 cannot be sent."""
    ap = airborne()
    for name, bad in [("MPC_XY_VEL_MAX", 0.0), ("MPC_ACC_HOR", -1.0), ("MPC_Z_VEL_MAX_UP", 0.0),
                      ("MPC_Z_VEL_MAX_DN", 0.0), ("MPC_LAND_SPEED", -1.0), ("MPC_XY_CRUISE", 0.0),
                      ("GF_ACTION", 3e9), ("GF_ACTION", 9), ("COM_OBL_RC_ACT", -2**40), ("SYS_FAILURE_EN", 2),
                      ("COM_OF_LOSS_T", math.inf)]:
        before = ap.params[name]
        with pytest.raises(ValueError):
            ap.params.set(name, bad)
        assert ap.params[name] == before, name
    ap.params.set("MPC_XY_VEL_MAX", 0.5)  # the bounds themselves are allowed
    ap.params.set("GF_ACTION", 5)
    run(ap, 1.0)  # the kinematics still build from what is stored
    for p in ap.params:
        p.wire_value()  # every int parameter still fits the int32 it is sent as


def test_takeoff_mode_selected_while_disarmed_climbs_to_mis_takeoff_alt_once_armed():
    ap = make(30.0)
    assert ap.set_mode(FlightMode.TAKEOFF) == ACCEPTED
    assert ap.arm() == ACCEPTED
    run(ap, 30.0 / 5.0 + 5.0)
    assert ap.pos_enu_m[2] == pytest.approx(30.0, abs=0.5)
    assert ap.mode is FlightMode.HOLD and ap.armed
    texts = [text for _, text in ap.events]
    assert texts.index("Takeoff complete") > texts.index("Armed")


@pytest.mark.parametrize("gust_sigma_m_s, north_m", [(0.0, 300.0), (6.0, 0.0)])
def test_rtl_descent_is_latched_so_drift_over_home_never_climbs_back(gust_sigma_m_s, north_m):
    """PX4's RTL is a sequence: once it descends over home, horizontal error is corrected on the way
    down. Cases: the 20 m/s arrival's overshoot, and strong gusts with RTL started over home."""
    ap = Autopilot(ParamStore(default_params(60.0, 20.0, 0.0)), gust_sigma_m_s=gust_sigma_m_s,
                   rng=np.random.default_rng(3))
    ap.arm()
    ap.takeoff()
    run(ap, 40.0)
    if north_m:
        sp = (mav.MAV_FRAME_LOCAL_NED, POS_ONLY, (north_m, 0.0, -60.0), (0, 0, 0))
        run(ap, 1.2, sp)
        assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
        run(ap, 40.0, sp)
    assert ap.set_mode(FlightMode.RTL) == ACCEPTED
    states, lowest_m, climbed_back_m = [], math.inf, 0.0
    for _ in range(int(400.0 / DT_S)):
        ap.step(DT_S)
        if not ap.armed:
            break
        state = ap.landed_state
        if not states or states[-1] != state:
            states.append(state)
        if state == mav.MAV_LANDED_STATE_LANDING:
            lowest_m = min(lowest_m, float(ap.pos_enu_m[2]))
            climbed_back_m = max(climbed_back_m, float(ap.pos_enu_m[2]) - lowest_m)
    after_descent = states[states.index(mav.MAV_LANDED_STATE_LANDING):]
    assert set(after_descent) <= {mav.MAV_LANDED_STATE_LANDING, mav.MAV_LANDED_STATE_ON_GROUND}, states
    assert climbed_back_m < 0.1
    assert not ap.armed and ap.landed  # landed and auto-disarmed
