"""Wire protocol v1: the frames the gateways emit and the companion reads, and the beacon packet.

This module is the Python reference of ``firmware/protocol/SPEC.md``; the golden vectors in
``firmware/protocol/golden_vectors.json`` are generated from it and checked against it and
against the C codec. It is pure: no I/O, no clocks.

Frame: ``A5 5A | version | type | length | payload | crc16`` (CRC-16/CCITT-FALSE over
version..payload, sent little-endian); every integer is little-endian.
"""

from __future__ import annotations

import binascii
import struct
from dataclasses import dataclass, field

SYNC = b"\xa5\x5a"
VERSION = 1
HEADER_LEN = 5  # sync(2) + version + type + length
CRC_LEN = 2
MAX_PAYLOAD = 64

TYPE_REPORT = 0x01
TYPE_RELAYED_REPORT = 0x02

FLAG_MISSED_BEACON = 0x01
FLAG_GPS_FIX_VALID = 0x02
FLAGS_KNOWN = FLAG_MISSED_BEACON | FLAG_GPS_FIX_VALID

BEACON_LEN = 8
MAC_LEN = 4
NO_MAC = bytes(MAC_LEN)

LAT_E7_MAX = 900_000_000
LON_E7_MAX = 1_800_000_000
#: one day plus a leap second, in ms (23:59:60.999 is legal in NMEA)
GPS_TIME_MS_LIMIT = 86_401_000

_REPORT = struct.Struct("<BHBhbiiiI4s")
_RELAY_TAIL = struct.Struct("<hb")
_BEACON = struct.Struct("<BH4sB")
REPORT_LEN = _REPORT.size  # 27
RELAYED_REPORT_LEN = REPORT_LEN + _RELAY_TAIL.size  # 30
PAYLOAD_LEN = {TYPE_REPORT: REPORT_LEN, TYPE_RELAYED_REPORT: RELAYED_REPORT_LEN}
REPORT_FRAME_LEN = HEADER_LEN + REPORT_LEN + CRC_LEN  # 34
RELAYED_REPORT_FRAME_LEN = HEADER_LEN + RELAYED_REPORT_LEN + CRC_LEN  # 37

# rejection reasons, shared with the C codec and the golden vectors
NO_SYNC = "no_sync"
TRUNCATED = "truncated"
UNKNOWN_VERSION = "unknown_version"
UNKNOWN_TYPE = "unknown_type"
BAD_LENGTH = "bad_length"
BAD_CRC = "bad_crc"
BAD_FIELD = "bad_field"
TRAILING_BYTES = "trailing_bytes"
BAD_CHECK = "bad_check"


class FrameError(ValueError):
    """A frame or beacon was rejected; ``reason`` is one of the reason strings above."""

    def __init__(self, reason: str, detail: str = "") -> None:
        super().__init__(f"{reason}: {detail}" if detail else reason)
        self.reason = reason


def crc16_ccitt_false(data: bytes) -> int:
    """CRC-16/CCITT-FALSE: poly 0x1021, init 0xFFFF, no reflection, no final xor."""
    return binascii.crc_hqx(data, 0xFFFF)


def crc8_beacon(data: bytes) -> int:
    """The beacon's check byte: CRC-8, poly 0x07, init 0xFF, no reflection, no final xor."""
    crc = 0xFF
    for byte in data:
        crc ^= byte
        for _ in range(8):
            crc = ((crc << 1) ^ 0x07) & 0xFF if crc & 0x80 else (crc << 1) & 0xFF
    return crc


@dataclass(frozen=True, slots=True)
class Report:
    """One slot as the flying gateway saw it (frame type 0x01, payload 27 bytes).

    When ``missed_beacon`` is set, ``rssi_dbm`` and ``snr_q`` are 0; when ``gps_fix_valid``
    is clear, ``lat_e7``, ``lon_e7`` and ``alt_mm`` are 0.
    """

    node_id: int
    seq: int
    missed_beacon: bool
    gps_fix_valid: bool
    rssi_dbm: int
    snr_q: int
    lat_e7: int
    lon_e7: int
    alt_mm: int
    gps_time_ms: int
    mac: bytes = NO_MAC

    @property
    def flags(self) -> int:
        return (FLAG_MISSED_BEACON if self.missed_beacon else 0) | (
            FLAG_GPS_FIX_VALID if self.gps_fix_valid else 0
        )

    @property
    def received(self) -> bool:
        return not self.missed_beacon

    @property
    def snr_db(self) -> float:
        return self.snr_q / 4.0

    @property
    def lat_deg(self) -> float:
        return self.lat_e7 * 1e-7

    @property
    def lon_deg(self) -> float:
        return self.lon_e7 * 1e-7

    @property
    def alt_m(self) -> float:
        return self.alt_mm * 1e-3


