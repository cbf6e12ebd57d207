"""Review r34 of the vehicle (out/r34/review_vehicle.md), items 1-6: where the SITL parted from PX4.

1. SET_POSITION_TARGET_LOCAL_NED only in LOCAL_NED and BODY_NED (mavlink_receiver); BODY_NED
   positions are dropped. Other frames are neither flown nor an offboard stream.
2. PX4's PositionControl input check: every axis controlled, x/y in pairs; otherwise stop and wait,
   still in OFFBOARD. MAVSDK's own set_velocity_ned setpoints stay valid (checked with real MAVSDK).
3. PARAM_SET with a param_type that is not the parameter's: "param types mismatch", no change, no echo.
4. State-based refusals answer TEMPORARILY_REJECTED, as PX4's Commander does.
5. NAV_TAKEOFF while disarmed is accepted (AUTO.TAKEOFF); the next arm climbs.
6. ARM_DISARM with param1 other than 0/1 is not answered at all.
"""

from __future__ import annotations

import asyncio
import math
import struct
import time

import numpy as np
import pytest
from mavsdk.plugins.offboard import VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode as MavsdkMode
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import ServedVehicle as Served
from sitl_testlib import command, free_udp_port, mavsdk_drone, takeoff_to, wait_heartbeat, wait_mode
from sitl_testlib import drain as _drain
from sitl_testlib import statustext as _statustext

from sitl.vehicle.autopilot import ACCEPTED, TEMPORARILY_REJECTED, Autopilot
from sitl.vehicle.modes import FlightMode
from sitl.vehicle.params import ParamStore, default_params

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]

DT_S = 0.05
VEL_ONLY = 0b110111000111  # vx, vy, vz used
POS_ONLY = 0b110111111000  # x, y, z used
MAVSDK_VELOCITY_NED_MASK = 1 | 2 | 4 | 64 | 128 | 256 | 2048
"""What MAVSDK 4.x ``OffboardImpl::send_velocity_ned`` sends: positions, accelerations and yaw rate
ignored; vx, vy, vz and yaw used (the companion's yaw is NaN)."""
REJECTED = mav.MAV_RESULT_TEMPORARILY_REJECTED


def make(alt_m: float = 30.0) -> Autopilot:
    return Autopilot(ParamStore(default_params(alt_m, 20.0, 0.0)))


def run(ap: Autopilot, seconds: float, setpoint=None, yaw: float = 0.0, accel=None) -> list[bool]:
    """Step at 20 Hz, sending ``setpoint`` = (frame, mask, pos, vel) each step."""
    taken = []
    for _ in range(int(round(seconds / DT_S))):
        if setpoint is not None:
            extra = () if accel is None else (accel,)
            taken.append(ap.on_setpoint(*setpoint, yaw, 0.0, *extra))
        ap.step(DT_S)
    return taken


def airborne(alt_m: float = 30.0) -> Autopilot:
    ap = make(alt_m)
    assert ap.arm() == ACCEPTED and ap.takeoff() == ACCEPTED
    run(ap, alt_m / 5.0 + 5.0)
    assert ap.mode is FlightMode.HOLD
    return ap


def in_offboard(ap: Autopilot, sp) -> None:
    """Fly a valid LOCAL_NED hover stream into OFFBOARD, then go on with ``sp`` (no gap)."""
    hover = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (0.0, 0.0, 0.0))
    run(ap, 1.2, hover)
    assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED
    run(ap, 0.5, sp)


def texts(ap: Autopilot) -> list[str]:
    return [t for _, t in ap.events]


# ----- 1. frames ------------------------------------------------------------------------------
@pytest.mark.parametrize("frame", [mav.MAV_FRAME_LOCAL_OFFSET_NED, mav.MAV_FRAME_BODY_OFFSET_NED])
def test_offset_frames_are_unsupported_neither_flown_nor_a_stream(frame):
    ap = make()
    sp = (frame, POS_ONLY, (10.0, 0.0, -5.0), (0, 0, 0))
    assert not any(run(ap, 1.5, sp))
    assert ap.set_mode(FlightMode.OFFBOARD) == TEMPORARILY_REJECTED  # old: ACCEPTED ("Mode OFFBOARD")
    assert ap.mode is FlightMode.HOLD
    assert f"SET_POSITION_TARGET_LOCAL_NED frame {frame} unsupported" in texts(ap)
    assert sum("unsupported" in t for t in texts(ap)) == 1  # rate limited, not one per setpoint

    # in OFFBOARD, switching to such a frame is a lost stream: the offboard-loss failsafe fires
    ap = airborne()
    in_offboard(ap, (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (0.0, 0.0, 0.0)))
    here = ap.pos_enu_m.copy()
    run(ap, 1.5, (frame, POS_ONLY, (50.0, 0.0, 0.0), (0, 0, 0)))
    assert ap.mode is FlightMode.HOLD
    assert np.hypot(*(ap.pos_enu_m[:2] - here[:2])) < 1.0  # not flown towards the offset


