"""``PolicyWorker``: the policy asked off the event loop, with a deadline, and its background work."""

from __future__ import annotations

import asyncio
import threading
import time

import pytest

from companion.policy_worker import PolicyWorker


class _Slow:
    """act() blocks until released; counts its calls; background() raises when told to."""

    def __init__(self):
        self.calls = 0
        self.returned = threading.Event()
        self.release = threading.Event()
        self.background_calls = 0
        self.fail_background = False

    def act(self, history):
        self.calls += 1
        if not self.release.wait(5.0):
            raise RuntimeError("never released")
        self.returned.set()
        return ("cmd", len(history))

    def background(self):
        self.background_calls += 1
        if self.fail_background:
            raise KeyError("background failed")


def test_a_late_decision_is_waited_on_again_not_asked_twice():
    pol = _Slow()
    worker = PolicyWorker(pol)

    async def run():
        assert await worker.decide([1, 2], timeout_s=0.05) is None  # late
        pol.release.set()
        late = await worker.decide([1, 2, 3], timeout_s=2.0)  # the same call, not a second one
        fresh = await worker.decide([1, 2, 3, 4], timeout_s=2.0)
        return late, fresh

    late, fresh = asyncio.run(run())
    assert late == ("cmd", 2) and fresh == ("cmd", 4) and pol.calls == 2


def test_what_act_or_background_raises_comes_out_of_decide():
    pol = _Slow()
    pol.release.set()
    worker = PolicyWorker(pol)

    async def run():
        assert await worker.decide([1], timeout_s=2.0) == ("cmd", 1)
        pol.fail_background = True
        worker.background()
        for _ in range(100):  # the background thread runs on its own
            if worker._background_error is not None:
                break
            await asyncio.sleep(0.01)
        with pytest.raises(KeyError, match="background failed"):
            await worker.decide([1, 2], timeout_s=2.0)
        assert pol.calls == 1  # the failed background's decision never asked the policy
        return await worker.decide([1, 2], timeout_s=2.0)  # raised once, then it decides again

    assert asyncio.run(run()) == ("cmd", 2)

    class Raises:
        def act(self, history):
            raise ZeroDivisionError("act failed")

    async def ask():
        w = PolicyWorker(Raises())
        w.background()  # a policy without background(): nothing to start
        return await w.decide([1], timeout_s=2.0)

    with pytest.raises(ZeroDivisionError, match="act failed"):
        asyncio.run(ask())


def test_the_decision_is_timed_in_its_thread_wall_and_cpu_apart():
    """``last_act_s``: a policy that waits (a sleep, or a core it does not get) shows wall time
    without CPU time; one that computes shows CPU time; a late call has none until it ends."""

    class Sleeps:
        def act(self, history):
            threading.Event().wait(0.2)
            return "slept"

    class Computes:
        def act(self, history):
            t0 = time.thread_time()
            while time.thread_time() - t0 < 0.05:
                pass
            return "computed"

    async def run(policy, timeout_s):
        w = PolicyWorker(policy)
        return await w.decide([1], timeout_s=timeout_s), w.last_act_s, w

    out, (wall, cpu), _ = asyncio.run(run(Sleeps(), 2.0))
    assert out == "slept" and wall >= 0.2 and cpu < 0.1
    out, (wall, cpu), _ = asyncio.run(run(Computes(), 2.0))
    assert out == "computed" and cpu >= 0.05 and wall >= cpu
    out, timing, _ = asyncio.run(run(Sleeps(), 0.01))
    assert out is None and timing is None  # late: not timed yet


def test_a_decision_that_finishes_after_the_loop_closed_is_dropped_quietly():
    # a mission can end (its event loop closed) while a late decision is still computing; the
    # thread must not die on the closed loop when the policy finally answers
    pol = _Slow()
    worker = PolicyWorker(pol)
    raised: list[BaseException] = []
    old_hook = threading.excepthook
    threading.excepthook = lambda args: raised.append(args.exc_value)
    try:
        async def run():
            assert await worker.decide([1], timeout_s=0.05) is None  # late, still computing

        asyncio.run(run())  # the loop closes with the decision out
        pol.release.set()
        for _ in range(200):
            if worker.abandoned:
                break
            time.sleep(0.01)
    finally:
        threading.excepthook = old_hook
    assert worker.abandoned == 1 and raised == [] and pol.calls == 1


def test_reset_runs_in_a_thread_of_its_own_that_has_ended_when_it_returns():
    """The first decision's thread reuses the memory the reset touched only if the reset ran
    in another thread that has ended (glibc hands an ended thread's arena to the next one)."""
    seen = {}

    class Resets:
        def reset(self, ctx, seed=None):
            seen["thread"] = threading.current_thread()
            seen["args"] = (ctx, seed)

        def act(self, history):
            seen["act_thread"] = threading.current_thread()
            return "cmd"

    worker = PolicyWorker(Resets())

    async def run():
        await worker.reset("ctx", 7)
        assert not seen["thread"].is_alive()  # ended before the first decision starts
        return await worker.decide([1], timeout_s=2.0)

    assert asyncio.run(run()) == "cmd"
    assert seen["args"] == ("ctx", 7)
    assert seen["thread"] is not threading.main_thread() and seen["thread"].name == "policy-reset"
    assert seen["act_thread"] is not seen["thread"]


def test_what_reset_raises_comes_out_of_reset_and_a_seedless_reset_is_called_without_one():
    class Bad:
        def reset(self, ctx, seed=None):
            raise ValueError("bad context")

    with pytest.raises(ValueError, match="bad context"):
        asyncio.run(PolicyWorker(Bad()).reset("ctx", 1))

    got = []

    class NoSeed:
        def reset(self, ctx):
            got.append(ctx)

    asyncio.run(PolicyWorker(NoSeed()).reset("ctx", 1))
    assert got == ["ctx"]


def test_a_late_decision_that_ended_meanwhile_is_the_next_command_with_its_history_length():
    """Every act() call's command is used once, in order (a replay meets the same policy state);
    ``history_len`` says which history it was computed on."""
    pol = _Slow()
    worker = PolicyWorker(pol)

    async def run():
        assert await worker.decide([1, 2], timeout_s=0.05) is None  # late
        assert worker.history_len is None
        pol.release.set()
        while not pol.returned.is_set():  # it ends before the next slot asks
            await asyncio.sleep(0.01)
        await asyncio.sleep(0.05)  # and its result reaches the loop
        carried = await worker.decide([1, 2, 3], timeout_s=2.0)
        carried_len = worker.history_len
        fresh = await worker.decide([1, 2, 3, 4], timeout_s=2.0)
        return carried, carried_len, fresh, worker.history_len

    carried, carried_len, fresh, fresh_len = asyncio.run(run())
    assert carried == ("cmd", 2) and carried_len == 2
    assert fresh == ("cmd", 4) and fresh_len == 4 and pol.calls == 2
