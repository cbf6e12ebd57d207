"""``render_mode="rgb_array"``: a frame of the search area from above (``policies.render``)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import policies  # noqa: F401 - registers the ids
from policies import render as R


@pytest.mark.parametrize("env_id", ["LoRaSAR-v0", "LoRaSARContinuous-v0"])
def test_check_env_with_rendering(env_id):
    check_env(gym.make(env_id, scenario="canyon", render_mode="rgb_array").unwrapped)


def _px(env, en_m):
    return R.FrameGeometry(env.task).pixel(en_m)


def test_a_frame_shows_the_drone_its_path_and_the_person_where_they_are():
    env = gym.make("LoRaSAR-v0", scenario="canyon", render_mode="rgb_array").unwrapped
    env.reset(seed=3)
    start = env.pos_en_m.copy()
    first = env.render()
    assert first.shape == (R.RENDER_PX, R.RENDER_PX, 3) and first.dtype == np.uint8
    for _ in range(12):
        env.step(0)  # east
    img = env.render()
    assert env.pos_en_m[0] > start[0] + 300.0
    r, c = _px(env, env.pos_en_m)
    assert np.array_equal(img[r, c], R.DRONE)
    mid = (start + env.pos_en_m) / 2.0
    r, c = _px(env, mid)
    assert np.array_equal(img[r, c], R.PATH) and not np.array_equal(first[r, c], R.PATH)
    r, c = _px(env, env.task.person_en_m)
    assert np.array_equal(img[r, c], R.PERSON)
    # north up, east right: a point north of the drone is a smaller row, east a larger column
    rn, cn = _px(env, env.pos_en_m + np.array([0.0, 500.0]))
    re, ce = _px(env, env.pos_en_m + np.array([500.0, 0.0]))
    r0, c0 = _px(env, env.pos_en_m)
    assert rn < r0 and cn == c0 and ce > c0 and re == r0


def test_the_background_is_drawn_once_per_task_and_no_render_mode_renders_nothing():
    env = gym.make("LoRaSAR-v0", scenario="plain", render_mode="rgb_array").unwrapped
    env.reset(seed=0)
    env.render()
    bg = env._render_bg
    env.step(2)
    env.render()
    assert env._render_bg is bg
    env.reset(seed=1, options={"shadow_seed": 4})  # another task: drawn again
    env.render()
    assert env._render_bg is not bg
    plain = gym.make("LoRaSAR-v0", scenario="plain").unwrapped
    plain.reset(seed=0)
    assert plain.render() is None


def test_a_lost_beacon_rims_the_drone_white():
    env = gym.make("LoRaSAR-v0", scenario="canyon", render_mode="rgb_array",
                   task_options={"loss_probability": 1.0}).unwrapped
    env.reset(seed=0)
    env.step(4)
    img = env.render()
    r, c = _px(env, env.pos_en_m)
    assert np.array_equal(img[r, c], R.DRONE) and np.array_equal(img[r - 3, c], R.WHITE)
