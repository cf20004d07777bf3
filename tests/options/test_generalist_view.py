"""The generalist's view: member bits and actions padded to 8 groups, and the rung mixture."""

from __future__ import annotations

import dataclasses
import pickle

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.options.mixture import RungMixture, make_mixture_env
from stressbot_gym.options.rl_options import GENERALIST, RLOptions
from stressbot_gym.options.wrappers import PadGroupsAction, make_rl_env
from stressbot_gym.registration import MIXTURES, mixture_ids


def test_padded_rows_keep_the_rows_of_the_env_and_zero_the_absent_groups():
    plain = make_rl_env("StressBot-ThreeRobots-v0", GENERALIST, pad_robots=3, pad_groups=None)
    padded = make_rl_env("StressBot-ThreeRobots-v0", GENERALIST, pad_robots=5)
    a, _ = plain.reset(seed=3)
    b, _ = padded.reset(seed=3)
    a, b = a.reshape(3, -1), b.reshape(5, -1)
    assert a.shape[1] == 8 + 3 + 1 and b.shape[1] == 8 + 8 + 1
    np.testing.assert_array_equal(b[:3, :8], a[:, :8])  # goal, heading, the 3 real member bits
    np.testing.assert_array_equal(b[:3, 8:13], 0.0)  # groups 3 .. 7 have no member
    np.testing.assert_array_equal(b[:3, 13:], a[:, 8:])  # gaps, present
    np.testing.assert_array_equal(b[3:], 0.0)  # padding rows, present 0


def test_padded_action_mask_and_step():
    env = make_rl_env("StressBot-Random5Easy-v0", GENERALIST, pad_robots=5)
    inner = make_rl_env(
        "StressBot-Random5Easy-v0", dataclasses.replace(GENERALIST, pad_groups=None), pad_robots=5
    )
    env.reset(seed=1)
    inner.reset(seed=1)
    assert env.action_space == gym.spaces.Discrete(8 * 7)
    mask = env.action_masks()
    np.testing.assert_array_equal(mask[:21], inner.action_masks())
    assert not mask[21:].any()
    a = int(np.flatnonzero(mask)[-1])
    out, ref = env.step(a), inner.step(a)
    assert out[1:4] == ref[1:4]
    np.testing.assert_array_equal(env.unwrapped.positions, inner.unwrapped.positions)
    with pytest.raises(ValueError, match="activates group 3, but this env has 3 groups"):
        env.step(21)
    with pytest.raises(ValueError, match=r"action in \[0, 56\)"):
        env.step(56)


def test_pad_groups_checks():
    with pytest.raises(ValueError, match="pad_groups needs an egocentric observation"):
        RLOptions(pad_groups=8)
    with pytest.raises(ValueError, match="pad_groups must be a positive integer"):
        RLOptions(observation="egocentric", pad_groups=0)
    with pytest.raises(ValueError, match="pad_groups must be an integer >= the env's 3 groups"):
        make_rl_env("StressBot-ThreeRobots-v0", GENERALIST, pad_groups=2)
    with pytest.raises(TypeError, match="Discrete"):
        PadGroupsAction(gym.make("StressBot-ThreeRobots-v0"), 8)


def _masked_rollout(env: gym.Env, seed: int, n_steps: int) -> list:
    obs, info = env.reset(seed=seed)
    rng = np.random.default_rng(seed)
    out = [(obs, info["rung"])]
    for _ in range(n_steps):
        mask = env.unwrapped.action_masks()
        obs, reward, term, trunc, info = env.step(int(rng.choice(np.flatnonzero(mask))))
        out.append((obs, reward, term, trunc, info["rung"], info["positions"]))
        if term or trunc:
            break
    return out


@pytest.mark.parametrize("env_id", mixture_ids())
def test_mixture_ids_are_deterministic_and_pickle(env_id):
    a = _masked_rollout(gym.make(env_id), 11, 30)
    b = _masked_rollout(gym.make(env_id), 11, 30)
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)
    env = gym.make(env_id)
    env.reset(seed=2)
    clone = pickle.loads(pickle.dumps(env))
    mask = env.unwrapped.action_masks()
    np.testing.assert_array_equal(mask, clone.unwrapped.action_masks())
    act = int(np.flatnonzero(mask)[0])
    np.testing.assert_array_equal(env.step(act)[0], clone.step(act)[0])


@pytest.mark.parametrize("env_id", mixture_ids())
def test_mixture_draws_every_rung_with_its_own_limit(env_id):
    spec = MIXTURES[env_id]
    env = gym.make(env_id)
    assert env.spec.max_episode_steps is None  # each rung keeps its own
    seen = {env.reset(seed=s)[1]["rung"] for s in range(60)}
    assert seen == {env.unwrapped.rung_name(i) for i in range(len(spec.rungs))}
    obs, _ = env.reset(seed=0)
    assert env.observation_space.contains(obs)
    for (rid, over), inner in zip(spec.rungs, env.unwrapped.envs, strict=True):
        expected = over.get("max_episode_steps", gym.spec(rid).max_episode_steps)
        assert inner.spec.max_episode_steps == expected
        assert inner.unwrapped.scenario.n_robots <= 6


def test_mixture_refuses_bad_rungs_and_weights():
    with pytest.raises(ValueError, match="same spaces"):
        RungMixture(
            ["StressBot-ThreeRobots-v0", "StressBot-Random5Easy-v0"],
            dataclasses.replace(GENERALIST, pad_robots=None),
        )
    with pytest.raises(ValueError, match="weights must be 2"):
        RungMixture(["StressBot-ThreeRobots-v0"] * 2, dataclasses.replace(GENERALIST, pad_robots=5), [1.0])
    with pytest.raises(ValueError, match="non-empty"):
        RungMixture([], GENERALIST)
    with pytest.raises(TypeError, match="not scenario keywords"):
        make_mixture_env(["StressBot-ThreeRobots-v0"], options=GENERALIST, n_robots=3)
