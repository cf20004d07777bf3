"""NC-CA on the RL ladder's easy rungs (issue 12): goals reached within the step limit, collision-free.

The easy rungs have r = u_max / (2 pi) and goal tolerance 1.0, where NC's plans wander far (one
whole turn costs u_max) and the paper's Algorithm 1 timed out on 75 % of StressBot-Random5Easy-v0.
Every episode here is re-checked by the independent replay, not by the planner's own prediction.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from test_ncca import _check_episode  # tests/agents is on sys.path (pytest's rootdir-relative import)

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents import OpenLoopNCPolicy, PurelyOpenLoopNCPolicy, ReplanningNCPolicy, registry
from stressbot_gym.agents.ncca import NCCA_PAPER, NCCAPolicy, _spread_targets
from stressbot_gym.agents.recording import record_episode, replay
from stressbot_gym.sim.paths import PathField


@pytest.mark.parametrize(
    ("env_id", "seed"),
    [
        ("StressBot-TwoRobots-v0", 0),
        ("StressBot-TwoRobots-v0", 3),
        ("StressBot-ThreeRobots-v0", 1),
        ("StressBot-ThreeRobots-v0", 4),
        # Seeds on which the paper's version (NCCA_PAPER) timed out at the 200-step limit.
        ("StressBot-Random5Easy-v0", 0),
        ("StressBot-Random5Easy-v0", 2),
        ("StressBot-Random5Easy-v0", 5),
    ],
)
@pytest.mark.slow
def test_easy_rungs_reach_the_goals_collision_free(env_id, seed):
    env, policy, rec, res = _check_episode(env_id, seed)
    assert rec.terminated and rec.is_success and not rec.truncated
    assert rec.n_steps < env.spec.max_episode_steps
    assert rec.env_collisions == 0
    assert res.collision_free, res.collisions[:3]
    assert res.success  # the replay lands every robot within the tolerance too
    assert res.min_gap >= policy.margin / 2 - 1e-9
    assert policy.info["status"] == "done" and not policy.info["timed_out"]


@pytest.mark.slow
def test_obstacles_easy_lock_seeds_reach_the_goals():
    # Seeds 6 and 9 locked the swarm behind an obstacle before live_turn (the walk and the creep then
    # took ever smaller steps to the 300-step limit); 4 and 11 ran out of steps with 4 candidates.
    for seed in (6, 4):
        env, policy, rec, res = _check_episode("StressBot-ObstaclesEasy-v0", seed)
        assert rec.is_success and rec.n_steps < env.spec.max_episode_steps
        assert rec.env_collisions == 0 and res.collision_free and res.success
        assert policy.info["n_creep_steps"] == 0


def test_a_swarm_whose_every_group_faces_a_contact_is_not_live():
    env = gym.make("StressBot-ObstaclesEasy-v0")
    env.reset(seed=0)
    policy = NCCAPolicy(env, seed=0)
    members = policy.robot.members
    assert members[0].tolist() == [
        False,
        False,
        False,
        True,
        True,
    ]  # G0 = {3, 4}, G1 = {1, 2}, G2 = {0, 2, 4}
    assert members[1].tolist() == [False, True, True, False, False]
    # Robot 2 (in G1 and G2) faces the obstacle at (10, 13) and robot 3 (in G0) the right wall
    # (walls bound the pivots), each 0.2 away.
    P = np.array([[3.0, 3.0], [3.0, 17.0], [7.5, 13.0], [19.8, 10.0], [14.0, 4.0]])
    H = np.array([0.0, 0.0, 0.0, 0.0, np.pi])
    assert policy.checker.free_length(P, H, 1, 3.5) < 0.25 and policy.checker.free_length(P, H, 0, 3.5) < 0.25
    assert not policy._live(P, H)
    # Robot 3 turned away from the wall: G0 can drive, turning everyone else by up to pi.
    H[3] = np.pi
    assert policy._live(P, H)
    assert NCCAPolicy(env, seed=0, live_turn=0.0)._live(P, np.zeros(5))  # the test switched off


def test_paper_options_select_algorithm_1():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, 0, NCCA_PAPER)
    assert policy.follow == "collision" and policy.n_candidates == 1 and policy.walk_candidates == 1
    assert not policy.stop_in_tolerance and policy.goal_slack == 0.0 and policy.wall_clearance == 0.0
    rec = record_episode(env, policy, seed=0, policy_seed=0)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert rec.terminated and rec.env_collisions == 0 and res.collision_free


def test_final_plans_are_cut_where_the_goal_tolerance_is_entered():
    env = gym.make("StressBot-TwoRobots-v0")
    env.reset(seed=0)
    policy = NCCAPolicy(env, seed=0)
    snap = env.unwrapped.snapshot()
    P, H, G = (np.array(a, dtype=np.float64) for a in (snap.positions, snap.headings, snap.goals))
    plan = policy._solve_reaching(P, H, G)
    assert plan is not None
    end = policy._tolerance_index(plan, G)
    d = np.hypot(*(plan.positions - G[None]).transpose(2, 0, 1))
    inside = (d <= env.unwrapped.scenario.goal_tolerance).all(axis=1)
    assert end is not None and inside[end] and not inside[1:end].any()
    key, chosen, collision = policy._assess(plan, G, policy._potential(P, G))
    if collision is None and key[0] == 0.0:  # final: cut at the tolerance, collision-free up to there
        assert len(chosen.u) <= end


def test_targets_spread_close_goals_inside_the_slack():
    G = np.array([[5.0, 5.0], [5.8, 5.0], [10.0, 10.0]])
    T = _spread_targets(G, 0.5, 0.3, 1.0, np.zeros((0, 3)), (20.0, 20.0))
    assert np.all(np.hypot(*(T - G).T) <= 0.5 + 1e-12)
    assert np.hypot(*(T[0] - T[1])) >= 1.6 - 1e-6  # 2 R + d: the walk's separation is reachable
    np.testing.assert_array_equal(T[2], G[2])  # a goal with room keeps its place
    np.testing.assert_array_equal(_spread_targets(G, 0.0, 0.3, 1.0, np.zeros((0, 3)), (20.0, 20.0)), G)


def test_goal_potential_goes_around_obstacles():
    env = gym.make("StressBot-ObstaclesEasy-v0")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    goals = np.array([[15.0, 13.0]] * sc.n_robots)
    field = PathField(sc.arena_size, sc.robot_radius, sc.obstacles, sc.polygons, spacing=0.2)
    behind = np.array([[6.5, 13.0]] * sc.n_robots)  # the obstacle of radius 2 at (10, 13) in between
    straight = np.hypot(*(behind - goals).T)
    assert np.all(field.grid_distances(behind, goals) > straight + 0.5)
    assert np.all(field.grid_distances(goals, goals) < 0.2)
    clear = np.array([[15.0, 17.0]] * sc.n_robots)  # nothing in between: about the straight line
    np.testing.assert_allclose(field.grid_distances(clear, goals), 4.0, atol=0.3)
    # The policy's potential is that field's: summed distance to the tolerance discs.
    policy = NCCAPolicy(env, seed=0)
    tol = float(sc.goal_tolerance)
    expected = np.maximum(field.grid_distances(behind, goals) - tol, 0.0).sum()
    assert policy._potential(behind, goals) == expected


@pytest.mark.parametrize(
    ("option", "value"),
    [
        ("follow", "greedy"),
        ("n_candidates", 0),
        ("goal_slack", 1.0),
        ("wall_clearance", -1.0),
        ("live_turn", -1.0),
        ("live_tries", 0),
    ],
)
def test_bad_options_are_refused(option, value):
    env = gym.make("StressBot-TwoRobots-v0")
    with pytest.raises(ValueError, match=option):
        NCCAPolicy(env, **{option: value})


def test_nc_policies_are_labelled_honestly():
    assert OpenLoopNCPolicy is ReplanningNCPolicy  # the old name stays importable
    env = gym.make("StressBot-TwoRobots-v0")
    assert ReplanningNCPolicy(env).replan_on_deviation
    assert not PurelyOpenLoopNCPolicy(env).replan_on_deviation
    assert registry.policy_class("nc") is ReplanningNCPolicy
    assert registry.policy_class(registry.resolve("nc-open-loop")) is PurelyOpenLoopNCPolicy
