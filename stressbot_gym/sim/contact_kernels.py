"""Compiled swept collision detection: the contacts of ``N`` swarms' steps in one pass, and free inputs.

The numba transcription of :mod:`stressbot_gym.sim.geometry`: semantics are exactly those of
:meth:`~stressbot_gym.sim.geometry.CollisionWorld.sweep` (read that module's docstring): walls one
footprint radius outside the arena, circle and convex-polygon obstacles, robot-robot times of impact,
the ``"pass"`` / ``"stop"`` modes (``"terminate"`` moves like ``"stop"``), the same event order in the
stop loop (events pop by ``(time, mover, other, other_was_moving)``), contacts reported once per pair
per step.  :func:`free_inputs` answers many collision-free-input queries with these sweeps.

Obstacle times of impact come, in ``CollisionWorld``, from pymunk's ``segment_query`` / ``point_query``.
Here they are computed by a transcription of the Chipmunk2D routines pymunk calls
(``cpShapeSegmentQuery``, ``CircleSegmentQuery``, ``cpPolyShapeSegmentQuery`` and the circle and
polygon point queries, same operation order), so the answers agree bit for bit; the tests check this
against pymunk query by query.  Polygons use the vertices in the order pymunk stores them
(``Poly.get_vertices()``, after Chipmunk's convex hull), since the face loop's order matters.

Only IEEE ``+ - * /`` and ``sqrt`` are used (no ``fastmath``, so no FMA contraction): the kernels give
the same doubles as the python code of ``geometry.py``.  The same functions run uncompiled through
``.py_func`` (the pure-python reference path, ``jit=False`` in
:class:`~stressbot_gym.batched.core.BatchedSwarms`).  The step stages that follow the sweep are in
:mod:`stressbot_gym.batched.step_kernels`.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stressbot_gym.sim._sort_kernels import insertion_sort_by
from stressbot_gym.sim.geometry import HALT_GAP, SHRINK_STEPS, SKIN, WALL, CollisionWorld
from stressbot_gym.types import FloatArray

__all__ = ["StaticWorld", "free_inputs", "free_inputs_of", "static_world", "sweep_batch"]

_MAGIC_EPSILON = 1e-5  # chipmunk_private.h MAGIC_EPSILON
_DBL_MIN = 2.2250738585072014e-308  # CPFLOAT_MIN, added in cpvnormalize against division by zero
_SMALL_N = 24  # below this the all-pairs narrow phase beats the sort-and-sweep broad phase

StaticWorld = tuple[float, float, float, FloatArray, FloatArray, FloatArray, FloatArray, np.ndarray]
"""``(w, h, R, boxes (k, 4), circles (c, 3), poly_v0 (v, 2), poly_n (v, 2), poly_start (p + 1,))``."""


def static_world(world: CollisionWorld) -> StaticWorld:
    """The kernel's flat arrays for ``world``: arena, footprint, obstacle boxes, circles, polygon planes."""
    w, h = world.arena_size
    # The grown broad-phase boxes of the single env, obstacle k in row k (circles first, then polygons).
    boxes = np.array(world.static_boxes, dtype=np.float64).reshape(-1, 4)
    circles = np.array(world.obstacles, dtype=np.float64).reshape(-1, 3)
    v0: list[tuple[float, float]] = []
    normals: list[tuple[float, float]] = []
    start = [0]
    for shape in world.obstacle_shapes[len(world.obstacles) :]:
        # Chipmunk's SetVerts: plane i has v0 = verts[i] and n = normalize(rperp(verts[i] - verts[i-1])).
        verts = [(float(p.x), float(p.y)) for p in shape.get_vertices()]
        c = len(verts)
        for i in range(c):
            ax, ay = verts[(i - 1 + c) % c]
            bx, by = verts[i]
            nx, ny = by - ay, -(bx - ax)
            s = 1.0 / (math.sqrt(nx * nx + ny * ny) + _DBL_MIN)
            v0.append((bx, by))
            normals.append((nx * s, ny * s))
        start.append(start[-1] + c)
    return (
        float(w),
        float(h),
        float(world.robot_radius),
        boxes,
        circles,
        np.array(v0, dtype=np.float64).reshape(-1, 2),
        np.array(normals, dtype=np.float64).reshape(-1, 2),
        np.array(start, dtype=np.int64),
    )


