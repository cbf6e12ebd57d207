"""Gateway twins: register conversion, GPS quantisation, and the FL/GL state machines."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.wire import codec
from sitl.wire.codec import Beacon, RelayedReport, Report
from sitl.wire.gateways import (
    FlGatewayTwin,
    GlGatewayTwin,
    GpsFix,
    nmea_gga,
    nmea_rmc,
    registers_from_rssi_snr,
    rssi_dbm_from_registers,
    signed_snr,
)
from sitl.world import lora


def test_rssi_conversion_is_exactly_invertible_and_within_half_db_of_the_chip_formula() -> None:
    pkt_rssi, pkt_snr = np.meshgrid(np.arange(256), np.arange(-128, 128))
    exact_rssi, _ = lora.sx1278_rssi_snr(pkt_rssi, pkt_snr)
    for pr, ps, exact in zip(pkt_rssi.ravel(), pkt_snr.ravel(), exact_rssi.ravel(), strict=True):
        rssi = rssi_dbm_from_registers(int(pr), int(ps))
        assert abs(rssi - exact) <= 0.5
        assert registers_from_rssi_snr(rssi, int(ps)) == (int(pr), int(ps))
    assert rssi_dbm_from_registers(0, -128) == -196 and rssi_dbm_from_registers(255, 127) == 91


def test_register_inputs_are_checked() -> None:
    assert signed_snr(0xF6) == -10 and signed_snr(-10) == -10 and signed_snr(127) == 127
    with pytest.raises(ValueError, match="PktSnrValue"):
        signed_snr(256)
    with pytest.raises(ValueError, match="PktRssiValue"):
        rssi_dbm_from_registers(-1, 0)


def test_gps_fix_quantisation_error_is_bounded() -> None:
    rng = np.random.default_rng(0)
    for lat, lon, alt, tod in zip(rng.uniform(-90, 90, 500), rng.uniform(-180, 180, 500),
                                  rng.uniform(-400, 8000, 500), rng.uniform(0, 86400, 500), strict=True):
        fix = GpsFix.from_geodetic(lat, lon, alt, tod)
        assert abs(fix.lat_e7 * 1e-7 - lat) < 1.6e-7 and abs(fix.lon_e7 * 1e-7 - lon) < 1.6e-7
        assert abs(fix.alt_mm * 1e-3 - alt) <= 0.05 + 1e-9
        assert 0 <= tod - fix.gps_time_ms * 1e-3 < 0.0100001
    none = GpsFix.from_geodetic(10.0, 20.0, 30.0, 40.0, valid=False)
    assert (none.valid, none.lat_e7, none.lon_e7, none.alt_mm, none.gps_time_ms) == (False, 0, 0, 0, 40_000)
    assert b",0,00," in nmea_gga(10.0, 20.0, 30.0, 40.0, valid=False)


def test_fl_twin_reports_beacons_then_missed_slots_with_expected_seq() -> None:
    fl = FlGatewayTwin()
    fix = GpsFix(True, 1, 2, 3, 4)
    assert fl.on_slot_timeout(fix) is None  # nothing heard yet
    frame = fl.on_beacon(codec.encode_beacon(Beacon(5, 65535, b"\x01\x02\x03\x04")), 90, -22, fix)
    r = codec.decode_frame(frame)
    assert (r.node_id, r.seq, r.missed_beacon, r.snr_q, r.mac) == (5, 65535, False, -22, b"\x01\x02\x03\x04")
    assert r.rssi_dbm == -164 + 90 - 5
    missed = [codec.decode_frame(fl.on_slot_timeout(GpsFix(False))) for _ in range(2)]
    assert [m.seq for m in missed] == [0, 1]  # wraps
    assert all(m.missed_beacon and not m.gps_fix_valid and m.mac == codec.NO_MAC for m in missed)
    assert fl.on_beacon(b"\x00" * 8, 90, 0, fix) is None and fl.bad_packets == 1


def test_gl_twin_relays_only_whole_valid_reports() -> None:
    gl = GlGatewayTwin()
    report = Report(1, 2, False, True, -120, -40, 10, 20, 30, 40)
    out = codec.decode_frame(gl.on_packet(codec.encode_report(report), 100, 0xF0))
    assert out == RelayedReport(report, -164 + 100 - 4, -16)
    frame = codec.encode_report(report)
    for bad in (frame + b"\x00", frame[:-1], b"\x00" + frame,
                codec.encode_relayed_report(RelayedReport(report, -1, 1))):
        assert gl.on_packet(bad, 100, 0) is None
    assert gl.bad_packets == 4


@pytest.mark.parametrize(
    "course_deg, field",
    [(0.0, "0.0"), (359.94, "359.9"), (359.96, "0.0"), (-0.04, "0.0"), (-0.06, "359.9"), (720.0, "0.0"),
     (90.04, "90.0")],
)
def test_rmc_course_is_within_0_and_359_9(course_deg, field) -> None:
    """NMEA 0183's course over ground is 0.0 .. 359.9: a course that rounds to 360.0 prints 0.0."""
    sentence = nmea_rmc(31.5, 50.0, 36_000.0, course_deg=course_deg).decode("ascii")
    assert sentence.split(",")[8] == field
