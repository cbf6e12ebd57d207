"""The pymavlink shell around the autopilot: links, the clock, commands, params, telemetry.

``VehicleServer.run()`` advances simulated time ``speed`` times faster than the wall clock
in fixed physics steps, streams telemetry on every link at simulated-time rates, answers
COMMAND_LONG/COMMAND_INT with honest COMMAND_ACKs, serves the PARAM protocol and calls the
slot hook (LoRa world + record) once per slot.

Whatever arrives on a link is a stranger's datagram: a command whose parameters cannot be used
is answered DENIED, and a message that still makes its handler fail is logged and counted in
``bad_messages``, never allowed to end ``run()`` (one bad packet must not take the vehicle down).
"""

from __future__ import annotations

import os

os.environ.setdefault("MAVLINK20", "1")

import logging  # noqa: E402
import math  # noqa: E402
import select  # noqa: E402
import time  # noqa: E402
from collections.abc import Callable  # noqa: E402
from dataclasses import dataclass, field  # noqa: E402

from pymavlink import mavutil  # noqa: E402
from pymavlink.dialects.v20 import common as mav  # noqa: E402

from sitl.vehicle.autopilot import ACCEPTED, DENIED, UNSUPPORTED, Autopilot  # noqa: E402
from sitl.vehicle.modes import FlightMode  # noqa: E402
from sitl.vehicle.params import ParamError, decode_wire_value  # noqa: E402
from sitl.vehicle.telemetry import DEFAULT_RATES_HZ, TelemetryBuilder  # noqa: E402
from sitl.world import kinematics as kin  # noqa: E402

log = logging.getLogger(__name__)

PHYSICS_DT_S = kin.STEP_S
"""Physics step in simulated seconds (20 Hz): a tenth of the velocity loop's time constant."""
SYSTEM_ID, COMPONENT_ID = 1, 1
MAX_LAG_WALL_S = 0.05
"""When the process falls further behind than this (wall seconds), simulated time slips instead
of jumping ahead: a stalled vehicle must not fast-forward past setpoints still in its socket."""


NO_ACK = None
"""What ``_dispatch`` returns for a command PX4 leaves unanswered (no COMMAND_ACK)."""


class LinkError(ValueError):
    """A MAVLink URL that cannot be used."""


class BadCommandParam(ValueError):
    """A command parameter this vehicle cannot use (NaN, infinite, not one of the allowed values)."""


def _int_param(value: float, what: str) -> int:
    """A command parameter that stands for an integer: MAVLink sends it as a float, which may be
    NaN ("unset", as MAVSDK fills unused params) or out of any integer's range. Rounded to the
    nearest, as PX4's lroundf does."""
    if not math.isfinite(value) or abs(value) > 2**31:
        raise BadCommandParam(f"{what} = {value!r} is not an integer")
    return int(round(value))


def normalise_url(url: str, allow_remote: bool = False) -> str:
    """``udpout://127.0.0.1:14540`` (MAVSDK style) or ``udpout:127.0.0.1:14540`` -> pymavlink form."""
    if "://" in url:
        url = url.replace("://", ":", 1)
    kind, _, rest = url.partition(":")
    if kind not in ("udpout", "udpin", "udp", "tcp", "tcpin"):
        raise LinkError(f"MAVLink URL {url!r}: expected udpout:HOST:PORT, udpin:HOST:PORT or tcp:HOST:PORT")
    host, _, port = rest.rpartition(":")
    if not host or not port.isdigit():
        raise LinkError(f"MAVLink URL {url!r}: expected HOST:PORT after {kind}:")
    if not allow_remote and not (host.startswith("127.") or host == "localhost"):
        raise LinkError(f"MAVLink URL {url!r}: host {host} is not loopback (pass --allow-remote to allow it)")
    return f"{kind}:{host}:{port}"


@dataclass
class Link:
    """One MAVLink endpoint (the companion port or the ground-station port)."""

    name: str
    url: str
    conn: object = None
    intervals_s: dict[int, float] = field(default_factory=dict)
    next_due_s: dict[int, float] = field(default_factory=dict)

    def open(self) -> None:
        try:
            self.conn = mavutil.mavlink_connection(self.url, source_system=SYSTEM_ID,
                                                   source_component=COMPONENT_ID, dialect="common")
        except OSError as exc:
            raise LinkError(f"{self.name} link {self.url}: {exc}") from exc
        self.conn.mav.robust_parsing = True
        for msg_id, hz in DEFAULT_RATES_HZ.items():
            self.intervals_s[msg_id] = 1.0 / hz
            self.next_due_s[msg_id] = 0.0

    def send(self, msg) -> None:
        try:
            self.conn.mav.send(msg)
        except OSError as exc:  # nobody listening yet on a udpout port: keep going, like PX4
            log.debug("%s: send failed: %s", self.name, exc)

    def fileno(self) -> int:
        return self.conn.port.fileno()


