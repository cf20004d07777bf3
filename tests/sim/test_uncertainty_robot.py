"""The uncertainty models take a RobotModel in place of loose groups / radii, with identical draws."""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.sim.robot import RobotModel
from stressbot_gym.sim.uncertainty import Actuation, rollout

G = group_matrix(5)
NOISY = Actuation(pfsm_error_rate=0.2, drive_noise=0.1, turn_noise=0.1, turning_radius_spread=0.1)


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_actuation_equal_with_robot_and_loose(control: str) -> None:
    act = Actuation(**{**NOISY.__dict__, "control": control})
    robot = RobotModel.uniform(G, 0.05, actuation=act)
    r1 = act.sample_radii(np.random.default_rng(3), robot)
    r2 = act.sample_radii(np.random.default_rng(3), 0.05, 5)
    np.testing.assert_array_equal(r1, r2)
    rng1, rng2 = np.random.default_rng(7), np.random.default_rng(7)
    for g in (0, 1, 2, 0):
        a = act(rng1, robot.members[g], 0.3, r1, group=g, robot=robot)
        b = act(rng2, G[g].astype(bool), 0.3, r2, group=g, groups=G)
        for name in ("drive", "dtheta", "misfire"):
            np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    # without turning_radius the robot's nominal radii are used
    a = act(np.random.default_rng(1), robot.members[1], 0.3, group=1, robot=robot)
    b = act(np.random.default_rng(1), robot.members[1], 0.3, 0.05, group=1, groups=G)
    np.testing.assert_array_equal(a.drive, b.drive)
    np.testing.assert_array_equal(a.dtheta, b.dtheta)


def test_rollout_equal_with_robot_and_loose() -> None:
    robot = RobotModel.uniform(G, 0.05, actuation=NOISY)
    seq, u = np.array([0, 1, 2, 1, 0]), np.array([0.3, 0.1, 0.2, 0.4, 0.05])
    P0, H0 = np.random.default_rng(0).random((5, 2)), np.zeros(5)
    a = rollout(P0, H0, robot, seq, u, rng=np.random.default_rng(5))
    b = rollout(P0, H0, G, seq, u, 0.05, NOISY, np.random.default_rng(5))
    for name in ("positions", "headings", "misfire"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name))
    r_true = np.linspace(0.04, 0.06, 5)  # a true radius beside the robot overrides the nominal one
    a = rollout(P0, H0, robot, seq, u, r_true, rng=np.random.default_rng(5))
    b = rollout(P0, H0, G, seq, u, r_true, NOISY, np.random.default_rng(5))
    np.testing.assert_array_equal(a.positions, b.positions)


def test_conflicts_and_missing_values_raise() -> None:
    robot = RobotModel.uniform(G, 0.05, actuation=NOISY)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="n_robots"):
        NOISY.sample_radii(rng, robot, 4)
    with pytest.raises(ValueError, match="n_robots"):
        NOISY.sample_radii(rng, 0.05)
    with pytest.raises(ValueError, match=r"disagrees with robot\.groups"):
        NOISY(rng, robot.members[0], 0.1, group=0, groups=group_matrix(5)[::-1], robot=robot)
    with pytest.raises(ValueError, match="turning_radius"):
        NOISY(rng, robot.members[0], 0.1)
    with pytest.raises(ValueError, match=r"disagrees with robot\.actuation"):
        rollout(np.zeros((5, 2)), np.zeros(5), robot, [0], [0.1], None, Actuation(), rng)
    with pytest.raises(ValueError, match="rng"):
        rollout(np.zeros((5, 2)), np.zeros(5), robot, [0], [0.1])
