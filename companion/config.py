"""The companion's configuration: one frozen dataclass, parsed once from TOML and the command line.

Precedence: built-in defaults < ``--config FILE.toml`` < command-line options. Every default works
against ``python -m sitl run`` on the same machine. A bad value raises :class:`ConfigError`
naming the key and where the value came from (the file, or the command line).
"""

from __future__ import annotations

import argparse
import dataclasses
import difflib
import logging
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

#: the handover confirmations that are words, not flag-file paths
HANDOVER_WORDS = ("offboard", "key")


class ConfigError(ValueError):
    """A configuration value or file is wrong; the message names the file and the key."""


@dataclass(frozen=True)
class Geofence:
    """A circular search area in the local east/north frame around home (metres)."""

    center_en_m: tuple[float, float] = (0.0, 0.0)
    """centre of the area, (east, north) metres from home"""
    radius_m: float = 5000.0
    """radius of the area, metres; no setpoint may lead outside it"""

    def contains(self, east_m: float, north_m: float, margin_m: float = 0.0) -> bool:
        de = east_m - self.center_en_m[0]
        dn = north_m - self.center_en_m[1]
        return math.hypot(de, dn) <= self.radius_m - margin_m


@dataclass(frozen=True)
class CompanionConfig:
    """Every knob of ``python -m companion``; the command line and the TOML keys share these names."""

    mavlink: str = "udpin://127.0.0.1:14540"
    """MAVSDK connection URL: udpin://127.0.0.1:14540 (SITL), serial:///dev/ttyAMA0:921600 (field)"""
    lora: str = "/tmp/lorasar-lora"
    """serial device or pty carrying the gateway's report frames (FL gateway UART or GL gateway USB)"""
    baud: int = 9600
    """serial baud rate of the gateway port: the gateways' USART runs at 9600 8N1
    (firmware/README.md; ignored by a pty)"""
    policy: str = "greedy"
    """policy name from the policies registry, or module:Class / path/to/file.py:Class"""
    weights: str | None = None
    """weights file for a learned policy (default: the policy's shipped weights)"""
    policy_options: str | None = None
    """options for a registry policy, KEY=VALUE separated by ';' (values read as JSON: numbers,
    true/false, [lists]; anything else a string), e.g. 'low_ground_prior=0' for bayes's uniform
    position prior; an unknown key or a bad value stops the companion at startup, naming it"""
    terrain: str | None = None
    """height map for policies that use one (bayes): SRTM .hgt tiles (a tile, or a folder of them, placed
    around the vehicle's home with heights from the ground there: sitl.world.dem), or a sitl scenario name
    or TOML file whose terrain is the map, in the companion's frame (home at the scenario's origin)"""
    terrain_seed: int | None = None
    """seed of that scenario's terrain (default: the scenario's own; not for SRTM tiles)"""
    seed: int = 0
    """seed handed to the policy (replay uses the same seed)"""
    altitude_m: float = 300.0
    """search altitude above home, metres; a down-velocity term holds it"""
    speed_m_s: float = 20.0
    """horizontal search speed, m/s"""
    slot_s: float = 2.0
    """slot length on the vehicle's clock, seconds (one beacon per slot)"""
    search_radius_m: float = 5000.0
    """radius of the search area around home, metres (ignored when geofence is set)"""
    geofence: str | None = None
    """TOML file with center_east_m, center_north_m, radius_m (overrides search_radius_m)"""
    start: str = "takeoff"
    """'takeoff' (arm and climb ourselves) or 'handover' (wait until airborne and confirmed)"""
    handover_confirm: str = "offboard"
    """handover confirmation: 'offboard' (pilot selects offboard), 'key' (Enter on stdin), or a file path"""
    max_mission_s: float = 1200.0
    """mission time budget on the vehicle clock, seconds, counted from the search's start (the takeoff and the
    climb are not in it); when spent: return to launch"""
    record: str | None = None
    """folder for the flight record (JSON lines, summary, KML, GPX, PNG; '{utc}' becomes the start time)"""
    on_found: str = "hold"
    """after the person is found: 'hold' over the estimate or 'return' to launch"""
    lost_lora_slots: int = 5
    """slots without a heard beacon (no report, or the gateway's missed-beacon reports) before hovering, then
    flying an expanding-square search"""
    pattern_leg_m: float = 80.0
    """first leg of the expanding-square search pattern, metres (grows by one leg every two legs)"""
    battery_reserve: float = 0.25
    """battery fraction at which the mission ends with a return to launch"""
    health_timeout_s: float = 60.0
    """how long to wait at startup for the LoRa port, the autopilot and its health checks, seconds (wall clock);
    then exit 2"""
    link_timeout_s: float = 3.0
    """no heartbeat for this long (wall clock) means the autopilot link is lost"""
    watchdog_fraction: float = 0.5
    """a slot decision is late when not ready this fraction of a slot after its boundary"""
    found_hover_tolerance_m: float = 10.0
    """distance to the estimate at which the found-hover is reached and Hold is requested"""
    found_settle_s: float = 30.0
    """the found approach's time limit beyond its flight to the estimate at cruise speed,
    seconds: then the drone holds where it is and the find is reported with its offset"""
    alt_gain_per_s: float = 0.5
    """proportional gain of the altitude-holding down velocity, 1/s"""
    max_climb_m_s: float = 5.0
    """limit of the altitude-holding vertical speed, m/s"""
    simulation: bool = False
    """running against the simulator: enables the oracle and the truth below"""
    truth_en_m: tuple[float, float] | None = None
    """the person's true position (simulation only, for the oracle policy)"""
    found_radius_m: float = 50.0
    """the found radius a policy aims for, metres"""
    look_confirm: str = "none"
    """who confirms a look (the policy declaring found): "none" (nobody: the look is accepted when its
    95% radius is at most found_max_radius95_m), or "simulated-camera" (simulation only: a downward
    camera that sees the person when the hovering drone is within found_radius_m of truth_en_m, the
    simulator's found rule; a look that sees nobody is reported back to the policy)"""
    found_max_radius95_m: float = 150.0
    """a policy's "found" ends the search only when its estimate's 95% radius is at most this, metres;
    otherwise it is a look: hover that slot and search on (the policy is asked again)"""
    vehicle_accel_m_s2: float | None = None
    """the vehicle's horizontal acceleration limit, m/s^2, handed to the policy, which plans its stops
    with it (bayes: a look is judged where the vehicle stops, 40 m on from 20 m/s at 5 m/s^2); default:
    the vehicle's MPC_ACC_HOR, read at startup; 0 (or a parameter that cannot be read): the ideal move"""
    vehicle_tau_s: float = 0.5
    """time constant of the vehicle's velocity loop, seconds (with vehicle_accel_m_s2)"""
    fence_assumed_accel_m_s2: float = 2.5
    """the braking acceleration the geofence clip assumes while the vehicle's is not known
    (vehicle_accel_m_s2 0 or unset, and no MPC_ACC_HOR to read), m/s^2: the stop from cruise speed
    must fit inside the fence too (80 m from 20 m/s at 2.5 m/s^2; ArduPilot's default WPNAV_ACCEL);
    0: the stop is left to the fence margin"""
    log_level: str = "INFO"
    """logging level: DEBUG, INFO, WARNING, ERROR"""

    def fence(self) -> Geofence:
        """The search area: from the geofence file when given, else the circle of search_radius_m."""
        if self.geofence is None:
            return Geofence((0.0, 0.0), float(self.search_radius_m))
        return load_geofence(self.geofence)


