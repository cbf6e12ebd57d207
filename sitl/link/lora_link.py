"""The LoRa link in simulation: node beacon -> channel -> FL twin [-> drone-to-station link -> GL twin] -> bytes.

Once per slot ``LoraLink.step`` takes the drone's state and returns the serial bytes the
companion would read (with their simulated emission times) plus the ground truth of the
slot. It owns no port and no clock: the caller writes ``SlotOutput.events`` to a pty (see
``sitl.link.pty``) when the simulated time comes, and records them (``sitl.link.record``).

Random draws, in this order per slot, all from the generator passed in: the person's
channel ``sample`` at the drone; in ground mode with a received or missed report, the
station channel ``sample`` at the drone; then the fault draws (garbage, corruption).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass, field, replace
from typing import Literal, Protocol

import numpy as np

from sitl.wire import codec
from sitl.wire.codec import Beacon, encode_beacon
from sitl.wire.gateways import FlGatewayTwin, GlGatewayTwin, GpsFix
from sitl.world import geodesy, lora

log = logging.getLogger(__name__)

#: SX1278 time on air (SF9, 125 kHz, CR 4/5, 8-symbol preamble, CRC, explicit header): SPEC.md
BEACON_TOA_S = 0.123904
REPORT_TOA_S = 0.246784
#: the only LoRa settings this timing (and the gateways' firmware) is for: a channel whose ``radio``
#: has others is refused
FIRMWARE_RADIO = lora.FIRMWARE_RADIO
#: the FL's radio is half duplex: beacon and REPORT must fit in half a slot, since a missed-beacon
#: REPORT goes out half a slot after the beacon time (SPEC.md §4)
MIN_SLOT_S = 2.0 * (BEACON_TOA_S + REPORT_TOA_S)


class PacketSource(Protocol):
    """What LoraLink needs of ``sitl.world.channel.Channel``."""

    def sample(self, drone_enu_m, rng: np.random.Generator, extra_loss_probability: float = 0.0): ...


class LinkConfigError(ValueError):
    """A LoraLink option is out of range."""


@dataclass(frozen=True)
class LinkFaults:
    """Faults injected on top of the channel model, for fault tests."""

    extra_loss_probability: float = 0.0
    """probability of losing a beacon in addition to the channel's own losses"""
    blackout_slots: tuple[int, int] | None = None
    """slots a..b (inclusive) in which no LoRa packet gets through (beacon nor FL->GL)"""
    garbage_probability: float = 0.0
    """per slot, probability of writing random bytes to the serial line before the frame"""
    garbage_max_bytes: int = 48
    """most garbage bytes injected at once"""
    corrupt_probability: float = 0.0
    """per emitted frame, probability of flipping one bit of it on the serial line"""

    def __post_init__(self) -> None:
        for name in ("extra_loss_probability", "garbage_probability", "corrupt_probability"):
            value = getattr(self, name)
            if not 0.0 <= value <= 1.0:
                raise LinkConfigError(f"LinkFaults.{name} must be in [0, 1], got {value}")
        if self.garbage_max_bytes < 1:
            raise LinkConfigError(f"LinkFaults.garbage_max_bytes must be >= 1, got {self.garbage_max_bytes}")
        if self.blackout_slots is not None and self.blackout_slots[0] > self.blackout_slots[1]:
            raise LinkConfigError(f"LinkFaults.blackout_slots must be (a, b) with a <= b, got {self.blackout_slots}")

    def in_blackout(self, slot: int) -> bool:
        return self.blackout_slots is not None and self.blackout_slots[0] <= slot <= self.blackout_slots[1]


@dataclass(frozen=True)
class DroneState:
    """Where the drone (and its FL gateway) is when the slot's beacon goes out, and how fast it moves."""

    t_s: float
    """simulated time of the beacon transmission"""
    enu_m: tuple[float, float, float]
    """local east/north/up around home, metres"""
    lat_deg: float
    lon_deg: float
    alt_m: float
    """altitude above mean sea level (what the GPS reports)"""
    gps_valid: bool = True
    vel_enu_m_s: tuple[float, float, float] = (0.0, 0.0, 0.0)
    """east/north/up velocity at ``t_s``, m/s (zero: a hovering drone, or a caller that does not know)"""

    def at(self, t_s: float) -> DroneState:
        """The state extrapolated to ``t_s`` at constant velocity: what the FL's GPS reports then.

        The one rule both the Python twin (``LoraLink``) and the firmware bridge (``SimavrLink``)
        use for a fix taken after the beacon (the missed-beacon REPORT), so that their bytes agree.
        Latitude/longitude/altitude come from ``geodesy.enu_to_geodetic`` on the tangent plane at
        the drone's own position; with zero velocity they are this state's, bit for bit.
        """
        dt = float(t_s) - self.t_s
        d_enu = np.asarray(self.vel_enu_m_s, dtype=float) * dt
        lat, lon, alt = geodesy.enu_to_geodetic(d_enu, self.lat_deg, self.lon_deg, self.alt_m)
        enu = tuple(float(a + b) for a, b in zip(self.enu_m, d_enu, strict=True))
        return replace(self, t_s=float(t_s), enu_m=enu, lat_deg=float(lat), lon_deg=float(lon), alt_m=float(alt))