def test_body_ned_positions_are_dropped_and_body_ned_velocity_needs_all_three():
    ap = make()
    assert not any(run(ap, 1.5, (mav.MAV_FRAME_BODY_NED, POS_ONLY, (100.0, 0.0, -30.0), (0, 0, 0))))
    assert ap.set_mode(FlightMode.OFFBOARD) == TEMPORARILY_REJECTED  # positions only: nothing left

    ap = airborne()
    ap.yaw_rad = math.pi / 2  # facing east
    forward = (mav.MAV_FRAME_BODY_NED, VEL_ONLY | 1024, (0, 0, 0), (4.0, 0.0, 0.0))
    in_offboard(ap, forward)
    run(ap, 5.0, forward)
    np.testing.assert_allclose(ap.vel_enu_m_s, [4.0, 0.0, 0.0], atol=0.05)  # all three used: flown
    forward_only = (mav.MAV_FRAME_BODY_NED, VEL_ONLY | 16 | 1024, (0, 0, 0), (4.0, 0.0, 0.0))  # vy ignored
    assert not any(run(ap, 3.0, forward_only))
    # PX4 makes all three velocities NaN: nothing finite is left, so no stream and the offboard-loss
    # failsafe holds (old: flew forward at 4 m/s in OFFBOARD, the ignored vy counted as 0)
    assert ap.mode is FlightMode.HOLD
    assert np.hypot(*ap.vel_enu_m_s[:2]) < 0.5  # braking in Hold, not flying on at 4 m/s


# ----- 2. incomplete setpoints ------------------------------------------------------------------
@pytest.mark.parametrize("case", ["no_z", "vx_without_vy", "x_without_y"])
def test_an_incomplete_setpoint_stops_and_waits_in_offboard(case):
    ap = airborne()
    e0, n0, alt0 = ap.pos_enu_m
    sps = {
        # the review's probe: 2-D velocity, altitude "kept" (old: flew north at 5 m/s at constant altitude)
        "no_z": (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY | 32, (0, 0, 0), (5.0, 0.0, 0.0)),
        # vx alone, vy ignored (old: the ignored vy counted as 0 and it flew north)
        "vx_without_vy": (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY | 16, (0, 0, 0), (5.0, 0.0, 0.0)),
        # x and z positions, vy: every axis has something but neither pair is whole (old: flew east)
        "x_without_y": (mav.MAV_FRAME_LOCAL_NED, 2 | 8 | 32 | 64 | 128 | 256 | 1024 | 2048,
                        (n0 + 80.0, 0.0, -alt0), (0.0, 5.0, 0.0)),
    }
    sp = sps[case]
    in_offboard(ap, sp)
    assert not any(run(ap, 8.0, sp))
    assert ap.mode is FlightMode.OFFBOARD  # the stream still counts: no offboard-loss failsafe
    assert ap.offboard_stream_ok()
    assert np.hypot(*ap.vel_enu_m_s[:2]) < 0.05 and abs(ap.vel_enu_m_s[2]) < 0.05
    assert np.hypot(ap.pos_enu_m[0] - e0, ap.pos_enu_m[1] - n0) < 1.0
    assert ap.pos_enu_m[2] == pytest.approx(alt0, abs=0.5)
    assert texts(ap).count("Invalid setpoints: stop and wait") == 1

    # a complete setpoint afterwards is flown again
    good = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY, (0, 0, 0), (3.0, 0.0, 0.0))
    assert all(run(ap, 5.0, good))
    assert ap.vel_enu_m_s[1] == pytest.approx(3.0, abs=0.05)


def test_offboard_may_be_entered_on_an_invalid_stream_and_then_waits():
    ap = airborne()
    sp = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY | 32, (0, 0, 0), (5.0, 0.0, 0.0))
    run(ap, 1.2, sp)
    assert ap.set_mode(FlightMode.OFFBOARD) == ACCEPTED  # PX4 publishes offboard_control_mode for it
    run(ap, 5.0, sp)
    assert ap.mode is FlightMode.OFFBOARD and np.hypot(*ap.vel_enu_m_s[:2]) < 0.05


