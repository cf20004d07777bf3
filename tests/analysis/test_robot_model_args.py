"""The analysis takes a RobotModel in place of loose groups, radii and u_max, with identical results."""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym import analysis
from stressbot_gym.analysis.controllability import move_behind, repeat_primitive, solve_primitive
from stressbot_gym.analysis.lie import accessibility_rank, bracket, bracket_vectors, table_iv, vector_field
from stressbot_gym.sim.constants import TURNING_RADIUS, U_MAX
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.sim.robot import RobotModel

G5 = group_matrix(5)
RADII = np.array([0.05, 0.07, 0.04, 0.06, 0.05])
HEADINGS = np.array([0.1, 1.3, 2.9, 4.0, 5.5])


def _same_field(a, b) -> None:
    for name in ("kind", "phase", "coeff"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    assert a.label == b.label


@pytest.mark.parametrize("radius", [0.05, RADII], ids=["uniform", "per-robot"])
def test_lie_functions_equal_with_robot_and_loose(radius: float | np.ndarray) -> None:
    robot = RobotModel.uniform(G5, radius)
    _same_field(vector_field(robot, 1), vector_field(G5, 1, radius))
    word = (0, (2, (0, 1)))
    _same_field(bracket(robot, word), bracket(G5, word, radius))
    for family in ("complete", "paper"):
        np.testing.assert_array_equal(
            bracket_vectors(robot, HEADINGS, family=family),
            bracket_vectors(G5, HEADINGS, radius, family=family),
        )
    assert accessibility_rank(robot, HEADINGS) == accessibility_rank(G5, HEADINGS, radius) == 10
    # the public re-export takes the robot too, and the loose form of docs/planners.md is unchanged
    assert analysis.accessibility_rank(robot, HEADINGS) == analysis.accessibility_rank(G5, HEADINGS, radius)
    # an agreeing loose value beside the robot is accepted
    assert accessibility_rank(robot, HEADINGS, radius) == 10


def test_lie_loose_default_radius_is_still_one() -> None:
    _same_field(vector_field(G5, 0), vector_field(G5, 0, 1.0))
    np.testing.assert_array_equal(bracket_vectors(G5, HEADINGS), bracket_vectors(G5, HEADINGS, 1.0))
    assert table_iv() == table_iv(1.0)


def test_table_iv_with_robot() -> None:
    assert table_iv(robot=RobotModel.uniform(group_matrix(6), 2.0)) == table_iv(2.0)
    with pytest.raises(ValueError, match=r"group_matrix\(6\)"):
        table_iv(robot=RobotModel.uniform(G5, 2.0))
    with pytest.raises(ValueError, match="turning_radius"):
        table_iv(3.0, robot=RobotModel.uniform(group_matrix(6), 2.0))


def test_lie_conflict_raises() -> None:
    robot = RobotModel.uniform(G5, 0.05)
    for call in (
        lambda: vector_field(robot, 0, 0.07),
        lambda: bracket(robot, (0, 1), RADII),
        lambda: bracket_vectors(robot, HEADINGS, 1.0),
        lambda: accessibility_rank(robot, HEADINGS, 1.0),
    ):
        with pytest.raises(ValueError, match=r"disagrees with robot\.turning_radius"):
            call()


def test_controllability_equal_with_robot_and_loose() -> None:
    G = group_matrix(4)
    starts = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0], [1.0, 1.0]])
    robot = RobotModel.uniform(G)  # the paper's u_max and radius: the loose defaults
    a = solve_primitive(starts, np.zeros(4), robot, mover=2, displacement=(0.5, 0.2), seed=0)
    b = solve_primitive(starts, np.zeros(4), G, mover=2, displacement=(0.5, 0.2), seed=0)
    assert a.success and b.success
    np.testing.assert_array_equal(a.sequence, b.sequence)
    np.testing.assert_array_equal(a.u, b.u)
    radii = RADII[:4]
    ra = repeat_primitive(starts, np.zeros(4), RobotModel.uniform(G, radii), a.sequence, a.u, 3)
    rb = repeat_primitive(starts, np.zeros(4), G, a.sequence, a.u, 3, radii)
    for x, y in zip(ra, rb, strict=True):
        np.testing.assert_array_equal(x, y)
    r6 = RobotModel.uniform(group_matrix(6), TURNING_RADIUS, u_max=U_MAX)
    ma, mb = move_behind(n_steps=40, seed=0, robot=r6), move_behind(n_steps=40, seed=0)
    np.testing.assert_array_equal(ma.u, mb.u)
    np.testing.assert_array_equal(ma.sequence, mb.sequence)


def test_controllability_conflict_raises() -> None:
    G = group_matrix(4)
    robot = RobotModel.uniform(G)
    starts = np.zeros((4, 2))
    with pytest.raises(ValueError, match=r"disagrees with robot\.u_max"):
        solve_primitive(starts, np.zeros(4), robot, mover=0, displacement=(1, 0), u_max=1.0)
    with pytest.raises(ValueError, match=r"disagrees with robot\.turning_radius"):
        repeat_primitive(starts, np.zeros(4), robot, [0], [1.0], 2, 0.2)
    with pytest.raises(ValueError, match=r"group_matrix\(6\)"):
        move_behind(robot=robot)
    with pytest.raises(ValueError, match=r"disagrees with robot\.turning_radius"):
        move_behind(robot=RobotModel.uniform(group_matrix(6)), turning_radius=0.1)
