"""Registered environment ids (idempotent; runs when ``stressbot_gym`` is imported).

Time limits come from ``max_episode_steps`` here, never from ``terminated``.
Other libraries can call :func:`register_envs` from their own hooks (e.g.
rl-zoo3's ``--gym-packages stressbot_gym`` simply imports the package).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym

from stressbot_gym.scenarios import OBSTACLES_A, OBSTACLES_B, PAPER6, RANDOM5

ENTRY_POINT = "stressbot_gym.envs.stressbot:StressBotEnv"

# id -> (kwargs, max_episode_steps).  Limits leave NC-CA room to finish (its random walks
# and re-planning take many more steps than one open-loop NC plan).
SCENARIOS: dict[str, tuple[dict[str, Any], int]] = {
    "StressBot-v0": ({}, 1000),
    "StressBot-Paper6-v0": (PAPER6, 1000),
    "StressBot-Random5-v0": (RANDOM5, 1000),
    "StressBot-ObstaclesA-v0": (OBSTACLES_A, 3000),
    "StressBot-ObstaclesB-v0": (OBSTACLES_B, 3000),
}


def register_envs() -> None:
    """Register every stressbot-gym id with gymnasium; calling it again is a no-op."""
    for env_id, (kwargs, limit) in SCENARIOS.items():
        if env_id in gym.registry:
            continue
        gym.register(id=env_id, entry_point=ENTRY_POINT, kwargs=dict(kwargs), max_episode_steps=limit)


def registered_ids() -> list[str]:
    """Every id this package registers."""
    return list(SCENARIOS)
