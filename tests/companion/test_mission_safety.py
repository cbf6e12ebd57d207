"""The mission loop's safety on a fake vehicle (``companion_testlib``): the safe state after a
refused return or Hold, the mission's own tasks failing, operator stops during the startup, a
policy that cannot start, the found report, and late decisions in the record and its replay.

The real Mission, Supervisor, PolicyWorker and SerialIngest run; only MAVSDK is replaced."""

from __future__ import annotations

import asyncio
import os
import signal
import sys
import threading

import pytest
from companion_testlib import POLICIES, Knobs, fly, record_lines
from mavsdk.asyncio.plugins.action import ActionError, ActionResult
from mavsdk.asyncio.plugins.offboard import OffboardError, OffboardResult

from companion.config import CompanionConfig, ConfigError
from companion.mission import Mission
from companion.replay import replay
from companion.safety import Phase
from companion.vehicle import Vehicle, VehicleError

EAST = f"{POLICIES}:AlwaysEast"
FAR = 50000.0  # a search radius the east-bound policy does not reach in these short flights


# -- 1: a refused return to launch ----------------------------------------------------------------
def test_a_refused_return_to_launch_ends_in_hold_with_a_hover_setpoint(missions, capsys):
    k = Knobs(rtl_raises=VehicleError("return to launch: no answer within 5.0 s"))
    m, fake = missions(k, policy=EAST, max_mission_s=6.0, search_radius_m=FAR)
    rc, res = fly(m, capsys)
    names = k.names()
    assert "rtl" in names and "hold" in names[names.index("rtl"):]  # Hold asked for after the refusal
    rtl = next(c for c in k.calls if c[0] == "rtl")
    assert rtl[2] == (0.0, 0.0, 0.0)  # what MAVSDK resends meanwhile is a hover, not the cruise east
    assert fake.state.mode == "HOLD" and not fake.resending
    assert rc == 2 and "return to launch" in res["error"] and "Hold" in res["error"]
    assert res["slots"] >= 1  # the slots flown, also when the loop did not end normally


def test_an_accepted_return_is_not_overridden_by_the_safe_state(missions, capsys):
    # the mode stream shows RETURN_TO_LAUNCH only some time after the autopilot accepted it
    k = Knobs(mode_lag_wall_s=0.5)
    m, fake = missions(k, policy=EAST, max_mission_s=6.0, search_radius_m=FAR)
    rc, res = fly(m, capsys)
    rtl = next(c for c in k.calls if c[0] == "rtl")
    assert rtl[2] == (0.0, 0.0, 0.0)
    assert "hold" not in k.names() and fake.state.mode == "RETURN_TO_LAUNCH"
    assert rc == 0 and res["error"] is None and "budget" in res["reason"]


# -- 2: the mission's own tasks failing -----------------------------------------------------------
def test_a_refused_setpoint_neither_crashes_nor_ends_the_mission(missions, capsys):
    # what a dropped serial MAVLink link gives: every setpoint refused from t = 108 s on
    k = Knobs(velocity_raises_after_t_s=108.0,
              velocity_exc=OffboardError(OffboardResult.CONNECTION_ERROR, "set_velocity_ned()"))
    m, fake = missions(k, policy=EAST, max_mission_s=10.0, search_radius_m=FAR)
    rc, res = fly(m, capsys)  # no ExceptionGroup out of run()
    assert rc == 0 and res["error"] is None and "budget" in res["reason"]
    assert fake.state.mode == "RETURN_TO_LAUNCH"


def test_a_hold_the_watchdog_does_not_get_is_asked_for_again(missions, capsys):
    k = Knobs(hold_raises=VehicleError("hold: no answer within 5.0 s"), hold_failures=1)
    m, fake = missions(k, policy=f"{POLICIES}:StallAt", max_mission_s=60.0)
    rc, res = fly(m, capsys)
    assert k.names().count("hold") == 2 and fake.state.mode == "HOLD"
    assert rc == 1 and res["error"] is None and res["reason"].startswith("watchdog")
    assert any("Hold not taken" in e for e in res["events"])  # the refusal is reported, not dropped