# error_model="numpy": a float division by zero gives inf / nan as in Chipmunk's C (which the single
# env calls through pymunk) instead of raising; e.g. a segment query of a very short motion
# (a few ulps, as free_inputs' shortened sweeps can be) divides by its squared length 0.
_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
# Helpers that take arrays are inlined into the kernel: a real call would pay numba's atomic
# reference counting of every array argument, which costs more than their arithmetic.
_inline = nb.njit(cache=True, nogil=True, inline="always", error_model="numpy")


@_jit
def _circle_seg(
    cx: float, cy: float, r1: float, ax: float, ay: float, bx: float, by: float, r2: float
) -> float:
    """Chipmunk's ``CircleSegmentQuery``: alpha of the hit, or -1."""
    dax = ax - cx
    day = ay - cy
    dbx = bx - cx
    dby = by - cy
    rsum = r1 + r2
    dada = dax * dax + day * day
    dadb = dax * dbx + day * dby
    dbdb = dbx * dbx + dby * dby
    qa = dada - 2.0 * dadb + dbdb
    qb = dadb - dada
    det = qb * qb - qa * (dada - rsum * rsum)
    if det >= 0.0:
        t = (-qb - math.sqrt(det)) / qa
        if 0.0 <= t and t <= 1.0:
            return t
    return -1.0


@_jit
def _circle_point(cx: float, cy: float, r: float, px: float, py: float) -> tuple[float, float, float]:
    """Chipmunk's circle point query: ``(distance, gradient x, gradient y)``."""
    dx = px - cx
    dy = py - cy
    d = math.sqrt(dx * dx + dy * dy)
    if d > _MAGIC_EPSILON:
        inv = 1.0 / d
        return d - r, dx * inv, dy * inv
    return d - r, 0.0, 1.0


@_inline
def _poly_point(
    V: FloatArray, N: FloatArray, s: int, e: int, px: float, py: float
) -> tuple[float, float, float]:
    """Chipmunk's ``cpPolyShapePointQuery`` (poly radius 0): ``(distance, gradient x, gradient y)``."""
    v0x = V[e - 1, 0]
    v0y = V[e - 1, 1]
    min_dist = math.inf
    clx = 0.0
    cly = 0.0
    cnx = 0.0
    cny = 0.0
    outside = False
    for i in range(s, e):
        v1x = V[i, 0]
        v1y = V[i, 1]
        outside = outside or (N[i, 0] * (px - v1x) + N[i, 1] * (py - v1y) > 0.0)
        dlx = v0x - v1x
        dly = v0y - v1y
        t = (dlx * (px - v1x) + dly * (py - v1y)) / (dlx * dlx + dly * dly)
        t = 1.0 if not t < 1.0 else t  # cpfmin(t, 1) then cpfmax(0, .)
        t = 0.0 if 0.0 > t else t
        qx = v1x + dlx * t
        qy = v1y + dly * t
        ex = px - qx
        ey = py - qy
        dist = math.sqrt(ex * ex + ey * ey)
        if dist < min_dist:
            min_dist = dist
            clx = qx
            cly = qy
            cnx = N[i, 0]
            cny = N[i, 1]
        v0x = v1x
        v0y = v1y
    dist = min_dist if outside else -min_dist
    if min_dist > _MAGIC_EPSILON:
        inv = 1.0 / dist
        return dist - 0.0, (px - clx) * inv, (py - cly) * inv
    return dist - 0.0, cnx, cny


