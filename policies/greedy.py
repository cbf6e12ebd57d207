"""The paper's greedy policy: sense phases and action phases.

Exact rules (the paper gives the outline; the details are ours):

* Before every slot that is not inside a sense phase, the policy draws ``u`` from its own
  generator: with probability ``p_sense`` (0.1), or always before its first sense phase,
  it starts a *sense phase*; otherwise it spends the slot in the *action phase*.
* A sense phase is 12 slots: N, N, N, E, E, E, S, S, S, W, W, W (the drone flies a square
  and returns to where it began). The received power of each leg is the mean P_rx of the
  reports at the end of its three slots (lost beacons are left out; a leg with none
  scores -inf).
* An action slot moves one step in the direction of the leg with the highest mean power
  in the last sense phase (ties: the first in N, E, S, W order).
* Declared found: in an action slot, when the newest P_rx is at least ``target_dbm``, the
  policy hovers and declares found (the paper's target reward R_target). By default the
  target is the free-space power at the slant range over the found radius minus 6 dB,
  from the nominal radio facts in the context. If the search goes on after such a hover
  (the look failed), it does not declare again for ``cooldown_slots`` slots.
"""

from __future__ import annotations

import math

import numpy as np

from policies.api import Command, Estimate, Move, SearchContext, SlotObservation

SENSE_LEGS = (Move.N, Move.E, Move.S, Move.W)
LEG_SLOTS = 3


def free_space_dbm(ctx: SearchContext, slant_m: float) -> float:
    radio = ctx.radio
    tx = radio.get("tx_power_dbm", 14.0)
    freq_hz = radio.get("freq_mhz", 433.0) * 1e6
    lam = 299_792_458.0 / freq_hz
    return tx + 2 * 2.15 - 20.0 * math.log10(4.0 * math.pi * slant_m / lam)


class GreedyPolicy:
    name = "greedy"

    def __init__(self, seed: int | None = 0, p_sense: float = 0.1, target_dbm: float | None = None,
                 target_margin_db: float = 6.0, cooldown_slots: int = 12):
        if not 0.0 <= p_sense <= 1.0:
            raise ValueError(f"greedy: p_sense must be in [0, 1], got {p_sense!r}")
        self.p_sense = p_sense
        self._target_arg = target_dbm
        self.target_margin_db = target_margin_db
        self.cooldown_slots = int(cooldown_slots)
        self._seed = seed
        self.reset(SearchContext(), seed)

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.ctx = ctx
        self.rng = np.random.default_rng(self._seed if seed is None else seed)
        self.plan: list[int] = []
        self.plan_kind: list[str] = []
        self.leg_power: dict[int, list[float]] = {}
        self.best: int | None = None
        self.pending: tuple[str, int] | None = None
        self.cooldown = 0
        self.declared = False
        self.target_dbm = self._target_arg if self._target_arg is not None else \
            free_space_dbm(ctx, math.hypot(ctx.altitude_m, ctx.found_radius_m)) - self.target_margin_db
        self.phase_log: list[str] = []

    def _record(self, obs: SlotObservation) -> None:
        """Credit the newest report to the sense leg that produced it."""
        if self.pending is None:
            return
        kind, leg = self.pending
        if kind in ("sense", "sense_end") and obs.received and math.isfinite(obs.prx_dbm):
            self.leg_power.setdefault(leg, []).append(obs.prx_dbm)
        if kind == "sense_end":
            means = {m: (float(np.mean(self.leg_power[m])) if self.leg_power.get(m) else -math.inf)
                     for m in SENSE_LEGS}
            self.best = int(max(SENSE_LEGS, key=lambda m: means[m]))

    def act(self, history: list[SlotObservation]) -> Command:
        newest = history[-1]
        self._record(newest)
        # the slot before this call ends: one cooldown slot has passed, unless that slot was the
        # failed look itself, which starts the count (no declaration in the next cooldown_slots)
        self.cooldown = max(0, self.cooldown - 1)
        if self.declared:
            self.declared = False
            self.cooldown = self.cooldown_slots
        if not self.plan:
            if self.best is None or self.rng.random() < self.p_sense:
                self.leg_power = {}
                for m in SENSE_LEGS:
                    self.plan += [int(m)] * LEG_SLOTS
                    self.plan_kind += ["sense"] * LEG_SLOTS
                self.plan_kind[-1] = "sense_end"
            else:
                if (self.cooldown == 0 and newest.received and math.isfinite(newest.prx_dbm)
                        and newest.prx_dbm >= self.target_dbm):
                    self.declared = True
                    self.pending = ("found", int(Move.H))
                    self.phase_log.append("found")
                    return Command.from_move(Move.H, self.ctx.speed_m_s, True, phase="found")
                self.pending = ("action", self.best)
                self.phase_log.append("action")
                return Command.from_move(self.best, self.ctx.speed_m_s, False, phase="action")
        move = self.plan.pop(0)
        kind = self.plan_kind.pop(0)
        self.pending = (kind, move)
        self.phase_log.append("sense")
        return Command.from_move(move, self.ctx.speed_m_s, False, phase="sense")

    def estimate(self) -> Estimate | None:
        return None
