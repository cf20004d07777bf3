"""Tests of the swarm collision geometry against independent brute-force references."""

from __future__ import annotations

import ast
import collections
import copy
import itertools
import math
import pickle
from pathlib import Path
from unittest import mock

import numpy as np
import pymunk
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from stressbot_gym.sim import geometry
from stressbot_gym.sim.geometry import SKIN, WALL, CollisionWorld, Contact, SweepResult, obstacle_id

TOL = 1e-6  # grazing contacts within this of tangency may go either way

# ---------------------------------------------------------------------------------------------------
# Brute-force reference: sample the motion densely and evaluate signed gaps directly.
# ---------------------------------------------------------------------------------------------------


def ref_polygon_distance(X: np.ndarray, verts: np.ndarray) -> np.ndarray:
    """Signed distance of points ``X (..., 2)`` to a convex polygon, by half-planes and vertex/edge tests."""
    # Orientation-free: outward normals from the sign of the area.
    area2 = np.sum(verts[:, 0] * np.roll(verts[:, 1], -1) - np.roll(verts[:, 0], -1) * verts[:, 1])
    nxt = np.roll(verts, -1, axis=0)
    out = np.full(X.shape[:-1], np.inf)
    plane = np.full(X.shape[:-1], -np.inf)
    for p0, p1 in zip(verts, nxt, strict=True):
        e = p1 - p0
        normal = np.array([e[1], -e[0]]) * np.sign(area2) / np.hypot(*e)
        rel = X - p0
        plane = np.maximum(plane, rel @ normal)
        s = np.clip((rel @ e) / (e @ e), 0.0, 1.0)
        seg = np.linalg.norm(rel - s[..., None] * e, axis=-1)
        out = np.minimum(out, seg)
    return np.where(plane <= 0.0, -out, out)


def ref_gaps(
    world_args: dict, P: np.ndarray, D: np.ndarray, ts: np.ndarray
) -> dict[tuple[int, int], np.ndarray]:
    """Signed surface gaps over times ``ts`` for every (mover, other) key, keyed like sweep's contacts."""
    (w, h), R = world_args["arena_size"], world_args["robot_radius"]
    X = P[None] + ts[:, None, None] * D[None]  # (T, n, 2)
    n = P.shape[0]
    moving = np.any(D != 0.0, axis=1)
    gaps: dict[tuple[int, int], np.ndarray] = {}
    for i in range(n):
        if not moving[i]:
            continue
        x, y = X[:, i, 0], X[:, i, 1]
        gaps[(i, WALL)] = np.minimum.reduce([x, w - x, y, h - y])
        k = 0
        for cx, cy, cr in world_args["obstacles"]:
            gaps[(i, obstacle_id(k))] = np.hypot(x - cx, y - cy) - cr - R
            k += 1
        for poly in world_args["polygons"]:
            gaps[(i, obstacle_id(k))] = ref_polygon_distance(X[:, i], np.asarray(poly, float)) - R
            k += 1
        for j in range(n):
            if j == i or (moving[j] and j < i):
                continue
            gaps[(i, j)] = np.linalg.norm(X[:, i] - X[:, j], axis=1) - 2 * R
    return gaps


def ref_events(world_args: dict, P: np.ndarray, D: np.ndarray, substeps: int):
    """``(strict, loose)``: events any correct sweep must report / may report, from sampled gaps.

    strict: clear at t=0 by more than 1e-9 and overlapping by more than TOL at a sample, mapped to the
    sample interval in which the overlap begins.  loose: within 1e-9 of clear at t=0 and within TOL of
    touching at some sample.
    """
    ts = np.linspace(0.0, 1.0, substeps + 1)
    gaps = ref_gaps(world_args, P, D, ts)
    strict: dict[tuple[int, int], tuple[float, float]] = {}
    loose: set[tuple[int, int]] = set()
    for key, g in gaps.items():
        g0, rest = g[0], g[1:]
        if g0 > 1e-9 and rest.min() < -TOL:
            k = int(np.argmax(rest < 0.0)) + 1
            strict[key] = (ts[k - 1], ts[k])
        if g0 >= -1e-9 and rest.min() < TOL:
            loose.add(key)
    return strict, loose


