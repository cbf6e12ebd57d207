"""The search mission: startup, the slot loop on the vehicle's clock, safety directives, the ending.

The loop per slot: wait for the slot boundary on the vehicle clock; gather the report frames
that arrived; build the observation from the *measured* position; let the Supervisor decide
(budgets, lost LoRa) and, while homing, ask the policy (``PolicyWorker``: in a worker thread,
so a stalled policy cannot stall the watchdog); command the velocity, then start the policy's
background work; write the slot to the record. Independent tasks keep the setpoint's altitude
term fresh, watch the heartbeat and watch the deadlines. The beginning (``companion.startup``), the
judgement of the policy's command (``companion.command``), the setpoint stream, the watches and
the directives carried out (``companion.directives``) and the ending, the safe state
(``companion.ending``), are mixins of their own.
"""

from __future__ import annotations

import asyncio
import dataclasses
import json
import logging
import math
import resource
import signal
import time
from concurrent.futures import ThreadPoolExecutor
from datetime import UTC, datetime
from typing import Any

from companion.command import CommandMixin
from companion.config import CompanionConfig, ConfigError
from companion.directives import DirectiveMixin
from companion.ending import EndingMixin
from companion.ingest import Reading, SerialIngest, summarize_slot
from companion.policy_loader import (
    context_record,
    load_policy,
    make_context,
    parse_policy_options,
)
from companion.policy_worker import PolicyWorker
from companion.record import FlightRecord
from companion.safety import Action, Directive, Phase, SafetyParams, Supervisor
from companion.startup import StartupMixin
from companion.vehicle import Vehicle, VehicleError
from policies.api import Move, SlotObservation

log = logging.getLogger(__name__)

BOUNDARY_AFTER_BEACON_SLOTS = 0.75
"""where a slot's window ends, in slots after the expected report of a heard beacon. The FL
gateway reports a missed beacon at its deadline, 1.5 slots after the last beacon it heard
(``firmware/src/flgw_app.c``), half a slot after the expected report: at 0.5 the boundary was
that very instant, and a missed-beacon report landing just after it was taken a slot late
(with the next slot's own report a slot late in turn); 0.75 leaves a quarter slot either way"""

PHASE_REPORTS = 8
"""the last reports before the search whose arrival times place the beacons' schedule
(``beacon_phase_t``)"""


def beacon_phase_t(arrivals: list[float], slot_s: float, most: int = PHASE_REPORTS) -> float:
    """When a report of the beacons' schedule arrives with the least delay, near the last of
    ``arrivals`` (vehicle clock, s, oldest first; one a slot): each of the last ``most`` is
    taken modulo the slot against the last one (an offset in [-slot/2, slot/2)), and the
    earliest wins. A report is never early, only late (the serial line, the reader's thread,
    the mapping onto the vehicle's clock), so the last report alone, held up a few tens of
    milliseconds on a loaded machine, would shift every slot's window by as much for the whole
    search."""
    last = arrivals[-1]
    return last + min(((t - last + 0.5 * slot_s) % slot_s) - 0.5 * slot_s for t in arrivals[-most:])


REPORT_WINDOW_SLOTS = 1.0
"""a slot's window, in slots before its boundary: a report that arrived in it triggers the slot's
decision at once (``Mission._wait_boundary``)"""


def longest_setpoint_hold_s(slot_s: float, watchdog_fraction: float) -> float:
    """The longest time the loop can fly one velocity setpoint, from the position its decision
    was made at (the fence clip's horizon).

    A slot's decision comes at the earliest when a report opens its window,
    REPORT_WINDOW_SLOTS before its boundary; the next slot's decision is due at the latest at its
    own boundary (no report came) one slot later, and when that decision is late the watchdog
    replaces the setpoint with zero velocity ``watchdog_fraction`` of a slot after that boundary.
    So a setpoint lives at most (REPORT_WINDOW_SLOTS + 1 + watchdog_fraction) slots: 2.5 slots,
    100 m at 20 m/s with the defaults, where a one-slot horizon had let the drone cross the fence
    margin by up to 1.5 slots of flight. (The stop that follows is in the clip too, from the
    vehicle's acceleration limit, where it is known; the fence margin covers the watchdog's 20 ms
    of wall time between looks and the velocity loop's lag.)"""
    return slot_s * (REPORT_WINDOW_SLOTS + 1.0 + watchdog_fraction)


