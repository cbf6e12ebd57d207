"""``python -m sitl missions``: the regression mission library as one command.

Each mission file is flown by ``python -m sitl mission FILE`` (which starts the SITL and
the companion as separate processes, as in the field); this runner only schedules them,
``--jobs`` at a time, collects the JSON line each prints last, and writes the reports:
a summary table on stdout, JUnit XML (``junit.xml``), a JSON results file
(``results.json``), a markdown report (``report.md``) with each mission's figures (the
trajectory over the terrain map and received power vs slot, drawn here from the flight
record, plus the companion's own ``flight.png``), and a comparison with the committed
baseline (``tests/missions/baseline.json``).

A mission file may carry a ``[runner]`` table for faults the runner injects itself:
``sigkill_companion_slot = k`` sends SIGKILL to the companion process (found by PID among the
mission command's children) once the flight record reaches slot k; the vehicle must then fail
safe on its own through offboard loss. The runner hands ``sitl mission`` a copy of the file
without that table (``<report>/<name>/mission.toml``).

A mission *regresses* against the baseline when it is no longer found, or when it needs
more than ``SLOTS_TOLERANCE`` (25 %) plus ``SLOTS_SLACK`` (3) slots over the baseline's
slots-to-find, or when its estimate error grows by more than ``ERROR_SLACK_M`` (25 m).
``--update-baseline`` rewrites the baseline from this run's passing missions; do it on
purpose and commit the file.

A mission may say ``known_failure = "why (issue N)"``: its search expectations (found, slots,
estimate error, ratio) are targets the policy does not meet yet. When only those fail the
mission is XFAIL and does not fail the library; every safety expectation (fence, final mode,
exit code, no command after an override) still counts, and a run that meets the targets is
XPASS: time to remove the marker. The JUnit report lists an XFAIL as skipped.

A run in which the vehicle failed safe on offboard loss with no injected fault to explain it
(the machine stalled the 20 Hz setpoint stream past COM_OF_LOSS_T) is flown again, up to
``--retries`` times (default 1); the summary says so. Every other failure is final.
"""

from __future__ import annotations

import argparse
import json
import logging
import os
import platform
import signal
import subprocess
import sys
import threading
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path

from sitl.cli._missions_report import (  # noqa: F401 - re-exported: the runner's report API
    draw_mission_figure,
    summary_rows,
    summary_table,
    write_junit,
    write_markdown,
)

log = logging.getLogger(__name__)

DEFAULT_BASELINE = Path("tests/missions/baseline.json")
#: a mission regresses when it needs more than this fraction of extra slots over the baseline ...
SLOTS_TOLERANCE = 0.25
#: ... plus this many slots of slack for the slot-boundary jitter of a real-time loop
SLOTS_SLACK = 3
#: or when its estimate error exceeds the baseline's by more than this
ERROR_SLACK_M = 25.0
BASELINE_KEYS = ("slots", "oracle_slots", "ratio", "estimate_error_m", "trajectory_gap_m", "policy", "scenario",
                 "found")


#: expectations about how well the search went (as opposed to safety: fence, final mode, exit code); a
#: mission with ``known_failure = "why"`` that fails only these is XFAIL, not a failure of the library
SEARCH_EXPECTATIONS = {"found", "found_within_slots", "max_estimate_error_m", "max_ratio"}

#: keys of a mission file's ``[runner]`` table: faults this runner injects itself (``sitl mission`` has no
#: SIGKILL fault); the table is removed before the file is handed to ``sitl mission``
RUNNER_KEYS = {"sigkill_companion_slot"}


class MissionLibraryError(ValueError):
    """A mission file or folder given to the runner is wrong; the message names it."""


