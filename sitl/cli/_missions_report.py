"""Reports of ``python -m sitl missions``: summary table, JUnit XML, markdown, per-mission figures.

Split out of ``sitl/cli/missions.py`` (the runner) to keep both files short; the functions take
the runner's ``MissionOutcome`` objects (name, file, status, result, wall_s, attempts, ...).
"""

from __future__ import annotations

import json
import os
import platform
import time
from pathlib import Path
from typing import TYPE_CHECKING
from xml.sax.saxutils import escape

if TYPE_CHECKING:
    from sitl.cli.missions import MissionOutcome


def _fmt(v, spec=""):
    if v is None:
        return "-"
    return format(v, spec) if spec else str(v)


def summary_rows(outcomes: list[MissionOutcome]) -> list[dict]:
    rows = []
    for o in outcomes:
        r = o.result
        note = o.regression or "; ".join(o.failed_expectations())
        if o.returncode != 0 and not r:
            note = note or "no result line (see mission.log)"
        elif r.get("error"):
            note = note or str(r["error"])[:80]
        if o.attempts > 1:
            note = f"[{o.attempts} attempts: machine stall] {note}".strip()
        elif r.get("machine_stall"):
            note = f"[machine stall: offboard lost with no fault injected] {note}".strip()
        rows.append({"mission": o.name, "policy": r.get("policy"), "result": o.status, "slots": r.get("slots"),
                     "oracle_slots": r.get("oracle_slots"), "ratio": r.get("ratio"),
                     "trajectory_gap_m": r.get("trajectory_gap_m"), "estimate_error_m": r.get("estimate_error_m"),
                     "final_mode": r.get("final_mode"), "wall_s": o.wall_s, "note": note})
    return rows


def summary_table(outcomes: list[MissionOutcome]) -> str:
    head = (f"{'mission':<22} {'policy':<7} {'result':<7} {'slots':>5} {'oracle':>6} {'ratio':>6} {'gap_m':>6} "
            f"{'err_m':>6} {'final_mode':<12} {'wall_s':>6}  note")
    lines = [head, "-" * len(head)]
    for r in summary_rows(outcomes):
        lines.append(
            f"{r['mission']:<22} {_fmt(r['policy']):<7} {r['result']:<7} {_fmt(r['slots']):>5} "
            f"{_fmt(r['oracle_slots']):>6} {_fmt(r['ratio'], '.2f'):>6} {_fmt(r['trajectory_gap_m'], '.0f'):>6} "
            f"{_fmt(r['estimate_error_m'], '.1f'):>6} {_fmt(r['final_mode']):<12} {r['wall_s']:>6.1f}  {r['note']}")
    n_x = sum(o.status == "XFAIL" for o in outcomes)
    n_pass = sum(o.passed for o in outcomes) - n_x
    lines.append(f"{n_pass} passed, {n_x} known failures (XFAIL: search targets not met yet), "
                 f"{len(outcomes) - n_pass - n_x} failed")
    return "\n".join(lines)


def write_junit(outcomes: list[MissionOutcome], path: Path) -> None:
    fails = sum(not o.passed for o in outcomes)
    total = sum(o.wall_s for o in outcomes)
    parts = [f'<?xml version="1.0" encoding="utf-8"?>\n<testsuite name="missions" tests="{len(outcomes)}" '
             f'failures="{fails}" errors="0" time="{total:.1f}">']
    for o in outcomes:
        parts.append(f'  <testcase classname="missions.{escape(o.result.get("policy") or "?")}" '
                     f'name="{escape(o.name)}" time="{o.wall_s:.1f}">')
        if o.status == "XFAIL":
            parts.append(f'    <skipped message="known failure: {escape(o.known_failure, {chr(34): "&quot;"})}"/>')
        elif not o.passed:
            msg = o.regression or "; ".join(o.failed_expectations()) or f"exit code {o.returncode}"
            parts.append(f'    <failure message="{escape(msg, {chr(34): "&quot;"})}">'
                         f"{escape(json.dumps(o.result))}\n{escape(o.log_tail)}</failure>")
        parts.append("  </testcase>")
    parts.append("</testsuite>\n")
    path.write_text("\n".join(parts))


