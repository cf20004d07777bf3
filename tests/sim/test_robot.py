"""The robot model value and the paper's constants."""

from __future__ import annotations

import inspect

import numpy as np
import pytest

from stressbot_gym import group_matrix
from stressbot_gym.planning.nc import solve_min_effort
from stressbot_gym.scenarios import PAPER6, RANDOM5, ScenarioConfig, build_scenario
from stressbot_gym.sim import dynamics
from stressbot_gym.sim.constants import FOOTPRINT_RADIUS, TURNING_RADIUS, U_MAX
from stressbot_gym.sim.robot import RobotModel


def test_paper_constants_are_the_defaults_everywhere() -> None:
    assert (U_MAX, TURNING_RADIUS, FOOTPRINT_RADIUS) == (3.5, 0.05, 0.3)
    cfg = ScenarioConfig()
    assert (cfg.u_max, cfg.turning_radius, cfg.robot_radius) == (U_MAX, TURNING_RADIUS, FOOTPRINT_RADIUS)
    params = inspect.signature(solve_min_effort).parameters
    assert params["u_max"].default == U_MAX and params["turning_radius"].default == TURNING_RADIUS
    for named in (PAPER6, RANDOM5):
        assert named["u_max"] == U_MAX and named["turning_radius"] == TURNING_RADIUS
    model = RobotModel.uniform(group_matrix(5))
    assert model.u_max == U_MAX and model.footprint_radius == FOOTPRINT_RADIUS
    np.testing.assert_array_equal(model.turning_radius, np.full(5, TURNING_RADIUS))


def test_robot_model_is_read_only_and_validated() -> None:
    groups = group_matrix(6)
    model = RobotModel(groups, np.full(6, 0.05))
    assert (model.n_robots, model.n_groups) == (6, 3)
    for arr in (model.groups, model.turning_radius, model.members):
        assert not arr.flags.writeable
    groups[0, 0] = 1 - groups[0, 0]  # the model holds its own copy
    assert model.groups[0, 0] != groups[0, 0]
    with pytest.raises(ValueError, match="turning_radius"):
        RobotModel(group_matrix(3), np.array([0.05, -1.0, 0.05]))
    with pytest.raises(ValueError, match="u_max"):
        RobotModel(group_matrix(3), np.full(3, 0.05), u_max=0.0)
    with pytest.raises(ValueError):
        RobotModel(group_matrix(3), np.full(4, 0.05))


def test_uniform_radius_and_solver_radius() -> None:
    uniform = RobotModel.uniform(group_matrix(4), 0.5)
    assert uniform.uniform_radius == 0.5 and uniform.solver_radius == 0.5
    mixed = RobotModel(group_matrix(4), np.array([0.5, 0.5, 1.0, 0.5]))
    assert mixed.uniform_radius is None
    r = mixed.solver_radius
    np.testing.assert_array_equal(r, mixed.turning_radius)
    r[0] = 9.0  # a copy: the solver may not write into the model
    assert mixed.turning_radius[0] == 0.5


def test_robot_dynamics_are_the_simulators_bit_for_bit() -> None:
    rng = np.random.default_rng(0)
    model = RobotModel(group_matrix(5), rng.uniform(0.05, 1.0, 5))
    P, H = rng.uniform(0, 20, (5, 2)), rng.uniform(0, 6, 5)
    seq, u = rng.integers(0, 3, 12), rng.uniform(0, 3.5, 12)
    P1, H1 = model.step(P, H, 2, 1.25)
    Q1, K1 = dynamics.step(P, H, model.groups[2] != 0, 1.25, model.turning_radius)
    assert np.array_equal(P1, Q1) and np.array_equal(H1, K1)
    Pk, Hk = model.rollout(P, H, seq, u)
    Qk, Kk = dynamics.rollout(P, H, model.groups, seq, u, model.turning_radius)
    assert np.array_equal(Pk, Qk) and np.array_equal(Hk, Kk)
    assert model.travel(seq, u) == dynamics.travel(model.groups, seq, u)
    drive, _ = dynamics.actuation(model.groups[1] != 0, 2.0, model.turning_radius)
    assert np.array_equal(model.displacements(H, 1, 2.0), dynamics.displacements(H, drive))


def test_scenario_builds_its_robot_model() -> None:
    sc = build_scenario(
        ScenarioConfig.from_kwargs(n_robots=4, turning_radius=[0.1, 0.2, 0.3, 0.4], u_max=2.0)
    )
    robot = sc.robot
    assert robot is sc.robot  # built once
    np.testing.assert_array_equal(robot.groups, sc.groups)
    np.testing.assert_array_equal(robot.turning_radius, sc.turning_radius)
    assert robot.u_max == sc.u_max and robot.footprint_radius == sc.robot_radius
    assert robot.actuation == sc.actuation
