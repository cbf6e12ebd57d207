"""Helpers for the SITL tests: ``python -m sitl run`` processes, real MAVSDK on the companion port,
pymavlink as a ground station."""

from __future__ import annotations

import asyncio
import contextlib
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

REPO = Path(__file__).resolve().parents[2]
FAST_SCENARIO = Path(__file__).with_name("fast.toml")
SPEED = float(os.environ.get("SITL_TEST_SPEED", "8"))
"""Speed factor for the tests: 8 leaves MAVSDK a 125 ms stall margin on a loaded machine (sitl/vehicle/README.md)."""


def free_udp_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@dataclass
class SitlProcess:
    proc: subprocess.Popen
    companion_port: int
    gcs_port: int
    args: list[str]
    errfile: object
    lines: list[str] = field(default_factory=list)

    def __post_init__(self):
        # a thread reads stdout: select() on a buffered text pipe misses lines already buffered
        self._reader = threading.Thread(target=self._read_stdout, daemon=True)
        self._reader.start()

    def _read_stdout(self) -> None:
        for line in self.proc.stdout:
            self.lines.append(line)

    def wait_line(self, prefix: str, timeout_s: float = 30.0) -> str:
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            for line in list(self.lines):
                if line.startswith(prefix):
                    return line
            if self.proc.poll() is not None:
                self._reader.join(1.0)
                if any(line.startswith(prefix) for line in self.lines):
                    continue
                self.errfile.seek(0)
                raise RuntimeError(f"sitl run exited {self.proc.returncode} before {prefix!r}: "
                                   f"{''.join(self.lines)}{self.errfile.read()}")
            time.sleep(0.02)
        raise TimeoutError(f"no {prefix!r} line from sitl run within {timeout_s} s: {self.lines}")

    def stop(self, timeout_s: float = 10.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(signal.SIGTERM)
            try:
                self.proc.wait(timeout_s)
            except subprocess.TimeoutExpired:
                self.proc.kill()
                self.proc.wait(5)
        if not self.errfile.closed:
            self.errfile.seek(0)
            log_text = self.errfile.read()
            self.errfile.close()
            if log_text:  # pytest shows this with the failing test
                sys.stderr.write(f"--- sitl run (pid {self.proc.pid}) stderr ---\n{log_text[-4000:]}\n")
        return self.proc.returncode


def start_sitl(*extra: str, scenario: str | Path = FAST_SCENARIO, speed: float = SPEED,
               companion_port: int | None = None, gcs_port: int | None = None,
               ready: str = "MAVLINK ") -> SitlProcess:
    companion_port = companion_port or free_udp_port()
    gcs_port = gcs_port or free_udp_port()
    args = [sys.executable, "-m", "sitl", "run", "--scenario", str(scenario), "--speed", str(speed),
            "--mavlink", f"udpout:127.0.0.1:{companion_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}",
            *extra]
    if "--lora-link" not in extra:
        args += ["--lora-link", "none"]
    # stderr to a file, not a pipe: an unread pipe that fills up would stall the vehicle
    errfile = tempfile.TemporaryFile("w+")
    proc = subprocess.Popen(args, cwd=REPO, stdout=subprocess.PIPE, stderr=errfile, text=True)
    sp = SitlProcess(proc, companion_port, gcs_port, args, errfile)
    try:
        sp.wait_line(ready)
    except BaseException:
        sp.stop()
        raise
    return sp




os.environ.setdefault("MAVLINK20", "1")

from mavsdk.asyncio import ComponentType, Configuration, Mavsdk  # noqa: E402
from mavsdk.asyncio.plugins.action import ActionAsync  # noqa: E402
from mavsdk.asyncio.plugins.failure import FailureAsync  # noqa: E402
from mavsdk.asyncio.plugins.offboard import OffboardAsync  # noqa: E402
from mavsdk.asyncio.plugins.param import ParamAsync  # noqa: E402
from mavsdk.asyncio.plugins.telemetry import TelemetryAsync  # noqa: E402
from mavsdk.plugins.telemetry import FlightMode  # noqa: E402
from pymavlink import mavutil  # noqa: E402


@dataclass
class Drone:
    telemetry: TelemetryAsync
    action: ActionAsync
    offboard: OffboardAsync
    param: ParamAsync
    system: object

    def failure(self) -> FailureAsync:
        """A failure plugin made now: MAVSDK reads SYS_FAILURE_EN once, when the plugin starts."""
        plugin = FailureAsync(self.system)
        self._extra.append(plugin)
        return plugin

    def __post_init__(self):
        self._extra = []


@contextlib.asynccontextmanager
async def mavsdk_drone(port: int, timeout_s: float = 15.0):
    """A MAVSDK companion listening on the vehicle's companion port."""
    cfg = Configuration.create_with_component_type(ComponentType.COMPANION_COMPUTER)
    async with Mavsdk(cfg) as mavsdk:
        await mavsdk.add_any_connection(f"udpin://127.0.0.1:{port}")
        system = await mavsdk.first_autopilot(timeout_s)
        assert system is not None, f"no autopilot heartbeat on udpin://127.0.0.1:{port}"
        drone = Drone(TelemetryAsync(system), ActionAsync(system), OffboardAsync(system), ParamAsync(system),
                      system)
        try:
            yield drone
        finally:
            for plugin in (drone.telemetry, drone.action, drone.offboard, drone.param, *drone._extra):
                plugin.destroy()


async def first(agen, pred, timeout_s: float, what: str):
    """The first item of an async generator that satisfies pred, within timeout_s of wall time."""
    async def _scan():
        async for item in agen:
            if pred(item):
                return item
        raise AssertionError(f"stream ended before {what}")

    try:
        return await asyncio.wait_for(_scan(), timeout_s)
    except TimeoutError as exc:
        raise AssertionError(f"timed out after {timeout_s} s waiting for {what}") from exc


async def wait_mode(drone: Drone, mode: FlightMode, timeout_s: float = 10.0) -> None:
    await first(drone.telemetry.subscribe_flight_mode(), lambda m: m == mode, timeout_s, f"flight mode {mode.name}")


async def wait_healthy(drone: Drone, timeout_s: float = 10.0) -> None:
    await first(drone.telemetry.subscribe_health(),
                lambda h: h.is_global_position_ok and h.is_home_position_ok and h.is_armable
                and h.is_local_position_ok, timeout_s, "health OK")


async def takeoff_to(drone: Drone, alt_m: float, timeout_s: float = 20.0) -> None:
    await wait_healthy(drone)
    await drone.action.arm()
    await drone.action.takeoff()
    await first(drone.telemetry.subscribe_position(), lambda p: p.relative_altitude_m > alt_m - 1.0,
                timeout_s, f"altitude {alt_m} m")
    await wait_mode(drone, FlightMode.HOLD)


async def sim_time_s(drone: Drone, timeout_s: float = 5.0) -> float:
    """The vehicle's simulated clock, from GPS_RAW_INT's time stamp (unix start + sim time)."""
    raw = await first(drone.telemetry.subscribe_raw_gps(), lambda r: r.timestamp_us > 0, timeout_s, "raw GPS")
    return raw.timestamp_us * 1e-6


def gcs(port: int, timeout_s: float = 10.0):
    """A pymavlink ground station on the vehicle's GCS port, after the first heartbeat."""
    conn = mavutil.mavlink_connection(f"udpin:127.0.0.1:{port}", source_system=255, source_component=190,
                                      dialect="common")
    hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=timeout_s)
    assert hb is not None, f"no heartbeat on udpin:127.0.0.1:{port}"
    conn.target_system, conn.target_component = 1, 1
    return conn


