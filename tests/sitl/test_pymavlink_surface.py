"""The vehicle's MAVLink surface seen from pymavlink: params, telemetry, commands, follow, CLI."""

from __future__ import annotations

import json
import math
import signal
import struct
import subprocess
import sys
import time

import numpy as np
import pytest
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import FAST_SCENARIO, REPO, SPEED, command, free_udp_port, gcs, start_sitl, wait_heartbeat
from sitl_testlib import statustext as _statustext

from sitl.vehicle.modes import FlightMode
from sitl.wire.codec import FrameDecoder, Report
from sitl.world.scenario import load_scenario

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]


def _param(conn, name: str, timeout_s: float = 3.0):
    conn.mav.param_request_read_send(1, 1, name.encode(), -1)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
        if msg is not None and msg.param_id == name:
            return msg
    return None


def test_pymavlink_reads_lists_and_sets_parameters(sitl):
    conn = gcs(sitl.gcs_port)
    try:
        conn.mav.param_request_list_send(1, 1)
        seen = {}
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline:
            msg = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=0.2)
            if msg is not None:
                seen[msg.param_index] = msg
                if len(seen) == msg.param_count:
                    break
        names = {m.param_id for m in seen.values()}
        assert {"MIS_TAKEOFF_ALT", "COM_OF_LOSS_T", "COM_OBL_RC_ACT", "MPC_XY_VEL_MAX", "RTL_RETURN_ALT",
                "GF_MAX_HOR_DIST", "GF_ACTION"} <= names
        assert sorted(seen) == list(range(len(seen)))

        takeoff = _param(conn, "MIS_TAKEOFF_ALT")
        assert takeoff.param_value == pytest.approx(40.0)  # the scenario's search altitude
        assert takeoff.param_type == mav.MAV_PARAM_TYPE_REAL32
        vel = _param(conn, "MPC_XY_VEL_MAX")
        assert vel.param_value == pytest.approx(20.0)  # the scenario's search speed

        conn.mav.param_request_read_send(1, 1, b"", takeoff.param_index)
        by_index = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3.0)
        assert by_index.param_id == "MIS_TAKEOFF_ALT"

        conn.mav.param_set_send(1, 1, b"MPC_XY_VEL_MAX", 15.5, mav.MAV_PARAM_TYPE_REAL32)
        echo = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3.0)
        assert echo.param_id == "MPC_XY_VEL_MAX" and echo.param_value == pytest.approx(15.5)
        assert _param(conn, "MPC_XY_VEL_MAX").param_value == pytest.approx(15.5)

        # int32 parameters travel bytewise, as PX4 sends them
        wire = struct.unpack("<f", struct.pack("<i", 3))[0]
        conn.mav.param_set_send(1, 1, b"GF_ACTION", wire, mav.MAV_PARAM_TYPE_INT32)
        echo = conn.recv_match(type="PARAM_VALUE", blocking=True, timeout=3.0)
        assert echo.param_type == mav.MAV_PARAM_TYPE_INT32
        assert struct.unpack("<i", struct.pack("<f", echo.param_value))[0] == 3

        conn.mav.param_set_send(1, 1, b"NOT_A_PARAM", 1.0, mav.MAV_PARAM_TYPE_REAL32)
        assert _param(conn, "NOT_A_PARAM", timeout_s=1.0) is None
    finally:
        conn.close()