@dataclass
class MissionOutcome:
    name: str
    file: str
    tags: list[str]
    returncode: int
    wall_s: float
    result: dict = field(default_factory=dict)
    log_tail: str = ""
    regression: str = ""
    attempts: int = 1
    known_failure: str = ""
    """the mission file's ``known_failure`` reason: its search expectations are targets not met yet"""

    @property
    def expected_failure(self) -> bool:
        """Failed only on the search's own expectations, and marked as a known failure."""
        if not self.known_failure or self.returncode != 1 or self.regression:
            return False
        failed = {k for k, v in (self.result.get("expectations") or {}).items() if v != "ok"}
        return bool(failed) and failed <= SEARCH_EXPECTATIONS

    @property
    def passed(self) -> bool:
        return (self.returncode == 0 and not self.regression) or self.expected_failure

    @property
    def status(self) -> str:
        if self.expected_failure:
            return "XFAIL"
        if self.passed and self.known_failure:
            return "XPASS"
        if self.passed:
            return "PASS"
        if self.returncode == 124:
            return "TIMEOUT"
        if self.returncode == 2:
            return "ERROR"
        return "FAIL" if self.returncode else "REGRESS"

    def failed_expectations(self) -> list[str]:
        exp = self.result.get("expectations") or {}
        return [f"{k}: {v[6:] if v.startswith('FAIL: ') else v}" for k, v in exp.items() if v != "ok"]


