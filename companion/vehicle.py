"""The thin MAVSDK layer: connect, health, takeoff, offboard velocity, Hold/RTL, telemetry streams.

Uses the in-process ``mavsdk`` 4.x binding (``mavsdk.asyncio``) as a companion-computer component.
Every await has a timeout. Telemetry streams run as tasks of a caller's TaskGroup and keep a
:class:`VehicleState` current; the vehicle clock is LOCAL_POSITION_NED.time_boot_ms (simulated
time under SITL), read through MavlinkDirect together with the measured position.
"""

from __future__ import annotations

import asyncio
import json
import logging
import math
import time
from collections.abc import Awaitable, Callable
from dataclasses import dataclass, field
from typing import Any, TypeVar

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk, System
from mavsdk.asyncio.exceptions import MavsdkError
from mavsdk.asyncio.plugins.action import ActionAsync
from mavsdk.asyncio.plugins.mavlink_direct import MavlinkDirectAsync, MavlinkMessage
from mavsdk.asyncio.plugins.offboard import OffboardAsync, OffboardError, VelocityNedYaw
from mavsdk.asyncio.plugins.param import ParamAsync
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync

log = logging.getLogger(__name__)
T = TypeVar("T")

CALL_TIMEOUT_S = 5.0
CLOCK_OFFSET_SAMPLES = 20
"""how many of the latest clock samples the vehicle clock's offset is taken from (the least
delayed of them): 2 s of LOCAL_POSITION_NED at 10 Hz"""
CLOCK_EXTRAPOLATE_WALL_S = 0.5
"""the most wall time the vehicle clock is carried on past its latest sample"""


class VehicleError(RuntimeError):
    """The autopilot cannot be reached or refused something; the message says what and where."""


async def timed(aw: Awaitable[T], timeout_s: float, what: str) -> T:
    """Await with a timeout; a timeout becomes VehicleError naming the call."""
    try:
        async with asyncio.timeout(timeout_s):
            return await aw
    except TimeoutError as exc:
        raise VehicleError(f"{what}: no answer within {timeout_s:.1f} s") from exc


async def commanded(aw: Awaitable[T], timeout_s: float, what: str) -> T:
    """A command to the vehicle, with a timeout: what MAVSDK raises when the request fails
    (``OffboardError``, ``ActionError``: denied, no connection, busy) becomes VehicleError
    naming the call, as a timeout does, so that the mission handles one kind of refusal and a
    dropped link is never a crash."""
    try:
        return await timed(aw, timeout_s, what)
    except MavsdkError as exc:
        raise VehicleError(f"{what} refused by the vehicle: {exc}") from exc


