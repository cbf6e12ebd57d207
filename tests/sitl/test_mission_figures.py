"""The mission pictures: ``mission.png`` of ``sitl missions`` and ``sitl mission --report``.

Each test writes a small mission folder by hand (the companion's ``flight/`` record and summary,
the SITL's own ``sitl.jsonl``) over the small ``fast.toml`` scenario, so that nothing is flown, and
inspects what the figure drew: the estimate comes from ``flight/summary.json`` (the result line
has none), the return leg from the SITL's rows after the record's last slot.
"""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Circle
from sitl_testlib import FAST_SCENARIO, REPO

import sitl.cli.mission as mission_cli
from sitl.__main__ import main
from sitl.cli._missions_report import draw_mission_figure, mission_figure, sitl_after_record
from sitl.cli.mission import load_mission
from sitl.world.scenario import load_scenario

SC = load_scenario(str(FAST_SCENARIO))
PERSON = tuple(float(v) for v in SC.person_en_m)
EST = {"east_m": PERSON[0] - 30.0, "north_m": PERSON[1] + 20.0, "radius95_m": 70.0,
       "lat_deg": 31.5945, "lon_deg": 50.0311}
T0_S = 50.0  # the vehicle clock at the search start
N_SLOTS = 12
#: the SITL's rows after the record: the vehicle returning home (RTL) from the track's end
RTL = [(60.0, -40.0), (45.0, -30.0), (30.0, -20.0)]


def track(k: int) -> tuple[float, float]:
    """Slot k's position: from the start towards a point short of the person."""
    f = 0.9 * k / (N_SLOTS - 1)
    return f * PERSON[0] * 0.2, f * PERSON[1] * 0.2


