"""THE episode runner: one seeded episode of any policy on any env, counted honestly from the env.

Used by ``evaluate.py``'s sweep, the benchmarks and (through the same call) training-time evaluation
and the replay recorder. A *policy* is any object with SB3's ``predict(obs, state, episode_start,
deterministic) -> (action, state)``; an optional ``reset(seed)`` is called after ``env.reset`` and an
optional ``info`` dict is read at the end (``timed_out``, ``planning_time``, ``status``). The env may
be native or adapted (``info`` passes through the adapters); ``positions`` / ``goals`` in ``info``
are recorded when present.

Per episode:

* success: the episode ended with ``terminated`` and ``info["is_success"]`` (and no exception);
* time-out: ``truncated`` (the step limit) or the policy's own ``info["timed_out"]``;
* travel: the env's ``info["travel"]``; collisions: the sum of ``info["collisions"]``;
* policy time: wall time spent in ``predict``; planning time: the policy's ``info["planning_time"]``
  where it reports one, else the policy time.
"""

from __future__ import annotations

import time
import traceback
from collections.abc import Callable
from typing import Any, Protocol

import numpy as np

ROW_FIELDS = (
    "policy",
    "episode",
    "seed",
    "success",
    "terminated",
    "truncated",
    "policy_timed_out",
    "timed_out",
    "steps",
    "travel",
    "collisions",
    "return",
    "policy_time_s",
    "planning_time_s",
    "wall_time_s",
    "status",
    "end",
    "error",
)
"""The columns of an evaluation row (``policy`` and ``episode`` are added by the caller)."""


class SupportsPredict(Protocol):
    """What the runner needs of a policy (SB3's ``predict``)."""

    def predict(
        self, observation: Any, state: Any = None, episode_start: Any = None, deterministic: bool = True
    ) -> tuple[Any, Any]: ...


StepHook = Callable[[int, Any, Any, float, dict[str, Any]], None]
"""``on_step(step, action, obs, reward, info)``: called after every ``env.step``."""
StopRule = Callable[[Any, dict[str, Any]], "str | None"]
"""``stop(policy, info)``: a reason to end the episode early after a step, or ``None`` to go on."""


def run_episode(
    policy: SupportsPredict,
    env: Any,
    seed: int | None,
    record: bool = False,
    *,
    policy_seed: int | str | None = "same",
    deterministic: bool = True,
    max_steps: int | None = None,
    on_step: StepHook | None = None,
    stop: StopRule | None = None,
) -> tuple[dict[str, Any], dict[str, Any] | None]:
    """Play one episode ``env.reset(seed=seed)``: ``(row, trajectory or None)``.

    ``policy_seed`` reseeds the policy (default: ``seed``, so every episode is reproducible alone;
    ``None`` lets it continue its generator). ``max_steps`` caps an env without a step limit.
    ``record`` returns the trajectory: ``positions`` ``(steps + 1, n, 2)``, ``goals``, the initial
    ``headings`` and the ``actions`` taken as ``(int group, float u)`` (what the independent replay
    reads). An exception from the policy (or from the env on its action) ends the episode as a
    failure with the message in ``row["error"]`` and the traceback in ``row["traceback"]``.
    The row's ``end`` says why it ended: ``goals``, ``terminated``, ``step_limit``, ``max_steps``,
    ``error`` or the reason ``stop`` gave.
    """
    obs, info = env.reset(seed=seed)
    reset = getattr(policy, "reset", None)
    if callable(reset):
        reset(seed=seed if policy_seed == "same" else policy_seed)
    row: dict[str, Any] = {"seed": seed, "error": ""}
    track = record and "positions" in info
    positions = [np.array(info["positions"], dtype=np.float64)] if track else None
    start_info = dict(info)
    actions: list[tuple[int, float]] = []
    terminated = truncated = False
    steps, collisions, ret, policy_time = 0, 0, 0.0, 0.0
    state: Any = None
    end = ""
    t_start = time.perf_counter()
    try:
        while True:
            if max_steps is not None and steps >= max_steps:
                end = "max_steps"
                break
            t0 = time.perf_counter()
            action, state = policy.predict(
                obs, state, episode_start=np.array([steps == 0]), deterministic=deterministic
            )
            policy_time += time.perf_counter() - t0
            if record:
                actions.append(plain_action(action))
            obs, reward, terminated, truncated, info = env.step(action)
            steps += 1
            ret += float(reward)
            collisions += int(info.get("collisions", 0))
            if positions is not None:
                positions.append(np.array(info["positions"], dtype=np.float64))
            if on_step is not None:
                on_step(steps, action, obs, float(reward), info)
            if terminated:
                end = "goals" if info.get("is_success", False) else "terminated"
                break
            if truncated:
                end = "step_limit"
                break
            if stop is not None:
                reason = stop(policy, info)
                if reason:
                    end = str(reason)
                    break
    except Exception as e:  # a policy that crashes fails its episode; the caller's sweep goes on
        row["error"] = f"{type(e).__name__}: {e}"
        row["traceback"] = traceback.format_exc()
        end = "error"
    pinfo = getattr(policy, "info", None) or {}
    policy_timed_out = bool(pinfo.get("timed_out", False))
    planning = pinfo.get("planning_time")
    row.update(
        success=bool(terminated and info.get("is_success", False) and not row["error"]),
        terminated=bool(terminated),
        truncated=bool(truncated),
        policy_timed_out=policy_timed_out,
        timed_out=bool(truncated or policy_timed_out),
        steps=steps,
        travel=float(info.get("travel", 0.0)),
        collisions=collisions,
        policy_time_s=policy_time,
        planning_time_s=float(planning) if planning is not None else policy_time,
        wall_time_s=time.perf_counter() - t_start,
        status=str(pinfo.get("status", "")),
        end=end,
    )
    row["return"] = ret
    if not record:
        return row, None
    trajectory: dict[str, Any] = {"actions": actions}
    if positions is not None:
        trajectory["positions"] = np.asarray(positions)
        trajectory["goals"] = np.asarray(info.get("goals", start_info.get("goals")), dtype=np.float64)
    if "headings" in start_info:
        trajectory["headings"] = np.array(start_info["headings"], dtype=np.float64)
    return row, trajectory


def plain_action(action: Any) -> tuple[int, float]:
    """A native ``(group, u)`` action as plain numbers (adapted actions are kept as given)."""
    try:
        g, u = action
        return int(g), float(np.asarray(u, dtype=np.float64).reshape(()))
    except (TypeError, ValueError):
        return action


def make_env(config: dict[str, Any]) -> Any:
    """The env of an evaluation config: ``gym.make(env_id, **env_kwargs)`` (optional ``max_steps`` limit)."""
    import gymnasium as gym

    import stressbot_gym  # noqa: F401  (registers the ids in worker processes)

    kwargs = dict(config.get("env_kwargs") or {})
    if config.get("max_steps"):
        kwargs["max_episode_steps"] = int(config["max_steps"])
    return gym.make(config["env_id"], **kwargs)
