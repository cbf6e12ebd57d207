"""The gateway stream as a slot sink of ``python -m sitl run``: LoraLink + PtyPort (+ stream record).

``LoraSink(scenario, kind="python", pty_link=PATH, seed=N)`` builds the scenario's channels,
opens the pty (``pty_path``; ``pty_link`` makes a symlink to it) and, on each
``on_slot(snapshot)``, runs one slot of ``LoraLink`` and writes its bytes to the pty. The dict
it returns goes into the run record under ``"lora"``, including every serial chunk, so
``sitl.link.record.chunks_from_run_record`` can replay a run's stream.
"""

from __future__ import annotations

import logging
import math
import os
import time
from typing import Any, Literal

import numpy as np

from sitl.link.lora_link import DroneState, LinkConfigError, LinkFaults, LoraLink, SerialScheduler
from sitl.link.pty import PtyPort
from sitl.link.record import StreamRecorder

log = logging.getLogger(__name__)

#: spawn key that keeps the link's random stream apart from the scenario's terrain/channel streams
LINK_STREAM_KEY = 7


class LoraSink:
    """One slot of the LoRa world per call, bytes on a pty. ``kind``: only "python" (the gateway twins)."""

    def __init__(
        self,
        scenario,
        kind: str = "python",
        pty_link: str | os.PathLike | None = None,
        seed: int | None = None,
        mode: Literal["onboard", "ground"] = "onboard",
        faults: LinkFaults | None = None,
        stream_record: str | os.PathLike | None = None,
        utc_time_of_day_at_t0_s: float | None = None,
        immediate: bool = True,
    ) -> None:
        if kind != "python":
            raise LinkConfigError(
                f"--lora-link {kind}: LoraSink runs the Python gateway twins only; the simavr bridge is separate"
            )
        seed = scenario.seed if seed is None else int(seed)
        station = scenario.build_station_channel() if mode == "ground" else None
        if utc_time_of_day_at_t0_s is None:
            # the wall clock now; ``sitl run`` with a simulated vehicle then calls set_gps_clock()
            # with the vehicle's own clock start (external follow mode has no clock of ours)
            utc_time_of_day_at_t0_s = time.time() % 86_400.0
        self.link = LoraLink(
            scenario.build_channel(), np.random.default_rng(np.random.SeedSequence([seed, LINK_STREAM_KEY])),
            mode=mode, station_channel=station, slot_s=scenario.slot_s,
            utc_time_of_day_at_t0_s=utc_time_of_day_at_t0_s, faults=faults,
        )
        self.immediate = immediate
        self.port = PtyPort(link_path=pty_link)
        self.recorder: StreamRecorder | None = None
        try:
            if stream_record is not None:
                self.recorder = StreamRecorder(stream_record, scenario=scenario.name, mode=mode, seed=seed)
        except OSError:
            self.port.close()
            raise
        self.scheduler = SerialScheduler(self.port.write, self.recorder.write if self.recorder else None)

    def set_gps_clock(self, unix_time_at_t0_s: float) -> None:
        """Run the gateway's GPS clock on the vehicle's: SPEC §5 makes it the simulated clock plus
        the UTC time of day at t = 0, and the vehicle stamps SYSTEM_TIME and GPS_RAW_INT with
        ``unix_time_at_t0_s`` + simulated time, so both must start from this one value."""
        self.link.utc_t0_s = float(unix_time_at_t0_s) % 86_400.0

    @property
    def pty_path(self) -> str:
        """The pty slave device (``/dev/pts/N``); the symlink, if any, is ``port.link_path``."""
        return self.port.slave_path

    def on_slot(self, snap) -> dict[str, Any]:
        drone = DroneState(
            t_s=float(snap.t_s), enu_m=tuple(float(v) for v in snap.pos_enu_m), lat_deg=float(snap.lat_deg),
            lon_deg=float(snap.lon_deg), alt_m=float(snap.alt_amsl_m), gps_valid=bool(getattr(snap, "gps_valid", True)),
            vel_enu_m_s=tuple(float(v) for v in snap.vel_enu_m_s),
        )
        out = self.link.step(int(snap.slot), drone)
        self.scheduler.add(out)
        self.pump(math.inf if self.immediate else drone.t_s)
        return {"lora": {
            "seq": out.seq, "beacon_received": out.beacon_received, "pkt_rssi": out.pkt_rssi,
            "pkt_snr": out.pkt_snr, "gl_received": out.gl_received, "gl_pkt_rssi": out.gl_pkt_rssi,
            "gl_pkt_snr": out.gl_pkt_snr,
            "events": [{"t_s": round(ev.t_s, 6), "hex": ev.data.hex()} for ev in out.events],
        }}

    def pump(self, sim_now_s: float) -> int:
        """Write what is due by ``sim_now_s`` and retry bytes the pty could not take yet."""
        self.port.drain_input()
        n = self.scheduler.pump(sim_now_s)
        self.port.flush()
        return n

    def close(self) -> None:
        self.port.close()
        if self.recorder is not None:
            self.recorder.close()
