"""The Gymnasium environment of stressbot-gym and its contract with the policies.

* :mod:`stressbot_gym.envs.stressbot`: :class:`StressBotEnv`, which composes the simulator.
* :mod:`stressbot_gym.envs.observation`: the one observation encoder (env and policies alike).
* :mod:`stressbot_gym.envs.state`: :class:`EnvState`, the frozen snapshot planners read.
"""

from stressbot_gym.envs.observation import OBS_FEATURES, encode_observation
from stressbot_gym.envs.state import EnvState
from stressbot_gym.envs.stressbot import StressBotEnv

__all__ = ["OBS_FEATURES", "EnvState", "StressBotEnv", "encode_observation"]