def test_a_hold_that_never_comes_is_retried_then_reported(missions, capsys):
    k = Knobs(hold_raises=VehicleError("hold: no answer within 5.0 s"))
    m, fake = missions(k, policy=f"{POLICIES}:StallAt", max_mission_s=60.0)
    rc, res = fly(m, capsys)
    from companion.ending import HOLD_ATTEMPTS

    assert k.names().count("hold") == 1 + HOLD_ATTEMPTS  # the watchdog's, then the safe state's
    assert rc == 2 and "did not take Hold" in res["error"]
    assert fake.vel_cmd == (0.0, 0.0, 0.0)  # what MAVSDK goes on resending is a hover


def test_a_task_that_fails_ends_the_search_in_hold_and_is_the_error(missions, capsys):
    m, fake = missions(Knobs(), policy=EAST, max_mission_s=60.0, search_radius_m=FAR)

    async def broken_link_watch():  # fails once the search is under way
        while m.sup.phase is not Phase.SEARCH:
            await asyncio.sleep(0.02)
        raise KeyError("link watch bug")

    m._link_watch = broken_link_watch
    rc, res = fly(m, capsys)
    assert rc == 2 and "link watch" in res["error"] and "KeyError" in res["error"]
    assert fake.state.mode == "HOLD" and "hold" in fake.k.names() and "rtl" not in fake.k.names()


def test_the_vehicle_layer_turns_mavsdk_refusals_into_vehicle_errors():
    class Refuses:
        async def set_velocity_ned(self, setpoint):
            raise OffboardError(OffboardResult.CONNECTION_ERROR, "set_velocity_ned()")

        async def stop(self):
            raise OffboardError(OffboardResult.COMMAND_DENIED, "stop()")

        async def hold(self):
            raise ActionError(ActionResult.COMMAND_DENIED, "hold()")

        async def return_to_launch(self):
            raise ActionError(ActionResult.COMMAND_DENIED, "return_to_launch()")

    v = Vehicle("udpin://127.0.0.1:1")
    v.offboard = v.action = Refuses()
    for call in (lambda: v.set_velocity((1.0, 0.0, 0.0)), v.hold, v.return_to_launch):
        with pytest.raises(VehicleError, match="refused"):
            asyncio.run(call())


# -- 3: operator stops during the startup ---------------------------------------------------------
def test_sigterm_while_waiting_for_the_handover_is_an_orderly_end(missions, capsys):
    k = Knobs(armed=False, in_air=False, stop_at_t_s=104.0)  # the pilot has not flown up yet
    m, _ = missions(k, start="handover", handover_confirm="offboard")
    rc, res = fly(m, capsys)
    assert rc == 0 and res["error"] is None and "SIGTERM" in res["reason"]
    assert not {"arm_and_takeoff", "start_offboard", "hold"} & set(k.names())


def test_ctrl_c_at_the_handover_prompt_never_takes_the_vehicle(missions, capsys, monkeypatch):
    r, w = os.pipe()
    monkeypatch.setattr(sys, "stdin", os.fdopen(r))
    # Ctrl-C once the prompt waits (the vehicle is airborne: the prompt comes at once); Enter only
    # much later, so that a companion that waits for it ends (having taken offboard) instead of hanging
    k = Knobs(armed=True, in_air=True, stop_at_t_s=104.0, stop_signal=signal.SIGINT)
    m, _ = missions(k, start="handover", handover_confirm="key")
    enter = threading.Timer(10.0, os.write, (w, b"\n"))
    enter.start()
    try:
        rc, res = fly(m, capsys)
    finally:
        enter.cancel()
        os.close(w)  # the prompt's reader ends (EOF)
    assert rc == 0 and res["error"] is None and "SIGINT" in res["reason"]
    assert "start_offboard" not in k.names() and "hold" not in k.names()


def test_sigterm_during_the_takeoff_holds_and_never_enters_offboard(missions, capsys):
    k = Knobs(armed=False, in_air=False, start_pos_ned_m=(0.0, 0.0, 0.0), takeoff_s=8.0, stop_on_takeoff=True)
    m, _ = missions(k, start="takeoff", altitude_m=20.0)
    rc, res = fly(m, capsys)
    assert rc == 0 and res["error"] is None and "SIGTERM" in res["reason"]
    names = k.names()
    assert "start_offboard" not in names and "hold" in names[names.index("arm_and_takeoff"):]


# -- 4: a policy that cannot fly here ----------------------------------------------------------------
def test_a_policy_that_needs_the_truth_is_refused_before_anything_flies(missions):
    with pytest.raises(ConfigError, match="key 'policy'"):
        missions(Knobs(), policy="oracle")  # (the config bypassed validation: the mission checks too)