@dataclass(frozen=True, slots=True)
class RelayedReport:
    """A report as the ground gateway relays it (type 0x02): the report plus the GL's own link reading."""

    report: Report
    gl_rssi_dbm: int
    gl_snr_q: int

    @property
    def gl_snr_db(self) -> float:
        return self.gl_snr_q / 4.0


@dataclass(frozen=True, slots=True)
class Beacon:
    """The node's 8-byte LoRa beacon: node id, sequence, MAC (zero = none), CRC-8 check."""

    node_id: int
    seq: int
    mac: bytes = NO_MAC


Frame = Report | RelayedReport


def _frame(ftype: int, payload: bytes) -> bytes:
    body = bytes((VERSION, ftype, len(payload))) + payload
    return SYNC + body + struct.pack("<H", crc16_ccitt_false(body))


def _check_report(r: Report) -> None:
    """Raise FrameError(BAD_FIELD) if a report breaks a rule of SPEC.md section 'Field rules'."""
    if r.missed_beacon and (r.rssi_dbm or r.snr_q):
        raise FrameError(BAD_FIELD, "missed beacon with a non-zero rssi/snr")
    if not r.gps_fix_valid and (r.lat_e7 or r.lon_e7 or r.alt_mm):
        raise FrameError(BAD_FIELD, "no GPS fix but a non-zero position")
    if not -LAT_E7_MAX <= r.lat_e7 <= LAT_E7_MAX:
        raise FrameError(BAD_FIELD, f"lat_e7 {r.lat_e7} out of range")
    if not -LON_E7_MAX <= r.lon_e7 <= LON_E7_MAX:
        raise FrameError(BAD_FIELD, f"lon_e7 {r.lon_e7} out of range")
    if not 0 <= r.gps_time_ms < GPS_TIME_MS_LIMIT:
        raise FrameError(BAD_FIELD, f"gps_time_ms {r.gps_time_ms} out of range")


def _report_payload(r: Report) -> bytes:
    _check_report(r)
    if len(r.mac) != MAC_LEN:
        raise FrameError(BAD_FIELD, f"mac must be {MAC_LEN} bytes, got {len(r.mac)}")
    try:
        return _REPORT.pack(
            r.node_id, r.seq, r.flags, r.rssi_dbm, r.snr_q, r.lat_e7, r.lon_e7, r.alt_mm, r.gps_time_ms, r.mac
        )
    except struct.error as exc:
        raise FrameError(BAD_FIELD, f"report field out of its integer range: {exc}") from exc


def encode_report(r: Report) -> bytes:
    """The 34-byte REPORT frame; raises FrameError(BAD_FIELD) for a report the spec forbids."""
    return _frame(TYPE_REPORT, _report_payload(r))


def encode_relayed_report(rr: RelayedReport) -> bytes:
    """The 37-byte RELAYED_REPORT frame."""
    try:
        tail = _RELAY_TAIL.pack(rr.gl_rssi_dbm, rr.gl_snr_q)
    except struct.error as exc:
        raise FrameError(BAD_FIELD, f"gl_rssi_dbm/gl_snr_q out of range: {exc}") from exc
    return _frame(TYPE_RELAYED_REPORT, _report_payload(rr.report) + tail)


def encode_frame(frame: Frame) -> bytes:
    if isinstance(frame, RelayedReport):
        return encode_relayed_report(frame)
    return encode_report(frame)


def _parse_report(payload: bytes) -> Report:
    node_id, seq, flags, rssi, snr_q, lat, lon, alt, t_ms, mac = _REPORT.unpack_from(payload)
    if flags & ~FLAGS_KNOWN:
        raise FrameError(BAD_FIELD, f"reserved flag bits set: 0x{flags:02x}")
    r = Report(
        node_id, seq, bool(flags & FLAG_MISSED_BEACON), bool(flags & FLAG_GPS_FIX_VALID),
        rssi, snr_q, lat, lon, alt, t_ms, mac,
    )
    _check_report(r)
    return r


def _parse_payload(ftype: int, payload: bytes) -> Frame:
    report = _parse_report(payload)
    if ftype == TYPE_REPORT:
        return report
    gl_rssi, gl_snr_q = _RELAY_TAIL.unpack_from(payload, REPORT_LEN)
    return RelayedReport(report, gl_rssi, gl_snr_q)


def check_header(header: bytes) -> str | None:
    """Reason to reject a 5-byte header (sync already matched), or None if it may start a frame."""
    if header[2] != VERSION:
        return UNKNOWN_VERSION
    expected = PAYLOAD_LEN.get(header[3])
    if expected is None:
        return UNKNOWN_TYPE
    if header[4] != expected:
        return BAD_LENGTH
    return None


