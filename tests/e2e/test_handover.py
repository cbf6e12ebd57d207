"""``--wait-for-handover``: the companion never arms or takes off; it starts only when the vehicle is
airborne and the pilot selects offboard (here a pymavlink ground station plays the pilot)."""

from __future__ import annotations

import json
import math
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

os.environ.setdefault("MAVLINK20", "1")
from pymavlink import mavutil  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
SCENARIO = Path(__file__).with_name("missions") / "e2e_small.toml"
SPEED = 12.0
mav = mavutil.mavlink

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def stop(proc: subprocess.Popen) -> int:
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def stop_all(comp: subprocess.Popen | None, sitl: subprocess.Popen, conn) -> None:
    """Stop the companion and the SITL by PID and close the ground station."""
    if comp is not None:
        stop(comp)
    stop(sitl)
    if conn is not None:
        conn.close()


def command(conn, cmd: int, *params: float, timeout_s: float = 5.0) -> int | None:
    p = list(params) + [0.0] * (7 - len(params))
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        conn.mav.command_long_send(1, 1, cmd, 0, *p)
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.3)
        if ack is not None and ack.command == cmd:
            return ack.result
    return None


def heartbeat(conn, timeout_s: float = 5.0):
    return conn.recv_match(type="HEARTBEAT", blocking=True, timeout=timeout_s)


def start_sitl(tmp_path: Path) -> tuple[subprocess.Popen, Path, int, int]:
    """``sitl run`` on free loopback ports: (process, its gateway pty link, MAVLink port, GCS port)."""
    mav_port, gcs_port = free_udp_port(), free_udp_port()
    pty = tmp_path / "lora"
    sitl = subprocess.Popen([sys.executable, "-m", "sitl", "run", "--scenario", str(SCENARIO), "--speed", str(SPEED),
                             "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}",
                             "--lora-pty-link", str(pty)], cwd=REPO, stdout=subprocess.DEVNULL,
                            stderr=open(tmp_path / "sitl.log", "w"))
    return sitl, pty, mav_port, gcs_port


def ground_station(sitl: subprocess.Popen, pty: Path, gcs_port: int):
    """Once the SITL is up (its pty exists): a pymavlink ground station that has heard the vehicle."""
    deadline = time.monotonic() + 60
    while not pty.exists():
        assert sitl.poll() is None and time.monotonic() < deadline, "sitl run did not start"
        time.sleep(0.05)
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{gcs_port}", source_system=255, source_component=190)
    assert heartbeat(conn, 15) is not None
    return conn


AUTO_LOITER = (3 << 24) | (4 << 16)
"""PX4's custom mode once its takeoff has ended: AUTO.LOITER (Hold)"""


def pilot_takes_off(conn, timeout_s: float = 30.0) -> list:
    """The pilot (the ground station) arms and takes off, and waits for the takeoff to end in
    Hold; the vehicle's heartbeats seen meanwhile, the last in AUTO.LOITER."""
    assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                   math.nan) == mav.MAV_RESULT_ACCEPTED
    deadline = time.monotonic() + timeout_s
    seen: list = []
    while not seen or seen[-1].custom_mode != AUTO_LOITER:
        assert time.monotonic() < deadline, "the pilot's takeoff did not end in Hold"
        hb = heartbeat(conn)
        if hb is not None and hb.get_srcComponent() == 1:
            seen.append(hb)
    return seen


def test_handover_never_arms_then_searches_after_the_pilot_selects_offboard(tmp_path):
    from sitl.world.scenario import load_scenario

    sc = load_scenario(str(SCENARIO))
    sitl, pty, mav_port, gcs_port = start_sitl(tmp_path)
    comp = None
    conn = None
    try:
        conn = ground_station(sitl, pty, gcs_port)
        conn.mav.param_set_send(1, 1, b"COM_OF_LOSS_T", 5.0, mav.MAV_PARAM_TYPE_REAL32)
        comp = subprocess.Popen([sys.executable, "-m", "companion", "--mavlink", f"udpin://127.0.0.1:{mav_port}",
                                 "--lora", str(pty), "--policy", "oracle", "--simulation", "--truth-en-m",
                                 str(sc.person_en_m[0]), str(sc.person_en_m[1]), "--wait-for-handover",
                                 "--altitude-m", str(sc.altitude_m), "--search-radius-m", str(sc.area_radius_m),
                                 "--record", str(tmp_path / "flight")], cwd=REPO, stdout=subprocess.PIPE,
                                stderr=open(tmp_path / "companion.log", "w"), text=True)
        # the companion is up and waiting: the vehicle stays disarmed on the ground
        t_wait = time.monotonic() + 6.0
        while time.monotonic() < t_wait:
            hb = heartbeat(conn)
            if hb is not None and hb.get_srcComponent() == 1:
                assert not hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED, "the companion armed the vehicle"
        assert comp.poll() is None
        # the pilot arms and takes off (the companion does not)
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, 0, 0, 0, math.nan, math.nan, math.nan,
                       math.nan) == mav.MAV_RESULT_ACCEPTED
        time.sleep(60.0 / 3.0 / SPEED + 2.0)  # the climb, plus the companion's >= 1 s setpoint stream
        # the pilot selects offboard: accepted because the companion already streams setpoints
        main_offboard = 6
        result = command(conn, mav.MAV_CMD_DO_SET_MODE, mav.MAV_MODE_FLAG_CUSTOM_MODE_ENABLED, main_offboard, 0)
        assert result == mav.MAV_RESULT_ACCEPTED
        out, _ = comp.communicate(timeout=120)
        res = json.loads(out.strip().splitlines()[-1])
        assert comp.returncode == 0 and res["found"], res
        lines = [json.loads(ln) for ln in (tmp_path / "flight" / "flight.jsonl").read_text().splitlines()]
        assert any(x["type"] == "event" and x["text"] == "handover: pilot selected offboard" for x in lines)
        assert sum(1 for x in lines if x["type"] == "slot") >= 10
    finally:
        stop_all(comp, sitl, conn)


def test_a_takeoff_start_over_a_pilots_flight_is_refused_and_touches_nothing(tmp_path):
    """The pilot flies; a companion started with the default takeoff start would have armed and
    sent a takeoff (PX4 takes one in the air) with nobody asked. It refuses, exits 2 and leaves
    the vehicle in the pilot's mode."""
    sitl, pty, mav_port, gcs_port = start_sitl(tmp_path)
    comp = None
    conn = None
    try:
        conn = ground_station(sitl, pty, gcs_port)
        pilots = pilot_takes_off(conn)
        comp = subprocess.Popen([sys.executable, "-m", "companion", "--mavlink", f"udpin://127.0.0.1:{mav_port}",
                                 "--lora", str(pty), "--policy", "greedy", "--takeoff"], cwd=REPO,
                                stdout=subprocess.PIPE, stderr=open(tmp_path / "companion.log", "w"), text=True)
        out, _ = comp.communicate(timeout=90)
        res = json.loads(out.strip().splitlines()[-1])
        assert comp.returncode == 2 and "already in the air" in res["error"], res
        assert res["slots"] == 0
        log = (tmp_path / "companion.log").read_text()
        assert "taking off" not in log
        after = [hb for hb in (heartbeat(conn) for _ in range(4)) if hb is not None and hb.get_srcComponent() == 1]
        assert after and all(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for hb in after)
        assert {hb.custom_mode for hb in after} == {pilots[-1].custom_mode}, "the vehicle's mode was changed"
    finally:
        stop_all(comp, sitl, conn)
