"""The *live* action mask: collision-free actions that do not lock the swarm, one step ahead.

Every group's members drive and everyone else turns, so a robot pressed against an obstacle or a wall
blocks its whole group, and it turns away only while a group it is not in drives.  When every
non-empty group has such a member the swarm is *locked*: no input moves anyone without a contact, the
collision-aware clip cuts every ``u`` to (nearly) zero, and the episode runs out.  Measured on
ObstaclesEasy, every episode a collision-masked MaskablePPO policy failed was locked this way, most of
them within the first 80 steps (``docs/rl.md``).

:func:`live_masks` narrows a collision-free mask to the actions whose nominal successor state (eq. 2:
members drive ``u`` along their headings, the others turn ``u / r_j``) is *live*: some non-empty group
can drive at least ``u_live`` (the smallest positive input of the discrete adapter) without a contact,
or the swarm has an empty group (which turns everyone and never collides).  When no collision-free
action keeps the swarm live the collision-free mask stands; a one-step look-ahead cannot see a lock
that is two steps away, so this is a shield, not a guarantee.

``depth=d > 1`` looks further: from each live successor a depth-first search
(:func:`_ahead_kernel`, compiled) follows collision-free actions (the env's own mask: ``u`` at most the
group's free input) whose successors are live, and reports the longest such chain it finds, up to
``d - 1`` more steps; the mask keeps the actions whose chains are longest.  The search stops at the first
chain of full length, so an easily live state costs about ``d`` sweeps of the groups, and it expands at
most :data:`MAX_NODES` states per action (a deterministic cap for the states near a lock, where every
chain fails and trying them all would cost ``A ** d``).  Where nothing is live it keeps the collision-free
mask, as ``depth=1`` does, so the deeper mask is always a non-empty subset of the one-step one.  Measured
as a shield alone, on the LiveSafe models of ObstaclesEasy, it is what turns most of their locked
episodes into successes (docs/rl.md, "Deeper look-ahead").

``steerable=True`` asks more of the successor: besides a free group, every *blocked* robot (one that
cannot drive ``u_live`` alone without a contact) must be outside some free group, so the next step can
turn it away from what blocks it.  Where no action gives that, the live actions stand, then the
collision-free ones.

The free inputs of the successors are the compiled sweep
:func:`stressbot_gym.sim.contact_kernels.free_inputs`, so the single env's
:class:`~stressbot_gym.options.wrappers.CollisionFreeMask` (``lookahead="live"`` / ``"live8"`` / ...) and the
batched option env call this same function and agree bit for bit.  No gymnasium here.
"""

from __future__ import annotations

import math

import numba as nb
import numpy as np

from stressbot_gym.sim import contact_kernels
from stressbot_gym.types import FloatArray

__all__ = ["live_masks", "nominal_successors"]


def nominal_successors(
    positions: FloatArray,
    headings: FloatArray,
    members: np.ndarray,
    turning_radius: FloatArray,
    group: np.ndarray,
    u: FloatArray,
    angles: bool = False,
) -> tuple[FloatArray, FloatArray]:
    """Eq. (2) for every action of every swarm: ``(N, n, 2)`` positions and ``(N, n)`` headings, actions
    ``group (A,)`` / ``u (A,)`` -> successor positions and ``(cos, sin)`` of the headings, ``(N, A, n, 2)``
    each (with ``angles`` the headings themselves, ``(N, A, n)``).  ``members`` is the ``(m, n)`` bool
    group matrix, ``turning_radius`` ``(n,)`` [length units]."""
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
    return (P2, th2) if angles else (P2, np.stack((np.cos(th2), np.sin(th2)), axis=-1))


