"""NC-CA: numerical control with collision avoidance (paper Sec. IV-B, Algorithm 1).

The policy alternates two phases until every robot is on its goal.

*Numerical control (NC).* Solve the minimum-effort problem (eq. 8) from the exact current state with
:func:`stressbot_gym.planning.nc.solve_min_effort` and execute the plan one step per
:meth:`~NCCAPolicy.predict`. Right after planning, the whole plan is swept with the environment's own
swept-disc geometry (:meth:`stressbot_gym.sim.geometry.CollisionWorld.sweep`, footprints grown by
``margin / 2``, see :class:`stressbot_gym.planning.collisions.SweepChecker`) from its predicted states, which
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
``goal_tolerance``, so the environment's ``terminated`` fires on the plan's last step.  With
``stop_in_tolerance`` (default) a plan is already final if every robot enters the tolerance before
its first predicted collision, and it is cut there.

*Defaults since issue 12.*  Each re-plan compares ``n_candidates`` NC plans and, with
``follow="progress"``, follows the best one only to its predicted state closest to the goals (goal
potential along shortest paths around obstacles), re-planning from there; the walk above starts only
when no candidate makes progress, and its draws are scored by separation plus the groups' free room.
NC aims at goals spread apart inside the tolerance (``goal_slack``), and progress plans keep clear
of the walls (``wall_clearance``).  On the RL ladder's rungs (``r = u_max / 2 pi``, tolerance 1) the
paper's version timed out on 75 % of Random5Easy: NC's plans there loop far outside the arena and
collide within a few steps, and walks left robots pinned against walls.  :data:`PAPER_OPTIONS`
restores Algorithm 1 as written.

Every step the policy takes has been swept collision-free from the actual state, so no step
collides; :mod:`stressbot_gym.verification.replay` re-checks whole episodes independently by fine
sub-stepping.  The walk's separation test uses the public gap queries of
:class:`~stressbot_gym.sim.geometry.CollisionWorld`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from typing import Any, ClassVar

import numpy as np

from stressbot_gym.agents.scripted import NCPolicyBase, check_positive
from stressbot_gym.planning.collisions import SweepChecker, wall_room
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray

__all__ = [
    "DEFAULT_NC_OPTIONS",
    "FOLLOW_MODES",
    "PAPER_OPTIONS",
    "SCALE_OPTIONS",
    "SUBGOAL_OPTIONS",
    "NCCAPolicy",
    "SweepChecker",
]

FOLLOW_MODES = ("collision", "progress")
"""Values of :class:`NCCAPolicy`'s ``follow`` option."""

PAPER_OPTIONS: dict[str, Any] = {
    "follow": "collision",
    "n_candidates": 1,
    "stop_in_tolerance": False,
    "goal_slack": 0.0,
    "walk_candidates": 1,
    "walk_room": 0.0,
    "walk_stall": None,
    "wall_clearance": 0.0,
    "live_turn": 0.0,
}
"""``NCCAPolicy(env, **PAPER_OPTIONS)`` is the paper's Algorithm 1 as written: one NC plan followed up
to its first predicted collision, then a pure group-based random walk.  (Until issue 12 the default
was this with ``walk_candidates=4``.)"""

DEFAULT_NC_OPTIONS: dict[str, Any] = {"max_iter": 20, "scale": False}
"""Solver keywords NC-CA passes unless overridden (see ``nc_options``).  ``scale=False`` keeps NC's
defaults at every swarm size: NC-CA's options (these, :data:`SUBGOAL_OPTIONS`, :data:`SCALE_OPTIONS`)
were measured on them, and NC's own large-swarm settings (``lp_rounds``, ``lp_insert``, which it takes
by itself from :data:`stressbot_gym.planning.nc.SCALE_FROM_N` robots on) re-allocate the drives by a
linear programme that knows nothing of NC-CA's clearance term or capped leading drives."""


def _subgoal_options() -> dict[str, Any]:
    # NC's adjoint gradient (its compiled kernels: the same problem to round-off, a twentieth of the
    # time per evaluation), not its steps_per_robot or lp_rounds: with those, 14-robot episodes ran to
    # the step limit (two tried with both, one with steps_per_robot alone; the cause is not measured).
    # Four candidates per re-plan instead of eight: at n = 30 the planning time is the NC solves, and
    # eight solved no more of the first three 30-robot cases (2 of 3 each) with more solves per case
    # (README, "Large swarms"; three cases do not rank them finely, the outcomes flip on round-off).
    return {"subgoal": 3.0, "n_candidates": 4, "nc_options": {**DEFAULT_NC_OPTIONS, "adjoint": True}}


SUBGOAL_OPTIONS: dict[str, Any] = _subgoal_options()
"""``NCCAPolicy(env, **SUBGOAL_OPTIONS)``: the first large-swarm variant of issue 14 (until
2026-12-23 :data:`SCALE_OPTIONS`): NC plans towards sub-goals at most ``subgoal`` ahead of every robot,
with NC's adjoint gradient and four candidate plans per re-plan (README, "Large swarms")."""


_WALL_SLACK = 0.05
"""How far beyond ``wall_clearance`` NC's clearance box keeps the pivots [length units]: the term is
soft, so a box right at the cut line would be crossed by a hair and cut the plan there."""


