"""Action adapters: SB3 and most RL libraries support no ``Tuple`` action space.

Each adapter exposes the native ``(group, u)`` action of a StressBot env as one
space that stable-baselines3 supports, and decodes every action of that space
exactly (a fixed, documented formula, no rounding beyond float64) to the native
action.  ``m`` is the number of groups and ``u_max`` the largest input.

* ``adapter="discrete"``, :class:`DiscreteAction`, ``Discrete(m * n_bins)``:
  index ``i`` decodes to ``(i // n_bins, u_max * (i % n_bins + 1) / n_bins)``.
* ``adapter="multidiscrete"``, :class:`MultiDiscreteAction`, ``MultiDiscrete([m, n_bins])``:
  ``(g, b)`` decodes to ``(g, u_max * (b + 1) / n_bins)``.
* ``adapter="box"``, :class:`BoxAction`, ``Box(-1, 1, (m + 1,), float32)``:
  ``a`` decodes to ``(argmax a[:m], u_max * (clip(a[m], -1, 1) + 1) / 2)``.

Details:

* The bins start at ``u_max / n_bins`` and end at ``u_max``: ``u = 0`` would only
  waste a step.
* ``BoxAction``: the first ``m`` entries are group scores; ties go to the lowest
  index (``numpy.argmax``).  The last entry is clipped to ``[-1, 1]`` before it is
  mapped, so out-of-bounds actions (PPO's unclipped Gaussian samples) still decode.
* Which algorithm takes which: DQN needs ``"discrete"``; PPO and A2C take any of
  the three; SAC and TD3 need ``"box"``.

Ways to get an adapted env::

    import gymnasium as gym
    from stressbot_gym.envs.adapters import DiscreteAction, make_adapted

    env = DiscreteAction(gym.make("StressBot-Random5-v0"), n_bins=7)          # wrap any StressBot env
    env = gym.make("StressBot-Random5-Discrete-v0")                           # registered adapter id
    env = gym.make("StressBot-Random5-Box-v0", n_robots=4)                    # ... with env kwargs
    env = make_adapted("discrete", n_bins=5, n_robots=3)                      # the ids' entry point

Every native id ``StressBot-X-v0`` has the adapter ids ``StressBot-X-Discrete-v0``,
``StressBot-X-MultiDiscrete-v0`` and ``StressBot-X-Box-v0`` (same scenario, same
time limit); ``n_bins`` is a keyword of the discrete ones (default 7).  They work
unchanged with ``gym.make``, SB3 and ``python -m rl_zoo3.train --gym-packages stressbot_gym``.

Each adapter's ``encode`` maps a native action back to its space; for ``u`` on a bin
(or any ``u`` for ``BoxAction``) ``action(encode(g, u)) == (g, u)`` up to float64
rounding of the affine maps.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from stressbot_gym import validation

DEFAULT_N_BINS = 7
"""Bins of ``u`` in the discrete adapters: ``u in {0.5, 1.0, ..., 3.5}`` at ``u_max = 3.5``."""


def _native_space(env: gym.Env) -> tuple[int, float]:
    space = env.action_space
    if not (
        isinstance(space, spaces.Tuple)
        and len(space) == 2
        and isinstance(space[0], spaces.Discrete)
        and isinstance(space[1], spaces.Box)
    ):
        raise TypeError(f"expected a StressBot env with Tuple(Discrete(m), Box) actions, got {space}")
    return int(space[0].n), float(space[1].high.reshape(-1)[0])


def _check_bins(n_bins: Any) -> int:
    if isinstance(n_bins, bool) or not isinstance(n_bins, int | np.integer) or n_bins < 1:
        raise ValueError(f"n_bins must be a positive integer, got {n_bins!r}")
    return int(n_bins)


class _BinnedAction(gym.ActionWrapper):
    """Shared part of the two discrete adapters: ``u`` in ``n_bins`` equal bins up to ``u_max``."""

    def __init__(self, env: gym.Env, n_bins: int = DEFAULT_N_BINS) -> None:
        super().__init__(env)
        self.n_groups, self.u_max = _native_space(env)
        self.n_bins = _check_bins(n_bins)

    @property
    def u_values(self) -> np.ndarray:
        """``(n_bins,)`` the inputs ``u`` of the bins, ascending, ending at ``u_max``."""
        return self.u_max * np.arange(1, self.n_bins + 1) / self.n_bins

    def _u(self, b: int) -> np.ndarray:
        return np.array([self.u_max * (b + 1) / self.n_bins])

    def _bin(self, u: float) -> int:
        """The bin whose ``u`` is nearest to ``u`` (ties to the lower bin)."""
        uf = validation.action_u(u, self.u_max)
        return int(np.argmin(np.abs(self.u_values - uf)))

    def _group(self, group: Any) -> int:
        return validation.action_group(group, self.n_groups)


class DiscreteAction(_BinnedAction):
    """Expose ``(group, u)`` as ``Discrete(m * n_bins)``: index ``i`` is group ``i // n_bins``
    with ``u = u_max * (i % n_bins + 1) / n_bins``.

    For DQN, PPO and A2C.  A non-integer (a bool, a float even if integral, a string) or
    out-of-range index raises ``ValueError``.
    """

    def __init__(self, env: gym.Env, n_bins: int = DEFAULT_N_BINS) -> None:
        super().__init__(env, n_bins)
        self.action_space = spaces.Discrete(self.n_groups * self.n_bins)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        """Decode an index to the native ``(group, u)``."""
        n = int(self.action_space.n)
        i = int(validation.integer_array(action, f"a Discrete({n}) action", ()))
        if not 0 <= i < n:
            raise ValueError(f"expected an integer action in [0, {n}), got {i}")
        g, b = divmod(i, self.n_bins)
        return g, self._u(b)

    def encode(self, group: int, u: float) -> int:
        """The index of ``(group, nearest bin of u)``; exact inverse of :meth:`action` on the bins."""
        return self._group(group) * self.n_bins + self._bin(u)


class MultiDiscreteAction(_BinnedAction):
    """Expose ``(group, u)`` as ``MultiDiscrete([m, n_bins])``: ``(g, b)`` is group ``g``
    with ``u = u_max * (b + 1) / n_bins``.

    For PPO and A2C (SB3's DQN takes no ``MultiDiscrete``).  Its factored form lets a
    policy choose the group and the input with two independent heads.
    """

    def __init__(self, env: gym.Env, n_bins: int = DEFAULT_N_BINS) -> None:
        super().__init__(env, n_bins)
        self.action_space = spaces.MultiDiscrete([self.n_groups, self.n_bins])

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        """Decode ``(g, b)`` to the native ``(group, u)``."""
        a = validation.integer_array(action, "a MultiDiscrete action (group, bin)", (2,))
        g, b = int(a[0]), int(a[1])
        if not (0 <= g < self.n_groups and 0 <= b < self.n_bins):
            raise ValueError(
                f"expected group in [0, {self.n_groups}) and bin in [0, {self.n_bins}), got {action!r}"
            )
        return g, self._u(b)

    def encode(self, group: int, u: float) -> np.ndarray:
        """``[group, nearest bin of u]``; exact inverse of :meth:`action` on the bins."""
        return np.array([self._group(group), self._bin(u)], dtype=np.int64)


class BoxAction(gym.ActionWrapper):
    """Expose ``(group, u)`` as ``Box(-1, 1, (m + 1,), float32)``: the group is the argmax of
    the first ``m`` scores (ties to the lowest index) and ``u = u_max * (clip(a[m], -1, 1) + 1) / 2``.

    For SAC, TD3 and PPO.  A wrong shape, a non-finite entry or a non-real one (complex, bool,
    string) raises ``ValueError``.
    """

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n_groups, self.u_max = _native_space(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.n_groups + 1,), dtype=np.float32)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        """Decode scores and input to the native ``(group, u)``."""
        a = validation.float_array(action, "a Box action", self.action_space.shape)
        g = int(np.argmax(a[: self.n_groups]))
        u = self.u_max * (min(max(a[-1], -1.0), 1.0) + 1.0) / 2.0
        # The affine map can overshoot u_max by one ulp; the env rejects u > u_max.
        return g, np.array([min(u, self.u_max)])

    def encode(self, group: int, u: float) -> np.ndarray:
        """A float64 action that decodes to ``(group, u)``: score 1 for ``group``, -1 elsewhere."""
        g = validation.action_group(group, self.n_groups)
        uf = validation.action_u(u, self.u_max)
        a = -np.ones(self.n_groups + 1)
        a[g] = 1.0
        a[-1] = 2.0 * uf / self.u_max - 1.0
        return a


Adapter = DiscreteAction | MultiDiscreteAction | BoxAction

ADAPTERS: dict[str, type[gym.ActionWrapper]] = {
    "discrete": DiscreteAction,
    "multidiscrete": MultiDiscreteAction,
    "box": BoxAction,
}
"""Adapter name (the ``adapter=`` keyword, lower case) -> wrapper class."""

ID_SUFFIXES: dict[str, str] = {"discrete": "Discrete", "multidiscrete": "MultiDiscrete", "box": "Box"}
"""Adapter name -> the part inserted before ``-v0`` in its registered ids."""


def wrap(env: gym.Env, adapter: str, n_bins: int = DEFAULT_N_BINS) -> gym.ActionWrapper:
    """Wrap a native StressBot env in the adapter called ``adapter`` (see :data:`ADAPTERS`)."""
    key = str(adapter).lower()
    if key not in ADAPTERS:
        raise ValueError(f"unknown action adapter {adapter!r}; choose one of {sorted(ADAPTERS)}")
    if key == "box":
        if n_bins != DEFAULT_N_BINS:
            raise ValueError("n_bins applies to the discrete adapters only, not to 'box'")
        return BoxAction(env)
    return ADAPTERS[key](env, n_bins=n_bins)


def make_adapted(adapter: str = "discrete", n_bins: int = DEFAULT_N_BINS, **kwargs: Any) -> gym.Env:
    """Entry point of the adapter ids: a ``StressBotEnv(**kwargs)`` wrapped in ``adapter``.

    ``kwargs`` are the env's own keywords (every ``ScenarioConfig`` option and
    ``render_mode``); ``gym.make`` adds the id's time limit outside the adapter.
    """
    # Imported here: the registration reads this module, and ``import stressbot_gym`` must not load
    # the env's compiled kernels (numba) and pymunk.
    from stressbot_gym.envs.stressbot import StressBotEnv

    key = str(adapter).lower()
    if key not in ADAPTERS:  # checked before the env is built, so the message names the real problem
        raise ValueError(f"unknown action adapter {adapter!r}; choose one of {sorted(ADAPTERS)}")
    return wrap(StressBotEnv(**kwargs), key, n_bins)


def adapter_for_space(env: gym.Env, action_space: spaces.Space) -> gym.ActionWrapper:
    """The adapter around the native ``env`` whose action space equals ``action_space``.

    Used to decode a model trained on an adapted env when it carries no adapter
    metadata.  Raises ``ValueError`` when no adapter of ``env`` has that space.
    """
    m, _ = _native_space(env)
    candidates: list[gym.ActionWrapper] = [BoxAction(env)]
    if isinstance(action_space, spaces.Discrete) and int(action_space.n) % m == 0:
        candidates.append(DiscreteAction(env, n_bins=int(action_space.n) // m))
    if isinstance(action_space, spaces.MultiDiscrete) and action_space.nvec.shape == (2,):
        candidates.append(MultiDiscreteAction(env, n_bins=int(action_space.nvec[1])))
    for cand in candidates:
        if cand.action_space == action_space:
            return cand
    raise ValueError(
        f"no action adapter of this env (m = {m} groups) has the action space {action_space}: "
        f"expected Discrete(m * n_bins), MultiDiscrete([m, n_bins]) or Box(-1, 1, ({m + 1},))"
    )


def unwrap_adapter(env: gym.Env) -> gym.ActionWrapper | None:
    """The first adapter in ``env``'s wrapper chain, or None if it has none."""
    e: Any = env
    while isinstance(e, gym.Wrapper):
        if isinstance(e, DiscreteAction | MultiDiscreteAction | BoxAction):
            return e
        e = e.env
    return None


def discrete_adapter(env: gym.Env) -> gym.ActionWrapper:
    """The outermost ``Discrete`` action wrapper of ``env`` (decodes an index to the native action).

    Raises ``TypeError`` when there is none, or when an observation wrapper sits outside it (learning
    from an expert executes the expert's action through the adapter, which would skip that wrapper).
    """
    space = env.action_space
    if not isinstance(space, spaces.Discrete):
        raise TypeError(
            f"learning from an expert needs a Discrete action adapter, got the action space {space}"
        )
    e: Any = env
    while e is not None:
        if isinstance(e, gym.ActionWrapper) and e.action_space == space:
            return e
        if isinstance(e, gym.ObservationWrapper) and e is not env:
            raise TypeError(
                f"{type(e).__name__} sits outside the action adapter; demonstrations that execute the "
                "expert's action would skip it (put observation wrappers inside the adapter)"
            )
        e = getattr(e, "env", None)
    raise TypeError("no Discrete action adapter (DiscreteAction or the options' StructuredAction) in the env")
