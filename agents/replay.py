"""Episode recording for the independent replay checker; :func:`replay` itself lives in the library.

:func:`record_episode` runs a policy on an environment and keeps what
:func:`stressbot_gym.verification.replay.replay` needs to re-check the episode independently (its
initial state and actions).  ``replay``, ``ReplayResult`` and ``ReplayCollision`` are re-exported
here so that ``from agents.replay import record_episode, replay`` keeps working.

Typical use::

    rec = record_episode(env, policy, seed=3)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free and res.success
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from stressbot_gym.types import FloatArray
from stressbot_gym.verification.replay import ReplayCollision, ReplayResult, replay

__all__ = ["EpisodeRecord", "ReplayCollision", "ReplayResult", "record_episode", "replay"]


@dataclass
class EpisodeRecord:
    """What :func:`record_episode` keeps of one episode: enough to replay it independently.

    Attributes:
        starts, headings, goals: the episode's initial state (copies, float64).
        actions: the ``(group, u)`` actions taken, as plain ``(int, float)``.
        env_positions: ``(n, 2)`` the environment's final positions (to cross-check the replay).
        env_collisions: contact events the environment itself reported, summed over the episode.
        travel: the environment's final ``info["travel"]``.
        terminated, truncated: how the episode ended.
        is_success: the environment's final ``info["is_success"]``.
        wall_time: wall time of the whole episode, env steps included [s].
        policy_info: a copy of ``policy.info`` at the end of the episode.
    """

    starts: FloatArray
    headings: FloatArray
    goals: FloatArray
    actions: list[tuple[int, float]] = field(default_factory=list)
    env_positions: FloatArray | None = None
    env_collisions: int = 0
    travel: float = 0.0
    terminated: bool = False
    truncated: bool = False
    is_success: bool = False
    wall_time: float = 0.0
    policy_info: dict[str, Any] = field(default_factory=dict)

    @property
    def n_steps(self) -> int:
        """Number of actions taken."""
        return len(self.actions)


def record_episode(
    env: Any,
    policy: Any,
    *,
    seed: int | None = None,
    policy_seed: int | None = None,
    max_steps: int | None = None,
) -> EpisodeRecord:
    """Run one episode of ``policy`` on ``env`` and record it for :func:`replay`.

    Args:
        env: a (possibly wrapped) StressBot environment; its ``TimeLimit`` ends the episode.
        policy: any :class:`agents.base.Policy`; ``policy.reset(policy_seed)`` is called after
            ``env.reset``.
        seed: passed to ``env.reset``.
        policy_seed: reseeds the policy for this episode (``None``: it continues its generator), so
            that an episode can be reproduced on its own.
        max_steps: optional extra cap on the number of steps (for environments without a time limit).

    Returns:
        The episode's initial state, actions and final environment statistics.
    """
    t0 = time.perf_counter()
    obs, info = env.reset(seed=seed)
    policy.reset(policy_seed)
    rec = EpisodeRecord(
        starts=np.array(info["positions"], dtype=np.float64),
        headings=np.array(info["headings"], dtype=np.float64),
        goals=np.array(info["goals"], dtype=np.float64),
    )
    state: Any = None
    start = np.ones((1,), dtype=bool)
    while max_steps is None or rec.n_steps < max_steps:
        action, state = policy.predict(obs, state=state, episode_start=start, deterministic=True)
        start = np.zeros((1,), dtype=bool)
        g, u = action
        rec.actions.append((int(g), float(np.asarray(u, dtype=np.float64).reshape(()))))
        obs, _, terminated, truncated, info = env.step(action)
        rec.env_collisions += int(info["collisions"])
        if terminated or truncated:
            rec.terminated, rec.truncated = bool(terminated), bool(truncated)
            break
    rec.env_positions = np.array(info["positions"], dtype=np.float64)
    rec.travel = float(info["travel"])
    rec.is_success = bool(info["is_success"])
    rec.wall_time = time.perf_counter() - t0
    rec.policy_info = dict(policy.info)
    return rec