@_inline
def _poly_seg(
    V: FloatArray, N: FloatArray, s: int, e: int, ax: float, ay: float, bx: float, by: float, r2: float
) -> float:
    """Chipmunk's ``cpPolyShapeSegmentQuery`` (poly radius 0): alpha of the hit, or -1."""
    count = e - s
    rsum = 0.0 + r2
    alpha = 1.0
    hit = False
    for i in range(s, e):
        nx = N[i, 0]
        ny = N[i, 1]
        an = ax * nx + ay * ny
        d = an - (V[i, 0] * nx + V[i, 1] * ny) - rsum
        if d < 0.0:
            continue
        bn = bx * nx + by * ny
        if an - bn < 10e-6 and an - bn > -10e-6:
            continue
        t = d / (an - bn)
        if t < 0.0 or 1.0 < t:
            continue
        qx = ax * (1.0 - t) + bx * t
        qy = ay * (1.0 - t) + by * t
        dt = nx * qy - ny * qx
        j = s + (i - s - 1 + count) % count
        dt_min = nx * V[j, 1] - ny * V[j, 0]
        dt_max = nx * V[i, 1] - ny * V[i, 0]
        if dt_min <= dt and dt <= dt_max:
            hit = True
            alpha = t
    if rsum > 0.0:
        for i in range(s, e):
            t = _circle_seg(V[i, 0], V[i, 1], 0.0, ax, ay, bx, by, r2)
            if t >= 0.0 and t < alpha:
                alpha = t
                hit = True
    return alpha if hit else -1.0


@_inline
def _shape_point(
    k: int, C: FloatArray, V: FloatArray, N: FloatArray, S: np.ndarray, px: float, py: float
) -> tuple[float, float, float]:
    nc = C.shape[0]
    if k < nc:
        return _circle_point(C[k, 0], C[k, 1], C[k, 2], px, py)
    j = k - nc
    return _poly_point(V, N, S[j], S[j + 1], px, py)


@_inline
def _shape_seg(
    k: int,
    C: FloatArray,
    V: FloatArray,
    N: FloatArray,
    S: np.ndarray,
    ax: float,
    ay: float,
    bx: float,
    by: float,
    radius: float,
) -> float:
    """Chipmunk's ``cpShapeSegmentQuery``: alpha 0 if ``a`` starts within ``radius``, else the shape's."""
    dist, _gx, _gy = _shape_point(k, C, V, N, S, ax, ay)
    if dist <= radius:
        return 0.0
    nc = C.shape[0]
    if k < nc:
        return _circle_seg(C[k, 0], C[k, 1], C[k, 2], ax, ay, bx, by, radius)
    j = k - nc
    return _poly_seg(V, N, S[j], S[j + 1], ax, ay, bx, by, radius)


@_inline
def _static_time(
    k: int,
    C: FloatArray,
    V: FloatArray,
    N: FloatArray,
    S: np.ndarray,
    x: float,
    y: float,
    dx: float,
    dy: float,
    stop: bool,
    r: float,
) -> float:
    """``CollisionWorld._static_time``: contact time with obstacle ``k``, or -1 for none."""
    bx = x + dx
    by = y + dy
    if stop:
        hit = _shape_seg(k, C, V, N, S, x, y, bx, by, r + SKIN)
        if hit < 0.0:
            return -1.0
        if hit > 0.0:
            hit = _shape_seg(k, C, V, N, S, x, y, bx, by, r + HALT_GAP)
            return -1.0 if hit < 0.0 or hit >= 1.0 else hit
        _d, gx, gy = _shape_point(k, C, V, N, S, x, y)
        return 0.0 if gx * dx + gy * dy < 0.0 else -1.0
    hit = _shape_seg(k, C, V, N, S, x, y, bx, by, r)
    if hit < 0.0 or hit >= 1.0:
        return -1.0
    if hit > 0.0:
        return hit
    d, gx, gy = _shape_point(k, C, V, N, S, x, y)
    if d < r:
        return -1.0
    return 0.0 if gx * dx + gy * dy < 0.0 else -1.0


