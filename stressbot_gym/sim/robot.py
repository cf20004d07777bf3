"""The robot model of a swarm as one value: allocation, turning radii, input bound, footprint, actuation.

A :class:`RobotModel` is what dynamics, planners, analysis and the uncertainty models need to know
about the robots (and nothing about the arena or the task).  The scenario builds it
(``env.unwrapped.scenario.robot``); planners read it instead of collapsing ``turning_radius`` arrays
by hand, and the analysis (:mod:`stressbot_gym.analysis`) and the uncertainty models
(:mod:`stressbot_gym.sim.uncertainty`) take it in place of loose ``groups`` / ``turning_radius`` /
``u_max`` arguments (:meth:`RobotModel.check_loose` refuses loose values that disagree with it).
Defaults are the paper's constants (:mod:`stressbot_gym.sim.constants`).  No gymnasium here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import numpy as np

from stressbot_gym.sim import dynamics
from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, TURNING_RADIUS, U_MAX
from stressbot_gym.sim.groups import validate_groups
from stressbot_gym.sim.uncertainty import Actuation
from stressbot_gym.types import BoolArray, FloatArray, GroupMatrix, IntArray

__all__ = ["RobotModel"]


@dataclass(frozen=True, eq=False)
class RobotModel:
    """The robots of one swarm (immutable; its arrays are read-only).

    Attributes:
        groups: ``(m, n)`` 0/1 allocation, ``groups[g, j] == 1`` iff robot j is in group g.
        turning_radius: ``(n,)`` per-robot r of eq. (2) [length units / rad].
        u_max: largest input of one step [length units].
        footprint_radius: radius of every robot's footprint disc [length units].
        actuation: the robots' imperfections (all off by default: exact eq. 2).
    """

    groups: GroupMatrix
    turning_radius: FloatArray
    u_max: float = U_MAX
    footprint_radius: float = FOOTPRINT_RADIUS
    actuation: Actuation = field(default_factory=Actuation)

    def __post_init__(self) -> None:
        groups = validate_groups(np.array(self.groups))
        radii = dynamics.as_radii(self.turning_radius, groups.shape[1])
        for name in ("u_max", "footprint_radius"):
            v = getattr(self, name)
            if not (isinstance(v, int | float | np.integer | np.floating) and np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be a finite number > 0, got {v!r}")
            object.__setattr__(self, name, float(v))
        groups.flags.writeable = False
        radii.flags.writeable = False
        object.__setattr__(self, "groups", groups)
        object.__setattr__(self, "turning_radius", radii)

    @classmethod
    def uniform(
        cls,
        groups: Any,
        turning_radius: float | FloatArray = TURNING_RADIUS,
        **kwargs: Any,
    ) -> RobotModel:
        """A model with a scalar (or per-robot) ``turning_radius`` broadcast to every robot."""
        n = np.shape(groups)[1]
        return cls(groups, dynamics.as_radii(turning_radius, n), **kwargs)

    @property
    def n_robots(self) -> int:
        """Number of robots n."""
        return int(self.groups.shape[1])

    @property
    def n_groups(self) -> int:
        """Number of groups m."""
        return int(self.groups.shape[0])

    @cached_property
    def members(self) -> BoolArray:
        """``(m, n)`` boolean view of :attr:`groups` (read-only)."""
        m = self.groups != 0
        m.flags.writeable = False
        return m

    @property
    def uniform_radius(self) -> float | None:
        """The turning radius shared by every robot, or ``None`` when the radii differ."""
        r = self.turning_radius
        return float(r[0]) if bool(np.all(r == r[0])) else None

    @property
    def solver_radius(self) -> float | FloatArray:
        """``turning_radius`` as the NC solver takes it: the shared float, else a copy of the array."""
        r = self.uniform_radius
        return self.turning_radius.copy() if r is None else r

    def check_loose(
        self,
        where: str,
        *,
        groups: Any = None,
        turning_radius: Any = None,
        u_max: Any = None,
    ) -> None:
        """Refuse loose values passed beside this robot that disagree with it (``None``: not passed).

        Equal values are accepted, so a caller may pass both; ``where`` names the function in the error.
        """
        if groups is not None and not np.array_equal(np.asarray(groups), self.groups):
            raise ValueError(
                f"{where}: groups disagrees with robot.groups; pass the allocation once (the robot)"
            )
        if turning_radius is not None:
            r = np.asarray(turning_radius, dtype=np.float64)
            if r.shape not in ((), (self.n_robots,)) or not bool(np.all(r == self.turning_radius)):
                raise ValueError(
                    f"{where}: turning_radius={turning_radius!r} disagrees with robot.turning_radius "
                    f"{self.turning_radius!r}; pass the radii once (the robot)"
                )
        if u_max is not None and float(u_max) != self.u_max:
            raise ValueError(
                f"{where}: u_max={u_max!r} disagrees with robot.u_max={self.u_max!r}; pass it once"
            )

    def step(
        self, positions: FloatArray, headings: FloatArray, group: int, u: float
    ) -> tuple[FloatArray, FloatArray]:
        """One exact, collision-free step ``(group, u)`` of eq. (2) (:func:`dynamics.step`)."""
        return dynamics.step(positions, headings, self.members[group], u, self.turning_radius)

    def rollout(
        self, positions: FloatArray, headings: FloatArray, sequence: IntArray, u: FloatArray
    ) -> tuple[FloatArray, FloatArray]:
        """The exact, collision-free trajectory of an activation sequence (:func:`dynamics.rollout`)."""
        return dynamics.rollout(positions, headings, self.groups, sequence, u, self.turning_radius)

    def travel(self, sequence: IntArray, u: FloatArray) -> float:
        """Distance driven by all robots over a plan (:func:`dynamics.travel`, the objective of eq. 8)."""
        return dynamics.travel(self.groups, sequence, u)

    def displacements(self, headings: FloatArray, group: int, u: float) -> FloatArray:
        """``(n, 2)`` displacements of an exact step ``(group, u)``."""
        drive, _ = dynamics.actuation(self.members[group], u, self.turning_radius)
        return dynamics.displacements(headings, drive)
