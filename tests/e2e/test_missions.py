"""End-to-end missions: ``python -m sitl mission`` runs ``sitl run`` and ``companion`` as two processes
(real MAVSDK over UDP loopback, real pty read by pyserial) and the tests check the outcome from the
mission result, the companion's flight record and the SITL's own record.

The missions are flown once per session, two at a time (each is two processes), at the speed factor
the vehicle's README uses for its own tests (12; 16 is its reliable maximum).
"""

from __future__ import annotations

import json
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[2]
MISSIONS = Path(__file__).with_name("missions")
NAMES = ["canyon", "override", "lora_faults", "sigterm", "geofence", "watchdog", "link_drop",
         "low_battery", "policy_crash", "background_crash", "missed_beacons"]

pytestmark = [pytest.mark.slow, pytest.mark.timeout(600)]


def _fly(name: str, report: Path) -> dict:
    figures = [] if name == "canyon" else ["--no-figures"]  # (one mission draws mission.png: ~4 s each)
    out = subprocess.run([sys.executable, "-m", "sitl", "mission", str(MISSIONS / f"{name}.toml"),
                          "--report", str(report), *figures], cwd=REPO, capture_output=True, text=True, timeout=400)
    (report / "mission.stderr").write_text(out.stderr)
    lines = [ln for ln in out.stdout.strip().splitlines() if ln.startswith("{")]
    result = json.loads(lines[-1]) if lines else {"error": f"no result line; stderr: {out.stderr[-2000:]}"}
    result["mission_exit"] = out.returncode
    return result


@pytest.fixture(scope="session")
def flown(tmp_path_factory) -> dict[str, dict]:
    base = tmp_path_factory.mktemp("missions")
    with ThreadPoolExecutor(max_workers=2) as pool:
        futures = {n: pool.submit(_fly, n, base / n) for n in NAMES}
        return {n: f.result() for n, f in futures.items()}


def records(res: dict) -> tuple[list[dict], list[dict], list[dict]]:
    """(companion slots, companion events, SITL rows) of a flown mission."""
    report = Path(res["report"])
    lines = [json.loads(ln) for ln in (report / "flight" / "flight.jsonl").read_text().splitlines()]
    sitl = [json.loads(ln) for ln in (report / "sitl.jsonl").read_text().splitlines()]
    return ([x for x in lines if x["type"] == "slot"], [x for x in lines if x["type"] == "event"], sitl)


def expectations_hold(res: dict) -> None:
    assert "error" not in res or res["error"] is None, res
    failed = {k: v for k, v in res["expectations"].items() if v != "ok"}
    assert not failed, (failed, res)
    assert res["mission_exit"] == 0


def test_canyon_closed_loop_finds_the_person(flown):
    res = flown["canyon"]
    expectations_hold(res)
    assert res["found"] and res["success"]
    assert res["oracle_slots"] == 31 and res["slots"] <= 36
    assert res["hover_distance_m"] <= 50.0 and res["estimate_error_m"] <= 5.0
    slots, events, _ = records(res)
    assert sum(1 for s in slots if s["received"]) >= 0.8 * len(slots)  # reports flowed over the pty
    assert any("PERSON FOUND" in e["text"] and e.get("statustext_sent") for e in events)
    summary = json.loads((Path(res["report"]) / "flight" / "summary.json").read_text())
    assert summary["estimate"]["lat_deg"] == pytest.approx(31.5939, abs=1e-3)
    assert summary["unconfirmed_estimate"] is None  # (a find: no best guess beside it)
    searching = [s for s in slots if s["phase"] == "search"]
    assert searching and all(abs(s["alt_amsl_m"] - 300.0) < 15.0 for s in searching)  # (SITL: sea level = datum)
    assert any(e["text"].startswith("PERSON FOUND 31.59") for e in events)
    assert (Path(res["report"]) / "mission.png").stat().st_size > 10_000  # the flown mission drawn


def test_pilot_override_stops_commanding_and_never_retakes(flown):
    res = flown["override"]
    expectations_hold(res)
    slots, events, sitl = records(res)
    assert max(s["slot"] for s in slots) <= 6  # the override came at slot 5: at most one more slot
    assert any("pilot override" in e["text"] for e in events)
    after = [r["mode"] for r in sitl if r["t_s"] > slots[-1]["t_boot_s"] + 2.0]
    assert after and set(after) == {"POSCTL"}  # never back in offboard
    lines = (Path(res["report"]) / "flight" / "flight.jsonl").read_text()
    assert '"type": "telemetry"' in lines  # kept recording after the override
    assert json.loads((Path(res["report"]) / "flight" / "summary.json").read_text())["reason"].startswith(
        "control released")


