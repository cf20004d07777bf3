"""The compiled step stages after the contact sweep, one definition for the single and the batched env.

Each stage is written once, here, and runs on ``(N, ...)`` arrays: the batched env
(:class:`~stressbot_gym.batched.core.BatchedSwarms`) calls the kernels on its ``N`` swarms, and the
single env (:class:`~stressbot_gym.envs.stressbot.StressBotEnv`) on 1-row views of its one swarm,
a whole step in one call (:func:`step_single`).  The stages, in step order:

* actuation (:func:`actuate_exact`: eq. (2) of the exact path; :func:`displace`: the swept
  displacements ``drive * (cos, sin)`` of any actuation);
* the contact sweep (:func:`stressbot_gym.sim.contact_kernels.sweep_batch`);
* the per-robot pass (:func:`post_step`): headings, their cosines and sines, realised drives, goal
  distances and the float32 observation rows (:func:`observe` writes the same rows at a reset);
* the sums over robots (:func:`row_sums`, numpy's pairwise summation) and the reward parts, their
  sum and the termination flags (:func:`rewards`).

The numpy functions :func:`actuation_tables` (eq. (2) per group, prepared once per env),
:func:`heading_cos_sin` and :func:`goal_distances` (the reset's features) are shared the same way.
Every kernel gives numpy's doubles (IEEE ``+ - * /``, libm's ``cos``, ``sin``, ``hypot``, numpy's
``mod`` and pairwise sums, Python's ``sum`` of the reward parts; no ``fastmath``); the independent
numpy / pymunk reference step in ``tests/envs/test_step_kernel.py`` checks this step by step.
``.py_func`` of every kernel is the pure-python reference path
(``jit=False`` in :class:`~stressbot_gym.batched.core.BatchedSwarms`).

This module does not import gymnasium.
"""

from __future__ import annotations

import math
import sys

import numba as nb
import numpy as np

from stressbot_gym.sim.contact_kernels import StaticWorld, sweep_batch
from stressbot_gym.types import FloatArray

__all__ = [
    "COMPENSATED_SUM",
    "actuate_exact",
    "actuation_tables",
    "displace",
    "goal_distances",
    "heading_cos_sin",
    "observe",
    "post_step",
    "rewards",
    "row_sums",
    "step_single",
]

COMPENSATED_SUM: bool = sys.version_info >= (3, 12)
"""Whether :func:`rewards` adds the parts with Neumaier compensation: Python 3.12's ``sum`` of floats
does, earlier versions add left to right, and the reward is defined as ``sum(parts)``."""

# error_model="numpy": a float division gives inf / nan as numpy does instead of raising.
_jit = nb.njit(cache=True, nogil=True, error_model="numpy")
# Helpers that take arrays are inlined into the kernels: a real call would pay numba's atomic
# reference counting of every array argument, which costs more than their arithmetic.
_inline = nb.njit(cache=True, nogil=True, inline="always", error_model="numpy")


# ---------------------------------------------------------------------------------------- actuation
def actuation_tables(members: np.ndarray, turning_radius: FloatArray) -> tuple[FloatArray, FloatArray]:
    """The ``(m, n)`` per-group tables of eq. (2) that :func:`actuate_exact` reads.

    ``drive_unit`` is 1.0 for members and 0.0 for the others, ``turn_radius`` ``inf`` for members and
    the robot's ``r`` for the others, so ``u * drive_unit[g]`` and ``u / turn_radius[g]`` are the
    doubles of :func:`stressbot_gym.sim.dynamics.actuation` (``u * 0.0``, ``u / inf == 0.0``).
    ``members`` is ``(m, n)`` bool, ``turning_radius`` ``(n,)``.
    """
    m = np.asarray(members, dtype=bool)
    return m.astype(np.float64), np.where(m, np.inf, turning_radius)