def live_masks(
    static: contact_kernels.StaticWorld,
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
    depth: int = 1,
) -> np.ndarray:
    """``(N, A)`` bool: the collision-free masks ``free_masks`` (``(N, A)``, before any fallback)
    narrowed to the actions whose successor is live (module docstring); rows where that leaves
    nothing keep ``free_masks``, rows where that is empty too allow every action.

    Args:
        static: :func:`stressbot_gym.sim.contact_kernels.static_world` of the scenario's world.
        positions, headings: ``(N, n, 2)`` and ``(N, n)`` states.
        members, turning_radius: the ``(m, n)`` group matrix and the nominal radii ``(n,)``.
        action_group, action_u: what each flat action decodes to, ``(A,)``.
        u_live: the input a live group must be able to drive [length units].
        jit: the compiled kernel (False: its Python function, for tests).
        steerable: the stronger test of the module docstring.
        depth: steps of look-ahead: 1 refuses the actions whose successor is locked; ``d`` keeps
            those whose successor starts the longest chain of live, collision-free steps (up to
            ``d - 1`` more) that the search finds (module docstring); not with ``steerable``.
    """
    if depth < 1:
        raise ValueError(f"depth must be >= 1, got {depth}")
    if steerable and depth > 1:
        raise ValueError("steerable is a one-step test; it does not combine with depth > 1")
    mem = np.asarray(members, dtype=bool)
    free = np.asarray(free_masks, dtype=bool)
    nonempty = np.flatnonzero(mem.any(axis=1))
    out = free.copy()
    if len(nonempty) < mem.shape[0]:
        pass  # an empty group always turns everyone collision-free: nothing locks
    elif free.any():
        P2, th2 = nominal_successors(positions, headings, mem, turning_radius, action_group, action_u, True)
        env_k, act_k = np.nonzero(free)  # only the allowed actions' successors are swept
        succ_P = np.ascontiguousarray(P2[env_k, act_k])
        succ_th = th2[env_k, act_k]
        succ_cs = np.ascontiguousarray(np.stack((np.cos(succ_th), np.sin(succ_th)), axis=-1))
        group_free = _free(static, succ_P, succ_cs, mem[nonempty], u_live, jit) >= u_live  # (K, G)
        live = group_free.any(axis=1)
        if depth > 1 and live.any():
            score = live.astype(np.int64)
            score[live] += _live_ahead(
                static, succ_P[live], succ_th[live], mem, turning_radius, action_group, action_u, u_live,
                depth - 1, jit,
            )  # fmt: skip
            best = np.zeros(free.shape[0], dtype=np.int64)
            np.maximum.at(best, env_k, score)
            live = score == best[env_k]  # the longest live chains; all of them where none is live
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


MAX_NODES = 2000
"""States one root's search may expand before it settles for the longest chain found so far (a
deterministic cap: near a lock every chain fails and the search would otherwise try ``A ** depth``)."""


