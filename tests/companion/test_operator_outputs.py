"""What the operator gets at the end (the thirty-fifth round's output review): a STATUSTEXT that
keeps its radius in every hemisphere, the 95 % circle in the KML, the estimate as a GPX waypoint,
and, after a search without a find, the policy's best guess, said to be unconfirmed."""

from __future__ import annotations

import json
import math
import xml.etree.ElementTree as ET

import pytest
from companion_testlib import POLICIES, Knobs, fly

from companion.mission import STATUSTEXT_CHARS, position_text
from companion.record import write_gpx, write_kml

KML = "{http://www.opengis.net/kml/2.2}"
GPX = "{http://www.topografix.com/GPX/1/1}"


def _haversine_m(lat1, lon1, lat2, lon2):
    p1, p2 = math.radians(lat1), math.radians(lat2)
    a = math.sin((p2 - p1) / 2) ** 2 + math.cos(p1) * math.cos(p2) * math.sin(math.radians(lon2 - lon1) / 2) ** 2
    return 2 * 6371008.8 * math.asin(math.sqrt(a))


def test_the_statustext_keeps_its_radius_west_and_south():
    """Six decimals had cut 'r95 100m' to 'r95 10' at Tahiti (lat -17.5, lon -149.6)."""
    for lat, lon in ((-17.529101, -149.559533), (-89.999999, -179.999999), (37.7, -122.4), (31.59, 50.03)):
        for r in (100.0, 120.0, 99999.0, None):
            for prefix in ("PERSON FOUND", "NO FIND best"):
                text = position_text(prefix, {"lat_deg": lat, "lon_deg": lon, "radius95_m": r})
                assert len(text) <= STATUSTEXT_CHARS, text
                assert text.endswith("r95 unknown" if r is None else f"r95 {r:.0f}m"), text
    assert position_text("PERSON FOUND", {"lat_deg": -17.529101, "lon_deg": -149.559533, "radius95_m": 100.0}) \
        == "PERSON FOUND -17.52910,-149.55953 r95 100m"


def test_the_kml_draws_the_95_circle_and_the_gpx_holds_the_estimate(tmp_path):
    est = {"lat_deg": 31.5939, "lon_deg": 50.0379, "radius95_m": 80.0}
    track = [(31.59, 50.03, 300.0, 0.0), (31.591, 50.031, 300.0, 2.0)]
    write_kml(tmp_path / "t.kml", track, est)
    root = ET.parse(tmp_path / "t.kml").getroot()
    rings = root.findall(f".//{KML}LinearRing/{KML}coordinates")
    assert len(rings) == 1
    pts = [tuple(map(float, c.split(",")[:2])) for c in rings[0].text.split()]
    dists = [_haversine_m(est["lat_deg"], est["lon_deg"], lat, lon) for lon, lat in pts]
    assert len(pts) > 36 and max(abs(d - 80.0) for d in dists) < 0.5 and pts[0] == pts[-1]
    write_gpx(tmp_path / "t.gpx", track, "2026-12-24T10:00:00+00:00", est)
    g = ET.parse(tmp_path / "t.gpx").getroot()
    children = [c.tag for c in g]
    assert children == [f"{GPX}wpt", f"{GPX}trk"]  # GPX 1.1: waypoints before the track
    w = g.find(f"{GPX}wpt")
    assert float(w.get("lat")) == 31.5939 and float(w.get("lon")) == 50.0379
    assert "95% radius 80 m" in w.find(f"{GPX}desc").text
    # altitudes above sea level (absolute); none known: on the ground, no <ele> (it had been the height
    # above the terrain's datum drawn relativeToGround: up to 217 m high over the valley's relief)
    assert root.find(f".//{KML}LineString/{KML}altitudeMode").text == "absolute"
    assert root.find(f".//{KML}LineString/{KML}coordinates").text.split()[0].endswith(",300.0")
    assert [e.text for e in g.iter(f"{GPX}ele")] == ["300.0", "300.0"]
    blind = [(31.59, 50.03, float("nan"), 0.0), (31.591, 50.031, None, 2.0)]
    write_kml(tmp_path / "b.kml", blind, est)
    write_gpx(tmp_path / "b.gpx", blind, None, est)
    b = ET.parse(tmp_path / "b.kml").getroot()
    assert b.find(f".//{KML}LineString/{KML}altitudeMode").text == "clampToGround"
    assert not list(ET.parse(tmp_path / "b.gpx").getroot().iter(f"{GPX}ele"))


