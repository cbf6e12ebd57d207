"""``python -m sitl scenarios``: list the built-in scenarios."""

from __future__ import annotations


def add_parser(sub) -> None:
    p = sub.add_parser(
        "scenarios",
        help="list the built-in scenarios (name, then a short description)",
        description="List the built-in scenarios, one per line: the name, then a short description. "
        "Any command that takes a scenario also accepts a path to your own TOML file.",
    )
    p.add_argument("--names", action="store_true", help="print the names only")
    p.set_defaults(func=run)


def run(args) -> int:
    from sitl.world.scenario import builtin_scenarios

    scen = builtin_scenarios()
    width = max(map(len, scen)) if scen else 0
    for name, desc in scen.items():
        print(name if args.names else f"{name:<{width}}  {desc}")
    return 0
