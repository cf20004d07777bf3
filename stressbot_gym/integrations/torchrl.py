"""TorchRL support: ``GymEnv("stressbot_gym:<id>")`` with the env's info read into the tensordict.

Plain ``torchrl.envs.GymEnv("stressbot_gym:StressBot-TwoRobots-Discrete-v0")`` works for every
adapter id (``-Discrete-``, ``-MultiDiscrete-``, ``-Box-``): the env rejects TorchRL's probing
``frameskip`` keyword with Python's standard "unexpected keyword argument" wording, which TorchRL
drops, and every info value is a numpy scalar or fixed-shape array, so ``default_info_dict_reader``
and gymnasium vector envs (``num_envs > 0``) batch them.  The native ids' ``Tuple(Discrete, Box)``
action cannot be a TorchRL spec (TorchRL stacks a ``Tuple``'s parts, which must share one type):
use an adapter id.  :func:`make_env` adds the info reader.  Needs the ``torchrl`` extra.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from stressbot_gym.integrations.common import require

INFO_KEYS: tuple[str, ...] = ("is_success", "travel", "collisions")
"""Info keys :func:`make_env` reads into each step's tensordict by default."""


def make_env(env_id: str, num_envs: int = 0, info_keys: Sequence[str] = INFO_KEYS, **env_kwargs: Any) -> Any:
    """A TorchRL ``GymEnv`` of ``env_id`` (``num_envs > 0``: a gymnasium ``AsyncVectorEnv`` of them).

    With ``num_envs == 0`` the ``info_keys`` are read by ``default_info_dict_reader``; TorchRL's
    vector path already reads every info key.  ``env_kwargs`` go to ``gymnasium.make``.
    """
    require("torchrl", "torchrl")
    from torchrl.envs import GymEnv
    from torchrl.envs.libs.gym import default_info_dict_reader

    from stressbot_gym.registration import ADAPTED

    if env_id not in ADAPTED:
        raise ValueError(
            f"{env_id!r} is not an adapter id; TorchRL cannot express the native Tuple(Discrete, Box) "
            "action: use StressBot-X-Discrete-v0, -MultiDiscrete-v0 or -Box-v0"
        )
    env = GymEnv(f"stressbot_gym:{env_id}", num_envs=num_envs, **env_kwargs)
    if num_envs == 0 and info_keys:
        env.set_info_dict_reader(
            default_info_dict_reader(list(info_keys), spec=info_specs(env_id, info_keys))
        )
    return env


def info_specs(env_id: str, info_keys: Sequence[str] = INFO_KEYS, **env_kwargs: Any) -> dict[str, Any]:
    """TorchRL specs (shape and dtype) of ``info_keys``, read off one step of ``env_id``.

    Given to ``default_info_dict_reader`` so that it need not guess them (it would guess float32
    for the float64 ``travel``, and ``check_env_specs`` would then fail).
    """
    import gymnasium as gym
    import torch
    from torchrl.data import Unbounded

    env = gym.make(env_id, **env_kwargs)
    try:
        env.reset(seed=0)
        env.action_space.seed(0)
        info = env.step(env.action_space.sample())[4]
    finally:
        env.close()
    missing = [k for k in info_keys if k not in info]
    if missing:
        raise KeyError(f"info has no key(s) {missing}; it has {sorted(info)}")
    specs = {}
    for key in info_keys:
        value = torch.as_tensor(info[key])
        specs[key] = Unbounded(shape=value.shape, dtype=value.dtype)
    return specs
