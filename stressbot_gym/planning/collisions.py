"""The swept plan checker: collision prediction for planned steps with the environment's own geometry.

:class:`SweepChecker` answers "is this step ``(group, u)`` from this state collision-free, with a
safety margin?" and "how far can this group drive?"; NC-CA (:mod:`stressbot_gym.agents.ncca`) sweeps whole
plans with it and the composition RRT (:mod:`stressbot_gym.agents.rrt`) its extensions.  It composes
:class:`stressbot_gym.sim.geometry.CollisionWorld` and the scenario's
:class:`~stressbot_gym.sim.robot.RobotModel`; no gymnasium, no policies.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from stressbot_gym.sim.geometry import CollisionWorld
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray
from stressbot_gym.validation import check_positive

__all__ = ["SweepChecker", "wall_room"]


def wall_room(
    positions: FloatArray, headings: FloatArray, arena: tuple[float, float], gap: float
) -> FloatArray:
    """``(n,)``: how far each pivot can drive along its heading before it comes within ``gap`` of
    the arena's edge (``inf`` for none it heads towards; 0 for one already closer, heading further in).
    """
    w, h = arena
    x, y = positions[:, 0], positions[:, 1]
    c, s = np.cos(headings), np.sin(headings)
    room = np.full(positions.shape[0], math.inf)
    for dist, comp in ((x, -c), (w - x, c), (y, -s), (h - y, s)):
        toward = comp > 0.0
        room[toward] = np.minimum(room[toward], np.maximum(dist[toward] - gap, 0.0) / comp[toward])
    return room


class SweepChecker:
    """Collision prediction with the environment's swept geometry, with a safety margin.

    A :class:`~stressbot_gym.sim.geometry.CollisionWorld` of the scenario's arena, obstacles and
    walls whose footprint radius is ``robot_radius + margin / 2``: a step it passes keeps every robot
    pair at least ``margin`` apart and every robot ``margin / 2`` from every obstacle, for the whole
    continuous motion.  Steps are swept in ``"stop"`` mode, which also flags a robot already within
    the contact skin that drives further in.  The walls of a ``CollisionWorld`` stand one footprint
    radius outside the arena whatever that radius is, so the wall margin is checked here in closed
    form: a driving pivot may not come closer than ``margin / 2`` to the arena's edge (a pivot that
    already is closer may only move away from it).

    Args:
        scenario: ``env.unwrapped.scenario`` (its arena, obstacles and ``robot`` model are read; an
            object without ``robot`` needs ``groups``, ``turning_radius`` and ``u_max``).
        margin: extra surface gap kept between robots [length units], ``>= 0``.
    """

    def __init__(self, scenario: Any, margin: float = 0.0) -> None:
        check_positive("margin", margin, allow_zero=True)
        self.margin = float(margin)
        robot = getattr(scenario, "robot", None)
        # Duck-typed scenarios (anything with the numbers of a Scenario) get their model built here.
        self.robot: RobotModel = (
            robot
            if isinstance(robot, RobotModel)
            else RobotModel.uniform(scenario.groups, scenario.turning_radius, u_max=scenario.u_max)
        )
        self.world = CollisionWorld(
            scenario.arena_size,
            float(scenario.robot_radius) + 0.5 * self.margin,
            obstacles=scenario.obstacles,
            polygons=getattr(scenario, "polygons", ()),
        )
        self.arena = tuple(float(v) for v in scenario.arena_size)
        self.members = self.robot.members
        self.radii = self.robot.turning_radius
        self.n_sweeps = 0

    def displacements(self, headings: FloatArray, group: int, u: float) -> FloatArray:
        """``(n, 2)`` displacements of a step ``(group, u)``."""
        return self.robot.displacements(headings, group, u)

    def _wall_room(self, positions: FloatArray, headings: FloatArray, group: int) -> float:
        """Largest drive the members of ``group`` can take before the wall margin is reached."""
        wm = 0.5 * self.margin
        mem = self.members[group]
        if wm == 0.0 or not mem.any():
            return math.inf
        return float(wall_room(positions[mem], headings[mem], self.arena, wm).min())

    def is_free(self, positions: FloatArray, headings: FloatArray, group: int, u: float) -> bool:
        """The step ``(group, u)`` from ``(positions, headings)`` has no contact (with the margin)."""
        if u > self._wall_room(positions, headings, group):
            return False
        self.n_sweeps += 1
        res = self.world.sweep(positions, self.displacements(headings, group, u), "stop")
        return not res.contacts

    def free_length(self, positions: FloatArray, headings: FloatArray, group: int, u_cap: float) -> float:
        """The largest ``u <= u_cap`` up to which the step ``(group, u)`` is collision-free (approximately).

        Every ``u`` strictly below the returned value is free: the members move along the same
        straight lines for any ``u``, so the free inputs of a group form an interval ``[0, u_free)``.
        """
        room = min(u_cap, self._wall_room(positions, headings, group))
        if room <= 0.0:
            return 0.0
        self.n_sweeps += 1
        res = self.world.sweep(positions, self.displacements(headings, group, room), "stop")
        if not res.contacts:
            return room
        return room * res.contacts[0].time

    def first_collision(
        self, positions: FloatArray, headings: FloatArray, sequence: Any, u: Any, start: int = 0
    ) -> int | None:
        """Index of the first step ``j >= start`` of a plan predicted to collide, or ``None``.

        ``positions[j], headings[j]`` are the plan's predicted states (``(k + 1, n, 2)`` and
        ``(k + 1, n)``) and ``sequence[j], u[j]`` its steps.
        """
        for j in range(start, len(u)):
            if not self.is_free(positions[j], headings[j], int(sequence[j]), float(u[j])):
                return j
        return None
