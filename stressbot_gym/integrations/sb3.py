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

Only adapter ids (``StressBot-X-Discrete-v0``, ``-MultiDiscrete-``, ``-Box-``) and option ids (entry
point ``stressbot_gym.options.wrappers:make_rl_env``, e.g. ``StressBot-X-EgoSafe-v0``, batched by
:mod:`stressbot_gym.options.vector`) fit SB3, which has no ``Tuple`` action space.  With the mask option,
``env_method("action_masks")`` gives each sub-env's mask, so sb3-contrib's ``MaskablePPO`` and
``get_action_masks(venv)`` work as with a ``DummyVecEnv``.  ``info_keys`` copies keys of the step's info
into every sub-env's dict each step (``"all"``: every key, as a ``DummyVecEnv`` of the single envs has).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from stable_baselines3.common.vec_env.base_vec_env import VecEnv, VecEnvIndices, VecEnvStepReturn

from stressbot_gym.envs.vector import StressBotVectorEnv
from stressbot_gym.options.vector import is_rl_id, make_rl_vector_env

__all__ = ["StressBotSB3VecEnv", "make_sb3_vec_env"]


def make_sb3_vec_env(
    env_id: str, num_envs: int, *, info_keys: Sequence[str] | str = (), **kwargs: Any
) -> StressBotSB3VecEnv:
    """``StressBotSB3VecEnv`` of a registered adapter or option id (``kwargs`` as for ``gym.make``).

    Option ids with options the batched env does not have raise ``NotImplementedError``.
    """
    if is_rl_id(env_id):
        venv: Any = make_rl_vector_env(env_id, num_envs, autoreset_mode="same_step", **kwargs)
    else:
        venv = gym.make_vec(
            env_id, num_envs, vectorization_mode="vector_entry_point", autoreset_mode="same_step", **kwargs
        )
    return StressBotSB3VecEnv(venv, info_keys=info_keys)


class StressBotSB3VecEnv(VecEnv):
    """SB3 ``VecEnv`` view of a ``StressBotVectorEnv`` built with ``autoreset_mode="same_step"``."""

    def __init__(self, venv: StressBotVectorEnv, info_keys: Sequence[str] | str = ()) -> None:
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
        if isinstance(info_keys, str) and info_keys != "all":
            raise ValueError(f"info_keys must be a sequence of info keys or 'all', got {info_keys!r}")
        self.info_keys = info_keys if info_keys == "all" else tuple(info_keys)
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
        if self.info_keys:
            self._copy_info(infos, info, dones)
            if self.info_keys == "all" or "TimeLimit.truncated" in self.info_keys:
                for i, cut in enumerate((truncated & ~terminated).tolist()):  # on every step, as DummyVecEnv
                    infos[i]["TimeLimit.truncated"] = cut
        if dones.any():
            final_obs, success = info["final_obs"], info["final_info"]["is_success"]
            for i in np.flatnonzero(dones).tolist():
                infos[i].update(
                    {
                        "terminal_observation": final_obs[i],
                        "TimeLimit.truncated": bool(truncated[i] and not terminated[i]),
                        "is_success": bool(success[i]),
                    }
                )
        return obs, reward.astype(np.float32), dones, infos

    def _copy_info(self, infos: list[dict[str, Any]], info: dict[str, Any], dones: np.ndarray) -> None:
        # SB3 reports a finished episode's last step info (DummyVecEnv keeps the step's, not the reset's)
        final = info.get("final_info", {})
        keys = [k for k in info if not k.startswith("_") and k not in ("final_obs", "final_info")]
        if self.info_keys != "all":
            keys = [k for k in self.info_keys if k in info or k in final]
        for key in keys:
            for src, rows in ((info, ~dones), (final, dones)):
                if key not in src:
                    continue
                values, present = src[key], src["_" + key]
                for i in np.flatnonzero(rows & present).tolist():
                    infos[i][key] = values[i]

    def action_masks(self) -> np.ndarray:
        """``(N, n_actions)`` masks of a masked option env (what ``get_action_masks`` stacks)."""
        return self.venv.action_masks()  # type: ignore[attr-defined, no-any-return]

    def close(self) -> None:
        self.venv.close()

    def get_images(self) -> Sequence[np.ndarray | None]:
        return [self.venv.render()]

    def get_attr(self, attr_name: str, indices: VecEnvIndices = None) -> list[Any]:
        # one batched env: its attributes (and the template single env's) hold for every sub-env
        if attr_name == "action_masks" and not getattr(self.venv, "masked", False):
            raise AttributeError("this env has no action mask (an option id with mask=True has)")
        owner = self.venv if hasattr(self.venv, attr_name) else self.venv._template
        value = getattr(owner, attr_name)
        return [value for _ in self._get_indices(indices)]

    def set_attr(self, attr_name: str, value: Any, indices: VecEnvIndices = None) -> None:
        raise ValueError("the sub-envs of a batched env share their attributes; set them on .venv")

    def env_method(
        self, method_name: str, *method_args: Any, indices: VecEnvIndices = None, **method_kwargs: Any
    ) -> list[Any]:
        if method_name == "action_masks":  # one batched call, a row per sub-env
            masks = self.action_masks()
            return [masks[i] for i in self._get_indices(indices)]
        method = getattr(self.venv._template, method_name)
        return [method(*method_args, **method_kwargs) for _ in self._get_indices(indices)]

    def env_is_wrapped(self, wrapper_class: type[gym.Wrapper], indices: VecEnvIndices = None) -> list[bool]:
        return [False for _ in self._get_indices(indices)]
