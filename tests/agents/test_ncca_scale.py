"""NC-CA for large swarms (issue 14): sub-goal planning, and one replay-verified episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from agents.ncca import SCALE_OPTIONS, SUBGOAL_OPTIONS, NCCAPolicy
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
    # A large-swarm case in the suite (issue 14).  The budget is generous so that a loaded machine
    # cannot change the episode.
    env = gym.make("StressBot-Random14-v0")
    policy = NCCAPolicy(env, seed=2, **{**SCALE_OPTIONS, "time_budget": 600.0})
    rec = record_episode(env, policy, seed=2, policy_seed=2)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert rec.terminated and res.success and res.collision_free
    assert policy.info["status"] == "done" and rec.n_steps < env.spec.max_episode_steps


def test_plan_clearance_sets_ncs_clearance_term_from_the_scenario():
    env = gym.make("StressBot-ObstaclesA-v0")
    sc = env.unwrapped.scenario
    R = float(sc.robot_radius)
    w, h = sc.arena_size
    policy = NCCAPolicy(env, plan_clearance=0.4)
    opts = policy.nc_options
    assert opts["clearance"] == pytest.approx(2 * R + 0.4)
    assert opts["clearance_box"] == pytest.approx((R + 0.2, w - R - 0.2, R + 0.2, h - R - 0.2))
    assert len(opts["clearance_circles"]) == len(sc.obstacles)
    for (x, y, rho), (ox, oy, orad) in zip(opts["clearance_circles"], sc.obstacles, strict=True):
        assert (x, y) == (ox, oy) and rho == pytest.approx(orad + R + 0.2)
    assert "clearance" not in NCCAPolicy(env).nc_options  # off by default: the paper's NC


def test_plan_clearance_must_not_be_negative():
    env = gym.make("StressBot-Random14-v0")
    with pytest.raises(ValueError, match="plan_clearance"):
        NCCAPolicy(env, plan_clearance=-0.1)


def test_clearance_plans_are_followed_further_than_plain_ones():
    # The point of the clearance term: NC-CA leaves a plan at its first predicted collision, so plans
    # that cross fewer paths need fewer re-plans for the same number of steps.
    env = gym.make("StressBot-Random30-v0")
    steps, calls = {}, {}
    for name, options in (("plain", {**SCALE_OPTIONS, "plan_clearance": None}), ("clear", SCALE_OPTIONS)):
        policy = NCCAPolicy(env, seed=0, **{**options, "time_budget": 600.0})
        rec = record_episode(env, policy, seed=0, policy_seed=0, max_steps=150)
        res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
        assert res.collision_free
        steps[name], calls[name] = rec.n_steps, policy.info["n_nc_calls"]
    assert steps["plain"] == steps["clear"] == 150
    assert calls["clear"] * 2 <= calls["plain"], calls


def test_subgoal_options_stay_selectable():
    assert SUBGOAL_OPTIONS["subgoal"] == 3.0 and "plan_clearance" not in SUBGOAL_OPTIONS
    assert SCALE_OPTIONS["plan_clearance"] > 0
