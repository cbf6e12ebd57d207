"""Follow an external MAVLink vehicle: its position drives the LoRa world instead of ours.

Reads GLOBAL_POSITION_INT (position), HEARTBEAT (mode, armed) and SYS_STATUS (battery) from
the external vehicle, and runs the slots on *its* clock (time_boot_ms), as a companion does.
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import logging  # noqa: E402
import math  # noqa: E402

from pymavlink import mavutil  # noqa: E402

from sitl.vehicle.modes import FlightMode  # noqa: E402
from sitl.vehicle.server import LinkError  # noqa: E402
from sitl.vehicle.slots import SlotPipeline, VehicleSnapshot  # noqa: E402
from sitl.world import geodesy  # noqa: E402

log = logging.getLogger(__name__)


class ExternalFollower:
    """Turns an external vehicle's telemetry into slot snapshots."""

    def __init__(self, url: str, scenario, pipeline: SlotPipeline):
        self.url, self.scenario, self.pipeline = url, scenario, pipeline
        self.conn = None
        self._stop = False
        self._next_slot: int | None = None
        self._mode, self._armed, self._battery = "UNKNOWN", False, math.nan

    def open(self) -> None:
        try:
            self.conn = mavutil.mavlink_connection(self.url, source_system=255, source_component=190,
                                                   dialect="common")
        except OSError as exc:
            raise LinkError(f"--follow {self.url}: {exc}") from exc

    def stop(self) -> None:
        self._stop = True

    def run(self) -> None:
        while not self._stop:
            msg = self.conn.recv_match(type=["GLOBAL_POSITION_INT", "HEARTBEAT", "SYS_STATUS"], blocking=True,
                                       timeout=0.05)
            if msg is None:
                continue
            kind = msg.get_type()
            if kind == "HEARTBEAT" and msg.get_srcComponent() == 1:
                mode = FlightMode.from_custom_mode(msg.custom_mode)
                self._mode = mode.px4_name if mode else f"custom:{msg.custom_mode:#x}"
                self._armed = bool(msg.base_mode & 128)
            elif kind == "SYS_STATUS" and msg.battery_remaining >= 0:
                self._battery = msg.battery_remaining / 100.0
            elif kind == "GLOBAL_POSITION_INT":
                self._on_position(msg)

    def _on_position(self, msg) -> None:
        t_s = msg.time_boot_ms / 1000.0
        slot_s = self.scenario.slot_s
        if self._next_slot is None:
            self._next_slot = int(math.ceil(t_s / slot_s - 1e-9))
        if t_s + 1e-9 < self._next_slot * slot_s:
            return
        lat, lon, alt_amsl = msg.lat * 1e-7, msg.lon * 1e-7, msg.alt * 1e-3
        east, north, _ = geodesy.geodetic_to_enu(lat, lon, 0.0, self.scenario.home_lat_deg,
                                                 self.scenario.home_lon_deg)
        up = msg.relative_alt * 1e-3
        snap = VehicleSnapshot(
            slot=self._next_slot, t_s=t_s, pos_enu_m=(float(east), float(north), up),
            vel_enu_m_s=(msg.vy / 100.0, msg.vx / 100.0, -msg.vz / 100.0), lat_deg=lat, lon_deg=lon,
            alt_amsl_m=alt_amsl, mode=self._mode, armed=self._armed,
            battery_fraction=self._battery if math.isfinite(self._battery) else -1.0, source="external")
        self.pipeline.on_slot(snap)
        self._next_slot = int(math.floor(t_s / slot_s + 1e-9)) + 1