@_inline
def _actuate(
    e: int, g: int, u: float, drive_unit: FloatArray, turn_radius: FloatArray, drive: FloatArray,
    dtheta: FloatArray,
) -> None:  # fmt: skip
    """Eq. (2) of swarm ``e``: ``drive = u * unit[g]``, ``dtheta = u / radius[g]`` (``u / inf == 0``)."""
    for j in range(drive.shape[1]):
        drive[e, j] = u * drive_unit[g, j]
        dtheta[e, j] = u / turn_radius[g, j]


@_inline
def _displace(e: int, drive: FloatArray, cos_sin: FloatArray, disp: FloatArray) -> None:
    """The swept displacements of swarm ``e``: ``disp = drive * (cos, sin)``."""
    for j in range(drive.shape[1]):
        disp[e, j, 0] = drive[e, j] * cos_sin[e, j, 0]
        disp[e, j, 1] = drive[e, j] * cos_sin[e, j, 1]


@_jit
def actuate_exact(
    group: np.ndarray,
    u: FloatArray,
    drive_unit: FloatArray,
    turn_radius: FloatArray,
    cos_sin: FloatArray,
    drive: FloatArray,
    dtheta: FloatArray,
    disp: FloatArray,
) -> None:
    """Eq. (2) of the exact path for every swarm, as the single env's step: ``drive = u * unit[g]``,
    ``dtheta = u / radius[g]`` (``u / inf == 0`` for members), ``disp = drive * (cos, sin)``.

    ``drive_unit`` and ``turn_radius``: :func:`actuation_tables`."""
    for e in range(u.shape[0]):
        _actuate(e, group[e], u[e], drive_unit, turn_radius, drive, dtheta)
        _displace(e, drive, cos_sin, disp)


@_jit
def displace(drive: FloatArray, cos_sin: FloatArray, disp: FloatArray) -> None:
    """``disp = drive * (cos, sin)`` for every swarm: the sweep's input for a drive of the uncertainty
    path (which :func:`actuate_exact` writes itself on the exact path)."""
    for e in range(drive.shape[0]):
        _displace(e, drive, cos_sin, disp)


# ---------------------------------------------------------------------------------------- observation
@_inline
def _observe_robot(
    e: int, j: int, px: float, py: float, c: float, s: float, gx: float, gy: float, goal_obs: FloatArray,
    sx: float, sy: float, wx: float, wy: float, clip: bool, out_obs: np.ndarray,
) -> None:  # fmt: skip
    """Robot ``j``'s 8 float32 features (``OBS_FEATURES``), ``g = goal - p``, to ``out_obs[e, 8j:8j+8]``."""
    k = 8 * j
    vals = (px * sx - 1.0, py * sy - 1.0, c, s, goal_obs[e, j, 0], goal_obs[e, j, 1], gx / wx, gy / wy)
    for q in range(8):
        v = np.float32(vals[q])
        if clip:
            v = np.float32(-1.0) if v < -1.0 else v
            v = np.float32(1.0) if v > 1.0 else v
        out_obs[e, k + q] = v


@_jit
def observe(
    P: FloatArray,
    cos_sin: FloatArray,
    goals: FloatArray,
    obs_scale: FloatArray,
    scale: FloatArray,
    clip: bool,
    out_goal_obs: FloatArray,
    out_obs: np.ndarray,
) -> None:
    """The observation of states ``P``, ``cos_sin``, ``goals`` (``(N, n, 2)``), as at a reset.

    Writes the goal features ``goals * obs_scale - 1`` to ``out_goal_obs`` (``(N, n, 2)``, kept for the
    steps of the episode) and the float32 rows (``(N, 8 n)``, clipped to ``[-1, 1]`` with ``clip``) to
    ``out_obs``; :func:`post_step` writes the same rows after a step.
    """
    sx, sy = obs_scale[0], obs_scale[1]
    wx, wy = scale[0], scale[1]
    for e in range(P.shape[0]):
        for j in range(P.shape[1]):
            out_goal_obs[e, j, 0] = goals[e, j, 0] * sx - 1.0
            out_goal_obs[e, j, 1] = goals[e, j, 1] * sy - 1.0
        for j in range(P.shape[1]):
            px = P[e, j, 0]
            py = P[e, j, 1]
            gx = goals[e, j, 0] - px
            gy = goals[e, j, 1] - py
            c = cos_sin[e, j, 0]
            s = cos_sin[e, j, 1]
            _observe_robot(e, j, px, py, c, s, gx, gy, out_goal_obs, sx, sy, wx, wy, clip, out_obs)


