"""Independent replay checker: re-simulate an episode's actions and look for collisions by sub-stepping.

This module owns the project's independent check of planned episodes.  It lives in
:mod:`stressbot_gym.verification`, apart from the simulator, and imports nothing from
:mod:`stressbot_gym.sim`, :mod:`stressbot_gym.planning` or :mod:`stressbot_gym.envs` (a test
enforces it); ``stressbot_gym.agents.recording`` re-exports :func:`replay`.

The planners in :mod:`stressbot_gym.agents` predict collisions with the environment's own swept geometry
(:meth:`stressbot_gym.sim.geometry.CollisionWorld.sweep`).  Trusting that prediction to certify
the planners would be circular, so this module re-derives everything from first principles with
numpy only: it does not import the simulator's dynamics or geometry, only reads the scenario's
numbers (arena, footprint radius, obstacles, groups, turning radii, goal tolerance).

What it does
------------
1. Re-simulates eq. (2) of the paper: the active group's members drive ``u`` along their
   headings, every other robot turns in place by ``u / r_j`` (headings kept in ``[0, 2 pi)``).
2. Sub-steps every move finely: each step is sampled at ``S + 1`` equally spaced times, with ``S``
   chosen so that no robot moves more than ``max_substep`` between two samples.
3. At every sample it computes the exact surface gap of every robot pair (``|p_i - p_j| - 2R``),
   of every robot to every circular / convex polygonal obstacle and to the walls (the walls stand
   one footprint radius outside ``[0, w] x [0, h]``, so the wall gap is the pivot's distance to the
   rectangle's edge).  A negative gap is an overlap, i.e. a collision.  Touching is not a collision.
4. Certifies the motion *between* samples: every gap is 1-Lipschitz in the robots' positions, so
   over a sub-interval whose endpoint gaps are ``g0, g1`` and whose relative displacement is ``v``,
   the gap stays ``>= (g0 + g1 - v) / 2`` (the wall gap is concave along a straight move, so there
   its samples are exact).  Intervals where this bound is negative but no sample overlaps are
   refined (split 16-fold, recursively) until they are certified, an overlap is found, or the
   interval's relative displacement drops below ``1e-12`` (which counts as touching).

So ``collision_free`` is a proof for the continuous motion (up to float rounding), not just a sampled
test, and ``success`` is the environment's own goal test (every robot within ``goal_tolerance``).

Typical use, with :func:`stressbot_gym.agents.recording.record_episode` running a policy and keeping its
actions::

    rec = record_episode(env, policy, seed=3)
    res = replay(env.unwrapped.scenario, rec.starts, rec.headings, rec.goals, rec.actions)
    assert res.collision_free and res.success
"""

from __future__ import annotations

import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np

from stressbot_gym.types import FloatArray

__all__ = ["ReplayCollision", "ReplayResult", "replay"]

_TWO_PI = 2.0 * math.pi
# Below this relative displacement an interval's unresolved gap is treated as touching.
_MIN_REFINE = 1e-12
_REFINE_SPLIT = 16
# Sub-intervals evaluated per refined interval before it is given up as touching.
_REFINE_BUDGET = 4096


@dataclass(frozen=True)
class ReplayCollision:
    """One overlap found by the replay (one per step and pair, at the first overlapping sample).

    Attributes:
        step: index of the action (0-based) during which the overlap happened; ``-1`` for an
            overlap already present in the starting configuration.
        time: fraction of that step, in ``[0, 1]``, of the first overlapping sample.
        robot: the robot's index.
        kind: ``"robot"``, ``"obstacle"`` or ``"wall"``.
        other: the other robot's index, the obstacle index (circles first, then polygons), or -1.
        depth: penetration depth at that sample (``-gap > 0``) [length units].
    """

    step: int
    time: float
    robot: int
    kind: Literal["robot", "obstacle", "wall"]
    other: int
    depth: float


