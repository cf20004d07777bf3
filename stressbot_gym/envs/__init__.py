"""The Gymnasium environment of stressbot-gym and its contract with the policies.

* :mod:`stressbot_gym.envs.stressbot`: :class:`StressBotEnv`, which composes the simulator.
* :mod:`stressbot_gym.envs.observation`: the one observation encoder (env and policies alike).
* :mod:`stressbot_gym.envs.state`: :class:`EnvState`, the frozen snapshot planners read.
* :mod:`stressbot_gym.envs.adapters`: the action adapters (``Discrete``, ``MultiDiscrete``, ``Box``).
* :mod:`stressbot_gym.envs.vector`: :class:`~stressbot_gym.envs.vector.StressBotVectorEnv`, the batched
  env every id registers as its vector entry point.
"""

from typing import Any

from stressbot_gym.envs.observation import OBS_FEATURES, encode_observation
from stressbot_gym.envs.state import EnvState

__all__ = [
    "ADAPTED_ENTRY_POINT",
    "ENTRY_POINT",
    "OBS_FEATURES",
    "VECTOR_ENTRY_POINT",
    "EnvState",
    "StressBotEnv",
    "encode_observation",
]

ENTRY_POINT = "stressbot_gym.envs.stressbot:StressBotEnv"
"""``gym.make`` entry point of the native ids."""
ADAPTED_ENTRY_POINT = "stressbot_gym.envs.adapters:make_adapted"
"""``gym.make`` entry point of the adapter ids (a native env in an action adapter)."""
VECTOR_ENTRY_POINT = "stressbot_gym.envs.vector:StressBotVectorEnv"
"""``gym.make_vec(id, N, vectorization_mode="vector_entry_point")`` of every id (native and adapter)."""


def __getattr__(name: str) -> Any:
    # StressBotEnv loads on first use: the registration imports this package for the entry points,
    # and ``import stressbot_gym`` must not load the env's compiled kernels (numba) and pymunk.
    if name == "StressBotEnv":
        from stressbot_gym.envs.stressbot import StressBotEnv

        return StressBotEnv
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
