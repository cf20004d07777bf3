import subprocess
import sys

import gymnasium as gym

import stressbot_gym
from stressbot_gym.registration import SCENARIOS, register_envs


def test_register_is_idempotent():
    before = {k: gym.registry[k] for k in stressbot_gym.registered_ids()}
    register_envs()
    register_envs()
    for k, spec in before.items():
        assert gym.registry[k] is spec


def test_paper_ids_are_versioned_and_time_limited():
    for env_id in SCENARIOS:
        spec = gym.spec(env_id)
        assert env_id.endswith("-v0")
        assert spec.max_episode_steps and spec.max_episode_steps > 0


def test_make_without_prior_import():
    code = (
        "import gymnasium as gym; e = gym.make('stressbot_gym:StressBot-Paper6-v0'); "
        "print(e.reset(seed=0)[0].shape)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "(48,)"
