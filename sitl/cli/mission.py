"""``python -m sitl mission FILE_OR_SCENARIO``: one closed-loop search, flown as in the field.

Starts ``python -m sitl run`` and ``python -m companion`` as two processes: MAVLink over UDP
loopback on free ports, the gateway's report frames over a pty that the companion reads with
pyserial. It waits for the mission to end, stops both by PID, judges the flight against the
world model, and prints one JSON line last (keys: found, slots, oracle_slots, ratio,
trajectory_gap_m, estimate_error_m, success, policy, scenario, report, ...).

A mission file (TOML) names the scenario and may add expectations and faults::

    name = "canyon_override"         scenario = "canyon"      policy = "greedy"
    seed = 1                         speed = 8                tags = ["safety"]
    known_failure = "why (issue N)"  # optional: search targets not met yet (see sitl missions)
    link_seed = 3                    # optional: the LoRa link's own seed (fading); default the scenario's
    [companion]                      # python -m companion settings, e.g. lost_lora_slots = 3 (not start,
                                     #   simulation, truth_en_m, lora, mavlink, record: the mission sets
                                     #   them; battery_reserve is 0.10 unless set here, the field's 0.25
                                     #   would end a 600-slot search near slot 450)
    [vehicle_params]                 # PX4 parameters set over the GCS link first, e.g. COM_OF_LOSS_T = 3.0
    [expect]                         # found = true, found_within_slots = 80, max_estimate_error_m = 60,
                                     # max_ratio = 3.0, final_mode = "AUTO.LOITER" (or a list of
                                     #   acceptable modes), companion_exit = 0,
                                     # never_commanded_after_override = true, min_garbage_errors = 1,
                                     # max_distance_from_home_m = 2900
    [faults]                         # pilot_override_slot = 10, lora_blackout_slots = [5, 15],
                                     # link_drop_slot = 8, link_drop_s = 5.0 (simulated seconds, plus
                                     #   3.5 wall seconds: the companion's 3 s heartbeat timeout runs
                                     #   on MAVSDK's wall clock and must be able to trip),
                                     # serial_garbage_bytes = 40 (before each frame), sigterm_slot = 12,
                                     # low_battery_reserve = 0.97 (companion reserve: RTL when crossed)

The pilot override and the link drop are MAVLink commands from a second client on the
vehicle's ground-station port (MAV_CMD_USER_1, MAV_CMD_INJECT_FAILURE); the LoRa blackout and
the serial garbage are injected by a pty relay between the SITL's gateway pty and the
companion's. Exit code 1 when an expectation fails; 2 when the mission could not be flown: a
bad option or mission file, a SITL that did not start, a companion that exited 2 before flying
a slot (its last ERROR line is echoed on stderr; unless the mission expects ``companion_exit =
2``), or the wall-clock limit reached (``"timed_out": true`` in the JSON line). SIGTERM, SIGHUP
or SIGINT stops the SITL and the companion (by PID) and exits 128 + the signal number.

``--report DIR`` must be a new or empty folder, or an earlier report of this command (it holds
``sitl.log``); only this command's own files in it (``flight/``, ``sitl.jsonl``,
``result.json``, ``mission.png``) are replaced. Its pictures: ``flight/flight.png`` (the
companion's record: P_rx per slot, the track inside the geofence, the estimate with its 95 %
circle and a zoom on them, the outcome in the title) and ``mission.png`` (the track and the
SITL's own return leg over the terrain map with its mean power, the estimate, its 95 % circle
and the found radius, a zoom around the person, P_rx and the distance to the person per slot);
``--no-figures`` skips ``mission.png``.

The companion is given the scenario's height map (``--terrain``, as a rescue team has a DEM)
and, unless the mission says ``look_confirm = "none"`` under ``[companion]``, a simulated
downward camera (``--look-confirm simulated-camera``): a look (the policy's "found") is
confirmed when the hovering drone is within the found radius of the person, the same rule
the evaluation judges by, and a look that sees nobody is reported back to the policy.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path
from typing import Any

from sitl.cli._mission_file import MissionFileError, load_mission
from sitl.cli._mission_judge import RecordTail, check_expectations, judge, read_jsonl
from sitl.cli._mission_links import Gcs, LoraRelay, free_udp_port

REPO = Path(__file__).resolve().parents[2]
class MissionInterrupted(BaseException):
    """A stop signal arrived while flying: raised in the main thread so that ``fly()``'s cleanup runs."""

    def __init__(self, signum: int) -> None:
        super().__init__(signum)
        self.signum = signum


