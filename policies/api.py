"""The policy interface shared by the gymnasium environment and the companion.

A policy sees only what a real drone sees: the history of slot observations (its own
measured positions and the LoRa reports). The oracle is the one exception; it reads the
truth from the context and refuses to run when ``ctx.simulation`` is false.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum
from typing import Any, Protocol, runtime_checkable

import numpy as np


class Move(IntEnum):
    """The paper's discrete action set, in the paper's order."""

    E = 0
    W = 1
    N = 2
    S = 3
    H = 4


#: unit east/north vector of each move
MOVE_EN = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [0.0, 0.0]])


@dataclass(frozen=True)
class SlotObservation:
    """What one slot delivered, as the companion (or the environment) measured it."""

    slot: int
    """slot index since the search started (0 = first slot)"""
    t_s: float
    """vehicle time at the slot boundary, seconds"""
    pos_enu_m: tuple[float, float, float]
    """measured drone position (east, north, up) relative to home, metres"""
    received: bool
    """a beacon report arrived in this slot"""
    rssi_dbm: float = math.nan
    """SX1278 packet RSSI, nan when lost"""
    snr_db: float = math.nan
    """SX1278 packet SNR, nan when lost"""
    prx_dbm: float = math.nan
    """received power from the companion's formula, nan when lost"""
    last_move: int = int(Move.H)
    """the move commanded in the previous slot"""


@dataclass(frozen=True)
class SearchContext:
    """Everything a policy may know before the first slot."""

    slot_s: float = 2.0
    speed_m_s: float = 20.0
    altitude_m: float = 300.0
    start_enu_m: tuple[float, float] = (0.0, 0.0)
    fence_center_en_m: tuple[float, float] = (0.0, 0.0)
    fence_radius_m: float = 20000.0
    found_radius_m: float = 50.0
    max_slots: int = 600
    simulation: bool = False
    """true only inside the simulator; the oracle refuses to run otherwise"""
    truth_en_m: tuple[float, float] | None = None
    """the person's true position; only the oracle may read it, only in simulation"""
    radio: dict[str, float] = field(default_factory=dict)
    """optional nominal radio facts (tx_power_dbm, sf, bw_hz, freq_mhz) a policy may use as priors"""
    vehicle: dict[str, float] = field(default_factory=dict)
    """optional facts of the vehicle's velocity response a policy may plan its stops with:
    ``accel_m_s2`` (horizontal acceleration limit, PX4 MPC_ACC_HOR) and ``tau_s`` (the
    velocity loop's time constant). ``accel_m_s2`` = inf: the ideal move stated (the
    environment's slot move, the commanded velocity at once). Empty: a response not known,
    planned as the ideal move."""
    look_feedback: bool = False
    """true where a look (hover + ``Command.found``) that finds nobody is reported back by the
    search going on (the simulator's judge, or a camera / rescuer confirming): a policy asked
    again after a look may then treat the place as searched. In the companion it is true only
    with ``look_confirm = "simulated-camera"`` (``companion.policy_loader``); without a camera
    nothing confirms a look, so being asked again says nothing about the place."""
    terrain: Any = field(default=None, compare=False, repr=False)
    """optional height map of the search area in the same (east, north) frame, home at
    (0, 0), heights above the datum ``altitude_m`` is measured from: ``height_at(east,
    north)`` and ``fresnel_nu(tx, rx, wavelength)`` like :class:`sitl.world.terrain.Terrain`
    (a public DEM in the field); ``fresnel_fan(tx, altitude, wavelength)``, where offered, is
    used to ask the same rays every slot faster. Not part of a flight record; a policy must
    work without it."""


@dataclass(frozen=True)
class Command:
    """A policy's decision for the next slot."""

    vel_en_m_s: tuple[float, float]
    """horizontal velocity setpoint (east, north), m/s"""
    move: int | None = None
    """the discrete move, when the policy thinks in moves"""
    found: bool = False
    """the policy declares the person found (the drone hovers over the estimate)"""
    info: dict[str, Any] = field(default_factory=dict)
    """policy internals for the flight record (JSON-serialisable)"""

    @staticmethod
    def from_move(move: int, speed_m_s: float, found: bool = False, **info: Any) -> Command:
        v = MOVE_EN[int(move)] * speed_m_s
        return Command((float(v[0]), float(v[1])), int(move), found, dict(info))


@dataclass(frozen=True)
class Estimate:
    """Where the policy believes the person is."""

    east_m: float
    north_m: float
    radius95_m: float


@runtime_checkable
class Policy(Protocol):
    """What the environment's harness and the companion call. A policy may also offer
    ``background()``: work that no decision of this slot needs, which the companion starts
    (in another thread) once the slot's setpoint is out, so that it is not between a report
    and its setpoint; ``act`` must give the same commands whether it was called or not."""

    name: str

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None: ...

    def act(self, history: list[SlotObservation]) -> Command: ...

    def estimate(self) -> Estimate | None: ...
