"""Compiled evaluation of NC's lattice relaxation for the large-swarm (adjoint) path (docs/scale.md).

At n = 126 the augmented Lagrangian spends 80 % of a solve in about 5,600 evaluations of the
relaxed residual and its vector-Jacobian product.  The numpy version makes a dozen passes over
``(k, n)`` temporaries per evaluation; these kernels make one forward and one backward pass, and
carry every robot's heading as a unit vector that a step rotates by one ``(cos phi, sin phi)``
pair, instead of two trigonometric calls per robot and step on the summed angle.  That is also more
accurate: numpy's angle sums reach thousands of radians at n = 254 and lose about 3e-10 of the
residual, the rotations 5e-13 (against a long-double reference; ``tests/planning/test_nc_scale.py``).
The product sums the same terms in another order.  Plans are polished on the true model and
replay-verified either way.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stressbot_gym.sim._sort_kernels import insertion_sort_by
from stressbot_gym.types import FloatArray

__all__ = ["clearance_penalty", "path_vjp", "relaxed_forward", "relaxed_vjp"]

TWO_PI = 2.0 * math.pi

_jit = nb.njit(cache=True, nogil=True, error_model="numpy")


@_jit
def relaxed_forward(
    phi: FloatArray,
    w: FloatArray,
    member: FloatArray,
    headings: FloatArray,
    starts: FloatArray,
    goals: FloatArray,
    r: float,
    lattice: float,
    C: FloatArray,
    S: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    F: FloatArray,
) -> None:
    """Residual ``F`` (2n,) of the relaxation at ``(phi, w)``; fills the buffers the product needs.

    ``C, S`` (k, n): a member's unit heading at each step (0 for non-members); ``cx, cy`` (k, n):
    each robot's summed displacement up to and including each step.
    """
    k, n = member.shape
    # Every non-member of a step turns by the same phi, so the headings are carried as unit vectors
    # and rotated by one (cos, sin) pair per step instead of two trigonometric calls per robot.
    ex = np.cos(headings)
    ey = np.sin(headings)
    tx = np.zeros(n)
    ty = np.zeros(n)
    for s in range(k):
        drive = r * phi[s] + lattice * w[s]
        turn = phi[s] % TWO_PI
        cp = math.cos(turn)
        sp = math.sin(turn)
        for j in range(n):
            if member[s, j] != 0.0:
                C[s, j] = ex[j]
                S[s, j] = ey[j]
                tx[j] += ex[j] * drive
                ty[j] += ey[j] * drive
            else:
                C[s, j] = 0.0
                S[s, j] = 0.0
                x = ex[j]
                ex[j] = x * cp - ey[j] * sp
                ey[j] = x * sp + ey[j] * cp
            cx[s, j] = tx[j]
            cy[s, j] = ty[j]
    for j in range(n):
        F[2 * j] = starts[j, 0] + tx[j] - goals[j, 0]
        F[2 * j + 1] = starts[j, 1] + ty[j] - goals[j, 1]


@_jit
def relaxed_vjp(
    v: FloatArray,
    member: FloatArray,
    r: float,
    lattice: float,
    C: FloatArray,
    S: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    out: FloatArray,
) -> None:
    """``out = J(phi, w)^T v`` (2k,) from the buffers of :func:`relaxed_forward` at ``(phi, w)``.

    A step's ``w`` drives its members along their headings; its ``phi`` drives them by ``r phi``
    too and turns every non-member, which rotates the rest of that robot's path by 90 degrees.
    """
    k, n = member.shape
    for s in range(k):
        gd = 0.0
        grot = 0.0
        for j in range(n):
            vx = v[2 * j]
            vy = v[2 * j + 1]
            if member[s, j] != 0.0:
                gd += C[s, j] * vx + S[s, j] * vy
            else:
                rx = cx[k - 1, j] - cx[s, j]
                ry = cy[k - 1, j] - cy[s, j]
                grot += rx * vy - ry * vx
        out[s] = grot + r * gd
        out[k + s] = lattice * gd


@_jit
def clearance_penalty(
    starts: FloatArray,
    member: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    dist: float,
    samples: int,
    box: FloatArray,
    circles: FloatArray,
    gx: FloatArray,
    gy: FloatArray,
) -> float:
    """``sum (dist - |p_i - p_j|)^2`` over close pairs, plus the moving pivots' squared violations.

    Sampled at ``samples`` evenly spaced points of every step (a member moves on a straight line
    during its step, a non-member stands), over the pairs with at least one member of that step.
    The moving pivots are also kept inside ``box[j] = (x_lo, x_hi, y_lo, y_hi)`` (``(n, 4)``, one
    per robot; ``(0, 4)``: no box) and ``circles[c, 2]`` from the centre ``circles[c, :2]``
    (``(0, 3)``: none), each violation squared.
    ``gx, gy`` (k, n) are filled with the gradient with respect to ``cx, cy`` (the positions after
    every step).
    """
    k, n = member.shape
    walls = box.shape[0] == n
    d2 = dist * dist
    pen = 0.0
    ax = np.empty(n)
    ay = np.empty(n)
    bx = np.empty(n)
    by = np.empty(n)
    reach = np.empty(n)
    lo = np.empty(n)
    order = np.arange(n)
    for s in range(k):
        for j in range(n):
            gx[s, j] = 0.0
            gy[s, j] = 0.0
    for s in range(k):
        for j in range(n):
            bx[j] = starts[j, 0] + cx[s, j]
            by[j] = starts[j, 1] + cy[s, j]
            if member[s, j] != 0.0:
                ax[j] = starts[j, 0] + (cx[s - 1, j] if s > 0 else 0.0)
                ay[j] = starts[j, 1] + (cy[s - 1, j] if s > 0 else 0.0)
            else:
                ax[j] = bx[j]
                ay[j] = by[j]
            rx = bx[j] - ax[j]
            ry = by[j] - ay[j]
            reach[j] = math.sqrt(rx * rx + ry * ry)
            lo[j] = ax[j] - reach[j]
        # Sweep and prune along x: a pair can come within dist during the step only if the x
        # intervals [ax - reach, ax + reach] of its pivots overlap by dist.
        insertion_sort_by(order, lo)
        for qa in range(n):
            a = order[qa]
            top = ax[a] + reach[a] + dist
            for qb in range(qa + 1, n):
                b = order[qb]
                if lo[b] > top:
                    break
                if member[s, a] != 0.0:
                    j, i = a, b
                elif member[s, b] != 0.0:
                    j, i = b, a
                else:
                    continue
                # Pairs that stay apart whatever the sample: most of them, in a sparse swarm.
                ex = ax[j] - ax[i]
                ey = ay[j] - ay[i]
                lim = dist + reach[j] + reach[i]
                if ex * ex + ey * ey >= lim * lim:
                    continue
                for q in range(1, samples + 1):
                    t = q / samples
                    dx = ax[j] + t * (bx[j] - ax[j]) - ax[i] - t * (bx[i] - ax[i])
                    dy = ay[j] + t * (by[j] - ay[j]) - ay[i] - t * (by[i] - ay[i])
                    e2 = dx * dx + dy * dy
                    if e2 >= d2:
                        continue
                    e = math.sqrt(e2)
                    gap = dist - e
                    pen += gap * gap
                    # d/dp_j of gap^2 is -2 gap (p_j - p_i) / |p_j - p_i|, and d/dp_i its opposite
                    cg = -2.0 * gap / max(e, 1e-9)
                    if s > 0:
                        gx[s - 1, j] += (1.0 - t) * cg * dx
                        gy[s - 1, j] += (1.0 - t) * cg * dy
                    gx[s, j] += t * cg * dx
                    gy[s, j] += t * cg * dy
                    if member[s, i] != 0.0:
                        if s > 0:
                            gx[s - 1, i] -= (1.0 - t) * cg * dx
                            gy[s - 1, i] -= (1.0 - t) * cg * dy
                        gx[s, i] -= t * cg * dx
                        gy[s, i] -= t * cg * dy
                    else:
                        gx[s, i] -= cg * dx
                        gy[s, i] -= cg * dy
        if not walls and circles.shape[0] == 0:
            continue
        for j in range(n):
            if member[s, j] == 0.0:
                continue
            for q in range(1, samples + 1):
                t = q / samples
                px = ax[j] + t * (bx[j] - ax[j])
                py = ay[j] + t * (by[j] - ay[j])
                fx = 0.0
                fy = 0.0
                if walls:
                    ox = min(px - box[j, 0], 0.0) + max(px - box[j, 1], 0.0)
                    oy = min(py - box[j, 2], 0.0) + max(py - box[j, 3], 0.0)
                    pen += ox * ox + oy * oy
                    fx += 2.0 * ox
                    fy += 2.0 * oy
                for c in range(circles.shape[0]):
                    dx = px - circles[c, 0]
                    dy = py - circles[c, 1]
                    rad = circles[c, 2]
                    e2 = dx * dx + dy * dy
                    if e2 >= rad * rad:
                        continue
                    e = math.sqrt(e2)
                    gap = rad - e
                    pen += gap * gap
                    cc = -2.0 * gap / max(e, 1e-9)
                    fx += cc * dx
                    fy += cc * dy
                if s > 0:
                    gx[s - 1, j] += (1.0 - t) * fx
                    gy[s - 1, j] += (1.0 - t) * fy
                gx[s, j] += t * fx
                gy[s, j] += t * fy
    return pen


@_jit
def path_vjp(
    gx: FloatArray,
    gy: FloatArray,
    member: FloatArray,
    C: FloatArray,
    S: FloatArray,
    cx: FloatArray,
    cy: FloatArray,
    r: float,
    lattice: float,
    out: FloatArray,
) -> None:
    """``out`` (2k,): the gradient in ``(phi, w)`` of a function of every step's positions.

    ``gx, gy`` (k, n) are its gradient with respect to ``cx, cy`` (from :func:`relaxed_forward`).
    A step's drive moves its members' positions from that step on; its turn rotates every
    non-member's later displacements, ``c(s') - c(s)`` for ``s' > s``, by 90 degrees.  Suffix sums
    of the gradient (``G``) and of ``c x g`` (``X``) make that one backward pass.
    :func:`relaxed_vjp` is the case with a gradient on the final positions only.
    """
    k, n = member.shape
    Gx = np.zeros(n)
    Gy = np.zeros(n)
    X = np.zeros(n)
    for s in range(k - 1, -1, -1):
        gd = 0.0
        grot = 0.0
        for j in range(n):
            if member[s, j] != 0.0:
                Gx[j] += gx[s, j]
                Gy[j] += gy[s, j]
                X[j] += cx[s, j] * gy[s, j] - cy[s, j] * gx[s, j]
                gd += C[s, j] * Gx[j] + S[s, j] * Gy[j]
            else:
                grot += X[j] - (cx[s, j] * Gy[j] - cy[s, j] * Gx[j])
                Gx[j] += gx[s, j]
                Gy[j] += gy[s, j]
                X[j] += cx[s, j] * gy[s, j] - cy[s, j] * gx[s, j]
        out[s] = grot + r * gd
        out[k + s] = lattice * gd
