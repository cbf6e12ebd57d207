"""The gymnasium environments: spec conformance, episode rules, batched agreement, throughput."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import policies
from policies import features as F
from policies.api import Move
from policies.batched import BatchedLoRaSAR
from policies.env import LoRaSAREnv
from policies.tasks import TaskError, make_task


@pytest.fixture(scope="module")
def canyon_task():
    return make_task("canyon")


@pytest.mark.parametrize("env_id", policies.ENV_IDS)
def test_check_env_on_every_registered_id(env_id, canyon_task):
    env = gym.make(env_id, history_len=4)
    env.reset(seed=0, options={"task": canyon_task})
    check_env(env.unwrapped, skip_render_check=True)
    assert env_id in gym.registry


def test_observation_rows_carry_the_report_and_padding(canyon_task):
    env = LoRaSAREnv(history_len=3)
    obs, info = env.reset(seed=3, options={"task": canyon_task})
    assert obs.shape == (3, F.n_features(True))
    assert np.all(obs[:2] == 0.0)  # padding rows before the first slot
    assert obs[-1, F.COL_VALID] == 1.0 and obs[-1, F.N_COMMON + Move.H] == 1.0
    if info["received"]:
        assert obs[-1, F.COL_PRX] == pytest.approx((info["prx_dbm"] - F.PRX_OFFSET_DBM) / F.PRX_SCALE_DB, abs=1e-5)
    obs, _, _, _, info = env.step(int(Move.N))
    assert obs[-1, F.COL_NORTH] == pytest.approx(0.040, abs=1e-6)  # 40 m north of the start, in km
    assert obs[-1, F.N_COMMON + Move.N] == 1.0
    assert obs[-2, F.N_COMMON + Move.H] == 1.0


def test_hover_within_radius_terminates_and_hover_elsewhere_does_not():
    person = (400.0, 0.0)
    task = make_task("plain", person_en_m=person, start_en_m=(0.0, 0.0))
    env = LoRaSAREnv()
    env.reset(seed=0, options={"task": task})
    _, _, term, trunc, _ = env.step(int(Move.H))
    assert not term and not trunc
    slots = 1
    for _ in range(9):  # 9 x 40 m east = 360 m, 40 m from the person
        _, _, term, _, info = env.step(int(Move.E))
        slots += 1
        assert not term
    assert info["distance_m"] == pytest.approx(40.0)
    _, _, term, _, _ = env.step(int(Move.H))
    assert term and slots + 1 == 11 and env.slot == 11  # (the env's own count: hover, 9 moves, the found hover)


class _Command:
    """A policy that always sends one velocity command (for :func:`policies.rollout.run_episode`)."""

    name = "command"

    def __init__(self, vel_en_m_s):
        self.vel = vel_en_m_s

    def reset(self, ctx, seed=None):
        pass

    def act(self, history):
        from policies.api import Command

        return Command(self.vel)

    def estimate(self):
        return None


@pytest.mark.parametrize("frac, rollout_frac", [(np.float32(0.1), 0.1), (0.05, 0.05), (0.0, 0.0)])
def test_continuous_hover_holds_the_drone_still_as_the_evaluation_loop_does(frac, rollout_frac):
    from policies.env import LoRaSARContinuousEnv
    from policies.rollout import run_episode

    for north, found in ((48.0, True), (120.0, False)):  # inside and outside the found radius
        task = make_task("plain", person_en_m=(0.0, 0.0), start_en_m=(0.0, north), max_slots=2)
        env = LoRaSARContinuousEnv()
        env.reset(seed=0, options={"task": task})
        obs, _, term, _, info = env.step(np.array([0.5, frac], dtype=np.float32))  # heading north
        assert np.allclose(info["pos_en_m"], (0.0, north), atol=1e-9) and term == found
        assert np.all(obs[-1, F.N_COMMON:] == 0.0)  # the last commanded velocity: none
        res = run_episode(_Command((0.0, rollout_frac * task.speed_m_s)), task, seed=0, max_slots=1)
        assert np.allclose(res.pos_en_m[-1], info["pos_en_m"]) and res.found == found
        batched = BatchedLoRaSAR(1, tasks=[task], discrete=False)
        batched.reset(seed=[0])
        obs_b, _, term_b, _, info_b = batched.step(np.array([[0.5, frac]], dtype=np.float32))
        assert np.array_equal(info_b["final_obs"][0] if found else obs_b[0], obs)  # found: auto-reset
        assert term_b[0] == term and np.array_equal(info_b["pos_en_m"][0], info["pos_en_m"])


def test_loss_probability_must_be_a_probability():
    for bad in (1.5, -0.3, float("nan")):
        with pytest.raises(TaskError, match=r"'loss_probability' must be in \[0, 1\]"):
            make_task("plain", loss_probability=bad)
        with pytest.raises(TaskError, match="loss_probability"):
            LoRaSAREnv(task_options={"loss_probability": bad}).reset(seed=0)
    assert make_task("plain", loss_probability=1.0).loss_probability == 1.0


def test_truncation_at_max_slots():
    task = make_task("plain", max_slots=5)
    env = LoRaSAREnv()
    env.reset(seed=0, options={"task": task})
    out = [env.step(int(Move.W))[2:4] for _ in range(5)]
    assert out[-1] == (False, True) and all(o == (False, False) for o in out[:-1])


def test_power_reward_is_normalised_between_floor_and_peak():
    r = F.power_reward(np.array([-130.0, -95.0, -60.0, np.nan]), np.array([True, True, True, False]),
                       -130.0, -60.0)
    assert r == pytest.approx([0.0, 0.5, 1.0, 0.0])


def test_reset_options_choose_the_task_and_reject_unknown_keys():
    env = LoRaSAREnv()
    _, info = env.reset(seed=0, options={"scenario": "plain", "person_en_m": (1000.0, 0.0)})
    assert info["distance_m"] == pytest.approx(1000.0)
    with pytest.raises(TaskError, match="bogus"):
        env.reset(seed=0, options={"scenario": "plain", "bogus": 1})


def test_bearing_start_keeps_the_range_and_is_seeded(canyon_task):
    env = LoRaSAREnv(start_mode="bearing")
    _, a = env.reset(seed=5, options={"task": canyon_task})
    _, b = env.reset(seed=5, options={"task": canyon_task})
    _, c = env.reset(seed=6, options={"task": canyon_task})
    assert a["distance_m"] == pytest.approx(canyon_task.start_distance_m)
    assert np.allclose(a["pos_en_m"], b["pos_en_m"]) and not np.allclose(a["pos_en_m"], c["pos_en_m"])


@pytest.mark.parametrize("discrete", [True, False])
def test_batched_env_agrees_with_single_env(discrete, canyon_task):
    n, seeds = 3, [11, 12, 13]
    plain = make_task("plain")
    tasks = [canyon_task, plain, canyon_task]
    batched = BatchedLoRaSAR(n, tasks=tasks, start_mode="bearing", discrete=discrete, history_len=5,
                             reward_mode="shaped")
    obs_b, _ = batched.reset(seed=seeds)
    env_id = "LoRaSAR-v0" if discrete else "LoRaSARContinuous-v0"
    singles = [gym.make(env_id, history_len=5, start_mode="bearing", reward_mode="shaped").unwrapped
               for _ in range(n)]
    obs_s = [e.reset(seed=s, options={"task": t})[0] for e, s, t in zip(singles, seeds, tasks, strict=True)]
    assert np.array_equal(obs_b, np.stack(obs_s))
    rng = np.random.default_rng(0)
    for _ in range(20):
        acts = rng.integers(0, 5, n) if discrete else rng.uniform([-1, 0], [1, 1], (n, 2)).astype(np.float32)
        obs_b, r_b, term_b, trunc_b, _ = batched.step(acts)
        outs = [e.step(a) for e, a in zip(singles, acts, strict=True)]
        assert np.array_equal(obs_b, np.stack([o[0] for o in outs]))
        assert np.allclose(r_b, [o[1] for o in outs], atol=1e-5)
        assert list(term_b) == [o[2] for o in outs] and list(trunc_b) == [o[3] for o in outs]


def test_batched_autoreset_reports_final_observation():
    task = make_task("plain", max_slots=3)
    b = BatchedLoRaSAR(4, tasks=[task], task_index=[0, 0, 0, 0])
    b.reset(seed=1)
    for _ in range(2):
        _, _, _, trunc, info = b.step(np.full(4, int(Move.E)))
        assert not trunc.any()
    obs, _, _, trunc, info = b.step(np.full(4, int(Move.E)))
    assert trunc.all() and info["final_obs"].shape == (4, 8, 11)
    assert np.all(info["episode_slots"] == 3) and np.all(b.slot == 0)
    assert np.all(obs[:, -1, F.COL_EAST] == 0.0) and np.allclose(info["final_obs"][:, -1, F.COL_EAST], 0.12)


def test_batched_throughput_exceeds_target():
    import time

    task = make_task("canyon")
    b = BatchedLoRaSAR(20000, tasks=[task], task_index=np.zeros(20000, dtype=int))
    b.reset(seed=0)
    acts = np.random.default_rng(0).integers(0, 5, (5, 20000))
    b.step(acts[0])
    t0 = time.process_time()  # CPU time of this process: the target is per core, whatever else runs
    for a in acts[1:]:
        b.step(a)
    rate = 4 * 20000 / max(time.process_time() - t0, 1e-9)
    assert rate > 1e5, f"{rate:.0f} drone-slots/s per core"
