"""NC-CA for large swarms (issue 14): sub-goal planning, and one replay-verified episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from agents.ncca import SCALE_OPTIONS, NCCAPolicy
from agents.replay import record_episode, replay
from stressbot_gym.planning.nc import solve_min_effort


def test_subgoals_keep_every_target_within_reach_of_its_robot():
    calls = []

    def recording(starts, headings, goals, groups, **kw):
        calls.append((starts.copy(), goals.copy()))
        return solve_min_effort(starts, headings, goals, groups, **kw)

    env = gym.make("StressBot-Random30-v0")
    policy = NCCAPolicy(env, seed=0, solver=recording, **{**SCALE_OPTIONS, "subgoal": 2.0})
    record_episode(env, policy, seed=0, policy_seed=0, max_steps=3)
    assert calls
    for P, T in calls:
        assert np.hypot(*(T - P).T).max() <= 2.0 + 1e-9


def test_subgoal_must_be_positive():
    env = gym.make("StressBot-Random14-v0")
    with pytest.raises(ValueError, match="subgoal"):
        NCCAPolicy(env, subgoal=0.0)


def test_scale_variant_on_random5_is_collision_free_and_reaches_the_goals():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=1, **SCALE_OPTIONS)
    rec = record_episode(env, policy, seed=1, policy_seed=1)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free and res.success and rec.terminated


def test_scale_variant_solves_a_14_robot_case_collision_free():
    # A large-swarm case in the suite (issue 14): case 2 of Random14 takes about 60 NC solves.  The
    # budget is generous so that a loaded machine cannot change the episode.
    env = gym.make("StressBot-Random14-v0")
    policy = NCCAPolicy(env, seed=2, **{**SCALE_OPTIONS, "time_budget": 600.0})
    rec = record_episode(env, policy, seed=2, policy_seed=2)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert rec.terminated and res.success and res.collision_free
    assert policy.info["status"] == "done" and rec.n_steps < env.spec.max_episode_steps
