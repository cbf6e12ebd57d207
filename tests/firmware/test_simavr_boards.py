"""The real AVR binaries under simavr with the emulated SX1278: timing, frames equal to the twins', robustness."""

from __future__ import annotations

import numpy as np
import pytest

from sitl.wire import codec
from sitl.wire.codec import Beacon, Report, decode_beacon, decode_frame, encode_beacon
from sitl.wire.gateways import FlGatewayTwin, GlGatewayTwin, GpsFix, nmea_gga, nmea_rmc

SLOT_US = 2_000_000
BEACON_TOA_US = 123_904  # SF9 / 125 kHz / CR 4/5 / 8 bytes: set by the registers the firmware wrote
REPORT_TOA_US = 246_784


def run_collect(sim, until_us: int):
    """Run to ``until_us`` (through early stops at each TX); all tx and uart events."""
    tx, uart = [], []
    while sim.now_us < until_us:
        res = sim.run(until_us)
        tx += res.tx
        uart += res.uart
    return tx, uart


def uart_bytes(uart, board: str) -> bytes:
    return b"".join(ev.data for ev in uart if ev.board == board)


def gps(lat: float, lon: float, alt_m: float, tod_s: float, valid: bool = True) -> bytes:
    return nmea_gga(lat, lon, alt_m, tod_s, valid=valid) + nmea_rmc(lat, lon, tod_s, valid=valid)


def test_node_beacons_once_per_slot_and_sleeps_between(lorasim) -> None:
    sim = lorasim("node")
    tx, uart = run_collect(sim, 20_500_000)
    assert uart == []
    assert len(tx) == 11  # boot beacon at ~9 ms, then every 2 s
    starts = np.array([t.start_us for t in tx])
    # the slot grid is anchored at boot; radio bring-up delays only the boot beacon, by a few ms
    assert starts[0] < 20_000 and abs(starts[1] - SLOT_US) <= 10_000
    assert np.all(np.abs(np.diff(starts[1:]) - SLOT_US) <= 1000), np.diff(starts)
    assert all(t.end_us - t.start_us == BEACON_TOA_US for t in tx)
    beacons = [decode_beacon(t.data) for t in tx]
    assert [b.seq for b in beacons] == list(range(11))
    assert {b.node_id for b in beacons} == {7} and {b.mac for b in beacons} == {codec.NO_MAC}
    st = sim.stat("node")
    assert st["mode"] == 0, "radio in SLEEP between beacons"
    assert st["sleep_us"] > 0.95 * st["t_us"], st
    assert st["resets"] == 0 and st["crashed"] == 0


def test_bytes_on_rxd_do_not_keep_node_or_glgw_awake(lorasim) -> None:
    """Only the flgw reads its USART. A byte on the node's or the glgw's RXD (a floating line, a
    debug adapter, the USB host) must neither stop them sleeping nor stop their work."""
    sim = lorasim("node", "glgw")
    run_collect(sim, 3_000_000)
    before = {b: sim.stat(b) for b in ("node", "glgw")}
    stray = b"A" + gps(47.397742, 8.545594, 788.0, 45296.78) + bytes(range(256))
    for board in ("node", "glgw"):
        sim.uart(board, stray)
    tx, uart = run_collect(sim, 13_000_000)
    for board in ("node", "glgw"):
        st, st0 = sim.stat(board), before[board]
        slept = (st["sleep_us"] - st0["sleep_us"]) / (st["t_us"] - st0["t_us"])  # simulated cycles
        assert slept > 0.95, (board, slept, st)
        assert st["uart_pending"] == 0 and st["uart_dropped"] == 0, st  # the bytes reached the USART pin
        assert st["resets"] == 0 and st["crashed"] == 0, st
    assert uart == [], "neither board writes anything in reply"
    starts = [t.start_us for t in tx if t.board == "node"]
    assert len(starts) == 5 and all(abs(d - SLOT_US) <= 1000 for d in np.diff(starts)), starts
    assert [decode_beacon(t.data).seq for t in tx] == list(range(2, 7)), "the node beacons on"
    # the glgw still relays
    fix = GpsFix.from_geodetic(47.397742, 8.545594, 788.0, 45296.78)
    report = FlGatewayTwin().on_beacon(encode_beacon(Beacon(7, 1234)), 67, 34, fix)
    assert sim.rx("glgw", report, 50, -32 & 0xFF)
    _, uart = run_collect(sim, sim.now_us + 100_000)
    assert uart_bytes(uart, "glgw") == GlGatewayTwin().on_packet(report, 50, -32)


