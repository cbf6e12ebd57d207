"""Judging a closed-loop mission: following the companion's flight record as it grows, comparing the
flight with the world model's oracle and the truth, and checking a mission file's expectations.

Used by ``python -m sitl mission`` (``sitl/cli/mission.py``); reads the companion's files only (the
``sitl`` package never imports ``companion``).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any


def read_jsonl(path: Path) -> list[dict[str, Any]]:
    if not path.exists():
        return []
    out = []
    for line in path.read_text().splitlines():
        try:
            out.append(json.loads(line))
        except json.JSONDecodeError:
            continue
    return out


class RecordTail:
    """Follows the companion's flight.jsonl as it grows."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._pos = 0
        self._partial = ""
        self.slots: list[dict[str, Any]] = []
        self.events: list[dict[str, Any]] = []

    def poll(self) -> list[dict[str, Any]]:
        if not self.path.exists():
            return []
        with self.path.open() as fh:
            fh.seek(self._pos)
            chunk = fh.read()
            self._pos = fh.tell()
        text = self._partial + chunk
        lines = text.split("\n")
        self._partial = lines.pop()
        new = []
        for line in lines:
            try:
                obj = json.loads(line)
            except json.JSONDecodeError:
                continue
            if obj.get("type") == "slot":
                self.slots.append(obj)
                new.append(obj)
            elif obj.get("type") == "event":
                self.events.append(obj)
        return new


def latlon_error_m(est: dict[str, Any], scenario: Any) -> float | None:
    """Metres from the estimate's reported lat/lon (what the operator is sent), read back into the
    scenario's east/north around its own home, to the person (the error judged in east/north alone
    would pass a companion whose lat/lon were wrong: a home misread, a conversion misapplied)."""
    lat, lon = est.get("lat_deg"), est.get("lon_deg")
    if not (isinstance(lat, int | float) and isinstance(lon, int | float) and math.isfinite(lat + lon)):
        return None
    from sitl.world.geodesy import geodetic_to_enu

    enu = geodetic_to_enu(lat, lon, 0.0, scenario.home_lat_deg, scenario.home_lon_deg)
    return math.dist((float(enu[0]), float(enu[1])), scenario.person_en_m)


def judge(mission: dict[str, Any], scenario: Any, flight: list[dict[str, Any]], summary: dict[str, Any],
          sitl_rows: list[dict[str, Any]]) -> dict[str, Any]:
    """Compare the flight with the world model's oracle and the truth."""
    person = tuple(float(v) for v in scenario.person_en_m)
    slot_len_m = scenario.speed_m_s * scenario.slot_s
    start = tuple(flight[0]["pos_enu_m"][:2]) if flight else tuple(float(v) for v in scenario.start_en_m)
    d0 = math.dist(start, person)
    oracle_slots = math.ceil(max(d0 - scenario.found_radius_m, 0.0) / slot_len_m) + 1
    found_slot = next((s["slot"] for s in flight if s.get("found_accepted", s.get("found"))), None)
    declared = found_slot is not None and bool(summary.get("found"))
    final_pos = None
    if sitl_rows:
        final_pos = tuple(sitl_rows[-1]["pos_enu_m"][:2])
    elif flight:
        final_pos = tuple(flight[-1]["pos_enu_m"][:2])
    hover_dist = math.dist(final_pos, person) if final_pos else math.inf
    found = declared and hover_dist <= scenario.found_radius_m
    slots = found_slot + 1 if found else None
    upto = flight[: (found_slot + 1)] if found_slot is not None else flight
    gaps = []
    ux, uy = ((person[0] - start[0]) / d0, (person[1] - start[1]) / d0) if d0 > 0 else (0.0, 0.0)
    for s in upto:
        travel = min(s["slot"] * slot_len_m, d0)
        oracle = (start[0] + ux * travel, start[1] + uy * travel)
        gaps.append(math.dist(tuple(s["pos_enu_m"][:2]), oracle))
    est = summary.get("estimate") or {}
    est_err = (math.dist((est["east_m"], est["north_m"]), person) if est.get("east_m") is not None else None)
    latlon_err = latlon_error_m(est, scenario)
    return {
        "found": found, "slots": slots, "oracle_slots": oracle_slots,
        "ratio": (slots / oracle_slots) if slots else None,
        "trajectory_gap_m": (sum(gaps) / len(gaps)) if gaps else None,
        "estimate_error_m": est_err, "estimate_latlon_error_m": latlon_err,
        "estimate_radius95_m": est.get("radius95_m"),
        "success": bool(found and slots <= scenario.max_slots),
        "hover_distance_m": hover_dist if math.isfinite(hover_dist) else None,
        "flown_slots": len(flight),
        "max_distance_from_home_m": max((math.hypot(*r["pos_enu_m"][:2]) for r in sitl_rows), default=None),
        "final_mode": sitl_rows[-1].get("mode") if sitl_rows else None,
    }


def check_expectations(expect: dict[str, Any], res: dict[str, Any]) -> dict[str, str]:
    """{name: 'ok' | 'FAIL: why'} for every expectation of the mission file."""
    out: dict[str, str] = {}

    def check(name: str, ok: bool, why: str) -> None:
        out[name] = "ok" if ok else f"FAIL: {why}"

    for key, want in expect.items():
        if key == "found":
            check(key, res["found"] == bool(want), f"found={res['found']}")
        elif key == "success":
            check(key, res["success"] == bool(want), f"success={res['success']}")
        elif key == "found_within_slots":
            check(key, res["slots"] is not None and res["slots"] <= want, f"slots={res['slots']} > {want}")
        elif key == "max_estimate_error_m":
            err = res["estimate_error_m"]
            check(key, err is not None and err <= want, f"estimate_error_m={err} > {want}")
            ll = res.get("estimate_latlon_error_m")  # the position the operator is given, read back
            if out[key] == "ok" and ll is not None and ll > want:
                check(key, False, f"estimate_latlon_error_m={ll} > {want} (the reported lat/lon)")
        elif key == "max_ratio":
            check(key, res["ratio"] is not None and res["ratio"] <= want, f"ratio={res['ratio']} > {want}")
        elif key == "final_mode":
            ok = res["final_mode"] in want if isinstance(want, list) else res["final_mode"] == want
            check(key, ok, f"final_mode={res['final_mode']}")
        elif key == "companion_exit":
            check(key, res["companion_exit"] == want, f"companion_exit={res['companion_exit']}")
        elif key == "max_distance_from_home_m":
            dist = res["max_distance_from_home_m"]
            check(key, dist is not None and dist <= want, f"max distance {dist} > {want}")
        elif key == "min_garbage_errors":
            errs = res.get("decoder_errors") or 0
            check(key, errs >= want, f"decoder errors {errs} < {want}")
        elif key == "never_commanded_after_override":
            v = res.get("slots_commanded_after_override")
            check(key, v == 0 if want else True, f"{v} slots commanded after the override")
        elif key == "pattern_flown":
            check(key, bool(res.get("pattern_slots")) == bool(want), f"pattern_slots={res.get('pattern_slots')}")
    return out
