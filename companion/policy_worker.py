"""Asking the policy off the event loop: each decision in a daemon thread with a deadline, and
the policy's ``background()`` (where it has one) once the slot's setpoint is out.

The policy is reset in a thread of its own too, which has ended by the first decision: with
glibc each thread allocates from an arena, an ended thread's arena goes to the next thread
started, and the first decision then reuses the memory the reset touched. Reset in the event
loop's thread, the first decision's thread got a fresh arena and spent about 5 ms of CPU
(1,300 page faults) mapping it, half its time (``docs/RESULTS.md``, twenty-eighth round).

A decision that misses its deadline keeps running: the next slot waits on the same call
instead of starting a second one beside it, and takes its command (also when it ended in
between: every ``act()`` call's command is used once, so that a replay asking the policy the
same calls in the same order meets the same policy state). ``history_len`` says which history
the command returned was computed on: the flight record keeps it, and replay asks the policy
at that length. What ``act()`` raises is raised by ``decide``; what ``background()`` raises is
raised by the next ``decide``. Daemon threads: a policy that never returns cannot keep the
process from exiting.
"""

from __future__ import annotations

import asyncio
import threading
import time
from typing import Any

from companion.policy_loader import reset_policy
from policies.api import SearchContext, SlotObservation


def _settle(future: asyncio.Future, result: Any, error: BaseException | None) -> None:
    if future.done():
        return
    if error is not None:
        future.set_exception(error)
    else:
        future.set_result(result)


class PolicyWorker:
    def __init__(self, policy: Any) -> None:
        self.policy = policy
        self._pending: tuple[asyncio.Future, int] | None = None
        """the decision that missed its deadline (running or ended since), with the length of
        the history it was asked on; the next ``decide`` returns it"""
        self.history_len: int | None = None
        """the length of the history the command last returned by ``decide`` was computed on:
        shorter than the history passed when it is a late decision carried over"""
        self._background_error: Exception | None = None
        """what the policy's ``background()`` raised (the next decision raises it)"""
        self.abandoned = 0
        """decisions (or a reset) that finished after the event loop had closed (a mission that
        ended while one was late): nobody was waiting for them, and they are dropped"""
        self.last_act_s: tuple[float, float] | None = None
        """(wall, CPU) seconds of the last finished ``act()``, timed inside its thread: the CPU
        is the policy's own compute, the wall minus it is waiting for a core or the GIL"""

    def _start(self, call: Any, name: str) -> tuple[asyncio.Future, threading.Thread]:
        """``call()`` in a daemon thread started for it: a future of the running loop that its
        result or exception settles, and the thread. A call that ends after the loop has closed
        (the mission ended with it out) is counted in ``abandoned`` and dropped."""
        loop = asyncio.get_running_loop()
        future = loop.create_future()

        def work() -> None:
            try:
                result, error = call(), None
            except Exception as exc:  # noqa: BLE001 - handed to the loop, raised there
                result, error = None, exc
            try:
                loop.call_soon_threadsafe(_settle, future, result, error)
            except RuntimeError:  # the loop is closed
                self.abandoned += 1

        thread = threading.Thread(target=work, name=name, daemon=True)
        thread.start()
        return future, thread

    async def reset(self, ctx: SearchContext, seed: int) -> None:
        """Reset the policy for a search (``reset_policy``) in a thread started and ended for
        it, as each decision runs in one (see the module's note); raises what the reset raised."""
        future, thread = self._start(lambda: reset_policy(self.policy, ctx, seed), "policy-reset")
        await future  # (cancelled, the mission stopping: the daemon thread is left to finish)
        # it has only to return: ended, its arena free, before the first decision's thread
        # starts (joined here, not from an executor thread, which would take that arena)
        thread.join(1.0)

    async def decide(self, history: list[SlotObservation], timeout_s: float) -> Any | None:
        """The policy's command for ``history``; None when it is not done within ``timeout_s``
        (wall). Raises what ``act()`` raised, or what the last ``background()`` did."""
        if self._background_error is not None:
            exc, self._background_error = self._background_error, None
            raise exc
        self.history_len = None
        if self._pending is not None:  # the late call: waited on again, or its ended result taken
            future, n = self._pending
        else:
            snapshot = list(history)
            n = len(snapshot)
            self.last_act_s = None

            def act() -> Any:
                t_wall, t_cpu = time.perf_counter(), time.thread_time()
                try:
                    return self.policy.act(snapshot)
                finally:
                    self.last_act_s = (time.perf_counter() - t_wall, time.thread_time() - t_cpu)

            future, _ = self._start(act, "policy")
        self._pending = None
        try:
            result = await asyncio.wait_for(asyncio.shield(future), timeout=timeout_s)
        except TimeoutError:
            self._pending = (future, n)
            return None
        self.history_len = n
        return result

    def background(self) -> None:
        """Start the policy's work that no decision of this slot needs (``background()``, where
        it has one: bayes's whole-area grid under a refined one); call it once the setpoint is
        out."""
        work = getattr(self.policy, "background", None)
        if work is None:
            return

        def run() -> None:
            try:
                work()
            except Exception as exc:  # noqa: BLE001 - handed to the next decision, raised there
                self._background_error = exc

        threading.Thread(target=run, name="policy-background", daemon=True).start()
