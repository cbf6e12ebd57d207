"""Fixtures of the companion tests."""

from __future__ import annotations

import pytest
from companion_testlib import MissionFactory


@pytest.fixture
def missions():
    """Build a mission on a fake vehicle: ``missions(Knobs(...), **config)`` -> (mission, fake)."""
    factory = MissionFactory()
    yield factory
    factory.close()
