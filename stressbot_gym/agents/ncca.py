"""NC-CA: numerical control with collision avoidance (paper Sec. IV-B, Algorithm 1).

The policy alternates two phases until every robot is on its goal.

*Numerical control (NC).* Solve the minimum-effort problem (eq. 8) from the exact current state with
:func:`stressbot_gym.planning.nc.solve_min_effort` and execute the plan one step per
:meth:`~NCCAPolicy.predict`. Right after planning, the whole plan is swept with the environment's own
swept-disc geometry (:meth:`stressbot_gym.sim.geometry.CollisionWorld.sweep`, footprints grown by
``margin / 2``, see :class:`stressbot_gym.planning.collisions.SweepChecker`) from its predicted states, which
equal the actual ones bit for bit: this predicts the first step that would collide with a robot, an
obstacle or a wall (sweeping a whole plan costs far less than one NC solve). The policy follows the plan
until ``lookahead`` steps before that collision (line 6 of Algorithm 1: "future collision from q"), and
also stops where a step would end within ``walk_buffer`` of a contact.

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

*The defaults.*  Each re-plan compares ``n_candidates`` NC plans and, with ``follow="progress"``,
follows the best one only to its predicted state closest to the goals (goal potential along shortest
paths around obstacles), re-planning from there; the walk starts only when no candidate makes
progress, and its draws are scored by separation plus the groups' free room.  NC aims at goals spread
apart inside the tolerance (``goal_slack``), and progress plans keep clear of the walls
(``wall_clearance``).  On the RL ladder's rungs the paper's version as written (:data:`NCCA_PAPER`)
times out where these succeed: the Planners page (docs/planners.md) explains why and holds the figures.

The options are one frozen dataclass, :class:`NCCAOptions`, whose table (name, type, default, unit,
meaning) is on the Planners page; the presets are instances of it: :data:`NCCA_PAPER`,
:data:`NCCA_SUBGOAL` and :data:`NCCA_SCALE` (the large-swarm preset; not the solver's
:data:`stressbot_gym.planning.nc.NC_SCALE_OPTIONS`).

Every step the policy takes has been swept collision-free from the actual state, so no step
collides; :mod:`stressbot_gym.verification.replay` re-checks whole episodes independently by fine
sub-stepping.  The walk's separation test uses the public gap queries of
:class:`~stressbot_gym.sim.geometry.CollisionWorld`.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping
from typing import Any, ClassVar

import numpy as np

from stressbot_gym.agents.scripted import NCPlannerOptions, NCPolicyBase
from stressbot_gym.fields import as_options, check_flag, option, options_dataclass
from stressbot_gym.planning.collisions import SweepChecker, wall_room
from stressbot_gym.planning.plan import NCPlan
from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.sim.paths import PathField
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray
from stressbot_gym.validation import check_positive

__all__ = [
    "DEFAULT_NC_OPTIONS",
    "FOLLOW_MODES",
    "NCCA_PAPER",
    "NCCA_SCALE",
    "NCCA_SUBGOAL",
    "NCCAOptions",
    "NCCAPolicy",
    "SweepChecker",
]

FOLLOW_MODES = ("collision", "progress")
"""Values of :class:`NCCAOptions`'s ``follow``."""

DEFAULT_NC_OPTIONS: dict[str, Any] = {"max_iter": 20, "scale": False}
"""Solver keywords NC-CA passes under its ``nc_options``.  Most plans are left at a predicted collision,
so a coarser effort optimisation (20 SLSQP iterations instead of 50) saves time for little travel.
``scale=False`` keeps NC's defaults at every swarm size: NC-CA's options and presets were chosen on
them, and NC's own large-swarm settings (``lp_rounds``, ``lp_insert``) re-allocate the drives by a
linear programme that knows nothing of NC-CA's clearance term or capped leading drives
(docs/presets.md)."""

_WALL_SLACK = 0.05
"""How far beyond ``wall_clearance`` NC's clearance box keeps the pivots [length units]: the term is
soft, so a box right at the cut line would be crossed by a hair and cut the plan there."""


