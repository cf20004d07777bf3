"""Egocentric observation features of a StressBot swarm, as pure array functions.

Everything here works on plain float64 arrays with optional leading batch dimensions (``...``), so a
batched vector env can call the same functions on ``(n_envs, n, 2)`` arrays that a single env calls
on ``(n, 2)`` ones.  No gymnasium here: :class:`stressbot_gym.options.wrappers.EgocentricObservation` is
the wrapper that uses these functions on one env.

Per robot ``j`` the feature row is (see :func:`feature_names`):

+------------------------------+------------------------------------------------------------------------+
| Feature                      | Value                                                                  |
+==============================+========================================================================+
| ``goal_dist``                | distance from pivot to goal, as a normalised length                    |
+------------------------------+------------------------------------------------------------------------+
| ``goal_cos``, ``goal_sin``   | cos / sin of the goal's bearing relative to the robot's heading        |
+------------------------------+------------------------------------------------------------------------+
| ``cos_theta``, ``sin_theta`` | the heading                                                            |
+------------------------------+------------------------------------------------------------------------+
| ``member_0 .. member_{m-1}`` | 1.0 if robot j belongs to group g, else 0.0                            |
+------------------------------+------------------------------------------------------------------------+
| ``gap_robot``                | surface gap to the nearest other footprint (normalised length)         |
+------------------------------+------------------------------------------------------------------------+
| ``gap_obstacle``             | surface gap to the nearest obstacle (normalised length)                |
+------------------------------+------------------------------------------------------------------------+
| ``gap_wall``                 | surface gap to the nearest wall (= pivot's distance to the arena edge) |
+------------------------------+------------------------------------------------------------------------+

With ``paths`` (a :class:`stressbot_gym.sim.paths.PathField`, the ``"egocentric-path"`` observation)
``goal_dist`` is the length of the shortest path that keeps the footprint off the obstacles and the goal
bearing is that of the path's first waypoint (the goal itself when the straight line is clear, so
without obstacles in the way the features are the Euclidean ones), and six bearings follow the gaps:

+------------------------------------+---------------------------------------------------------------------+
| Feature                            | Value                                                               |
+====================================+=====================================================================+
| ``robot_cos``, ``robot_sin``       | bearing of the nearest other robot's pivot, relative to the heading |
+------------------------------------+---------------------------------------------------------------------+
| ``obstacle_cos``, ``obstacle_sin`` | bearing of the nearest obstacle's closest point (circle: centre)    |
+------------------------------------+---------------------------------------------------------------------+
| ``wall_cos``, ``wall_sin``         | bearing of the nearest wall (perpendicular to it)                   |
+------------------------------------+---------------------------------------------------------------------+

A bearing of something that is not there (a single robot, no obstacle) is ``(0, 0)``.

A *normalised length* is ``clip(d / (scale * cap), 0, 1)``: lengths are measured in units of
``scale`` [length units] and saturate at ``cap`` such units.  With ``scale`` the arena's diagonal
and ``cap = 1`` (:data:`ARENA` option) features never saturate inside the arena; with a scale that
does not depend on the arena (``u_max`` or the footprint radius, see :func:`length_scale`) the
features of a local configuration are the same in every arena size, i.e. the observation is
invariant to the arena size up to the saturation at ``cap`` (default :data:`DEFAULT_CAP`).

:func:`pad_robots` pads the rows to a fixed number of robots with a presence bit, so that one policy
network takes rungs of different swarm sizes (a curriculum, :mod:`stressbot_gym.training.curriculum`).

Missing things (no obstacle, a single robot) read as the saturated value 1.0.  A bearing is taken
as angle 0 (cos 1, sin 0) when the robot sits exactly on its goal.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from stressbot_gym.types import Circle, FloatArray

if TYPE_CHECKING:  # only a type here: the path tables (and numba with them) load where they are built
    from stressbot_gym.sim.paths import PathField

__all__ = [
    "ARENA",
    "DEFAULT_CAP",
    "FOOTPRINT",
    "SCALES",
    "U_MAX",
    "check_scale",
    "egocentric_features",
    "feature_names",
    "length_scale",
    "n_features",
    "nearest_bearings",
    "nearest_gaps",
    "pad_robots",
]

ARENA = "arena"
"""Lengths in units of the arena's diagonal (``cap`` 1): the default, never saturates inside the arena."""
U_MAX = "u_max"
"""Lengths in units of the largest step input ``u_max``: arena-size invariant."""
FOOTPRINT = "footprint"
"""Lengths in units of the footprint radius ``R``: arena-size invariant."""
SCALES = (ARENA, U_MAX, FOOTPRINT)