def decode_frame(data: bytes) -> Frame:
    """Decode exactly one frame; raise FrameError with the reason the spec gives for bad input."""
    data = bytes(data)
    if len(data) < len(SYNC) or data[:2] != SYNC:
        raise FrameError(NO_SYNC, "frame does not start with A5 5A")
    if len(data) < HEADER_LEN:
        raise FrameError(TRUNCATED, f"{len(data)} bytes, header needs {HEADER_LEN}")
    reason = check_header(data[:HEADER_LEN])
    if reason:
        raise FrameError(reason, f"header {data[:HEADER_LEN].hex()}")
    total = HEADER_LEN + data[4] + CRC_LEN
    if len(data) < total:
        raise FrameError(TRUNCATED, f"{len(data)} bytes of {total}")
    if len(data) > total:
        raise FrameError(TRAILING_BYTES, f"{len(data) - total} bytes after the frame")
    (crc,) = struct.unpack_from("<H", data, total - CRC_LEN)
    if crc != crc16_ccitt_false(data[2 : total - CRC_LEN]):
        raise FrameError(BAD_CRC, f"crc 0x{crc:04x}")
    return _parse_payload(data[3], data[HEADER_LEN : total - CRC_LEN])


def encode_beacon(b: Beacon) -> bytes:
    if len(b.mac) != MAC_LEN:
        raise FrameError(BAD_FIELD, f"beacon mac must be {MAC_LEN} bytes, got {len(b.mac)}")
    try:
        body = struct.pack("<BH4s", b.node_id, b.seq, b.mac)
    except struct.error as exc:
        raise FrameError(BAD_FIELD, f"beacon field out of range: {exc}") from exc
    return body + bytes((crc8_beacon(body),))


def decode_beacon(data: bytes) -> Beacon:
    data = bytes(data)
    if len(data) != BEACON_LEN:
        raise FrameError(BAD_LENGTH, f"beacon is {len(data)} bytes, must be {BEACON_LEN}")
    node_id, seq, mac, check = _BEACON.unpack(data)
    if check != crc8_beacon(data[:7]):
        raise FrameError(BAD_CHECK, f"check 0x{check:02x}")
    return Beacon(node_id, seq, mac)


@dataclass
class FrameDecoder:
    """Streaming decoder: ``feed(bytes) -> list[Frame]``; never raises, resynchronises on A5 5A.

    Invariant: every byte fed is, at any moment, in a delivered frame, counted in
    ``bytes_skipped``, or still buffered (``buffered``).
    """

    frames_ok: int = 0
    crc_errors: int = 0
    length_errors: int = 0
    unknown: int = 0
    field_errors: int = 0
    bytes_skipped: int = 0
    resyncs: int = 0
    _buf: bytearray = field(default_factory=bytearray, repr=False)
    _lost: bool = field(default=False, repr=False)

    @property
    def buffered(self) -> int:
        return len(self._buf)

    @property
    def errors(self) -> int:
        return self.crc_errors + self.length_errors + self.unknown + self.field_errors

    def counters(self) -> dict[str, int]:
        return {
            "frames_ok": self.frames_ok, "crc_errors": self.crc_errors,
            "length_errors": self.length_errors, "unknown": self.unknown,
            "field_errors": self.field_errors, "bytes_skipped": self.bytes_skipped,
            "resyncs": self.resyncs,
        }

    def _skip(self, n: int) -> None:
        self.bytes_skipped += n
        self._lost = True

    def _reject(self, reason: str) -> None:
        if reason == BAD_CRC:
            self.crc_errors += 1
        elif reason == BAD_LENGTH:
            self.length_errors += 1
        elif reason == BAD_FIELD:
            self.field_errors += 1
        else:
            self.unknown += 1

    def feed(self, data: bytes) -> list[Frame]:
        buf = self._buf
        buf += data
        out: list[Frame] = []
        pos = 0
        n = len(buf)
        while True:
            start = buf.find(SYNC, pos)
            if start < 0:
                # keep a trailing A5: it may be the first half of a marker split across reads
                keep = 1 if n > pos and buf[n - 1] == SYNC[0] else 0
                if n - keep > pos:
                    self._skip(n - keep - pos)
                pos = n - keep
                break
            if start > pos:
                self._skip(start - pos)
            pos = start
            if n - pos < HEADER_LEN:
                break
            if self._lost:
                self.resyncs += 1
                self._lost = False
            reason = check_header(buf[pos : pos + HEADER_LEN])
            if reason:
                self._reject(reason)
                self._skip(1)
                pos += 1
                continue
            total = HEADER_LEN + buf[pos + 4] + CRC_LEN
            if n - pos < total:
                break
            end = pos + total
            crc = buf[end - 2] | (buf[end - 1] << 8)
            if crc != binascii.crc_hqx(buf[pos + 2 : end - 2], 0xFFFF):
                self._reject(BAD_CRC)
                self._skip(1)
                pos += 1
                continue
            try:
                frame = _parse_payload(buf[pos + 3], bytes(buf[pos + HEADER_LEN : end - 2]))
            except FrameError:
                self._reject(BAD_FIELD)
                self._skip(1)
                pos += 1
                continue
            out.append(frame)
            self.frames_ok += 1
            pos = end
        del buf[:pos]
        return out
