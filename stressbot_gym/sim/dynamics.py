"""Discrete-time MicroStressBot swarm dynamics, paper eq. (2).

At each step one group is active.  Its members drive forward by ``u`` along
their heading; every other robot turns in place (counter-clockwise) by
``u / r_j``.  ``u >= 0``: no reverse, no counter-turn.

The paper writes "r = 0.05 rad/step"; this module follows eq. (2) literally,
``dtheta = u / r``, so with ``r = 0.05`` one unit of ``u`` turns a non-member
by 20 rad.  ``r`` is per robot.

Everything is float64 and vectorised over robots.  Headings are kept in
``[0, 2*pi)``.
"""

from __future__ import annotations

import numpy as np

from stressbot_gym.types import BoolArray, FloatArray, GroupMatrix

TWO_PI = 2.0 * np.pi


def as_radii(turning_radius: float | np.ndarray, n_robots: int) -> FloatArray:
    """Broadcast a scalar or per-robot turning radius to a validated ``(n,)`` array."""
    r = np.broadcast_to(np.asarray(turning_radius, dtype=np.float64), (n_robots,)).copy()
    if not np.all(np.isfinite(r)) or np.any(r <= 0):
        raise ValueError(f"turning_radius must be finite and > 0, got {turning_radius!r}")
    return r


def actuation(members: BoolArray, u: float, turning_radius: FloatArray) -> tuple[FloatArray, FloatArray]:
    """Per-robot ``(drive, dtheta)`` of an exact step: members drive ``u``, the others turn ``u / r_j``.

    Every model of the robots (exact, PFSM-decoded, noisy) reduces a step to
    these two ``(n,)`` arrays; :func:`apply` turns them into motion.
    """
    drive = np.where(members, u, 0.0)
    dtheta = np.where(members, 0.0, u / turning_radius)
    return drive, dtheta


def displacements(headings: FloatArray, drive: FloatArray) -> FloatArray:
    """``(n, 2)`` forward displacement ``drive_j * (cos theta_j, sin theta_j)``."""
    return drive[:, None] * np.stack((np.cos(headings), np.sin(headings)), axis=1)


def apply(
    positions: FloatArray, headings: FloatArray, drive: FloatArray, dtheta: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """New ``(positions, headings)`` after driving ``drive`` then turning ``dtheta`` (no collisions)."""
    return positions + displacements(headings, drive), np.mod(headings + dtheta, TWO_PI)


def step(
    positions: FloatArray,
    headings: FloatArray,
    members: BoolArray,
    u: float,
    turning_radius: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """One collision-free step of eq. (2). Returns new ``(positions, headings)``; inputs are not modified."""
    drive, dtheta = actuation(members, u, turning_radius)
    return apply(positions, headings, drive, dtheta)


def rollout(
    positions: FloatArray,
    headings: FloatArray,
    groups: GroupMatrix,
    sequence: np.ndarray,
    u: np.ndarray,
    turning_radius: float | np.ndarray,
) -> tuple[FloatArray, FloatArray]:
    """Collision-free trajectory of an activation sequence.

    Returns ``(P, H)`` with ``P`` of shape ``(k+1, n, 2)`` and ``H`` of shape
    ``(k+1, n)``; row 0 is the start.  Computed step by step with :func:`step`,
    so it agrees bit for bit with the environment's dynamics in ``"pass"`` mode.
    """
    sequence = np.asarray(sequence, dtype=np.int64)
    u = np.asarray(u, dtype=np.float64)
    if sequence.shape != u.shape or sequence.ndim != 1:
        raise ValueError(f"sequence and u must be 1-D of equal length, got {sequence.shape} and {u.shape}")
    n = positions.shape[0]
    r = as_radii(turning_radius, n)
    member = np.asarray(groups, dtype=bool)
    P = np.empty((len(u) + 1, n, 2))
    H = np.empty((len(u) + 1, n))
    P[0], H[0] = positions, headings
    for k, (g, uk) in enumerate(zip(sequence, u, strict=True)):
        P[k + 1], H[k + 1] = step(P[k], H[k], member[g], float(uk), r)
    return P, H


def travel(groups: GroupMatrix, sequence: np.ndarray, u: np.ndarray) -> float:
    """Total distance driven by all robots, ``sum_k |group nu_k| * u_k`` (the objective of eq. 8)."""
    sizes = np.asarray(groups, dtype=np.int64).sum(axis=1)
    return float(np.dot(sizes[np.asarray(sequence, dtype=np.int64)], np.asarray(u, dtype=np.float64)))