# ---------------------------------------------------------------------------------------- per-robot pass
@_jit
def post_step(
    end: FloatArray,
    frac: FloatArray,
    drive: FloatArray,
    dtheta: FloatArray,
    headings: FloatArray,
    cos_sin: FloatArray,
    goals: FloatArray,
    goal_obs: FloatArray,
    obs_scale: FloatArray,
    scale: FloatArray,
    clip: bool,
    old_pos: FloatArray,
    old_dist: FloatArray,
    out_headings: FloatArray,
    out_cos_sin: FloatArray,
    out_drive: FloatArray,
    out_dist: FloatArray,
    out_obs: np.ndarray,
) -> None:
    """Everything of a step after the sweep that is per robot, fused (numpy's doubles).

    Headings ``mod(h + dtheta, 2 pi)`` (numba's float ``%`` is numpy's ``mod``) for every robot, as
    ``np.mod``, and their cosines and sines, recomputed only where the heading changed; realised
    drives, goal distances (``hypot``) and the float32 observation rows (as :func:`observe`).
    """
    two_pi = 2.0 * np.pi
    n_env, n = end.shape[0], end.shape[1]
    sx, sy = obs_scale[0], obs_scale[1]
    wx, wy = scale[0], scale[1]
    for e in range(n_env):
        for j in range(n):
            h0 = headings[e, j]
            # Always taken, also for dtheta = 0: a fixed heading of exactly 2 pi (np.mod(-1e-20, 2 pi))
            # becomes 0.0 here as in np.mod.
            h = (h0 + dtheta[e, j]) % two_pi
            if h == h0 and h != 0.0:
                # the same double (0.0 excluded: 0.0 == -0.0, whose sine differs) has the same cos, sin
                c = cos_sin[e, j, 0]
                s = cos_sin[e, j, 1]
            else:
                c = math.cos(h)
                s = math.sin(h)
            out_headings[e, j] = h
            out_cos_sin[e, j, 0] = c
            out_cos_sin[e, j, 1] = s
            out_drive[e, j] = drive[e, j] * frac[e, j]
            px = end[e, j, 0]
            py = end[e, j, 1]
            gx = goals[e, j, 0] - px
            gy = goals[e, j, 1] - py
            if px == old_pos[e, j, 0] and py == old_pos[e, j, 1]:
                out_dist[e, j] = old_dist[e, j]  # the same inputs give the same hypot
            else:
                # np.hypot, not math.hypot: compiled both are libm's hypot, but the pure-python
                # reference path (py_func) must get libm's too, and CPython's math.hypot is its own.
                out_dist[e, j] = np.hypot(gx, gy)
            _observe_robot(e, j, px, py, c, s, gx, gy, goal_obs, sx, sy, wx, wy, clip, out_obs)


# ---------------------------------------------------------------------------------------- sums, rewards
@_jit
def _pairwise_sum(a: FloatArray, lo: int, n: int) -> float:
    """numpy's pairwise summation of ``a[lo:lo + n]`` (``np.add.reduce`` of a contiguous row)."""
    if n < 8:
        res = -0.0
        for i in range(lo, lo + n):
            res += a[i]
        return res
    if n <= 128:
        r0, r1, r2, r3 = a[lo], a[lo + 1], a[lo + 2], a[lo + 3]
        r4, r5, r6, r7 = a[lo + 4], a[lo + 5], a[lo + 6], a[lo + 7]
        i = 8
        while i < n - (n % 8):
            r0 += a[lo + i]
            r1 += a[lo + i + 1]
            r2 += a[lo + i + 2]
            r3 += a[lo + i + 3]
            r4 += a[lo + i + 4]
            r5 += a[lo + i + 5]
            r6 += a[lo + i + 6]
            r7 += a[lo + i + 7]
            i += 8
        res = ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7))
        while i < n:
            res += a[lo + i]
            i += 1
        return res
    n2 = n // 2
    n2 -= n2 % 8
    return _pairwise_sum(a, lo, n2) + _pairwise_sum(a, lo + n2, n - n2)


