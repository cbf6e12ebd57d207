"""Once per slot: hand the vehicle's state to the LoRa world and write the record line.

The LoRa part is pluggable: anything with ``on_slot(snapshot) -> dict`` (the fields it adds
to the record, e.g. what the gateway reported) and ``close()``. ``GroundTruth`` adds the
world's truth (person position, LoS, mean power at the drone); ``Recorder`` writes one JSON
line per slot and flushes it at once, so a killed run keeps every finished slot.
"""

from __future__ import annotations

import json
import logging
import math
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import numpy as np

log = logging.getLogger(__name__)


@dataclass(frozen=True)
class VehicleSnapshot:
    """What the world needs to know about the drone at a slot boundary."""

    slot: int
    t_s: float
    pos_enu_m: tuple[float, float, float]
    vel_enu_m_s: tuple[float, float, float]
    lat_deg: float
    lon_deg: float
    alt_amsl_m: float
    mode: str
    armed: bool
    battery_fraction: float
    gps_valid: bool = True
    """False while the vehicle's GPS has failed (the FL gateway then stamps no fix)."""
    source: str = "sim"
    """"sim" for the simulated vehicle, "external" when following another vehicle."""


class SlotSink(Protocol):
    def on_slot(self, snap: VehicleSnapshot) -> dict: ...

    def close(self) -> None: ...


def _finite(x: float):
    return float(x) if math.isfinite(x) else None


class GroundTruth:
    """The world's truth at the drone: person position, LoS and mean received power."""

    def __init__(self, scenario):
        self.scenario = scenario
        self._channel = None

    @property
    def channel(self):
        if self._channel is None:
            self._channel = self.scenario.build_channel()
        return self._channel

    def on_slot(self, snap: VehicleSnapshot) -> dict:
        enu = np.array([snap.pos_enu_m])
        mean_dbm, los = self.channel.mean_and_los(enu)
        return {"person_en_m": [float(v) for v in self.scenario.person_en_m], "los": bool(los[0]),
                "mean_power_dbm": _finite(float(mean_dbm[0])),
                "person_distance_m": float(math.dist(snap.pos_enu_m[:2], self.scenario.person_en_m))}

    def close(self) -> None:
        pass


class Recorder:
    """JSON lines, one per slot, flushed per line."""

    def __init__(self, path: str | Path):
        self.path = Path(path)
        try:
            self._file = self.path.open("w", encoding="utf-8")
        except OSError as exc:
            raise OSError(f"--record {self.path}: cannot open for writing: {exc}") from exc

    def write(self, record: dict) -> None:
        self._file.write(json.dumps(record, separators=(",", ":")) + "\n")
        self._file.flush()

    def close(self) -> None:
        if not self._file.closed:
            self._file.flush()
            self._file.close()


class SlotPipeline:
    """Calls each sink in order, merges what they return, and records the slot."""

    def __init__(self, sinks: list[SlotSink], recorder: Recorder | None = None):
        self.sinks = sinks
        self.recorder = recorder

    def on_slot(self, snap: VehicleSnapshot) -> dict:
        record = asdict(snap)
        for sink in self.sinks:
            try:
                record.update(sink.on_slot(snap))
            except Exception:  # one broken sink must not stop the vehicle flying
                log.exception("slot %d: sink %s failed", snap.slot, type(sink).__name__)
        if self.recorder is not None:
            self.recorder.write(record)
        return record

    def close(self) -> None:
        for sink in self.sinks:
            sink.close()
        if self.recorder is not None:
            self.recorder.close()
