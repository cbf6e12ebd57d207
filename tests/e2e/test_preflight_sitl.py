"""``python -m companion check`` against ``sitl run`` through real MAVSDK and a real pty: the
preflight judges the vehicle and the link, and commands nothing. A loopback relay between the
SITL's companion link and the check parses every MAVLink message the check sends."""

from __future__ import annotations

import json
import select
import socket
import subprocess
import sys
import threading

import pytest
from test_handover import (
    AUTO_LOITER,
    REPO,
    free_udp_port,
    ground_station,
    heartbeat,
    mav,
    pilot_takes_off,
    start_sitl,
    stop_all,
)

pytestmark = [pytest.mark.slow, pytest.mark.timeout(240)]

FORBIDDEN_COMMANDS = {mav.MAV_CMD_COMPONENT_ARM_DISARM, mav.MAV_CMD_NAV_TAKEOFF, mav.MAV_CMD_DO_SET_MODE,
                      mav.MAV_CMD_NAV_RETURN_TO_LAUNCH, mav.MAV_CMD_NAV_LAND, mav.MAV_CMD_MISSION_START,
                      mav.MAV_CMD_NAV_GUIDED_ENABLE}
FORBIDDEN_MESSAGES = {"SET_POSITION_TARGET_LOCAL_NED", "SET_POSITION_TARGET_GLOBAL_INT", "SET_MODE", "STATUSTEXT",
                      "SET_ATTITUDE_TARGET", "MANUAL_CONTROL", "PARAM_SET", "MISSION_ITEM_INT", "MISSION_COUNT"}


class Relay:
    """Relays the SITL's companion link (it sends to ``sitl_port``) to a MAVSDK ``udpin`` on
    ``companion_port``, and keeps every message the companion side sends back."""

    def __init__(self, sitl_port: int, companion_port: int) -> None:
        self.a = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.a.bind(("127.0.0.1", sitl_port))
        self.b = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.b.bind(("127.0.0.1", 0))
        self.companion = ("127.0.0.1", companion_port)
        self.sitl_addr = None
        self.parser = mav.MAVLink(None)
        self.parser.robust_parsing = True
        self.sent: list = []
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            ready, _, _ = select.select([self.a, self.b], [], [], 0.1)
            for s in ready:
                data, addr = s.recvfrom(65535)
                if s is self.a:
                    self.sitl_addr = addr
                    self.b.sendto(data, self.companion)
                else:
                    self.sent += self.parser.parse_buffer(data) or []
                    if self.sitl_addr is not None:
                        self.a.sendto(data, self.sitl_addr)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.a.close()
        self.b.close()

    def forbidden(self) -> list[str]:
        out = []
        for m in self.sent:
            kind = m.get_type()
            if kind in FORBIDDEN_MESSAGES or (kind in ("COMMAND_LONG", "COMMAND_INT")
                                              and m.command in FORBIDDEN_COMMANDS):
                out.append(f"{kind} {getattr(m, 'command', '')}".strip())
        return out


def run_check(mav_port: int, pty, *extra: str) -> tuple[int, dict]:
    companion_port = free_udp_port()
    relay = Relay(mav_port, companion_port)
    try:
        proc = subprocess.run([sys.executable, "-m", "companion", "check", "--mavlink",
                               f"udpin://127.0.0.1:{companion_port}", "--lora", str(pty), "--listen-s", "4",
                               "--health-timeout-s", "30", "--json", *extra], cwd=REPO, capture_output=True,
                              text=True, timeout=90)
    finally:
        relay.close()
    res = json.loads(proc.stdout.strip().splitlines()[-1])
    res["_sent"] = [m.get_type() for m in relay.sent]
    res["_forbidden"] = relay.forbidden()
    return proc.returncode, res


def vehicle_heartbeats(conn, n: int = 4) -> list:
    return [hb for hb in (heartbeat(conn) for _ in range(n)) if hb is not None and hb.get_srcComponent() == 1]


def test_the_check_passes_on_a_ready_vehicle_and_commands_nothing(tmp_path):
    sitl, pty, mav_port, gcs_port = start_sitl(tmp_path)
    conn = None
    try:
        conn = ground_station(sitl, pty, gcs_port)
        before = vehicle_heartbeats(conn)
        rc, res = run_check(mav_port, pty, "--record", str(tmp_path / "rec"))
        checks = {c["name"]: c for c in res["checks"]}
        assert rc == 0 and res["ready"], res
        assert checks["autopilot"]["status"] == "pass" and "on the ground" in checks["autopilot"]["detail"]
        assert checks["start"]["status"] == "pass" and checks["health"]["status"] == "pass"
        assert checks["lora"]["status"] == "pass" and checks["lora"]["detail"].split()[0] != "0"
        assert checks["speed"]["status"] == "pass" and checks["stops"]["status"] == "pass"  # the SITL's PX4 params
        assert not (tmp_path / "rec").exists()  # looked at, not created
        assert "HEARTBEAT" in res["_sent"] and "PARAM_REQUEST_READ" in res["_sent"]  # the relay saw the check
        assert res["_forbidden"] == []
        after = vehicle_heartbeats(conn)
        assert after and not any(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for hb in after)
        assert {hb.custom_mode for hb in after} == {hb.custom_mode for hb in before}
    finally:
        stop_all(None, sitl, conn)


def test_the_check_fails_a_takeoff_start_over_a_pilots_flight_and_leaves_it_alone(tmp_path):
    sitl, pty, mav_port, gcs_port = start_sitl(tmp_path)
    conn = None
    try:
        conn = ground_station(sitl, pty, gcs_port)
        pilot_takes_off(conn)
        rc, res = run_check(mav_port, pty)
        checks = {c["name"]: c for c in res["checks"]}
        assert rc == 1 and not res["ready"]
        assert checks["start"]["status"] == "fail" and "--wait-for-handover" in checks["start"]["detail"]
        assert "in the air" in checks["autopilot"]["detail"]
        assert res["_forbidden"] == []
        rc, res = run_check(mav_port, pty, "--wait-for-handover")
        assert rc == 0 and {c["name"]: c for c in res["checks"]}["start"]["status"] == "pass", res
        after = vehicle_heartbeats(conn)
        assert after and all(hb.base_mode & mav.MAV_MODE_FLAG_SAFETY_ARMED for hb in after)
        assert {hb.custom_mode for hb in after} == {AUTO_LOITER}
    finally:
        stop_all(None, sitl, conn)