DEFAULT_CAP: dict[str, float] = {ARENA: 1.0, U_MAX: 8.0, FOOTPRINT: 40.0}
"""Saturation, in scale units, per scale name: 8 u_max = 28 [length units] for the ladder's u_max 3.5
(the diagonal of the 20 x 20 arenas), 40 R = 12 [length units] for R = 0.3."""

_GAP_FEATURES = ("gap_robot", "gap_obstacle", "gap_wall")
_BEARING_FEATURES = ("robot_cos", "robot_sin", "obstacle_cos", "obstacle_sin", "wall_cos", "wall_sin")


def feature_names(n_groups: int, paths: bool = False) -> tuple[str, ...]:
    """Names of one robot's feature row, in order (``5 + n_groups + 3``, and 6 more with ``paths``)."""
    members = tuple(f"member_{g}" for g in range(n_groups))
    names = ("goal_dist", "goal_cos", "goal_sin", "cos_theta", "sin_theta", *members, *_GAP_FEATURES)
    return (*names, *_BEARING_FEATURES) if paths else names


def n_features(n_groups: int, paths: bool = False) -> int:
    """Length of one robot's feature row."""
    return 8 + n_groups + (len(_BEARING_FEATURES) if paths else 0)


def check_scale(scale: str | float) -> str | float:
    """``scale`` itself if it names a length unit: one of :data:`SCALES` or a finite number > 0.

    Raises ``ValueError`` otherwise (a bool is not a number here).
    """
    if isinstance(scale, str):
        if scale in SCALES:
            return scale
    elif isinstance(scale, int | float | np.integer | np.floating) and not isinstance(scale, bool):
        if np.isfinite(scale) and scale > 0:
            return scale
    raise ValueError(f"length scale must be one of {SCALES} or a positive number, got {scale!r}")


def length_scale(scale: str | float, arena_size: Sequence[float], u_max: float, robot_radius: float) -> float:
    """The length unit [length units] that ``scale`` names (a number is taken as the unit itself).

    Raises ``ValueError`` for an unknown name or a non-positive number (:func:`check_scale`).
    """
    check_scale(scale)
    if scale == ARENA:
        return float(np.hypot(*arena_size))
    if scale == U_MAX:
        return float(u_max)
    if scale == FOOTPRINT:
        return float(robot_radius)
    return float(scale)