def ref_stop(world_args: dict, P: np.ndarray, D: np.ndarray, substeps: int = 4000):
    """Independent "stop"-mode reference: sampled gaps plus bisection instead of closed-form roots.

    Returns ``(fraction, contacts)`` with contacts as ``{(robot, other): time}``.
    """
    (w, h), R = world_args["arena_size"], world_args["robot_radius"]
    n = P.shape[0]
    active = np.any(D != 0.0, axis=1)
    frac = np.ones(n)
    halted_at = {}
    contacts: dict[tuple[int, int], float] = {}
    T = 0.0

    def gap_fns():
        """One vectorised gap function of time per (mover, other, other_is_moving)."""
        fns = []

        def pos(i, t):
            if i in halted_at:
                return P[i] + halted_at[i] * D[i] + 0.0 * t[:, None]
            return P[i] + t[:, None] * D[i]

        for i in np.flatnonzero(active):
            # One function per side: the outside of the arena is not convex, so a robot leaving one wall
            # can still run into another.
            for side in range(4):
                fns.append(
                    ((i, WALL, False), lambda t, i=i, s=side: np.c_[pos(i, t), [w, h] - pos(i, t)][:, s])
                )
            k = 0
            for cx, cy, cr in world_args["obstacles"]:
                fns.append(
                    (
                        (i, obstacle_id(k), False),
                        lambda t, i=i, c=(cx, cy, cr): np.hypot(*(pos(i, t) - c[:2]).T) - c[2] - R,
                    )
                )
                k += 1
            for poly in world_args["polygons"]:
                v = np.asarray(poly, float)
                fns.append(
                    ((i, obstacle_id(k), False), lambda t, i=i, v=v: ref_polygon_distance(pos(i, t), v) - R)
                )
                k += 1
            for j in range(n):
                if j == i or (active[j] and j < i):
                    continue
                fns.append(
                    (
                        (i, j, bool(active[j])),
                        lambda t, i=i, j=j: np.linalg.norm(pos(i, t) - pos(j, t), axis=1) - 2 * R,
                    )
                )
        return fns

    while active.any():
        found = []
        ts = np.linspace(T, 1.0, max(2, int(substeps * (1.0 - T)) + 1))
        for key, fn in gap_fns():
            g = fn(ts)
            if g[0] < SKIN:
                # In contact: it counts only if the gap shrinks right away.
                if fn(np.array([T + 1e-7]))[0] < g[0]:
                    found.append((T, key))
                continue
            below = np.flatnonzero(g < SKIN / 2)
            if below.size == 0:
                continue
            lo, hi = ts[below[0] - 1], ts[below[0]]
            for _ in range(60):
                mid = 0.5 * (lo + hi)
                if fn(np.array([mid]))[0] < SKIN / 2:
                    hi = mid
                else:
                    lo = mid
            found.append((hi, key))
        if not found:
            break
        # Everything that happens at the earliest instant happens together.
        T = min(te for te, _ in found)
        for te, (i, other, other_moving) in found:
            if te != T:
                continue
            seen = {(min(a, b), max(a, b)) if b >= 0 else (a, b) for a, b in contacts}
            if ((min(i, other), max(i, other)) if other >= 0 else (i, other)) not in seen:
                contacts[(i, other)] = te
            for k in (i, other) if other_moving else (i,):
                active[k] = False
                halted_at[k] = te
                frac[k] = te
    return frac, contacts


# ---------------------------------------------------------------------------------------------------
# Strategies
# ---------------------------------------------------------------------------------------------------


@st.composite
def scenes(draw, max_n: int = 8):
    """A random world plus one step.

    Positions may sit on the edge or overlap; about half the movers aim at another robot or an obstacle
    (with a jitter that makes near-grazing passes common), the rest drive along random headings.
    """
    w = draw(st.floats(3.0, 10.0))
    h = draw(st.floats(3.0, 10.0))
    R = draw(st.sampled_from([0.2, 0.3, 0.5]))
    n = draw(st.integers(2, max_n))
    coord = st.floats(0.0, 1.0)
    P = np.array([[draw(coord) * w, draw(coord) * h] for _ in range(n)])
    circles = [
        (draw(coord) * w, draw(coord) * h, draw(st.floats(0.05, 2.0))) for _ in range(draw(st.integers(0, 2)))
    ]
    polygons = []
    for _ in range(draw(st.integers(0, 1))):
        k = draw(st.integers(3, 6))
        cx, cy = draw(coord) * w, draw(coord) * h
        rad, rot = draw(st.floats(0.2, 2.0)), draw(st.floats(0, 6.3))
        ang = rot + 2 * math.pi * np.arange(k) / k
        polygons.append([(cx + rad * math.cos(a), cy + rad * math.sin(a)) for a in ang])
    targets = [
        *P.tolist(),
        *([c[0], c[1]] for c in circles),
        *(np.mean(p, axis=0).tolist() for p in polygons),
    ]
    D = np.zeros((n, 2))
    for i in range(n):
        if not draw(st.booleans()):
            continue
        aim = draw(st.integers(-1, len(targets) - 1))
        if aim >= 0 and aim != i:
            to = np.subtract(targets[aim], P[i])
            heading = math.atan2(to[1], to[0]) + draw(st.floats(-0.6, 0.6))
        else:
            heading = draw(st.floats(0.0, 2 * math.pi))
        u = draw(st.floats(0.0, 3.5))
        D[i] = u * math.cos(heading), u * math.sin(heading)
    args = {"arena_size": (w, h), "robot_radius": R, "obstacles": circles, "polygons": polygons}
    return args, P, D


def random_polygon_world(seed: int) -> dict:
    rng = np.random.default_rng(seed)
    ang = np.sort(rng.uniform(0, 2 * np.pi, 5))
    c = rng.uniform(2, 8, 2)
    return {
        "arena_size": (10.0, 10.0),
        "robot_radius": 0.3,
        "obstacles": [(*rng.uniform(2, 8, 2), rng.uniform(0.3, 1.5))],
        "polygons": [[(c[0] + np.cos(a), c[1] + np.sin(a)) for a in ang]],
    }


