"""Review r34 of the gymnasium environment (out/r34/review_env.md), items 1, 2, 3, 5 and 7."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import policies  # noqa: F401  (registers the gym ids)
from policies.api import Move
from policies.batched import BatchedLoRaSAR
from policies.env import LoRaSARContinuousEnv, LoRaSAREnv, draw_start
from policies.tasks import TaskError, make_task

# -- item 1: task overrides are range-checked as the scenario loader checks a file's keys ---------

BAD_OPTIONS = [
    ("speed_m_s", 0), ("speed_m_s", -20), ("speed_m_s", 41.0), ("speed_m_s", float("inf")), ("speed_m_s", "20"),
    ("slot_s", 0), ("slot_s", 61.0), ("slot_s", 0.2),  # 0.2 s cannot hold the beacon and the REPORT
    ("max_slots", 0), ("max_slots", -5), ("max_slots", 2.7), ("max_slots", 100_001), ("max_slots", True),
    ("found_radius_m", -1), ("found_radius_m", 0.5), ("found_radius_m", 5001.0),
    ("altitude_m", -100), ("altitude_m", 5.0), ("altitude_m", 2001.0), ("altitude_m", float("nan")),
    ("fence_radius_m", -1), ("fence_radius_m", 0), ("fence_radius_m", float("nan")), ("fence_radius_m", 1e5),
    ("person_en_m", (50000.0, 0.0)), ("person_en_m", "abc"), ("person_en_m", (1.0, 2.0, 3.0)),
    ("start_en_m", (float("nan"), 0.0)), ("start_en_m", "abc"),
    ("loss_probability", "x"), ("loss_probability", 1.5),
    ("seed", "x"), ("seed", -1), ("seed", 1.5), ("shadow_seed", "x"), ("shadow_seed", -3), ("shadow_seed", 2.5),
    ("radio", {"bogus": 1}), ("radio", {"n_los": -1.0}), ("radio", {"n_los": "2"}), ("radio", {"sf": 10}),
    ("radio", 5),
]


@pytest.mark.parametrize(("key", "value"), BAD_OPTIONS, ids=[f"{k}={v!r}" for k, v in BAD_OPTIONS])
def test_a_bad_task_override_is_a_value_error_naming_the_option(key, value):
    assert issubclass(TaskError, ValueError)
    with pytest.raises(TaskError, match=key):
        make_task("plain", **{key: value})
    env = LoRaSAREnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match=key):
        env.reset(seed=0, options={key: value})


def test_the_error_gives_the_loaders_range_and_the_value():
    with pytest.raises(TaskError, match=r"'speed_m_s' = 0.*out of range \[0.5, 40.0\]"):
        make_task("plain", speed_m_s=0)
    with pytest.raises(TaskError, match=r"'max_slots' = 0.*out of range \[1, 100000\]"):
        make_task("plain", max_slots=0)
    with pytest.raises(TaskError, match=r"'person_en_m'.*outside the scenario's search area"):
        make_task("plain", person_en_m=(50000.0, 0.0))


def test_legitimate_overrides_still_build():
    t = make_task("plain", max_slots=np.int64(50), seed=np.int64(3), shadow_seed=np.int64(5),
                  speed_m_s=np.float32(10.0), slot_s=1, found_radius_m=40, altitude_m=120.0, loss_probability=0.5)
    assert (t.max_slots, t.scenario.seed, t.speed_m_s, t.slot_s, t.found_radius_m, t.altitude_m) == \
        (50, 3, 10.0, 1.0, 40.0, 120.0)
    assert isinstance(t.max_slots, int)
    assert make_task("plain", max_slots=60.0).max_slots == 60
    for radio in ({"n_los": 2.0, "tx_power_dbm": 10.0, "sigma_los_db": 4.5},  # train.py's radio variants' range
                  {"n_los": 2.6, "tx_power_dbm": 17.0, "sigma_los_db": 7.5, "sf": 9}):
        t = make_task("canyon", radio=radio, max_slots=60, start_en_m=(100.0, 200.0))
        assert t.scenario.radio.n_los == radio["n_los"] and t.start_en_m == (100.0, 200.0)
    t = make_task("canyon", radio=make_task("canyon").scenario.radio)
    assert t.scenario.radio.sf == 9


def test_an_env_is_still_usable_after_a_rejected_override():
    env = LoRaSAREnv()
    env.reset(seed=0)
    with pytest.raises(ValueError, match="speed_m_s"):
        env.reset(seed=0, options={"speed_m_s": 0.0})
    obs, info = env.reset(seed=0)
    assert obs.shape == env.observation_space.shape and np.isfinite(info["distance_m"])


# -- item 2: the batched env checks the whole continuous batch before it moves a drone -------------

def _batched_pair(discrete: bool):
    tasks = [make_task("plain"), make_task("canyon"), make_task("plain").with_shadow_seed(3)]
    envs = [BatchedLoRaSAR(3, tasks=tasks, discrete=discrete) for _ in range(2)]
    for e in envs:
        e.reset(seed=[3, 11, 42])
    return envs


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_a_non_finite_continuous_action_leaves_the_batch_untouched(bad):
    env, twin = _batched_pair(discrete=False)
    ok = np.array([[0.0, 1.0], [1.0, 1.0], [0.5, 1.0]], dtype=np.float32)
    env.step(ok)
    twin.step(ok)
    pos, slot, rows = env.pos_en_m.copy(), env.slot.copy(), env.rows.copy()
    acts = ok.copy()
    acts[1, 0] = bad
    with pytest.raises(ValueError, match=r"finite.*drone\(s\) \[1\]"):
        env.step(acts)
    assert np.array_equal(env.pos_en_m, pos) and np.array_equal(env.slot, slot) and np.array_equal(env.rows, rows)
    for _ in range(3):  # still usable, and exactly as if the bad batch had never come
        a, b = env.step(ok), twin.step(ok)
        assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
    assert np.all(np.isfinite(env.pos_en_m))


def test_a_misshapen_continuous_batch_is_a_clear_error():
    env, _ = _batched_pair(discrete=False)
    for acts in (np.zeros(6), np.zeros((3, 3)), np.zeros((2, 2)), [["a", "b"]] * 3):
        with pytest.raises(ValueError, match="continuous actions"):
            env.step(acts)
    assert np.all(env.slot == 0)


# -- item 3: discrete actions are integers in 0..4, never truncated --------------------------------

@pytest.mark.parametrize("bad", [-0.5, 1.9, 2.0, np.float64(2.0), True, np.bool_(False), "3", np.array([2]),
                                 np.array(2.0), 5, -1, np.int64(7), None])
def test_a_discrete_action_that_is_not_an_integer_in_range_is_rejected(bad):
    env = LoRaSAREnv()
    env.reset(seed=0)
    pos = env.pos_en_m.copy()
    with pytest.raises(ValueError, match="action"):
        env.step(bad)
    assert np.array_equal(env.pos_en_m, pos) and env.slot == 0


@pytest.mark.parametrize("good", [int(Move.W), np.int64(1), np.int32(1), np.uint8(1), np.array(1)])
def test_integer_discrete_actions_are_accepted(good):
    env = LoRaSAREnv()
    env.reset(seed=0)
    start = env.pos_en_m.copy()
    env.step(good)
    assert env.pos_en_m - start == pytest.approx([-40.0, 0.0])


def test_batched_discrete_actions_must_be_integers_of_shape_n():
    env, twin = _batched_pair(discrete=True)
    for acts in (np.array([0.9, 3.7, -0.4]), np.array([True, False, True]), np.array([[0], [1], [2]]),
                 np.array([0, 1]), np.array([0, 5, 1]), np.array([-1, 0, 1]), ["0", "1", "2"]):
        with pytest.raises(ValueError, match="discrete actions"):
            env.step(acts)
    assert np.all(env.slot == 0)
    for acts in (np.array([0, 1, 4]), [0, 1, 4], np.array([0, 1, 4], dtype=np.int8)):
        a, b = env.step(acts), twin.step(np.array([0, 1, 4]))
        assert np.array_equal(a[0], b[0])


@pytest.mark.parametrize("env_id", ["LoRaSAR-v0", "LoRaSARContinuous-v0"])
def test_check_env_still_passes(env_id):
    check_env(gym.make(env_id).unwrapped, skip_render_check=True)
    env = gym.make(env_id)
    env.reset(seed=0)
    env.action_space.seed(0)
    for _ in range(5):
        env.step(env.action_space.sample())  # Discrete.sample() gives np.int64


# -- item 5: the bearing start's fallback is documented and reported -------------------------------

def test_the_bearing_fallback_is_documented_and_in_the_reset_info():
    doc = LoRaSAREnv.__doc__
    assert "falls back" in doc or "fall back" in doc
    assert "start_fallback" in doc
    task = make_task("plain", person_en_m=(14900.0, 0.0), start_en_m=(-14900.0, 0.0))
    env = LoRaSAREnv(start_mode="bearing")
    flags = []
    for s in range(40):
        _, info = env.reset(seed=s, options={"task": task})
        flags.append(info["start_fallback"])
        if info["start_fallback"]:
            assert np.array_equal(env.start_en_m, [-14900.0, 0.0])
        else:
            assert np.hypot(*env.start_en_m) <= task.fence_radius_m
    assert any(flags) and not all(flags)
    _, info = env.reset(seed=0, options={"task": make_task("canyon")})
    assert info["start_fallback"] is False
    _, info = LoRaSAREnv().reset(seed=0)
    assert info["start_fallback"] is False


def test_the_start_distribution_is_unchanged():
    from policies.env import draw_start_checked

    task = make_task("plain", person_en_m=(14900.0, 0.0), start_en_m=(-14900.0, 0.0))
    a, b = np.random.default_rng(7), np.random.default_rng(7)
    for _ in range(50):
        p, _ = draw_start_checked(task, "bearing", a)
        assert np.array_equal(p, draw_start(task, "bearing", b))


# -- item 7: render_mode -----------------------------------------------------------------------------

@pytest.mark.parametrize("cls", [LoRaSAREnv, LoRaSARContinuousEnv])
def test_an_unsupported_render_mode_is_refused_at_construction(cls):
    assert cls.metadata["render_modes"] == ["rgb_array"]  # (the thirty-fifth round added it)
    for mode in ("human", "ansi", "rgb"):
        with pytest.raises(ValueError, match="render_mode"):
            cls(render_mode=mode)
    env = cls()
    env.reset(seed=0)
    assert env.render_mode is None and env.render() is None


def test_gym_make_with_a_render_mode_is_refused():
    # (since the thirty-fifth round "human" is gymnasium's own: make wraps the rgb_array frames)
    with pytest.raises(ValueError, match="render_mode"), pytest.warns(UserWarning):
        gym.make("LoRaSAR-v0", render_mode="ansi")
