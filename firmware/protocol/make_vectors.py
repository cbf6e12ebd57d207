"""Regenerate ``golden_vectors.json`` from the Python codec and gateway twins.

Run from the repository root: ``.venv/bin/python firmware/protocol/make_vectors.py``
(``--check`` exits 1 if the file on disk differs from what the codec produces now).
"""

from __future__ import annotations

import argparse
import json
import struct
import sys
from dataclasses import replace
from pathlib import Path

from sitl.wire import codec
from sitl.wire.codec import Beacon, FrameDecoder, FrameError, RelayedReport, Report
from sitl.wire.gateways import (
    FlGatewayTwin,
    GlGatewayTwin,
    GpsFix,
    nmea_coordinate,
    nmea_gga,
    nmea_minutes_to_e7,
    nmea_rmc,
    rssi_dbm_from_registers,
    signed_snr,
)

OUT = Path(__file__).with_name("golden_vectors.json")


def report_fields(r: Report) -> dict:
    return {
        "node_id": r.node_id, "seq": r.seq, "flags": r.flags, "missed_beacon": r.missed_beacon,
        "gps_fix_valid": r.gps_fix_valid, "rssi_dbm": r.rssi_dbm, "snr_q": r.snr_q, "snr_db": r.snr_db,
        "lat_e7": r.lat_e7, "lon_e7": r.lon_e7, "alt_mm": r.alt_mm, "gps_time_ms": r.gps_time_ms,
        "mac_hex": r.mac.hex(),
    }


def frame_fields(f: codec.Frame) -> dict:
    if isinstance(f, RelayedReport):
        return {"type": codec.TYPE_RELAYED_REPORT, **report_fields(f.report),
                "gl_rssi_dbm": f.gl_rssi_dbm, "gl_snr_q": f.gl_snr_q, "gl_snr_db": f.gl_snr_db}
    return {"type": codec.TYPE_REPORT, **report_fields(f)}


def raw_frame(ftype: int, payload: bytes, version: int = codec.VERSION, length: int | None = None) -> bytes:
    """A frame with a correct CRC but any header, to build malformed cases."""
    body = bytes((version, ftype, len(payload) if length is None else length)) + payload
    return codec.SYNC + body + struct.pack("<H", codec.crc16_ccitt_false(body))


BASE = Report(node_id=7, seq=1234, missed_beacon=False, gps_fix_valid=True, rssi_dbm=-97, snr_q=34,
              lat_e7=473_977_420, lon_e7=85_455_940, alt_mm=735_400, gps_time_ms=45_296_780)


def valid_frames() -> list[tuple[str, codec.Frame, str]]:
    sync_lat = struct.unpack("<i", b"\xa5\x5a\x34\x12")[0]
    return [
        ("report_basic", BASE, "received beacon, GPS fix, positive SNR"),
        ("report_negative_snr", replace(BASE, rssi_dbm=-131, snr_q=-49), "SNR -12.25 dB"),
        ("report_min_rssi", replace(BASE, rssi_dbm=-196, snr_q=-128), "PktRssi 0, PktSnr -128"),
        ("report_max_rssi", replace(BASE, rssi_dbm=91, snr_q=127), "PktRssi 255, PktSnr 127"),
        ("report_missed_beacon", replace(BASE, seq=1235, missed_beacon=True, rssi_dbm=0, snr_q=0),
         "slot passed without a beacon"),
        ("report_no_fix", replace(BASE, gps_fix_valid=False, lat_e7=0, lon_e7=0, alt_mm=0, gps_time_ms=0),
         "GPS has no fix and no time yet"),
        ("report_missed_no_fix", replace(BASE, missed_beacon=True, gps_fix_valid=False, rssi_dbm=0, snr_q=0,
                                         lat_e7=0, lon_e7=0, alt_mm=0), "both flags"),
        ("report_negative_lat_lon", replace(BASE, lat_e7=-346_037_220, lon_e7=-583_815_910, alt_mm=-4_300),
         "southern and western hemisphere, altitude below MSL"),
        ("report_extremes", Report(255, 65535, False, True, -32768, -128, 900_000_000, -1_800_000_000,
                                   2_147_483_647, 86_400_999, b"\xff\xff\xff\xff"), "every field at a limit"),
        ("report_zeroes", Report(0, 0, False, True, 0, 0, 0, 0, 0, 0), "all-zero fields, fix valid"),
        ("report_with_mac", replace(BASE, mac=bytes.fromhex("deadbeef")), "MAC field copied from the beacon"),
        ("report_sync_in_payload", replace(BASE, lat_e7=sync_lat), "latitude bytes contain A5 5A"),
        ("relayed_basic", RelayedReport(BASE, -110, 22), "GL's own link at -110 dBm, 5.5 dB"),
        ("relayed_negative_snr", RelayedReport(replace(BASE, rssi_dbm=-128, snr_q=-30), -127, -41),
         "both links below the noise"),
        ("relayed_missed", RelayedReport(replace(BASE, missed_beacon=True, rssi_dbm=0, snr_q=0), -95, 40),
         "relayed missed-beacon report"),
    ]