@_jit
def row_sums(a: FloatArray) -> FloatArray:
    """``a.sum(axis=1)`` of a C-contiguous ``(N, n)`` array, the same doubles as numpy."""
    out = np.empty(a.shape[0])
    flat = a.reshape(-1)
    n = a.shape[1]
    for e in range(a.shape[0]):
        out[e] = _pairwise_sum(flat, e * n, n)
    return out


@_jit
def rewards(
    dist: FloatArray,
    tol: float,
    old_dist_sum: FloatArray,
    dist_sum: FloatArray,
    step_travel: FloatArray,
    ncoll: np.ndarray,
    weights: FloatArray,
    compensated: bool,
    terminate_on_contact: bool,
    at_goal: np.ndarray,
    is_success: np.ndarray,
    parts: FloatArray,
    reward: FloatArray,
    terminated: np.ndarray,
) -> None:
    """``StressBotEnv._reward_parts`` and ``sum(parts)`` for every swarm (``parts`` is ``(4, N)``).

    ``compensated`` selects Python 3.12's Neumaier summation in ``sum`` (earlier: left to right).
    """
    for e in range(dist.shape[0]):
        ok = True
        for j in range(dist.shape[1]):
            a = dist[e, j] <= tol
            at_goal[e, j] = a
            ok = ok and a
        is_success[e] = ok
        success = 1.0 if ok else 0.0
        p0 = weights[0] * (old_dist_sum[e] - dist_sum[e])
        p1 = weights[1] * (-step_travel[e])
        p2 = weights[2] * (-float(ncoll[e]))
        p3 = weights[3] * success
        parts[0, e] = p0
        parts[1, e] = p1
        parts[2, e] = p2
        parts[3, e] = p3
        f = 0.0 + p0
        if compensated:
            c = 0.0
            for x in (p1, p2, p3):
                t = f + x
                if abs(f) >= abs(x):
                    c += (f - t) + x
                else:
                    c += (x - t) + f
                f = t
            if c != 0.0 and math.isfinite(c):
                f += c
        else:
            f = ((f + p1) + p2) + p3
        reward[e] = f
        terminated[e] = success > 0.0 or (terminate_on_contact and ncoll[e] > 0)


