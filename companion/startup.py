"""Mission startup: wait for the LoRa port and the autopilot's health, reset the policy, take
off or wait for the pilot's handover, stream setpoints before offboard, climb to the search
altitude.

A mixin of :class:`companion.mission.Mission` (it uses the mission's vehicle, config, supervisor
and setpoint helpers); kept apart so that each file reads in one sitting.

An operator stop (SIGINT/SIGTERM) during the startup is an orderly end: the startup returns
before the next step (never arming, taking off or entering offboard after it), each wait looks at
the stop as well, and the mission then ends with exit 0. Only a takeoff the companion itself
began is followed by a Hold; in a handover the pilot has the vehicle and it is left alone.
"""

from __future__ import annotations

import asyncio
import contextlib
import dataclasses
import logging
import threading
import time
from collections.abc import Awaitable
from pathlib import Path
from typing import Any

from companion.ending import HOLD_ATTEMPTS
from companion.policy_loader import make_context
from companion.safety import Action
from companion.vehicle import VehicleError

log = logging.getLogger(__name__)

TAKEOFF_ALT_M = 20.0
"""takeoff climbs this high in Takeoff mode; the rest of the climb is flown in offboard"""
CLIMB_SLACK_S = 60.0
"""vehicle seconds the climb to the search altitude may take beyond twice its flight at
max_climb_m_s (the altitude loop's slow end, a vehicle slower than asked)"""
IN_AIR_WAIT_S = 5.0
"""wall seconds a takeoff start waits for the autopilot's landed state (EXTENDED_SYS_STATE, 1 Hz or more)"""

FAILSAFE_MODES = frozenset({"RETURN_TO_LAUNCH", "LAND"})
"""modes the autopilot's failsafes put the vehicle in: the companion never takes offboard from them"""