FL_CASES = [
    # lat, lon, alt_m, tod_s, gps valid, beacon, PktRssiValue, PktSnrValue (int8)
    (47.397742, 8.545594, 788.0, 45296.78, True, Beacon(7, 1234), 67, 34),
    (-34.603722, -58.381591, -4.3, 86399.99, True, Beacon(7, 1235), 30, -49),
    (31.588333, 50.026944, 1012.4, 3600.0, True, Beacon(3, 65535, b"\x01\x02\x03\x04"), 0, -128),
    (47.4, 8.5, 500.0, 7322.5, False, Beacon(7, 0), 255, 127),
    (0.0000002, -0.0000002, 0.1, 0.0, True, Beacon(255, 42), 120, -7),
]


def test_flgw_turns_beacon_and_nmea_into_the_twins_report(lorasim) -> None:
    sim = lorasim("flgw")
    run_collect(sim, 100_000)
    twin = FlGatewayTwin()
    for lat, lon, alt, tod, valid, beacon, rssi, snr in FL_CASES:
        sim.uart("flgw", gps(lat, lon, alt, tod, valid))
        run_collect(sim, sim.now_us + 400_000)  # 2 sentences at 9600 baud
        packet = encode_beacon(beacon)
        assert sim.rx("flgw", packet, rssi, snr & 0xFF)
        tx, uart = run_collect(sim, sim.now_us + 400_000)
        want = twin.on_beacon(packet, rssi, snr, GpsFix.from_geodetic(lat, lon, alt, tod, valid=valid))
        assert uart_bytes(uart, "flgw") == want
        assert [t.data for t in tx] == [want], "the same frame goes over LoRa"
        assert tx[0].end_us - tx[0].start_us == REPORT_TOA_US
        assert uart[0].t_us - (sim.now_us - 400_000) < 50_000, "report on the UART within 50 ms"
    # a beacon with a bad check byte and a packet with a radio CRC error give nothing
    bad = bytearray(encode_beacon(Beacon(7, 9)))
    bad[7] ^= 0x01
    assert sim.rx("flgw", bytes(bad), 60, 10)
    assert sim.rx("flgw", encode_beacon(Beacon(7, 10)), 60, 10, crc_ok=False)
    tx, uart = run_collect(sim, sim.now_us + 400_000)
    assert uart == [] and tx == []


def test_flgw_missed_beacon_report_at_one_and_a_half_slots(lorasim) -> None:
    sim = lorasim("flgw")
    run_collect(sim, 100_000)
    lat, lon, alt, tod = 47.3981, 8.5456, 788.0, 45298.78
    sim.uart("flgw", gps(lat, lon, alt, tod))
    run_collect(sim, 500_000)
    twin = FlGatewayTwin()
    fix = GpsFix.from_geodetic(lat, lon, alt, tod)
    packet = encode_beacon(Beacon(7, 101))
    assert sim.rx("flgw", packet, 75, 28)
    t_rx = sim.now_us
    _, uart = run_collect(sim, t_rx + 400_000)
    assert uart_bytes(uart, "flgw") == twin.on_beacon(packet, 75, 28, fix)
    _, uart = run_collect(sim, t_rx + 3_400_000)
    assert uart_bytes(uart, "flgw") == twin.on_slot_timeout(fix)
    assert abs(uart[0].t_us - (t_rx + 3_000_000)) < 20_000, "deadline 1.5 slots after the beacon"
    sim.uart("flgw", gps(lat, lon, alt, tod + 3.0))  # the GPS keeps talking; a fix goes stale after 5 s
    fix = GpsFix.from_geodetic(lat, lon, alt, tod + 3.0)
    _, uart = run_collect(sim, t_rx + 5_400_000)
    assert uart_bytes(uart, "flgw") == twin.on_slot_timeout(fix), "then every slot"
    assert abs(uart[0].t_us - (t_rx + 5_000_000)) < 20_000


