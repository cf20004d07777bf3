"""Scenario configuration, validation and seeded sampling (no gymnasium here).

A :class:`ScenarioConfig` is the one documented set of options of the
environment, with units.  :func:`build_scenario` checks it and resolves it into
a :class:`Scenario`, the static description that the environment exposes as
``env.unwrapped.scenario`` and that planners read.  :meth:`Scenario.sample`
draws one episode's starts, headings and goals from a ``numpy.random.Generator``.

Length unit: 1 [length unit] = 400 µm.  The default robot footprint is a disc
of radius 0.3 (120 µm, the MicroStressBot body length) centred on the pivot
point: the robot turns about its steering-arm contact point, so this disc
covers the 120 × 60 µm body at every heading and a robot turning in place
sweeps nothing.
"""

from __future__ import annotations

import dataclasses
import difflib
import math
from collections.abc import Mapping, Sequence, Sized
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from stressbot_gym import limits, validation
from stressbot_gym.limits import check_limit, short_repr
from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, TURNING_RADIUS, U_MAX
from stressbot_gym.sim.dynamics import TWO_PI
from stressbot_gym.sim.groups import group_matrix, min_groups, validate_groups
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.sim.uncertainty import Actuation
from stressbot_gym.types import Circle, CollisionMode, FloatArray, GroupMatrix

REWARD_PARTS = ("progress", "effort", "collision", "success")
DEFAULT_REWARD_WEIGHTS: dict[str, float] = {
    "progress": 1.0,  # per [length unit] of decrease of the summed robot-goal distance
    "effort": 0.1,  # per [length unit] driven this step, summed over robots (subtracted)
    "collision": 1.0,  # per contact event this step (subtracted)
    "success": 10.0,  # once, when every robot is within goal_tolerance of its goal
}
COLLISION_MODES: tuple[CollisionMode, ...] = ("stop", "terminate", "pass")
Region = tuple[float, float, float, float]
"""An axis-aligned box ``(x_min, y_min, x_max, y_max)`` in [length units]."""