def test_a_policy_that_cannot_reset_stops_the_companion_on_the_ground(missions, capsys, tmp_path):
    rec = tmp_path / "rec"
    k = Knobs(armed=False, in_air=False, start_pos_ned_m=(0.0, 0.0, 0.0))
    m, _ = missions(k, policy=f"{POLICIES}:ResetRaises", start="takeoff", record=str(rec))
    rc, res = fly(m, capsys)
    assert rc == 2 and "no map for this area" in res["error"]
    assert not {"arm_and_takeoff", "start_offboard", "hold"} & set(k.names())
    # 10: the record still starts with its header, and says what was to be flown
    lines = record_lines(rec)
    assert lines[0]["type"] == "header" and lines[0]["policy"].endswith(":ResetRaises")
    assert lines[0]["config"]["start"] == "takeoff" and lines[0]["search_started"] is False
    assert lines[-1]["type"] == "end" and "no map" in lines[-1]["error"]
    with pytest.raises(ValueError, match="before the search began"):
        replay(str(rec))


def test_the_policy_is_reset_before_arming_and_again_at_the_search_start(missions, capsys, tmp_path):
    rec = tmp_path / "rec"
    # on the ground at east 10, north 20; the takeoff carries it 30 m east, 40 m north
    k = Knobs(armed=False, in_air=False, start_pos_ned_m=(20.0, 10.0, 0.0), takeoff_drift_en_m=(30.0, 40.0))
    m, _ = missions(k, policy=f"{POLICIES}:RecordsResets", start="takeoff", altitude_m=20.0, max_mission_s=4.0,
                    search_radius_m=FAR, record=str(rec))
    rc, res = fly(m, capsys)
    assert rc == 0, res
    first, last = m.policy.starts
    assert first == (10.0, 20.0)  # where it stood before arming
    assert last == pytest.approx((40.0, 60.0), abs=1.0)  # where the search starts: the context replay uses
    header = record_lines(rec)[0]
    assert header["type"] == "header" and header["search_started"] is True
    assert header["context"]["start_enu_m"] == list(last) and header["t0_s"] is not None


# -- 5: the found report ----------------------------------------------------------------------------
def test_an_error_that_mentions_found_is_not_a_found(missions):
    m, _ = missions()
    m.sup.phase = Phase.SEARCH
    m.sup.fail("policy bayes failed on slot 12: RuntimeError('no cell found with finite likelihood')")
    m.estimate = {"east_m": 1.0, "north_m": 2.0, "radius95_m": 30.0, "lat_deg": 47.0, "lon_deg": 8.0}
    assert m.result(m.sup.end_reason)["found"] is False

    async def body_end():  # nor is PERSON FOUND sent to the ground station
        m._startup = _nothing
        await m._body()

    asyncio.run(body_end())
    assert "status_text" not in m.vehicle.k.names()


async def _nothing() -> None:
    return None


def test_a_found_search_reports_found_and_tells_the_ground_station(missions, capsys):
    m, fake = missions(Knobs(), policy="oracle", simulation=True, truth_en_m=(60.0, 0.0), search_radius_m=FAR,
                       max_mission_s=60.0)
    rc, res = fly(m, capsys)
    assert rc == 0 and res["found"] is True and res["error"] is None
    assert any(c[0] == "status_text" and c[1].startswith("PERSON FOUND") for c in fake.k.calls)


# -- 8: a late decision flown in the next slot -------------------------------------------------------
def test_a_late_decision_carried_into_the_next_slot_replays_the_same(missions, capsys, tmp_path):
    rec = tmp_path / "rec"
    m, _ = missions(Knobs(), policy=f"{POLICIES}:SlowOnceRandomWalk", max_mission_s=16.0, search_radius_m=FAR,
                    record=str(rec))
    # the third decision is held until the companion has stopped waiting for it (decide gave None)
    m.policy.release = threading.Event()
    decide = m.worker.decide

    async def decide_and_release(history, timeout_s):
        cmd = await decide(history, timeout_s)
        if cmd is None:
            m.policy.release.set()
        return cmd

    m.worker.decide = decide_and_release
    rc, res = fly(m, capsys)
    assert m.policy.release.is_set() and m.policy.calls > 3
    slots = [x for x in record_lines(rec) if x["type"] == "slot"]
    assert any(s["late"] for s in slots)
    # the i-th slot line's history holds i + 1 slots; a carried-over command was computed on fewer
    carried = [(i, s) for i, s in enumerate(slots) if s.get("carried_over")]
    assert carried and all(s["history_len"] <= i for i, s in carried)
    assert all(s["history_len"] == i + 1 for i, s in enumerate(slots)
               if s["asked_policy"] and not s["late"] and not s.get("carried_over"))
    out = replay(str(rec))
    assert out["mismatches"] == []
    assert out["checked"] == sum(1 for s in slots if s["asked_policy"] and not s["late"])