@dataclass(frozen=True, eq=False)
class ReplayResult:
    """Outcome of :func:`replay`.

    Attributes:
        positions: ``(k + 1, n, 2)`` replayed pivot positions after each action (row 0: the start).
        headings: ``(k + 1, n)`` replayed headings [rad].
        collisions: every overlap found, in step order.
        min_gap: smallest sampled surface gap over the whole episode (robot pairs, obstacles, walls).
        travel: total distance driven by all robots [length units].
        distances: ``(n,)`` final robot-goal distances.
        success: every robot ends within the scenario's ``goal_tolerance`` of its goal.
        n_refined: sub-intervals that needed refinement to be certified.
        n_unresolved: refined sub-intervals given up as touching after the evaluation budget (a
            footprint sliding along a polygon edge at exactly zero gap); 0 in practice.
        check_time: wall time of the check [s].
    """

    positions: FloatArray
    headings: FloatArray
    collisions: tuple[ReplayCollision, ...]
    min_gap: float
    travel: float
    distances: FloatArray
    success: bool
    n_refined: int
    n_unresolved: int
    check_time: float

    @property
    def collision_free(self) -> bool:
        """No overlap anywhere along the continuous motion."""
        return not self.collisions

    @property
    def ok(self) -> bool:
        """Collision-free and at the goals."""
        return self.collision_free and self.success

    @property
    def n_steps(self) -> int:
        """Number of actions replayed."""
        return self.positions.shape[0] - 1


def replay(
    scenario: Any,
    starts: FloatArray,
    headings: FloatArray,
    goals: FloatArray,
    actions: Sequence[tuple[int, Any]],
    *,
    max_substep: float = 0.01,
    block: int = 64,
) -> ReplayResult:
    """Re-simulate ``actions`` from ``(starts, headings)`` and check every move for overlaps.

    Args:
        scenario: the environment's ``env.unwrapped.scenario`` (only its numbers are read:
            ``groups``, ``turning_radius``, ``arena_size``, ``robot_radius``, ``obstacles``,
            ``polygons``, ``goal_tolerance``, ``u_max``).
        starts: ``(n, 2)`` start positions.
        headings: ``(n,)`` start headings [rad].
        goals: ``(n, 2)`` goals.
        actions: the ``(group, u)`` actions, in order.
        max_substep: longest distance any robot moves between two samples [length units].
        block: steps checked per vectorised batch (memory vs. speed; results do not depend on it).

    Returns:
        The replayed trajectory, every overlap found and the final goal test.

    Raises:
        ValueError: on an action outside the scenario's action space, or a bad ``max_substep``.
    """
    t_start = time.perf_counter()
    if not (math.isfinite(max_substep) and max_substep > 0):
        raise ValueError(f"max_substep must be finite and > 0, got {max_substep!r}")
    members = np.asarray(scenario.groups, dtype=np.int64) != 0
    m, n = members.shape
    radii = np.broadcast_to(np.asarray(scenario.turning_radius, dtype=np.float64), (n,))
    R = float(scenario.robot_radius)
    w, h = (float(v) for v in scenario.arena_size)
    u_max = float(scenario.u_max)
    P0 = np.array(starts, dtype=np.float64).reshape(n, 2)
    H0 = np.array(headings, dtype=np.float64).reshape(n)
    G = np.array(goals, dtype=np.float64).reshape(n, 2)

    k = len(actions)
    gs = np.empty(k, dtype=np.int64)
    us = np.empty(k, dtype=np.float64)
    for i, (g, u) in enumerate(actions):
        uf = float(np.asarray(u, dtype=np.float64).reshape(()))
        if not (0 <= int(g) < m) or not (math.isfinite(uf) and 0.0 <= uf <= u_max):
            raise ValueError(f"action {i} = {(g, u)!r} is outside [0, {m}) x [0, {u_max}]")
        gs[i], us[i] = int(g), uf

    # Eq. (2), step by step.
    P = np.empty((k + 1, n, 2))
    Hd = np.empty((k + 1, n))
    P[0], Hd[0] = P0, H0
    drives = np.where(members[gs], us[:, None], 0.0)  # (k, n)
    D = np.empty((k, n, 2))
    for i in range(k):
        D[i, :, 0] = drives[i] * np.cos(Hd[i])
        D[i, :, 1] = drives[i] * np.sin(Hd[i])
        P[i + 1] = P[i] + D[i]
        Hd[i + 1] = np.mod(Hd[i] + np.where(members[gs[i]], 0.0, us[i] / radii), _TWO_PI)

    geo = _Geometry(R, w, h, scenario.obstacles, getattr(scenario, "polygons", ()))
    collisions: list[ReplayCollision] = []
    min_gap = math.inf
    # The starting configuration itself.
    g0 = geo.gaps(P0[None, None])[0, 0]  # (n_pairs_total,)
    min_gap = min(min_gap, float(g0.min()) if g0.size else math.inf)
    for c in np.flatnonzero(g0 < 0.0).tolist():
        collisions.append(geo.collision(-1, 0.0, c, float(-g0[c])))

    n_refined = 0
    for b0 in range(0, k, block):
        b1 = min(k, b0 + block)
        # No robot moves more than max_substep between samples: S from the block's longest step.
        S = max(1, math.ceil(float(us[b0:b1].max()) / max_substep))
        t = np.linspace(0.0, 1.0, S + 1)
        X = P[b0:b1, None] + t[None, :, None, None] * D[b0:b1, None]  # (B, S+1, n, 2)
        gap = geo.gaps(X)  # (B, S+1, C)
        if gap.size == 0:
            continue
        min_gap = min(min_gap, float(gap.min()))
        over = gap < 0.0
        hit_any = over.any(axis=1)  # (B, C)
        for bi, c in zip(*np.nonzero(hit_any), strict=True):
            s = int(np.argmax(over[bi, :, c]))
            collisions.append(geo.collision(b0 + int(bi), float(t[s]), int(c), float(-gap[bi, s, c])))
        # Lipschitz certificate between samples: relative displacement per sub-interval.
        v = geo.relative_motion(D[b0:b1]) / S  # (B, C)
        bound = 0.5 * (gap[:, :-1] + gap[:, 1:] - v[:, None, :])  # (B, S, C)
        unsure = (bound < 0.0) & ~over[:, :-1] & ~over[:, 1:]
        unsure &= ~hit_any[:, None, :]
        for bi, s, c in zip(*np.nonzero(unsure), strict=True):
            n_refined += 1
            i = b0 + int(bi)
            found = geo.refine(P[i], D[i], float(t[s]), float(t[s + 1]), int(c))
            if found is not None:
                ts, depth = found
                collisions.append(geo.collision(i, ts, int(c), depth))
                hit_any[bi, c] = True  # one collision per step and pair
                unsure[bi, :, c] = False
    collisions.sort(key=lambda c: (c.step, c.time, c.robot, c.other))
    # Unique per (step, robot, kind, other), keeping the earliest.
    seen: set[tuple[int, int, str, int]] = set()
    unique = []
    for c in collisions:
        key = (c.step, c.robot, c.kind, c.other)
        if key not in seen:
            seen.add(key)
            unique.append(c)
    dist = np.hypot(*(P[-1] - G).T)
    return ReplayResult(
        positions=P,
        headings=Hd,
        collisions=tuple(unique),
        min_gap=min_gap,
        travel=float(drives.sum()),
        distances=dist,
        success=bool((dist <= float(scenario.goal_tolerance)).all()),
        n_refined=n_refined,
        n_unresolved=geo.n_unresolved,
        check_time=time.perf_counter() - t_start,
    )


