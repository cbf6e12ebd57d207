"""The mission file of ``python -m sitl mission``: its keys, and a reader that checks every key and
the type of every known value before any process starts (:func:`load_mission`)."""

from __future__ import annotations

import math
import tomllib
from pathlib import Path
from typing import Any

MISSION_KEYS = {"name", "description", "scenario", "policy", "seed", "speed", "tags", "known_failure", "companion",
                "expect",
                "faults", "timeout_s", "lora_link", "vehicle_params", "link_seed"}
EXPECT_KEYS = {"found", "found_within_slots", "max_estimate_error_m", "max_ratio", "final_mode", "companion_exit",
               "never_commanded_after_override", "min_garbage_errors", "max_distance_from_home_m", "success",
               "pattern_flown"}
FAULT_KEYS = {"pilot_override_slot", "lora_blackout_slots", "link_drop_slot", "link_drop_s",
              "serial_garbage_bytes", "sigterm_slot", "low_battery_reserve"}


SET_BY_MISSION = {
    "start": "set by sitl mission itself: it always takes off (a handover is flown by tests/e2e/test_handover.py)",
    "simulation": "set by sitl mission itself: it always flies in simulation",
    "truth_en_m": "set by sitl mission itself: the scenario's person",
    "lora": "set by sitl mission itself: the SITL's gateway pty",
    "mavlink": "set by sitl mission itself: the SITL's port",
    "record": "set by sitl mission itself: the report folder's flight/",
}
"""[companion] keys the mission sets (a value from the file would have reached the companion as a
second, conflicting option, or as an option it does not have)"""


def _companion_keys() -> frozenset[str]:
    import dataclasses

    from companion.config import CompanionConfig

    return frozenset(f.name for f in dataclasses.fields(CompanionConfig))


class MissionFileError(ValueError):
    """A mission file is wrong; the message names the file and the key."""


def _is_int(v: Any) -> bool:
    return isinstance(v, int) and not isinstance(v, bool)


def _is_num(v: Any) -> bool:
    return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)


def _check_values(path: Path, data: dict[str, Any]) -> None:
    """Type- and range-check a mission file's known keys; MissionFileError names the file and the key."""
    from sitl.cli.run import MAX_SPEED
    from sitl.world.scenario import SEED_MAX

    def fail(key: str, why: str) -> None:
        raise MissionFileError(f"{path}: key '{key}': {why}, got {value!r}")

    for key in ("companion", "expect", "faults", "vehicle_params"):
        if key in data and not isinstance(data[key], dict):
            value = data[key]
            fail(key, f"a table expected ([{key}])")
    for key, value in data.items():
        if key in ("name", "description", "scenario", "policy", "known_failure") and not isinstance(value, str):
            fail(key, "a string expected")
        elif key == "tags" and not (isinstance(value, list) and all(isinstance(t, str) for t in value)):
            fail(key, "a list of strings expected")
        elif key in ("seed", "link_seed") and not (_is_int(value) and 0 <= value <= SEED_MAX):
            fail(key, f"a whole number in [0, {SEED_MAX}] expected")
        elif key == "speed" and not (_is_num(value) and 0 < value <= MAX_SPEED):
            fail(key, f"a number > 0 and at most {MAX_SPEED:g} (the SITL's hard limit) expected")
        elif key == "timeout_s" and not (_is_num(value) and value > 0):
            fail(key, "a number of seconds > 0 expected")
        elif key == "lora_link" and value not in ("python", "simavr"):
            fail(key, "'python' or 'simavr' expected")
    for key, value in data.get("faults", {}).items():
        key = f"faults.{key}"
        if key in ("faults.pilot_override_slot", "faults.link_drop_slot", "faults.sigterm_slot",
                   "faults.serial_garbage_bytes") and not (_is_int(value) and value >= 0):
            fail(key, "a whole number >= 0 expected")
        elif key == "faults.lora_blackout_slots" and not (
                isinstance(value, list) and len(value) == 2 and all(_is_int(v) and v >= 0 for v in value)
                and value[0] <= value[1]):
            fail(key, "two slot numbers [a, b] expected, 0 <= a <= b")
        elif key == "faults.link_drop_s" and not (_is_num(value) and value >= 0):
            fail(key, "a number of simulated seconds >= 0 expected")
        elif key == "faults.low_battery_reserve" and not (_is_num(value) and 0 <= value <= 1):
            fail(key, "a battery fraction in [0, 1] expected")
    for key, value in data.get("expect", {}).items():
        key = f"expect.{key}"
        if key in ("expect.found", "expect.success", "expect.never_commanded_after_override",
                   "expect.pattern_flown") and not isinstance(value, bool):
            fail(key, "true or false expected")
        elif key in ("expect.found_within_slots", "expect.min_garbage_errors") and not (_is_int(value) and value >= 0):
            fail(key, "a whole number >= 0 expected")
        elif key == "expect.companion_exit" and not _is_int(value):
            fail(key, "an exit code (a whole number) expected")
        elif key in ("expect.max_estimate_error_m", "expect.max_ratio", "expect.max_distance_from_home_m") \
                and not (_is_num(value) and value >= 0):
            fail(key, "a number >= 0 expected")
        elif key == "expect.final_mode" and not (isinstance(value, str) or (
                isinstance(value, list) and value and all(isinstance(m, str) for m in value))):
            fail(key, "a mode name or a list of mode names expected")
    for key, value in data.get("companion", {}).items():
        if key in SET_BY_MISSION:
            fail(f"companion.{key}", SET_BY_MISSION[key])
        if key not in _companion_keys():
            fail(f"companion.{key}", "not a python -m companion setting (python -m companion --help lists them)")
        if not isinstance(value, str | int | float) or isinstance(value, bool):
            fail(f"companion.{key}", "a string or a number expected (a companion option's value)")
    for key, value in data.get("vehicle_params", {}).items():
        if not (_is_num(value) or isinstance(value, bool)):
            fail(f"vehicle_params.{key}", "a number expected (a PX4 parameter value)")


def load_mission(target: str) -> dict[str, Any]:
    """A mission dict from a mission file, or a bare mission for a scenario name/file.

    Every key and the type of every known value is checked here, before any process starts.
    """
    path = Path(target)
    if path.suffix == ".toml" and path.is_file():
        try:
            data = tomllib.loads(path.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise MissionFileError(f"{path}: not valid TOML: {exc}") from exc
        except (OSError, UnicodeDecodeError) as exc:
            raise MissionFileError(f"{path}: cannot read: {exc}") from exc
        if "scenario" not in data:
            if "terrain" in data or "person" in data:  # a scenario file, not a mission file
                return {"name": path.stem, "scenario": str(path)}
            raise MissionFileError(f"{path}: key 'scenario': missing")
        for key in data:
            if key not in MISSION_KEYS:
                raise MissionFileError(f"{path}: key '{key}': unknown (known: {sorted(MISSION_KEYS)})")
        _check_values(path, data)
        for table, known in (("expect", EXPECT_KEYS), ("faults", FAULT_KEYS)):
            for key in data.get(table, {}):
                if key not in known:
                    raise MissionFileError(f"{path}: key '{table}.{key}': unknown (known: {sorted(known)})")
        scen = data["scenario"]
        if str(scen).endswith(".toml") and not Path(scen).is_absolute():
            cand = path.parent / scen
            data["scenario"] = str(cand if cand.exists() else scen)
        data.setdefault("name", path.stem)
        return data
    return {"name": Path(target).stem, "scenario": target}