_FIELDS = {f.name: f for f in dataclasses.fields(CompanionConfig)}


def load_geofence(path: str) -> Geofence:
    """Read a geofence TOML file (keys center_east_m, center_north_m, radius_m)."""
    try:
        data = tomllib.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: geofence file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:  # a folder, no permission, not UTF-8 text
        raise ConfigError(f"{path}: cannot read the geofence file: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    known = {"center_east_m", "center_north_m", "radius_m"}
    for key in data:
        if key not in known:
            raise ConfigError(f"{path}: key '{key}': unknown (expected {sorted(known)})")
    if "radius_m" not in data:
        raise ConfigError(f"{path}: key 'radius_m': missing")
    values: dict[str, float] = {}
    for key, default in (("center_east_m", 0.0), ("center_north_m", 0.0), ("radius_m", None)):
        raw = data.get(key, default)
        try:
            if isinstance(raw, bool):
                raise TypeError(f"expected a number, got {raw!r}")
            if isinstance(raw, str):  # TOML is typed: a quoted number is a slip, not a number
                raise TypeError(f"expected a number, got the string {raw!r} (write it without quotes)")
            values[key] = float(raw)
        except (TypeError, ValueError) as exc:
            raise ConfigError(f"{path}: key '{key}': must be a number: {exc}") from exc
        # TOML reads nan and inf: a NaN centre would make every clipped setpoint NaN, an
        # infinite radius would switch the fence off
        if not math.isfinite(values[key]):
            raise ConfigError(f"{path}: key '{key}': must be finite, got {values[key]}")
    if not values["radius_m"] > 0:
        raise ConfigError(f"{path}: key 'radius_m': must be > 0, got {values['radius_m']}")
    return Geofence((values["center_east_m"], values["center_north_m"]), values["radius_m"])


def _coerce(name: str, value: Any, source: str, typed: bool = False) -> Any:
    """Convert a TOML or CLI value to the field's type, or raise ConfigError naming the key.
    ``typed``: the value comes typed (TOML), so a quoted number is a mistake, not a number:
    ``speed_m_s = "20"`` is refused rather than read as 20 (a command line's are all text)."""
    ftype = str(_FIELDS[name].type)

    def number(v: Any, what: str) -> Any:
        if typed and isinstance(v, str):
            raise TypeError(f"expected {what}, got the string {v!r} (write it without quotes)")
        return v

    try:
        if value is None:
            if "None" in ftype:
                return None
            raise TypeError("may not be empty")
        if name == "truth_en_m":
            if isinstance(value, str):
                raise TypeError(f"expected two numbers [east, north], got the string {value!r}")
            pair = tuple(float(number(v, "a number")) for v in value)
            if len(pair) != 2:
                raise ValueError("needs two numbers (east, north)")
            return pair
        if ftype.startswith("bool"):
            if not isinstance(value, bool):
                raise TypeError(f"expected true/false, got {value!r}")
            return value
        if ftype.startswith("int"):
            if isinstance(value, bool) or (isinstance(value, float) and not value.is_integer()):
                raise TypeError(f"expected an integer, got {value!r}")
            if typed and isinstance(value, float):  # TOML is typed: 1e30 or 9.6e3 is a float, not a count
                raise TypeError(f"expected an integer, got the float {value!r} (write a whole number, "
                                "without a decimal point or exponent)")
            return int(number(value, "an integer"))
        if ftype.startswith("float"):
            if isinstance(value, bool):
                raise TypeError(f"expected a number, got {value!r}")
            return float(number(value, "a number"))
        if not isinstance(value, str):
            raise TypeError(f"expected a string, got {value!r}")
        return value
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"{source}: key '{name}': {exc}") from exc


