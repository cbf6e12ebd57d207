"""Review round 34 of the ``python -m sitl`` tools: bad inputs get one line and exit 2, before anything
is flown; ``sitl mission`` stops its children on SIGTERM and exits 2 when the mission was not flown.

Most tests call the CLI in-process with process starts forbidden (``no_processes``), so a check that
is missing fails at once instead of flying a mission. The three closed-loop tests fly the small
``fast.toml`` for a few seconds at most.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from sitl_testlib import FAST_SCENARIO, REPO

import sitl.cli.mission as mission_cli
import sitl.cli.missions as missions_cli
from sitl.__main__ import build_parser, main
from sitl.cli.mission import MissionFileError, load_mission
from sitl.cli.missions import children_of
from sitl.world.scenario import ScenarioError, load_scenario

SEED_MAX = 2**63 - 1  # a scenario file's largest seed
ORACLE_MISSION = REPO / "tests" / "missions" / "canyon_oracle.toml"


@pytest.fixture
def no_processes(monkeypatch, restore_signals):
    """Fail the test if the CLI starts any process (the SITL, the companion, a mission)."""
    def refuse(*args, **kwargs):
        raise AssertionError(f"a process was started: {args[0] if args else kwargs}")

    monkeypatch.setattr(subprocess, "Popen", refuse)


def _cmdline(pid: int) -> bytes | None:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return None


def _descendants(pid: int) -> list[int]:
    out, todo = [], [pid]
    while todo:
        kids = children_of(todo.pop())
        out += kids
        todo += kids
    return out


def _stop(pid: int) -> None:
    try:
        os.kill(pid, signal.SIGKILL)
    except OSError:
        pass


def _mission(tmp_path: Path, *extra: str, report: str = "r") -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "sitl", "mission", str(FAST_SCENARIO), "--report",
                           str(tmp_path / report), *extra], cwd=REPO, capture_output=True, text=True, timeout=120)


def _last_json(text: str) -> dict:
    return json.loads([ln for ln in text.splitlines() if ln.startswith("{")][-1])


# ---------------------------------------------------------------------------------------- H1, H2


def test_sigterm_to_sitl_mission_stops_the_sitl_and_the_companion(tmp_path):
    errfile = (tmp_path / "mission.stderr").open("w")
    proc = subprocess.Popen([sys.executable, "-m", "sitl", "mission", str(FAST_SCENARIO), "--policy", "oracle",
                             "--report", str(tmp_path / "r")], cwd=REPO, stdout=subprocess.DEVNULL, stderr=errfile)
    started: dict[int, bytes | None] = {}
    try:
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline and proc.poll() is None:
            started = {pid: _cmdline(pid) for pid in _descendants(proc.pid)}
            kinds = [c for c in started.values() if c]
            if any(b"\0companion\0" in c for c in kinds) and any(b"\0run\0" in c for c in kinds):
                break
            time.sleep(0.05)
        assert proc.poll() is None, "sitl mission ended before its companion started"
        assert len(started) >= 2, started
        proc.send_signal(signal.SIGTERM)
        rc = proc.wait(30)
        deadline = time.monotonic() + 5.0
        while time.monotonic() < deadline and any(_cmdline(p) == c for p, c in started.items()):
            time.sleep(0.05)
        left = [p for p, c in started.items() if _cmdline(p) == c]
        assert not left, f"still running after SIGTERM to sitl mission: {left}"
        assert rc == 128 + signal.SIGTERM
    finally:
        for pid, cmd in started.items():
            if _cmdline(pid) == cmd:
                _stop(pid)
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)
        errfile.close()
    assert "stopped by SIGTERM" in (tmp_path / "mission.stderr").read_text()


def test_a_companion_that_exits_2_at_startup_means_the_mission_was_not_flown(tmp_path):
    out = _mission(tmp_path, "--policy", "nosuch")
    assert out.returncode == 2, out
    res = _last_json(out.stdout)
    assert res["companion_exit"] == 2 and res["flown_slots"] == 0 and res["timed_out"] is False
    assert "unknown policy 'nosuch'" in out.stderr  # the companion's ERROR line, echoed


def test_the_wall_clock_limit_means_the_mission_was_not_flown(tmp_path):
    out = _mission(tmp_path, "--policy", "oracle", "--timeout-s", "1")
    assert out.returncode == 2, out
    res = _last_json(out.stdout)
    assert res["timed_out"] is True
    assert json.loads((tmp_path / "r" / "result.json").read_text())["timed_out"] is True


def test_a_mission_that_expects_the_companion_to_refuse_is_judged_by_its_expectations():
    res = {"companion_exit": 2, "flown_slots": 0, "timed_out": False}
    assert mission_cli.not_flown_reason(res, {}) is not None
    assert mission_cli.not_flown_reason(res, {"companion_exit": 2}) is None
    assert mission_cli.not_flown_reason({**res, "flown_slots": 3}, {}) is None  # a crash mid-flight: judged


def test_last_error_line_is_the_message_after_the_level(tmp_path):
    log = tmp_path / "companion.log"
    log.write_text("2026-01-01 00:00:00,000 INFO    companion: start\n"
                   "2026-01-01 00:00:01,000 ERROR   companion: first\n"
                   "2026-01-01 00:00:02,000 ERROR   companion: unknown policy 'x'\nTraceback ...\n")
    assert mission_cli.last_error_line(log) == "companion: unknown policy 'x'"
    assert mission_cli.last_error_line(tmp_path / "missing.log") is None


# ---------------------------------------------------------------------------------------- M3


def test_a_folder_named_like_a_builtin_does_not_hide_it(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    (tmp_path / "canyon").mkdir()
    assert load_scenario("canyon").name == "canyon"


def test_a_scenario_path_that_is_a_folder_or_not_text_is_a_scenario_error(tmp_path):
    folder = tmp_path / "d.toml"
    folder.mkdir()
    with pytest.raises(ScenarioError, match="d.toml: cannot read"):
        load_scenario(folder)
    binary = tmp_path / "bin.toml"
    binary.write_bytes(b"\xff\xfe\x00 name = 1\n")
    with pytest.raises(ScenarioError, match="bin.toml: cannot read"):
        load_scenario(binary)


def test_sitl_map_of_a_folder_exits_2(tmp_path, capsys):
    (tmp_path / "d.toml").mkdir()
    assert main(["map", str(tmp_path / "d.toml"), "--out", str(tmp_path / "x.png")]) == 2
    assert "cannot read" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- M4


def test_with_seed_takes_the_range_of_a_scenario_files_seed():
    sc = load_scenario(FAST_SCENARIO)
    assert sc.with_seed(0).seed == 0 and sc.with_seed(SEED_MAX).seed == SEED_MAX
    for bad in (-1, SEED_MAX + 1, 1.5, True):
        with pytest.raises(ScenarioError):
            sc.with_seed(bad)


def test_sitl_map_rejects_a_negative_seed(tmp_path, capsys):
    assert main(["map", str(FAST_SCENARIO), "--seed", "-1", "--out", str(tmp_path / "x.png")]) == 2
    assert "--seed" in capsys.readouterr().err
    assert not (tmp_path / "x.png").exists()


def test_sitl_mission_rejects_a_negative_seed_before_starting_anything(tmp_path, capsys, no_processes):
    assert main(["mission", str(FAST_SCENARIO), "--seed", "-1", "--report", str(tmp_path / "r")]) == 2
    assert "--seed" in capsys.readouterr().err


@pytest.mark.parametrize("args, needle", [
    (["--seed", "-1", "--lora-link", "none"], "--seed"),
    (["--seed", "-1", "--lora-link", "python"], "--seed"),  # not blamed on --lora-link
    (["--speed", "50", "--lora-link", "none"], "--speed"),
])
def test_sitl_run_rejects_with_a_message_naming_the_option(args, needle):
    out = subprocess.run([sys.executable, "-m", "sitl", "run", "--scenario", str(FAST_SCENARIO), "--gcs", "none",
                          *args], cwd=REPO, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2, out
    assert needle in out.stderr and "--lora-link" not in out.stderr
    assert "Traceback" not in out.stderr


# ---------------------------------------------------------------------------------------- M6, L6 (missions)


def test_sitl_missions_reads_the_baseline_before_flying(tmp_path, capsys, monkeypatch):
    def fly(*_a, **_k):
        raise AssertionError("a mission was flown before the baseline was read")

    monkeypatch.setattr(missions_cli, "fly", fly)
    bad = tmp_path / "bad.json"
    bad.write_text("{bad")
    rc = main(["missions", str(ORACLE_MISSION), "--baseline", str(bad), "--report", str(tmp_path / "m"),
               "--no-figures"])
    assert rc == 2
    assert "not valid JSON" in capsys.readouterr().err


@pytest.mark.parametrize("jobs", ["0", "-5"])
def test_sitl_missions_rejects_jobs_below_one(tmp_path, capsys, monkeypatch, jobs):
    monkeypatch.setattr(missions_cli, "fly", lambda *_a, **_k: pytest.fail("a mission was flown"))
    rc = main(["missions", str(ORACLE_MISSION), "--jobs", jobs, "--report", str(tmp_path / "m"), "--no-figures"])
    assert rc == 2
    assert "--jobs" in capsys.readouterr().err


def test_stop_leftovers_stops_a_process_by_pid_and_leaves_a_reused_pid_alone():
    proc = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        assert missions_cli.stop_leftovers({proc.pid: b"not its command line"}) == []
        assert proc.poll() is None
        assert missions_cli.stop_leftovers({proc.pid: _cmdline(proc.pid)}, timeout_s=5.0) == [proc.pid]
        assert proc.wait(5) == -signal.SIGTERM
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(5)


# ---------------------------------------------------------------------------------------- M7


def test_a_report_folder_that_is_not_a_mission_report_is_refused_untouched(tmp_path, capsys, no_processes):
    rep = tmp_path / "rep"
    (rep / "flight").mkdir(parents=True)
    (rep / "flight" / "notes.txt").write_text("precious")
    (rep / "result.json").write_text('{"mine": 1}')
    assert main(["mission", str(FAST_SCENARIO), "--report", str(rep)]) == 2
    assert "not an earlier sitl mission report" in capsys.readouterr().err
    assert (rep / "flight" / "notes.txt").read_text() == "precious"
    assert (rep / "result.json").read_text() == '{"mine": 1}'


def test_a_bad_option_clears_nothing_even_in_an_earlier_report(tmp_path, no_processes):
    rep = tmp_path / "rep"
    (rep / "flight").mkdir(parents=True)
    (rep / "flight" / "flight.jsonl").write_text("{}\n")
    for name in ("sitl.log", "result.json", "sitl.jsonl"):
        (rep / name).write_text("old")
    assert main(["mission", str(FAST_SCENARIO), "--report", str(rep), "--speed", "-3"]) == 2
    assert (rep / "flight" / "flight.jsonl").exists() and (rep / "result.json").exists()


def test_prepare_report_clears_only_its_own_files_of_an_earlier_report(tmp_path):
    rep = tmp_path / "rep"
    (rep / "flight").mkdir(parents=True)
    (rep / "flight" / "flight.jsonl").write_text("{}\n")
    for name in ("sitl.log", "result.json", "sitl.jsonl", "mission.toml", "notes.txt"):
        (rep / name).write_text("old")
    mission_cli.prepare_report(rep)
    assert sorted(p.name for p in rep.iterdir()) == ["mission.toml", "notes.txt", "sitl.log"]
    fresh = tmp_path / "runner"  # what sitl missions / sitl.bench put there before the first flight
    fresh.mkdir()
    (fresh / "mission.toml").write_text("")
    (fresh / "mission.log").write_text("")
    mission_cli.prepare_report(fresh)
    mission_cli.prepare_report(tmp_path / "new" / "folder")
    assert (tmp_path / "new" / "folder").is_dir()
    (tmp_path / "afile").write_text("")
    with pytest.raises(ValueError, match="not a folder"):
        mission_cli.prepare_report(tmp_path / "afile")


# ---------------------------------------------------------------------------------------- M8


@pytest.mark.parametrize("body, key", [
    ("expect = 5\n", "'expect': a table expected"),
    ("faults = [1]\n", "'faults': a table expected"),
    ("[faults]\nlora_blackout_slots = 5\n", "'faults.lora_blackout_slots': two slot numbers [a, b] expected"),
    ("[faults]\nlora_blackout_slots = [15, 5]\n", "'faults.lora_blackout_slots'"),
    ("[faults]\npilot_override_slot = \"ten\"\n", "'faults.pilot_override_slot'"),
    ("[faults]\nlow_battery_reserve = 2.0\n", "'faults.low_battery_reserve'"),
    ("speed = \"fast\"\n", "'speed'"),
    ("speed = 0\n", "'speed'"),
    ("seed = \"x\"\n", "'seed'"),
    ("seed = -1\n", "'seed'"),
    ("timeout_s = 0\n", "'timeout_s'"),
    ("tags = \"safety\"\n", "'tags'"),
    ("policy = 3\n", "'policy'"),
    ("lora_link = \"radio\"\n", "'lora_link'"),
    ("[expect]\nfound = \"yes\"\n", "'expect.found'"),
    ("[expect]\nfinal_mode = 3\n", "'expect.final_mode'"),
    ("[expect]\nfound_within_slots = 1.5\n", "'expect.found_within_slots'"),
    ("[companion]\nlost_lora_slots = [1, 2]\n", "'companion.lost_lora_slots'"),
    ("[vehicle_params]\nCOM_OF_LOSS_T = \"3\"\n", "'vehicle_params.COM_OF_LOSS_T'"),
])
def test_load_mission_type_checks_tables_and_known_keys(tmp_path, body, key):
    f = tmp_path / "ms.toml"
    f.write_text(f'scenario = "{FAST_SCENARIO}"\n{body}')
    with pytest.raises(MissionFileError) as err:
        load_mission(str(f))
    assert str(err.value).startswith(f"{f}: key ") and key in str(err.value)


def test_every_library_mission_file_still_loads():
    files = sorted((REPO / "tests" / "missions").glob("*.toml")) + sorted(
        (REPO / "tests" / "e2e" / "missions").glob("*.toml"))
    for f in files:
        data = load_mission(str(f)) if "runner" not in f.read_text() else None
        assert data is None or data["scenario"]


def test_a_bad_mission_file_exits_2_before_any_process(tmp_path, capsys, no_processes):
    f = tmp_path / "ms.toml"
    f.write_text(f'scenario = "{FAST_SCENARIO}"\n[faults]\nlora_blackout_slots = 5\n')
    assert main(["mission", str(f), "--report", str(tmp_path / "r")]) == 2
    assert "faults.lora_blackout_slots" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- L1


@pytest.mark.parametrize("option, value", [("--speed", "0"), ("--speed", "-3"), ("--speed", "nan"),
                                           ("--speed", "21"), ("--timeout-s", "0"), ("--timeout-s", "-1")])
def test_sitl_mission_rejects_non_positive_speed_and_timeout(tmp_path, capsys, no_processes, option, value):
    assert main(["mission", str(FAST_SCENARIO), "--report", str(tmp_path / "r"), option, value]) == 2
    assert option in capsys.readouterr().err
    assert not (tmp_path / "r").exists()


# ---------------------------------------------------------------------------------------- L2


def test_sitl_map_prints_the_file_it_wrote(tmp_path, capsys):
    assert main(["map", str(FAST_SCENARIO), "--out", str(tmp_path / "noext")]) == 0
    printed = capsys.readouterr().out.strip()
    assert printed == str(tmp_path / "noext.png") and Path(printed).is_file()


def test_sitl_map_rejects_an_unknown_extension_before_rendering(tmp_path, capsys, monkeypatch):
    import sitl.world.render as render

    monkeypatch.setattr(render, "render_scenario_map", lambda *_a: pytest.fail("rendered"))
    assert main(["map", str(FAST_SCENARIO), "--out", str(tmp_path / "x.jpgg")]) == 2
    assert "--out" in capsys.readouterr().err


# ---------------------------------------------------------------------------------------- L6 (run)


def test_sitl_run_log_level_is_a_choice():
    with pytest.raises(SystemExit) as err:
        build_parser().parse_args(["run", "--scenario", "canyon", "--log-level", "bogus"])
    assert err.value.code == 2
    assert build_parser().parse_args(["run", "--scenario", "canyon", "--log-level", "info"]).log_level == "INFO"


def test_sitl_run_speed_help_states_the_limit_it_enforces():
    from sitl.cli.run import MAX_SPEED

    readme = (REPO / "sitl" / "vehicle" / "README.md").read_text()
    assert f"K = {MAX_SPEED:g} a hard limit" in readme
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command").choices["run"]
    speed = next(a for a in sub._actions if a.dest == "speed")
    assert f"at most {MAX_SPEED:g}" in speed.help


def test_sitl_run_does_not_announce_the_pty_before_a_failing_record(tmp_path):
    out = subprocess.run([sys.executable, "-m", "sitl", "run", "--scenario", str(FAST_SCENARIO), "--gcs", "none",
                          "--lora-link", "python", "--record", "/proc/nope/rec.jsonl"],
                         cwd=REPO, capture_output=True, text=True, timeout=30)
    assert out.returncode == 2, out
    assert "--record" in out.stderr
    assert "LORA_PTY" not in out.stdout
