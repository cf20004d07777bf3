"""Plans of the NC planners: one solver call from a state, the re-rolled plan, and plan-state tests.

:func:`call_nc` runs an NC solver (:func:`stressbot_gym.planning.nc.solve_min_effort` or one with
its signature) from a state with a :class:`~stressbot_gym.sim.robot.RobotModel`; :meth:`NCPlan.build`
re-rolls its controls with the environment's own dynamics, so that predicted and actual states agree
bit for bit; :func:`state_matches` tells whether the actual state is still the predicted one.  The
policies in :mod:`stressbot_gym.agents` wrap these in their episode bookkeeping.  No gymnasium, no policies.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray, IntArray

__all__ = ["NCPlan", "at_goals", "call_nc", "state_matches"]


def call_nc(
    solver: Callable[..., Any],
    robot: RobotModel,
    positions: FloatArray,
    headings: FloatArray,
    goals: FloatArray,
    *,
    n_steps: int | None,
    seed: int,
    options: Mapping[str, Any],
) -> tuple[Any, IntArray, FloatArray]:
    """Run ``solver`` from ``(positions, headings)`` to ``goals``: ``(result, sequence, clipped u)``.

    The solver gets copies of the state, the robot model's allocation, ``u_max`` and turning radius
    (the shared float when the radii are uniform), ``seed`` and ``options``.  Raises whatever the
    solver raises.
    """
    res = solver(
        positions.copy(),
        headings.copy(),
        goals.copy(),
        robot.groups,
        n_steps=n_steps,
        u_max=float(robot.u_max),
        turning_radius=robot.solver_radius,
        seed=seed,
        **options,
    )
    seq = np.asarray(res.sequence, dtype=np.int64).reshape(-1)
    u = np.clip(np.asarray(res.u, dtype=np.float64).reshape(-1), 0.0, float(robot.u_max))
    return res, seq, u


def at_goals(positions: FloatArray, goals: FloatArray, tolerance: float) -> bool:
    """Every robot is within ``tolerance`` of its goal (the environment's success test)."""
    d = np.hypot(*(positions - goals).T)
    return bool((d <= tolerance).all())


def state_matches(
    predicted_positions: FloatArray,
    predicted_headings: FloatArray,
    positions: FloatArray,
    headings: FloatArray,
    tolerance: float,
) -> bool:
    """The state is the predicted one within ``tolerance`` (positions, and headings modulo 2 pi)."""
    if np.abs(predicted_positions - positions).max() > tolerance:
        return False
    dh = np.abs(np.mod(predicted_headings - headings + np.pi, 2.0 * np.pi) - np.pi)
    return bool(dh.max() <= tolerance)


@dataclass
class NCPlan:
    """A minimum-effort plan from a given state, re-rolled with the environment's own dynamics.

    Attributes:
        sequence: ``(k,)`` activation sequence (group indices).
        u: ``(k,)`` inputs, clipped into ``[0, u_max]``.
        positions: ``(k + 1, n, 2)`` predicted positions (row 0 is the state planned from).
        headings: ``(k + 1, n)`` predicted headings.
        reaches_goals: the re-rolled plan ends with every robot within ``goal_tolerance``.
        travel: distance driven by all robots over the plan.
        solve_time: the solver's reported time [s].
        index: next step of the plan to execute.
    """

    sequence: IntArray
    u: FloatArray
    positions: FloatArray
    headings: FloatArray
    reaches_goals: bool
    travel: float
    solve_time: float
    index: int = 0

    @classmethod
    def build(
        cls,
        robot: RobotModel,
        positions: FloatArray,
        headings: FloatArray,
        goals: FloatArray,
        sequence: IntArray,
        u: FloatArray,
        *,
        goal_tolerance: float,
        solve_time: float,
    ) -> NCPlan:
        """Re-roll ``(sequence, u)`` from the state with ``robot``'s exact dynamics and judge it."""
        Pk, Hk = robot.rollout(positions, headings, sequence, u)
        return cls(
            sequence=sequence,
            u=u,
            positions=Pk,
            headings=Hk,
            reaches_goals=at_goals(Pk[-1], goals, goal_tolerance),
            travel=robot.travel(sequence, u),
            solve_time=solve_time,
        )

    @property
    def remaining(self) -> int:
        """Steps of the plan not yet executed."""
        return len(self.u) - self.index

    def on_plan(self, positions: FloatArray, headings: FloatArray, tolerance: float) -> bool:
        """Steps remain and the state is where the plan predicted it (within ``tolerance``)."""
        if self.remaining <= 0:
            return False
        i = self.index
        return state_matches(self.positions[i], self.headings[i], positions, headings, tolerance)
