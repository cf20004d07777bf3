"""The RL option stack of :mod:`stressbot_gym.options.wrappers`, batched: one vector env for ``N`` envs.

:class:`StressBotRLVectorEnv` is what ``N`` copies of ``make_rl_env(env_id, ...)`` (the entry point of
the option ids, e.g. the ``StressBot-X-EgoSafe-v0`` ids) give, stepped together on
:class:`~stressbot_gym.batched.core.BatchedSwarms`:

* the egocentric observation: :meth:`stressbot_gym.options.wrappers.EgocentricObservation.encode` (the
  pure :func:`stressbot_gym.options.features.egocentric_features`) on the ``(N, n, 2)`` state arrays;
* the collision-aware clip: the activated group's largest contact-free ``u' <= u`` for every sub-env
  at once (:func:`stressbot_gym.sim.contact_kernels.free_inputs`, the compiled sweep of the single env's
  :func:`stressbot_gym.options.arithmetic.free_input`), with ``u_requested``, ``u_applied`` and
  ``heading_kept`` in ``info`` as :class:`~stressbot_gym.options.wrappers.CollisionAwareAction` puts them;
* the action mask: :meth:`StressBotRLVectorEnv.action_masks` ``(N, n_actions)``, per sub-env what
  :meth:`stressbot_gym.options.wrappers.CollisionFreeMask.action_masks` returns (one query per non-empty
  group and sub-env, all in one kernel call; the clip reuses it for ``u == u_max``).

Equality contract: for the same seeds and actions it returns what ``N`` single envs
``gym.make(option id)`` return, bit for bit (observations, rewards, terminations, truncations, masks
and every info key; tested on ThreeRobots, Random5Easy and ObstaclesEasy).  The time limit is the
smaller of the option id's and the native id's (``make_rl_env`` wraps ``gym.make(native id)``, so
both ``TimeLimit`` s act).

Supported options: ``observation`` ``"default"`` / ``"egocentric"`` / ``"egocentric-path"`` (any
``scale``), ``action`` ``"discrete"`` (the binned adapter), ``collision_aware`` ``None`` / ``"clip"``,
``mask`` ``False`` / ``True`` / ``"live"`` / ``"live2"`` / ``"live4"`` / ``"live8"`` / ``"steerable"``
(the look-ahead masks are :func:`stressbot_gym.options.live.live_masks`, the single env's very
function), no ``reward`` options, no ``pad_groups``.  Anything else raises ``NotImplementedError``
naming the option (callers fall back to single envs).

The option ids (``StressBot-X-EgoSafe-v0``) are registered by :mod:`stressbot_gym.registration` with
this class as their vector entry point.  Unlike the rest of
:mod:`stressbot_gym.batched`, this module imports gymnasium (as :mod:`stressbot_gym.integrations.sb3`).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium.vector import AutoresetMode
from gymnasium.vector.utils import batch_space

from stressbot_gym.envs import ENTRY_POINT
from stressbot_gym.envs.vector import StressBotVectorEnv
from stressbot_gym.options.rl_options import RL_ENTRY_POINT, RLOptions
from stressbot_gym.options.wrappers import CollisionFreeMask, EgocentricObservation, wrap_rl_env
from stressbot_gym.sim import contact_kernels
from stressbot_gym.types import FloatArray, IntArray

__all__ = [
    "StressBotRLVectorEnv",
    "is_rl_id",
    "make_rl_vector_env",
]


# Ids registered by users with the old path of make_rl_env (its re-export, stressbot_gym.structured)
# are option ids too.
_RL_ENTRY_POINTS = (RL_ENTRY_POINT, "stressbot_gym.structured:make_rl_env")


def _entry_point_name(entry_point: Any) -> str:
    if isinstance(entry_point, str):
        return entry_point
    return f"{getattr(entry_point, '__module__', '')}:{getattr(entry_point, '__name__', '')}"


def is_rl_id(env_id: str) -> bool:
    """Whether ``env_id`` is registered with ``make_rl_env`` as its entry point (an option id)."""
    return _entry_point_name(gym.spec(env_id).entry_point) in _RL_ENTRY_POINTS


def make_rl_vector_env(env_id: str, num_envs: int, **kwargs: Any) -> StressBotRLVectorEnv:
    """:class:`StressBotRLVectorEnv` of a registered option id: its spec's options and time limit,
    overridden by ``kwargs`` (as ``gym.make(env_id, **kwargs)`` would; plus ``autoreset_mode``, ``jit``).

    Raises ``ValueError`` for an id whose entry point is not ``make_rl_env``.
    """
    spec = gym.spec(env_id)
    if _entry_point_name(spec.entry_point) not in _RL_ENTRY_POINTS:
        raise ValueError(
            f"{env_id!r} is not an option id (its entry point is {_entry_point_name(spec.entry_point)!r}, "
            f"expected {RL_ENTRY_POINT!r})"
        )
    options = {**spec.kwargs, **kwargs}
    options.setdefault("max_episode_steps", spec.max_episode_steps)
    return StressBotRLVectorEnv(num_envs, **options)


class StressBotRLVectorEnv(StressBotVectorEnv):
    """``num_envs`` copies of ``make_rl_env(env_id, ...)`` stepped together (see the module docstring).

    Args:
        num_envs: ``N``.
        env_id, options, kwargs: as :func:`stressbot_gym.options.wrappers.make_rl_env` (``options``
            and the option keywords among ``kwargs`` make one
            :class:`~stressbot_gym.options.rl_options.RLOptions`); ``env_id`` must be a native id,
            and the other keywords are the ones ``make_rl_env`` passes to ``gym.make(env_id)``
            (scenario options, and ``max_episode_steps`` for the native id's own time limit).
        max_episode_steps: the option id's time limit (``None``: only the native id's).
        autoreset_mode, render_mode, jit: as :class:`~stressbot_gym.envs.vector.StressBotVectorEnv`.
    """

    def __init__(
        self,
        num_envs: int,
        env_id: str,
        options: RLOptions | None = None,
        *,
        max_episode_steps: int | None = None,
        autoreset_mode: str | AutoresetMode = AutoresetMode.NEXT_STEP,
        render_mode: str | None = None,
        jit: bool = True,
        **kwargs: Any,
    ) -> None:
        # What this env cannot batch is named before the options are checked: the caller falls back
        # to single envs on NotImplementedError, whatever else those options say.
        given = {**(options or RLOptions()).kwargs(), **kwargs}
        action, aware, reward, pad_groups = (
            given.get(k, getattr(RLOptions, k)) for k in ("action", "collision_aware", "reward", "pad_groups")
        )
        unsupported = []
        if action != "discrete":
            unsupported.append(f"action={action!r} (only 'discrete')")
        if aware not in (None, "clip"):
            unsupported.append(f"collision_aware={aware!r} (only None or 'clip')")
        if reward:
            unsupported.append(f"reward={reward!r} (no reward options)")
        if pad_groups is not None:
            unsupported.append(f"pad_groups={pad_groups!r} (no padded groups)")
        if unsupported:
            raise NotImplementedError(
                "the batched option env does not support " + ", ".join(unsupported) + "; use single envs "
                "(gym.make of the id in a DummyVecEnv / SyncVectorEnv) for these options"
            )
        opts, env_kwargs = RLOptions.split(kwargs, options)
        native = gym.spec(env_id)
        if _entry_point_name(native.entry_point) != ENTRY_POINT:
            raise NotImplementedError(
                f"the batched option env needs a native StressBot id (entry point {ENTRY_POINT!r}); "
                f"{env_id!r} has {_entry_point_name(native.entry_point)!r}"
            )
        inner = dict(native.kwargs)
        inner_limit = env_kwargs.pop("max_episode_steps", native.max_episode_steps)
        inner.update(env_kwargs)
        # Both TimeLimits act; a bad outer limit goes on as given, for the base class's error.
        limit = max_episode_steps
        if inner_limit is not None and (limit is None or (type(limit) is int and limit > inner_limit)):
            limit = inner_limit
        super().__init__(
            num_envs,
            limit,
            adapter="discrete",
            n_bins=opts.n_bins,
            autoreset_mode=autoreset_mode,
            render_mode=render_mode,
            jit=jit,
            **inner,
        )
        # The single env's own wrappers around the template: the same spaces, validation and tables.
        stack = wrap_rl_env(self._template, opts)
        self.rl_options = opts
        self.env_id = env_id
        self.single_observation_space = stack.observation_space
        self.single_action_space = stack.action_space
        self.observation_space = batch_space(self.single_observation_space, self.num_envs)
        self.action_space = batch_space(self.single_action_space, self.num_envs)
        self._encoder = _find(stack, EgocentricObservation)
        self._masker = _find(stack, CollisionFreeMask)
        self._clip = opts.collision_aware == "clip"
        self._static = self._template.static_world
        members = np.asarray(self.scenario.members, dtype=bool)
        self._members = members
        self._nonempty = np.flatnonzero(members.any(axis=1))
        self._free_cache: tuple[Any, Any, FloatArray] | None = None
        self._cos_cache: tuple[Any, FloatArray] | None = None
        self._last: tuple[FloatArray, FloatArray] | None = None

    @property
    def masked(self) -> bool:
        """Whether the env has the action mask option (:meth:`action_masks`)."""
        return self._masker is not None

    def action_masks(self) -> np.ndarray:
        """``(N, n_actions)`` bool: row ``i`` is sub-env ``i``'s ``CollisionFreeMask.action_masks()``."""
        if self._masker is None:
            raise AttributeError("this env has no action mask: build it with mask=True")
        if not self._has_reset:
            raise ValueError("action_masks() called before reset(); call envs.reset() first")
        return self._masker.masks_from_free(self.group_free_inputs(), self.sim.positions, self.sim.headings)

    def group_free_inputs(self) -> FloatArray:
        """``(N, m)``: ``structured.group_free_inputs`` of every sub-env (cached until the state changes)."""
        sim = self.sim
        c = self._free_cache
        if c is not None and c[0] is sim.positions and c[1] is sim.headings:
            return c[2]
        N, m, groups = self.num_envs, self._m, self._nonempty
        free = np.full((N, m), self._u_max)
        if groups.size:
            row_env = np.repeat(np.arange(N, dtype=np.int64), groups.size)
            row_group = np.tile(groups.astype(np.int64), N)
            out = self._free_inputs(row_env, row_group, np.full(row_env.size, self._u_max))
            free[:, groups] = out.reshape(N, groups.size)
        free.flags.writeable = False  # cached and handed out
        self._free_cache = (sim.positions, sim.headings, free)
        return free

    def step(self, actions: Any) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, dict[str, Any]]:
        # sub-envs that step this call (NEXT_STEP: the ones not being reset now)
        stepped = ~self._autoreset if self.autoreset_mode == AutoresetMode.NEXT_STEP else None
        self._last = None
        obs, reward, terminated, truncated, info = super().step(actions)
        if self._clip:
            assert self._last is not None
            requested, applied = self._last
            values = {"u_requested": requested, "u_applied": applied, "heading_kept": applied == requested}
            if stepped is None:  # SAME_STEP: the finished sub-envs report their reset in info
                done = terminated | truncated
                _add(info, values, ~done)
                if done.any():
                    _add(info["final_info"], values, done)
            else:
                _add(info, values, stepped)
        return obs, reward, terminated, truncated, info

    # ------------------------------------------------------------------ hooks of StressBotVectorEnv
    def _decode(self, actions: Any) -> tuple[IntArray, FloatArray]:
        group, u = super()._decode(actions)
        if not self._clip:
            return group, u
        applied = np.empty_like(u)
        reuse = np.zeros(self.num_envs, dtype=bool)
        c = self._free_cache
        if c is not None and c[0] is self.sim.positions and c[1] is self.sim.headings:
            # the mask's query at u_max is this very query: the same inputs give the same answer
            reuse = u == self._u_max
            applied[reuse] = c[2][reuse, group[reuse]]
        rows = np.flatnonzero(~reuse)
        if rows.size:
            applied[rows] = self._free_inputs(rows, group[rows], u[rows])
        self._last = (u, applied)
        return group, applied

    def _observation(self, previous: np.ndarray | None = None, rows: IntArray | None = None) -> np.ndarray:
        if self._encoder is None:
            return super()._observation(previous, rows)
        sim = self.sim
        if previous is None or rows is None:
            return self._encoder.encode(sim.positions, sim.headings, sim.goals)
        out = previous.copy()
        out[rows] = self._encoder.encode(sim.positions[rows], sim.headings[rows], sim.goals[rows])
        return out

    # ------------------------------------------------------------------ internals
    def _cos_sin(self) -> FloatArray:
        # as CollisionAwareAction / group_free_inputs: stacked from fresh cos and sin of the headings
        sim = self.sim
        c = self._cos_cache
        if c is not None and c[0] is sim.headings:
            return c[1]
        cs = np.stack((np.cos(sim.headings), np.sin(sim.headings)), axis=-1)
        self._cos_cache = (sim.headings, cs)
        return cs

    def _free_inputs(self, row_env: IntArray, row_group: IntArray, u: FloatArray) -> FloatArray:
        return contact_kernels.free_inputs_of(
            self._static, self.sim.positions, self._cos_sin(), self._members, row_env, row_group, u, self._jit
        )

    @property
    def _jit(self) -> bool:
        return self.sim._jit


def _find(env: gym.Env, cls: type) -> Any:
    while True:
        if isinstance(env, cls):
            return env
        if not isinstance(env, gym.Wrapper):
            return None
        env = env.env


def _add(info: dict[str, Any], values: dict[str, np.ndarray], mask: np.ndarray) -> None:
    mask = mask.copy()
    for key, v in values.items():
        info[key] = np.where(mask, v, np.zeros((), dtype=v.dtype))
        info["_" + key] = mask
