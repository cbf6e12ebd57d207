"""Physics of the point-mass multicopter: no MAVLink, no clocks."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.world.kinematics import MulticopterParams, MulticopterState, power_w, step

DT_S = 0.05


def fly(state, sp, seconds, params, dt_s=DT_S, **kw):
    for _ in range(int(round(seconds / dt_s))):
        state = step(state, sp, dt_s, params, **kw)
    return state


def test_20_m_s_setpoint_covers_40_m_per_2_s_slot_after_transient():
    p = MulticopterParams()
    s = MulticopterState.at([0.0, 0.0], p, alt_m=300.0)
    s = fly(s, [0.0, 20.0], 10.0, p)  # transient: 20 m/s at 5 m/s^2 is 4 s plus the lag
    for _ in range(5):
        north0 = s.pos_enu_m[0, 1]
        s = fly(s, [0.0, 20.0], 2.0, p)
        assert s.pos_enu_m[0, 1] - north0 == pytest.approx(40.0, abs=0.05)
    assert s.pos_enu_m[0, 0] == pytest.approx(0.0, abs=1e-9)
    assert s.vel_enu_m_s[0, 1] == pytest.approx(20.0, abs=1e-3)


def test_transient_respects_the_acceleration_limit_and_speed_limit():
    p = MulticopterParams(accel_xy_m_s2=3.0, max_speed_xy_m_s=12.0)
    s = MulticopterState.at([0.0, 0.0], p, alt_m=50.0)
    s1 = step(s, [30.0, 0.0], DT_S, p)
    assert s1.vel_enu_m_s[0, 0] == pytest.approx(3.0 * DT_S)
    s = fly(s, [30.0, 40.0], 20.0, p)
    assert np.linalg.norm(s.vel_enu_m_s[0, :2]) == pytest.approx(12.0, abs=1e-3)
    # the direction of a limited setpoint is kept (3:4)
    assert s.vel_enu_m_s[0, 1] / s.vel_enu_m_s[0, 0] == pytest.approx(4.0 / 3.0, rel=1e-4)


def test_altitude_held_in_forward_flight_and_climb_limited():
    p = MulticopterParams()
    s = MulticopterState.at([0.0, 0.0], p, alt_m=300.0)
    s = fly(s, [20.0, 0.0], 60.0, p, alt_sp_m=300.0)
    assert s.alt_m[0] == pytest.approx(300.0, abs=1e-6)
    ground = MulticopterState.at([0.0, 0.0], p)
    climbed = fly(ground, [0.0, 0.0], 10.0, p, alt_sp_m=300.0)
    assert climbed.alt_m[0] < p.max_climb_m_s * 10.0 + 1e-6
    assert climbed.alt_m[0] > 0.8 * p.max_climb_m_s * 10.0
    assert climbed.vel_enu_m_s[0, 2] == pytest.approx(p.max_climb_m_s, abs=1e-6)
    reached = fly(climbed, [0.0, 0.0], 120.0, p, alt_sp_m=300.0)
    assert reached.alt_m[0] == pytest.approx(300.0, abs=0.01)


def test_descent_stops_on_the_ground_and_grounded_vehicle_does_not_slide():
    p = MulticopterParams()
    s = MulticopterState.at([5.0, 5.0], p, alt_m=10.0)
    s = fly(s, [0.0, 0.0, -10.0], 10.0, p)
    assert s.alt_m[0] == 0.0
    assert s.vel_enu_m_s[0, 2] == 0.0
    s2 = fly(s, [10.0, 0.0, -1.0], 2.0, p)
    np.testing.assert_allclose(s2.pos_enu_m[0], [5.0, 5.0, 0.0])


def test_battery_empties_in_20_min_at_cruise():
    p = MulticopterParams()
    s = MulticopterState.at([0.0, 0.0], p, alt_m=300.0)
    s = fly(s, [0.0, 20.0], 10.0, p, alt_sp_m=300.0)
    t_s = 10.0
    while s.battery_fraction[0] > 0.0 and t_s < 2000.0:
        s = fly(s, [0.0, 20.0], 10.0, p, dt_s=0.25, alt_sp_m=300.0)
        t_s += 10.0
    assert t_s == pytest.approx(1200.0, abs=20.0)
    # hover draws less than cruise: hovering lasts longer
    assert p.hover_power_w < p.cruise_power_w
    hover = fly(MulticopterState.at([0.0, 0.0], p, alt_m=300.0), [0.0, 0.0], 600.0, p, dt_s=0.25)
    assert hover.battery_fraction[0] == pytest.approx(1.0 - 600.0 * p.hover_power_w / p.battery_capacity_j)


def test_vectorised_step_equals_per_vehicle_steps():
    p = MulticopterParams(gust_sigma_m_s=2.0)
    rng_init = np.random.default_rng(3)
    pos = np.column_stack([rng_init.uniform(-500, 500, (6, 2)), rng_init.uniform(0, 300, 6)])
    sp = rng_init.uniform(-25, 25, (6, 3))
    alt_sp = np.array([300.0, np.nan, 100.0, 0.0, np.nan, 50.0])
    wind = rng_init.uniform(-5, 5, (6, 2))
    batch = MulticopterState.at(pos, p)
    singles = [MulticopterState.at(pos[i], p) for i in range(6)]
    for _ in range(40):
        batch = step(batch, sp, DT_S, p, wind_enu_m_s=wind, alt_sp_m=alt_sp)
        singles = [step(singles[i], sp[i], DT_S, p, wind_enu_m_s=wind[i], alt_sp_m=alt_sp[i])
                   for i in range(6)]
    for i in range(6):
        np.testing.assert_allclose(batch.pos_enu_m[i], singles[i].pos_enu_m[0], rtol=1e-12, atol=1e-9)
        np.testing.assert_allclose(batch.vel_enu_m_s[i], singles[i].vel_enu_m_s[0], rtol=1e-12, atol=1e-9)
        assert batch.battery_j[i] == pytest.approx(singles[i].battery_j[0], rel=1e-12)
    np.testing.assert_allclose(batch.select([2]).pos_enu_m, singles[2].pos_enu_m)


def test_constant_wind_costs_energy_but_gusts_push_the_vehicle():
    p = MulticopterParams(gust_sigma_m_s=3.0)
    still = fly(MulticopterState.at([0.0, 0.0], p, alt_m=100.0), [0.0, 0.0], 60.0, p)
    windy = fly(MulticopterState.at([0.0, 0.0], p, alt_m=100.0), [0.0, 0.0], 60.0, p,
                wind_enu_m_s=[10.0, 0.0])
    np.testing.assert_allclose(windy.pos_enu_m, still.pos_enu_m)
    assert windy.battery_j[0] < still.battery_j[0]
    rng = np.random.default_rng(0)
    gusty = fly(MulticopterState.at(np.zeros((64, 2)), p, alt_m=100.0), [0.0, 0.0], 60.0, p, rng=rng)
    drift_m = np.linalg.norm(gusty.pos_enu_m[:, :2], axis=1)
    assert drift_m.mean() > 0.5
    assert drift_m.max() < 100.0
    assert gusty.gust_enu_m_s.std() == pytest.approx(3.0, rel=0.35)


def test_unpowered_vehicles_neither_move_nor_drain():
    p = MulticopterParams()
    s = MulticopterState.at(np.zeros((2, 2)), p)
    s = fly(s, [0.0, 0.0, 3.0], 2.0, p, powered=np.array([True, False]))
    assert s.alt_m[0] > 1.0 and s.alt_m[1] == 0.0
    assert s.battery_j[1] == p.battery_capacity_j and s.battery_j[0] < p.battery_capacity_j


def test_power_grows_with_airspeed_and_climb():
    p = MulticopterParams()
    v = np.array([[0.0, 0.0, 0.0], [20.0, 0.0, 0.0], [0.0, 0.0, 2.0]])
    w = power_w(v, np.zeros((3, 2)), p)
    assert w[0] == pytest.approx(p.hover_power_w)
    assert w[1] == pytest.approx(p.cruise_power_w)
    assert w[2] > w[0]


def test_bad_inputs_raise_with_the_name():
    with pytest.raises(ValueError, match="tau_xy_s"):
        MulticopterParams(tau_xy_s=0.0)
    p = MulticopterParams()
    with pytest.raises(ValueError, match="vel_sp_enu_m_s"):
        step(MulticopterState.at(np.zeros((3, 2)), p), np.zeros((2, 2)), DT_S, p)
    with pytest.raises(ValueError, match="dt_s"):
        step(MulticopterState.at([0.0, 0.0], p), [0.0, 0.0], 0.0, p)
