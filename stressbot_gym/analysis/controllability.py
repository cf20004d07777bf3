"""Numerical evidence for global controllability (paper Sec. III-C and Sec. V-C, Fig. 2b-2d).

* :func:`solve_primitive`: inputs of a control primitive ``[g1, g2, ..., gm]^p`` such that one robot
  moves by a given displacement while every other robot comes back to where it started.
* :func:`repeat_primitive`: the trajectory of playing those inputs again and again; the robots then
  travel along closed, roughly circular paths (Fig. 2b with p = 3, Fig. 2c with p = 4).
* :func:`move_behind`: the 6-robot move of Fig. 2d, to goals behind robots that only drive forward.

All solving goes through :func:`stressbot_gym.planning.nc.solve_min_effort` (imported downward: the
analysis never imports :mod:`stressbot_gym.agents`).  :func:`solve_primitive` and :func:`repeat_primitive`
take a
:class:`~stressbot_gym.sim.robot.RobotModel` in place of ``groups`` (and :func:`move_behind` as
``robot=``): it supplies the allocation, radii and ``u_max``, and loose values passed beside it must
agree with it (``ValueError`` otherwise).  This module imports no gymnasium.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from stressbot_gym.planning.nc import NCResult, solve_min_effort
from stressbot_gym.sim.constants import TURNING_RADIUS, U_MAX
from stressbot_gym.sim.dynamics import rollout
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.types import FloatArray, GroupMatrix, IntArray

__all__ = [
    "FIG2D_GOALS",
    "FIG2D_STARTS",
    "move_behind",
    "primitive_sequence",
    "repeat_primitive",
    "solve_primitive",
]

FIG2D_STARTS = np.array([[0.0, float(j)] for j in range(6)])
"""Fig. 2d starts ``(0,0) ... (0,5)``, all headings 0 (facing +x)."""
FIG2D_GOALS = np.array([[1.0, 0.0], [-1.0, 0.0], [0.0, 1.0], [0.0, -1.0], [2.0, 0.0], [0.0, 3.0]])
"""Fig. 2d goals; four of them lie behind or beside robots that can only drive forward."""


def _robot_args(
    groups: GroupMatrix | RobotModel,
    u_max: float | None,
    turning_radius: float | FloatArray | None,
    where: str,
) -> tuple[GroupMatrix, float, float | FloatArray]:
    """``(groups, u_max, turning_radius)`` from a robot or the loose values (paper defaults)."""
    if isinstance(groups, RobotModel):
        groups.check_loose(where, u_max=u_max, turning_radius=turning_radius)
        # the solver's form of the radii, as the planners pass it (a float when shared)
        return groups.groups, groups.u_max, groups.solver_radius
    return (
        groups,
        U_MAX if u_max is None else u_max,
        TURNING_RADIUS if turning_radius is None else turning_radius,
    )


def primitive_sequence(n_groups: int, repeats: int) -> IntArray:
    """The activation sequence ``[g1, ..., gm]^repeats`` (0-based groups)."""
    if n_groups < 1 or repeats < 1:
        raise ValueError(f"need n_groups >= 1 and repeats >= 1, got {n_groups} and {repeats}")
    return np.tile(np.arange(n_groups, dtype=np.int64), repeats)


def solve_primitive(
    starts: FloatArray,
    headings: FloatArray,
    groups: GroupMatrix | RobotModel,
    mover: int,
    displacement: tuple[float, float] | FloatArray,
    *,
    repeats: int = 3,
    u_max: float | None = None,
    turning_radius: float | FloatArray | None = None,
    seed: int | None = None,
    **options: Any,
) -> NCResult:
    """Inputs of ``[g1..gm]^repeats`` that move robot ``mover`` by ``displacement``, the others nowhere.

    Returns the :class:`~stressbot_gym.planning.nc.NCResult` of ``solve_min_effort`` with
    ``goals = starts`` except ``goals[mover] = starts[mover] + displacement``.  The sequence has
    ``m * repeats`` steps and must have at least ``2 n`` (e.g. 4 robots in 3 groups with
    ``repeats = 3`` as in Fig. 2b).  ``u_max`` and ``turning_radius`` default to the robot's, else
    to the paper's constants.
    """
    groups, u_max, turning_radius = _robot_args(groups, u_max, turning_radius, "solve_primitive")
    starts = np.asarray(starts, dtype=np.float64)
    n = starts.shape[0]
    if not 0 <= mover < n:
        raise ValueError(f"mover must be a robot index in [0, {n}), got {mover}")
    goals = starts.copy()
    goals[mover] += np.asarray(displacement, dtype=np.float64)
    seq = primitive_sequence(np.asarray(groups).shape[0], repeats)
    return solve_min_effort(
        starts,
        headings,
        goals,
        groups,
        sequence=seq,
        u_max=u_max,
        turning_radius=turning_radius,
        seed=seed,
        **options,
    )


def repeat_primitive(
    starts: FloatArray,
    headings: FloatArray,
    groups: GroupMatrix | RobotModel,
    sequence: IntArray,
    u: FloatArray,
    times: int,
    turning_radius: float | FloatArray | None = None,
) -> tuple[FloatArray, FloatArray]:
    """Trajectory ``(P, H)`` of playing ``(sequence, u)`` ``times`` times in a row (eq. 2, no collisions).

    ``P`` has shape ``(times * k + 1, n, 2)``.  The headings do not return after one primitive, so
    each repetition moves the robots a little differently; over many repetitions they sweep closed
    loops.  ``turning_radius`` defaults to the robot's, else to the paper's constant.
    """
    groups, _, turning_radius = _robot_args(groups, None, turning_radius, "repeat_primitive")
    if times < 1:
        raise ValueError(f"times must be >= 1, got {times}")
    seq = np.tile(np.asarray(sequence, dtype=np.int64), times)
    uu = np.tile(np.asarray(u, dtype=np.float64), times)
    return rollout(
        np.asarray(starts, dtype=np.float64),
        np.asarray(headings, dtype=np.float64),
        groups,
        seq,
        uu,
        turning_radius,
    )


def move_behind(
    *,
    n_steps: int = 60,
    u_max: float | None = None,
    turning_radius: float | None = None,
    seed: int | None = 0,
    robot: RobotModel | None = None,
    **options: Any,
) -> NCResult:
    """Fig. 2d: drive 6 robots (3 groups, headings 0) from ``FIG2D_STARTS`` to ``FIG2D_GOALS``.

    ``robot`` (optional) must hold the Table I allocation of 6 robots; it supplies ``u_max`` and the radii.
    """
    groups = group_matrix(6)
    if robot is not None and not np.array_equal(robot.groups, groups):
        raise ValueError(f"move_behind: robot must hold group_matrix(6) (Fig. 2d, n=6), got {robot.groups!r}")
    groups, u_max, turning_radius = _robot_args(
        groups if robot is None else robot, u_max, turning_radius, "move_behind"
    )
    return solve_min_effort(
        FIG2D_STARTS,
        np.zeros(6),
        FIG2D_GOALS,
        groups,
        n_steps=n_steps,
        u_max=u_max,
        turning_radius=turning_radius,
        seed=seed,
        **options,
    )
