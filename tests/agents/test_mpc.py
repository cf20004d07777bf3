"""The closed-loop ``mpc`` policy and its online estimators (agents/mpc.py, planning/estimation.py)."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from benchmarks import robustness_mpc as bench
from benchmarks.harness import read_csv as read_rows
from stressbot_gym.agents import registry
from stressbot_gym.agents.mpc import MPCPolicy
from stressbot_gym.agents.ncca import NCCAPolicy
from stressbot_gym.agents.recording import record_episode
from stressbot_gym.planning.estimation import RobotEstimator

# The robustness benchmark's level 0.05 (base imperfection 0.02 / 0.05 scaled by 0.05).
LEVEL_005 = {
    "pfsm_error_rate": 0.001,
    "drive_noise": 0.0025,
    "turn_noise": 0.0025,
    "turning_radius_spread": 0.0025,
}


def _actions(env, policy, seed):
    rec = record_episode(env, policy, seed=seed, policy_seed=seed)
    return rec, [(int(g), float(np.asarray(u).reshape(()))) for g, u in rec.actions]


def test_mpc_uses_its_nc_ca_defaults_and_accepts_the_new_ones():
    env = gym.make("StressBot-Random5-v0", **LEVEL_005)
    policy = MPCPolicy(env, seed=0)
    assert policy.follow == "collision" and policy.n_candidates == 1 and not policy.stop_in_tolerance
    assert policy.walk_candidates == 4 and policy.time_budget == NCCAPolicy(env).time_budget
    # exact robots: nothing to correct, so NC-CA's own (issue-12) defaults
    exact, ncca = MPCPolicy(gym.make("StressBot-Random5-v0"), seed=0), NCCAPolicy(env)
    assert (exact.follow, exact.n_candidates, exact.walk_candidates) == (
        ncca.follow, ncca.n_candidates, ncca.walk_candidates
    )  # fmt: skip
    tuned = MPCPolicy(env, seed=0, follow="progress", n_candidates=4)
    assert tuned.follow == "progress" and tuned.n_candidates == 4


# Episode seeds that no tuning of mpc or NC-CA used (mpc was tuned on 1000..1007; NC-CA's benchmarks and
# evaluate.py's test runs take 0..199; the preset tables 1000..1003).
HELD_OUT_SEEDS = (3000, 3001)


@pytest.mark.parametrize(
    ("env_id", "seed"),
    [
        ("StressBot-Random5-v0", 0),
        ("StressBot-Random5-v0", 3),
        *(("StressBot-Random5-v0", s) for s in HELD_OUT_SEEDS),
        ("StressBot-ObstaclesA-v0", HELD_OUT_SEEDS[0]),
    ],
)
@pytest.mark.slow
def test_noise_free_mpc_takes_ncca_actions(env_id, seed):
    # Without imperfections every step lands on its prediction, so no warm re-plan, fine plan or
    # estimate is ever used: the same seed gives NC-CA's episode, action for action.
    env = gym.make(env_id)
    rec_m, acts_m = _actions(env, MPCPolicy(env, seed=seed), seed)
    rec_n, acts_n = _actions(env, NCCAPolicy(env, seed=seed), seed)
    assert acts_m == acts_n
    assert rec_m.terminated and rec_n.terminated
    assert rec_m.env_collisions == 0 == rec_n.env_collisions
    np.testing.assert_array_equal(rec_m.env_positions, rec_n.env_positions)
    assert rec_m.policy_info["n_warm_replans"] == 0 and rec_m.policy_info["n_fine_plans"] == 0


def _noisy_mpc_episode(seed: int):
    env = gym.make("StressBot-Random5-v0", **LEVEL_005)
    return env, record_episode(env, MPCPolicy(env, seed=seed), seed=seed, policy_seed=seed)


@pytest.mark.parametrize("seed", [1000, *HELD_OUT_SEEDS])  # 1000: a tuning seed
@pytest.mark.slow
def test_noisy_episode_reaches_the_goals_with_feedback(seed):
    env, rec = _noisy_mpc_episode(seed)
    info = rec.policy_info
    assert rec.terminated and not rec.truncated
    assert bool(np.all(np.hypot(*(rec.env_positions - env.unwrapped.goals).T) <= 0.1))
    assert rec.env_collisions == 0
    assert info["status"] == "done"
    # Feedback: most steps were corrected by a warm re-plan rather than a cold NC solve.
    assert info["n_warm_replans"] > info["n_nc_calls"]
    assert 0.0 < info["u_fine"] < env.unwrapped.scenario.u_max
    assert info["margin"] > 0.01  # grown with the drive noise
    # The estimates moved from the nominal radius towards the hidden true one.
    true_r = env.unwrapped.true_turning_radius
    est = np.array(info["radius_estimates"])
    assert np.abs(est / true_r - 1).max() < np.abs(0.05 / true_r - 1).max()


# 1000, 1001: tuning seeds.  One held-out seed, not both: NC-CA's side re-plans cold after every noisy
# step for mpc's step count, 15-35 s of CPU a seed (3001: 15 s; 3000 also passed, in 32 s).
@pytest.mark.parametrize("seed", [1000, 1001, HELD_OUT_SEEDS[1]])
@pytest.mark.slow
def test_ncca_fails_where_mpc_succeeds(seed):
    # The premise on the same episode: NC-CA's plans under this noise do not land within
    # the steps mpc needs.  A step budget, not a wall-time one; and mpc's own step count, not a
    # fixed one: the episode is chaotic, so the step count moves with round-off (99 steps for seed
    # 1000 on one CPU, 276 on another whose BLAS picks other kernels), but not the verdict.
    _, mpc = _noisy_mpc_episode(seed)
    assert mpc.terminated
    env = gym.make("StressBot-Random5-v0", **LEVEL_005, max_episode_steps=mpc.n_steps)
    policy = NCCAPolicy(env, seed=seed, time_budget=1e9)
    rec = record_episode(env, policy, seed=seed, policy_seed=seed)
    assert not rec.terminated and rec.truncated


@pytest.mark.parametrize("seed", range(5))
def test_radius_estimates_converge_within_80_steps(seed):
    # Level 0.05: true radii spread 0.25 % around 0.05, turns noisy by 0.25 %.  After 80 random
    # steps (u uniform on [0, u_max]) every robot's estimate is within 0.15 % of its true radius.
    env = gym.make("StressBot-Random5-v0", turn_noise=0.0025, turning_radius_spread=0.0025, collision="pass")
    env.reset(seed=seed)
    sim = env.unwrapped
    est = RobotEstimator(0.05, 5, radius_spread=0.0025, turn_noise=0.0025)
    rng = np.random.default_rng(seed)
    for _ in range(80):
        P, H = np.array(sim.positions), np.array(sim.headings)
        g, u = int(rng.integers(3)), float(rng.uniform(0.0, 3.5))
        env.step((g, np.array([u])))
        assert not est.update(P, H, sim.positions, sim.headings, sim.scenario.members[g], u).any()
    rel = np.abs(est.radii / sim.true_turning_radius - 1.0)
    assert rel.max() < 1.5e-3, rel
    assert (est.n_turns >= 20).all()
    assert (rel <= 4.0 * est.relative_std).all()  # the filter's own uncertainty is honest


def test_misfires_are_detected_exactly():
    env = gym.make("StressBot-Random5-v0", pfsm_error_rate=0.05, collision="pass")
    env.reset(seed=0)
    sim = env.unwrapped
    est = RobotEstimator(0.05, 5, radius_spread=0.0, turn_noise=0.0)
    rng = np.random.default_rng(0)
    n_true = 0
    for _ in range(200):
        P, H = np.array(sim.positions), np.array(sim.headings)
        g, u = int(rng.integers(3)), float(rng.uniform(0.1, 3.5))
        _, _, _, _, info = env.step((g, np.array([u])))
        seen = est.update(P, H, sim.positions, sim.headings, sim.scenario.members[g], u)
        np.testing.assert_array_equal(seen, info["misfires"])
        n_true += int(info["misfires"].sum())
    assert n_true > 10 and int(est.n_misfires.sum()) == n_true


def test_estimator_without_spread_keeps_the_nominal_radius():
    est = RobotEstimator(0.05, 2, radius_spread=0.0, turn_noise=0.01)
    P = np.zeros((2, 2))
    est.update(P, np.zeros(2), P, np.array([1.0, 2.0]), np.zeros(2, dtype=bool), 0.5)
    np.testing.assert_array_equal(est.radii, [0.05, 0.05])


@pytest.mark.parametrize(
    ("options", "name"),
    [
        ({"plan_tolerance": 0.0}, "plan_tolerance"),
        ({"warm_iterations": 2.5}, "warm_iterations"),
        ({"error_budget": -1.0}, "error_budget"),
        ({"fine_u_max": 10.0}, "fine_u_max"),
        ({"fine_radius": 0.0}, "fine_radius"),
        ({"margin_gain": float("nan")}, "margin_gain"),
        ({"gate_sigmas": 0}, "gate_sigmas"),
        ({"estimate_radii": "yes"}, "estimate_radii"),
        ({"noise_model": {"turn_nois": 0.1}}, "turn_nois"),
        ({"noise_model": {"turn_noise": -0.1}}, "turn_noise"),
        ({"noise_model": 3}, "noise_model"),
        ({"plan_tolerence": 0.1}, "plan_tolerance"),  # unknown name: did-you-mean
        ({"d": -1.0}, "d"),  # NC-CA's own options are validated as there
    ],
)
def test_bad_options_are_rejected(options, name):
    env = gym.make("StressBot-Random5-v0")
    with pytest.raises(ValueError, match=name):
        MPCPolicy(env, seed=0, **options)


def test_registered_as_mpc():
    env = gym.make("StressBot-Random5-v0")
    assert isinstance(registry.make_policy("mpc", env, seed=0), MPCPolicy)


def test_robustness_mpc_benchmark_writes_and_resumes(tmp_path):
    args = ["--cases", "1,0,0", "--levels", "0", "--policies", "mpc", "--out", str(tmp_path)]
    assert bench.main(args) == 0
    rows = read_rows(tmp_path / "episodes.csv")
    assert len(rows) == 1 and rows[0]["success"] == "1" and rows[0]["collisions"] == "0"
    assert (tmp_path / "robustness_mpc.png").stat().st_size > 1000
    assert bench.main([*args, "--resume", "--no-plot"]) == 0  # nothing left to run
    assert len(read_rows(tmp_path / "episodes.csv")) == 1
