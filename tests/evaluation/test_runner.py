"""The one episode runner: honest counting from the env, any predict-style policy, native or adapted envs."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from stressbot_gym.agents.base import Policy
from stressbot_gym.evaluation.runner import ROW_FIELDS, run_episode

ENV = "StressBot-OneRobot-v0"


class _Idle(Policy):
    """Turns everyone in place forever: never succeeds, always hits the step limit."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        return (0, np.array([0.1])), state


class _GivesUp(_Idle):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        self.info["timed_out"] = True
        self.info["planning_time"] = 0.25
        return super().predict(observation, state, episode_start, deterministic)


class _Crashes(_Idle):
    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        raise RuntimeError("solver exploded")


class _Oracle(Policy):
    """Drives straight at the goal: turn (G1) until facing it, then drive (G2)."""

    def predict(self, observation, state=None, episode_start=None, deterministic=True):
        u = self.env.unwrapped
        d = u.goals[0] - u.positions[0]
        err = (np.arctan2(d[1], d[0]) - u.headings[0]) % (2 * np.pi)
        if err > 1e-9 and abs(err - 2 * np.pi) > 1e-9:
            return (0, np.array([err * u.scenario.turning_radius[0]])), state
        return (1, np.array([min(np.hypot(*d), u.scenario.u_max)])), state


def test_time_outs_and_failures_are_counted_from_the_env():
    env = gym.make(ENV)
    row, _ = run_episode(_Idle(env), env, seed=0)
    assert not row["success"] and row["truncated"] and row["timed_out"] and not row["policy_timed_out"]
    assert row["steps"] == env.spec.max_episode_steps and row["end"] == "step_limit"
    row, _ = run_episode(_GivesUp(env), env, seed=0)
    assert row["policy_timed_out"] and row["timed_out"] and row["planning_time_s"] == 0.25
    row, _ = run_episode(_Crashes(env), env, seed=0)
    assert not row["success"] and "solver exploded" in row["error"] and row["steps"] == 0
    assert row["end"] == "error" and "RuntimeError" in row["traceback"]
    assert set(ROW_FIELDS) - {"policy", "episode"} <= set(row)


def test_success_needs_terminated_and_is_success():
    env = gym.make(ENV)
    row, traj = run_episode(_Oracle(env), env, seed=0, record=True)
    assert row["success"] and row["terminated"] and not row["timed_out"] and row["collisions"] == 0
    assert row["end"] == "goals"
    assert traj["positions"].shape == (row["steps"] + 1, 1, 2) and len(traj["actions"]) == row["steps"]
    assert all(isinstance(g, int) and isinstance(u, float) for g, u in traj["actions"])
    np.testing.assert_array_equal(traj["goals"], env.unwrapped.goals)


def test_same_seed_same_episode():
    env = gym.make(ENV)
    a = run_episode(_Oracle(env), env, seed=3, record=True)[1]
    b = run_episode(_Oracle(env), env, seed=3, record=True)[1]
    np.testing.assert_array_equal(a["positions"], b["positions"])


def test_any_predict_object_on_an_adapted_env():
    """No Policy base, no reset, no info: an SB3-style object on a Discrete adapter id."""

    class Plain:
        def predict(self, obs, state=None, episode_start=None, deterministic=True):
            return 0, state

    env = gym.make("StressBot-OneRobot-Discrete-v0")
    row, traj = run_episode(Plain(), env, seed=1, record=True, max_steps=5)
    assert row["steps"] == 5 and row["end"] == "max_steps" and row["status"] == ""
    assert traj["positions"].shape == (6, 1, 2) and traj["actions"] == [0] * 5


def test_stop_rule_and_step_hook():
    env = gym.make(ENV)
    seen = []
    row, _ = run_episode(
        _Idle(env),
        env,
        seed=0,
        on_step=lambda k, a, o, r, info: seen.append(k),
        stop=lambda policy, info: "enough" if len(seen) == 3 else None,
    )
    assert seen == [1, 2, 3] and row["end"] == "enough" and row["steps"] == 3


@pytest.mark.parametrize("policy_seed", ["same", None, 7])
def test_policy_is_reset_with_the_requested_seed(policy_seed):
    env = gym.make(ENV)
    p = _Idle(env, seed=99)
    run_episode(p, env, seed=5, policy_seed=policy_seed, max_steps=1)
    assert p.seed == {"same": 5, None: 99, 7: 7}[policy_seed]