class VehicleServer:
    """Runs the simulated vehicle until ``stop()``."""

    def __init__(self, ap: Autopilot, telemetry: TelemetryBuilder, links: list[Link], speed: float = 1.0,
                 slot_s: float = 2.0, on_slot: Callable[[int], None] | None = None,
                 scheduled: list[tuple[float, Callable[[], None]]] | None = None,
                 on_step: Callable[[float], None] | None = None):
        if not speed > 0:
            raise ValueError(f"speed factor must be > 0, got {speed!r}")
        self.ap, self.tm, self.links, self.speed = ap, telemetry, links, float(speed)
        self.slot_s, self.on_slot, self.on_step = slot_s, on_slot, on_step
        self.scheduled = sorted(scheduled or [], key=lambda item: item[0])
        self._stop = False
        self._next_slot = 0
        self.slipped_s = 0.0
        """Simulated seconds given up because the process could not keep up with ``speed``."""
        self.bad_messages = 0
        """Received messages whose handling failed; each was logged and dropped."""

    def stop(self) -> None:
        self._stop = True

    # ----- the loop -------------------------------------------------------------------------
    def run(self) -> None:
        for link in self.links:
            if link.conn is None:
                link.open()
        wall0 = time.monotonic()
        sim0 = self.ap.t_s
        self._maybe_slot()
        while not self._stop:
            target_s = sim0 + (time.monotonic() - wall0) * self.speed
            lag_s = target_s - self.ap.t_s - MAX_LAG_WALL_S * self.speed
            if lag_s > 0:
                sim0 -= lag_s
                target_s -= lag_s
                self.slipped_s += lag_s
            while self.ap.t_s + PHYSICS_DT_S <= target_s and not self._stop:
                self.ap.step(PHYSICS_DT_S)
                self._run_scheduled()
                self._flush_events()
                self._stream()
                self._maybe_slot()
                if self.on_step is not None:
                    self.on_step(self.ap.t_s)
                # while catching up, still take setpoints in, so they are stamped near their time
                self._receive(0.0)
            wait_s = max(0.0, (self.ap.t_s + PHYSICS_DT_S - target_s) / self.speed)
            self._receive(min(wait_s, 0.02))
        if self.bad_messages:
            log.warning("%d received message(s) could not be handled and were dropped", self.bad_messages)
        if self.slipped_s > 0:
            log.warning("the clock slipped %.2f s of simulated time in %.1f s: the process could not keep up "
                        "with --speed %g", self.slipped_s, self.ap.t_s, self.speed)

    def _run_scheduled(self) -> None:
        while self.scheduled and self.scheduled[0][0] <= self.ap.t_s:
            _, action = self.scheduled.pop(0)
            action()

    def _maybe_slot(self) -> None:
        if self.on_slot is None:
            return
        while self.ap.t_s + 1e-9 >= self._next_slot * self.slot_s:
            self.on_slot(self._next_slot)
            self._next_slot += 1

    def _stream(self) -> None:
        if self.ap.mavlink_lost:
            return
        t = self.ap.t_s
        for link in self.links:
            for msg_id, interval in link.intervals_s.items():
                if interval <= 0 or t + 1e-9 < link.next_due_s.get(msg_id, 0.0):
                    continue
                due = link.next_due_s.get(msg_id, 0.0) + interval
                link.next_due_s[msg_id] = due if due > t else t + interval
                msg = self.tm.build(link.conn.mav, msg_id)
                if msg is not None:
                    link.send(msg)

    def _flush_events(self) -> None:
        while self.ap.events:
            severity, text = self.ap.events.pop(0)
            if self.ap.mavlink_lost:
                continue
            for link in self.links:
                link.send(link.conn.mav.statustext_encode(severity, text.encode()[:50]))

    def _receive(self, timeout_s: float) -> None:
        try:
            ready, _, _ = select.select(self.links, [], [], timeout_s)
        except InterruptedError:
            return
        for link in ready:
            while True:
                try:
                    msg = link.conn.recv_match(blocking=False)
                except (OSError, mav.MAVError) as exc:
                    log.debug("%s: receive error: %s", link.name, exc)
                    break
                except Exception:  # a datagram the parser itself chokes on: drop it, keep flying
                    self._bad_message(link, None)
                    break
                if msg is None:
                    break
                try:
                    self._handle(link, msg)
                except Exception:
                    self._bad_message(link, msg)

    def _bad_message(self, link: Link, msg) -> None:
        self.bad_messages += 1
        log.exception("%s: dropped a message that could not be handled (%d so far): %s", link.name,
                      self.bad_messages, msg)

    # ----- incoming messages ----------------------------------------------------------------
    def _handle(self, link: Link, msg) -> None:
        kind = msg.get_type()
        if kind == "BAD_DATA":
            return
        target_sys = getattr(msg, "target_system", 0)
        target_comp = getattr(msg, "target_component", 0)
        if target_sys not in (0, SYSTEM_ID) or target_comp not in (0, COMPONENT_ID):
            return
        # float comparison, not int(): a NaN param1 must not raise; COMMAND_INT restores too
        if self.ap.mavlink_lost and not (kind in ("COMMAND_LONG", "COMMAND_INT")
                                         and msg.command == mav.MAV_CMD_INJECT_FAILURE
                                         and msg.param1 == mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL):
            return
        if kind == "COMMAND_LONG":
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.param5, msg.param6, msg.param7]
            self._command(link, msg, msg.command, params)
        elif kind == "COMMAND_INT":
            params = [msg.param1, msg.param2, msg.param3, msg.param4, msg.x, msg.y, msg.z]
            self._command(link, msg, msg.command, params)
        elif kind == "SET_POSITION_TARGET_LOCAL_NED":
            self.ap.on_setpoint(msg.coordinate_frame, msg.type_mask, (msg.x, msg.y, msg.z),
                                (msg.vx, msg.vy, msg.vz), msg.yaw, msg.yaw_rate, (msg.afx, msg.afy, msg.afz))
        elif kind == "PARAM_REQUEST_LIST":
            for i in range(len(self.ap.params)):
                self._send_param(link, i)
        elif kind == "PARAM_REQUEST_READ":
            key = msg.param_id if msg.param_index < 0 else int(msg.param_index)
            try:
                self._send_param(link, key)
            except ParamError as exc:
                log.info("PARAM_REQUEST_READ: %s", exc)
        elif kind == "PARAM_SET":
            self._param_set(link, msg)

    def _send_param(self, link: Link, key, links: list[Link] | None = None) -> None:
        index, p = self.ap.params.get(key)
        for out in links or [link]:
            out.send(out.conn.mav.param_value_encode(p.name.encode(), p.wire_value(), p.mav_type,
                                                     len(self.ap.params), index))

    def _param_set(self, link: Link, msg) -> None:
        try:
            _, p = self.ap.params.get(msg.param_id)
            # PX4 mavlink_parameters: the declared type must be the parameter's own (INT32 for an
            # int, REAL32 for a float), else "param types mismatch": nothing set, no PARAM_VALUE
            if msg.param_type != p.mav_type:
                log.info("PARAM_SET %s: param type %d, the parameter is %d", p.name, msg.param_type, p.mav_type)
                self.ap.events.append((mav.MAV_SEVERITY_INFO, f"[pm] param types mismatch param: {p.name}"[:50]))
                return
            value = decode_wire_value(msg.param_value, msg.param_type)
            self.ap.params.set(p.name, value)
        except (ParamError, ValueError) as exc:
            log.info("PARAM_SET %s: %s", msg.param_id, exc)
            self.ap.events.append((mav.MAV_SEVERITY_WARNING, f"Param set rejected: {msg.param_id}"[:50]))
            return
        self._send_param(link, p.name, links=self.links)

    def _ack(self, link: Link, msg, command: int, result: int) -> None:
        link.send(link.conn.mav.command_ack_encode(command, result, 0, 0, msg.get_srcSystem(),
                                                   msg.get_srcComponent()))

    def _command(self, link: Link, msg, command: int, p: list[float]) -> None:
        try:
            result = self._dispatch(link, command, p)
            if result is NO_ACK:
                self._flush_events()
                return
        except (ValueError, OverflowError) as exc:  # BadCommandParam, or a conversion _int_param missed
            # MAV_RESULT_DENIED: "supported but has invalid parameters; retrying them will not work"
            log.info("command %d denied: %s", command, exc)
            self.ap.events.append((mav.MAV_SEVERITY_WARNING, f"Command {command} denied: bad parameter"[:50]))
            result = DENIED
        self._ack(link, msg, command, result)
        self._flush_events()
        if command == mav.MAV_CMD_REQUEST_MESSAGE and result == ACCEPTED:
            self._send_requested(link, _int_param(p[0], "message id"))
        elif command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES and result == ACCEPTED:
            self._send_requested(link, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION)

    def _send_requested(self, link: Link, msg_id: int) -> None:
        if msg_id == mav.MAVLINK_MSG_ID_PARAM_VALUE:
            return
        built = self.tm.build(link.conn.mav, msg_id)
        if built is not None:
            link.send(built)

    def _dispatch(self, link: Link, command: int, p: list[float]) -> int | None:
        """The MAV_RESULT to answer, or NO_ACK where PX4 sends no COMMAND_ACK at all."""
        ap = self.ap
        if command == mav.MAV_CMD_COMPONENT_ARM_DISARM:
            action = _int_param(p[0], "arm param1")
            if action not in (0, 1):
                # PX4 Commander: logged, cmd_result stays UNSUPPORTED, which is never answered
                ap._say(mav.MAV_SEVERITY_CRITICAL, f"Unsupported ARM_DISARM param: {p[0]:.3f}")
                return NO_ACK
            if action == 1:
                return ap.arm()
            return ap.disarm(force=abs(p[1] - 21196.0) < 0.5)
        if command == mav.MAV_CMD_NAV_TAKEOFF:
            alt = p[6] - self.tm.home.alt_amsl_m if math.isfinite(p[6]) else math.nan
            return ap.takeoff(alt)
        if command == mav.MAV_CMD_NAV_LAND:
            return ap.set_mode(FlightMode.LAND)
        if command == mav.MAV_CMD_NAV_RETURN_TO_LAUNCH:
            return ap.set_mode(FlightMode.RTL)
        if command == mav.MAV_CMD_DO_SET_MODE:
            if not _int_param(p[0], "mode param1") & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED:
                return UNSUPPORTED
            mode = FlightMode.from_main_sub(_int_param(p[1], "main mode"),
                                            _int_param(p[2], "sub mode") if math.isfinite(p[2]) else 0)
            return UNSUPPORTED if mode is None else ap.set_mode(mode, source=link.name)
        if command == mav.MAV_CMD_USER_1:
            if p[0] != 1:
                return DENIED
            ap.do_pilot_override()
            return ACCEPTED
        if command == mav.MAV_CMD_INJECT_FAILURE:
            return ap.inject_failure(_int_param(p[0], "failure unit"), _int_param(p[1], "failure type"))
        if command == mav.MAV_CMD_REQUEST_MESSAGE:
            msg_id = _int_param(p[0], "message id")
            known = msg_id in DEFAULT_RATES_HZ or msg_id == mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION
            return ACCEPTED if known else DENIED
        if command == mav.MAV_CMD_REQUEST_AUTOPILOT_CAPABILITIES:
            return ACCEPTED
        if command == mav.MAV_CMD_SET_MESSAGE_INTERVAL:
            if not math.isfinite(p[1]):
                raise BadCommandParam(f"message interval = {p[1]!r} us")
            return self._set_interval(link, _int_param(p[0], "message id"), p[1])
        if command == mav.MAV_CMD_GET_MESSAGE_INTERVAL:
            msg_id = _int_param(p[0], "message id")
            interval = link.intervals_s.get(msg_id)
            us = 0 if interval is None else (-1 if interval <= 0 else int(interval * 1e6))
            link.send(link.conn.mav.message_interval_encode(msg_id, us))
            return ACCEPTED
        return UNSUPPORTED

    def _set_interval(self, link: Link, msg_id: int, interval_us: float) -> int:
        if msg_id not in DEFAULT_RATES_HZ:
            return DENIED
        if interval_us < 0:
            link.intervals_s[msg_id] = 0.0
        elif interval_us == 0:
            link.intervals_s[msg_id] = 1.0 / DEFAULT_RATES_HZ[msg_id]
        else:
            link.intervals_s[msg_id] = max(interval_us * 1e-6, PHYSICS_DT_S)
        link.next_due_s[msg_id] = self.ap.t_s
        return ACCEPTED
