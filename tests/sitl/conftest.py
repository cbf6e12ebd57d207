"""Fixtures for the SITL vehicle tests: real ``python -m sitl run`` processes on free loopback ports.

Every process is started here and stopped by its own PID (SIGTERM, then SIGKILL if it
hangs); teardown asserts it exited 0, so a crash or a hang fails the test that caused it.
"""

from __future__ import annotations

import signal

import pytest
from sitl_testlib import SitlProcess, start_sitl


def pytest_configure(config):
    config.addinivalue_line("markers", "sitl: starts python -m sitl run processes (real MAVLink on loopback)")


@pytest.fixture
def sitl_factory():
    """Start ``python -m sitl run`` processes; all are stopped, by PID, at teardown."""
    started: list[SitlProcess] = []

    def factory(*extra, **kw) -> SitlProcess:
        sp = start_sitl(*extra, **kw)
        started.append(sp)
        return sp

    yield factory
    codes = [(sp.args, sp.stop()) for sp in started]
    for sp in started:
        assert sp.proc.poll() is not None, f"process {sp.proc.pid} still running"
    bad = [(a, c) for a, c in codes if c != 0]
    assert not bad, f"sitl run exited non-zero: {bad}"


@pytest.fixture
def sitl(sitl_factory) -> SitlProcess:
    """One simulated vehicle on the fast test scenario."""
    return sitl_factory()


@pytest.fixture
def restore_signals():
    """``sitl mission`` installs SIGTERM/SIGHUP/SIGINT handlers: put pytest's back afterwards."""
    saved = {sig: signal.getsignal(sig) for sig in (signal.SIGTERM, signal.SIGHUP, signal.SIGINT)}
    yield
    for sig, handler in saved.items():
        signal.signal(sig, handler)
