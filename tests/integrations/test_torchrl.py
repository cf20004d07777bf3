"""TorchRL: ``GymEnv("stressbot_gym:<id>")`` for every adapter id, specs, batched infos."""

from __future__ import annotations

import warnings

import gymnasium as gym
import pytest
import torch
from torchrl.envs import GymEnv
from torchrl.envs.libs.gym import default_info_dict_reader
from torchrl.envs.utils import check_env_specs

from stressbot_gym.integrations.torchrl import INFO_KEYS, info_specs, make_env
from stressbot_gym.registration import adapter_ids


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        yield


def test_unknown_option_uses_pythons_wording_with_a_hint():
    with pytest.raises(TypeError, match="got an unexpected keyword argument 'frameskip'"):
        gym.make("StressBot-TwoRobots-Discrete-v0", frameskip=4)
    with pytest.raises(
        TypeError, match=r"unexpected keyword argument 'n_robot' \(did you mean 'n_robots'\?\)"
    ):
        gym.make("StressBot-v0", n_robot=3)


@pytest.mark.parametrize("env_id", [*adapter_ids(), "StressBot-ThreeRobots-EgoSafe-v0"])
def test_gymenv_for_every_adapter_id(env_id):
    env = GymEnv(f"stressbot_gym:{env_id}")
    check_env_specs(env)
    env.close()


def test_make_env_reads_typed_infos():
    env = make_env("StressBot-TwoRobots-Discrete-v0")
    check_env_specs(env)
    env.set_seed(0)
    td = env.rollout(5)
    assert td["next", "is_success"].dtype == torch.bool and td["next", "is_success"].shape == (5,)
    assert td["next", "travel"].dtype == torch.float64
    assert td["next", "collisions"].dtype == torch.int64
    assert (td["next", "travel"].diff() >= 0).all()  # cumulative distance


def test_default_info_dict_reader_with_the_specs_of_any_keys():
    keys = ["is_success", "travel", "distances", "reward_progress"]
    env = GymEnv("stressbot_gym:StressBot-ThreeRobots-Box-v0")
    env.set_info_dict_reader(
        default_info_dict_reader(keys, spec=info_specs("StressBot-ThreeRobots-Box-v0", keys))
    )
    check_env_specs(env)
    td = env.rollout(3)
    assert td["next", "distances"].shape == (3, 3)


def test_vector_gymenv_batches_every_info_key():
    env = make_env("StressBot-ObstaclesEasy-MultiDiscrete-v0", num_envs=2)
    check_env_specs(env)
    td = env.rollout(4, break_when_any_done=False)
    for key in (*INFO_KEYS, "positions", "reward_success"):
        assert td["next", key].shape[:2] == (2, 4), key
    env.close()


def test_native_ids_are_refused_with_the_reason():
    with pytest.raises(ValueError, match="not an adapter id"):
        make_env("StressBot-TwoRobots-v0")
