"""Closed loop over the wire: a policy flies the canyon on reports decoded from the link's bytes.

With the Python twins (LoraLink) and with the real firmware under simavr (SimavrLink) fed the
same channel and seeds, the policy must see the same reports and fly the same trajectory."""

from __future__ import annotations

import math

import numpy as np
import pytest

import policies
from policies.api import Move, SlotObservation
from policies.rollout import is_hover
from policies.tasks import make_task
from sitl.link import DroneState, LinkFaults, LoraLink
from sitl.link.simavr_bridge import SimavrLink
from sitl.wire.codec import FrameDecoder
from sitl.world import lora
from sitl.world.geodesy import enu_to_geodetic


def fly(link_cls, task, policy_name: str, max_slots: int, seed: int = 3):
    sc = task.scenario
    link = link_cls(task.channel, np.random.default_rng(seed), mode="onboard", slot_s=task.slot_s,
                    utc_time_of_day_at_t0_s=36_000.0,
                    faults=LinkFaults(extra_loss_probability=task.loss_probability))
    policy = policies.make(policy_name, seed=0)
    policy.reset(task.context(simulation=True), seed=0)
    pos = np.array(task.start_en_m, dtype=float)
    vel_en = np.zeros(2)  # what the drone flies as the slot's beacon goes out: the last slot's move
    decoder = FrameDecoder()
    history, trajectory, received = [], [], []
    last_move = int(Move.H)
    found_at = None
    try:
        for slot in range(max_slots):
            enu = (float(pos[0]), float(pos[1]), task.altitude_m)
            lat, lon, alt = enu_to_geodetic(np.array(enu), sc.home_lat_deg, sc.home_lon_deg, 0.0)
            out = link.step(slot, DroneState(task.slot_s * slot, enu, float(lat), float(lon), float(alt),
                                             vel_enu_m_s=(float(vel_en[0]), float(vel_en[1]), 0.0)))
            frames = decoder.feed(b"".join(ev.data for ev in out.events))
            report = frames[-1] if frames else None
            ok = report is not None and not report.missed_beacon
            rssi = float(report.rssi_dbm) if ok else math.nan
            snr = float(report.snr_db) if ok else math.nan
            prx = float(lora.prx_from_report(rssi, snr)) if ok else math.nan
            history.append(SlotObservation(slot, task.slot_s * slot, enu, ok, rssi, snr, prx, last_move))
            trajectory.append(pos.copy())
            received.append(ok)
            cmd = policy.act(history)
            hover = is_hover(cmd, task.speed_m_s)
            if hover and float(task.distance_m(pos)) <= task.found_radius_m:
                found_at = slot
                break
            vel = np.zeros(2) if hover else np.asarray(cmd.vel_en_m_s, dtype=float)
            last_move = int(cmd.move) if cmd.move is not None else -1
            new_pos = task.move(pos[None], vel[None])[0]
            vel_en, pos = (new_pos - pos) / task.slot_s, new_pos
    finally:
        if isinstance(link, SimavrLink):
            link.close()
    return found_at, np.array(trajectory), received, decoder.counters()


@pytest.mark.slow
def test_canyon_search_flies_the_same_with_the_firmware_in_the_loop(firmware_built) -> None:
    task = make_task("canyon")
    twin = fly(LoraLink, task, "bayes", max_slots=60)
    fw = fly(SimavrLink, task, "bayes", max_slots=60)
    assert fw[0] == twin[0], "same outcome"
    assert fw[2] == twin[2], "same reports received"
    np.testing.assert_array_equal(fw[1], twin[1])
    assert fw[3]["frames_ok"] == twin[3]["frames_ok"] and fw[3]["crc_errors"] == 0
    assert sum(twin[2]) > 10, "the policy had reports to act on"
    moved_m = float(np.hypot(*(twin[1][-1] - twin[1][0])))
    assert moved_m > 200.0, "and flew somewhere"
