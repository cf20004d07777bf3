"""The policy interface, honoured by every scripted policy; the open-loop and random policies; the replay."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.agents import CompositionRRTPolicy, NCCAPolicy, OpenLoopNCPolicy, RandomPolicy, registry
from stressbot_gym.agents.base import Policy
from stressbot_gym.agents.recording import record_episode, replay

POLICIES = {
    "random": lambda env, seed: RandomPolicy(env, seed=seed),
    "nc": lambda env, seed: OpenLoopNCPolicy(env, seed=seed),
    "ncca": lambda env, seed: NCCAPolicy(env, seed=seed),
    # A node budget, not a time budget, ends the search: a wall-clock cut-off would make the
    # determinism test depend on the machine's load.
    "rrt": lambda env, seed: CompositionRRTPolicy(env, seed=seed, time_budget=600.0, max_nodes=1500),
}


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_interface_is_honoured(name):
    env = gym.make("StressBot-Random5-v0")
    policy = POLICIES[name](env, 0)
    assert isinstance(policy, Policy)
    obs, _ = env.reset(seed=2)
    policy.reset(seed=1)
    state = object()
    positions = env.unwrapped.positions.copy()
    for t in range(15):
        action, out_state = policy.predict(obs, state=state, episode_start=np.array([t == 0]))
        assert out_state is state  # scripted policies pass the recurrent state through
        np.testing.assert_array_equal(env.unwrapped.positions, positions)  # predict never moves the env
        g, u = action
        assert isinstance(g, int) and isinstance(u, np.ndarray) and u.dtype == np.float64
        assert env.action_space.contains(action)
        obs, _, terminated, truncated, _ = env.step(action)
        positions = env.unwrapped.positions.copy()
        if terminated or truncated:
            break
    for key in ("planning_time", "timed_out", "n_replans", "n_random_walk_steps", "n_steps", "status"):
        assert key in policy.info
    assert policy.info["planning_time"] >= 0.0
    policy.reset()
    assert policy.info["n_steps"] == 0


@pytest.mark.parametrize("name", sorted(POLICIES))
@pytest.mark.slow
def test_deterministic_given_seed(name):
    env = gym.make("StressBot-Random5-v0")
    runs = [record_episode(env, POLICIES[name](env, 5), seed=3, max_steps=25).actions for _ in range(2)]
    assert runs[0] == runs[1]
    if name == "random":
        other = record_episode(env, POLICIES[name](env, 6), seed=3, max_steps=25).actions
        assert other != runs[0]


@pytest.mark.parametrize("name", sorted(POLICIES))
def test_bad_environment_and_observation(name):
    with pytest.raises(TypeError, match="StressBot environment"):
        POLICIES[name](gym.make("CartPole-v1"), 0)
    env = gym.make("StressBot-Random5-v0")
    policy = POLICIES[name](env, 0)
    env.reset(seed=0)
    with pytest.raises(ValueError, match="shape"):
        policy.predict(np.zeros(7, dtype=np.float32))


def test_new_episode_is_detected_without_reset():
    env = gym.make("StressBot-Random5-v0")
    policy = NCCAPolicy(env, seed=0)
    first = record_episode(env, policy, seed=0)
    obs, _ = env.reset(seed=1)  # the caller forgets policy.reset()
    policy.predict(obs)
    # A fresh info: one re-plan's solves (up to n_candidates), none carried over from the first episode.
    assert policy.info["n_steps"] == 1 and 1 <= policy.info["n_nc_calls"] <= policy.n_candidates
    assert policy.info["n_replans"] == 0
    assert first.is_success


def test_open_loop_min_effort_follows_one_plan_through_collisions():
    env = gym.make("StressBot-Random5-v0", collision="pass")
    policy = OpenLoopNCPolicy(env, seed=0)
    rec = record_episode(env, policy, seed=1)
    info = rec.policy_info
    assert rec.terminated and rec.is_success and info["status"] == "done"
    assert info["n_nc_calls"] == 1 and info["n_replans"] == 0
    assert rec.n_steps == len(rec.actions) == 40  # NC's default k = 8 n
    assert rec.travel == pytest.approx(info["first_plan_travel"])
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    # The replay sees every collision the environment counted (it counts overlaps per step, so more).
    assert len(res.collisions) >= (rec.env_collisions > 0)
    assert res.success


def test_open_loop_replans_after_a_stop_mode_collision():
    env = gym.make("StressBot-Random5-v0")  # "stop": a collision halts robots, the state leaves the plan
    for seed in range(10):
        rec = record_episode(env, OpenLoopNCPolicy(env, seed=0, time_budget=5.0), seed=seed, max_steps=200)
        if rec.env_collisions:
            assert rec.policy_info["n_replans"] >= 1
            return
    pytest.skip("no min-effort plan collided on these seeds")


def test_random_policy_options():
    env = gym.make("StressBot-Random5-v0")
    with pytest.raises(ValueError, match="u_high"):
        RandomPolicy(env, u_high=10.0)
    with pytest.raises(ValueError, match="u_low"):
        RandomPolicy(env, u_low=-1.0)
    policy = RandomPolicy(env, seed=0, u_low=1.0, u_high=2.0)
    rec = record_episode(env, policy, seed=0, max_steps=50)
    us = np.array([u for _, u in rec.actions])
    assert us.min() >= 1.0 and us.max() <= 2.0
    assert {g for g, _ in rec.actions} == {0, 1, 2}


# ------------------------------------------------------------------------------------------ replay


def _scenario(**kw):
    env = gym.make("StressBot-v0", **kw)
    return env.unwrapped.scenario


def test_replay_finds_a_head_on_collision_and_its_time():
    sc = _scenario(n_robots=2, n_groups=2, arena_size=(10.0, 10.0))
    starts = np.array([[2.0, 5.0], [5.0, 5.0]])
    g = int(np.flatnonzero(sc.groups[:, 0] == 1)[0])  # drives robot 0 only
    res = replay(sc, starts, np.array([0.0, np.pi]), starts, [(g, 3.0)])
    assert len(res.collisions) == 1
    c = res.collisions[0]
    assert (c.step, c.robot, c.kind, c.other) == (0, 0, "robot", 1)
    assert c.time == pytest.approx((3.0 - 0.6) / 3.0, abs=0.01 / 3.0 + 1e-9)  # first sample past contact
    assert res.min_gap < 0


def test_replay_finds_obstacles_polygons_and_walls():
    sc = _scenario(
        n_robots=2,
        n_groups=2,
        arena_size=(10.0, 10.0),
        obstacles=[(5.0, 2.0, 1.0)],
        polygons=[[(4.0, 7.0), (6.0, 7.0), (6.0, 9.0), (4.0, 9.0)]],
    )
    g0 = int(np.flatnonzero(sc.groups[:, 0] == 1)[0])
    g1 = int(np.flatnonzero(sc.groups[:, 1] == 1)[0])
    starts = np.array([[2.0, 2.0], [2.0, 8.0]])
    heads = np.array([0.0, 0.0])
    circle = replay(sc, starts, heads, starts, [(g0, 3.5)])
    assert [(c.robot, c.kind, c.other) for c in circle.collisions] == [(0, "obstacle", 0)]
    assert circle.collisions[0].time == pytest.approx((5.0 - 1.0 - 0.3 - 2.0) / 3.5, abs=0.01)
    polygon = replay(sc, starts, heads, starts, [(g1, 3.5)])
    assert [(c.robot, c.kind, c.other) for c in polygon.collisions] == [(1, "obstacle", 1)]
    wall = replay(sc, np.array([[9.0, 2.0], [2.0, 8.0]]), heads, starts, [(g0, 2.0)])
    assert [(c.kind, c.robot) for c in wall.collisions] == [("wall", 0)]


def test_replay_certifies_a_near_miss_and_matches_the_environment():
    sc = _scenario(n_robots=2, n_groups=2, arena_size=(10.0, 10.0))
    g = int(np.flatnonzero(sc.groups[:, 0] == 1)[0])
    # Robot 0 passes robot 1 with a surface gap of 1e-6: the samples alone cannot prove it, refinement does.
    starts = np.array([[1.0, 5.0], [4.0, 5.0 + 0.6 + 1e-6]])
    res = replay(sc, starts, np.array([0.0, 0.0]), starts, [(g, 3.5)], max_substep=0.1)
    assert res.collision_free and res.n_refined > 0
    assert 0.0 < res.min_gap < 1e-4
    # Sliding along the wall at exactly zero gap (a pivot on the arena's edge) is touching, not a collision.
    edge = np.array([[0.0, 2.0], [5.0, 5.0]])
    res = replay(sc, edge, np.array([np.pi / 2, 0.0]), edge, [(g, 3.5)])
    assert res.collision_free and res.min_gap == 0.0 and res.n_unresolved == 0
    # Random actions in "pass" mode: the replay integrates exactly the environment's motion.
    env = gym.make("StressBot-Random5-v0", collision="pass")
    rec = record_episode(env, RandomPolicy(env, seed=0), seed=0, max_steps=60)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    np.testing.assert_allclose(res.positions[-1], rec.env_positions, atol=1e-9)
    assert res.travel == pytest.approx(rec.travel)
    assert bool(res.collisions) == (rec.env_collisions > 0) or rec.env_collisions == 0
    with pytest.raises(ValueError, match="outside"):
        replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, [(5, 1.0)])


def test_option_names_are_the_constructors_data_options():
    ncca = registry.option_names("ncca")
    assert {"d", "subgoal", "nc_options", "time_budget"} <= set(ncca)
    assert not {"env", "seed", "solver"} & set(ncca)  # set by the sweep, or code
    assert registry.option_names("nc-open-loop") == registry.option_names("nc")  # through its **options
    assert {"margin_gain", "d", "subgoal"} <= set(registry.option_names("mpc"))  # its own and NC-CA's
    model = registry.option_names(str(registry.DEFAULT_MODEL))
    assert model == ["deterministic", "device", "lookahead"]  # trust_model / allow_env_mismatch: flags


def test_presets_expand_and_given_options_win():
    from stressbot_gym.agents.ncca import NCCA_SCALE

    SCALE_OPTIONS = NCCA_SCALE.changes()
    assert registry.policy_options("ncca", {"preset": "scale"}) == SCALE_OPTIONS
    assert registry.policy_options("ncca", {"preset": "scale", "subgoal": 2.0})["subgoal"] == 2.0
    assert registry.policy_options("mpc", {"preset": "scale"}) == SCALE_OPTIONS
    nc = registry.policy_options("nc", {"preset": "scale"})
    from stressbot_gym.planning.nc import NC_SCALE_OPTIONS as NC_SCALE

    assert nc == {"nc_options": NC_SCALE}
    with pytest.raises(ValueError, match="policy random has no preset 'scale'; its presets: none"):
        registry.policy_options("random", {"preset": "scale"})


def test_ncca_takes_its_scale_preset_from_14_robots_unless_told_otherwise():
    from stressbot_gym.agents.ncca import NCCA_SCALE
    from stressbot_gym.evaluation.comparison import make_policy

    SCALE_OPTIONS = NCCA_SCALE.changes()

    assert [registry.auto_preset("ncca", n) for n in (5, 13, 14, 254)] == [None, None, "scale", "scale"]
    assert registry.auto_preset("mpc", 13) is None and registry.auto_preset("nc", 30) is None
    assert registry.policy_options("mpc", {}, 14) == SCALE_OPTIONS  # NC-CA's preset, at its threshold
    assert registry.policy_options("ncca", {}, 14) == SCALE_OPTIONS
    assert registry.policy_options("ncca", {"preset": "none"}, 14) == {}
    assert registry.policy_options("ncca", {"d": 0.5}, 30) == {**SCALE_OPTIONS, "d": 0.5}

    def subgoal(env_id: str, given: dict) -> float | None:
        config = {"seed": 0, "policy_options": {"ncca": given} if given else {}}
        return make_policy("ncca", gym.make(env_id), config, registry.REGISTRY).subgoal

    assert subgoal("StressBot-Random14-v0", {}) == SCALE_OPTIONS["subgoal"]
    assert subgoal("StressBot-Random14-v0", {"preset": "none"}) is None
    assert subgoal("StressBot-Random5-v0", {}) is None


def test_nc_takes_its_scale_preset_where_the_solver_takes_its_scale_settings():
    from stressbot_gym.planning.nc import NC_SCALE_OPTIONS as NC_SCALE
    from stressbot_gym.planning.nc import SCALE_FROM_N

    for name in ("nc", "nc-open-loop"):
        assert registry.auto_preset(name, SCALE_FROM_N - 1) is None
        assert registry.auto_preset(name, SCALE_FROM_N) == "scale"
        assert registry.policy_options(name, {}, 126) == {"nc_options": NC_SCALE}
        # The old solver on a large swarm: no preset, and the solver told to keep its defaults.
        old = {"preset": "none", "nc_options": {"scale": False}}
        assert registry.policy_options(name, old, 126) == {"nc_options": {"scale": False}}