@_jit
def _wall_time(x: float, y: float, dx: float, dy: float, stop: bool, w: float, h: float) -> float:
    """``CollisionWorld._wall_time``, or -1 for none (Python's ``min(t, v)`` keeps ``t`` on ties)."""
    t = math.inf
    if stop:
        g = HALT_GAP
        if dx < 0.0:
            t = 0.0 if x < SKIN else (g - x) / dx
        elif dx > 0.0:
            t = 0.0 if x > w - SKIN else (w - g - x) / dx
        if dy < 0.0:
            v = 0.0 if y < SKIN else (g - y) / dy
            t = v if v < t else t
        elif dy > 0.0:
            v = 0.0 if y > h - SKIN else (h - g - y) / dy
            t = v if v < t else t
    else:
        if x < 0.0 or x > w or y < 0.0 or y > h:
            return -1.0
        if dx < 0.0:
            t = -x / dx
        elif dx > 0.0:
            t = (w - x) / dx
        if dy < 0.0:
            v = -y / dy
            t = v if v < t else t
        elif dy > 0.0:
            v = (h - y) / dy
            t = v if v < t else t
    return t if t < 1.0 else -1.0


@_jit
def _pair_time(
    rx: float, ry: float, vx: float, vy: float, t0: float, zone2: float, hit2: float, zone_hits: bool
) -> float:
    """``geometry._pair_time``, or -1 for none."""
    ux = rx + t0 * vx
    uy = ry + t0 * vy
    b = ux * vx + uy * vy
    if b >= 0.0:
        return -1.0
    d2 = ux * ux + uy * uy
    if d2 < zone2:
        return t0 if zone_hits else -1.0
    c = d2 - hit2
    disc = b * b - (vx * vx + vy * vy) * c
    if disc <= 0.0:
        return -1.0
    t = t0 + c / (math.sqrt(disc) - b)
    return t if t < 1.0 else -1.0


@_jit
def _less(t1: float, a1: int, b1: int, m1: bool, t2: float, a2: int, b2: int, m2: bool) -> bool:
    """Python's tuple order on ``(time, mover, other, other_was_moving)``."""
    if t1 != t2:
        return t1 < t2
    if a1 != a2:
        return a1 < a2
    if b1 != b2:
        return b1 < b2
    return (not m1) and m2


@_inline
def _push(
    ht: FloatArray,
    ha: np.ndarray,
    hb: np.ndarray,
    hm: np.ndarray,
    size: int,
    t: float,
    a: int,
    b: int,
    m: bool,
) -> int:
    i = size
    ht[i] = t
    ha[i] = a
    hb[i] = b
    hm[i] = m
    while i > 0:
        p = (i - 1) // 2
        if _less(ht[i], ha[i], hb[i], hm[i], ht[p], ha[p], hb[p], hm[p]):
            ht[i], ht[p] = ht[p], ht[i]
            ha[i], ha[p] = ha[p], ha[i]
            hb[i], hb[p] = hb[p], hb[i]
            hm[i], hm[p] = hm[p], hm[i]
            i = p
        else:
            break
    return size + 1


@_inline
def _pop(ht: FloatArray, ha: np.ndarray, hb: np.ndarray, hm: np.ndarray, size: int) -> int:
    """Remove the smallest entry (it is read from index 0 before the call); returns the new size."""
    size -= 1
    ht[0] = ht[size]
    ha[0] = ha[size]
    hb[0] = hb[size]
    hm[0] = hm[size]
    i = 0
    while True:
        lo = i
        c1 = 2 * i + 1
        c2 = c1 + 1
        if c1 < size and _less(ht[c1], ha[c1], hb[c1], hm[c1], ht[lo], ha[lo], hb[lo], hm[lo]):
            lo = c1
        if c2 < size and _less(ht[c2], ha[c2], hb[c2], hm[c2], ht[lo], ha[lo], hb[lo], hm[lo]):
            lo = c2
        if lo == i:
            return size
        ht[i], ht[lo] = ht[lo], ht[i]
        ha[i], ha[lo] = ha[lo], ha[i]
        hb[i], hb[lo] = hb[lo], hb[i]
        hm[i], hm[lo] = hm[lo], hm[i]
        i = lo


