"""Telemetry messages built from the autopilot's state, decoded back: geodesy, health, identity."""

from __future__ import annotations

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav

from sitl.vehicle.autopilot import Autopilot
from sitl.vehicle.modes import FlightMode
from sitl.vehicle.params import ParamStore, default_params
from sitl.vehicle.telemetry import SENSORS_PRESENT, Home, TelemetryBuilder
from sitl.world import geodesy

HOME = Home(31.588333, 50.026944)


def decoded(tm: TelemetryBuilder, msg_id: int):
    m = mav.MAVLink(None, 1, 1)
    return m.decode(bytearray(tm.build(m, msg_id).pack(m)))


def displaced(pos_enu_m, vel_enu_m_s=(0.0, 0.0, 0.0)) -> TelemetryBuilder:
    ap = Autopilot(ParamStore(default_params(300.0, 20.0, 0.0)))
    ap.kin_state = type(ap.kin_state)(np.array([pos_enu_m], dtype=float), np.array([vel_enu_m_s], dtype=float),
                                      ap.kin_state.battery_j, ap.kin_state.battery_capacity_j)
    ap.t_s = 123.456
    return TelemetryBuilder(ap, HOME, unix_start_s=1.7e9)


def test_global_and_local_position_agree_through_geodesy_both_ways():
    tm = displaced((-5678.9, 1234.5, 300.0), (3.0, 19.0, -0.5))
    gpi = decoded(tm, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT)
    lpn = decoded(tm, mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED)
    assert gpi.time_boot_ms == lpn.time_boot_ms == 123456
    ned = geodesy.geodetic_to_ned(gpi.lat * 1e-7, gpi.lon * 1e-7, gpi.alt * 1e-3, HOME.lat_deg, HOME.lon_deg)
    np.testing.assert_allclose(ned, [lpn.x, lpn.y, lpn.z], atol=0.02)  # 1e-7 deg is about 1 cm
    np.testing.assert_allclose([lpn.x, lpn.y, lpn.z], [1234.5, -5678.9, -300.0], atol=1e-3)
    assert gpi.relative_alt == 300000
    assert (gpi.vx, gpi.vy, gpi.vz) == (1900, 300, 50)  # cm/s, NED
    assert (lpn.vx, lpn.vy, lpn.vz) == pytest.approx((19.0, 3.0, 0.5))
    raw = decoded(tm, mav.MAVLINK_MSG_ID_GPS_RAW_INT)
    assert raw.fix_type == mav.GPS_FIX_TYPE_3D_FIX and raw.satellites_visible >= 8
    assert raw.time_usec == pytest.approx((1.7e9 + 123.456) * 1e6, abs=1)
    assert (raw.lat, raw.lon) == (gpi.lat, gpi.lon)


def test_heartbeat_and_health_follow_arming_gps_and_mode():
    tm = displaced((0.0, 0.0, 0.0))
    ap = tm.ap
    hb = decoded(tm, mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.autopilot == mav.MAV_AUTOPILOT_PX4
    assert hb.custom_mode == FlightMode.HOLD.custom_mode and hb.system_status == mav.MAV_STATE_STANDBY
    status = decoded(tm, mav.MAVLINK_MSG_ID_SYS_STATUS)
    assert status.onboard_control_sensors_health == SENSORS_PRESENT
    assert ap.arm() == 0
    hb = decoded(tm, mav.MAVLINK_MSG_ID_HEARTBEAT)
    assert hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED and hb.system_status == mav.MAV_STATE_ACTIVE
    ap.disarm()
    ap.gps_ok = False
    status = decoded(tm, mav.MAVLINK_MSG_ID_SYS_STATUS)
    assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert not status.onboard_control_sensors_health & mav.MAV_SYS_STATUS_PREARM_CHECK
    assert status.onboard_control_sensors_present & mav.MAV_SYS_STATUS_SENSOR_GPS
    assert decoded(tm, mav.MAVLINK_MSG_ID_GPS_RAW_INT).fix_type < mav.GPS_FIX_TYPE_3D_FIX
    assert decoded(tm, mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE).landed_state == mav.MAV_LANDED_STATE_ON_GROUND


def test_battery_status_tracks_the_battery_model():
    tm = displaced((0.0, 0.0, 50.0), (20.0, 0.0, 0.0))
    ap = tm.ap
    ap.armed = True
    full = decoded(tm, mav.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert full.battery_remaining == 100
    ap.kin_state = type(ap.kin_state)(ap.kin_state.pos_enu_m, ap.kin_state.vel_enu_m_s,
                                      ap.kin_state.battery_capacity_j * 0.1, ap.kin_state.battery_capacity_j)
    low = decoded(tm, mav.MAVLINK_MSG_ID_BATTERY_STATUS)
    assert low.battery_remaining == 10
    assert low.voltages[0] < full.voltages[0]
    assert low.charge_state == mav.MAV_BATTERY_CHARGE_STATE_LOW
    # cruise power 500 W: about 2 minutes left at 10 %
    assert low.time_remaining == pytest.approx(0.1 * 1200, rel=0.02)
    assert low.current_battery > 0
