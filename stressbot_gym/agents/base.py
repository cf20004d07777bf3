"""The policy interface shared by every agent, scripted or learned.

Modelled on SB3's ``BasePolicy.predict``: ``evaluate.py`` calls
``predict(observation, state, episode_start, deterministic)`` on every agent
alike and gets back a native ``(group, u)`` action.  Scripted planners are
constructed with the environment, ``Policy(env, seed=..., **options)``, and read
the exact float64 simulator state from ``env.unwrapped.snapshot()`` rather than
the normalised observation (see :mod:`stressbot_gym.agents.scripted`).
"""

from __future__ import annotations

from abc import ABC, abstractmethod
from typing import Any

import numpy as np

from stressbot_gym.types import Action


class Policy(ABC):
    """Base class of every agent.

    Subclasses implement :meth:`predict` and may override :meth:`reset` (called
    at the start of each episode, after ``env.reset``) and :attr:`info` (a dict
    of per-episode diagnostics such as planning time or a time-out flag, read
    by ``evaluate.py``).
    """

    name: str = "policy"

    def __init__(self, env: Any, seed: int | None = None) -> None:
        self.env = env
        self.seed = seed
        self.np_random = np.random.default_rng(seed)
        self.info: dict[str, Any] = {}

    def reset(self, seed: int | None = None) -> None:
        """Forget per-episode state. ``seed`` reseeds the policy's own generator."""
        if seed is not None:
            self.seed = seed
            self.np_random = np.random.default_rng(seed)
        self.info = {}

    @abstractmethod
    def predict(
        self,
        observation: np.ndarray,
        state: Any = None,
        episode_start: np.ndarray | None = None,
        deterministic: bool = True,
    ) -> tuple[Action, Any]:
        """Return ``(action, state)`` with ``action`` a valid native ``(group, u)`` action."""

    def check_observation(self, observation: np.ndarray) -> None:
        """Raise ``ValueError`` if ``observation`` does not belong to this policy's environment."""
        space = self.env.observation_space
        obs = np.asarray(observation)
        if obs.shape != space.shape:
            raise ValueError(
                f"{type(self).__name__}: observation of shape {obs.shape} does not belong to its "
                f"environment, whose observations have shape {space.shape}"
            )