@_jit
def sweep_batch(
    P: FloatArray,
    D: FloatArray,
    stop: bool,
    w: float,
    h: float,
    r: float,
    boxes: FloatArray,
    C: FloatArray,
    V: FloatArray,
    N: FloatArray,
    S: np.ndarray,
    end: FloatArray,
    frac: FloatArray,
    ncoll: np.ndarray,
    rec_t: FloatArray,
    rec_a: np.ndarray,
    rec_b: np.ndarray,
    order_state: np.ndarray,
) -> None:
    """Sweep every swarm ``e``: robots move from ``P[e]`` by ``D[e]`` (``(N, n, 2)``), contacts resolved.

    Writes ``end`` (``(N, n, 2)`` end positions), ``frac`` (``(N, n)`` completed fractions) and ``ncoll``
    (``(N,)`` contact events).  If ``rec_t`` has ``N`` rows, the contacts of swarm ``e`` (unsorted; sort
    by ``(time, robot, other)`` to get ``SweepResult.contacts``) go to ``rec_t/a/b[e, :ncoll[e]]``.
    ``order_state`` (``(N, n)`` int64, any permutations) keeps each swarm's broad-phase order between
    calls: robots move little per step, so re-sorting it by insertion is nearly linear.  The order
    only decides which pairs are tested first, never the result.
    """
    n_env, n = P.shape[0], P.shape[1]
    n_obs = boxes.shape[0]
    two_r = 2.0 * r
    if stop:
        zone2 = (two_r + SKIN) ** 2
        hit2 = (two_r + HALT_GAP) ** 2
    else:
        zone2 = two_r * two_r
        hit2 = two_r * two_r
    grow2 = 2.0 * (r + SKIN)
    cap = n * (n + n_obs + 1) + n * n + 1
    ht = np.empty(cap)
    ha = np.empty(cap, dtype=np.int64)
    hb = np.empty(cap, dtype=np.int64)
    hm = np.empty(cap, dtype=np.bool_)
    ct = np.empty(cap)
    ca = np.empty(cap, dtype=np.int64)
    cb = np.empty(cap, dtype=np.int64)
    moving = np.empty(n, dtype=np.bool_)
    active = np.empty(n, dtype=np.bool_)
    movers = np.empty(n, dtype=np.int64)  # only movers can be re-tested against a halted robot
    halt = np.empty(n)
    lox = np.empty(n)
    hix = np.empty(n)
    loy = np.empty(n)
    hiy = np.empty(n)
    record = rec_t.shape[0] == n_env
    big = n > _SMALL_N
    identity = np.arange(n)
    for e in range(n_env):
        any_move = False
        for i in range(n):
            dx = D[e, i, 0]
            dy = D[e, i, 1]
            moving[i] = dx != 0.0 or dy != 0.0
            any_move = any_move or moving[i]
            end[e, i, 0] = P[e, i, 0] + dx
            end[e, i, 1] = P[e, i, 1] + dy
            frac[e, i] = 1.0
        if not any_move:
            ncoll[e] = 0
            continue
        # -- events of the unobstructed motion
        size = 0
        for a in range(n):
            if not moving[a]:
                continue
            ax = P[e, a, 0]
            ay = P[e, a, 1]
            adx = D[e, a, 0]
            ady = D[e, a, 1]
            t = _wall_time(ax, ay, adx, ady, stop, w, h)
            if t >= 0.0:
                size = _push(ht, ha, hb, hm, size, t, a, WALL, False)
            if n_obs:
                ex = ax + adx
                ey = ay + ady
                x0, x1 = (ax, ex) if ax <= ex else (ex, ax)
                y0, y1 = (ay, ey) if ay <= ey else (ey, ay)
                for k in range(n_obs):
                    if x0 <= boxes[k, 2] and boxes[k, 0] <= x1 and y0 <= boxes[k, 3] and boxes[k, 1] <= y1:
                        t = _static_time(k, C, V, N, S, ax, ay, adx, ady, stop, r)
                        if t >= 0.0:
                            size = _push(ht, ha, hb, hm, size, t, a, -2 - k, False)
        if n > _SMALL_N:
            for i in range(n):
                px = P[e, i, 0]
                py = P[e, i, 1]
                qx = px + D[e, i, 0]
                qy = py + D[e, i, 1]
                lox[i] = min(px, qx)
                hix[i] = max(px, qx)
                loy[i] = min(py, qy)
                hiy[i] = max(py, qy)
            order = order_state[e]
            insertion_sort_by(order, lox)
        else:
            order = identity
        for oi in range(n):
            i = order[oi]
            for oj in range(oi + 1, n):
                j = order[oj]
                if n > _SMALL_N:
                    if lox[j] > hix[i] + grow2:
                        break
                    if loy[i] > hiy[j] + grow2 or loy[j] > hiy[i] + grow2:
                        continue
                mi = moving[i]
                mj = moving[j]
                if not (mi or mj):
                    continue
                # (mover, other), the lower index first when both move
                if mi and (not mj or i < j):
                    a, b, bm = i, j, mj
                else:
                    a, b, bm = j, i, mi
                rx = P[e, a, 0] - P[e, b, 0]
                ry = P[e, a, 1] - P[e, b, 1]
                vx = D[e, a, 0] - D[e, b, 0]
                vy = D[e, a, 1] - D[e, b, 1]
                bb = rx * vx + ry * vy
                if bb >= 0.0:
                    continue
                d2 = rx * rx + ry * ry
                if d2 < zone2:
                    if stop:
                        size = _push(ht, ha, hb, hm, size, 0.0, a, b, bm)
                    continue
                c = d2 - hit2
                disc = bb * bb - (vx * vx + vy * vy) * c
                if disc <= 0.0:
                    continue
                t = c / (math.sqrt(disc) - bb)
                if t < 1.0:
                    size = _push(ht, ha, hb, hm, size, t, a, b, bm)
        nc = 0
        if not stop:
            while size > 0:
                ct[nc] = ht[0]
                ca[nc] = ha[0]
                cb[nc] = hb[0]
                nc += 1
                size = _pop(ht, ha, hb, hm, size)
        else:
            # -- CollisionWorld._stop_loop
            n_movers = 0
            for i in range(n):
                active[i] = moving[i]
                halt[i] = math.nan
                if moving[i]:
                    movers[n_movers] = i
                    n_movers += 1
            while size > 0:
                t = ht[0]
                a = ha[0]
                b = hb[0]
                bm = hm[0]
                size = _pop(ht, ha, hb, hm, size)
                if not (active[a] or halt[a] == t) or (bm and not (active[b] or halt[b] == t)):
                    continue
                p0, p1 = (b, a) if 0 <= b < a else (a, b)
                seen = False
                for q in range(nc):
                    q0, q1 = (cb[q], ca[q]) if 0 <= cb[q] < ca[q] else (ca[q], cb[q])
                    if q0 == p0 and q1 == p1:
                        seen = True
                        break
                if seen:
                    continue
                ct[nc] = t
                ca[nc] = a
                cb[nc] = b
                nc += 1
                ka = active[a]
                kb = bm and active[b]
                if ka:
                    active[a] = False
                    halt[a] = t
                if kb:
                    active[b] = False
                    halt[b] = t
                for s_ in range(2):
                    k = a if s_ == 0 else b
                    if not (ka if s_ == 0 else kb):
                        continue
                    qx = P[e, k, 0] + t * D[e, k, 0]
                    qy = P[e, k, 1] + t * D[e, k, 1]
                    for mi in range(n_movers):
                        m = movers[mi]
                        if not active[m]:
                            continue
                        # broad phase (n > _SMALL_N only): the halt point is far from m's whole path
                        if big and (
                            qx < lox[m] - grow2
                            or qx > hix[m] + grow2
                            or qy < loy[m] - grow2
                            or qy > hiy[m] + grow2
                        ):
                            continue
                        tm = _pair_time(
                            P[e, m, 0] - qx, P[e, m, 1] - qy, D[e, m, 0], D[e, m, 1], t, zone2, hit2, True
                        )
                        if tm >= 0.0:
                            size = _push(ht, ha, hb, hm, size, tm, m, k, False)
            for i in range(n):
                if moving[i] and not active[i]:
                    t = halt[i]
                    end[e, i, 0] = P[e, i, 0] + t * D[e, i, 0]
                    end[e, i, 1] = P[e, i, 1] + t * D[e, i, 1]
                    frac[e, i] = t
        ncoll[e] = nc
        if record:
            for q in range(nc):
                rec_t[e, q] = ct[q]
                rec_a[e, q] = ca[q]
                rec_b[e, q] = cb[q]


