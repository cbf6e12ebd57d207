"""The companion's safety logic as a pure state machine: no MAVSDK, no clocks, no sockets.

It owns the decisions DESIGN.md's safety model asks for — the own geofence, pilot override, the
slot watchdog, lost LoRa (hover, then an expanding-square search), lost autopilot link, battery and
mission budget — and answers each event with a :class:`Directive` that the thin MAVSDK layer
(`companion/vehicle.py`) carries out. Every transition is unit-tested without a vehicle.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field
from enum import StrEnum

from companion.config import Geofence

log = logging.getLogger(__name__)

FOUND_GAIN_PER_S = 0.35
"""approach to the estimate: speed = gain x distance (capped at the search speed)"""
FOUND_STILL_M_S = 2.0
"""ground speed under which the drone counts as hovering over the estimate"""


class Phase(StrEnum):
    """What the companion is doing."""

    STANDBY = "standby"
    """not commanding yet (startup, waiting for handover)"""
    CLIMB = "climb"
    """in offboard under our control, climbing to the search altitude"""
    SEARCH = "search"
    """homing: the policy decides each slot"""
    LORA_HOVER = "lora_hover"
    """reports lost for N slots: hover one slot"""
    LORA_PATTERN = "lora_pattern"
    """still lost: expanding-square search around the last good position"""
    FOUND = "found"
    """flying to / hovering over the estimate"""
    LINK_LOST = "link_lost"
    """no heartbeat: commanding paused"""
    ENDED = "ended"
    """commanding is over (Hold, RTL, pilot override); telemetry may still be recorded"""


class Action(StrEnum):
    """What the I/O layer must do."""

    VELOCITY = "velocity"
    """send this NED velocity setpoint (offboard)"""
    HOLD = "hold"
    """request Hold (stop offboard) and end the mission"""
    RTL = "rtl"
    """request return to launch and end the mission"""
    RELEASE = "release"
    """stop commanding at once and touch nothing: the pilot has the vehicle"""
    ASK_POLICY = "ask_policy"
    """search normally: ask the policy for this slot's move"""
    NONE = "none"
    """nothing to change"""


@dataclass(frozen=True)
class Directive:
    action: Action
    vel_en_m_s: tuple[float, float] = (0.0, 0.0)
    reason: str = ""


def clip_to_fence(fence: Geofence, pos_en_m: tuple[float, float], vel_en_m_s: tuple[float, float],
                  horizon_s: float, margin_m: float, accel_m_s2: float | None = None,
                  speed_now_m_s: float | None = None) -> tuple[tuple[float, float], bool]:
    """Clip a velocity so that flying it for ``horizon_s`` stays ``margin_m`` inside the fence.

    With the vehicle's acceleration limit ``accel_m_s2`` the stop that follows counts too: the
    braking distance from the faster of the new setpoint and the vehicle's speed now
    (``speed_now_m_s``; default: the commanded speed) must fit inside as well. At cruise speed it
    is as long as the margin itself (40 m from 20 m/s at 5 m/s^2, 67 m at PX4's default 3 m/s^2).

    Returns (velocity, clipped). Outside the allowed disc, any non-zero command becomes a
    return toward the centre, fast enough to be back inside within the horizon (at most the
    commanded speed).
    """
    r_lim = max(fence.radius_m - margin_m, 0.0)
    px = pos_en_m[0] - fence.center_en_m[0]
    py = pos_en_m[1] - fence.center_en_m[1]
    vx, vy = vel_en_m_s
    speed = math.hypot(vx, vy)
    if speed == 0.0:
        return (0.0, 0.0), False
    dist = math.hypot(px, py)
    if dist > r_lim:
        # back inside within one horizon, no faster than commanded (no bang-bang at the edge)
        inward = min(speed, max((dist - r_lim) / horizon_s, 1.0))
        return (-px / dist * inward, -py / dist * inward), True
    v_now = speed if speed_now_m_s is None else speed_now_m_s
    brake = (lambda u: max(u, v_now) ** 2 / (2.0 * accel_m_s2)) if accel_m_s2 else (lambda u: 0.0)
    ux, uy = vx / speed, vy / speed
    reach = speed * horizon_s + brake(speed)
    if math.hypot(px + ux * reach, py + uy * reach) <= r_lim:
        return (vx, vy), False
    # the longest way L >= 0 along the command with |p + L u| = r_lim (p is inside: one root is >= 0)
    b = 2.0 * (px * ux + py * uy)
    c = px * px + py * py - r_lim * r_lim
    way = min(max((-b + math.sqrt(max(b * b - 4 * c, 0.0))) / 2.0, 0.0), reach)
    # the speed u whose flight over the horizon and stop take that way: u h + brake(u) = L
    u = (way - brake(0.0)) / horizon_s
    if accel_m_s2 and u > v_now:
        u = accel_m_s2 * (-horizon_s + math.sqrt(horizon_s ** 2 + 2.0 * way / accel_m_s2))
    u = min(max(u, 0.0), speed)
    return (ux * u, uy * u), True


