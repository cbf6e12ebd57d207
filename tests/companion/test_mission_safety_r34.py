"""The thirty-fourth round's review of the companion's safety, on the fake vehicle
(``companion_testlib``): a policy reset that hangs at the search start, a climb that does not end,
a search that would start outside the geofence, a vehicle already in offboard at an 'offboard'
handover, a found with no estimate, and a position that is not finite.

Each of these had no guard: the drone stayed in offboard with nothing to end it, flew a transit
toward a fence 100 km away, was taken without the pilot's switch, reported an invented 95 %
radius, or was handed NaN setpoints."""

from __future__ import annotations

import asyncio
import json
import math
import time

import pytest
from companion_testlib import POLICIES, Knobs, fly

from companion.safety import Action, Geofence, SafetyParams, Supervisor

EAST = f"{POLICIES}:AlwaysEast"
FAR = 50000.0


def test_a_reset_that_hangs_at_the_search_start_ends_in_hold(missions, capsys):
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=f"{POLICIES}:HangsOnSecondReset", start="takeoff", max_mission_s=10.0,
                       search_radius_m=FAR)
    t0 = time.monotonic()
    rc, res = fly(m, capsys)
    assert time.monotonic() - t0 < 15.0  # the reset's limit: 10 slots of vehicle time (2.5 s wall here)
    assert rc == 2 and "did not reset within" in res["error"]
    assert "hold" in k.names() and fake.state.mode == "HOLD"
    assert m.policy.resets == 2 and not m.history  # no slot was flown


def test_an_operator_stop_during_a_hanging_reset_holds_at_once(missions, capsys):
    k = Knobs(rate=2.0)  # (the reset's limit: 10 s of wall time here, far beyond the stop)
    m, fake = missions(k, policy=f"{POLICIES}:SigtermInSecondReset", start="takeoff", max_mission_s=10.0,
                       search_radius_m=FAR)
    t0 = time.monotonic()
    rc, res = fly(m, capsys)
    assert time.monotonic() - t0 < 8.0
    assert rc == 0 and "SIGTERM" in res["reason"]
    assert "hold" in k.names() and fake.state.mode == "HOLD"


def test_a_climb_that_does_not_end_holds_with_a_reason(missions, capsys):
    """The vehicle cannot climb (an altitude fence, a weak vehicle): the companion had waited in
    offboard for ever, with no budget or battery check."""
    k = Knobs(rate=40.0, start_pos_ned_m=(0.0, 0.0, -20.0), vertical_gain=0.0)
    m, fake = missions(k, policy=EAST, start="takeoff", max_mission_s=10.0, search_radius_m=FAR)
    t0 = time.monotonic()
    rc, res = fly(m, capsys)
    # the limit: 2 x 280 m / 5 m/s + 60 s = 172 s of vehicle time, 4.3 s of wall at 40 x
    assert time.monotonic() - t0 < 20.0
    assert rc == 2 and "climb to the search altitude did not end in time" in res["error"]
    assert "(20 m, the search altitude 300 m)" in res["error"]
    assert "hold" in k.names() and fake.state.mode == "HOLD" and not m.history


def test_a_battery_under_the_reserve_during_the_climb_returns(missions, capsys):
    k = Knobs(rate=8.0, start_pos_ned_m=(0.0, 0.0, -20.0), vertical_gain=0.0)
    m, fake = missions(k, policy=EAST, start="takeoff", max_mission_s=10.0, search_radius_m=FAR)
    fake.state.battery_fraction = 0.10
    rc, res = fly(m, capsys)
    assert "rtl" in k.names() and "during the climb" in res["reason"] and not m.history