def test_lora_blackout_hover_pattern_resume_and_garbage_counted(flown):
    res = flown["lora_faults"]
    expectations_hold(res)
    slots, _, _ = records(res)
    phases = [s["phase"] for s in slots]
    assert "lora_hover" in phases and "lora_pattern" in phases
    first_pattern = phases.index("lora_pattern")
    assert "search" in phases[first_pattern:] or "found" in phases[first_pattern:]  # homing resumed
    assert res["decoder_errors"] >= 5 and res["relay"]["garbage_bytes"] > 0
    assert res["found"]


def test_a_missed_beacons_report_is_taken_in_its_own_slot(flown):
    """The FL gateway reports a missed beacon at its deadline, half a slot after a heard
    beacon's report would have come; the companion's slot windows (boundaries three quarters
    of a slot after the heard reports) hold each report, heard or missed, well inside its own
    slot: none lands on a boundary and is taken a slot late, and no slot holds two."""
    res = flown["missed_beacons"]
    expectations_hold(res)
    report = Path(res["report"])
    lines = [json.loads(ln) for ln in (report / "flight" / "flight.jsonl").read_text().splitlines()]
    t0 = next(x for x in lines if x["type"] == "header")["t0_s"]
    slots = [x for x in lines if x["type"] == "slot" and x["slot"] >= 1]  # (slot 0 takes what came before)
    missed = [s for s in slots if s["seqs"] and not s["received"]]
    assert len(missed) >= 2, "the scenario's losses should give missed-beacon reports"
    for s in slots:
        assert len(s["seqs"]) <= 1, s
        for t in s["arrivals_t_s"]:
            before_boundary = (t0 + s["t_s"] - t) / 2.0  # slots (the scenario's slot is 2 s)
            assert 0.1 <= before_boundary <= 0.9, (s["slot"], s["seqs"], s["received"], before_boundary)


def test_sigterm_leaves_hold_and_a_complete_record(flown):
    res = flown["sigterm"]
    expectations_hold(res)
    slots, events, sitl = records(res)
    assert [s["slot"] for s in slots] == list(range(len(slots))) and len(slots) >= 7
    assert any(e["text"].startswith("Hold: operator stop (SIGTERM)") for e in events)
    summary = json.loads((Path(res["report"]) / "flight" / "summary.json").read_text())
    assert summary["reason"] == "operator stop (SIGTERM)" and summary["slots"] == len(slots)
    assert sitl[-1]["mode"] == "AUTO.LOITER"


def test_geofence_always_east_never_leaves(flown):
    res = flown["geofence"]
    expectations_hold(res)
    slots, _, sitl = records(res)
    assert any("geofence clip" in (s.get("reason") or "") for s in slots)
    assert max(r["pos_enu_m"][0] for r in sitl) > 300.0  # it did fly east, up to the fence
    assert "budget" in res["companion_reason"]


def test_watchdog_zero_velocity_then_hold(flown):
    res = flown["watchdog"]
    expectations_hold(res)
    _, events, _ = records(res)
    texts = [e["text"] for e in events]
    assert any("decision late: velocity" in t for t in texts)
    assert any("decision late: hold" in t for t in texts)


def test_link_drop_pauses_and_does_not_retake(flown):
    res = flown["link_drop"]
    expectations_hold(res)
    _, events, sitl = records(res)
    texts = [e["text"] for e in events]
    assert any("autopilot link lost" in t for t in texts)
    assert any("not taking control back" in t for t in texts)
    assert "OFFBOARD" not in {r["mode"] for r in sitl[-3:]}


def test_low_battery_returns(flown):
    res = flown["low_battery"]
    expectations_hold(res)
    assert "battery" in res["companion_reason"]
    assert res["flown_slots"] >= 2  # it searched until the measured charge crossed the reserve


def test_policy_crash_holds_and_reports(flown):
    res = flown["policy_crash"]
    expectations_hold(res)
    assert "ZeroDivisionError" in res["companion_reason"]
    _, events, sitl = records(res)
    assert any(e["text"].startswith("Hold: policy") for e in events)
    assert sitl[-1]["mode"] == "AUTO.LOITER"


def test_a_failing_background_step_fails_the_next_decision_and_holds(flown):
    res = flown["background_crash"]
    expectations_hold(res)
    assert "KeyError" in res["companion_reason"] and "background bug" in res["companion_reason"]
    slots, events, sitl = records(res)
    assert sum(1 for s in slots if s.get("asked_policy")) == 3  # three decisions; the fourth failed
    assert any(e["text"].startswith("Hold: policy") for e in events)
    assert sitl[-1]["mode"] == "AUTO.LOITER"


@pytest.mark.parametrize("name", ["canyon", "lora_faults"])
def test_replay_of_a_real_flight_chooses_the_same_actions(flown, name):
    folder = Path(flown[name]["report"]) / "flight"
    out = subprocess.run([sys.executable, "-m", "companion", "replay", str(folder)], cwd=REPO,
                         capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stdout + out.stderr
    res = json.loads(out.stdout.strip().splitlines()[-1])
    assert res["checked"] >= 10 and res["mismatches"] == []
