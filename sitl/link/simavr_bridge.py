"""Firmware in the loop: the real node / FL / GL binaries under simavr, with the channel model as the air.

``Lorasim`` drives ``firmware/build/sim/lorasim`` (built by ``make -C firmware all sim``) over
its line protocol (documented in ``firmware/sim/harness.c`` and ``firmware/README.md``):
every board runs on one simulated clock, emulated SX1278s report each packet that leaves
an antenna, and the controller decides whether, and with what RegPktRssiValue /
RegPktSnrValue, it reaches another board.

``SimavrLink`` has the per-slot interface of ``sitl.link.LoraLink`` (``step(slot, drone) ->
SlotOutput``, the same constructor arguments, the same random draws in the same order), but the
beacon, the REPORT and the RELAYED_REPORT are made by the firmware: the node board beacons on
its own 2 s timer, the FL board parses the NMEA the SITL writes for the drone's position, and
the GL board relays. The firmware fixes three of the arguments at compile time; they are
SimavrLink's defaults, and any other value is refused: ``slot_s`` 2 s (SLOT_MS), ``first_seq`` 1
(the node numbers its beacons from 0, and its seq-0 beacon goes out unheard while the boards
start) and ``node_id`` 7 (NODE_ID: the frames carry it whatever the link was told).
Given those three values, a ``LoraLink`` makes frames byte-identical to the firmware's for
the same inputs (tested in ``tests/firmware``); ``LoraLink``'s own defaults differ
(node 1, first seq 0). Call ``close()`` (or use it as a context manager) to stop lorasim.
"""

from __future__ import annotations

import logging
import math
import os
import selectors
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np

from sitl.link.lora_link import BEACON_TOA_S, DroneState, LinkConfigError, LinkFaults, LoraLink, SlotOutput
from sitl.wire import codec
from sitl.wire.gateways import nmea_gga, nmea_rmc

log = logging.getLogger(__name__)

FIRMWARE_DIR = Path(__file__).resolve().parents[2] / "firmware"
BUILD_DIR = FIRMWARE_DIR / "build"
HARNESS_PATH = BUILD_DIR / "sim" / "lorasim"
BOARDS = ("node", "flgw", "glgw")
#: compile-time constants of the firmware (firmware/include/apps.h: SLOT_MS, NODE_ID)
FIRMWARE_SLOT_S = 2.0
FIRMWARE_NODE_ID = 7
#: the seq of the node's beacon in slot 0 of a SimavrLink: the node counts from 0 (node_app.c)
#: and its seq-0 beacon is let pass unheard while SimavrLink starts the boards
FIRMWARE_FIRST_SEQ = 1
#: how long a board may take to put a frame on its UART / a packet on the air after its trigger
REPORT_WINDOW_S = 0.40
#: the FL's GPS sentences for the missed-beacon deadline are written this long before it
MISSED_NMEA_LEAD_S = 0.45


class SimavrError(RuntimeError):
    """lorasim could not be built, started, or stopped answering."""


def elf_path(board: str) -> Path:
    return BUILD_DIR / "avr" / f"{board}.elf"


def build_firmware(timeout_s: float = 600.0) -> None:
    """``make -C firmware all sim`` (quick when up to date); raises SimavrError with make's output."""
    try:
        proc = subprocess.run(["make", "-C", str(FIRMWARE_DIR), "all", "sim"], capture_output=True, text=True,
                              timeout=timeout_s, check=False)
    except (OSError, subprocess.TimeoutExpired) as exc:
        raise SimavrError(f"make -C {FIRMWARE_DIR} all sim: {exc}") from exc
    if proc.returncode != 0:
        raise SimavrError(f"make -C {FIRMWARE_DIR} all sim failed:\n{proc.stdout[-2000:]}{proc.stderr[-2000:]}")


@dataclass(frozen=True)
class TxEvent:
    """A LoRa packet left ``board``'s antenna between ``start_us`` and ``end_us`` (simulated)."""

    board: str
    start_us: int
    end_us: int
    data: bytes


