"""A takeoff start is for a vehicle on the ground: over a pilot's flight it is refused before
anything is sent (the thirty-fifth round; before it the companion armed and sent a takeoff,
which PX4 takes in the air, with nobody asked)."""

from __future__ import annotations

from companion_testlib import POLICIES, Knobs, fly

EAST = f"{POLICIES}:AlwaysEast"


def test_a_takeoff_start_over_a_flying_vehicle_is_refused_and_sends_nothing(missions, capsys):
    k = Knobs(rate=8.0, armed=True, in_air=True, mode0="POSCTL")
    m, fake = missions(k, policy=EAST, start="takeoff", max_mission_s=10.0)
    rc, res = fly(m, capsys)
    assert rc == 2 and "already in the air" in res["error"] and "--wait-for-handover" in res["error"]
    names = k.names()
    assert "arm_and_takeoff" not in names and "start_offboard" not in names and "hold" not in names
    assert not k.setpoints and fake.state.mode == "POSCTL" and not m.history


def test_a_takeoff_start_without_a_landed_state_is_refused(missions, capsys):
    k = Knobs(rate=8.0, landed_state_known=False)
    m, fake = missions(k, policy=EAST, start="takeoff", max_mission_s=10.0)
    rc, res = fly(m, capsys)
    assert rc == 2 and "did not report whether it is in the air" in res["error"]
    assert "arm_and_takeoff" not in k.names() and not k.setpoints


def test_a_takeoff_start_on_the_ground_takes_off(missions, capsys):
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=EAST, start="takeoff", max_mission_s=6.0, search_radius_m=50000.0)
    rc, res = fly(m, capsys)
    assert rc == 0 and "arm_and_takeoff" in k.names() and res["slots"] > 0


def test_a_policy_that_reads_the_height_map_is_warned_of_its_absence(missions, capsys, caplog):
    """The docs review's by-hand canyon flight: bayes with no --terrain flew the canyon as flat
    ground, passed 12 m from the person and could not declare a find; nothing had said why."""
    k = Knobs(rate=8.0)
    m, fake = missions(k, policy=f"{POLICIES}:EastWithMap", start="takeoff", max_mission_s=4.0,
                       search_radius_m=50000.0)
    rc, res = fly(m, capsys)
    assert rc == 0 and "has no height map (--terrain)" in caplog.text
    caplog.clear()
    k2 = Knobs(rate=8.0)
    m2, _ = missions(k2, policy=EAST, start="takeoff", max_mission_s=4.0, search_radius_m=50000.0)
    rc, res = fly(m2, capsys)
    assert rc == 0 and "no height map" not in caplog.text
