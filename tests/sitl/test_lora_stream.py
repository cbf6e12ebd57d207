"""``sitl run`` puts the gateway's report frames on a pty that pyserial reads like /dev/ttyUSB0."""

from __future__ import annotations

import json
import math
import time

import pytest
import serial
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import command, gcs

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
        # the FL gateway's GPS fix is at NMEA resolution (1e-4 minute, 0.1 m)
        assert report.lat_e7 == pytest.approx(slot["lat_deg"] * 1e7, abs=20)
        assert report.alt_mm == pytest.approx(slot["alt_amsl_m"] * 1000, abs=100)
        if lora["beacon_received"]:
            assert report.rssi_dbm == rssi_dbm_from_registers(lora["pkt_rssi"], lora["pkt_snr"])
            # the reading scatters around the channel's mean power by shadowing and fading only
            assert abs(report.rssi_dbm - slot["mean_power_dbm"]) < 30.0
        checked += 1
    assert checked >= 6
