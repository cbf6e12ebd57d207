"""Fixtures for the firmware tests: one build of the boards and the harness, a lorasim factory,
and a small deterministic channel for comparing the firmware with the Python twins."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pytest

from sitl.link.simavr_bridge import Lorasim, build_firmware, elf_path


def pytest_configure(config) -> None:
    config.addinivalue_line("markers", "slow: a test that takes more than a few seconds (still runs in CI)")


@pytest.fixture(scope="session")
def firmware_built() -> None:
    """``make -C firmware all sim`` happened (no-op when up to date)."""
    build_firmware()


@pytest.fixture
def lorasim(firmware_built):
    """Factory: ``lorasim("node", "flgw")`` starts those boards; every one started is closed after the test."""
    started: list[Lorasim] = []

    def start(*boards: str) -> Lorasim:
        sim = Lorasim({b: elf_path(b) for b in boards})
        started.append(sim)
        return sim

    yield start
    for sim in started:
        sim.close()


@dataclass(frozen=True)
class Packets:
    received: np.ndarray
    pkt_rssi: np.ndarray
    pkt_snr: np.ndarray


class RangeChannel:
    """Beacon heard within ``range_m`` of ``tx_enu_m``; PktRssiValue falls 1 per 25 m, SNR crosses zero.

    Deterministic apart from ``extra_loss_probability`` (drawn from the rng like the real Channel)."""

    def __init__(self, tx_enu_m=(0.0, 0.0, 0.0), range_m: float = 2500.0) -> None:
        self.tx = np.asarray(tx_enu_m, dtype=float)
        self.range_m = range_m

    def sample(self, drone_enu_m, rng, extra_loss_probability: float = 0.0) -> Packets:
        enu = np.atleast_2d(np.asarray(drone_enu_m, dtype=float))
        d = np.linalg.norm(enu - self.tx, axis=1)
        ok = (d <= self.range_m) & (rng.random(len(d)) >= extra_loss_probability)
        pkt_rssi = np.clip(120 - d / 25.0, 0, 255).astype(int)
        pkt_snr = np.clip(np.round(40 - d / 40.0), -128, 127).astype(int)
        return Packets(ok, np.where(ok, pkt_rssi, -1), np.where(ok, pkt_snr, 0))


@pytest.fixture
def range_channel():
    return RangeChannel
