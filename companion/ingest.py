"""LoRa report ingest: a pyserial reader thread, the wire decoder, and per-slot gathering.

The reader never dies of bad input: garbage, partial frames and bad CRCs are counted by the
decoder and skipped; a missing or unplugged port is logged with its path and retried. Readings
reach the asyncio side through a thread-safe callback.
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import serial

log = logging.getLogger(__name__)


DUPLICATE_WINDOW_S = 10.0
"""a report whose (node, seq) came within this many wall seconds before is a duplicate (a frame
relayed twice). A key older than that is a new report: the beacon's seq starts at 0 again when
the node reboots, and a history of keys alone had dropped that many real beacons (up to 256
slots, 8.5 minutes) as duplicates"""
RSSI_RANGE_DBM = (-170.0, 0.0)
"""packet RSSI a real report can carry, dBm: the wire's int16 (and the SX1278 registers' -196 .. +91,
firmware/protocol/SPEC.md section 3) hold values no receiver reads: below the thermal floor less
the demodulation limit, or above the receiver's saturation. A CRC-valid frame outside it is a
CRC false positive (garbage on a noisy UART) and is dropped"""
SNR_RANGE_DB = (-32.0, 32.0)
"""packet SNR range, dB: the SX1278's PktSnrValue register, int8 in 0.25 dB (SPEC.md section 2)"""


def plausible(reading: Reading) -> bool:
    """Whether a heard report's RSSI and SNR are finite and in range (a missed beacon has none)."""
    if not reading.received:
        return True
    return (math.isfinite(reading.rssi_dbm) and RSSI_RANGE_DBM[0] <= reading.rssi_dbm <= RSSI_RANGE_DBM[1]
            and math.isfinite(reading.snr_db) and SNR_RANGE_DB[0] <= reading.snr_db <= SNR_RANGE_DB[1])


def prx_dbm(rssi_dbm: float, snr_db: float) -> float:
    """Received signal power from an SX1278 report: P_rx = RSSI - 10 log10(1 + 10^(-SNR/10))."""
    return rssi_dbm - 10.0 * math.log10(1.0 + 10.0 ** (-snr_db / 10.0))


@dataclass(frozen=True)
class Reading:
    """One decoded report frame, as the companion received it."""

    t_wall_s: float
    """monotonic wall time of arrival (for latency measurements only)"""
    node_id: int
    seq: int
    received: bool
    """the gateway heard the beacon (false: a report of a missed beacon)"""
    rssi_dbm: float
    snr_db: float
    prx_dbm: float
    raw_hex: str
    gw_lat_deg: float = math.nan
    gw_lon_deg: float = math.nan


def reading_from_frame(frame: Any, t_wall_s: float) -> Reading:
    """Turn a decoded wire frame (Report or RelayedReport of sitl.wire.codec) into a Reading."""
    from sitl.wire import codec

    report = frame.report if isinstance(frame, codec.RelayedReport) else frame
    received = bool(report.received)
    rssi = float(report.rssi_dbm) if received else math.nan
    snr = float(report.snr_db) if received else math.nan
    return Reading(
        t_wall_s=t_wall_s,
        node_id=int(report.node_id),
        seq=int(report.seq),
        received=received,
        rssi_dbm=rssi,
        snr_db=snr,
        prx_dbm=prx_dbm(rssi, snr) if received else math.nan,
        raw_hex=codec.encode_frame(frame).hex(),
        gw_lat_deg=report.lat_deg if report.gps_fix_valid else math.nan,
        gw_lon_deg=report.lon_deg if report.gps_fix_valid else math.nan,
    )


@dataclass
class IngestCounters:
    """Counters of the serial stream (the record's summary carries them)."""

    bytes_in: int = 0
    frames: int = 0
    duplicates: int = 0
    open_failures: int = 0
    read_errors: int = 0
    field_errors: int = 0
    """CRC-valid frames dropped for an RSSI or SNR out of range (``plausible``)"""
    decoder: dict[str, int] = field(default_factory=dict)
    """the wire decoder's own counters (bad CRC, bad length, resyncs, ...)"""

    def as_dict(self) -> dict[str, Any]:
        return {"bytes_in": self.bytes_in, "frames": self.frames, "duplicates": self.duplicates, "open_failures": self.open_failures,
                "read_errors": self.read_errors, "field_errors": self.field_errors, **{f"decoder_{k}": v for k, v in self.decoder.items()}}