# -- the fence clip's horizon ------------------------------------------------------------------------
def test_the_fence_clip_covers_the_longest_a_setpoint_is_flown(missions):
    m, _ = missions(search_radius_m=1000.0)
    cfg = m.cfg
    # decided as a report opens the slot's window, flown to the next slot's boundary (no report
    # came), then on to the watchdog's zero when that decision is late
    hold_s = cfg.slot_s * (1.0 + 1.0 + cfg.watchdog_fraction)
    m.sup.begin_offboard()
    m.sup.start(0.0, (0.0, 0.0))
    r_lim = 1000.0 - cfg.speed_m_s * cfg.slot_s
    for east in (700.0, 850.0, 900.0, 950.0):
        d = m.sup.on_policy((east, 0.0), (cfg.speed_m_s, 0.0), False, None, ground_speed_m_s=cfg.speed_m_s)
        assert east + d.vel_en_m_s[0] * hold_s <= r_lim + 1e-6, east
    from companion.mission import longest_setpoint_hold_s

    assert longest_setpoint_hold_s(cfg.slot_s, cfg.watchdog_fraction) == pytest.approx(hold_s)


def test_a_mission_config_without_validation_still_gets_the_hold_horizon(tmp_path):
    m = Mission(CompanionConfig(lora=str(tmp_path / "none"), slot_s=3.0, watchdog_fraction=0.3))
    assert m.sup.p.horizon_s == pytest.approx(3.0 * 2.3)


# -- the review's edge cases: time, stops, takeovers, failsafes, the handover ------------------------
def _fly_guarded(mission, capsys, wall_s: float):
    """Fly, with a SIGTERM after ``wall_s`` wall seconds to end a mission that would fly on."""
    guard = threading.Timer(wall_s, os.kill, (os.getpid(), signal.SIGTERM))
    guard.start()
    try:
        return fly(mission, capsys)
    finally:
        guard.cancel()


def _first_zero_after(k: Knobs, t_s: float) -> float | None:
    return next((t for t, vel, _ in k.setpoints if t >= t_s and vel[:2] == (0.0, 0.0)), None)


@pytest.mark.parametrize("fault", [
    # LOCAL_POSITION_NED stops (its stream ended, the estimator stopped publishing) while the
    # heartbeats go on: the slot loop and the watchdog both ran on that clock, so no deadline ever
    # passed and the last cruise setpoint was flown on until someone stopped the companion
    {"clock_stall_after_t_s": 112.0},
    # the clock jumps back 60 s: the boundary the loop waits for and the watchdog's deadline were a
    # minute away, and the cruise setpoint was flown on meanwhile
    {"clock_jump_at_t_s": 112.0, "clock_jump_s": -60.0},
], ids=["stops", "jumps_back"])
def test_a_vehicle_clock_that_stops_or_jumps_back_while_the_link_lives_still_ends_in_hold(missions, capsys, fault):
    k = Knobs(**fault)
    m, fake = missions(k, policy=EAST, max_mission_s=600.0, search_radius_m=FAR)
    rc, res = _fly_guarded(m, capsys, 9.0)
    assert rc == 1 and res["reason"].startswith("watchdog"), res
    t_zero = _first_zero_after(k, 112.0)
    # within the clip's horizon (2.5 slots), and the wall time it takes to see the stall (0.5 s)
    assert t_zero is not None and t_zero - 112.0 <= 5.0 + 0.5 * k.rate + 0.5, t_zero
    assert fake.state.mode == "HOLD"


