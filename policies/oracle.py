"""The oracle: straight flight at the search speed to the person's true position.

The physical limit every other policy is measured against (the paper's "optimal"
policy). It is the one policy that reads the truth, so it refuses to run outside the
simulator.
"""

from __future__ import annotations

import math

from policies.api import Command, Estimate, Move, SearchContext, SlotObservation


class OracleUnavailable(RuntimeError):
    """The oracle was asked to fly without the simulator's ground truth."""


class OraclePolicy:
    """Fly straight at v towards ``ctx.truth_en_m``; hover (found) once within the found radius.

    The last move is shortened to land on the person, so it needs
    ``ceil((d - found_radius) / (v * tau)) + 1`` slots, the hover slot included.
    """

    name = "oracle"
    needs_truth = True

    def __init__(self, seed: int | None = None):
        self._ctx: SearchContext | None = None

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        if not ctx.simulation:
            raise OracleUnavailable("oracle policy: refused outside simulation (SearchContext.simulation is false)")
        if ctx.truth_en_m is None:
            raise OracleUnavailable("oracle policy: SearchContext.truth_en_m is not set; the oracle needs the truth")
        self._ctx = ctx

    def act(self, history: list[SlotObservation]) -> Command:
        if self._ctx is None:
            raise RuntimeError("oracle policy: reset() before act()")
        ctx = self._ctx
        east, north = history[-1].pos_enu_m[0], history[-1].pos_enu_m[1]
        de, dn = ctx.truth_en_m[0] - east, ctx.truth_en_m[1] - north
        dist_m = math.hypot(de, dn)
        if dist_m <= ctx.found_radius_m:
            return Command((0.0, 0.0), int(Move.H), True, {"distance_m": dist_m})
        speed = min(ctx.speed_m_s, dist_m / ctx.slot_s)
        return Command((de / dist_m * speed, dn / dist_m * speed), None, False, {"distance_m": dist_m})

    def estimate(self) -> Estimate | None:
        if self._ctx is None or self._ctx.truth_en_m is None:
            return None
        return Estimate(self._ctx.truth_en_m[0], self._ctx.truth_en_m[1], 0.0)