def frame_cases() -> list[dict]:
    cases = []
    for name, frame, why in valid_frames():
        cases.append({"kind": "frame", "name": name, "hex": codec.encode_frame(frame).hex(), "valid": True,
                      "fields": frame_fields(frame), "reason": why})
    good = codec.encode_report(BASE)
    payload = good[5:-2]
    flip = bytearray(good)
    flip[-1] ^= 0x01
    flip_pl = bytearray(good)
    flip_pl[10] ^= 0x40
    bad = [
        ("bad_crc_in_crc", bytes(flip), "CRC byte flipped"),
        ("bad_crc_in_payload", bytes(flip_pl), "payload bit flipped, CRC unchanged"),
        ("bad_length_short", raw_frame(codec.TYPE_REPORT, payload[:-1]), "REPORT with a 26-byte payload"),
        ("bad_length_long", raw_frame(codec.TYPE_REPORT, payload + b"\x00"), "REPORT with a 28-byte payload"),
        ("bad_length_255", good[:4] + b"\xff" + good[5:], "length byte 255"),
        ("truncated_payload", good[:20], "frame cut after 20 bytes"),
        ("truncated_header", good[:4], "frame cut inside the header"),
        ("truncated_crc", good[:-1], "last CRC byte missing"),
        ("unknown_version_2", raw_frame(codec.TYPE_REPORT, payload, version=2), "version 2, CRC valid"),
        ("unknown_version_0", raw_frame(codec.TYPE_REPORT, payload, version=0), "version 0, CRC valid"),
        ("unknown_type_3", raw_frame(0x03, payload), "type 0x03, CRC valid"),
        ("unknown_type_0", raw_frame(0x00, payload), "type 0x00, CRC valid"),
        ("no_sync", b"\x00" + good, "one garbage byte before the marker"),
        ("no_sync_swapped", b"\x5a\xa5" + good[2:], "marker bytes swapped"),
        ("trailing_bytes", good + b"\x00", "one byte after the CRC"),
        ("bad_field_reserved_flag", raw_frame(codec.TYPE_REPORT, payload[:3] + b"\x06" + payload[4:]),
         "reserved flag bit 2 set"),
        ("bad_field_missed_with_rssi", raw_frame(codec.TYPE_REPORT, payload[:3] + b"\x03" + payload[4:]),
         "MISSED_BEACON with a non-zero RSSI"),
        ("bad_field_nofix_with_position", raw_frame(codec.TYPE_REPORT, payload[:3] + b"\x00" + payload[4:]),
         "no GPS fix with a non-zero position"),
        ("bad_field_lat_range", raw_frame(codec.TYPE_REPORT, payload[:7] + struct.pack("<i", 900_000_001)
                                          + payload[11:]), "lat_e7 900000001"),
        ("bad_field_lon_range", raw_frame(codec.TYPE_REPORT, payload[:11] + struct.pack("<i", -1_800_000_001)
                                          + payload[15:]), "lon_e7 -1800000001"),
        ("bad_field_time_range", raw_frame(codec.TYPE_REPORT, payload[:19] + struct.pack("<I", 86_401_000)
                                           + payload[23:]), "gps_time_ms 86401000"),
    ]
    for name, data, why in bad:
        try:
            codec.decode_frame(data)
        except FrameError as exc:
            reason = exc.reason
        else:
            raise SystemExit(f"make_vectors: malformed case {name} decoded")
        cases.append({"kind": "frame", "name": name, "hex": data.hex(), "valid": False, "fields": None,
                      "reason": reason, "note": why})
    return cases


