"""Tiny policies for the companion tests (loaded by path: ``tests/companion/policies_for_tests.py:Name``)."""

from __future__ import annotations

import threading
import time

import numpy as np

from policies.api import Command, Estimate, Move, SearchContext, SlotObservation


class AlwaysEast:
    """Says "east" every slot: the geofence must stop it."""

    name = "always_east"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.speed = ctx.speed_m_s

    def act(self, history: list[SlotObservation]) -> Command:
        return Command.from_move(Move.E, self.speed)

    def estimate(self) -> Estimate | None:
        return None


class EastWithMap(AlwaysEast):
    """AlwaysEast that says it reads the height map (as bayes does)."""

    name = "east_with_map"
    uses_terrain = True

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        super().reset(ctx, seed)
        self.terrain = ctx.terrain


class EastWithGuess(AlwaysEast):
    """AlwaysEast with an estimate it never declares found: a search that ends without a find."""

    name = "east_with_guess"

    def estimate(self) -> Estimate | None:
        return Estimate(500.0, -200.0, 120.0)


class RandomWalk:
    """Seeded random moves, depending on the whole history: replay must reproduce them exactly."""

    name = "random_walk"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.speed = ctx.speed_m_s
        self.rng = np.random.default_rng(seed)

    def act(self, history: list[SlotObservation]) -> Command:
        received = sum(1 for h in history if h.received)
        move = int(self.rng.integers(0, 4) + received) % 4
        return Command.from_move(move, self.speed, received=received)

    def estimate(self) -> Estimate | None:
        return None


class StallAt:
    """Hovers, but stalls for 30 s of wall time on its third decision: the watchdog must act."""

    name = "stall"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.calls = 0

    def act(self, history: list[SlotObservation]) -> Command:
        self.calls += 1
        if self.calls == 3:
            time.sleep(30.0)
        return Command.from_move(Move.H, 0.0)

    def estimate(self) -> Estimate | None:
        return None


class RaisesAt:
    """Raises on its fourth decision: the companion must Hold and report, not crash."""

    name = "raises"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.calls = 0
        self.speed = ctx.speed_m_s

    def act(self, history: list[SlotObservation]) -> Command:
        self.calls += 1
        if self.calls == 4:
            raise ZeroDivisionError("policy bug on purpose")
        return Command.from_move(Move.N, self.speed)

    def estimate(self) -> Estimate | None:
        return None


class BackgroundRaisesAt:
    """Flies north, but its background work (called once each setpoint is out) raises on its
    third call: the next decision must fail like a raising act(), Hold and report."""

    name = "background_raises"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.calls = 0
        self.speed = ctx.speed_m_s

    def act(self, history: list[SlotObservation]) -> Command:
        return Command.from_move(Move.N, self.speed)

    def background(self) -> None:
        self.calls += 1
        if self.calls == 3:
            raise KeyError("background bug on purpose")

    def estimate(self) -> Estimate | None:
        return None


class SlowOnceRandomWalk(RandomWalk):
    """RandomWalk whose third ``act()`` does not return until its ``release`` event is set, when a
    test has given it one: the test sets it once the companion has given up waiting for that
    decision (it is late, whatever the machine's load), so the next slot flies it (carried over).
    Without an event (replay's fresh instance) it answers at once; replay must ask the policy what
    it was asked. An event never set lets go after ``hold_s`` of wall time."""

    name = "slow_once_random_walk"
    hold_s = 30.0

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        super().reset(ctx, seed)
        self.calls = 0

    def act(self, history: list[SlotObservation]) -> Command:
        self.calls += 1
        release = getattr(self, "release", None)
        if self.calls == 3 and release is not None:
            release.wait(self.hold_s)
        return super().act(history)


class ResetRaises:
    """Cannot start a search (its reset raises): the companion must stop before arming."""

    name = "reset_raises"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        raise RuntimeError("no map for this area")

    def act(self, history: list[SlotObservation]) -> Command:
        return Command.from_move(Move.H, 0.0)

    def estimate(self) -> Estimate | None:
        return None


class NeedsTruth(AlwaysEast):
    """Flies on the ground truth, as the oracle does: refused outside simulation."""

    name = "needs_truth"
    needs_truth = True


class RecordsResets(AlwaysEast):
    """Keeps the start position of every reset it is given, in order."""

    name = "records_resets"

    def __init__(self) -> None:
        self.starts: list[tuple[float, float]] = []

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        super().reset(ctx, seed)
        self.starts.append(tuple(ctx.start_enu_m))


class StopSignalOnThird:
    """East each slot; while it works out its third decision (north) the operator's SIGTERM
    comes: the companion must not fly that decision, it Holds."""

    name = "stop_signal_on_third"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.calls = 0
        self.speed = ctx.speed_m_s

    def act(self, history: list[SlotObservation]) -> Command:
        import os
        import signal

        self.calls += 1
        if self.calls == 3:
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.3)  # the signal is handled before this decision is handed back
            return Command.from_move(Move.N, self.speed)
        return Command.from_move(Move.E, self.speed)

    def estimate(self) -> Estimate | None:
        return None


class HangsOnSecondReset(AlwaysEast):
    """Resets before arming, then hangs in the reset at the search start (the drone in offboard
    meanwhile); ``SIGTERM_TOO`` sends the operator's SIGTERM first."""

    name = "hangs_on_second_reset"
    SIGTERM_TOO = False

    def __init__(self) -> None:
        self.resets = 0

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        self.resets += 1
        if self.resets == 2:
            if self.SIGTERM_TOO:
                import os
                import signal

                os.kill(os.getpid(), signal.SIGTERM)
            threading.Event().wait(20.0)  # (a daemon thread: it ends on its own after the test)
        super().reset(ctx, seed)


class SigtermInSecondReset(HangsOnSecondReset):
    name = "sigterm_in_second_reset"
    SIGTERM_TOO = True


class FoundNoEstimate(AlwaysEast):
    """Declares found on its third decision and has no estimate (as greedy, rl and meta)."""

    name = "found_no_estimate"

    def reset(self, ctx: SearchContext, seed: int | None = None) -> None:
        super().reset(ctx, seed)
        self.calls = 0

    def act(self, history: list[SlotObservation]) -> Command:
        self.calls += 1
        if self.calls >= 3:
            return Command((0.0, 0.0), Move.H, True, {})
        return super().act(history)

    def estimate(self) -> Estimate | None:
        return None
