"""Egocentric features: values by hand, batch dimensions, arena-size invariance, agreement with geometry."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

import stressbot_gym  # noqa: F401  (registers the ids)
from stressbot_gym.options import features
from stressbot_gym.options.wrappers import EgocentricObservation
from stressbot_gym.sim.geometry import CollisionWorld, _convex_hull_ccw

MEMBERS = np.array([[0, 1], [1, 0]])  # robot 0 in G2, robot 1 in G1


def _two_robots(arena=(10.0, 10.0), unit=None, cap=1.0, obstacles=((2.0, 8.0, 1.0),), offset=(0.0, 0.0)):
    off = np.asarray(offset)
    p = np.array([[2.0, 2.0], [5.0, 2.0]]) + off
    g = np.array([[2.0, 5.0], [5.0, 2.0]]) + off
    obs = [(x + off[0], y + off[1], r) for x, y, r in obstacles]
    th = np.array([0.0, math.pi / 2])
    unit = math.hypot(*arena) if unit is None else unit
    return features.egocentric_features(p, th, g, MEMBERS, arena, 0.3, unit, cap, obs)


def test_features_by_hand():
    f = _two_robots(unit=1.0, cap=100.0)  # lengths / 100, no saturation
    names = features.feature_names(2)
    assert f.shape == (2, len(names)) == (2, features.n_features(2))
    r0, r1 = dict(zip(names, f[0], strict=True)), dict(zip(names, f[1], strict=True))
    # robot 0 heads along +x, its goal is 3 straight up: bearing +90 degrees
    assert r0["goal_dist"] == pytest.approx(0.03)
    assert (r0["goal_cos"], r0["goal_sin"]) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert (r0["cos_theta"], r0["sin_theta"]) == pytest.approx((1.0, 0.0))
    assert (r0["member_0"], r0["member_1"]) == (0.0, 1.0)
    assert r0["gap_robot"] == pytest.approx((3.0 - 0.6) / 100)
    assert r0["gap_obstacle"] == pytest.approx((6.0 - 1.0 - 0.3) / 100)
    assert r0["gap_wall"] == pytest.approx(2.0 / 100)
    # robot 1 sits on its goal: distance 0, bearing reads angle 0
    assert r1["goal_dist"] == 0.0 and (r1["goal_cos"], r1["goal_sin"]) == (1.0, 0.0)
    assert (r1["cos_theta"], r1["sin_theta"]) == pytest.approx((0.0, 1.0), abs=1e-12)
    assert (r1["member_0"], r1["member_1"]) == (1.0, 0.0)
    assert r1["gap_obstacle"] == pytest.approx((math.hypot(3.0, 6.0) - 1.3) / 100)
    assert r1["gap_wall"] == pytest.approx(2.0 / 100)


def test_bearing_is_relative_to_the_heading():
    # Turning robot and goal together about the robot leaves the bearing unchanged.
    p = np.array([[5.0, 5.0]])
    for th in np.linspace(0.0, 6.0, 7):
        goal = p + 2.0 * np.array([[math.cos(th + 0.7), math.sin(th + 0.7)]])
        f = features.egocentric_features(p, np.array([th]), goal, np.ones((1, 1)), (10, 10), 0.3, 10.0)
        assert (f[0, 1], f[0, 2]) == pytest.approx((math.cos(0.7), math.sin(0.7)))


def test_saturation_and_missing_things():
    f = _two_robots(unit=1.0, cap=1.0, obstacles=())
    assert f[0, 0] == 1.0  # 3 length units saturate at cap * unit = 1
    assert f[0, -2] == 1.0 and f[1, -2] == 1.0  # no obstacle reads as saturated
    one = features.egocentric_features(
        np.array([[1.0, 1.0]]), np.zeros(1), np.array([[2.0, 2.0]]), np.ones((1, 1)), (10, 10), 0.3, 1.0, 50.0
    )
    assert one[0, -3] == 1.0  # a single robot has no nearest robot


def test_batch_dimensions_match_single_calls():
    rng = np.random.default_rng(0)
    p = rng.uniform(0, 10, (4, 3, 5, 2))
    g = rng.uniform(0, 10, (4, 3, 5, 2))
    th = rng.uniform(0, 2 * math.pi, (4, 3, 5))
    mem = rng.integers(0, 2, (3, 5))
    poly = [np.array(_convex_hull_ccw([(6, 6), (8, 6), (7, 8)]), dtype=np.float64)]
    args = ((10.0, 10.0), 0.3, 3.5, 8.0, [(3.0, 3.0, 1.0)], poly)
    batch = features.egocentric_features(p, th, g, mem, *args)
    assert batch.shape == (4, 3, 5, 11)
    for i in range(4):
        for j in range(3):
            np.testing.assert_array_equal(
                batch[i, j], features.egocentric_features(p[i, j], th[i, j], g[i, j], mem, *args)
            )
    assert np.all(np.abs(batch) <= 1.0)


def test_gaps_agree_with_the_collision_world():
    rng = np.random.default_rng(1)
    circles = [(3.0, 3.0, 1.0), (7.0, 2.0, 0.5)]
    polygon = [(6.0, 6.0), (8.0, 6.0), (7.0, 8.5)]
    world = CollisionWorld((10.0, 10.0), 0.3, obstacles=circles, polygons=[polygon])
    hull = [np.array(_convex_hull_ccw(polygon), dtype=np.float64)]
    for _ in range(20):
        p = rng.uniform(0, 10, (6, 2))
        robot, obstacle, wall = features.nearest_gaps(p, (10.0, 10.0), 0.3, circles, hull)
        np.testing.assert_allclose(
            np.minimum(np.minimum(robot, obstacle), wall), world.clearance(p), atol=1e-12
        )
        np.testing.assert_allclose(np.minimum(obstacle, wall), world.point_clearance(p), atol=1e-12)


@pytest.mark.parametrize("scale", [features.U_MAX, features.FOOTPRINT])
def test_arena_invariant_scales(scale):
    # The same local configuration near the lower-left corner of a 10 x 10 and a 30 x 30 arena.
    small, large = (10.0, 10.0), (30.0, 30.0)
    unit = features.length_scale(scale, small, 3.5, 0.3)
    assert unit == features.length_scale(scale, large, 3.5, 0.3)
    cap = features.DEFAULT_CAP[scale]
    np.testing.assert_array_equal(
        _two_robots(small, unit, cap, obstacles=()), _two_robots(large, unit, cap, obstacles=())
    )
    # ... which the arena scale does not give
    arena_small = _two_robots(small, features.length_scale("arena", small, 3.5, 0.3), obstacles=())
    arena_large = _two_robots(large, features.length_scale("arena", large, 3.5, 0.3), obstacles=())
    assert not np.array_equal(arena_small, arena_large)


def test_length_scale_errors():
    with pytest.raises(ValueError, match="length scale"):
        features.length_scale("metres", (10, 10), 3.5, 0.3)
    with pytest.raises(ValueError, match="length scale"):
        features.length_scale(-1.0, (10, 10), 3.5, 0.3)
    assert features.length_scale(2.5, (10, 10), 3.5, 0.3) == 2.5


@pytest.mark.parametrize("scale", ["arena", "u_max", "footprint"])
def test_observation_wrapper_stays_in_its_box(scale):
    env = EgocentricObservation(gym.make("StressBot-ObstaclesEasy-v0", collision="pass"), scale=scale)
    obs, _ = env.reset(seed=3)
    assert env.observation_space.contains(obs)
    for _ in range(200):
        obs, *_ = env.step(env.action_space.sample())
        assert env.observation_space.contains(obs)
    base = env.unwrapped
    expected = features.egocentric_features(
        base.positions, base.headings, base.goals, base.scenario.members, base.scenario.arena_size,
        base.scenario.robot_radius, env.unit, env.cap, base.scenario.obstacles,
    )  # fmt: skip
    np.testing.assert_array_equal(obs, expected.reshape(-1).astype(np.float32))


def test_feature_names_of_the_wrapper():
    env = EgocentricObservation(gym.make("StressBot-ThreeRobots-v0"))
    assert env.feature_names == features.feature_names(3)
    assert env.observation_space.shape == (3 * 11,)
    with pytest.raises(ValueError, match="cap"):
        EgocentricObservation(gym.make("StressBot-ThreeRobots-v0"), cap=0.0)


def test_nearest_bearings_by_hand():
    square = np.array(_convex_hull_ccw([(5.0, 5.0), (6.0, 5.0), (6.0, 6.0), (5.0, 6.0)]), dtype=np.float64)
    p = np.array([[1.0, 2.0], [3.0, 2.0], [10.0, 10.0], [5.5, 3.0]])
    b = features.nearest_bearings(p, (20.0, 20.0), [(10.0, 13.0, 2.0)], [square])
    assert b.shape == (4, 3, 2)
    np.testing.assert_allclose(b[0], [[1.0, 0.0], [0.8, 0.6], [-1.0, 0.0]], atol=1e-12)
    np.testing.assert_allclose(b[2, 1], [0.0, 1.0])  # the disc's centre, closer than the square
    np.testing.assert_allclose(b[3, 1], [0.0, 1.0])  # straight up to the square's bottom edge
    np.testing.assert_allclose(b[1, 2], [0.0, -1.0])  # y = 2 is the nearest wall of (3, 2)
    alone = features.nearest_bearings(np.array([[4.0, 4.0]]), (20.0, 20.0))
    np.testing.assert_array_equal(alone[0, :2], np.zeros((2, 2)))  # nothing there: (0, 0)


def test_path_features_without_obstacles_in_the_way_extend_the_euclidean_ones():
    from stressbot_gym.sim.paths import PathField

    rng = np.random.default_rng(3)
    p = rng.uniform(0, 10, (4, 5, 2))
    g = rng.uniform(0, 10, (4, 5, 2))
    th = rng.uniform(0, 2 * math.pi, (4, 5))
    mem = rng.integers(0, 2, (3, 5))
    args = ((10.0, 10.0), 0.3, 3.5, 8.0)
    plain = features.egocentric_features(p, th, g, mem, *args)
    paths = features.egocentric_features(p, th, g, mem, *args, paths=PathField((10.0, 10.0), 0.3))
    assert paths.shape == (4, 5, features.n_features(3, paths=True)) == (4, 5, 17)
    np.testing.assert_array_equal(paths[..., :11], plain)
    assert features.feature_names(3, paths=True)[11:] == (
        "robot_cos", "robot_sin", "obstacle_cos", "obstacle_sin", "wall_cos", "wall_sin",
    )  # fmt: skip
    np.testing.assert_array_equal(paths[..., 13:15], 0.0)  # no obstacle
    np.testing.assert_allclose(np.hypot(paths[..., 11], paths[..., 12]), 1.0)
    for i in range(4):  # batch rows equal single calls
        single = features.egocentric_features(
            p[i], th[i], g[i], mem, *args, paths=PathField((10.0, 10.0), 0.3)
        )
        np.testing.assert_array_equal(paths[i], single)


def test_path_wrapper_points_round_the_obstacle():
    env = EgocentricObservation(gym.make("StressBot-ObstaclesEasy-v0"), paths=True)
    env.reset(seed=0)
    base = env.unwrapped
    m = base.scenario.n_groups
    assert env.feature_names == features.feature_names(m, paths=True)
    assert env.observation_space.shape == (base.scenario.n_robots * (14 + m),)
    # robot 0 straight left of the big disc, goal straight right of it, heading +x
    positions, goals, headings = base.positions.copy(), base.goals.copy(), base.headings.copy()
    positions[0], goals[0], headings[0] = (6.0, 13.0), (16.0, 13.0), 0.0
    row = env.encode(positions, headings, goals).reshape(base.scenario.n_robots, -1)[0]
    names = dict(zip(env.feature_names, row, strict=True))
    assert abs(names["goal_sin"]) > 0.3  # not straight ahead: round the disc
    assert names["goal_dist"] * env.unit * env.cap > 10.0
    assert names["obstacle_cos"] == pytest.approx(1.0)
    with pytest.raises(ValueError, match="paths"):
        EgocentricObservation(gym.make("StressBot-ObstaclesEasy-v0"), paths="yes")