def valid_start(world: CollisionWorld, n: int, rng: np.random.Generator) -> np.ndarray:
    w, h = world.arena_size
    pts: list[np.ndarray] = []
    while len(pts) < n:
        p = rng.uniform((0, 0), (w, h))
        if world.point_clearance(p[None])[0] < 1e-3:
            continue
        if pts and np.min(np.linalg.norm(np.array(pts) - p, axis=1)) < 2 * world.robot_radius + 1e-3:
            continue
        pts.append(p)
    return np.array(pts)


def random_step(rng: np.random.Generator, P: np.ndarray, u_max: float = 3.5) -> np.ndarray:
    """A random group drives random distances; half of it heads for another robot (+- 0.5 rad)."""
    n = len(P)
    members = rng.random(n) < rng.uniform(0.2, 0.8)
    u = rng.uniform(0, u_max, n)
    th = rng.uniform(0, 2 * np.pi, n)
    to = P[rng.integers(0, n, n)] - P
    aimed = (rng.random(n) < 0.5) & np.any(to != 0.0, axis=1)
    th = np.where(aimed, np.arctan2(to[:, 1], to[:, 0]) + rng.uniform(-0.5, 0.5, n), th)
    return (members * u)[:, None] * np.c_[np.cos(th), np.sin(th)]


def keys(contacts) -> set[tuple[int, int]]:
    return {(c.robot, c.other) for c in contacts}


def assert_stop_invariants(world: CollisionWorld, res: SweepResult, P: np.ndarray, D: np.ndarray) -> None:
    X = res.positions
    w, h = world.arena_size
    assert np.all(X >= 0.0) and np.all(X[:, 0] <= w) and np.all(X[:, 1] <= h)
    assert np.all(world.point_clearance(X) >= -1e-12)
    if len(X) > 1:
        d = np.linalg.norm(X[:, None] - X[None], axis=2) + np.diag(np.full(len(X), np.inf))
        assert d.min() >= 2 * world.robot_radius - 1e-12
    assert np.all((res.fraction >= 0.0) & (res.fraction <= 1.0))
    np.testing.assert_array_equal(
        X, np.where(res.fraction[:, None] < 1.0, P + res.fraction[:, None] * D, P + D)
    )


# ---------------------------------------------------------------------------------------------------
# "pass" mode against the sampled reference
# ---------------------------------------------------------------------------------------------------


@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes())
@pytest.mark.slow
def test_pass_events_match_bruteforce(scene) -> None:
    args, P, D = scene
    world = CollisionWorld(**args)
    res = world.sweep(P, D, "pass")
    np.testing.assert_array_equal(res.positions, P + D)
    np.testing.assert_array_equal(res.fraction, np.ones(len(P)))
    assert list(res.contacts) == sorted(res.contacts)
    assert len(keys(res.contacts)) == res.n_collisions  # at most one per pair
    got = {(c.robot, c.other): c.time for c in res.contacts}

    strict, _ = ref_events(args, P, D, 2000)
    for key, (t0, t1) in strict.items():
        assert key in got, f"missed {key}"
        assert t0 - TOL <= got[key] <= t1 + TOL
    _, loose = ref_events(args, P, D, 8000)
    assert set(got) <= loose, f"spurious {set(got) - loose}"

    # The numpy narrow phase of large swarms must agree bit for bit.
    with mock.patch.object(geometry, "_SMALL_N", 0):
        big = world.sweep(P, D, "pass")
    assert big.contacts == res.contacts


@pytest.mark.parametrize("seed", range(3))
def test_pass_large_swarm_matches_small_path(seed: int) -> None:
    rng = np.random.default_rng(seed)
    world = CollisionWorld(
        (30.0, 30.0), 0.4, [(10.0, 10.0, 2.0), (20.0, 22.0, 1.0)], [[(25, 5), (28, 5), (26, 8)]]
    )
    for _ in range(50):
        P = rng.uniform(-0.5, 30.5, (60, 2))
        D = random_step(rng, P, 6.0)
        with mock.patch.object(geometry, "_SMALL_N", 10**6):
            small = world.sweep(P, D, "pass")
        big = world.sweep(P, D, "pass")
        assert big.contacts == small.contacts
        for mode in ("stop", "terminate"):
            with mock.patch.object(geometry, "_SMALL_N", 10**6):
                small = world.sweep(P, D, mode)
            big = world.sweep(P, D, mode)
            assert big.contacts == small.contacts
            np.testing.assert_array_equal(big.positions, small.positions)


# ---------------------------------------------------------------------------------------------------
# Tunnelling, touching, in-contact rules
# ---------------------------------------------------------------------------------------------------


