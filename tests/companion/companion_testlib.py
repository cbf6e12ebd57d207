"""A fake vehicle (no MAVSDK) that the real ``companion.mission.Mission`` loop flies in-process.

Adapted from the r29 review's harness (``out/r29/companion/harness.py``). Only the MAVSDK layer is
replaced: the Supervisor, the PolicyWorker and the SerialIngest are the mission's own, and
pyserial reads the report frames from a real pty. The fake keeps a simulated clock (``rate``
vehicle seconds per wall second), integrates the commanded velocity while in OFFBOARD, and
models MAVSDK's setpoint resend: ``resending`` is true from a ``set_velocity`` until offboard
stops or the vehicle leaves OFFBOARD, with ``vel_cmd`` the setpoint being resent.

Every command the mission gives is appended to ``Knobs.calls`` (``("hold", t, vel_cmd)`` and the
like), so that the tests assert what the companion asked of the vehicle and in which order.
"""

from __future__ import annotations

import asyncio
import json
import os
import signal
import time
import tty
from dataclasses import dataclass, field
from typing import Any

from companion import vehicle as vehicle_mod
from companion.config import CompanionConfig
from companion.mission import Mission
from companion.vehicle import Vehicle, VehicleError
from sitl.wire import codec

POLICIES = "tests/companion/policies_for_tests.py"


@dataclass
class Knobs:
    """What the fake vehicle does; ``calls`` is what it was asked."""

    rate: float = 4.0
    """vehicle seconds per wall second (the SITL's speed factor)"""
    start_pos_ned_m: tuple[float, float, float] = (0.0, 0.0, -300.0)
    """(a shortcut: the takeoff leaves the fake where it stands, so a search starts at once)"""
    armed: bool = False
    in_air: bool = False
    """a takeoff start is for a vehicle on the ground; a handover's tests say ``in_air=True``"""
    landed_state_known: bool = True
    """False: the autopilot never says whether it is in the air (no EXTENDED_SYS_STATE)"""
    mode0: str = "POSCTL"
    home_latlon: tuple[float, float] = (47.0, 8.0)
    takeoff_s: float = 0.0
    """vehicle seconds the takeoff climb takes (the stop is looked at meanwhile)"""
    takeoff_drift_en_m: tuple[float, float] = (0.0, 0.0)
    """how far the takeoff carries the vehicle (east, north)"""
    rtl_raises: BaseException | None = None
    hold_raises: BaseException | None = None
    hold_failures: int | None = None
    """raise ``hold_raises`` on the first this many Hold requests only (None: on every one)"""
    mode_lag_wall_s: float = 0.0
    """wall seconds before an accepted Hold/RTL shows in the mode (the telemetry's delay)"""
    velocity_raises_after_t_s: float | None = None
    velocity_exc: BaseException | None = None
    stop_at_t_s: float | None = None
    """send ``stop_signal`` to this process when the vehicle clock passes this"""
    stop_on_takeoff: bool = False
    """send ``stop_signal`` when the takeoff begins"""
    stop_signal: int = signal.SIGTERM
    report_offset_s: float = 1.0
    clock_stall_after_t_s: float | None = None
    """from this vehicle time on no clock sample (LOCAL_POSITION_NED) comes any more; the vehicle
    flies on and its heartbeats go on (the position stream ended, the estimator stopped publishing)"""
    clock_jump_at_t_s: float | None = None
    clock_jump_s: float = 0.0
    """from ``clock_jump_at_t_s`` on the vehicle's clock reads this much more (negative: back)"""
    vertical_gain: float = 1.0
    """the share of a commanded vertical speed the vehicle flies (0: it cannot climb)"""
    after_takeoff_mode: str = "HOLD"
    """the mode the takeoff ends in (PX4: Hold; a failsafe: RETURN_TO_LAUNCH, LAND)"""
    calls: list = field(default_factory=list)
    setpoints: list = field(default_factory=list)
    """every velocity setpoint handed over: (vehicle time, (north, east, down), mode then)"""

    def names(self) -> list[str]:
        return [c[0] for c in self.calls]


