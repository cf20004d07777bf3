"""Collision geometry of the swarm: swept footprints against robots, obstacles and walls.

Geometry
--------
Every robot is a disc (its *footprint*) of radius ``R`` centred on its pivot
point, so a robot that turns in place sweeps nothing.  The arena is
``[0, w] x [0, h]``; its walls stand one footprint radius *outside* it, which
makes every pivot position in the closed rectangle legal: a footprint whose
pivot lies on the edge touches the wall without overlapping it, and a footprint
overlaps the wall exactly when its pivot leaves the rectangle.  Static
obstacles are circles ``(x, y, radius)`` and convex polygons; they, and the
four wall segments, are static shapes of a :class:`pymunk.Space`
(:attr:`CollisionWorld.space`).

Motion and contacts
-------------------
During a step robot ``i`` moves linearly from ``p_i`` to ``p_i + d_i`` for
``t`` in ``[0, 1]``, all movers simultaneously.  A *contact* is a pair (robot,
robot), (robot, obstacle) or (robot, wall) whose shapes overlap at some
``t in (0, 1]`` without overlapping at ``t = 0``; it is reported once per pair
per step at the time the overlap begins.  Touching (centre distance exactly
``2R``, pivot exactly on the edge) is not overlap.  The four walls count as one
thing (:data:`WALL`), so a robot gets at most one wall contact per step.
Contacts are :class:`Contact` records; :meth:`CollisionWorld.sweep` returns them
sorted by time in a :class:`SweepResult`.

Collision modes (:data:`~stressbot_gym.types.CollisionMode`):

``"pass"``
    Everybody completes the motion; every contact event is reported.
``"stop"`` and ``"terminate"``
    Event-driven: the earliest contact halts the mover(s) involved, a gap of
    ``SKIN / 2`` short of touching (so footprints never overlap and pivots never
    leave the arena), and the remaining movers carry on and may run into the
    halted ones, until ``t = 1``.  A robot already in contact (gap below
    ``SKIN``, e.g. after an earlier stop) that drives further into the contact
    gets a contact at ``t = 0`` and does not move; driving away from, or
    along, a contact is free.  Two movers that hit each other both halt.
    Contacts that happen at the same instant are all reported (a robot driving
    into the corner between a wall and a neighbour touches both).  A contact's
    time is the moment the robot halted.  ``"terminate"`` moves robots exactly
    like ``"stop"`` (ending the episode is the environment's business).

Robot-robot times of impact are exact (the relative motion of two discs is
linear, so the contact time is the root of a quadratic).  Robot-obstacle times
come from pymunk's swept-disc segment queries, which are exact for circles and
convex polygons; walls are half-planes and are solved in closed form (this
agrees with pymunk on the wall segments, see the tests).  Nothing tunnels:
there is no time stepping.  Cheap bounding-box tests decide which pairs get an
exact test; small swarms run a pure-python narrow phase, large ones numpy, and
both give bit-identical results.

This module does not import gymnasium.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from typing import Any, Literal

import numpy as np
import pymunk

from stressbot_gym.types import Circle, CollisionMode, FloatArray

__all__ = ["SHRINK_STEPS", "SKIN", "WALL", "CollisionWorld", "Contact", "SweepResult", "obstacle_id"]

SKIN: float = 1e-7
"""Contact tolerance [length]: in ``"stop"`` mode robots halt ``SKIN / 2`` short of touching, and a
robot whose gap to something is below ``SKIN`` counts as being in contact with it."""

WALL: int = -1
"""``Contact.other`` of a wall contact."""

SHRINK_STEPS: int = 30
"""Bisection steps of the collision-free input search (:func:`stressbot_gym.options.arithmetic.free_input`
and its compiled batch, :func:`stressbot_gym.sim.contact_kernels.free_inputs`) when the first estimate
still touches (grazing contacts); both take the same count, so they agree bit for bit."""

_MODES = ("stop", "terminate", "pass")

# Halting strictly inside the contact zone means a robot stopped by one step is
# recognised as "in contact" by the next despite rounding, so it gets fraction
# exactly 0 instead of creeping on by 1e-16 per step.
HALT_GAP = 0.5 * SKIN

# Below this swarm size the pure-python narrow phase beats numpy's per-call overhead.
_SMALL_N = 24

_INF = math.inf


def obstacle_id(k: int) -> int:
    """``Contact.other`` of obstacle ``k`` (circles first, then polygons, in construction order)."""
    return -2 - k


@dataclass(frozen=True, order=True)
class Contact:
    """One contact event of a step (contacts sort by time, then robot, then other).

    Attributes:
        time: ``t`` in ``[0, 1]`` at which the overlap begins (``"stop"`` mode: when the robot halted,
            ``SKIN / 2`` before touching; 0 for a robot that was already in contact).
        robot: index of the moving robot (the lower index if both robots move).
        other: the other robot's index, :data:`WALL` (-1) for a wall, or :func:`obstacle_id` ``(k)``
            = ``-(2 + k)`` for obstacle ``k``.
    """

    time: float
    robot: int
    other: int

    @property
    def kind(self) -> Literal["robot", "obstacle", "wall"]:
        """What the robot ran into."""
        if self.other >= 0:
            return "robot"
        return "wall" if self.other == WALL else "obstacle"

    @property
    def obstacle(self) -> int | None:
        """Index ``k`` of the obstacle for an obstacle contact, else ``None``."""
        return -2 - self.other if self.other <= -2 else None


@dataclass(frozen=True, eq=False)
class SweepResult:
    """Outcome of :meth:`CollisionWorld.sweep`.

    Attributes:
        positions: ``(n, 2)`` pivot positions at the end of the step (halted robots where they halted).
        fraction: ``(n,)`` fraction of its displacement each robot completed (1.0 for non-movers); always
            ``positions == start + fraction[:, None] * displacements`` for halted robots.
        contacts: the step's contact events, sorted by time (then robot, then other).
    """

    positions: FloatArray
    fraction: FloatArray
    contacts: tuple[Contact, ...]

    @property
    def n_collisions(self) -> int:
        """Number of contact events in the step."""
        return len(self.contacts)


# An event of the stop loop: (time, mover, other, other_was_moving).
_Event = tuple[float, int, int, bool]


def _pair_time(
    rx: float, ry: float, vx: float, vy: float, t0: float, zone2: float, hit2: float, zone_hits: bool
) -> float | None:
    """First ``t in [t0, 1)`` at which ``|r + t v|`` falls to ``sqrt(hit2)``, or ``None``.

    ``r + t v`` is the relative position of two discs.  Pairs that are not approaching at ``t0`` never
    get closer (the squared distance is a convex quadratic).  A pair already closer than
    ``sqrt(zone2)`` gets ``t0`` if ``zone_hits`` (stop mode: in contact) and ``None`` otherwise (pass
    mode: it overlapped from the start, so nothing new begins).
    """
    ux = rx + t0 * vx
    uy = ry + t0 * vy
    b = ux * vx + uy * vy
    if b >= 0.0:
        return None
    d2 = ux * ux + uy * uy
    if d2 < zone2:
        return t0 if zone_hits else None
    c = d2 - hit2
    disc = b * b - (vx * vx + vy * vy) * c
    if disc <= 0.0:
        return None
    # c / (sqrt - b) is the smaller root without the cancellation of (-b - sqrt) / a.
    t = t0 + c / (math.sqrt(disc) - b)
    return t if t < 1.0 else None


def _convex_hull_ccw(vertices: Sequence[tuple[float, float]]) -> list[tuple[float, float]]:
    """Monotone-chain convex hull, counter-clockwise, collinear points dropped."""
    pts = sorted(set(vertices))
    if len(pts) < 3:
        return pts

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return lower[:-1] + upper[:-1]


def _shoelace(vertices: Sequence[tuple[float, float]]) -> float:
    """Signed area (positive for counter-clockwise vertices)."""
    s = 0.0
    for (x0, y0), (x1, y1) in zip(vertices, [*vertices[1:], vertices[0]], strict=True):
        s += x0 * y1 - x1 * y0
    return 0.5 * s


class CollisionWorld:
    """The static world of one arena plus the swept-footprint collision tests of the swarm.

    Args:
        arena_size: ``(w, h)``; legal pivot positions are the closed rectangle ``[0, w] x [0, h]``.
        robot_radius: footprint radius ``R`` of every robot.
        obstacles: circular obstacles ``(x, y, radius)``; obstacle ids ``0 .. len(obstacles) - 1``.
        polygons: convex polygonal obstacles, each a sequence of ``(x, y)`` vertices in either
            orientation; ids follow the circles.  A non-convex vertex list raises ``ValueError`` (pymunk
            would silently use its convex hull).

    The world is immutable, deterministic and picklable (pickling stores the constructor arguments and
    rebuilds the pymunk space).  Query inputs must be finite float arrays.
    """

    def __init__(
        self,
        arena_size: tuple[float, float],
        robot_radius: float,
        obstacles: Sequence[Circle] = (),
        polygons: Sequence[Sequence[tuple[float, float]]] = (),
    ) -> None:
        w, h = (float(v) for v in arena_size)
        r = float(robot_radius)
        if not (math.isfinite(w) and math.isfinite(h) and w > 0 and h > 0):
            raise ValueError(f"arena_size must be two finite positive numbers, got {arena_size!r}")
        if not (math.isfinite(r) and r > 0):
            raise ValueError(f"robot_radius must be finite and > 0, got {robot_radius!r}")
        circles: list[Circle] = []
        for c in obstacles:
            if len(c) != 3:
                raise ValueError(f"a circular obstacle is (x, y, radius), got {c!r}")
            cx, cy, cr = (float(v) for v in c)
            if not (math.isfinite(cx) and math.isfinite(cy) and math.isfinite(cr) and cr > 0):
                raise ValueError(f"circular obstacle needs finite centre and radius > 0, got {c!r}")
            circles.append((cx, cy, cr))
        polys: list[tuple[tuple[float, float], ...]] = []
        for poly in polygons:
            verts = tuple((float(x), float(y)) for x, y in poly)
            if len(verts) < 3 or not all(math.isfinite(v) for xy in verts for v in xy):
                raise ValueError(f"a polygon needs at least 3 finite vertices, got {poly!r}")
            hull = _convex_hull_ccw(verts)
            area = abs(_shoelace(verts))
            if len(hull) < 3 or area <= 0.0 or abs(_shoelace(hull) - area) > 1e-9 * max(area, 1.0):
                raise ValueError(f"polygon must be convex with positive area, got {poly!r}")
            polys.append(verts)
        self._w, self._h, self._r = w, h, r
        self._circles: tuple[Circle, ...] = tuple(circles)
        self._polygons: tuple[tuple[tuple[float, float], ...], ...] = tuple(polys)
        self._build()

    # -- construction and pickling -------------------------------------------------------------------

    def _build(self) -> None:
        w, h, r = self._w, self._h, self._r
        self._r_zone = r + SKIN
        self._r_halt = r + HALT_GAP
        space = pymunk.Space()
        corners = [(-r, -r), (w + r, -r), (w + r, h + r), (-r, h + r)]
        walls = [pymunk.Segment(space.static_body, corners[i], corners[(i + 1) % 4], 0.0) for i in range(4)]
        shapes: list[pymunk.Shape] = [
            pymunk.Circle(space.static_body, cr, (cx, cy)) for cx, cy, cr in self._circles
        ]
        boxes: list[tuple[float, float, float, float]] = [
            (cx - cr, cy - cr, cx + cr, cy + cr) for cx, cy, cr in self._circles
        ]
        self._hulls: list[FloatArray] = []
        for verts in self._polygons:
            shapes.append(pymunk.Poly(space.static_body, verts))
            hull = np.array(_convex_hull_ccw(verts), dtype=np.float64)
            self._hulls.append(hull)
            lo, hi = hull.min(axis=0), hull.max(axis=0)
            boxes.append((float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])))
        space.add(*walls, *shapes)
        for s in (*walls, *shapes):
            # pymunk fills in a shape's world-space geometry lazily (on Space.add or cache_bb); a Poly
            # queried before that answers from uninitialised vertices.  Make it independent of add().
            s.cache_bb()
        self._space = space
        self._ones = np.ones(0)
        self._walls = tuple(walls)
        self._shapes = tuple(shapes)
        # Broad phase: obstacle boxes grown by the contact-zone radius, so a swept footprint can only
        # touch an obstacle whose grown box meets the box of the pivot's path.
        g = self._r_zone
        self._boxes = [(x0 - g, y0 - g, x1 + g, y1 + g) for x0, y0, x1, y1 in boxes]
        box_arr = np.array(self._boxes, dtype=np.float64).reshape(-1, 4)
        self._box_lo = box_arr[:, :2].copy()
        self._box_hi = box_arr[:, 2:].copy()
        circ = np.array(self._circles, dtype=np.float64).reshape(-1, 3)
        self._circ_c = circ[:, :2].copy()
        self._circ_r = circ[:, 2].copy()

    def __getstate__(self) -> dict[str, Any]:
        return {
            "arena_size": (self._w, self._h),
            "robot_radius": self._r,
            "obstacles": self._circles,
            "polygons": self._polygons,
        }

    def __setstate__(self, state: dict[str, Any]) -> None:
        self.__init__(**state)  # type: ignore[misc]

    def __repr__(self) -> str:
        return (
            f"CollisionWorld(arena_size=({self._w!r}, {self._h!r}), robot_radius={self._r!r}, "
            f"obstacles={list(self._circles)!r}, polygons={[list(p) for p in self._polygons]!r})"
        )

    # -- read-only properties -----------------------------------------------------------------------

    @property
    def arena_size(self) -> tuple[float, float]:
        """``(w, h)`` of the arena."""
        return (self._w, self._h)

    @property
    def robot_radius(self) -> float:
        """Footprint radius ``R``."""
        return self._r

    @property
    def obstacles(self) -> tuple[Circle, ...]:
        """The circular obstacles ``(x, y, radius)``."""
        return self._circles

    @property
    def polygons(self) -> tuple[tuple[tuple[float, float], ...], ...]:
        """The polygonal obstacles' vertices as given."""
        return self._polygons

    @property
    def n_obstacles(self) -> int:
        """Number of obstacles, circles plus polygons."""
        return len(self._shapes)

    @property
    def space(self) -> pymunk.Space:
        """The pymunk space holding the walls and obstacles as static shapes (treat as read-only)."""
        return self._space

    @property
    def obstacle_shapes(self) -> tuple[pymunk.Shape, ...]:
        """The obstacles' pymunk shapes; entry ``k`` is obstacle ``k`` (``Contact.other == -(2 + k)``)."""
        return self._shapes

    @property
    def wall_shapes(self) -> tuple[pymunk.Segment, ...]:
        """The four wall segments (bottom, right, top, left), one footprint radius outside the arena."""
        return self._walls

    # -- sweep ----------------------------------------------------------------------------------------

    @property
    def static_boxes(self) -> list[tuple[float, float, float, float]]:
        """Bounding boxes ``(x0, y0, x1, y1)`` of the static obstacles, grown by the contact gap.

        The broad phase of :meth:`sweep`; public so that the batched kernel uses the same boxes.
        """
        return list(self._boxes)

    def sweep(
        self, positions: FloatArray, displacements: FloatArray, mode: CollisionMode = "stop"
    ) -> SweepResult:
        """Move every robot ``i`` linearly from ``positions[i]`` by ``displacements[i]`` and resolve contacts.

        Args:
            positions: ``(n, 2)`` pivot positions at ``t = 0``.
            displacements: ``(n, 2)``; a zero row marks a robot that does not drive this step.
            mode: ``"pass"``, ``"stop"`` or ``"terminate"`` (see the module documentation).

        Returns:
            The end positions, completed fractions and contact events of the step.
        """
        P = np.asarray(positions, dtype=np.float64)
        D = np.asarray(displacements, dtype=np.float64)
        if P.ndim != 2 or P.shape[1] != 2 or D.shape != P.shape:
            raise ValueError(f"positions and displacements must both be (n, 2), got {P.shape} and {D.shape}")
        if mode not in _MODES:
            raise ValueError(f"mode must be one of {_MODES}, got {mode!r}")
        stop = mode != "pass"
        n = P.shape[0]
        if n <= _SMALL_N:
            Pl: list[list[float]] = P.tolist()
            Dl: list[list[float]] = D.tolist()
            events, mov = self._events_small(Pl, Dl, stop)
            neighbours: Callable[[int], Iterable[int]] = lambda _h: range(n)  # noqa: E731
        else:
            events, mov, pair_a, pair_b = self._events_large(P, D, stop)
            Pl = Dl = []
            adjacent: list[int] = []
            bounds: list[int] = []
            if stop and events:
                Pl, Dl = P.tolist(), D.tolist()
                # Candidate pairs as CSR adjacency: robot h neighbours adjacent[bounds[h] : bounds[h + 1]].
                ends = np.concatenate((pair_a, pair_b))
                order = np.argsort(ends, kind="stable")
                adjacent = np.concatenate((pair_b, pair_a))[order].tolist()
                bounds = np.searchsorted(ends[order], np.arange(n + 1)).tolist()

            def neighbours(h: int) -> Iterable[int]:
                return adjacent[bounds[h] : bounds[h + 1]]

        end = P + D
        # Copying a cached row of ones is several times cheaper than np.ones on the small-swarm hot path.
        if self._ones.shape[0] != n:
            self._ones = np.ones(n)
        fraction = self._ones.copy()
        if not events:
            return SweepResult(end, fraction, ())
        # Sorting plain tuples before making Contacts: dataclass comparisons are ~10x slower.
        if not stop:
            return SweepResult(end, fraction, tuple(Contact(t, a, b) for t, a, b, _ in sorted(events)))
        halts, contacts = self._stop_loop(Pl, Dl, mov, events, neighbours)
        for i, t in halts.items():
            px, py = Pl[i]
            dx, dy = Dl[i]
            end[i, 0] = px + t * dx
            end[i, 1] = py + t * dy
            fraction[i] = t
        contacts.sort()
        return SweepResult(end, fraction, tuple(Contact(t, a, b) for t, a, b in contacts))

    def _wall_time(self, x: float, y: float, dx: float, dy: float, stop: bool) -> float | None:
        """Contact time of a moving pivot with the walls (one entity: the outside of the rectangle)."""
        w, h = self._w, self._h
        t = _INF
        if stop:
            g = HALT_GAP
            if dx < 0.0:
                t = 0.0 if x < SKIN else (g - x) / dx
            elif dx > 0.0:
                t = 0.0 if x > w - SKIN else (w - g - x) / dx
            if dy < 0.0:
                t = min(t, 0.0 if y < SKIN else (g - y) / dy)
            elif dy > 0.0:
                t = min(t, 0.0 if y > h - SKIN else (h - g - y) / dy)
        else:
            if x < 0.0 or x > w or y < 0.0 or y > h:
                return None  # outside from the start: no new contact
            if dx < 0.0:
                t = -x / dx
            elif dx > 0.0:
                t = (w - x) / dx
            if dy < 0.0:
                t = min(t, -y / dy)
            elif dy > 0.0:
                t = min(t, (h - y) / dy)
        return t if t < 1.0 else None

    def _static_time(self, k: int, x: float, y: float, dx: float, dy: float, stop: bool) -> float | None:
        """Contact time of a moving footprint with obstacle ``k``, via pymunk's swept-disc query.

        ``Shape.segment_query(a, b, radius)`` is exact for a disc moving from ``a`` to ``b``, but it
        answers ``alpha = 0`` whenever the disc *starts* within ``radius``, whichever way it then moves;
        those cases are settled with a point query's outward gradient.
        """
        shape = self._shapes[k]
        a = (x, y)
        b = (x + dx, y + dy)
        if stop:
            hit = shape.segment_query(a, b, self._r_zone)
            if hit is None:
                return None
            if hit.alpha > 0.0:
                hit = shape.segment_query(a, b, self._r_halt)
                return None if hit is None or hit.alpha >= 1.0 else hit.alpha
            g = shape.point_query(a).gradient
            return 0.0 if g.x * dx + g.y * dy < 0.0 else None
        hit = shape.segment_query(a, b, self._r)
        if hit is None or hit.alpha >= 1.0:
            return None
        if hit.alpha > 0.0:
            return hit.alpha
        info = shape.point_query(a)
        if info.distance < self._r:
            return None  # overlapping from the start: no new contact
        g = info.gradient
        return 0.0 if g.x * dx + g.y * dy < 0.0 else None

    def _zones(self, stop: bool) -> tuple[float, float]:
        two_r = 2.0 * self._r
        if stop:
            return (two_r + SKIN) ** 2, (two_r + HALT_GAP) ** 2
        return two_r * two_r, two_r * two_r

    def _events_small(
        self, Pl: list[list[float]], Dl: list[list[float]], stop: bool
    ) -> tuple[list[_Event], list[bool]]:
        """All contacts of the unobstructed motion, pure python (small swarms)."""
        zone2, hit2 = self._zones(stop)
        mov = [dx != 0.0 or dy != 0.0 for dx, dy in Dl]
        n = len(Pl)
        boxes = self._boxes
        sqrt = math.sqrt
        events: list[_Event] = []
        for a in range(n):
            if not mov[a]:
                continue
            ax, ay = Pl[a]
            adx, ady = Dl[a]
            t = self._wall_time(ax, ay, adx, ady, stop)
            if t is not None:
                events.append((t, a, WALL, False))
            if boxes:
                ex, ey = ax + adx, ay + ady
                x0, x1 = (ax, ex) if ax <= ex else (ex, ax)
                y0, y1 = (ay, ey) if ay <= ey else (ey, ay)
                for k, (bx0, by0, bx1, by1) in enumerate(boxes):
                    if x0 <= bx1 and bx0 <= x1 and y0 <= by1 and by0 <= y1:
                        t = self._static_time(k, ax, ay, adx, ady, stop)
                        if t is not None:
                            events.append((t, a, -2 - k, False))
            for b in range(n):
                bm = mov[b]
                if b == a or (bm and b < a):
                    continue
                bx, by = Pl[b]
                bdx, bdy = Dl[b]
                rx = ax - bx
                ry = ay - by
                vx = adx - bdx
                vy = ady - bdy
                # Inlined _pair_time with t0 = 0: this loop is the hot path of small swarms.
                bb = rx * vx + ry * vy
                if bb >= 0.0:
                    continue
                d2 = rx * rx + ry * ry
                if d2 < zone2:
                    if stop:
                        events.append((0.0, a, b, bm))
                    continue
                c = d2 - hit2
                disc = bb * bb - (vx * vx + vy * vy) * c
                if disc <= 0.0:
                    continue
                t = c / (sqrt(disc) - bb)
                if t < 1.0:
                    events.append((t, a, b, bm))
        return events, mov

    def _events_large(
        self, P: FloatArray, D: FloatArray, stop: bool
    ) -> tuple[list[_Event], list[bool], np.ndarray, np.ndarray]:
        """All contacts of the unobstructed motion, numpy with a sort-and-sweep broad phase.

        Returns the events, the per-robot "moves" flags, and the broad phase's candidate pairs
        ``(a, b)``: the stop loop only re-tests a halted robot against its candidates, since its halt
        point lies on its own path and the others' remaining paths lie on theirs.
        """
        n = P.shape[0]
        px, py, dx, dy = P[:, 0], P[:, 1], D[:, 0], D[:, 1]
        moving = (dx != 0.0) | (dy != 0.0)
        mov = moving.tolist()
        none = np.empty(0, dtype=np.int64)
        events: list[_Event] = []
        ex, ey = px + dx, py + dy
        lox, hix = np.minimum(px, ex), np.maximum(px, ex)
        loy, hiy = np.minimum(py, ey), np.maximum(py, ey)

        # Walls: only paths that come within the contact zone of an edge need the exact test, and
        # sharing the small path's scalar code keeps both paths bit-identical.
        w, h = self._w, self._h
        near = (lox < SKIN) | (hix > w - SKIN) | (loy < SKIN) | (hiy > h - SKIN)
        for i in np.flatnonzero(near & moving).tolist():
            t = self._wall_time(float(px[i]), float(py[i]), float(dx[i]), float(dy[i]), stop)
            if t is not None:
                events.append((t, i, WALL, False))

        # Obstacles: box broad phase in numpy, exact swept test in pymunk.
        if self._shapes:
            bl, bh = self._box_lo, self._box_hi
            cand = (
                (lox[:, None] <= bh[None, :, 0])
                & (bl[None, :, 0] <= hix[:, None])
                & (loy[:, None] <= bh[None, :, 1])
                & (bl[None, :, 1] <= hiy[:, None])
                & moving[:, None]
            )
            if cand.any():
                for i, k in zip(*(v.tolist() for v in np.nonzero(cand)), strict=True):
                    t = self._static_time(k, float(px[i]), float(py[i]), float(dx[i]), float(dy[i]), stop)
                    if t is not None:
                        events.append((t, i, -2 - k, False))

        # Robot pairs: sort-and-sweep on the swept boxes grown by a footprint plus the contact zone.
        grow = self._r + SKIN
        order = np.argsort(lox, kind="stable")
        slo = lox[order]
        stop_at = np.searchsorted(slo, hix[order] + 2.0 * grow, side="right")
        count = stop_at - np.arange(1, n + 1)
        total = int(count.sum())
        if total == 0:
            return events, mov, none, none
        first = np.repeat(np.arange(n), count)
        second = np.arange(1, total + 1) + (first - np.repeat(np.cumsum(count) - count, count))
        a, b = order[first], order[second]
        hiy2 = hiy + 2.0 * grow
        keep = (moving[a] | moving[b]) & (loy[a] <= hiy2[b]) & (loy[b] <= hiy2[a])
        a, b = a[keep], b[keep]
        if a.size == 0:
            return events, mov, none, none
        # Orient each pair as (mover, other), the lower index first when both move.
        ma, mb = moving[a], moving[b]
        swap = ~ma | (mb & (b < a))
        a, b = np.where(swap, b, a), np.where(swap, a, b)
        both = ma & mb
        rx, ry = px[a] - px[b], py[a] - py[b]
        vx, vy = dx[a] - dx[b], dy[a] - dy[b]
        zone2, hit2 = self._zones(stop)
        bb = rx * vx + ry * vy
        d2 = rx * rx + ry * ry
        c = d2 - hit2
        disc = bb * bb - (vx * vx + vy * vy) * c
        approaching = bb < 0.0
        outside = d2 >= zone2
        ok = approaching & outside & (disc > 0.0)
        # Unselected lanes get a harmless denominator so the division raises no warnings.
        t = c / np.where(ok, np.sqrt(np.where(ok, disc, 1.0)) - bb, 1.0)
        ok &= t < 1.0
        if stop:
            t = np.where(ok, t, 0.0)
            ok |= approaching & ~outside
        for j in np.flatnonzero(ok).tolist():
            events.append((float(t[j]), int(a[j]), int(b[j]), bool(both[j])))
        return events, mov, a, b

    def _stop_loop(
        self,
        Pl: list[list[float]],
        Dl: list[list[float]],
        moves: list[bool],
        events: list[_Event],
        neighbours: Callable[[int], Iterable[int]],
    ) -> tuple[dict[int, float], list[tuple[float, int, int]]]:
        """Event-driven halting: returns ``{robot: halt time}`` and the contacts ``(time, robot, other)``.

        Events are processed in time order.  An event is stale once a robot it assumed to be moving has
        halted earlier; one at the very instant of the halt is a real simultaneous contact (a robot
        driving into a corner between a wall and a neighbour touches both) and is reported too, once per
        pair.  When a robot halts, the movers near it are re-tested against its halt position from the
        current time on.  Halting exactly at the (gap ``SKIN / 2``) contact time keeps every halted
        position on the continuous trajectory, so no later event can lie in the past.
        """
        zone2, hit2 = self._zones(True)
        active = list(moves)
        # Ties break on (time, mover, other), not on discovery order, so both narrow phases agree bit for bit.
        heap = list(events)
        heapq.heapify(heap)
        halts: dict[int, float] = {}
        contacts: list[tuple[float, int, int]] = []
        seen: set[tuple[int, int]] = set()
        while heap:
            t, a, b, bm = heapq.heappop(heap)
            if not (active[a] or halts[a] == t) or (bm and not (active[b] or halts[b] == t)):
                continue
            pair = (b, a) if 0 <= b < a else (a, b)
            if pair in seen:
                continue
            seen.add(pair)
            contacts.append((t, a, b))
            halted = [k for k in ((a, b) if bm else (a,)) if active[k]]
            for k in halted:
                active[k] = False
                halts[k] = t
            for k in halted:
                qx = Pl[k][0] + t * Dl[k][0]
                qy = Pl[k][1] + t * Dl[k][1]
                for m in neighbours(k):
                    if not active[m]:
                        continue
                    mx, my = Pl[m]
                    mdx, mdy = Dl[m]
                    tm = _pair_time(mx - qx, my - qy, mdx, mdy, t, zone2, hit2, True)
                    if tm is not None:
                        heapq.heappush(heap, (tm, m, k, False))
        return halts, contacts

    # -- static queries -------------------------------------------------------------------------------

    def _obstacle_gaps(self, X: FloatArray) -> FloatArray:
        """``(k, n_obstacles)`` signed gap from footprints at ``X`` to each obstacle (negative inside)."""
        out = np.empty((X.shape[0], len(self._shapes)))
        nc = len(self._circles)
        if nc:
            diff = X[:, None, :] - self._circ_c[None, :, :]
            out[:, :nc] = np.sqrt(np.einsum("kcj,kcj->kc", diff, diff)) - self._circ_r[None, :] - self._r
        for j, hull in enumerate(self._hulls):
            out[:, nc + j] = polygon_signed_distance(X, hull) - self._r
        return out

    def _wall_gaps(self, X: FloatArray) -> FloatArray:
        # The wall gap of a footprint equals its pivot's distance to the arena's edge (negative outside).
        return np.minimum(np.minimum(X[:, 0], self._w - X[:, 0]), np.minimum(X[:, 1], self._h - X[:, 1]))

    def overlaps(self, positions: FloatArray) -> tuple[Contact, ...]:
        """Overlaps present in one configuration, as contacts at time 0 (to validate starts and goals).

        Robot pairs closer than ``2R`` (lower index as ``robot``), pivots outside the arena (wall), and
        footprints overlapping an obstacle.  Touching is not overlap.  Sorted by robot, then other.
        """
        X = self._points(positions, "positions")
        found: list[Contact] = []
        outside = (X[:, 0] < 0.0) | (X[:, 0] > self._w) | (X[:, 1] < 0.0) | (X[:, 1] > self._h)
        found.extend(Contact(0.0, i, WALL) for i in np.flatnonzero(outside).tolist())
        if self._shapes:
            ii, kk = np.nonzero(self._obstacle_gaps(X) < 0.0)
            found.extend(Contact(0.0, i, -2 - k) for i, k in zip(ii.tolist(), kk.tolist(), strict=True))
        if X.shape[0] > 1:
            ii, jj = _close_pairs(X, 2.0 * self._r)
            found.extend(Contact(0.0, i, j) for i, j in zip(ii.tolist(), jj.tolist(), strict=True))
        return tuple(sorted(found, key=lambda c: (c.robot, c.other)))

    def robot_gaps(self, positions: FloatArray) -> FloatArray:
        """``(n,)`` surface gap from each footprint to the nearest other footprint (``inf`` for one robot).

        Negative where two footprints overlap, 0 where they touch.
        """
        X = self._points(positions, "positions")
        if X.shape[0] < 2:
            return np.full(X.shape[0], _INF)
        return _nearest_distance(X) - 2.0 * self._r

    def obstacle_gaps(self, positions: FloatArray) -> FloatArray:
        """``(n, n_obstacles)`` signed surface gap from each footprint to each obstacle (circles first).

        Negative where a footprint overlaps the obstacle.
        """
        return self._obstacle_gaps(self._points(positions, "positions"))

    def wall_gaps(self, positions: FloatArray) -> FloatArray:
        """``(n,)`` surface gap from each footprint to the walls: its pivot's distance to the arena's edge.

        Negative where the pivot has left the arena (the footprint overlaps a wall).
        """
        return self._wall_gaps(self._points(positions, "positions"))

    def clearance(self, positions: FloatArray) -> FloatArray:
        """``(n,)`` surface gap from each footprint to the nearest other footprint, obstacle or wall.

        Negative where something overlaps; 0 where touching (e.g. a pivot on the arena's edge).
        """
        X = self._points(positions, "positions")
        gap = self.point_clearance(X)
        n = X.shape[0]
        if n > 1:
            gap = np.minimum(gap, _nearest_distance(X) - 2.0 * self._r)
        return gap

    def point_clearance(self, points: FloatArray) -> FloatArray:
        """``(k,)`` gap from footprints placed at ``points`` to the obstacles and walls (robots ignored).

        ``>= 0`` exactly where a robot may stand (for sampling starts and goals).
        """
        X = self._points(points, "points")
        gap = self._wall_gaps(X)
        if self._shapes:
            gap = np.minimum(gap, self._obstacle_gaps(X).min(axis=1))
        return gap

    @staticmethod
    def _points(points: FloatArray, name: str) -> FloatArray:
        X = np.asarray(points, dtype=np.float64)
        if X.ndim != 2 or X.shape[1] != 2:
            raise ValueError(f"{name} must be (n, 2), got shape {X.shape}")
        return X