def _read_slots(flight_jsonl: Path) -> list[dict]:
    slots = []
    if not flight_jsonl.exists():
        return slots
    for line in flight_jsonl.read_text().splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if obj.get("type") == "slot":
            slots.append(obj)
    return slots


def draw_mission_figure(mission_file: Path, mdir: Path, result: dict) -> Path | None:
    """``mission.png`` in ``mdir``: the flown track over the terrain map, and P_rx vs slot."""
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    from sitl.cli.mission import load_mission
    from sitl.world.render import draw_scenario
    from sitl.world.scenario import load_scenario

    slots = _read_slots(mdir / "flight" / "flight.jsonl")
    if not slots:
        return None
    copy = mdir / "mission.toml"  # the file sitl mission flew (no [runner] table)
    mission = load_mission(str(copy if copy.exists() else mission_file))
    sc = load_scenario(str(mission["scenario"]))
    if mission.get("seed") is not None:
        sc = sc.with_seed(int(mission["seed"]))
    track = np.array([s["pos_enu_m"][:2] for s in slots])
    fig = Figure(figsize=(12, 5.2))
    FigureCanvasAgg(fig)
    ax, ax2 = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1.1, 1]})
    draw_scenario(ax, sc, legend=False)
    ax.plot(*np.vstack([sc.start_en_m, sc.person_en_m]).T, color="white", ls=":", lw=1.2, label="oracle")
    ax.plot(track[:, 0], track[:, 1], color="magenta", lw=1.6, label=f"{result.get('policy', '?')} (flown)")
    est = (result.get("estimate") or {})
    if isinstance(est, dict) and est.get("east_m") is not None:
        ax.plot(est["east_m"], est["north_m"], marker="x", color="yellow", ms=10, ls="none", label="estimate")
    pad = max(400.0, 0.25 * float(np.ptp(np.vstack([track, [sc.person_en_m]]), axis=0).max()))
    lo = np.minimum(track.min(axis=0), sc.person_en_m) - pad
    hi = np.maximum(track.max(axis=0), sc.person_en_m) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    ax.legend(loc="upper right", fontsize=7, framealpha=0.7)
    ax.set_title(f"{mdir.name}: track over the terrain (mean power at {sc.altitude_m:.0f} m)", fontsize=9)
    k = np.array([s["slot"] for s in slots])
    prx = np.array([np.nan if s.get("prx_dbm") is None else s["prx_dbm"] for s in slots], dtype=float)
    ax2.plot(k, prx, ".-", ms=3, lw=0.8, color="tab:blue", label="P_rx (received)")
    lost = np.isnan(prx)
    if lost.any():
        floor = np.nanmin(prx) - 3 if (~lost).any() else -150.0
        ax2.plot(k[lost], np.full(lost.sum(), floor), "|", color="tab:red", label="beacon lost")
    dist = np.hypot(*(track - sc.person_en_m).T)
    ax3 = ax2.twinx()
    ax3.plot(k, dist, color="tab:gray", lw=1.0, label="distance to person")
    ax3.set_ylabel("horizontal distance to the person (m)")
    ax2.set_xlabel("slot")
    ax2.set_ylabel("received power P_rx (dBm)")
    ax2.legend(loc="upper left", fontsize=7)
    found = result.get("slots")
    ax2.set_title(f"found in {found} slots (oracle {result.get('oracle_slots')})" if found else "not found",
                  fontsize=9)
    fig.tight_layout()
    out = mdir / "mission.png"
    fig.savefig(out, dpi=90)
    return out


def write_markdown(outcomes: list[MissionOutcome], report_dir: Path) -> None:
    lines = ["# Mission report", "", f"{time.strftime('%Y-%m-%d %H:%M:%S %Z')} on {platform.node()} "
             f"({os.cpu_count()} CPUs)", "", "```", summary_table(outcomes), "```", ""]
    for o in outcomes:
        lines += [f"## {o.name} — {o.status}", "", f"`{o.file}`", ""]
        for msg in o.failed_expectations():
            lines.append(f"- expectation {msg}")
        if o.regression:
            lines.append(f"- regression: {o.regression}")
        lines.append("")
        for png in sorted((report_dir / o.name).rglob("*.png")):
            lines.append(f"![{png.stem}]({png.relative_to(report_dir)})")
        lines.append("")
    (report_dir / "report.md").write_text("\n".join(lines))
