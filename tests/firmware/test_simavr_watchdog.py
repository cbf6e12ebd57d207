"""The AVR watchdog under simavr (its avr_watchdog.c: WDTCSR, WDR, the reset and WDRF).

The shipped images arm it (WDTO_1S, reset mode) and, fed once per main-loop iteration, never
trip it. Test images (``make -C firmware test-images``, never shipped) stop their main loop 3 s
after each boot: the watchdog resets them ~1.024 s later, they boot again with WDRF as the
reset cause and go back to beaconing, reporting and relaying. The same images without the
watchdog stay hung: the recovery is the watchdog's.
"""

from __future__ import annotations

import subprocess

import pytest

from sitl.link.simavr_bridge import BUILD_DIR, FIRMWARE_DIR, Lorasim, elf_path
from sitl.wire.codec import RelayedReport, Report, decode_beacon, decode_frame
from sitl.wire.gateways import nmea_gga, nmea_rmc

BOARDS = ("node", "flgw", "glgw")
HANG_AFTER_US = 3_000_000  # firmware/Makefile TEST_HANG_MS
WDT_TIMEOUT_US = 1_024_000  # WDTO_1S: 2^17 periods of the 128 kHz watchdog oscillator (simavr: exact)
WDTCSR_ARMED_1S = 0x08 | 0x06  # WDE, WDP2..0 = 110; no WDIE (reset mode, no interrupt)
WDRF = 0x08  # MCUSR bit, hal.h HAL_RESET_WATCHDOG
GPS_PERIOD_US = 500_000


