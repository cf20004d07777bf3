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
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, TURNING_RADIUS, U_MAX
from stressbot_gym.sim.dynamics import TWO_PI, as_radii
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
        """Build a config from keyword arguments; an unknown key is a ``TypeError`` naming the nearest."""
        known = [f.name for f in dataclasses.fields(cls)]
        unknown = [k for k in kwargs if k not in known]
        if unknown:
            hints = []
            for k in unknown:
                close = difflib.get_close_matches(k, known, n=1)
                hints.append(f"{k!r}" + (f" (did you mean {close[0]!r}?)" if close else ""))
            raise TypeError(
                f"unknown StressBot option(s) {', '.join(hints)}; valid options: {', '.join(known)}"
            )
        weights = kwargs.get("reward_weights")
        if weights is not None:
            bad = [k for k in weights if k not in REWARD_PARTS]
            if bad:
                raise TypeError(f"unknown reward part(s) {bad}; valid parts: {list(REWARD_PARTS)}")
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
            self.starts if self.starts is not None else self._sample_points(rng, self.start_region, world)
        )
        if self.headings is not None:
            headings = self.headings
        else:
            headings = rng.uniform(0.0, TWO_PI, size=n)
        goals = self.goals if self.goals is not None else self._sample_points(rng, self.goal_region, world)
        return starts.copy(), headings.copy(), goals.copy()

    def _sample_points(self, rng: np.random.Generator, region: Region, world: Any) -> FloatArray:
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
                    f"could not place {n} robots with clearance {gap} in region {region}: "
                    "the region is too crowded; enlarge it or lower sample_clearance"
                )
        return pts


def _points(value: Any, n: int, name: str) -> FloatArray:
    arr = np.asarray(value, dtype=np.float64)
    if arr.shape != (n, 2):
        raise ValueError(f"{name} must have shape ({n}, 2) for {n} robots, got {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite, got {arr.tolist()}")
    return arr


def _region(value: Region | None, arena: tuple[float, float], name: str) -> Region:
    if value is None:
        return (0.0, 0.0, arena[0], arena[1])
    r = tuple(float(v) for v in value)
    if len(r) != 4 or not (0 <= r[0] < r[2] <= arena[0] and 0 <= r[1] < r[3] <= arena[1]):
        raise ValueError(
            f"{name} must be (x_min, y_min, x_max, y_max) inside the arena "
            f"[0, {arena[0]}] x [0, {arena[1]}], got {value!r}"
        )
    return r  # type: ignore[return-value]


def _check_inside(points: FloatArray, arena: tuple[float, float], name: str) -> None:
    bad = np.flatnonzero((points < 0).any(axis=1) | (points[:, 0] > arena[0]) | (points[:, 1] > arena[1]))
    if bad.size:
        j = int(bad[0])
        raise ValueError(
            f"{name}[{j}] = {points[j].tolist()} lies outside the arena [0, {arena[0]}] x [0, {arena[1]}]"
        )