def validate(cfg: CompanionConfig, source: str = "configuration",
             origins: dict[str, str] | None = None) -> CompanionConfig:
    """Check ranges and choices; raise ConfigError naming the key and where its value came from
    (``origins``: key -> the file or "command line" that set it; a key not in it has its value
    from ``source``), so that the operator edits the place the bad value is in."""
    origins = origins or {}

    def bad(key: str, why: str) -> ConfigError:
        return ConfigError(f"{origins.get(key, source)}: key '{key}': {why}")

    for key in ("altitude_m", "speed_m_s", "slot_s", "search_radius_m", "max_mission_s", "link_timeout_s",
                "health_timeout_s", "pattern_leg_m", "found_radius_m", "found_max_radius95_m",
                "found_hover_tolerance_m", "found_settle_s", "max_climb_m_s"):
        # finite too: TOML and float() read inf and nan, and an infinite search radius is no fence
        value = getattr(cfg, key)
        if not (value > 0 and math.isfinite(value)):
            raise bad(key, f"must be a finite number > 0, got {value}")
    if not (cfg.alt_gain_per_s >= 0 and math.isfinite(cfg.alt_gain_per_s)):
        raise bad("alt_gain_per_s", f"must be a finite number >= 0, got {cfg.alt_gain_per_s}")
    if cfg.baud <= 0:
        raise bad("baud", f"must be a baud rate > 0, got {cfg.baud}")
    if not cfg.handover_confirm.strip():
        # as a file path, "" is the working directory, which exists: a handover nobody confirmed
        raise bad("handover_confirm", "must be 'offboard', 'key' or a file path, got an empty string")
    if cfg.start not in ("takeoff", "handover"):
        raise bad("start", f"must be 'takeoff' or 'handover', got {cfg.start!r}")
    if cfg.on_found not in ("hold", "return"):
        raise bad("on_found", f"must be 'hold' or 'return', got {cfg.on_found!r}")
    if not 0.0 <= cfg.battery_reserve < 1.0:
        raise bad("battery_reserve", f"must be in [0, 1), got {cfg.battery_reserve}")
    if not 0.05 <= cfg.watchdog_fraction <= 0.95:
        raise bad("watchdog_fraction", f"must be in [0.05, 0.95], got {cfg.watchdog_fraction}")
    if cfg.lost_lora_slots < 1:
        raise bad("lost_lora_slots", f"must be >= 1, got {cfg.lost_lora_slots}")
    mission_slots = max(1, int(cfg.max_mission_s / cfg.slot_s))
    if "lost_lora_slots" in origins and cfg.lost_lora_slots > mission_slots:
        # (a value set, not the default: a short test budget keeps its default of 5)
        raise bad("lost_lora_slots", f"must be at most the mission's {mission_slots} slots (max_mission_s / "
                  f"slot_s), got {cfg.lost_lora_slots}: the lost-LoRa search would never start")
    _check_handover_confirm(cfg.handover_confirm, bad)
    if cfg.terrain_seed is not None and cfg.terrain is None:
        raise bad("terrain_seed", "is the seed of the terrain setting's scenario: only with terrain set")
    _check_fence(cfg, bad, origins)
    if cfg.truth_en_m is not None and not cfg.simulation:
        raise bad("truth_en_m", "the truth is only allowed with simulation = true")
    if cfg.truth_en_m is not None and not all(math.isfinite(v) for v in cfg.truth_en_m):
        raise bad("truth_en_m", f"must be finite, got {cfg.truth_en_m}")
    from companion.policy_loader import policy_needs_truth

    if policy_needs_truth(cfg.policy):
        # refused here, before anything connects or arms, not by the policy's reset after the climb
        if not cfg.simulation:
            raise bad("policy", f"{cfg.policy!r} flies on the ground truth: only with simulation = true "
                                "(and truth_en_m)")
        if cfg.truth_en_m is None:
            raise bad("truth_en_m", f"policy {cfg.policy!r} needs the person's true position")
    if cfg.look_confirm not in ("none", "simulated-camera"):
        raise bad("look_confirm", f"must be 'none' or 'simulated-camera', got {cfg.look_confirm!r}")
    if cfg.look_confirm == "simulated-camera" and (not cfg.simulation or cfg.truth_en_m is None):
        raise bad("look_confirm", "'simulated-camera' needs simulation = true and truth_en_m")
    if cfg.terrain is not None:
        from companion import terrain

        try:
            terrain.check(cfg.terrain, cfg.terrain_seed)
        except terrain.TerrainSettingError as exc:
            raise bad(exc.key, str(exc)) from exc
    if cfg.policy_options is not None:
        from companion.policy_loader import parse_policy_options

        try:
            parse_policy_options(cfg.policy_options)
        except ValueError as exc:
            raise bad("policy_options", str(exc)) from exc
        if ":" in cfg.policy:
            raise bad("policy_options", f"only for a registry policy, not {cfg.policy!r}")
    _check_policy(cfg.policy, bad)
    if cfg.record is not None and "{utc}" not in cfg.record:
        existing = Path(cfg.record) / "flight.jsonl"
        if _holds_a_record(existing):
            raise bad("record", f"{cfg.record} already holds a flight record ({existing}), which is not "
                      "overwritten: choose a new folder (or put '{utc}' in its name)")
    if not (cfg.fence_assumed_accel_m_s2 >= 0 and math.isfinite(cfg.fence_assumed_accel_m_s2)):
        raise bad("fence_assumed_accel_m_s2", f"must be finite and >= 0 (0: the stop left to the margin), "
                  f"got {cfg.fence_assumed_accel_m_s2}")
    if cfg.vehicle_accel_m_s2 is not None and not (cfg.vehicle_accel_m_s2 >= 0
                                                   and math.isfinite(cfg.vehicle_accel_m_s2)):
        raise bad("vehicle_accel_m_s2", f"must be finite and >= 0 (0: the ideal move), got {cfg.vehicle_accel_m_s2}")
    if not (cfg.vehicle_tau_s >= 0 and math.isfinite(cfg.vehicle_tau_s)):
        raise bad("vehicle_tau_s", f"must be finite and >= 0, got {cfg.vehicle_tau_s}")
    if cfg.log_level.upper() not in ("DEBUG", "INFO", "WARNING", "ERROR"):
        raise bad("log_level", f"unknown level {cfg.log_level!r}")
    return cfg