def test_heartbeat_identity_telemetry_rates_and_message_requests(sitl):
    conn = gcs(sitl.gcs_port)
    try:
        hb = wait_heartbeat(conn, lambda h: True)
        assert hb.type == mav.MAV_TYPE_QUADROTOR and hb.autopilot == mav.MAV_AUTOPILOT_PX4
        assert hb.base_mode & mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED
        assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED
        assert hb.custom_mode == (4 << 16) | (3 << 24)  # AUTO.LOITER
        assert hb.get_srcSystem() == 1 and hb.get_srcComponent() == 1

        t_wall = time.monotonic()
        stamps = []
        while time.monotonic() - t_wall < 2.0 / SPEED + 0.5 and len(stamps) < 25:
            msg = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=0.5)
            if msg is not None:
                stamps.append(msg.time_boot_ms)
        intervals = [b - a for a, b in zip(stamps, stamps[1:], strict=False)]
        assert intervals and max(intervals) <= 110  # >= 10 Hz in simulated time

        assert command(conn, mav.MAV_CMD_SET_MESSAGE_INTERVAL, mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT,
                       50_000) == mav.MAV_RESULT_ACCEPTED
        stamps = []
        while len(stamps) < 20:
            msg = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=1.0)
            assert msg is not None
            stamps.append(msg.time_boot_ms)
        mean_ms = (stamps[-1] - stamps[5]) / (len(stamps) - 6)
        assert mean_ms == pytest.approx(50.0, abs=10.0)

        assert command(conn, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_AUTOPILOT_VERSION) == 0
        ver = conn.recv_match(type="AUTOPILOT_VERSION", blocking=True, timeout=3.0)
        assert ver.capabilities & mav.MAV_PROTOCOL_CAPABILITY_PARAM_ENCODE_BYTEWISE
        assert command(conn, mav.MAV_CMD_REQUEST_MESSAGE, mav.MAVLINK_MSG_ID_HOME_POSITION) == 0
        home = conn.recv_match(type="HOME_POSITION", blocking=True, timeout=3.0)
        assert home.latitude == round(31.588333 * 1e7)
        assert command(conn, mav.MAV_CMD_REQUEST_MESSAGE, 9999) == mav.MAV_RESULT_DENIED
        assert command(conn, mav.MAV_CMD_DO_FENCE_ENABLE, 1) == mav.MAV_RESULT_UNSUPPORTED
        # disarmed: RTL is refused for now (PX4's Commander: temporarily), disarm is a no-op
        # success, and a takeoff is taken as PX4 takes it (AUTO.TAKEOFF: the arm climbs; it is
        # taken back at once here by the POSCTL below, so this test's vehicle stays on the ground)
        assert command(conn, mav.MAV_CMD_NAV_RETURN_TO_LAUNCH) == mav.MAV_RESULT_TEMPORARILY_REJECTED
        assert command(conn, mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SENSOR_GPS,
                       mav.FAILURE_TYPE_OFF) == mav.MAV_RESULT_DENIED  # SYS_FAILURE_EN is 0
        # COMMAND_INT takes the same path: DO_SET_MODE to POSCTL, seen in the heartbeat
        conn.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_DO_SET_MODE, 0, 0,
                                  mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, 3, 0, 0, 0, 0, 0)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=3.0)
        assert ack.command == mav.MAV_CMD_DO_SET_MODE and ack.result == mav.MAV_RESULT_ACCEPTED
        assert ack.target_system == 255 and ack.target_component == 190
        wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.POSCTL.custom_mode, timeout_s=3.0)
    finally:
        conn.close()


def test_scheduled_pilot_override_switches_to_posctl(sitl_factory):
    sp = sitl_factory("--pilot-override-at-s", "3")
    conn = gcs(sp.gcs_port)
    try:
        conn.mav.command_long_send(1, 1, mav.MAV_CMD_REQUEST_MESSAGE, 0, mav.MAVLINK_MSG_ID_SYSTEM_TIME,
                                   0, 0, 0, 0, 0, 0)
        texts: list[str] = []
        hb = None
        deadline = time.monotonic() + 10.0
        while hb is None and time.monotonic() < deadline:  # the heartbeat, and every STATUSTEXT on the way
            m = conn.recv_match(type=["HEARTBEAT", "STATUSTEXT"], blocking=True, timeout=0.2)
            if m is not None and m.get_type() == "STATUSTEXT":
                texts.append(m.text)
            elif (m is not None and m.get_srcComponent() == 1
                  and m.custom_mode == FlightMode.POSCTL.custom_mode):
                hb = m
        assert hb is not None and hb.base_mode & mav.MAV_MODE_FLAG_MANUAL_INPUT_ENABLED
        end = time.monotonic() + 1.0
        while time.monotonic() < end:  # (the announcement may come just after the heartbeat)
            m = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
            if m is not None:
                texts.append(m.text)
        assert any("Pilot took over" in t for t in texts), texts
    finally:
        conn.close()


