"""The Python codec and gateway twins against firmware/protocol/golden_vectors.json."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

from sitl.wire import codec
from sitl.wire.codec import FrameDecoder, FrameError, RelayedReport, Report
from sitl.wire.gateways import (
    FlGatewayTwin,
    GlGatewayTwin,
    GpsFix,
    nmea_minutes_to_e7,
    rssi_dbm_from_registers,
)

ROOT = Path(__file__).resolve().parents[2]
VECTORS = ROOT / "firmware" / "protocol" / "golden_vectors.json"
CASES = json.loads(VECTORS.read_text())["cases"]


def by_kind(kind: str) -> list[dict]:
    return [c for c in CASES if c["kind"] == kind]


def fields_to_frame(f: dict) -> codec.Frame:
    report = Report(
        node_id=f["node_id"], seq=f["seq"], missed_beacon=f["missed_beacon"], gps_fix_valid=f["gps_fix_valid"],
        rssi_dbm=f["rssi_dbm"], snr_q=f["snr_q"], lat_e7=f["lat_e7"], lon_e7=f["lon_e7"], alt_mm=f["alt_mm"],
        gps_time_ms=f["gps_time_ms"], mac=bytes.fromhex(f["mac_hex"]),
    )
    if f["type"] == codec.TYPE_RELAYED_REPORT:
        return RelayedReport(report, f["gl_rssi_dbm"], f["gl_snr_q"])
    return report


def frame_to_fields(frame: codec.Frame) -> dict:
    r = frame.report if isinstance(frame, RelayedReport) else frame
    out = {
        "type": codec.TYPE_RELAYED_REPORT if isinstance(frame, RelayedReport) else codec.TYPE_REPORT,
        "node_id": r.node_id, "seq": r.seq, "flags": r.flags, "missed_beacon": r.missed_beacon,
        "gps_fix_valid": r.gps_fix_valid, "rssi_dbm": r.rssi_dbm, "snr_q": r.snr_q, "snr_db": r.snr_db,
        "lat_e7": r.lat_e7, "lon_e7": r.lon_e7, "alt_mm": r.alt_mm, "gps_time_ms": r.gps_time_ms,
        "mac_hex": r.mac.hex(),
    }
    if isinstance(frame, RelayedReport):
        out |= {"gl_rssi_dbm": frame.gl_rssi_dbm, "gl_snr_q": frame.gl_snr_q, "gl_snr_db": frame.gl_snr_db}
    return out


def test_vector_file_covers_every_kind_and_reason() -> None:
    kinds = {c["kind"] for c in CASES}
    assert kinds >= {"frame", "stream", "beacon", "rssi", "nmea_coord", "flgw_sequence", "glgw_sequence"}
    reasons = {c["reason"] for c in by_kind("frame") if not c["valid"]}
    assert reasons == {codec.BAD_CRC, codec.BAD_LENGTH, codec.TRUNCATED, codec.UNKNOWN_VERSION,
                       codec.UNKNOWN_TYPE, codec.NO_SYNC, codec.TRAILING_BYTES, codec.BAD_FIELD}
    types = {c["fields"]["type"] for c in by_kind("frame") if c["valid"]}
    assert types == {codec.TYPE_REPORT, codec.TYPE_RELAYED_REPORT}


def test_vector_file_is_current() -> None:
    script = ROOT / "firmware" / "protocol" / "make_vectors.py"
    proc = subprocess.run([sys.executable, str(script), "--check"], cwd=ROOT, capture_output=True, text=True,
                          timeout=60)
    assert proc.returncode == 0, proc.stderr


@pytest.mark.parametrize("case", by_kind("frame"), ids=lambda c: c["name"])
def test_frame_vector(case: dict) -> None:
    data = bytes.fromhex(case["hex"])
    if case["valid"]:
        frame = codec.decode_frame(data)
        assert frame_to_fields(frame) == case["fields"]
        assert codec.encode_frame(fields_to_frame(case["fields"])) == data
    else:
        with pytest.raises(FrameError) as err:
            codec.decode_frame(data)
        assert err.value.reason == case["reason"]


@pytest.mark.parametrize("case", by_kind("frame"), ids=lambda c: c["name"])
def test_stream_decoder_resyncs_after_each_frame_vector(case: dict) -> None:
    """Any vector, good or bad, followed by a good frame: the good frame always comes through."""
    data = bytes.fromhex(case["hex"])
    good = codec.encode_report(Report(3, 9, False, True, -120, -12, 1, 2, 3, 4))
    dec = FrameDecoder()
    frames = dec.feed(data + good)
    assert frames[-1] == codec.decode_frame(good)
    if case["valid"]:
        assert dec.frames_ok == 2 and dec.errors == 0
    elif case["reason"] in (codec.NO_SYNC, codec.TRAILING_BYTES):
        # alone these are not one frame; in a stream the whole frame inside them is delivered
        assert dec.frames_ok >= 1 and dec.bytes_skipped >= 1
    else:
        assert dec.frames_ok == 1 and dec.errors >= 1 and dec.resyncs >= 1
    assert dec.bytes_skipped + sum(len(codec.encode_frame(f)) for f in frames) == len(data) + len(good)


@pytest.mark.parametrize("case", by_kind("stream"), ids=lambda c: c["name"])
def test_stream_vector(case: dict) -> None:
    data = bytes.fromhex(case["hex"])
    for chunk in (len(data) or 1, 1, 7):
        dec = FrameDecoder()
        frames = [f for i in range(0, len(data), chunk) for f in dec.feed(data[i : i + chunk])]
        assert [frame_to_fields(f) for f in frames] == case["frames"]
        assert dec.counters() | {"buffered": dec.buffered} == case["counters"]


@pytest.mark.parametrize("case", by_kind("beacon"), ids=lambda c: c["name"])
def test_beacon_vector(case: dict) -> None:
    data = bytes.fromhex(case["hex"])
    if case["valid"]:
        b = codec.decode_beacon(data)
        assert {"node_id": b.node_id, "seq": b.seq, "mac_hex": b.mac.hex()} == case["fields"]
        assert codec.encode_beacon(b) == data
    else:
        with pytest.raises(FrameError) as err:
            codec.decode_beacon(data)
        assert err.value.reason == case["reason"]


@pytest.mark.parametrize("case", by_kind("rssi"), ids=lambda c: c["name"])
def test_rssi_vector(case: dict) -> None:
    assert rssi_dbm_from_registers(case["pkt_rssi"], case["pkt_snr_reg"]) == case["rssi_dbm"]


@pytest.mark.parametrize("case", by_kind("nmea_coord"), ids=lambda c: c["name"])
def test_nmea_vector(case: dict) -> None:
    whole, frac = case["text"].split(".")
    deg, minutes = int(whole[:-2]), int(whole[-2:] + frac)
    e7 = nmea_minutes_to_e7(deg, minutes, len(frac))
    assert (-e7 if case["hemisphere"] in "SW" else e7) == case["coord_e7"]


def test_flgw_sequence_vector() -> None:
    (case,) = by_kind("flgw_sequence")
    fl = FlGatewayTwin()
    for ev in case["events"]:
        fix = GpsFix(**ev["fix"])
        if ev["event"] == "beacon":
            out = fl.on_beacon(bytes.fromhex(ev["packet_hex"]), ev["pkt_rssi"], ev["pkt_snr_reg"], fix)
        else:
            out = fl.on_slot_timeout(fix)
        assert (out.hex() if out else None) == ev["out_hex"]
    assert sum(ev["out_hex"] is None for ev in case["events"]) == 2


def test_glgw_sequence_vector() -> None:
    (case,) = by_kind("glgw_sequence")
    gl = GlGatewayTwin()
    for ev in case["events"]:
        out = gl.on_packet(bytes.fromhex(ev["packet_hex"]), ev["pkt_rssi"], ev["pkt_snr_reg"])
        assert (out.hex() if out else None) == ev["out_hex"]
    assert gl.bad_packets == sum(ev["out_hex"] is None for ev in case["events"])


def _parse_gga(sentence: str) -> dict:
    """A small independent GGA reader (checksum, fields) to cross-check the writer and the fix."""
    body, cs = sentence.strip()[1:].split("*")
    x = 0
    for ch in body.encode():
        x ^= ch
    assert f"{x:02X}" == cs
    f = body.split(",")
    assert f[0] == "GPGGA" and len(f) == 15
    hhmmss, frac = f[1].split(".")
    t_ms = ((int(hhmmss[:2]) * 60 + int(hhmmss[2:4])) * 60 + int(hhmmss[4:6])) * 1000 + int(frac.ljust(3, "0"))
    if f[6] == "0":
        return {"valid": False, "lat_e7": 0, "lon_e7": 0, "alt_mm": 0, "gps_time_ms": t_ms}

    def coord(text: str, hemi: str) -> int:
        whole, dec = text.split(".")
        e7 = nmea_minutes_to_e7(int(whole[:-2]), int(whole[-2:] + dec), len(dec))
        return -e7 if hemi in "SW" else e7

    alt_int, alt_dec = f[9].split(".")
    alt_mm = int(alt_int.lstrip("-") or 0) * 1000 + int(alt_dec.ljust(3, "0"))
    return {"valid": True, "lat_e7": coord(f[2], f[3]), "lon_e7": coord(f[4], f[5]),
            "alt_mm": -alt_mm if f[9].startswith("-") else alt_mm, "gps_time_ms": t_ms}


@pytest.mark.parametrize("case", by_kind("nmea_fix"), ids=lambda c: c["name"])
def test_nmea_fix_vector(case: dict) -> None:
    assert _parse_gga(case["gga"]) == case["fix"]
    rmc = case["rmc"].split(",")
    gga = case["gga"].split(",")
    assert rmc[1] == gga[1] and rmc[3:7] == gga[2:6]