@pytest.mark.parametrize("mode", ["pass", "stop", "terminate"])
def test_long_step_does_not_tunnel(mode: str) -> None:
    world = CollisionWorld((10.0, 10.0), 0.3, [(2.75, 8.0, 0.05)])
    P = np.array([[1.0, 5.0], [2.75, 5.0], [1.0, 8.0], [0.5, 2.0]])
    D = np.array([[3.5, 0.0], [0.0, 0.0], [3.5, 0.0], [-3.5, 0.0]])
    res = world.sweep(P, D, mode)
    assert keys(res.contacts) == {(0, 1), (2, obstacle_id(0)), (3, WALL)}
    kinds = {c.robot: c.kind for c in res.contacts}
    assert kinds == {0: "robot", 2: "obstacle", 3: "wall"}
    by_robot = {c.robot: c.time for c in res.contacts}
    if mode == "pass":
        assert by_robot[0] == pytest.approx((1.75 - 0.6) / 3.5, abs=1e-12)
        assert by_robot[2] == pytest.approx((1.75 - 0.35) / 3.5, abs=1e-12)
        assert by_robot[3] == pytest.approx(0.5 / 3.5, abs=1e-12)
    else:
        np.testing.assert_allclose(res.positions[0], [2.75 - 0.6 - SKIN / 2, 5.0], atol=1e-12)
        np.testing.assert_allclose(res.positions[2], [2.75 - 0.35 - SKIN / 2, 8.0], atol=1e-12)
        np.testing.assert_allclose(res.positions[3], [SKIN / 2, 2.0], atol=1e-12)
        assert_stop_invariants(world, res, P, D)


def test_touching_is_not_overlap() -> None:
    world = CollisionWorld((5.0, 5.0), 0.25)
    P = np.array([[0.0, 1.0], [1.0, 1.0], [1.5, 1.0], [5.0, 5.0]])
    assert world.overlaps(P) == ()
    np.testing.assert_array_equal(world.clearance(P), [0.0, 0.0, 0.0, 0.0])
    np.testing.assert_array_equal(world.point_clearance(P), [0.0, 1.0, 1.0, 0.0])
    for mode in ("pass", "stop"):
        # Along the wall, apart from the neighbour, and parallel to it: all free.
        D = np.array([[0.0, 2.0], [-0.5, 0.0], [0.0, 1.0], [0.0, -1.0]])
        res = world.sweep(P, D, mode)
        assert res.contacts == ()
        np.testing.assert_array_equal(res.positions, P + D)
    # Into the wall / into the touching neighbour: a contact at t = 0.
    D = np.array([[-1.0, 0.0], [0.5, 0.0], [0.0, 0.0], [1.0, 0.0]])
    res = world.sweep(P, D, "pass")
    assert set((c.time, c.robot, c.other) for c in res.contacts) == {
        (0.0, 0, WALL),
        (0.0, 1, 2),
        (0.0, 3, WALL),
    }
    res = world.sweep(P, D, "stop")
    np.testing.assert_array_equal(res.fraction, [0.0, 0.0, 1.0, 0.0])
    np.testing.assert_array_equal(res.positions, P)


def test_touching_obstacles_is_not_overlap() -> None:
    world = CollisionWorld((8.0, 8.0), 0.25, [(3.0, 3.0, 0.5)], [[(5, 4), (6, 4), (6, 5), (5, 5)]])
    P = np.array([[3.0, 2.25], [4.75, 4.5], [6.0, 3.75]])  # below the circle, left of and below the square
    assert world.overlaps(P) == ()
    np.testing.assert_array_equal(world.point_clearance(P), [0.0, 0.0, 0.0])
    into = np.array([[0.1, 1.0], [1.0, 0.3], [-0.2, 1.0]])
    along = np.array([[1.0, 0.0], [0.0, -1.0], [1.0, 0.0]])  # tangent, along the edge, around the corner
    for i, k in enumerate([0, 1, 1]):
        p = P[i : i + 1]
        assert world.sweep(p, into[i : i + 1], "pass").contacts == (Contact(0.0, 0, obstacle_id(k)),)
        res = world.sweep(p, into[i : i + 1], "stop")
        assert res.contacts == (Contact(0.0, 0, obstacle_id(k)),) and res.fraction[0] == 0.0
        for mode in ("pass", "stop"):
            assert world.sweep(p, along[i : i + 1], mode).contacts == ()


def test_overlapping_start_is_not_a_new_contact_in_pass_mode() -> None:
    world = CollisionWorld((5.0, 5.0), 0.5, [(3.0, 3.0, 0.5)])
    P = np.array([[1.0, 1.0], [1.5, 1.0], [3.0, 2.2], [-0.1, 4.0]])
    D = np.array([[0.3, 0.0], [0.0, 0.0], [0.0, 0.3], [-0.5, 0.0]])
    assert keys(world.overlaps(P)) == {(0, 1), (2, obstacle_id(0)), (3, WALL)}
    assert world.sweep(P, D, "pass").contacts == ()


