"""The compiled contact kernels against pymunk and CollisionWorld (query by query, event by event), and
the step kernels' arithmetic against numpy and Python."""

from __future__ import annotations

import math
import sys

import numpy as np
import pytest

from stressbot_gym.batched import step_kernels
from stressbot_gym.sim import contact_kernels
from stressbot_gym.sim.geometry import SKIN, CollisionWorld

POLYS = [[(3.0, 3.0), (5.0, 3.2), (4.4, 5.0), (3.1, 4.6)], [(7.0, 1.0), (8.5, 1.5), (7.5, 2.5)]]
CIRCLES = [(2.0, 7.5, 1.2), (7.5, 6.5, 0.5)]


def world() -> CollisionWorld:
    return CollisionWorld((10.0, 10.0), 0.3, obstacles=CIRCLES, polygons=POLYS)


def test_chipmunk_queries_match_pymunk_bit_for_bit() -> None:
    w = world()
    _w, _h, _r, _boxes, C, V, N, S = contact_kernels.static_world(w)
    rng = np.random.default_rng(0)
    hits = 0
    for k, shape in enumerate(w.obstacle_shapes):
        for _ in range(1500):
            a = rng.uniform(0.0, 10.0, 2)
            b = a + rng.normal(0.0, 2.0, 2)
            radius = float(rng.choice([0.3, 0.3 + SKIN, 0.3 + 0.5 * SKIN, rng.uniform(0.0, 1.0)]))
            ax, ay, bx, by = (float(v) for v in (*a, *b))
            ref = shape.segment_query((ax, ay), (bx, by), radius)
            got = contact_kernels._shape_seg(k, C, V, N, S, ax, ay, bx, by, radius)
            assert (ref is None and got == -1.0) or (ref is not None and ref.alpha == got), (k, a, b, radius)
            hits += ref is not None
            info = shape.point_query((ax, ay))
            d, gx, gy = contact_kernels._shape_point(k, C, V, N, S, ax, ay)
            assert (info.distance, info.gradient.x, info.gradient.y) == (d, gx, gy)
    assert hits > 500


def _dense(rng: np.random.Generator, w: CollisionWorld, n: int) -> np.ndarray:
    """n footprints that do not overlap each other, the obstacles or the walls (some touch)."""
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform(0.0, 10.0, 2)
        if rng.random() < 0.1:
            p[rng.integers(2)] = rng.choice([0.0, 10.0])  # pivots on the edge
        if w.point_clearance(p[None])[0] < 0 or any(np.hypot(*(p - q)) < 0.6 for q in pts):
            continue
        pts.append(p)
    return np.array(pts)


@pytest.mark.parametrize("n", [2, 6, 20, 40])
@pytest.mark.parametrize("mode", ["stop", "pass"])
def test_sweep_batch_matches_collision_world_event_by_event(n: int, mode: str) -> None:
    w = world()
    s = contact_kernels.static_world(w)
    rng = np.random.default_rng(n)
    E = 12
    P = np.stack([_dense(rng, w, n) for _ in range(E)])
    D = rng.normal(0.0, 1.5, (E, n, 2)) * (rng.random((E, n, 1)) < 0.6)
    # later steps start from the earlier stops: robots in contact (gap below SKIN)
    events = 0
    order = np.tile(np.arange(n), (E, 1))
    for _ in range(4):
        end = np.empty_like(P)
        frac = np.empty(P.shape[:2])
        ncoll = np.empty(E, dtype=np.int64)
        cap = n * (n + len(CIRCLES) + len(POLYS) + 1) + n * n + 1
        rec = (np.empty((E, cap)), np.empty((E, cap), dtype=np.int64), np.empty((E, cap), dtype=np.int64))
        contact_kernels.sweep_batch(P, D, mode != "pass", *s, end, frac, ncoll, *rec, order)
        for e in range(E):
            ref = w.sweep(P[e], D[e], mode)
            np.testing.assert_array_equal(end[e], ref.positions)
            np.testing.assert_array_equal(frac[e], ref.fraction)
            got = sorted(
                zip(
                    rec[0][e, : ncoll[e]].tolist(),
                    rec[1][e, : ncoll[e]].tolist(),
                    rec[2][e, : ncoll[e]].tolist(),
                    strict=True,
                )
            )
            assert got == [(c.time, c.robot, c.other) for c in ref.contacts]
            events += ncoll[e]
        P = end
        D = rng.normal(0.0, 1.5, (E, n, 2)) * (rng.random((E, n, 1)) < 0.6)
    assert events >= E  # the configurations do collide


def test_pure_python_reference_path_equals_compiled() -> None:
    w = world()
    s = contact_kernels.static_world(w)
    rng = np.random.default_rng(5)
    P = np.stack([_dense(rng, w, 8) for _ in range(3)])
    D = rng.normal(0.0, 2.0, P.shape)
    outs = []
    for fn in (contact_kernels.sweep_batch, contact_kernels.sweep_batch.py_func):
        end, frac, nc = np.empty_like(P), np.empty(P.shape[:2]), np.empty(3, dtype=np.int64)
        empty = (np.empty((0, 0)), np.empty((0, 0), dtype=np.int64), np.empty((0, 0), dtype=np.int64))
        fn(P, D, True, *s, end, frac, nc, *empty, np.tile(np.arange(8), (3, 1)))
        outs.append((end, frac, nc))
    for a, b in zip(*outs, strict=True):
        np.testing.assert_array_equal(a, b)