@options_dataclass
class NCCAOptions(NCPlannerOptions):
    """Every option of :class:`NCCAPolicy`, checked when made (one clear ``ValueError`` per bad value).

    ``NCCAPolicy(env, seed, options)`` takes one; ``NCCAPolicy(env, seed, d=0.5)`` makes one from the
    defaults.  The table of the fields (type, default, unit, meaning) is on the Planners page
    (docs/planners.md), rendered from the fields by :func:`stressbot_gym.fields.options_table`.
    :meth:`replace` gives a checked copy; an unknown name is an error naming the nearest option.
    Checks that need the scenario (``walk_u <= u_max``, ``d`` and ``d_wall`` that fit the arena) are
    :meth:`check_scenario`'s, which the policy calls.
    """

    nc_options: Mapping[str, Any] = option(
        doc="Solver keywords, over `DEFAULT_NC_OPTIONS` (`max_iter=20`, `scale=False`).", factory=dict
    )
    time_budget: float = option(
        120.0, "Wall-time budget of an episode's `predict` calls; when it is used up the policy holds.", "s"
    )
    d: float = option(
        1.0,
        "Separation that ends a random walk: every robot's surface gap to every other robot and obstacle "
        "must be at least `d`.",
        "length units",
    )
    d_wall: float = option(
        0.0,
        "Gap to the walls a walk must reach too (0: walls are not part of the paper's test).",
        "length units",
    )
    lookahead: int | None = option(
        1,
        "A plan is left this many steps before its first predicted collision `c`: step `j` runs only if "
        "`j <= c - lookahead`.  `None`: only plans with no predicted collision are followed.",
        "steps",
    )
    walk_u: float | None = option(None, "Largest `u` of a random-walk step; `None`: `u_max`.", "length units")
    walk_buffer: float = option(
        0.25,
        "A walk step, and a plan step outside the final phase, stops at least this short of the first "
        "contact along the members' paths: robots driven right up to contacts can lock the swarm (a robot "
        "turns only while another group drives).  Groups that cannot move this far sit the walk out; if "
        "none can, the walk creeps (8 inputs per group, the one leaving the most room).",
        "length units",
    )
    walk_tries: int = option(
        50, "Draws per random-walk step (only rounding at a contact boundary makes a draw fail)."
    )
    walk_candidates: int = option(
        16,
        "Collision-free draws compared per walk step; the best score (separation, plus room with "
        "`walk_room`) is taken.  1: the paper's pure random walk.",
    )
    walk_min_steps: int = option(
        1, "Walk steps after every predicted collision before the separation test may end the walk.", "steps"
    )
    margin: float = option(
        0.01,
        "Extra gap every executed step keeps between robots, and `margin / 2` to obstacles and walls.",
        "length units",
    )
    nc_retries: int = option(
        3,
        "NC solves tried (each with a new seed, so a new activation sequence) for one plan that reaches "
        "the goals.",
    )
    n_candidates: int = option(
        8,
        "NC plans solved per re-plan.  The first final one (it enters the goal tolerance before its first "
        "predicted collision, within the step budget) is taken, else the one left at the lowest goal "
        "potential.  1: the paper's one plan.",
    )
    follow: str = option(
        "progress",
        "How far a plan that is not final is followed.  `collision` (the paper's): up to `lookahead` steps "
        "before its first predicted collision, then a walk.  `progress`: up to its predicted state of "
        "least goal potential (the robots' summed path distance to their goals' tolerance discs) before "
        "that, then a re-plan; the walk starts only when no candidate gets `min_progress` closer.",
    )
    stop_in_tolerance: bool = option(
        True,
        "A plan is final, and cut, at the first step after which every robot is within the goal tolerance "
        "(the env ends the episode there).  `False`: only plans with no predicted collision are final.",
    )
    min_progress: float = option(
        0.05,
        "With `follow=progress`, the least decrease of the goal potential a plan prefix must bring.",
        "length units",
    )
    goal_slack: float = option(
        0.5,
        "NC aims at targets pushed apart by pairwise repulsion, each within `goal_slack * goal_tolerance` "
        "of its goal (0: the goals), so that robots on close goals can be `d` apart; below 1.",
        "goal tolerances",
    )
    walk_room: float = option(
        1.0,
        "Weight of the groups' room (their mean free drive after the step, as a fraction of `u_max`) in a "
        "walk step's score: it rewards turning a robot away from what it faces.  0: separation only.",
    )
    walk_max_steps: int | None = option(
        None,
        "End a walk after this many steps even if the robots are not `d` apart; `None`: no limit.",
        "steps",
    )
    potential_grid: float = option(
        0.2,
        "Cell size of the shortest-path grid of the goal potential when the scenario has obstacles "
        "(`stressbot_gym.sim.paths.PathField.grid_distances`).",
        "length units",
    )
    wall_clearance: float = option(
        1.0,
        "With `follow=progress`, a plan that is not final is cut before the first step that brings a pivot "
        "closer than this to a wall (a robot already closer may only move away; with `plan_clearance`, it "
        "may come as close as it starts or as the plan ends it): a robot left facing a wall turns only "
        "while another group drives.  0: no cut.",
        "length units",
    )
    walk_stall: float | None = option(
        0.01,
        "With `walk_candidates > 1`, take the first (uniform) draw instead of the best when the best "
        "improves the walk's score by less than this: a greedy walk can stall, taking ever smaller "
        "steps.  `None`: always the best.",
    )
    live_turn: float = option(
        math.pi,
        "A plan prefix that is not final, and a walk step, must leave the swarm live: some group can drive "
        "`live_turn * r` (at most `u_max`), which turns every non-member by up to `live_turn`.  The walk "
        "takes a draw that is not live only if it finds no other in `walk_tries`.  0: no test.",
        "rad",
    )
    live_tries: int = option(
        8, "How many of a progress plan's best states (by goal potential) are tested for liveness."
    )
    subgoal: float | None = option(
        None,
        "NC plans towards sub-goals: each robot's target moved onto the straight line to it, at most this "
        "far ahead; short hops keep each plan of a large swarm local (docs/scale.md).  With "
        "`plan_clearance` the sub-goals of robots still farther than this are pushed apart as the goals "
        "are (by at most `subgoal / 4`).  `None`: the targets themselves.",
        "length units",
    )
    plan_clearance: float | None = option(
        None,
        "NC plans keep the pivots `2 R + plan_clearance` apart, and `R + plan_clearance / 2` from the walls "
        "(just beyond `wall_clearance` with `follow=progress`) and circular obstacles, by NC's soft "
        "clearance term (`stressbot_gym.planning.nc.NCOptions`); plans that cross fewer paths are followed "
        "further (docs/scale.md).  Polygons are left to the sweep.  `None`: NC ignores collisions.",
        "length units",
    )
    lead_margin: float | None = option(
        None,
        "NC caps every robot's drives before its first turn (NC's `lead_room`) at how far it can drive "
        "along its heading before it comes within `margin` of a robot, a circular obstacle or a wall, less "
        "this: a robot that starts facing a contact otherwise drives into it (docs/scale.md).  `None`: no "
        "caps.",
        "length units",
    )

    def __post_init__(self) -> None:
        NCPlannerOptions._check_planner(self)
        for name in (
            "d",
            "d_wall",
            "walk_buffer",
            "margin",
            "min_progress",
            "goal_slack",
            "walk_room",
            "wall_clearance",
            "live_turn",
        ):
            check_positive(name, getattr(self, name), allow_zero=True)
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("walk_tries", "walk_candidates", "nc_retries", "n_candidates", "live_tries"):
            check_positive(name, getattr(self, name), integer=True)
            object.__setattr__(self, name, int(getattr(self, name)))
        check_positive("walk_min_steps", self.walk_min_steps, allow_zero=True, integer=True)
        object.__setattr__(self, "walk_min_steps", int(self.walk_min_steps))
        check_positive("potential_grid", self.potential_grid)
        object.__setattr__(self, "potential_grid", float(self.potential_grid))
        for name in ("lookahead", "walk_max_steps"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name), integer=True)
                object.__setattr__(self, name, int(getattr(self, name)))
        for name in ("walk_u", "subgoal"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name))
                object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("walk_stall", "plan_clearance", "lead_margin"):
            if getattr(self, name) is not None:
                check_positive(name, getattr(self, name), allow_zero=True)
                object.__setattr__(self, name, float(getattr(self, name)))
        if self.goal_slack >= 1.0:
            raise ValueError(
                f"goal_slack must be below 1 (a fraction of the goal tolerance), got {self.goal_slack!r}"
            )
        if self.follow not in FOLLOW_MODES:
            raise ValueError(
                f"follow must be one of {', '.join(map(repr, FOLLOW_MODES))}, got {self.follow!r}"
            )
        object.__setattr__(self, "stop_in_tolerance", check_flag("stop_in_tolerance", self.stop_in_tolerance))

    def check_scenario(self, scenario: Any) -> None:
        """``ValueError`` if an option cannot hold in ``scenario``: ``walk_u`` above ``u_max``, or a ``d``
        or ``d_wall`` the robots cannot reach in its arena."""
        sc = scenario
        if self.walk_u is not None and self.walk_u > sc.u_max:
            raise ValueError(f"walk_u must be <= u_max = {sc.u_max}, got {self.walk_u!r}")
        w, h = sc.arena_size
        if 2.0 * self.d_wall > min(w, h):
            raise ValueError(f"d_wall = {self.d_wall} cannot be met in a {w} x {h} arena")
        # A walk can only end if n discs of radius R + d/2 around the pivots fit, disjoint, into the
        # arena grown by that radius (necessary, not sufficient): refuse separations that cannot.
        rho = float(sc.robot_radius) + 0.5 * self.d
        if sc.n_robots > 1 and sc.n_robots * math.pi * rho**2 > (w + 2 * rho) * (h + 2 * rho):
            raise ValueError(
                f"d = {self.d} cannot be met: {sc.n_robots} robots kept {self.d} apart do not fit in a "
                f"{w} x {h} arena"
            )


