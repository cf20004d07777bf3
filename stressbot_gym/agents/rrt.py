"""Composition RRT (paper Sec. V-B): a rapidly exploring random tree in the swarm's composite position space.

The tree's nodes are whole swarm states (positions and headings of all ``n`` robots); distances are
Euclidean in the ``2n``-dimensional composite position space ``[0, w]^n x [0, h]^n``.  One iteration:

1. *Sample* a composite point: the goals with probability ``goal_bias``, else uniform in the arena
   for every robot.
2. *Nearest*: the tree node closest to the sample (a KD-tree, rebuilt as the tree grows, plus a
   linear scan of the newest nodes).
3. *Local planner*: pick a random group and steer with an input ``u`` in ``(0, step_u]``: the
   members drive ``u`` (the paper's translation input) and the others turn ``u / r`` (its angular
   input).  Of ``steer_candidates`` stratified draws of ``u`` the one is kept that best moves the
   members towards their sampled points and aims the others at theirs; it is shortened to stop
   ``buffer`` short of the first contact (swept with the environment's geometry, as in
   :class:`stressbot_gym.planning.collisions.SweepChecker`).
4. Add the new state as a child of the nearest node.  The search ends when a node has every robot
   within ``goal_tolerance`` of its goal.

With ``connect="nc"`` it also tries, from every node that is the closest to the goals so far (in the
composite distance) and lies within ``connect_radius`` of them, to reach the goals with one
minimum-effort NC plan that is swept collision-free along its whole length (a goal-connection
heuristic, not in the paper, that lets the tree finish in minutes instead of hours).

Expect the pure RRT (``connect="none"``, the default, as in the paper) to run out of its time budget
on 5 robots: it exists to be compared on the same cases, and the paper reports about 10 hours per case.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from typing import Any, Literal

import numpy as np
from scipy.spatial import cKDTree

from stressbot_gym.agents.scripted import ScriptedPolicy, check_positive, default_solver
from stressbot_gym.planning.collisions import SweepChecker
from stressbot_gym.planning.plan import state_matches
from stressbot_gym.types import FloatArray

__all__ = ["CompositionRRTPolicy"]


class _Tree:
    """Growable arrays of swarm states; node 0 is the root."""

    def __init__(self, positions: FloatArray, headings: FloatArray, capacity: int = 4096) -> None:
        n = positions.shape[0]
        self.X = np.empty((capacity, 2 * n))
        self.H = np.empty((capacity, n))
        self.parent = np.empty(capacity, dtype=np.int64)
        self.group = np.empty(capacity, dtype=np.int64)
        self.u = np.empty(capacity)
        self.size = 0
        self.add(positions, headings, -1, -1, 0.0)
        self._kd: cKDTree | None = None
        self._kd_size = 0

    def add(self, positions: FloatArray, headings: FloatArray, parent: int, group: int, u: float) -> int:
        if self.size == self.X.shape[0]:
            grow = self.X.shape[0]
            self.X = np.concatenate((self.X, np.empty_like(self.X[:grow])))
            self.H = np.concatenate((self.H, np.empty_like(self.H[:grow])))
            self.parent = np.concatenate((self.parent, np.empty_like(self.parent[:grow])))
            self.group = np.concatenate((self.group, np.empty_like(self.group[:grow])))
            self.u = np.concatenate((self.u, np.empty_like(self.u[:grow])))
        i = self.size
        self.X[i] = positions.ravel()
        self.H[i] = headings
        self.parent[i], self.group[i], self.u[i] = parent, group, u
        self.size += 1
        return i

    def nearest(self, x: FloatArray) -> int:
        # Rebuild the KD-tree when the unindexed tail reaches a quarter of the tree: amortised O(log N).
        if self.size - self._kd_size > max(256, self._kd_size // 4):
            self._kd = cKDTree(self.X[: self.size])
            self._kd_size = self.size
        best, best_d = -1, math.inf
        if self._kd is not None:
            d, i = self._kd.query(x)
            best, best_d = int(i), float(d) ** 2
        tail = self.X[self._kd_size : self.size]
        if tail.shape[0]:
            d2 = ((tail - x) ** 2).sum(axis=1)
            j = int(np.argmin(d2))
            if d2[j] < best_d:
                best = self._kd_size + j
        return best

    def path(self, i: int) -> list[tuple[int, float]]:
        """The actions from the root to node ``i``."""
        out = []
        while self.parent[i] >= 0:
            out.append((int(self.group[i]), float(self.u[i])))
            i = int(self.parent[i])
        return out[::-1]


class CompositionRRTPolicy(ScriptedPolicy):
    """The paper's composition RRT as a :class:`stressbot_gym.agents.base.Policy`.

    The whole search runs in the first :meth:`predict` of an episode (within ``time_budget``); then
    the found path is played one step per call.  If the state ever deviates from the path's
    prediction (more than ``replan_tolerance``), the policy searches again from the actual state
    with the time left.  On a time-out (``info["timed_out"]``) it plays the branch to the node
    closest to the goals, then holds (``u = 0``): every action it returns is valid and collision-free.

    Args:
        env: a StressBot environment.
        seed: seed of the policy's generator (samples, groups, NC seeds).
        goal_bias: probability of sampling the goals instead of a uniform point (default 0.1).
        step_u: largest ``u`` of one extension [length units]; default ``u_max``.
        buffer: an extension stops this far short of the first contact on the members' paths
            [length units] (default 0.05).
        steer_candidates: inputs ``u`` compared by the local planner (default 32, see :meth:`_steer`).
        margin: safety gap kept between robots, ``margin / 2`` to obstacles and walls (default
            0.01, as NC-CA).
        goal_tolerance: a node reaches the goals when every robot is this close; default the
            environment's ``goal_tolerance`` (so that ``terminated`` fires at the end of the path).
        connect: ``"none"`` (default, the paper's RRT) or ``"nc"`` (also try one collision-free NC
            plan from promising nodes, see the module documentation).
        connect_radius: composite distance to the goals below which ``connect="nc"`` tries NC
            [length units] (default 10).
        time_budget: wall-time budget of the search [s] (default 60).
        max_nodes: node budget of the tree (default 500,000).
        n_steps, solver, nc_options: NC settings for ``connect="nc"`` (as in
            :class:`stressbot_gym.agents.ncca.NCCAPolicy`).
        replan_tolerance: deviation from the predicted path that triggers a new search.
        check_values: see :class:`stressbot_gym.agents.scripted.ScriptedPolicy`.

    ``info``: ``planning_time, timed_out, status, n_steps, n_replans, n_nodes, n_iterations,
    n_extensions_blocked, n_connect_tries, best_distance`` (composite distance of the closest node
    to the goals), ``path_length`` (steps), ``found_by`` (``"tree" | "nc" | None``).
    """

    name = "rrt"

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        goal_bias: float = 0.1,
        step_u: float | None = None,
        buffer: float = 0.05,
        steer_candidates: int = 32,
        margin: float = 0.01,
        goal_tolerance: float | None = None,
        connect: Literal["none", "nc"] = "none",
        connect_radius: float = 10.0,
        time_budget: float = 60.0,
        max_nodes: int = 500_000,
        n_steps: int | None = None,
        solver: Callable[..., Any] | None = None,
        nc_options: Mapping[str, Any] | None = None,
        replan_tolerance: float = 1e-6,
        check_values: bool = True,
    ) -> None:
        super().__init__(env, seed, check_values=check_values)
        sc = self.scenario
        if not (isinstance(goal_bias, int | float) and 0.0 <= goal_bias <= 1.0):
            raise ValueError(f"goal_bias must be a probability in [0, 1], got {goal_bias!r}")
        if step_u is not None:
            check_positive("step_u", step_u)
            if step_u > sc.u_max:
                raise ValueError(f"step_u must be <= u_max = {sc.u_max}, got {step_u!r}")
        check_positive("buffer", buffer, allow_zero=True)
        check_positive("steer_candidates", steer_candidates, integer=True)
        if goal_tolerance is not None:
            check_positive("goal_tolerance", goal_tolerance)
        if connect not in ("none", "nc"):
            raise ValueError(f"connect must be 'none' or 'nc', got {connect!r}")
        check_positive("connect_radius", connect_radius)
        check_positive("time_budget", time_budget)
        check_positive("max_nodes", max_nodes, integer=True)
        check_positive("replan_tolerance", replan_tolerance)
        if n_steps is not None:
            check_positive("n_steps", n_steps, integer=True)
        self.goal_bias = float(goal_bias)
        self.step_u = float(sc.u_max if step_u is None else step_u)
        self.buffer = float(buffer)
        self.steer_candidates = int(steer_candidates)
        self.checker = SweepChecker(sc, margin)
        self.margin = self.checker.margin
        self.goal_tolerance = float(sc.goal_tolerance if goal_tolerance is None else goal_tolerance)
        self.connect = connect
        self.connect_radius = float(connect_radius)
        self.time_budget = float(time_budget)
        self.max_nodes = int(max_nodes)
        self.n_steps = None if n_steps is None else int(n_steps)
        self.solver = solver if solver is not None or connect == "none" else default_solver()
        self.nc_options = dict(nc_options or {})
        self.replan_tolerance = float(replan_tolerance)
        self._path: list[tuple[int, float]] = []
        self._pred_P: FloatArray | None = None
        self._pred_H: FloatArray | None = None
        self._index = 0

    def _clear_info(self) -> None:
        super()._clear_info()
        self.info.update(
            {
                "n_nodes": 0,
                "n_iterations": 0,
                "n_extensions_blocked": 0,
                "n_connect_tries": 0,
                "best_distance": math.inf,
                "path_length": 0,
                "found_by": None,
            }
        )

    def _begin_episode(self) -> None:
        self._path = []
        self._pred_P = self._pred_H = None
        self._index = 0

    # -- policy -----------------------------------------------------------------------------------------

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        if self._at_goals(positions, goals):
            self.info["status"] = "done"
            return 0, 0.0
        if not self._on_path(positions, headings):
            if self._pred_P is not None:
                self.info["n_replans"] += 1
            if self.info["planning_time"] >= self.time_budget:
                self._timeout(f"time budget of {self.time_budget} s used up")
                self._path, self._index = [], 0
                self._pred_P, self._pred_H = positions.copy(), headings.copy()
            else:
                self._search(positions, headings, goals, self.time_budget - self.info["planning_time"])
        if self._index >= len(self._path):
            return 0, 0.0
        g, u = self._path[self._index]
        self._index += 1
        assert self._pred_P is not None and self._pred_H is not None
        self._pred_P, self._pred_H = self.robot.step(self._pred_P, self._pred_H, g, u)
        return g, u

    def _on_path(self, P: FloatArray, H: FloatArray) -> bool:
        if self._pred_P is None or self._pred_H is None:
            return False
        return state_matches(self._pred_P, self._pred_H, P, H, self.replan_tolerance)

    # -- search -----------------------------------------------------------------------------------------

    def _search(self, P: FloatArray, H: FloatArray, G: FloatArray, budget: float) -> None:
        t0 = time.perf_counter()
        rng = self.np_random
        sc = self.scenario
        n, m = sc.n_robots, sc.n_groups
        w, h = sc.arena_size
        goal_x = G.ravel()
        tree = _Tree(P, H)
        best_node, best_d = 0, float(np.linalg.norm(P.ravel() - goal_x))
        tried_connect: set[int] = set()
        found: list[tuple[int, float]] | None = None
        lo = np.zeros(2 * n)
        hi = np.tile([w, h], n)
        iters = 0
        while found is None:
            if tree.size >= self.max_nodes or time.perf_counter() - t0 >= budget:
                break
            iters += 1
            x_rand = goal_x if rng.random() < self.goal_bias else rng.uniform(lo, hi)
            near = tree.nearest(x_rand)
            Pn = tree.X[near].reshape(n, 2)
            Hn = tree.H[near]
            g = int(rng.integers(m))
            u = self._steer(Pn, Hn, g, x_rand.reshape(n, 2))
            if u <= 0.0:
                self.info["n_extensions_blocked"] += 1
                continue
            P2, H2 = self.robot.step(Pn, Hn, g, u)
            i = tree.add(P2, H2, near, g, u)
            d_goal = np.hypot(*(P2 - G).T)
            if (d_goal <= self.goal_tolerance).all():
                found = tree.path(i)
                self.info["found_by"] = "tree"
                break
            d = float(np.linalg.norm(P2.ravel() - goal_x))
            if d < best_d:
                best_node, best_d = i, d
                if self.connect == "nc" and d <= self.connect_radius and i not in tried_connect:
                    tried_connect.add(i)
                    tail = self._nc_connect(P2, H2, G)
                    if tail is not None:
                        found = tree.path(i) + tail
                        self.info["found_by"] = "nc"
        self.info["n_nodes"] += tree.size
        self.info["n_iterations"] += iters
        self.info["best_distance"] = min(self.info["best_distance"], best_d)
        if found is None:
            self._timeout(
                f"no path within the budget ({tree.size} nodes, {time.perf_counter() - t0:.1f} s); "
                "playing the branch to the node closest to the goals"
            )
            found = tree.path(best_node)
        self._path = found
        self._index = 0
        self._pred_P, self._pred_H = P.copy(), H.copy()
        self.info["path_length"] = len(found)

    def _steer(self, P: FloatArray, H: FloatArray, g: int, target: FloatArray) -> float:
        """The local planner's input for group ``g`` towards ``target`` (0 when it cannot move).

        ``u`` fixes both the members' translation and the others' rotation ``u / r`` (the paper's
        translation and angular inputs are one signal here), so ``steer_candidates`` values of ``u``
        in ``(0, step_u]`` (half stratified over the range, half spread over one whole turn
        ``2 pi r`` around the members' least-squares input) are scored together: the members'
        squared distance to their sampled points after the move, plus each non-member's squared
        distance from its sampled point to the ray along its new heading (how well the turn aims
        it).  The best is shortened to stop ``buffer`` short of the first contact.
        """
        mem = self.robot.members[g]
        radii = self.robot.turning_radius
        k = self.steer_candidates
        d = target - P  # (n, 2)
        c, s = np.cos(H), np.sin(H)
        # Half the candidates stratified over (0, step_u]; half around the members' least-squares
        # input u*, spread over one whole turn 2 pi r, which sweeps every heading of the others
        # while barely changing the members' move.
        u_star = float((c[mem] * d[mem, 0] + s[mem] * d[mem, 1]).mean()) if mem.any() else 0.0
        turn = 2.0 * np.pi * float(radii.min())
        k1 = k - k // 2
        us = np.concatenate(
            (
                self.step_u * (np.arange(1, k1 + 1) - self.np_random.random(k1)) / k1,
                u_star + turn * ((np.arange(k // 2) + self.np_random.random()) / max(k // 2, 1) - 0.5),
            )
        )
        us = us[(us > 0.0) & (us <= self.step_u)]
        # Members: |d - u h|^2.
        along = c * d[:, 0] + s * d[:, 1]
        dd = (d**2).sum(axis=1)
        cost = (dd[mem][None, :] - 2.0 * us[:, None] * along[mem][None, :] + us[:, None] ** 2).sum(axis=1)
        other = ~mem
        if other.any():
            th = H[other][None, :] + us[:, None] / radii[other][None, :]
            proj = np.cos(th) * d[other, 0] + np.sin(th) * d[other, 1]
            # Squared distance from the point to the forward ray: all of it when behind the robot.
            cost += (dd[other][None, :] - np.maximum(proj, 0.0) ** 2).sum(axis=1)
        u_best = float(us[int(np.argmin(cost))])
        free = self.checker.free_length(P, H, g, u_best)
        if free < u_best:
            u_best = free - self.buffer
        if u_best <= 0.0 or not self.checker.is_free(P, H, g, u_best):
            return 0.0
        return u_best

    def _nc_connect(self, P: FloatArray, H: FloatArray, G: FloatArray) -> list[tuple[int, float]] | None:
        """One NC plan from ``(P, H)`` to the goals if it is collision-free all along, else ``None``."""
        self.info["n_connect_tries"] += 1
        assert self.solver is not None
        try:
            _, seq, u = self._call_nc(P, H, G)
        except Exception:  # a failed solve only means no connection from this node
            return None
        if seq.shape != u.shape or seq.size == 0:
            return None
        Pk, Hk = self.robot.rollout(P, H, seq, u)
        if not (np.hypot(*(Pk[-1] - G).T) <= self.goal_tolerance).all():
            return None
        if self.checker.first_collision(Pk, Hk, seq, u) is not None:
            return None
        return [(int(a), float(b)) for a, b in zip(seq, u, strict=True)]
