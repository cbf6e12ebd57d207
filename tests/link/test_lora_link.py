"""LoraLink: beacons through the channel and the gateway twins, read back with pyserial from a pty."""

from __future__ import annotations

import math

import numpy as np
import pytest

from sitl.link.lora_link import DroneState, LinkConfigError, LinkFaults, LoraLink
from sitl.wire import codec
from sitl.wire.codec import FrameDecoder, RelayedReport, Report
from sitl.wire.gateways import GpsFix, rssi_dbm_from_registers
from sitl.world.geodesy import enu_to_geodetic, geodetic_to_enu

HOME_LAT, HOME_LON = 31.588333, 50.026944


def drone_at(slot: int, east_m: float, north_m: float = 0.0, up_m: float = 300.0, slot_s: float = 2.0,
             gps_valid: bool = True) -> DroneState:
    lat = HOME_LAT + north_m / 111_320.0
    lon = HOME_LON + east_m / (111_320.0 * np.cos(np.radians(HOME_LAT)))
    return DroneState(slot * slot_s, (east_m, north_m, up_m), lat, lon, 300.0 + up_m, gps_valid)


def path(n: int, step_m: float = 200.0) -> list[DroneState]:
    return [drone_at(k, k * step_m) for k in range(n)]


def write_slot(port, out) -> None:
    for ev in out.events:
        port.write(ev.data)


def test_onboard_frames_on_pty_match_the_channel(pty_reader, fake_channel, frame_reader) -> None:
    port, reader = pty_reader
    ch = fake_channel(tx_enu_m=(0.0, 0.0, 0.0), range_m=2500.0)
    link = LoraLink(ch, np.random.default_rng(0), node_id=9, first_seq=65530)
    states = path(20)  # drone flies out to 3.8 km: the beacon is lost beyond 2.5 km
    outs = [link.step(k, s) for k, s in enumerate(states)]
    for out in outs:
        write_slot(port, out)
    frames = frame_reader(reader, len(outs))
    assert len(frames) == len(outs)
    for k, (frame, state) in enumerate(zip(frames, states, strict=True)):
        assert isinstance(frame, Report)
        ok, pkt_rssi, pkt_snr = ch.expected(state.enu_m)
        assert frame.node_id == 9 and frame.seq == (65530 + k) & 0xFFFF
        assert frame.missed_beacon == (not ok)
        if ok:
            assert frame.snr_q == pkt_snr
            assert frame.rssi_dbm == rssi_dbm_from_registers(pkt_rssi, pkt_snr)
        fix = GpsFix.from_geodetic(state.lat_deg, state.lon_deg, state.alt_m, 0.0)
        assert (frame.lat_e7, frame.lon_e7, frame.alt_mm) == (fix.lat_e7, fix.lon_e7, fix.alt_mm)
        assert frame.gps_fix_valid
    assert sum(f.missed_beacon for f in frames) == sum(not ch.expected(s.enu_m)[0] for s in states) > 0
    assert frames[1].gps_time_ms - frames[0].gps_time_ms == 2000


def test_real_channel_sample_agrees_with_the_frames_read_by_pyserial(pty_reader, frame_reader) -> None:
    from dataclasses import replace

    from sitl.world import Channel, load_scenario

    port, reader = pty_reader
    sc = load_scenario("plain")
    # a weak node (-20 dBm) so that the path crosses the demodulation floor: losses and SNR < 0
    ch = Channel(sc.build_terrain(), sc.person_en_m, replace(sc.radio, tx_power_dbm=-20.0),
                 altitude_m=sc.altitude_m, seed=3)
    states = [drone_at(k, 2000.0 + k * 80.0, 0.0) for k in range(60)]
    link = LoraLink(ch, np.random.default_rng(11))
    outs = [link.step(k, s) for k, s in enumerate(states)]
    twin_rng = np.random.default_rng(11)  # the link draws one channel sample per slot, nothing else
    for out in outs:
        write_slot(port, out)
    dec = FrameDecoder()
    frames = frame_reader(reader, len(outs), decoder=dec)
    assert len(frames) == len(outs) and dec.errors == 0
    received = negative_snr = 0
    for frame, state in zip(frames, states, strict=True):
        pkt = ch.sample(np.array([state.enu_m]), twin_rng)
        assert frame.missed_beacon == (not bool(pkt.received[0]))
        if pkt.received[0]:
            received += 1
            assert frame.snr_q == int(pkt.pkt_snr[0])
            assert frame.snr_db == pytest.approx(float(pkt.snr_db[0]))
            assert abs(frame.rssi_dbm - float(pkt.rssi_dbm[0])) <= 0.5
            negative_snr += frame.snr_q < 0
    assert 0 < received < len(states) and negative_snr > 0