@pytest.fixture(scope="module")
def test_image(firmware_built):
    proc = subprocess.run(["make", "-s", "-C", str(FIRMWARE_DIR), "test-images"], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return lambda board, variant: BUILD_DIR / "avr-test" / f"{board}_{variant}.elf"


def run_channel(sim: Lorasim, until_us: int):
    """Run to ``until_us`` over one ideal channel: each node packet reaches the flgw and each flgw
    packet the glgw as it ends (``rx`` says whether the chip listened); the flgw's GPS speaks every
    0.5 s. Returns every tx and uart event."""
    tx, uart = [], []
    next_gps = sim.now_us
    while sim.now_us < until_us:
        if "flgw" in sim.boards and sim.now_us >= next_gps:
            tod = 45296.0 + next_gps / 1e6
            sim.uart("flgw", nmea_gga(47.397742, 8.545594, 788.0, tod) + nmea_rmc(47.397742, 8.545594, tod))
            next_gps += GPS_PERIOD_US
        res = sim.run(min(until_us, next_gps))
        for ev in res.tx:
            dest = {"node": "flgw", "flgw": "glgw"}.get(ev.board)
            if dest in sim.boards:
                sim.rx(dest, ev.data, 80, 20)
        tx += res.tx
        uart += res.uart
    return tx, uart


def split_uart(uart, board: str) -> list[tuple[int | None, list[bytes]]]:
    """A test image's USART stream cut at its boot markers (b"R" + reset cause): one
    (cause, frames written in that boot) per boot; cause None for what came before a marker."""
    data = b"".join(ev.data for ev in uart if ev.board == board)
    boots: list[tuple[int | None, list[bytes]]] = [(None, [])]
    i = 0
    while i < len(data):
        if data[i] == ord("R"):
            boots.append((data[i + 1], []))
            i += 2
        else:
            assert data[i:i + 2] == b"\xa5\x5a", f"{board}: not a frame at byte {i}: {data[i:i + 8].hex()}"
            n = data[i + 4] + 7
            boots[-1][1].append(data[i:i + n])
            i += n
    return boots


def test_shipped_images_arm_the_watchdog_and_never_trip_it(lorasim) -> None:
    sim = lorasim(*BOARDS)
    tx, uart = run_channel(sim, 8_000_000)
    for board in BOARDS:
        st = sim.stat(board)
        assert st["wdtcsr"] == WDTCSR_ARMED_1S, (board, st)  # armed: "no reset" below is not vacuous
        assert st["resets"] == 0 and st["wdt_resets"] == 0 and st["crashed"] == 0, (board, st)
    beacons = [decode_beacon(ev.data) for ev in tx if ev.board == "node"]
    assert [b.seq for b in beacons] == [0, 1, 2, 3]
    reports = [decode_frame(ev.data) for ev in tx if ev.board == "flgw"]
    assert [r.seq for r in reports] == [0, 1, 2, 3] and all(isinstance(r, Report) for r in reports)
    relayed = decode_frame(b"".join(ev.data for ev in uart if ev.board == "glgw")[:37])
    assert isinstance(relayed, RelayedReport) and relayed.report == reports[0]
    assert sum(len(ev.data) for ev in uart if ev.board == "glgw") == 4 * 37


def test_a_hung_main_loop_is_reset_by_the_watchdog_and_comes_back(test_image) -> None:
    with Lorasim({b: test_image(b, "hang") for b in BOARDS}) as sim:
        tx, uart = run_channel(sim, 10_000_000)  # boot, hang at 3 s, reset ~4.02 s; again: ~8.05 s
        stats = {b: sim.stat(b) for b in BOARDS}
    for board, st in stats.items():
        assert st["resets"] == 2 and st["wdt_resets"] == 2 and st["crashed"] == 0, (board, st)
        assert st["wdtcsr"] == WDTCSR_ARMED_1S, (board, st)  # armed again after the reboot
    # Reset causes as the firmware saw them (saved from MCUSR in .init3, before .bss is cleared).
    boots = {b: split_uart(uart, b) for b in BOARDS}
    for board in BOARDS:
        causes = [c for c, _ in boots[board][1:]]
        assert len(causes) == 3 and causes[0] & WDRF == 0 and causes[1:] == [WDRF, WDRF], (board, causes)
        assert boots[board][0] == (None, []), board
    # When: the node writes nothing but its markers, one UART event each.
    t_boot = [ev.t_us for ev in uart if ev.board == "node"]
    assert len(t_boot) == 3 and t_boot[0] < 1_000
    for k in (1, 2):
        assert abs(t_boot[k] - t_boot[k - 1] - (HANG_AFTER_US + WDT_TIMEOUT_US)) < 5_000, t_boot
        hung = (t_boot[k - 1] + HANG_AFTER_US + 1_000, t_boot[k])
        assert not [ev for ev in tx if hung[0] < ev.start_us < hung[1]], f"a packet sent while hung {hung}"
    # Back to work after each reset: the node beacons from seq 0 again on a fresh slot grid ...
    node_tx = [ev for ev in tx if ev.board == "node"]
    assert [decode_beacon(ev.data).seq for ev in node_tx] == [0, 1, 0, 1, 0]
    first = [ev.start_us for ev in node_tx[::2]]  # each boot's first beacon: radio bring-up, then at once
    assert all(0 < t - t0 < 20_000 for t, t0 in zip(first, t_boot, strict=True)), (first, t_boot)
    # ... and in every boot the flgw reports the node's beacons and the glgw relays those reports.
    for k in range(1, 4):
        reports = [decode_frame(f) for f in boots["flgw"][k][1]]
        relayed = [decode_frame(f) for f in boots["glgw"][k][1]]
        assert reports and all(isinstance(r, Report) and not r.missed_beacon and r.node_id == 7 for r in reports), k
        assert [r.seq for r in reports] == ([0, 1] if k < 3 else [0]), (k, reports)
        assert [rr.report for rr in relayed] == reports, k


def test_without_the_watchdog_the_hung_images_never_come_back(test_image) -> None:
    """The control: the same hang, watchdog left off (FW_TEST_NO_WATCHDOG)."""
    with Lorasim({b: test_image(b, "nowdt") for b in BOARDS}) as sim:
        tx, uart = run_channel(sim, 6_000_000)
        stats = {b: sim.stat(b) for b in BOARDS}
    for board, st in stats.items():
        assert st["wdtcsr"] == 0 and st["resets"] == 0 and st["wdt_resets"] == 0, (board, st)
        assert len(split_uart(uart, board)) == 2, f"{board}: one boot marker, one boot"
    assert [decode_beacon(ev.data).seq for ev in tx if ev.board == "node"] == [0, 1]
    assert all(ev.start_us < HANG_AFTER_US for ev in tx), "nothing is sent once the loops hang"
    assert stats["node"]["sleep_us"] < HANG_AFTER_US, "the hung node never sleeps again"


def _symbols(elf) -> dict[str, tuple[int, str]]:
    out = subprocess.run(["avr-nm", str(elf)], capture_output=True, text=True, check=True).stdout
    return {name: (int(addr, 16), kind) for addr, kind, name in (ln.split() for ln in out.splitlines()
                                                                 if len(ln.split()) == 3)}


def test_shipped_images_save_the_reset_cause_before_the_c_runtime_and_carry_no_test_code(firmware_built) -> None:
    for board in BOARDS:
        sym = _symbols(elf_path(board))
        # .init3: after the stack set-up (.init2), before .data is copied and .bss cleared (.init4)
        assert sym["__ctors_end"][0] < sym["boot_reset_cause"][0] < sym["__do_clear_bss"][0], board
        if "__do_copy_data" in sym:
            assert sym["boot_reset_cause"][0] < sym["__do_copy_data"][0], board
        # the saved MCUSR lives in .noinit, past .bss, which .init4 clears
        assert sym["g_reset_cause"][0] >= sym["__bss_end"][0] and sym["g_reset_cause"][1] in "bB", board
        dis = subprocess.run(["avr-objdump", "-d", "--section=.text", str(elf_path(board))], capture_output=True,
                             text=True, check=True).stdout
        body = dis.split("<hal_watchdog_feed>:\n", 1)[1].split("\n\n", 1)[0]
        ops = [ln.split("\t")[2].split()[0] for ln in body.splitlines() if ln.count("\t") >= 2]
        assert ops == ["wdr", "ret"], (board, ops)  # no FW_TEST_HANG_AFTER_MS in what ships