def _holds_a_record(path: Path) -> bool:
    """Whether ``path`` (a record folder's flight.jsonl) is there with something in it (an empty
    one is what a mission that failed before its first line left: nothing to keep)."""
    try:
        return path.is_dir() or (path.exists() and path.stat().st_size > 0)
    except OSError:
        return True


def _check_handover_confirm(value: str, bad: Any) -> None:
    """A ``handover_confirm`` that is not a word is a flag file's path: its folder must exist (or
    nobody can ever touch it), and a near-miss of a word ('Key', 'ofboard') is a typo, not a file."""
    if value in HANDOVER_WORDS:
        return
    path = Path(value)
    name = path.name.lower()
    near = difflib.get_close_matches(name, HANDOVER_WORDS, n=1, cutoff=0.75)
    if near and (name in HANDOVER_WORDS or not path.suffix) and not path.exists():
        raise bad("handover_confirm", f"{value!r} is neither 'offboard' nor 'key' (did you mean {near[0]!r}?); "
                  "a flag file is a path with a suffix, e.g. /run/lorasar/handover.flag")
    if not path.parent.is_dir():
        raise bad("handover_confirm", f"{value!r}: must be 'offboard', 'key' or a flag file's path in an "
                  f"existing folder, but the folder {str(path.parent)!r} does not exist")


