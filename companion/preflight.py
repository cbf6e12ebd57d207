"""``python -m companion check``: the preflight check, on the ground, before a search is flown.

It reads what ``fly`` reads, with the same settings (``--config`` and the options), and judges
each part a search needs: the policy (built, its weights loaded, a reset timed), the LoRa port
(open, reports decoding, the latest beacon's power), the autopilot (a heartbeat, its mode and
landed state against the start the settings ask for, the health checks), the position and home
against the geofence, the battery against the reserve, the parameters the companion reads (the
speed limit, the acceleration its geofence clip plans stops with), the clock the record's UTC
comes from, and the record folder. The policy and the height map are judged once the autopilot
has given its home, around which SRTM tiles are placed (``sitl.world.dem``).

It commands nothing: no arming, takeoff, mode change, setpoint or STATUSTEXT; the only traffic
is MAVSDK's own heartbeat, its telemetry subscriptions and parameter reads. The record folder is
looked at, not created.

Each check is ``pass``, ``warn`` (the search can fly, with what the warning says) or ``fail``
(``fly`` would refuse or fail). Exit 0: no fail; 1: a check failed; 2: the settings themselves
are wrong (as ``fly``), or the check itself failed (an internal error, printed as its last line).
"""

from __future__ import annotations

import asyncio
import json
import math
import os
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from companion.config import CompanionConfig
from companion.ingest import Reading, SerialIngest
from companion.policy_loader import (
    PolicyLoadError,
    load_policy,
    make_context,
    parse_policy_options,
    reset_policy,
)
from companion.startup import FAILSAFE_MODES, IN_AIR_WAIT_S
from companion.vehicle import Vehicle, VehicleError

CLEARANCE_WARN_M = 50.0
"""a search altitude less than this above the highest ground of the height map inside the geofence
is warned of (under it, over the ground: a fail)"""
TELEMETRY_WAIT_S = 3.0
"""wall seconds the check waits for the autopilot's first telemetry (mode, landed state, position,
home, battery) after its heartbeat"""


@dataclass
class Check:
    name: str
    status: str
    """pass | warn | fail"""
    detail: str


