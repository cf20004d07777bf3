"""Shortest obstacle-avoiding paths (``PathField``): exact where the line is clear, near the analytic
length around a circle, consistent waypoints, batch and cache invariance, bad arguments."""

from __future__ import annotations

import math

import numpy as np
import pytest

from stressbot_gym.sim.paths import PathField

ARENA = (20.0, 20.0)
R = 0.3
CIRCLES = [(10.0, 13.0, 2.0), (10.0, 6.0, 1.0)]


@pytest.fixture(scope="module")
def field() -> PathField:
    return PathField(ARENA, R, CIRCLES)


def _around_circle(start: np.ndarray, goal: np.ndarray, centre: np.ndarray, radius: float) -> float:
    """Length of the shortest path between two points on opposite sides of one disc (two tangents
    and the arc between the tangent points)."""
    a, b = np.hypot(*(start - centre)), np.hypot(*(goal - centre))
    ta, tb = math.sqrt(a * a - radius * radius), math.sqrt(b * b - radius * radius)
    cos_total = np.dot(start - centre, goal - centre) / (a * b)
    arc = math.acos(np.clip(cos_total, -1, 1)) - math.acos(radius / a) - math.acos(radius / b)
    return ta + tb + radius * arc


def test_clear_lines_are_the_euclidean_ones(field: PathField) -> None:
    rng = np.random.default_rng(0)
    P = rng.uniform(0.0, 20.0, (50, 2))
    P[:, 1] = np.clip(P[:, 1], 0.0, 3.5)  # below both obstacles
    G = P[::-1].copy()
    d, t = field.query(P, G)
    np.testing.assert_array_equal(t, G)
    np.testing.assert_array_equal(d, np.hypot(*(G - P).T))
    free = PathField(ARENA, R)  # no obstacle at all
    P2 = rng.uniform(0.0, 20.0, (30, 2))
    G2 = rng.uniform(0.0, 20.0, (30, 2))
    d2, t2 = free.query(P2, G2)
    np.testing.assert_array_equal(t2, G2)
    np.testing.assert_array_equal(d2, np.hypot(*(G2 - P2).T))


def test_length_around_a_circle_is_near_the_analytic_one(field: PathField) -> None:
    start, goal = np.array([2.0, 13.0]), np.array([18.0, 13.0])
    d, t = field.query(start[None], goal[None])
    exact = _around_circle(start, goal, np.array([10.0, 13.0]), 2.0 + R)
    assert d[0] == pytest.approx(exact, rel=0.02)
    # the waypoint is on the way round (above or below the disc), never straight at the goal
    assert abs(t[0, 1] - 13.0) > 2.0 and t[0, 0] < 10.0 + 1e-9


def test_following_waypoints_reaches_the_goal_without_entering_an_obstacle(field: PathField) -> None:
    rng = np.random.default_rng(1)
    for _ in range(20):
        p = np.array([rng.uniform(0, 6), rng.uniform(0, 20)])
        g = np.array([rng.uniform(14, 20), rng.uniform(0, 20)])
        d0, _ = field.query(p[None], g[None])
        travelled = 0.0
        for _hop in range(50):
            _, t = field.query(p[None], g[None])
            # a step of at most 1 toward the waypoint keeps the footprint off the obstacles
            step = t[0] - p
            n = np.hypot(*step)
            if n < 1e-12:
                break
            move = step * min(1.0, n) / n
            for s in np.linspace(0.0, 1.0, 11):
                q = p + s * move
                assert all(np.hypot(*(q - c[:2])) >= c[2] + R - 0.2 for c in CIRCLES)
            p = p + move
            travelled += min(1.0, n)
        assert np.allclose(p, g)
        assert travelled == pytest.approx(d0[0], rel=0.05)


