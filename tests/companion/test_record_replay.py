"""Flight record files and ``python -m companion replay``."""

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

from companion.record import FlightRecord, read_record
from policies.api import SearchContext, SlotObservation

POLICY = str(Path(__file__).with_name("policies_for_tests.py")) + ":RandomWalk"
REPO = Path(__file__).resolve().parents[2]


def write_record(folder, tamper_slot=None, policy=POLICY, tamper_estimate_slot=None):
    """A 12-slot record of ``policy`` as the companion writes one; ``tamper_slot``: that slot's move
    recorded wrong; ``tamper_estimate_slot``: that slot's estimate recorded 1 m wider."""
    from companion.policy_loader import load_policy, reset_policy

    ctx = SearchContext(simulation=False)
    pol = load_policy(policy)
    reset_policy(pol, ctx, 3)
    rec = FlightRecord(folder)
    rec.header(config={"weights": None}, context=dataclasses.asdict(ctx), policy=policy, seed=3)
    history = []
    pos = [0.0, 0.0, 300.0]
    for k in range(12):
        received = k % 3 != 0
        obs = SlotObservation(k, 2.0 * k, tuple(pos), received, -110.0 if received else math.nan,
                              -3.0 if received else math.nan, -112.0 if received else math.nan)
        history.append(obs)
        cmd = pol.act(list(history))
        move = cmd.move if k != tamper_slot else (cmd.move + 1) % 4
        entry = {"slot": k, "t_s": obs.t_s, "pos_enu_m": list(pos), "lat_deg": 31.5 + k * 1e-4, "lon_deg": 50.0,
                 "alt_m": 300.0, "obs": dataclasses.asdict(obs), "asked_policy": True, "move": move,
                 "policy_vel_en_m_s": list(cmd.vel_en_m_s), "found": False, "prx_dbm": obs.prx_dbm,
                 "received": received}
        est = pol.estimate() if hasattr(pol, "estimate") else None
        if est is not None:
            entry["estimate"] = {"east_m": est.east_m, "north_m": est.north_m,
                                 "radius95_m": est.radius95_m + (1.0 if k == tamper_estimate_slot else 0.0)}
        rec.slot(entry)
        pos[0] += cmd.vel_en_m_s[0] * 2.0
        pos[1] += cmd.vel_en_m_s[1] * 2.0
    rec.finish({"found": False, "estimate": {"east_m": 10.0, "north_m": 5.0, "radius95_m": 30.0,
                                              "lat_deg": 31.5, "lon_deg": 50.0},
                "fence": {"center_en_m": [0, 0], "radius_m": 1000.0}, "start_utc": "2026-01-01T00:00:00+00:00"})


def replay(folder):
    return subprocess.run([sys.executable, "-m", "companion", "replay", str(folder)], cwd=REPO,
                          capture_output=True, text=True, timeout=60)


