"""Fixtures of the companion tests."""

from __future__ import annotations

import os
import tty

import pytest
from companion_testlib import MissionFactory


@pytest.fixture
def pty_pair():
    """A raw pseudo-terminal: (master fd, the slave's path), as a gateway's serial port."""
    master, slave = os.openpty()
    tty.setraw(master)
    tty.setraw(slave)
    yield master, os.ttyname(slave)
    os.close(master)
    os.close(slave)


@pytest.fixture
def missions():
    """Build a mission on a fake vehicle: ``missions(Knobs(...), **config)`` -> (mission, fake)."""
    factory = MissionFactory()
    yield factory
    factory.close()
