"""``StressBotVectorEnv``: ``N`` StressBot episodes in one :class:`gymnasium.vector.VectorEnv`, batched.

The vector entry point of every registered id::

    envs = gym.make_vec(
        "stressbot_gym:StressBot-Random5-v0", num_envs=1024, vectorization_mode="vector_entry_point"
    )

Equality contract: for the same seeds and actions it returns what
``gym.make_vec(id, N, vectorization_mode="sync")`` returns — observations bit for bit, rewards,
terminations, truncations, and the state in ``info`` — since sub-env ``i`` is the single env's code
path on a batch axis with that sub-env's own generator (see :mod:`stressbot_gym.batched.core`).

* Spaces: ``single_observation_space`` / ``single_action_space`` are the single env's (after the
  id's action adapter), the batched ones what ``SyncVectorEnv`` builds from them (``batch_space``).
* Actions: native ids take ``(groups (N,) int, u (N,) or (N, 1) float)``; adapter ids the adapter's
  batched space, decoded by the formulas of :mod:`stressbot_gym.envs.adapters`.  Wrong batch shape or dtype,
  NaN or out-of-range entries raise one ``ValueError`` naming the first bad sub-env; no state changes.
* Time limit: the id's ``max_episode_steps`` truncates (``make_vec`` passes it in).
* Autoreset: ``NEXT_STEP`` (default, as ``SyncVectorEnv``) or ``SAME_STEP`` (``autoreset_mode=`` keyword,
  ``final_obs`` / ``final_info`` as ``SyncVectorEnv``), declared in ``metadata["autoreset_mode"]``.
* ``reset(seed=s)`` seeds sub-env ``i`` as the single env's ``reset(seed=s + i)`` (a list gives one seed
  per sub-env); ``options={"reset_mask": mask}`` resets only the masked sub-envs; any other option is
  a ``ValueError``, as in the single env.
* Infos: gymnasium's vector format (arrays with ``_key`` masks), every key of the single env's info
  except ``contacts`` (variable length): ``positions, headings, goals, collisions, travel,
  step_travel, distances, at_goal, is_success, misfires, realised_drive, realised_turn`` and the flat
  ``reward_<part>`` keys (``detailed_info=True`` is refused: its contact records have no fixed shape).
* Rendering: ``render_mode="rgb_array" | "human"`` draws sub-env ``render_env`` (default 0; set the
  attribute to switch, its trail restarts).
"""

from __future__ import annotations

from collections import deque
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.utils import seeding
from gymnasium.vector import AutoresetMode, VectorEnv
from gymnasium.vector.utils import batch_space

from stressbot_gym.batched.core import BatchedSwarms
from stressbot_gym.envs.adapters import ADAPTERS, DEFAULT_N_BINS, wrap
from stressbot_gym.envs.stressbot import REWARD_INFO_KEYS, StressBotEnv
from stressbot_gym.scenarios import REWARD_PARTS
from stressbot_gym.types import FloatArray, IntArray

__all__ = ["StressBotVectorEnv"]

_MODES = {"next_step": AutoresetMode.NEXT_STEP, "same_step": AutoresetMode.SAME_STEP}