def test_ground_mode_relays_and_loses_with_the_station_link(fake_channel) -> None:
    person = fake_channel(tx_enu_m=(0.0, 0.0, 0.0), range_m=10_000.0)
    station = fake_channel(tx_enu_m=(-500.0, 0.0, 3.0), range_m=2000.0)
    link = LoraLink(person, np.random.default_rng(1), mode="ground", station_channel=station)
    states = path(15)  # station link lost beyond 1.5 km east of home
    outs = [link.step(k, s) for k, s in enumerate(states)]
    frames = FrameDecoder().feed(b"".join(ev.data for o in outs for ev in o.events))
    expected_through = [station.expected(s.enu_m)[0] for s in states]
    assert [o.gl_received for o in outs] == expected_through
    assert len(frames) == sum(expected_through) > 0
    for frame, out in zip(frames, [o for o in outs if o.gl_received], strict=True):
        assert isinstance(frame, RelayedReport)
        assert frame.report.seq == out.seq and frame.gl_snr_q == out.gl_pkt_snr
        assert frame.gl_rssi_dbm == rssi_dbm_from_registers(out.gl_pkt_rssi, out.gl_pkt_snr)
        assert codec.encode_report(frame.report) == out.report
        assert out.events[0].t_s == pytest.approx(out.slot * 2.0 + 0.123904 + 0.246784)


def test_blackout_and_extra_loss(fake_channel) -> None:
    ch = fake_channel(range_m=1e9)
    faults = LinkFaults(blackout_slots=(3, 5))
    link = LoraLink(ch, np.random.default_rng(2), faults=faults)
    outs = [link.step(k, s) for k, s in enumerate(path(8, 10.0))]
    frames = FrameDecoder().feed(b"".join(ev.data for o in outs for ev in o.events))
    assert [f.missed_beacon for f in frames] == [False, False, False, True, True, True, False, False]
    assert [f.seq for f in frames] == list(range(8))
    missed_t = [o.events[0].t_s - o.slot * 2.0 for o in outs]
    assert missed_t[3] == pytest.approx(0.123904 + 1.0) and missed_t[0] == pytest.approx(0.123904)

    ground = LoraLink(ch, np.random.default_rng(2), mode="ground", station_channel=fake_channel(range_m=1e9),
                      faults=faults)
    g_outs = [ground.step(k, s) for k, s in enumerate(path(8, 10.0))]
    assert [bool(o.events) for o in g_outs] == [True, True, True, False, False, False, True, True]

    lossy = LoraLink(ch, np.random.default_rng(3), faults=LinkFaults(extra_loss_probability=1.0))
    outs = [lossy.step(k, s) for k, s in enumerate(path(4, 10.0))]
    assert all(not o.beacon_received for o in outs)
    assert all(o.report is None for o in outs)  # nothing heard yet: the FL sends no missed report


def flying_east(slot: int, speed_m_s: float = 20.0, slot_s: float = 2.0) -> DroneState:
    """The drone at slot ``slot``'s beacon, flying east at ``speed_m_s`` (positions from sitl's geodesy)."""
    t_s = slot * slot_s
    enu = (speed_m_s * t_s, 0.0, 300.0)
    lat, lon, alt = enu_to_geodetic(np.array(enu), HOME_LAT, HOME_LON, 0.0)
    return DroneState(t_s, enu, float(lat), float(lon), float(alt), vel_enu_m_s=(speed_m_s, 0.0, 0.0))


def test_missed_beacon_report_carries_the_position_at_its_gps_time(fake_channel) -> None:
    """At the missed-beacon deadline (beacon + 1.12 s) the FL's GPS says where the drone is then,
    not where it was at the beacon: ~22 m on at 20 m/s."""
    utc_t0_s = 36_000.0
    link = LoraLink(fake_channel(range_m=1e9), np.random.default_rng(0), utc_time_of_day_at_t0_s=utc_t0_s,
                    faults=LinkFaults(blackout_slots=(2, 3)))
    states = [flying_east(k) for k in range(5)]
    outs = [link.step(k, s) for k, s in enumerate(states)]
    reports = [codec.decode_frame(o.report) for o in outs]
    assert [r.missed_beacon for r in reports] == [False, False, True, True, False]
    for r, state in zip(reports, states, strict=True):
        t_fix_s = r.gps_time_ms / 1000.0 - utc_t0_s
        east, north, up = geodetic_to_enu(r.lat_e7 * 1e-7, r.lon_e7 * 1e-7, r.alt_mm * 1e-3, HOME_LAT, HOME_LON)
        assert math.hypot(east - 20.0 * t_fix_s, north) < 1.0, (r.missed_beacon, t_fix_s, east, north)
        assert abs(up - 300.0) < 0.1
        if r.missed_beacon:
            assert t_fix_s - state.t_s == pytest.approx(0.123904 + 1.0, abs=0.01)
            assert east - state.enu_m[0] > 20.0  # not the beacon-time position
        else:
            assert t_fix_s == pytest.approx(state.t_s)  # a received beacon: the fix at the beacon


