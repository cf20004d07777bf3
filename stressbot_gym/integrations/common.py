"""What every integration and example shares: optional imports, seeds and the held-out evaluation.

Examples train on episodes seeded from :data:`TRAIN_SEED` upwards and report the success rate of
greedy episodes on seeds ``0 .. N-1`` (``evaluate.py``'s test seeds), like ``train.py``.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from types import ModuleType
from typing import Any

import gymnasium as gym
import numpy as np

TRAIN_SEED = 100_000
"""Training envs reset first with ``TRAIN_SEED + k`` (far from the held-out seeds 0 .. N-1)."""


def require(module: str, extra: str) -> ModuleType:
    """Import ``module`` or raise ``ImportError`` naming the pip extra that installs it."""
    try:
        return importlib.import_module(module)
    except ImportError as e:
        raise ImportError(
            f"{module} is not installed; install stressbot-gym's {extra!r} extra: "
            f'pip install -e ".[{extra}]" (or pip install "stressbot-gym[{extra}]")'
        ) from e


def held_out_success_rate(
    act: Callable[[np.ndarray], Any], env_id: str, n_episodes: int, **env_kwargs: Any
) -> float:
    """Fraction of greedy episodes ``reset(seed=k)``, ``k = 0 .. n_episodes-1``, that reach every goal.

    ``act`` maps one observation to one action of ``env_id``'s action space.  An episode succeeds
    when it ends with ``terminated`` and ``info["is_success"]`` (as in ``evaluate.py``); it ends at
    the id's time limit otherwise.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
    env = gym.make(env_id, **env_kwargs)
    successes = 0
    try:
        for seed in range(n_episodes):
            obs, _ = env.reset(seed=seed)
            while True:
                obs, _, terminated, truncated, info = env.step(act(obs))
                if terminated or truncated:
                    successes += bool(terminated and info["is_success"])
                    break
    finally:
        env.close()
    return successes / n_episodes


def report(success_rate: float, n_episodes: int) -> str:
    """The line every example prints last (the tests read it)."""
    return f"held-out success rate: {success_rate:.3f} over {n_episodes} episodes (seeds 0..{n_episodes - 1})"
