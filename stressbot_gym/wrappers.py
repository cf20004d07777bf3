"""Action adapters: SB3 and most RL libraries support no ``Tuple`` action space.

Both adapters decode exactly to the native ``(group, u)`` action:

* :class:`DiscreteAction` - ``Discrete(m * n_bins)`` for DQN / PPO / A2C; index
  ``i`` is group ``i // n_bins`` with ``u = u_max * (i % n_bins + 1) / n_bins``
  (``u = 0`` would waste a step, so the bins start at ``u_max / n_bins``).
* :class:`BoxAction` - ``Box(-1, 1, (m + 1,), float32)`` for SAC / TD3 / PPO;
  the group is the argmax of the first m scores (ties to the lowest index) and
  ``u = u_max * (a[m] + 1) / 2``, clipped to ``[0, u_max]``.

Wrap any StressBot env: ``DiscreteAction(gym.make("stressbot_gym:StressBot-Random5-v0"))``.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces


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


class DiscreteAction(gym.ActionWrapper):
    """Expose ``(group, u)`` as ``Discrete(m * n_bins)``; see the module docstring."""

    def __init__(self, env: gym.Env, n_bins: int = 7) -> None:
        super().__init__(env)
        if int(n_bins) != n_bins or n_bins < 1:
            raise ValueError(f"n_bins must be a positive integer, got {n_bins!r}")
        self.n_groups, self.u_max = _native_space(env)
        self.n_bins = int(n_bins)
        self.action_space = spaces.Discrete(self.n_groups * self.n_bins)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        a = np.asarray(action)
        if a.shape not in ((), (1,)) or not np.issubdtype(a.dtype, np.integer):
            raise ValueError(f"expected an integer action in [0, {self.action_space.n}), got {action!r}")
        i = int(a.reshape(()))
        if not 0 <= i < self.action_space.n:
            raise ValueError(f"expected an integer action in [0, {self.action_space.n}), got {i}")
        g, b = divmod(i, self.n_bins)
        return g, np.array([self.u_max * (b + 1) / self.n_bins])


class BoxAction(gym.ActionWrapper):
    """Expose ``(group, u)`` as ``Box(-1, 1, (m + 1,))``; see the module docstring."""

    def __init__(self, env: gym.Env) -> None:
        super().__init__(env)
        self.n_groups, self.u_max = _native_space(env)
        self.action_space = spaces.Box(-1.0, 1.0, shape=(self.n_groups + 1,), dtype=np.float32)

    def action(self, action: Any) -> tuple[int, np.ndarray]:
        a = np.asarray(action, dtype=np.float64)
        if a.shape != self.action_space.shape or not np.all(np.isfinite(a)):
            raise ValueError(f"expected a finite action of shape {self.action_space.shape}, got {action!r}")
        g = int(np.argmax(a[: self.n_groups]))
        u = min(max(self.u_max * (a[-1] + 1.0) / 2.0, 0.0), self.u_max)
        return g, np.array([u])