def write_mission_dir(mdir: Path, *, summary: dict | None = None, estimate: dict | None = EST,
                      rtl: bool = True) -> Path:
    """A mission folder as ``sitl mission --report`` leaves it (only what the figure reads)."""
    (mdir / "flight").mkdir(parents=True)
    lines = [{"type": "header", "t0_s": T0_S, "search_started": True}]
    for k in range(N_SLOTS):
        e, n = track(k)
        lines.append({"type": "slot", "slot": k, "t_s": 2.0 * k, "t_boot_s": T0_S + 2.0 * k + 0.2,
                      "pos_enu_m": [e, n, 40.0], "prx_dbm": None if k == 4 else -110.0 + k,
                      "found": False})
    lines.append({"type": "end", "found": False})
    (mdir / "flight" / "flight.jsonl").write_text("\n".join(json.dumps(x) for x in lines) + "\n")
    if summary is None:
        summary = {"found": False, "slots": N_SLOTS, "reason": "battery 9% below the reserve 10%: returning",
                   "estimate": estimate, "policy": "bayes"}
    if summary != "missing":
        (mdir / "flight" / "summary.json").write_text(json.dumps(summary))
    rows = []
    for i in range(int(T0_S // 2) + N_SLOTS):  # the SITL logs from its boot, one row per slot
        t = 2.0 * i
        k = (t - T0_S) / 2.0
        pos = track(max(0, min(N_SLOTS - 1, math.ceil(k)))) if t >= T0_S else (0.0, 0.0)
        rows.append({"slot": i, "t_s": t, "pos_enu_m": [*pos, 40.0], "mode": "OFFBOARD"})
    if rtl:
        t_last = T0_S + 2.0 * (N_SLOTS - 1) + 0.2
        for j, (e, n) in enumerate(RTL):
            rows.append({"slot": len(rows), "t_s": math.ceil(t_last) + 2.0 * j, "pos_enu_m": [e, n, 40.0],
                         "mode": "AUTO.RTL"})
    (mdir / "sitl.jsonl").write_text("\n".join(json.dumps(r) for r in rows) + "\n")
    return mdir


def result_line(found: bool = False) -> dict:
    """What ``sitl mission`` prints: no ``estimate`` key (the estimate is in flight/summary.json)."""
    return {"found": found, "slots": 9 if found else None, "oracle_slots": 8, "policy": "bayes",
            "scenario": SC.name, "final_mode": None if found else "AUTO.RTL", "seed": None,
            "companion_reason": None if found else "battery 9% below the reserve 10%: returning"}


def figure_of(mdir: Path, result: dict):
    drawn = mission_figure(FAST_SCENARIO, mdir, result, load_mission(str(FAST_SCENARIO)))
    assert drawn is not None
    return drawn


def artists(fig, kind, gid):
    out = []
    for ax in fig.axes:
        pool = ax.patches if kind is Circle else ax.lines
        out += [a for a in pool if isinstance(a, kind) and a.get_gid() == gid]
    return out


def test_the_estimate_is_read_from_the_flight_summary_and_drawn_to_scale(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    result = result_line()
    assert "estimate" not in result
    fig, info = figure_of(mdir, result)
    assert info["estimate"]["east_m"] == EST["east_m"] and info["estimate"]["radius95_m"] == 70.0
    marks = artists(fig, Line2D, "estimate")
    assert marks, "no estimate marker"
    for m in marks:
        assert (m.get_xdata()[0], m.get_ydata()[0]) == (EST["east_m"], EST["north_m"])
    r95 = artists(fig, Circle, "estimate-r95")
    assert r95 and all(c.get_radius() == 70.0 and tuple(c.center) == (EST["east_m"], EST["north_m"]) for c in r95)
    found = artists(fig, Circle, "found-radius")
    assert found and all(c.get_radius() == SC.found_radius_m and tuple(c.center) == PERSON for c in found)
    labels = [t.get_text() for ax in fig.axes if ax.get_legend() for t in ax.get_legend().get_texts()]
    assert "estimate" in labels and any("95 % radius 70 m" in t for t in labels)
    assert any(ax.get_title().count("31.594500") for ax in fig.axes)  # the zoom's title: lat/lon


@pytest.mark.parametrize("summary", ["missing", {"found": False, "slots": 3, "estimate": None}])
def test_no_estimate_is_tolerated(tmp_path, summary):
    mdir = write_mission_dir(tmp_path / "m", summary=summary)
    fig, info = figure_of(mdir, result_line())
    assert info["estimate"] is None
    assert not artists(fig, Line2D, "estimate") and not artists(fig, Circle, "estimate-r95")
    assert artists(fig, Circle, "found-radius")  # the person's found radius is the scenario's


def test_the_return_leg_is_drawn_from_the_sitl_log_after_the_last_slot(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    fig, info = figure_of(mdir, result_line())
    assert info["after_record_points"] == len(RTL) and info["after_record_modes"] == ["RTL"]
    legs = artists(fig, Line2D, "after-record-RTL")
    assert legs and all(leg.get_linestyle() == "--" for leg in legs)
    pts = list(zip(legs[0].get_xdata(), legs[0].get_ydata(), strict=True))
    assert pts[0] == pytest.approx(track(N_SLOTS - 1))  # joined to the record's last slot ...
    assert pts[1:] == [pytest.approx(p) for p in RTL]  # ... then only the rows after it
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert any(t.startswith("RTL") for t in labels)
    title = fig._suptitle.get_text()
    assert "not found \N{EM DASH} battery 9% below the reserve 10%: returning" in title
    assert "AUTO.RTL" in title


def test_sitl_rows_are_placed_by_t0_when_the_slots_carry_no_vehicle_clock(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    slots = [json.loads(x) for x in (mdir / "flight" / "flight.jsonl").read_text().splitlines()]
    slots = [{k: v for k, v in s.items() if k != "t_boot_s"} for s in slots if s["type"] == "slot"]
    after = sitl_after_record(mdir, {"t0_s": T0_S}, slots)
    assert [tuple(r["pos_enu_m"][:2]) for r in after] == RTL
    assert sitl_after_record(mdir, {}, slots) == []  # no clock at all: nothing is guessed


def test_the_map_has_a_colour_bar_and_the_distance_axis_its_legend(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    fig, _ = figure_of(mdir, result_line(found=True))
    assert f"mean P_rx at {SC.altitude_m:.0f} m (dBm)" in [ax.get_ylabel() for ax in fig.axes]
    assert "found in 9 slots (oracle 8)" in fig._suptitle.get_text()
    twin = [ax for ax in fig.axes if ax.get_ylabel().startswith("horizontal distance")]
    assert len(twin) == 1 and twin[0].get_yscale() == "log"
    assert any(line.get_ydata()[0] == SC.found_radius_m for line in twin[0].lines)  # the found radius line
    legends = [ax.get_legend() for ax in fig.axes if ax.get_legend()]
    labels = [t.get_text() for lg in legends for t in lg.get_texts()]
    assert "distance to the person" in labels and "P_rx (received)" in labels  # one legend, both axes
    assert all(t.get_fontsize() >= 8 for lg in legends for t in lg.get_texts())


def test_the_los_boundary_has_a_legend_entry_in_the_canyon(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    fig, _ = mission_figure(Path("canyon"), mdir, result_line(), {"scenario": "canyon"})
    labels = [t.get_text() for t in fig.axes[0].get_legend().get_texts()]
    assert "line-of-sight boundary" in labels


def test_draw_mission_figure_writes_the_png_and_nothing_without_a_record(tmp_path):
    mdir = write_mission_dir(tmp_path / "m")
    out = draw_mission_figure(FAST_SCENARIO, mdir, result_line(), load_mission(str(FAST_SCENARIO)))
    assert out == mdir / "mission.png" and out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    (tmp_path / "empty").mkdir()
    assert draw_mission_figure(FAST_SCENARIO, tmp_path / "empty", result_line()) is None


@pytest.mark.parametrize("no_figures", [False, True])
def test_sitl_mission_report_draws_mission_png(tmp_path, monkeypatch, restore_signals, capsys, no_figures):
    rep = tmp_path / "rep"

    def fly(mission, args):  # the flight itself is not what is tested: its report folder is
        write_mission_dir(Path(args.report))
        return {**result_line(), "report": str(Path(args.report).resolve()), "companion_exit": 0, "flown_slots": 12}

    monkeypatch.setattr(mission_cli, "fly", fly)
    monkeypatch.setattr(subprocess, "Popen", lambda *a, **k: pytest.fail("a process was started"))
    argv = ["mission", str(FAST_SCENARIO), "--report", str(rep)] + (["--no-figures"] if no_figures else [])
    assert main(argv) == 0
    out = capsys.readouterr().out.strip().splitlines()
    assert json.loads(out[-1])["report"] == str(rep.resolve())  # the result line is still the last line
    png = rep / "mission.png"
    if no_figures:
        assert not png.exists()
    else:
        assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_sitl_mission_help_names_its_pictures():
    out = subprocess.run([sys.executable, "-m", "sitl", "mission", "--help"], cwd=REPO, capture_output=True,
                         text=True, timeout=60)
    assert out.returncode == 0
    assert "mission.png" in out.stdout and "flight/flight.png" in out.stdout and "--no-figures" in out.stdout
