"""Registered environment ids (idempotent; runs when ``stressbot_gym`` is imported).

Three families, all registered by :func:`register_envs`:

* the paper's scenarios (:data:`SCENARIOS`, unchanged since v0: Paper6, Random5,
  ObstaclesA/B and the generic ``StressBot-v0``);
* the RL ladder (:data:`LADDER`): easier tasks, from one robot up to the paper's
  Random5 and obstacle scenarios, with coarser goal tolerances, a turning radius
  that makes one full turn cost ``u_max``, and short episodes;
* adapter ids (:data:`ADAPTED`): for every native id ``StressBot-X-v0`` above,
  ``StressBot-X-Discrete-v0``, ``StressBot-X-MultiDiscrete-v0`` and
  ``StressBot-X-Box-v0`` expose the action through the adapters of
  :mod:`stressbot_gym.wrappers`, so SB3 and rl-zoo3 can train on them as they are.

Time limits come from ``max_episode_steps`` here, never from ``terminated``.
Other libraries can call :func:`register_envs` from their own hooks (e.g.
rl-zoo3's ``--gym-packages stressbot_gym`` simply imports the package).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from stressbot_gym.scenarios import OBSTACLES_A, OBSTACLES_B, PAPER6, RANDOM5
from stressbot_gym.wrappers import ID_SUFFIXES

ENTRY_POINT = "stressbot_gym.envs.stressbot:StressBotEnv"
ADAPTED_ENTRY_POINT = "stressbot_gym.wrappers:make_adapted"
VECTOR_ENTRY_POINT = "stressbot_gym.envs.vector:StressBotVectorEnv"
"""``gym.make_vec(id, N, vectorization_mode="vector_entry_point")`` of every id (native and adapter)."""

# id -> (kwargs, max_episode_steps).  Limits leave NC-CA room to finish (its random walks
# and re-planning take many more steps than one open-loop NC plan).
SCENARIOS: dict[str, tuple[dict[str, Any], int]] = {
    "StressBot-v0": ({}, 1000),
    "StressBot-Paper6-v0": (PAPER6, 1000),
    "StressBot-Random5-v0": (RANDOM5, 1000),
    "StressBot-ObstaclesA-v0": (OBSTACLES_A, 3000),
    "StressBot-ObstaclesB-v0": (OBSTACLES_B, 3000),
}

U_MAX = 3.5
LADDER_TURNING_RADIUS = U_MAX / (2.0 * np.pi)
"""r = u_max / (2 pi) ~ 0.557: the largest input turns a non-member exactly once around, so
every heading change in (0, 2 pi] is one step and the 7 bins of the discrete adapter turn by
multiples of 2 pi / 7.  The paper's r = 0.05 turns by 70 rad at u_max: a heading then depends
on u modulo 0.31, which no coarse discretisation (and little RL) can use."""

_EASY: dict[str, Any] = {"u_max": U_MAX, "turning_radius": LADDER_TURNING_RADIUS, "goal_tolerance": 1.0}

# The RL ladder, easiest first.  Each rung changes one or two things from the one below.
LADDER: dict[str, tuple[dict[str, Any], int]] = {
    # One robot in G2 only: G1 turns it, G2 drives it.  A pure steer-and-drive task.
    "StressBot-OneRobot-v0": ({**_EASY, "n_robots": 1, "n_groups": 2, "arena_size": (10.0, 10.0)}, 50),
    # Two robots, two groups: each robot drives exactly when the other turns.
    "StressBot-TwoRobots-v0": ({**_EASY, "n_robots": 2, "n_groups": 2, "arena_size": (10.0, 10.0)}, 100),
    # Three robots need three groups (Table I); G1 has no member and turns everyone.
    "StressBot-ThreeRobots-v0": ({**_EASY, "n_robots": 3, "n_groups": 3, "arena_size": (10.0, 10.0)}, 150),
    # The paper's Random5 (5 robots / 3 groups, 20 x 20), with the ladder's r and tolerance.
    "StressBot-Random5Easy-v0": ({**RANDOM5, **_EASY}, 200),
    # ObstaclesA (two circular obstacles mid-field), with the ladder's r and tolerance.
    "StressBot-ObstaclesEasy-v0": ({**OBSTACLES_A, **_EASY}, 300),
}

LADDER_ORDER: tuple[str, ...] = (
    *LADDER,
    "StressBot-Random5-v0",
    "StressBot-ObstaclesA-v0",
    "StressBot-ObstaclesB-v0",
    "StressBot-Paper6-v0",
)
"""The ladder from the easiest rung up to the paper's own scenarios (which stay as they are)."""


def adapter_id(env_id: str, adapter: str) -> str:
    """``adapter_id("StressBot-Random5-v0", "box") == "StressBot-Random5-Box-v0"``."""
    name, sep, version = env_id.rpartition("-v")
    if not sep or not version.isdigit():
        raise ValueError(f"{env_id!r} is not a versioned id of the form Name-vN")
    key = str(adapter).lower()
    if key not in ID_SUFFIXES:
        raise ValueError(f"unknown action adapter {adapter!r}; choose one of {sorted(ID_SUFFIXES)}")
    return f"{name}-{ID_SUFFIXES[key]}-v{version}"


ADAPTED: dict[str, tuple[str, str]] = {
    adapter_id(base, adapter): (base, adapter) for base in (*SCENARIOS, *LADDER) for adapter in ID_SUFFIXES
}
"""Adapter id -> ``(native id, adapter name)``; same scenario kwargs and time limit as the native id."""


def _native(env_id: str) -> tuple[dict[str, Any], int]:
    return SCENARIOS[env_id] if env_id in SCENARIOS else LADDER[env_id]


def register_envs() -> None:
    """Register every stressbot-gym id with gymnasium; calling it again is a no-op."""
    for env_id in (*SCENARIOS, *LADDER):
        if env_id in gym.registry:
            continue
        kwargs, limit = _native(env_id)
        gym.register(
            id=env_id,
            entry_point=ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs=dict(kwargs),
            max_episode_steps=limit,
        )
    for env_id, (base, adapter) in ADAPTED.items():
        if env_id in gym.registry:
            continue
        kwargs, limit = _native(base)
        gym.register(
            id=env_id,
            entry_point=ADAPTED_ENTRY_POINT,
            vector_entry_point=VECTOR_ENTRY_POINT,
            kwargs={"adapter": adapter, **kwargs},
            max_episode_steps=limit,
        )


def registered_ids() -> list[str]:
    """Every native-action id this package registers (paper scenarios, then the ladder).

    The adapter ids, whose actions SB3 accepts, are listed by :func:`adapter_ids`.
    """
    return [*SCENARIOS, *LADDER]


def adapter_ids() -> list[str]:
    """Every adapter id this package registers (see :data:`ADAPTED`)."""
    return list(ADAPTED)


def native_id(env_id: str) -> str:
    """The native-action id behind ``env_id`` (itself when it is native or unknown to this package)."""
    return ADAPTED[env_id][0] if env_id in ADAPTED else env_id