def test_glgw_relays_each_valid_report_like_the_twin(lorasim) -> None:
    sim = lorasim("glgw")
    run_collect(sim, 100_000)
    fl, gl = FlGatewayTwin(), GlGatewayTwin()
    fix = GpsFix.from_geodetic(47.397742, 8.545594, 788.0, 45296.78)
    report = fl.on_beacon(encode_beacon(Beacon(7, 1234)), 67, 34, fix)
    missed = fl.on_slot_timeout(fix)
    relayed_frame = codec.encode_relayed_report(codec.RelayedReport(decode_frame(report), -110, 22))
    packets = [
        (report, 50, -32), (missed, 90, 30), (report[:-1] + b"\x00", 50, 0), (relayed_frame, 50, 0),
        (encode_beacon(Beacon(7, 100)), 50, 0), (report + b"\x00", 50, 0), (report, 0, -128),
    ]
    for packet, rssi, snr in packets:
        assert sim.rx("glgw", packet, rssi, snr & 0xFF)
        _, uart = run_collect(sim, sim.now_us + 100_000)
        want = gl.on_packet(packet, rssi, snr)
        got = uart_bytes(uart, "glgw")
        assert got == (want or b""), packet.hex()
        if want:
            rr = decode_frame(got)
            assert isinstance(rr, codec.RelayedReport) and rr.report == decode_frame(packet)
            assert (rr.gl_rssi_dbm, rr.gl_snr_q) == (codec.decode_frame(want).gl_rssi_dbm, snr)


@pytest.mark.slow
def test_malformed_nmea_and_corrupt_packets_never_hang_or_reset(lorasim) -> None:
    sim = lorasim("flgw", "glgw")
    rng = np.random.default_rng(6)
    run_collect(sim, 100_000)
    good = gps(47.397742, 8.545594, 788.0, 45296.78)
    sleep_seen = []
    for k in range(30):  # 30 simulated seconds of abuse
        junk = rng.bytes(int(rng.integers(20, 200)))
        overlong = b"$GPGGA," + b"1" * 150 + b"\r\n"
        bad_sum = good[:-5] + b"00\r\n"
        truncated = good[: int(rng.integers(5, len(good) - 5))]
        sim.uart("flgw", junk + overlong + bad_sum + truncated)
        for board in ("flgw", "glgw"):
            n = int(rng.integers(1, 256))
            sim.rx(board, rng.bytes(n), int(rng.integers(0, 256)), int(rng.integers(0, 256)),
                   crc_ok=bool(k % 2))
        tx, uart = run_collect(sim, sim.now_us + 1_000_000)
        assert uart == [] and tx == [], f"round {k}: garbage produced output"
        sleep_seen.append(sim.stat("flgw")["sleep_us"])
    assert np.all(np.diff(sleep_seen) > 500_000), "the FL main loop kept running and sleeping"
    # still working: a clean fix and a good beacon give exactly the twin's report, relayed by the GL
    sim.uart("flgw", b"\r\n" + good)
    run_collect(sim, sim.now_us + 400_000)
    packet = encode_beacon(Beacon(7, 500))
    assert sim.rx("flgw", packet, 67, 34)
    tx, uart = run_collect(sim, sim.now_us + 400_000)
    want = FlGatewayTwin().on_beacon(packet, 67, 34, GpsFix.from_geodetic(47.397742, 8.545594, 788.0, 45296.78))
    assert uart_bytes(uart, "flgw") == want
    assert sim.rx("glgw", tx[0].data, 80, 12)
    _, uart = run_collect(sim, sim.now_us + 100_000)
    assert uart_bytes(uart, "glgw") == GlGatewayTwin().on_packet(want, 80, 12)
    assert isinstance(decode_frame(uart_bytes(uart, "glgw")).report, Report)
    for board in ("flgw", "glgw"):
        st = sim.stat(board)
        assert st["resets"] == 0 and st["crashed"] == 0, st
        assert st["uart_dropped"] == 0


def test_harness_refuses_bad_input_and_reports_missing_firmware(lorasim, tmp_path) -> None:
    from sitl.link.simavr_bridge import Lorasim, SimavrError, elf_path

    with pytest.raises(SimavrError, match="no firmware"):
        Lorasim({"node": tmp_path / "missing.elf"})
    sim = lorasim("glgw")
    with pytest.raises(SimavrError, match="bad board"):
        sim.rx("nosuchboard", b"\x01", 10, 0)
    sim._send("uart glgw zz")  # not hex: the harness answers err and carries on
    with pytest.raises(SimavrError, match="bad board or hex"):
        sim._reply()
    run_collect(sim, 50_000)
    assert sim.stat("glgw")["t_us"] == 50_000
    assert elf_path("glgw").is_file()
