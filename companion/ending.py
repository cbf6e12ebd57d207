"""The mission's ending: the safe state the vehicle is left in, and the telemetry recorded after
the pilot took over.

A mixin of :class:`companion.mission.Mission` (it uses the mission's vehicle, config, supervisor
and events), as :mod:`companion.startup` is for the beginning; kept apart so that each file reads
in one sitting. The rule it keeps: the companion never leaves a silent stream of its last
setpoint. While the vehicle is in offboard on our setpoints it is asked for Hold, and a vehicle
the pilot or the autopilot's own failsafe has taken is left alone.
"""

from __future__ import annotations

import asyncio
import logging
import time

from companion.safety import Phase

log = logging.getLogger(__name__)

HOLD_ATTEMPTS = 3
"""how many times the safe state asks for Hold before it reports that the vehicle would not
(each request waits CALL_TIMEOUT_S for the answer and link_timeout_s for the mode to change)"""


class EndingMixin:
    async def _stop_streaming(self) -> None:
        """Stop our setpoints, the last one handed to MAVSDK a hover: MAVSDK resends it at 20 Hz
        until the vehicle leaves offboard, and a Hold or a return that is refused must not leave
        the last cruise setpoint flying (no vertical term either: nothing refreshes it)."""
        self.streaming = False
        self.vel_en_m_s = (0.0, 0.0)
        async with self._send_lock:  # after a resend already on its way
            if self._zero_sent or self.vehicle.state.mode != "OFFBOARD":
                return
            try:
                await self.vehicle.set_velocity((0.0, 0.0, 0.0))
                self._zero_sent = True
            except Exception as exc:  # noqa: BLE001 - the Hold or return that follows matters more
                log.warning("zero setpoint before leaving offboard not sent: %s", exc)

    async def _safe_state(self) -> None:
        """Never leave a silent stream of the last setpoint: Hold while the vehicle is in offboard
        on our setpoints.

        Decided from the vehicle, not from the supervisor's phase: the phase ends with the
        directive (Hold, return), while the vehicle leaves offboard only once the autopilot took
        it. A safe mode the vehicle accepted is given ``link_timeout_s`` to show in the mode
        stream; otherwise Hold is asked for, HOLD_ATTEMPTS times, and a vehicle that stays in
        offboard is the result's error. Nothing is touched once the pilot (or the autopilot's
        own failsafe) has the vehicle."""
        st = self.vehicle.state
        if self.sup.released:
            self.streaming = False
            return
        if not (self.sup.commanding or self.streaming or st.mode == "OFFBOARD"):
            return
        reason = self.sup.end_reason or "companion stopping"
        self.sup.phase = Phase.ENDED
        if self.safe_mode_requested is not None and await self._left_offboard():
            self.streaming = False
            return  # the Hold or return the vehicle accepted has taken over
        await self._stop_streaming()
        self.sup.requested_mode = "HOLD"  # (a mode other than it is someone else's from now on)
        why = "the vehicle still reports OFFBOARD"
        for attempt in range(1, HOLD_ATTEMPTS + 1):
            if self.sup.released:
                self._event(f"safe state: the vehicle was taken meanwhile ({st.mode}): no Hold sent")
                return
            if attempt > 1 and st.mode != "OFFBOARD":
                # it left offboard meanwhile (a late answer, the pilot, a failsafe): not asked again,
                # lest a Hold land on a pilot who has taken over
                self._event(f"safe state: the vehicle left offboard ({st.mode})")
                return
            try:
                await self.vehicle.hold(still_ours=self._still_ours)
            except Exception as exc:  # noqa: BLE001 - asked again, and reported if it never takes
                why = str(exc)
                self._vehicle_refused(f"safe state: Hold attempt {attempt}/{HOLD_ATTEMPTS} failed: {exc}")
                continue
            if await self._left_offboard():
                self.safe_mode_requested = "HOLD"
                self._event(f"safe state: Hold ({reason})")
                return
            self._vehicle_refused(f"safe state: Hold attempt {attempt}/{HOLD_ATTEMPTS} accepted, "
                                  f"but the vehicle still reports {st.mode}")
        self.safe_state_error = (f"the vehicle did not take Hold after {HOLD_ATTEMPTS} attempts ({why}): "
                                 "it may still be in offboard")
        self._vehicle_refused(self.safe_state_error)

    async def _left_offboard(self) -> bool:
        """Whether the vehicle leaves offboard within ``link_timeout_s`` (wall): a mode change
        shows in the next heartbeats, and no heartbeat for that long means the link is lost."""
        deadline = time.monotonic() + self.cfg.link_timeout_s
        while self.vehicle.state.mode == "OFFBOARD":
            if time.monotonic() > deadline:
                return False
            await asyncio.sleep(0.05)
        return True

    async def _linger(self) -> None:
        """After control was released (pilot override, failsafe): record telemetry (1 Hz vehicle time)
        until told to exit."""
        if not self.sup.released or self.stop_event.is_set():
            return
        log.info("pilot has the vehicle; recording telemetry until SIGINT/SIGTERM")
        st = self.vehicle.state
        while not self.stop_event.is_set():
            if self.record is not None and st.pos_enu_m is not None:
                self.record.telemetry(t_boot_s=st.t_boot_s, pos_enu_m=list(st.pos_enu_m), mode=st.mode,
                                      lat_deg=st.lat_deg, lon_deg=st.lon_deg)
            try:
                async with asyncio.timeout(1.0 / max(st.clock_rate(), 1e-3)):
                    await self.stop_event.wait()
            except TimeoutError:
                pass
