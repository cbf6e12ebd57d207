"""Mission startup: wait for the LoRa port and the autopilot's health, take off or wait for the
pilot's handover, stream setpoints before offboard, climb to the search altitude.

A mixin of :class:`companion.mission.Mission` (it uses the mission's vehicle, config, supervisor
and setpoint helpers); kept apart so that each file reads in one sitting.
"""

from __future__ import annotations

import asyncio
import logging
import time
from pathlib import Path

from companion.vehicle import VehicleError

log = logging.getLogger(__name__)

TAKEOFF_ALT_M = 20.0
"""takeoff climbs this high in Takeoff mode; the rest of the climb is flown in offboard"""


class StartupMixin:
    async def _startup(self) -> None:
        cfg = self.cfg
        deadline = time.monotonic() + cfg.health_timeout_s
        while self.ingest is not None and not self.ingest.connected.is_set():
            if time.monotonic() > deadline:
                raise VehicleError(f"LoRa port {cfg.lora} did not open within {cfg.health_timeout_s:.0f} s")
            await asyncio.sleep(0.2)
        await self.vehicle.wait_healthy(max(deadline - time.monotonic(), 1.0), need_armable=cfg.start == "takeoff")
        limit = await self.vehicle.read_param_float("MPC_XY_VEL_MAX")
        if limit is not None and cfg.speed_m_s > limit + 1e-6:
            log.warning("requested speed %.1f m/s exceeds the vehicle's MPC_XY_VEL_MAX %.1f m/s: "
                        "the vehicle will fly slower; the history holds measured positions", cfg.speed_m_s, limit)
            self._event("speed above MPC_XY_VEL_MAX", speed_m_s=cfg.speed_m_s, mpc_xy_vel_max=limit)
        self.vehicle_facts = await self._vehicle_facts()
        if cfg.start == "takeoff":
            await self.vehicle.arm_and_takeoff(min(TAKEOFF_ALT_M, cfg.altitude_m), timeout_s=120.0)
            await self._enter_offboard()
        else:
            await self._handover()
        await self._climb()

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

    async def _prestream(self, wall_s: float = 1.2, vehicle_s: float = 1.5) -> None:
        """Setpoints for >= 1 s (wall and vehicle time, with margin) before asking for offboard, as PX4
        requires; the vehicle-time count starts once the first setpoint has been handed over."""
        self.vel_en_m_s = (0.0, 0.0)
        await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
        t_start = self.vehicle.state.t_boot_s or 0.0
        w_start = time.monotonic()
        while True:
            await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
            await asyncio.sleep(0.05)
            t = self.vehicle.state.t_boot_s or 0.0
            if time.monotonic() - w_start >= wall_s and t - t_start >= vehicle_s:
                return
            if time.monotonic() - w_start > 30.0:
                raise VehicleError("vehicle clock does not advance while streaming setpoints")

    async def _enter_offboard(self, attempts: int = 5) -> None:
        await self._prestream()
        for attempt in range(1, attempts + 1):
            try:
                await self.vehicle.start_offboard()
                break
            except VehicleError as exc:
                if attempt == attempts:
                    raise
                # e.g. denied because the vehicle has not yet seen 1 s of setpoints (a loaded machine)
                log.warning("offboard start refused (%s); streaming on and retrying (%d/%d)", exc, attempt, attempts)
                await self._prestream(wall_s=0.5, vehicle_s=1.0)
        deadline = time.monotonic() + 5.0
        while self.vehicle.state.mode != "OFFBOARD":
            await self.vehicle.set_velocity((0.0, 0.0, self._down_m_s()))
            if time.monotonic() > deadline:
                raise VehicleError(f"offboard accepted but the vehicle reports {self.vehicle.state.mode}")
            await asyncio.sleep(0.05)
        self.streaming = True
        self.sup.begin_offboard()
        self._event("offboard active")

    async def _handover(self) -> None:
        cfg, st = self.cfg, self.vehicle.state
        log.info("waiting for handover: the pilot flies the vehicle up; the companion never arms")
        while not (st.armed and st.in_air):
            if self.stop_event.is_set():
                raise VehicleError("stopped while waiting for handover")
            await asyncio.sleep(0.2)
        log.info("vehicle airborne; confirm handover (%s)", cfg.handover_confirm)
        if cfg.handover_confirm == "offboard":
            # setpoints must already stream so that the pilot's switch to offboard is accepted
            while st.mode != "OFFBOARD":
                if self.stop_event.is_set():
                    raise VehicleError("stopped while waiting for the pilot to select offboard")
                await self.vehicle.set_velocity((0.0, 0.0, 0.0))
                await asyncio.sleep(0.1)
            self.streaming = True
            self.sup.begin_offboard()
            self._event("handover: pilot selected offboard")
            return
        if cfg.handover_confirm == "key":
            print("press Enter to hand the vehicle to the companion", flush=True)  # noqa: T201 - operator prompt
            await asyncio.get_running_loop().run_in_executor(None, input)
        else:
            while not Path(cfg.handover_confirm).exists():
                if self.stop_event.is_set():
                    raise VehicleError("stopped while waiting for the handover flag file")
                await asyncio.sleep(0.2)
        self._event("handover confirmed by the operator")
        await self._enter_offboard()

    async def _climb(self) -> None:
        st = self.vehicle.state
        while st.pos_enu_m is None or abs(st.pos_enu_m[2] - self.cfg.altitude_m) > 5.0:
            if not self.sup.commanding or self.stop_event.is_set():
                return
            await asyncio.sleep(0.05)
