"""Checks over every registered id, in the spirit of gymnasium's tests/envs/test_envs.py."""

import pickle

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import stressbot_gym
from stressbot_gym.envs.adapters import BoxAction, DiscreteAction
from stressbot_gym.registration import rl_option_ids

IDS = stressbot_gym.registered_ids()
RL_IDS = rl_option_ids()
"""The RL option ids (EgoSafe, PathSafe): the determinism and pickle checks cover them too."""


def _rollout(env, seed, n_steps):
    obs, info = env.reset(seed=seed)
    env.action_space.seed(seed)
    out = [(obs, info["positions"], info["headings"])]
    for _ in range(n_steps):
        obs, rew, term, trunc, info = env.step(env.action_space.sample())
        out.append((obs, info["positions"], info["headings"], rew, term, trunc, info["collisions"]))
        if term or trunc:
            break
    return out


def _assert_same(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        for u, v in zip(x, y, strict=True):
            np.testing.assert_array_equal(u, v)


@pytest.mark.parametrize("env_id", IDS)
def test_gymnasium_check_env(env_id):
    env = gym.make(env_id)
    check_env(env.unwrapped, skip_render_check=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
@pytest.mark.parametrize("adapter", [DiscreteAction, BoxAction])
def test_sb3_check_env_on_adapted_view(env_id, adapter):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = adapter(gym.make(env_id))
    sb3_check_env(env, warn=True)
    env.close()


@pytest.mark.parametrize("env_id", IDS)
def test_makeable_with_namespace_prefix(env_id):
    env = gym.make(f"stressbot_gym:{env_id}")
    assert env.spec.max_episode_steps == gym.spec(env_id).max_episode_steps > 0
    env.close()


@pytest.mark.parametrize("env_id", [*IDS, *RL_IDS])
def test_determinism_50_steps(env_id):
    a = _rollout(gym.make(env_id), seed=123, n_steps=50)
    b = _rollout(gym.make(env_id), seed=123, n_steps=50)
    _assert_same(a, b)


@pytest.mark.parametrize("env_id", [*IDS, *RL_IDS])
def test_pickle_round_trip(env_id):
    env = gym.make(env_id)
    env.reset(seed=7)
    env.action_space.seed(7)
    for _ in range(5):
        env.step(env.action_space.sample())
    clone = pickle.loads(pickle.dumps(env))
    actions = [env.action_space.sample() for _ in range(20)]
    for act in actions:
        r1 = env.step(act)
        r2 = clone.step(act)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1:4] == r2[1:4]
        np.testing.assert_array_equal(r1[4]["positions"], r2[4]["positions"])


@pytest.mark.parametrize("env_id", IDS)
def test_info_contract(env_id):
    env = gym.make(env_id)
    _, info = env.reset(seed=0)
    sc = env.unwrapped.scenario
    n = sc.n_robots
    for key in ("misfires", "realised_drive", "realised_turn", "at_goal", "distances"):
        assert info[key].shape == (n,)
    for key, shape in (("positions", (n, 2)), ("headings", (n,)), ("goals", (n, 2))):
        assert info[key].shape == shape and info[key].dtype == np.float64
    assert info["collisions"] == 0 and info["travel"] == 0.0
    g = int(np.argmax(sc.groups.sum(axis=1)))
    _, _, _, _, info = env.step((g, 1.0))
    assert {k for k in info if k.startswith("reward_")} == {
        "reward_progress",
        "reward_effort",
        "reward_collision",
        "reward_success",
    }
    assert info["travel"] > 0 or info["collisions"] > 0
    assert sc.groups.shape == (sc.n_groups, n)
    assert sc.turning_radius.shape == (n,)
    assert len(sc.arena_size) == 2 and sc.u_max > 0 and sc.goal_tolerance > 0


# --------------------------------------------------------------------------- RL option ids (EgoSafe)
@pytest.mark.parametrize("env_id", RL_IDS)
def test_rl_option_ids_pass_both_env_checkers(env_id):
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make(env_id)
    check_env(env, skip_render_check=True)
    sb3_check_env(env, warn=True)
    env.close()