@pytest.mark.parametrize("n", [1, 2, 5, 7, 8, 9, 15, 16, 17, 128, 129, 254, 300])
def test_row_sums_equal_numpy(n: int) -> None:
    rng = np.random.default_rng(n)
    # mixed magnitudes make the association order visible in the last bits
    a = rng.normal(size=(50, n)) * 10.0 ** rng.integers(-8, 9, (50, n))
    np.testing.assert_array_equal(step_kernels.row_sums(a), a.sum(axis=1))
    for row in a[:5]:
        assert step_kernels.row_sums(row[None])[0] == row.sum()


def test_reward_kernel_sum_is_builtin_sum() -> None:
    # Weights chosen so that the four parts are the terms exactly (each a product with 1.0); the
    # reward must then be Python's sum() of them on this interpreter.
    rng = np.random.default_rng(0)
    terms = rng.normal(size=(2000, 4)) * 10.0 ** rng.integers(-12, 12, (2000, 4))
    at_goal, ok = np.empty((1, 1), dtype=bool), np.empty(1, dtype=bool)
    parts, reward, term = np.empty((4, 1)), np.empty(1), np.empty(1, dtype=bool)
    one, zero, minus_one = np.ones(1), np.zeros(1), -np.ones(1)
    for row in terms:
        step_kernels.rewards(
            np.zeros((1, 1)), 1.0, one, zero, minus_one, np.array([-1]), row, step_kernels.COMPENSATED_SUM,
            False, at_goal, ok, parts, reward, term,
        )  # fmt: skip
        assert parts[:, 0].tolist() == row.tolist()
        assert reward[0] == sum(row.tolist()), sys.version_info


def test_libm_functions_in_kernel_equal_numpy() -> None:
    # post_step uses math.cos/sin/hypot and float % inside numba; they must be numpy's doubles.
    rng = np.random.default_rng(1)
    N, n = 64, 7
    end = rng.uniform(-1.0, 21.0, (N, n, 2))
    h = rng.uniform(0.0, 2.0 * math.pi, (N, n))
    dth = rng.uniform(0.0, 80.0, (N, n)) * (rng.random((N, n)) < 0.5)
    cs = np.stack((np.cos(h), np.sin(h)), axis=-1)
    goals = rng.uniform(0.0, 20.0, (N, n, 2))
    scale = np.array([20.0, 20.0])
    outs = [
        np.empty((N, n)),
        np.empty((N, n, 2)),
        np.empty((N, n)),
        np.empty((N, n)),
        np.empty((N, 8 * n), dtype=np.float32),
    ]
    step_kernels.post_step(
        end,
        np.ones((N, n)),
        np.ones((N, n)),
        dth,
        h,
        cs,
        goals,
        goals * 0.1 - 1.0,
        2.0 / scale,
        scale,
        True,
        np.where(rng.random((N, n, 1)) < 0.5, end, -5.0),  # robots that did not move reuse their distance
        np.hypot(goals[..., 0] - end[..., 0], goals[..., 1] - end[..., 1]),
        *outs,
    )
    hh = np.mod(h + dth, 2.0 * math.pi)
    np.testing.assert_array_equal(outs[0], hh)
    np.testing.assert_array_equal(outs[1][..., 0], np.cos(hh))
    np.testing.assert_array_equal(outs[1][..., 1], np.sin(hh))
    d = goals - end
    np.testing.assert_array_equal(outs[3], np.hypot(d[..., 0], d[..., 1]))


def _neumaier(xs: list[float]) -> float:
    """CPython 3.12's ``sum`` of floats (compensated), written out."""
    f, c = 0.0 + xs[0], 0.0
    for x in xs[1:]:
        t = f + x
        c += (f - t) + x if abs(f) >= abs(x) else (x - t) + f
        f = t
    return f + c if c != 0.0 and math.isfinite(c) else f


@pytest.mark.parametrize("compensated", [False, True])
def test_reward_kernel_sums_parts_like_python(compensated: bool) -> None:
    rng = np.random.default_rng(2)
    N, n = 300, 4
    dist = rng.uniform(0.0, 3.0, (N, n))
    old, new = rng.normal(size=N) * 1e8, rng.normal(size=N) * 1e8
    travel = rng.uniform(0.0, 10.0, N) * 10.0 ** rng.integers(-9, 3, N)
    ncoll = rng.integers(0, 3, N)
    weights = np.array([1.0, 0.1, 1.0, 10.0])
    at_goal, ok = np.empty((N, n), dtype=bool), np.empty(N, dtype=bool)
    parts, reward, term = np.empty((4, N)), np.empty(N), np.empty(N, dtype=bool)
    step_kernels.rewards(
        dist, 1.0, old, new, travel, ncoll, weights, compensated, True, at_goal, ok, parts, reward, term
    )
    np.testing.assert_array_equal(at_goal, dist <= 1.0)
    for e in range(N):
        xs = parts[:, e].tolist()
        assert xs == [1.0 * (old[e] - new[e]), 0.1 * -travel[e], 1.0 * -float(ncoll[e]), 10.0 * float(ok[e])]
        assert reward[e] == (_neumaier(xs) if compensated else ((xs[0] + xs[1]) + xs[2]) + xs[3])
        assert term[e] == (bool(ok[e]) or ncoll[e] > 0)