def test_drone_state_at_extrapolates_with_the_velocity() -> None:
    d = flying_east(3)
    later = d.at(d.t_s + 1.5)
    assert later.t_s == d.t_s + 1.5 and later.enu_m == pytest.approx((d.enu_m[0] + 30.0, 0.0, 300.0))
    east, north, up = geodetic_to_enu(later.lat_deg, later.lon_deg, later.alt_m, HOME_LAT, HOME_LON)
    assert (east, north, up) == pytest.approx(later.enu_m, abs=1e-3)
    still = DroneState(4.0, (1.0, 2.0, 3.0), 47.0, 8.0, 500.0)
    assert still.vel_enu_m_s == (0.0, 0.0, 0.0)
    assert (still.at(9.0).lat_deg, still.at(9.0).lon_deg, still.at(9.0).alt_m) == (47.0, 8.0, 500.0)


def test_garbage_and_corruption_raise_counters_but_good_frames_get_through(pty_reader, fake_channel, frame_reader) -> None:
    port, reader = pty_reader
    faults = LinkFaults(garbage_probability=0.6, corrupt_probability=0.2, extra_loss_probability=0.3)
    link = LoraLink(fake_channel(range_m=1e9), np.random.default_rng(4), faults=faults)
    outs = [link.step(k, s) for k, s in enumerate(path(150, 5.0))]
    for out in outs:
        write_slot(port, out)
    good = [codec.decode_frame(f) for o in outs for f in o.frames]
    corrupted = sum(1 for o in outs if o.report is not None and not o.frames)
    dec = FrameDecoder()
    frames = frame_reader(reader, len(good), decoder=dec)
    assert frames == good
    assert link.garbage_bytes > 0 and corrupted > 5
    assert dec.errors >= corrupted and dec.resyncs > 0 and dec.bytes_skipped >= link.garbage_bytes


def test_bad_options_are_refused(fake_channel) -> None:
    with pytest.raises(LinkConfigError, match="station_channel"):
        LoraLink(fake_channel(), np.random.default_rng(0), mode="ground")
    with pytest.raises(LinkConfigError, match="garbage_probability"):
        LinkFaults(garbage_probability=1.5)
    with pytest.raises(LinkConfigError, match="blackout_slots"):
        LinkFaults(blackout_slots=(5, 2))


@pytest.mark.parametrize("radio", [{"sf": 12}, {"sf": 7}, {"bw_hz": 250e3}, {"cr": 4}, {"preamble_symbols": 12}])
def test_a_channel_radio_the_link_timing_does_not_implement_is_refused(fake_channel, radio) -> None:
    """The frame times (BEACON_TOA_S, REPORT_TOA_S) and the firmware are SF9 / 125 kHz / CR 4/5 / preamble 8."""
    from dataclasses import replace

    from sitl.world import RadioParams

    ch = fake_channel()
    ch.radio = replace(RadioParams(), **radio)
    key = next(iter(radio))
    with pytest.raises(LinkConfigError, match=f"channel's radio has {key} = "):
        LoraLink(ch, np.random.default_rng(0))
    station = fake_channel()
    station.radio = ch.radio
    with pytest.raises(LinkConfigError, match=f"station_channel's radio has {key} = "):
        LoraLink(fake_channel(), np.random.default_rng(0), mode="ground", station_channel=station)
    ch.radio = RadioParams()
    LoraLink(ch, np.random.default_rng(0))  # the firmware's settings are fine


@pytest.mark.parametrize("slot_s", [0.2, 0.5, 0.74])
def test_a_slot_too_short_for_beacon_and_report_is_refused(fake_channel, slot_s) -> None:
    """A missed-beacon REPORT goes out half a slot late: beacon + REPORT on air must fit in half a slot."""
    with pytest.raises(LinkConfigError, match="slot_s must be > 0.7414"):
        LoraLink(fake_channel(), np.random.default_rng(0), slot_s=slot_s)


def test_serial_scheduler_writes_events_when_sim_time_reaches_them(fake_channel) -> None:
    from sitl.link.lora_link import SerialScheduler

    link = LoraLink(fake_channel(range_m=1e9), np.random.default_rng(0), mode="ground",
                    station_channel=fake_channel(range_m=1e9))
    written: list[bytes] = []
    recorded: list[float] = []
    sched = SerialScheduler(written.append, lambda t_s, data: recorded.append(t_s))
    for k, s in enumerate(path(3, 10.0)):
        sched.add(link.step(k, s))
    assert sched.pump(0.3) == 0 and sched.next_due_s() == pytest.approx(0.123904 + 0.246784)
    assert sched.pump(0.4) == 1 and sched.pump(4.0) == 1 and sched.pending == 1
    assert sched.pump(100.0) == 1 and len(written) == 3
    assert [f.report.seq for f in FrameDecoder().feed(b"".join(written))] == [0, 1, 2]
    assert recorded == sorted(recorded) and len(recorded) == 3


def test_time_on_air_constants_match_the_world_model() -> None:
    from sitl.link import lora_link
    from sitl.world import lora

    assert lora_link.BEACON_TOA_S == pytest.approx(lora.time_on_air_s(codec.BEACON_LEN), abs=1e-9)
    assert lora_link.REPORT_TOA_S == pytest.approx(lora.time_on_air_s(codec.REPORT_FRAME_LEN), abs=1e-9)
    assert lora.time_on_air_s(codec.BEACON_LEN) == pytest.approx(0.1239, abs=5e-5)