def add_parser(sub) -> None:
    p = sub.add_parser("missions", help="run a library of mission files (regression suite) and write reports",
                       description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("paths", nargs="+", help="mission TOML files or folders of them")
    p.add_argument("--tag", action="append", default=[], help="only missions carrying this tag (repeatable: any)")
    p.add_argument("--exclude-tag", action="append", default=[], help="skip missions carrying this tag")
    p.add_argument("--jobs", type=int, default=1, help="missions flown at once, >= 1 (each is 2-3 processes)")
    p.add_argument("--report", default="out/missions", help="folder for the reports")
    p.add_argument("--baseline", default=str(DEFAULT_BASELINE), help="baseline results to compare with")
    p.add_argument("--update-baseline", action="store_true",
                   help="write this run's passing results into the baseline (do it on purpose, then commit)")
    p.add_argument("--timeout-s", type=float, default=900.0, help="wall-clock limit per mission")
    p.add_argument("--retries", type=int, default=1,
                   help="fly a mission again (up to N times) when it failed because the machine stalled: the "
                        "vehicle lost offboard with no injected fault to explain it; other failures are final")
    p.add_argument("--no-figures", action="store_true", help="skip the per-mission figures")
    p.add_argument("--list", action="store_true", help="list the selected missions and exit")
    p.set_defaults(func=run)


def discover(paths: list[str], tags: list[str], exclude: list[str] = ()) -> list[tuple[Path, dict]]:
    """The mission files under ``paths`` (folders: their ``*.toml``, not recursive) with the tags asked."""
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(p.glob("*.toml")))
        elif p.is_file():
            files.append(p)
        else:
            raise MissionLibraryError(f"no such mission file or folder: {p}")
    out = []
    for f in files:
        try:
            data = tomllib.loads(f.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise MissionLibraryError(f"{f}: not valid TOML: {exc}") from None
        if "scenario" not in data:
            raise MissionLibraryError(f"{f}: key 'scenario': missing (not a mission file)")
        mtags = set(data.get("tags", []))
        if tags and not set(tags) & mtags:
            continue
        if set(exclude) & mtags:
            continue
        out.append((f, data))
    return out


def _last_json(text: str) -> dict:
    for line in reversed((text or "").strip().splitlines()):
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if isinstance(obj, dict):
            return obj
    return {}


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(v)
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    raise MissionLibraryError(f"cannot write {v!r} back to TOML")


def mission_without_runner_table(path: Path, out_path: Path) -> dict:
    """Write ``path`` less its ``[runner]`` table to ``out_path`` (scenario paths made absolute); returns it."""
    data = tomllib.loads(path.read_text())
    runner = data.pop("runner", {})
    unknown = set(runner) - RUNNER_KEYS
    if unknown:
        raise MissionLibraryError(f"{path}: key 'runner.{sorted(unknown)[0]}': unknown (known: {sorted(RUNNER_KEYS)})")
    scen = str(data.get("scenario", ""))
    if scen.endswith(".toml") and not Path(scen).is_absolute():
        data["scenario"] = str((path.parent / scen).resolve())
    lines = [f"{k} = {_toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines += ["", f"[{k}]"] + [f"{kk} = {_toml_value(vv)}" for kk, vv in v.items()]
    out_path.write_text("\n".join(lines) + "\n")
    return runner


def children_of(pid: int) -> list[int]:
    """PIDs whose parent is ``pid`` (scans /proc/*/stat: /proc/PID/task/*/children is not always there)."""
    kids = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except (OSError, IndexError):
            continue
        if int(fields[1]) == pid:
            kids.append(int(stat.parent.name))
    return kids


def _cmdline(pid: int) -> bytes | None:
    try:
        return Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return None


def stop_leftovers(kids: dict[int, bytes | None], timeout_s: float = 10.0) -> list[int]:
    """SIGTERM (then SIGKILL) each PID still running the command line it had when listed; returns those signalled.

    The command line is compared so that a PID reused by another process since is left alone.
    """
    alive = [pid for pid, cmd in kids.items() if cmd is not None and _cmdline(pid) == cmd]
    for sig in (signal.SIGTERM, signal.SIGKILL):
        for pid in alive:
            try:
                os.kill(pid, sig)
            except OSError:
                pass
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline and any(_cmdline(pid) == kids[pid] for pid in alive):
            time.sleep(0.1)
        if not any(_cmdline(pid) == kids[pid] for pid in alive):
            break
    if alive:
        log.warning("stopped processes left behind by a timed-out mission: %s", alive)
    return alive


class CompanionKiller:
    """Sends SIGKILL to the mission's companion process (found by PID under the mission) at a slot."""

    def __init__(self, mission_pid: int, flight_jsonl: Path, slot: int) -> None:
        self.mission_pid, self.flight_jsonl, self.slot = mission_pid, flight_jsonl, int(slot)
        self.killed_pid: int | None = None
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="sigkill", daemon=True)
        self._thread.start()

    def _companion_pid(self) -> int | None:
        for kid in children_of(self.mission_pid):
            try:
                argv = Path(f"/proc/{kid}/cmdline").read_bytes().split(b"\0")
            except OSError:
                continue
            if argv[1:3] == [b"-m", b"companion"]:
                return kid
        return None

    def _last_slot(self) -> int:
        try:
            lines = self.flight_jsonl.read_text().splitlines()
        except OSError:
            return -1
        for line in reversed(lines):
            if '"type": "slot"' in line:
                try:
                    return int(json.loads(line)["slot"])
                except (json.JSONDecodeError, KeyError, ValueError):
                    continue
        return -1

    def _run(self) -> None:
        while not self._stop.wait(0.05):
            pid = self._companion_pid()
            if pid is not None and self._last_slot() >= self.slot:
                os.kill(pid, signal.SIGKILL)
                self.killed_pid = pid
                log.warning("runner fault: SIGKILL to the companion (pid %d) at slot >= %d", pid, self.slot)
                return

    def close(self) -> None:
        self._stop.set()
        self._thread.join(2.0)


def _fly_once(path: Path, mdir: Path, timeout_s: float) -> tuple[int, dict, str]:
    runner = mission_without_runner_table(path, mdir / "mission.toml")
    stale = mdir / "flight" / "flight.jsonl"  # a previous attempt's record must not be read as this one's
    if stale.exists():
        stale.unlink()
    # --no-figures: this runner draws mission.png itself once the mission is over (run(), below)
    cmd = [sys.executable, "-m", "sitl", "mission", str(mdir / "mission.toml"), "--report", str(mdir),
           "--no-figures"]
    log_path = mdir / "mission.log"
    killer = None
    with open(log_path, "w") as log_fh:
        proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log_fh, text=True,
                                env={**os.environ, "PYTHONUNBUFFERED": "1"})
        if "sigkill_companion_slot" in runner:
            killer = CompanionKiller(proc.pid, mdir / "flight" / "flight.jsonl", runner["sigkill_companion_slot"])
        try:
            out, _ = proc.communicate(timeout=timeout_s)
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            kids = {pid: _cmdline(pid) for pid in children_of(proc.pid)}  # the SITL and the companion
            proc.terminate()  # sitl mission stops its children on SIGTERM ...
            try:
                out, _ = proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, _ = proc.communicate()
            stop_leftovers(kids)  # ... and any it could not stop are stopped here, by PID
            rc = 124
        finally:
            if killer is not None:
                killer.close()
    result = _last_json(out)
    if killer is not None:
        result["runner_sigkill_pid"] = killer.killed_pid
        if killer.killed_pid is None:
            rc = rc or 1
            result.setdefault("expectations", {})["runner.sigkill_companion_slot"] = \
                "FAIL: the companion was never killed (slot not reached)"
    return rc, result, log_path.read_text()[-3000:]