def test_in_contact_after_stop() -> None:
    world = CollisionWorld((10.0, 10.0), 0.3, [(5.0, 8.0, 1.0)], [[(7, 1), (9, 1), (9, 3), (7, 3)]])
    P = np.array([[2.0, 5.0], [4.0, 5.0], [5.0, 5.0], [6.0, 2.0], [9.0, 9.0]])
    D = np.array([[3.0, 0.0], [0.0, 0.0], [0.0, 3.0], [3.0, 0.0], [0.0, 3.0]])
    first = world.sweep(P, D, "stop")
    assert keys(first.contacts) == {(0, 1), (2, obstacle_id(0)), (3, obstacle_id(1)), (4, WALL)}
    assert np.all(first.fraction[[0, 2, 3, 4]] < 1.0)
    gaps = world.clearance(first.positions)
    assert np.all((gaps >= SKIN / 2 - 1e-12) & (gaps < SKIN))
    Q = first.positions
    # Driving further in: contact at t = 0 and no motion, even obliquely.
    again = world.sweep(Q, np.array([[1.0, 0.5], [0.0, 0.0], [0.5, 1.0], [1.0, -0.2], [0.3, 0.1]]), "stop")
    assert keys(again.contacts) == keys(first.contacts)
    assert all(c.time == 0.0 for c in again.contacts)
    np.testing.assert_array_equal(again.fraction, np.ones(5) - [1, 0, 1, 1, 1])
    np.testing.assert_array_equal(again.positions, Q)
    # Driving away, or along, is free.
    away = np.array([[-1.0, 0.3], [0.0, 0.0], [0.4, -1.0], [-1.0, 0.0], [-2.0, 0.0]])
    free = world.sweep(Q, away, "stop")
    assert free.contacts == ()
    np.testing.assert_array_equal(free.positions, Q + away)
    along = np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0], [-2.0, 0.0]])
    assert world.sweep(Q, along, "stop").contacts == ()


# ---------------------------------------------------------------------------------------------------
# "stop" mode: chain reactions and invariants
# ---------------------------------------------------------------------------------------------------


def test_chain_reaction_mover_hits_halted_mover() -> None:
    R = 0.3
    world = CollisionWorld((10.0, 10.0), R)
    # B hits the wall at t = 2/3; A, same velocity 1.5 behind, then closes the gap to the halted B.
    P = np.array([[6.5, 5.0], [8.0, 5.0]])
    D = np.array([[3.0, 0.0], [3.0, 0.0]])
    res = world.sweep(P, D, "stop")
    b_x = 10.0 - SKIN / 2
    a_x = b_x - 2 * R - SKIN / 2
    np.testing.assert_allclose(res.positions, [[a_x, 5.0], [b_x, 5.0]], atol=1e-12)
    assert [(c.robot, c.other) for c in res.contacts] == [(1, WALL), (0, 1)]
    assert res.contacts[0].time == pytest.approx((2.0 - SKIN / 2) / 3.0, abs=1e-12)
    assert res.contacts[1].time == pytest.approx((a_x - 6.5) / 3.0, abs=1e-12)
    assert_stop_invariants(world, res, P, D)
    # In "pass" mode the robots never close in; only B leaves the arena.
    assert keys(world.sweep(P, D, "pass").contacts) == {(1, WALL)}


def test_head_on_both_halt_and_cascade() -> None:
    R = 0.25
    world = CollisionWorld((20.0, 20.0), R, [(10.0, 15.0, 1.0)])
    # 0 and 1 meet head-on at x = 4 (t ~ 0.875); 2, chasing 1 from behind but never catching it while it
    # moves, then runs into the halted 1; 3 drives freely nearby.
    P = np.array([[2.0, 5.0], [6.0, 5.0], [8.0, 5.0], [1.0, 3.0]])
    D = np.array([[2.0, 0.0], [-2.0, 0.0], [-3.5, 0.0], [0.0, 3.0]])
    res = world.sweep(P, D, "stop")
    x0 = 4.0 - R - SKIN / 4
    x1 = 4.0 + R + SKIN / 4
    np.testing.assert_allclose(res.positions[:2], [[x0, 5.0], [x1, 5.0]], atol=1e-12)
    np.testing.assert_allclose(res.fraction[:2], (x0 - 2.0) / 2.0, atol=1e-12)
    x2 = x1 + 2 * R + SKIN / 2
    np.testing.assert_allclose(res.positions[2], [x2, 5.0], atol=1e-12)
    assert [(c.robot, c.other) for c in res.contacts] == [(0, 1), (2, 1)]
    assert res.contacts[0].time == pytest.approx(0.875, abs=1e-6)
    assert res.contacts[1].time == pytest.approx((8.0 - x2) / 3.5, abs=1e-12)
    assert res.fraction[3] == 1.0
    assert_stop_invariants(world, res, P, D)
    # Without the head-on stop, 2 would not reach 1 within the step.
    assert keys(world.sweep(P, D, "pass").contacts) == {(0, 1)}