def test_a_search_that_would_start_outside_the_geofence_is_not_started(missions, capsys):
    """A handover 5 km east of a 1.5 km fence: the fence clip's 'back inside' would have flown
    the drone there at cruise speed, a transit nobody asked for."""
    k = Knobs(rate=8.0, start_pos_ned_m=(0.0, 5000.0, -300.0))
    m, fake = missions(k, policy=EAST, start="takeoff", search_radius_m=1500.0, max_mission_s=10.0)
    rc, res = fly(m, capsys)
    assert rc == 2 and "outside the geofence" in res["error"] and not m.history
    assert "hold" in k.names()
    moving = [v for _, v, mode in k.setpoints if mode == "OFFBOARD" and math.hypot(v[0], v[1]) > 0.0]
    assert not moving


def test_a_vehicle_already_in_offboard_is_no_handover(missions, capsys):
    """The pilot's switch, not a state: a companion (re)started while the vehicle is in offboard
    neither streams into it nor takes it until the pilot has left offboard and chosen it again."""
    k = Knobs(rate=8.0, mode0="OFFBOARD", armed=True, in_air=True)
    m, fake = missions(k, policy=EAST, start="handover", handover_confirm="offboard", max_mission_s=6.0,
                       search_radius_m=FAR)

    async def pilot() -> int:
        run = asyncio.ensure_future(m.run())
        await asyncio.sleep(1.5)
        assert not k.setpoints and not m.sup.commanding  # nothing streamed into another's offboard
        fake._set_mode("POSCTL")  # the pilot leaves offboard ...
        await asyncio.sleep(0.5)
        n_before = len(k.setpoints)
        assert n_before > 0 and not m.sup.commanding  # ... zero setpoints stream for the switch
        assert all(v == (0.0, 0.0, 0.0) for _, v, _ in k.setpoints)  # (zero: the switch flies nothing)
        fake._set_mode("OFFBOARD")  # ... and selects it again: now it is a handover
        return await asyncio.wait_for(run, 30.0)

    rc = asyncio.run(pilot())
    out = capsys.readouterr().out
    res = json.loads([ln for ln in out.splitlines() if ln.startswith("{")][-1])
    assert rc == 0 and res["slots"] > 0 and m.history
    assert "start_offboard" not in k.names()  # the pilot's switch took offboard, the companion asked for none


def test_a_found_without_an_estimate_reports_no_radius(missions, capsys, tmp_path):
    """greedy, rl and meta give no estimate: their found had been reported with the found radius
    it aimed for (50 m) as its 95 % radius."""
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=f"{POLICIES}:FoundNoEstimate", max_mission_s=60.0, search_radius_m=FAR,
                       record=str(tmp_path / "rec"))
    rc, res = fly(m, capsys)
    assert rc == 0 and res["found"] and res["estimate"]["radius95_m"] is None
    texts = [c[1] for c in k.calls if c[0] == "status_text"]
    assert texts and texts[-1].startswith("PERSON FOUND") and texts[-1].endswith("r95 unknown")
    assert "no 95% radius" in (tmp_path / "rec" / "track.kml").read_text()


def test_a_position_that_is_not_finite_gives_zero_velocity():
    sup = Supervisor(SafetyParams(fence=Geofence((0.0, 0.0), 1000.0), speed_m_s=20.0, slot_s=2.0,
                                  max_mission_s=100.0, battery_reserve=0.25, lost_lora_slots=3,
                                  pattern_leg_m=80.0))
    sup.begin_offboard()
    sup.start(0.0, (0.0, 0.0))
    d = sup.on_policy((math.nan, math.nan), (20.0, 0.0), False, None, ground_speed_m_s=20.0)
    assert d.action is Action.VELOCITY and d.vel_en_m_s == (0.0, 0.0) and "not finite" in d.reason


