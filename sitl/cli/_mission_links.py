"""The two links ``sitl mission`` stands between, with the faults it injects on them: the gateway's
serial stream (relayed from the SITL's pty to the companion's, with garbage and blackouts) and the
ground-station port (a pymavlink client: the pilot's override, failure injection, parameters).
Kept apart from :mod:`sitl.cli.mission`, which starts the processes, runs the flight and judges it.
"""

from __future__ import annotations

import os
import socket
import threading
import time
import tty
from pathlib import Path


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LoraRelay:
    """Forwards the SITL's gateway pty to a new pty, injecting garbage and blackouts on the way."""

    def __init__(self, src_path: str, link_path: Path, garbage_bytes: int, blackout: tuple[int, int] | None,
                 seed: int) -> None:
        import numpy as np
        import serial

        self.src = serial.Serial(src_path, 115200, timeout=0.05)
        self.master, self.slave = os.openpty()
        tty.setraw(self.slave)
        if link_path.is_symlink() or link_path.exists():
            link_path.unlink()
        link_path.symlink_to(os.ttyname(self.slave))
        self.link_path = link_path
        self.garbage_bytes = garbage_bytes
        self.blackout = blackout
        self.rng = np.random.default_rng(seed)
        self.slot = -1
        self.dropped = 0
        self.injected = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="lora-relay", daemon=True)
        self._thread.start()

    def _garbage(self) -> bytes:
        junk = bytearray(self.rng.bytes(self.garbage_bytes))
        if len(junk) >= 8:  # a fake frame start with a wrong CRC, so the decoder must resync
            junk[0:5] = bytes((0xA5, 0x5A, 0x01, 0x01, 27))
        return bytes(junk)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                data = self.src.read(4096)
            except Exception:  # noqa: BLE001 - the SITL side went away: stop relaying
                return
            if not data:
                continue
            if self.blackout and self.blackout[0] <= self.slot + 1 <= self.blackout[1]:
                self.dropped += len(data)
                continue
            if self.garbage_bytes:
                data = self._garbage() + data
                self.injected += self.garbage_bytes
            try:
                os.write(self.master, data)
            except OSError:
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.src.close()
        for fd in (self.master, self.slave):
            os.close(fd)


class Gcs:
    """A pymavlink client on the vehicle's ground-station port (pilot override, failure injection)."""

    def __init__(self, port: int) -> None:
        os.environ.setdefault("MAVLINK20", "1")
        from pymavlink import mavutil

        self.mavutil = mavutil
        self.conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255,
                                               source_component=190, dialect="common")
        hb = self.conn.recv_match(type="HEARTBEAT", blocking=True, timeout=15.0)
        if hb is None:
            self.conn.close()
            raise RuntimeError(f"no heartbeat from sitl run on the GCS port udpin:127.0.0.1:{port}")
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._acks: dict[int, int] = {}
        self._thread = threading.Thread(target=self._run, name="gcs", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while not self._stop.is_set():
            msg = self.conn.recv_match(blocking=True, timeout=0.2)
            if msg is None:
                continue
            if msg.get_type() == "COMMAND_ACK":
                with self._lock:
                    self._acks[msg.command] = msg.result

    def command(self, cmd: int, *params: float, timeout_s: float = 5.0) -> int | None:
        p = list(params) + [0.0] * (7 - len(params))
        with self._lock:
            self._acks.pop(cmd, None)
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            self.conn.mav.command_long_send(1, 1, cmd, 0, *p)
            t_try = time.monotonic() + 0.5
            while time.monotonic() < t_try:
                with self._lock:
                    if cmd in self._acks:
                        return self._acks[cmd]
                time.sleep(0.02)
        return None

    def set_param(self, name: str, value: float | int) -> None:
        """PARAM_SET (sent three times: UDP); ints as INT32, floats as REAL32."""
        mav = self.mavutil.mavlink
        if isinstance(value, bool) or isinstance(value, int):
            import struct

            wire = struct.unpack("<f", struct.pack("<i", int(value)))[0]
            ptype = mav.MAV_PARAM_TYPE_INT32
        else:
            wire, ptype = float(value), mav.MAV_PARAM_TYPE_REAL32
        for _ in range(3):
            self.conn.mav.param_set_send(1, 1, name.encode(), wire, ptype)
            time.sleep(0.05)

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)
        self.conn.close()