def _check_fence(cfg: CompanionConfig, bad: Any, origins: dict[str, str]) -> None:
    """The allowed disc (the fence less its margin, one slot of flight) must contain home, where the
    search starts: a fence elsewhere sends the drone on a long transit clipped toward it."""
    margin = cfg.speed_m_s * cfg.slot_s
    key, where = ("search_radius_m", "") if cfg.geofence is None else ("geofence", f"{cfg.geofence}: ")
    try:
        fence = cfg.fence()
    except ConfigError as exc:
        raise bad("geofence", str(exc)) from exc
    if fence.radius_m <= margin:
        raise bad(key, f"{where}radius {fence.radius_m:g} m is not larger than the fence margin {margin:g} m "
                  "(one slot of flight, speed_m_s * slot_s): no room is left to search in")
    dist = math.hypot(*fence.center_en_m)
    if dist > fence.radius_m - margin:
        raise bad(key, f"{where}home (0, 0) is {dist:.0f} m from the fence centre {fence.center_en_m}, outside "
                  f"the allowed disc of radius {fence.radius_m - margin:g} m (radius_m {fence.radius_m:g} less the "
                  f"margin {margin:g} m, speed_m_s * slot_s): the fence must contain home")


def _check_policy(name: str, bad: Any) -> None:
    """The policy must exist: a registry name, or a class the module or file has (imported now)."""
    from companion.policy_loader import PolicyLoadError, _policy_class

    if ":" in name:
        try:
            _policy_class(name)
        except PolicyLoadError as exc:
            raise bad("policy", str(exc)) from exc
        return
    from policies.registry import LEARNED, available, builtin_class

    if builtin_class(name) is not None or name in available():
        return
    if name in LEARNED:
        raise bad("policy", f"{name!r} is not available: policies.learned does not provide it yet")
    raise bad("policy", f"unknown policy {name!r}; available: {', '.join(available())}")