class StressBotVectorEnv(VectorEnv):
    """``num_envs`` StressBot swarms of one scenario stepped together (see the module docstring).

    Args:
        num_envs: number of sub-envs ``N``.
        max_episode_steps: truncation limit (``None``: none); ``gym.make_vec`` passes the id's.
        adapter: ``None`` for the native ``(group, u)`` action, or ``"discrete"``, ``"multidiscrete"``,
            ``"box"`` (the adapter ids pass theirs).
        n_bins: bins of the discrete adapters.
        autoreset_mode: ``"next_step"`` (default) or ``"same_step"`` (or the ``AutoresetMode``).
        render_mode: ``None``, ``"rgb_array"`` or ``"human"``.
        jit: use the compiled contact kernel (default) or its pure-python reference.
        **kwargs: the scenario options of ``StressBotEnv`` (unknown ones raise ``TypeError``).
    """

    metadata = {  # noqa: RUF012
        "render_modes": ["rgb_array", "human"],
        "render_fps": 10,
        "autoreset_mode": AutoresetMode.NEXT_STEP,
    }

    def __init__(
        self,
        num_envs: int,
        max_episode_steps: int | None = None,
        *,
        adapter: str | None = None,
        n_bins: int = DEFAULT_N_BINS,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        jit: bool = True,
        **kwargs: Any,
    ) -> None:
        modes = {**_MODES, **{m.value: m for m in _MODES.values()}}
        mode = autoreset_mode.value if isinstance(autoreset_mode, AutoresetMode) else autoreset_mode
        if mode not in modes:
            raise ValueError(f"autoreset_mode must be one of {sorted(_MODES)}, got {autoreset_mode!r}")
        if max_episode_steps is not None and (
            isinstance(max_episode_steps, bool)
            or not isinstance(max_episode_steps, int)
            or max_episode_steps < 1
        ):
            raise ValueError(
                f"max_episode_steps must be a positive integer or None, got {max_episode_steps!r}"
            )
        if adapter is not None and str(adapter).lower() not in ADAPTERS:
            raise ValueError(f"unknown action adapter {adapter!r}; choose one of {sorted(ADAPTERS)}")
        # One single env validates the options exactly as gym.make would and supplies the spaces,
        # the scenario and the collision world.
        template = StressBotEnv(render_mode=render_mode, **kwargs)
        if template.detailed_info:
            raise ValueError(
                "detailed_info=True is not batched: its contact records have a variable length per step; "
                "use the single env (gym.make) or vectorization_mode='sync' for them"
            )
        single: gym.Env = template if adapter is None else wrap(template, str(adapter).lower(), n_bins)
        self._template = template
        self._adapter = None if adapter is None else str(adapter).lower()
        self._n_bins = int(n_bins)
        self.metadata = {**self.metadata, "autoreset_mode": modes[mode]}
        self.autoreset_mode = modes[mode]
        if isinstance(num_envs, bool) or not isinstance(num_envs, int | np.integer) or num_envs < 1:
            raise ValueError(f"num_envs must be a positive integer, got {num_envs!r}")
        self.num_envs = int(num_envs)
        self.max_episode_steps = max_episode_steps
        self.render_mode = render_mode
        self.scenario = template.scenario
        self.sim = BatchedSwarms(template.scenario, template.world, self.num_envs, jit=jit)
        self.single_observation_space = single.observation_space
        self.single_action_space = single.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._m = self.scenario.n_groups
        self._u_max = self.scenario.u_max
        self._autoreset = np.zeros(self.num_envs, dtype=bool)
        self._has_reset = False
        self._render_env = 0
        self._trail: deque[FloatArray] = deque(maxlen=max(self.scenario.trail_length, 1))
        self._renderer: Any = None

    # ------------------------------------------------------------------ gymnasium API
    def reset(
        self, *, seed: int | list[int | None] | None = None, options: dict[str, Any] | None = None
    ) -> tuple[np.ndarray, dict[str, Any]]:
        N = self.num_envs
        mask = np.ones(N, dtype=bool)
        if options:
            unknown = sorted(set(options) - {"reset_mask"})
            if unknown:
                raise ValueError(f"reset takes only the option 'reset_mask', got unknown option(s) {unknown}")
            if "reset_mask" in options:
                mask = options["reset_mask"]
                if not isinstance(mask, np.ndarray) or mask.shape != (N,) or mask.dtype != np.bool_:
                    raise ValueError(
                        f"options['reset_mask'] must be a bool numpy array of shape ({N},), got {mask!r}"
                    )
                if not mask.any():
                    raise ValueError("options['reset_mask'] must have at least one True entry")
                if not self._has_reset and not mask.all():
                    raise ValueError("the first reset must reset every sub-env (no reset_mask, or all True)")
        if seed is None:
            seeds: list[int | None] = [None] * N
        elif isinstance(seed, int | np.integer) and not isinstance(seed, bool):
            seeds = [int(seed) + i for i in range(N)]
        elif isinstance(seed, list | tuple) and len(seed) == N:
            seeds = list(seed)
        else:
            raise ValueError(f"seed must be None, an int or a list of {N} seeds, got {seed!r}")
        idx = np.flatnonzero(mask)
        # Make every generator first, so a bad seed changes nothing.
        new: dict[int, np.random.Generator] = {}
        for i in idx.tolist():
            s = seeds[i]
            if s is not None:
                try:
                    new[i] = seeding.np_random(s)[0]
                except Exception as e:
                    raise ValueError(f"sub-env {i}: bad seed {s!r}: {e}") from None
            elif self.sim.rngs[i] is None:
                new[i] = seeding.np_random()[0]
        for i, rng in new.items():
            self.sim.rngs[i] = rng
        self.sim.reset(idx)
        self._autoreset = self._autoreset & ~mask
        self._has_reset = True
        if mask[self._render_env]:
            self._trail.clear()
            self._trail.append(self.sim.positions[self._render_env])
        info = self._info(mask)
        if self.render_mode == "human":
            self.render()
        return self._observation(), info

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        if not self._has_reset:
            raise ValueError("step() called before reset(); call envs.reset() first")
        group, u = self._decode(actions)
        sim = self.sim
        N = self.num_envs
        if self.autoreset_mode == AutoresetMode.NEXT_STEP:
            resetting = np.flatnonzero(self._autoreset)
            if resetting.size:
                live = ~self._autoreset
                out = sim.step(group, u, live)
                terminated = out.terminated & live
                truncated = self._truncated() & live
                reward = np.where(live, out.reward, 0.0)
                sim.reset(resetting)
            else:
                out = sim.step(group, u)
                terminated, truncated, reward = out.terminated, self._truncated(), out.reward
            self._autoreset = terminated | truncated
            info = self._info(np.ones(N, dtype=bool))
            obs = self._observation()
        else:
            out = sim.step(group, u)
            terminated = out.terminated
            truncated = self._truncated()
            reward = out.reward
            done = terminated | truncated
            obs = self._observation()
            info = self._info(np.ones(N, dtype=bool))
            if done.any():
                final_obs = np.full(N, None, dtype=object)
                for i in np.flatnonzero(done).tolist():
                    final_obs[i] = obs[i]
                final_info = _masked(info, done)
                sim.reset(np.flatnonzero(done))
                obs = self._observation(obs, np.flatnonzero(done))
                info = self._info(np.ones(N, dtype=bool))
                info["final_obs"], info["_final_obs"] = final_obs, done.copy()
                info["final_info"], info["_final_info"] = final_info, done.copy()
        k = self._render_env
        if sim.steps[k] == 0:  # sub-env k started a new episode in this call
            self._trail.clear()
        self._trail.append(sim.positions[k])
        if self.render_mode == "human":
            self.render()
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray | None:
        """The frame of sub-env :attr:`render_env` (``None`` without a ``render_mode``)."""
        if self.render_mode is None:
            gym.logger.warn("render() called without a render_mode; pass render_mode='rgb_array' or 'human'")
            return None
        if not self._has_reset:
            raise RuntimeError("call reset() before render()")
        if self._renderer is None:
            from stressbot_gym.render.figure import Renderer

            self._renderer = Renderer(self.scenario, self.render_mode)
        k, sim = self._render_env, self.sim
        return self._renderer.draw(
            sim.positions[k],
            sim.headings[k],
            sim.goals[k],
            self._trail,
            int(sim.steps[k]),
            float(sim.travel[k]),
        )

    @property
    def render_env(self) -> int:
        """Index of the sub-env that :meth:`render` draws."""
        return self._render_env

    @render_env.setter
    def render_env(self, index: int) -> None:
        if (
            isinstance(index, bool)
            or not isinstance(index, int | np.integer)
            or not 0 <= index < self.num_envs
        ):
            raise ValueError(f"render_env must be an index in [0, {self.num_envs}), got {index!r}")
        self._render_env = int(index)
        self._trail.clear()
        if self._has_reset:
            self._trail.append(self.sim.positions[self._render_env])

    def close_extras(self, **kwargs: Any) -> None:
        # getattr: also called from __del__ of an env whose __init__ raised
        if getattr(self, "_renderer", None) is not None:
            self._renderer.close()
            self._renderer = None

    # ------------------------------------------------------------------ internals
    def _observation(self, previous: np.ndarray | None = None, rows: IntArray | None = None) -> np.ndarray:
        """The batched observation; a subclass with its own encoder (``stressbot_gym.options.vector``) may
        recompute only ``rows`` of ``previous`` (the sub-envs reset since it was taken)."""
        return self.sim.observation()

    def _truncated(self) -> np.ndarray:
        if self.max_episode_steps is None:
            return np.zeros(self.num_envs, dtype=bool)
        return self.sim.steps >= self.max_episode_steps

    def _info(self, mask: np.ndarray) -> dict[str, Any]:
        sim = self.sim
        at_goal = sim.at_goal
        values: dict[str, Any] = {
            "positions": sim.positions,
            "headings": sim.headings,
            "goals": sim.goals.copy(),  # the live goals change only at resets: never hand them out
            "collisions": sim.collisions,
            "travel": sim.travel,
            "step_travel": sim.step_travel,
            "distances": sim.distances,
            "at_goal": at_goal,
            "is_success": sim.is_success,
            "misfires": sim.misfires,
            "realised_drive": sim.realised_drive,
            "realised_turn": sim.realised_turn,
        }
        full = bool(mask.all())
        if not full:
            values = {
                k: np.where(mask.reshape(-1, *([1] * (v.ndim - 1))), v, 0).astype(v.dtype)
                for k, v in values.items()
            }
        # One fresh mask per call, shared by every key (all keys are present for the same sub-envs).
        mask = mask.copy()
        info: dict[str, Any] = {}
        for key, v in values.items():
            info[key] = v
            info["_" + key] = mask
        for p, key in zip(REWARD_PARTS, REWARD_INFO_KEYS, strict=True):  # flat, as the single env's
            info[key] = sim.parts[p] if full else np.where(mask, sim.parts[p], 0.0)
            info["_" + key] = mask
        return info

    # ------------------------------------------------------------------ actions
    def _decode(self, actions: Any) -> tuple[IntArray, FloatArray]:
        """Validate a batched action: ``(group (N,) int64, u (N,) float64)``, else ``ValueError``."""
        N, m, u_max = self.num_envs, self._m, self._u_max
        ad = self._adapter
        if ad is None:
            if not isinstance(actions, tuple | list) or len(actions) != 2:
                raise ValueError(
                    f"actions must be a pair (groups of shape ({N},), u of shape ({N},) or ({N}, 1)), "
                    f"got {type(actions).__name__}"
                )
            g = _int_array(actions[0], (N,), "groups")
            uu = np.asarray(actions[1])
            if (
                uu.shape not in ((N,), (N, 1))
                or uu.dtype == np.bool_
                or not np.issubdtype(uu.dtype, np.number)
            ):
                raise ValueError(
                    f"u must be a real array of shape ({N},) or ({N}, 1), got {uu.dtype} {uu.shape}"
                )
            uu = uu.reshape(N).astype(np.float64)
            _check_range(g, 0, m, "group")
            bad = ~(np.isfinite(uu) & (uu >= 0.0) & (uu <= u_max))
            if bad.any():
                i = int(np.argmax(bad))
                raise ValueError(f"sub-env {i}: u must be finite and in [0, {u_max}], got {uu[i]!r}")
            return g, uu
        n_bins = self._n_bins
        if ad == "discrete":
            a = _int_array(actions, (N,), "actions")
            _check_range(a, 0, m * n_bins, "action")
            g, b = np.divmod(a, n_bins)
            return g, u_max * (b + 1).astype(np.float64) / n_bins
        if ad == "multidiscrete":
            a = _int_array(actions, (N, 2), "actions")
            _check_range(a[:, 0], 0, m, "group")
            _check_range(a[:, 1], 0, n_bins, "bin")
            return a[:, 0].copy(), u_max * (a[:, 1] + 1).astype(np.float64) / n_bins
        a = np.asarray(actions)
        if a.shape != (N, m + 1) or a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.number):
            raise ValueError(f"actions must be a real array of shape ({N}, {m + 1}), got {a.dtype} {a.shape}")
        a = a.astype(np.float64)
        bad = ~np.isfinite(a).all(axis=1)
        if bad.any():
            i = int(np.argmax(bad))
            raise ValueError(f"sub-env {i}: action must be finite, got {a[i].tolist()}")
        g = np.argmax(a[:, :m], axis=1)
        u = u_max * (np.minimum(np.maximum(a[:, -1], -1.0), 1.0) + 1.0) / 2.0
        return g, np.minimum(u, u_max)


def _int_array(x: Any, shape: tuple[int, ...], name: str) -> IntArray:
    a = np.asarray(x)
    if a.shape != shape or a.dtype == np.bool_ or not np.issubdtype(a.dtype, np.integer):
        raise ValueError(f"{name} must be an integer array of shape {shape}, got {a.dtype} {a.shape}")
    return a.astype(np.int64, copy=False)


def _check_range(a: IntArray, lo: int, hi: int, name: str) -> None:
    bad = (a < lo) | (a >= hi)
    if bad.any():
        i = int(np.argmax(bad))
        raise ValueError(f"sub-env {i}: {name} must be in [{lo}, {hi}), got {int(a[i])}")


def _masked(info: dict[str, Any], mask: np.ndarray) -> dict[str, Any]:
    """``info`` with the rows outside ``mask`` zeroed and every ``_key`` mask set to ``mask``."""
    out: dict[str, Any] = {}
    for k, v in info.items():
        if k.startswith("_"):
            out[k] = mask.copy()
        elif isinstance(v, dict):
            out[k] = _masked(v, mask)
        else:
            out[k] = np.where(mask.reshape(-1, *([1] * (v.ndim - 1))), v, 0).astype(v.dtype)
    return out