@_jit
def _stop_contacts(
    P: FloatArray,
    D: FloatArray,
    w: float,
    h: float,
    r: float,
    boxes: FloatArray,
    C: FloatArray,
    V: FloatArray,
    N: FloatArray,
    S: np.ndarray,
    record: bool,
) -> tuple[np.ndarray, FloatArray]:
    """:func:`sweep_batch` of ``"stop"`` motions ``D`` from ``P`` for their contacts only:
    ``(ncoll (R,), earliest contact time (R,))`` (the time is ``inf`` without a contact, and only
    computed with ``record``)."""
    R, n = P.shape[0], P.shape[1]
    cap = n * (n + boxes.shape[0] + 1) + n * n + 1
    end = np.empty((R, n, 2))
    frac = np.empty((R, n))
    ncoll = np.empty(R, dtype=np.int64)
    rows = R if record else 0
    rec_t = np.empty((rows, cap))
    rec_a = np.empty((rows, cap), dtype=np.int64)
    rec_b = np.empty((rows, cap), dtype=np.int64)
    order = np.empty((R, n), dtype=np.int64)
    for k in range(R):
        for i in range(n):
            order[k, i] = i
    sweep_batch(P, D, True, w, h, r, boxes, C, V, N, S, end, frac, ncoll, rec_t, rec_a, rec_b, order)
    first = np.full(R, math.inf)
    if record:
        for k in range(R):
            for q in range(ncoll[k]):
                t = rec_t[k, q]
                first[k] = t if t < first[k] else first[k]
    return ncoll, first


