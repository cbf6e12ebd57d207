"""bayes's decision time per slot under several option sets, side by side: every arm flies
the same seeded searches, interleaved search by search so that a noisy machine slows them
alike (compare the arms of one run, not figures from different runs).

    python scripts/bayes_decision_time.py                       # canyon: defaults (rough cells 4 x 4), 2 x 2, 4 x 4
    python scripts/bayes_decision_time.py --episodes 4 --arm "fast=terrain_samples=12"
    python scripts/bayes_decision_time.py --scenario plain --no-default-arms --arm "defaults=" --arm "k=fine_cells_side_flat=31"

An arm is ``NAME=KEY=VALUE;KEY=VALUE`` (bayes options, read like ``--set bayes.KEY=VALUE`` of
``python -m policies eval``: JSON where it parses, a list becomes a tuple; nothing after the
name is the defaults). Prints a markdown table: slots
decided, median, p90, p99 and max of ``act()`` wall time, and each arm's median against the
first arm's.
"""

from __future__ import annotations

import argparse
import sys

import numpy as np

from policies.cli.eval import parse_bayes_arm
from policies.evaluation import episode_task
from policies.registry import make
from policies.rollout import run_episode
from policies.tasks import make_task

DEFAULT_ARMS = {
    "defaults (4 x 4 where the ground spans > 10 m)": {},
    "2 x 2 everywhere": {"terrain_steep_m": None},
    "4 x 4 everywhere": {"terrain_subcells_max": 4, "terrain_subcell_m": 37.5, "terrain_steep_m": None},
}


parse_arm = parse_bayes_arm  # (NAME=KEY=VALUE;... -> (NAME, bayes options))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scenario", default="canyon")
    ap.add_argument("--episodes", type=int, default=10, help="searches per arm (default 10)")
    ap.add_argument("--seed", type=int, default=0, help="the evaluation's seed (searches seed .. seed + episodes - 1)")
    ap.add_argument("--max-slots", type=int, default=200, help="slots at most per search (default 200)")
    ap.add_argument("--arm", action="append", type=parse_arm, default=[], help="NAME=KEY=VALUE;... (repeatable)")
    ap.add_argument("--no-default-arms", action="store_true", help="only the --arm ones")
    args = ap.parse_args(argv)
    arms = {} if args.no_default_arms else dict(DEFAULT_ARMS)
    arms.update(dict(args.arm))
    if not arms:
        ap.error("no arms: give --arm or drop --no-default-arms")
    for name, opts in arms.items():
        try:
            make("bayes", **opts)
        except (TypeError, ValueError) as exc:
            ap.error(f"arm {name!r}: {exc}")
    base = make_task(args.scenario)
    ms: dict[str, list[float]] = {name: [] for name in arms}
    for i in range(args.episodes):
        task = episode_task(base, args.seed, i)
        order = list(arms) if i % 2 == 0 else list(arms)[::-1]
        for name in order:
            res = run_episode(make("bayes", **arms[name]), task, seed=args.seed + i, start_mode="bearing",
                              max_slots=args.max_slots)
            ms[name].extend((res.decision_s * 1e3).tolist())
        print(f"search {i + 1}/{args.episodes}", file=sys.stderr, flush=True)
    first = float(np.median(ms[next(iter(arms))]))
    print(f"bayes decision time, {args.scenario}, {args.episodes} searches (seed {args.seed}), arms interleaved\n")
    print("| arm | slots | median ms | p90 ms | p99 ms | max ms | median ÷ first |")
    print("|---|---:|---:|---:|---:|---:|---:|")
    for name, d in ms.items():
        d = np.asarray(d)
        print(f"| {name} | {d.size} | {np.median(d):.2f} | {np.percentile(d, 90):.2f} | "
              f"{np.percentile(d, 99):.2f} | {d.max():.1f} | {np.median(d) / first:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
