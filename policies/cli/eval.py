"""``python -m policies eval``: the paper's evaluation table (and figures) per scenario."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from policies.cli import HelpFormatter


def _figure_help() -> str:
    import textwrap

    from policies.figures import FIGURE_NAMES

    lines = ["figures (--out DIR), per scenario:"]
    for n, what in FIGURE_NAMES.items():
        lines.append(f"  SCENARIO_{n}.png")
        lines.extend(textwrap.wrap(what, 74, initial_indent="      ", subsequent_indent="      "))
    lines.extend(textwrap.wrap(
        "Every title names the run (scenario, episodes, seed, beacon loss when there is one, dynamics when "
        "not ideal). With --loss P the names get _lossPCT (canyon_loss50_received_power.png), with "
        "--dynamics multicopter _multicopter, so such runs do not overwrite each other; a run into the "
        "same folder that differs only in --seed, --episodes or --policy replaces the files (and says so).",
        76, initial_indent="  ", subsequent_indent="  "))
    return "\n".join(lines)


def add_parser(sub) -> None:
    p = sub.add_parser("eval", help="fly policies on seeded searches; print the table, write figures",
                       description=__doc__, epilog=_figure_help(),
                       formatter_class=HelpFormatter)
    p.add_argument("--policy", default="oracle,greedy,bayes",
                   help="comma-separated policies (oracle, greedy, rl, meta, bayes)")
    p.add_argument("--scenario", default="canyon", help="comma-separated scenario names or TOML paths")
    p.add_argument("--episodes", type=int, default=20, help="seeded searches per scenario")
    p.add_argument("--seed", type=int, default=0,
                   help="base seed: episode i's world uses seed + i, its policy a stream of its own from it")
    p.add_argument("--loss", type=float, default=None, help="random beacon loss probability (overrides the scenario)")
    p.add_argument("--start-mode", choices=("bearing", "scenario"), default="bearing",
                   help="bearing: the scenario's range at a seeded random bearing; scenario: its fixed start")
    p.add_argument("--dynamics", choices=("ideal", "multicopter"), default="ideal",
                   help="ideal: the environment's slot move (the commanded velocity at once, as the paper); "
                        "multicopter: the SITL vehicle's kinematics (5 m/s^2: turns and stops cost what "
                        "they cost in flight); the oracle flies the same")
    p.add_argument("--out", type=Path, default=None,
                   help="write the PNG figures into this folder (their names and what they show: below)")
    p.add_argument("--json", action="store_true", help="print one JSON object per policy and scenario")
    p.add_argument("--set", dest="options", action="append", default=[], metavar="POLICY.KEY=VALUE",
                   help="an option for one policy's constructor, repeatable; VALUE is JSON (a list "
                        "becomes a tuple) or else a string, e.g. --set bayes.temper=0.35 "
                        "--set bayes.exponent_prior=null (flat); the JSON rows then carry 'options'")
    p.add_argument("--per-episode", action="store_true",
                   help="with --json, add each search's slots (601: not found) as 'slots' and its last "
                        "distance to the person (m) as 'final_distance_m', in episode order, for paired "
                        "comparisons of two runs on the same seeds")
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run)


def parse_options(items: list[str], names: list[str]) -> dict[str, dict]:
    """``["bayes.temper=0.35", ...]`` -> ``{"bayes": {"temper": 0.35}}``; ValueError on a
    malformed item or a policy that is not being evaluated."""
    out: dict[str, dict] = {}
    for item in items:
        key, sep, raw = item.partition("=")
        pol, dot, opt = key.strip().partition(".")
        if not sep or not dot or not pol or not opt:
            raise ValueError(f"--set {item!r}: expected POLICY.KEY=VALUE, e.g. bayes.temper=0.35")
        if pol not in names:
            raise ValueError(f"--set {item!r}: policy {pol!r} is not in --policy ({', '.join(names)})")
        if opt.strip() == "seed":
            raise ValueError(f"--set {item!r}: the evaluation seeds each search's policy itself; use --seed")
        try:
            value = json.loads(raw)
        except json.JSONDecodeError:
            value = raw
        out.setdefault(pol, {})[opt] = tuple(value) if isinstance(value, list) else value
    return out


def parse_bayes_arm(text: str) -> tuple[str, dict]:
    """``"NAME=KEY=VALUE;KEY=VALUE"`` -> ``(NAME, bayes options)``, the values read like
    ``--set bayes.KEY=VALUE`` (nothing after the name: the defaults); an argparse type for the
    scripts that fly option sets side by side (``--arm``)."""
    name, sep, rest = text.partition("=")
    if not sep or not name.strip():
        raise argparse.ArgumentTypeError(f"--arm {text!r}: NAME=KEY=VALUE;... expected")
    items = [f"bayes.{x.strip()}" for x in rest.split(";") if x.strip()]
    try:
        return name.strip(), parse_options(items, ["bayes"]).get("bayes", {})
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"--arm {text!r}: {exc}") from exc


def run(args: argparse.Namespace) -> int:
    from tqdm import tqdm

    from policies.evaluation import evaluate_scenario, format_table, summarise
    from policies.registry import PolicyUnavailable, make
    from policies.tasks import TaskError, make_task

    # (each named once: a repeated name would fly and print the same rows twice)
    names = list(dict.fromkeys(n.strip() for n in args.policy.split(",") if n.strip()))
    scenarios = list(dict.fromkeys(s.strip() for s in args.scenario.split(",") if s.strip()))
    if not names or not scenarios:
        print(f"policies eval: --{'policy' if not names else 'scenario'} names nothing", file=sys.stderr)
        return 2
    if args.episodes < 1:
        print("policies eval: --episodes must be >= 1", file=sys.stderr)
        return 2
    if args.seed < 0:
        print(f"policies eval: --seed must be >= 0, got {args.seed}", file=sys.stderr)
        return 2
    if args.loss is not None and not 0.0 <= args.loss <= 1.0:
        print(f"policies eval: --loss must be a probability in [0, 1], got {args.loss}", file=sys.stderr)
        return 2
    try:
        options = parse_options(args.options, names)
        for n in names:  # fail before any flying if a policy (or its weights, or an option) is wrong
            make(n, **options.get(n, {}))
    except (PolicyUnavailable, FileNotFoundError, ValueError, TypeError) as exc:
        print(f"policies eval: {exc}", file=sys.stderr)
        return 2
    for sc in scenarios[1:]:  # fail before any flying if a later scenario is unknown or broken
        try:  # (the first is built at once, before its searches)
            make_task(sc)
        except (TaskError, ValueError) as exc:
            print(f"policies eval: scenario {sc!r}: {exc}", file=sys.stderr)
            return 2
    if args.out is not None:  # the figures are written after the searches: check the folder first
        try:
            args.out.mkdir(parents=True, exist_ok=True)
        except OSError as exc:
            print(f"policies eval: --out {args.out}: cannot make the folder ({exc.strerror or exc})",
                  file=sys.stderr)
            return 2
    total = len(scenarios) * args.episodes * len(set(names) | {"oracle"})
    bar = tqdm(total=total, file=sys.stderr, disable=args.no_progress, unit="search")
    for sc in scenarios:
        bar.set_description(sc)
        try:
            task, runs, oracle = evaluate_scenario(names, sc, args.episodes, args.seed, args.loss,
                                                   args.start_mode, policy_kwargs=options, progress=bar.update,
                                                   dynamics=args.dynamics)
        except (TaskError, ValueError) as exc:
            bar.close()
            print(f"policies eval: scenario {sc!r}: {exc}", file=sys.stderr)
            return 2
        rows = [summarise(runs[n], oracle) for n in names]
        for r in rows:
            if args.dynamics != "ideal":
                r["dynamics"] = args.dynamics
            if r["policy"] in options:
                r["options"] = options[r["policy"]]
            if args.per_episode:
                r["slots"] = [int(e.slots) for e in runs[r["policy"]].episodes]
                r["final_distance_m"] = [round(float(e.distance_m[-1]), 1) for e in runs[r["policy"]].episodes]
        if args.json:
            for r in rows:
                print(json.dumps(r), flush=True)
        else:
            loss = "" if args.loss is None else f", beacon loss {args.loss:.0%}"
            bar.write(f"\n{sc}: {args.episodes} episodes, seed {args.seed}, oracle "
                      f"{task.oracle_slots} slots from {task.start_distance_m:.0f} m{loss}")
            bar.write(format_table(rows))
            for n, opts in options.items():
                bar.write(f"{n} options: " + ", ".join(f"{k}={v!r}" for k, v in opts.items()))
        if args.out is not None:
            from policies.figures import figure_paths, write_figures

            before = {f for f in figure_paths(args.out, task.scenario.name, args.loss, args.dynamics) if f.exists()}
            figs = write_figures(args.out, task, {n: runs[n] for n in names}, seed=args.seed, loss=args.loss,
                                 dynamics=args.dynamics)
            replaced = f" (replaced {len(before)} from an earlier run)" if before else ""
            bar.write("figures: " + ", ".join(str(f) for f in figs) + replaced,
                      file=sys.stderr if args.json else sys.stdout)
    bar.close()
    return 0