def test_simultaneous_contacts_are_all_reported() -> None:
    world = CollisionWorld((10.0, 10.0), 0.5)
    # Robot 0 rests on the wall x = 0, touching robot 1 above it.
    P = np.array([[0.0, 5.0], [0.0, 6.0]])
    res = world.sweep(P, np.array([[0.0, 1.0], [0.0, 0.0]]), "stop")
    assert keys(res.contacts) == {(0, 1)}
    res = world.sweep(P, np.array([[-1.0, -1.0], [0.0, 0.0]]), "stop")
    assert keys(res.contacts) == {(0, WALL)}
    # Into the corner between both: two contacts at the same instant.
    res = world.sweep(P, np.array([[-1.0, 1.0], [0.0, 0.0]]), "stop")
    assert keys(res.contacts) == {(0, WALL), (0, 1)}
    assert all(c.time == 0.0 for c in res.contacts)
    np.testing.assert_array_equal(res.positions, P)
    # Both into the wall while closing in on each other: three contacts at once.
    res = world.sweep(P, np.array([[-1.0, 0.0], [-1.0, -0.5]]), "stop")
    assert [(c.time, c.robot, c.other) for c in res.contacts] == [(0.0, 0, WALL), (0.0, 0, 1), (0.0, 1, WALL)]
    # Robot 1 following robot 0 (same velocity) hits it only once 0 has halted on the wall.
    P = np.array([[2.0, 5.0], [3.0, 5.0]])
    res = world.sweep(P, np.array([[-3.0, 0.0], [-3.0, 0.0]]), "stop")
    assert [(c.robot, c.other) for c in res.contacts] == [(0, WALL), (1, 0)]
    assert res.contacts[0].time == res.contacts[1].time


@pytest.mark.parametrize("seed", range(4))
def test_stop_random_steps_never_overlap(seed: int) -> None:
    rng = np.random.default_rng(seed)
    args = random_polygon_world(seed)
    world = CollisionWorld(**args)
    n = 10
    P = valid_start(world, n, rng)
    total = 0
    for _ in range(750):
        D = random_step(rng, P)
        res = world.sweep(P, D, "stop")
        assert_stop_invariants(world, res, P, D)
        halted = {c.robot for c in res.contacts} | {c.other for c in res.contacts if c.other >= 0}
        moving = np.any(D != 0.0, axis=1)
        assert set(np.flatnonzero(res.fraction < 1.0)) <= halted
        assert all(moving[k] for k in np.flatnonzero(res.fraction < 1.0))
        total += res.n_collisions
        P = res.positions
    assert total > 100  # the walk is dense enough to exercise halts and in-contact starts


def test_stop_large_swarm_never_overlaps() -> None:
    rng = np.random.default_rng(7)
    world = CollisionWorld(
        (25.0, 25.0), 0.3, [(8.0, 8.0, 2.0), (17.0, 15.0, 1.0)], [[(3, 20), (6, 20), (5, 23)]]
    )
    P = valid_start(world, 100, rng)
    for _ in range(200):
        D = random_step(rng, P)
        res = world.sweep(P, D, "stop")
        assert_stop_invariants(world, res, P, D)
        P = res.positions


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(0, 2**32 - 1), st.integers(3, 9), st.integers(1, 4))
@pytest.mark.slow
def test_stop_matches_event_driven_reference(seed: int, n: int, steps: int) -> None:
    """Continuous random scenes (so tangencies and exact ties have probability ~0), a few chained steps."""
    rng = np.random.default_rng(seed)
    args = {
        "arena_size": (6.0, 6.0),
        "robot_radius": 0.3,
        "obstacles": [(3.0, 3.0, 0.5)],
        "polygons": [[(4.5, 0.5), (5.5, 0.8), (5.0, 1.6)]],
    }
    world = CollisionWorld(**args)
    P = valid_start(world, n, rng)
    for _ in range(steps):
        D = random_step(rng, P)
        res = world.sweep(P, D, "stop")
        times = sorted(c.time for c in res.contacts)
        # The order of distinct but nearly equal event times is ill-posed in floating point.
        assume(all(b == a or b - a > 1e-9 for a, b in itertools.pairwise(times)))
        # Nor has a robot that starts a step touching two others (a tie at t = 0 after a "stop"): the
        # sweep reports both contacts, the event-driven reference only the one it pops first
        # (seed=77166, n=6, steps=4; the same on the code before the compiled single env).
        assume(max(collections.Counter((c.robot, c.time) for c in res.contacts).values(), default=1) == 1)
        frac, contacts = ref_stop(args, P, D)
        assert keys(res.contacts) == set(contacts)
        for c in res.contacts:
            assert c.time == pytest.approx(contacts[(c.robot, c.other)], abs=1e-7)
        np.testing.assert_allclose(res.fraction, frac, atol=1e-7)
        assert_stop_invariants(world, res, P, D)
        P = res.positions


# ---------------------------------------------------------------------------------------------------
# pymunk behaviour the implementation relies on
# ---------------------------------------------------------------------------------------------------