def stream_cases() -> list[dict]:
    a = codec.encode_report(BASE)
    b = codec.encode_relayed_report(RelayedReport(replace(BASE, seq=1235), -101, -9))
    c = codec.encode_report(replace(BASE, seq=1236, lat_e7=struct.unpack("<i", b"\xa5\x5a\x34\x12")[0]))
    bad_crc = a[:-1] + bytes((a[-1] ^ 0xFF,))
    false_sync = bytes.fromhex("a55a01011b") + bytes(range(10))
    streams = [
        ("stream_two_back_to_back", a + b, "REPORT then RELAYED_REPORT"),
        ("stream_garbage_prefix", bytes.fromhex("00ff1234a5") + a, "5 garbage bytes, the last an A5"),
        ("stream_garbage_between", a + bytes.fromhex("deadbeef5a") + c, "garbage between two frames"),
        ("stream_bad_crc_between", a + bad_crc + c, "a frame with a bad CRC between two good ones"),
        ("stream_truncated_then_good", a[:20] + b, "cut frame, then a whole one"),
        ("stream_false_sync_in_garbage", false_sync + a, "garbage with a plausible header before a frame"),
        ("stream_double_a5", b"\xa5" + a, "A5 A5 5A: marker found one byte later"),
        ("stream_unknown_version_then_good", raw_frame(codec.TYPE_REPORT, a[5:-2], version=2) + b,
         "skipped v2 frame, then a v1 frame"),
        ("stream_sync_in_payload", c + c, "frames whose payload contains A5 5A"),
        ("stream_bad_length_then_good", raw_frame(codec.TYPE_REPORT, a[5:-3]) + a, "short REPORT, then good"),
        ("stream_garbage_only", bytes(range(0, 256, 7)), "no frame at all"),
        ("stream_trailing_a5", a + b"\xa5", "a lone A5 at the end stays buffered"),
    ]
    cases = []
    for name, data, why in streams:
        dec = FrameDecoder()
        frames = dec.feed(data)
        byte_dec = FrameDecoder()
        byte_frames = [f for i in range(len(data)) for f in byte_dec.feed(data[i : i + 1])]
        if byte_frames != frames or byte_dec.counters() != dec.counters():
            raise SystemExit(f"make_vectors: stream {name} decodes differently byte by byte")
        counters = dec.counters() | {"buffered": dec.buffered}
        cases.append({"kind": "stream", "name": name, "hex": data.hex(),
                      "valid": dec.errors == 0 and dec.bytes_skipped == 0, "fields": None,
                      "frames": [frame_fields(f) for f in frames], "counters": counters, "reason": why})
    return cases


