"""The mission judge reads back the lat/lon the operator is sent: an estimate right in east/north
with a wrong lat/lon (a swapped home, a wrong conversion) had passed every mission's
``max_estimate_error_m`` (the thirty-fifth round's output review)."""

from __future__ import annotations

import pytest

from sitl.cli._mission_judge import check_expectations, latlon_error_m
from sitl.world.geodesy import enu_to_geodetic
from sitl.world.scenario import load_scenario


def _estimate(sc, east, north, home=None):
    lat0, lon0 = home or (sc.home_lat_deg, sc.home_lon_deg)
    lat, lon, _ = enu_to_geodetic((east, north, 0.0), lat0, lon0)
    return {"east_m": east, "north_m": north, "radius95_m": 50.0, "lat_deg": float(lat), "lon_deg": float(lon)}


def test_the_reported_lat_lon_is_judged_against_the_person():
    sc = load_scenario("canyon")
    px, py = sc.person_en_m
    right = _estimate(sc, px + 30.0, py - 40.0)
    assert latlon_error_m(right, sc) == pytest.approx(50.0, abs=0.5)
    swapped = _estimate(sc, px + 30.0, py - 40.0, home=(sc.home_lon_deg, sc.home_lat_deg))
    assert latlon_error_m(swapped, sc) > 1e6
    assert latlon_error_m({"east_m": 0.0, "north_m": 0.0}, sc) is None  # (no lat/lon: nothing to read)
    ok = {"estimate_error_m": 50.0, "estimate_latlon_error_m": latlon_error_m(right, sc)}
    assert check_expectations({"max_estimate_error_m": 60.0}, ok) == {"max_estimate_error_m": "ok"}
    bad = {"estimate_error_m": 50.0, "estimate_latlon_error_m": latlon_error_m(swapped, sc)}
    verdict = check_expectations({"max_estimate_error_m": 60.0}, bad)["max_estimate_error_m"]
    assert verdict.startswith("FAIL") and "reported lat/lon" in verdict
