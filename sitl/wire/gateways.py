"""Python twins of the flying (FL) and ground (GL) gateway firmware.

Given the same inputs as the firmware (a received LoRa packet, the SX1278's PktRssiValue and
PktSnrValue registers, the latest GPS fix), the twins return the same frame bytes the C
firmware sends; every rounding rule is in ``firmware/protocol/SPEC.md``. Pure: no I/O.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass

from sitl.wire.codec import (
    NO_MAC,
    TYPE_REPORT,
    FrameError,
    RelayedReport,
    Report,
    decode_beacon,
    decode_frame,
    encode_relayed_report,
    encode_report,
)

log = logging.getLogger(__name__)

RSSI_OFFSET_LF_DBM = -164
#: NMEA minutes are written and parsed with this many decimals (SPEC.md, "GPS fix")
NMEA_MINUTE_DECIMALS = 5


def signed_snr(pkt_snr: int) -> int:
    """PktSnrValue as the signed int8 it is; accepts the raw register byte (0..255) or -128..127."""
    if not -128 <= pkt_snr <= 255:
        raise ValueError(f"PktSnrValue must be a byte (-128..255), got {pkt_snr}")
    return pkt_snr - 256 if pkt_snr > 127 else pkt_snr


def snr_round_db(snr_q: int) -> int:
    """SNR rounded to whole dB, halves up: floor((q + 2) / 4) (C: ``(q + 2) >> 2``, arithmetic)."""
    return (snr_q + 2) >> 2


def rssi_dbm_from_registers(pkt_rssi: int, pkt_snr: int) -> int:
    """Packet RSSI in whole dBm, 433 MHz (LF) port: -164 + PktRssi, plus round(SNR) when SNR < 0."""
    if not 0 <= pkt_rssi <= 255:
        raise ValueError(f"PktRssiValue must be 0..255, got {pkt_rssi}")
    snr_q = signed_snr(pkt_snr)
    rssi = RSSI_OFFSET_LF_DBM + pkt_rssi
    if snr_q < 0:
        rssi += snr_round_db(snr_q)
    return rssi


def registers_from_rssi_snr(rssi_dbm: int, snr_q: int) -> tuple[int, int]:
    """Exact inverse of ``rssi_dbm_from_registers``: (PktRssiValue, signed PktSnrValue), clipped."""
    snr_q = max(-128, min(127, int(snr_q)))
    pkt_rssi = int(rssi_dbm) - RSSI_OFFSET_LF_DBM - (snr_round_db(snr_q) if snr_q < 0 else 0)
    return max(0, min(255, pkt_rssi)), snr_q


def _round_half_away(x: float) -> int:
    return int(math.floor(abs(x) + 0.5)) * (1 if x >= 0 else -1)


def nmea_minutes_to_e7(degrees: int, minutes_scaled: int, decimals: int = NMEA_MINUTE_DECIMALS) -> int:
    """|coordinate| in 1e-7 deg from NMEA's whole degrees and minutes*10^decimals, halves up."""
    if not 0 <= decimals <= 7:
        raise ValueError(f"NMEA minute decimals must be 0..7, got {decimals}")
    return degrees * 10_000_000 + (minutes_scaled * 10 ** (7 - decimals) + 30) // 60


def nmea_coordinate(value_deg: float, decimals: int = NMEA_MINUTE_DECIMALS) -> tuple[int, int]:
    """(whole degrees, minutes * 10^decimals) of |value_deg|, as the SITL's NMEA writer prints them."""
    scale = 60 * 10**decimals
    total = _round_half_away(abs(value_deg) * scale)
    return total // scale, total % scale


@dataclass(frozen=True, slots=True)
class GpsFix:
    """The gateway's latest GPS fix in wire units. ``gps_time_ms``: UTC ms since midnight."""

    valid: bool
    lat_e7: int = 0
    lon_e7: int = 0
    alt_mm: int = 0
    gps_time_ms: int = 0

    @classmethod
    def from_geodetic(
        cls, lat_deg: float, lon_deg: float, alt_m: float, utc_time_of_day_s: float, valid: bool = True
    ) -> GpsFix:
        """Quantise a position exactly as an NMEA sentence (5-decimal minutes, 0.1 m, 0.01 s) carries it."""
        t_ms = (int(math.floor(utc_time_of_day_s * 100.0 + 1e-6)) % 8_640_000) * 10
        if not valid:
            return cls(False, 0, 0, 0, t_ms)
        lat_d, lat_m = nmea_coordinate(lat_deg)
        lon_d, lon_m = nmea_coordinate(lon_deg)
        lat_e7 = nmea_minutes_to_e7(lat_d, lat_m) * (-1 if lat_deg < 0 else 1)
        lon_e7 = nmea_minutes_to_e7(lon_d, lon_m) * (-1 if lon_deg < 0 else 1)
        return cls(True, lat_e7, lon_e7, _round_half_away(alt_m * 10.0) * 100, t_ms)


NO_FIX = GpsFix(False)


def nmea_checksum(body: str) -> str:
    """Two hex digits: XOR of the characters between '$' and '*'."""
    x = 0
    for ch in body.encode("ascii"):
        x ^= ch
    return f"{x:02X}"


def _nmea_time(utc_time_of_day_s: float) -> str:
    cs = int(math.floor(utc_time_of_day_s * 100.0 + 1e-6)) % 8_640_000
    s, frac = divmod(cs, 100)
    return f"{s // 3600:02d}{s // 60 % 60:02d}{s % 60:02d}.{frac:02d}"


