"""The regression missions' ``ci`` subset, flown through the real command, plus the runner's own logic.

``test_ci_missions_pass`` runs ``python -m sitl missions tests/missions --tag ci --jobs 2``
exactly as CI would: each mission starts ``python -m sitl run`` and ``python -m companion``
as separate processes (real MAVSDK over loopback UDP, real pty read by pyserial), and the
runner must exit 0 with every mission passed and the JUnit/JSON/markdown reports written.
The other tests check the runner's selection, baseline comparison and report writers on
outcomes built here, without flying.
"""

from __future__ import annotations

import json
import subprocess
import sys
import tomllib
import xml.etree.ElementTree as ET
from pathlib import Path

import pytest

from sitl.cli import missions as M

REPO = Path(__file__).resolve().parents[1]
LIBRARY = REPO / "tests" / "missions"


def test_library_files_load_and_ci_subset_is_small(tmp_path):
    from sitl.cli.mission import load_mission

    found = M.discover([str(LIBRARY)], [])
    names = {data["name"] for _, data in found}
    for must in ("canyon_bayes", "plain_bayes", "plain_08r_bayes", "canyon_greedy", "canyon_rl", "canyon_meta",
                 "valley_bayes", "canyon_loss30", "canyon_loss60", "canyon_blackout", "canyon_link_drop",
                 "canyon_override", "canyon_low_battery", "canyon_garbage", "canyon_simavr", "canyon_sigkill"):
        assert must in names
    for f, data in found:
        copy = tmp_path / f.name
        runner = M.mission_without_runner_table(f, copy)
        assert runner == data.get("runner", {})
        mission = load_mission(str(copy))  # raises on an unknown key or a bad file
        assert Path(mission["scenario"]).exists() or not str(mission["scenario"]).endswith(".toml")
        assert tomllib.loads(copy.read_text()) == {k: v for k, v in mission.items()
                                                   if k != "scenario"} | {"scenario": mission["scenario"]}
    ci = M.discover([str(LIBRARY)], ["ci"])
    assert 4 <= len(ci) <= 8
    assert all("ci" in data["tags"] for _, data in ci)


def test_loss_variants_really_set_the_loss():
    from sitl.world.scenario import load_scenario

    assert load_scenario(LIBRARY / "scenarios" / "canyon_loss30.toml").loss_probability == pytest.approx(0.3)
    assert load_scenario(LIBRARY / "scenarios" / "canyon_loss60.toml").loss_probability == pytest.approx(0.6)


def _outcome(name, rc=0, slots=40, err=10.0, **kw):
    res = {"policy": "bayes", "slots": slots, "oracle_slots": 31, "ratio": slots / 31 if slots else None,
           "estimate_error_m": err, "expectations": kw.pop("expectations", {"found": "ok"})}
    return M.MissionOutcome(name, f"{name}.toml", ["ci"], rc, 12.0, res, **kw)


def test_baseline_compare_flags_only_real_regressions():
    base = {"a": {"slots": 40, "estimate_error_m": 10.0}, "b": {"slots": 40}, "c": {"slots": 40},
            "d": {"slots": 40, "estimate_error_m": 10.0}}
    within = int(40 * (1 + M.SLOTS_TOLERANCE) + M.SLOTS_SLACK)
    outs = [_outcome("a", slots=within), _outcome("b", slots=within + 1), _outcome("c", slots=None),
            _outcome("d", err=10.0 + M.ERROR_SLACK_M + 1), _outcome("new", slots=500)]
    M.compare_baseline(outs, base)
    assert [o.passed for o in outs] == [True, False, False, False, True]
    assert "baseline 40" in outs[1].regression and "not found" in outs[2].regression
    assert "estimate error" in outs[3].regression


def test_reports_name_the_failing_expectation(tmp_path):
    outs = [_outcome("good"), _outcome("bad", rc=1, expectations={"found": "ok",
                                                                 "found_within_slots": "FAIL: slots=90 > 60"})]
    table = M.summary_table(outs)
    assert "bad" in table and "found_within_slots: slots=90 > 60" in table and "1 passed, 0 known failures" in table
    assert "1 failed" in table
    M.write_junit(outs, tmp_path / "junit.xml")
    suite = ET.parse(tmp_path / "junit.xml").getroot()
    assert suite.get("tests") == "2" and suite.get("failures") == "1"
    failure = suite.find("testcase[@name='bad']/failure")
    assert failure is not None and "found_within_slots" in failure.get("message")
    base = M.update_baseline(outs, {}, tmp_path / "baseline.json")
    assert set(base) == {"good"} and base["good"]["slots"] == 40


def test_known_failures_excuse_only_the_search_targets(tmp_path):
    search_miss = {"found": "FAIL: found=False", "found_within_slots": "FAIL: slots=None > 60"}
    safety_miss = {"found": "FAIL: found=False", "final_mode": "FAIL: final_mode=OFFBOARD"}
    outs = [_outcome("xfail", rc=1, expectations=search_miss, known_failure="issue 5"),
            _outcome("unsafe", rc=1, expectations=safety_miss, known_failure="issue 5"),
            _outcome("crashed", rc=2, known_failure="issue 5"),
            _outcome("xpass", known_failure="issue 5"),
            _outcome("plain_fail", rc=1, expectations=search_miss)]
    assert [o.status for o in outs] == ["XFAIL", "FAIL", "ERROR", "XPASS", "FAIL"]
    assert [o.passed for o in outs] == [True, False, False, True, False]
    table = M.summary_table(outs)
    assert "1 passed, 1 known failures" in table and "3 failed" in table
    M.write_junit(outs, tmp_path / "junit.xml")
    suite = ET.parse(tmp_path / "junit.xml").getroot()
    assert suite.get("failures") == "3"
    assert suite.find("testcase[@name='xfail']/skipped") is not None


@pytest.mark.slow
@pytest.mark.timeout(900)
def test_ci_missions_pass(tmp_path):
    """The whole ``ci`` subset, real processes; prints the summary table on failure."""
    report = tmp_path / "missions"
    cmd = [sys.executable, "-m", "sitl", "missions", str(LIBRARY), "--tag", "ci", "--jobs", "2",
           "--report", str(report), "--timeout-s", "300"]
    proc = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True, timeout=880)
    assert proc.returncode == 0, f"ci missions failed:\n{proc.stdout}\n{proc.stderr[-3000:]}"
    results = json.loads((report / "results.json").read_text())
    n_ci = len(M.discover([str(LIBRARY)], ["ci"]))
    assert len(results["missions"]) == n_ci and all(m["passed"] for m in results["missions"])
    found = [m for m in results["missions"] if m["result"].get("found")]
    assert found and all(m["result"]["slots"] >= m["result"]["oracle_slots"] for m in found)
    suite = ET.parse(report / "junit.xml").getroot()
    assert suite.get("failures") == "0" and suite.get("tests") == str(n_ci)
    assert "## canyon_oracle" in (report / "report.md").read_text()


def test_final_mode_may_list_the_acceptable_safe_ends():
    from sitl.cli._mission_judge import check_expectations

    either = {"final_mode": ["AUTO.LOITER", "AUTO.RTL"]}
    assert check_expectations(either, {"final_mode": "AUTO.RTL"}) == {"final_mode": "ok"}
    assert check_expectations(either, {"final_mode": "OFFBOARD"})["final_mode"].startswith("FAIL")
    assert check_expectations({"final_mode": "AUTO.LOITER"}, {"final_mode": "AUTO.RTL"})["final_mode"] != "ok"