def command(conn, cmd: int, *params: float, timeout_s: float = 5.0) -> int:
    """Send COMMAND_LONG and return the COMMAND_ACK result."""
    p = list(params) + [0.0] * (7 - len(params))
    conn.mav.command_long_send(1, 1, cmd, 0, *p)
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        ack = conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
        if ack is not None and ack.command == cmd:
            return ack.result
    raise AssertionError(f"no COMMAND_ACK for command {cmd}")


def wait_heartbeat(conn, pred, timeout_s: float = 10.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        hb = conn.recv_match(type="HEARTBEAT", blocking=True, timeout=0.2)
        if hb is not None and hb.get_srcComponent() == 1 and pred(hb):
            return hb
    raise AssertionError("no heartbeat satisfying the condition")


# -- a VehicleServer in the test's own process -----------------------------------------------------
from sitl.vehicle.autopilot import Autopilot  # noqa: E402
from sitl.vehicle.params import ParamStore, default_params  # noqa: E402
from sitl.vehicle.server import Link, VehicleServer  # noqa: E402
from sitl.vehicle.telemetry import Home, TelemetryBuilder  # noqa: E402


class ServedVehicle:
    """A VehicleServer on a thread: a pymavlink GCS link and, optionally, a companion link."""

    def __init__(self, companion_port: int | None = None, speed: float = 8.0) -> None:
        port = free_udp_port()
        self.ap = Autopilot(ParamStore(default_params(40.0, 20.0, 0.0)))
        links = [Link("gcs", f"udpout:127.0.0.1:{port}")]
        if companion_port is not None:
            links.append(Link("companion", f"udpout:127.0.0.1:{companion_port}"))
        self.setpoints: list[tuple[int, int, bool]] = []
        real = self.ap.on_setpoint

        def recording(frame, mask, *args):
            taken = real(frame, mask, *args)
            self.setpoints.append((frame, mask, taken))
            return taken

        self.ap.on_setpoint = recording
        self.server = VehicleServer(self.ap, TelemetryBuilder(self.ap, Home(31.588333, 50.026944), 1.7e9),
                                    links, speed=speed)
        self.errors: list[BaseException] = []
        self.thread = threading.Thread(target=self._run, daemon=True)
        self.thread.start()
        self.conn = gcs(port)

    def _run(self) -> None:
        try:
            self.server.run()
        except BaseException as exc:  # the test asserts there is none
            self.errors.append(exc)

    def close(self) -> None:
        self.server.stop()
        self.thread.join(5.0)
        self.conn.close()
        for link in self.server.links:
            if link.conn is not None:
                link.conn.close()


def statustext(conn, needle: str, timeout_s: float = 3.0):
    """The first STATUSTEXT holding ``needle`` within ``timeout_s``, or None."""
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        msg = conn.recv_match(type="STATUSTEXT", blocking=True, timeout=0.2)
        if msg is not None and needle in msg.text:
            return msg
    return None


def drain(conn) -> None:
    """Read and drop every message that has come."""
    while conn.recv_match(blocking=False) is not None:
        pass
