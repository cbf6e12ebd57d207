"""``sitl run --link-seed`` / a mission's ``link_seed``: the LoRa link's draws (fading, SNR
estimate, losses) come from their own seed, so repeated closed-loop flights of one world can
be different searches; without it every flight of a scenario hears one fading sequence."""

from __future__ import annotations

import json
import time

import numpy as np
import pytest
from sitl_testlib import FAST_SCENARIO, start_sitl

from sitl.cli.mission import MissionFileError, load_mission
from sitl.link.sink import LINK_STREAM_KEY
from sitl.world import load_scenario


def _record(tmp_path, name, *extra, slots=6):
    rec = tmp_path / f"{name}.jsonl"
    sp = start_sitl("--lora-link", "python", "--record", str(rec), *extra)
    try:
        deadline = time.monotonic() + 20.0
        while time.monotonic() < deadline:
            rows = [json.loads(x) for x in rec.read_text().splitlines() if x.strip()] if rec.exists() else []
            if len(rows) >= slots:
                break
            time.sleep(0.05)
    finally:
        assert sp.stop() == 0
    assert len(rows) >= slots, rows
    return rows[:slots]


def _replayed(rows, seed):
    """The registers the link draws at the recorded positions from generator (seed, LINK_STREAM_KEY)."""
    channel = load_scenario(FAST_SCENARIO).build_channel()
    rng = np.random.default_rng(np.random.SeedSequence([seed, LINK_STREAM_KEY]))
    out = []
    for r in rows:
        p = channel.sample(np.array(r["pos_enu_m"], dtype=float)[None], rng)
        out.append((int(p.pkt_rssi[0]), int(p.pkt_snr[0])))
    return out


def _registers(rows):
    return [(r["lora"]["pkt_rssi"], r["lora"]["pkt_snr"]) for r in rows]


def test_the_link_seed_alone_sets_the_fading_sequence(tmp_path):
    scenario_seed = load_scenario(FAST_SCENARIO).seed
    own = _record(tmp_path, "own")
    other = _record(tmp_path, "other", "--link-seed", "12345")
    assert _registers(own) == _replayed(own, scenario_seed)  # default: the scenario's seed
    assert _registers(other) == _replayed(other, 12345)
    assert _registers(own) != _registers(other)
    # the world is the same: the person and the mean power where the drone waits
    assert own[0]["person_en_m"] == other[0]["person_en_m"]
    assert own[0]["mean_power_dbm"] == pytest.approx(other[0]["mean_power_dbm"])


def test_a_missions_link_seed_must_be_a_whole_number(tmp_path):
    ok = tmp_path / "ok.toml"
    ok.write_text(f'scenario = "{FAST_SCENARIO}"\nlink_seed = 3\n')
    assert load_mission(str(ok))["link_seed"] == 3
    bad = tmp_path / "bad.toml"
    bad.write_text(f'scenario = "{FAST_SCENARIO}"\nlink_seed = "three"\n')
    with pytest.raises(MissionFileError, match="bad.toml: key 'link_seed': a whole number"):
        load_mission(str(bad))
