"""The *live* action mask: collision-free actions that do not lock the swarm, one step ahead.

Every group's members drive and everyone else turns, so a robot pressed against an obstacle or a wall
blocks its whole group, and it turns away only while a group it is not in drives.  When every
non-empty group has such a member the swarm is *locked*: no input moves anyone without a contact, the
collision-aware clip cuts every ``u`` to (nearly) zero, and the episode runs out.  Measured on
ObstaclesEasy, every episode a collision-masked MaskablePPO policy failed was locked this way, most of
them within the first 80 steps (README, issue 12).

:func:`live_masks` narrows a collision-free mask to the actions whose nominal successor state (eq. 2:
members drive ``u`` along their headings, the others turn ``u / r_j``) is *live*: some non-empty group
can drive at least ``u_live`` (the smallest positive input of the discrete adapter) without a contact,
or the swarm has an empty group (which turns everyone and never collides).  When no collision-free
action keeps the swarm live the collision-free mask stands; a one-step look-ahead cannot see a lock
that is two steps away, so this is a shield, not a guarantee.

``steerable=True`` asks more of the successor: besides a free group, every *blocked* robot (one that
cannot drive ``u_live`` alone without a contact) must be outside some free group, so the next step can
turn it away from what blocks it.  Where no action gives that, the live actions stand, then the
collision-free ones.

The free inputs of the successors are the compiled sweep
:func:`stressbot_gym.batched.contact.free_inputs`, so the single env's
:class:`~stressbot_gym.structured.CollisionFreeMask` (``lookahead="live"`` / ``"steerable"``) and the
batched option env call this same function and agree bit for bit.  No gymnasium here.
"""

from __future__ import annotations

import numpy as np

from stressbot_gym.batched import contact
from stressbot_gym.types import FloatArray

__all__ = ["live_masks", "nominal_successors"]


def nominal_successors(
    positions: FloatArray,
    headings: FloatArray,
    members: np.ndarray,
    turning_radius: FloatArray,
    group: np.ndarray,
    u: FloatArray,
) -> tuple[FloatArray, FloatArray]:
    """Eq. (2) for every action of every swarm: ``(N, n, 2)`` positions and ``(N, n)`` headings, actions
    ``group (A,)`` / ``u (A,)`` -> successor positions and ``(cos, sin)`` of the headings, ``(N, A, n, 2)``
    each.  ``members`` is the ``(m, n)`` bool group matrix, ``turning_radius`` ``(n,)`` [length units]."""
    P = np.asarray(positions, dtype=np.float64)
    th = np.asarray(headings, dtype=np.float64)
    drive = np.asarray(members, dtype=bool)[np.asarray(group)]  # (A, n)
    uu = np.asarray(u, dtype=np.float64)[:, None]  # (A, 1)
    step = np.where(drive, uu, 0.0)  # (A, n)
    turn = np.where(drive, 0.0, uu / np.asarray(turning_radius, dtype=np.float64))
    cos0, sin0 = np.cos(th)[:, None, :], np.sin(th)[:, None, :]  # (N, 1, n)
    P2 = np.empty((P.shape[0], len(uu), P.shape[1], 2))
    P2[..., 0] = P[:, None, :, 0] + step * cos0
    P2[..., 1] = P[:, None, :, 1] + step * sin0
    th2 = th[:, None, :] + turn
    return P2, np.stack((np.cos(th2), np.sin(th2)), axis=-1)


def live_masks(
    static: contact.StaticWorld,
    positions: FloatArray,
    headings: FloatArray,
    members: np.ndarray,
    turning_radius: FloatArray,
    action_group: np.ndarray,
    action_u: FloatArray,
    free_masks: np.ndarray,
    u_live: float,
    jit: bool = True,
    steerable: bool = False,
) -> np.ndarray:
    """``(N, A)`` bool: the collision-free masks ``free_masks`` (``(N, A)``, before any fallback)
    narrowed to the actions whose successor is live (module docstring); rows where that leaves
    nothing keep ``free_masks``, rows where that is empty too allow every action.

    Args:
        static: :func:`stressbot_gym.batched.contact.static_world` of the scenario's world.
        positions, headings: ``(N, n, 2)`` and ``(N, n)`` states.
        members, turning_radius: the ``(m, n)`` group matrix and the nominal radii ``(n,)``.
        action_group, action_u: what each flat action decodes to, ``(A,)``.
        u_live: the input a live group must be able to drive [length units].
        jit: the compiled kernel (False: its Python function, for tests).
        steerable: the stronger test of the module docstring.
    """
    mem = np.asarray(members, dtype=bool)
    free = np.asarray(free_masks, dtype=bool)
    nonempty = np.flatnonzero(mem.any(axis=1))
    out = free.copy()
    if len(nonempty) < mem.shape[0]:
        pass  # an empty group always turns everyone collision-free: nothing locks
    elif free.any():
        P2, cs2 = nominal_successors(positions, headings, mem, turning_radius, action_group, action_u)
        env_k, act_k = np.nonzero(free)  # only the allowed actions' successors are swept
        succ_P = np.ascontiguousarray(P2[env_k, act_k])
        succ_cs = np.ascontiguousarray(cs2[env_k, act_k])
        group_free = _free(static, succ_P, succ_cs, mem[nonempty], u_live, jit) >= u_live  # (K, G)
        live = group_free.any(axis=1)
        out[env_k[~live], act_k[~live]] = False
        if steerable:
            n = mem.shape[1]
            robot_free = _free(static, succ_P, succ_cs, np.eye(n, dtype=bool), u_live, jit) >= u_live
            # robot j can be turned next step iff some free group leaves it out
            turnable = (group_free[:, :, None] & ~mem[nonempty][None, :, :]).any(axis=1)  # (K, n)
            steer = live & (robot_free | turnable).all(axis=1)
            strict = out.copy()
            strict[env_k[~steer], act_k[~steer]] = False
            rows = strict.any(axis=1)
            out[rows] = strict[rows]
        keep = ~out.any(axis=1)
        out[keep] = free[keep]
    return np.where(out.any(axis=1, keepdims=True), out, True)


def _free(
    static: contact.StaticWorld, P: FloatArray, cs: FloatArray, members: np.ndarray, u: float, jit: bool
) -> FloatArray:
    """``(K, len(members))``: each row of ``members`` driven by ``u`` in each of the ``K`` states."""
    K, G = P.shape[0], members.shape[0]
    row_env = np.repeat(np.arange(K, dtype=np.int64), G)
    row_group = np.tile(np.arange(G, dtype=np.int64), K)
    got = np.empty(row_env.size)
    w, h, r, boxes, C, V, Nrm, S = static
    fn = contact.free_inputs if jit else contact.free_inputs.py_func
    fn(
        P, cs, np.ascontiguousarray(members), row_env, row_group, np.full(row_env.size, float(u)),
        w, h, r, boxes, C, V, Nrm, S, got,
    )  # fmt: skip
    return got.reshape(K, G)