# Above this many points a k-d tree beats the all-pairs distance matrix.
_KD_TREE_N = 128


def _nearest_distance(X: FloatArray) -> FloatArray:
    """Distance from each point to its nearest other point (at least 2 points)."""
    if X.shape[0] > _KD_TREE_N:
        from scipy.spatial import cKDTree

        d, _ = cKDTree(X).query(X, k=2)
        return d[:, 1]
    dx = np.subtract.outer(X[:, 0], X[:, 0])
    dy = np.subtract.outer(X[:, 1], X[:, 1])
    d2 = dx * dx
    d2 += dy * dy
    np.fill_diagonal(d2, _INF)
    return np.sqrt(d2.min(axis=1))


def _close_pairs(X: FloatArray, dist: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``i < j`` of points strictly closer than ``dist``."""
    if X.shape[0] > _KD_TREE_N:
        from scipy.spatial import cKDTree

        pairs = cKDTree(X).query_pairs(dist, output_type="ndarray")
        i, j = pairs[:, 0], pairs[:, 1]
    else:
        i, j = np.triu_indices(X.shape[0], k=1)
    d = X[i] - X[j]
    keep = np.einsum("kj,kj->k", d, d) < dist * dist
    order = np.lexsort((j[keep], i[keep]))
    return i[keep][order], j[keep][order]


def polygon_signed_distance(X: FloatArray, hull: FloatArray) -> FloatArray:
    """Signed distance from points ``X`` to the convex polygon with counter-clockwise vertices ``hull``."""
    v0 = hull
    e = np.roll(hull, -1, axis=0) - hull
    rel = X[:, None, :] - v0[None, :, :]
    s = np.clip(np.einsum("kej,ej->ke", rel, e) / np.einsum("ej,ej->e", e, e), 0.0, 1.0)
    near = rel - s[:, :, None] * e[None, :, :]
    dist = np.sqrt(np.einsum("kej,kej->ke", near, near)).min(axis=1)
    inside = ((e[None, :, 0] * rel[:, :, 1] - e[None, :, 1] * rel[:, :, 0]) >= 0.0).all(axis=1)
    return np.where(inside, -dist, dist)
