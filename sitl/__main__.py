"""``python -m sitl``: the simulated world on the command line.

Each subcommand lives in ``sitl/cli/<name>.py`` and exposes ``add_parser(subparsers)``;
the parser's ``func`` attribute runs it and returns the exit code.
"""

from __future__ import annotations

import argparse
import importlib
import pkgutil
import sys

import sitl.cli


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="python -m sitl",
        description=(
            "The world without hardware: terrain, LoRa channel, a PX4-flavoured MAVLink "
            "multicopter and the gateways' serial stream."
        ),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for mod in sorted(pkgutil.iter_modules(sitl.cli.__path__), key=lambda m: m.name):
        if mod.name.startswith("_"):
            continue
        module = importlib.import_module(f"sitl.cli.{mod.name}")
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