@pytest.mark.parametrize("fields, kept", [
    ({"x": 1.0, "y": 2.0, "z": -300.0, "vx": 0.0, "vy": 0.0, "vz": 0.0}, True),
    ({"x": float("nan"), "y": 2.0, "z": -300.0, "vx": 0.0, "vy": 0.0, "vz": 0.0}, False),
    ({"x": 1.0, "y": 2.0, "z": -300.0, "vx": float("inf"), "vy": 0.0, "vz": 0.0}, False),
])
def test_a_local_position_that_is_not_finite_is_not_taken(fields, kept):
    from companion.vehicle import Vehicle

    class Msg:
        def __init__(self, f):
            self.fields_json = json.dumps({"time_boot_ms": 5000, **f})

    class Direct:
        async def subscribe_message(self, name):
            yield Msg(fields)

    v = Vehicle("udpin://127.0.0.1:14540")
    v.direct = Direct()
    asyncio.run(v._local_stream())
    assert (v.state.pos_ned_m == (1.0, 2.0, -300.0)) is kept
    if not kept:  # neither half of the sample: the velocity is the stop's base too
        assert v.state.pos_ned_m is None and v.state.vel_ned_m_s == (0.0, 0.0, 0.0)


@pytest.mark.parametrize("percent, fraction", [(55.0, 0.55), (-1.0, None), (float("nan"), None), (0.0, 0.0)])
def test_a_battery_the_autopilot_does_not_estimate_is_unknown_not_empty(percent, fraction):
    """MAVLink's battery_remaining is -1 where the autopilot does not estimate it: read as -1 %,
    it was under every reserve and the drone would have returned at once."""
    from companion.vehicle import Vehicle

    class Bat:
        remaining_percent = percent

    class Telemetry:
        async def subscribe_battery(self):
            yield Bat()

    v = Vehicle("udpin://127.0.0.1:14540")
    v.telemetry = Telemetry()
    asyncio.run(v._battery_stream())
    assert v.state.battery_fraction == fraction


def test_a_beacon_that_rebooted_is_heard_again_at_once():
    """The node's seq starts at 0 on every boot: the companion had taken (node, seq) keys it had
    seen among the last 256 as duplicates, and dropped the rebooted beacon's reports for as many
    slots as it had sent before (8.5 minutes at most). A duplicate is now the same key within
    DUPLICATE_WINDOW_S."""
    from companion.ingest import DUPLICATE_WINDOW_S, SerialIngest
    from sitl.wire import codec

    got = []
    ing = SerialIngest("/nonexistent", 9600, got.append)

    def frame(seq):
        return codec.encode_report(codec.Report(node_id=7, seq=seq, missed_beacon=False, gps_fix_valid=False,
                                                rssi_dbm=-100, snr_q=8, lat_e7=0, lon_e7=0, alt_mm=0, gps_time_ms=0))

    t = 1000.0
    for seq in range(120):  # 4 minutes of beacons, 2 s apart
        ing.feed(frame(seq), t)
        ing.feed(frame(seq), t + 0.3)  # the same report relayed twice: a duplicate
        t += 2.0
    assert len(got) == 120 and ing.counters.duplicates == 120
    for seq in range(120):  # the node rebooted: seq from 0 again
        ing.feed(frame(seq), t)
        t += 2.0
    assert len(got) == 240 and ing.counters.duplicates == 120
    assert DUPLICATE_WINDOW_S < 2.0 * 120  # (far shorter than the history that had hidden them)


def test_a_handover_confirmed_after_the_pilot_landed_is_refused(missions, capsys, tmp_path):
    """The operator's confirmation (here the flag file) came after the pilot had landed: the
    companion had asked for offboard on a landed vehicle."""
    import threading

    flag = tmp_path / "handover"
    k = Knobs(rate=8.0, armed=True, in_air=True)
    m, fake = missions(k, policy=EAST, start="handover", handover_confirm=str(flag), search_radius_m=FAR)

    def land_then_confirm():
        fake.state.in_air = False  # the pilot landed meanwhile
        time.sleep(0.3)
        flag.touch()

    timer = threading.Timer(1.0, land_then_confirm)
    timer.start()
    try:
        rc, res = fly(m, capsys)
    finally:
        timer.cancel()
    assert rc == 2 and "no longer armed and in the air" in res["error"]
    assert "start_offboard" not in k.names() and not k.setpoints