def fly(path: Path, report_dir: Path, timeout_s: float, retries: int = 0) -> MissionOutcome:
    """Fly one mission file through ``python -m sitl mission`` (again on failure, up to ``retries``)."""
    data = tomllib.loads(path.read_text())
    name = data.get("name", path.stem)
    mdir = report_dir / name
    mdir.mkdir(parents=True, exist_ok=True)
    t0 = time.monotonic()
    attempts = 0
    while True:
        attempts += 1
        rc, result, tail = _fly_once(path, mdir, timeout_s)
        stalled = rc != 0 and machine_stalled(mdir, data)
        if not stalled or attempts > retries:
            break
        log.warning("mission %s: attempt %d lost offboard without an injected fault (machine stall); "
                    "flying it again", name, attempts)
    if stalled:
        result["machine_stall"] = True
    return MissionOutcome(name, str(path), list(data.get("tags", [])), rc, time.monotonic() - t0, result, tail,
                          attempts=attempts, known_failure=str(data.get("known_failure", "")))


#: faults after which an offboard-loss failsafe is the expected outcome, not a machine stall
LINK_FAULTS = ("pilot_override_slot", "link_drop_slot", "sigterm_slot")


def machine_stalled(mdir: Path, data: dict) -> bool:
    """True when the SITL failed safe on offboard loss although the mission injected nothing that explains it.

    On a loaded machine the companion's 20 Hz setpoint stream can stall longer than COM_OF_LOSS_T of
    simulated time (1 s = 250 ms of wall time at K=4); such a run says nothing about the search.
    """
    if set(data.get("faults", {})) & set(LINK_FAULTS) or data.get("runner"):
        return False
    try:
        text = (mdir / "sitl.log").read_text(errors="replace")
    except OSError:
        return False
    return "offboard lost" in text


def compare_baseline(outcomes: list[MissionOutcome], baseline: dict) -> None:
    """Set ``regression`` on each outcome that is worse than its baseline entry beyond the tolerance."""
    for o in outcomes:
        b = baseline.get(o.name)
        if not b or o.returncode != 0:
            continue
        slots, b_slots = o.result.get("slots"), b.get("slots")
        err, b_err = o.result.get("estimate_error_m"), b.get("estimate_error_m")
        if b_slots is not None and slots is None:
            o.regression = f"baseline found in {b_slots} slots, now not found"
        elif b_slots is not None and slots > b_slots * (1 + SLOTS_TOLERANCE) + SLOTS_SLACK:
            o.regression = f"slots {slots} > baseline {b_slots} (+{SLOTS_TOLERANCE:.0%} +{SLOTS_SLACK})"
        elif b_err is not None and err is not None and err > b_err + ERROR_SLACK_M:
            o.regression = f"estimate error {err:.0f} m > baseline {b_err:.0f} m (+{ERROR_SLACK_M:.0f} m)"


def read_baseline(path: Path) -> dict:
    """The baseline file's entries ({} when it is missing or empty); MissionLibraryError when it is unusable."""
    try:
        text = path.read_text() if path.exists() else ""
    except (OSError, UnicodeDecodeError) as exc:
        raise MissionLibraryError(f"baseline {path}: cannot read: {exc}") from None
    try:
        baseline = json.loads(text) if text.strip() else {}
    except json.JSONDecodeError as exc:
        raise MissionLibraryError(f"baseline {path}: not valid JSON: {exc}") from None
    if not isinstance(baseline, dict) or not all(isinstance(v, dict) for v in baseline.values()):
        raise MissionLibraryError(f"baseline {path}: expected an object of mission name -> results")
    return baseline