def _relative_to(base: Path, name: str, value: Any) -> Any:
    """A path a config file sets, resolved against the file's folder when relative (as one
    would read it in the file: a service whose working directory is elsewhere finds the same
    file). Not paths, left as they are: a built-in scenario name for ``terrain``, 'offboard' or
    'key' for ``handover_confirm``, a registry name or ``module:Class`` for ``policy``."""
    if not isinstance(value, str) or not value:
        return value
    if name == "policy":
        target, sep, cls = value.rpartition(":")
        if sep and target.endswith(".py") and not Path(target).is_absolute():
            return f"{base / target}:{cls}"
        return value
    if name == "terrain" and not (Path(value).suffix or "/" in value) and not (base / value).exists():
        return value  # a built-in scenario's name (a folder of tiles beside the file is the folder)
    if name == "handover_confirm" and value in ("offboard", "key"):
        return value
    return value if Path(value).is_absolute() else str(base / value)


#: settings whose value is a path (or may be one); a config file's relative ones are its folder's
_PATH_KEYS = ("weights", "geofence", "record", "terrain", "handover_confirm", "policy")


def load_toml(path: str) -> dict[str, Any]:
    """Read a companion TOML file into {field: value}; unknown keys are errors naming the file.
    A relative path in it (``_PATH_KEYS``) is taken from the file's folder, not the working
    directory."""
    try:
        raw = tomllib.loads(Path(path).read_text())
    except FileNotFoundError as exc:
        raise ConfigError(f"{path}: config file not found") from exc
    except (OSError, UnicodeDecodeError) as exc:  # a folder, no permission, not UTF-8 text
        raise ConfigError(f"{path}: cannot read the config file: {exc}") from exc
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from exc
    out: dict[str, Any] = {}
    for key, value in raw.items():
        name = key.replace("-", "_")
        if name not in _FIELDS:
            raise ConfigError(f"{path}: key '{key}': unknown setting (see python -m companion --help)")
        out[name] = _coerce(name, value, path, typed=True)
        if name in _PATH_KEYS:
            out[name] = _relative_to(Path(path).parent, name, out[name])
    return out


