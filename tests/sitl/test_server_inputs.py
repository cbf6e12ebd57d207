"""``VehicleServer.run()`` in this process, a pymavlink ground station on loopback: what a stranger's
datagram may do to the loop. A message whose handling fails is dropped and counted, never the end
of the vehicle; the MAVLink-signal restore is heard over COMMAND_INT as well as COMMAND_LONG."""

from __future__ import annotations

import math
import time

import pytest
from pymavlink.dialects.v20 import common as mav
from sitl_testlib import ServedVehicle as Served
from sitl_testlib import command, wait_heartbeat

pytestmark = [pytest.mark.sitl, pytest.mark.timeout(60)]


@pytest.fixture
def served():
    s = Served()
    try:
        yield s
    finally:
        s.close()
    assert not s.thread.is_alive()


def test_a_message_whose_handler_fails_is_dropped_and_counted_and_the_loop_goes_on(served, monkeypatch):
    def broken(*_args, **_kw):
        raise RuntimeError("a handler bug that only one datagram reaches")

    monkeypatch.setattr(served.ap, "on_setpoint", broken)
    served.conn.mav.set_position_target_local_ned_send(0, 1, 1, mav.MAV_FRAME_LOCAL_NED, 0b110111000111,
                                                       0, 0, 0, 1.0, 0, 0, 0, 0, 0, 0, 0)
    # the next message is still handled: the loop did not end
    assert command(served.conn, mav.MAV_CMD_COMPONENT_ARM_DISARM, 1) == mav.MAV_RESULT_ACCEPTED
    assert served.server.bad_messages == 1
    assert served.thread.is_alive() and not served.errors


def test_nan_command_params_are_denied_by_the_loop_itself(served):
    nan = math.nan
    for cmd, params in [(mav.MAV_CMD_COMPONENT_ARM_DISARM, (nan,)),
                        (mav.MAV_CMD_DO_SET_MODE, (nan, 4, 3)),
                        (mav.MAV_CMD_INJECT_FAILURE, (nan, nan)),
                        (mav.MAV_CMD_SET_MESSAGE_INTERVAL, (mav.MAVLINK_MSG_ID_GLOBAL_POSITION_INT, nan))]:
        assert command(served.conn, cmd, *params) == mav.MAV_RESULT_DENIED, cmd
    assert served.server.bad_messages == 0  # answered, not dropped
    assert served.thread.is_alive() and not served.errors


def test_while_the_signal_is_lost_a_nan_restore_is_ignored_and_command_int_restores(served):
    served.ap.params.set("SYS_FAILURE_EN", 1)
    assert command(served.conn, mav.MAV_CMD_INJECT_FAILURE, mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL,
                   mav.FAILURE_TYPE_OFF) == mav.MAV_RESULT_ACCEPTED
    served.conn.mav.command_long_send(1, 1, mav.MAV_CMD_INJECT_FAILURE, 0, math.nan, 0, 0, 0, 0, 0, 0)
    served.conn.mav.command_int_send(1, 1, mav.MAV_FRAME_GLOBAL, mav.MAV_CMD_INJECT_FAILURE, 0, 0,
                                     mav.FAILURE_UNIT_SYSTEM_MAVLINK_SIGNAL, mav.FAILURE_TYPE_OK, 0, 0, 0, 0, 0)
    deadline = time.monotonic() + 5.0
    ack = None
    while time.monotonic() < deadline and ack is None:
        ack = served.conn.recv_match(type="COMMAND_ACK", blocking=True, timeout=0.2)
    assert ack is not None and ack.command == mav.MAV_CMD_INJECT_FAILURE
    assert ack.result == mav.MAV_RESULT_ACCEPTED
    wait_heartbeat(served.conn, lambda h: True, timeout_s=3.0)  # it talks again
    assert not served.ap.mavlink_lost
    assert served.thread.is_alive() and not served.errors
