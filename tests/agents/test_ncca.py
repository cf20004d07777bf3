"""NC-CA (paper Algorithm 1): goals reached without collisions, checked by the independent replay."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents.ncca import NCCAPolicy, SweepChecker
from stressbot_gym.agents.recording import record_episode, replay


def _check_episode(env_id: str, seed: int, **options):
    env = gym.make(env_id)
    policy = NCCAPolicy(env, seed=seed, **options)
    rec = record_episode(env, policy, seed=seed, policy_seed=seed)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    return env, policy, rec, res


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_random5_reaches_goals_without_collisions(seed):
    env, policy, rec, res = _check_episode("StressBot-Random5-v0", seed)
    assert res.collision_free, res.collisions[:3]
    assert res.success and rec.terminated and not rec.truncated
    assert rec.env_collisions == 0
    # The replay integrates the dynamics on its own; without collisions it must land where the env did.
    np.testing.assert_allclose(res.positions[-1], rec.env_positions, atol=1e-9)
    assert rec.n_steps < env.spec.max_episode_steps
    info = rec.policy_info
    assert info["status"] == "done" and not info["timed_out"]
    assert info["planning_time"] > 0 and info["n_nc_calls"] >= 1
    assert info["n_replans"] <= info["n_nc_calls"] - 1
    assert res.min_gap >= policy.margin / 2 - 1e-9  # every step keeps the safety margin


# Episode seeds that no tuning or benchmark of the planners used: NC-CA's benchmarks and evaluate.py's
# test runs take seeds 0..199, mpc was tuned on 1000..1007 and the preset tables use 1000..1003.
HELD_OUT_SEEDS = (3000, 3001)


@pytest.mark.parametrize("seed", [1, *HELD_OUT_SEEDS])
@pytest.mark.parametrize("env_id", ["StressBot-ObstaclesA-v0", "StressBot-ObstaclesB-v0"])
@pytest.mark.slow
def test_obstacle_episodes_reach_goals_without_collisions(env_id, seed):
    env, _, rec, res = _check_episode(env_id, seed)
    assert res.ok, (res.collisions[:3], res.distances)
    assert rec.terminated and rec.env_collisions == 0
    assert rec.n_steps < env.spec.max_episode_steps


@pytest.mark.slow
def test_random_walk_never_steps_into_a_collision():
    # A crowded arena with an obstacle and a separation d that no placement meets (every pivot must
    # keep 2.3 from the obstacle's centre, which leaves four corners for five robots): after the
    # first predicted collision the policy random-walks for the rest of the episode, often within
    # the buffer (creep).
    env = gym.make(
        "StressBot-v0",
        n_robots=5,
        arena_size=(4.0, 4.0),
        obstacles=[(2.0, 2.0, 0.5)],
        collision="pass",
        sample_clearance=0.05,
        max_episode_steps=300,
    )
    policy = NCCAPolicy(env, seed=0, d=1.5)
    rec = record_episode(env, policy, seed=0, policy_seed=0)
    info = rec.policy_info
    assert info["n_random_walk_steps"] >= 250
    assert rec.env_collisions == 0  # the environment's own count, in "pass" mode
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free, res.collisions[:3]
    assert info["timed_out"] and info["status"] == "timed_out"  # the step budget ran out


def test_sweep_checker_keeps_the_margin():
    env = gym.make("StressBot-v0", n_robots=2, n_groups=2, arena_size=(10.0, 10.0))
    sc = env.unwrapped.scenario
    chk = SweepChecker(sc, margin=0.1)
    P = np.array([[1.0, 5.0], [3.0, 5.0]])  # gap 2 - 0.6 = 1.4 between footprints
    H = np.array([0.0, np.pi])
    g = int(np.flatnonzero(sc.groups[:, 0] == 1)[0])  # a group that drives robot 0 only
    assert sc.groups[g, 1] == 0
    assert chk.is_free(P, H, g, 1.25)
    assert not chk.is_free(P, H, g, 1.35)  # would leave less than the margin
    assert chk.free_length(P, H, g, 3.5) == pytest.approx(1.3, abs=1e-6)
    # Walls: the pivot keeps margin / 2 from the arena's edge.
    wall = chk.free_length(np.array([[9.0, 5.0], [1.0, 1.0]]), np.array([0.0, 0.0]), g, 3.5)
    assert wall == pytest.approx(0.95, abs=1e-9)


def test_time_out_returns_valid_actions_and_is_reported():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=0, max_steps=3)
    rec = record_episode(env, policy, seed=1, policy_seed=0, max_steps=10)
    info = rec.policy_info
    assert info["timed_out"] and info["status"] == "timed_out" and "step budget" in info["timeout_reason"]
    assert all(env.action_space.contains((g, np.array([u]))) for g, u in rec.actions)
    assert all(u == 0.0 for _, u in rec.actions[3:])  # it holds once the budget is used up


def test_failing_solver_never_raises_mid_episode():
    def broken(*args, **kwargs):
        raise RuntimeError("solver exploded")

    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=0, solver=broken, time_budget=0.5, nc_retries=1)
    rec = record_episode(env, policy, seed=0, policy_seed=0, max_steps=40)
    info = rec.policy_info
    assert info["n_nc_failures"] >= 1 and "solver exploded" in info["nc_errors"][0]
    assert rec.n_steps == 40 and rec.env_collisions == 0


@pytest.mark.slow
def test_deterministic_given_seed():
    env = gym.make("StressBot-Random5-v0")
    a = record_episode(env, NCCAPolicy(env, seed=7), seed=3)
    b = record_episode(env, NCCAPolicy(env, seed=7), seed=3)
    assert a.actions == b.actions


def test_replans_when_the_state_leaves_the_plan():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=0, check_values=False)
    obs, _ = env.reset(seed=4)
    policy.reset(seed=0)
    action, _ = policy.predict(obs)
    obs, *_ = env.step(action)
    # One re-plan compares up to n_candidates solves (it stops at the first final plan).
    assert 1 <= policy.info["n_nc_calls"] <= policy.n_candidates and policy.info["n_replans"] == 0
    policy.predict(obs)  # on the plan: no new solve
    calls = policy.info["n_nc_calls"]
    sim = env.unwrapped
    sim.headings = np.mod(sim.headings + 0.3, 2 * np.pi)  # a disturbance the plan did not predict
    policy.predict(obs)
    new_solves = policy.info["n_nc_calls"] - calls
    replanned = policy.info["n_replans"] == 1 and 1 <= new_solves <= policy.n_candidates
    assert replanned or policy.info["n_walks"] > 0


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"d": -1.0}, "d must be"),
        ({"d": 30.0}, "cannot be met"),
        ({"time_budget": 0.0}, "time_budget"),
        ({"max_steps": 0}, "max_steps"),
        ({"lookahead": 0}, "lookahead"),
        ({"walk_u": 5.0}, "walk_u"),
        ({"margin": -0.1}, "margin"),
        ({"walk_candidates": 0}, "walk_candidates"),
        ({"d_wall": 15.0}, "d_wall"),
        ({"n_steps": 2.5}, "n_steps"),
    ],
)
def test_options_out_of_range_are_clear_errors(options, match):
    env = gym.make("StressBot-Random5-v0")
    with pytest.raises(ValueError, match=match):
        NCCAPolicy(env, **options)


def test_unsupported_environment_and_foreign_observation():
    with pytest.raises(TypeError, match="StressBot environment"):
        NCCAPolicy(gym.make("CartPole-v1"))
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=0)
    with pytest.raises(ValueError, match=r"before env\.reset"):
        policy.predict(np.zeros(40, dtype=np.float32))
    env.reset(seed=0)
    other = gym.make("StressBot-Paper6-v0")
    obs6, _ = other.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        policy.predict(obs6)
    foreign, _ = gym.make("StressBot-Random5-v0").reset(seed=99)
    with pytest.raises(ValueError, match="does not match"):
        policy.predict(foreign)
