"""Episode recording for the independent replay checker; :func:`replay` itself lives in the library.

:func:`record_episode` runs a policy on an environment and keeps what
:func:`stressbot_gym.verification.replay.replay` needs to re-check the episode independently (its
initial state and actions).  ``replay``, ``ReplayResult`` and ``ReplayCollision`` are re-exported
here so that ``from stressbot_gym.agents.recording import record_episode, replay`` keeps working.

Typical use::

    rec = record_episode(env, policy, seed=3)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free and res.success
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from stressbot_gym.evaluation.runner import run_episode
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
        policy: any :class:`stressbot_gym.agents.base.Policy`; ``policy.reset(policy_seed)`` is called after
            ``env.reset``.
        seed: passed to ``env.reset``.
        policy_seed: reseeds the policy for this episode (``None``: it continues its generator), so
            that an episode can be reproduced on its own.
        max_steps: optional extra cap on the number of steps (for environments without a time limit).

    Returns:
        The episode's initial state, actions and final environment statistics.
    """
    row, traj = run_episode(policy, env, seed, record=True, policy_seed=policy_seed, max_steps=max_steps)
    if row["error"]:  # the recorder is for tests and benchmarks: a crashing policy is a bug, say so
        raise RuntimeError(
            f"policy failed during the recorded episode:\n{row.get('traceback', row['error'])}"
        )
    assert traj is not None and "positions" in traj, "record_episode needs a native StressBot env"
    return EpisodeRecord(
        starts=traj["positions"][0].copy(),
        headings=traj["headings"],
        goals=traj["goals"],
        actions=list(traj["actions"]),
        env_positions=traj["positions"][-1].copy(),
        env_collisions=int(row["collisions"]),
        travel=float(row["travel"]),
        terminated=bool(row["terminated"]),
        truncated=bool(row["truncated"]),
        is_success=bool(row["success"]),
        wall_time=float(row["wall_time_s"]),
        policy_info=dict(getattr(policy, "info", None) or {}),
    )