@dataclass(frozen=True)
class ScenarioConfig:
    """Every option of ``StressBot-v0``; each registered id is a set of overrides.

    Starts, goals and headings are fixed when given and sampled per episode
    (from the env's seeded generator) when ``None``.

    Numbers may be Python or numpy scalars, never bools or strings (see
    :mod:`stressbot_gym.validation`); lengths and coordinates are at most
    ``validation.MAX_LENGTH`` in magnitude, ``n_robots <= MAX_ROBOTS``.  A layout
    in which the robots cannot be placed is refused by :func:`build_scenario`.
    """

    n_robots: int = 6
    """Number of robots n."""
    n_groups: int | None = None
    """Number of groups m; default the smallest m with n <= 2**m - 2 (Table I)."""
    groups: Any = None
    """Custom ``(m, n)`` 0/1 allocation; default Table I's ``group_matrix(n, m)``."""
    arena_size: tuple[float, float] = (25.0, 25.0)
    """Arena ``(w, h)`` [length units]: pivot points live in ``[0, w] x [0, h]``."""
    obstacles: Sequence[Circle] = ()
    """Circular obstacles ``(x, y, radius)`` [length units]."""
    polygons: Sequence[Sequence[tuple[float, float]]] = ()
    """Convex polygonal obstacles, each a sequence of ``(x, y)`` vertices [length units]."""
    robot_radius: float = FOOTPRINT_RADIUS
    """Footprint disc radius [length units] (0.3 = 120 µm, see module docstring)."""
    turning_radius: float | Sequence[float] = TURNING_RADIUS
    """r in eq. (2), scalar or per robot [length units / rad]: a non-member turns by u / r [rad]."""
    u_max: float = U_MAX
    """Largest input u per step [length units]."""
    goal_tolerance: float = 0.1
    """A robot is at its goal within this distance [length units]."""
    collision: CollisionMode = "stop"
    """``"stop"``: a driving robot halts at first contact; ``"terminate"``: the episode ends
    with the collision penalty; ``"pass"``: robots move through each other, contacts are counted."""
    starts: Any = None
    """Fixed ``(n, 2)`` start positions [length units], or None to sample in ``start_region``."""
    goals: Any = None
    """Fixed ``(n, 2)`` goal positions [length units], or None to sample in ``goal_region``."""
    headings: Any = None
    """Fixed start headings [rad] (scalar or ``(n,)``), or None for uniform in [0, 2 pi)."""
    start_region: Region | None = None
    """Where starts are sampled; default the whole arena."""
    goal_region: Region | None = None
    """Where goals are sampled; default the whole arena."""
    sample_clearance: float = 0.2
    """Minimum surface gap [length units] between sampled footprints, obstacles and walls."""
    reward_weights: Mapping[str, float] = field(default_factory=lambda: dict(DEFAULT_REWARD_WEIGHTS))
    """Weights of the reward parts ``progress, effort, collision, success`` (unit-less multipliers)."""
    trail_length: int = 200
    """Steps of trajectory drawn by the renderer."""
    control: str = "abstract"
    """``"abstract"``: each step applies eq. (2) to the selected group; ``"pfsm"``: each step is
    compiled to a voltage waveform and decoded by every robot's on-board PFSMs (docs/pfsm.md)."""
    pfsm_error_rate: float = 0.0
    """Chance per robot and step that its PFSM misreads the selection (drives instead of turning or
    the reverse), in [0, 1]."""
    drive_noise: float = 0.0
    """Relative standard deviation of each robot's driven distance (mean-one lognormal factor)."""
    turn_noise: float = 0.0
    """Relative standard deviation of each robot's turned angle (mean-one lognormal factor)."""
    turning_radius_spread: float = 0.0
    """Relative standard deviation of the robots' true turning radii, drawn once per episode and
    hidden from the policy (``scenario.turning_radius`` stays nominal)."""

    @classmethod
    def from_kwargs(cls, **kwargs: Any) -> ScenarioConfig:
        """Build a config from keyword arguments; an unknown key is a ``TypeError`` naming the nearest.

        The message words each unknown key as Python does ("got an unexpected keyword argument
        'k'"): libraries such as TorchRL's ``GymEnv`` probe with optional keywords (``frameskip``)
        and drop them only on that standard wording.
        """
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in kwargs if k not in known]
        if unknown:
            hints = []
            for k in unknown:
                close = difflib.get_close_matches(str(k), known, n=1)
                hint = f" (did you mean {close[0]!r}?)" if close else ""
                hints.append(f"an unexpected keyword argument {short_repr(k)}{hint}")
            raise TypeError(f"StressBot got {', '.join(hints)}; valid options: {', '.join(known)}")
        weights = kwargs.get("reward_weights")
        if "reward_weights" in kwargs and not isinstance(weights, Mapping):
            raise TypeError(
                f"reward_weights must be a mapping of reward part -> weight with parts from "
                f"{list(REWARD_PARTS)}, got {validation.show(weights)}"
            )
        if weights is not None:
            bad = [k for k in weights if k not in REWARD_PARTS]
            if bad:
                raise TypeError(
                    f"unknown reward part(s) {short_repr(bad)} in reward_weights; valid parts: "
                    f"{list(REWARD_PARTS)}"
                )
            kwargs["reward_weights"] = {**DEFAULT_REWARD_WEIGHTS, **weights}
        return cls(**kwargs)