def update_baseline(outcomes: list[MissionOutcome], baseline: dict, path: Path) -> dict:
    new = dict(baseline)
    for o in outcomes:
        if o.returncode == 0:
            new[o.name] = {k: o.result.get(k) for k in BASELINE_KEYS}
            new[o.name]["measured"] = time.strftime("%Y-%m-%d") + f" on {platform.node()}"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(new, indent=2, sort_keys=True) + "\n")
    return new


def run(args) -> int:
    try:
        missions = discover(args.paths, args.tag, args.exclude_tag)
    except MissionLibraryError as exc:
        print(f"sitl missions: {exc}", file=sys.stderr)
        return 2
    if not missions:
        print("sitl missions: no mission matched", file=sys.stderr)
        return 2
    if args.list:
        for f, data in missions:
            print(f"{data.get('name', f.stem):<24} {data.get('policy', '-'):<7} {','.join(data.get('tags', []))}")
        return 0
    if args.jobs < 1:
        print(f"sitl missions: --jobs must be >= 1, got {args.jobs}", file=sys.stderr)
        return 2
    # the baseline before anything is flown: a bad file must not throw a whole library run away
    baseline_path = Path(args.baseline)
    try:
        baseline = read_baseline(baseline_path)
    except MissionLibraryError as exc:
        print(f"sitl missions: {exc}", file=sys.stderr)
        return 2
    report_dir = Path(args.report)
    report_dir.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    outcomes: list[MissionOutcome] = []
    t0 = time.monotonic()
    with ThreadPoolExecutor(max_workers=args.jobs) as pool, tqdm(
        total=len(missions), desc="missions", unit="mission", file=sys.stderr
    ) as bar:
        futs = {pool.submit(fly, f, report_dir, args.timeout_s, args.retries): f for f, _ in missions}
        for fut in as_completed(futs):
            o = fut.result()
            outcomes.append(o)
            bar.write(f"{o.name}: {'ok' if o.returncode == 0 else 'FAIL'} in {o.wall_s:.0f} s")
            bar.update(1)
    total_wall_s = time.monotonic() - t0
    order = {str(f): i for i, (f, _) in enumerate(missions)}
    outcomes.sort(key=lambda o: order[o.file])
    if not args.no_figures:
        for o in outcomes:
            try:
                draw_mission_figure(Path(o.file), report_dir / o.name, o.result)
            except Exception:  # noqa: BLE001 - a figure must never hide a mission's result
                log.exception("mission %s: figure could not be drawn", o.name)
    compare_baseline(outcomes, baseline)
    print(summary_table(outcomes))
    print(f"total wall time {total_wall_s:.0f} s with --jobs {args.jobs}")
    results = {"meta": {"date": time.strftime("%Y-%m-%d %H:%M:%S %Z"), "machine": platform.node(),
                        "cpus": os.cpu_count(), "jobs": args.jobs, "total_wall_s": total_wall_s,
                        "tags": args.tag, "baseline": str(baseline_path),
                        "tolerance": {"slots_fraction": SLOTS_TOLERANCE, "slots_slack": SLOTS_SLACK,
                                      "estimate_error_slack_m": ERROR_SLACK_M}},
               "summary": summary_rows(outcomes),
               "missions": [asdict(o) | {"passed": o.passed, "status": o.status} for o in outcomes]}
    (report_dir / "results.json").write_text(json.dumps(results, indent=2))
    write_junit(outcomes, report_dir / "junit.xml")
    write_markdown(outcomes, report_dir)
    print(f"reports: {report_dir}/report.md, {report_dir}/junit.xml, {report_dir}/results.json")
    if args.update_baseline:
        update_baseline(outcomes, baseline, baseline_path)
        print(f"baseline updated: {baseline_path}")
    return 0 if all(o.passed for o in outcomes) else 1
