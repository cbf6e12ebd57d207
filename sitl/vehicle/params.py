"""The vehicle's parameters: a small, honest subset of PX4's, each one used by the vehicle.

PX4 sends int32 parameters *bytewise* in PARAM_VALUE.param_value (the float field holds the
int's four bytes; MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE), and so does this vehicle,
so MAVSDK's PX4 parameter client reads them right.
"""

from __future__ import annotations

import math
import struct
from dataclasses import dataclass

from pymavlink.dialects.v20 import common as mav


class ParamError(KeyError):
    """Unknown parameter name or index."""


@dataclass
class Param:
    name: str
    value: float
    is_int: bool
    description: str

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
        Param("MIS_TAKEOFF_ALT", takeoff_alt_m, False, "Takeoff altitude above home when NAV_TAKEOFF gives none [m]"),
        Param("COM_OF_LOSS_T", 1.0, False, "Offboard setpoint timeout before failsafe [s]"),
        Param("COM_OBL_RC_ACT", 0, True,
              "Offboard loss action after the hold delay: 0 Position, 1 Altitude, 2 Manual, 3 Return, 4 Land, 5 Hold"),
        Param("COM_FAIL_ACT_T", 5.0, False, "Hold time between a failsafe trigger and its action [s]"),
        Param("COM_DISARM_LAND", 2.0, False, "Auto-disarm this long after landing (<=0 disables) [s]"),
        Param("COM_DISARM_PRFLT", 10.0, False, "Auto-disarm if no takeoff this long after arming (<=0 disables) [s]"),
        Param("MPC_XY_VEL_MAX", max(speed_m_s, 12.0), False, "Maximum horizontal speed [m/s]"),
        Param("MPC_XY_CRUISE", max(speed_m_s, 5.0), False, "Horizontal speed in auto modes (RTL) [m/s]"),
        Param("MPC_ACC_HOR", 5.0, False, "Maximum horizontal acceleration [m/s^2]"),
        Param("MPC_Z_VEL_MAX_UP", 5.0, False, "Maximum climb speed [m/s]"),
        Param("MPC_Z_VEL_MAX_DN", 3.0, False, "Maximum descent speed [m/s]"),
        Param("MPC_LAND_SPEED", 1.0, False, "Descent speed in the last MPC_LAND_ALT2 metres of a landing [m/s]"),
        Param("MPC_LAND_ALT2", 5.0, False, "Altitude below which landing slows to MPC_LAND_SPEED [m]"),
        Param("RTL_RETURN_ALT", 60.0, False, "Minimum altitude above home for the return leg [m]"),
        Param("GF_MAX_HOR_DIST", fence_m, False, "Geofence: maximum horizontal distance from home (0 disables) [m]"),
        Param("GF_ACTION", 2, True, "Geofence breach action: 0 None, 1 Warning, 2 Hold, 3 Return, 4 Terminate, 5 Land"),
        Param("BAT_LOW_THR", 0.15, False, "Low battery warning threshold [fraction]"),
        Param("BAT_CRIT_THR", 0.07, False, "Critical battery threshold: return to launch [fraction]"),
        Param("SYS_FAILURE_EN", 0, True, "Enable MAV_CMD_INJECT_FAILURE (0 off, 1 on)"),
    ]


class ParamStore:
    """Ordered parameters with lookup by name or index."""

    def __init__(self, params: list[Param]):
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
        _, p = self.get(name)
        if not math.isfinite(value):
            raise ValueError(f"parameter {name}: value {value!r} is not finite")
        p.value = int(round(value)) if p.is_int else float(value)
        return p

    def __iter__(self):
        return iter(self._params)
