"""RLlib support: one call makes every stressbot-gym id buildable by RLlib, on every Ray process.

RLlib's remote env runners build envs by name in their own processes, which never import
``stressbot_gym``, so a bare gymnasium id raises ``NameNotFound`` there.  :func:`register` puts an
env creator for each id into Ray Tune's registry (shipped to every worker); the creator is a
module-level function of this module, so unpickling it on a worker imports ``stressbot_gym``
(which registers the gymnasium ids) before ``gymnasium.make`` runs::

    from stressbot_gym.integrations import rllib
    rllib.register()
    config = PPOConfig().environment("StressBot-TwoRobots-Discrete-v0", env_config={"n_bins": 5})

``env_config`` holds the env's keyword arguments (any ``ScenarioConfig`` option).  Needs the
``rllib`` extra (``pip install -e ".[rllib]"``).
"""

from __future__ import annotations

import functools
from collections.abc import Callable, Iterable, Mapping
from typing import Any

import gymnasium as gym
import numpy as np

from stressbot_gym.integrations.common import require


def make_env(env_id: str, env_config: Mapping[str, Any] | None = None) -> gym.Env:
    """``gymnasium.make(env_id, **env_config)``, with the package imported first (as on a worker)."""
    import stressbot_gym  # noqa: F401  (registers the ids in this process)

    return gym.make(env_id, **dict(env_config or {}))


def env_creator(env_id: str) -> Callable[[Mapping[str, Any]], gym.Env]:
    """The picklable creator RLlib calls with an ``EnvContext`` (a dict of env kwargs)."""
    return functools.partial(make_env, env_id)


def register(env_ids: Iterable[str] | None = None) -> list[str]:
    """Register ``env_ids`` (default: every native, adapter and RL option id) with ``ray.tune.register_env``.

    Safe to call before or after ``ray.init`` and more than once.  Returns the ids registered.
    """
    tune_registry = require("ray.tune.registry", "rllib")
    from stressbot_gym.registration import adapter_ids, registered_ids, rl_option_ids

    ids = [*registered_ids(), *adapter_ids(), *rl_option_ids()] if env_ids is None else list(env_ids)
    known = set(gym.registry)
    unknown = [i for i in ids if i not in known]
    if unknown:
        raise ValueError(f"not registered gymnasium ids: {unknown}; see stressbot_gym.registration")
    for env_id in ids:
        tune_registry.register_env(env_id, env_creator(env_id))
    return ids


def greedy_actor(algo: Any) -> Callable[[np.ndarray], int]:
    """``obs -> argmax`` of the trained default RLModule's action logits (Discrete action spaces)."""
    import torch

    module = algo.get_module()

    def act(obs: np.ndarray) -> int:
        with torch.no_grad():
            out = module.forward_inference({"obs": torch.as_tensor(obs[None], dtype=torch.float32)})
        return int(torch.argmax(out["action_dist_inputs"][0]))

    return act