class FakeVehicle(Vehicle):
    def __init__(self, knobs: Knobs, lora_master_fd: int, slot_s: float) -> None:
        super().__init__("fake://")
        self.k = knobs
        self.fd = lora_master_fd
        self.slot_s = slot_s
        self.vel_cmd = (0.0, 0.0, 0.0)
        self.resending = False
        self.holds = 0
        self.t_s = 0.0
        """the vehicle's own time (what its clock reads, unless the clock stalls or jumps)"""
        self.state.mode = "UNKNOWN"

    async def connect(self, timeout_s: float) -> None:
        st = self.state
        st.last_heartbeat_wall_s = time.monotonic()
        st.t_boot_s = self.t_s = 100.0
        st.pos_ned_m = self.k.start_pos_ned_m
        st.home_lat_deg, st.home_lon_deg = self.k.home_latlon
        st.lat_deg, st.lon_deg = self.k.home_latlon
        st.armed, st.in_air = self.k.armed, self.k.in_air
        st.in_air_known = self.k.landed_state_known
        self.k.calls.append(("connect",))

    def close(self) -> None:
        self.k.calls.append(("close",))

    def start_streams(self, tg: asyncio.TaskGroup) -> list[asyncio.Task]:
        self._set_mode(self.k.mode0)
        return [tg.create_task(self._sim())]

    def _set_mode(self, mode: str) -> None:
        if mode != self.state.mode:
            self.k.calls.append(("mode", mode, self.state.t_boot_s))
            self.state.mode = mode
            if mode != "OFFBOARD":
                self.resending = False  # MAVSDK stops its resend when the vehicle leaves offboard
            if self.on_mode is not None:
                self.on_mode(mode)

    def _set_mode_later(self, mode: str) -> None:
        if self.k.mode_lag_wall_s > 0:
            asyncio.get_running_loop().call_later(self.k.mode_lag_wall_s, self._set_mode, mode)
        else:
            self._set_mode(mode)

    async def _sim(self) -> None:
        dt = 0.02
        next_report = None
        seq = 0
        while True:
            await asyncio.sleep(dt)
            st = self.state
            t = self.t_s = self.t_s + dt * self.k.rate
            st.last_heartbeat_wall_s = time.monotonic()
            stalled = self.k.clock_stall_after_t_s is not None and t >= self.k.clock_stall_after_t_s
            jumped = self.k.clock_jump_at_t_s is not None and t >= self.k.clock_jump_at_t_s
            t_clock = t + (self.k.clock_jump_s if jumped else 0.0)
            n, e, d = st.pos_ned_m
            if st.mode == "OFFBOARD":
                vn, ve, vd = self.vel_cmd
                vd *= self.k.vertical_gain
                st.pos_ned_m = (n + vn * dt * self.k.rate, e + ve * dt * self.k.rate, d + vd * dt * self.k.rate)
                st.vel_ned_m_s = (vn, ve, vd)
            else:
                st.vel_ned_m_s = (0.0, 0.0, 0.0)
            if not stalled:
                st.add_clock_sample(time.monotonic(), t_clock)
                self._clock_event.set()
                if self.wake is not None:
                    self.wake.set()
            if self.k.stop_at_t_s is not None and t >= self.k.stop_at_t_s:
                self.k.stop_at_t_s = None
                os.kill(os.getpid(), self.k.stop_signal)
            if next_report is None:
                next_report = (int(t / self.slot_s) + 1) * self.slot_s + self.k.report_offset_s
            if t >= next_report:
                r = codec.Report(node_id=7, seq=seq & 0xFFFF, missed_beacon=False, gps_fix_valid=False,
                                 rssi_dbm=-110, snr_q=4, lat_e7=0, lon_e7=0, alt_mm=0, gps_time_ms=0)
                os.write(self.fd, codec.encode_report(r))
                seq += 1
                next_report += self.slot_s

    async def wait_healthy(self, timeout_s: float, need_armable: bool) -> None:
        return None

    async def read_param_float(self, name: str) -> float | None:
        return None

    async def arm_and_takeoff(self, takeoff_alt_m: float, timeout_s: float,
                              stop: asyncio.Event | None = None) -> bool:
        self.k.calls.append(("arm_and_takeoff", self.state.t_boot_s))
        st = self.state
        st.armed = st.in_air = True
        self._set_mode("TAKEOFF")
        if self.k.stop_on_takeoff:
            os.kill(os.getpid(), self.k.stop_signal)
        t_end = self.t_s + self.k.takeoff_s
        while self.t_s < t_end:
            if stop is not None and stop.is_set():
                return False
            await asyncio.sleep(0.02)
        n, e, d = st.pos_ned_m
        de, dn = self.k.takeoff_drift_en_m
        st.pos_ned_m = (n + dn, e + de, min(d, -takeoff_alt_m))  # (one already up there stays up)
        self._set_mode(self.k.after_takeoff_mode)
        return True

    async def set_velocity(self, vel_ned_m_s) -> None:
        if (self.k.velocity_raises_after_t_s is not None and self.state.t_boot_s is not None
                and self.state.t_boot_s >= self.k.velocity_raises_after_t_s):
            await self._mavsdk_refuses(self.k.velocity_exc, "offboard velocity setpoint")
        self.vel_cmd = tuple(vel_ned_m_s)
        self.resending = True
        self.k.setpoints.append((self.t_s, self.vel_cmd, self.state.mode))

    @staticmethod
    async def _mavsdk_refuses(exc: BaseException, what: str) -> None:
        """Raise ``exc`` as MAVSDK would, through the vehicle layer's own wrapping of MAVSDK's
        refusals (where the vehicle layer has one)."""
        async def refused() -> None:
            raise exc

        wrap = getattr(vehicle_mod, "commanded", None)
        if wrap is None:
            await refused()
        await wrap(refused(), vehicle_mod.CALL_TIMEOUT_S, what)

    async def start_offboard(self) -> None:
        self.k.calls.append(("start_offboard", self.state.t_boot_s))
        self._set_mode("OFFBOARD")

    async def hold(self, still_ours=None) -> None:
        self.holds += 1
        self.k.calls.append(("hold", self.state.t_boot_s, self.vel_cmd))
        if self.k.hold_raises is not None and (self.k.hold_failures is None or self.holds <= self.k.hold_failures):
            raise self.k.hold_raises
        self.resending = False
        self._set_mode_later("HOLD")

    async def return_to_launch(self) -> None:
        self.k.calls.append(("rtl", self.state.t_boot_s, self.vel_cmd))
        if self.k.rtl_raises is not None:
            raise self.k.rtl_raises
        self._set_mode_later("RETURN_TO_LAUNCH")

    async def status_text(self, text: str) -> bool:
        self.k.calls.append(("status_text", text))
        return True


