"""The env/policy contract: the frozen state snapshot and the one observation encoder."""

from __future__ import annotations

import dataclasses

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.envs import EnvState, StressBotEnv, encode_observation


@pytest.mark.parametrize("collision", ["stop", "pass"])
def test_env_observations_are_the_encoders_bit_for_bit(collision: str) -> None:
    env = StressBotEnv(**{"n_robots": 5, "arena_size": (8.0, 6.0), "collision": collision})
    obs, _ = env.reset(seed=4)
    rng = np.random.default_rng(0)
    for _ in range(30):
        s = env.snapshot()
        expected = encode_observation(s.positions, s.headings, s.goals, env.scenario.arena_size)
        clip = collision == "pass"
        raw = encode_observation(s.positions, s.headings, s.goals, env.scenario.arena_size, clip=clip)
        assert obs.dtype == np.float32 and np.array_equal(obs, raw)
        assert np.array_equal(np.clip(obs, -1, 1), expected)
        obs, *_ = env.step((int(rng.integers(env.scenario.n_groups)), np.array([rng.uniform(0, 3.5)])))


def test_encoder_takes_leading_batch_dimensions() -> None:
    rng = np.random.default_rng(1)
    P, H, G = rng.uniform(0, 10, (3, 4, 6, 2)), rng.uniform(0, 6, (3, 4, 6)), rng.uniform(0, 10, (3, 4, 6, 2))
    batch = encode_observation(P, H, G, (10.0, 10.0))
    assert batch.shape == (3, 4, 48) and batch.dtype == np.float32
    for i in range(3):
        for j in range(4):
            assert np.array_equal(batch[i, j], encode_observation(P[i, j], H[i, j], G[i, j], (10.0, 10.0)))
    cs = np.stack((np.cos(H), np.sin(H)), axis=-1)
    assert np.array_equal(batch, encode_observation(P, H, G, (10.0, 10.0), cos_sin=cs))
    # Robot-major layout: features of robot j at 8j .. 8j+7.
    one = encode_observation(P[0, 0], H[0, 0], G[0, 0], (10.0, 10.0)).reshape(6, 8)
    np.testing.assert_allclose(one[:, 0:2], np.clip(P[0, 0] / 5.0 - 1.0, -1, 1), atol=1e-6)
    np.testing.assert_allclose(one[:, 2], np.cos(H[0, 0]), atol=1e-6)


def test_snapshot_is_frozen_read_only_and_stays_valid() -> None:
    env = gym.make("StressBot-Random5-v0")
    with pytest.raises(ValueError, match="reset"):
        env.unwrapped.snapshot()
    _, info = env.reset(seed=0)
    s0 = env.unwrapped.snapshot()
    assert isinstance(s0, EnvState) and s0.steps == 0 and s0.travel == 0.0
    assert s0.scenario is env.unwrapped.scenario and s0.robot is env.unwrapped.scenario.robot
    np.testing.assert_array_equal(s0.positions, info["positions"])
    np.testing.assert_array_equal(s0.goals, info["goals"])
    for arr in (s0.positions, s0.headings, s0.goals):
        assert not arr.flags.writeable
    with pytest.raises(dataclasses.FrozenInstanceError):
        s0.steps = 3  # type: ignore[misc]
    before = s0.positions.copy(), s0.headings.copy()
    _, _, _, _, info = env.step((1, np.array([2.0])))
    s1 = env.unwrapped.snapshot()
    assert s1.steps == 1 and s1.travel == info["travel"]
    np.testing.assert_array_equal(s1.positions, info["positions"])
    assert np.array_equal(s0.positions, before[0]) and np.array_equal(s0.headings, before[1])


def test_encoder_keeps_goal_features_between_states() -> None:
    from stressbot_gym.envs.observation import ObservationEncoder

    rng = np.random.default_rng(2)
    G = rng.uniform(0, 10, (2, 4, 2))
    enc = ObservationEncoder((10.0, 12.0))
    with pytest.raises(ValueError, match="set_goals"):
        enc.encode(G, np.zeros((2, 4)))
    enc.set_goals(G)
    for _ in range(3):
        P, H = rng.uniform(0, 10, (2, 4, 2)), rng.uniform(0, 6, (2, 4))
        assert np.array_equal(enc.encode(P, H), encode_observation(P, H, G, (10.0, 12.0)))