def test_mavsdk_velocity_ned_setpoint_is_valid_and_an_acceleration_completes_an_axis():
    ap = airborne()
    yaw0 = ap.yaw_rad
    sp = (mav.MAV_FRAME_LOCAL_NED, MAVSDK_VELOCITY_NED_MASK, (0, 0, 0), (4.0, -2.0, -1.0))
    in_offboard(ap, sp)
    assert all(run(ap, 5.0, sp, yaw=math.nan))
    np.testing.assert_allclose(ap.vel_enu_m_s, [-2.0, 4.0, 1.0], atol=0.05)
    assert ap.yaw_rad == pytest.approx(yaw0)  # NaN yaw: heading kept
    # PX4 counts an acceleration as control of its axis: vx, vy and az is valid (az is not flown here)
    with_az = (mav.MAV_FRAME_LOCAL_NED, VEL_ONLY & ~256 | 32, (0, 0, 0), (3.0, 0.0, 0.0))
    assert all(run(ap, 5.0, with_az, accel=(0.0, 0.0, 0.0)))
    assert ap.vel_enu_m_s[1] == pytest.approx(3.0, abs=0.05) and abs(ap.vel_enu_m_s[2]) < 0.05


# ----- 4. TEMPORARILY_REJECTED ------------------------------------------------------------------
def test_state_based_refusals_are_temporarily_rejected():
    ap = make()
    assert ap.set_mode(FlightMode.OFFBOARD) == TEMPORARILY_REJECTED  # no stream
    assert ap.set_mode(FlightMode.RTL) == TEMPORARILY_REJECTED  # disarmed
    assert ap.set_mode(FlightMode.LAND) == TEMPORARILY_REJECTED
    ap.params.set("SYS_FAILURE_EN", 1)
    ap.inject_failure(mav.FAILURE_UNIT_SENSOR_GPS, mav.FAILURE_TYPE_OFF)
    assert ap.arm() == TEMPORARILY_REJECTED and not ap.armed
    flying = airborne()
    assert flying.disarm() == TEMPORARILY_REJECTED and flying.armed
    assert flying.takeoff() == TEMPORARILY_REJECTED  # already flying


# ----- 5. takeoff while disarmed ------------------------------------------------------------------
def test_takeoff_while_disarmed_is_accepted_and_the_next_arm_climbs_to_its_altitude():
    ap = make(30.0)
    assert ap.takeoff(12.0) == ACCEPTED  # old: DENIED "Takeoff denied: disarmed"
    assert ap.mode is FlightMode.TAKEOFF and not ap.armed
    run(ap, 3.0)
    assert ap.pos_enu_m[2] == 0.0  # waits on the ground
    ap.params.set("MIS_TAKEOFF_ALT", 50.0)  # the explicit altitude is not re-read from the parameter
    assert ap.arm() == ACCEPTED
    run(ap, 12.0 / 5.0 + 5.0)
    assert ap.pos_enu_m[2] == pytest.approx(12.0, abs=0.5)
    assert ap.mode is FlightMode.HOLD and ap.armed

    ap = make(30.0)
    assert ap.takeoff() == ACCEPTED  # no altitude: MIS_TAKEOFF_ALT, read at the arm
    ap.params.set("MIS_TAKEOFF_ALT", 20.0)
    run(ap, 15.0)  # no preflight auto-disarm: it is not armed
    assert ap.arm() == ACCEPTED
    run(ap, 20.0 / 5.0 + 5.0)
    assert ap.pos_enu_m[2] == pytest.approx(20.0, abs=0.5) and ap.mode is FlightMode.HOLD


# ----- the same over MAVLink: the server in this process --------------------------------------------
@pytest.fixture
def served():
    s = Served()
    try:
        yield s
    finally:
        s.close()
    assert not s.thread.is_alive() and not s.errors and s.server.bad_messages == 0



def _param_values(conn, name: str, timeout_s: float) -> list:
    out, deadline = [], time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.1)
        if msg is not None and msg.param_id == name:
            out.append(msg)
    return out


