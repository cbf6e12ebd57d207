"""Real MAVSDK (the in-process 4.x binding) flies the simulated vehicle."""

from __future__ import annotations

import asyncio
import math

import pytest
from mavsdk.plugins.action import ActionError, ActionResult
from mavsdk.plugins.failure import FailureType, FailureUnit
from mavsdk.plugins.offboard import VelocityNedYaw
from mavsdk.plugins.telemetry import FlightMode, LandedState
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import (
    SPEED,
    command,
    first,
    gcs,
    mavsdk_drone,
    sim_time_s,
    takeoff_to,
    wait_healthy,
    wait_mode,
)

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(120)]
ALT_M = 40.0  # the fast test scenario's search altitude


PY_STREAM_SPEED = min(SPEED, 6.0)
"""Speed for the test whose setpoints come from a Python loop (not MAVSDK's C++ timer): slower,
so a loaded machine cannot stretch the loop's own gaps past COM_OF_LOSS_T."""


def wall_s(sim_s: float, speed: float = SPEED) -> float:
    return sim_s / speed


async def _full_flight(port: int) -> None:
    async with mavsdk_drone(port) as drone:
        await wait_healthy(drone)
        home = await drone.telemetry.home()
        assert home.latitude_deg == pytest.approx(31.588333, abs=1e-6)
        await takeoff_to(drone, ALT_M)
        pos = await drone.telemetry.position()
        assert pos.relative_altitude_m == pytest.approx(ALT_M, abs=1.0)

        await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 0.0, 0.0, 0.0))
        await asyncio.sleep(wall_s(1.5))  # stream >= 1 s of simulated time before asking
        await drone.offboard.start()
        await wait_mode(drone, FlightMode.OFFBOARD)

        start = await drone.telemetry.position_velocity_ned()
        t0_s = await sim_time_s(drone)
        await drone.offboard.set_velocity_ned(VelocityNedYaw(20.0, 0.0, 0.0, 0.0))
        t_s = t0_s
        while t_s - t0_s < 10.0:
            t_s = await sim_time_s(drone)
        end = await drone.telemetry.position_velocity_ned()
        north_m = end.position.north_m - start.position.north_m
        elapsed_s = t_s - t0_s
        # 10 s at 20 m/s is 200 m; the 0 -> 20 m/s transient (5 m/s^2) costs about 40-50 m
        assert 140.0 < north_m < 20.0 * elapsed_s + 1.0, (north_m, elapsed_s)
        assert end.velocity.north_m_s == pytest.approx(20.0, abs=0.5)
        assert abs(end.position.east_m - start.position.east_m) < 1.0
        assert -end.position.down_m == pytest.approx(ALT_M, abs=1.0)

        await drone.offboard.stop()
        await wait_mode(drone, FlightMode.HOLD)
        await drone.action.return_to_launch()
        await wait_mode(drone, FlightMode.RETURN_TO_LAUNCH)
        await first(drone.telemetry.subscribe_landed_state(), lambda s: s == LandedState.ON_GROUND,
                    wall_s(150.0) + 10.0, "landed after RTL")
        await drone.action.disarm()  # accepted whether or not auto-disarm came first
        await first(drone.telemetry.subscribe_armed(), lambda a: not a, 5.0, "disarmed")
        back = await drone.telemetry.position_velocity_ned()
        assert math.hypot(back.position.north_m, back.position.east_m) < 2.0
        assert abs(back.position.down_m) < 0.1


def test_mavsdk_connects_takes_off_flies_north_200m_and_returns(sitl):
    asyncio.run(_full_flight(sitl.companion_port))


def test_offboard_denied_without_prior_setpoint_stream(sitl):
    conn = gcs(sitl.gcs_port)
    try:
        result = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
        assert result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        # a single setpoint is not a stream of >= 1 s either
        conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                    0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0)
        result = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
        assert result == mav.MAV_RESULT_TEMPORARILY_REJECTED
        unknown = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 8, 0)
        assert unknown == mav.MAV_RESULT_UNSUPPORTED
    finally:
        conn.close()


