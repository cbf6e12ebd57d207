"""The mission's own tasks and the Supervisor's directives carried out: the setpoint sent and
resent at 20 Hz with a fresh altitude term (``_keeper``), the heartbeat watch (``_link_watch``),
the decision deadlines (``_watchdog``), each run guarded so that its failure ends in Hold
(``_guarded``), and a directive's velocity, Hold, return or release (``_execute``), never sent
over a pilot or failsafe who took the vehicle meanwhile.

A mixin of :class:`companion.mission.Mission` (its config, vehicle, supervisor, setpoint state
and events), as :mod:`companion.startup`, :mod:`companion.command` and :mod:`companion.ending` are.
"""

from __future__ import annotations

import asyncio
import logging
import time
from typing import Any

from companion.safety import Action, Directive
from companion.vehicle import VehicleError

log = logging.getLogger(__name__)


class DirectiveMixin:
    async def _send(self) -> None:
        async with self._send_lock:
            if not self.streaming:
                return
            ve, vn = self.vel_en_m_s
            await self.vehicle.set_velocity((vn, ve, self._down_m_s()))

    async def _guarded(self, name: str, task: Any) -> None:
        """Run one of the mission's own tasks. What it raises would end the TaskGroup and cancel
        the telemetry streams with it: instead, the failure is the mission's error, the search
        ends (Hold), and the safe state runs with the streams still up."""
        try:
            await task()
        except asyncio.CancelledError:
            raise
        except Exception as exc:  # noqa: BLE001 - a task's bug must end in Hold, never in a crash
            log.exception("the %s failed", name)
            self.task_error = self.task_error or f"internal error in the {name}: {exc!r}"
            await self._execute(self.sup.fail(self.task_error))
            # and no further: a startup still under way stops before its next step
            self.stop_reason = self.stop_reason or self.task_error
            self.stop_event.set()
            self._wake.set()

    async def _keeper(self) -> None:
        """Resend the current setpoint at 20 Hz (wall) with a fresh altitude term. A resend that
        fails (refused, a dropped link) is logged and tried again: the link watch and the mode
        stream, not the keeper, decide what a lost link means."""
        failures = 0
        while True:
            await asyncio.sleep(0.05)
            if not self.streaming:
                continue
            try:
                await self._send()
                failures = 0
            except VehicleError as exc:
                failures += 1
                if failures == 1 or failures % 100 == 0:
                    log.warning("setpoint resend failed (%d in a row): %s", failures, exc)

    async def _link_watch(self) -> None:
        alive = True
        while True:
            await asyncio.sleep(0.1)
            silent_s = time.monotonic() - self.vehicle.state.last_heartbeat_wall_s
            if alive and silent_s > self.cfg.link_timeout_s:
                alive = False
                self._event(f"no heartbeat for {silent_s:.1f} s: autopilot link lost")
                await self._execute(self.sup.on_link(False, None))
            elif not alive and silent_s < 1.0:
                alive = True
                await asyncio.sleep(0.3)  # let the mode stream catch up with the new heartbeats
                d = self.sup.on_link(True, self.vehicle.state.mode)
                self._event(f"autopilot link back (mode {self.vehicle.state.mode}): {d.reason}")
                if d.action is Action.RELEASE:
                    self.streaming = False

    async def _watchdog(self) -> None:
        """A slot's decision not carried out by its deadline: zero velocity, then Hold."""
        while True:
            await asyncio.sleep(0.02)
            st = self.vehicle.state
            t = st.deadline_clock(time.monotonic())  # carried on when the clock stopped, the link alive
            if self.deadline_t_s is None or t is None or not self.sup.commanding:
                continue
            if t > self.deadline_t_s and self.decided_slot < self.deadline_slot:
                d = self.sup.on_late_decision()
                stalled = "" if t == st.t_boot_s else (
                    f" (the vehicle clock stands at {st.t_boot_s:.1f} s: no LOCAL_POSITION_NED, or it jumped back)")
                self._event(f"watchdog: slot {self.deadline_slot} decision late: {d.action.value}{stalled}",
                            slot=self.deadline_slot)
                self.deadline_t_s += self.cfg.slot_s
                self.deadline_slot += 1
                await self._execute(d)

    async def _execute(self, d: Directive) -> None:
        """Carry out a directive. It never raises what the vehicle answers: a setpoint that is not
        taken is resent by the keeper; a Hold or a return that is refused is logged, recorded, and
        left to the safe state, which asks for Hold again (``_safe_state``)."""
        if d.action is Action.VELOCITY:
            self.vel_en_m_s = d.vel_en_m_s
            try:
                await self._send()
            except VehicleError as exc:
                log.warning("setpoint not taken (%s); the keeper resends it", exc)
        elif d.action is Action.HOLD:
            self._event(f"Hold: {d.reason}")
            await self._stop_streaming()
            if self._taken_meanwhile("Hold"):
                return
            try:
                await self.vehicle.hold(still_ours=self._still_ours)
            except Exception as exc:  # noqa: BLE001 - retried by the safe state
                self._vehicle_refused(f"Hold not taken ({exc}); the safe state asks again")
            else:
                self.safe_mode_requested = "HOLD"
        elif d.action is Action.RTL:
            self._event(f"return to launch: {d.reason}")
            await self._stop_streaming()
            if self._taken_meanwhile("return to launch"):
                return
            try:
                await self.vehicle.return_to_launch()
            except Exception as exc:  # noqa: BLE001 - the safe state puts the vehicle in Hold instead
                self.vehicle_error = self.vehicle_error or (
                    f"return to launch not taken ({exc}): the vehicle is put in Hold instead")
                self._vehicle_refused(self.vehicle_error)
            else:
                self.safe_mode_requested = "RETURN_TO_LAUNCH"
        elif d.action is Action.RELEASE:
            self.streaming = False

    def _still_ours(self) -> bool:
        """No one else has taken the vehicle (the pilot, a failsafe): a Hold may still be sent."""
        return not self.sup.released

    def _taken_meanwhile(self, what: str) -> bool:
        """The pilot or a failsafe took the vehicle while our Hold or return was on its way (the
        supervisor had ended, the mode change came after): nothing is sent over them."""
        if self._still_ours():
            return False
        self._event(f"{what} not sent: the vehicle was taken meanwhile ({self.vehicle.state.mode})")
        return True

    def _vehicle_refused(self, text: str) -> None:
        log.error("%s", text)
        self.sup.note(text)
        self._event(text)