def test_batches_and_cache_evictions_change_nothing() -> None:
    rng = np.random.default_rng(2)
    P = rng.uniform(0.0, 20.0, (6, 5, 2))
    G = rng.uniform(0.0, 20.0, (6, 5, 2))
    big = PathField(ARENA, R, CIRCLES)
    d, t = big.query(P, G)
    assert d.shape == (6, 5) and t.shape == (6, 5, 2)
    small = PathField(ARENA, R, CIRCLES, capacity=2)  # grows to twice one query's goals, then evicts
    for i in range(6):
        for j in range(5):
            dj, tj = small.query(P[i, j][None], G[i, j][None])
            assert dj[0] == d[i, j] and np.array_equal(tj[0], t[i, j])
    assert small.n_cached <= small.capacity == 2
    again = big.query(P, G)
    np.testing.assert_array_equal(again[0], d)
    np.testing.assert_array_equal(again[1], t)


def test_a_pivot_touching_an_obstacle_still_gets_a_way_round(field: PathField) -> None:
    # on the inflated rim of the big disc, facing the goal straight through it
    p = np.array([10.0 - (2.0 + R), 13.0])
    d, t = field.query(p[None], np.array([[18.0, 13.0]]))
    assert np.isfinite(d[0]) and d[0] > 8.0 + 2.0 + R
    assert abs(t[0, 1] - 13.0) > 0.5  # heads round the disc, not into it


def test_unreachable_goals_fall_back_to_the_straight_line() -> None:
    # a goal sealed inside a ring of discs
    ring = [
        (10.0 + 3.0 * math.cos(a), 10.0 + 3.0 * math.sin(a), 0.9) for a in np.linspace(0, 2 * math.pi, 24)
    ]
    f = PathField(ARENA, R, ring)
    p, g = np.array([[1.0, 1.0]]), np.array([[10.0, 10.0]])
    d, t = f.query(p, g)
    np.testing.assert_array_equal(t, g)
    assert d[0] == np.hypot(9.0, 9.0)


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"spacing": 0.0}, "spacing"),
        ({"spacing": float("nan")}, "spacing"),
        ({"capacity": 0}, "capacity"),
        ({"obstacles": [(10.0, 10.0, 30.0)]}, "no free grid cell"),
    ],
)
def test_bad_arguments_are_refused(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        PathField(ARENA, R, **kwargs)


def test_query_shapes_must_agree(field: PathField) -> None:
    with pytest.raises(ValueError, match="share a shape"):
        field.query(np.zeros((3, 2)), np.zeros((2, 2)))


def test_grid_distances_are_the_grids_dijkstra_lengths() -> None:
    open_field = PathField((10.0, 10.0), R, spacing=1.0)
    goal = np.array([[5.0, 5.0]])
    assert open_field.grid_distances(np.array([[8.0, 5.0]]), goal)[0] == 3.0
    assert open_field.grid_distances(np.array([[8.0, 8.0]]), goal)[0] == pytest.approx(3.0 * math.sqrt(2.0))
    # No any-angle shortening: one diagonal and two straight steps, where query() has the straight line.
    off = np.array([[8.0, 6.0]])
    assert open_field.grid_distances(off, goal)[0] == pytest.approx(2.0 + math.sqrt(2.0))
    assert open_field.query(off, goal)[0][0] == pytest.approx(math.hypot(3.0, 1.0))
    # A point half-way between cells goes to the even one (x = 2), then straight to the point.
    assert open_field.grid_distances(np.array([[2.5, 5.0]]), goal)[0] == 3.5
    # One table per goal, cached: a second goal, and the first again, change nothing.
    P = np.array([[1.0, 1.0], [9.0, 2.0]])
    G = np.array([[5.0, 5.0], [1.0, 9.0]])
    first = open_field.grid_distances(P, G)
    np.testing.assert_array_equal(open_field.grid_distances(P[::-1], G[::-1]), first[::-1])


def test_grid_distances_go_around_obstacles(field: PathField) -> None:
    goal = np.array([[15.0, 13.0]])
    behind = np.array([[5.0, 13.0]])  # the circle of radius 2 at (10, 13) in between
    grid = field.grid_distances(behind, goal)[0]
    assert grid > 10.0 + 0.5 and grid >= field.query(behind, goal)[0][0] - 1e-9
    with pytest.raises(ValueError, match="share a shape"):
        field.grid_distances(np.zeros((3, 2)), np.zeros((2, 2)))