STOP_SIGNALS = (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)


class _StopSignals:
    """SIGTERM/SIGHUP/SIGINT -> ``MissionInterrupted`` once; later signals are ignored so the cleanup finishes.

    Inside ``hold()`` (while a child is being started) the exception waits until the ``Popen`` object is
    assigned, so no child can start without its PID being known to the cleanup.
    """

    def __init__(self) -> None:
        self.signum: int | None = None
        self.raised = False
        self.holding = 0

    def install(self) -> None:
        for sig in STOP_SIGNALS:
            signal.signal(sig, self.on_signal)

    def on_signal(self, signum: int, _frame: Any) -> None:
        if self.signum is None:
            self.signum = signum
        self.check()

    def check(self) -> None:
        if self.signum is not None and not self.holding and not self.raised:
            self.raised = True
            raise MissionInterrupted(self.signum)

    @contextlib.contextmanager
    def hold(self):
        self.holding += 1
        try:
            yield
        finally:
            self.holding -= 1
        self.check()


_SIGNALS = _StopSignals()

#: what this command writes into its ``--report`` folder (``sitl.log`` first, before any process starts)
REPORT_FILES = {"sitl.log", "companion.log", "sitl.jsonl", "result.json", "gateway.pty", "companion.pty", "flight"}
#: what the harnesses (``sitl missions``, ``sitl.bench``) put there before they call this command
HARNESS_FILES = {"mission.toml", "mission.log", "mission.png", "mission.stderr"}


