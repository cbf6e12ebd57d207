"""``sitl run`` puts the gateway's report frames on a pty that pyserial reads like /dev/ttyUSB0."""

from __future__ import annotations

import json
import math
import signal
import time
import types

import pytest
import serial
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import FAST_SCENARIO, command, free_udp_port, gcs

from sitl.__main__ import build_parser
from sitl.cli import run as run_cli
from sitl.link.lora_link import BEACON_TOA_S, DroneState
from sitl.vehicle import server as server_mod
from sitl.wire.codec import FrameDecoder, Report
from sitl.wire.gateways import rssi_dbm_from_registers

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(90)]


@pytest.mark.parametrize("lora_link, node_id", [("python", 1), ("simavr", 7)])
def test_pyserial_decodes_reports_that_match_the_vehicle_and_the_channel(sitl_factory, tmp_path, lora_link,
                                                                         node_id):
    """The Python gateway twins, and the real firmware under simavr, behind the same pty."""
    link, rec = tmp_path / "ttyLORA", tmp_path / "run.jsonl"
    sp = sitl_factory("--lora-link", lora_link, "--lora-pty-link", str(link), "--record", str(rec))
    assert any(line.startswith("LORA_PTY /dev/") for line in sp.lines)
    port = serial.Serial(str(link), 115200, timeout=0.1)
    conn = gcs(sp.gcs_port)
    try:
        assert command(conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
        assert command(conn, mav.MAV_CMD_NAV_TAKEOFF, *[math.nan] * 7) == mav.MAV_RESULT_ACCEPTED
        decoder, reports = FrameDecoder(), []
        deadline = time.monotonic() + 15.0
        while time.monotonic() < deadline and len(reports) < 8:
            reports += [f for f in decoder.feed(port.read(512)) if isinstance(f, Report)]
    finally:
        conn.close()
        port.close()
    assert len(reports) >= 8
    time.sleep(0.3)
    by_slot = {r["slot"]: r for r in map(json.loads, rec.read_text().splitlines())}
    checked = 0
    for report in reports:
        # the twin's node counts slots from 0; the firmware's first (boot) beacon is unheard
        slot = by_slot.get(report.seq - (1 if lora_link == "simavr" else 0))
        if slot is None:
            continue
        lora = slot["lora"]
        assert report.node_id == node_id
        assert report.missed_beacon == (not lora["beacon_received"])
        # the FL gateway's GPS fix is at NMEA resolution (1e-4 minute, 0.1 m): the vehicle's at the
        # beacon, or, for a missed beacon, where it has flown by the deadline (DroneState.at)
        fix = DroneState(slot["t_s"], tuple(slot["pos_enu_m"]), slot["lat_deg"], slot["lon_deg"],
                         slot["alt_amsl_m"], vel_enu_m_s=tuple(slot["vel_enu_m_s"]))
        if report.missed_beacon:
            fix = fix.at(slot["t_s"] + BEACON_TOA_S + 0.5 * 2.0)
        assert report.lat_e7 == pytest.approx(fix.lat_deg * 1e7, abs=20)
        assert report.alt_mm == pytest.approx(fix.alt_m * 1000, abs=100)
        if lora["beacon_received"]:
            assert report.rssi_dbm == rssi_dbm_from_registers(lora["pkt_rssi"], lora["pkt_snr"])
            # the reading scatters around the channel's mean power by shadowing and fading only
            assert abs(report.rssi_dbm - slot["mean_power_dbm"]) < 30.0
        checked += 1
    assert checked >= 6


def test_gateway_gps_time_runs_on_the_vehicle_clock_however_long_the_maps_take(tmp_path, monkeypatch):
    """SPEC §5: the SITL's GPS clock is the simulated clock plus the UTC time of day at t = 0, the
    t = 0 SYSTEM_TIME counts from. ``sitl run`` is run in this process with a wall clock that jumps
    1000 s at every read, standing for channel maps that take long to build: the reports' gps_time_ms
    must still be the vehicle's time of the fix."""
    reads = iter(range(10_000))
    monkeypatch.setattr(time, "time", lambda: 1_700_000_000.25 + 1000.0 * next(reads))
    # run() must not take over this process's SIGINT/SIGTERM
    monkeypatch.setattr(run_cli, "signal", types.SimpleNamespace(
        signal=lambda *_: None, SIGINT=signal.SIGINT, SIGTERM=signal.SIGTERM))
    seen = {}

    def fly_on_simulated_time(self) -> None:
        """VehicleServer.run without the wall clock: take off and fly four slots."""
        assert self.ap.arm() == mav.MAV_RESULT_ACCEPTED and self.ap.takeoff() == mav.MAV_RESULT_ACCEPTED
        self._maybe_slot()
        while self.ap.t_s < 4 * 2.0 + 0.5:
            self.ap.step(server_mod.PHYSICS_DT_S)
            self._maybe_slot()
            self.on_step(self.ap.t_s)
        seen["system_time"] = self.tm.build(self.links[0].conn.mav, mav.MAVLINK_MSG_ID_SYSTEM_TIME)
        for link in self.links:
            link.conn.close()

    monkeypatch.setattr(server_mod.VehicleServer, "run", fly_on_simulated_time)
    rec = tmp_path / "run.jsonl"
    args = build_parser().parse_args([
        "run", "--scenario", str(FAST_SCENARIO), "--lora-link", "python", "--record", str(rec),
        "--mavlink", f"udpout:127.0.0.1:{free_udp_port()}", "--gcs", "none"])
    assert run_cli.run(args) == 0

    st = seen["system_time"]
    vehicle_t0_s = st.time_unix_usec * 1e-6 - st.time_boot_ms * 1e-3  # unix time at simulated t = 0
    decoder, checked = FrameDecoder(), 0
    for slot in map(json.loads, rec.read_text().splitlines()):
        for event in slot["lora"]["events"]:
            for report in decoder.feed(bytes.fromhex(event["hex"])):
                assert isinstance(report, Report)
                # the fix of the beacon's transmission, or of the missed-beacon deadline half a
                # (2 s) slot after the beacon's reception time (LoraLink.step)
                fix_t_s = slot["t_s"] + (BEACON_TOA_S + 0.5 * 2.0 if report.missed_beacon else 0.0)
                want_ms = ((vehicle_t0_s + fix_t_s) % 86_400.0) * 1000.0
                assert abs(report.gps_time_ms - want_ms) <= 20.0, (report, want_ms)  # NMEA: 10 ms steps
                checked += 1
    assert checked >= 3