_OWN_FIELDS = tuple(f for f in NCCAOptions.field_names() if f not in NCPlannerOptions.field_names())
"""The fields NC-CA adds to every NC planner's (the policy keeps each as an attribute)."""

NCCA_PAPER = NCCAOptions(
    follow="collision",
    n_candidates=1,
    stop_in_tolerance=False,
    goal_slack=0.0,
    walk_candidates=1,
    walk_room=0.0,
    walk_stall=None,
    wall_clearance=0.0,
    live_turn=0.0,
)
"""Preset ``paper``: the paper's Algorithm 1 as written, one NC plan followed up to its first predicted
collision, then a pure group-based random walk."""

NCCA_SUBGOAL = NCCAOptions(subgoal=3.0, n_candidates=4, nc_options={"adjoint": True})
"""Preset ``subgoal``: NC plans towards sub-goals at most ``subgoal`` ahead of every robot, with NC's
adjoint gradient (its compiled kernels: the same problem to round-off, far less time per evaluation) and
four candidate plans per re-plan.  The large-swarm preset before the clearance term (docs/scale.md)."""

NCCA_SCALE = NCCAOptions(
    subgoal=3.0,
    n_candidates=2,
    plan_clearance=0.6,
    lead_margin=0.25,
    nc_options={
        "adjoint": True,
        "max_iter": 100,
        "steps_per_robot": 4,
        "clearance_samples": 2,
        "clearance_weight": 100.0,
        "clearance_repairs": 3,
    },
)
"""Preset ``scale``, the large-swarm one (``ncca`` takes it from 14 robots on): NC plans towards sub-goals
at most ``subgoal`` ahead of every robot, keeps the robots ``plan_clearance`` apart along its paths
(NC's clearance term, repaired where it leaves contacts, with the iterations its effort phase then
needs and shorter plans) and caps the drives of robots that start facing a contact (``lead_margin``);
a second candidate plan only when the first is not final.  Why each setting: docs/scale.md.  Not the
solver's :data:`stressbot_gym.planning.nc.NC_SCALE_OPTIONS`."""