class Preflight:
    """The checks of one configuration; ``vehicle`` stands in for the MAVSDK vehicle in tests."""

    def __init__(self, cfg: CompanionConfig, listen_s: float = 10.0, vehicle: Vehicle | None = None) -> None:
        self.cfg = cfg
        self.listen_s = listen_s
        self.vehicle = vehicle if vehicle is not None else Vehicle(cfg.mavlink)
        self.checks: list[Check] = []
        self.readings: list[Reading] = []

    def _add(self, name: str, status: str, detail: str) -> None:
        self.checks.append(Check(name, status, detail))

    @property
    def ready(self) -> bool:
        return not any(c.status == "fail" for c in self.checks)

    async def run(self) -> list[Check]:
        loop = asyncio.get_running_loop()
        ingest = SerialIngest(self.cfg.lora, self.cfg.baud,
                              lambda r: loop.call_soon_threadsafe(self.readings.append, r))
        ingest.start()
        t_listen = time.monotonic()
        try:
            self._check_settings()
            self._check_record()
            await self._check_vehicle(t_listen)
            if not any(c.name == "policy" for c in self.checks):  # (no autopilot: no home either)
                self._check_policy()
                self._check_terrain()
            await self._listen_rest(t_listen)
            self._check_lora(ingest, time.monotonic() - t_listen)
        finally:
            ingest.stop()
            self.vehicle.close()
        return self.checks

    # -- on this computer ------------------------------------------------------------------------
    def _check_settings(self) -> None:
        cfg = self.cfg
        fence = cfg.fence()
        self._add("settings", "pass",
                  f"policy {cfg.policy}, {cfg.altitude_m:.0f} m at {cfg.speed_m_s:.1f} m/s, {cfg.slot_s:g} s slots, "
                  f"start {'takeoff' if cfg.start == 'takeoff' else 'handover (' + cfg.handover_confirm + ')'}, "
                  f"geofence {fence.radius_m:.0f} m around ({fence.center_en_m[0]:.0f}, {fence.center_en_m[1]:.0f}) m "
                  f"from home")
        if not fence.contains(0.0, 0.0):
            self._add("geofence", "fail", "home (the local origin) lies outside the geofence")

    def _check_policy(self) -> None:
        cfg = self.cfg
        try:
            policy = load_policy(cfg.policy, cfg.seed, cfg.weights, parse_policy_options(cfg.policy_options))
        except (PolicyLoadError, OSError, ValueError) as exc:
            self._add("policy", "fail", f"{cfg.policy}: {exc}")
            return
        if getattr(policy, "needs_truth", False) and not (cfg.simulation and cfg.truth_en_m is not None):
            self._add("policy", "fail", f"{cfg.policy} flies on the ground truth: only with simulation = true "
                                        "and truth_en_m")
            return
        t0 = time.perf_counter()
        try:
            reset_policy(policy, make_context(cfg, (0.0, 0.0), {}, self._home()), cfg.seed)
        except Exception as exc:  # noqa: BLE001 - what fly would stop on before arming
            self._add("policy", "fail", f"{cfg.policy} cannot start a search (reset): {exc!r}")
            return
        took_ms = 1e3 * (time.perf_counter() - t0)
        weights = f", weights {cfg.weights}" if cfg.weights else ""
        self._add("policy", "pass", f"{cfg.policy}{weights}: reset in {took_ms:.0f} ms")
        if getattr(policy, "uses_terrain", False) and not cfg.terrain:
            self._add("height map", "warn", f"{cfg.policy} reads a height map and none is given (--terrain): it "
                                            "models the ground as flat, and over relief it may not declare a find")

    def _home(self) -> tuple[float, float]:
        st = self.vehicle.state
        return (st.home_lat_deg, st.home_lon_deg)

    def _check_terrain(self) -> None:
        """The search altitude against the height map's highest ground inside the geofence (both
        above the map's datum, as the world model counts them: a scenario's lowest ground, or
        for SRTM tiles the ground at home)."""
        cfg = self.cfg
        if not cfg.terrain:
            return
        from companion import terrain as terrain_setting
        from sitl.world.dem import DemError

        fence = cfg.fence()
        try:
            terrain = terrain_setting.for_context(cfg.terrain, cfg.terrain_seed, self._home(), fence.center_en_m,
                                                  fence.radius_m)
        except (terrain_setting.TerrainSettingError, DemError) as exc:
            self._add("terrain", "fail", str(exc))
            return
        import numpy as np

        ny, nx = terrain.shape
        e0, n0 = terrain.origin_en_m
        east = e0 + terrain.cell_m * np.arange(nx)[None, :]
        north = n0 + terrain.cell_m * np.arange(ny)[:, None]
        inside = np.hypot(east - fence.center_en_m[0], north - fence.center_en_m[1]) <= fence.radius_m
        if not inside.any():
            self._add("terrain", "fail", f"the height map {cfg.terrain!r} does not cover the geofence")
            return
        top = float(np.asarray(terrain.heights_m)[inside].max())
        clear = cfg.altitude_m - top
        status = "fail" if clear <= 0 else "warn" if clear < CLEARANCE_WARN_M else "pass"
        datum = "the ground at home" if terrain.kind == "dem" else "the map's datum"
        self._add("terrain", status, f"{cfg.terrain}: the highest ground inside the geofence is {top:.0f} m, "
                                     f"{clear:.0f} m under the {cfg.altitude_m:.0f} m search altitude "
                                     f"(both above {datum})")

    def _check_record(self) -> None:
        if not self.cfg.record:
            self._add("record", "warn", "no --record: the flight leaves no record to replay or to hand over")
            return
        folder = Path(self.cfg.record.replace("{utc}", "YYYYMMDDTHHMMSSZ"))
        flight = folder / "flight.jsonl"
        if flight.exists() and (flight.is_dir() or flight.stat().st_size > 0):
            self._add("record", "fail", f"{folder} already holds a flight record, which fly does not overwrite")
            return
        parent = next((p for p in (folder, *folder.parents) if p.exists()), Path("."))
        if not (parent.is_dir() and os.access(parent, os.W_OK | os.X_OK)):
            self._add("record", "fail", f"{folder}: {parent} is not a folder this user can write in")
            return
        self._add("record", "pass", f"{folder} can be written")

    # -- the autopilot ---------------------------------------------------------------------------
    async def _listen_rest(self, t_listen: float) -> None:
        await asyncio.sleep(max(0.0, self.listen_s - (time.monotonic() - t_listen)))

    async def _check_vehicle(self, t_listen: float) -> None:
        """Connect and judge the vehicle; the port is read on meanwhile, to the end of the listen
        with the telemetry still subscribed."""
        cfg, v = self.cfg, self.vehicle
        try:
            await v.connect(cfg.health_timeout_s)
        except VehicleError as exc:
            self._add("autopilot", "fail", str(exc))
            return
        async with asyncio.TaskGroup() as tg:
            tasks = v.start_streams(tg)
            try:
                await self._judge_vehicle()
                self._check_policy()  # (with the vehicle's home, where SRTM tiles are placed)
                self._check_terrain()
                await self._listen_rest(t_listen)
            finally:
                for task in tasks:
                    task.cancel()

    async def _judge_vehicle(self) -> None:
        cfg, v, st = self.cfg, self.vehicle, self.vehicle.state
        deadline = time.monotonic() + TELEMETRY_WAIT_S
        while time.monotonic() < deadline and not (st.mode != "UNKNOWN" and st.in_air_known
                                                   and st.pos_ned_m is not None and math.isfinite(st.home_lat_deg)):
            await asyncio.sleep(0.1)
        deadline = time.monotonic() + max(0.0, IN_AIR_WAIT_S - TELEMETRY_WAIT_S)
        while not st.in_air_known and time.monotonic() < deadline:
            await asyncio.sleep(0.1)
        where = "in the air" if st.in_air else "on the ground"
        state = f"mode {st.mode}, {'armed' if st.armed else 'disarmed'}, " + \
            (where if st.in_air_known else "landed state unknown")
        self._add("autopilot", "pass", f"{v.url}: {state}")
        if cfg.start == "takeoff":
            if not st.in_air_known:
                self._add("start", "fail", "the autopilot does not say whether it is in the air: a takeoff start "
                                           "needs to know it stands on the ground")
            elif st.in_air:
                self._add("start", "fail", "a takeoff start over a vehicle in the air is refused: start with "
                                           "--wait-for-handover")
            else:
                self._add("start", "pass", "on the ground: fly arms and takes off")
        elif st.mode in FAILSAFE_MODES:
            self._add("start", "warn", f"the vehicle is in {st.mode} (a failsafe): fly never takes offboard from it")
        else:
            self._add("start", "pass", f"handover: fly waits for the pilot ({cfg.handover_confirm}) with the vehicle "
                                       f"{where}")
        try:
            await v.wait_healthy(min(cfg.health_timeout_s, 10.0), need_armable=cfg.start == "takeoff")
            self._add("health", "pass", "local and global position, home" +
                      (", armable" if cfg.start == "takeoff" else ""))
        except VehicleError as exc:
            self._add("health", "fail", str(exc))
        self._judge_position()
        self._judge_battery()
        await self._judge_params()
        if st.unix_minus_boot_s is not None:
            self._add("clock", "pass", "the record's UTC comes from the autopilot (SYSTEM_TIME)")
        else:
            self._add("clock", "warn", "the autopilot sends no UTC yet (no GPS time): the record's UTC would "
                                       "come from this computer's clock")

    def _judge_position(self) -> None:
        st, fence = self.vehicle.state, self.cfg.fence()
        pos = st.pos_enu_m
        if pos is None or not all(math.isfinite(x) for x in pos):
            self._add("position", "fail", "no local position (LOCAL_POSITION_NED) from the autopilot")
            return
        fix = f"{st.lat_deg:.6f}, {st.lon_deg:.6f}" if math.isfinite(st.lat_deg) else "no global position"
        home = f"home {st.home_lat_deg:.6f}, {st.home_lon_deg:.6f}" if math.isfinite(st.home_lat_deg) \
            else "no home position"
        off = math.hypot(pos[0] - fence.center_en_m[0], pos[1] - fence.center_en_m[1])
        status = "pass" if fence.contains(pos[0], pos[1]) else "fail"
        inside = "inside" if status == "pass" else "OUTSIDE"
        self._add("position", status, f"{fix} ({home}); ({pos[0]:.0f}, {pos[1]:.0f}) m from home, {off:.0f} m from "
                                      f"the geofence centre: {inside} its {fence.radius_m:.0f} m")

    def _judge_battery(self) -> None:
        frac, reserve = self.vehicle.state.battery_fraction, self.cfg.battery_reserve
        if frac is None:
            self._add("battery", "warn", "the autopilot does not report the remaining charge: the return at the "
                                         f"{reserve:.0%} reserve cannot happen")
        elif frac <= reserve:
            self._add("battery", "fail", f"{frac:.0%} left, at or under the {reserve:.0%} reserve: fly would "
                                         "return at once")
        else:
            self._add("battery", "pass", f"{frac:.0%} left (reserve {reserve:.0%})")

    async def _judge_params(self) -> None:
        cfg, v = self.cfg, self.vehicle
        limit = await v.read_param_float("MPC_XY_VEL_MAX")
        if limit is None:
            self._add("speed", "warn", "MPC_XY_VEL_MAX cannot be read: the vehicle's speed limit is not known")
        elif cfg.speed_m_s > limit + 1e-6:
            self._add("speed", "warn", f"{cfg.speed_m_s:.1f} m/s asked, MPC_XY_VEL_MAX {limit:.1f}: the vehicle "
                                       "flies slower than the policy plans")
        else:
            self._add("speed", "pass", f"{cfg.speed_m_s:.1f} m/s within MPC_XY_VEL_MAX {limit:.1f}")
        accel = cfg.vehicle_accel_m_s2
        source = "vehicle_accel_m_s2"
        if accel is None:
            accel, source = await v.read_param_float("MPC_ACC_HOR"), "MPC_ACC_HOR"
        if accel is not None and accel > 0:
            self._add("stops", "pass", f"the geofence clip and the policy plan stops at {accel:.2f} m/s^2 ({source})")
        elif cfg.fence_assumed_accel_m_s2:
            self._add("stops", "warn", "the vehicle's acceleration limit is not known: the geofence clip assumes "
                                       f"{cfg.fence_assumed_accel_m_s2:.2f} m/s^2 (fence_assumed_accel_m_s2)")
        else:
            self._add("stops", "warn", "the vehicle's acceleration limit is not known and fence_assumed_accel_m_s2 "
                                       "is 0: a stop is left to the fence margin")

    # -- the LoRa link ---------------------------------------------------------------------------
    def _check_lora(self, ingest: SerialIngest, listened_s: float) -> None:
        cfg = self.cfg
        counters = ingest.snapshot()
        if not ingest.connected.is_set():
            self._add("lora", "fail", f"{cfg.lora} cannot be opened at {cfg.baud} baud")
            return
        bad = sum(counters.get(f"decoder_{k}", 0) for k in ("crc_errors", "length_errors", "unknown", "field_errors")) \
            + counters.get("field_errors", 0)
        if not self.readings:
            if counters.get("bytes_in", 0) > 0:
                self._add("lora", "fail", f"{cfg.lora}: {counters['bytes_in']} bytes in {listened_s:.0f} s and no "
                                          f"report decodes: is --baud {cfg.baud} the gateway's rate (9600)?")
            else:
                self._add("lora", "warn", f"{cfg.lora} open, no report in {listened_s:.0f} s: is the ground gateway "
                                          "powered and the flying gateway on? (a beacon out of range on the ground "
                                          "still gives missed-beacon reports)")
            return
        heard = [r for r in self.readings if r.received]
        last = heard[-1] if heard else None
        beacon = (f"node {last.node_id}: RSSI {last.rssi_dbm:.0f} dBm, SNR {last.snr_db:.1f} dB, P_rx "
                  f"{last.prx_dbm:.1f} dBm" if last else "every report a missed beacon")
        skipped = f"; {bad} bad frames skipped" if bad else ""
        self._add("lora", "pass", f"{len(self.readings)} reports in {listened_s:.0f} s ({len(heard)} heard); "
                                  f"{beacon}{skipped}")