def test_a_search_without_a_find_reports_the_best_guess_as_unconfirmed(missions, capsys, tmp_path):
    """A search that ended on its budget (or the battery) had reported no position at all, though
    the policy's last estimate stood 81 m from the person in the review's valley flight."""
    rec = tmp_path / "rec"
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=f"{POLICIES}:EastWithGuess", start="takeoff", max_mission_s=6.0,
                       search_radius_m=50000.0, record=str(rec))
    rc, res = fly(m, capsys)
    assert rc == 0 and not res["found"] and res["estimate"] is None
    guess = res["unconfirmed_estimate"]
    assert guess["confirmed"] is False and (guess["east_m"], guess["north_m"], guess["radius95_m"]) == \
        (500.0, -200.0, 120.0) and math.isfinite(guess["lat_deg"])
    texts = [c[1] for c in k.calls if c[0] == "status_text"]
    assert texts and texts[-1].startswith("NO FIND best") and texts[-1].endswith("r95 120m")
    summary = json.loads((rec / "summary.json").read_text())
    assert summary["unconfirmed_estimate"]["radius95_m"] == 120.0
    kml = (rec / "track.kml").read_text()
    assert "NOT CONFIRMED" in kml and "person estimate" not in kml
    assert "best guess NOT CONFIRMED" in (rec / "track.gpx").read_text()



def test_a_slots_lat_lon_is_the_fix_taken_with_its_position(missions, capsys, tmp_path):
    """The review's valley flight: the slot's lat/lon (the KML's and the GPX's track) had been read
    after the decision, up to 32 m from the position the slot records."""
    rec = tmp_path / "rec"
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=f"{POLICIES}:EastWithGuess", start="takeoff", max_mission_s=6.0,
                       search_radius_m=50000.0, record=str(rec))
    decide = m._decide

    async def moved_meanwhile(history):
        fake.state.lat_deg += 0.001  # the fix moves on while the policy thinks
        return await decide(history)

    m._decide = moved_meanwhile
    fly(m, capsys)
    slots = [json.loads(ln) for ln in (rec / "flight.jsonl").read_text().splitlines()]
    slots = [s for s in slots if s["type"] == "slot" and s["asked_policy"]]
    assert len(slots) >= 2
    lats = [s["lat_deg"] for s in slots]
    assert lats[0] == 47.0 and all(b - a == pytest.approx(0.001) for a, b in zip(lats, lats[1:], strict=False))


def test_the_records_utc_is_the_autopilots_time_where_it_gives_one(tmp_path):
    """A companion computer without a real-time clock (a Pi in the field) stamped the GPX from its
    own clock: 68 s off the gateways' GPS time in the review's flight."""
    import dataclasses
    from datetime import UTC, datetime

    from companion.record import FlightRecord
    from policies.api import SearchContext

    rec = FlightRecord(tmp_path)
    rec.begin(config={"weights": None}, policy="greedy", seed=0, start_utc="2030-01-01T00:00:00+00:00")
    rec.header(context=dataclasses.asdict(SearchContext()), t0_s=100.0, home_lat_deg=47.0, home_lon_deg=8.0)
    unix_at_boot = datetime(2026, 12, 24, 10, 0, 0, tzinfo=UTC).timestamp()
    for k in range(2):
        rec.slot({"slot": k, "t_s": 2.0 * k, "t_boot_s": 100.5 + 2.0 * k, "lat_deg": 47.0, "lon_deg": 8.0,
                  "alt_amsl_m": 300.0, "unix_minus_boot_s": unix_at_boot})
    rec.finish({"fence": {}, "start_utc": None})
    headers = [json.loads(ln) for ln in (tmp_path / "flight.jsonl").read_text().splitlines()
               if json.loads(ln)["type"] == "header"]
    assert headers[-1]["t0_utc"] == "2026-12-24T10:01:40+00:00"  # boot + t0_s 100 s
    assert headers[-1]["t0_utc_source"] == "autopilot (SYSTEM_TIME)"
    assert "<time>2026-12-24T10:01:42.000000Z</time>" in (tmp_path / "track.gpx").read_text()