def _live_ahead(
    static: contact_kernels.StaticWorld,
    P: FloatArray,
    headings: FloatArray,
    members: np.ndarray,
    turning_radius: FloatArray,
    action_group: np.ndarray,
    action_u: FloatArray,
    u_live: float,
    depth: int,
    jit: bool,
) -> np.ndarray:
    """``(K,)`` int: for each of the ``K`` states (``P`` ``(K, n, 2)``, ``headings`` ``(K, n)``) the
    longest chain (at most ``depth``) of actions in a row that the search finds, each collision-free
    (the env's mask: ``u <=`` the group's free input at ``u_max``) and each reaching a state where some
    non-empty group's free input is ``>= u_live``."""
    u = np.ascontiguousarray(action_u, dtype=np.float64)
    w, h, r, boxes, C, V, Nrm, S = static
    out = np.zeros(P.shape[0], dtype=np.int64)
    fn = _ahead_kernel if jit else _ahead_kernel.py_func
    fn(
        np.ascontiguousarray(P, dtype=np.float64), np.ascontiguousarray(headings, dtype=np.float64),
        np.ascontiguousarray(members, dtype=np.bool_), np.ascontiguousarray(members.any(axis=1)),
        np.ascontiguousarray(np.broadcast_to(turning_radius, (P.shape[1],)), dtype=np.float64),
        np.ascontiguousarray(action_group, dtype=np.int64), u, float(u_live), float(u.max()), int(depth),
        MAX_NODES, w, h, r, boxes, C, V, Nrm, S, out,
    )  # fmt: skip
    return out


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _ahead_kernel(
    P, th, members, nonempty, radius, act_group, act_u, u_live, u_max, depth, max_nodes,
    w, h, r, boxes, C, V, Nrm, S, out,
):  # fmt: skip
    """Depth-first search for :func:`_live_ahead`, one state at a time; it stops at the first chain
    found, so a state that is easily live costs about ``depth`` sweeps of the ``m`` groups, where
    trying every action at every level would cost ``A ** depth``."""
    K, n = P.shape[0], P.shape[1]
    m, A = members.shape[0], act_u.shape[0]
    bufP = np.empty((depth + 1, n, 2))
    bufth = np.empty((depth + 1, n))
    free = np.empty((depth + 1, m))
    nxt = np.zeros(depth + 1, dtype=np.int64)
    cur = np.empty((1, n, 2))
    cs = np.empty((1, n, 2))
    row_env = np.zeros(m, dtype=np.int64)
    row_group = np.arange(m)
    uq = np.full(m, u_max)
    got = np.empty(m)
    for k in range(K):
        for i in range(n):
            bufP[0, i, 0] = P[k, i, 0]
            bufP[0, i, 1] = P[k, i, 1]
            bufth[0, i] = th[k, i]
        _group_free(
            bufP, bufth, 0, cur, cs, members, row_env, row_group, uq, w, h, r, boxes, C, V, Nrm, S, got
        )
        free[0, :] = got
        lvl = 0
        nxt[0] = 0
        longest = 0
        nodes = 0
        while nodes < max_nodes:
            a = nxt[lvl]
            if a >= A:
                if lvl == 0:
                    break
                lvl -= 1
                nxt[lvl] += 1
                continue
            g = act_group[a]
            ua = act_u[a]
            if not ua <= free[lvl, g]:
                nxt[lvl] += 1
                continue
            c = lvl + 1
            nodes += 1
            for i in range(n):  # eq. (2), as nominal_successors
                if members[g, i]:
                    bufP[c, i, 0] = bufP[lvl, i, 0] + ua * math.cos(bufth[lvl, i])
                    bufP[c, i, 1] = bufP[lvl, i, 1] + ua * math.sin(bufth[lvl, i])
                    bufth[c, i] = bufth[lvl, i]
                else:
                    bufP[c, i, 0] = bufP[lvl, i, 0]
                    bufP[c, i, 1] = bufP[lvl, i, 1]
                    bufth[c, i] = bufth[lvl, i] + ua / radius[i]
            _group_free(
                bufP, bufth, c, cur, cs, members, row_env, row_group, uq, w, h, r, boxes, C, V, Nrm, S, got
            )
            live = False
            for q in range(m):
                free[c, q] = got[q]
                if nonempty[q] and got[q] >= u_live:
                    live = True
            if not live:
                nxt[lvl] += 1
                continue
            longest = c if c > longest else longest
            if c == depth:
                break
            lvl = c
            nxt[lvl] = 0
        out[k] = longest


@nb.njit(cache=True, nogil=True, error_model="numpy")
def _group_free(
    bufP, bufth, lvl, cur, cs, members, row_env, row_group, uq, w, h, r, boxes, C, V, Nrm, S, got
):
    """Every group's free input at ``u_max`` in the state at level ``lvl`` of the search, into ``got``."""
    for i in range(bufP.shape[1]):
        cur[0, i, 0] = bufP[lvl, i, 0]
        cur[0, i, 1] = bufP[lvl, i, 1]
        cs[0, i, 0] = math.cos(bufth[lvl, i])
        cs[0, i, 1] = math.sin(bufth[lvl, i])
    contact_kernels.free_inputs(cur, cs, members, row_env, row_group, uq, w, h, r, boxes, C, V, Nrm, S, got)


def _free(
    static: contact_kernels.StaticWorld,
    P: FloatArray,
    cs: FloatArray,
    members: np.ndarray,
    u: float,
    jit: bool,
) -> FloatArray:
    """``(K, len(members))``: each row of ``members`` driven by ``u`` in each of the ``K`` states."""
    K, G = P.shape[0], members.shape[0]
    row_env = np.repeat(np.arange(K, dtype=np.int64), G)
    row_group = np.tile(np.arange(G, dtype=np.int64), K)
    u_rows = np.full(row_env.size, float(u))
    got = contact_kernels.free_inputs_of(static, P, cs, members, row_env, row_group, u_rows, jit)
    return got.reshape(K, G)