def within_disc(point_en_m: tuple[float, float], center_en_m: tuple[float, float],
                radius_m: float) -> tuple[float, float]:
    """The point, or the nearest point of the disc when it lies beyond it."""
    de, dn = point_en_m[0] - center_en_m[0], point_en_m[1] - center_en_m[1]
    d = math.hypot(de, dn)
    if d <= radius_m:
        return point_en_m
    return center_en_m[0] + de / d * radius_m, center_en_m[1] + dn / d * radius_m


@dataclass
class ExpandingSquare:
    """The standard expanding-square search (legs N, E, S, W; the leg grows every two legs)."""

    center_en_m: tuple[float, float]
    leg_m: float
    reach_m: float
    """a waypoint counts as reached within this distance"""
    allowed: tuple[tuple[float, float], float] | None = None
    """(centre, radius) of the disc the fence clip keeps the drone in: a corner beyond it is flown
    to the nearest point of the disc instead (the clip would stop the drone short of it for good)"""
    _index: int = 0
    _waypoint: tuple[float, float] | None = None

    def waypoint(self, k: int) -> tuple[float, float]:
        """The corner after leg k (0-based)."""
        e, n = self.center_en_m
        dirs = ((0.0, 1.0), (1.0, 0.0), (0.0, -1.0), (-1.0, 0.0))
        for i in range(k + 1):
            length = self.leg_m * (i // 2 + 1)
            de, dn = dirs[i % 4]
            e, n = e + de * length, n + dn * length
        return e, n

    def velocity(self, pos_en_m: tuple[float, float], speed_m_s: float) -> tuple[float, float]:
        """Velocity toward the current corner; advances to the next corner when it is reached."""
        if self._waypoint is None:
            self._waypoint = self._reachable(self.waypoint(self._index))
        for _ in range(4):
            de = self._waypoint[0] - pos_en_m[0]
            dn = self._waypoint[1] - pos_en_m[1]
            d = math.hypot(de, dn)
            if d > self.reach_m:
                return de / d * speed_m_s, dn / d * speed_m_s
            self._index += 1
            self._waypoint = self._reachable(self.waypoint(self._index))
        return 0.0, 0.0

    def _reachable(self, corner: tuple[float, float]) -> tuple[float, float]:
        return corner if self.allowed is None else within_disc(corner, *self.allowed)


@dataclass(frozen=True)
class SafetyParams:
    """The numbers the state machine needs (taken from CompanionConfig)."""

    fence: Geofence
    speed_m_s: float
    slot_s: float
    max_mission_s: float
    battery_reserve: float
    lost_lora_slots: int
    pattern_leg_m: float
    on_found: str = "hold"
    found_hover_tolerance_m: float = 10.0
    found_settle_s: float | None = 30.0
    """the found approach's time limit beyond its flight at cruise speed (from where the found
    was declared): past it the drone holds where it is, the find and its estimate standing
    (a vehicle that cannot settle within the tolerance, in gusts or with a wandering position,
    would otherwise fly the approach until the mission budget ran out); None: no limit"""
    fence_margin_m: float | None = None
    """keep this far inside the fence (default: one slot of flight)"""
    setpoint_hold_s: float | None = None
    """the longest time a velocity setpoint can be flown before the next one (or the watchdog's
    zero) replaces it: the fence clip's horizon (default: one slot). The mission derives it from
    its loop's timing (``companion.mission.longest_setpoint_hold_s``): a setpoint clipped for one
    slot but flown for two and more would carry the drone past the margin"""
    brake_accel_m_s2: float | None = None
    """the vehicle's horizontal acceleration limit (MPC_ACC_HOR, or vehicle_accel_m_s2): the fence
    clip leaves room for the stop from the vehicle's speed (None: not known, see
    ``assumed_brake_accel_m_s2``)"""
    assumed_brake_accel_m_s2: float | None = 2.5
    """the acceleration the fence clip assumes for the stop while the vehicle's is not known (an
    autopilot without MPC_ACC_HOR, or one that refused the read): below PX4's default
    MPC_ACC_HOR (3 m/s^2) and equal to ArduPilot's default WPNAV_ACCEL (2.5 m/s^2), so the
    stop from 20 m/s, 80 m, is not left to a 40 m margin. None or 0: the stop is left to the
    margin"""

    @property
    def fence_brake_accel_m_s2(self) -> float | None:
        """The acceleration the fence clip plans the stop with: the vehicle's, else the assumed one."""
        return self.brake_accel_m_s2 or self.assumed_brake_accel_m_s2 or None

    @property
    def margin_m(self) -> float:
        return self.fence_margin_m if self.fence_margin_m is not None else self.speed_m_s * self.slot_s

    @property
    def horizon_s(self) -> float:
        return self.setpoint_hold_s if self.setpoint_hold_s is not None else self.slot_s


@dataclass
class Supervisor:
    """The mission's safety state machine. Feed it events; do what its directives say."""

    p: SafetyParams
    phase: Phase = Phase.STANDBY
    end_reason: str | None = None
    requested_mode: str | None = None
    """the flight mode we asked for last (OFFBOARD, HOLD, RETURN_TO_LAUNCH)"""
    t_start_s: float | None = None
    lost_slots: int = 0
    last_good_en_m: tuple[float, float] | None = None
    pattern: ExpandingSquare | None = None
    found_target_en_m: tuple[float, float] | None = None
    found_deadline_s: float | None = None
    """when the found approach gives up settling and holds where it is (``found_settle_s``)"""
    t_slot_s: float | None = None
    """the time of the last slot boundary (``on_slot``)"""
    misses: int = 0
    released: bool = False
    """commanding ended because someone else has the vehicle (pilot override, failsafe)"""
    found: bool = False
    """the search ended because the policy found the person (the hover over the estimate was
    reached): the one source of the found report, never read from the wording of a reason"""
    events: list[str] = field(default_factory=list)
    _phase_before_link_loss: Phase | None = None

    # -- life cycle -------------------------------------------------------------------------
    @property
    def commanding(self) -> bool:
        """True while our setpoints drive the vehicle (we must keep deciding every slot)."""
        return self.phase not in (Phase.STANDBY, Phase.ENDED)

    def _note(self, text: str) -> None:
        log.info("safety: %s", text)
        self.events.append(text)

    def note(self, text: str) -> None:
        """Keep what the I/O layer met (a refused Hold, a failed return) among the events that
        the result line reports."""
        self._note(text)

    def _end(self, action: Action, reason: str) -> Directive:
        self.phase = Phase.ENDED
        self.end_reason = reason
        if action is Action.HOLD:
            self.requested_mode = "HOLD"
        elif action is Action.RTL:
            self.requested_mode = "RETURN_TO_LAUNCH"
        self._note(f"end ({action.value}): {reason}")
        return Directive(action, reason=reason)

    def begin_offboard(self) -> None:
        """The vehicle is in offboard under our control (before the climb to the search altitude)."""
        self.phase = Phase.CLIMB
        self.requested_mode = "OFFBOARD"
        self._note("offboard active under companion control")

    def on_climb(self, t_s: float | None, battery_fraction: float | None, deadline_s: float | None,
                 what: str = "") -> Directive:
        """During the climb to the search altitude (no slot loop yet): a battery under the reserve
        returns, and a climb past its deadline (vehicle time) holds where it is, with ``what``
        (how far from the altitude) in the reason."""
        if self.phase is not Phase.CLIMB:
            return Directive(Action.NONE)
        if battery_fraction is not None and battery_fraction < self.p.battery_reserve:
            return self._end(Action.RTL, f"battery {battery_fraction:.0%} below the reserve "
                                         f"{self.p.battery_reserve:.0%} during the climb: returning")
        if deadline_s is not None and t_s is not None and t_s > deadline_s:
            return self._end(Action.HOLD, f"the climb to the search altitude did not end in time{what}: holding")
        return Directive(Action.NONE)

    def start(self, t_s: float, pos_en_m: tuple[float, float]) -> None:
        """Offboard is active under our control; the search begins at vehicle time t_s."""
        self.phase = Phase.SEARCH
        self.requested_mode = "OFFBOARD"
        self.t_start_s = t_s
        self.last_good_en_m = pos_en_m
        self._note(f"search started at t={t_s:.1f}s")

    def stop(self, reason: str) -> Directive:
        """An operator stop (SIGINT/SIGTERM): Hold if we command, else leave the pilot alone."""
        if self.commanding:
            return self._end(Action.HOLD, reason)
        self.end_reason = self.end_reason or reason
        return Directive(Action.NONE, reason=reason)

    # -- vehicle events ---------------------------------------------------------------------
    def on_mode(self, mode: str) -> Directive:
        """A flight mode report. A change we did not request while commanding ends commanding at once;
        so does one while the link is lost (the heartbeats that bring it end the loss) or while our
        Hold or return is on its way (the pilot or a failsafe took the vehicle meanwhile)."""
        if self.phase is Phase.STANDBY:
            return Directive(Action.NONE)
        if self.phase is Phase.ENDED:
            if self.released or self.requested_mode is None or mode in (self.requested_mode, "OFFBOARD"):
                return Directive(Action.NONE)
            return self._release(mode, f"we had asked for {self.requested_mode}: not sending anything more")
        if self.phase is Phase.LINK_LOST:
            if mode == "OFFBOARD":
                return Directive(Action.NONE)  # the heartbeat watch resumes
            return self._release(mode, "during the autopilot link loss: not taking control back")
        if mode == self.requested_mode:
            return Directive(Action.NONE)
        return self._release(mode, f"we had requested {self.requested_mode}")

    def _release(self, mode: str, context: str) -> Directive:
        # a pilot selects a manual mode; the autopilot's own failsafes go to Hold, RTL or Land
        who = "pilot override" if mode in {"POSCTL", "ALTCTL", "MANUAL", "STABILIZED", "ACRO"} else (
            "the autopilot took over (failsafe or operator)")
        reason = f"control released: {who}, flight mode changed to {mode} ({context})"
        if self.phase is Phase.ENDED:
            self._note(reason)  # the search had ended already: its end reason stays
            d = Directive(Action.RELEASE, reason=reason)
        else:
            d = self._end(Action.RELEASE, reason)
        self.requested_mode = None
        self.released = True
        return d

    def on_link(self, alive: bool, mode: str | None) -> Directive:
        """Heartbeat lost (alive=False) or back (alive=True, with the vehicle's mode then)."""
        if not alive:
            if self.commanding and self.phase is not Phase.LINK_LOST:
                self._phase_before_link_loss = self.phase
                self.phase = Phase.LINK_LOST
                self._note("autopilot link lost: commanding paused (zero velocity)")
                return Directive(Action.VELOCITY, (0.0, 0.0), "autopilot link lost")
            return Directive(Action.NONE)
        if self.phase is not Phase.LINK_LOST:
            return Directive(Action.NONE)
        if mode == "OFFBOARD":
            self.phase = self._phase_before_link_loss or Phase.SEARCH
            self._note("autopilot link back, still in offboard under our control: resuming")
            return Directive(Action.NONE, reason="link restored")
        reason = f"control released: autopilot link back but the vehicle is in {mode}, not taking control back"
        d = self._end(Action.RELEASE, reason)
        self.requested_mode = None
        self.released = True
        return d

    # -- slot events ------------------------------------------------------------------------
    def on_slot(self, t_s: float, pos_en_m: tuple[float, float], received: bool,
                battery_fraction: float | None, ground_speed_m_s: float) -> Directive:
        """A slot boundary: budgets, lost-LoRa handling. ASK_POLICY means search normally.
        ``ground_speed_m_s``: the vehicle's measured horizontal speed (a found is held only once
        the vehicle is nearly still; no default, lest a caller hold at cruise speed)."""
        if self.phase in (Phase.STANDBY, Phase.ENDED, Phase.LINK_LOST, Phase.CLIMB):
            return Directive(Action.NONE)
        self.t_slot_s = t_s
        if self.t_start_s is not None and t_s - self.t_start_s >= self.p.max_mission_s:
            return self._end(Action.RTL, f"mission budget of {self.p.max_mission_s:.0f} s spent: returning")
        if battery_fraction is not None and battery_fraction < self.p.battery_reserve:
            return self._end(Action.RTL, f"battery {battery_fraction:.0%} below the reserve "
                                         f"{self.p.battery_reserve:.0%}: returning")
        if self.phase is Phase.FOUND:
            if self.found_deadline_s is not None and t_s >= self.found_deadline_s:
                return self._found_unsettled(pos_en_m)
            return self.found_step(pos_en_m, ground_speed_m_s)
        if received:
            self.lost_slots = 0
            self.last_good_en_m = pos_en_m
            if self.phase in (Phase.LORA_HOVER, Phase.LORA_PATTERN):
                self.phase = Phase.SEARCH
                self.pattern = None
                self._note("LoRa reports back: resuming homing")
            return Directive(Action.ASK_POLICY)
        self.lost_slots += 1
        if self.phase is Phase.SEARCH:
            if self.lost_slots < self.p.lost_lora_slots:
                return Directive(Action.ASK_POLICY)
            self.phase = Phase.LORA_HOVER
            self._note(f"no LoRa report for {self.lost_slots} slots: hovering")
            return Directive(Action.VELOCITY, (0.0, 0.0), "lost LoRa: hover")
        if self.phase is Phase.LORA_HOVER:
            self.phase = Phase.LORA_PATTERN
            centre = self.last_good_en_m or pos_en_m
            self.pattern = ExpandingSquare(centre, self.p.pattern_leg_m, self.p.speed_m_s * self.p.slot_s / 2,
                                           self._allowed())
            self._note(f"still no LoRa: expanding-square search around ({centre[0]:.0f}, {centre[1]:.0f}) m")
        if self.pattern is None:
            self.pattern = ExpandingSquare(self.last_good_en_m or pos_en_m, self.p.pattern_leg_m,
                                           self.p.speed_m_s * self.p.slot_s / 2, self._allowed())
        vel = self.pattern.velocity(pos_en_m, self.p.speed_m_s)
        return self.fence_directive(pos_en_m, vel, "lost LoRa: search pattern", ground_speed_m_s)

    def _allowed(self) -> tuple[tuple[float, float], float]:
        """The disc the fence clip keeps the drone in: the fence less its margin."""
        return self.p.fence.center_en_m, max(self.p.fence.radius_m - self.p.margin_m, 0.0)

    def found_target(self, pos_en_m: tuple[float, float],
                     estimate_en_m: tuple[float, float] | None) -> tuple[float, float]:
        """Where a found is held: the estimate; the drone's position when there is none or it
        lies outside the fence; and the nearest point the fence clip lets the drone reach when
        that lies in the fence's margin (the approach would stop short of it for good)."""
        inside = estimate_en_m is not None and self.p.fence.contains(*estimate_en_m)  # (False for NaN)
        return within_disc(estimate_en_m if inside else pos_en_m, *self._allowed())

    def fence_directive(self, pos_en_m: tuple[float, float], vel_en_m_s: tuple[float, float],
                        reason: str, ground_speed_m_s: float | None = None) -> Directive:
        """A velocity directive after the own geofence has clipped it (the clip is logged).
        ``ground_speed_m_s``: the vehicle's speed now, which its stop starts from (default: the
        commanded speed)."""
        if not all(math.isfinite(v) for v in (*pos_en_m, *vel_en_m_s)):
            # no fence can be judged from a position that is not finite: stand still
            return Directive(Action.VELOCITY, (0.0, 0.0), f"{reason}; position {pos_en_m} or velocity "
                                                          f"{vel_en_m_s} not finite: zero velocity")
        vel, clipped = clip_to_fence(self.p.fence, pos_en_m, vel_en_m_s, self.p.horizon_s, self.p.margin_m,
                                     self.p.fence_brake_accel_m_s2, ground_speed_m_s)
        if clipped:
            reason = (f"{reason}; geofence clip ({vel_en_m_s[0]:.1f}, {vel_en_m_s[1]:.1f}) -> "
                      f"({vel[0]:.1f}, {vel[1]:.1f}) m/s")
            log.warning("geofence: %s at (%.0f, %.0f) m", reason, pos_en_m[0], pos_en_m[1])
        return Directive(Action.VELOCITY, vel, reason)

    def on_policy(self, pos_en_m: tuple[float, float], vel_en_m_s: tuple[float, float], found: bool,
                  estimate_en_m: tuple[float, float] | None, *, ground_speed_m_s: float) -> Directive:
        """The policy's decision for this slot, made safe. ``ground_speed_m_s``: the vehicle's
        measured horizontal speed; a found is held only once the vehicle is nearly still over the
        estimate, also on the slot it is declared (a Hold entered at cruise speed brakes to a stop
        tens of metres on, as PX4's Loiter does)."""
        if not self.commanding or self.phase is not Phase.SEARCH:
            return Directive(Action.NONE)
        if found:
            target = self.found_target(pos_en_m, estimate_en_m)
            self.found_target_en_m = target
            self.phase = Phase.FOUND
            t_now = self.t_slot_s if self.t_slot_s is not None else self.t_start_s
            if self.p.found_settle_s is not None and t_now is not None:
                flight_s = math.dist(target, pos_en_m) / max(self.p.speed_m_s, 1e-6)
                self.found_deadline_s = t_now + flight_s + self.p.found_settle_s
            self._note(f"person found: hovering over ({target[0]:.0f}, {target[1]:.0f}) m")
            return self.found_step(pos_en_m, ground_speed_m_s)
        return self.fence_directive(pos_en_m, vel_en_m_s, "policy", ground_speed_m_s)

    def on_look(self, radius95_m: float, max_radius95_m: float, why: str | None = None) -> Directive:
        """The policy says "found" but is not sure enough: a look (hover this slot; the search goes on).
        ``why``: another reason than the radius (an estimate that is not finite)."""
        if not self.commanding or self.phase is not Phase.SEARCH:
            return Directive(Action.NONE)
        why = why or f"a 95% radius of {radius95_m:.0f} m > {max_radius95_m:.0f} m"
        reason = f"look: found declared with {why}; hovering this slot, the search goes on"
        self._note(reason)
        return Directive(Action.VELOCITY, (0.0, 0.0), reason)

    def on_look_unseen(self) -> Directive:
        """The policy says "found" and the look's confirmation sees nobody: hover this slot, search on."""
        if not self.commanding or self.phase is not Phase.SEARCH:
            return Directive(Action.NONE)
        reason = "look: the camera sees nobody here; hovering this slot, the search goes on"
        self._note(reason)
        return Directive(Action.VELOCITY, (0.0, 0.0), reason)

    def _found_unsettled(self, pos_en_m: tuple[float, float]) -> Directive:
        """The found approach ran past its limit: the find stands, the drone holds where it is
        (or returns, by option), and the reason says how far from the estimate."""
        self.found = True
        tgt = self.found_target_en_m or pos_en_m
        off = math.dist(tgt, pos_en_m)
        why = (f"person found: the approach did not settle within {self.p.found_hover_tolerance_m:.0f} m of the "
               f"estimate in time ({off:.0f} m off)")
        if self.p.on_found == "return":
            return self._end(Action.RTL, f"{why}: returning to launch")
        return self._end(Action.HOLD, f"{why}: holding here")

    def found_step(self, pos_en_m: tuple[float, float], ground_speed_m_s: float) -> Directive:
        """Fly to the estimate, slowing down; once there and nearly still, Hold (or return, by option)."""
        if self.found_target_en_m is None:
            self.found_target_en_m = pos_en_m
        de = self.found_target_en_m[0] - pos_en_m[0]
        dn = self.found_target_en_m[1] - pos_en_m[1]
        d = math.hypot(de, dn)
        if d <= self.p.found_hover_tolerance_m and ground_speed_m_s <= FOUND_STILL_M_S:
            self.found = True
            if self.p.on_found == "return":
                return self._end(Action.RTL, "person found: returning to launch")
            return self._end(Action.HOLD, "person found: holding over the estimate")
        if d < 1e-6:
            return Directive(Action.VELOCITY, (0.0, 0.0), "found: over the estimate, slowing")
        speed = min(self.p.speed_m_s, FOUND_GAIN_PER_S * d)
        return self.fence_directive(pos_en_m, (de / d * speed, dn / d * speed), "found: to the estimate",
                                    ground_speed_m_s)

    def fail(self, reason: str) -> Directive:
        """Something inside the companion failed (e.g. the policy raised): Hold and end."""
        if self.commanding:
            return self._end(Action.HOLD, reason)
        self.end_reason = self.end_reason or reason
        return Directive(Action.NONE, reason=reason)

    def on_decided(self) -> None:
        """A slot's decision was carried out: the watchdog's count of consecutive misses restarts."""
        self.misses = 0

    def on_late_decision(self) -> Directive:
        """The watchdog: the slot's decision missed its deadline."""
        if self.phase in (Phase.STANDBY, Phase.ENDED, Phase.LINK_LOST):
            return Directive(Action.NONE)
        self.misses += 1
        if self.misses == 1:
            self._note("watchdog: decision late, zero velocity")
            return Directive(Action.VELOCITY, (0.0, 0.0), "watchdog: late decision")
        return self._end(Action.HOLD, f"watchdog: {self.misses} missed deadlines in a row")
