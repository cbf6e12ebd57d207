"""A pseudo-terminal that plays a gateway's serial port (``/dev/ttyUSB0`` for the companion).

``PtyPort`` opens a pty pair in raw mode, exposes the slave's path (and optionally a
symlink to it), and writes without ever blocking: what the kernel buffer cannot take waits
in a bounded queue, whose oldest whole chunks are dropped (and counted) when it is full.
We keep the slave open ourselves so the line settings persist and writes never fail with
EIO while no reader is attached. A reader opening the port with pyserial flushes what is
pending in the kernel, as a real USB serial port would; the queue is kept small (256 bytes,
a few frames) so a late reader gets little stale data, as from a UART that nobody drained.
"""

from __future__ import annotations

import collections
import errno
import logging
import os
import termios
import tty
from pathlib import Path

log = logging.getLogger(__name__)


class PtyError(OSError):
    """The pty or its symlink could not be set up."""


class PtyPort:
    """Master side of a raw pty; ``slave_path`` is what a reader opens."""

    def __init__(self, link_path: str | os.PathLike | None = None, max_pending_bytes: int = 256) -> None:
        self.max_pending_bytes = int(max_pending_bytes)
        self.bytes_written = 0
        self.bytes_dropped = 0
        self.chunks_dropped = 0
        self._pending: collections.deque[bytes] = collections.deque()
        self._pending_bytes = 0
        self._closed = False
        self.link_path: Path | None = None
        self._master, self._slave = os.openpty()
        try:
            tty.setraw(self._slave, termios.TCSANOW)
            attrs = termios.tcgetattr(self._slave)
            attrs[3] &= ~termios.ECHO
            termios.tcsetattr(self._slave, termios.TCSANOW, attrs)
            os.set_blocking(self._master, False)
            self.slave_path = os.ttyname(self._slave)
            if link_path is not None:
                self._make_link(Path(link_path))
        except BaseException:
            self.close()
            raise
        log.info("pty ready at %s%s", self.slave_path, f" (link {self.link_path})" if self.link_path else "")

    def _make_link(self, link: Path) -> None:
        if link.is_symlink():
            link.unlink()
        elif link.exists():
            raise PtyError(errno.EEXIST, f"pty link path {link} exists and is not a symlink")
        try:
            link.symlink_to(self.slave_path)
        except OSError as exc:
            raise PtyError(exc.errno, f"cannot create pty link {link} -> {self.slave_path}: {exc.strerror}") from exc
        self.link_path = link

    @property
    def path(self) -> str:
        """The path to give a reader: the symlink if there is one, else the slave device."""
        return str(self.link_path) if self.link_path else self.slave_path

    @property
    def pending_bytes(self) -> int:
        return self._pending_bytes

    def fileno(self) -> int:
        return self._master

    def write(self, data: bytes) -> int:
        """Queue ``data`` and push what the kernel takes now; returns the bytes written by this call."""
        if self._closed:
            raise PtyError(errno.EBADF, f"pty {self.slave_path} is closed")
        if data:
            self._pending.append(bytes(data))
            self._pending_bytes += len(data)
        written = self.flush()
        while self._pending_bytes > self.max_pending_bytes and len(self._pending) > 1:
            old = self._pending.popleft()
            self._pending_bytes -= len(old)
            self.bytes_dropped += len(old)
            self.chunks_dropped += 1
        return written

    def flush(self) -> int:
        """Push queued bytes until the kernel buffer is full; never blocks."""
        written = 0
        while self._pending:
            chunk = self._pending[0]
            try:
                n = os.write(self._master, chunk)
            except BlockingIOError:
                break
            except OSError as exc:
                if exc.errno in (errno.EAGAIN, errno.EIO):
                    break
                raise
            written += n
            self._pending_bytes -= n
            if n == len(chunk):
                self._pending.popleft()
            else:
                self._pending[0] = chunk[n:]
        self.bytes_written += written
        return written

    def drain_input(self) -> bytes:
        """Read and return whatever the reader wrote to its side (the gateways ignore it)."""
        chunks = []
        while True:
            try:
                data = os.read(self._master, 4096)
            except (BlockingIOError, OSError):
                break
            if not data:
                break
            chunks.append(data)
        return b"".join(chunks)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if self.link_path is not None:
            try:
                if self.link_path.is_symlink():
                    self.link_path.unlink()
            except OSError as exc:
                log.warning("could not remove pty link %s: %s", self.link_path, exc)
        for fd in (self._master, self._slave):
            try:
                os.close(fd)
            except OSError:
                pass

    def __enter__(self) -> PtyPort:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