def report_text(checks: list[Check]) -> str:
    """The checklist, one line a check, and the verdict."""
    width = max((len(c.name) for c in checks), default=0)
    lines = [f"{c.status.upper():<4}  {c.name:<{width}}  {c.detail}" for c in checks]
    counts = {s: sum(c.status == s for c in checks) for s in ("pass", "warn", "fail")}
    ready = counts["fail"] == 0
    verdict = "READY to fly" if ready else "NOT READY: " + ", ".join(c.name for c in checks if c.status == "fail")
    lines.append(f"preflight: {counts['pass']} pass, {counts['warn']} warn, {counts['fail']} fail: {verdict}")
    return "\n".join(lines)


def run_check(cfg: CompanionConfig, listen_s: float, as_json: bool) -> int:
    pre = Preflight(cfg, listen_s)
    internal = False
    try:
        asyncio.run(pre.run())
    except KeyboardInterrupt:
        pre.checks.append(Check("check", "fail", "interrupted before every check was made"))
    except Exception as exc:  # noqa: BLE001 - an error of the check itself (MAVSDK, the port): exit 2, said so
        err = exc.exceptions[0] if isinstance(exc, ExceptionGroup) and len(exc.exceptions) == 1 else exc
        pre.checks.append(Check("check", "fail", f"internal error, the checks after it not made: {err!r}"))
        internal = True
    if as_json:
        print(json.dumps({"ready": pre.ready, "checks": [asdict(c) for c in pre.checks]}))  # noqa: T201
    else:
        print(report_text(pre.checks))  # noqa: T201 - the command's result
    return 2 if internal else 0 if pre.ready else 1


__all__: list[Any] = ["Check", "Preflight", "report_text", "run_check"]