def test_pymunk_segment_query_quirk_starting_inside() -> None:
    """pymunk answers alpha = 0 for a disc that starts within the radius, even when moving away."""
    world = CollisionWorld((10.0, 10.0), 0.25, [(5.0, 5.0, 1.0)])
    shape = world.obstacle_shapes[0]
    hit = shape.segment_query((3.8, 5.0), (0.0, 5.0), 0.25)
    assert hit is not None and hit.alpha == 0.0
    # ...which sweep must not report: leaving an overlapping or touching start is no contact.
    P = np.array([[3.8, 5.0], [3.75, 5.0], [3.75, 6.5]])
    for mode in ("pass", "stop"):
        for i in range(3):
            assert world.sweep(P[i : i + 1], np.array([[-2.0, 0.0]]), mode).contacts == ()
    # Shape.segment_query reports a motion ending exactly in touch (alpha = 1); Space's query does not.
    assert shape.segment_query((1.0, 5.0), (3.75, 5.0), 0.25).alpha == 1.0
    assert world.space.segment_query_first((1.0, 5.0), (3.75, 5.0), 0.25, pymunk.ShapeFilter()) is None
    assert world.sweep(np.array([[1.0, 5.0]]), np.array([[2.75, 0.0]]), "pass").contacts == ()


def test_walls_agree_with_pymunk_segments() -> None:
    rng = np.random.default_rng(3)
    world = CollisionWorld((8.0, 5.0), 0.4)
    for _ in range(300):
        p = rng.uniform((0, 0), (8.0, 5.0))
        th = rng.uniform(0, 2 * np.pi)
        d = 12.0 * np.array([np.cos(th), np.sin(th)])
        res = world.sweep(p[None], d[None], "pass")
        hits = [s.segment_query(tuple(p), tuple(p + d), 0.4) for s in world.wall_shapes]
        alpha = min(h.alpha for h in hits if h is not None)
        assert res.contacts[0].time == pytest.approx(alpha, abs=1e-12)


def test_polygon_distance_agrees_with_pymunk() -> None:
    rng = np.random.default_rng(4)
    world = CollisionWorld((10.0, 10.0), 0.3, polygons=[[(2, 2), (6, 3), (5, 7), (1, 5)]])
    X = rng.uniform(-1, 11, (200, 2))
    shape = world.obstacle_shapes[0]
    gaps = np.array([shape.point_query(tuple(x)).distance - 0.3 for x in X])
    walls = np.minimum.reduce([X[:, 0], 10 - X[:, 0], X[:, 1], 10 - X[:, 1]])
    np.testing.assert_allclose(world.point_clearance(X), np.minimum(gaps, walls), atol=1e-12)


# ---------------------------------------------------------------------------------------------------
# Static queries, pickling, validation
# ---------------------------------------------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(scenes(max_n=12))
def test_static_queries_match_reference(scene) -> None:
    args, P, _ = scene
    world = CollisionWorld(**args)
    R = args["robot_radius"]
    gaps = ref_gaps(args, P, np.ones_like(P), np.zeros(1))  # every robot "moves" so all keys exist
    n = len(P)
    expect_clear = np.full(n, np.inf)
    expect_point = np.full(n, np.inf)
    for (i, other), g in gaps.items():
        expect_clear[i] = min(expect_clear[i], g[0])
        if other < 0:
            expect_point[i] = min(expect_point[i], g[0])
    for i in range(n):
        for j in range(i):
            expect_clear[i] = min(expect_clear[i], np.linalg.norm(P[i] - P[j]) - 2 * R)
    np.testing.assert_allclose(world.clearance(P), expect_clear, atol=1e-12)
    np.testing.assert_allclose(world.point_clearance(P), expect_point, atol=1e-12)
    clear_of = {(i, o) for (i, o), g in gaps.items() if g[0] > 1e-9}
    over = {(i, o) for (i, o), g in gaps.items() if g[0] < -1e-9}
    for i, j in zip(*np.triu_indices(n, 1), strict=True):
        (over if np.linalg.norm(P[i] - P[j]) < 2 * R - 1e-9 else clear_of).add((int(i), int(j)))
    found = keys(world.overlaps(P))
    assert over <= found and not (found & clear_of)
    assert all(c.time == 0.0 for c in world.overlaps(P))


@pytest.mark.parametrize("n", [40, 300])
def test_static_queries_large_swarm(n: int) -> None:
    """The k-d tree path of big swarms agrees with all-pairs brute force."""
    rng = np.random.default_rng(n)
    world = CollisionWorld((20.0, 20.0), 0.3, [(5.0, 5.0, 1.0)])
    P = rng.uniform(-0.2, 20.2, (n, 2))
    d = np.linalg.norm(P[:, None] - P[None], axis=2) + np.diag(np.full(n, np.inf))
    expect = np.minimum(world.point_clearance(P), d.min(axis=1) - 0.6)
    np.testing.assert_allclose(world.clearance(P), expect, atol=1e-12)
    pairs = {(c.robot, c.other) for c in world.overlaps(P) if c.kind == "robot"}
    assert pairs == {(int(i), int(j)) for i, j in zip(*np.nonzero(np.triu(d < 0.6, 1)), strict=True)}
    assert list(world.overlaps(P)) == sorted(world.overlaps(P), key=lambda c: (c.robot, c.other))


