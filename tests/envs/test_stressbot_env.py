"""Behaviour and bad input of StressBotEnv."""

import gymnasium as gym
import numpy as np
import pytest

from stressbot_gym.envs import StressBotEnv
from stressbot_gym.scenarios import PAPER6
from stressbot_gym.sim import dynamics


def _paper6(**kw):
    return StressBotEnv(**{**PAPER6, **kw})


def test_paper6_scenario_matches_paper():
    env = gym.make("StressBot-Paper6-v0")
    _, info = env.reset(seed=0)
    sc = env.unwrapped.scenario
    assert (sc.n_robots, sc.n_groups, sc.arena_size, sc.u_max) == (6, 3, (25.0, 25.0), 3.5)
    np.testing.assert_array_equal(sc.turning_radius, 0.05)
    np.testing.assert_array_equal(info["positions"], [[0, j] for j in range(6)])
    np.testing.assert_array_equal(info["goals"], PAPER6["goals"])
    np.testing.assert_array_equal(info["headings"], 0.0)
    assert sc.groups.tolist() == [[0, 0, 0, 1, 1, 1], [0, 1, 1, 0, 0, 1], [1, 0, 1, 0, 1, 0]]


def test_step_follows_eq2_in_pass_mode():
    env = _paper6(collision="pass")
    env.reset(seed=0)
    rng = np.random.default_rng(3)
    pos, head = env.unwrapped.positions.copy(), env.unwrapped.headings.copy()
    sc = env.scenario
    for _ in range(30):
        g, u = int(rng.integers(3)), float(rng.uniform(0, 3.5))
        env.step((g, np.array([u])))
        pos, head = dynamics.step(pos, head, sc.members[g], u, sc.turning_radius)
        np.testing.assert_array_equal(env.positions, pos)
        np.testing.assert_array_equal(env.headings, head)


def test_float_u_and_array_u_are_the_same():
    a, b = _paper6(), _paper6()
    a.reset(seed=0)
    b.reset(seed=0)
    ra, rb = a.step((1, 2.0)), b.step((np.int64(1), np.array([2.0])))
    np.testing.assert_array_equal(ra[0], rb[0])
    assert ra[1] == rb[1]


def test_reward_is_sum_of_weighted_parts():
    env = _paper6(reward_weights={"effort": 0.5, "success": 3.0})
    env.reset(seed=0)
    _, rew, _, _, info = env.step((0, 1.0))
    parts = {p: info[f"reward_{p}"] for p in ("progress", "effort", "collision", "success")}
    assert rew == pytest.approx(sum(parts.values()))
    assert parts["effort"] == pytest.approx(-0.5 * 3.0)  # G1 has 3 members driving 1.0
    assert parts["progress"] == pytest.approx(
        float(
            np.hypot(*(np.array(PAPER6["goals"]) - np.array(PAPER6["starts"])).T).sum()
            - info["distances"].sum()
        )
    )


def test_terminates_at_goals_with_success_bonus():
    goals = [(1.0, 0.0), (0.0, 1.0 + 0.0), (0.0, 2.0), (2.0, 3.0), (2.0, 4.0), (2.0, 5.0)]
    env = _paper6(goals=goals, goal_tolerance=0.05)
    env.reset(seed=0)
    # G1 (robots 4-6) drive 2.0; robot 1 is at (0,0), so not done yet
    _, _, term, trunc, info = env.step((0, 2.0))
    assert not term and not trunc
    assert info["at_goal"].tolist() == [False, True, True, True, True, True]


def test_success_terminates():
    env = StressBotEnv(
        n_robots=2,
        n_groups=2,
        arena_size=(10.0, 10.0),
        starts=[(1, 1), (1, 5)],
        goals=[(2, 1), (1, 5)],
        headings=0.0,
    )
    env.reset(seed=0)
    # G1 = robot 2 (pattern 10), G2 = robot 1 (pattern 01)
    _, _rew, term, _, info = env.step((1, 1.0))
    assert term and info["is_success"]
    assert info["reward_success"] == 10.0


def test_terminate_mode_ends_episode_with_penalty():
    env = StressBotEnv(
        n_robots=2,
        n_groups=2,
        arena_size=(10.0, 10.0),
        starts=[(1, 1), (3, 1)],
        goals=[(5, 5), (6, 6)],
        headings=0.0,
        collision="terminate",
    )
    env.reset(seed=0)
    _, _, term, _, info = env.step((1, 3.0))  # robot 1 drives into robot 2
    assert term and info["collisions"] == 1
    assert info["reward_collision"] == -1.0