def _nmea_coord(value_deg: float, is_lon: bool) -> str:
    deg, minutes = nmea_coordinate(value_deg)
    scale = 10**NMEA_MINUTE_DECIMALS
    hemi = ("W" if value_deg < 0 else "E") if is_lon else ("S" if value_deg < 0 else "N")
    width = 3 if is_lon else 2
    return f"{deg:0{width}d}{minutes // scale:02d}.{minutes % scale:0{NMEA_MINUTE_DECIMALS}d},{hemi}"


def nmea_gga(lat_deg: float, lon_deg: float, alt_m: float, utc_time_of_day_s: float, valid: bool = True,
             satellites: int = 10, hdop: float = 0.9) -> bytes:
    """One ``$GPGGA`` sentence carrying exactly the digits ``GpsFix.from_geodetic`` quantises to."""
    if valid:
        alt_dm = _round_half_away(alt_m * 10.0)
        alt = f"{'-' if alt_dm < 0 else ''}{abs(alt_dm) // 10}.{abs(alt_dm) % 10}"
        fields = [_nmea_coord(lat_deg, False), _nmea_coord(lon_deg, True), "1", f"{satellites:02d}",
                  f"{hdop:.1f}", alt, "M", "0.0", "M", "", ""]
    else:
        fields = [",", ",", "0", "00", "99.9", "", "M", "", "M", "", ""]
    body = ",".join(["GPGGA", _nmea_time(utc_time_of_day_s), *fields])
    return f"${body}*{nmea_checksum(body)}\r\n".encode("ascii")


def nmea_rmc(lat_deg: float, lon_deg: float, utc_time_of_day_s: float, ddmmyy: str = "141226",
             valid: bool = True, speed_kn: float = 0.0, course_deg: float = 0.0) -> bytes:
    """One ``$GPRMC`` sentence with the same time and position digits as ``nmea_gga``.

    The course is rounded to 0.1 deg before it is wrapped, so it stays in NMEA's 0.0 .. 359.9.
    """
    if valid:
        fields = ["A", _nmea_coord(lat_deg, False), _nmea_coord(lon_deg, True), f"{speed_kn:.1f}",
                  f"{round(course_deg, 1) % 360.0:.1f}", ddmmyy, "", "", "A"]
    else:
        fields = ["V", ",", ",", "", "", ddmmyy, "", "", "N"]
    body = ",".join(["GPRMC", _nmea_time(utc_time_of_day_s), *fields])
    return f"${body}*{nmea_checksum(body)}\r\n".encode("ascii")


class FlGatewayTwin:
    """The flying gateway: a beacon in, a REPORT frame out (sent on UART and over LoRa alike).

    ``on_beacon`` for each packet the radio delivers; ``on_slot_timeout`` each time the
    firmware's missed-beacon deadline passes (1.5 slots after the last good beacon, then
    every slot), which yields a MISSED_BEACON report once a first beacon has been heard.
    """

    def __init__(self) -> None:
        self.node_id: int | None = None
        self.last_seq: int | None = None
        self.missed_in_row = 0
        self.bad_packets = 0

    def on_beacon(self, packet: bytes, pkt_rssi: int, pkt_snr: int, fix: GpsFix) -> bytes | None:
        try:
            beacon = decode_beacon(packet)
        except FrameError as exc:
            self.bad_packets += 1
            log.debug("FL twin dropped a LoRa packet: %s", exc)
            return None
        self.node_id, self.last_seq, self.missed_in_row = beacon.node_id, beacon.seq, 0
        report = Report(
            node_id=beacon.node_id, seq=beacon.seq, missed_beacon=False, gps_fix_valid=fix.valid,
            rssi_dbm=rssi_dbm_from_registers(pkt_rssi, pkt_snr), snr_q=signed_snr(pkt_snr),
            lat_e7=fix.lat_e7 if fix.valid else 0, lon_e7=fix.lon_e7 if fix.valid else 0,
            alt_mm=fix.alt_mm if fix.valid else 0, gps_time_ms=fix.gps_time_ms, mac=beacon.mac,
        )
        return encode_report(report)

    def on_slot_timeout(self, fix: GpsFix) -> bytes | None:
        if self.last_seq is None or self.node_id is None:
            return None
        self.missed_in_row += 1
        report = Report(
            node_id=self.node_id, seq=(self.last_seq + self.missed_in_row) & 0xFFFF, missed_beacon=True,
            gps_fix_valid=fix.valid, rssi_dbm=0, snr_q=0,
            lat_e7=fix.lat_e7 if fix.valid else 0, lon_e7=fix.lon_e7 if fix.valid else 0,
            alt_mm=fix.alt_mm if fix.valid else 0, gps_time_ms=fix.gps_time_ms, mac=NO_MAC,
        )
        return encode_report(report)


class GlGatewayTwin:
    """The ground gateway: a REPORT frame received over LoRa in, a RELAYED_REPORT frame out on USB."""

    def __init__(self) -> None:
        self.bad_packets = 0

    def on_packet(self, packet: bytes, pkt_rssi: int, pkt_snr: int) -> bytes | None:
        try:
            frame = decode_frame(packet)
        except FrameError as exc:
            self.bad_packets += 1
            log.debug("GL twin dropped a LoRa packet: %s", exc)
            return None
        if not isinstance(frame, Report) or packet[3] != TYPE_REPORT:
            self.bad_packets += 1
            return None
        relayed = RelayedReport(frame, rssi_dbm_from_registers(pkt_rssi, pkt_snr), signed_snr(pkt_snr))
        return encode_relayed_report(relayed)