SEARCH_RESET_SLOTS = 10.0
"""the policy's reset at the search start may take this many slots of vehicle time (at least
SEARCH_RESET_MIN_WALL_S of wall time): the drone hovers in offboard meanwhile, with no slot loop,
watchdog or budget to end it, so a reset that hangs ends in Hold. (bayes resets in under 0.1 s.)"""
SEARCH_RESET_MIN_WALL_S = 2.0

EXIT_OK = 0
"""an orderly end: found, mission budget or battery (returned), control released, operator stop"""
EXIT_WATCHDOG = 1
"""the companion's own watchdog ended the mission (a stalled decision): Hold"""
EXIT_ERROR = 2
"""configuration, startup, link or internal error (the vehicle was put in Hold if we commanded it)"""


STATUSTEXT_CHARS = 50
"""MAVLink STATUSTEXT's text field"""


def position_text(prefix: str, e: dict[str, Any]) -> str:
    """A STATUSTEXT of a position: 5 decimals (about 1 m, finer than any 95 % radius) keep the
    worst case, "NO FIND best -89.12345,-179.12345 r95 unknown", within the 50 characters (six
    had cut the radius off west of Greenwich and south of the equator: "r95 10" for 100 m)."""
    r = e.get("radius95_m")
    r95 = "r95 unknown" if r is None else f"r95 {r:.0f}m"
    text = f"{prefix} {e['lat_deg']:.5f},{e['lon_deg']:.5f} {r95}"
    if len(text) > STATUSTEXT_CHARS:  # (a radius of a million km): the radius, not the position, shortened
        text = f"{prefix} {e['lat_deg']:.5f},{e['lon_deg']:.5f} r95 big"
    return text