def _read_jsonl(path):
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def test_external_follow_tracks_a_second_instance(sitl_factory, tmp_path):
    follow_port = free_udp_port()
    rec_a, rec_b = tmp_path / "a.jsonl", tmp_path / "b.jsonl"
    a = sitl_factory("--record", str(rec_a), gcs_port=follow_port)
    sitl_factory("--vehicle", "external", "--follow", f"udpin:127.0.0.1:{follow_port}", "--record", str(rec_b),
                 "--lora-link", "python", "--lora-pty-link", str(tmp_path / "tty_b"), ready="FOLLOW ")
    conn = gcs(a.companion_port)  # drive A from its companion port with pymavlink
    try:
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == mav.MAV_RESULT_ACCEPTED
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            recs = _read_jsonl(rec_b)
            if recs and recs[-1]["pos_enu_m"][2] > 30.0 and len(recs) >= 4:
                break
            time.sleep(0.1)
        else:
            pytest.fail(f"follower never saw the climb: {_read_jsonl(rec_b)[-3:]}")
    finally:
        conn.close()
    a_by_slot = {r["slot"]: r for r in _read_jsonl(rec_a)}
    b_recs = _read_jsonl(rec_b)
    matched = [(a_by_slot[r["slot"]], r) for r in b_recs if r["slot"] in a_by_slot]
    assert len(matched) >= 4
    channel = load_scenario(FAST_SCENARIO).build_channel()
    for ra, rb in matched:
        assert rb["source"] == "external" and ra["source"] == "sim"
        # same slot on the same (vehicle) clock: positions agree to one telemetry period of climb
        assert rb["t_s"] == pytest.approx(ra["t_s"], abs=0.15)
        assert math.dist(ra["pos_enu_m"], rb["pos_enu_m"]) < 1.0
        # the follower's truth is the channel at the followed position
        mean_dbm, los = channel.mean_and_los(np.array([rb["pos_enu_m"]]))
        assert rb["mean_power_dbm"] == pytest.approx(float(mean_dbm[0]), abs=1e-6)
        assert rb["los"] == bool(los[0])
        if min(ra["pos_enu_m"][2], rb["pos_enu_m"][2]) > 5.0:  # near the grass a metre flips LoS
            assert rb["mean_power_dbm"] == pytest.approx(ra["mean_power_dbm"], abs=1.0)
        assert rb["person_en_m"] == ra["person_en_m"]
        # the follower's gateway reports carry the followed vehicle's position
        frames = FrameDecoder().feed(bytes.fromhex("".join(ev["hex"] for ev in rb["lora"]["events"])))
        reports = [f for f in frames if isinstance(f, Report)]
        assert len(reports) == 1
        assert reports[0].alt_mm == pytest.approx(rb["alt_amsl_m"] * 1000, abs=100)
        assert reports[0].lat_e7 == pytest.approx(ra["lat_deg"] * 1e7, abs=20)
    assert any(rb["armed"] and rb["mode"] in ("AUTO.TAKEOFF", "AUTO.LOITER") for _, rb in matched)


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_record_has_state_and_ground_truth_per_slot_and_survives_a_signal(tmp_path, signum):
    rec = tmp_path / "rec.jsonl"
    sp = start_sitl("--record", str(rec))
    try:
        deadline = time.monotonic() + 10.0
        while len(_read_jsonl(rec)) < 3 and time.monotonic() < deadline:
            time.sleep(0.05)
        sp.proc.send_signal(signum)
        sp.proc.wait(10)
    finally:
        code = sp.stop()
    assert code == 0
    recs = _read_jsonl(rec)
    assert len(recs) >= 3
    assert [r["slot"] for r in recs] == list(range(len(recs)))
    assert [r["t_s"] for r in recs[:3]] == pytest.approx([0.0, 2.0, 4.0], abs=0.03)
    for key in ("mode", "armed", "pos_enu_m", "lat_deg", "lon_deg", "battery_fraction", "person_en_m", "los",
                "mean_power_dbm"):
        assert key in recs[0], key
    scenario = load_scenario(FAST_SCENARIO)
    mean_dbm, los = scenario.build_channel().mean_and_los(np.array([recs[1]["pos_enu_m"]]))
    assert recs[1]["mean_power_dbm"] == pytest.approx(float(mean_dbm[0]), abs=1e-6)
    assert recs[1]["los"] == bool(los[0])
    assert recs[1]["person_en_m"] == pytest.approx(list(scenario.person_en_m))


def test_a_signal_during_startup_still_exits_0():
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--scenario", str(FAST_SCENARIO), "--gcs", "none",
                             "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}", "--record", "/dev/null",
                             "--log-level", "INFO"], cwd=REPO, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        while "signals handled" not in (line := proc.stderr.readline()):
            assert line, "sitl run ended before handling signals"
        proc.send_signal(signal.SIGINT)  # the channel map for the record is still being built
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
    assert proc.returncode == 0, err
    assert "Traceback" not in err


