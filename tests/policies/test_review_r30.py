"""Regressions for review r30's defects 2-5 (out/r30/review_pol.md): the weights cache's kind
check, the shadow cache's key, a repeated ``LearnedPolicy.act`` call, greedy's cooldown."""

from __future__ import annotations

import copy
from dataclasses import replace

import numpy as np
import pytest

import policies
import policies.tasks as tasks
from policies.api import Move, SearchContext, SlotObservation
from policies.greedy import GreedyPolicy
from policies.learned import DEFAULT_WEIGHTS, WeightsError
from policies.learned.net import PolicyNet, save_weights
from policies.tasks import make_task

# -- defect 2: the weights cache checks the kind on every load ------------------------------------

def test_a_cached_weights_file_is_still_refused_for_the_other_kind(tmp_path, monkeypatch):
    meta_file = tmp_path / "m.pt"
    save_weights(meta_file, PolicyNet(), "meta")
    first = policies.make("meta", weights=meta_file)  # now in the cache, loaded as meta
    with pytest.raises(WeightsError, match=r"m\.pt: holds a 'meta' policy, expected 'rl'"):
        policies.make("rl", weights=meta_file)
    monkeypatch.chdir(tmp_path)
    with pytest.raises(WeightsError, match=r"m\.pt: holds a 'meta' policy, expected 'rl'"):
        policies.make("rl", weights="m.pt")
    # a relative and an absolute name of one file are one cache entry
    assert policies.make("meta", weights="m.pt").net is first.net


def test_rl_refuses_the_shipped_meta_weights_after_meta_was_loaded():
    policies.make("meta")
    with pytest.raises(WeightsError, match=r"meta\.pt: holds a 'meta' policy, expected 'rl'"):
        policies.make("rl", weights=DEFAULT_WEIGHTS["meta"].resolve())
    policies.make("rl")
    with pytest.raises(WeightsError, match=r"rl\.pt: holds a 'rl' policy, expected 'meta'"):
        policies.make("meta", weights=DEFAULT_WEIGHTS["rl"].resolve())


# -- defect 3: a shadow-cache hit is only ever the entry built for that very channel ---------------

def test_a_reused_channel_id_does_not_hand_a_task_another_channels_shadow_copy(monkeypatch):
    task = make_task("plain", max_slots=20)
    other_channel = copy.copy(task.channel)  # another map: here, another radio
    other_channel.radio = replace(task.channel.radio, tx_power_dbm=task.channel.radio.tx_power_dbm + 5.0)
    other = replace(task, channel=other_channel)
    tasks.clear_caches()
    # every channel gets the same id, as a freed map's id handed to a new map would
    monkeypatch.setattr(tasks, "id", lambda obj: 12345, raising=False)
    a = task.with_shadow_seed(7)
    b = other.with_shadow_seed(7)
    assert b.channel is not a.channel
    assert b.channel.radio.tx_power_dbm == other_channel.radio.tx_power_dbm
    assert a.channel.radio.tx_power_dbm == task.channel.radio.tx_power_dbm
    np.testing.assert_array_equal(b.channel.shadow.values, a.channel.shadow.values)  # same seed, same field
    # a hit on the same channel is still the cached copy
    assert task.with_shadow_seed(7).channel is task.with_shadow_seed(7).channel
    assert task.with_shadow_seed(7).channel.radio.tx_power_dbm == task.channel.radio.tx_power_dbm


# -- defect 4: a repeated act() call (no new slot) ------------------------------------------------

def _obs(t: int, prx: float, last: int) -> SlotObservation:
    return SlotObservation(slot=t, t_s=2.0 * t, pos_enu_m=(40.0 * t, 0.0, 300.0), received=True,
                           rssi_dbm=prx, snr_db=5.0, prx_dbm=prx, last_move=last)


def _cmd_key(cmd):
    return cmd.move, cmd.found, cmd.vel_en_m_s, cmd.info


@pytest.mark.parametrize("name", ["rl", "meta"])
def test_a_repeated_act_call_ingests_nothing_and_repeats_the_decision(name):
    hist = [_obs(t, -120.0 + 1.5 * t, int(Move.E) if t else int(Move.H)) for t in range(24)]
    ctx = SearchContext(start_enu_m=(0.0, 0.0), radio={"floor_dbm": -129.5})
    once = policies.make(name)
    once.reset(ctx, seed=1)
    again = policies.make(name)
    again.reset(ctx, seed=1)
    for k in range(1, len(hist) + 1):
        first = once.act(hist[:k])
        assert _cmd_key(again.act(hist[:k])) == _cmd_key(first)
        if k in (1, 2, 9, 20):  # asked again with the same history: at slot 0 and later
            assert _cmd_key(again.act(hist[:k])) == _cmd_key(first)
            assert _cmd_key(again.act(hist[:k])) == _cmd_key(first)
        assert again.seen == once.seen == k
        np.testing.assert_array_equal(again.window, once.window)
        np.testing.assert_array_equal(again.h, once.h)
    assert len(again.feats) == len(once.feats) == len(hist) - 1


# -- defect 5: greedy's cooldown after a failed look ----------------------------------------------

@pytest.mark.parametrize("cooldown", [1, 3, 12])
def test_greedy_waits_exactly_cooldown_slots_after_a_failed_look(cooldown):
    # no sense phase after the first, and a target every report meets: it declares whenever allowed
    pol = GreedyPolicy(seed=0, p_sense=0.0, target_dbm=-1000.0, cooldown_slots=cooldown)
    pol.reset(SearchContext(), seed=0)
    hist, declared = [], []
    for t in range(12 + 4 * (cooldown + 1) + 1):
        hist.append(SlotObservation(slot=t, t_s=2.0 * t, pos_enu_m=(0.0, 0.0, 300.0), received=True,
                                    rssi_dbm=-100.0, snr_db=5.0, prx_dbm=-100.0))
        if pol.act(hist).found:  # the look fails: the search goes on
            declared.append(t)
    assert declared[0] == 12 and len(declared) >= 3
    gaps = [b - a - 1 for a, b in zip(declared, declared[1:], strict=False)]
    assert gaps == [cooldown] * len(gaps), f"slots without a declaration between looks: {gaps}"