def _scale_options() -> dict[str, Any]:
    # Measured on Random30 (README, "Large swarms"): with the clearance term NC-CA's first plan has
    # no predicted collision instead of one at step 9, so each plan can be shorter (4 steps per
    # robot instead of 8: more progress per step); the effort phase then needs its iterations (with
    # 20 the relaxation is not yet feasible when it stops, and the term changes nothing).  Four
    # candidates per re-plan solved the same ten 30-robot cases in about the same time as one.
    # On Random62 (2026-12-24, README): plans are followed whole or hardly at all (the potential
    # falls mostly in their last steps), so what counts is a collision-free plan.  Of eight first
    # plans (benchmarks/nc_clearance.py --n 62 --cases 8) 6 are collision-free with these options,
    # 2 with hops of 6 instead of 3, 4 without capped leading drives (lead_margin: robots that
    # start facing a wall or a neighbour drive into it) and 3 without the repairs
    # (clearance_repairs: the soft term leaves overlaps).  A second candidate is solved only when
    # the first is not final, and then saves a random walk, which can undo a hop's progress.
    nc = {
        "adjoint": True,
        "max_iter": 100,
        "steps_per_robot": 4,
        "clearance_samples": 2,
        "clearance_weight": 100.0,
        "clearance_repairs": 3,
    }
    return {"subgoal": 3.0, "n_candidates": 2, "plan_clearance": 0.6, "lead_margin": 0.25, "nc_options": nc}


SCALE_OPTIONS: dict[str, Any] = _scale_options()
"""``NCCAPolicy(env, **SCALE_OPTIONS)``: the large-swarm variant of issue 14.  NC plans towards
sub-goals at most ``subgoal`` ahead of every robot, keeps the robots ``plan_clearance`` apart along
its paths (NC's clearance term, repaired where it leaves contacts) and caps the drives of robots
that start facing a contact (``lead_margin``), a second candidate plan only when the first is not
final; everything else is the default.  :data:`SUBGOAL_OPTIONS` is the variant before the clearance term."""


