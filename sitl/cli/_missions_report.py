"""Reports of ``python -m sitl missions``: summary table, JUnit XML, markdown, per-mission figures.

Split out of ``sitl/cli/missions.py`` (the runner) to keep both files short; the functions take
the runner's ``MissionOutcome`` objects (name, file, status, result, wall_s, attempts, ...).
"""

from __future__ import annotations

import json
import math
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


def _read_record(flight_jsonl: Path) -> tuple[dict, list[dict]]:
    """(header, slots) of a companion flight record; ({}, []) when there is none. Bad lines are skipped."""
    header: dict = {}
    slots: list[dict] = []
    if not flight_jsonl.exists():
        return header, slots
    for line in flight_jsonl.read_text(errors="replace").splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if not isinstance(obj, dict):
            continue
        if obj.get("type") == "header":
            header = {**header, **obj}
        elif obj.get("type") == "slot" and obj.get("pos_enu_m"):
            slots.append(obj)
    return header, slots


def _read_slots(flight_jsonl: Path) -> list[dict]:
    return _read_record(flight_jsonl)[1]


def _finite(*values) -> bool:
    return all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in values)


def read_flight_summary(mdir: Path) -> dict:
    """The companion's ``flight/summary.json`` in a mission folder; {} when it is missing or unreadable."""
    try:
        data = json.loads((mdir / "flight" / "summary.json").read_text())
    except (OSError, ValueError):
        return {}
    return data if isinstance(data, dict) else {}


def flight_estimate(summary: dict) -> dict | None:
    """The person estimate of a flight summary (east_m, north_m, radius95_m, lat/lon), None without one."""
    est = summary.get("estimate")
    if not isinstance(est, dict) or not _finite(est.get("east_m"), est.get("north_m")):
        return None
    return est


def sitl_after_record(mdir: Path, header: dict, slots: list[dict]) -> list[dict]:
    """The SITL's own rows (``sitl.jsonl``) after the companion record's last slot: the return leg.

    The record's slots carry the vehicle clock (``t_boot_s``), the SITL's rows the same clock (``t_s``);
    a record without it is placed by the header's ``t0_s`` plus the slot's ``t_s``.
    """
    if not slots:
        return []
    last = slots[-1]
    t_last = last.get("t_boot_s")
    if not _finite(t_last) and _finite(header.get("t0_s"), last.get("t_s")):
        t_last = float(header["t0_s"]) + float(last["t_s"])
    if not _finite(t_last):
        return []
    rows = []
    path = mdir / "sitl.jsonl"
    if not path.exists():
        return rows
    for line in path.read_text(errors="replace").splitlines():
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            continue
        if (isinstance(obj, dict) and _finite(obj.get("t_s")) and obj["t_s"] > t_last
                and isinstance(obj.get("pos_enu_m"), list) and len(obj["pos_enu_m"]) >= 2):
            rows.append(obj)
    return rows


def latlon_text(est: dict) -> str:
    """``31.593828°N 50.037900°E`` for an estimate with a finite lat/lon, else ``(east, north) m``."""
    lat, lon = est.get("lat_deg"), est.get("lon_deg")
    if not _finite(lat, lon):
        return f"({est['east_m']:.0f}, {est['north_m']:.0f}) m"
    return (f"{abs(lat):.6f}\N{DEGREE SIGN}{'N' if lat >= 0 else 'S'} "
            f"{abs(lon):.6f}\N{DEGREE SIGN}{'E' if lon >= 0 else 'W'}")


def _mode_label(mode: str | None) -> str:
    """``AUTO.RTL`` -> ``RTL``: the flight mode's short name for a legend."""
    return str(mode or "?").rsplit(".", 1)[-1]


def _outcome_text(result: dict, summary: dict) -> str:
    found = result.get("slots")
    if result.get("found") or found:
        oracle = result.get("oracle_slots")
        return f"found in {found} slots" + (f" (oracle {oracle})" if oracle else "")
    reason = result.get("companion_reason") or summary.get("reason") or result.get("error")
    text = "not found"
    if reason:
        text += f" \N{EM DASH} {reason}"
    if result.get("final_mode"):
        text += f" (final mode {result['final_mode']})"
    return text


