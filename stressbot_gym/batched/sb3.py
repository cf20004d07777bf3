"""An SB3 ``VecEnv`` over the batched :class:`~stressbot_gym.envs.vector.StressBotVectorEnv`.

Unlike the rest of :mod:`stressbot_gym.batched`, this module imports gymnasium and
stable-baselines3 (``stressbot_gym.batched`` itself does not import it).

``StressBotSB3VecEnv`` speaks SB3's ``VecEnv`` interface (``reset() -> obs``,
``step_async`` / ``step_wait -> (obs, rewards, dones, infos)``), with SB3's episode conventions: a
finished sub-env is reset in the same step, its last observation is in
``infos[i]["terminal_observation"]``, ``infos[i]["TimeLimit.truncated"]`` marks time-limit ends, and
``infos[i]["is_success"]`` the outcome (for ``EvalCallback`` and friends).  Only the ends of episodes
get info entries: building ``N`` dicts of the full single-env info every step would cost more than
the step.  ``seed(s)`` seeds sub-env ``i`` with ``s + i`` at the next ``reset()``, as
``DummyVecEnv``; for the same seeds and actions observations, rewards, dones and terminal
observations equal ``DummyVecEnv``'s over ``gym.make(id)`` (tested).  ``VecNormalize`` and
``VecMonitor`` wrap it as any ``VecEnv``.

Only adapter ids (``StressBot-X-Discrete-v0``, ``-MultiDiscrete-``, ``-Box-``) fit SB3, which has no
``Tuple`` action space.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from stressbot_gym.envs.vector import StressBotVectorEnv

__all__ = ["StressBotSB3VecEnv", "make_sb3_vec_env"]


def make_sb3_vec_env(env_id: str, num_envs: int, **kwargs: Any) -> StressBotSB3VecEnv:
    """``StressBotSB3VecEnv`` of a registered adapter id (``kwargs`` as for ``gym.make``)."""
    venv = gym.make_vec(
        env_id, num_envs, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs
    )
    return StressBotSB3VecEnv(venv)  # type: ignore[arg-type]


class StressBotSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a ``StressBotVectorEnv`` built with ``autoreset_mode="same_step"``."""

    def __init__(self, venv: StressBotVectorEnv) -> None:
        if not isinstance(venv, StressBotVectorEnv):
            raise ValueError(f"expected a StressBotVectorEnv, got {type(venv).__name__}")
        if venv.autoreset_mode != AutoresetMode.SAME_STEP:
            raise ValueError(
                "SB3 resets finished episodes in the same step: build the env with autoreset_mode='same_step'"
            )
        if isinstance(venv.single_action_space, gym.spaces.Tuple):
            raise ValueError(
                "SB3 has no Tuple action space: use an adapter id "
                "(StressBot-X-Discrete-v0, -MultiDiscrete-, -Box-)"
            )
        self.venv = venv
        self.render_mode = venv.render_mode
        self._actions: np.ndarray | None = None
        super().__init__(venv.num_envs, venv.single_observation_space, venv.single_action_space)

    def reset(self) -> np.ndarray:
        seeds = None if all(s is None for s in self._seeds) else list(self._seeds)
        obs, _info = self.venv.reset(seed=seeds)
        self.reset_infos = [{} for _ in range(self.num_envs)]
        self._reset_seeds()
        self._reset_options()
        return obs

    def step_async(self, actions: np.ndarray) -> None:
        self._actions = actions

    def step_wait(self) -> VecEnvStepReturn:
        if self._actions is None:
            raise ValueError("step_wait() called without step_async(actions)")
        obs, reward, terminated, truncated, info = self.venv.step(self._actions)
        self._actions = None
        dones = terminated | truncated
        infos: list[dict[str, Any]] = [{} for _ in range(self.num_envs)]
        if dones.any():
            final_obs, success = info["final_obs"], info["final_info"]["is_success"]
            for i in np.flatnonzero(dones).tolist():
                infos[i] = {
                    "terminal_observation": final_obs[i],
                    "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                    "is_success": bool(success[i]),
                }
        return obs, reward.astype(np.float32), dones, infos

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.venv.render()]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # one batched env: its attributes (and the template single env's) hold for every sub-env
        owner = self.venv if hasattr(self.venv, attr_name) else self.venv._template
        value = getattr(owner, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise ValueError("the sub-envs of a batched env share their attributes; set them on .venv")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        method = getattr(self.venv._template, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