def test_param_set_with_the_wrong_type_is_dropped_without_an_echo(served):
    conn = served.conn
    _drain(conn)
    conn.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", 4.0, mav.MAV_PARAM_TYPE_REAL32)  # an int as REAL32
    assert _statustext(conn, "[pm] param types mismatch param: COM_OBL_RC_ACT") is not None
    assert _param_values(conn, "COM_OBL_RC_ACT", 0.5) == []  # old: echoed 4
    assert served.ap.params["COM_OBL_RC_ACT"] == 0
    wire20 = struct.unpack("<f", struct.pack("<i", 20))[0]
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", wire20, mav.MAV_PARAM_TYPE_INT32)  # a float as INT32
    assert _statustext(conn, "[pm] param types mismatch param: MIS_TAKEOFF_ALT") is not None
    assert _param_values(conn, "MIS_TAKEOFF_ALT", 0.5) == []  # old: echoed 2.8e-44 and stored it
    assert served.ap.params["MIS_TAKEOFF_ALT"] == 40.0
    # the right types still set and echo
    conn.mav.param_set_send(1, 1, b"COM_OBL_RC_ACT", struct.unpack("<f", struct.pack("<i", 4))[0],
                            mav.MAV_PARAM_TYPE_INT32)
    conn.mav.param_set_send(1, 1, b"MIS_TAKEOFF_ALT", 20.0, mav.MAV_PARAM_TYPE_REAL32)
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline and (served.ap.params["COM_OBL_RC_ACT"], served.ap.params["MIS_TAKEOFF_ALT"]) \
            != (4, 20.0):
        time.sleep(0.05)
    assert served.ap.params["COM_OBL_RC_ACT"] == 4 and served.ap.params["MIS_TAKEOFF_ALT"] == 20.0


def test_an_arm_disarm_param1_other_than_0_or_1_gets_no_ack(served):
    conn = served.conn
    _drain(conn)
    conn.mav.command_long_send(1, 1, mav.MAV_CMD_COMPONENT_ARM_DISARM, 0, 2.0, 0, 0, 0, 0, 0, 0)
    assert _statustext(conn, "Unsupported ARM_DISARM param: 2.000") is not None
    assert conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=1.0) is None  # old: DENIED
    assert not served.ap.armed
    assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, math.nan) == mav.MAV_RESULT_DENIED  # NaN: as before
    assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED


def test_over_mavlink_refusals_takeoff_disarmed_and_frames(served):
    conn = served.conn
    # 4: DO_SET_MODE OFFBOARD with no stream, RTL while disarmed
    assert command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0) == REJECTED
    assert command(conn, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == REJECTED
    # 1: BODY_OFFSET_NED setpoints are no stream
    for _ in range(15):
        conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_BODY_OFFSET_NED, POS_ONLY,
                                                    10.0, 0, -5.0, 0, 0, 0, 0, 0, 0, 0, 0)
        time.sleep(0.1 / 8.0)
    assert _statustext(conn, "frame 9 unsupported") is not None
    assert command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0) == REJECTED
    assert served.setpoints and not any(taken for _, _, taken in served.setpoints)
    # 5: NAV_TAKEOFF while disarmed: AUTO.TAKEOFF; the arm then climbs
    assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == mav.MAV_RESULT_ACCEPTED  # old: DENIED
    wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.TAKEOFF.custom_mode
                   and not h.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, timeout_s=3.0)
    assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.HOLD.custom_mode, timeout_s=10.0)
    assert served.ap.pos_enu_m[2] == pytest.approx(40.0, abs=0.6)


# ----- real MAVSDK: its setpoints and params are the right kind, and it still flies ---------------------------
async def _mavsdk_flight(s: Served, port: int) -> None:
    async with mavsdk_drone(port) as drone:
        await drone.action.set_takeoff_altitude(30.0)  # the companion's call (MIS_TAKEOFF_ALT, a float)
        await drone.param.set_param_int("COM_OBL_RC_ACT", 5)
        assert s.ap.params["MIS_TAKEOFF_ALT"] == pytest.approx(30.0)
        assert s.ap.params["COM_OBL_RC_ACT"] == 5
        await takeoff_to(drone, 30.0)  # action.arm() then action.takeoff(), as companion/vehicle.py
        await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 6.0, 0.0, float("nan")))  # as the companion
        await asyncio.sleep(1.5 / 4.0 + 0.3)
        await drone.offboard.start()
        await wait_mode(drone, MavsdkMode.OFFBOARD)
        await asyncio.sleep(8.0 / 4.0)
        assert s.ap.mode is FlightMode.OFFBOARD
        assert s.ap.vel_enu_m_s[0] == pytest.approx(6.0, abs=0.1)
        await drone.offboard.stop()


def test_real_mavsdk_velocity_setpoints_are_valid_and_fly():
    port = free_udp_port()
    s = Served(companion_port=port, speed=4.0)
    try:
        asyncio.run(_mavsdk_flight(s, port))
    finally:
        s.close()
    assert not s.errors and s.server.bad_messages == 0
    masks = {(frame, mask) for frame, mask, _ in s.setpoints}
    assert masks == {(mav.MAV_FRAME_LOCAL_NED, MAVSDK_VELOCITY_NED_MASK)}, masks
    assert all(taken for _, _, taken in s.setpoints)
