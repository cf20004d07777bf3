"""Infos are numpy values of fixed shape (so every library can batch them); details on request."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from stressbot_gym.envs import StressBotEnv
from stressbot_gym.envs.stressbot import REWARD_INFO_KEYS
from stressbot_gym.registration import registered_ids
from stressbot_gym.scenarios import REWARD_PARTS


def _shapes(info: dict) -> dict:
    return {k: np.shape(v) for k, v in info.items()}


@pytest.mark.parametrize("env_id", registered_ids())
def test_every_value_is_numpy_with_a_shape_fixed_by_the_scenario(env_id):
    env = gym.make(env_id)
    env.action_space.seed(0)
    _, info = env.reset(seed=0)
    shapes = _shapes(info)
    for _ in range(20):
        info = env.step(env.action_space.sample())[4]
        assert all(isinstance(v, np.ndarray | np.generic) for v in info.values()), info
        assert _shapes(info) == shapes
    assert info["is_success"].dtype == np.bool_ and info["collisions"].dtype == np.int64
    assert "contacts" not in info and "reward_parts" not in info


def test_reward_keys_sum_to_the_reward():
    assert tuple(f"reward_{p}" for p in REWARD_PARTS) == REWARD_INFO_KEYS
    env = gym.make("StressBot-Random5-v0")
    env.reset(seed=1)
    env.action_space.seed(1)
    for _ in range(10):
        _, reward, _, _, info = env.step(env.action_space.sample())
        assert reward == pytest.approx(sum(info[k] for k in REWARD_INFO_KEYS))


def test_detailed_info_adds_contacts_and_reward_parts():
    env = StressBotEnv(
        n_robots=2, n_groups=2, starts=[(1, 1), (3, 1)], goals=[(5, 5), (6, 6)], headings=0.0,
        detailed_info=True,
    )  # fmt: skip
    _, info = env.reset(seed=0)
    assert info["contacts"] == ()
    info = env.step((1, 3.0))[4]  # robot 1 drives into robot 2
    assert info["collisions"] == 1 and len(info["contacts"]) == 1 and info["contacts"][0].robot == 0
    assert info["reward_parts"] == {
        p: info[f"reward_{p}"] for p in ("progress", "effort", "collision", "success")
    }
    with pytest.raises(TypeError, match="detailed_info must be True or False"):
        StressBotEnv(detailed_info=1)


@pytest.mark.parametrize("mode", ["sync", "async"])
def test_gymnasium_vector_envs_stack_infos_across_episode_ends(mode):
    envs = gym.make_vec("StressBot-OneRobot-Discrete-v0", num_envs=2, vectorization_mode=mode)
    envs.reset(seed=0)
    envs.action_space.seed(0)
    ends = 0
    for _ in range(120):  # the time limit is 50 steps, so both envs end and reset
        _, _, term, trunc, info = envs.step(envs.action_space.sample())
        ends += int(np.sum(term | trunc))
        assert info["is_success"].shape == (2,) and info["travel"].dtype == np.float64
        assert info["positions"].shape == (2, 1, 2)
    assert ends >= 2
    envs.close()
