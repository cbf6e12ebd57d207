"""Serial ingest through a real pty with pyserial: frames, duplicates, garbage, a missing port."""

import math
import os
import threading
import time
import tty

import pytest

from companion.ingest import SerialIngest, prx_dbm, summarize_slot
from sitl.wire.codec import Report, encode_report
from sitl.world.lora import prx_from_report


def report(seq, rssi=-110, snr_q=-20, missed=False):
    if missed:
        return Report(7, seq, True, True, 0, 0, 315883330, 500269440, 300000, 1000 + seq)
    return Report(7, seq, False, True, rssi, snr_q, 315883330, 500269440, 300000, 1000 + seq)


def test_prx_formula_matches_the_world_model():
    for rssi, snr in [(-100.0, 10.0), (-120.0, -5.0), (-130.0, -15.25)]:
        assert prx_dbm(rssi, snr) == pytest.approx(float(prx_from_report(rssi, snr)))
    assert prx_dbm(-120.0, -10.0) == pytest.approx(-120.0 - 10 * math.log10(11.0))


def wait_for(pred, timeout_s=5.0):
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if pred():
            return True
        time.sleep(0.01)
    return False


def test_frames_garbage_and_duplicates_over_a_real_pty(pty_pair):
    master, path = pty_pair
    got = []
    lock = threading.Lock()

    def on_reading(r):
        with lock:
            got.append(r)

    ing = SerialIngest(path, 115200, on_reading)
    ing.start()
    try:
        assert ing.connected.wait(5.0)
        frame1 = encode_report(report(1))
        bad_crc = bytearray(encode_report(report(2)))
        bad_crc[-1] ^= 0xFF
        stream = b"\x00\xa5noise" + frame1[:10]
        os.write(master, stream)
        time.sleep(0.05)
        os.write(master, frame1[10:] + bytes(bad_crc) + frame1 + encode_report(report(3, missed=True))
                 + b"\xff" * 17 + encode_report(report(4, -100, 8)))
        assert wait_for(lambda: len(got) >= 3)
        time.sleep(0.1)
        with lock:
            seqs = [r.seq for r in got]
        assert seqs == [1, 3, 4]  # the duplicate of 1 dropped, the bad CRC skipped
        snap = ing.snapshot()
        assert snap["duplicates"] == 1 and snap["decoder_crc_errors"] >= 1 and snap["decoder_bytes_skipped"] > 0
        r1, r3, r4 = got
        assert r1.received and r1.rssi_dbm == -110 and r1.snr_db == -5.0 and r1.raw_hex == frame1.hex()
        assert not r3.received and math.isnan(r3.prx_dbm)
        s = summarize_slot([r1, r3, r4])
        assert s["received"] and s["prx_dbm"] == pytest.approx((r1.prx_dbm + r4.prx_dbm) / 2)
        assert not summarize_slot([r3])["received"]
    finally:
        ing.stop()


def test_missing_port_is_retried_then_opened(tmp_path, pty_pair):
    master, real = pty_pair
    link = tmp_path / "lora"
    ing = SerialIngest(str(link), 115200, lambda r: None, retry_s=0.05)
    ing.start()
    try:
        assert wait_for(lambda: ing.counters.open_failures >= 2)
        assert not ing.connected.is_set()
        link.symlink_to(real)  # the gateway is plugged in
        assert ing.connected.wait(5.0)
        os.write(master, encode_report(report(9)))
        assert wait_for(lambda: ing.counters.frames == 1)
    finally:
        ing.stop()


def test_unplugged_port_is_reopened(tmp_path):
    m1, s1 = os.openpty()
    tty.setraw(s1)
    link = tmp_path / "lora"
    link.symlink_to(os.ttyname(s1))
    got = []
    ing = SerialIngest(str(link), 115200, got.append, retry_s=0.05)
    ing.start()
    try:
        assert ing.connected.wait(5.0)
        os.write(m1, encode_report(report(1)))
        assert wait_for(lambda: len(got) == 1)
        os.close(m1)  # the gateway's USB cable is pulled: reads fail
        os.close(s1)
        assert wait_for(lambda: ing.counters.read_errors >= 1)
        m2, s2 = os.openpty()  # plugged back in (a new device node)
        tty.setraw(s2)
        link.unlink()
        link.symlink_to(os.ttyname(s2))
        assert wait_for(lambda: ing.connected.is_set(), 5.0)
        os.write(m2, encode_report(report(2)))
        assert wait_for(lambda: len(got) == 2)
        assert got[1].seq == 2
        os.close(m2)
        os.close(s2)
    finally:
        ing.stop()


def test_a_baud_rate_pyserial_refuses_is_retried_not_the_end_of_the_reader(pty_pair):
    _, path = pty_pair
    ing = SerialIngest(path, -1, lambda r: None, retry_s=0.05)
    ing.start()
    try:
        assert wait_for(lambda: ing.counters.open_failures >= 2)  # counted and retried
        assert ing._thread.is_alive() and not ing.connected.is_set()
    finally:
        ing.stop()
