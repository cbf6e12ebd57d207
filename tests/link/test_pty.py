"""PtyPort: a raw pty that pyserial opens like a USB serial port, and that never blocks the writer."""

from __future__ import annotations

import os
import time

import pytest
import serial

from sitl.link.pty import PtyError, PtyPort


def test_pyserial_reads_bytes_through_the_symlink(pty_reader, tmp_path) -> None:
    port, reader = pty_reader
    link = tmp_path / "ttyLORA0"
    assert link.is_symlink() and os.readlink(link) == port.slave_path
    payload = bytes(range(256)) * 4  # every byte value: raw mode must not translate any
    port.write(payload)
    got = b""
    deadline = time.monotonic() + 3.0
    while len(got) < len(payload) and time.monotonic() < deadline:
        got += reader.read(4096)
    assert got == payload
    assert port.bytes_written == len(payload) and port.bytes_dropped == 0


def test_write_without_reader_never_blocks_and_drops_oldest(tmp_path) -> None:
    with PtyPort(max_pending_bytes=8192) as port:
        chunk = b"\xa5" * 1000
        t0 = time.monotonic()
        for _ in range(2000):  # 2 MB, far beyond the kernel's pty buffer
            port.write(chunk)
        elapsed_s = time.monotonic() - t0
        assert elapsed_s < 2.0
        assert port.bytes_dropped > 0 and port.chunks_dropped > 0
        assert port.pending_bytes <= 8192
        assert port.bytes_written + port.bytes_dropped + port.pending_bytes == 2000 * len(chunk)


def test_close_removes_link_and_refuses_writes(tmp_path) -> None:
    link = tmp_path / "gw"
    port = PtyPort(link_path=link)
    slave = port.slave_path
    port.close()
    assert not link.exists() and not link.is_symlink()
    with pytest.raises(PtyError):
        port.write(b"x")
    with pytest.raises(serial.SerialException):
        serial.Serial(slave, timeout=0.1).read(1)


def test_existing_regular_file_is_not_replaced(tmp_path) -> None:
    path = tmp_path / "not_a_link"
    path.write_text("keep me")
    with pytest.raises(PtyError, match="not_a_link"):
        PtyPort(link_path=path)
    assert path.read_text() == "keep me"


def test_stale_symlink_is_replaced(tmp_path) -> None:
    link = tmp_path / "gw"
    link.symlink_to("/dev/null")
    with PtyPort(link_path=link) as port:
        assert os.readlink(link) == port.slave_path