@dataclass(frozen=True)
class LinkEvent:
    """Bytes that appear on the serial line at simulated time ``t_s``."""

    t_s: float
    data: bytes


@dataclass
class SlotOutput:
    """One slot of the link: the serial bytes and the ground truth behind them."""

    slot: int
    seq: int
    beacon_received: bool
    pkt_rssi: int
    """the FL's PktRssiValue (-1 when the beacon was lost)"""
    pkt_snr: int
    """the FL's PktSnrValue as int8 (0 when lost)"""
    report: bytes | None
    """the FL's REPORT frame (received or MISSED_BEACON), or None"""
    gl_received: bool | None = None
    """ground mode: whether the FL->GL packet got through"""
    gl_pkt_rssi: int = -1
    gl_pkt_snr: int = 0
    frames: list[bytes] = field(default_factory=list)
    """the well-formed frames written to the serial line this slot"""
    events: list[LinkEvent] = field(default_factory=list)


class LoraLink:
    """Beacons, channel, gateway twins; one call per slot. ``mode``: "onboard" (FL UART) or "ground" (GL USB).

    Pure: no port, no clock. ``python -m sitl run`` wants ``sitl.link.LoraSink(scenario, kind=...,
    pty_link=..., seed=...)``, which wraps this class with a pty.
    """

    def __init__(
        self,
        channel: PacketSource,
        rng: np.random.Generator,
        *,
        mode: Literal["onboard", "ground"] = "onboard",
        station_channel: PacketSource | None = None,
        node_id: int = 1,
        first_seq: int = 0,
        slot_s: float = 2.0,
        utc_time_of_day_at_t0_s: float = 36_000.0,
        faults: LinkFaults | None = None,
    ) -> None:
        if mode not in ("onboard", "ground"):
            raise LinkConfigError(f"LoraLink mode must be 'onboard' or 'ground', got {mode!r}")
        if mode == "ground" and station_channel is None:
            raise LinkConfigError("LoraLink mode 'ground' needs a station_channel (drone -> rescue station)")
        if not 0 <= node_id <= 255:
            raise LinkConfigError(f"LoraLink node_id must be 0..255, got {node_id}")
        if not slot_s > MIN_SLOT_S:
            raise LinkConfigError(f"LoraLink slot_s must be > {MIN_SLOT_S:.4f} s (the beacon and the FL's REPORT "
                                  f"on air within half a slot), got {slot_s}")
        for which, ch in (("channel", channel), ("station_channel", station_channel)):
            radio = getattr(ch, "radio", None)
            for key, fixed in FIRMWARE_RADIO.items():
                if radio is not None and getattr(radio, key, fixed) != fixed:
                    raise LinkConfigError(f"LoraLink: the {which}'s radio has {key} = {getattr(radio, key)}; the "
                                          f"link's timing and the gateways' firmware implement {key} = {fixed} only")
        self.channel = channel
        self.station_channel = station_channel
        self.rng = rng
        self.mode = mode
        self.node_id = node_id
        self.first_seq = first_seq
        self.slot_s = float(slot_s)
        self.utc_t0_s = float(utc_time_of_day_at_t0_s)
        self.faults = faults or LinkFaults()
        self.fl = FlGatewayTwin()
        self.gl = GlGatewayTwin()
        self.beacons_sent = 0
        self.beacons_received = 0
        self.frames_emitted = 0
        self.garbage_bytes = 0

    def gps_fix(self, drone: DroneState, t_s: float) -> GpsFix:
        tod_s = math.fmod(self.utc_t0_s + t_s, 86_400.0)
        return GpsFix.from_geodetic(drone.lat_deg, drone.lon_deg, drone.alt_m, tod_s, valid=drone.gps_valid)

    def step(self, slot: int, drone: DroneState) -> SlotOutput:
        enu = np.asarray(drone.enu_m, dtype=float).reshape(1, 3)
        seq = (self.first_seq + slot) & 0xFFFF
        beacon = encode_beacon(Beacon(self.node_id, seq))
        self.beacons_sent += 1
        pkt = self.channel.sample(enu, self.rng, extra_loss_probability=self.faults.extra_loss_probability)
        blackout = self.faults.in_blackout(slot)
        received = bool(pkt.received[0]) and not blackout
        pkt_rssi = int(pkt.pkt_rssi[0]) if received else -1
        pkt_snr = int(pkt.pkt_snr[0]) if received else 0
        if received:
            self.beacons_received += 1
            t_frame = drone.t_s + BEACON_TOA_S
            report = self.fl.on_beacon(beacon, pkt_rssi, pkt_snr, self.gps_fix(drone, drone.t_s))
        else:
            # the firmware's deadline: 1.5 slots after the previous beacon's reception; the FL's
            # GPS kept reporting while the drone flew on, so its fix is where the drone is then
            t_frame = drone.t_s + BEACON_TOA_S + 0.5 * self.slot_s
            report = self.fl.on_slot_timeout(self.gps_fix(drone.at(t_frame), t_frame))
        out = SlotOutput(slot, seq, received, pkt_rssi, pkt_snr, report)
        frame = report
        if self.mode == "ground" and report is not None:
            frame, t_frame = self._relay(out, enu, report, blackout, t_frame)
        return self._deliver(out, frame, t_frame)

    def _relay(self, out: SlotOutput, enu: np.ndarray, report: bytes, blackout: bool, t_s: float):
        link = self.station_channel.sample(enu, self.rng)
        out.gl_received = bool(link.received[0]) and not blackout
        if not out.gl_received:
            return None, t_s
        out.gl_pkt_rssi, out.gl_pkt_snr = int(link.pkt_rssi[0]), int(link.pkt_snr[0])
        return self.gl.on_packet(report, out.gl_pkt_rssi, out.gl_pkt_snr), t_s + REPORT_TOA_S

    def _deliver(self, out: SlotOutput, frame: bytes | None, t_frame: float) -> SlotOutput:
        """The slot's frame (if any) onto the serial side; shared by every gateway implementation."""
        if frame is not None:
            out.frames.append(frame)
            self.frames_emitted += 1
            self._emit(out, t_frame, frame)
        return out

    def _emit(self, out: SlotOutput, t_s: float, frame: bytes) -> None:
        f = self.faults
        if f.garbage_probability and self.rng.random() < f.garbage_probability:
            n = int(self.rng.integers(1, f.garbage_max_bytes + 1))
            junk = self.rng.bytes(n)
            self.garbage_bytes += n
            out.events.append(LinkEvent(t_s, junk))
        if f.corrupt_probability and self.rng.random() < f.corrupt_probability:
            bad = bytearray(frame)
            i = int(self.rng.integers(len(codec.SYNC), len(bad)))
            bad[i] ^= 1 << int(self.rng.integers(0, 8))
            out.frames.remove(frame)
            out.events.append(LinkEvent(t_s, bytes(bad)))
            return
        out.events.append(LinkEvent(t_s, frame))


class SerialScheduler:
    """Holds a link's events until simulated time reaches them, then writes (and records) them.

    ``write`` is e.g. ``PtyPort.write``; ``record`` e.g. ``StreamRecorder.write`` (called as
    ``record(t_s, data)``). The SITL calls ``add(link.step(...))`` once per slot and
    ``pump(sim_now_s)`` from its main loop.
    """

    def __init__(self, write, record=None) -> None:
        self._write = write
        self._record = record
        self._queue: list[LinkEvent] = []
        self.events_written = 0

    def add(self, out: SlotOutput) -> None:
        self._queue.extend(out.events)
        self._queue.sort(key=lambda ev: ev.t_s)

    @property
    def pending(self) -> int:
        return len(self._queue)

    def next_due_s(self) -> float | None:
        return self._queue[0].t_s if self._queue else None

    def pump(self, sim_now_s: float) -> int:
        """Write every event due by ``sim_now_s``; returns how many."""
        n = 0
        while self._queue and self._queue[0].t_s <= sim_now_s:
            ev = self._queue.pop(0)
            self._write(ev.data)
            if self._record is not None:
                self._record(ev.t_s, ev.data)
            n += 1
        self.events_written += n
        return n