_OLD_PRESET_NAMES = {
    "PAPER_OPTIONS": "NCCA_PAPER",
    "SUBGOAL_OPTIONS": "NCCA_SUBGOAL",
    "SCALE_OPTIONS": "NCCA_SCALE",
}


def __getattr__(name: str) -> Any:
    # The presets' old names, as the keyword dicts they were: NCCA_SCALE.changes() and so on.
    new = _OLD_PRESET_NAMES.get(name)
    if new is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    warnings.warn(
        f"stressbot_gym.agents.ncca.{name} is deprecated: use {new} (an NCCAOptions; {new}.changes() gives "
        "the keywords)",
        DeprecationWarning,
        stacklevel=2,
    )
    return globals()[new].changes()


class NCCAPolicy(NCPolicyBase):
    """Algorithm 1 of the paper (NC-CA) as a :class:`stressbot_gym.agents.base.Policy`.

    Construct with the environment and options, ``NCCAPolicy(env, seed, options)`` (an
    :class:`NCCAOptions`, default ``NCCAOptions()``), or with option fields as keywords over them,
    ``NCCAPolicy(env, seed=0, d=0.5)`` or ``NCCAPolicy(env, 0, NCCA_SCALE, time_budget=600)``.  Then call
    :meth:`predict` once per step; the policy reads the exact state from ``env.unwrapped.snapshot()``
    each time and never modifies the environment.  ``seed`` seeds the policy's generator: it draws NC's
    seeds (hence activation sequences) and the random walk, so a seed fixes the policy's whole behaviour.
    Every option is in the table of the Planners page (docs/planners.md); the policy keeps the one it
    runs with as :attr:`options` and each NC-CA field as an attribute of the same name.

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
        ValueError: an option out of range (negative ``d``, zero budget, ...) or unknown (the message
            names the nearest option).
        TypeError: ``env`` is not a StressBot environment, ``options`` is not an :class:`NCCAOptions`,
            or a non-callable ``solver``.
    """

    name = "ncca"
    OPTIONS: ClassVar[type[NCCAOptions]] = NCCAOptions
    """The options dataclass (:func:`stressbot_gym.agents.registry.option_names` lists its fields)."""
    PRESETS: ClassVar[dict[str, NCCAOptions]] = {
        "scale": NCCA_SCALE,
        "subgoal": NCCA_SUBGOAL,
        "paper": NCCA_PAPER,
    }
    """Named option sets (``evaluate.py --policy-options ncca:preset=scale``): :data:`NCCA_SCALE`,
    :data:`NCCA_SUBGOAL`, :data:`NCCA_PAPER`."""
    AUTO_PRESET: ClassVar[tuple[int, str] | None] = (14, "scale")
    """The preset ``evaluate.py`` (:func:`stressbot_gym.agents.registry.policy_options`) uses from 14 robots
    on when none is given (why 14: docs/presets.md)."""

    def __init__(
        self, env: Any, seed: int | None = None, options: NCCAOptions | None = None, **overrides: Any
    ) -> None:
        opts = as_options(NCCAOptions, options).replace(**overrides)
        super().__init__(env, seed, opts.replace(nc_options={**DEFAULT_NC_OPTIONS, **opts.nc_options}))
        sc = self.scenario
        opts.check_scenario(sc)
        self.options = opts
        for name in _OWN_FIELDS:
            setattr(self, name, getattr(opts, name))
        self.walk_u = float(sc.u_max if opts.walk_u is None else opts.walk_u)
        self._targets: tuple[bytes, FloatArray] | None = None
        self._paths: PathField | None = None
        self.checker = SweepChecker(sc, opts.margin)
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
        rest of the episode.  A plan prefix that ends in a state where no group can drive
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
        ``potential_grid``, :meth:`stressbot_gym.sim.paths.PathField.grid_distances`) when the scenario
        has obstacles: a straight-line potential has a local
        minimum behind every obstacle that stands between a robot and its goal.
        """
        if self._world.n_obstacles:
            if self._paths is None:
                sc = self.scenario
                polygons = getattr(sc, "polygons", ())
                self._paths = PathField(
                    sc.arena_size, sc.robot_radius, sc.obstacles, polygons, spacing=self.potential_grid
                )
            d = self._paths.grid_distances(P, G)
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