class Mission(StartupMixin, CommandMixin, DirectiveMixin, EndingMixin):
    def __init__(self, cfg: CompanionConfig) -> None:
        self.cfg = cfg
        self.fence = cfg.fence()
        self.sup = Supervisor(SafetyParams(
            fence=self.fence, speed_m_s=cfg.speed_m_s, slot_s=cfg.slot_s, max_mission_s=cfg.max_mission_s,
            battery_reserve=cfg.battery_reserve, lost_lora_slots=cfg.lost_lora_slots,
            pattern_leg_m=cfg.pattern_leg_m, on_found=cfg.on_found,
            found_hover_tolerance_m=cfg.found_hover_tolerance_m, found_settle_s=cfg.found_settle_s,
            assumed_brake_accel_m_s2=cfg.fence_assumed_accel_m_s2 or None,
            setpoint_hold_s=longest_setpoint_hold_s(cfg.slot_s, cfg.watchdog_fraction)))
        self.vehicle = Vehicle(cfg.mavlink)
        self.vehicle.on_mode = self._on_mode
        stamp = datetime.now(UTC).strftime("%Y%m%dT%H%M%SZ")
        self.record = FlightRecord(cfg.record.replace("{utc}", stamp)) if cfg.record else None
        self.policy = load_policy(cfg.policy, cfg.seed, cfg.weights, parse_policy_options(cfg.policy_options))
        if getattr(self.policy, "needs_truth", False) and not (cfg.simulation and cfg.truth_en_m is not None):
            # config validation refuses the policies whose class it can read; a learned policy's
            # class is known only once it is built
            raise ConfigError(f"configuration: key 'policy': {cfg.policy!r} flies on the ground truth: only "
                              "with simulation = true and truth_en_m")
        self.pending: list[tuple[Reading, float | None]] = []
        self.vehicle_facts: dict[str, float] = {}
        """the vehicle's response for the policy (SearchContext.vehicle), read at startup"""
        self.stop_event = asyncio.Event()
        self.stop_reason: str | None = None
        self.vel_en_m_s = (0.0, 0.0)
        self.streaming = False
        self.history: list[SlotObservation] = []
        self.slot = 0
        self.t0_s: float | None = None
        self.decided_slot = -1
        self.deadline_t_s: float | None = None
        self.deadline_slot = 0
        self.estimate: dict[str, Any] | None = None
        self.last_estimate: Any = None
        """the policy's last finite estimate (kept every slot; placed on the globe only if asked):
        the unconfirmed best guess of a search that ends without a find"""
        self.latencies_s: list[float] = []
        self.decision_s: list[float] = []
        self.ingest: SerialIngest | None = None
        self.start_utc = datetime.now(UTC).isoformat()
        self.worker = PolicyWorker(self.policy)
        self._wake = asyncio.Event()
        self.arrivals_t_s: list[float | None] = []
        self.policy_error: str | None = None
        self.vehicle_error: str | None = None
        """a safe mode the vehicle would not take (a refused return to launch): the result's error"""
        self.task_error: str | None = None
        """what ended one of the mission's own tasks (keeper, watchdog, link watch): the result's error"""
        self.safe_state_error: str | None = None
        """the safe state could not get the vehicle into Hold: the result's error"""
        self.safe_mode_requested: str | None = None
        """the safe mode (HOLD, RETURN_TO_LAUNCH) the vehicle accepted from us, if any"""
        self._send_lock = asyncio.Lock()
        """one setpoint hand-over at a time: a resend on its way cannot land after the zero
        setpoint that precedes a Hold or a return"""
        self._zero_sent = False
        """the zero setpoint of ``_stop_streaming`` was taken (no streaming follows it)"""
        self.vehicle.wake = self._wake

    # -- events from other threads / tasks -----------------------------------------------------
    def _on_signal(self, name: str) -> None:
        if self.stop_reason is None:
            log.warning("%s received: Hold, flush the record, exit", name)
            self.stop_reason = f"operator stop ({name})"
        self.stop_event.set()

    def _on_reading(self, reading: Reading) -> None:
        self.pending.append((reading, self.vehicle.state.clock_at(reading.t_wall_s)))
        self._wake.set()

    def _on_mode(self, mode: str) -> None:
        d = self.sup.on_mode(mode)
        if d.action is Action.RELEASE:
            self.streaming = False  # stop our resends at once; MAVSDK stops its own on the mode change
            self._event(d.reason)

    def _event(self, text: str, **fields: Any) -> None:
        log.info("%s", text)
        if self.record is not None:
            self.record.event(self.vehicle.state.t_boot_s, text, **fields)

    # -- setpoints -----------------------------------------------------------------------------
    def _down_m_s(self) -> float:
        pos = self.vehicle.state.pos_enu_m
        if pos is None:
            return 0.0
        vd = self.cfg.alt_gain_per_s * (pos[2] - self.cfg.altitude_m)
        return max(-self.cfg.max_climb_m_s, min(self.cfg.max_climb_m_s, vd))

    def _ground_speed_m_s(self) -> float:
        """The vehicle's measured horizontal speed (the supervisor holds a found only once still)."""
        vel = self.vehicle.state.vel_ned_m_s
        return math.hypot(vel[0], vel[1])

    # -- the slot loop -------------------------------------------------------------------------
    def _take_readings(self) -> list[Reading]:
        out = [r for r, _ in self.pending]
        self.arrivals_t_s = [t for _, t in self.pending]
        self.pending.clear()
        return out

    async def _wait_boundary(self, t_b: float) -> bool:
        """Wait until slot k can be decided: its report has arrived (a report that arrived inside the
        slot's window (t_b - slot, t_b] on the vehicle clock) or the clock reached the boundary t_b.
        False when told to stop or the search ended."""
        st = self.vehicle.state
        while not self.stop_event.is_set() and self.sup.phase is not Phase.ENDED:
            now = st.t_boot_s
            if now is not None and now >= t_b:
                return True
            if any(t is not None and t > t_b - REPORT_WINDOW_SLOTS * self.cfg.slot_s for _, t in self.pending):
                return True
            self._wake.clear()
            try:
                async with asyncio.timeout(0.1):
                    await self._wake.wait()
            except TimeoutError:
                pass
        return False

    async def _decide(self, history: list[SlotObservation]) -> Any | None:
        """Ask the policy in a worker thread; None when it is not done by the slot's deadline."""
        rate = self.vehicle.state.clock_rate()
        wall_s = self.cfg.watchdog_fraction * self.cfg.slot_s / max(rate, 1e-3)
        return await self.worker.decide(history, wall_s + 0.5)

    async def _reset_for_search(self, ctx: Any) -> bool:
        """Reset the policy for the search, within SEARCH_RESET_SLOTS; False (the vehicle asked to
        Hold, or left to the operator stop's Hold) when it raised, hung or a stop came first."""
        cfg = self.cfg
        limit_s = max(SEARCH_RESET_MIN_WALL_S,
                      SEARCH_RESET_SLOTS * cfg.slot_s / max(self.vehicle.state.clock_rate(), 1e-3))
        reset = asyncio.ensure_future(self.worker.reset(ctx, cfg.seed))
        stop = asyncio.ensure_future(self.stop_event.wait())
        try:
            done, _ = await asyncio.wait({reset, stop}, timeout=limit_s, return_when=asyncio.FIRST_COMPLETED)
        finally:
            stop.cancel()
        if reset in done:
            try:
                reset.result()
                return True
            except Exception as exc:  # noqa: BLE001 - a failing policy must end in Hold, not a crash
                log.exception("policy %s failed to reset at the search start", cfg.policy)
                self.policy_error = f"policy {cfg.policy} failed to reset at the search start: {exc!r}"
        else:
            reset.cancel()  # (its daemon thread is left to finish; no decision follows)
            if self.stop_event.is_set():
                return False  # the operator stop's Hold follows in _body
            self.policy_error = (f"policy {cfg.policy} did not reset within {limit_s:.1f} s (wall) at the "
                                 "search start")
            log.error("%s", self.policy_error)
        await self._execute(self.sup.fail(self.policy_error))
        return False

    async def _slots(self) -> None:
        cfg, st = self.cfg, self.vehicle.state
        pos = st.pos_enu_m or (0.0, 0.0, cfg.altitude_m)
        now = st.t_boot_s or 0.0
        heard = [t for r, t in self.pending if t is not None and r.received]
        arrivals = heard or [t for _, t in self.pending if t is not None]
        # slot boundaries BOUNDARY_AFTER_BEACON_SLOTS after the heard beacons' reports: each slot's
        # window holds one report, the FL gateway's report of a missed beacon (due half a slot after
        # the beacon's) included, and the slot is decided as soon as it arrives (the boundary is the
        # deadline when none comes)
        phase_t = (beacon_phase_t(arrivals, cfg.slot_s) + BOUNDARY_AFTER_BEACON_SLOTS * cfg.slot_s) \
            if arrivals else now
        k0 = math.ceil((now - phase_t) / cfg.slot_s) + 1
        self.t0_s = phase_t + k0 * cfg.slot_s
        self.pending.clear()
        if not (all(math.isfinite(v) for v in pos[:2]) and self.fence.contains(pos[0], pos[1])):
            # (a handover outside the area: the fence clip's return inside is for small overshoots,
            # not a transit the pilot did not ask for)
            self.vehicle_error = (f"the search would start at ({pos[0]:.0f}, {pos[1]:.0f}) m, outside the "
                                  f"geofence (centre {self.fence.center_en_m}, radius {self.fence.radius_m:.0f} m): "
                                  "not starting it")
            await self._execute(self.sup.fail(self.vehicle_error))
            return
        ctx = make_context(cfg, (pos[0], pos[1]), self.vehicle_facts, (st.home_lat_deg, st.home_lon_deg))
        # again, with the search's start position (the reset before arming had the ground's)
        if not await self._reset_for_search(ctx):
            return
        if self.record is not None:
            self.record.header(context=context_record(ctx), t0_s=self.t0_s, home_lat_deg=st.home_lat_deg,
                               home_lon_deg=st.home_lon_deg)
        self.sup.start(self.t0_s, (pos[0], pos[1]))
        self.deadline_t_s = self.t0_s + cfg.watchdog_fraction * cfg.slot_s
        self.deadline_slot = 0
        last_move = int(Move.H)
        k = 0
        while self.sup.commanding and not self.stop_event.is_set():
            t_b = self.t0_s + k * cfg.slot_s
            if not await self._wait_boundary(t_b):
                break
            if self.sup.phase is Phase.LINK_LOST:
                await asyncio.sleep(0.05)
                continue
            if st.t_boot_s is not None and st.t_boot_s > t_b + cfg.slot_s:
                skipped = int((st.t_boot_s - t_b) // cfg.slot_s)
                self._event(f"slot loop behind the vehicle clock: skipping {skipped} slots", slot=k)
                k += skipped
                self.slot = k
                continue
            readings = self._take_readings()
            t_trigger_s = st.t_boot_s
            pos = st.pos_enu_m or pos
            fix = (st.lat_deg, st.lon_deg, st.amsl_m)  # the GPS position with pos, not after the decision
            summary = summarize_slot(readings)
            obs = SlotObservation(slot=k, t_s=t_b - self.t0_s, pos_enu_m=tuple(pos), received=summary["received"],
                                  rssi_dbm=summary["rssi_dbm"], snr_db=summary["snr_db"],
                                  prx_dbm=summary["prx_dbm"], last_move=last_move)
            self.history.append(obs)
            pos_en = (pos[0], pos[1])
            d = self.sup.on_slot(t_b, pos_en, obs.received, st.battery_fraction, self._ground_speed_m_s())
            entry: dict[str, Any] = {"asked_policy": False, "move": None, "policy_vel_en_m_s": None,
                                     "info": None, "late": False}
            if d.action is Action.ASK_POLICY:
                t_ask = time.perf_counter()
                try:
                    cmd = await self._decide(self.history)
                except Exception as exc:  # noqa: BLE001 - a failing policy must end in Hold, not a crash
                    log.exception("policy %s failed on slot %d", cfg.policy, k)
                    self.policy_error = f"policy {cfg.policy} failed on slot {k}: {exc!r}"
                    await self._execute(self.sup.fail(self.policy_error))
                    break
                if self.stop_event.is_set():  # the operator stop came while the policy worked: Hold, not this
                    break
                self.decision_s.append(time.perf_counter() - t_ask)
                entry["decision_ms"] = self.decision_s[-1] * 1e3
                if self.worker.last_act_s is not None:  # act() alone, in its thread: wall and CPU
                    entry["act_ms"], entry["act_cpu_ms"] = (x * 1e3 for x in self.worker.last_act_s)
                entry["asked_policy"] = True
                if cmd is None:
                    entry["late"] = True
                    d = Directive(Action.NONE, reason="policy late (watchdog)")
                    last_move = int(Move.H)
                else:
                    d = self._on_command(k, cmd, pos_en, entry)
                    last_move = int(cmd.move) if cmd.move is not None else int(Move.H)
            else:
                last_move = int(Move.H)
            if d.action is not Action.NONE or not entry["late"]:
                await self._execute(d)
                if readings and d.action is Action.VELOCITY:
                    self.latencies_s.append(time.monotonic() - readings[-1].t_wall_s)
                    entry["frame_to_setpoint_ms"] = self.latencies_s[-1] * 1e3
            if entry["asked_policy"] and not entry["late"]:
                self.worker.background()  # the policy's work that this slot's setpoint did not need
            if not entry["late"]:
                self.decided_slot = k
                self.sup.on_decided()
                self.deadline_t_s = t_b + cfg.slot_s * (1 + cfg.watchdog_fraction)
                self.deadline_slot = k + 1
            entry.update(self._slot_entry(k, t_b, pos, fix, readings, obs, d))
            entry["t_trigger_s"] = t_trigger_s
            entry["arrivals_t_s"] = self.arrivals_t_s
            if self.record is not None:
                self.record.slot(entry)
            self._progress(k, obs, d)
            k += 1
            self.slot = k  # kept current: a loop ended by an exception still reports its slots

    def _slot_entry(self, k: int, t_b: float, pos: tuple, fix: tuple[float, float, float], readings: list[Reading],
                    obs: SlotObservation, d: Directive) -> dict[str, Any]:
        """The slot's record line; ``fix``: (lat, lon, altitude above sea level) read with ``pos``."""
        st = self.vehicle.state
        return {
            "slot": k, "t_s": t_b - (self.t0_s or 0.0), "t_boot_s": st.t_boot_s, "pos_enu_m": list(pos),
            "lat_deg": fix[0], "lon_deg": fix[1], "alt_m": pos[2], "alt_amsl_m": fix[2],
            "unix_minus_boot_s": st.unix_minus_boot_s,
            "frames": [r.raw_hex for r in readings], "seqs": [r.seq for r in readings],
            "received": obs.received, "rssi_dbm": obs.rssi_dbm, "snr_db": obs.snr_db, "prx_dbm": obs.prx_dbm,
            "obs": dataclasses.asdict(obs), "phase": self.sup.phase.value, "action": d.action.value,
            "cmd_vel_en_m_s": list(d.vel_en_m_s), "reason": d.reason, "mode": st.mode,
            "battery": st.battery_fraction,
            "ingest": self.ingest.snapshot() if self.ingest is not None else None,
        }

    def _progress(self, k: int, obs: SlotObservation, d: Directive) -> None:
        prx = f"{obs.prx_dbm:6.1f} dBm" if obs.received else "  lost    "
        log.info("slot %3d  pos (%7.0f, %7.0f) m  P_rx %s  %-10s %s (%.1f, %.1f) m/s", k, obs.pos_enu_m[0],
                 obs.pos_enu_m[1], prx, self.sup.phase.value, d.action.value, d.vel_en_m_s[0], d.vel_en_m_s[1])

    # -- the whole mission ---------------------------------------------------------------------
    async def _body(self) -> None:
        await self._startup()
        if self.sup.commanding and not self.stop_event.is_set():
            await self._slots()
        if self.stop_event.is_set():
            await self._execute(self.sup.stop(self.stop_reason or "operator stop"))
        if self.estimate is not None and self.sup.found:
            text = position_text("PERSON FOUND", self.estimate)
            sent = await self.vehicle.status_text(text)
            self._event(text, statustext_sent=sent, estimate=self.estimate)
        elif (e := self.unconfirmed_estimate()) is not None:  # no find: the policy's best guess, said to be one
            text = position_text("NO FIND best", e)
            sent = await self.vehicle.status_text(text)
            self._event(text, statustext_sent=sent, unconfirmed_estimate=e)

    def unconfirmed_estimate(self) -> dict[str, Any] | None:
        """The policy's last finite estimate when the search ended without a find (None after a
        find, or from a policy that gives none): where to look first, not a found person."""
        if self.sup.found or self.last_estimate is None:
            return None
        return {**self._estimate_dict(self.last_estimate, (0.0, 0.0)), "confirmed": False}

    def result(self, error: str | None) -> dict[str, Any]:
        found = self.sup.found
        lat_sorted = sorted(self.latencies_s)
        return {
            "found": found, "slots": self.slot, "reason": error or self.sup.end_reason or self.stop_reason,
            "estimate": self.estimate, "unconfirmed_estimate": self.unconfirmed_estimate(),
            "policy": self.cfg.policy, "events": self.sup.events[-20:],
            "record": str(self.record.folder) if self.record else None, "start_utc": self.start_utc,
            "ingest": self.ingest.snapshot() if self.ingest is not None else None,
            "frame_to_setpoint_ms_median": (lat_sorted[len(lat_sorted) // 2] * 1e3) if lat_sorted else None,
            "fence": {"center_en_m": list(self.fence.center_en_m), "radius_m": self.fence.radius_m},
            "max_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "error": error,
        }

    async def run(self) -> int:
        loop = asyncio.get_running_loop()
        loop.set_default_executor(ThreadPoolExecutor(max_workers=16, thread_name_prefix="companion"))
        for sig in (signal.SIGINT, signal.SIGTERM):
            loop.add_signal_handler(sig, self._on_signal, sig.name)
        if self.record is not None:  # line 1, before anything can fail: what is flown, and how
            self.record.begin(config=dataclasses.asdict(self.cfg), policy=self.cfg.policy, seed=self.cfg.seed,
                              start_utc=self.start_utc)
        self.ingest = SerialIngest(self.cfg.lora, self.cfg.baud,
                                   lambda r: loop.call_soon_threadsafe(self._on_reading, r))
        self.ingest.start()
        error: str | None = None
        try:
            await self.vehicle.connect(self.cfg.health_timeout_s)
            try:
                async with asyncio.TaskGroup() as tg:
                    tasks = self.vehicle.start_streams(tg)
                    tasks += [tg.create_task(self._guarded(name, task)) for name, task in (
                        ("setpoint keeper", self._keeper), ("link watch", self._link_watch),
                        ("watchdog", self._watchdog))]
                    try:
                        await self._body()
                        await self._linger()
                    except VehicleError as exc:
                        error = str(exc)
                        log.error("%s", exc)
                    except Exception as exc:  # noqa: BLE001 - reach the safe state and report, never a bare crash
                        error = f"internal error: {exc!r}"
                        log.exception("companion failed")
                    finally:
                        await self._safe_state()
                        for task in tasks:
                            task.cancel()
            except ExceptionGroup as group:  # a task failed past its guard: report it, never a traceback
                error = error or f"internal error: {list(group.exceptions)!r}"
                log.error("companion task failed: %r", group.exceptions)
                await self._safe_state()  # (the streams are gone with the group: from the last telemetry)
        except VehicleError as exc:
            error = str(exc)
            log.error("%s", exc)
        finally:
            errors = (error, self.policy_error, self.vehicle_error, self.task_error, self.safe_state_error)
            error = "; ".join(dict.fromkeys(e for e in errors if e)) or None
            self.ingest.stop()
            res = self.result(error)
            if self.record is not None:
                self.record.finish(res)
            self.vehicle.close()
            print(json.dumps(res, default=str), flush=True)  # noqa: T201 - the result line on stdout
        if error:
            return EXIT_ERROR
        if (self.sup.end_reason or "").startswith("watchdog"):
            return EXIT_WATCHDOG
        return EXIT_OK
