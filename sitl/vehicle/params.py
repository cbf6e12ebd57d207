"""The vehicle's parameters: a small, honest subset of PX4's, each one used by the vehicle.

PX4 sends int32 parameters *bytewise* in PARAM_VALUE.param_value (the float field holds the
int's four bytes; MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), and so does this vehicle,
so MAVSDK's PX4 parameter client reads them right.

Each parameter has bounds, PX4's where the vehicle needs them (a zero speed limit or a negative
landing speed would stop the kinematics or fly the vehicle away) and the values an enum names.
PARAM_SET outside them is rejected and the stored value stays: one client's typo must not end
the simulation, and an int parameter must always fit the int32 it is sent as.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav

INT32_MIN, INT32_MAX = -(2**31), 2**31 - 1


class ParamError(KeyError):
    """Unknown parameter name or index."""


@dataclass
class Param:
    name: str
    value: float
    is_int: bool
    description: str
    min: float = -math.inf
    max: float = math.inf
    """Accepted range, inclusive (int parameters are further held to int32)."""

    def check(self, value: float) -> None:
        """ValueError when ``value`` may not be stored in this parameter."""
        lo, hi = self.min, self.max
        if self.is_int:
            lo, hi = max(lo, INT32_MIN), min(hi, INT32_MAX)
        if not math.isfinite(value) or not lo <= value <= hi:
            raise ValueError(f"parameter {self.name}: value {value!r} outside {lo:g}..{hi:g}")

    @property
    def mav_type(self) -> int:
        return mav.MAV_PARAM_TYPE_INT32 if self.is_int else mav.MAV_PARAM_TYPE_REAL32

    def wire_value(self) -> float:
        """The float put on the wire: the value itself, or an int32's bytes (PX4 bytewise)."""
        if self.is_int:
            return struct.unpack("<f", struct.pack("<i", int(self.value)))[0]
        return float(self.value)


def decode_wire_value(wire_value: float, mav_type: int) -> float:
    """The parameter value from a PARAM_SET/PARAM_VALUE float, bytewise for integer types."""
    if mav_type in (mav.MAV_PARAM_TYPE_INT32, mav.MAV_PARAM_TYPE_UINT32, mav.MAV_PARAM_TYPE_INT16,
                    mav.MAV_PARAM_TYPE_UINT16, mav.MAV_PARAM_TYPE_INT8, mav.MAV_PARAM_TYPE_UINT8):
        return float(struct.unpack("<i", struct.pack("<f", wire_value))[0])
    return float(wire_value)


def default_params(takeoff_alt_m: float = 300.0, speed_m_s: float = 20.0,
                   fence_m: float = 0.0) -> list[Param]:
    """PX4 parameters with defaults fitted to the scenario (search altitude, speed, area)."""
    return [
        Param("MIS_TAKEOFF_ALT", takeoff_alt_m, False, "Takeoff altitude above home when NAV_TAKEOFF gives none [m]",
              min=0.0),
        Param("COM_OF_LOSS_T", 1.0, False, "Offboard setpoint timeout before failsafe [s]", min=0.0, max=60.0),
        Param("COM_OBL_RC_ACT", 0, True,
              "Offboard loss action after the hold delay: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold",
              min=0, max=5),
        Param("COM_FAIL_ACT_T", 5.0, False, "Hold time between a failsafe trigger and its action [s]",
              min=0.0, max=25.0),
        Param("COM_DISARM_LAND", 2.0, False, "Auto-disarm this long after landing (<=0 disables) [s]",
              min=-1.0, max=20.0),
        Param("COM_DISARM_PRFLT", 10.0, False, "Auto-disarm if no takeoff this long after arming (<=0 disables) [s]",
              min=-1.0, max=20.0),
        # PX4 allows MPC_XY_VEL_MAX = 0; the kinematics need a positive limit, hence 0.5 like MPC_Z_VEL_MAX_*
        Param("MPC_XY_VEL_MAX", max(speed_m_s, 12.0), False, "Maximum horizontal speed [m/s]", min=0.5),
        Param("MPC_XY_CRUISE", max(speed_m_s, 5.0), False, "Horizontal speed in auto modes (RTL) [m/s]", min=3.0),
        Param("MPC_ACC_HOR", 5.0, False, "Maximum horizontal acceleration [m/s^2]", min=2.0, max=15.0),
        Param("MPC_Z_VEL_MAX_UP", 5.0, False, "Maximum climb speed [m/s]", min=0.5, max=8.0),
        Param("MPC_Z_VEL_MAX_DN", 3.0, False, "Maximum descent speed [m/s]", min=0.5, max=4.0),
        Param("MPC_LAND_SPEED", 1.0, False, "Descent speed in the last MPC_LAND_ALT2 metres of a landing [m/s]",
              min=0.6),
        Param("MPC_LAND_ALT2", 5.0, False, "Altitude below which landing slows to MPC_LAND_SPEED [m]", min=0.0),
        Param("RTL_RETURN_ALT", 60.0, False, "Minimum altitude above home for the return leg [m]", min=0.0),
        Param("GF_MAX_HOR_DIST", fence_m, False, "Geofence: maximum horizontal distance from home (0 disables) [m]",
              min=0.0),
        Param("GF_ACTION", 2, True, "Geofence breach action: 0 None, 1 Warning, 2 Hold, 3 Return, 4 Terminate, 5 Land",
              min=0, max=5),
        Param("BAT_LOW_THR", 0.15, False, "Low battery warning threshold [fraction]", min=0.0, max=1.0),
        Param("BAT_CRIT_THR", 0.07, False, "Critical battery threshold: return to launch [fraction]", min=0.0, max=1.0),
        Param("SYS_FAILURE_EN", 0, True, "Enable MAV_CMD_INJECT_FAILURE (0 off, 1 on)", min=0, max=1),
    ]


class ParamStore:
    """Ordered parameters with lookup by name or index."""

    def __init__(self, params: list[Param]):
        for p in params:
            p.check(p.value)  # a scenario's default outside the bounds is the scenario's error, said now
        self._params = list(params)
        self._by_name = {p.name: p for p in self._params}

    def __len__(self) -> int:
        return len(self._params)

    def __getitem__(self, name: str) -> float:
        try:
            return self._by_name[name].value
        except KeyError as exc:
            raise ParamError(f"unknown parameter {name!r}") from exc

    def get(self, name_or_index: str | int) -> tuple[int, Param]:
        """(index, Param) by name or by index."""
        if isinstance(name_or_index, int):
            if not 0 <= name_or_index < len(self._params):
                raise ParamError(f"parameter index {name_or_index} out of range 0..{len(self._params) - 1}")
            return name_or_index, self._params[name_or_index]
        try:
            p = self._by_name[name_or_index]
        except KeyError as exc:
            raise ParamError(f"unknown parameter {name_or_index!r}") from exc
        return self._params.index(p), p

    def set(self, name: str, value: float) -> Param:
        """Store ``value``; ValueError (and the old value kept) when it is outside the parameter's bounds."""
        _, p = self.get(name)
        value = float(value)
        if not math.isfinite(value):
            raise ValueError(f"parameter {name}: value {value!r} is not finite")
        if p.is_int:
            value = float(round(value))
        p.check(value)
        p.value = int(value) if p.is_int else value
        return p

    def __iter__(self):
        return iter(self._params)