@pytest.mark.parametrize("ending", ["budget", "sigterm"])
def test_a_pilot_who_takes_over_as_the_companion_ends_is_left_alone(missions, capsys, ending):
    """The pilot flips the switch just as the companion's own return (budget) or Hold (SIGTERM) is
    on its way: the supervisor had ended, the mode change was ignored, and the return or the Hold
    was then sent over the pilot's Position mode."""
    k = Knobs(stop_at_t_s=130.0 if ending == "budget" else 110.0)  # (budget: the exit once released)
    m, fake = missions(k, policy=EAST, max_mission_s=6.0 if ending == "budget" else 600.0, search_radius_m=FAR)
    stop_streaming = m._stop_streaming

    async def the_pilot_takes_over_meanwhile():
        fake._set_mode("POSCTL")
        await stop_streaming()

    m._stop_streaming = the_pilot_takes_over_meanwhile
    rc, res = fly(m, capsys)
    i = k.calls.index(next(c for c in k.calls if c[:2] == ("mode", "POSCTL")))
    after = [c[0] for c in k.calls[i:]]
    assert "hold" not in after and "rtl" not in after, k.calls[i:]
    assert fake.state.mode == "POSCTL" and rc == 0 and res["error"] is None, res
    assert any("control released" in e for e in res["events"])


def test_the_companion_does_not_take_offboard_over_a_failsafe(missions, capsys):
    """The takeoff ends in a failsafe's return (or land): the companion streamed, asked for
    offboard (five times if refused) and took the vehicle from the failsafe."""
    k = Knobs(armed=False, in_air=False, start_pos_ned_m=(0.0, 0.0, 0.0), after_takeoff_mode="RETURN_TO_LAUNCH",
              stop_at_t_s=115.0)
    m, fake = missions(k, start="takeoff", altitude_m=20.0)
    rc, res = fly(m, capsys)
    assert "start_offboard" not in k.names() and "hold" not in k.names(), k.calls
    assert fake.state.mode == "RETURN_TO_LAUNCH"
    assert rc == 2 and "RETURN_TO_LAUNCH" in res["error"], res


def test_a_handover_flag_file_left_from_before_does_not_confirm(missions, capsys, tmp_path):
    """A flag file that exists when the companion starts (touched for an earlier flight, before a
    restart) confirmed the handover at once: only a touch after the start is a confirmation."""
    import time as time_mod

    flag = tmp_path / "handover"
    flag.touch()
    old = time_mod.time() - 600.0
    os.utime(flag, (old, old))
    k = Knobs(stop_at_t_s=125.0, armed=True, in_air=True)
    m, fake = missions(k, start="handover", handover_confirm=str(flag))

    def touch():
        k.calls.append(("touch", fake.t_s))
        flag.touch()

    toucher = threading.Timer(3.0, touch)
    toucher.start()
    try:
        rc, res = fly(m, capsys)
    finally:
        toucher.cancel()
    names = k.names()
    assert "touch" in names and "start_offboard" in names, k.calls
    assert names.index("start_offboard") > names.index("touch"), k.calls
    assert rc == 0 and res["error"] is None, res


def test_a_decision_that_comes_after_the_operator_stop_is_not_flown(missions, capsys):
    """SIGTERM while the policy works out a decision: that decision (north) was flown before the
    Hold."""
    k = Knobs()
    m, fake = missions(k, policy=f"{POLICIES}:StopSignalOnThird", max_mission_s=600.0, search_radius_m=FAR)
    rc, res = fly(m, capsys)
    assert rc == 0 and "SIGTERM" in res["reason"], res
    assert not any(vel[0] > 0.0 for _, vel, _ in k.setpoints), "the decision after the stop was flown"
    assert fake.state.mode == "HOLD"


def test_the_hold_fallback_is_not_sent_over_a_pilot_who_took_over():
    """``Vehicle.hold``: offboard stop failed (a slow link) and the pilot took over meanwhile; the
    fallback Hold (action.hold) went out over the pilot's mode."""
    sent = []
    v = Vehicle("udpin://127.0.0.1:1")

    class Offboard:
        async def stop(self):
            v.state.mode = "POSCTL"  # the pilot's switch, while the request waits for its answer
            raise OffboardError(OffboardResult.TIMEOUT, "stop()")

    class Action:
        async def hold(self):
            sent.append("hold")

    v.offboard, v.action = Offboard(), Action()
    v.state.mode = "OFFBOARD"
    asyncio.run(v.hold(still_ours=lambda: v.state.mode == "OFFBOARD"))
    assert sent == []
    v.state.mode = "OFFBOARD"
    Offboard.stop = lambda self: _raise(OffboardError(OffboardResult.TIMEOUT, "stop()"))
    asyncio.run(v.hold(still_ours=lambda: v.state.mode == "OFFBOARD"))
    assert sent == ["hold"]  # still ours: the fallback goes out


async def _raise(exc: BaseException) -> None:
    raise exc
