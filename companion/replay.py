"""``python -m companion replay DIR``: re-run the policy on a flight record and check its actions.

The policy is rebuilt from the record's header (name, seed, weights, search context) and asked
again on every slot where the mission asked it, with the history exactly as recorded: at the
length the flown command was computed on (the slot's ``history_len``; a late decision carried
over into the next slot was computed on one slot less than that slot's history). Any different
move, velocity or estimate (position and 95 % radius, where the record has one) is a mismatch;
the command exits 1 when there is one.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from typing import Any

from companion.policy_loader import load_policy, parse_policy_options, reset_policy
from companion.record import read_record
from policies.api import SearchContext, SlotObservation

log = logging.getLogger(__name__)


def _obs(d: dict[str, Any]) -> SlotObservation:
    def num(v: Any) -> float:
        return math.nan if v is None else float(v)

    return SlotObservation(slot=int(d["slot"]), t_s=float(d["t_s"]), pos_enu_m=tuple(d["pos_enu_m"]),
                           received=bool(d["received"]), rssi_dbm=num(d.get("rssi_dbm")),
                           snr_db=num(d.get("snr_db")), prx_dbm=num(d.get("prx_dbm")),
                           last_move=int(d.get("last_move", 4)))


def _context(d: dict[str, Any]) -> SearchContext:
    d = dict(d)
    for key in ("start_enu_m", "fence_center_en_m", "truth_en_m"):
        if d.get(key) is not None:
            d[key] = tuple(d[key])
    return SearchContext(**d)


def replay(folder: str, policy_override: str | None = None, tol: float = 1e-6) -> dict[str, Any]:
    """Re-run the policy on the record; returns {'checked', 'mismatches': [...]}."""
    header, slots = read_record(folder)
    if not header:
        raise ValueError(f"{folder}/flight.jsonl: no header line (not a companion flight record?)")
    if "context" not in header:
        raise ValueError(f"{folder}/flight.jsonl: the mission ended before the search began (its end "
                         "line says why): no decision to replay")
    cfg = header.get("config", {})
    name = policy_override or header["policy"]
    options = parse_policy_options(cfg.get("policy_options")) if policy_override is None else {}
    policy = load_policy(name, int(header.get("seed", 0)), cfg.get("weights"), options)
    ctx = _context(header["context"])
    if cfg.get("terrain"):  # the height map the policy flew with, rebuilt from its setting (and home)
        from companion import terrain as terrain_setting

        home = tuple(math.nan if header.get(k) is None else float(header[k]) for k in ("home_lat_deg", "home_lon_deg"))
        ctx = dataclasses.replace(ctx, terrain=terrain_setting.for_context(
            cfg["terrain"], cfg.get("terrain_seed"), home, ctx.fence_center_en_m, ctx.fence_radius_m))
    reset_policy(policy, ctx, int(header.get("seed", 0)))
    history: list[SlotObservation] = []
    checked = 0
    mismatches: list[dict[str, Any]] = []
    for entry in slots:
        history.append(_obs(entry["obs"]))
        if not entry.get("asked_policy") or entry.get("late"):
            continue
        n = int(entry.get("history_len") or len(history))  # (records before history_len: the whole history)
        cmd = policy.act(list(history[:n]))
        checked += 1
        rec_vel = entry.get("policy_vel_en_m_s") or [math.nan, math.nan]
        same_move = cmd.move == entry.get("move")
        same_vel = all(abs(a - b) <= tol * max(1.0, abs(b)) for a, b in zip(cmd.vel_en_m_s, rec_vel, strict=True))
        rec_est = entry.get("estimate")  # the estimate the companion read after the command, if any
        est = policy.estimate() if rec_est is not None and hasattr(policy, "estimate") else None
        replayed_est = None if est is None else [est.east_m, est.north_m, est.radius95_m]
        same_est = rec_est is None or (replayed_est is not None and all(
            abs(a - b) <= tol * max(1.0, abs(b))
            for a, b in zip(replayed_est, (rec_est["east_m"], rec_est["north_m"], rec_est["radius95_m"]), strict=True)))
        if not (same_move and same_vel and same_est and bool(cmd.found) == bool(entry.get("found", False))):
            mismatches.append({"slot": entry["slot"], "recorded_move": entry.get("move"), "replayed_move": cmd.move,
                               "recorded_vel": rec_vel, "replayed_vel": list(cmd.vel_en_m_s), "history_len": n,
                               "recorded_estimate": rec_est, "replayed_estimate": replayed_est})
    return {"folder": str(folder), "policy": name, "slots": len(slots), "checked": checked,
            "mismatches": mismatches}