def beacon_cases() -> list[dict]:
    cases = []
    for name, bcn in [("beacon_basic", Beacon(7, 1234)), ("beacon_zero", Beacon(0, 0)),
                      ("beacon_max", Beacon(255, 65535, b"\xff\xff\xff\xff")),
                      ("beacon_mac", Beacon(42, 513, bytes.fromhex("01020304")))]:
        cases.append({"kind": "beacon", "name": name, "hex": codec.encode_beacon(bcn).hex(), "valid": True,
                      "fields": {"node_id": bcn.node_id, "seq": bcn.seq, "mac_hex": bcn.mac.hex()},
                      "reason": "valid beacon"})
    good = codec.encode_beacon(Beacon(7, 1234))
    for name, data, reason in [("beacon_bad_check", good[:7] + bytes((good[7] ^ 1,)), codec.BAD_CHECK),
                               ("beacon_bit_flip", bytes((good[0] ^ 0x80,)) + good[1:], codec.BAD_CHECK),
                               ("beacon_short", good[:7], codec.BAD_LENGTH),
                               ("beacon_long", good + b"\x00", codec.BAD_LENGTH),
                               ("beacon_all_zero", bytes(8), codec.BAD_CHECK)]:
        cases.append({"kind": "beacon", "name": name, "hex": data.hex(), "valid": False, "fields": None,
                      "reason": reason})
    return cases


def rssi_cases() -> list[dict]:
    pairs = [(0, -128), (0, 0), (255, 127), (67, 0), (67, 40), (67, -1), (67, -2), (67, -3), (67, -5),
             (67, -6), (67, -7), (67, -48), (67, -50), (30, -80), (100, 0x80), (100, 0xFF), (100, 0x7F)]
    out = []
    for pkt_rssi, pkt_snr in pairs:
        q = signed_snr(pkt_snr)
        out.append({"kind": "rssi", "name": f"rssi_{pkt_rssi}_{pkt_snr}", "pkt_rssi": pkt_rssi,
                    "pkt_snr_reg": pkt_snr & 0xFF, "rssi_dbm": rssi_dbm_from_registers(pkt_rssi, pkt_snr),
                    "snr_q": q, "snr_db": q / 4.0})
    return out


def nmea_cases() -> list[dict]:
    out = []
    for value, is_lon, decimals in [(47.39774201, False, 5), (-34.60372200, False, 5), (8.545594, True, 5),
                                    (-179.99999999, True, 5), (0.0000004, False, 5), (12.0000083, True, 5),
                                    (47.3977420, False, 4), (89.9999999, False, 5), (-58.381591, True, 4)]:
        deg, minutes = nmea_coordinate(value, decimals)
        width = 3 if is_lon else 2
        text = f"{deg:0{width}d}{minutes // 10**decimals:02d}.{minutes % 10**decimals:0{decimals}d}"
        e7 = nmea_minutes_to_e7(deg, minutes, decimals) * (-1 if value < 0 else 1)
        hemi = ("W" if value < 0 else "E") if is_lon else ("S" if value < 0 else "N")
        out.append({"kind": "nmea_coord", "name": f"nmea_{text}_{hemi}", "text": text, "hemisphere": hemi,
                    "coord_e7": e7})
    return out


def nmea_fix_cases() -> list[dict]:
    """What the SITL's NMEA writer sends for a position, and the fix a gateway must take from it."""
    out = []
    for name, lat, lon, alt, tod, valid in [
        ("nmea_fix_zurich", 47.39774201, 8.54559400, 788.04, 45296.789, True),
        ("nmea_fix_south_west_below_msl", -34.6037220, -58.3815910, -4.26, 86399.999, True),
        ("nmea_fix_canyon_home", 31.58833333, 50.02694444, 1012.35, 3600.0, True),
        ("nmea_fix_equator_meridian", 0.0000001, -0.0000001, 0.05, 0.004, True),
        ("nmea_fix_none", 0.0, 0.0, 0.0, 7322.5, False),
    ]:
        fix = GpsFix.from_geodetic(lat, lon, alt, tod, valid=valid)
        out.append({"kind": "nmea_fix", "name": name,
                    "gga": nmea_gga(lat, lon, alt, tod, valid).decode("ascii"),
                    "rmc": nmea_rmc(lat, lon, tod, valid=valid).decode("ascii"),
                    "fix": {"valid": fix.valid, "lat_e7": fix.lat_e7, "lon_e7": fix.lon_e7,
                            "alt_mm": fix.alt_mm, "gps_time_ms": fix.gps_time_ms},
                    "reason": "GGA gives position, altitude and time; RMC the same time and position"})
    return out


