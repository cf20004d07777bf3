"""RLlib: ``register()`` makes the bare ids buildable in remote Ray workers."""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import ray

from stressbot_gym.integrations import rllib
from stressbot_gym.registration import adapter_ids, registered_ids, rl_option_ids

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope="module")
def cluster():
    old = os.environ.get("PYTHONPATH")
    os.environ["PYTHONPATH"] = str(ROOT) + (os.pathsep + old if old else "")  # workers run this checkout
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        yield
    finally:
        ray.shutdown()
        if old is None:
            del os.environ["PYTHONPATH"]
        else:
            os.environ["PYTHONPATH"] = old


def test_register_covers_every_id_and_checks_names():
    assert rllib.register() == [*registered_ids(), *adapter_ids(), *rl_option_ids()]
    with pytest.raises(ValueError, match="not registered"):
        rllib.register(["StressBot-Nope-v0"])


def test_a_remote_worker_builds_a_registered_id(cluster):
    rllib.register(["StressBot-TwoRobots-Discrete-v0"])

    @ray.remote
    def build(env_id: str) -> tuple:
        from ray.tune.registry import ENV_CREATOR, _global_registry

        env = _global_registry.get(ENV_CREATOR, env_id)({"n_bins": 5})
        obs, _ = env.reset(seed=0)
        return obs.shape, int(env.action_space.n)

    assert ray.get(build.remote("StressBot-TwoRobots-Discrete-v0")) == ((16,), 10)
