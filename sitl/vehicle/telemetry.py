"""MAVLink telemetry messages built from the autopilot's state, stamped with simulated time.

Each builder takes the ``MAVLink`` encoder of a link and the vehicle, and returns one
message. ``DEFAULT_RATES_HZ`` are in simulated time, like every rate of this vehicle.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl.vehicle.autopilot import Autopilot
from sitl.vehicle.modes import FlightMode
from sitl.world import geodesy

S = mav  # short alias for the sensor bit names below
SENSORS_PRESENT = (S.MAV_SYS_STATUS_SENSOR_3D_GYRO | S.MAV_SYS_STATUS_SENSOR_3D_ACCEL
                   | S.MAV_SYS_STATUS_SENSOR_3D_MAG | S.MAV_SYS_STATUS_SENSOR_ABSOLUTE_PRESSURE
                   | S.MAV_SYS_STATUS_SENSOR_GPS | S.MAV_SYS_STATUS_SENSOR_RC_RECEIVER
                   | S.MAV_SYS_STATUS_SENSOR_BATTERY | S.MAV_SYS_STATUS_AHRS
                   | S.MAV_SYS_STATUS_PREARM_CHECK | S.MAV_SYS_STATUS_GEOFENCE)

CELLS = 4
CELL_FULL_V, CELL_EMPTY_V = 4.2, 3.5

DEFAULT_RATES_HZ = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: 1.0,
    mav.MAVLINK_MSG_ID_SYS_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: 10.0,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: 10.0,
    mav.MAVLINK_MSG_ID_ATTITUDE: 10.0,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: 5.0,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: 1.0,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: 2.0,
    mav.MAVLINK_MSG_ID_HOME_POSITION: 0.5,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: 1.0,
    mav.MAVLINK_MSG_ID_VFR_HUD: 4.0,
}


@dataclass(frozen=True)
class Home:
    """Where the local frame sits on the Earth."""

    lat_deg: float
    lon_deg: float
    alt_amsl_m: float = 0.0


class TelemetryBuilder:
    """Makes every message this vehicle streams or sends on request."""

    def __init__(self, ap: Autopilot, home: Home, unix_start_s: float):
        self.ap = ap
        self.home = home
        self.unix_start_s = unix_start_s

    @property
    def time_boot_ms(self) -> int:
        return int(self.ap.t_s * 1000.0) & 0xFFFFFFFF

    def geodetic(self, enu_m=None) -> tuple[float, float, float]:
        enu = self.ap.pos_enu_m if enu_m is None else enu_m
        lat, lon, alt = geodesy.enu_to_geodetic(enu, self.home.lat_deg, self.home.lon_deg, self.home.alt_amsl_m)
        return float(lat), float(lon), float(alt)

    def attitude_rad(self) -> tuple[float, float, float]:
        """Roll, pitch, yaw: tilt from the horizontal acceleration as a point mass needs it."""
        a_e, a_n = self.ap.accel_enu_m_s2[:2]
        yaw = self.ap.yaw_rad
        fwd = a_n * math.cos(yaw) + a_e * math.sin(yaw)
        right = -a_n * math.sin(yaw) + a_e * math.cos(yaw)
        g = 9.80665
        return math.atan2(right, g), -math.atan2(fwd, g), yaw

    def build(self, mavlink: mav.MAVLink, msg_id: int):
        """The message with this id, or None when this vehicle does not produce it."""
        fn = _BUILDERS.get(msg_id)
        return None if fn is None else fn(self, mavlink)

    # ----- builders -------------------------------------------------------------------------
    def heartbeat(self, m: mav.MAVLink):
        ap = self.ap
        base = mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED | mav.MAV_MODE_FLAG_STABILIZE_ENABLED
        if ap.mode in (FlightMode.POSCTL,):
            base |= mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        else:
            base |= mav.MAV_MODE_FLAG_GUIDED_ENABLED | mav.MAV_MODE_FLAG_AUTO_ENABLED
        if ap.armed:
            base |= mav.MAV_MODE_FLAG_SAFETY_ARMED
        status = mav.MAV_STATE_ACTIVE if ap.armed else mav.MAV_STATE_STANDBY
        if ap.armed and ap.battery_fraction <= ap.params["BAT_CRIT_THR"]:
            status = mav.MAV_STATE_CRITICAL
        return m.heartbeat_encode(mav.MAV_TYPE_QUADROTOR, mav.MAV_AUTOPILOT_PX4, base, ap.mode.custom_mode, status)

    def sys_status(self, m: mav.MAVLink):
        ap = self.ap
        health = SENSORS_PRESENT
        if not ap.gps_ok:
            health &= ~mav.MAV_SYS_STATUS_SENSOR_GPS
        if ap.prearm_problems():
            health &= ~mav.MAV_SYS_STATUS_PREARM_CHECK
        volt_v, cur_a = self.battery_v_a()
        return m.sys_status_encode(SENSORS_PRESENT, SENSORS_PRESENT, health, 100, int(volt_v * 1000),
                                   int(cur_a * 100), int(round(ap.battery_fraction * 100)), 0, 0, 0, 0, 0, 0)

    def battery_v_a(self) -> tuple[float, float]:
        volt_v = CELLS * (CELL_EMPTY_V + (CELL_FULL_V - CELL_EMPTY_V) * self.ap.battery_fraction)
        return volt_v, self.ap.power_w() / volt_v

    def battery_status(self, m: mav.MAVLink):
        ap = self.ap
        volt_v, cur_a = self.battery_v_a()
        cells = [int(volt_v / CELLS * 1000)] * CELLS + [0xFFFF] * (10 - CELLS)
        used_j = float(ap.kin_state.battery_capacity_j[0] - ap.kin_state.battery_j[0])
        remain_s = int(ap.kin_state.battery_j[0] / max(ap.power_w(), 1.0)) if ap.armed else 0
        charge = mav.MAV_BATTERY_CHARGE_STATE_OK
        if ap.battery_fraction <= ap.params["BAT_CRIT_THR"]:
            charge = mav.MAV_BATTERY_CHARGE_STATE_CRITICAL
        elif ap.battery_fraction <= ap.params["BAT_LOW_THR"]:
            charge = mav.MAV_BATTERY_CHARGE_STATE_LOW
        return m.battery_status_encode(0, mav.MAV_BATTERY_FUNCTION_ALL, mav.MAV_BATTERY_TYPE_LIPO, 2500, cells,
                                       int(cur_a * 100), int(used_j / 3.6 / volt_v), int(used_j / 100.0),
                                       int(round(ap.battery_fraction * 100)), remain_s, charge)

    def global_position_int(self, m: mav.MAVLink):
        lat, lon, alt = self.geodetic()
        v = self.ap.vel_enu_m_s
        hdg = int(round(math.degrees(self.ap.yaw_rad) % 360.0 * 100)) % 36000
        return m.global_position_int_encode(self.time_boot_ms, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                            int(round(alt * 1000)), int(round(self.ap.pos_enu_m[2] * 1000)),
                                            int(round(v[1] * 100)), int(round(v[0] * 100)),
                                            int(round(-v[2] * 100)), hdg)

    def local_position_ned(self, m: mav.MAVLink):
        p, v = self.ap.pos_enu_m, self.ap.vel_enu_m_s
        return m.local_position_ned_encode(self.time_boot_ms, p[1], p[0], -p[2], v[1], v[0], -v[2])

    def attitude(self, m: mav.MAVLink):
        roll, pitch, yaw = self.attitude_rad()
        return m.attitude_encode(self.time_boot_ms, roll, pitch, yaw, 0.0, 0.0, 0.0)

    def gps_raw_int(self, m: mav.MAVLink):
        lat, lon, alt = self.geodetic()
        v = self.ap.vel_enu_m_s
        speed = float(np.hypot(v[0], v[1]))
        cog = int(round(math.degrees(math.atan2(v[0], v[1])) % 360.0 * 100)) % 36000 if speed > 0.1 else 0xFFFF
        usec = int((self.unix_start_s + self.ap.t_s) * 1e6)
        if not self.ap.gps_ok:
            return m.gps_raw_int_encode(usec, mav.GPS_FIX_TYPE_NO_FIX, 0, 0, 0, 0xFFFF, 0xFFFF, 0, 0xFFFF, 0)
        return m.gps_raw_int_encode(usec, mav.GPS_FIX_TYPE_3D_FIX, int(round(lat * 1e7)), int(round(lon * 1e7)),
                                    int(round(alt * 1000)), 70, 110, int(round(speed * 100)), cog, 14,
                                    int(round(alt * 1000)), 700, 1100, 200, 0, 0)

    def extended_sys_state(self, m: mav.MAVLink):
        return m.extended_sys_state_encode(mav.MAV_VTOL_STATE_UNDEFINED, self.ap.landed_state)

    def home_position(self, m: mav.MAVLink):
        return m.home_position_encode(int(round(self.home.lat_deg * 1e7)), int(round(self.home.lon_deg * 1e7)),
                                      int(round(self.home.alt_amsl_m * 1000)), 0.0, 0.0, 0.0, [1.0, 0.0, 0.0, 0.0],
                                      0.0, 0.0, 0.0, int((self.unix_start_s + self.ap.t_s) * 1e6))

    def system_time(self, m: mav.MAVLink):
        return m.system_time_encode(int((self.unix_start_s + self.ap.t_s) * 1e6), self.time_boot_ms)

    def vfr_hud(self, m: mav.MAVLink):
        v = self.ap.vel_enu_m_s
        speed = float(np.hypot(v[0], v[1]))
        hdg = int(round(math.degrees(self.ap.yaw_rad) % 360.0)) % 360
        throttle = int(min(100, self.ap.power_w() / 10.0))
        return m.vfr_hud_encode(speed, speed, hdg, throttle, self.geodetic()[2], float(v[2]))

    def autopilot_version(self, m: mav.MAVLink):
        caps = (mav.MAV_PROTOCOL_CAPABILITY_MAVLINK2 | mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
                | mav.MAV_PROTOCOL_CAPABILITY_SET_POSITION_TARGET_LOCAL_NED
                | mav.MAV_PROTOCOL_CAPABILITY_COMMAND_INT)
        version = (1 << 24) | (15 << 16) | (0 << 8) | 255  # "1.15.0 release": what this vehicle imitates
        return m.autopilot_version_encode(caps, version, 0, 0, 0, [0] * 8, [0] * 8, [0] * 8, 0, 0, 0x5117_0001)


_BUILDERS = {
    mav.MAVLINK_MSG_ID_HEARTBEAT: TelemetryBuilder.heartbeat,
    mav.MAVLINK_MSG_ID_SYS_STATUS: TelemetryBuilder.sys_status,
    mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT: TelemetryBuilder.global_position_int,
    mav.MAVLINK_MSG_ID_LOCAL_POSITION_NED: TelemetryBuilder.local_position_ned,
    mav.MAVLINK_MSG_ID_ATTITUDE: TelemetryBuilder.attitude,
    mav.MAVLINK_MSG_ID_GPS_RAW_INT: TelemetryBuilder.gps_raw_int,
    mav.MAVLINK_MSG_ID_BATTERY_STATUS: TelemetryBuilder.battery_status,
    mav.MAVLINK_MSG_ID_EXTENDED_SYS_STATE: TelemetryBuilder.extended_sys_state,
    mav.MAVLINK_MSG_ID_HOME_POSITION: TelemetryBuilder.home_position,
    mav.MAVLINK_MSG_ID_SYSTEM_TIME: TelemetryBuilder.system_time,
    mav.MAVLINK_MSG_ID_VFR_HUD: TelemetryBuilder.vfr_hud,
    mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION: TelemetryBuilder.autopilot_version,
}
