"""``python -m sitl missions``: the regression mission library as one command.

Each mission file is flown by ``python -m sitl mission FILE`` (which starts the SITL and
the companion as separate processes, as in the field); this runner only schedules them,
``--jobs`` at a time, collects the JSON line each prints last, and writes the reports:
a summary table on stdout, JUnit XML, a JSON results file, a markdown report with each
mission's figures, and a comparison with the committed baseline.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tomllib
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import asdict, dataclass, field
from pathlib import Path
from xml.sax.saxutils import escape

DEFAULT_BASELINE = Path("tests/missions/baseline.json")
#: a mission regresses when it needs more than this fraction of extra slots over the baseline
#: (plus two slots of slack for the slot-boundary jitter of a real-time loop)
SLOTS_TOLERANCE = 0.25
SLOTS_SLACK = 2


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

    @property
    def passed(self) -> bool:
        return self.returncode == 0 and not self.regression


def add_parser(sub) -> None:
    p = sub.add_parser(
        "missions",
        help="run a library of mission files (regression suite) and write reports",
        description=__doc__,
        formatter_class=__import__("argparse").RawDescriptionHelpFormatter,
    )
    p.add_argument("paths", nargs="+", help="mission TOML files or folders of them")
    p.add_argument("--tag", action="append", default=[], help="only missions carrying this tag (repeatable)")
    p.add_argument("--jobs", type=int, default=1, help="missions flown at once (each is 2 processes)")
    p.add_argument("--report", default="out/missions", help="folder for the reports")
    p.add_argument("--baseline", default=str(DEFAULT_BASELINE), help="baseline results to compare with")
    p.add_argument("--update-baseline", action="store_true",
                   help="write this run's results as the new baseline (do it on purpose, then commit)")
    p.add_argument("--timeout-s", type=float, default=900.0, help="wall-clock limit per mission")
    p.add_argument("--list", action="store_true", help="list the selected missions and exit")
    p.set_defaults(func=run)


def discover(paths: list[str], tags: list[str]) -> list[tuple[Path, dict]]:
    files: list[Path] = []
    for p in map(Path, paths):
        if p.is_dir():
            files.extend(sorted(f for f in p.glob("*.toml") if f.name != "baseline.toml"))
        elif p.is_file():
            files.append(p)
        else:
            raise SystemExit(f"error: no such mission file or folder: {p}")
    out = []
    for f in files:
        try:
            data = tomllib.loads(f.read_text())
        except tomllib.TOMLDecodeError as exc:
            raise SystemExit(f"error: {f}: not valid TOML: {exc}") from None
        mtags = data.get("tags", [])
        if tags and not set(tags) & set(mtags):
            continue
        out.append((f, data))
    return out


def _fly(path: Path, report_dir: Path, timeout_s: float) -> MissionOutcome:
    data = tomllib.loads(path.read_text())
    name = data.get("name", path.stem)
    mdir = report_dir / name
    mdir.mkdir(parents=True, exist_ok=True)
    cmd = [sys.executable, "-m", "sitl", "mission", str(path), "--report", str(mdir)]
    t0 = time.monotonic()
    log_path = mdir / "mission.log"
    with open(log_path, "w") as log:
        try:
            proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=log, text=True,
                                    env={**os.environ, "PYTHONUNBUFFERED": "1"})
            out, _ = proc.communicate(timeout=timeout_s)
            rc = proc.returncode
        except subprocess.TimeoutExpired:
            proc.terminate()  # the mission command stops its own children on SIGTERM
            try:
                out, _ = proc.communicate(timeout=30)
            except subprocess.TimeoutExpired:
                proc.kill()
                out, _ = proc.communicate()
            rc = 124
    wall = time.monotonic() - t0
    result = {}
    for line in reversed((out or "").strip().splitlines()):
        try:
            result = json.loads(line)
            break
        except json.JSONDecodeError:
            continue
    tail = log_path.read_text()[-3000:]
    return MissionOutcome(name, str(path), list(data.get("tags", [])), rc, wall, result, tail)


def compare_baseline(outcomes: list[MissionOutcome], baseline: dict) -> None:
    for o in outcomes:
        b = baseline.get(o.name)
        if not b or o.returncode != 0:
            continue
        slots, b_slots = o.result.get("slots"), b.get("slots")
        if b_slots is not None and slots is None:
            o.regression = f"baseline found in {b_slots} slots, now not found"
        elif b_slots is not None and slots > b_slots * (1 + SLOTS_TOLERANCE) + SLOTS_SLACK:
            o.regression = f"slots {slots} > baseline {b_slots} (+{SLOTS_TOLERANCE:.0%} +{SLOTS_SLACK})"


def _fmt(v, spec=""):
    if v is None:
        return "-"
    return format(v, spec) if spec else str(v)


def summary_table(outcomes: list[MissionOutcome]) -> str:
    head = f"{'mission':<28} {'policy':<7} {'result':<7} {'slots':>5} {'ratio':>6} {'err_m':>7} {'wall_s':>7}  note"
    lines = [head, "-" * len(head)]
    for o in outcomes:
        r = o.result
        res = "PASS" if o.passed else ("TIMEOUT" if o.returncode == 124 else "FAIL")
        note = o.regression or ("; ".join(r.get("failed_expectations", [])) if isinstance(
            r.get("failed_expectations"), list) else "")
        if o.returncode != 0 and not r:
            note = note or "no result line (see mission.log)"
        lines.append(
            f"{o.name:<28} {str(r.get('policy', '-')):<7} {res:<7} {_fmt(r.get('slots')):>5} "
            f"{_fmt(r.get('ratio'), '.2f'):>6} {_fmt(r.get('estimate_error_m'), '.1f'):>7} {o.wall_s:>7.1f}  {note}"
        )
    n_pass = sum(o.passed for o in outcomes)
    lines.append(f"{n_pass} passed, {len(outcomes) - n_pass} failed")
    return "\n".join(lines)


def write_junit(outcomes: list[MissionOutcome], path: Path) -> None:
    fails = sum(not o.passed for o in outcomes)
    total = sum(o.wall_s for o in outcomes)
    parts = [f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="missions" tests="{len(outcomes)}" '
             f'failures="{fails}" time="{total:.1f}">']
    for o in outcomes:
        parts.append(f'  <testcase classname="missions" name="{escape(o.name)}" time="{o.wall_s:.1f}">')
        if not o.passed:
            msg = o.regression or f"exit code {o.returncode}"
            parts.append(f'    <failure message="{escape(msg, {chr(34): "&quot;"})}">'
                         f"{escape(json.dumps(o.result))}\n{escape(o.log_tail)}</failure>")
        parts.append("  </testcase>")
    parts.append("</testsuite>\n")
    path.write_text("\n".join(parts))


def write_markdown(outcomes: list[MissionOutcome], report_dir: Path) -> None:
    lines = ["# Mission report", "", f"{time.strftime('%Y-%m-%d %H:%M:%S')} on {os.uname().nodename}", "",
             "```", summary_table(outcomes), "```", ""]
    for o in outcomes:
        lines += [f"## {o.name}", "", f"`{o.file}` — {'PASS' if o.passed else 'FAIL'}", ""]
        for png in sorted((report_dir / o.name).rglob("*.png")):
            lines.append(f"![{png.stem}]({png.relative_to(report_dir)})")
        lines.append("")
    (report_dir / "report.md").write_text("\n".join(lines))


def run(args) -> int:
    missions = discover(args.paths, args.tag)
    if not missions:
        print("error: no mission matched", file=sys.stderr)
        return 2
    if args.list:
        for f, data in missions:
            print(f"{data.get('name', f.stem):<28} {','.join(data.get('tags', []))}")
        return 0
    report_dir = Path(args.report)
    report_dir.mkdir(parents=True, exist_ok=True)
    from tqdm import tqdm

    outcomes: list[MissionOutcome] = []
    with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool, tqdm(
        total=len(missions), desc="missions", unit="mission", file=sys.stderr
    ) as bar:
        futs = {pool.submit(_fly, f, report_dir, args.timeout_s): f for f, _ in missions}
        for fut in as_completed(futs):
            o = fut.result()
            outcomes.append(o)
            bar.set_postfix_str(f"{o.name}: {'ok' if o.returncode == 0 else 'FAIL'}")
            bar.update(1)
    order = {str(f): i for i, (f, _) in enumerate(missions)}
    outcomes.sort(key=lambda o: order[o.file])
    baseline_path = Path(args.baseline)
    baseline = json.loads(baseline_path.read_text()) if baseline_path.exists() else {}
    compare_baseline(outcomes, baseline)
    print(summary_table(outcomes))
    (report_dir / "results.json").write_text(json.dumps([asdict(o) | {"passed": o.passed} for o in outcomes],
                                                        indent=2))
    write_junit(outcomes, report_dir / "junit.xml")
    write_markdown(outcomes, report_dir)
    print(f"reports: {report_dir}/report.md, {report_dir}/junit.xml, {report_dir}/results.json")
    if args.update_baseline:
        new = dict(baseline)
        for o in outcomes:
            if o.returncode == 0:
                new[o.name] = {k: o.result.get(k) for k in ("slots", "estimate_error_m", "policy", "scenario")}
        baseline_path.parent.mkdir(parents=True, exist_ok=True)
        baseline_path.write_text(json.dumps(new, indent=2, sort_keys=True) + "\n")
        print(f"baseline updated: {baseline_path}")
    return 0 if all(o.passed for o in outcomes) else 1