class MissionFactory:
    """Builds missions on a fake vehicle and a fresh pty each; ``close`` frees the ptys."""

    def __init__(self) -> None:
        self._fds: list[int] = []

    def __call__(self, knobs: Knobs | None = None, **cfg_kw: Any) -> tuple[Mission, FakeVehicle]:
        master, slave = os.openpty()
        tty.setraw(master)
        self._fds += [master, slave]
        kw: dict[str, Any] = dict(lora=os.ttyname(slave), policy="greedy", health_timeout_s=10.0)
        kw.update(cfg_kw)
        cfg = CompanionConfig(**kw)
        mission = Mission(cfg)
        fake = FakeVehicle(knobs or Knobs(), master, cfg.slot_s)
        fake.on_mode = mission._on_mode
        fake.wake = mission._wake
        mission.vehicle = fake
        return mission, fake

    def close(self) -> None:
        for fd in self._fds:
            try:
                os.close(fd)
            except OSError:
                pass


def fly(mission: Mission, capsys: Any) -> tuple[int, dict[str, Any]]:
    """Run the mission to its end: (exit code, the JSON result line it printed last)."""
    rc = asyncio.run(mission.run())
    out = capsys.readouterr().out
    lines = [ln for ln in out.splitlines() if ln.startswith("{")]
    return rc, json.loads(lines[-1])


def record_lines(folder: Any) -> list[dict[str, Any]]:
    from pathlib import Path

    return [json.loads(ln) for ln in (Path(folder) / "flight.jsonl").read_text().splitlines()]


__all__ = ["POLICIES", "Knobs", "FakeVehicle", "MissionFactory", "VehicleError", "fly", "record_lines"]
