"""``python -m companion``: fly the autonomous LoRa search, check before flying, or replay a
flight record.

Subcommands: ``fly`` (the default: ``python -m companion --mavlink ... --lora ...`` flies),
``check`` (the preflight check with fly's settings: commands nothing; exit 0 ready, 1 a check
failed, 2 bad settings) and ``replay DIR``. Exit codes of ``fly``: 0 an orderly end (found; mission budget or low battery:
returned; control released to the pilot; SIGINT/SIGTERM, also during the startup), with the
outcome in the JSON result line on stdout; 1 the companion's own watchdog stopped it (Hold); 2 a
configuration, startup, link or internal error, or a safe mode the vehicle did not take (Hold
whenever the vehicle is in offboard on the companion's setpoints).
"""

from __future__ import annotations

import argparse
import asyncio
import json
import logging
import math
import sys
import time

from companion import config as config_mod

EPILOG = """\
examples:
  # against the simulator (python -m sitl run --scenario canyon --lora-pty-link /tmp/lorasar-lora):
  # the canyon's height map and its 3 km search area, which the companion does not know by itself
  python -m companion --policy bayes --takeoff --terrain canyon --search-radius-m 3000 --record /tmp/flight1
  # on the drone's companion computer, after the pilot has flown up and selected offboard
  python -m companion --config /etc/lorasar/companion.toml --wait-for-handover
  # before that, on the ground: the same settings checked, nothing commanded
  python -m companion check --config /etc/lorasar/companion.toml --wait-for-handover
  # check that a record replays to the same decisions
  python -m companion replay /tmp/flight1

safety: the companion streams setpoints >= 1 s before offboard, clips every move to its own
geofence, stops commanding at once on any mode change it did not ask for (and never takes control
back), hovers and searches an expanding square when reports stop, returns on low battery or when
the mission budget is spent, and puts the vehicle in Hold on SIGINT/SIGTERM (a late decision: zero
velocity at once, Hold at the second in a row). A takeoff start (the default) is refused on a vehicle
already in the air.
"""


class _TopParser(argparse.ArgumentParser):
    """The top-level parser, whose help goes on with the options of ``fly``: without a subcommand
    the command flies, so ``python -m companion --help`` lists what it takes."""

    fly: argparse.ArgumentParser | None = None

    def format_help(self) -> str:
        text = super().format_help()
        if self.fly is None:
            return text
        return (f"{text}\nfly (the default subcommand: python -m companion [fly] OPTIONS; also "
                f"python -m companion fly --help):\n\n{self.fly.format_help()}")


def build_parser() -> argparse.ArgumentParser:
    parser = _TopParser(
        prog="python -m companion",
        description="Fly a UAV autonomously to a lost person's LoRa beacon (MAVSDK offboard velocity at\n"
                    "a fixed altitude), or replay a flight record. Without a subcommand it flies: the\n"
                    "options of fly follow below.",
        formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = parser.add_subparsers(dest="command", metavar="{fly,check,replay}")
    fly = sub.add_parser("fly", help="fly the search (the default subcommand)",
                         formatter_class=argparse.RawDescriptionHelpFormatter, epilog=EPILOG,
                         description="Fly the search. Settings: defaults < --config FILE.toml < options.")
    config_mod.add_arguments(fly)
    parser.fly = fly
    chk = sub.add_parser(
        "check", help="the preflight check: fly's settings, the policy, the LoRa port and the autopilot "
                      "judged on the ground; commands nothing",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        description="The preflight check. It takes fly's options and --config, reads the LoRa port for --listen-s, "
                    "connects to the autopilot and prints one line a check (PASS, WARN, FAIL) and the verdict. It "
                    "never arms, takes off, changes the mode or sends a setpoint. Exit 0: ready (warnings "
                    "allowed); 1: a check failed; 2: the settings are wrong, or the check itself failed.",
        epilog="example:\n  python -m companion check --config /etc/lorasar/companion.toml --wait-for-handover\n")
    config_mod.add_arguments(chk)
    chk.add_argument("--listen-s", type=float, default=10.0, metavar="S",
                     help="seconds to read the LoRa port for reports (default: 10; the beacon sends once a slot)")
    chk.add_argument("--json", action="store_true", help="print one JSON object instead of the checklist")
    rep = sub.add_parser("replay", help="re-run the policy on a flight record; exit 1 if any action differs")
    rep.add_argument("record_dir", metavar="DIR", help="folder written by --record")
    rep.add_argument("--policy", default=None, help="replay with another policy than the recorded one")
    rep.add_argument("--log-level", default="INFO")
    return parser


def _logging(level: str) -> None:
    """Log lines stamped in UTC with a Z (the record's and the GPX's time zone; a local time with no
    zone had read 19:13 under TZ=Asia/Tehran at 15:43 UTC)."""
    logging.basicConfig(level=getattr(logging, level.upper(), logging.INFO), stream=sys.stderr,
                        format="%(asctime)s.%(msecs)03dZ %(levelname)-7s %(name)s: %(message)s",
                        datefmt="%Y-%m-%dT%H:%M:%S")
    for handler in logging.getLogger().handlers:
        if handler.formatter is not None:
            handler.formatter.converter = time.gmtime


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    if not argv or argv[0] not in ("fly", "check", "replay", "-h", "--help"):
        argv.insert(0, "fly")
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.command == "replay":
        _logging(args.log_level)
        from companion.replay import replay

        try:
            out = replay(args.record_dir, args.policy)
        except (FileNotFoundError, ValueError, LookupError) as exc:
            logging.getLogger("companion").error("%s", exc)
            return 2
        print(json.dumps(out))  # noqa: T201 - the command's result
        return 1 if out["mismatches"] or out["checked"] == 0 else 0
    origins: dict[str, str] = {}
    try:
        cfg = config_mod.from_args(args, origins)
    except config_mod.ConfigError as exc:
        _logging("INFO")
        logging.getLogger("companion").error("%s", exc)
        return 2
    _logging(cfg.log_level)
    if args.command == "check":
        if not (args.listen_s >= 0 and math.isfinite(args.listen_s)):
            parser.error(f"check: --listen-s must be a finite number of seconds >= 0, got {args.listen_s}")
        from companion.preflight import run_check

        try:
            return run_check(cfg, args.listen_s, args.json)
        except (OSError, config_mod.ConfigError) as exc:
            logging.getLogger("companion").error("%s", exc)
            return 2
    from companion.mission import Mission
    from companion.policy_loader import PolicyLoadError

    try:
        mission = Mission(cfg)
    except PolicyLoadError as exc:  # named with the setting at fault and the place that set it
        key = getattr(exc, "key", "policy")
        logging.getLogger("companion").error("%s: key '%s': %s", origins.get(key, "built-in default"), key, exc)
        return 2
    except (OSError, config_mod.ConfigError) as exc:
        logging.getLogger("companion").error("%s", exc)
        return 2
    return asyncio.run(mission.run())


if __name__ == "__main__":
    sys.exit(main())
