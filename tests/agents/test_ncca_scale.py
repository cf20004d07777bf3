"""NC-CA for large swarms (issue 14): sub-goal planning, and one replay-verified episode."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents.ncca import NCCA_SCALE, NCCA_SUBGOAL, NCCAPolicy, _spread_targets
from stressbot_gym.agents.recording import record_episode, replay
from stressbot_gym.planning.nc import solve_min_effort
from stressbot_gym.planning.plan import NCPlan


def test_subgoals_keep_every_target_within_reach_of_its_robot():
    calls = []

    def recording(starts, headings, goals, groups, **kw):
        calls.append((starts.copy(), goals.copy()))
        return solve_min_effort(starts, headings, goals, groups, **kw)

    env = gym.make("StressBot-Random30-v0")
    policy = NCCAPolicy(env, 0, NCCA_SCALE, solver=recording, subgoal=2.0)
    record_episode(env, policy, seed=0, policy_seed=0, max_steps=3)
    assert calls
    for P, T in calls:
        # Sub-goals on the way (not the robot's own goal) may be pushed apart by a quarter of it.
        assert np.hypot(*(T - P).T).max() <= 2.0 * 1.25 + 1e-9


def test_subgoal_must_be_positive():
    env = gym.make("StressBot-Random14-v0")
    with pytest.raises(ValueError, match="subgoal"):
        NCCAPolicy(env, subgoal=0.0)


@pytest.mark.slow
def test_scale_variant_on_random5_is_collision_free_and_reaches_the_goals():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, 1, NCCA_SCALE)
    rec = record_episode(env, policy, seed=1, policy_seed=1)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free and res.success and rec.terminated


@pytest.mark.slow
def test_scale_variant_solves_a_14_robot_case_collision_free():
    # A large-swarm case in the suite (issue 14).  The budget is generous so that a loaded machine
    # cannot change the episode.
    env = gym.make("StressBot-Random14-v0")
    policy = NCCAPolicy(env, 2, NCCA_SCALE, time_budget=600.0)
    rec = record_episode(env, policy, seed=2, policy_seed=2)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert rec.terminated and res.success and res.collision_free
    assert policy.info["status"] == "done" and rec.n_steps < env.spec.max_episode_steps


def test_plan_clearance_sets_ncs_clearance_term_from_the_scenario():
    env = gym.make("StressBot-ObstaclesA-v0")
    sc = env.unwrapped.scenario
    R = float(sc.robot_radius)
    w, h = sc.arena_size
    policy = NCCAPolicy(env, plan_clearance=0.4, wall_clearance=0.0)
    opts = policy.nc_options
    assert opts["clearance"] == pytest.approx(2 * R + 0.4)
    assert opts["clearance_box"] == pytest.approx((R + 0.2, w - R - 0.2, R + 0.2, h - R - 0.2))
    assert len(opts["clearance_circles"]) == len(sc.obstacles)
    for (x, y, rho), (ox, oy, orad) in zip(opts["clearance_circles"], sc.obstacles, strict=True):
        assert (x, y) == (ox, oy) and rho == pytest.approx(orad + R + 0.2)
    # The hard limit of NC's repairs is the sweep's: footprints margin apart, pivots in the arena.
    m = policy.margin
    assert opts["clearance_hard"] == pytest.approx(2 * R + m)
    assert opts["clearance_hard_box"] == pytest.approx((m / 2, w - m / 2, m / 2, h - m / 2))
    assert "clearance" not in NCCAPolicy(env).nc_options  # off by default: the paper's NC
    # A progress plan is cut where a pivot comes within wall_clearance of a wall, so NC's box keeps
    # the pivots just beyond it (circles keep the clearance's own rim).
    opts = NCCAPolicy(env, plan_clearance=0.4, wall_clearance=1.5).nc_options
    assert opts["clearance_box"][0] == pytest.approx(1.55) and opts["clearance_box"][1] == pytest.approx(
        w - 1.55
    )
    assert opts["clearance_circles"][0][2] == pytest.approx(sc.obstacles[0][2] + R + 0.2)


def test_plan_clearance_must_not_be_negative():
    env = gym.make("StressBot-Random14-v0")
    with pytest.raises(ValueError, match="plan_clearance"):
        NCCAPolicy(env, plan_clearance=-0.1)


@pytest.mark.slow
def test_clearance_plans_are_followed_further_than_plain_ones():
    # The point of the clearance term: NC-CA leaves a plan at its first predicted collision, so plans
    # that cross fewer paths need fewer re-plans for the same number of steps.
    env = gym.make("StressBot-Random30-v0")
    steps, calls = {}, {}
    for name, options in (("plain", NCCA_SCALE.replace(plan_clearance=None)), ("clear", NCCA_SCALE)):
        policy = NCCAPolicy(env, 0, options, time_budget=600.0)
        rec = record_episode(env, policy, seed=0, policy_seed=0, max_steps=150)
        res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
        assert res.collision_free
        steps[name], calls[name] = rec.n_steps, policy.info["n_nc_calls"]
    assert steps["plain"] == steps["clear"] == 150
    assert calls["clear"] * 2 <= calls["plain"], calls


def test_subgoal_options_stay_selectable():
    assert NCCA_SUBGOAL.subgoal == 3.0 and NCCA_SUBGOAL.plan_clearance is None
    assert NCCA_SCALE.plan_clearance > 0


def test_lead_room_is_the_free_drive_along_each_heading():
    env = gym.make("StressBot-Random5-v0")
    env.reset(seed=0)
    sc = env.unwrapped.scenario
    R = float(sc.robot_radius)
    w, h = sc.arena_size
    policy = NCCAPolicy(env, lead_margin=0.25)
    m = policy.margin
    assert (w, h) == (20.0, 20.0)
    P = np.array([[18.0, 5.0], [5.0, 10.0], [8.0, 10.0], [12.0, 12.0], [3.0, 3.0]])
    H = np.array([0.0, 0.0, np.pi, np.pi / 2, 1.25 * np.pi])
    room = policy.lead_room(P, H)
    assert room[0] == pytest.approx(2.0 - m / 2 - 0.25)  # facing the right wall 2 away
    assert room[1] == pytest.approx(3.0 - (2 * R + m) - 0.25)  # facing robot 2, three ahead
    assert room[2] == pytest.approx(3.0 - (2 * R + m) - 0.25)  # and robot 2 faces robot 1
    assert room[3] == pytest.approx(8.0 - m / 2 - 0.25)  # nothing ahead but the top wall
    # Robot 4 faces the corner along the diagonal: both walls at once.
    assert room[4] == pytest.approx((3.0 - m / 2) * np.sqrt(2) - 0.25)
    # A robot already within the margin of another, moving closer, has no room at all.
    P2 = np.array([[10.0, 10.0], [10.0 + 2 * R, 10.0], [3.0, 3.0], [15, 15], [17, 3]])
    assert policy.lead_room(P2, np.zeros(5))[0] == 0.0


def test_lead_margin_passes_the_room_to_nc():
    seen = []

    def recording(starts, headings, goals, groups, **kw):
        seen.append(kw.get("lead_room"))
        return solve_min_effort(starts, headings, goals, groups, **kw)

    env = gym.make("StressBot-Random14-v0")
    policy = NCCAPolicy(env, 0, NCCA_SCALE, solver=recording)
    record_episode(env, policy, seed=0, policy_seed=0, max_steps=2)
    assert seen and all(r is not None and len(r) == 14 for r in seen)
    assert "lead_room" not in policy.nc_options  # per solve, never kept
    with pytest.raises(ValueError, match="lead_margin"):
        NCCAPolicy(env, lead_margin=-0.1)


def test_intermediate_subgoals_are_spread_apart():
    env = gym.make("StressBot-Random30-v0")
    _, info = env.reset(seed=0)
    sc = env.unwrapped.scenario
    R = float(sc.robot_radius)
    policy = NCCAPolicy(env, 0, NCCA_SCALE)
    sub = policy.subgoal
    G = info["goals"]
    # Two robots whose straight-line sub-goals coincide, both far from their goals.
    P = np.array(info["positions"], dtype=np.float64)
    w, h = sc.arena_size
    P[0], P[1] = (5.0, h / 2), (5.0, h / 2 + 0.5)
    G = np.array(G, dtype=np.float64)
    G[0], G[1] = (w - 5.0, h / 2 + 2.0), (w - 5.0, h / 2 - 1.5)  # the hops cross
    T = policy.hop_targets(P, G)
    assert np.linalg.norm(T[0] - T[1]) >= 2 * R + policy.d - 1e-6
    reach = np.hypot(*(T - P).T)
    assert reach.max() <= 1.25 * sub + 1e-9
    # Robots within a sub-goal of their (spread) targets keep them exactly.
    near = np.hypot(*(policy._plan_targets(G) - P).T) <= sub
    np.testing.assert_allclose(T[near], policy._plan_targets(G)[near])


def test_coincident_targets_are_spread_without_nans():
    G = np.array([[5.0, 5.0], [5.0, 5.0], [5.1, 5.0]])
    T = _spread_targets(G, np.array([1.0, 1.0, 0.0]), 0.3, 1.0, np.zeros((0, 3)), (20.0, 20.0))
    assert np.isfinite(T).all()
    assert np.array_equal(T[2], G[2])  # no slack: never moved


def test_wall_cut_with_clearance_allows_the_start_and_end_gaps():
    env = gym.make("StressBot-Random5-v0")
    env.reset(seed=0)
    w = float(env.unwrapped.scenario.arena_size[0])
    # Robot 0 starts 0.8 from the right wall (inside wall_clearance 1), backs off to 0.85, ends at 0.82.
    x = w - np.array([0.8, 0.85, 0.82])
    Q = np.tile(np.array([[10.0, 10.0], [12.0, 10.0], [14.0, 10.0], [10.0, 14.0], [14.0, 14.0]]), (3, 1, 1))
    Q[:, 0, 0], Q[:, 0, 1] = x, 5.0
    plan = NCPlan(np.zeros(2, dtype=np.int64), np.zeros(2), Q, np.zeros((3, 5)), False, 0.0, 0.0)
    paper = NCCAPolicy(env, wall_clearance=1.0)
    clear = NCCAPolicy(env, wall_clearance=1.0, plan_clearance=0.6)
    assert paper._wall_leave(plan, 2) == 1  # step 2 brings it closer than step 1 left it
    assert clear._wall_leave(plan, 2) == 2  # never closer than it started
    Q2 = Q.copy()
    Q2[2, 0, 0] = w - 0.7  # now it ends closer than it started: cut there
    plan2 = NCPlan(np.zeros(2, dtype=np.int64), np.zeros(2), Q2, np.zeros((3, 5)), False, 0.0, 0.0)
    assert clear._wall_leave(plan2, 2) == 2  # the plan's end is its sub-goal: allowed
    Q3 = Q.copy()
    Q3[1, 0, 0] = w - 0.7  # closer on the way than at both ends: cut before that step
    plan3 = NCPlan(np.zeros(2, dtype=np.int64), np.zeros(2), Q3, np.zeros((3, 5)), False, 0.0, 0.0)
    assert clear._wall_leave(plan3, 2) == 0