def build_scenario(config: ScenarioConfig, world_factory: Any = None) -> Scenario:
    """Validate ``config`` and resolve it into a :class:`Scenario`.

    ``world_factory(scenario)`` builds the collision world used to check that
    fixed starts and goals are clear of obstacles (and starts of each other).
    Every problem is a ``ValueError`` naming the option and what was expected.
    """
    c = config
    if int(c.n_robots) != c.n_robots or c.n_robots < 1:
        raise ValueError(f"n_robots must be a positive integer, got {c.n_robots!r}")
    n = int(c.n_robots)
    if c.groups is not None:
        groups = validate_groups(c.groups)
        if groups.shape[1] != n:
            raise ValueError(f"groups must have {n} columns (one per robot), got shape {groups.shape}")
        if c.n_groups is not None and groups.shape[0] != c.n_groups:
            raise ValueError(f"groups has {groups.shape[0]} rows but n_groups={c.n_groups}")
        cols = {tuple(col) for col in groups.T.tolist()}
        if len(cols) != n:
            raise ValueError("groups must give every robot a distinct pattern (two columns are equal)")
        if (groups.sum(axis=0) == 0).any() or (groups.sum(axis=0) == groups.shape[0]).any():
            raise ValueError("every robot must belong to at least one group and not to all of them")
    else:
        if c.n_groups is not None and n > 2**c.n_groups - 2:
            raise ValueError(
                f"n_robots={n} needs n_robots <= 2**n_groups - 2, but n_groups={c.n_groups} allows at most "
                f"{2**c.n_groups - 2}; use n_groups >= {min_groups(n)}"
            )
        groups = group_matrix(n, c.n_groups)
    arena = tuple(float(v) for v in c.arena_size)
    if len(arena) != 2 or not all(np.isfinite(arena)) or min(arena) <= 0:
        raise ValueError(f"arena_size must be (w, h) with w, h > 0, got {c.arena_size!r}")
    for name in ("robot_radius", "u_max", "goal_tolerance"):
        v = getattr(c, name)
        if not (isinstance(v, int | float) and np.isfinite(v) and v > 0):
            raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
    if not (np.isfinite(c.sample_clearance) and c.sample_clearance >= 0):
        raise ValueError(f"sample_clearance must be >= 0, got {c.sample_clearance!r}")
    if c.collision not in COLLISION_MODES:
        raise ValueError(f"collision must be one of {COLLISION_MODES}, got {c.collision!r}")
    obstacles = []
    for k, ob in enumerate(c.obstacles):
        o = tuple(float(v) for v in ob)
        if len(o) != 3 or not all(np.isfinite(o)) or o[2] <= 0:
            raise ValueError(f"obstacles[{k}] must be (x, y, radius) with radius > 0, got {ob!r}")
        obstacles.append(o)
    polygons = []
    for k, poly in enumerate(c.polygons):
        vs = tuple((float(x), float(y)) for x, y in poly)
        if len(vs) < 3 or not np.all(np.isfinite(vs)):
            raise ValueError(f"polygons[{k}] needs at least 3 finite (x, y) vertices, got {poly!r}")
        polygons.append(vs)
    for name, weight in c.reward_weights.items():
        if not np.isfinite(weight):
            raise ValueError(f"reward_weights[{name!r}] must be finite, got {weight!r}")
    if int(c.trail_length) != c.trail_length or c.trail_length < 0:
        raise ValueError(f"trail_length must be a non-negative integer, got {c.trail_length!r}")
    actuation = Actuation(
        pfsm_error_rate=c.pfsm_error_rate,
        drive_noise=c.drive_noise,
        turn_noise=c.turn_noise,
        turning_radius_spread=c.turning_radius_spread,
        control=c.control,  # type: ignore[arg-type]
    )
    try:
        radii = as_radii(c.turning_radius, n)
    except ValueError as e:
        raise ValueError(f"turning_radius must be > 0 and scalar or of length {n}: {e}") from None

    starts = None if c.starts is None else _points(c.starts, n, "starts")
    goals = None if c.goals is None else _points(c.goals, n, "goals")
    headings = None
    if c.headings is not None:
        h = (
            np.broadcast_to(np.asarray(c.headings, dtype=np.float64), (n,))
            if np.ndim(c.headings) == 0
            else None
        )
        h = np.asarray(c.headings, dtype=np.float64) if h is None else h
        if h.shape != (n,) or not np.all(np.isfinite(h)):
            raise ValueError(f"headings must be a finite scalar or of shape ({n},), got {c.headings!r}")
        headings = np.mod(h, TWO_PI)
    for name, pts in (("starts", starts), ("goals", goals)):
        if pts is not None:
            _check_inside(pts, arena, name)  # type: ignore[arg-type]

    scenario = Scenario(
        n_robots=n,
        n_groups=int(groups.shape[0]),
        groups=groups,
        arena_size=arena,  # type: ignore[arg-type]
        robot_radius=float(c.robot_radius),
        turning_radius=radii,
        u_max=float(c.u_max),
        obstacles=tuple(obstacles),  # type: ignore[arg-type]
        polygons=tuple(polygons),
        goal_tolerance=float(c.goal_tolerance),
        collision=c.collision,
        starts=starts,
        goals=goals,
        headings=headings,
        start_region=_region(c.start_region, arena, "start_region"),  # type: ignore[arg-type]
        goal_region=_region(c.goal_region, arena, "goal_region"),  # type: ignore[arg-type]
        sample_clearance=float(c.sample_clearance),
        reward_weights=dict(c.reward_weights),
        trail_length=int(c.trail_length),
        actuation=actuation,
    )
    if world_factory is not None:
        world = world_factory(scenario)
        for name, pts in (("starts", starts), ("goals", goals)):
            if pts is None:
                continue
            gaps = world.point_clearance(pts)
            if (gaps < 0).any():
                j = int(np.argmin(gaps))
                raise ValueError(f"{name}[{j}] = {pts[j].tolist()} lies inside an obstacle")
        if starts is not None:
            d = np.hypot(*(starts[:, None, :] - starts[None, :, :]).transpose(2, 0, 1))
            np.fill_diagonal(d, np.inf)
            if d.min() < 2 * scenario.robot_radius:
                i, j = np.unravel_index(np.argmin(d), d.shape)
                raise ValueError(
                    f"starts[{i}] and starts[{j}] overlap: their distance {d[i, j]:.4g} is less than two "
                    f"footprint radii ({2 * scenario.robot_radius})"
                )
    return scenario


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