@dataclass(frozen=True)
class UartEvent:
    """Bytes ``board`` wrote on its USART TX, the first at ``t_us``."""

    board: str
    t_us: int
    data: bytes


@dataclass
class RunResult:
    t_us: int
    tx: list[TxEvent] = field(default_factory=list)
    uart: list[UartEvent] = field(default_factory=list)


class Lorasim:
    """One lorasim process running ``boards`` ({name: ELF path}) on one simulated clock."""

    def __init__(self, boards: dict[str, os.PathLike | str], harness: os.PathLike | str = HARNESS_PATH,
                 reply_timeout_s: float = 60.0) -> None:
        harness = Path(harness)
        for name, path in boards.items():
            if not Path(path).is_file():
                raise SimavrError(f"lorasim board {name}: no firmware at {path} (run make -C firmware)")
        if not harness.is_file():
            raise SimavrError(f"no lorasim at {harness} (run make -C firmware sim)")
        self.reply_timeout_s = reply_timeout_s
        self.now_us = 0
        self._stderr = tempfile.TemporaryFile()
        args = [str(harness)] + [f"{name}={path}" for name, path in boards.items()]
        try:
            self.proc = subprocess.Popen(args, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=self._stderr)
        except OSError as exc:
            self._stderr.close()
            raise SimavrError(f"cannot start {harness}: {exc}") from exc
        self._sel = selectors.DefaultSelector()
        self._sel.register(self.proc.stdout, selectors.EVENT_READ)
        self._buf = b""
        self.boards = tuple(boards)
        first = self._readline()
        if first != f"ready {len(boards)}":
            self.close()
            raise SimavrError(f"lorasim did not start: {first!r}")

    # -- protocol ---------------------------------------------------------------------------
    def _stderr_tail(self) -> str:
        self._stderr.seek(0)
        return self._stderr.read()[-1500:].decode(errors="replace")

    def _readline(self) -> str:
        deadline = time.monotonic() + self.reply_timeout_s
        while b"\n" not in self._buf:
            left = deadline - time.monotonic()
            if left <= 0 or not self._sel.select(timeout=left):
                raise SimavrError(f"lorasim (pid {self.proc.pid}) gave no answer in {self.reply_timeout_s} s")
            chunk = os.read(self.proc.stdout.fileno(), 65536)
            if not chunk:
                raise SimavrError(f"lorasim (pid {self.proc.pid}) exited: {self._stderr_tail()}")
            self._buf += chunk
        line, self._buf = self._buf.split(b"\n", 1)
        return line.decode("ascii")

    def _send(self, line: str) -> None:
        try:
            self.proc.stdin.write(line.encode("ascii") + b"\n")
            self.proc.stdin.flush()
        except (BrokenPipeError, OSError) as exc:
            raise SimavrError(f"lorasim (pid {self.proc.pid}) is gone: {self._stderr_tail()}") from exc

    def _reply(self) -> str:
        line = self._readline()
        if line.startswith("err "):
            raise SimavrError(f"lorasim: {line[4:]}")
        return line

    def run(self, t_us: int) -> RunResult:
        """Run to ``t_us``; returns early (the same call's ``t_us``) just after a packet leaves an antenna."""
        self._send(f"run {int(t_us)}")
        res = RunResult(self.now_us)
        while True:
            line = self._reply()
            kind, _, rest = line.partition(" ")
            if kind == "ok":
                self.now_us = res.t_us = int(rest)
                return res
            parts = rest.split(" ")
            if kind == "tx":
                res.tx.append(TxEvent(parts[0], int(parts[1]), int(parts[2]), bytes.fromhex(parts[3])))
            elif kind == "uart":
                res.uart.append(UartEvent(parts[0], int(parts[1]), bytes.fromhex(parts[2])))
            else:
                raise SimavrError(f"lorasim: unexpected line {line!r}")

    def rx(self, board: str, data: bytes, pkt_rssi: int, pkt_snr: int, crc_ok: bool = True) -> bool:
        """A packet finishes arriving at ``board`` now; False when its radio was not listening."""
        self._send(f"rx {board} {bytes(data).hex()} {int(pkt_rssi)} {int(pkt_snr)} {1 if crc_ok else 0}")
        line = self._reply()
        if not line.startswith(f"rx {board} "):
            raise SimavrError(f"lorasim: unexpected answer to rx: {line!r}")
        return line.endswith(" 1")

    def uart(self, board: str, data: bytes) -> None:
        """Queue bytes for ``board``'s USART RX (they enter at 9600 baud)."""
        if data:
            self._send(f"uart {board} {bytes(data).hex()}")
            if self._reply() != "ok":
                raise SimavrError("lorasim: unexpected answer to uart")

    def stat(self, board: str) -> dict[str, int]:
        self._send(f"stat {board}")
        line = self._reply()
        fields = line.split(" ")[2:]
        return {k: int(v) for k, v in (f.split("=") for f in fields)}

    def close(self) -> None:
        if self.proc.poll() is None:
            try:
                self._send("quit")
                self.proc.wait(timeout=5)
            except (SimavrError, subprocess.TimeoutExpired):
                self.proc.kill()
                self.proc.wait(timeout=5)
        self._sel.close()
        for stream in (self.proc.stdin, self.proc.stdout):
            if stream is not None:
                stream.close()
        self._stderr.close()

    def __enter__(self) -> Lorasim:
        return self

    def __exit__(self, *exc) -> None:
        self.close()


