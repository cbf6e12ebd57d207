"""``python -m sitl map``: a picture of a scenario's radio geometry."""

from __future__ import annotations

import logging
import sys

log = logging.getLogger(__name__)


def add_parser(sub) -> None:
    p = sub.add_parser(
        "map",
        help="render a scenario: terrain, LoS region and mean received power at flight altitude",
        description="Write a PNG of a scenario: hill-shaded terrain, the region with line of sight to the "
        "person at flight altitude, the mean received power there, the person and the search start.",
    )
    p.add_argument("scenario", help="built-in name (see `python -m sitl scenarios`) or a TOML file")
    p.add_argument("--out", required=True, help="output PNG path")
    p.add_argument("--seed", type=int, default=None, help="override the scenario's seed")
    p.set_defaults(func=run)


def run(args) -> int:
    from sitl.world.render import render_scenario_map
    from sitl.world.scenario import ScenarioError, load_scenario

    try:
        sc = load_scenario(args.scenario)
    except ScenarioError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    if args.seed is not None:
        sc = sc.with_seed(args.seed)
    try:
        render_scenario_map(sc, args.out)
    except OSError as exc:
        print(f"error: cannot write {args.out}: {exc}", file=sys.stderr)
        return 1
    print(args.out)
    return 0