@pytest.mark.parametrize("args, needle", [
    (["--mavlink", "udpout:10.1.2.3:14540"], "not loopback"),
    (["--mavlink", "serial:/dev/ttyS0"], "expected udpout"),
    (["--vehicle", "external"], "--follow"),
    (["--speed", "0"], "speed"),
])
def test_cli_rejects_bad_arguments_with_a_message(args, needle):
    out = subprocess.run([sys.executable, "-m", "sitl", "run", "--scenario", str(FAST_SCENARIO), "--lora-link",
                          "none", "--gcs", "none", *args], cwd=REPO, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2, out
    assert needle in out.stderr


def test_injected_mavlink_signal_loss_silences_the_vehicle_and_trips_offboard_loss(sitl_factory):
    # this client streams from Python with sleeps: a slower clock keeps a loaded machine from
    # stretching its own gaps past COM_OF_LOSS_T
    speed = min(SPEED, 4.0)
    sitl = sitl_factory(speed=speed)
    conn = gcs(sitl.gcs_port)
    try:
        wire = struct.unpack("<f", struct.pack("<i", 1))[0]
        conn.mav.param_set_send(1, 1, b"SYS_FAILURE_EN", wire, mav.MAV_PARAM_TYPE_INT32)
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == mav.MAV_RESULT_ACCEPTED
        wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.HOLD.custom_mode, timeout_s=20.0)

        def stream(sim_s: float) -> None:
            for _ in range(int(sim_s / 0.1)):
                conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                            0, 0, 0, 2.0, 0, 0, 0, 0, 0, 0, 0)
                time.sleep(0.1 / speed)

        stream(1.5)
        assert command(conn, mav.MAV_CMD_DO_SET_MODE, 1, 6, 0) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL,
                       mav.FAILURE_TYPE_OFF) == mav.MAV_RESULT_ACCEPTED
        time.sleep(0.2)
        while conn.recv_match(blocking=False) is not None:
            pass
        stream(3.0)  # setpoints keep coming but the vehicle no longer hears them
        assert conn.recv_match(type="HEARTBEAT", blocking=False) is None
        assert command(conn, mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL,
                       mav.FAILURE_TYPE_OK) == mav.MAV_RESULT_ACCEPTED
        hb = wait_heartbeat(conn, lambda h: True, timeout_s=3.0)
        assert hb.custom_mode in (FlightMode.HOLD.custom_mode, FlightMode.POSCTL.custom_mode)
    finally:
        conn.close()


def test_malformed_commands_params_and_setpoints_are_answered_and_the_vehicle_flies_on(sitl_factory):
    """One datagram from any client must not end `sitl run`: NaN command params are DENIED, params
    outside their bounds are rejected and keep their value, a NaN setpoint field is not controlled."""
    speed = min(SPEED, 4.0)  # this client streams setpoints from Python with sleeps
    sitl = sitl_factory(speed=speed)
    conn = gcs(sitl.gcs_port)
    nan = math.nan
    try:
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, nan) == mav.MAV_RESULT_DENIED
        assert command(conn, mav.MAV_CMD_DO_SET_MODE, nan, 4, 3) == mav.MAV_RESULT_DENIED
        assert command(conn, mav.MAV_CMD_REQUEST_MESSAGE, math.inf) == mav.MAV_RESULT_DENIED
        int_99 = struct.unpack("<f", struct.pack("<i", 99))[0]  # an INT32 value goes as its bytes
        for name, value, ptype, kept in ((b"MPC_XY_VEL_MAX", 0.0, mav.MAV_PARAM_TYPE_REAL32, 20.0),
                                         (b"GF_ACTION", int_99, mav.MAV_PARAM_TYPE_INT32, 2)):
            conn.mav.param_set_send(1, 1, name, value, ptype)
            assert _statustext(conn, "Param set rejected: " + name.decode()) is not None
            stored = _param(conn, name.decode())  # an echo of the bad value would come first
            if stored.param_type == mav.MAV_PARAM_TYPE_INT32:
                assert struct.unpack("<i", struct.pack("<f", stored.param_value))[0] == kept
            else:
                assert stored.param_value == pytest.approx(kept)

        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, *[nan] * 7) == mav.MAV_RESULT_ACCEPTED
        wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.HOLD.custom_mode, timeout_s=20.0)
        mask = 8 | 16 | 32 | 64 | 128 | 256 | 2048  # position and yaw used; x and yaw are NaN

        def stream(sim_s: float) -> None:
            for _ in range(int(sim_s / 0.1)):
                conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, mask, nan, 0.0,
                                                            -40.0, 0, 0, 0, 0, 0, 0, nan, 0)
                time.sleep(0.1 / speed)

        stream(1.5)
        assert command(conn, mav.MAV_CMD_DO_SET_MODE, 1, 6, 0) == mav.MAV_RESULT_ACCEPTED
        stream(3.0)
        wait_heartbeat(conn, lambda h: h.custom_mode == FlightMode.OFFBOARD.custom_mode, timeout_s=3.0)
        while conn.recv_match(blocking=False) is not None:  # what it sends now, after 3 s of NaN fields
            pass
        pos = conn.recv_match(type="GLOBAL_POSITION_INT", blocking=True, timeout=3.0)
        assert pos is not None and pos.relative_alt == pytest.approx(40_000, abs=1000)
        att = conn.recv_match(type="ATTITUDE", blocking=True, timeout=3.0)
        assert att is not None and att.yaw == pytest.approx(0.0, abs=1e-3)  # held, not spun
        assert sitl.proc.poll() is None
    finally:
        conn.close()
