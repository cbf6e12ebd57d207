"""Run one ``Policy`` object through one search on a :class:`~policies.tasks.Task`.

This is the loop the evaluation uses: the policy gets ``SlotObservation`` histories in
physical units (exactly what the companion hands it from real reports) and returns
``Command``s; the slot physics and the found rule are those of ``LoRaSAR-v0``, and the
random draws follow the same order, so a rollout seeded ``s`` sees the same first report
as ``LoRaSAREnv.reset(seed=s)`` with the same ``start_mode``.

Found rule: the search ends at the first slot at whose end the drone is within the
found radius having hovered in that slot, where hovering is ``Command.move == Move.H``,
``Command.found``, or a commanded speed of at most 10 % of the search speed. A hover
that does not end the search is a failed look: the policy is simply asked again.

Slot dynamics (``dynamics``): ``"ideal"`` is the environment's move (the commanded velocity
for the whole slot, no transient); ``"multicopter"`` flies each slot through the SITL
vehicle's own point-mass kinematics (``sitl.world.kinematics``: a 0.5 s velocity loop
limited to MPC_ACC_HOR = 5 m/s^2), so a turn or a stop costs what it costs in the closed
loop: a reversal at 20 m/s takes 8 s, four slots. The reports are then taken where the
vehicle really is at each slot's end, and the policy's ``SearchContext.vehicle`` states that
response (``accel_m_s2``, ``tau_s``), as the companion states its vehicle's.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, field

import numpy as np
from gymnasium.utils import seeding

from policies.api import Command, Move, SlotObservation
from policies.env import draw_start
from policies.tasks import HOVER_SPEED_FRACTION, Task


@dataclass
class EpisodeResult:
    """One search, slot by slot (index 0 = the report at the start, before any command)."""

    found: bool
    slots: int
    """slots to find (the hover slot counted); max_slots + 1 when not found"""
    pos_en_m: np.ndarray
    """(T + 1, 2) drone positions at the end of each slot"""
    prx_dbm: np.ndarray
    """(T + 1,) received power, nan when lost"""
    distance_m: np.ndarray
    """(T + 1,) horizontal distance to the person"""
    estimate_error_m: float
    """distance from the policy's final estimate to the truth (nan when it gave none)"""
    estimate_radius95_m: float
    decision_s: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """wall time of every ``act`` call, seconds"""


def is_hover(cmd: Command, speed_m_s: float) -> bool:
    if cmd.found or (cmd.move is not None and int(cmd.move) == Move.H):
        return True
    return math.hypot(*cmd.vel_en_m_s) <= HOVER_SPEED_FRACTION * speed_m_s


def _obs(slot: int, task: Task, pos: np.ndarray, rep: dict[str, np.ndarray], last_move: int) -> SlotObservation:
    return SlotObservation(
        slot=slot, t_s=slot * task.slot_s, pos_enu_m=(float(pos[0]), float(pos[1]), task.altitude_m),
        received=bool(rep["received"][0]), rssi_dbm=float(rep["rssi_dbm"][0]), snr_db=float(rep["snr_db"][0]),
        prx_dbm=float(rep["prx_dbm"][0]), last_move=int(last_move),
    )


DYNAMICS = ("ideal", "multicopter")


class _Multicopter:
    """The SITL vehicle's horizontal kinematics over one slot (``dynamics="multicopter"``)."""

    def __init__(self, task: Task, start: np.ndarray):
        from sitl.world import kinematics as kin

        self.kin, self.task = kin, task
        self.params = kin.MulticopterParams(max_speed_xy_m_s=task.speed_m_s)
        self.state = kin.MulticopterState.at(start, self.params, alt_m=task.altitude_m)
        self.steps = max(1, int(round(task.slot_s / kin.STEP_S)))

    @staticmethod
    def facts() -> dict[str, float]:
        """The vehicle's response as ``SearchContext.vehicle`` states it."""
        from sitl.world import kinematics as kin

        p = kin.MulticopterParams()
        return {"accel_m_s2": p.accel_xy_m_s2, "tau_s": p.tau_xy_s}

    def move(self, vel: np.ndarray) -> np.ndarray:
        sp = np.asarray(vel, dtype=float)[None]
        dt = self.task.slot_s / self.steps
        for _ in range(self.steps):
            self.state = self.kin.step(self.state, sp, dt, self.params, alt_sp_m=self.task.altitude_m)
        pos = self.state.pos_enu_m[0, :2]
        clipped = self.task.clip_to_fence(pos[None])[0]
        if not np.allclose(clipped, pos):  # the geofence: held at its edge, the outward speed gone
            self.state.pos_enu_m[0, :2] = clipped
            r = clipped - np.asarray(self.task.fence_center_en_m, dtype=float)
            u = r / max(float(np.hypot(*r)), 1e-9)
            v = self.state.vel_enu_m_s[0, :2]
            self.state.vel_enu_m_s[0, :2] = v - max(float(v @ u), 0.0) * u
        return self.state.pos_enu_m[0, :2].copy()