def add_parser(sub) -> None:
    import argparse

    p = sub.add_parser("mission", help="fly one closed-loop search: SITL + companion as two processes",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("target", metavar="FILE_OR_SCENARIO", help="a mission .toml, or a scenario name/file")
    p.add_argument("--policy", default=None, help="policy for the companion (default: the mission's, else bayes)")
    p.add_argument("--speed", type=float, default=None, help="SITL speed factor K, > 0 and at most 20 (default: the mission's, else 8)")
    p.add_argument("--report", default=None, help="folder for the logs and records (default: out/mission-<name>)")
    p.add_argument("--seed", type=int, default=None, help="scenario seed override")
    p.add_argument("--link-seed", type=int, default=None,
                   help=("seed of the LoRa link's draws only (default: the mission's link_seed, else the "
                         "scenario's seed): every flight of one scenario otherwise hears the same fading "
                         "sequence, so repeated flights are not independent searches"))
    p.add_argument("--lora-link", choices=["python", "simavr"], default=None,
                   help="gateway implementation behind the pty (default python)")
    p.add_argument("--timeout-s", type=float, default=None, help="wall-clock limit in s, > 0 (default from the budget); reaching it exits 2")
    p.add_argument("--no-figures", action="store_true",
                   help="skip mission.png in the report folder (the companion's flight/flight.png is its record's)")
    p.set_defaults(func=run)


def _stop_pid(proc: subprocess.Popen | None, timeout_s: float = 15.0) -> int | None:
    if proc is None:
        return None
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(timeout_s)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait(5)
    return proc.returncode


def _progress(s: dict[str, Any]) -> None:
    prx = s.get("prx_dbm")
    prx_txt = f"{prx:6.1f} dBm" if prx is not None else "  lost    "
    e, n = s["pos_enu_m"][0], s["pos_enu_m"][1]
    sys.stderr.write(f"slot {s['slot']:3d}  ({e:7.0f}, {n:7.0f}) m  P_rx {prx_txt}  {s.get('phase', ''):<12} "
                     f"{s.get('action', '')}\n")
    sys.stderr.flush()


def prepare_report(report: Path) -> None:
    """Make the ``--report`` folder ready, removing only this command's own earlier output.

    ValueError (before anything is removed) for a folder that is not empty and is not an earlier
    report of this command (no ``sitl.log``); files the harnesses put there first are allowed.
    """
    if report.exists() and not report.is_dir():
        raise ValueError(f"--report {report}: not a folder")
    if report.is_dir():
        names = {p.name for p in report.iterdir()}
        if names and "sitl.log" not in names and not names <= HARNESS_FILES:
            raise ValueError(f"--report {report}: the folder is not empty and is not an earlier sitl mission report "
                             "(it has no sitl.log); name a new or empty folder, or remove what is there")
    report.mkdir(parents=True, exist_ok=True)
    flight_dir = report / "flight"
    if flight_dir.is_symlink():
        flight_dir.unlink()
    shutil.rmtree(flight_dir, ignore_errors=True)  # a previous run's record must not steer this one
    for stale in ("sitl.jsonl", "result.json", "mission.png"):
        (report / stale).unlink(missing_ok=True)


def _positive(value: Any, option: str, hi: float = math.inf) -> float:
    """``value`` as a float in (0, hi]; ValueError naming the option otherwise."""
    v = float(value)
    if not 0 < v <= hi:
        limit = f" and at most {hi:g}" if math.isfinite(hi) else ""
        raise ValueError(f"{option} must be > 0{limit}, got {value}")
    return v


def fly(mission: dict[str, Any], args: Any) -> dict[str, Any]:
    """Fly the mission; returns the result dict (the JSON line)."""
    from sitl.cli.run import MAX_SPEED
    from sitl.world.scenario import SEED_MAX, ScenarioError, load_scenario

    scenario = load_scenario(str(mission["scenario"]))
    scenario_source = str(mission["scenario"])
    if Path(scenario_source).exists():
        scenario_source = str(Path(scenario_source).resolve())
    seed = args.seed if args.seed is not None else mission.get("seed")
    if seed is not None:
        try:
            scenario = scenario.with_seed(seed)
        except ScenarioError as exc:
            raise ValueError(f"--seed: {exc}" if args.seed is not None else str(exc)) from None
    policy = args.policy or mission.get("policy") or "bayes"
    speed = _positive(args.speed, "--speed", MAX_SPEED) if args.speed is not None else float(mission.get("speed", 8.0))
    lora_link = args.lora_link or mission.get("lora_link") or "python"
    faults = dict(mission.get("faults", {}))
    name = str(mission.get("name") or scenario.name)
    report = Path(args.report or f"out/mission-{name}").resolve()
    budget_s = scenario.max_slots * scenario.slot_s
    if args.timeout_s is not None:
        timeout_s = _positive(args.timeout_s, "--timeout-s")
    else:
        timeout_s = float(mission.get("timeout_s") or (budget_s / speed + 120.0))
    link_seed = getattr(args, "link_seed", None)
    if link_seed is not None and not 0 <= link_seed <= SEED_MAX:
        raise ValueError(f"--link-seed {link_seed} is out of range [0, {SEED_MAX}]")
    link_seed = link_seed if link_seed is not None else mission.get("link_seed")
    prepare_report(report)  # every option is valid by now
    mav_port, gcs_port = free_udp_port(), free_udp_port()
    sitl_pty = report / "gateway.pty"
    sitl_cmd = [sys.executable, "-m", "sitl", "run", "--scenario", str(mission["scenario"]), "--speed", str(speed),
                "--mavlink", f"udpout:127.0.0.1:{mav_port}", "--gcs", f"udpout:127.0.0.1:{gcs_port}",
                "--lora-link", lora_link, "--lora-pty-link", str(sitl_pty), "--record", str(report / "sitl.jsonl")]
    if seed is not None:
        sitl_cmd += ["--seed", str(seed)]
    if link_seed is not None:
        sitl_cmd += ["--link-seed", str(int(link_seed))]
    flight_dir = report / "flight"
    comp_cmd = [sys.executable, "-m", "companion", "--mavlink", f"udpin://127.0.0.1:{mav_port}",
                "--lora", str(report / "companion.pty"), "--policy", policy, "--takeoff", "--simulation",
                "--truth-en-m", str(scenario.person_en_m[0]), str(scenario.person_en_m[1]),
                "--altitude-m", str(scenario.altitude_m), "--speed-m-s", str(scenario.speed_m_s),
                "--slot-s", str(scenario.slot_s), "--search-radius-m", str(scenario.area_radius_m),
                "--found-radius-m", str(scenario.found_radius_m), "--max-mission-s", str(budget_s),
                "--seed", str(seed if seed is not None else scenario.seed), "--record", str(flight_dir),
                # the map of the area, as a rescue team has one (the canyon's floor and walls, not the person)
                "--terrain", str(scenario_source), "--terrain-seed", str(scenario.seed)]
    # the judged budget is the scenario's max_slots (the paper's 600 = 20 min): a field reserve of 25 %
    # would end the search near slot 450, so simulation keeps only a 10 % reserve unless told otherwise
    # looks are judged as in the evaluation: a simulated downward camera sees the person within the
    # found radius (override with [companion] look_confirm = "none")
    comp_opts = {"battery_reserve": 0.10, "look_confirm": "simulated-camera", **dict(mission.get("companion", {}))}
    if "low_battery_reserve" in faults:
        comp_opts["battery_reserve"] = faults["low_battery_reserve"]
    for key, value in comp_opts.items():
        comp_cmd += ["--" + key.replace("_", "-"), str(value)]
    env = {**os.environ, "PYTHONUNBUFFERED": "1", "MAVLINK20": "1"}
    sitl = comp = None
    relay: LoraRelay | None = None
    gcs: Gcs | None = None
    res: dict[str, Any] = {}
    sitl_log = (report / "sitl.log").open("w")
    comp_log = (report / "companion.log").open("w")
    timed_out = False
    try:
        with _SIGNALS.hold():  # a stop signal waits until the PID is known to the cleanup below
            sitl = subprocess.Popen(sitl_cmd, cwd=REPO, stdout=sitl_log, stderr=subprocess.STDOUT, env=env)
        deadline = time.monotonic() + 60.0
        while not sitl_pty.exists():
            if sitl.poll() is not None or time.monotonic() > deadline:
                raise RuntimeError(f"sitl run did not create the gateway pty {sitl_pty} (see {report}/sitl.log)")
            time.sleep(0.05)
        garbage = int(faults.get("serial_garbage_bytes", 0))
        blackout = tuple(faults["lora_blackout_slots"]) if "lora_blackout_slots" in faults else None
        comp_pty = report / "companion.pty"
        if garbage or blackout:
            relay = LoraRelay(str(sitl_pty), comp_pty, garbage, blackout, scenario.seed)
        else:
            if comp_pty.is_symlink() or comp_pty.exists():
                comp_pty.unlink()
            comp_pty.symlink_to(os.path.realpath(sitl_pty))
        gcs = Gcs(gcs_port)
        mav = gcs.mavutil.mavlink
        from sitl.vehicle.params import default_params

        int_params = {p.name for p in default_params() if p.is_int}
        for pname, pvalue in dict(mission.get("vehicle_params", {})).items():
            # the vehicle, like PX4, drops a PARAM_SET whose type is not the parameter's own: send
            # the parameter's type whatever the TOML spelled (COM_OF_LOSS_T = 5 is still a float)
            gcs.set_param(str(pname), int(pvalue) if str(pname) in int_params else float(pvalue))
        with _SIGNALS.hold():
            comp = subprocess.Popen(comp_cmd, cwd=REPO, stdout=subprocess.PIPE, stderr=comp_log, env=env, text=True)
        out_lines: list[str] = []
        reader = threading.Thread(target=lambda: out_lines.extend(comp.stdout), daemon=True)
        reader.start()
        tail = RecordTail(flight_dir / "flight.jsonl")
        t_end = time.monotonic() + timeout_s
        override_slot = faults.get("pilot_override_slot")
        link_slot = faults.get("link_drop_slot")
        sigterm_slot = faults.get("sigterm_slot")
        override_at = linger_until = None
        link_restore_at = None
        if link_slot is not None:
            gcs.set_param("SYS_FAILURE_EN", 1)
        while comp.poll() is None:
            for s in tail.poll():
                _progress(s)
                k = s["slot"]
                if relay is not None:
                    relay.slot = k
                if override_slot is not None and k >= override_slot and override_at is None:
                    ack = gcs.command(mav.MAV_CMD_USER_1, 1)  # the simulated pilot flips to POSCTL
                    override_at = k
                    sys.stderr.write(f"fault: pilot override at slot {k} (ack {ack})\n")
                if link_slot is not None and k >= link_slot and link_restore_at is None:
                    ack = gcs.command(mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_OFF)
                    sys.stderr.write(f"fault: autopilot link dropped at slot {k} (ack {ack})\n")
                    link_restore_at = time.monotonic() + float(faults.get("link_drop_s", 5.0)) / speed \
                        + 3.5  # wall: the companion's heartbeat timeout must pass
                if sigterm_slot is not None and k >= sigterm_slot:
                    sys.stderr.write(f"fault: SIGTERM to the companion (pid {comp.pid}) at slot {k}\n")
                    comp.send_signal(signal.SIGTERM)
                    sigterm_slot = None
            if linger_until is None and any("control released" in e.get("text", "") for e in tail.events):
                linger_until = time.monotonic() + 4.0  # the companion records until told to exit
                tail.events.clear()
            if link_restore_at is not None and time.monotonic() > link_restore_at:
                ack = gcs.command(mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_OK)
                sys.stderr.write(f"fault: autopilot link restored (ack {ack})\n")
                link_restore_at = math.inf
            if linger_until is not None and time.monotonic() > linger_until:
                comp.send_signal(signal.SIGTERM)  # the pilot has it: tell the companion to exit
                linger_until = None
            if time.monotonic() > t_end:
                sys.stderr.write(f"mission: wall-clock limit {timeout_s:g} s reached; stopping\n")
                timed_out = True
                break
            time.sleep(0.05)
        comp_rc = _stop_pid(comp)
        reader.join(2.0)
        time.sleep(max(3.0 / speed, 0.5))  # let the SITL record the vehicle settling in its final mode
        sitl_rc = _stop_pid(sitl)
        sitl = None
        tail.poll()
        summary = {}
        for line in reversed(out_lines):
            try:
                summary = json.loads(line)
                break
            except json.JSONDecodeError:
                continue
        sitl_rows = read_jsonl(report / "sitl.jsonl")
        res = judge(mission, scenario, tail.slots, summary, sitl_rows)
        ingest = summary.get("ingest") or {}
        after = [s for s in tail.slots if override_at is not None and s["slot"] > override_at + 1]
        res.update({
            "companion_exit": comp_rc, "sitl_exit": sitl_rc, "companion_reason": summary.get("reason"),
            "decoder_errors": sum(int(ingest.get(k, 0)) for k in ("decoder_crc_errors", "decoder_length_errors",
                                                                     "decoder_unknown", "decoder_field_errors")),
            "frames": ingest.get("frames"),
            "pattern_slots": sum(1 for s in tail.slots if s.get("phase") == "lora_pattern"),
            "slots_commanded_after_override": len(after) if override_at is not None else None,
            "relay": {"dropped_bytes": relay.dropped, "garbage_bytes": relay.injected} if relay else None,
        })
    finally:
        with _SIGNALS.hold():  # a stop signal arriving now waits until both children are stopped
            if comp is not None and comp.poll() is None:
                _stop_pid(comp)
            _stop_pid(sitl)
            if relay is not None:
                relay.close()
            if gcs is not None:
                gcs.close()
            sitl_log.close()
            comp_log.close()
    res.update({"policy": policy, "scenario": scenario.name, "report": str(report), "speed": speed,
                "seed": seed, "link_seed": link_seed, "timed_out": timed_out})
    return res


def last_error_line(log_path: Path) -> str | None:
    """The message of the last ERROR line of a log (the text after the level), or None."""
    try:
        lines = log_path.read_text(errors="replace").splitlines()
    except OSError:
        return None
    for line in reversed(lines):
        head, sep, rest = line.partition(" ERROR ")
        if sep:
            return rest.strip()
        if line.startswith("ERROR"):
            return line[5:].lstrip(": ").strip()
    return None


def not_flown_reason(res: dict[str, Any], expect: dict[str, Any]) -> str | None:
    """Why the mission was not flown to its end (exit 2), or None when it was."""
    if res.get("timed_out"):
        return "the wall-clock limit was reached before the mission ended"
    if res.get("companion_exit") == 2 and not res.get("flown_slots") and expect.get("companion_exit") != 2:
        return "the companion exited 2 before flying a slot"
    return None


def _error_line(args: Any, mission: dict[str, Any], error: str) -> str:
    return json.dumps({"found": False, "slots": None, "oracle_slots": None, "ratio": None,
                       "trajectory_gap_m": None, "estimate_error_m": None, "success": False,
                       "policy": args.policy, "scenario": mission.get("scenario"), "report": args.report,
                       "error": error})


def draw_figure(target: str, mission: dict[str, Any], res: dict[str, Any]) -> Path | None:
    """``mission.png`` in the report folder, as ``sitl missions`` draws it; a failure is reported on
    stderr and never changes the mission's result."""
    from sitl.cli._missions_report import draw_mission_figure

    try:
        return draw_mission_figure(Path(target), Path(res["report"]), res, mission)
    except Exception as exc:  # noqa: BLE001 - a picture must never cost the result
        print(f"sitl mission: mission.png could not be drawn: {exc!r}", file=sys.stderr)
        return None


def run(args) -> int:
    # first: a SIGTERM (``sitl missions --timeout-s``), SIGHUP or SIGINT must stop the children by PID
    _SIGNALS.install()
    try:
        mission = load_mission(args.target)
    except MissionFileError as exc:
        print(f"sitl mission: {exc}", file=sys.stderr)
        return 2
    try:
        res = fly(mission, args)
    except (RuntimeError, OSError, ValueError) as exc:
        print(f"sitl mission: {exc}", file=sys.stderr)
        print(_error_line(args, mission, str(exc)))
        return 2
    except MissionInterrupted as exc:
        name = signal.Signals(exc.signum).name
        print(f"sitl mission: stopped by {name}; the SITL and the companion were stopped", file=sys.stderr)
        print(_error_line(args, mission, f"stopped by {name}"), flush=True)
        return 128 + exc.signum
    expect = dict(mission.get("expect", {}))
    checks = check_expectations(expect, res)
    res["expectations"] = checks
    not_flown = not_flown_reason(res, expect)
    if not_flown:
        res["error"] = not_flown
    (Path(res["report"]) / "result.json").write_text(json.dumps(res, indent=2))
    if not getattr(args, "no_figures", False):
        draw_figure(args.target, mission, res)
    failed = [k for k, v in checks.items() if v != "ok"]
    for k in failed:
        print(f"sitl mission: expectation {k}: {checks[k]}", file=sys.stderr)
    if not_flown:
        print(f"sitl mission: not flown: {not_flown}", file=sys.stderr)
        err = last_error_line(Path(res["report"]) / "companion.log")
        if err:  # the companion's own words (its log names the logger: "companion: ...")
            print(f"sitl mission: {err if err.startswith('companion') else 'companion: ' + err}", file=sys.stderr)
    print(json.dumps(res), flush=True)
    if not_flown:
        return 2
    return 1 if failed else 0