class NCCAPolicy(NCPolicyBase):
    """Algorithm 1 of the paper (NC-CA) as a :class:`stressbot_gym.agents.base.Policy`.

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
        walk_candidates: collision-free draws ``c`` compared per random-walk step (default 16; 4
            until issue 12): the draw with the best score (separation, plus room with ``walk_room``)
            is taken.  ``c = 1`` is the paper's pure random walk; with 4 the walk separates the
            robots in fewer steps (on ObstaclesB: a third of the travel and no time-outs, see the
            README).  Each draw has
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
        n_candidates: NC plans solved per re-plan, each from a new seed (default 8; 4 before the
            ObstaclesEasy fix of issue 12, where the slow episodes it left ran into the 300-step
            limit; 1 is the paper's one plan).  The first *final* plan (it enters the goal
            tolerance before its first predicted collision, within the step budget) ends the search
            and is followed; else the candidate whose leaving state has the lowest goal potential
            (see ``follow``).
        follow: how far a plan that is not final is followed.  ``"collision"`` (the paper's,
            :data:`PAPER_OPTIONS`): up to ``lookahead`` steps before its first predicted collision,
            then a random walk.  ``"progress"`` (default): only up to the predicted state of least
            goal potential before that point (the summed distance of the robots to their goals'
            tolerance discs, along shortest paths around the obstacles), then re-plan at once; the
            walk starts only when no candidate gets ``min_progress`` closer.  Greedy progress keeps
            re-planning from states that NC-CA has already made better, instead of walking from
            wherever the collision left the swarm.
        stop_in_tolerance: a plan is final, and is cut, at the first step after which every robot
            is within the goal tolerance, even if it would collide later (default ``True``: the
            environment ends the episode there).  ``False``: only plans with no predicted
            collision at all are final, as in the paper.
        min_progress: with ``follow="progress"``, the least decrease of the goal potential [length
            units] a plan prefix must bring (default 0.05).
        goal_slack: NC plans to targets moved apart from the goals by pairwise repulsion, each at
            most ``goal_slack * goal_tolerance`` from its goal (default 0.5; 0: the goals themselves).
            Goals may be one footprint diameter plus 0.2 apart, so robots on them are never ``d``
            apart, the walk cannot separate them and NC's last steps squeeze past each other; with
            the ladder's tolerance 1.0, a slack of 0.5 puts them ``d`` apart.
        walk_room: weight of the groups' room in the walk's choice among its ``walk_candidates``
            (default 1; 0: separation only).  The room is the mean free drive of the groups after the
            step, as a fraction of ``u_max``; it rewards turning a robot away from a wall or a
            neighbour it faces, which the separation alone never does.
        walk_max_steps: end a walk after this many steps even if the robots are not ``d`` apart
            (default ``None``: only the separation ends it, as in the paper).
        walk_stall: with ``walk_candidates > 1``, take the first (uniformly random) draw instead of
            the best one when the best improves the walk's score by less than this (default
            0.01; ``None``: always the best).  Without it a greedy walk can stall at a local maximum,
            taking ever smaller steps.
        wall_clearance: with ``follow="progress"``, a plan that is not final is cut before the first
            step that brings a pivot closer than this to a wall [length units] (a robot already
            closer may only move away; default 1; 0: no cut).  The plans of NC ignore the arena, and a
            robot left facing a wall turns only while another group drives.  With
            ``plan_clearance`` a robot may come as close as it starts or as the plan ends it.
        live_turn: a plan prefix that is not final, and a walk step, must leave the swarm *live*:
            some group can drive ``live_turn * r`` (capped at ``u_max``), which turns every
            non-member by up to ``live_turn`` [rad] (default pi; 0 switches the test off).  A robot
            facing a contact turns only while a group it is not in drives; if every group has such
            a member, the walk and the creep take ever smaller steps for the rest of the episode.
            Progress plans are cut at the best live state instead, and the walk prefers live draws
            (drawing on, up to ``walk_tries``, until one is among its candidates).
        live_tries: how many of a progress plan's best states (by goal potential) are tested for
            liveness before the plan is given up (default 8).
        potential_grid: cell size of the shortest-path grid of the goal potential when the scenario
            has obstacles [length units] (default 0.2).
        subgoal: NC plans towards sub-goals: every robot's target is moved onto the straight line
            from the robot to its (spread) target, at most ``subgoal`` [length units] from the robot
            (default ``None``: the targets themselves).  In a large swarm a plan to the far goals
            crosses paths within its first few steps (at n = 14 the median NC plan has its first
            overlap within the first 10 % of its steps, ``benchmarks/scale.py``), so NC-CA re-plans
            almost every step; short hops keep each plan local.  With ``plan_clearance`` the
            sub-goals of robots still more than ``subgoal`` from their targets are pushed apart
            as the goals are (``2 R + d``, each by at most ``subgoal / 4``): straight-line sub-goals
            can lie on top of each other, and a plan that must end there collides in its last steps.
        plan_clearance: NC plans keep every pair of pivots ``2 R + plan_clearance`` apart, and
            pivots ``R + plan_clearance / 2`` from the walls and circular obstacles, through a soft
            term in NC's effort phase (:class:`~stressbot_gym.planning.nc.NCOptions`, ``clearance``)
            [length units] (default ``None``: NC ignores collisions, the paper's).  Plans that cross
            fewer paths are followed further before their first predicted collision: at n = 30 an
            episode took a median of 11.5 NC solves with it and about 1,300 without (README,
            "Large swarms").  Polygon obstacles are left to the sweep.  Needs the default solver's options.
            The box keeps the pivots just beyond ``wall_clearance`` of the walls (where
            ``follow="progress"`` cuts a plan), and NC's ``clearance_repairs`` (if set in
            ``nc_options``) test the sweep's own limits: footprints ``margin`` apart, pivots inside
            the arena.
        lead_margin: NC caps every robot's drives before its first turn (NC's ``lead_room``) at how
            far it can drive along its heading before it comes within ``margin`` of a robot, a
            circular obstacle or a wall (the others standing), less ``lead_margin`` [length units]
            (default ``None``: no caps).  A robot that starts facing a neighbour or a wall close by
            otherwise drives into it in the plan's first steps: at n = 62, 4 of 8 first plans were
            collision-free without the caps and 6 of 8 with them (README, "Large swarms").
        n_steps: NC plan length k; ``None`` uses the solver's default (8 n).
        solver: the NC solver, default :func:`stressbot_gym.planning.nc.solve_min_effort` (same signature).
        nc_options: extra keywords for the solver, over the default ``{"max_iter": 20, "scale": False}``
            (:data:`DEFAULT_NC_OPTIONS`): most plans are left at a predicted collision, so a coarser
            effort optimisation (20 SLSQP iterations instead of 50) halves the time per case for
            about 3% more travel; ``scale=False``: NC's defaults at every size (see there).
        replan_tolerance: deviation of the state from the plan's prediction that triggers a
            re-plan [length units / rad] (default 1e-6; without noise the two agree exactly).
        max_steps: step budget of an episode; default the environment's ``max_episode_steps``
            (else 10,000).  When it is used up the policy reports ``timed_out`` and holds.
        time_budget: wall-time budget of an episode's ``predict`` calls [s] (default 120; 30 until
            issue 12, about 40 times NC-CA's mean on the Table II cases; the paper's time-out is
            "15 times the average").  The easy obstacle rung solves NC a few hundred times per
            episode, and at a load of 9 on the 2-core machine 30 s cut half of its episodes short.
            When it is used up the policy reports ``timed_out`` and holds.
        check_values: see :class:`stressbot_gym.agents.scripted.ScriptedPolicy`.

    ``info`` after an episode: ``planning_time`` (s in ``predict``), ``timed_out``, ``status``
    (``"running" | "done" | "timed_out"``), ``timeout_reason``, ``n_steps``, ``n_replans``
    (plans after the first), ``n_nc_calls``, ``n_nc_failures``, ``nc_time``, ``plan_travel``,
    ``n_random_walk_steps``, ``n_walks`` (random-walk phases), ``n_creep_steps``, ``n_walk_holds``
    (walk steps with nothing collision-free to do), ``n_predicted_collisions``, ``n_buffer_stops``
    (plans left because a step would end within ``walk_buffer`` of a contact), ``n_dead_ends``
    (progress-plan states and walk draws refused because they lock the swarm, see ``live_turn``;
    a walk step that found only such draws counts too), ``n_plan_steps``
    (executed NC steps), ``n_sweeps``, ``n_walk_stalls`` (walk steps taken at random by
    ``walk_stall``).

    Raises:
        ValueError: an option out of range (negative ``d``, zero budget, ...).
        TypeError: ``env`` is not a StressBot environment, or a non-callable ``solver``.
    """

    name = "ncca"
    PRESETS: ClassVar[dict[str, Mapping[str, Any]]] = {"scale": SCALE_OPTIONS, "subgoal": SUBGOAL_OPTIONS}
    """Named option sets (``evaluate.py --policy-options ncca:preset=scale``): :data:`SCALE_OPTIONS`,
    :data:`SUBGOAL_OPTIONS`."""
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (14, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses from 14 robots
    on when none
    is given: on held-out Random14 episodes it was 3x faster than the defaults with less travel, on Random5
    the defaults were faster and shorter (docs: the README's "Policy options")."""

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
        walk_candidates: int = 16,
        walk_min_steps: int = 1,
        margin: float = 0.01,
        nc_retries: int = 3,
        n_candidates: int = 8,
        follow: str = "progress",
        stop_in_tolerance: bool = True,
        min_progress: float = 0.05,
        goal_slack: float = 0.5,
        walk_room: float = 1.0,
        walk_max_steps: int | None = None,
        potential_grid: float = 0.2,
        wall_clearance: float = 1.0,
        walk_stall: float | None = 0.01,
        live_turn: float = math.pi,
        live_tries: int = 8,
        subgoal: float | None = None,
        plan_clearance: float | None = None,
        lead_margin: float | None = None,
        n_steps: int | None = None,
        solver: Callable[..., Any] | None = None,
        nc_options: Mapping[str, Any] | None = None,
        replan_tolerance: float = 1e-6,
        max_steps: int | None = None,
        time_budget: float = 120.0,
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
        check_positive("n_candidates", n_candidates, integer=True)
        check_positive("min_progress", min_progress, allow_zero=True)
        check_positive("goal_slack", goal_slack, allow_zero=True)
        check_positive("walk_room", walk_room, allow_zero=True)
        check_positive("potential_grid", potential_grid)
        check_positive("wall_clearance", wall_clearance, allow_zero=True)
        if walk_stall is not None:
            check_positive("walk_stall", walk_stall, allow_zero=True)
        check_positive("live_turn", live_turn, allow_zero=True)
        check_positive("live_tries", live_tries, integer=True)
        if walk_max_steps is not None:
            check_positive("walk_max_steps", walk_max_steps, integer=True)
        if subgoal is not None:
            check_positive("subgoal", subgoal)
        if goal_slack >= 1.0:
            raise ValueError(
                f"goal_slack must be below 1 (a fraction of the goal tolerance), got {goal_slack!r}"
            )
        if follow not in FOLLOW_MODES:
            raise ValueError(f"follow must be one of {', '.join(map(repr, FOLLOW_MODES))}, got {follow!r}")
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
        self.n_candidates = int(n_candidates)
        self.follow = str(follow)
        self.stop_in_tolerance = bool(stop_in_tolerance)
        self.min_progress = float(min_progress)
        self.goal_slack = float(goal_slack)
        self.walk_room = float(walk_room)
        self.walk_max_steps = None if walk_max_steps is None else int(walk_max_steps)
        self._targets: tuple[bytes, FloatArray] | None = None
        self._fields: tuple[bytes, _GeodesicField] | None = None
        self.potential_grid = float(potential_grid)
        self.wall_clearance = float(wall_clearance)
        self.walk_stall = None if walk_stall is None else float(walk_stall)
        self.live_turn = float(live_turn)
        self.live_tries = int(live_tries)
        self.subgoal = None if subgoal is None else float(subgoal)
        if plan_clearance is not None:
            check_positive("plan_clearance", plan_clearance, allow_zero=True)
        self.plan_clearance = None if plan_clearance is None else float(plan_clearance)
        if lead_margin is not None:
            check_positive("lead_margin", lead_margin, allow_zero=True)
        self.lead_margin = None if lead_margin is None else float(lead_margin)
        self.checker = SweepChecker(sc, margin)
        self.margin = self.checker.margin
        if self.plan_clearance is not None:
            self.nc_options.update(self._clearance_options(self.plan_clearance))
        # The true footprints (no margin), for the separation test that ends a walk.
        self._world = CollisionWorld(
            sc.arena_size, sc.robot_radius, obstacles=sc.obstacles, polygons=getattr(sc, "polygons", ())
        )
        self._circles = np.array(self._world.obstacles, dtype=np.float64).reshape(-1, 3)
        self._mode = "plan"
        self._walked = 0
        self._collision_at: int | None = None

    def _solve_options(self, P: FloatArray, H: FloatArray) -> Mapping[str, Any]:
        """``nc_options``, with ``lead_margin`` the free drive of every robot from this state (NC's
        ``lead_room``)."""
        if self.lead_margin is None:
            return self.nc_options
        return {**self.nc_options, "lead_room": tuple(self.lead_room(P, H).tolist())}

    def lead_room(self, P: FloatArray, H: FloatArray) -> FloatArray:
        """``(n,)`` [length units]: how far each robot can drive along its heading, the others
        standing, before it comes within the sweep's margin of a robot, a circular obstacle or a
        wall, less ``lead_margin`` (at least 0).  Polygon obstacles are left to the sweep."""
        sc = self.scenario
        R, m = float(sc.robot_radius), self.margin
        e = np.stack((np.cos(H), np.sin(H)), axis=1)
        room = np.full(P.shape[0], np.inf)

        def discs(centres: FloatArray, reach: FloatArray, skip_self: bool) -> None:
            # |p + t e - c| = reach: the first t >= 0 at which the pivot enters the disc.
            d = P[:, None, :] - centres[None]
            b = np.einsum("ijk,ik->ij", d, e)
            c = np.einsum("ijk,ijk->ij", d, d) - reach[None] ** 2
            disc = b * b - c
            t = np.where(disc >= 0.0, -b - np.sqrt(np.maximum(disc, 0.0)), np.inf)
            # Already inside and not leaving: no room; ahead of the disc or moving away: the root.
            t = np.where(c < 0.0, np.where(b < 0.0, 0.0, np.inf), np.where(t >= 0.0, t, np.inf))
            if skip_self:
                np.fill_diagonal(t, np.inf)
            np.minimum(room, t.min(axis=1), out=room)

        if P.shape[0] > 1:
            discs(P, np.full(P.shape[0], 2.0 * R + m), True)
        if self._circles.shape[0]:
            discs(self._circles[:, :2], self._circles[:, 2] + R + 0.5 * m, False)
        np.minimum(room, wall_room(P, H, self.checker.arena, 0.5 * m), out=room)
        return np.maximum(room - float(self.lead_margin or 0.0), 0.0)

    def _clearance_options(self, c: float) -> dict[str, Any]:
        """NC's ``clearance*`` keywords for ``plan_clearance = c`` in this scenario.

        Pairs of pivots ``2 R + c`` apart, pivots ``R + c / 2`` from circular obstacles, and from
        the walls at least that, or just beyond ``wall_clearance`` with ``follow="progress"``: a plan
        that is not final is cut where a pivot comes closer than that (:meth:`_wall_leave`).  The
        hard limit of NC's repairs is the sweep's: footprints ``margin`` apart, pivots ``margin / 2``
        inside the arena.
        """
        sc = self.scenario
        R = float(sc.robot_radius)
        w, h = (float(v) for v in sc.arena_size)
        rim = R + 0.5 * c
        wall = max(rim, self.wall_clearance + _WALL_SLACK if self.follow == "progress" else 0.0)
        circles = tuple((float(x), float(y), float(rad) + rim) for x, y, rad in sc.obstacles)
        m = 0.5 * self.margin
        return {
            "clearance": 2.0 * R + c,
            "clearance_box": (wall, w - wall, wall, h - wall),
            "clearance_circles": circles,
            "clearance_hard": min(2.0 * R + self.margin, 2.0 * R + c),
            "clearance_hard_box": (m, w - m, m, h - m),
        }

    def _clear_info(self) -> None:
        super()._clear_info()
        self.info.update(
            {
                "n_walks": 0,
                "n_walk_holds": 0,
                "n_walk_stalls": 0,
                "n_predicted_collisions": 0,
                "n_buffer_stops": 0,
                "n_dead_ends": 0,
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
            long_enough = self.walk_max_steps is not None and self._walked >= self.walk_max_steps
            if self._walked >= self.walk_min_steps and (long_enough or self._separated(P)):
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
        """Solve NC from the current state and pick the plan to follow among ``n_candidates`` solves.

        A candidate that enters the goal tolerance before its first predicted collision (the whole
        plan, without ``stop_in_tolerance``) is *final*: the first final one within the step budget
        is taken at once.  Other candidates are ranked by the goal potential (:meth:`_potential`) of the
        state where the policy would leave them.  Returns ``False`` if no solve reaches the goals,
        or, with ``follow="progress"``, if no candidate gets any closer to them.
        """
        if self.info["n_nc_calls"] > 0:
            self.info["n_replans"] += 1
        phi0 = self._potential(P, G)
        T = self.hop_targets(P, G)
        best: tuple[tuple[float, float], NCPlan, int | None] | None = None
        for _ in range(self.n_candidates):
            plan = self._solve_reaching(P, H, T)
            if plan is None:
                break
            choice = self._assess(plan, G, phi0)
            if choice is not None and (best is None or choice[0] < best[0]):
                best = choice
            # A final plan within the step budget ends the search: more solves could only save travel.
            if (best is not None and best[0][0] == 0.0) or self._elapsed() >= self.time_budget:
                break
        if best is None:
            self.plan, self._collision_at = None, None
            return False
        _, self.plan, self._collision_at = best
        return True

    def _solve_reaching(self, P: FloatArray, H: FloatArray, G: FloatArray) -> NCPlan | None:
        """One NC plan that reaches the goals, trying up to ``nc_retries`` seeds; ``None`` if none does."""
        for _ in range(self.nc_retries):
            plan = self._solve(P, H, G)
            if plan is not None and plan.reaches_goals:
                return plan
            if self._elapsed() >= self.time_budget:
                break
        return None

    def _assess(
        self, plan: NCPlan, G: FloatArray, phi0: float
    ) -> tuple[tuple[float, float], NCPlan, int | None] | None:
        """``(rank key, plan to follow, its first predicted collision)`` for one candidate, or ``None``.

        The key sorts finals first (``(0, travel)``), then the others by the potential where they are
        left (``(1, potential)``).  Plans are cut where the policy will stop following them, so that
        the next re-plan starts exactly there.
        """
        c = self._first_collision(plan)
        end = self._tolerance_index(plan, G) if self.stop_in_tolerance else None
        if c is None and end is None:
            end = len(plan.u)
        if end is not None and (c is None or c >= end):
            cut = _cut_plan(plan, end, self.robot)
            fits = end <= self.max_steps - self._steps
            return (0.0 if fits else 0.5, cut.travel), cut, None
        leave = self._leave_index(plan, c)
        if self.follow == "collision":
            return (1.0, self._potential(plan.positions[leave], G)), plan, c
        leave = self._wall_leave(plan, leave)
        if leave == 0:
            return None
        # follow="progress": stop at the predicted state closest to the goals before the collision,
        # among the states the swarm can still get out of (see _live).
        phis = np.array([self._potential(plan.positions[j], G) for j in range(1, leave + 1)])
        for j in (np.argsort(phis, kind="stable")[: self.live_tries] + 1).tolist():
            if phis[j - 1] >= phi0 - self.min_progress:
                return None
            if self._live(plan.positions[j], plan.headings[j]):
                return (1.0, float(phis[j - 1])), _cut_plan(plan, j, self.robot, reaches=False), None
            self.info["n_dead_ends"] += 1
        return None

    def _live(self, P: FloatArray, H: FloatArray) -> bool:
        """Some group can drive far enough to turn every non-member by ``live_turn`` (or ``u_max``).

        A robot facing a contact turns only while a group it is not in drives; when every group has
        such a member the swarm is locked, and the walk and the creep take ever smaller steps for the
        rest of the episode (on ObstaclesEasy, where progress plans herd robots behind the obstacles,
        this was most of the time-outs).  A plan prefix that ends in a state where no group can drive
        ``live_turn * r`` is not followed to there.
        """
        if self.live_turn <= 0.0:
            return True
        need = self._live_length()
        m = self.scenario.n_groups
        return any(self.checker.free_length(P, H, g, need) >= need * (1.0 - 1e-9) for g in range(m))

    def _live_length(self) -> float:
        """The drive [length units] that turns every non-member by ``live_turn`` (at most ``u_max``)."""
        return min(self.live_turn * float(np.min(self.robot.turning_radius)), float(self.scenario.u_max))

    def _leave_index(self, plan: NCPlan, c: int | None) -> int:
        """How many steps of ``plan`` the policy executes before leaving it for a random walk.

        Mirrors the test in :meth:`_decide`: step ``j`` is executed if ``j <= c - lookahead`` and if
        it ends at least ``walk_buffer`` short of a contact.
        """
        if c is None:
            return len(plan.u)
        if self.lookahead is None:
            return 0
        last = min(c - self.lookahead + 1, len(plan.u))
        for j in range(max(last, 0)):
            g, u = int(plan.sequence[j]), float(plan.u[j])
            if not self.checker.is_free(plan.positions[j], plan.headings[j], g, u + self.walk_buffer):
                return j
        return max(last, 0)

    def _wall_leave(self, plan: NCPlan, leave: int) -> int:
        """``leave`` shortened to the steps that keep every pivot ``wall_clearance`` from the walls.

        A robot left facing a wall only turns away while another group drives, and if every group
        has such a member nobody can move: a plan that is not final may bring no robot closer than
        ``wall_clearance`` to a wall (a robot that already is closer may only move away from it).
        With ``plan_clearance`` the test is NC's own box: a robot may come as close as it starts or
        as the plan ends it (its sub-goal may lie near a wall), whatever it did in between.
        """
        if self.wall_clearance <= 0.0:
            return leave
        Q = plan.positions[: leave + 1]
        wall = self._world.wall_gaps(Q.reshape(-1, 2)).reshape(Q.shape[:2])
        if self.plan_clearance is not None:
            end = self._world.wall_gaps(plan.positions[-1])
            ref = np.minimum(wall[:1], end[None])
        else:
            ref = wall[:-1]
        bad = (wall[1:] < np.minimum(ref, self.wall_clearance) - 1e-12).any(axis=1)
        return int(np.argmax(bad)) if bad.any() else leave

    def _tolerance_index(self, plan: NCPlan, G: FloatArray) -> int | None:
        """First step count after which every robot is within the goal tolerance, or ``None``."""
        # A hair inside the tolerance, so that the environment's own distance agrees on the verdict.
        tol = float(self.scenario.goal_tolerance) * (1.0 - 1e-6)
        d = np.hypot(*(plan.positions[1:] - G[None]).transpose(2, 0, 1))
        inside = np.flatnonzero((d <= tol).all(axis=1))
        return int(inside[0]) + 1 if inside.size else None

    def hop_targets(self, P: FloatArray, G: FloatArray) -> FloatArray:
        """Where a re-plan from positions ``P`` sends the robots: the spread goals
        (:meth:`_plan_targets`), each at most ``subgoal`` ahead of its robot on the straight line."""
        T = self._plan_targets(G)
        if self.subgoal is None:
            return T
        off = T - P
        dist = np.hypot(off[:, 0], off[:, 1])
        hop = P + off * np.minimum(1.0, self.subgoal / np.maximum(dist, 1e-12))[:, None]
        if self.plan_clearance is None:
            return hop
        # Sub-goals on straight lines can lie on top of each other, and a plan that must end there
        # collides in its last steps: spread the intermediate ones as the goals are spread.
        slack = np.where(dist > self.subgoal, 0.25 * self.subgoal, 0.0)
        sc = self.scenario
        return _spread_targets(
            hop, slack, float(sc.robot_radius), self.d, self._circles, tuple(float(v) for v in sc.arena_size)
        )

    def _plan_targets(self, G: FloatArray) -> FloatArray:
        """Where NC plans to put the robots: the goals, moved apart inside ``goal_slack`` of the tolerance.

        Goals may be as close as one footprint diameter plus the sampling clearance, so robots on
        them are never ``d`` apart and NC's last steps squeeze past each other.  Inside the
        tolerance the targets are pushed apart (robots ``2 R + d``, obstacles ``R + d``, walls
        ``R + d / 2`` between pivots and surfaces, as far as the slack allows) by a few rounds of
        pairwise repulsion, each target kept within ``goal_slack * goal_tolerance`` of its goal.
        """
        key = G.tobytes()
        if self._targets is not None and self._targets[0] == key:
            return self._targets[1]
        T = _spread_targets(
            G,
            self.goal_slack * float(self.scenario.goal_tolerance),
            float(self.scenario.robot_radius),
            self.d,
            self._circles,
            tuple(float(v) for v in self.scenario.arena_size),
        )
        self._targets = (key, T)
        return T

    def _potential(self, P: FloatArray, G: FloatArray) -> float:
        """Goal potential of a state: summed distance of the robots to their goals' tolerance discs.

        Distances are straight lines, or shortest paths around the obstacles (on a grid of
        ``potential_grid``) when the scenario has obstacles: a straight-line potential has a local
        minimum behind every obstacle that stands between a robot and its goal.
        """
        if self._world.n_obstacles:
            key = G.tobytes()
            if self._fields is None or self._fields[0] != key:
                self._fields = (key, _GeodesicField(self.scenario, G, self.potential_grid))
            d = self._fields[1].distances(P)
        else:
            d = np.hypot(*(P - G).T)
        return float(np.maximum(d - float(self.scenario.goal_tolerance), 0.0).sum())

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
        first: tuple[int, float] | None = None
        # Draws that would lock a swarm that is not locked yet (see _live) are taken only if nothing
        # else is found: a walk that pins robots against walls and obstacles creeps for the rest of
        # the episode.
        guard = self.walk_candidates > 1 and self.live_turn > 0.0 and self._live(P, H)
        locked: tuple[int, float] | None = None
        locked_sep = -math.inf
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
            sep, live = self._walk_score(P, H, g, u, live=guard)
            if not live:
                if sep > locked_sep:
                    locked, locked_sep = (g, u), sep
            else:
                first = first or (g, u)
                if sep > best_sep:
                    best, best_sep = (g, u), sep
            # With the guard, draw on (up to walk_tries) until a live candidate is among them.
            if found >= self.walk_candidates and (best is not None or not guard):
                break
        if best is None and locked is not None:
            self.info["n_dead_ends"] += 1
            return locked
        if best is not None and self.walk_stall is not None:
            # The greedy choice stalls at a local maximum of the score (ever smaller steps that lose
            # nothing); take the first draw, a step of the pure random walk, when it gains too little.
            if best_sep < self._walk_score(P, H, 0, 0.0)[0] + self.walk_stall:
                self.info["n_walk_stalls"] += 1
                return first  # type: ignore[return-value]
        if best is not None:
            return best
        self.info["n_walk_holds"] += 1
        return self._hold()

    def _walk_score(
        self, P: FloatArray, H: FloatArray, g: int, u: float, live: bool = False
    ) -> tuple[float, bool]:
        """How good the state after the walk step ``(g, u)`` is, and (with ``live``) whether it is live.

        The score is the separation, plus the room with ``walk_room``: the mean over groups of their
        free drive after the step (as a fraction of ``u_max``).  A robot facing a wall or a neighbour
        blocks its groups, and only turning it away (by driving another group) frees them, which the
        separation alone does not reward.  Without ``live`` the second value is ``True``.
        """
        if self.walk_room <= 0.0:
            P2 = P + self.checker.displacements(H, g, u)
            if not live:
                return self._separation(P2), True
            H2 = self.robot.step(P, H, g, u)[1]
            return self._separation(P2), self._live(P2, H2)
        P2, H2 = self.robot.step(P, H, g, u)
        umax = float(self.scenario.u_max)
        m = self.scenario.n_groups
        free = [self.checker.free_length(P2, H2, k, umax) for k in range(m)]
        ok = not live or max(free) >= self._live_length() * (1.0 - 1e-9)
        return min(self._separation(P2), 0.0) + self.walk_room * sum(free) / (m * umax), ok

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


class _GeodesicField:
    """Shortest-path distances from every robot's goal around the obstacles, on a square grid.

    Cells whose centre keeps a pivot at least one footprint radius from every obstacle are free;
    8-connected free cells are joined by their centre distance and one Dijkstra run per goal gives
    the field.  A point's distance is its nearest free cell's plus the straight step to it.
    """

    def __init__(self, scenario: Any, goals: FloatArray, spacing: float) -> None:
        from scipy.sparse import coo_matrix
        from scipy.sparse.csgraph import dijkstra

        w, h = (float(v) for v in scenario.arena_size)
        nx, ny = max(math.ceil(w / spacing), 1) + 1, max(math.ceil(h / spacing), 1) + 1
        xs, ys = np.linspace(0.0, w, nx), np.linspace(0.0, h, ny)
        X, Y = np.meshgrid(xs, ys, indexing="ij")
        C = np.stack((X.ravel(), Y.ravel()), axis=1)
        world = CollisionWorld(
            scenario.arena_size,
            scenario.robot_radius,
            obstacles=scenario.obstacles,
            polygons=getattr(scenario, "polygons", ()),
        )
        free = np.ones(C.shape[0], dtype=bool)
        if world.n_obstacles:
            free = world.obstacle_gaps(C).min(axis=1) >= 0.0
        idx = np.arange(C.shape[0]).reshape(nx, ny)
        rows, cols, lens = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            a = idx[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)].ravel()
            b = (idx + dx * ny + dy)[max(0, -dx) : nx - max(0, dx), max(0, -dy) : ny - max(0, dy)].ravel()
            ok = free[a] & free[b]
            rows.append(a[ok])
            cols.append(b[ok])
            lens.append(np.full(int(ok.sum()), math.hypot(dx * (xs[1] - xs[0]), dy * (ys[1] - ys[0]))))
        n = C.shape[0]
        graph = coo_matrix((np.concatenate(lens), (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))
        self.cells = C
        self.free = free
        self.free_idx = np.flatnonzero(free)
        self.shape = (nx, ny)
        self.step = (xs[1] - xs[0] if nx > 1 else 1.0, ys[1] - ys[0] if ny > 1 else 1.0)
        self.goal_cells = np.array([self._nearest(g) for g in goals])
        self.fields = dijkstra(graph.tocsr(), directed=False, indices=self.goal_cells)

    def _nearest(self, p: FloatArray) -> int:
        i = min(max(round(float(p[0]) / self.step[0]), 0), self.shape[0] - 1)
        j = min(max(round(float(p[1]) / self.step[1]), 0), self.shape[1] - 1)
        c = i * self.shape[1] + j
        if self.free[c]:
            return c
        cand = self.free_idx
        return int(cand[np.argmin(np.hypot(*(self.cells[cand] - p).T))])

    def distances(self, P: FloatArray) -> FloatArray:
        """``(n,)`` path distance of robot ``j`` at ``P[j]`` to its goal."""
        out = np.empty(P.shape[0])
        for j, p in enumerate(P):
            c = self._nearest(p)
            out[j] = self.fields[j, c] + math.hypot(*(self.cells[c] - p))
        return out


def _spread_targets(
    G: FloatArray,
    slack: float | FloatArray,
    R: float,
    d: float,
    circles: FloatArray,
    arena: tuple[float, float],
    rounds: int = 60,
) -> FloatArray:
    """Goals pushed apart by pairwise repulsion, each moved at most ``slack`` (see ``_plan_targets``;
    a scalar or one per goal)."""
    T = np.array(G, dtype=np.float64)
    slack = np.broadcast_to(np.asarray(slack, dtype=np.float64), (T.shape[0],))
    if not (slack > 0.0).any():
        return T
    w, h = arena
    for _ in range(rounds):
        move = np.zeros_like(T)
        diff = T[:, None, :] - T[None, :, :]
        dist = np.sqrt((diff**2).sum(-1))
        np.fill_diagonal(dist, np.inf)
        short = np.maximum(2.0 * R + d - dist, 0.0)
        # Coincident targets have no direction to push along; leave them to the other terms.
        ok = np.isfinite(dist) & (dist > 0.0)
        unit = np.divide(diff, dist[..., None], out=np.zeros_like(diff), where=ok[..., None])
        move += 0.5 * (short[..., None] * unit).sum(axis=1)
        if circles.size:
            rel = T[:, None, :] - circles[None, :, :2]
            cd = np.maximum(np.sqrt((rel**2).sum(-1)), 1e-12)
            cshort = np.maximum(circles[None, :, 2] + R + d - cd, 0.0)
            move += ((cshort / cd)[..., None] * rel).sum(axis=1)
        wall = R + 0.5 * d
        move[:, 0] += np.maximum(wall - T[:, 0], 0.0) - np.maximum(T[:, 0] - (w - wall), 0.0)
        move[:, 1] += np.maximum(wall - T[:, 1], 0.0) - np.maximum(T[:, 1] - (h - wall), 0.0)
        if not move.any():
            break
        T += 0.5 * move
        off = T - G
        norm = np.hypot(off[:, 0], off[:, 1])
        over = norm > slack
        T[over] = G[over] + off[over] * (slack[over] / norm[over])[:, None]
    return T


def _cut_plan(plan: NCPlan, end: int, robot: RobotModel, *, reaches: bool = True) -> NCPlan:
    """The first ``end`` steps of ``plan`` (a final plan cut where it enters the goal tolerance)."""
    if end >= len(plan.u):
        return plan
    seq, u = plan.sequence[:end], plan.u[:end]
    return dataclasses.replace(
        plan,
        sequence=seq,
        u=u,
        positions=plan.positions[: end + 1],
        headings=plan.headings[: end + 1],
        reaches_goals=reaches,
        travel=robot.travel(seq, u),
    )