class SerialIngest:
    """Reads the gateway port in a thread and hands each new report to ``on_reading``.

    Duplicates (same node id and sequence number) are dropped here. ``on_reading`` is called on
    the reader thread; pass ``loop.call_soon_threadsafe``-wrapped callables from asyncio.
    """

    def __init__(self, port: str, baud: int, on_reading: Callable[[Reading], None],
                 retry_s: float = 1.0, read_timeout_s: float = 0.02) -> None:
        from sitl.wire.codec import FrameDecoder

        self.port = port
        self.baud = baud
        self.on_reading = on_reading
        self.retry_s = retry_s
        self.read_timeout_s = read_timeout_s
        self.decoder = FrameDecoder()
        self.counters = IngestCounters()
        self.connected = threading.Event()
        self._seen: deque[tuple[float, tuple[int, int]]] = deque()
        """(wall time, key) of the reports taken, oldest first, within DUPLICATE_WINDOW_S"""
        self._seen_at: dict[tuple[int, int], float] = {}
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"lora-ingest {port}", daemon=True)
        self._lock = threading.Lock()

    def start(self) -> None:
        self._thread.start()

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        self._thread.join(timeout_s)

    def snapshot(self) -> dict[str, Any]:
        with self._lock:
            self.counters.decoder = dict(self.decoder.counters())
            return self.counters.as_dict()

    def _open(self) -> serial.Serial | None:
        try:
            ser = serial.Serial(self.port, self.baud, timeout=self.read_timeout_s)
        except (serial.SerialException, OSError, ValueError) as exc:
            # ValueError: pyserial refuses a setting (a baud rate it cannot set); counted and
            # retried like a missing port, so that the reader never dies of it
            self.counters.open_failures += 1
            if self.counters.open_failures == 1 or self.counters.open_failures % 30 == 0:
                log.error("LoRa port %s cannot be opened at %d baud (%s); retrying every %.1f s",
                          self.port, self.baud, exc, self.retry_s)
            return None
        log.info("LoRa port %s open at %d baud", self.port, self.baud)
        self.connected.set()
        return ser

    def feed(self, data: bytes, t_wall_s: float) -> list[Reading]:
        """Decode bytes; returns (and delivers) the new, non-duplicate report readings."""
        with self._lock:
            self.counters.bytes_in += len(data)
            frames = self.decoder.feed(data)
        out = []
        for frame in frames:
            reading = reading_from_frame(frame, t_wall_s)
            if not plausible(reading):
                self.counters.field_errors += 1
                if self.counters.field_errors == 1 or self.counters.field_errors % 100 == 0:
                    log.warning("LoRa report with RSSI %s dBm, SNR %s dB out of range dropped (%d so far): "
                                "a CRC false positive?", reading.rssi_dbm, reading.snr_db, self.counters.field_errors)
                continue
            self.counters.frames += 1
            key = (reading.node_id, reading.seq)
            while self._seen and self._seen[0][0] < t_wall_s - DUPLICATE_WINDOW_S:
                t_old, old = self._seen.popleft()
                if self._seen_at.get(old) == t_old:
                    del self._seen_at[old]
            if key in self._seen_at:
                self.counters.duplicates += 1
                continue
            self._seen.append((t_wall_s, key))
            self._seen_at[key] = t_wall_s
            out.append(reading)
            self.on_reading(reading)
        return out

    def _run(self) -> None:
        ser: serial.Serial | None = None
        while not self._stop.is_set():
            if ser is None:
                ser = self._open()
                if ser is None:
                    self._stop.wait(self.retry_s)
                    continue
            try:
                data = ser.read(4096)
            except (serial.SerialException, OSError, TypeError) as exc:
                self.counters.read_errors += 1
                log.error("LoRa port %s read failed (%s): unplugged? reopening", self.port, exc)
                self.connected.clear()
                try:
                    ser.close()
                except (serial.SerialException, OSError):
                    pass
                ser = None
                self._stop.wait(self.retry_s)
                continue
            if data:
                try:
                    self.feed(data, time.monotonic())
                except Exception:  # noqa: BLE001 - bad input must never end the reader
                    log.exception("LoRa decode failed on %d bytes; skipped", len(data))
        if ser is not None:
            ser.close()


def summarize_slot(readings: list[Reading]) -> dict[str, Any]:
    """Combine the reports of one slot: received if any heard the beacon; mean RSSI/SNR/P_rx in dB."""
    heard = [r for r in readings if r.received]
    if not heard:
        return {"received": False, "rssi_dbm": math.nan, "snr_db": math.nan, "prx_dbm": math.nan}
    n = len(heard)
    return {
        "received": True,
        "rssi_dbm": sum(r.rssi_dbm for r in heard) / n,
        "snr_db": sum(r.snr_db for r in heard) / n,
        "prx_dbm": sum(r.prx_dbm for r in heard) / n,
    }
