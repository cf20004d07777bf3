"""StressBotVectorEnv: the equality contract with SyncVectorEnv over every id, resets, bad input, render."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.vector import AutoresetMode
from vector_harness import CROWDED, compare_infos, run_side_by_side

from stressbot_gym.envs.vector import StressBotVectorEnv
from stressbot_gym.registration import adapter_ids, registered_ids


@pytest.mark.parametrize("env_id", [*registered_ids(), *adapter_ids()])
def test_every_id_equals_sync(env_id: str) -> None:
    # A short time limit crosses several autoreset boundaries.
    counts = run_side_by_side(env_id, 3, 24, seed=11, max_episode_steps=7)
    assert counts["ends"] >= 6


@pytest.mark.parametrize("same_step", [False, True])
def test_equal_sync_across_successes(same_step: bool) -> None:
    """A small arena and a wide goal tolerance, so that uniform actions reach the goals: episodes end by
    success (and autoreset) as well as by the time limit."""
    counts = run_side_by_side(
        "StressBot-v0", 4, 60, seed=2, same_step=same_step, max_episode_steps=30,
        n_robots=2, goal_tolerance=2.5, arena_size=(6.0, 6.0),
    )  # fmt: skip
    assert counts["successes"] >= 3 and counts["ends"] > counts["successes"], counts


@pytest.mark.parametrize("collision", ["stop", "pass", "terminate"])
def test_collisions_obstacles_polygons_equal_sync(collision: str) -> None:
    counts = run_side_by_side(
        "StressBot-v0", 4, 40, seed=3, max_episode_steps=15, collision=collision, **CROWDED
    )
    assert counts["contacts"] > 20


def test_fixed_heading_of_two_pi_equals_sync() -> None:
    # np.mod(-1e-20, 2 pi) is exactly 2 pi: a robot that does not turn still gets mod(2 pi, 2 pi) = 0.0
    # (cos and sin of 0.0, not of 2 pi) on its first step, in the single env and the batched kernel alike.
    run_side_by_side("StressBot-v0", 2, 6, seed=4, max_episode_steps=4, n_robots=3, headings=-1e-20)


@pytest.mark.parametrize(
    "option",
    [
        {"pfsm_error_rate": 0.2},
        {"drive_noise": 0.3},
        {"turn_noise": 0.3},
        {"turning_radius_spread": 0.3},
        {"control": "pfsm"},
        {"control": "pfsm", "pfsm_error_rate": 0.2, "drive_noise": 0.1, "turn_noise": 0.1},
    ],
    ids=lambda o: ",".join(f"{k}={v}" for k, v in o.items()),
)
def test_uncertainty_options_equal_sync(option: dict) -> None:
    counts = run_side_by_side("StressBot-v0", 3, 30, seed=5, max_episode_steps=12, **CROWDED, **option)
    assert counts["contacts"] > 0 and counts["ends"] >= 3


def test_large_swarm_broad_phase_equals_sync() -> None:
    # n > 24 takes the sort-and-sweep broad phase in both the single env and the kernel.
    kw = {"n_robots": 40, "arena_size": (14.0, 14.0), "obstacles": [(7.0, 7.0, 1.5)], "turning_radius": 1.0}
    counts = run_side_by_side("StressBot-v0", 2, 15, seed=2, max_episode_steps=8, **kw)
    assert counts["contacts"] > 0


def test_same_step_autoreset_equals_sync() -> None:
    counts = run_side_by_side(
        "StressBot-TwoRobots-Discrete-v0", 4, 40, seed=1, same_step=True, max_episode_steps=6
    )
    assert counts["ends"] >= 8


def test_make_vec_modes_and_metadata() -> None:
    envs = gym.make_vec("stressbot_gym:StressBot-Random5-v0", 16, vectorization_mode="vector_entry_point")
    assert isinstance(envs.unwrapped, StressBotVectorEnv)
    assert envs.metadata["autoreset_mode"] == AutoresetMode.NEXT_STEP
    assert envs.unwrapped.max_episode_steps == gym.spec("StressBot-Random5-v0").max_episode_steps
    obs, _ = envs.reset(seed=0)
    assert obs.shape == (16, 40) and obs.dtype == np.float32
    envs.close()
    same = gym.make_vec(
        "StressBot-Random5-v0", 2, vectorization_mode="vector_entry_point", autoreset_mode="same_step"
    )
    assert same.metadata["autoreset_mode"] == AutoresetMode.SAME_STEP
    for mode in ("sync", "async"):
        envs = gym.make_vec("StressBot-OneRobot-v0", 2, vectorization_mode=mode)
        envs.reset(seed=0)
        envs.step(envs.action_space.sample())
        envs.close()


def test_reset_seed_is_single_env_seed_plus_index() -> None:
    envs = gym.make_vec("StressBot-ObstaclesA-v0", 4, vectorization_mode="vector_entry_point")
    obs, info = envs.reset(seed=100)
    for i in range(4):
        single = gym.make("StressBot-ObstaclesA-v0")
        o, inf = single.reset(seed=100 + i)
        np.testing.assert_array_equal(obs[i], o)
        np.testing.assert_array_equal(info["positions"][i], inf["positions"])
    obs2, _ = envs.reset(seed=[100, 101, 102, 103])
    np.testing.assert_array_equal(obs, obs2)


def test_reset_mask_equals_sync() -> None:
    kw = {"max_episode_steps": 50, **CROWDED}
    ours = gym.make_vec("StressBot-v0", 4, vectorization_mode="vector_entry_point", **kw)
    ref = gym.make_vec("StressBot-v0", 4, vectorization_mode="sync", **kw)
    ours.reset(seed=0)
    ref.reset(seed=0)
    ours.action_space.seed(0)
    for _ in range(3):
        a = ours.action_space.sample()
        ours.step(a)
        ref.step(a)
    mask = np.array([True, False, True, False])
    o1, i1 = ours.reset(seed=7, options={"reset_mask": mask.copy()})
    o2, i2 = ref.reset(seed=7, options={"reset_mask": mask.copy()})
    np.testing.assert_array_equal(o1, o2)
    compare_infos(i1, i2, "masked reset")
    for t in range(5):
        a = ours.action_space.sample()
        r1, r2 = ours.step(a), ref.step(a)
        np.testing.assert_array_equal(r1[0], r2[0])
        np.testing.assert_array_equal(r1[1], r2[1])
        compare_infos(r1[4], r2[4], f"after masked reset, step {t}")


def _state(envs: gym.vector.VectorEnv) -> tuple:
    sim = envs.unwrapped.sim
    return (sim.positions.copy(), sim.headings.copy(), sim.steps.copy(), sim.travel.copy())


@pytest.mark.parametrize(
    ("env_id", "make_bad", "message"),
    [
        ("StressBot-Random5-v0", lambda a: (a[0][:-1], a[1]), "shape"),
        ("StressBot-Random5-v0", lambda a: (a[0].astype(float), a[1]), "integer"),
        (
            "StressBot-Random5-v0",
            lambda a: (a[0], np.where(np.arange(4)[:, None] == 2, np.nan, a[1])),
            "sub-env 2",
        ),
        ("StressBot-Random5-v0", lambda a: (np.where(np.arange(4) == 1, 9, a[0]), a[1]), "sub-env 1"),
        ("StressBot-Random5-v0", lambda a: (a[0], -a[1] - 1.0), "sub-env 0"),
        ("StressBot-Random5-v0", lambda a: a[0], "pair"),
        ("StressBot-Random5-Discrete-v0", lambda a: np.where(np.arange(4) == 3, 10_000, a), "sub-env 3"),
        ("StressBot-Random5-Discrete-v0", lambda a: a.astype(np.float32), "integer"),
        ("StressBot-Random5-MultiDiscrete-v0", lambda a: a[:, :1], "shape"),
        (
            "StressBot-Random5-MultiDiscrete-v0",
            lambda a: np.where(np.arange(4)[:, None] == 2, -1, a),
            "sub-env 2",
        ),
        ("StressBot-Random5-Box-v0", lambda a: np.where(np.arange(4)[:, None] == 1, np.nan, a), "sub-env 1"),
        ("StressBot-Random5-Box-v0", lambda a: a[None], "shape"),
        ("StressBot-Random5-Box-v0", lambda a: a.astype(bool), "real"),
    ],
)
def test_bad_actions_raise_and_change_nothing(env_id: str, make_bad, message: str) -> None:
    envs = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    envs.action_space.seed(0)
    good = envs.action_space.sample()
    before = _state(envs)
    with pytest.raises(ValueError, match=message):
        envs.step(make_bad(good))
    for x, y in zip(before, _state(envs), strict=True):
        np.testing.assert_array_equal(x, y)
    # the env is still usable and equal to a fresh one that never saw the bad call
    fresh = gym.make_vec(env_id, 4, vectorization_mode="vector_entry_point")
    fresh.reset(seed=0)
    np.testing.assert_array_equal(envs.step(good)[0], fresh.step(good)[0])


def test_bad_reset_input_raises_and_changes_nothing() -> None:
    envs = gym.make_vec("StressBot-Random5-v0", 3, vectorization_mode="vector_entry_point")
    envs.reset(seed=0)
    before = _state(envs)
    with pytest.raises(ValueError, match="unknown option"):
        envs.reset(options={"start": 1})
    with pytest.raises(ValueError, match="reset_mask"):
        envs.reset(options={"reset_mask": np.array([1, 0, 1])})
    with pytest.raises(ValueError, match="sub-env 1"):
        envs.reset(seed=[0, -5, 2])
    with pytest.raises(ValueError, match="seed"):
        envs.reset(seed=[0, 1])
    for x, y in zip(before, _state(envs), strict=True):
        np.testing.assert_array_equal(x, y)
    with pytest.raises(ValueError, match="before reset"):
        StressBotVectorEnv(2).step((np.zeros(2, dtype=np.int64), np.zeros(2)))
    with pytest.raises(TypeError, match="did you mean"):
        StressBotVectorEnv(2, n_robot=3)
    with pytest.raises(ValueError, match="autoreset_mode"):
        StressBotVectorEnv(2, autoreset_mode="sometimes")


def test_render_chosen_sub_env() -> None:
    envs = StressBotVectorEnv(3, render_mode="rgb_array", **CROWDED)
    envs.reset(seed=0)
    envs.render_env = 2
    for _ in range(3):
        envs.step((np.zeros(3, dtype=np.int64), np.ones(3)))
    frame = envs.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8
    with pytest.raises(ValueError, match="render_env"):
        envs.render_env = 3
    envs.close()
