"""The environment's public, frozen state snapshot: what planners read instead of private env fields.

:meth:`stressbot_gym.envs.StressBotEnv.snapshot` returns an :class:`EnvState`; the scripted
policies (:mod:`stressbot_gym.agents.scripted`) plan from it.  No gymnasium here.
"""

from __future__ import annotations

from dataclasses import dataclass

from stressbot_gym.scenarios import Scenario
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray

__all__ = ["EnvState"]


@dataclass(frozen=True, eq=False)
class EnvState:
    """The exact float64 state of a StressBot environment after its last ``reset`` or ``step``.

    Arrays are read-only (the environment replaces its state arrays, never writes them in place, so
    a snapshot stays valid after later steps).

    Attributes:
        positions: ``(n, 2)`` pivot positions [length units].
        headings: ``(n,)`` headings in ``[0, 2 pi)`` [rad].
        goals: ``(n, 2)`` goals [length units].
        steps: steps taken since the last reset.
        travel: distance driven by all robots since the last reset [length units].
        scenario: the static task (arena, obstacles, tolerances, robot model).
    """

    positions: FloatArray
    headings: FloatArray
    goals: FloatArray
    steps: int
    travel: float
    scenario: Scenario

    @property
    def robot(self) -> RobotModel:
        """The scenario's robot model."""
        return self.scenario.robot