@_jit
def free_inputs(
    P: FloatArray,
    cos_sin: FloatArray,
    members: np.ndarray,
    row_env: np.ndarray,
    row_group: np.ndarray,
    u: FloatArray,
    w: float,
    h: float,
    r: float,
    boxes: FloatArray,
    C: FloatArray,
    V: FloatArray,
    N: FloatArray,
    S: np.ndarray,
    out: FloatArray,
) -> None:
    """:func:`stressbot_gym.options.arithmetic.free_input` for many queries at once, the same doubles.

    Query ``k`` drives the members of group ``row_group[k]`` (``members`` ``(m, n)`` bool) of swarm
    ``row_env[k]`` (``P``, ``cos_sin``: ``(N, n, 2)``) by ``u[k]`` and writes to ``out[k]`` the largest
    contact-free ``u' <= u[k]``: the earliest ``"stop"`` contact time ``t*`` gives ``u t* - SKIN``,
    then bisection while a grazing contact still registers.  Every sweep is :func:`sweep_batch`
    (the first two passes over all pending queries in one call each), so the contact semantics are
    the single env's by construction.
    """
    R = row_env.shape[0]
    n = P.shape[1]
    Pk = np.empty((R, n, 2))
    unit = np.empty((R, n, 2))
    for k in range(R):
        e = row_env[k]
        g = row_group[k]
        for i in range(n):
            Pk[k, i, 0] = P[e, i, 0]
            Pk[k, i, 1] = P[e, i, 1]
            # as np.where(members[:, None], cos_sin, 0.0)
            unit[k, i, 0] = cos_sin[e, i, 0] if members[g, i] else 0.0
            unit[k, i, 1] = cos_sin[e, i, 1] if members[g, i] else 0.0
    D = np.empty((R, n, 2))
    for k in range(R):
        for i in range(n):
            D[k, i, 0] = u[k] * unit[k, i, 0]
            D[k, i, 1] = u[k] * unit[k, i, 1]
    ncoll, first = _stop_contacts(Pk, D, w, h, r, boxes, C, V, N, S, True)
    hi = np.empty(R)
    pending = np.zeros(R, dtype=np.bool_)
    for k in range(R):
        uk = u[k]
        if not uk > 0.0:
            out[k] = 0.0 if 0.0 > uk else uk  # max(u, 0.0)
        elif ncoll[k] == 0:
            out[k] = uk
        else:
            x = uk * first[k] - SKIN
            x = 0.0 if 0.0 > x else x  # max(x, 0.0)
            if x == 0.0:
                out[k] = x
            else:
                hi[k] = x
                pending[k] = True
    idx = np.flatnonzero(pending)
    if idx.size == 0:
        return
    P2 = np.empty((idx.size, n, 2))
    D2 = np.empty((idx.size, n, 2))
    for j in range(idx.size):
        k = idx[j]
        for i in range(n):
            P2[j, i, 0] = Pk[k, i, 0]
            P2[j, i, 1] = Pk[k, i, 1]
            D2[j, i, 0] = hi[k] * unit[k, i, 0]
            D2[j, i, 1] = hi[k] * unit[k, i, 1]
    ncoll2, _first = _stop_contacts(P2, D2, w, h, r, boxes, C, V, N, S, False)
    P1 = np.empty((1, n, 2))
    D1 = np.empty((1, n, 2))
    for j in range(idx.size):
        k = idx[j]
        if ncoll2[j] == 0:
            out[k] = hi[k]
            continue
        # a grazing contact: bisect one query at a time (rare)
        lo = 0.0
        top = hi[k]
        for i in range(n):
            P1[0, i, 0] = Pk[k, i, 0]
            P1[0, i, 1] = Pk[k, i, 1]
        for _ in range(SHRINK_STEPS):
            mid = 0.5 * (lo + top)
            for i in range(n):
                D1[0, i, 0] = mid * unit[k, i, 0]
                D1[0, i, 1] = mid * unit[k, i, 1]
            nc, _f = _stop_contacts(P1, D1, w, h, r, boxes, C, V, N, S, False)
            if nc[0] > 0:
                top = mid
            else:
                lo = mid
        out[k] = lo


def free_inputs_of(
    static: StaticWorld,
    P: FloatArray,
    cos_sin: FloatArray,
    members: np.ndarray,
    row_env: np.ndarray,
    row_group: np.ndarray,
    u: FloatArray,
    jit: bool = True,
) -> FloatArray:
    """:func:`free_inputs` of the queries ``(row_env[k], row_group[k], u[k])`` in the swarms ``P``,
    ``cos_sin`` ``(N, n, 2)`` of one static world: the ``(R,)`` collision-free inputs, the same doubles
    as :func:`stressbot_gym.options.arithmetic.free_input`.  ``jit=False`` runs the pure-Python kernel
    (the reference path)."""
    out = np.empty(len(row_env))
    fn = free_inputs if jit else free_inputs.py_func
    fn(
        np.ascontiguousarray(P, dtype=np.float64),
        np.ascontiguousarray(cos_sin, dtype=np.float64),
        np.ascontiguousarray(members, dtype=np.bool_),
        np.asarray(row_env, dtype=np.int64),
        np.asarray(row_group, dtype=np.int64),
        np.asarray(u, dtype=np.float64),
        *static,
        out,
    )
    return out