@dataclass
class VehicleState:
    """The latest telemetry; updated by the stream tasks."""

    mode: str = "UNKNOWN"
    armed: bool = False
    in_air: bool = False
    in_air_known: bool = False
    """True once the autopilot has said whether it is in the air (``in_air`` is a default before)"""
    t_boot_s: float | None = None
    """vehicle clock (LOCAL_POSITION_NED.time_boot_ms / 1000)"""
    pos_ned_m: tuple[float, float, float] | None = None
    vel_ned_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    lat_deg: float = math.nan
    lon_deg: float = math.nan
    rel_alt_m: float = math.nan
    amsl_m: float = math.nan
    """altitude above mean sea level (GLOBAL_POSITION_INT.alt): the KML's and the GPX's altitude"""
    unix_minus_boot_s: float | None = None
    """the autopilot's UNIX time less its clock (SYSTEM_TIME; GPS-set on PX4): the record's UTC,
    where a companion computer without a real-time clock has no right time of its own"""
    home_lat_deg: float = math.nan
    home_lon_deg: float = math.nan
    battery_fraction: float | None = None
    last_heartbeat_wall_s: float = 0.0
    clock_samples: list[tuple[float, float]] = field(default_factory=list)
    """(wall, vehicle) pairs for the clock-rate estimate"""
    clock_top: tuple[float, float, float] | None = None
    """(wall, vehicle, rate) when the clock last advanced past every earlier sample"""

    def add_clock_sample(self, wall_s: float, t_s: float) -> None:
        """A new reading of the vehicle clock (LOCAL_POSITION_NED's time_boot_ms), arrived at ``wall_s``."""
        self.t_boot_s = t_s
        samples = self.clock_samples
        samples.append((wall_s, t_s))
        if len(samples) > 200:
            del samples[:100]
        if self.clock_top is None or t_s > self.clock_top[1]:
            self.clock_top = (wall_s, t_s, self.clock_rate())

    @property
    def pos_enu_m(self) -> tuple[float, float, float] | None:
        if self.pos_ned_m is None:
            return None
        n, e, d = self.pos_ned_m
        return (e, n, -d)

    def clock_rate(self) -> float:
        """Vehicle seconds per wall second (the SITL speed factor), 1.0 until measured."""
        rate = self._measured_rate()
        return 1.0 if rate is None else rate

    def _measured_rate(self) -> float | None:
        if len(self.clock_samples) < 2:
            return None
        samples = self.clock_samples
        (w0, v0), (w1, v1) = samples[0], samples[-1]
        if w1 - w0 < 0.5 or v1 <= v0:
            return None
        rate = (v1 - v0) / (w1 - w0)
        # between the least delayed sample of each end's quarter: an end sample that came late
        # (a burst after a stall) would tilt the rate
        q = max(1, len(samples) // 4)
        wa, va = max(samples[:q], key=lambda p: p[1] - rate * p[0])
        wb, vb = max(samples[-q:], key=lambda p: p[1] - rate * p[0])
        return (vb - va) / (wb - wa) if wb - wa >= 0.25 and vb > va else rate

    def clock_at(self, wall_s: float) -> float | None:
        """The vehicle clock at a wall instant (``time.monotonic()``), for stamping what arrives
        by another path, such as a LoRa report on the serial port.

        The latest sample alone can be stale: a sample reaches us some delay after the vehicle sent
        it, and when the telemetry's delivery stalls while the serial port's does not, a report
        stamped with ``t_boot_s`` looks older than it is (by a whole second of simulated time when
        the telemetry stalled for 83 ms at a speed factor of 12). So the clock is the measured rate
        times the wall time, offset by the least delayed of the latest samples: delays only make
        samples look late, so the estimate is behind the vehicle, if at all, save for the rate's error.
        It is carried at most CLOCK_EXTRAPOLATE_WALL_S past the latest sample; ``t_boot_s`` until
        the rate is measured."""
        rate = self._measured_rate()
        if rate is None:
            return self.t_boot_s
        recent = self.clock_samples[-CLOCK_OFFSET_SAMPLES:]
        offset = max(v - rate * w for w, v in recent)
        return offset + rate * min(wall_s, recent[-1][0] + CLOCK_EXTRAPOLATE_WALL_S)

    def deadline_clock(self, wall_s: float) -> float | None:
        """The vehicle clock the watchdog's deadlines are judged on: ``t_boot_s``, carried on from
        the clock's latest advance at the rate measured then, when the clock has stopped while the
        link lives (a heartbeat came more than CLOCK_EXTRAPOLATE_WALL_S after that advance):
        LOCAL_POSITION_NED no longer coming (its stream ended, the estimator stopped publishing)
        or a clock that jumped back would otherwise stop every deadline, and the last setpoint
        would be flown for as long. A link that falls silent (the heartbeats stop with the clock)
        is the heartbeat watch's: zero velocity, then wait."""
        if self.t_boot_s is None or self.clock_top is None:
            return self.t_boot_s
        w_top, v_top, rate = self.clock_top
        if self.last_heartbeat_wall_s - w_top <= CLOCK_EXTRAPOLATE_WALL_S:
            return self.t_boot_s
        return max(self.t_boot_s, v_top + rate * (wall_s - w_top))


class Vehicle:
    """One autopilot seen through MAVSDK."""

    def __init__(self, url: str) -> None:
        self.url = url
        self.state = VehicleState()
        self.sdk: Mavsdk | None = None
        self.system: System | None = None
        self._clock_event = asyncio.Event()
        self.wake: asyncio.Event | None = None
        """set on every new clock sample (the mission waits on it together with report arrivals)"""
        self.on_mode: Callable[[str], None] | None = None

    # -- connection ------------------------------------------------------------------------
    async def connect(self, timeout_s: float) -> None:
        config = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
        self.sdk = Mavsdk(config)
        try:
            await timed(self.sdk.add_any_connection(self.url), CALL_TIMEOUT_S, f"opening {self.url}")
        except Exception as exc:
            raise VehicleError(f"cannot open the MAVLink connection {self.url}: {exc}") from exc
        log.info("waiting up to %.0f s for an autopilot on %s", timeout_s, self.url)
        system = await timed(self.sdk.first_autopilot(timeout_s=timeout_s), timeout_s + 2.0,
                             f"first autopilot on {self.url}")
        if system is None:
            raise VehicleError(f"no autopilot heartbeat on {self.url} within {timeout_s:.0f} s")
        self.system = system
        self.telemetry = TelemetryAsync(system)
        self.action = ActionAsync(system)
        self.offboard = OffboardAsync(system)
        self.param = ParamAsync(system)
        self.direct = MavlinkDirectAsync(system)
        self.state.last_heartbeat_wall_s = time.monotonic()
        log.info("autopilot found on %s", self.url)

    def close(self) -> None:
        if self.sdk is not None:
            self.sdk.destroy()
            self.sdk = None

    # -- streams ---------------------------------------------------------------------------
    def start_streams(self, tg: asyncio.TaskGroup) -> list[asyncio.Task]:
        return [tg.create_task(_guard(name, coro), name=name) for name, coro in (
            ("mode", self._mode_stream()), ("heartbeat", self._heartbeat_stream()),
            ("local", self._local_stream()), ("position", self._position_stream()),
            ("battery", self._battery_stream()), ("in_air", self._in_air_stream()),
            ("armed", self._armed_stream()), ("home", self._home_stream()), ("epoch", self._epoch_stream()),
        )]

    async def _mode_stream(self) -> None:
        async for mode in self.telemetry.subscribe_flight_mode():
            name = getattr(mode, "name", str(mode))
            if name != self.state.mode:
                log.info("flight mode %s -> %s", self.state.mode, name)
                self.state.mode = name
                if self.on_mode is not None:
                    self.on_mode(name)

    async def _heartbeat_stream(self) -> None:
        async for msg in self.direct.subscribe_message("HEARTBEAT"):
            if msg.component_id == 1:
                self.state.last_heartbeat_wall_s = time.monotonic()

    async def _local_stream(self) -> None:
        async for msg in self.direct.subscribe_message("LOCAL_POSITION_NED"):
            try:
                f = json.loads(msg.fields_json)
                t = float(f["time_boot_ms"]) / 1000.0
                pos = (float(f["x"]), float(f["y"]), float(f["z"]))
                vel = (float(f["vx"]), float(f["vy"]), float(f["vz"]))
                if not all(math.isfinite(v) for v in (t, *pos, *vel)):
                    # (an estimator without a position): never the base of a setpoint
                    raise ValueError("a field is not finite")
                self.state.pos_ned_m, self.state.vel_ned_m_s = pos, vel
            except (KeyError, ValueError, TypeError) as exc:
                log.warning("LOCAL_POSITION_NED unreadable (%s): %s", exc, msg.fields_json[:120])
                continue
            self.state.add_clock_sample(time.monotonic(), t)
            self._clock_event.set()
            if self.wake is not None:
                self.wake.set()

    async def _position_stream(self) -> None:
        async for pos in self.telemetry.subscribe_position():
            self.state.lat_deg = pos.latitude_deg
            self.state.lon_deg = pos.longitude_deg
            self.state.rel_alt_m = pos.relative_altitude_m
            self.state.amsl_m = pos.absolute_altitude_m

    async def _battery_stream(self) -> None:
        async for bat in self.telemetry.subscribe_battery():
            pct = bat.remaining_percent
            # MAVSDK 4.x reports remaining_percent on a 0..100 scale; MAVLink's battery_remaining
            # is -1 where the autopilot does not estimate it: unknown, not an empty battery (which
            # would send the drone home at once)
            if pct is not None and math.isfinite(pct) and pct >= 0.0:
                self.state.battery_fraction = min(pct, 100.0) / 100.0

    async def _in_air_stream(self) -> None:
        async for in_air in self.telemetry.subscribe_in_air():
            self.state.in_air = bool(in_air)
            self.state.in_air_known = True

    async def _epoch_stream(self) -> None:
        async for usec in self.telemetry.subscribe_unix_epoch_time():
            boot = self.state.t_boot_s
            if usec and usec > 0 and boot is not None:  # (0: the autopilot has no time yet)
                self.state.unix_minus_boot_s = usec / 1e6 - boot

    async def _armed_stream(self) -> None:
        async for armed in self.telemetry.subscribe_armed():
            self.state.armed = bool(armed)

    async def _home_stream(self) -> None:
        async for home in self.telemetry.subscribe_home():
            self.state.home_lat_deg = home.latitude_deg
            self.state.home_lon_deg = home.longitude_deg

    async def wait_clock(self, t_s: float, timeout_s: float) -> bool:
        """Wait until the vehicle clock reaches t_s; False on wall-clock timeout."""
        deadline = time.monotonic() + timeout_s
        while self.state.t_boot_s is None or self.state.t_boot_s < t_s:
            remaining = deadline - time.monotonic()
            if remaining <= 0:
                return False
            self._clock_event.clear()
            try:
                async with asyncio.timeout(remaining):
                    await self._clock_event.wait()
            except TimeoutError:
                return False
        return True

    # -- startup ---------------------------------------------------------------------------
    async def wait_healthy(self, timeout_s: float, need_armable: bool) -> None:
        """Wait for the health checks; on timeout, name the ones still failing."""
        checks = ["is_local_position_ok", "is_global_position_ok", "is_home_position_ok"]
        if need_armable:
            checks.append("is_armable")
        failing = list(checks)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            try:
                health = await timed(self.telemetry.health(), CALL_TIMEOUT_S, "telemetry health")
            except VehicleError:
                continue
            failing = [c for c in checks if not getattr(health, c, False)]
            if not failing:
                log.info("health OK (%s)", ", ".join(checks))
                return
            await asyncio.sleep(0.2)
        raise VehicleError(f"health checks still failing after {timeout_s:.0f} s: {', '.join(failing)}")

    async def read_param_float(self, name: str) -> float | None:
        try:
            return float(await timed(self.param.get_param_float(name), CALL_TIMEOUT_S, f"param {name}"))
        except Exception as exc:  # noqa: BLE001 - a missing parameter is a warning, not a failure
            log.warning("cannot read parameter %s: %s", name, exc)
            return None

    async def arm_and_takeoff(self, takeoff_alt_m: float, timeout_s: float,
                              stop: asyncio.Event | None = None) -> bool:
        """Arm, take off and wait for the takeoff altitude; False when ``stop`` was set first.

        ``stop`` is looked at between the commands and during the climb, never by cancelling a
        command on its way: a cancelled arm or takeoff could still reach the vehicle after the
        caller has moved on to Hold."""
        def stopped() -> bool:
            return stop is not None and stop.is_set()

        await commanded(self.action.set_takeoff_altitude(takeoff_alt_m), CALL_TIMEOUT_S, "set takeoff altitude")
        if stopped():
            return False
        await commanded(self.action.arm(), CALL_TIMEOUT_S, "arm")
        if stopped():
            return False
        log.info("armed; taking off to %.0f m", takeoff_alt_m)
        await commanded(self.action.takeoff(), CALL_TIMEOUT_S, "takeoff")
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if stopped():
                return False
            pos = self.state.pos_enu_m
            if self.state.in_air and pos is not None and pos[2] >= 0.9 * takeoff_alt_m:
                return True
            await asyncio.sleep(0.05)
        raise VehicleError(f"takeoff did not reach {0.9 * takeoff_alt_m:.0f} m within {timeout_s:.0f} s")

    # -- commanding ------------------------------------------------------------------------
    async def set_velocity(self, vel_ned_m_s: tuple[float, float, float]) -> None:
        """Hand MAVSDK the offboard velocity setpoint (it resends the last one at 20 Hz);
        VehicleError when it is refused (``OffboardError``) or not taken within the timeout."""
        n, e, d = vel_ned_m_s
        await commanded(self.offboard.set_velocity_ned(VelocityNedYaw(n, e, d, float("nan"))), CALL_TIMEOUT_S,
                        "offboard velocity setpoint")

    async def start_offboard(self) -> None:
        try:
            await timed(self.offboard.start(), CALL_TIMEOUT_S, "offboard start")
        except OffboardError as exc:
            raise VehicleError(f"offboard start refused by the vehicle: {exc}") from exc

    async def hold(self, still_ours: Callable[[], bool] | None = None) -> None:
        """Leave offboard into Hold (MAVSDK's offboard stop requests Hold); fall back to action.hold,
        unless ``still_ours()`` says that the pilot or a failsafe took the vehicle meanwhile (the
        offboard stop can wait for its answer for seconds)."""
        try:
            await timed(self.offboard.stop(), CALL_TIMEOUT_S, "offboard stop")
        except Exception as exc:  # noqa: BLE001 - try the other way to Hold
            log.warning("offboard stop failed (%s); requesting Hold", exc)
        if still_ours is not None and not still_ours():
            log.info("the vehicle is no longer ours (%s): no Hold sent over it", self.state.mode)
            return
        if self.state.mode != "HOLD":
            await commanded(self.action.hold(), CALL_TIMEOUT_S, "hold")

    async def return_to_launch(self) -> None:
        await commanded(self.action.return_to_launch(), CALL_TIMEOUT_S, "return to launch")

    async def status_text(self, text: str) -> bool:
        """Send a MAVLink STATUSTEXT from our component (seen by the GCS); False if it failed."""
        if self.system is None:
            return False
        if len(text) > 50:  # STATUSTEXT's field: never cut a figure off unsaid
            log.warning("STATUSTEXT longer than 50 characters, cut: %r", text)
        fields = {"severity": 6, "text": text[:50], "id": 0, "chunk_seq": 0}
        msg = MavlinkMessage(message_name="STATUSTEXT", system_id=0, component_id=0, target_system_id=0,
                             target_component_id=0, fields_json=json.dumps(fields))
        try:
            await timed(self.direct.send_message(msg), CALL_TIMEOUT_S, "STATUSTEXT")
            return True
        except Exception as exc:  # noqa: BLE001 - a status text is best effort
            log.warning("STATUSTEXT not sent: %s", exc)
            return False


async def _guard(name: str, coro: Awaitable[Any]) -> None:
    """Run a telemetry stream; a failing stream is logged, never takes the mission down with it."""
    try:
        await coro
    except asyncio.CancelledError:
        raise
    except Exception:  # noqa: BLE001 - a stream failure must not end the mission's safety handling
        log.exception("telemetry stream %s failed", name)