@_jit
def step_single(
    exact: bool,
    group: int,
    u: float,
    drive_unit: FloatArray,
    turn_radius: FloatArray,
    drive: FloatArray,
    dtheta: FloatArray,
    P: FloatArray,
    headings: FloatArray,
    cos_sin: FloatArray,
    goals: FloatArray,
    goal_obs: FloatArray,
    old_dist: FloatArray,
    old_dist_sum: float,
    stop: bool,
    static: StaticWorld,
    order: np.ndarray,
    rec_t: FloatArray,
    rec_a: np.ndarray,
    rec_b: np.ndarray,
    obs_scale: FloatArray,
    scale: FloatArray,
    clip: bool,
    tol: float,
    weights: FloatArray,
    compensated: bool,
    terminate_on_contact: bool,
    disp: FloatArray,
    frac: FloatArray,
    end: FloatArray,
    out_headings: FloatArray,
    out_cos_sin: FloatArray,
    out_drive: FloatArray,
    out_dist: FloatArray,
    out_obs: np.ndarray,
    at_goal: np.ndarray,
) -> tuple[int, float, float, float, float, float, float, float, bool, bool]:
    """One :class:`~stressbot_gym.envs.stressbot.StressBotEnv` step after the action check, in one call.

    The batched step of one swarm (the stages above on 1-row views, so the doubles are the batched
    env's): with ``exact``, eq. (2) writes ``drive = u * drive_unit[group]`` and
    ``dtheta = u / turn_radius[group]``; otherwise ``drive`` and ``dtheta`` hold the uncertainty
    path's actuation.  Then the sweep from ``P`` (``(n, 2)``) by ``drive * cos_sin`` (contacts to
    ``rec_*[0]`` if they have a row), :func:`post_step`, the sums and :func:`rewards`.  ``disp`` and
    ``frac`` are scratch; ``end`` .. ``at_goal`` receive the new state.

    Returns ``(collisions, step_travel, dist_sum, part_0 .. part_3, reward, terminated, success)``,
    the parts weighted in the order of ``REWARD_PARTS``; ``success``: every robot at its goal.
    """
    n = P.shape[0]
    drive1 = drive.reshape((1, n))
    dtheta1 = dtheta.reshape((1, n))
    cos_sin1 = cos_sin.reshape((1, n, 2))
    disp1 = disp.reshape((1, n, 2))
    if exact:
        _actuate(0, group, u, drive_unit, turn_radius, drive1, dtheta1)
    _displace(0, drive1, cos_sin1, disp1)
    w, h, r, boxes, C, V, Nrm, S = static
    ncoll = np.empty(1, dtype=np.int64)
    P1 = P.reshape((1, n, 2))
    end1 = end.reshape((1, n, 2))
    frac1 = frac.reshape((1, n))
    sweep_batch(
        P1, disp1, stop, w, h, r, boxes, C, V, Nrm, S, end1, frac1, ncoll, rec_t, rec_a, rec_b,
        order.reshape((1, n)),
    )  # fmt: skip
    post_step(
        end1, frac1, drive1, dtheta1, headings.reshape((1, n)), cos_sin1, goals.reshape((1, n, 2)),
        goal_obs.reshape((1, n, 2)), obs_scale, scale, clip, P1, old_dist.reshape((1, n)),
        out_headings.reshape((1, n)), out_cos_sin.reshape((1, n, 2)), out_drive.reshape((1, n)),
        out_dist.reshape((1, n)), out_obs.reshape((1, 8 * n)),
    )  # fmt: skip
    step_travel = row_sums(out_drive.reshape((1, n)))[0]
    dist_sum = row_sums(out_dist.reshape((1, n)))[0]
    parts = np.empty((4, 1))
    reward = np.empty(1)
    terminated = np.empty(1, dtype=np.bool_)
    success = np.empty(1, dtype=np.bool_)
    rewards(
        out_dist.reshape((1, n)), tol, np.full(1, old_dist_sum), np.full(1, dist_sum),
        np.full(1, step_travel), ncoll, weights, compensated, terminate_on_contact,
        at_goal.reshape((1, n)), success, parts, reward, terminated,
    )  # fmt: skip
    return (
        ncoll[0],
        step_travel,
        dist_sum,
        parts[0, 0],
        parts[1, 0],
        parts[2, 0],
        parts[3, 0],
        reward[0],
        terminated[0],
        success[0],
    )


# ---------------------------------------------------------------------------------------- reset features
def heading_cos_sin(headings: FloatArray) -> FloatArray:
    """``(..., n, 2)`` cosines and sines of ``headings`` (``(..., n)``), as every reset computes them.

    Written through strided views, so numpy runs the same loops for one swarm and for a batch; the
    steps keep them up to date in :func:`post_step`.
    """
    out = np.empty((*headings.shape, 2))
    np.cos(headings, out=out[..., 0])
    np.sin(headings, out=out[..., 1])
    return out


def goal_distances(positions: FloatArray, goals: FloatArray) -> FloatArray:
    """``(..., n)`` robot-goal distances ``hypot(goal - p)`` of ``(..., n, 2)`` positions and goals."""
    d = goals - positions
    return np.hypot(d[..., 0], d[..., 1])
