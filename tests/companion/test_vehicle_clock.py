"""The companion's estimate of the vehicle clock, which stamps the LoRa reports: telemetry samples
arrive some delay after the vehicle sent them, and a stall of their delivery must not make a report
that arrives on the serial port meanwhile look older than it is."""

from __future__ import annotations

import numpy as np
import pytest

from companion.vehicle import CLOCK_EXTRAPOLATE_WALL_S, VehicleState

RATE = 12.0  # the SITL's speed factor in the e2e missions
PERIOD_S = 0.1  # LOCAL_POSITION_NED at 10 Hz of vehicle time


def feed(state: VehicleState, vehicle_times, delays_wall_s) -> None:
    """Samples sent at vehicle time v (wall v / RATE) and received delays_wall_s later."""
    for v, d in zip(vehicle_times, delays_wall_s, strict=True):
        state.t_boot_s = v
        state.clock_samples.append((v / RATE + d, v))


def test_a_stalled_telemetry_does_not_make_a_report_look_old():
    state = VehicleState()
    times = np.arange(0.0, 20.0, PERIOD_S)
    rng = np.random.default_rng(1)
    feed(state, times, rng.uniform(0.001, 0.01, times.size))
    # the telemetry stalls; 83 ms of wall later a report arrives on the serial port
    wall = times[-1] / RATE + 0.083
    truth = wall * RATE
    assert truth - state.t_boot_s == pytest.approx(0.996)  # the latest sample: a second old
    assert state.clock_at(wall) == pytest.approx(truth, abs=0.05)
    assert state.clock_at(wall) <= truth + 1e-9


def test_delayed_samples_give_a_clock_behind_the_vehicle_never_ahead():
    state = VehicleState()
    times = np.arange(0.0, 20.0, PERIOD_S)
    rng = np.random.default_rng(2)
    delays = rng.exponential(0.01, times.size)
    delays[-8:] += 0.06  # the latest samples came in a burst, late
    feed(state, times, delays)
    for wall in times[-30:] / RATE + 0.002:
        est = state.clock_at(wall)
        assert wall * RATE - 0.1 <= est <= wall * RATE + 0.01
    assert state.clock_rate() == pytest.approx(RATE, rel=1e-3)  # the late burst does not tilt it


def test_the_clock_is_the_latest_sample_until_the_rate_is_measured():
    state = VehicleState()
    assert state.clock_at(5.0) is None
    feed(state, [3.0, 3.1], [0.0, 0.0])  # 8 ms of wall: too short to measure a rate
    assert state.clock_at(5.0) == 3.1


def test_the_clock_is_not_carried_on_far_past_the_latest_sample():
    state = VehicleState()
    times = np.arange(0.0, 20.0, PERIOD_S)
    feed(state, times, np.zeros(times.size))
    far = times[-1] / RATE + 10.0  # the telemetry has been silent for 10 s of wall
    assert state.clock_at(far) == pytest.approx(times[-1] + RATE * CLOCK_EXTRAPOLATE_WALL_S)


def test_the_watchdogs_clock_goes_on_when_the_clock_stops_while_the_link_lives():
    """The deadlines' clock: the latest sample while samples come; carried on at the rate once
    heartbeats show the link outlived the clock (its stream ended, or it jumped back); left to the
    heartbeat watch when the heartbeats stopped with it (a lost link)."""
    state = VehicleState()
    times = np.arange(0.0, 20.0, PERIOD_S)
    for v in times:
        state.add_clock_sample(v / RATE, v)
    w_last = times[-1] / RATE
    state.last_heartbeat_wall_s = w_last
    assert state.deadline_clock(w_last + 0.05) == times[-1]
    assert state.deadline_clock(w_last + 5.0) == times[-1]  # the link fell silent with the clock
    state.last_heartbeat_wall_s = w_last + 2.0  # heartbeats go on, the clock does not
    assert state.deadline_clock(w_last + 2.5) == pytest.approx(times[-1] + 2.5 * RATE, rel=1e-3)
    # the clock jumps back a minute: the deadlines go on from where it was
    state.add_clock_sample(w_last + 2.6, times[-1] - 60.0)
    state.last_heartbeat_wall_s = w_last + 3.0
    assert state.deadline_clock(w_last + 3.0) == pytest.approx(times[-1] + 3.0 * RATE, rel=1e-3)
    assert state.t_boot_s == times[-1] - 60.0
