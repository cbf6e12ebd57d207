"""Shared helpers for the link tests: a small deterministic channel and a pyserial frame reader."""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pytest
import serial

from sitl.link.pty import PtyPort
from sitl.wire.codec import Frame, FrameDecoder
from sitl.world import lora


@dataclass(frozen=True)
class FakePackets:
    received: np.ndarray
    rssi_dbm: np.ndarray
    snr_db: np.ndarray
    pkt_rssi: np.ndarray
    pkt_snr: np.ndarray


class FakeChannel:
    """Deterministic stand-in for Channel: 1/d^2.5 from ``tx_enu_m``, lost beyond ``range_m``."""

    def __init__(self, tx_enu_m=(0.0, 0.0, 0.0), range_m: float = 3000.0) -> None:
        self.tx = np.asarray(tx_enu_m, dtype=float)
        self.range_m = range_m
        self.calls = 0

    def expected(self, enu) -> tuple[bool, int, int]:
        d = float(np.linalg.norm(np.asarray(enu, dtype=float) - self.tx))
        signal = -40.0 - 25.0 * np.log10(max(d, 1.0))
        snr = signal - (-117.0)
        pkt_rssi, pkt_snr = lora.sx1278_pkt_registers(lora.total_power_dbm(signal, -117.0), snr)
        return d <= self.range_m, int(pkt_rssi), int(pkt_snr)

    def sample(self, drone_enu_m, rng, extra_loss_probability: float = 0.0) -> FakePackets:
        self.calls += 1
        enu = np.atleast_2d(drone_enu_m)
        rows = [self.expected(p) for p in enu]
        ok = np.array([r[0] for r in rows]) & (rng.random(len(rows)) >= extra_loss_probability)
        pr = np.array([r[1] for r in rows])
        ps = np.array([r[2] for r in rows])
        rssi, snr = lora.sx1278_rssi_snr(pr, ps)
        return FakePackets(ok, np.where(ok, rssi, np.nan), np.where(ok, snr, np.nan),
                           np.where(ok, pr, -1), np.where(ok, ps, 0))


def read_frames(port: serial.Serial, count: int, timeout_s: float = 5.0,
                decoder: FrameDecoder | None = None) -> list[Frame]:
    dec = decoder or FrameDecoder()
    frames: list[Frame] = []
    deadline = time.monotonic() + timeout_s
    while len(frames) < count and time.monotonic() < deadline:
        frames += dec.feed(port.read(4096))
    return frames


@pytest.fixture
def pty_reader(tmp_path):
    """A PtyPort with a symlink, and pyserial opened on the symlink (before anything is written)."""
    port = PtyPort(link_path=tmp_path / "ttyLORA0")
    reader = serial.Serial(str(port.path), baudrate=115200, timeout=0.05)
    try:
        yield port, reader
    finally:
        reader.close()
        port.close()


@pytest.fixture
def fake_channel():
    """The FakeChannel class (a factory: ``fake_channel(tx_enu_m=..., range_m=...)``)."""
    return FakeChannel


@pytest.fixture
def frame_reader():
    """``frame_reader(serial_port, count, timeout_s=5, decoder=None) -> list[Frame]``."""
    return read_frames
