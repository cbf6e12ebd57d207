"""``flight.png`` of the companion's flight record: the zoom on the estimate, the outcome, the geofence.

The figure is inspected through ``flight_figure`` (what ``write_png`` saves); the record is written
by hand, nothing is flown.
"""

from __future__ import annotations

import json

import pytest
from matplotlib.lines import Line2D
from matplotlib.patches import Circle

import companion.record as record
from companion.record import FlightRecord, flight_figure, outcome_text

TRUTH = (1073.9, 620.0)
EST = {"east_m": 1040.0, "north_m": 609.0, "radius95_m": 50.0, "lat_deg": 31.593828, "lon_deg": 50.0379}
FENCE = {"center_en_m": [0.0, 0.0], "radius_m": 3000.0}


def slots(n=20, found_at=None):
    out = []
    for k in range(n):
        f = k / max(n - 1, 1)
        out.append({"slot": k, "t_s": 2.0 * k, "pos_enu_m": [f * EST["east_m"], f * EST["north_m"], 300.0],
                    "prx_dbm": -120.0 + 2 * k, "found": found_at is not None and k >= found_at})
    return out


def header(simulation=True):
    ctx = {"simulation": simulation, "truth_en_m": list(TRUTH) if simulation else None, "found_radius_m": 50.0}
    return {"type": "header", "policy": "bayes", "context": ctx}


def summary(found=True, estimate=EST, reason="person found: holding over the estimate"):
    return {"found": found, "slots": 22, "reason": reason, "estimate": estimate, "fence": FENCE, "policy": "bayes"}


def all_axes(fig):
    """The figure's axes and their insets (an inset is a child of its axes, not in ``fig.axes``)."""
    return [a for ax in fig.axes for a in (ax, *ax.child_axes)]


def zoom_of(fig):
    zooms = [ax for ax in all_axes(fig) if ax.get_gid() == "zoom"]
    assert len(zooms) == 1
    return zooms[0]


def gids(ax, kind):
    pool = ax.patches if kind is Circle else ax.lines
    return {a.get_gid(): a for a in pool if isinstance(a, kind) and a.get_gid()}


def test_the_zoom_shows_the_estimate_its_95_circle_the_track_end_and_the_truth():
    fig = flight_figure(slots(found_at=14), summary(), header())
    zoom = zoom_of(fig)
    assert zoom.get_xlim() == pytest.approx((EST["east_m"] - 200, EST["east_m"] + 200))  # max(3 r95, 200 m)
    assert zoom.get_ylim() == pytest.approx((EST["north_m"] - 200, EST["north_m"] + 200))
    circles = gids(zoom, Circle)
    assert circles["estimate-r95"].get_radius() == 50.0
    assert tuple(circles["estimate-r95"].center) == (EST["east_m"], EST["north_m"])
    lines = gids(zoom, Line2D)
    assert "estimate" in lines and "person" in lines
    assert tuple(lines["person"].get_xydata()[0]) == TRUTH
    assert lines["track-end"].get_xdata()[-1] == pytest.approx(EST["east_m"])  # the track's end, in the zoom
    title = fig._suptitle.get_text()
    assert "found in 15 slots" in title  # the first accepted look (slot 14), counted from 1
    main = [ax for ax in fig.axes if ax.get_xlabel() == "east (m)" and ax.get_gid() != "zoom"][0]
    assert "31.593828\N{DEGREE SIGN}N 50.037900\N{DEGREE SIGN}E" in main.get_title()
    assert "r95 50 m" in main.get_title()
    labels = [t.get_text() for t in main.get_legend().get_texts()]
    assert any(t.startswith("geofence") for t in labels)
    assert gids(main, Circle)["geofence"].get_radius() == 3000.0


def test_the_zoom_is_three_r95_wide_when_that_is_larger():
    fig = flight_figure(slots(), summary(estimate={**EST, "radius95_m": 120.0}), header())
    assert zoom_of(fig).get_xlim() == pytest.approx((EST["east_m"] - 360, EST["east_m"] + 360))


def test_the_person_is_drawn_only_when_the_record_knows_the_truth():
    fig = flight_figure(slots(), summary(), header(simulation=False))
    assert all("person" not in gids(ax, Line2D) for ax in all_axes(fig))
    fig = flight_figure(slots(), summary(), {})
    assert all("person" not in gids(ax, Line2D) for ax in all_axes(fig))


def test_a_flight_that_did_not_find_says_why_and_has_no_zoom_without_an_estimate():
    fig = flight_figure(slots(), summary(found=False, estimate=None, reason="battery 9% below the reserve 10%: "
                                         "returning"), header())
    assert "not found: battery 9% below the reserve 10%: returning" in fig._suptitle.get_text()
    assert not [ax for ax in all_axes(fig) if ax.get_gid() == "zoom"]
    assert outcome_text([], {"found": False}) == "not found: no reason recorded (no slot flown)"


def test_the_record_hands_its_header_to_the_picture(tmp_path, monkeypatch):
    seen = {}
    monkeypatch.setattr(record, "write_png", lambda path, s, summ, head=None: seen.update(head or {}))
    rec = FlightRecord(tmp_path)
    rec.begin(config={"simulation": True}, policy="bayes", seed=1)
    rec.header(context=header()["context"], t0_s=5.0)
    rec.slot(slots(1)[0])
    rec.finish(summary())
    assert seen["context"]["truth_en_m"] == list(TRUTH) and seen["policy"] == "bayes" and seen["t0_s"] == 5.0


def test_a_picture_that_cannot_be_drawn_never_costs_the_record(tmp_path, monkeypatch):
    def broken(*_a, **_k):
        raise RuntimeError("no picture today")

    monkeypatch.setattr(record, "write_png", broken)
    rec = FlightRecord(tmp_path)
    rec.header(context=header()["context"])
    for s in slots(3):
        rec.slot(s)
    rec.finish(summary())  # must not raise
    assert json.loads((tmp_path / "summary.json").read_text())["estimate"] == EST
    assert (tmp_path / "track.kml").stat().st_size > 0 and (tmp_path / "track.gpx").stat().st_size > 0
    last = (tmp_path / "flight.jsonl").read_text().splitlines()[-1]
    assert json.loads(last)["type"] == "end"
    assert not (tmp_path / "flight.png").exists()
