"""Where the companion puts the beacons' schedule at the search start (``beacon_phase_t``):
from the least-delayed of the last heard reports, so one report held up before the search does
not shift every slot's window for the whole flight (a loaded machine's make test once saw a
heard report land 0.92 slots before its boundary, 0.08 slots after the slot before's: the last
report before the search had come 0.17 slots late, about 28 ms at the missions' speed 12)."""

from __future__ import annotations

import pytest

from companion.mission import BOUNDARY_AFTER_BEACON_SLOTS, PHASE_REPORTS, beacon_phase_t


def test_a_last_report_held_up_does_not_move_the_schedule():
    # beacons at 10, 12, 14, 16 s (2 s slots); the last report 0.3 s late
    assert beacon_phase_t([10.05, 12.0, 14.02, 16.3], 2.0) == pytest.approx(16.0)


def test_the_least_delayed_report_wins_across_the_slots_edge():
    # offsets against the last one near half a slot: 8.1 s is 0.9 s ahead of 11 s's schedule
    # (the last one 0.9 s late), 9.9 s 0.9 s behind it (itself late)
    assert beacon_phase_t([8.1, 9.2, 11.0], 2.0) == pytest.approx(10.1)
    assert beacon_phase_t([9.9, 11.0], 2.0) == pytest.approx(11.0)
    assert beacon_phase_t([5.0, 7.0, 9.0], 2.0) == pytest.approx(9.0)


def test_only_the_last_reports_count():
    early = [0.0]  # a report much earlier than the last PHASE_REPORTS, 0.5 s ahead of the schedule
    recent = [20.5 + 2.0 * i for i in range(PHASE_REPORTS)]
    assert beacon_phase_t(early + recent, 2.0) == pytest.approx(recent[-1])
    assert beacon_phase_t(recent[:-1] + [recent[-1] + 0.4], 2.0) == pytest.approx(recent[-1])


def test_the_boundary_leaves_a_missed_beacons_report_inside_its_slot():
    """The FL gateway's report of a missed beacon comes half a slot after a heard one's: with the
    schedule from the least-delayed report, both fall inside the window that ends
    BOUNDARY_AFTER_BEACON_SLOTS after it, a quarter slot from either end."""
    slot = 2.0
    phase = beacon_phase_t([100.0, 102.0, 104.25], slot)
    boundary = phase + BOUNDARY_AFTER_BEACON_SLOTS * slot
    for report in (106.0, 107.0):  # the next slot's heard and missed reports, on time
        before = (boundary + slot - report) / slot
        assert 0.2 <= before <= 0.8, before
