"""``python -m policies eval``: the paper's evaluation table (and figures) per scenario."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="fly policies on seeded searches; print the table, write figures",
                       description=__doc__)
    p.add_argument("--policy", default="oracle,greedy,bayes",
                   help="comma-separated policies (oracle, greedy, rl, meta, bayes)")
    p.add_argument("--scenario", default="canyon", help="comma-separated scenario names or TOML paths")
    p.add_argument("--episodes", type=int, default=20, help="seeded searches per scenario")
    p.add_argument("--seed", type=int, default=0, help="base seed (episode i uses seed + i)")
    p.add_argument("--loss", type=float, default=None, help="random beacon loss probability (overrides the scenario)")
    p.add_argument("--start-mode", choices=("bearing", "scenario"), default="bearing",
                   help="bearing: the scenario's range at a seeded random bearing; scenario: its fixed start")
    p.add_argument("--out", type=Path, default=None, help="write the PNG figures into this folder")
    p.add_argument("--json", action="store_true", help="print one JSON object per policy and scenario")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from policies.evaluation import evaluate_scenario, format_table, summarise
    from policies.registry import PolicyUnavailable, make
    from policies.tasks import TaskError

    names = [n.strip() for n in args.policy.split(",") if n.strip()]
    scenarios = [s.strip() for s in args.scenario.split(",") if s.strip()]
    if args.episodes < 1:
        print("policies eval: --episodes must be >= 1", file=sys.stderr)
        return 2
    try:
        for n in names:  # fail before any flying if a policy (or its weights) is missing
            make(n)
    except (PolicyUnavailable, FileNotFoundError) as exc:
        print(f"policies eval: {exc}", file=sys.stderr)
        return 2
    total = len(scenarios) * args.episodes * len(set(names) | {"oracle"})
    bar = tqdm(total=total, file=sys.stderr, disable=args.no_progress, unit="search")
    for sc in scenarios:
        bar.set_description(sc)
        try:
            task, runs, oracle = evaluate_scenario(names, sc, args.episodes, args.seed, args.loss,
                                                   args.start_mode, progress=bar.update)
        except (TaskError, ValueError) as exc:
            bar.close()
            print(f"policies eval: scenario {sc!r}: {exc}", file=sys.stderr)
            return 2
        rows = [summarise(runs[n], oracle) for n in names]
        if args.json:
            for r in rows:
                print(json.dumps(r), flush=True)
        else:
            loss = "" if args.loss is None else f", beacon loss {args.loss:.0%}"
            bar.write(f"\n{sc}: {args.episodes} episodes, seed {args.seed}, oracle "
                      f"{task.oracle_slots} slots from {task.start_distance_m:.0f} m{loss}")
            bar.write(format_table(rows))
        if args.out is not None:
            from policies.figures import write_figures

            figs = write_figures(args.out, task, {n: runs[n] for n in names})
            bar.write("figures: " + ", ".join(str(f) for f in figs), file=sys.stderr if args.json else sys.stdout)
    bar.close()
    return 0
