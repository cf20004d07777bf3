"""Compiled evaluation of NC's lattice relaxation for the large-swarm (adjoint) path (issue 14).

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

from stressbot_gym.types import FloatArray

__all__ = ["relaxed_forward", "relaxed_vjp"]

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