class _Geometry:
    """Surface gaps of every checked pair: robot-robot, robot-obstacle, robot-wall (in this column order)."""

    def __init__(
        self,
        R: float,
        w: float,
        h: float,
        circles: Sequence[Sequence[float]],
        polygons: Sequence[Sequence[Sequence[float]]],
    ) -> None:
        self.R, self.w, self.h = R, w, h
        self.circles = np.array(circles, dtype=np.float64).reshape(-1, 3)
        self.polys = [_ccw(np.array(p, dtype=np.float64)) for p in polygons]
        self.n_obs = self.circles.shape[0] + len(self.polys)
        self.n: int | None = None
        self.n_unresolved = 0

    def _setup(self, n: int) -> None:
        if self.n == n:
            return
        self.n = n
        self.ii, self.jj = np.triu_indices(n, k=1)
        self.n_pairs = self.ii.size
        # Column layout: pairs, then robot x obstacle (robot-major), then one wall column per robot.
        self.n_cols = self.n_pairs + n * self.n_obs + n

    def gaps(self, X: FloatArray) -> FloatArray:
        """``(..., C)`` surface gaps of the configurations ``X`` of shape ``(..., n, 2)``."""
        n = X.shape[-2]
        self._setup(n)
        out = [np.linalg.norm(X[..., self.ii, :] - X[..., self.jj, :], axis=-1) - 2.0 * self.R]
        if self.n_obs:
            obs = []
            if self.circles.size:
                d = X[..., :, None, :] - self.circles[:, :2]
                obs.append(np.linalg.norm(d, axis=-1) - self.circles[:, 2] - self.R)
            for poly in self.polys:
                obs.append(_polygon_sd(X, poly)[..., None] - self.R)
            out.append(np.concatenate(obs, axis=-1).reshape(*X.shape[:-2], n * self.n_obs))
        x, y = X[..., 0], X[..., 1]
        out.append(np.minimum(np.minimum(x, self.w - x), np.minimum(y, self.h - y)))
        return np.concatenate(out, axis=-1)

    def relative_motion(self, D: FloatArray) -> FloatArray:
        """``(B, C)`` total relative displacement of each column's pair over a step of displacements ``D``."""
        n = D.shape[-2]
        self._setup(n)
        lens = np.linalg.norm(D, axis=-1)  # (B, n)
        rel = np.linalg.norm(D[:, self.ii] - D[:, self.jj], axis=-1)
        parts = [rel]
        if self.n_obs:
            parts.append(np.repeat(lens, self.n_obs, axis=1))
        # The wall gap min(x, w - x, y, h - y) is concave along a straight move, so its minimum over
        # a sub-interval is at an endpoint: the samples are exact and need no Lipschitz slack.
        parts.append(np.zeros_like(lens))
        return np.concatenate(parts, axis=1)

    def _column_gap(self, X: FloatArray, c: int) -> FloatArray:
        """Gap of column ``c`` only, for configurations ``X`` of shape ``(T, n, 2)``."""
        return self.gaps(X)[:, c]

    def refine(
        self, P: FloatArray, D: FloatArray, ta: float, tb: float, c: int
    ) -> tuple[float, float] | None:
        """Resolve column ``c`` on ``[ta, tb]``: the first overlapping time and depth, or ``None``.

        Robot-robot and robot-circle gaps are convex along the step, so an unresolved stretch
        shrinks around its minimum level by level; only a footprint sliding along a polygon's edge
        at exactly zero gap keeps every sub-interval open, which the evaluation budget bounds
        (counted in ``n_unresolved`` and taken as touching).
        """
        v_full = float(self.relative_motion(D[None])[0, c])
        stack = [(ta, tb)]
        budget = _REFINE_BUDGET
        while stack:
            budget -= 1
            if budget < 0:
                self.n_unresolved += 1
                return None
            a, b = stack.pop(0)
            ts = np.linspace(a, b, _REFINE_SPLIT + 1)
            g = self._column_gap(P[None] + ts[:, None, None] * D[None], c)
            bad = np.flatnonzero(g < 0.0)
            if bad.size:
                return float(ts[bad[0]]), float(-g[bad[0]])
            v = v_full * (b - a) / _REFINE_SPLIT
            if v < _MIN_REFINE:
                continue
            bound = 0.5 * (g[:-1] + g[1:] - v)
            stack.extend((float(ts[s]), float(ts[s + 1])) for s in np.flatnonzero(bound < 0.0).tolist())
        return None

    def collision(self, step: int, t: float, c: int, depth: float) -> ReplayCollision:
        assert self.n is not None
        if c < self.n_pairs:
            return ReplayCollision(step, t, int(self.ii[c]), "robot", int(self.jj[c]), depth)
        c -= self.n_pairs
        if c < self.n * self.n_obs:
            return ReplayCollision(step, t, c // self.n_obs, "obstacle", c % self.n_obs, depth)
        return ReplayCollision(step, t, c - self.n * self.n_obs, "wall", -1, depth)


def _ccw(verts: FloatArray) -> FloatArray:
    """The polygon's vertices in counter-clockwise order (the user may give either orientation)."""
    x, y = verts[:, 0], verts[:, 1]
    area = 0.5 * float(np.sum(x * np.roll(y, -1) - np.roll(x, -1) * y))
    return verts if area > 0 else verts[::-1].copy()


def _polygon_sd(X: FloatArray, poly: FloatArray) -> FloatArray:
    """Signed distance of points ``X (..., 2)`` to the convex CCW polygon ``poly`` (< 0 inside)."""
    a = poly
    e = np.roll(poly, -1, axis=0) - poly  # (V, 2)
    rel = X[..., None, :] - a  # (..., V, 2)
    s = np.clip((rel * e).sum(-1) / (e * e).sum(-1), 0.0, 1.0)
    near = rel - s[..., None] * e
    dist = np.linalg.norm(near, axis=-1).min(axis=-1)
    cross = e[:, 0] * rel[..., 1] - e[:, 1] * rel[..., 0]
    inside = (cross > 0.0).all(axis=-1)
    return np.where(inside, -dist, dist)