POLICY_STREAM = 1
"""the policy's spawn key beside the search's seed (:func:`policy_seed_for`)"""


def policy_seed_for(seed: int) -> int:
    """The policy's seed for a search seeded ``seed``: a stream of its own. The world's generator
    is PCG64 seeded with ``seed`` itself, and so is a policy's given the same integer: the policy's
    k-th draw would then be the world's k-th (the first picks the start bearing)."""
    return int(np.random.SeedSequence([int(seed), POLICY_STREAM]).generate_state(1)[0])


def run_episode(policy, task: Task, seed: int, start_mode: str = "scenario", policy_seed: int | None = None,
                max_slots: int | None = None, dynamics: str = "ideal") -> EpisodeResult:
    """Fly ``policy`` on ``task``; world randomness from ``seed``, the policy's from ``policy_seed``
    (by default :func:`policy_seed_for` ``(seed)``, independent of the world's);
    ``dynamics``: "ideal" (the environment's slot move) or "multicopter" (the SITL vehicle's)."""
    if dynamics not in DYNAMICS:
        raise ValueError(f"run_episode: dynamics must be one of {DYNAMICS}, got {dynamics!r}")
    rng, _ = seeding.np_random(seed)
    start = draw_start(task, start_mode, rng)
    limit = task.max_slots if max_slots is None else int(max_slots)
    ctx = task.context(simulation=True, with_truth=getattr(policy, "needs_truth", False))
    # the start, and the vehicle's response: the multicopter's, as the companion tells the policy
    # its own, or the ideal move's (the velocity changed at once: an unbounded acceleration)
    vehicle = {"vehicle": _Multicopter.facts() if dynamics == "multicopter" else {"accel_m_s2": math.inf}}
    ctx = type(ctx)(**{**ctx.__dict__, "start_enu_m": (float(start[0]), float(start[1])), **vehicle})
    policy.reset(ctx, seed=policy_seed_for(seed) if policy_seed is None else int(policy_seed))
    pos = start.copy()
    vehicle = _Multicopter(task, start) if dynamics == "multicopter" else None
    rep = task.observe(pos[None], rng)
    history = [_obs(0, task, pos, rep, Move.H)]
    positions, prx = [pos.copy()], [history[0].prx_dbm]
    decision_s = []
    found = False
    slot = 0
    while slot < limit:
        t0 = time.perf_counter()
        cmd = policy.act(history)
        decision_s.append(time.perf_counter() - t0)
        hover = is_hover(cmd, task.speed_m_s)
        vel = np.zeros(2) if hover else np.asarray(cmd.vel_en_m_s, dtype=float)
        pos = task.move(pos[None], vel[None])[0] if vehicle is None else vehicle.move(vel)
        slot += 1
        rep = task.observe(pos[None], rng)
        move = int(cmd.move) if cmd.move is not None else (int(Move.H) if hover else -1)
        history.append(_obs(slot, task, pos, rep, move))
        positions.append(pos.copy())
        prx.append(history[-1].prx_dbm)
        if hover and float(task.distance_m(pos)) <= task.found_radius_m:
            found = True
            break
    pos_arr = np.array(positions)
    est = policy.estimate()
    if est is None:
        err, r95 = math.nan, math.nan
    else:
        err = math.dist((est.east_m, est.north_m), task.person_en_m)
        r95 = float(est.radius95_m)
    return EpisodeResult(
        found=found, slots=slot if found else limit + 1, pos_en_m=pos_arr, prx_dbm=np.array(prx),
        distance_m=task.distance_m(pos_arr), estimate_error_m=err, estimate_radius95_m=r95,
        decision_s=np.array(decision_s),
    )