class SimavrLink(LoraLink):
    """``LoraLink`` with the firmware in the loop: the node, FL (and in ground mode GL) boards under simavr."""

    def __init__(
        self,
        channel,
        rng: np.random.Generator,
        *,
        mode: Literal["onboard", "ground"] = "onboard",
        station_channel=None,
        node_id: int = FIRMWARE_NODE_ID,
        first_seq: int = FIRMWARE_FIRST_SEQ,
        slot_s: float = FIRMWARE_SLOT_S,
        utc_time_of_day_at_t0_s: float = 36_000.0,
        faults: LinkFaults | None = None,
        harness: os.PathLike | str = HARNESS_PATH,
    ) -> None:
        super().__init__(channel, rng, mode=mode, station_channel=station_channel, node_id=node_id,
                         first_seq=first_seq, slot_s=slot_s, utc_time_of_day_at_t0_s=utc_time_of_day_at_t0_s,
                         faults=faults)
        if abs(self.slot_s - FIRMWARE_SLOT_S) > 1e-9:
            raise LinkConfigError(f"SimavrLink: the firmware's slot is {FIRMWARE_SLOT_S} s (SLOT_MS), got {slot_s}")
        if first_seq != FIRMWARE_FIRST_SEQ:
            raise LinkConfigError(f"SimavrLink: the node firmware numbers its own beacons; slot 0 carries seq "
                                  f"{FIRMWARE_FIRST_SEQ}, so first_seq must be {FIRMWARE_FIRST_SEQ}, got {first_seq}")
        if node_id != FIRMWARE_NODE_ID:
            raise LinkConfigError(f"SimavrLink: the node firmware sends node id {FIRMWARE_NODE_ID} (NODE_ID), "
                                  f"so node_id must be {FIRMWARE_NODE_ID}, got {node_id}")
        boards = {"node": elf_path("node"), "flgw": elf_path("flgw")}
        if mode == "ground":
            boards["glgw"] = elf_path("glgw")
        self.sim = Lorasim(boards, harness=harness)
        self._decoders = {"flgw": codec.FrameDecoder(), "glgw": codec.FrameDecoder()}
        self.uart_log: list[UartEvent] = []
        # the node's first beacon goes out before the FL has a fix: let it pass unheard
        try:
            self._next_node_tx(limit_s=2.0 * self.slot_s)
        except SimavrError:
            self.sim.close()
            raise

    def close(self) -> None:
        self.sim.close()

    def __enter__(self) -> SimavrLink:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # -- running the boards -----------------------------------------------------------------
    def _absorb(self, res: RunResult, frames: dict[str, list[tuple[int, bytes]]]) -> None:
        for ev in res.uart:
            self.uart_log.append(ev)
            dec = self._decoders.get(ev.board)
            if dec is not None:
                frames.setdefault(ev.board, []).extend((ev.t_us, codec.encode_frame(f)) for f in dec.feed(ev.data))

    def _next_node_tx(self, limit_s: float) -> TxEvent:
        frames: dict[str, list[tuple[int, bytes]]] = {}
        limit_us = self.sim.now_us + int(limit_s * 1e6)
        while self.sim.now_us < limit_us:
            res = self.sim.run(limit_us)
            self._absorb(res, frames)
            for tx in res.tx:
                if tx.board == "node":
                    return tx
        raise SimavrError(f"the node board sent no beacon within {limit_s} s (simulated)")

    def _collect(self, board: str, until_us: int, want_tx: bool) -> tuple[bytes | None, int, TxEvent | None]:
        """Run until ``board`` has written a frame (and, with ``want_tx``, sent a packet) or ``until_us``."""
        frames: dict[str, list[tuple[int, bytes]]] = {}
        tx_seen: TxEvent | None = None
        while self.sim.now_us < until_us:
            res = self.sim.run(until_us)
            self._absorb(res, frames)
            tx_seen = tx_seen or next((t for t in res.tx if t.board == board), None)
            if frames.get(board) and (tx_seen is not None or not want_tx):
                break
        got = frames.get(board) or []
        if len(got) > 1:
            log.warning("SimavrLink: %s wrote %d frames in one slot", board, len(got))
        if not got:
            return None, self.sim.now_us, tx_seen
        return got[0][1], got[0][0], tx_seen

    def _feed_gps(self, drone: DroneState, t_s: float) -> None:
        tod_s = math.fmod(self.utc_t0_s + t_s, 86_400.0)
        nmea = nmea_gga(drone.lat_deg, drone.lon_deg, drone.alt_m, tod_s, valid=drone.gps_valid)
        nmea += nmea_rmc(drone.lat_deg, drone.lon_deg, tod_s, valid=drone.gps_valid)
        self.sim.uart("flgw", nmea)

    # -- one slot -------------------------------------------------------------------------
    def step(self, slot: int, drone: DroneState) -> SlotOutput:
        enu = np.asarray(drone.enu_m, dtype=float).reshape(1, 3)
        self._feed_gps(drone, drone.t_s)
        beacon = self._next_node_tx(limit_s=1.5 * self.slot_s)
        self.beacons_sent += 1
        seq = int.from_bytes(beacon.data[1:3], "little") if len(beacon.data) >= 3 else -1

        def t_of(us: int) -> float:
            return drone.t_s + (us - beacon.start_us) * 1e-6

        pkt = self.channel.sample(enu, self.rng, extra_loss_probability=self.faults.extra_loss_probability)
        blackout = self.faults.in_blackout(slot)
        received = bool(pkt.received[0]) and not blackout
        pkt_rssi = int(pkt.pkt_rssi[0]) if received else -1
        pkt_snr = int(pkt.pkt_snr[0]) if received else 0
        window_us = int(REPORT_WINDOW_S * 1e6)
        if received:
            self.beacons_received += 1
            if not self.sim.rx("flgw", beacon.data, pkt_rssi, pkt_snr & 0xFF):
                log.warning("SimavrLink slot %d: the FL radio was not listening", slot)
            report, t_us, fl_tx = self._collect("flgw", self.sim.now_us + window_us, want_tx=True)
        else:
            # the FL's missed-beacon deadline falls half a slot after this beacon's end;
            # its GPS keeps talking, so the report carries the fix of that moment: the drone's
            # position then (DroneState.at, the twin's rule), stamped with that time
            deadline_us = beacon.end_us + int(0.5 * self.slot_s * 1e6)
            frames: dict[str, list[tuple[int, bytes]]] = {}
            while self.sim.now_us < deadline_us - int(MISSED_NMEA_LEAD_S * 1e6):
                self._absorb(self.sim.run(deadline_us - int(MISSED_NMEA_LEAD_S * 1e6)), frames)
            t_fix = drone.t_s + BEACON_TOA_S + 0.5 * self.slot_s
            self._feed_gps(drone.at(t_fix), t_fix)
            report, t_us, fl_tx = self._collect("flgw", deadline_us + window_us, want_tx=True)
        out = SlotOutput(slot, seq, received, pkt_rssi, pkt_snr, report)
        frame, t_frame = report, t_of(t_us)
        if self.mode == "ground" and report is not None:
            frame, t_frame = self._relay_fw(out, enu, blackout, fl_tx, t_of)
        return self._deliver(out, frame, t_frame)

    def _relay_fw(self, out: SlotOutput, enu: np.ndarray, blackout: bool, fl_tx: TxEvent | None, t_of):
        link = self.station_channel.sample(enu, self.rng)
        out.gl_received = bool(link.received[0]) and not blackout and fl_tx is not None
        if not out.gl_received:
            return None, t_of(self.sim.now_us)
        out.gl_pkt_rssi, out.gl_pkt_snr = int(link.pkt_rssi[0]), int(link.pkt_snr[0])
        self.sim.rx("glgw", fl_tx.data, out.gl_pkt_rssi, out.gl_pkt_snr & 0xFF)
        frame, t_us, _ = self._collect("glgw", self.sim.now_us + int(REPORT_WINDOW_S * 1e6), want_tx=False)
        return frame, t_of(t_us)