def mission_figure(mission_file: Path, mdir: Path, result: dict, mission: dict | None = None):
    """The figure of ``mission.png`` and what it shows; None when the mission has no flight record.

    Returns ``(figure, info)``; ``info`` holds the estimate drawn (from ``flight/summary.json``, None
    without one), the return-leg points drawn from ``sitl.jsonl`` and their modes, and the title.
    """
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle

    from sitl.cli.mission import load_mission
    from sitl.world.render import draw_scenario
    from sitl.world.scenario import load_scenario

    header, slots = _read_record(mdir / "flight" / "flight.jsonl")
    if not slots:
        return None
    if mission is None:
        copy = mdir / "mission.toml"  # the file sitl mission flew (no [runner] table)
        mission = load_mission(str(copy if copy.exists() else mission_file))
    sc = load_scenario(str(mission["scenario"]))
    seed = result.get("seed") if result.get("seed") is not None else mission.get("seed")
    if seed is not None:
        sc = sc.with_seed(int(seed))
    ch = sc.build_channel()
    summary = read_flight_summary(mdir)
    est = flight_estimate(summary)
    r95 = est.get("radius95_m") if est else None
    after = sitl_after_record(mdir, header, slots)
    track = np.array([s["pos_enu_m"][:2] for s in slots], dtype=float)
    person = np.asarray(sc.person_en_m, dtype=float)
    found_r = float(sc.found_radius_m)
    policy = result.get("policy") or summary.get("policy") or "?"
    outcome = _outcome_text(result, summary)
    title = f"{mdir.name}: {policy} in {sc.name} \N{EM DASH} {outcome}"

    fig = Figure(figsize=(17, 7.0))
    FigureCanvasAgg(fig)
    ax, axz, ax2 = fig.subplots(1, 3, gridspec_kw={"width_ratios": [1.25, 0.85, 1.0]})
    fig.suptitle(title, fontsize=11)

    # the map: terrain, power, LoS, the flown track, the return leg, the estimate
    legend_extra = []
    for a in (ax, axz):
        im = draw_scenario(a, sc, channel=ch, legend=False)
        a.plot(*np.vstack([sc.start_en_m, person]).T, color="white", ls=":", lw=1.2,
               label="oracle" if a is ax else None)
        a.plot(track[:, 0], track[:, 1], color="magenta", lw=1.6, label=f"{policy} (flown)" if a is ax else None)
        a.plot(*track[-1], marker="o", color="magenta", mec="white", ms=6, ls="none",
               label="record's last slot" if a is ax else None)
        a.add_patch(Circle(tuple(person), found_r, fill=False, color="red", lw=1.2, gid="found-radius",
                           label=f"found radius {found_r:.0f} m" if a is ax else None))
    if im is not None:
        fig.colorbar(im, ax=ax, shrink=0.85, pad=0.02, label=f"mean P_rx at {sc.altitude_m:.0f} m (dBm)")
    if ch.los_map.any() and not ch.los_map.all():
        legend_extra.append(Line2D([], [], color="orange", lw=1.0, label="line-of-sight boundary"))
    modes = []
    if after:
        pts = np.array([r["pos_enu_m"][:2] for r in after], dtype=float)
        labels = [_mode_label(r.get("mode")) for r in after]
        i = 0
        prev = track[-1]
        while i < len(after):  # one dashed segment per mode, joined to what came before
            j = i
            while j + 1 < len(after) and labels[j + 1] == labels[i]:
                j += 1
            seg = np.vstack([prev, pts[i:j + 1]])
            first = labels[i] not in modes
            for a in (ax, axz):
                # over the track (a return flies back along it): on top, with its last point marked
                a.plot(seg[:, 0], seg[:, 1], ls="--", lw=2.2, zorder=5, marker="D", markevery=[len(seg) - 1], ms=5,
                       color="deepskyblue" if labels[i] == "RTL" else "gold", gid=f"after-record-{labels[i]}",
                       label=f"{labels[i]} (SITL log, after the record)" if a is ax and first else None)
            if first:
                modes.append(labels[i])
            prev = pts[j]
            i = j + 1
    if est is not None:
        e = (float(est["east_m"]), float(est["north_m"]))
        for a in (ax, axz):
            a.plot(*e, marker="X", color="yellow", mec="black", ms=10, ls="none", gid="estimate",
                   label="estimate" if a is ax else None)
            if _finite(r95):
                a.add_patch(Circle(e, float(r95), fill=False, color="yellow", ls="--", lw=1.4, gid="estimate-r95",
                                   label=f"estimate's 95 % radius {float(r95):.0f} m" if a is ax else None))
    pts_all = [track, person[None, :]]
    if after:
        pts_all.append(np.array([r["pos_enu_m"][:2] for r in after], dtype=float))
    if est is not None:
        pts_all.append(np.array([[est["east_m"], est["north_m"]]], dtype=float))
    allp = np.vstack(pts_all)
    pad = max(400.0, 0.25 * float(np.ptp(allp, axis=0).max()))
    lo, hi = allp.min(axis=0) - pad, allp.max(axis=0) + pad
    ax.set_xlim(lo[0], hi[0])
    ax.set_ylim(lo[1], hi[1])
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(handles=handles + legend_extra, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=3,
              fontsize=8, framealpha=0.9, facecolor="0.78")
    ax.set_title(f"track over the terrain (mean power at {sc.altitude_m:.0f} m)", fontsize=10)

    # the zoom: the person and the estimate with its circle (the track where it passes there)
    near = [person] + ([np.array([est["east_m"], est["north_m"]], dtype=float)] if est else [])
    centre = np.mean(near, axis=0)
    half = max(200.0, 3.0 * float(r95) if _finite(r95) else 0.0, 3.0 * found_r,
               1.3 * max(float(np.hypot(*(p - centre))) for p in near))
    axz.set_xlim(centre[0] - half, centre[0] + half)
    axz.set_ylim(centre[1] - half, centre[1] + half)
    zt = f"around the person (\N{PLUS-MINUS SIGN}{half:.0f} m)"
    if est is not None:
        zt += f"\nestimate {latlon_text(est)}"
        zt += f", r95 {float(r95):.0f} m" if _finite(r95) else ", no 95 % radius"
        err = float(np.hypot(est["east_m"] - person[0], est["north_m"] - person[1]))
        zt += f", {err:.0f} m from the person"
    else:
        zt += "\nno estimate (the policy gives none, or the flight never ended its search)"
    axz.set_title(zt, fontsize=9)

    # received power and distance per slot (the return leg's distance dashed)
    k = np.array([s["slot"] for s in slots])
    prx = np.array([np.nan if s.get("prx_dbm") is None else s["prx_dbm"] for s in slots], dtype=float)
    ax2.plot(k, prx, ".-", ms=3, lw=0.8, color="tab:blue", label="P_rx (received)")
    lost = np.isnan(prx)
    if lost.any():
        floor = np.nanmin(prx) - 3 if (~lost).any() else -150.0
        ax2.plot(k[lost], np.full(lost.sum(), floor), "|", color="tab:red", label="beacon lost")
    dist = np.maximum(np.hypot(*(track - person).T), 1.0)
    ax3 = ax2.twinx()
    grey = "dimgray"
    ax3.plot(k, dist, color=grey, lw=1.2, label="distance to the person")
    if after:
        slot_s = float(sc.slot_s) or 1.0
        t_last = float(after[0]["t_s"]) - slot_s  # (only the spacing matters: one row per slot)
        ka = k[-1] + np.array([(float(r["t_s"]) - t_last) / slot_s for r in after])
        da = np.maximum(np.hypot(*(np.array([r["pos_enu_m"][:2] for r in after], dtype=float) - person).T), 1.0)
        ax3.plot(np.r_[k[-1], ka], np.r_[dist[-1], da], color=grey, lw=1.2, ls="--",
                 label=f"distance, {'/'.join(modes)} (SITL log)")
    ax3.axhline(found_r, color=grey, ls=":", lw=1.0, label=f"found radius {found_r:.0f} m")
    ax3.set_yscale("log")
    ax3.set_ylabel("horizontal distance to the person (m, log)", color=grey)
    ax3.tick_params(axis="y", which="both", colors=grey)
    ax3.spines["right"].set_color(grey)
    ax2.set_xlabel("slot")
    ax2.set_ylabel("received power P_rx (dBm)", color="tab:blue")
    ax2.tick_params(axis="y", colors="tab:blue")
    h2, l2 = ax2.get_legend_handles_labels()
    h3, l3 = ax3.get_legend_handles_labels()
    ax2.legend(h2 + h3, l2 + l3, loc="upper center", bbox_to_anchor=(0.5, -0.11), ncol=2, fontsize=8,
               framealpha=0.9)
    ax2.set_title("received power and distance per slot", fontsize=10)
    ax2.grid(alpha=0.3)
    fig.tight_layout()
    info = {"estimate": est, "after_record_points": len(after), "after_record_modes": modes, "title": title}
    return fig, info


def draw_mission_figure(mission_file: Path, mdir: Path, result: dict, mission: dict | None = None) -> Path | None:
    """``mission.png`` in ``mdir``: the flown track (and the SITL's return leg) over the terrain map with
    the estimate, its 95 % circle and the found radius; a zoom around the person; P_rx and distance per slot.
    None when the mission has no flight record."""
    drawn = mission_figure(mission_file, mdir, result, mission)
    if drawn is None:
        return None
    fig, _ = drawn
    out = mdir / "mission.png"
    fig.savefig(out, dpi=110)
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