def test_record_files_are_complete_and_strict_json(tmp_path):
    write_record(tmp_path)
    for name in ("flight.jsonl", "summary.json", "track.kml", "track.gpx", "flight.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    for line in (tmp_path / "flight.jsonl").read_text().splitlines():
        json.loads(line, parse_constant=lambda c: (_ for _ in ()).throw(ValueError(c)))
    header, slots = read_record(tmp_path)
    assert header["seed"] == 3 and len(slots) == 12
    assert (tmp_path / "flight.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "<coordinates>50.0000000,31.5000000" in (tmp_path / "track.kml").read_text()
    assert (tmp_path / "track.gpx").read_text().count("<trkpt") == 12


def test_replay_agrees_then_catches_a_changed_action(tmp_path):
    good, bad = tmp_path / "good", tmp_path / "bad"
    write_record(good)
    out = replay(good)
    assert out.returncode == 0, out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["checked"] == 12 and res["mismatches"] == []
    write_record(bad, tamper_slot=7)
    out = replay(bad)
    assert out.returncode == 1
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert [m["slot"] for m in res["mismatches"]] == [7]


def test_truncated_last_line_is_ignored(tmp_path):
    write_record(tmp_path)
    with (tmp_path / "flight.jsonl").open("a") as fh:
        fh.write('{"type": "slot", "slot": 99, "t_s"')
    _, slots = read_record(tmp_path)
    assert slots[-1]["slot"] == 11


def _bayes_record(folder, options: str | None):
    """A bayes flight flown with ``options`` (the policy_options setting), its record's header
    stating ``options``."""
    from companion.policy_loader import load_policy, parse_policy_options, reset_policy

    ctx = SearchContext(simulation=False, fence_radius_m=3000.0)
    pol = load_policy("bayes", 0, None, parse_policy_options("info_candidates=3; info_replan_slots=2"))
    reset_policy(pol, ctx, 5)
    rec = FlightRecord(folder)
    rec.header(config={"weights": None, "policy_options": options}, context=dataclasses.asdict(ctx),
               policy="bayes", seed=5)
    history, pos = [], [0.0, 0.0, 300.0]
    for k in range(10):
        prx = -105.0 - 0.5 * k + (1.5 if k % 2 else -1.5)
        obs = SlotObservation(k, 2.0 * k, tuple(pos), True, prx + 0.5, 3.0, prx)
        history.append(obs)
        cmd = pol.act(list(history))
        rec.slot({"slot": k, "t_s": obs.t_s, "pos_enu_m": list(pos), "lat_deg": 31.5, "lon_deg": 50.0,
                  "alt_m": 300.0, "obs": dataclasses.asdict(obs), "asked_policy": True, "move": cmd.move,
                  "policy_vel_en_m_s": list(cmd.vel_en_m_s), "found": bool(cmd.found), "prx_dbm": prx,
                  "received": True})
        pos[0] += cmd.vel_en_m_s[0] * 2.0
        pos[1] += cmd.vel_en_m_s[1] * 2.0
    rec.finish({"found": False, "fence": {"center_en_m": [0, 0], "radius_m": 3000.0},
                "start_utc": "2026-01-01T00:00:00+00:00"})


def test_replay_rebuilds_the_policy_with_the_recorded_policy_options(tmp_path):
    from companion.replay import replay as replay_record

    _bayes_record(tmp_path / "with", "info_candidates=3; info_replan_slots=2")
    res = replay_record(str(tmp_path / "with"))
    assert res["checked"] == 10 and res["mismatches"] == []
    # the same flight, its record not stating the options: the defaults choose other legs
    _bayes_record(tmp_path / "without", None)
    assert replay_record(str(tmp_path / "without"))["mismatches"]


def test_the_header_is_line_one_from_the_start_and_the_search_fields_fill_it_in_place(tmp_path):
    rec = FlightRecord(tmp_path)
    rec.begin(config={"weights": None}, policy=POLICY, seed=3)
    rec.event(1.0, "offboard active")
    first = (tmp_path / "flight.jsonl").read_text().splitlines()
    assert json.loads(first[0])["type"] == "header" and json.loads(first[0])["search_started"] is False
    size_before = (tmp_path / "flight.jsonl").stat().st_size
    rec.header(context=dataclasses.asdict(SearchContext()), t0_s=12.5, home_lat_deg=47.0, home_lon_deg=8.0)
    text = (tmp_path / "flight.jsonl").read_text()
    assert len(text) == size_before  # filled in place: no other line moved
    lines = text.splitlines()
    header = json.loads(lines[0])
    assert header["type"] == "header" and header["search_started"] is True and header["t0_s"] == 12.5
    assert header["policy"] == POLICY and header["context"]["slot_s"] == 2.0
    assert lines[1:] == first[1:]
    rec.slot({"slot": 0, "t_s": 0.0})
    rec.finish({"fence": {}, "start_utc": None})
    got, slots = read_record(tmp_path)
    assert got["t0_s"] == 12.5 and [s["slot"] for s in slots] == [0]
    assert [json.loads(ln)["type"] for ln in (tmp_path / "flight.jsonl").read_text().splitlines()] == [
        "header", "event", "slot", "end"]


def test_replay_asks_a_carried_over_decision_at_the_history_it_was_computed_on(tmp_path):
    """Slot 6's decision was late and flown in slot 7: computed on 7 slots of history, not 8."""
    from companion.policy_loader import load_policy, reset_policy
    from companion.replay import replay as replay_record

    ctx = SearchContext(simulation=False)
    pol = load_policy(POLICY)
    reset_policy(pol, ctx, 3)
    rec = FlightRecord(tmp_path)
    rec.header(config={"weights": None}, context=dataclasses.asdict(ctx), policy=POLICY, seed=3)
    history = []
    for k in range(10):
        obs = SlotObservation(k, 2.0 * k, (0.0, 0.0, 300.0), k % 3 != 0, -110.0, -3.0, -112.0)
        history.append(obs)
        entry = {"slot": k, "t_s": obs.t_s, "pos_enu_m": [0.0, 0.0, 300.0], "obs": dataclasses.asdict(obs),
                 "asked_policy": True, "late": k == 6, "received": obs.received}
        if k != 6:
            n = len(history) - 1 if k == 7 else len(history)
            cmd = pol.act(list(history[:n]))
            entry.update(move=cmd.move, policy_vel_en_m_s=list(cmd.vel_en_m_s), found=False, history_len=n,
                         carried_over=k == 7)
        rec.slot(entry)
    rec.finish({"fence": {}, "start_utc": None})
    res = replay_record(str(tmp_path))
    assert res["checked"] == 9 and res["mismatches"] == []


def test_replay_catches_a_changed_estimate(tmp_path):
    """The output review: replay compared moves and velocities only; an estimate (the position the
    operator is given) that differed on replay passed."""
    from companion.replay import replay as replay_record

    guess = str(Path(__file__).with_name("policies_for_tests.py")) + ":EastWithGuess"
    for name, tamper in (("good", None), ("bad", 4)):
        write_record(tmp_path / name, policy=guess, tamper_estimate_slot=tamper)
        res = replay_record(str(tmp_path / name))
        assert res["checked"] == 12
        assert [m["slot"] for m in res["mismatches"]] == ([] if tamper is None else [tamper])