def measure_speed(sim_s: float = 60.0) -> dict[str, float]:
    """Simulated seconds per wall second for node + FL + GL together, idle and busy.

    idle: the node beacons into the void and both gateways listen (no packet reaches them);
    busy: every slot the FL gets GGA+RMC and the beacon, sends its REPORT, and the GL relays it.
    """
    boards = {b: elf_path(b) for b in BOARDS}
    result: dict[str, float] = {}
    with Lorasim(boards) as sim:
        t0 = time.perf_counter()
        while sim.now_us < sim_s * 1e6:
            sim.run(int(sim_s * 1e6))
        result["idle_sim_s_per_wall_s"] = sim_s / (time.perf_counter() - t0)
    with Lorasim(boards) as sim:
        t0 = time.perf_counter()
        end_us = int(sim_s * 1e6)
        tod = 36_000.0
        while sim.now_us < end_us:
            res = sim.run(end_us)
            for tx in res.tx:
                if tx.board == "node":
                    sim.uart("flgw", nmea_gga(47.4, 8.5, 800.0, tod) + nmea_rmc(47.4, 8.5, tod))
                    sim.rx("flgw", tx.data, 70, 20)
                    tod += 2.0
                elif tx.board == "flgw":
                    sim.rx("glgw", tx.data, 80, 10)
        result["busy_sim_s_per_wall_s"] = sim_s / (time.perf_counter() - t0)
        result["busy_reports_relayed"] = float(sim.stat("glgw")["rx"])
    return result


def bench_rows(min_time_s: float = 1.0) -> list[dict]:
    """Rows for ``python -m sitl.bench`` (section "firmware"); target: keep up with missions at K = 8."""
    build_firmware()
    speed = measure_speed(sim_s=max(6.0, 30.0 * min_time_s))
    note = "node + flgw + glgw on one simavr clock"
    return [
        {"section": "firmware", "what": "simavr 3 boards idle (beacon, gateways listening)",
         "value": speed["idle_sim_s_per_wall_s"], "unit": "sim s/wall s", "target": 8.0, "note": note},
        {"section": "firmware", "what": "simavr 3 boards busy (NMEA, beacon, REPORT, RELAYED)",
         "value": speed["busy_sim_s_per_wall_s"], "unit": "sim s/wall s", "target": 8.0, "note": note},
    ]


if __name__ == "__main__":
    import argparse

    parser = argparse.ArgumentParser(description="simavr firmware-in-the-loop speed")
    parser.add_argument("--sim-s", type=float, default=60.0, help="simulated seconds per measurement")
    args = parser.parse_args()
    build_firmware()
    for key, value in measure_speed(args.sim_s).items():
        print(f"{key}: {value:.1f}")
