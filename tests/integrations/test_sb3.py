"""The SB3 VecEnv adapter: equal to DummyVecEnv, and working under VecNormalize, VecMonitor and PPO."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from stable_baselines3 import PPO
from stable_baselines3.common.vec_env import DummyVecEnv, VecMonitor, VecNormalize

from stressbot_gym.integrations.sb3 import StressBotSB3VecEnv, make_sb3_vec_env


@pytest.mark.parametrize("env_id", ["StressBot-TwoRobots-Discrete-v0", "StressBot-Random5Easy-Box-v0"])
def test_equals_dummy_vec_env(env_id: str) -> None:
    N = 4
    ours = make_sb3_vec_env(env_id, N, max_episode_steps=9)
    ref = DummyVecEnv([lambda: gym.make(env_id, max_episode_steps=9) for _ in range(N)])
    ours.seed(3)
    ref.seed(3)
    np.testing.assert_array_equal(ours.reset(), ref.reset())
    ours.action_space.seed(0)
    ends = 0
    for _ in range(25):
        a = np.stack([ours.action_space.sample() for _ in range(N)])
        o1, r1, d1, i1 = ours.step(a)
        o2, r2, d2, i2 = ref.step(a)
        np.testing.assert_array_equal(o1, o2)
        np.testing.assert_array_equal(r1, r2)
        np.testing.assert_array_equal(d1, d2)
        for i in np.flatnonzero(d2):
            np.testing.assert_array_equal(i1[i]["terminal_observation"], i2[i]["terminal_observation"])
            assert i1[i]["TimeLimit.truncated"] == i2[i]["TimeLimit.truncated"]
            assert i1[i]["is_success"] == i2[i]["is_success"]
            ends += 1
    assert ends >= N  # the short limit crossed episode ends


def test_wrappers_and_ppo_run() -> None:
    venv = VecNormalize(VecMonitor(make_sb3_vec_env("StressBot-OneRobot-Discrete-v0", 16)))
    model = PPO("MlpPolicy", venv, n_steps=16, batch_size=64, n_epochs=1, seed=0, device="cpu")
    model.learn(total_timesteps=16 * 16 * 2)
    assert model.num_timesteps >= 512
    obs = venv.reset()
    assert obs.shape == (16, 8)


def test_rejects_what_sb3_cannot_use() -> None:
    with pytest.raises(ValueError, match="Tuple"):
        make_sb3_vec_env("StressBot-OneRobot-v0", 2)
    with pytest.raises(ValueError, match="same_step"):
        StressBotSB3VecEnv(
            gym.make_vec("StressBot-OneRobot-Discrete-v0", 2, vectorization_mode="vector_entry_point")
        )