def gateway_cases() -> list[dict]:
    fix = GpsFix.from_geodetic(47.39774201, 8.54559400, 788.04, 45296.789)
    fix2 = GpsFix.from_geodetic(47.39810000, 8.54560000, 788.0, 45298.789)
    fl = FlGatewayTwin()
    bcn = [codec.encode_beacon(Beacon(7, s)) for s in (100, 101, 104)]
    events = [
        {"event": "slot_timeout", "fix": fix},
        {"event": "beacon", "packet": bcn[0], "pkt_rssi": 60, "pkt_snr": 0xF6, "fix": fix},
        {"event": "beacon", "packet": bcn[1], "pkt_rssi": 75, "pkt_snr": 28, "fix": fix2},
        {"event": "beacon", "packet": bcn[1][:7] + b"\x00", "pkt_rssi": 75, "pkt_snr": 28, "fix": fix2},
        {"event": "slot_timeout", "fix": fix2},
        {"event": "slot_timeout", "fix": GpsFix(False, gps_time_ms=45300000)},
        {"event": "beacon", "packet": bcn[2], "pkt_rssi": 40, "pkt_snr": 0x80, "fix": GpsFix(False)},
    ]
    fl_out = []
    for ev in events:
        f = ev["fix"]
        if ev["event"] == "beacon":
            frame = fl.on_beacon(ev["packet"], ev["pkt_rssi"], ev["pkt_snr"], f)
        else:
            frame = fl.on_slot_timeout(f)
        item = {"event": ev["event"], "fix": {"valid": f.valid, "lat_e7": f.lat_e7, "lon_e7": f.lon_e7,
                                              "alt_mm": f.alt_mm, "gps_time_ms": f.gps_time_ms}}
        if ev["event"] == "beacon":
            item |= {"packet_hex": ev["packet"].hex(), "pkt_rssi": ev["pkt_rssi"], "pkt_snr_reg": ev["pkt_snr"]}
        item["out_hex"] = frame.hex() if frame else None
        fl_out.append(item)
    gl = GlGatewayTwin()
    rep = bytes.fromhex(fl_out[1]["out_hex"])
    gl_in = [(rep, 50, 0xE0), (bytes.fromhex(fl_out[4]["out_hex"]), 90, 30), (rep[:-1] + b"\x00", 50, 0),
             (codec.encode_relayed_report(RelayedReport(BASE, -90, 0)), 50, 0), (bcn[0], 50, 0)]
    gl_out = []
    for packet, pr, ps in gl_in:
        frame = gl.on_packet(packet, pr, ps)
        gl_out.append({"packet_hex": packet.hex(), "pkt_rssi": pr, "pkt_snr_reg": ps,
                       "out_hex": frame.hex() if frame else None})
    return [{"kind": "flgw_sequence", "name": "flgw_beacons_and_timeouts", "events": fl_out,
             "reason": "fresh FL gateway fed these events in order"},
            {"kind": "glgw_sequence", "name": "glgw_relay", "events": gl_out,
             "reason": "fresh GL gateway fed these LoRa packets in order"}]


def build() -> dict:
    return {
        "spec": "firmware/protocol/SPEC.md", "version": codec.VERSION,
        "generated_by": "firmware/protocol/make_vectors.py",
        "cases": frame_cases() + stream_cases() + beacon_cases() + rssi_cases() + nmea_cases() + nmea_fix_cases()
                 + gateway_cases(),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--check", action="store_true", help="fail if the file on disk is out of date")
    args = parser.parse_args(argv)
    text = json.dumps(build(), indent=1) + "\n"
    if args.check:
        current = OUT.read_text() if OUT.exists() else ""
        if current != text:
            sys.stderr.write(f"{OUT} is out of date; run make_vectors.py\n")
            return 1
        return 0
    OUT.write_text(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