@dataclass(frozen=True, eq=False)
class Scenario:
    """The resolved, validated, static description of a task (``env.unwrapped.scenario``)."""

    n_robots: int
    n_groups: int
    groups: GroupMatrix
    """``(n_groups, n_robots)`` 0/1 matrix; row g is group G(g+1)."""
    arena_size: tuple[float, float]
    robot_radius: float
    turning_radius: FloatArray
    """``(n,)`` per-robot turning radius [length units / rad]."""
    u_max: float
    obstacles: tuple[Circle, ...]
    polygons: tuple[tuple[tuple[float, float], ...], ...]
    goal_tolerance: float
    collision: CollisionMode
    starts: FloatArray | None
    goals: FloatArray | None
    headings: FloatArray | None
    start_region: Region
    goal_region: Region
    sample_clearance: float
    reward_weights: dict[str, float]
    trail_length: int
    actuation: Actuation
    """The robots' imperfections (all off by default: exact eq. 2)."""

    @property
    def members(self) -> np.ndarray:
        """Boolean ``(n_groups, n_robots)`` view of :attr:`groups`."""
        return self.groups.astype(bool)

    @cached_property
    def robot(self) -> RobotModel:
        """The robots of this scenario as one value (allocation, radii, ``u_max``, footprint, actuation)."""
        return RobotModel(
            self.groups,
            self.turning_radius,
            u_max=self.u_max,
            footprint_radius=self.robot_radius,
            actuation=self.actuation,
        )

    def sample(
        self, rng: np.random.Generator, world: Any = None
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Draw ``(starts, headings, goals)`` for one episode; fixed parts are returned as given.

        Sampled points keep ``sample_clearance`` from walls, obstacles and each
        other (starts among starts, goals among goals).  ``world`` is the
        episode's collision world; it supplies obstacle and wall clearances.
        """
        n = self.n_robots
        starts = (
            self.starts
            if self.starts is not None
            else self._sample_points(rng, self.start_region, world, "start_region")
        )
        if self.headings is not None:
            headings = self.headings
        else:
            headings = rng.uniform(0.0, TWO_PI, size=n)
        goals = (
            self.goals
            if self.goals is not None
            else self._sample_points(rng, self.goal_region, world, "goal_region")
        )
        return starts.copy(), headings.copy(), goals.copy()

    def _sample_points(
        self, rng: np.random.Generator, region: Region, world: Any, name: str = "region"
    ) -> FloatArray:
        # Rejection sampling one point at a time: cheap at the densities used here, and the
        # draw order (hence the episode for a seed) does not depend on n beyond the prefix.
        n, gap = self.n_robots, self.sample_clearance
        sep = 2.0 * self.robot_radius + gap
        lo = np.array(region[:2])
        hi = np.array(region[2:])
        pts = np.empty((n, 2))
        for j in range(n):
            for _ in range(10_000):
                p = rng.uniform(lo, hi)
                if j and np.min(np.hypot(*(pts[:j] - p).T)) < sep:
                    continue
                if world is not None and world.point_clearance(p[None, :])[0] < gap:
                    continue
                pts[j] = p
                break
            else:
                raise RuntimeError(
                    f"could not place n_robots={n} robots of robot_radius={self.robot_radius} with "
                    f"sample_clearance={gap} in {name} {region}: it is too crowded (or covered by "
                    f"obstacles or polygons); enlarge {name} or arena_size, or lower n_robots, "
                    "robot_radius or sample_clearance"
                )
        return pts


MAX_ROBOTS = 10_000
"""Sanity limit on ``n_robots`` (the paper's largest swarm is 254); far above it the per-episode
sampling and the observation vector grow without bound."""
MAX_GROUPS = 256
"""Sanity limit on ``n_groups`` (Table I needs 8 groups for 254 robots; groups beyond the
patterns' bits are empty and only turn every robot)."""
MAX_TRAIL = 10**9
MAX_RELATIVE_STD = 100.0
"""Largest ``drive_noise`` / ``turn_noise`` / ``turning_radius_spread``: far beyond any robot, and
well inside the range where the lognormal factors stay finite."""
MAX_WEIGHT = 1e6
"""Largest magnitude of a reward weight, so every weighted reward part stays finite."""


def _points(value: Any, n: int, name: str) -> FloatArray:
    arr = validation.real_array(value, name, f"an array of shape ({n}, 2) of (x, y) positions [length units]")
    if arr.shape != (n, 2):
        raise ValueError(f"{name} must have shape ({n}, 2) for {n} robots, got {arr.shape}")
    return arr


def _region(value: Region | None, arena: tuple[float, float], name: str) -> Region:
    if value is None:
        return (0.0, 0.0, arena[0], arena[1])
    expected = (
        f"(x_min, y_min, x_max, y_max) inside the arena [0, {arena[0]}] x [0, {arena[1]}] "
        "with x_min < x_max and y_min < y_max"
    )
    arr = validation.real_array(value, name, expected)
    r = tuple(arr.tolist()) if arr.shape == (4,) else ()
    if len(r) != 4 or not (0 <= r[0] < r[2] <= arena[0] and 0 <= r[1] < r[3] <= arena[1]):
        raise ValueError(f"{name} must be {expected}, got {validation.show(value)}")
    return r  # type: ignore[return-value]


def _check_inside(points: FloatArray, arena: tuple[float, float], name: str) -> None:
    bad = np.flatnonzero((points < 0).any(axis=1) | (points[:, 0] > arena[0]) | (points[:, 1] > arena[1]))
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"{name}[{j}] = {points[j].tolist()} lies outside the arena [0, {arena[0]}] x [0, {arena[1]}]"
        )


def _groups(c: ScenarioConfig, n: int) -> GroupMatrix:
    n_groups = None if c.n_groups is None else validation.integer(c.n_groups, "n_groups", lo=1, hi=MAX_GROUPS)
    if c.groups is None:
        if n_groups is not None and n > 2**n_groups - 2:
            raise ValueError(
                f"n_robots={n} needs n_robots <= 2**n_groups - 2, but n_groups={n_groups} allows at most "
                f"{2**n_groups - 2}; use n_groups >= {min_groups(n)}"
            )
        return group_matrix(n, n_groups)
    if isinstance(c.groups, str | bytes):
        raise ValueError(
            f"groups must be an (n_groups, n_robots) 0/1 matrix, got {validation.show(c.groups)}"
        )
    try:
        groups = validate_groups(c.groups)
    except (ValueError, TypeError) as e:  # numpy's own message for ragged or odd input names no option
        raise ValueError(f"groups must be an (n_groups, n_robots) 0/1 matrix: {e}") from None
    if groups.shape[1] != n:
        raise ValueError(f"groups must have {n} columns (one per robot), got shape {groups.shape}")
    if n_groups is not None and groups.shape[0] != n_groups:
        raise ValueError(f"groups has {groups.shape[0]} rows but n_groups={n_groups}")
    cols = {tuple(col) for col in groups.T.tolist()}
    if len(cols) != n:
        raise ValueError("groups must give every robot a distinct pattern (two columns are equal)")
    if (groups.sum(axis=0) == 0).any() or (groups.sum(axis=0) == groups.shape[0]).any():
        raise ValueError("every robot must belong to at least one group and not to all of them")
    return groups


def _count(value: Any, limit: int, what: str, name: str) -> None:
    """``LimitError`` when the sequence ``value`` holds more than ``limit`` items, by ``len`` alone.

    Counted before any element is looked at: every later check and the collision world cost time per
    element (100,000 obstacles took minutes), so the count is refused first, in constant time.
    """
    if isinstance(value, Sized) and not isinstance(value, str | bytes):
        try:
            count = len(value)
        except TypeError:  # a 0-d array: not a sequence, left to the shape checks
            return
        check_limit(count, limit, what, name)


def _obstacles(value: Any) -> list[Circle]:
    expected = "a sequence of (x, y, radius) circles [length units]"
    _count(value, limits.OBSTACLES, "the number of obstacles", "OBSTACLES")
    if isinstance(value, list | tuple) and len(value) == 0:
        return []
    arr = validation.real_array(value, "obstacles", expected)
    if arr.ndim != 2 or arr.shape[1] != 3:
        raise ValueError(f"obstacles must be {expected}, got {validation.show(value)}")
    for k, (_, _, radius) in enumerate(arr.tolist()):
        if radius <= 0:
            raise ValueError(f"obstacles[{k}] must be (x, y, radius) with radius > 0, got {arr[k].tolist()}")
    return [tuple(o) for o in arr.tolist()]  # type: ignore[misc]


def _polygons(value: Any) -> list[tuple[tuple[float, float], ...]]:
    if value is None or isinstance(value, str | bytes) or not isinstance(value, Sequence | np.ndarray):
        raise ValueError(
            f"polygons must be a sequence of polygons, each at least 3 (x, y) vertices, got "
            f"{validation.show(value)}"
        )
    _count(value, limits.POLYGONS, "the number of polygons", "POLYGONS")
    polygons = []
    for k, poly in enumerate(value):
        expected = "a sequence of at least 3 (x, y) vertices [length units]"
        _count(poly, limits.POLYGON_VERTICES, f"the number of vertices of polygons[{k}]", "POLYGON_VERTICES")
        arr = validation.real_array(poly, f"polygons[{k}]", expected)
        if arr.ndim != 2 or arr.shape[0] < 3 or arr.shape[1] != 2:
            raise ValueError(f"polygons[{k}] must be {expected}, got {validation.show(poly)}")
        polygons.append(tuple((x, y) for x, y in arr.tolist()))
    return polygons


def _headings(value: Any, n: int) -> FloatArray:
    expected = f"a heading [rad] or an array of shape ({n},) of headings"
    h = validation.real_array(value, "headings", expected, max_abs=None)
    if h.ndim == 0:
        h = np.broadcast_to(h, (n,))
    if h.shape != (n,):
        raise ValueError(f"headings must be {expected}, got shape {h.shape}")
    return np.mod(h, TWO_PI)


def _reward_weights(value: Any) -> dict[str, float]:
    if not isinstance(value, Mapping):
        raise ValueError(
            f"reward_weights must be a mapping of reward part -> weight, got {validation.show(value)}"
        )
    bad = [k for k in value if k not in REWARD_PARTS]
    if bad:
        raise ValueError(
            f"unknown reward part(s) {short_repr(bad)} in reward_weights; valid parts: {list(REWARD_PARTS)}"
        )
    weights = {**DEFAULT_REWARD_WEIGHTS, **value}
    return {
        k: validation.real(weights[k], f"reward_weights[{k!r}]", lo=-MAX_WEIGHT, hi=MAX_WEIGHT)
        for k in REWARD_PARTS
    }


def build_scenario(config: ScenarioConfig, world_factory: Any = None) -> Scenario:
    """Validate ``config`` and resolve it into a :class:`Scenario`.

    ``world_factory(scenario)`` builds the collision world used to check that
    fixed starts and goals are clear of obstacles (and starts of each other),
    and that sampled starts and goals can be placed (see :func:`_check_layout`).
    Every problem is a ``ValueError`` naming the option and what was expected.
    """
    c = config
    n = validation.integer(c.n_robots, "n_robots", lo=1, hi=MAX_ROBOTS)
    groups = _groups(c, n)
    arena_arr = validation.real_array(c.arena_size, "arena_size", "(w, h) with w, h > 0 [length units]")
    if arena_arr.shape != (2,) or arena_arr.min() <= 0:
        raise ValueError(
            f"arena_size must be (w, h) with 0 < w, h <= {validation.MAX_LENGTH:g} [length units], "
            f"got {validation.show(c.arena_size)}"
        )
    arena = (float(arena_arr[0]), float(arena_arr[1]))
    lengths = {
        name: validation.real(getattr(c, name), name, lo=0.0, lo_open=True, hi=validation.MAX_LENGTH)
        for name in ("robot_radius", "u_max", "goal_tolerance")
    }
    clearance = validation.real(c.sample_clearance, "sample_clearance", lo=0.0, hi=validation.MAX_LENGTH)
    collision = validation.choice(c.collision, "collision", COLLISION_MODES)
    obstacles = _obstacles(c.obstacles)
    polygons = _polygons(c.polygons)
    reward_weights = _reward_weights(c.reward_weights)
    trail_length = validation.integer(c.trail_length, "trail_length", lo=0, hi=MAX_TRAIL)
    for name in ("drive_noise", "turn_noise", "turning_radius_spread"):
        validation.real(getattr(c, name), name, lo=0.0, hi=MAX_RELATIVE_STD)
    actuation = Actuation(
        pfsm_error_rate=c.pfsm_error_rate,
        drive_noise=c.drive_noise,
        turn_noise=c.turn_noise,
        turning_radius_spread=c.turning_radius_spread,
        control=validation.choice(c.control, "control", ("abstract", "pfsm")),  # type: ignore[arg-type]
    )
    r_expected = f"a turning radius > 0 [length units / rad] or an array of shape ({n},) of them"
    r_arr = validation.real_array(c.turning_radius, "turning_radius", r_expected)
    with np.errstate(over="ignore"):  # a subnormal radius overflows u_max / r: refused below
        turn_max = lengths["u_max"] / r_arr.min() if r_arr.size and r_arr.min() > 0 else math.inf
    if r_arr.shape not in ((), (n,)) or not math.isfinite(turn_max):
        raise ValueError(
            f"turning_radius must be {r_expected} (with u_max / turning_radius finite), "
            f"got {validation.show(c.turning_radius)}"
        )
    radii = np.broadcast_to(r_arr, (n,)).copy()

    starts = None if c.starts is None else _points(c.starts, n, "starts")
    goals = None if c.goals is None else _points(c.goals, n, "goals")
    headings = None if c.headings is None else _headings(c.headings, n)
    for name, pts in (("starts", starts), ("goals", goals)):
        if pts is not None:
            _check_inside(pts, arena, name)

    scenario = Scenario(
        n_robots=n,
        n_groups=int(groups.shape[0]),
        groups=groups,
        arena_size=arena,
        robot_radius=lengths["robot_radius"],
        turning_radius=radii,
        u_max=lengths["u_max"],
        obstacles=tuple(obstacles),
        polygons=tuple(polygons),
        goal_tolerance=lengths["goal_tolerance"],
        collision=collision,  # type: ignore[arg-type]
        starts=starts,
        goals=goals,
        headings=headings,
        start_region=_region(c.start_region, arena, "start_region"),
        goal_region=_region(c.goal_region, arena, "goal_region"),
        sample_clearance=clearance,
        reward_weights=reward_weights,
        trail_length=trail_length,
        actuation=actuation,
    )
    _check_layout(scenario, world_factory)
    return scenario


def _check_layout(scenario: Scenario, world_factory: Any) -> None:
    """Refuse layouts in which no episode can start or end, so they fail at construction, not at reset.

    Checks, in order: no circular obstacle covers the arena; fixed starts and goals are clear of
    obstacles, starts do not overlap, and (unless robots pass through each other) no two goals are
    too close for both robots to be within ``goal_tolerance``; sampled starts and goals fit by area
    (a necessary bound), and one actual draw succeeds.  That draw uses the generator
    ``reset(seed=0)`` starts from, so that episode is known to work; a region crowded near the
    limit of the rejection sampler may still fail for other seeds (``RuntimeError`` at reset).
    """
    sc = scenario
    n, r, (w, h) = sc.n_robots, sc.robot_radius, sc.arena_size
    corners = np.array([(0.0, 0.0), (w, 0.0), (0.0, h), (w, h)])
    for k, (cx, cy, cr) in enumerate(sc.obstacles):
        # The farthest arena point from a disc's centre is a corner: all corners blocked, all blocked.
        if (np.hypot(corners[:, 0] - cx, corners[:, 1] - cy) < cr + r).all():
            raise ValueError(
                f"obstacles[{k}] = {(cx, cy, cr)} covers the whole arena [0, {w}] x [0, {h}]: no robot "
                f"of robot_radius={r} fits anywhere"
            )
    if sc.goals is not None and sc.collision != "pass" and n > 1:
        # Two robots within goal_tolerance of goals closer than 2 (r - tol) would overlap.
        need = 2.0 * (r - sc.goal_tolerance)
        d = np.hypot(*(sc.goals[:, None, :] - sc.goals[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        if d.min() < need:
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ValueError(
                f"goals[{i}] and goals[{j}] are {d[i, j]:.4g} apart, but two robots of robot_radius={r} "
                f"can only both be within goal_tolerance={sc.goal_tolerance} of them if they are at least "
                f"{need:.4g} apart: the episode could never end (use distinct goals, or collision='pass')"
            )
    for name, fixed, region in (
        ("start_region", sc.starts, sc.start_region),
        ("goal_region", sc.goals, sc.goal_region),
    ):
        if fixed is None:
            _check_room(sc, region, name)
    if world_factory is None:
        return
    try:
        world = world_factory(sc)
    except ValueError as e:
        raise ValueError(f"obstacles / polygons: {e}") from None
    for name, pts in (("starts", sc.starts), ("goals", sc.goals)):
        if pts is None:
            continue
        gaps = world.point_clearance(pts)
        if (gaps < 0).any():
            j = int(np.argmin(gaps))
            raise ValueError(f"{name}[{j}] = {pts[j].tolist()} lies inside an obstacle")
    if sc.starts is not None and n > 1:
        d = np.hypot(*(sc.starts[:, None, :] - sc.starts[None, :, :]).transpose(2, 0, 1))
        np.fill_diagonal(d, np.inf)
        if d.min() < 2 * r:
            i, j = np.unravel_index(np.argmin(d), d.shape)
            raise ValueError(
                f"starts[{i}] and starts[{j}] overlap: their distance {d[i, j]:.4g} is less than two "
                f"footprint radii ({2 * r})"
            )
    if sc.starts is None or sc.goals is None:
        try:
            sc.sample(np.random.default_rng(0), world)  # == the env's np_random after reset(seed=0)
        except RuntimeError as e:
            raise ValueError(str(e)) from None


def _check_room(sc: Scenario, region: Region, name: str) -> None:
    """Necessary condition for sampling: the region, less the wall clearance, holds the footprints."""
    n, r, gap, (w, h) = sc.n_robots, sc.robot_radius, sc.sample_clearance, sc.arena_size
    # A sampled pivot keeps sample_clearance from the walls, which stand at the arena's edge.
    x0, y0 = max(region[0], gap), max(region[1], gap)
    x1, y1 = min(region[2], w - gap), min(region[3], h - gap)
    if x0 > x1 or y0 > y1:
        raise ValueError(
            f"{name} {region} leaves no room for a robot: sampled pivots keep sample_clearance={gap} "
            f"from the walls of the {w} x {h} arena_size; enlarge {name} or lower sample_clearance"
        )
    if n == 1:
        return
    # Sampled pivots are >= 2 rho apart, so discs of radius rho about them are disjoint and lie in the
    # rho-neighbourhood of the usable rectangle: their total area bounds n (Steiner's formula).
    rho = r + 0.5 * gap
    a, b = x1 - x0, y1 - y0
    n_max = int((a * b + 2.0 * (a + b) * rho + math.pi * rho**2) // (math.pi * rho**2))
    if n > n_max:
        raise ValueError(
            f"n_robots={n} robots of robot_radius={r} kept sample_clearance={gap} apart cannot fit in "
            f"{name} {region} of arena_size {(w, h)}: at most {n_max} fit; enlarge {name} or arena_size, "
            "or lower n_robots, robot_radius or sample_clearance"
        )


# --------------------------------------------------------------------------- named scenarios
PAPER6: dict[str, Any] = {
    # Sec. V-A.  The starts lie on the arena's edge x = 0; the walls stand one footprint
    # radius outside the arena, so a pivot on the edge is legal (see sim/geometry.py).
    "n_robots": 6,
    "n_groups": 3,
    "arena_size": (25.0, 25.0),
    "starts": [(0.0, float(j)) for j in range(6)],
    "goals": [(7.0, 4.0), (7.0, 17.0), (7.0, 13.0), (7.0, 12.0), (7.0, 7.0), (7.0, 15.0)],
    "headings": 0.0,
    "u_max": U_MAX,
    "turning_radius": TURNING_RADIUS,
}

RANDOM5: dict[str, Any] = {
    # Sec. V-B, Table II: 5 robots, starts and goals sampled per seed in [0, 20]^2.
    "n_robots": 5,
    "n_groups": 3,
    "arena_size": (20.0, 20.0),
    "u_max": U_MAX,
    "turning_radius": TURNING_RADIUS,
}

# Table III.  The paper gives no positions.  Starts are sampled in the left third and goals in
# the right third of the 20 x 20 arena; in A the obstacles (radii 2 and 1) stand mid-field
# between them, in B they stand inside the goal band, close to the goals.
_START_BAND: Region = (0.0, 0.0, 6.0, 20.0)
_GOAL_BAND: Region = (14.0, 0.0, 20.0, 20.0)
OBSTACLES_A: dict[str, Any] = {
    **RANDOM5,
    "obstacles": [(10.0, 13.0, 2.0), (10.0, 6.0, 1.0)],
    "start_region": _START_BAND,
    "goal_region": _GOAL_BAND,
}
OBSTACLES_B: dict[str, Any] = {
    **RANDOM5,
    "obstacles": [(16.0, 13.0, 2.0), (16.5, 6.0, 1.0)],
    "start_region": _START_BAND,
    "goal_region": _GOAL_BAND,
}