def test_pickle_round_trip_gives_identical_sweeps() -> None:
    args = random_polygon_world(11)
    world = CollisionWorld(**args)
    clone = pickle.loads(pickle.dumps(world))
    assert repr(clone) == repr(world)
    rng = np.random.default_rng(11)
    P = valid_start(world, 10, rng)
    for _ in range(100):
        D = random_step(rng, P)
        for mode in ("stop", "pass"):
            a, b = world.sweep(P, D, mode), clone.sweep(P, D, mode)
            np.testing.assert_array_equal(a.positions, b.positions)
            np.testing.assert_array_equal(a.fraction, b.fraction)
            assert a.contacts == b.contacts
        P = a.positions
    assert world.sweep(P, D).contacts == world.sweep(P, D).contacts  # deterministic
    assert repr(copy.deepcopy(world)) == repr(world)


def test_geometry_does_not_import_gymnasium() -> None:
    tree = ast.parse(Path(geometry.__file__).read_text())
    names = [a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names]
    names += [node.module or "" for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)]
    assert not [m for m in names if m.split(".")[0] == "gymnasium"]


def test_contact_kinds_and_ids() -> None:
    assert Contact(0.5, 1, 3).kind == "robot"
    assert Contact(0.5, 1, WALL).kind == "wall"
    assert Contact(0.5, 1, obstacle_id(2)).kind == "obstacle"
    assert Contact(0.5, 1, obstacle_id(2)).obstacle == 2
    assert Contact(0.5, 1, 3).obstacle is None
    world = CollisionWorld((10, 10), 0.3, [(2.0, 2.0, 0.5)], [[(6, 6), (7, 6), (7, 7)]])
    assert world.n_obstacles == 2 and len(world.space.shapes) == 6
    res = world.sweep(np.array([[2.0, 0.5], [6.8, 4.0]]), np.array([[0.0, 3.0], [0.0, 3.0]]), "pass")
    assert keys(res.contacts) == {(0, obstacle_id(0)), (1, obstacle_id(1))}
    assert res.n_collisions == 2


def test_validation() -> None:
    with pytest.raises(ValueError):
        CollisionWorld((0.0, 5.0), 0.3)
    with pytest.raises(ValueError):
        CollisionWorld((5.0, 5.0), -1.0)
    with pytest.raises(ValueError):
        CollisionWorld((5.0, 5.0), 0.3, [(1.0, 1.0, 0.0)])
    with pytest.raises(ValueError, match="convex"):
        CollisionWorld((5.0, 5.0), 0.3, polygons=[[(0, 0), (2, 0), (1, 0.2), (2, 2), (0, 2)]])
    with pytest.raises(ValueError):
        CollisionWorld((5.0, 5.0), 0.3, polygons=[[(0, 0), (1, 1), (2, 2)]])
    world = CollisionWorld((5.0, 5.0), 0.3)
    with pytest.raises(ValueError):
        world.sweep(np.zeros((3, 2)), np.zeros((2, 2)))
    with pytest.raises(ValueError):
        world.sweep(np.zeros((3, 2)), np.zeros((3, 2)), "bounce")  # type: ignore[arg-type]
    with pytest.raises(ValueError):
        world.clearance(np.zeros(3))
    empty = world.sweep(np.zeros((0, 2)), np.zeros((0, 2)))
    assert empty.positions.shape == (0, 2) and empty.contacts == ()
    # Clockwise polygons are fine too.
    CollisionWorld((5.0, 5.0), 0.3, polygons=[[(0, 0), (0, 2), (2, 2), (2, 0)]])


def test_public_gap_queries_agree_with_clearance_and_brute_force() -> None:
    rng = np.random.default_rng(7)
    world = CollisionWorld(
        (12.0, 9.0), 0.3, obstacles=[(4.0, 4.0, 1.0), (9.0, 2.0, 0.5)], polygons=[[(7, 6), (9, 6), (8, 8)]]
    )
    X = rng.uniform(-0.5, 12.5, (9, 2))
    robots, obstacles, walls = world.robot_gaps(X), world.obstacle_gaps(X), world.wall_gaps(X)
    assert robots.shape == (9,) and obstacles.shape == (9, 3) and walls.shape == (9,)
    d = np.linalg.norm(X[:, None] - X[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    np.testing.assert_allclose(robots, d.min(axis=1) - 0.6, atol=1e-12)
    np.testing.assert_allclose(obstacles[:, 0], np.linalg.norm(X - (4.0, 4.0), axis=1) - 1.3, atol=1e-12)
    np.testing.assert_allclose(walls, np.minimum.reduce([X[:, 0], 12.0 - X[:, 0], X[:, 1], 9.0 - X[:, 1]]))
    inside = np.array([[8.0, 6.5]])
    assert world.obstacle_gaps(inside)[0, 2] < -0.3  # signed: negative inside the polygon
    np.testing.assert_array_equal(
        world.clearance(X), np.minimum(np.minimum(walls, obstacles.min(axis=1)), robots)
    )
    assert world.robot_gaps(X[:1]).tolist() == [np.inf]
