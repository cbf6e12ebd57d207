"""``python -m policies.bench``: throughput of the batched environment and policy decision times.

Prints a table of drone-slots per second for ``BatchedLoRaSAR`` (N drones sharing one
task, or spread over a few tasks; discrete and continuous actions) and the per-slot
decision time of the non-learned policies. Single process; rates are per CPU-second of this process (``time.process_time``), so a
busy machine does not distort them; decision times are wall-clock.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from policies.batched import BatchedLoRaSAR
from policies.tasks import make_task


def bench_batched(n: int, n_tasks: int, discrete: bool, steps: int, scenario: str) -> float:
    base = make_task(scenario)
    tasks = [base.with_shadow_seed(i) for i in range(n_tasks)]
    env = BatchedLoRaSAR(n, tasks=tasks, task_index=np.arange(n) % n_tasks, discrete=discrete)
    env.reset(seed=0)
    rng = np.random.default_rng(0)
    acts = rng.integers(0, 5, (steps, n)) if discrete else rng.uniform([-1, 0], [1, 1], (steps, n, 2))
    env.step(acts[0])
    t0 = time.process_time()  # CPU time: the figure is per core, whatever else the machine runs
    for a in acts[1:]:
        env.step(a)
    return (steps - 1) * n / max(time.process_time() - t0, 1e-9)


class _CpuTimed:
    """Wraps a policy and records the process CPU time of every ``act``."""

    def __init__(self, inner):
        self.inner = inner
        self.name = inner.name
        self.needs_truth = getattr(inner, "needs_truth", False)
        self.cpu_s: list[float] = []

    def reset(self, ctx, seed=None):
        self.inner.reset(ctx, seed)

    def act(self, history):
        t0 = time.process_time()
        cmd = self.inner.act(history)
        self.cpu_s.append(time.process_time() - t0)
        return cmd

    def estimate(self):
        return self.inner.estimate()


def bench_policy(name: str, scenario: str, episodes: int) -> tuple[np.ndarray, np.ndarray]:
    """(wall ms, CPU ms) of every decision."""
    import policies
    from policies.rollout import run_episode

    base = make_task(scenario)
    wall, cpu = [], []
    for i in range(episodes):
        pol = _CpuTimed(policies.make(name))
        res = run_episode(pol, base.with_shadow_seed(i), seed=i, start_mode="bearing", max_slots=300)
        wall.append(res.decision_s)
        cpu.append(np.array(pol.cpu_s))
    return np.concatenate(wall) * 1e3, np.concatenate(cpu) * 1e3


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m policies.bench", description=__doc__)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--steps", type=int, default=20, help="batched steps per measurement")
    ap.add_argument("--episodes", type=int, default=3, help="episodes per policy timing")
    args = ap.parse_args(argv)
    print(f"BatchedLoRaSAR on {args.scenario} (one core)")
    print(f"{'drones':>8} {'tasks':>6} {'actions':>10} {'drone-slots/s':>15}")
    for n, k in ((1000, 1), (10000, 1), (10000, 16), (50000, 4)):
        for discrete in (True, False):
            rate = bench_batched(n, k, discrete, args.steps, args.scenario)
            print(f"{n:>8} {k:>6} {'discrete' if discrete else 'heading':>10} {rate:>15,.0f}")
    print(f"\npolicy decision time on {args.scenario} (ms per slot, {args.episodes} episodes x <= 300 slots)")
    print(f"{'policy':>8} {'cpu med':>8} {'cpu p99':>8} {'cpu max':>8} {'wall p99':>9}")
    for name in ("oracle", "greedy", "bayes"):
        wall, cpu = bench_policy(name, args.scenario, args.episodes)
        print(f"{name:>8} {np.median(cpu):>8.3f} {np.percentile(cpu, 99):>8.3f} {cpu.max():>8.3f} "
              f"{np.percentile(wall, 99):>9.3f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