class StartupMixin:
    async def _startup(self) -> None:
        cfg = self.cfg
        self._startup_unix_s = time.time()
        deadline = time.monotonic() + cfg.health_timeout_s
        while self.ingest is not None and not self.ingest.connected.is_set():
            if self._stopped("waiting for the LoRa port"):
                return
            if time.monotonic() > deadline:
                raise VehicleError(f"LoRa port {cfg.lora} did not open within {cfg.health_timeout_s:.0f} s "
                                   f"(at {cfg.baud} baud)")
            await asyncio.sleep(0.2)
        if cfg.start == "takeoff" and not await self._on_the_ground():  # (a flying vehicle is no armable one)
            return
        if not await self._unless_stopped(self.vehicle.wait_healthy(
                max(deadline - time.monotonic(), 1.0), need_armable=cfg.start == "takeoff")):
            self._stopped("waiting for the vehicle's health")
            return
        limit = await self.vehicle.read_param_float("MPC_XY_VEL_MAX")
        if limit is not None and cfg.speed_m_s > limit + 1e-6:
            log.warning("requested speed %.1f m/s exceeds the vehicle's MPC_XY_VEL_MAX %.1f m/s: "
                        "the vehicle will fly slower; the history holds measured positions", cfg.speed_m_s, limit)
            self._event("speed above MPC_XY_VEL_MAX", speed_m_s=cfg.speed_m_s, mpc_xy_vel_max=limit)
        self.vehicle_facts = await self._vehicle_facts()
        if self.vehicle_facts.get("accel_m_s2"):  # the fence clip leaves room for the stop too
            self.sup.p = dataclasses.replace(self.sup.p, brake_accel_m_s2=self.vehicle_facts["accel_m_s2"])
        elif self.sup.p.fence_brake_accel_m_s2:
            log.info("the geofence clip leaves room for a stop at an assumed %.2f m/s^2 "
                     "(fence_assumed_accel_m_s2: the vehicle's acceleration limit is not known)",
                     self.sup.p.fence_brake_accel_m_s2)
        else:
            log.warning("the geofence clip leaves the vehicle's stop to the fence margin (%.0f m): "
                        "its acceleration limit is not known and fence_assumed_accel_m_s2 is 0",
                        self.sup.p.margin_m)
        if not await self._policy_can_start():
            return
        if self._stopped("before arming" if cfg.start == "takeoff" else "before the handover"):
            return
        if cfg.start == "takeoff":
            reached = await self.vehicle.arm_and_takeoff(min(TAKEOFF_ALT_M, cfg.altitude_m), timeout_s=120.0,
                                                         stop=self.stop_event)
            if not reached or not await self._enter_offboard():
                self._stopped("after the takeoff began")
                await self._hold_own_takeoff()
                return
        elif not await self._handover():
            return
        await self._climb()

    async def _on_the_ground(self) -> bool:
        """A takeoff start is for a vehicle on the ground. One already in the air is someone's
        flight: arming and a takeoff command would take it from its pilot with nobody asked (PX4
        takes a takeoff in the air and climbs). The companion refuses and touches nothing; an
        airborne start is a handover (``--wait-for-handover``), which the pilot confirms.
        Waits up to IN_AIR_WAIT_S for the autopilot to say whether it flies."""
        st = self.vehicle.state
        deadline = time.monotonic() + IN_AIR_WAIT_S
        while not st.in_air_known and time.monotonic() < deadline:
            if self._stopped("waiting for the vehicle's landed state"):
                return False
            await asyncio.sleep(0.1)
        if not st.in_air_known:
            raise VehicleError(f"the vehicle did not report whether it is in the air within {IN_AIR_WAIT_S:.0f} s: "
                               "a takeoff start needs to know it stands on the ground")
        if st.in_air:
            raise VehicleError(f"takeoff start refused: the vehicle is already in the air (mode {st.mode}); "
                               "an airborne vehicle is taken only by a handover its pilot confirms: "
                               "start the companion with --wait-for-handover")
        return True

    def _stopped(self, where: str) -> bool:
        """True (and logged) when an operator stop has come: the startup goes no further."""
        if not self.stop_event.is_set():
            return False
        log.info("operator stop %s: the companion does not take control", where)
        return True

    async def _unless_stopped(self, aw: Awaitable[Any]) -> bool:
        """Await ``aw`` unless an operator stop comes first (then ``aw`` is cancelled): True when
        it finished. For waits only (health, the operator's key), never for a command on its way."""
        task = asyncio.ensure_future(aw)
        stop = asyncio.ensure_future(self.stop_event.wait())
        try:
            done, _ = await asyncio.wait({task, stop}, return_when=asyncio.FIRST_COMPLETED)
        finally:
            stop.cancel()
        if task in done:
            task.result()  # raises what the wait raised
            return True
        task.cancel()
        with contextlib.suppress(asyncio.CancelledError):
            await task
        return False

    async def _policy_can_start(self) -> bool:
        """Reset the policy before the vehicle is armed or handed over, with the position now,
        so that a policy that cannot start a search (a bad context, a missing map) stops the
        companion on the ground. The search's start resets it again with the position it starts
        from (``SearchContext.start_enu_m``), the reset a replay repeats."""
        st = self.vehicle.state
        pos = st.pos_enu_m or (0.0, 0.0, 0.0)
        try:
            ctx = make_context(self.cfg, (pos[0], pos[1]), self.vehicle_facts, (st.home_lat_deg, st.home_lon_deg))
            await self.worker.reset(ctx, self.cfg.seed)
        except Exception as exc:  # noqa: BLE001 - reported as the companion's error, before any flight
            log.exception("policy %s cannot start a search", self.cfg.policy)
            self.policy_error = f"policy {self.cfg.policy} cannot start a search (reset before arming): {exc!r}"
            self.sup.fail(self.policy_error)
            return False
        if getattr(self.worker.policy, "uses_terrain", False) and not self.cfg.terrain:
            msg = (f"policy {self.cfg.policy} has no height map (--terrain): it models the ground as flat; "
                   "over relief (a canyon, ridges) its 95 % radius may stay above found_max_radius95_m "
                   f"({self.cfg.found_max_radius95_m:.0f} m) and the search may not end with a find")
            log.warning("%s", msg)
            self._event("no height map: the policy models flat ground")
        return True

    async def _hold_own_takeoff(self) -> None:
        """After an operator stop during a takeoff the companion began itself: Hold where the
        vehicle is (asked again, and reported, when it is not taken)."""
        for attempt in range(1, HOLD_ATTEMPTS + 1):
            try:
                await self.vehicle.hold()
            except Exception as exc:  # noqa: BLE001 - asked again, then reported
                self._vehicle_refused(f"Hold after the stopped takeoff, attempt {attempt}/{HOLD_ATTEMPTS} "
                                      f"failed: {exc}")
                continue
            self.safe_mode_requested = "HOLD"
            self._event("Hold: operator stop during the takeoff")
            return
        self.safe_state_error = f"the vehicle did not take Hold after the stopped takeoff ({HOLD_ATTEMPTS} attempts)"

    async def _vehicle_facts(self) -> dict[str, float]:
        """The vehicle's velocity response for the policy (``SearchContext.vehicle``): the
        configured acceleration limit, else the vehicle's MPC_ACC_HOR; {} (the ideal move) when
        it is 0 or cannot be read."""
        cfg = self.cfg
        accel = cfg.vehicle_accel_m_s2
        if accel is None:
            accel = await self.vehicle.read_param_float("MPC_ACC_HOR")
        if accel is None or not accel > 0:
            log.info("the policy plans with the ideal move (no vehicle acceleration limit)")
            return {}
        log.info("the policy plans its stops with %.2f m/s^2, tau %.2f s", accel, cfg.vehicle_tau_s)
        return {"accel_m_s2": float(accel), "tau_s": float(cfg.vehicle_tau_s)}

    async def _prestream(self, wall_s: float = 1.2, vehicle_s: float = 1.5) -> bool:
        """Setpoints for >= 1 s (wall and vehicle time, with margin) before asking for offboard, as PX4
        requires; the vehicle-time count starts once the first setpoint has been handed over.
        False when an operator stop came meanwhile."""
        self.vel_en_m_s = (0.0, 0.0)
        await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
        t_start = self.vehicle.state.t_boot_s or 0.0
        w_start = time.monotonic()
        while True:
            if self.stop_event.is_set():
                return False
            await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
            await asyncio.sleep(0.05)
            t = self.vehicle.state.t_boot_s or 0.0
            if time.monotonic() - w_start >= wall_s and t - t_start >= vehicle_s:
                return True
            if time.monotonic() - w_start > 30.0:
                raise VehicleError("vehicle clock does not advance while streaming setpoints")

    async def _enter_offboard(self, attempts: int = 5) -> bool:
        """Stream, then ask for offboard; False (offboard never asked for) when an operator stop
        comes first."""
        self._not_in_failsafe()
        if not await self._prestream():
            return False
        for attempt in range(1, attempts + 1):
            if self.stop_event.is_set():
                return False
            self._not_in_failsafe()
            try:
                await self.vehicle.start_offboard()
                break
            except VehicleError as exc:
                if attempt == attempts:
                    raise
                # e.g. denied because the vehicle has not yet seen 1 s of setpoints (a loaded machine)
                log.warning("offboard start refused (%s); streaming on and retrying (%d/%d)", exc, attempt, attempts)
                if not await self._prestream(wall_s=0.5, vehicle_s=1.0):
                    return False
        deadline = time.monotonic() + 5.0
        while self.vehicle.state.mode != "OFFBOARD":
            self._not_in_failsafe()
            await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
            if time.monotonic() > deadline:
                raise VehicleError(f"offboard accepted but the vehicle reports {self.vehicle.state.mode}")
            await asyncio.sleep(0.05)
        self.streaming = True
        self.sup.begin_offboard()
        self._event("offboard active")
        return True

    def _not_in_failsafe(self) -> None:
        """VehicleError when the autopilot's failsafe has the vehicle (a return, a landing): offboard
        is never asked for over it (nor is a Hold: the error leaves the vehicle alone)."""
        mode = self.vehicle.state.mode
        if mode in FAILSAFE_MODES:
            raise VehicleError(f"the vehicle is in {mode} (the autopilot's failsafe, or the operator's): "
                               "the companion does not take control")

    async def _handover(self) -> bool:
        """Wait until the pilot has flown up and the operator confirms; False when an operator stop
        came first (the pilot keeps the vehicle: nothing is asked of it)."""
        cfg, st = self.cfg, self.vehicle.state
        log.info("waiting for handover: the pilot flies the vehicle up; the companion never arms")
        while not (st.armed and st.in_air):
            if self._stopped("while waiting for the handover"):
                return False
            await asyncio.sleep(0.2)
        log.info("vehicle airborne; confirm handover (%s)", cfg.handover_confirm)
        if cfg.handover_confirm == "offboard":
            # the pilot's switch, not a state: a vehicle already in offboard when we got here
            # (another source's, or a restart's while the old one held it) is no handover; we
            # neither stream into it nor take it, and wait for the pilot to leave offboard first
            if st.mode == "OFFBOARD":
                log.warning("the vehicle is in OFFBOARD already (another source's, or from before this start): "
                            "waiting for the pilot to leave it and select offboard again")
                while st.mode == "OFFBOARD":
                    if self._stopped("while waiting for the pilot to leave offboard"):
                        return False
                    await asyncio.sleep(0.1)
            # setpoints must already stream so that the pilot's switch to offboard is accepted
            failures = 0
            while st.mode != "OFFBOARD":
                if self._stopped("while waiting for the pilot to select offboard"):
                    return False
                try:
                    await self.vehicle.set_velocity((0.0, 0.0, 0.0))
                except VehicleError as exc:  # a link hiccup while the pilot flies: stream on
                    failures += 1
                    if failures == 1 or failures % 50 == 0:
                        log.warning("zero setpoint for the handover not taken (%d): %s", failures, exc)
                await asyncio.sleep(0.1)
            self.streaming = True
            self.sup.begin_offboard()
            self._event("handover: pilot selected offboard")
            return True
        if cfg.handover_confirm == "key":
            print("press Enter to hand the vehicle to the companion", flush=True)  # noqa: T201 - operator prompt
            if not await self._unless_stopped(_operator_enter()):
                self._stopped("at the handover prompt")
                return False
        else:
            # a touch since the companion started: a flag file left from before (an earlier flight,
            # a restart after an error) is no confirmation of this handover
            flag = Path(cfg.handover_confirm)
            if flag.exists():
                log.warning("handover flag file %s exists from before the start: touch it again to confirm", flag)
            while not _touched_since(flag, self._startup_unix_s):
                if self._stopped("while waiting for the handover flag file"):
                    return False
                await asyncio.sleep(0.2)
        if not (st.armed and st.in_air):
            # (the pilot landed, or disarmed, while the confirmation was awaited: a landed
            # vehicle is not the airborne one that was to be handed over)
            raise VehicleError("handover confirmed, but the vehicle is no longer armed and in the air "
                               f"(armed {st.armed}, in air {st.in_air}): the companion does not take it")
        self._event("handover confirmed by the operator")
        return await self._enter_offboard()

    async def _climb(self) -> None:
        """Wait until the vehicle is within 5 m of the search altitude. The climb's limit, in vehicle
        time: twice its flight at ``max_climb_m_s`` plus CLIMB_SLACK_S; past it, or with the battery
        under the reserve, the supervisor ends the mission (Hold, or a return)."""
        cfg, st = self.cfg, self.vehicle.state
        deadline_s: float | None = None
        while st.pos_enu_m is None or abs(st.pos_enu_m[2] - cfg.altitude_m) > 5.0:
            if not self.sup.commanding or self.stop_event.is_set():
                return
            if deadline_s is None and st.pos_enu_m is not None and st.t_boot_s is not None:
                deadline_s = st.t_boot_s + 2.0 * abs(st.pos_enu_m[2] - cfg.altitude_m) / cfg.max_climb_m_s \
                    + CLIMB_SLACK_S
            what = "" if st.pos_enu_m is None else \
                f" ({st.pos_enu_m[2]:.0f} m, the search altitude {cfg.altitude_m:.0f} m)"
            d = self.sup.on_climb(st.t_boot_s, st.battery_fraction, deadline_s, what)
            if d.action is not Action.NONE:
                if d.action is Action.HOLD:  # a startup that did not finish: the result's error
                    self.vehicle_error = d.reason
                await self._execute(d)
                return
            await asyncio.sleep(0.05)


def _touched_since(path: Path, unix_s: float) -> bool:
    try:
        return path.stat().st_mtime >= unix_s
    except OSError:  # not there (yet)
        return False


async def _operator_enter() -> None:
    """Wait for Enter on stdin. Read in a daemon thread of its own, not the loop's executor: a
    read that never ends (the operator stopped instead) must neither hold the executor's shutdown
    nor keep the process alive. VehicleError when stdin is closed (no console to confirm on)."""
    loop = asyncio.get_running_loop()
    future = loop.create_future()

    def read() -> None:
        try:
            input()
            result: BaseException | None = None
        except EOFError:
            result = VehicleError("handover_confirm = 'key', but stdin is closed: no console to confirm on")
        except Exception as exc:  # noqa: BLE001 - handed to the loop
            result = exc

        def settle() -> None:
            if future.done():
                return
            if result is None:
                future.set_result(None)
            else:
                future.set_exception(result)

        with contextlib.suppress(RuntimeError):  # the loop has closed: nobody waits any more
            loop.call_soon_threadsafe(settle)

    threading.Thread(target=read, name="handover-key", daemon=True).start()
    await future
