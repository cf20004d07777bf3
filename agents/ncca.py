"""NC-CA: numerical control with collision avoidance (paper Sec. IV-B, Algorithm 1).

The policy alternates two phases until every robot is on its goal.

*Numerical control (NC).* Solve the minimum-effort problem (eq. 8) from the exact current state with
:func:`stressbot_gym.planning.nc.solve_min_effort` and execute the plan one step per
:meth:`~NCCAPolicy.predict`. Right after planning, the whole plan is swept with the environment's own
swept-disc geometry (:meth:`stressbot_gym.sim.geometry.CollisionWorld.sweep`, footprints grown by
``margin / 2``, see :class:`stressbot_gym.planning.sweep.SweepChecker`) from its predicted states, which
equal the actual ones bit for bit: this predicts the first step that would collide with a robot, an
obstacle or a wall (sweeping a whole 40-step plan costs about a millisecond, far less than one NC
solve). The policy follows the plan until ``lookahead`` steps before that collision (line 6 of Algorithm
1: "future collision from q"), and also stops where a step would end within ``walk_buffer`` of a
contact.

*Group-based random walk* (line 7).  Then it takes random steps, each itself swept collision-free
before it is taken, until every robot is at least ``d`` from every other robot and obstacle (and
``d_wall`` from the walls), and re-plans (line 3).  A walk step draws ``walk_candidates``
collision-free ``(group, u)`` pairs -- group uniform, ``u`` uniform on the group's collision-free
inputs below ``walk_u`` -- and takes the one leaving the largest separation.

*Final phase.*  A plan with no predicted collision is executed to its end: NC's equality
constraints put every robot on its goal to solver precision (1e-6), far inside the environment's
``goal_tolerance``, so the environment's ``terminated`` fires on the plan's last step.

Every step the policy takes has been swept collision-free from the actual state, so no step
collides; :mod:`stressbot_gym.verification.replay` re-checks whole episodes independently by fine
sub-stepping.  The walk's separation test uses the public gap queries of
:class:`~stressbot_gym.sim.geometry.CollisionWorld`.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from typing import Any

import numpy as np

from agents.scripted import NCPolicyBase, check_positive
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.planning.sweep import SweepChecker
from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.types import FloatArray

__all__ = ["DEFAULT_NC_OPTIONS", "NCCAPolicy", "SweepChecker"]

DEFAULT_NC_OPTIONS: dict[str, Any] = {"max_iter": 20}
"""Solver keywords NC-CA passes unless overridden (see ``nc_options``)."""


class NCCAPolicy(NCPolicyBase):
    """Algorithm 1 of the paper (NC-CA) as a :class:`agents.base.Policy`.

    Construct with the environment, ``NCCAPolicy(env, seed=0, **options)``, then call
    :meth:`predict` once per step; the policy reads the exact state from ``env.unwrapped.snapshot()``
    each time and never modifies the environment.  ``info`` holds the episode's diagnostics (below).

    Args:
        env: a StressBot environment (any arena, obstacles, swarm size, collision mode).
        seed: seed of the policy's generator: it draws NC's seeds (hence activation sequences) and
            the random walk, so a seed fixes the policy's whole behaviour.
        d: separation that ends a random walk [length units]: every robot's surface gap to every
            other robot and obstacle must be at least ``d``.  Default 1.0 (a bit under two
            footprint diameters; 0.5 and 1.5 were slower on the paper's cases, see the README).
        d_wall: required gap to the walls at the end of a walk [length units] (default 0: walls
            are not part of the paper's criterion; requiring 0.5-1 cut time-outs but doubled travel).
        lookahead: how many steps before the plan's first predicted collision the policy leaves the
            plan: it executes step ``j`` only if ``j <= c - lookahead`` for the first colliding
            step ``c``.  ``None`` leaves any plan that collides anywhere at once (only collision-free
            plans are executed).  Default 1: follow the plan up to the step before the collision;
            the progress this keeps made NC-CA about twice as fast as ``None`` or 3.
        walk_u: largest ``u`` of a random-walk step [length units]; default ``u_max``.
        walk_buffer: a random-walk step, and a plan step that is not part of the final phase, stops
            at least this far [length units] short of the first contact along the members' paths
            (default 0.25, a bit under a footprint radius).  Driving robots right up to contacts
            can deadlock the swarm: a robot turns only while another group drives, and if every
            group has a member facing a contact nobody can move.  Groups that cannot move this far
            are left out of the walk; if no group can, the walk *creeps*: it compares 8 inputs on
            every group's free interval and takes the one after which the groups have the most
            room.  If even that finds nothing the policy holds (``u = 0``) for the step.
        walk_tries: draws per random-walk step (default 50; only rounding at a contact boundary
            makes a draw fail).
        walk_candidates: collision-free draws ``c`` compared per random-walk step (default 4): the
            draw leaving the largest separation (smallest gap minus ``d``) is taken.  ``c = 1`` is
            the paper's pure random walk; with 4 the walk separates the robots in fewer steps (on
            ObstaclesB: a third of the travel and no time-outs, see the README).  Each draw has
            ``(group, u)`` uniform over ``{groups} x [0, walk_u]`` conditioned on the step being
            collision-free, sampled directly (group uniform among those that can move ``walk_buffer``,
            ``u`` uniform on the group's free interval shortened by ``walk_buffer``).
        walk_min_steps: random-walk steps taken after every predicted collision before the
            separation test may end the walk (default 1).
        margin: extra gap kept by every executed step, robots to robots, and ``margin / 2`` to
            obstacles and walls [length units] (default 0.01: a buffer for a later noise model; the
            goals of the registered scenarios are at least 0.2 apart, so they stay reachable).
        nc_retries: NC solves tried in one re-plan before falling back to a random walk when none
            reaches the goals (default 3; each draws a new seed, hence a new activation sequence).
        n_steps: NC plan length k; ``None`` uses the solver's default (8 n).
        solver: the NC solver, default :func:`stressbot_gym.planning.nc.solve_min_effort` (same signature).
        nc_options: extra keywords for the solver, over the default ``{"max_iter": 20}``: most plans
            are left at a predicted collision, so a coarser effort optimisation (20 SLSQP
            iterations instead of 50) halves the time per case for about 3% more travel.
        replan_tolerance: deviation of the state from the plan's prediction that triggers a
            re-plan [length units / rad] (default 1e-6; without noise the two agree exactly).
        max_steps: step budget of an episode; default the environment's ``max_episode_steps``
            (else 10,000).  When it is used up the policy reports ``timed_out`` and holds.
        time_budget: wall-time budget of an episode's ``predict`` calls [s] (default 30, about
            40 times NC-CA's mean on the Table II cases; the paper's time-out is "15 times the
            average").  When it is used up the policy reports ``timed_out`` and holds.
        check_values: see :class:`agents.scripted.ScriptedPolicy`.

    ``info`` after an episode: ``planning_time`` (s in ``predict``), ``timed_out``, ``status``
    (``"running" | "done" | "timed_out"``), ``timeout_reason``, ``n_steps``, ``n_replans``
    (plans after the first), ``n_nc_calls``, ``n_nc_failures``, ``nc_time``, ``plan_travel``,
    ``n_random_walk_steps``, ``n_walks`` (random-walk phases), ``n_creep_steps``, ``n_walk_holds``
    (walk steps with nothing collision-free to do), ``n_predicted_collisions``, ``n_buffer_stops``
    (plans left because a step would end within ``walk_buffer`` of a contact), ``n_plan_steps``
    (executed NC steps), ``n_sweeps``.

    Raises:
        ValueError: an option out of range (negative ``d``, zero budget, ...).
        TypeError: ``env`` is not a StressBot environment, or a non-callable ``solver``.
    """

    name = "nc_ca"

    def __init__(
        self,
        env: Any,
        seed: int | None = None,
        *,
        d: float = 1.0,
        d_wall: float = 0.0,
        lookahead: int | None = 1,
        walk_u: float | None = None,
        walk_buffer: float = 0.25,
        walk_tries: int = 50,
        walk_candidates: int = 4,
        walk_min_steps: int = 1,
        margin: float = 0.01,
        nc_retries: int = 3,
        n_steps: int | None = None,
        solver: Callable[..., Any] | None = None,
        nc_options: Mapping[str, Any] | None = None,
        replan_tolerance: float = 1e-6,
        max_steps: int | None = None,
        time_budget: float = 30.0,
        check_values: bool = True,
    ) -> None:
        super().__init__(
            env,
            seed,
            n_steps=n_steps,
            solver=solver,
            nc_options={**DEFAULT_NC_OPTIONS, **dict(nc_options or {})},
            replan_tolerance=replan_tolerance,
            max_steps=max_steps,
            time_budget=time_budget,
            check_values=check_values,
        )
        sc = self.scenario
        check_positive("d", d, allow_zero=True)
        check_positive("d_wall", d_wall, allow_zero=True)
        if lookahead is not None:
            check_positive("lookahead", lookahead, integer=True)
        check_positive("walk_buffer", walk_buffer, allow_zero=True)
        check_positive("walk_tries", walk_tries, integer=True)
        check_positive("walk_candidates", walk_candidates, integer=True)
        check_positive("walk_min_steps", walk_min_steps, allow_zero=True, integer=True)
        check_positive("nc_retries", nc_retries, integer=True)
        if walk_u is not None:
            check_positive("walk_u", walk_u)
            if walk_u > sc.u_max:
                raise ValueError(f"walk_u must be <= u_max = {sc.u_max}, got {walk_u!r}")
        w, h = sc.arena_size
        if 2.0 * d_wall > min(w, h):
            raise ValueError(f"d_wall = {d_wall} cannot be met in a {w} x {h} arena")
        # A walk can only end if n discs of radius R + d/2 around the pivots fit, disjoint, into the
        # arena grown by that radius (necessary, not sufficient): refuse separations that cannot.
        rho = float(sc.robot_radius) + 0.5 * float(d)
        if sc.n_robots > 1 and sc.n_robots * math.pi * rho**2 > (w + 2 * rho) * (h + 2 * rho):
            raise ValueError(
                f"d = {d} cannot be met: {sc.n_robots} robots kept {d} apart do not fit in a {w} x {h} arena"
            )
        self.d = float(d)
        self.d_wall = float(d_wall)
        self.lookahead = None if lookahead is None else int(lookahead)
        self.walk_u = float(sc.u_max if walk_u is None else walk_u)
        self.walk_buffer = float(walk_buffer)
        self.walk_tries = int(walk_tries)
        self.walk_candidates = int(walk_candidates)
        self.walk_min_steps = int(walk_min_steps)
        self.nc_retries = int(nc_retries)
        self.checker = SweepChecker(sc, margin)
        self.margin = self.checker.margin
        # The true footprints (no margin), for the separation test that ends a walk.
        self._world = CollisionWorld(
            sc.arena_size, sc.robot_radius, obstacles=sc.obstacles, polygons=getattr(sc, "polygons", ())
        )
        self._mode = "plan"
        self._walked = 0
        self._collision_at: int | None = None

    def _clear_info(self) -> None:
        super()._clear_info()
        self.info.update(
            {
                "n_walks": 0,
                "n_walk_holds": 0,
                "n_predicted_collisions": 0,
                "n_buffer_stops": 0,
                "n_creep_steps": 0,
                "n_plan_steps": 0,
                "n_sweeps": 0,
            }
        )

    def _begin_episode(self) -> None:
        super()._begin_episode()
        self._mode = "plan"
        self._walked = 0
        self._collision_at = None

    # -- Algorithm 1 ------------------------------------------------------------------------------------

    def _act(self, positions: FloatArray, headings: FloatArray, goals: FloatArray) -> tuple[int, float]:
        sweeps0 = self.checker.n_sweeps
        try:
            return self._decide(positions, headings, goals)
        finally:
            self.info["n_sweeps"] += self.checker.n_sweeps - sweeps0

    def _decide(self, P: FloatArray, H: FloatArray, G: FloatArray) -> tuple[int, float]:
        if self._at_goals(P, G):
            self.info["status"] = "done"
            return self._hold()
        if not self._budget_left():
            return self._hold()
        if self._mode == "walk":
            if self._walked >= self.walk_min_steps and self._separated(P):
                self._mode = "plan"
                self.plan = None
            else:
                return self._walk_step(P, H)
        if not self._on_plan(P, H):
            if not self._replan(P, H, G):
                return self._start_walk(P, H)
        plan = self.plan
        assert plan is not None
        j = plan.index
        g, u = int(plan.sequence[j]), float(plan.u[j])
        c = self._collision_at
        if c is not None:
            # Not the final phase: follow the plan up to `lookahead` steps before its first predicted
            # collision, and stop early where a step would end within walk_buffer of a contact, so
            # that the random walk always has room to move.
            if self.lookahead is None or j > c - self.lookahead:
                self.info["n_predicted_collisions"] += 1
                return self._start_walk(P, H)
            if not self.checker.is_free(P, H, g, u + self.walk_buffer):
                self.info["n_buffer_stops"] += 1
                return self._start_walk(P, H)
        plan.index += 1
        self.info["n_plan_steps"] += 1
        return g, u

    def _replan(self, P: FloatArray, H: FloatArray, G: FloatArray) -> bool:
        """Solve NC from the current state (up to ``nc_retries`` times).

        Returns ``False`` if no solve reaches the goals.
        """
        if self.info["n_nc_calls"] > 0:
            self.info["n_replans"] += 1
        best: NCPlan | None = None
        for _ in range(self.nc_retries):
            plan = self._solve(P, H, G)
            if plan is not None and plan.reaches_goals:
                best = plan
                break
            if self._elapsed() >= self.time_budget:
                break
        self.plan = best
        self._collision_at = None if best is None else self._first_collision(best)
        return best is not None

    def _first_collision(self, plan: NCPlan) -> int | None:
        """Index of the plan's first step predicted to collide, or ``None`` (swept from predicted states)."""
        return self.checker.first_collision(plan.positions, plan.headings, plan.sequence, plan.u, plan.index)

    def _start_walk(self, P: FloatArray, H: FloatArray) -> tuple[int, float]:
        self._mode = "walk"
        self._walked = 0
        self.plan = None
        self.info["n_walks"] += 1
        return self._walk_step(P, H)

    def _walk_step(self, P: FloatArray, H: FloatArray) -> tuple[int, float]:
        """One group-based random-walk step, swept collision-free before it is returned.

        The group is uniform over the groups that can move at all, ``u`` uniform over the group's
        collision-free inputs ``[0, min(walk_u, u_free))``: exactly the distribution of drawing
        ``(group, u)`` uniformly and rejecting colliding draws, without the wasted draws.
        """
        rng = self.np_random
        m = self.scenario.n_groups
        self._walked += 1
        self.info["n_random_walk_steps"] += 1
        free = np.array([self.checker.free_length(P, H, g, self.walk_u) for g in range(m)])
        # Stop walk_buffer short of the first contact along the members' rays: a walk that drives
        # robots right up to each other can lock the swarm (every group then has a member facing a
        # contact, and a robot only turns while another group drives).
        room = np.where(free >= self.walk_u, free, free - self.walk_buffer)
        movable = np.flatnonzero(room > 1e-9)
        if movable.size == 0:
            return self._creep(P, H, free)
        best: tuple[int, float] | None = None
        best_sep = -math.inf
        found = 0
        for _ in range(self.walk_tries if movable.size else 0):
            g = int(movable[rng.integers(movable.size)])
            u = float(rng.uniform(0.0, room[g]))
            if not self.checker.is_free(P, H, g, u):
                room[g] *= 0.5  # rounding at the contact boundary: shrink and redraw
                continue
            found += 1
            if self.walk_candidates == 1:
                return g, u
            sep = self._separation(P + self.checker.displacements(H, g, u))
            if sep > best_sep:
                best, best_sep = (g, u), sep
            if found >= self.walk_candidates:
                break
        if best is not None:
            return best
        self.info["n_walk_holds"] += 1
        return self._hold()

    def _creep(self, P: FloatArray, H: FloatArray, free: FloatArray) -> tuple[int, float]:
        """Escape step when every group is within ``walk_buffer`` of a contact.

        A robot facing a contact can only be turned away by driving another group, whose members
        then move closer to their own contacts.  Blind small steps converge into a deadlock, so the
        creep compares ``u`` at 8 points of each group's free interval and takes the one after which
        the groups have the most room (sum of their free lengths, each capped at ``walk_buffer``).
        """
        best: tuple[int, float] | None = None
        best_score = -math.inf
        m = self.scenario.n_groups
        for g in np.flatnonzero(free > 1e-9).tolist():
            for frac in (np.arange(8) + self.np_random.random()) / 8.0:
                u = float(free[g] * frac * (1.0 - 1e-6))
                if u <= 0.0 or not self.checker.is_free(P, H, g, u):
                    continue
                P2, H2 = self.robot.step(P, H, g, u)
                after = [self.checker.free_length(P2, H2, k, self.walk_buffer) for k in range(m)]
                score = float(np.sum(after))
                if score > best_score:
                    best, best_score = (g, u), score
        self.info["n_creep_steps"] += 1
        if best is None:
            self.info["n_walk_holds"] += 1
            return self._hold()
        return best

    # -- separation test --------------------------------------------------------------------------------

    def _separation(self, P: FloatArray) -> float:
        """``min(gap - d)`` over robots and obstacles (and walls, with ``d_wall``); ``>= 0`` ends a walk."""
        world = self._world
        sep = float(world.robot_gaps(P).min()) - self.d if P.shape[0] > 1 else math.inf
        if world.n_obstacles:
            sep = min(sep, float(world.obstacle_gaps(P).min()) - self.d)
        if self.d_wall > 0.0:
            sep = min(sep, float(world.wall_gaps(P).min()) - self.d_wall)
        return sep

    def _separated(self, P: FloatArray) -> bool:
        return self._separation(P) >= 0.0