async def _offboard_loss(companion_port: int, gcs_port: int) -> None:
    async with mavsdk_drone(companion_port) as drone:
        await takeoff_to(drone, ALT_M)
        conn = gcs(gcs_port)
        streaming = True

        async def stream() -> None:
            while streaming:  # 10 Hz of simulated time, from the GCS link
                conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                            0, 0, 0, 5.0, 0, 0, 0, 0, 0, 0, 0)
                await asyncio.sleep(wall_s(0.1, PY_STREAM_SPEED))

        streamer = asyncio.create_task(stream())
        try:
            await asyncio.sleep(wall_s(1.6, PY_STREAM_SPEED))
            result = await asyncio.to_thread(command, conn, mav.MAV_CMD_DO_SET_MODE,
                                             mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 6, 0)
            assert result == mav.MAV_RESULT_ACCEPTED
            await wait_mode(drone, FlightMode.OFFBOARD, timeout_s=3.0)
            streaming = False  # the setpoints stop: Hold after COM_OF_LOSS_T (1 s) ...
            await streamer
            await wait_mode(drone, FlightMode.HOLD, timeout_s=wall_s(3.0, PY_STREAM_SPEED) + 2.0)
            # ... then COM_OBL_RC_ACT = 0 (Position) after COM_FAIL_ACT_T (5 s)
            await wait_mode(drone, FlightMode.POSCTL, timeout_s=wall_s(8.0, PY_STREAM_SPEED) + 2.0)
        finally:
            streaming = False
            await streamer
            conn.close()


def test_setpoints_stopping_longer_than_com_of_loss_t_gives_hold(sitl_factory):
    sp = sitl_factory(speed=PY_STREAM_SPEED)
    asyncio.run(_offboard_loss(sp.companion_port, sp.gcs_port))


async def _gps_failure(port: int) -> None:
    async with mavsdk_drone(port) as drone:
        await wait_healthy(drone)
        await drone.param.set_param_int("SYS_FAILURE_EN", 1)
        failure = drone.failure()
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OFF, 0)
        await first(drone.telemetry.subscribe_health(), lambda h: not h.is_global_position_ok and not h.is_armable,
                    5.0, "GPS unhealthy")
        with pytest.raises(ActionError) as denied:
            await drone.action.arm()
        assert denied.value.result == ActionResult.COMMAND_DENIED
        assert not await drone.telemetry.armed()
        await failure.inject(FailureUnit.SENSOR_GPS, FailureType.OK, 0)
        await wait_healthy(drone)
        await drone.action.arm()
        await first(drone.telemetry.subscribe_armed(), lambda a: a, 5.0, "armed")


def test_arming_denied_with_gps_failure_injected(sitl):
    asyncio.run(_gps_failure(sitl.companion_port))


async def _pilot_override(companion_port: int, gcs_port: int) -> None:
    async with mavsdk_drone(companion_port) as drone:
        await takeoff_to(drone, ALT_M)
        await drone.offboard.set_velocity_ned(VelocityNedYaw(0.0, 5.0, 0.0, 0.0))
        await asyncio.sleep(wall_s(1.5))
        await drone.offboard.start()
        await wait_mode(drone, FlightMode.OFFBOARD)
        conn = gcs(gcs_port)
        try:
            assert command(conn, mav.MAV_CMD_USER_1, 1) == mav.MAV_RESULT_ACCEPTED
        finally:
            conn.close()
        await wait_mode(drone, FlightMode.POSCTL, timeout_s=3.0)
        assert await drone.telemetry.armed()


def test_pilot_override_from_a_second_client_is_a_mode_change_for_mavsdk(sitl):
    asyncio.run(_pilot_override(sitl.companion_port, sitl.gcs_port))
