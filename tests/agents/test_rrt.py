"""Composition RRT (paper Sec. V-B)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents.recording import record_episode, replay
from stressbot_gym.agents.rrt import CompositionRRTPolicy


def _two_robots(**kw):
    # Two robots, two groups (each robot alone in one), crossing paths in a 6 x 6 arena.
    return gym.make(
        "StressBot-v0",
        n_robots=2,
        n_groups=2,
        arena_size=(6.0, 6.0),
        starts=[(1.0, 1.0), (1.0, 5.0)],
        goals=[(5.0, 5.0), (5.0, 1.0)],
        headings=0.0,
        goal_tolerance=0.3,
        max_episode_steps=500,
        **kw,
    )


def test_finds_a_path_on_an_easy_two_robot_case():
    env = _two_robots()
    policy = CompositionRRTPolicy(env, seed=0, time_budget=30.0)
    rec = record_episode(env, policy, seed=0)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    info = rec.policy_info
    assert info["found_by"] == "tree" and not info["timed_out"]
    assert res.ok and rec.terminated and rec.env_collisions == 0
    assert info["n_nodes"] > 1 and info["path_length"] == rec.n_steps


def test_time_out_plays_the_best_branch_without_collisions():
    env = gym.make("StressBot-Random5-v0")
    policy = CompositionRRTPolicy(env, seed=0, time_budget=0.3)
    rec = record_episode(env, policy, seed=0, max_steps=200)
    info = rec.policy_info
    assert info["timed_out"] and info["status"] == "timed_out" and "no path" in info["timeout_reason"]
    assert all(env.action_space.contains((g, np.array([u]))) for g, u in rec.actions)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free
    assert info["best_distance"] < np.linalg.norm(rec.starts - rec.goals)


def test_nc_connection_reaches_the_goals_on_random5():
    env = gym.make("StressBot-Random5-v0")
    policy = CompositionRRTPolicy(env, seed=0, connect="nc", time_budget=60.0)
    rec = record_episode(env, policy, seed=0)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert rec.policy_info["found_by"] == "nc"
    assert res.ok and rec.terminated


def test_deterministic_given_seed():
    env = _two_robots()
    a = record_episode(env, CompositionRRTPolicy(env, seed=3, max_nodes=300), seed=0)
    b = record_episode(env, CompositionRRTPolicy(env, seed=3, max_nodes=300), seed=0)
    assert a.actions == b.actions


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"goal_bias": 1.5}, "goal_bias"),
        ({"time_budget": 0}, "time_budget"),
        ({"max_nodes": 0}, "max_nodes"),
        ({"step_u": 4.0}, "step_u"),
        ({"connect": "magic"}, "connect"),
        ({"buffer": -1.0}, "buffer"),
    ],
)
def test_options_out_of_range_are_clear_errors(options, match):
    with pytest.raises(ValueError, match=match):
        CompositionRRTPolicy(gym.make("StressBot-Random5-v0"), **options)
