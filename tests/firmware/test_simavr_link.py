"""SimavrLink (firmware in the loop) against LoraLink (Python twins): same inputs, same bytes, slot by slot."""

from __future__ import annotations

import math
import time

import numpy as np
import pytest

from sitl.link import DroneState, LinkFaults, LoraLink
from sitl.link.lora_link import LinkConfigError
from sitl.link.simavr_bridge import SimavrLink
from sitl.wire import codec

UTC_T0_S = 36_000.0


def drone_at(slot: int, east_m: float, north_m: float = 0.0, up_m: float = 300.0, gps_valid: bool = True,
             vel_east_m_s: float = 0.0):
    lat = 47.0 + north_m / 111_111.0
    lon = 8.0 + east_m / (111_111.0 * math.cos(math.radians(47.0)))
    return DroneState(t_s=2.0 * slot, enu_m=(east_m, north_m, up_m), lat_deg=lat, lon_deg=lon,
                      alt_m=500.0 + up_m, gps_valid=gps_valid, vel_enu_m_s=(vel_east_m_s, 0.0, 0.0))


def path(n_slots: int):
    """Out of range and back: received beacons with SNR from +10 to -25 dB, then misses, then back.

    The drone flies the path at 30 m/s (60 m a slot), so the missed reports' fixes lie ahead of the beacon's."""
    for k in range(n_slots):
        east = 1200.0 + 60.0 * (k if k < n_slots // 2 else n_slots - k)
        yield k, drone_at(k, east, gps_valid=(k != 3), vel_east_m_s=30.0 if k < n_slots // 2 else -30.0)


def links(channel_cls, mode: str, faults=None, seed: int = 11):
    kw = dict(mode=mode, slot_s=2.0, node_id=7, utc_time_of_day_at_t0_s=UTC_T0_S, faults=faults)
    if mode == "ground":
        kw["station_channel"] = channel_cls(tx_enu_m=(0.0, 0.0, 0.0), range_m=2300.0)
    py = LoraLink(channel_cls(), np.random.default_rng(seed), first_seq=1, **kw)
    fw = SimavrLink(channel_cls(), np.random.default_rng(seed), **kw)
    return py, fw


@pytest.mark.slow
@pytest.mark.parametrize("mode", ["onboard", "ground"])
def test_firmware_in_the_loop_gives_the_twins_bytes(range_channel, firmware_built, mode) -> None:
    py, fw = links(range_channel, mode, faults=LinkFaults(extra_loss_probability=0.1))
    n = 36
    try:
        t0 = time.monotonic()
        for slot, drone in path(n):
            a, b = py.step(slot, drone), fw.step(slot, drone)
            assert (b.seq, b.beacon_received, b.pkt_rssi, b.pkt_snr) == (a.seq, a.beacon_received, a.pkt_rssi,
                                                                          a.pkt_snr), f"slot {slot}"
            assert b.report == a.report, f"slot {slot}: FL report"
            assert b.gl_received == a.gl_received and b.frames == a.frames, f"slot {slot}: frames"
            assert [ev.data for ev in b.events] == [ev.data for ev in a.events]
            for ev_a, ev_b in zip(a.events, b.events, strict=True):
                # the twins' timing model vs the firmware's own latency (FIFO reads over simavr's
                # 100 us SPI bytes, the UART queue, the GL's turn-around): within 25 ms
                assert abs(ev_a.t_s - ev_b.t_s) < 0.025, (slot, ev_a.t_s, ev_b.t_s)
        wall_s = time.monotonic() - t0
        stats = {board: fw.sim.stat(board) for board in fw.sim.boards}
    finally:
        fw.close()
    py.step(n + 1, drone_at(n + 1, 1200.0))  # the Python link steps on after the comparison (raises if not)
    assert py.beacons_received < n and py.beacons_received > n // 3, "the path mixes received and missed"
    for board, st in stats.items():
        assert st["resets"] == 0 and st["crashed"] == 0, (board, st)
    assert wall_s < 60.0, f"{n} slots took {wall_s:.1f} s"


def test_missed_reports_carry_the_expected_sequence(range_channel, firmware_built) -> None:
    fw = SimavrLink(range_channel(range_m=1000.0), np.random.default_rng(1), slot_s=2.0,
                    utc_time_of_day_at_t0_s=UTC_T0_S)
    try:
        outs = [fw.step(k, drone_at(k, 500.0 if k < 2 else 5000.0)) for k in range(4)]
    finally:
        fw.close()
    assert [o.beacon_received for o in outs] == [True, True, False, False]
    reports = [codec.decode_frame(o.report) for o in outs]
    assert [r.missed_beacon for r in reports] == [False, False, True, True]
    assert [r.seq for r in reports] == [outs[0].seq + k for k in range(4)]
    assert reports[0].rssi_dbm < 0 and reports[2].rssi_dbm == 0


def test_missed_report_from_the_firmware_carries_the_position_at_its_gps_time(range_channel,
                                                                             firmware_built) -> None:
    """Flying east at 20 m/s, two beacons heard then lost: the FL firmware's missed REPORTs carry
    where the drone is at their GPS time (NMEA written by SimavrLink), as the twin's do, byte for byte."""
    speed, lat0, lon0 = 20.0, 47.0, 8.0
    cos0 = math.cos(math.radians(lat0))

    def flying(slot: int):
        return drone_at(slot, speed * 2.0 * slot, vel_east_m_s=speed)

    faults = LinkFaults(blackout_slots=(2, 3))
    fw = SimavrLink(range_channel(range_m=1e9), np.random.default_rng(1), utc_time_of_day_at_t0_s=UTC_T0_S,
                    faults=faults)
    py = LoraLink(range_channel(range_m=1e9), np.random.default_rng(1), node_id=7, first_seq=1,
                  utc_time_of_day_at_t0_s=UTC_T0_S, faults=faults)
    try:
        outs = [(fw.step(k, flying(k)), py.step(k, flying(k))) for k in range(5)]
    finally:
        fw.close()
    assert [b.report for b, _ in outs] == [a.report for _, a in outs]
    reports = [codec.decode_frame(b.report) for b, _ in outs]
    assert [r.missed_beacon for r in reports] == [False, False, True, True, False]
    for k, r in enumerate(reports):
        t_fix_s = r.gps_time_ms / 1000.0 - UTC_T0_S
        # drone_at's own flat-earth conversion, inverted
        east = (r.lon_e7 * 1e-7 - lon0) * 111_111.0 * cos0
        north = (r.lat_e7 * 1e-7 - lat0) * 111_111.0
        assert math.hypot(east - speed * t_fix_s, north) < 1.0, (k, r.missed_beacon, t_fix_s, east)
        if r.missed_beacon:
            assert t_fix_s - 2.0 * k == pytest.approx(0.123904 + 1.0, abs=0.01)
            assert east - speed * 2.0 * k > 20.0  # not the position at the beacon
        else:
            assert t_fix_s == pytest.approx(2.0 * k)


def test_bad_options_are_refused(range_channel, firmware_built) -> None:
    with pytest.raises(LinkConfigError, match="slot"):
        SimavrLink(range_channel(), np.random.default_rng(0), slot_s=1.0)
    with pytest.raises(LinkConfigError, match="node_id must be 7, got 1"):
        SimavrLink(range_channel(), np.random.default_rng(0), node_id=1)


def test_first_seq_the_firmware_cannot_honour_is_refused(range_channel, firmware_built) -> None:
    """The node numbers its own beacons: slot 0 carries seq 1, whatever first_seq says."""
    for bad in (0, 1000):
        with pytest.raises(LinkConfigError, match="first_seq"):
            SimavrLink(range_channel(), np.random.default_rng(0), first_seq=bad).close()
    fw = SimavrLink(range_channel(range_m=1000.0), np.random.default_rng(1), utc_time_of_day_at_t0_s=UTC_T0_S)
    py = LoraLink(range_channel(range_m=1000.0), np.random.default_rng(1), node_id=7, first_seq=1,
                  utc_time_of_day_at_t0_s=UTC_T0_S)
    try:
        outs = [(fw.step(k, drone_at(k, 500.0)), py.step(k, drone_at(k, 500.0))) for k in range(3)]
    finally:
        fw.close()
    assert fw.first_seq == 1
    assert [b.seq for b, _ in outs] == [a.seq for _, a in outs] == [1, 2, 3]
    assert [b.report for b, _ in outs] == [a.report for _, a in outs]