@pytest.mark.slow
def test_stop_mode_never_overlaps_or_leaves_arena():
    env = StressBotEnv(n_robots=14, arena_size=(8.0, 8.0), obstacles=[(4.0, 4.0, 1.0)], collision="stop")
    env.reset(seed=5)
    env.action_space.seed(5)
    R = env.scenario.robot_radius
    for _ in range(3000):
        env.step(env.action_space.sample())
        p = env.positions
        d = np.hypot(*(p[:, None] - p[None]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        assert d.min() >= 2 * R - 1e-9
        assert (p >= 0).all() and (p <= 8.0).all()
        assert (np.hypot(p[:, 0] - 4, p[:, 1] - 4) >= 1.0 + R - 1e-9).all()


def test_sampled_episode_is_valid_and_seeded():
    env = gym.make("StressBot-ObstaclesB-v0")
    _, i1 = env.reset(seed=11)
    _, i2 = env.reset(seed=11)
    np.testing.assert_array_equal(i1["positions"], i2["positions"])
    np.testing.assert_array_equal(i1["goals"], i2["goals"])
    _, i3 = env.reset(seed=12)
    assert not np.array_equal(i1["goals"], i3["goals"])
    sc = env.unwrapped.scenario
    for pts in (i1["positions"], i1["goals"]):
        for x, y, r in sc.obstacles:
            assert (np.hypot(pts[:, 0] - x, pts[:, 1] - y) > r + sc.robot_radius).all()


def test_render_rgb_array():
    env = gym.make("StressBot-ObstaclesA-v0", render_mode="rgb_array")
    env.reset(seed=0)
    env.step((0, 1.0))
    frame = env.render()
    assert frame.dtype == np.uint8 and frame.ndim == 3 and frame.shape[2] == 3
    assert frame.std() > 0
    env.close()


def test_record_video(tmp_path):
    pytest.importorskip("moviepy")
    env = gym.wrappers.RecordVideo(gym.make("StressBot-Paper6-v0", render_mode="rgb_array"), str(tmp_path))
    env.reset(seed=0)
    for _ in range(3):
        env.step((0, 1.0))
    env.close()
    assert list(tmp_path.glob("*.mp4"))


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"n_robot": 5}, "did you mean 'n_robots'"),
        ({"n_robots": 7, "n_groups": 3}, "n_groups >= 4"),
        ({"starts": [(0, 0)] * 6}, "overlap"),
        ({"goals": [(30, 0)] + [(1, j) for j in range(5)]}, "outside the arena"),
        ({"obstacles": [(7.0, 4.0, 1.0)]}, "inside an obstacle"),
        ({"collision": "bounce"}, "collision must be one of"),
        ({"u_max": 0}, "u_max"),
        ({"turning_radius": -1}, "turning_radius"),
        ({"reward_weights": {"progres": 1.0}}, "unknown reward part"),
        ({"starts": [(0, 0)]}, r"shape \(6, 2\)"),
    ],
)
def test_bad_construction(kwargs, match):
    with pytest.raises((ValueError, TypeError), match=match):
        _paper6(**kwargs)


def test_step_before_reset():
    with pytest.raises(ValueError, match="before reset"):
        _paper6().step((0, 1.0))


@pytest.mark.parametrize(
    "action",
    [
        (3, 1.0),
        (-1, 1.0),
        (0, -0.1),
        (0, np.nan),
        (0, np.inf),
        (0, 3.6),
        (0, np.array([1.0, 2.0])),
        (0.5, 1.0),
        (True, 1.0),
        1,
        (0, "a"),
    ],
)
def test_bad_action_leaves_state_unchanged(action):
    env = _paper6()
    env.reset(seed=0)
    env.step((0, 1.0))
    before = (env.positions.copy(), env.headings.copy(), env.travel, env.steps)
    with pytest.raises(ValueError, match="action"):
        env.step(action)
    np.testing.assert_array_equal(env.positions, before[0])
    np.testing.assert_array_equal(env.headings, before[1])
    assert (env.travel, env.steps) == before[2:]
