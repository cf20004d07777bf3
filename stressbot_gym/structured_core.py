"""The arithmetic behind the RL options of :mod:`stressbot_gym.structured` (no gymnasium here).

Owns three things, each a pure function so that a batched vector env or a planner can reuse them:

* the **structured action** ``(group, c, phi)`` for robots that share one turning radius ``r``:
  ``u = 2 pi r c + r phi`` (:func:`structured_input`).  Members of the group drive ``u``; every other
  robot turns by ``u / r = 2 pi c + phi``, i.e. by exactly ``phi`` modulo ``2 pi``.  So ``phi`` picks
  the non-members' heading change and ``c`` (whole turns) adds ``2 pi r`` of drive per turn without
  changing any heading.  ``c`` is clipped to the largest count that keeps ``u <= u_max``
  (:func:`max_turns`): asking for more turns than fit in one step gives as many as fit, never a
  different heading change.
* the **collision-free input** of a group (:func:`free_input`): the largest ``u' <= u`` whose swept
  motion has no contact, from the env's own :class:`~stressbot_gym.sim.geometry.CollisionWorld`.
* the **reward terms** of the reward options: a goal-distance potential for potential-based
  shaping (:func:`goal_potential`) and the paper's effort (eq. 8's objective, :func:`paper_effort`).
"""

from __future__ import annotations

import math

import numpy as np

from stressbot_gym.sim.geometry import SHRINK_STEPS, SKIN, CollisionWorld
from stressbot_gym.types import FloatArray

__all__ = [
    "common_radius",
    "free_input",
    "goal_potential",
    "max_turns",
    "paper_effort",
    "structured_input",
]

TWO_PI = 2.0 * math.pi
# Relative slack when counting whole turns in u_max: r = u_max / (2 pi) must allow exactly one turn
# although u_max / (2 pi r) rounds to 0.9999999999999999.
_TURN_SLACK = 1e-12


def common_radius(turning_radius: FloatArray | float) -> float:
    """The one turning radius ``r`` shared by every robot [length units / rad].

    Raises ``ValueError`` for per-robot radii: ``phi`` is then a different angle for each robot and the
    structured action is not defined.
    """
    r = np.asarray(turning_radius, dtype=np.float64).reshape(-1)
    if r.size == 0 or not np.all(r == r[0]):
        raise ValueError(
            "the structured action needs one turning radius shared by every robot, got per-robot radii "
            f"{r.tolist()}; use the native (group, u) action or an adapter of wrappers.py instead"
        )
    if not (math.isfinite(r[0]) and r[0] > 0):
        raise ValueError(f"turning radius must be finite and > 0, got {r[0]!r}")
    return float(r[0])


def max_turns(r: float, u_max: float, phi: float = 0.0) -> int:
    """The most whole turns ``c`` with ``2 pi r c + r phi <= u_max`` (0 if ``r phi`` alone fills it)."""
    room = (u_max - r * phi) / (TWO_PI * r)
    return max(math.floor(room * (1.0 + _TURN_SLACK) + _TURN_SLACK), 0)


def structured_input(c: int, phi: float, r: float, u_max: float) -> tuple[float, int]:
    """``(u, c_used)``: the input ``u = 2 pi r c_used + r phi`` with ``c_used = min(c, max_turns)``.

    ``phi`` in ``[0, 2 pi)`` [rad] is the heading change of every non-member; ``c >= 0`` whole turns.
    Raises ``ValueError`` when ``r phi > u_max`` (that heading change does not fit in one step), for a
    negative ``c`` or a ``phi`` outside ``[0, 2 pi)``.
    """
    if c < 0:
        raise ValueError(f"whole turns c must be >= 0, got {c}")
    if not (0.0 <= phi < TWO_PI):
        raise ValueError(f"heading change phi must be in [0, 2 pi), got {phi!r}")
    if r * phi > u_max:
        raise ValueError(
            f"heading change phi = {phi:.6g} rad needs u = r phi = {r * phi:.6g} > u_max = {u_max:.6g}; "
            f"with r = {r:.6g} only phi <= {u_max / r:.6g} rad fits in one step"
        )
    c_used = min(int(c), max_turns(r, u_max, phi))
    u = TWO_PI * r * c_used + r * phi
    # The float sum can land one ulp above u_max; the env rejects u > u_max.
    return min(u, u_max), c_used


def free_input(
    world: CollisionWorld,
    positions: FloatArray,
    cos_sin: FloatArray,
    members: np.ndarray,
    u: float,
) -> float:
    """The largest ``u' in [0, u]`` for which driving ``members`` by ``u'`` has no contact.

    ``positions`` ``(n, 2)``, ``cos_sin`` ``(n, 2)`` the headings' cos and sin, ``members`` ``(n,)``
    bool.  Uses ``world.sweep`` in ``"stop"`` mode: the earliest contact time ``t*`` of the full motion
    gives ``u t*``, less a margin of ``SKIN`` so the shortened motion ends strictly before touching;
    a grazing contact that still registers is removed by bisection.  A member already in contact and
    driving into it gives 0.
    """
    if u <= 0.0 or not np.any(members):
        return float(max(u, 0.0))
    unit = np.where(np.asarray(members, dtype=bool)[:, None], cos_sin, 0.0)
    sweep = world.sweep(positions, u * unit, "stop")
    if not sweep.contacts:
        return float(u)
    t_first = sweep.contacts[0].time
    lo, hi = 0.0, max(u * t_first - SKIN, 0.0)
    if hi == 0.0 or not world.sweep(positions, hi * unit, "stop").contacts:
        return hi
    for _ in range(SHRINK_STEPS):
        mid = 0.5 * (lo + hi)
        if world.sweep(positions, mid * unit, "stop").contacts:
            hi = mid
        else:
            lo = mid
    return lo


def goal_potential(positions: FloatArray, goals: FloatArray, unit: float) -> FloatArray:
    """``Phi = -sum_j |goal_j - p_j| / unit`` over the last two axes (``(..., n, 2)`` -> ``(...)``).

    Potential of the shaping term ``F = gamma Phi(s') - Phi(s)`` (Ng, Harada, Russell 1999), which
    leaves the optimal policy unchanged.
    """
    d = np.asarray(goals, dtype=np.float64) - np.asarray(positions, dtype=np.float64)
    return -np.hypot(d[..., 0], d[..., 1]).sum(axis=-1) / unit


def paper_effort(n_members: int | FloatArray, u: float | FloatArray) -> float | FloatArray:
    """Eq. (8)'s per-step objective ``sum_j alpha_{g,j} u = |G_g| u``: the commanded drive of the members."""
    return n_members * u