def nearest_gaps(
    positions: FloatArray,
    arena_size: Sequence[float],
    robot_radius: float,
    obstacles: Sequence[Circle] = (),
    polygons: Sequence[FloatArray] = (),
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Surface gaps ``(robot, obstacle, wall)``, each ``(..., n)`` [length units].

    Same definitions as :class:`stressbot_gym.sim.geometry.CollisionWorld` (its ``clearance`` is the
    minimum of the three): robot gap is centre distance minus ``2 R``, obstacle gap is distance to the
    obstacle minus ``R``, wall gap is the pivot's distance to the arena's edge.  ``inf`` where there is
    nothing (a single robot, no obstacle).  ``polygons`` are counter-clockwise convex hulls.
    """
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[-2]
    if n > 1:
        diff = p[..., :, None, :] - p[..., None, :, :]
        d = np.sqrt(np.einsum("...ijk,...ijk->...ij", diff, diff))
        idx = np.arange(n)
        d[..., idx, idx] = np.inf
        robot = d.min(axis=-1) - 2.0 * robot_radius
    else:
        robot = np.full(p.shape[:-1], np.inf)
    obstacle = np.full(p.shape[:-1], np.inf)
    if len(obstacles):
        circ = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
        diff = p[..., :, None, :] - circ[:, :2]
        dist = np.sqrt(np.einsum("...ck,...ck->...c", diff, diff)) - circ[:, 2]
        obstacle = dist.min(axis=-1) - robot_radius
    if len(polygons):
        # the collision geometry (and pymunk) loads here, not when the ids' registration reads SCALES
        from stressbot_gym.sim.geometry import polygon_signed_distance
    for hull in polygons:
        flat = polygon_signed_distance(p.reshape(-1, 2), np.asarray(hull, dtype=np.float64))
        obstacle = np.minimum(obstacle, flat.reshape(p.shape[:-1]) - robot_radius)
    w, h = float(arena_size[0]), float(arena_size[1])
    x, y = p[..., 0], p[..., 1]
    wall = np.minimum(np.minimum(x, w - x), np.minimum(y, h - y))
    return robot, obstacle, wall


def nearest_bearings(
    positions: FloatArray,
    arena_size: Sequence[float],
    obstacles: Sequence[Circle] = (),
    polygons: Sequence[FloatArray] = (),
) -> FloatArray:
    """``(..., n, 3, 2)`` world-frame unit vectors from each pivot toward the nearest other robot's
    pivot, the nearest obstacle (a circle's centre, a polygon's closest point) and the nearest wall;
    ``(0, 0)`` where there is nothing.  Nearest as in :func:`nearest_gaps`."""
    p = np.asarray(positions, dtype=np.float64)
    n = p.shape[-2]
    out = np.zeros((*p.shape[:-1], 3, 2))
    if n > 1:
        diff = p[..., None, :, :] - p[..., :, None, :]  # [j, k] = p_k - p_j
        d = np.einsum("...ijk,...ijk->...ij", diff, diff)
        idx = np.arange(n)
        d[..., idx, idx] = np.inf
        near = np.take_along_axis(diff, d.argmin(axis=-1)[..., None, None], axis=-2)[..., 0, :]
        out[..., 0, :] = near
    best = np.full(p.shape[:-1], np.inf)
    vec = np.zeros(p.shape)
    if len(obstacles):
        circ = np.asarray(obstacles, dtype=np.float64).reshape(-1, 3)
        to_c = circ[:, :2] - p[..., :, None, :]
        gap = np.sqrt(np.einsum("...ck,...ck->...c", to_c, to_c)) - circ[:, 2]
        k = gap.argmin(axis=-1)
        best = np.take_along_axis(gap, k[..., None], axis=-1)[..., 0]
        vec = np.take_along_axis(to_c, k[..., None, None], axis=-2)[..., 0, :]
    flat = p.reshape(-1, 2)
    for hull in polygons:
        h = np.asarray(hull, dtype=np.float64)
        e = np.roll(h, -1, axis=0) - h
        rel = flat[:, None, :] - h[None, :, :]
        s = np.clip(np.einsum("kej,ej->ke", rel, e) / np.einsum("ej,ej->e", e, e), 0.0, 1.0)
        to_edge = s[:, :, None] * e[None, :, :] - rel  # pivot -> closest point of each edge
        dist = np.sqrt(np.einsum("kej,kej->ke", to_edge, to_edge))
        k = dist.argmin(axis=1)
        gap = dist[np.arange(len(flat)), k].reshape(best.shape)
        closer = gap < best
        best = np.where(closer, gap, best)
        vec = np.where(closer[..., None], to_edge[np.arange(len(flat)), k].reshape(vec.shape), vec)
    out[..., 1, :] = vec
    w, h = float(arena_size[0]), float(arena_size[1])
    walls = np.stack((p[..., 0], w - p[..., 0], p[..., 1], h - p[..., 1]), axis=-1)
    normals = np.array([[-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]])
    out[..., 2, :] = normals[walls.argmin(axis=-1)]
    length = np.sqrt(np.einsum("...k,...k->...", out, out))
    return np.divide(out, length[..., None], out=np.zeros_like(out), where=length[..., None] > 0.0)


def _relative(vec: FloatArray, cos_t: FloatArray, sin_t: FloatArray) -> tuple[FloatArray, FloatArray]:
    """World-frame vectors ``(..., 2)`` in the frame of headings ``(cos_t, sin_t)``: (forward, left)."""
    return vec[..., 0] * cos_t + vec[..., 1] * sin_t, -vec[..., 0] * sin_t + vec[..., 1] * cos_t


def egocentric_features(
    positions: FloatArray,
    headings: FloatArray,
    goals: FloatArray,
    members: np.ndarray,
    arena_size: Sequence[float],
    robot_radius: float,
    unit: float,
    cap: float = 1.0,
    obstacles: Sequence[Circle] = (),
    polygons: Sequence[FloatArray] = (),
    paths: PathField | None = None,
) -> FloatArray:
    """``(..., n, 8 + m)`` feature rows (``8 + m + 6`` with ``paths``; see the module tables), every
    entry in ``[-1, 1]``.

    Args:
        positions, goals: ``(..., n, 2)`` pivots and goals [length units].
        headings: ``(..., n)`` [rad].
        members: ``(m, n)`` 0/1 or bool group matrix (shared by the batch).
        arena_size, robot_radius, obstacles, polygons: the static world.
        unit: the length unit [length units] (see :func:`length_scale`); ``cap`` its saturation.
        paths: the world's :class:`~stressbot_gym.sim.paths.PathField`, for path-aware goal features
            and the bearings.
    """
    p = np.asarray(positions, dtype=np.float64)
    g = np.asarray(goals, dtype=np.float64)
    th = np.asarray(headings, dtype=np.float64)
    mem = np.asarray(members, dtype=np.float64)
    m, _n = mem.shape
    span = float(unit) * float(cap)
    out = np.empty((*p.shape[:-1], n_features(m, paths is not None)))
    if paths is None:
        delta = g - p
        dist = np.hypot(delta[..., 0], delta[..., 1])
    else:
        dist, target = paths.query(p, g)
        delta = target - p
    # the length of the vector whose bearing is taken: the goal's, or the path's first waypoint's
    reach = dist if paths is None else np.hypot(delta[..., 0], delta[..., 1])
    cos_t, sin_t = np.cos(th), np.sin(th)
    # Bearing relative to the heading: rotate the goal vector by -theta.
    fwd, left = _relative(delta, cos_t, sin_t)
    safe = np.where(reach > 0.0, reach, 1.0)
    out[..., 0] = np.minimum(dist / span, 1.0)
    out[..., 1] = np.where(reach > 0.0, fwd / safe, 1.0)
    out[..., 2] = np.where(reach > 0.0, left / safe, 0.0)
    out[..., 3] = cos_t
    out[..., 4] = sin_t
    out[..., 5 : 5 + m] = mem.T
    gaps = nearest_gaps(p, arena_size, robot_radius, obstacles, polygons)
    for k, gap in enumerate(gaps):
        out[..., 5 + m + k] = np.clip(gap / span, 0.0, 1.0)
    if paths is not None:
        bearings = nearest_bearings(p, arena_size, obstacles, polygons)
        for k in range(3):
            out[..., 8 + m + 2 * k], out[..., 9 + m + 2 * k] = _relative(bearings[..., k, :], cos_t, sin_t)
        np.clip(out[..., 8 + m :], -1.0, 1.0, out=out[..., 8 + m :])
    # Rounding can push a unit-vector component a hair past 1.
    np.clip(out[..., 1:3], -1.0, 1.0, out=out[..., 1:3])
    return out


def pad_robots(rows: FloatArray, n_max: int) -> FloatArray:
    """``(..., n, k)`` feature rows -> ``(..., n_max, k + 1)``: a presence bit (1.0) appended to every
    robot's row, then ``n_max - n`` rows of zeros (presence 0.0) for the robots that are not there.

    The rows of the robots that are there are unchanged, so the same swarm gives the same features in
    every padded size.  Raises ``ValueError`` if ``n > n_max``.
    """
    r = np.asarray(rows, dtype=np.float64)
    n, k = r.shape[-2], r.shape[-1]
    if int(n_max) != n_max or n_max < n:
        raise ValueError(f"cannot pad {n} robots to n_max={n_max!r}: need an integer n_max >= {n}")
    out = np.zeros((*r.shape[:-2], int(n_max), k + 1))
    out[..., :n, :k] = r
    out[..., :n, k] = 1.0
    return out
