"""Action adapters decode exactly, pass SB3's check_env, and are registered for every native id."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium import spaces

import stressbot_gym
from stressbot_gym.envs.adapters import (
    ADAPTERS,
    BoxAction,
    DiscreteAction,
    MultiDiscreteAction,
    adapter_for_space,
    make_adapted,
    unwrap_adapter,
    wrap,
)
from stressbot_gym.registration import (
    ADAPTED,
    LADDER,
    LADDER_ORDER,
    SCENARIOS,
    adapter_id,
    adapter_ids,
    native_id,
    register_envs,
)
from stressbot_gym.scenarios import OBSTACLES_A, OBSTACLES_B, PAPER6, RANDOM5

NATIVE = stressbot_gym.registered_ids()


def _native(env_id: str = "StressBot-Random5-v0") -> gym.Env:
    return gym.make(env_id)


# --------------------------------------------------------------------------- exact decoding
@pytest.mark.parametrize("n_bins", [1, 3, 7, 10])
def test_discrete_decodes_every_index_exactly(n_bins):
    env = DiscreteAction(_native(), n_bins=n_bins)
    m, u_max = env.n_groups, env.u_max
    assert env.action_space == spaces.Discrete(m * n_bins)
    for i in range(m * n_bins):
        g, u = env.action(np.int64(i))
        assert g == i // n_bins
        assert u.shape == (1,) and u.dtype == np.float64
        assert u[0] == u_max * (i % n_bins + 1) / n_bins  # the documented formula, bit for bit
        assert env.encode(g, u[0]) == i
    assert env.action(m * n_bins - 1)[1][0] == u_max  # the top bin is exactly u_max
    np.testing.assert_array_equal(env.u_values, [env.action(b)[1][0] for b in range(n_bins)])


@pytest.mark.parametrize("n_bins", [1, 7])
def test_multidiscrete_decodes_every_pair_exactly(n_bins):
    env = MultiDiscreteAction(_native(), n_bins=n_bins)
    m, u_max = env.n_groups, env.u_max
    assert env.action_space == spaces.MultiDiscrete([m, n_bins])
    for g in range(m):
        for b in range(n_bins):
            gg, u = env.action(np.array([g, b]))
            assert gg == g and u[0] == u_max * (b + 1) / n_bins
            np.testing.assert_array_equal(env.encode(gg, u[0]), [g, b])


def test_discrete_and_multidiscrete_agree():
    d, md = DiscreteAction(_native(), 5), MultiDiscreteAction(_native(), 5)
    for i in range(d.action_space.n):
        g, u = d.action(i)
        g2, u2 = md.action(np.array(divmod(i, 5)))
        assert g == g2 and u[0] == u2[0]


def test_box_decoding_formula_and_ties():
    env = BoxAction(_native())
    m, u_max = env.n_groups, env.u_max
    assert env.action_space == spaces.Box(-1, 1, (m + 1,), np.float32)
    rng = np.random.default_rng(0)
    for _ in range(500):
        a = rng.uniform(-1, 1, m + 1)
        g, u = env.action(a)
        assert g == int(np.argmax(a[:m]))
        assert u[0] == min(u_max * (a[m] + 1.0) / 2.0, u_max)
    assert env.action(np.zeros(m + 1))[0] == 0  # ties go to the lowest index
    assert env.action(np.array([0.0, 1.0, 1.0, 0.0]))[0] == 1
    assert env.action(np.array([0, 0, 0, -1.0]))[1][0] == 0.0
    assert env.action(np.array([0, 0, 0, 1.0]))[1][0] == u_max
    # PPO's Gaussian samples can leave the box: u is clipped into [0, u_max]
    assert env.action(np.array([0, 0, 0, 7.5]))[1][0] == u_max
    assert env.action(np.array([0, 0, 0, -3.0]))[1][0] == 0.0


def test_box_encode_round_trip():
    env = BoxAction(_native())
    rng = np.random.default_rng(1)
    for _ in range(200):
        g, u = int(rng.integers(env.n_groups)), float(rng.uniform(0, env.u_max))
        gg, uu = env.action(env.encode(g, u))
        assert gg == g
        assert uu[0] == pytest.approx(u, rel=1e-14, abs=1e-14)
    assert env.action(env.encode(1, env.u_max))[1][0] == env.u_max


@pytest.mark.parametrize("adapter", ["discrete", "multidiscrete", "box"])
def test_adapted_step_equals_native_step(adapter):
    """Stepping the adapter with a equals stepping the native env with action(a), bit for bit."""
    native, adapted = _native("StressBot-Random5-v0"), wrap(_native("StressBot-Random5-v0"), adapter)
    o1, _ = native.reset(seed=3)
    o2, _ = adapted.reset(seed=3)
    np.testing.assert_array_equal(o1, o2)
    adapted.action_space.seed(3)
    dec = unwrap_adapter(adapted)
    for _ in range(40):
        a = adapted.action_space.sample()
        r1 = native.step(dec.action(a))
        r2 = adapted.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        assert r1[1:4] == r2[1:4]
        np.testing.assert_array_equal(r1[4]["positions"], r2[4]["positions"])
        if r1[2] or r1[3]:
            break


@pytest.mark.parametrize(
    "adapter, bad",
    [
        ("discrete", 1.0),
        ("discrete", -1),
        ("discrete", 21),
        ("discrete", np.array([1, 2])),
        ("multidiscrete", np.array([0, 7])),
        ("multidiscrete", np.array([3, 0])),
        ("multidiscrete", np.array([0.0, 1.0])),
        ("box", np.zeros(3)),
        ("box", np.array([0, 0, np.nan, 0])),
    ],
)
def test_invalid_adapter_actions_raise(adapter, bad):
    env = wrap(_native(), adapter)
    env.reset(seed=0)
    with pytest.raises(ValueError):
        env.action(bad)


def test_bad_adapter_arguments():
    with pytest.raises(ValueError, match="n_bins"):
        DiscreteAction(_native(), n_bins=0)
    with pytest.raises(ValueError, match="n_bins"):
        MultiDiscreteAction(_native(), n_bins=2.5)
    with pytest.raises(ValueError, match="unknown action adapter"):
        wrap(_native(), "continuous")
    with pytest.raises(ValueError, match="unknown action adapter"):
        make_adapted("nope")
    with pytest.raises(ValueError, match="n_bins"):
        wrap(_native(), "box", n_bins=3)
    with pytest.raises(TypeError, match="Tuple"):
        DiscreteAction(DiscreteAction(_native()))
    with pytest.raises(ValueError):
        DiscreteAction(_native()).encode(5, 1.0)
    with pytest.raises(ValueError):
        BoxAction(_native()).encode(0, 9.0)


def test_adapter_for_space_infers_the_adapter():
    env = _native()
    for adapter, n_bins in (("discrete", 4), ("multidiscrete", 6), ("box", 7)):
        space = wrap(_native(), adapter, n_bins).action_space
        found = adapter_for_space(env, space)
        assert isinstance(found, ADAPTERS[adapter])
        assert found.action_space == space
    with pytest.raises(ValueError, match="no action adapter"):
        adapter_for_space(env, spaces.Discrete(7))  # not a multiple of m = 3
    with pytest.raises(ValueError, match="no action adapter"):
        adapter_for_space(env, spaces.Box(-1, 1, (9,), np.float32))


# --------------------------------------------------------------------------- SB3 and registration
@pytest.mark.parametrize("env_id", adapter_ids())
def test_sb3_check_env_on_adapter_ids(env_id):
    from stable_baselines3.common.env_checker import check_env

    env = gym.make(env_id)
    assert unwrap_adapter(env) is not None
    check_env(env, warn=True)
    env.close()


def test_adapter_ids_cover_every_native_id_with_its_limit():
    assert set(ADAPTED) == {adapter_id(n, a) for n in NATIVE for a in ADAPTERS}
    for env_id, (base, adapter) in ADAPTED.items():
        spec, base_spec = gym.spec(env_id), gym.spec(base)
        assert spec.max_episode_steps == base_spec.max_episode_steps
        assert spec.kwargs == {"adapter": adapter, **base_spec.kwargs}
        assert native_id(env_id) == base
    assert adapter_id("StressBot-OneRobot-v0", "box") == "StressBot-OneRobot-Box-v0"
    assert adapter_id("StressBot-v0", "multidiscrete") == "StressBot-MultiDiscrete-v0"
    with pytest.raises(ValueError):
        adapter_id("StressBot", "box")
    with pytest.raises(ValueError):
        adapter_id("StressBot-v0", "nope")


def test_adapter_ids_take_env_kwargs_and_n_bins():
    env = gym.make("StressBot-Discrete-v0", n_bins=4, n_robots=3, turning_radius=1.0)
    assert env.action_space == spaces.Discrete(3 * 4)
    assert env.observation_space.shape == (24,)
    env = gym.make("StressBot-OneRobot-MultiDiscrete-v0", n_bins=5)
    assert env.action_space == spaces.MultiDiscrete([2, 5])
    with pytest.raises(TypeError, match="n_robot"):
        gym.make("StressBot-Box-v0", n_robot=3)


def test_paper_scenarios_unchanged():
    expected = {
        "StressBot-v0": ({}, 1000),
        "StressBot-Paper6-v0": (PAPER6, 1000),
        "StressBot-Random5-v0": (RANDOM5, 1000),
        "StressBot-ObstaclesA-v0": (OBSTACLES_A, 3000),
        "StressBot-ObstaclesB-v0": (OBSTACLES_B, 3000),
    }
    assert dict(SCENARIOS) == expected
    for env_id, (kwargs, limit) in expected.items():
        spec = gym.spec(env_id)
        assert spec.kwargs == kwargs and spec.max_episode_steps == limit
        assert spec.entry_point == "stressbot_gym.envs.stressbot:StressBotEnv"


def test_ladder_rungs_are_registered_short_and_ordered():
    assert LADDER_ORDER[: len(LADDER)] == tuple(LADDER)
    assert set(LADDER_ORDER) <= set(NATIVE)
    robots = []
    for env_id in LADDER:
        spec = gym.spec(env_id)
        env = gym.make(env_id)
        sc = env.unwrapped.scenario
        if sc.n_robots <= 6:
            assert 50 <= spec.max_episode_steps <= 300
        else:  # the large rungs: shorter than the paper-r large swarm of the same size
            assert spec.max_episode_steps < gym.spec(f"StressBot-Random{sc.n_robots}-v0").max_episode_steps
        assert sc.goal_tolerance >= 0.5
        assert sc.turning_radius[0] == pytest.approx(sc.u_max / (2 * np.pi))
        robots.append(sc.n_robots)
        env.reset(seed=0)
    assert robots == sorted(robots) and robots[0] == 1


def test_full_turn_bin_keeps_headings():
    """On the ladder, u = u_max turns every non-member exactly once around (heading unchanged)."""
    env = gym.make("StressBot-TwoRobots-v0")
    _, info = env.reset(seed=0)
    _, _, _, _, info2 = env.step((0, env.unwrapped.scenario.u_max))
    d = np.angle(np.exp(1j * (info2["headings"] - info["headings"])))
    member = env.unwrapped.scenario.members[0]
    np.testing.assert_allclose(d[~member], 0.0, atol=1e-9)


def test_register_is_idempotent_for_adapter_ids():
    before = {k: gym.registry[k] for k in adapter_ids()}
    register_envs()
    assert all(gym.registry[k] is spec for k, spec in before.items())


@pytest.mark.slow
def test_rl_zoo3_trains_on_an_adapter_id_with_the_repo_hyperparams(tmp_path):
    """``python -m rl_zoo3.train --gym-packages stressbot_gym`` works with no extra code."""
    pytest.importorskip("rl_zoo3")
    import subprocess
    import sys
    from pathlib import Path

    from stressbot_gym.agents.sb3_policy import SB3Policy

    root = Path(__file__).resolve().parents[2]
    env_id = "StressBot-OneRobot-Discrete-v0"
    cmd = [sys.executable, "-m", "rl_zoo3.train", "--algo", "ppo", "--env", env_id]
    cmd += [
        "--gym-packages",
        "stressbot_gym",
        "-conf",
        str(root / "stressbot_gym" / "hyperparams" / "ppo.yml"),
    ]
    cmd += ["-n", "128", "-f", str(tmp_path), "--eval-freq", "-1", "--seed", "0", "--hyperparams", "n_envs:1"]
    cmd += ["n_steps:64", "batch_size:32"]
    result = subprocess.run(cmd, cwd=tmp_path, capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr[-2000:]
    model = next(tmp_path.glob(f"ppo/{env_id}_*/{env_id}.zip"))
    env = gym.make("StressBot-OneRobot-v0")
    # no stressbot.json: algorithm and adapter are inferred; its pickled entries need explicit trust
    policy = SB3Policy(env, model, trust_model=True)
    obs, _ = env.reset(seed=0)
    env.unwrapped.check_action(policy.predict(obs)[0])
