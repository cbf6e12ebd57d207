"""The vehicle's flight logic on simulated time: modes, commands, offboard, failsafes, geofence.

Pure: no sockets, no wall clock. The server feeds it commands and setpoints and calls
``step(dt_s)``; it answers every command with a MAV_RESULT and queues STATUSTEXT events.
Behaviour follows PX4 where a companion can observe it (see README.md in this folder).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

import numpy as np
from pymavlink.dialects.v20 import common as mav

from sitl.vehicle.modes import FlightMode
from sitl.vehicle.params import ParamStore
from sitl.world import kinematics as kin

log = logging.getLogger(__name__)

ACCEPTED = mav.MAV_RESULT_ACCEPTED
TEMPORARILY_REJECTED = mav.MAV_RESULT_TEMPORARILY_REJECTED
DENIED = mav.MAV_RESULT_DENIED
UNSUPPORTED = mav.MAV_RESULT_UNSUPPORTED

PRE_OFFBOARD_STREAM_S = 1.0
"""Setpoints must have streamed this long before OFFBOARD is accepted."""
POS_GAIN_1_S = 1.0
"""Horizontal position error to velocity setpoint gain in position-holding modes."""
BRAKE_ACCEL_FRACTION = 0.8
"""Of MPC_ACC_HOR, the deceleration a position-holding mode plans its approach and its braking
stop with (the rest is margin for the velocity loop's lag)."""
BRAKING_MODES = (FlightMode.HOLD, FlightMode.POSCTL)
"""Entered while moving, these hold where the vehicle comes to a stop, not where it was: PX4's
Loiter for a multicopter takes its braking point (``calculate_breaking_stop``, "otherwise the
vehicle will overshoot and go back"), and Position mode with the sticks centred brakes and holds."""
YAW_RATE_MAX_RAD_S = math.radians(90.0)
FORCE_DISARM_MAGIC = 21196.0
"""COMPONENT_ARM_DISARM param2 that forces a disarm in the air (MAVLink convention)."""
LANDED_ALT_M = 0.05

# Type-mask bits of SET_POSITION_TARGET_LOCAL_NED (POSITION_TARGET_TYPEMASK)
_IGNORE_X, _IGNORE_Y, _IGNORE_Z = 1, 2, 4
_IGNORE_VX, _IGNORE_VY, _IGNORE_VZ = 8, 16, 32
_IGNORE_AX, _IGNORE_AY, _IGNORE_AZ = 64, 128, 256
_IGNORE_YAW, _IGNORE_YAW_RATE = 1024, 2048
_FRAMES = {mav.MAV_FRAME_LOCAL_NED, mav.MAV_FRAME_BODY_NED}
"""The frames PX4's mavlink_receiver takes SET_POSITION_TARGET_LOCAL_NED in; any other frame is
"unsupported" there and dropped before it reaches the offboard stream."""
UNSUPPORTED_FRAME_WARN_S = 2.0
"""At most one "frame unsupported" STATUSTEXT per frame per this many simulated seconds."""

# COM_OBL_RC_ACT and GF_ACTION values mapped onto the modes this vehicle has
_OBL_ACTIONS = {0: FlightMode.POSCTL, 1: FlightMode.POSCTL, 2: FlightMode.POSCTL, 3: FlightMode.RTL,
                4: FlightMode.LAND, 5: FlightMode.HOLD}
_GF_ACTIONS = {2: FlightMode.HOLD, 3: FlightMode.RTL, 4: FlightMode.LAND, 5: FlightMode.LAND}


@dataclass
class Setpoint:
    """An offboard setpoint in local NED, each part None when the type mask ignores it (or it is
    not finite). ``valid`` is PX4's PositionControl input check: every axis has a position,
    velocity or acceleration, and x/y come in pairs. An invalid setpoint still feeds the offboard
    stream, but the vehicle stops and waits instead of flying it."""

    pos_ned_m: tuple[float | None, float | None, float | None]
    vel_ned_m_s: tuple[float | None, float | None, float | None]
    yaw_rad: float | None
    yaw_rate_rad_s: float | None
    valid: bool = True
    accel_ned_m_s2: tuple[float | None, float | None, float | None] = (None, None, None)


def _input_valid(pos, vel, acc) -> bool:
    """PX4 ``PositionControl::_inputValid()``: every axis x, y, z needs some setpoint, and x and y
    come in pairs, for position, velocity and acceleration alike."""
    if not all(p is not None or v is not None or a is not None for p, v, a in zip(pos, vel, acc, strict=True)):
        return False
    return all((part[0] is None) == (part[1] is None) for part in (pos, vel, acc))


class Autopilot:
    """One simulated multicopter and its PX4-like commander."""

    def __init__(self, params: ParamStore, start_enu_m=(0.0, 0.0), wind_en_m_s=(0.0, 0.0),
                 gust_sigma_m_s: float = 0.0, rng: np.random.Generator | None = None):
        self.params = params
        self.wind_en_m_s = np.asarray(wind_en_m_s, dtype=float).reshape(1, 2)
        self.gust_sigma_m_s = float(gust_sigma_m_s)
        self.rng = rng if rng is not None else np.random.default_rng(0)
        self.t_s = 0.0
        self._kin_key = None
        self._kin_cache = None
        self.kin_state = kin.MulticopterState.at(np.asarray(start_enu_m, dtype=float)[:2], self._kin_params())
        self.armed = False
        self.mode = FlightMode.HOLD
        self.yaw_rad = 0.0
        self.accel_enu_m_s2 = np.zeros(3)
        self.events: list[tuple[int, str]] = []
        self.gps_ok = True
        self.mavlink_lost = False
        self.pilot_override = False
        self._hold_enu_m = self.kin_state.pos_enu_m[0].copy()
        self._takeoff_alt_m = 0.0
        self._takeoff_alt_explicit = False
        self._invalid_sp_warned = False
        self._frame_warned_s: dict[int, float] = {}
        self._setpoint: Setpoint | None = None
        self._sp_last_s = -math.inf
        self._sp_stream_start_s = math.inf
        self._failsafe_due: tuple[float, FlightMode, str] | None = None
        self._armed_at_s = 0.0
        self._landed_at_s: float | None = None
        self._took_off = False
        self._fence_breached = False
        self._battery_warned = 0
        self._rtl_returning = False
        self._rtl_descending = False
        self._rtl_alt_m = 0.0

    # ----- state the telemetry reads -------------------------------------------------------
    @property
    def pos_enu_m(self) -> np.ndarray:
        return self.kin_state.pos_enu_m[0]

    @property
    def vel_enu_m_s(self) -> np.ndarray:
        return self.kin_state.vel_enu_m_s[0]

    @property
    def battery_fraction(self) -> float:
        return float(self.kin_state.battery_fraction[0])

    @property
    def landed(self) -> bool:
        return bool(self.pos_enu_m[2] <= LANDED_ALT_M)

    @property
    def landed_state(self) -> int:
        if self.landed and (not self.armed or self.mode not in (FlightMode.TAKEOFF,)):
            return mav.MAV_LANDED_STATE_ON_GROUND
        if self.mode is FlightMode.TAKEOFF and self.armed:
            return mav.MAV_LANDED_STATE_TAKEOFF
        if self.mode is FlightMode.LAND or (self.mode is FlightMode.RTL and self._rtl_phase() == "descend"):
            return mav.MAV_LANDED_STATE_LANDING
        return mav.MAV_LANDED_STATE_IN_AIR

    def power_w(self) -> float:
        if not self.armed:
            return 0.0
        air = self.wind_en_m_s + self.kin_state.gust_enu_m_s
        return float(kin.power_w(self.kin_state.vel_enu_m_s, air, self._kin_params())[0])

    def prearm_problems(self) -> list[str]:
        """Why the vehicle may not arm now (empty when armable)."""
        problems = []
        if not self.gps_ok:
            problems.append("GPS fix lost")
        if self.battery_fraction <= self.params["BAT_CRIT_THR"]:
            problems.append("battery critical")
        if not self.landed:
            problems.append("not landed")
        return problems

    def offboard_stream_ok(self) -> bool:
        fresh = self.t_s - self._sp_last_s <= self.params["COM_OF_LOSS_T"]
        return fresh and self.t_s - self._sp_stream_start_s >= PRE_OFFBOARD_STREAM_S

    # ----- commands ------------------------------------------------------------------------
    def _say(self, severity: int, text: str) -> None:
        log.log(logging.WARNING if severity <= mav.MAV_SEVERITY_WARNING else logging.INFO, "t=%.2f s %s",
                self.t_s, text)
        self.events.append((severity, text[:50]))

    def arm(self) -> int:
        if self.armed:
            return ACCEPTED
        problems = self.prearm_problems()
        if self.mode is FlightMode.OFFBOARD and not self.offboard_stream_ok():
            problems.append("no offboard signal")
        if self.mode in (FlightMode.RTL, FlightMode.LAND):
            problems.append(f"arming not allowed in {self.mode.px4_name}")
        if problems:
            self._say(mav.MAV_SEVERITY_CRITICAL, "Arming denied: " + ", ".join(problems))
            return TEMPORARILY_REJECTED  # PX4 Commander: TRANSITION_DENIED
        self.armed, self._armed_at_s, self._took_off, self._landed_at_s = True, self.t_s, False, None
        self._say(mav.MAV_SEVERITY_INFO, "Armed")
        if self.mode is FlightMode.TAKEOFF:
            # PX4: a vehicle put in Takeoff while disarmed climbs once armed: to the altitude the
            # NAV_TAKEOFF gave, else to MIS_TAKEOFF_ALT read now (a change made between the mode
            # switch and the arm counts)
            if not self._takeoff_alt_explicit:
                self._takeoff_alt_m = self.params["MIS_TAKEOFF_ALT"]
            self._hold_enu_m = self.pos_enu_m.copy()
        return ACCEPTED

    def disarm(self, force: bool = False, reason: str = "by command") -> int:
        if not self.armed:
            return ACCEPTED
        if not self.landed and not force:
            self._say(mav.MAV_SEVERITY_CRITICAL, "Disarming denied: not landed")
            return TEMPORARILY_REJECTED
        if not self.landed:
            self._say(mav.MAV_SEVERITY_EMERGENCY, "Forced disarm in air: vehicle fell")
            pos = self.kin_state.pos_enu_m.copy()
            pos[0, 2] = 0.0
            self.kin_state = kin.MulticopterState(pos, np.zeros((1, 3)), self.kin_state.battery_j,
                                                  self.kin_state.battery_capacity_j)
        self.armed = False
        self._failsafe_due = None
        self._say(mav.MAV_SEVERITY_INFO, f"Disarmed {reason}")
        return ACCEPTED

    def takeoff(self, alt_m: float = math.nan) -> int:
        """NAV_TAKEOFF. As PX4's Commander (a mode-change intention to AUTO.TAKEOFF), it is accepted
        while disarmed too: the vehicle waits in AUTO.TAKEOFF and the next arm climbs."""
        if not self.landed:
            self._say(mav.MAV_SEVERITY_WARNING, "Takeoff denied: already flying")
            return TEMPORARILY_REJECTED
        explicit = math.isfinite(alt_m) and alt_m > 0
        self._takeoff_alt_m = float(alt_m) if explicit else self.params["MIS_TAKEOFF_ALT"]
        self._takeoff_alt_explicit = explicit
        self._enter(FlightMode.TAKEOFF)
        return ACCEPTED

    def set_mode(self, mode: FlightMode, source: str = "command") -> int:
        if mode is FlightMode.OFFBOARD and not self.offboard_stream_ok():
            streamed_s = max(0.0, self.t_s - self._sp_stream_start_s)
            self._say(mav.MAV_SEVERITY_CRITICAL, f"Offboard denied: setpoints for {streamed_s:.1f}s, need 1s")
            return TEMPORARILY_REJECTED
        if mode in (FlightMode.RTL, FlightMode.LAND) and not self.armed:
            self._say(mav.MAV_SEVERITY_WARNING, f"{mode.px4_name} denied: disarmed")
            return TEMPORARILY_REJECTED
        if mode is FlightMode.TAKEOFF:
            return self.takeoff()  # while disarmed, arm() starts the climb
        self._enter(mode)
        return ACCEPTED

    def do_pilot_override(self) -> None:
        """As if the pilot moved the RC mode switch to Position: POSCTL, companion locked out of nothing."""
        self.pilot_override = True
        self._say(mav.MAV_SEVERITY_WARNING, "Pilot took over: RC switch to POSCTL")
        self._enter(FlightMode.POSCTL)

    def inject_failure(self, unit: int, failure_type: int) -> int:
        if self.params["SYS_FAILURE_EN"] != 1:
            self._say(mav.MAV_SEVERITY_WARNING, "Failure injection disabled (SYS_FAILURE_EN)")
            return DENIED
        ok = failure_type == mav.FAILURE_TYPE_OK
        if failure_type not in (mav.FAILURE_TYPE_OK, mav.FAILURE_TYPE_OFF):
            return UNSUPPORTED
        if unit == mav.FAILURE_UNIT_SENSOR_GPS:
            self.gps_ok = ok
            self._say(mav.MAV_SEVERITY_WARNING, "GPS " + ("restored" if ok else "failure injected"))
            return ACCEPTED
        if unit == mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL:
            self.mavlink_lost = not ok
            self._say(mav.MAV_SEVERITY_WARNING, "MAVLink signal " + ("restored" if ok else "lost (injected)"))
            return ACCEPTED
        return UNSUPPORTED

    def on_setpoint(self, frame: int, type_mask: int, pos_ned_m, vel_ned_m_s, yaw_rad: float,
                    yaw_rate_rad_s: float, accel_ned_m_s2=(math.nan, math.nan, math.nan)) -> bool:
        """Take one SET_POSITION_TARGET_LOCAL_NED as PX4's mavlink_receiver does; True when it is flown.

        Only LOCAL_NED and BODY_NED are taken: any other frame is "unsupported" (a STATUSTEXT) and
        neither flown nor counted in the offboard stream. A NaN or infinite component counts as
        ignored, whatever the type mask says (PX4 copies the fields into its trajectory setpoint,
        where NaN means "not controlled"). In BODY_NED the positions are dropped (NaN in PX4), and
        the velocity is forward/right/down turned by the yaw, taken only when all three components
        are used (PX4: any ignored one makes all three NaN). A setpoint with no position or velocity
        left is not taken. One that fails PX4's input check (``_input_valid``) still feeds the
        stream, so OFFBOARD stays, but it is not flown: the vehicle stops and waits (False).
        """
        if frame not in _FRAMES:
            last_s = self._frame_warned_s.get(frame, -math.inf)
            if self.t_s - last_s >= UNSUPPORTED_FRAME_WARN_S:
                self._frame_warned_s[frame] = self.t_s
                self._say(mav.MAV_SEVERITY_CRITICAL, f"SET_POSITION_TARGET_LOCAL_NED frame {frame} unsupported")
            return False

        def used(ignored: bool, v: float) -> float | None:
            v = float(v)
            return None if ignored or not math.isfinite(v) else v

        pos = tuple(used(type_mask & bit, v) for bit, v in
                    zip((_IGNORE_X, _IGNORE_Y, _IGNORE_Z), pos_ned_m, strict=True))
        vel = tuple(used(type_mask & bit, v) for bit, v in
                    zip((_IGNORE_VX, _IGNORE_VY, _IGNORE_VZ), vel_ned_m_s, strict=True))
        acc = tuple(used(type_mask & bit, v) for bit, v in
                    zip((_IGNORE_AX, _IGNORE_AY, _IGNORE_AZ), accel_ned_m_s2, strict=True))
        if frame == mav.MAV_FRAME_BODY_NED:
            pos = (None, None, None)
            if any(v is None for v in vel):
                vel = (None, None, None)
            else:
                c, s = math.cos(self.yaw_rad), math.sin(self.yaw_rad)
                fwd, right = vel[0], vel[1]
                vel = (c * fwd - s * right, s * fwd + c * right, vel[2])
            if any(a is None for a in acc):
                acc = (None, None, None)  # (only its presence matters: accelerations are not flown)
        if all(v is None for v in pos + vel):
            return False  # acceleration/attitude-only setpoints are not flown by this vehicle
        valid = _input_valid(pos, vel, acc)
        self._setpoint = Setpoint(pos, vel, used(type_mask & _IGNORE_YAW, yaw_rad),
                                  used(type_mask & _IGNORE_YAW_RATE, yaw_rate_rad_s), valid, acc)
        gap_s = self.t_s - self._sp_last_s
        if gap_s > self.params["COM_OF_LOSS_T"]:
            self._sp_stream_start_s = self.t_s
            if math.isfinite(gap_s):
                log.info("offboard setpoint stream restarted after a %.2f s gap", gap_s)
        self._sp_last_s = self.t_s
        return valid

    # ----- mode logic ----------------------------------------------------------------------
    def _enter(self, mode: FlightMode) -> None:
        if mode is not self.mode:
            self._say(mav.MAV_SEVERITY_INFO, f"Mode {mode.px4_name}")
            self._rtl_descending = False  # a new RTL starts with its climb and return again
        self.mode = mode
        self._failsafe_due = None
        self._hold_enu_m = self.pos_enu_m.copy()
        if mode in BRAKING_MODES and not self.landed:
            self._hold_enu_m[:2] += self._braking_offset_m()

    def _brake_accel_m_s2(self) -> float:
        return BRAKE_ACCEL_FRACTION * float(self.params["MPC_ACC_HOR"])

    def _braking_offset_m(self) -> np.ndarray:
        """Where a stop at the planned deceleration from the present horizontal velocity ends,
        from here (east, north): v^2 / 2a along the velocity, plus the velocity loop's lag."""
        v = np.asarray(self.kin_state.vel_enu_m_s[0, :2], dtype=float)
        speed = float(np.hypot(*v))
        if speed < 1e-6:
            return np.zeros(2)
        dist = speed**2 / (2.0 * self._brake_accel_m_s2()) + speed * self._kin_params().tau_xy_s
        return v / speed * dist

    def _rtl_phase(self) -> str:
        """climb, return, descend: a sequence, as PX4's RTL is. Once the descent has begun it stays
        latched, so drift off home (gusts, the arrival's overshoot) is corrected on the way down
        instead of sending the vehicle back up to the return altitude."""
        if self._rtl_descending:
            return "descend"
        dist_m = float(np.hypot(*self.pos_enu_m[:2]))
        if dist_m > 1.0 and self.pos_enu_m[2] < self.params["RTL_RETURN_ALT"] - 1.0 and not self._rtl_returning:
            return "climb"
        if dist_m > 1.0:
            return "return"
        return "descend"

    def _kin_params(self) -> kin.MulticopterParams:
        p = self.params
        key = (p["MPC_XY_VEL_MAX"], p["MPC_ACC_HOR"], p["MPC_Z_VEL_MAX_UP"], p["MPC_Z_VEL_MAX_DN"])
        if key != self._kin_key:
            self._kin_key = key
            self._kin_cache = kin.MulticopterParams(max_speed_xy_m_s=key[0], accel_xy_m_s2=key[1],
                                                    max_climb_m_s=key[2], max_descent_m_s=key[3],
                                                    gust_sigma_m_s=self.gust_sigma_m_s)
        return self._kin_cache

    def _hold_xy(self, target_enu_m, speed_limit_m_s: float | None = None) -> np.ndarray:
        """Velocity setpoint towards a held point: proportional near it, and farther out no more
        than a stop at the planned deceleration allows (sqrt(2 a d)), so an approach at speed
        brakes in time instead of overshooting and coming back."""
        err = np.asarray(target_enu_m[:2], dtype=float) - self.pos_enu_m[:2]
        dist = float(np.hypot(*err))
        if dist < 1e-9:
            return np.zeros(2)
        speed = min(POS_GAIN_1_S * dist, math.sqrt(2.0 * self._brake_accel_m_s2() * dist))
        if speed_limit_m_s is not None:
            speed = min(speed, speed_limit_m_s)
        return err / dist * speed

    def _land_vz(self) -> float:
        if self.pos_enu_m[2] > self.params["MPC_LAND_ALT2"]:
            return -self.params["MPC_Z_VEL_MAX_DN"]
        return -self.params["MPC_LAND_SPEED"]

    def _guidance(self) -> tuple[np.ndarray, float]:
        """Horizontal velocity setpoint (east, north) and altitude setpoint or vertical speed."""
        mode, hold = self.mode, self._hold_enu_m
        if mode is FlightMode.TAKEOFF:
            return self._hold_xy(hold), ("alt", self._takeoff_alt_m)
        if mode is FlightMode.LAND:
            return self._hold_xy(hold), ("vz", self._land_vz())
        if mode is FlightMode.RTL:
            phase = self._rtl_phase()
            if phase == "climb":
                return self._hold_xy(hold), ("alt", self.params["RTL_RETURN_ALT"])
            if phase == "return":
                self._rtl_returning = True
                return self._hold_xy((0.0, 0.0), self.params["MPC_XY_CRUISE"]), ("alt", self._rtl_alt_m)
            self._rtl_descending = True
            return self._hold_xy((0.0, 0.0)), ("vz", self._land_vz())
        if mode is FlightMode.OFFBOARD and self._setpoint is not None:
            sp = self._setpoint
            if not sp.valid:
                # PX4 mc_pos_control: invalid setpoints fail PositionControl::update(), and its
                # failsafe setpoint is zero velocity on every axis (stop and wait), still in OFFBOARD
                if not self._invalid_sp_warned:
                    self._invalid_sp_warned = True
                    self._say(mav.MAV_SEVERITY_WARNING, "Invalid setpoints: stop and wait")
                return np.zeros(2), ("vz", 0.0)
            self._invalid_sp_warned = False
            n_sp, e_sp, d_sp = sp.pos_ned_m
            vn, ve, vd = sp.vel_ned_m_s
            # x/y come in pairs (valid); an axis with only an acceleration is not flown: it stops
            v = np.zeros(2) if vn is None else np.array([ve, vn])
            if n_sp is not None:
                v = v + self._hold_xy((e_sp, n_sp))
            if d_sp is not None:
                return v, ("alt", -d_sp)
            return v, ("vz", -(vd if vd is not None else 0.0))
        if self.landed and not self._took_off:
            return np.zeros(2), ("vz", 0.0)
        return self._hold_xy(hold), ("alt", hold[2])

    def _failsafes(self) -> None:
        p = self.params
        if self.mode is FlightMode.OFFBOARD and self.t_s - self._sp_last_s > p["COM_OF_LOSS_T"]:
            action = _OBL_ACTIONS.get(int(p["COM_OBL_RC_ACT"]), FlightMode.POSCTL)
            self._say(mav.MAV_SEVERITY_CRITICAL, "Failsafe: offboard lost, Hold")
            self._enter(FlightMode.HOLD)
            if action is not FlightMode.HOLD:
                self._failsafe_due = (self.t_s + p["COM_FAIL_ACT_T"], action, "offboard lost")
        if self._failsafe_due and self.t_s >= self._failsafe_due[0]:
            _, action, why = self._failsafe_due
            self._say(mav.MAV_SEVERITY_CRITICAL, f"Failsafe ({why}): {action.px4_name}")
            self._enter(action)
        if p["GF_MAX_HOR_DIST"] > 0:
            outside = float(np.hypot(*self.pos_enu_m[:2])) > p["GF_MAX_HOR_DIST"]
            if outside and not self._fence_breached:
                self._say(mav.MAV_SEVERITY_CRITICAL, "Geofence breached")
                action = _GF_ACTIONS.get(int(p["GF_ACTION"]))
                if action is not None and not self.landed:
                    self._enter(action)
            self._fence_breached = outside
        if not self.gps_ok and not self.landed and self.mode is not FlightMode.LAND:
            self._say(mav.MAV_SEVERITY_CRITICAL, "No global position: landing")
            self._enter(FlightMode.LAND)
        frac = self.battery_fraction
        if frac <= p["BAT_LOW_THR"] and self._battery_warned == 0:
            self._battery_warned = 1
            self._say(mav.MAV_SEVERITY_WARNING, f"Low battery: {frac * 100:.0f}% remaining")
        if frac <= p["BAT_CRIT_THR"] and self._battery_warned == 1 and not self.landed:
            self._battery_warned = 2
            self._say(mav.MAV_SEVERITY_CRITICAL, "Critical battery: returning")
            if self.mode not in (FlightMode.LAND, FlightMode.RTL):
                self._enter(FlightMode.RTL)
        if frac <= 0.0 and not self.landed and self.mode is not FlightMode.LAND:
            self._say(mav.MAV_SEVERITY_EMERGENCY, "Battery empty: landing")
            self._enter(FlightMode.LAND)

    def step(self, dt_s: float) -> None:
        """Advance the vehicle by dt_s seconds of simulated time."""
        self.t_s += dt_s
        if self.armed:
            self._failsafes()
        if self.mode is not FlightMode.RTL:
            self._rtl_returning = self._rtl_descending = False
            self._rtl_alt_m = self.params["RTL_RETURN_ALT"]
        elif not self._rtl_returning:
            self._rtl_alt_m = max(self.params["RTL_RETURN_ALT"], float(self.pos_enu_m[2]))
        v_xy, (kind, value) = self._guidance()
        p = self._kin_params()
        if kind == "alt":
            sp, alt = [v_xy[0], v_xy[1], 0.0], value
        else:
            sp, alt = [v_xy[0], v_xy[1], value], None
        before = self.kin_state.vel_enu_m_s[0].copy()
        in_air = self.armed and not self.landed
        self.kin_state = kin.step(self.kin_state, np.array([sp]), dt_s, p, alt_sp_m=alt,
                                  powered=np.array([self.armed]), wind_enu_m_s=self.wind_en_m_s,
                                  rng=self.rng if in_air else None)
        self.accel_enu_m_s2 = (self.kin_state.vel_enu_m_s[0] - before) / dt_s
        self._update_yaw(dt_s)
        self._landing_logic()

    def _update_yaw(self, dt_s: float) -> None:
        sp = self._setpoint if self.mode is FlightMode.OFFBOARD else None
        if sp is not None and not sp.valid:
            sp = None  # stop and wait: PX4's failsafe setpoint has no yaw, the heading is kept
        if sp is not None and sp.yaw_rad is not None:
            err = (sp.yaw_rad - self.yaw_rad + math.pi) % (2 * math.pi) - math.pi
            self.yaw_rad += max(-YAW_RATE_MAX_RAD_S * dt_s, min(YAW_RATE_MAX_RAD_S * dt_s, err))
        elif sp is not None and sp.yaw_rate_rad_s is not None:
            self.yaw_rad += max(-YAW_RATE_MAX_RAD_S, min(YAW_RATE_MAX_RAD_S, sp.yaw_rate_rad_s)) * dt_s
        self.yaw_rad = (self.yaw_rad + math.pi) % (2 * math.pi) - math.pi

    def _landing_logic(self) -> None:
        if not self.armed:
            return
        if self.pos_enu_m[2] > 0.5:
            self._took_off = True
        if self.mode is FlightMode.TAKEOFF and abs(self.pos_enu_m[2] - self._takeoff_alt_m) < 0.5:
            self._say(mav.MAV_SEVERITY_INFO, "Takeoff complete")
            self._enter(FlightMode.HOLD)
        if self.landed and self._took_off:
            if self._landed_at_s is None:
                self._landed_at_s = self.t_s
                self._say(mav.MAV_SEVERITY_INFO, "Landing detected")
            delay = self.params["COM_DISARM_LAND"]
            if delay > 0 and self.t_s - self._landed_at_s >= delay:
                self.disarm(reason="after landing")
        elif not self.landed:
            self._landed_at_s = None
        delay = self.params["COM_DISARM_PRFLT"]
        if (self.armed and not self._took_off and delay > 0 and self.mode is not FlightMode.TAKEOFF
                and self.t_s - self._armed_at_s >= delay):
            self.disarm(reason="auto preflight: no takeoff")