#: options whose command-line spelling differs from the field name
_CLI_NAMES = {"mavlink": "--mavlink", "lora": "--lora"}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """Add one option per config field; defaults are None so that unset options do not override TOML."""
    parser.add_argument("--config", metavar="FILE.toml", help="read settings from a TOML file (CLI wins)")
    for f in dataclasses.fields(CompanionConfig):
        if f.name in ("start", "simulation", "truth_en_m"):
            continue
        flag = _CLI_NAMES.get(f.name, "--" + f.name.replace("_", "-"))
        doc = (f.metadata.get("doc") or _DOCS.get(f.name, "")).replace("%", "%%")
        default = f.default if f.default is not dataclasses.MISSING else None
        helptext = doc if default is None else f"{doc} (default: {default})"
        ftype = str(f.type)
        kind = int if ftype.startswith("int") else float if ftype.startswith("float") else str
        parser.add_argument(flag, dest=f.name, type=kind, default=None, metavar=_metavar(f.name, kind),
                            help=helptext)
    group = parser.add_mutually_exclusive_group()
    group.add_argument("--takeoff", dest="start", action="store_const", const="takeoff", default=None,
                       help="arm and climb to the search altitude ourselves (simulation, field tests; default)")
    group.add_argument("--wait-for-handover", dest="start", action="store_const", const="handover",
                       help="never arm: wait until the pilot has flown up and confirms (see --handover-confirm)")
    parser.add_argument("--simulation", action="store_const", const=True, default=None,
                        help="running against python -m sitl run: allows the oracle policy and --truth-en-m")
    parser.add_argument("--truth-en-m", dest="truth_en_m", type=float, nargs=2, metavar=("EAST", "NORTH"),
                        default=None, help="the person's true position (simulation only; for the oracle)")


def _metavar(name: str, kind: type) -> str:
    if name == "policy_options":
        return "KEY=VALUE;..."
    for suffix, unit in (("_m_s", "M/S"), ("_per_s", "1/S"), ("_dbm", "DBM"), ("_m", "M"), ("_s", "S")):
        if name.endswith(suffix):
            return unit
    return {int: "N", float: "X"}.get(kind, name.split("_")[0].upper())


def from_args(args: argparse.Namespace, origins: dict[str, str] | None = None) -> CompanionConfig:
    """Build the config: defaults, then the TOML file (if any), then every option given on the command line.
    ``origins``: filled with where each set value came from (the file or "command line"), for the
    caller to name an error found later (building the policy) with its place."""
    values: dict[str, Any] = {}
    # where each value came from: a range error names that place (not the config file for a
    # value given on the command line)
    origins = {} if origins is None else origins
    if getattr(args, "config", None):
        values.update(load_toml(args.config))
        origins.update(dict.fromkeys(values, args.config))
    for name in _FIELDS:
        value = getattr(args, name, None)
        if value is not None:
            values[name] = _coerce(name, value, "command line")
            origins[name] = "command line"
    if "geofence" in values and values.get("geofence") is not None:
        try:
            load_geofence(values["geofence"])
        except ConfigError as exc:  # the fence file's own error, and where the setting pointed at it
            raise ConfigError(f"{origins.get('geofence', 'configuration')}: key 'geofence': {exc}") from exc
    cfg = validate(CompanionConfig(**values), "built-in default", origins)
    if cfg.start == "takeoff" and "handover_confirm" in origins:
        log.warning("%s: key 'handover_confirm' (%r) has no effect with a takeoff start (--takeoff): it is only "
                    "for --wait-for-handover", origins["handover_confirm"], cfg.handover_confirm)
    return cfg


def _field_docs() -> dict[str, str]:
    """The attribute docstrings of CompanionConfig, read from the source (the --help text)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(CompanionConfig))
    docs: dict[str, str] = {}
    body = tree.body[0].body  # type: ignore[attr-defined]
    for node, nxt in zip(body, body[1:], strict=False):
        if isinstance(node, ast.AnnAssign) and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant):
            docs[node.target.id] = str(nxt.value.value)  # type: ignore[union-attr]
    return docs


_DOCS = _field_docs()
