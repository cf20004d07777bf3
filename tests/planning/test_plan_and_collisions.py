"""The planning helpers shared by the NC planners: one NC call, re-rolled plans, the swept checker."""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np

from stressbot_gym.planning import NCPlan, SweepChecker, at_goals, call_nc, solve_min_effort, state_matches
from stressbot_gym.scenarios import OBSTACLES_A, ScenarioConfig, build_scenario
from stressbot_gym.sim import dynamics
from stressbot_gym.sim.robot import RobotModel


def test_call_nc_passes_the_robot_model_and_clips() -> None:
    seen: dict[str, Any] = {}

    def solver(P: Any, H: Any, G: Any, groups: Any, **kw: Any) -> Any:
        seen.update(kw, groups=groups, P=P)
        return SimpleNamespace(sequence=[0, 1, 2], u=[-1.0, 1.0, 9.0])

    robot = RobotModel.uniform(np.array([[0, 1, 1], [1, 0, 1], [1, 1, 0]]), 0.05, u_max=3.5)
    P = np.zeros((3, 2))
    _, seq, u = call_nc(
        solver, robot, P, np.zeros(3), np.ones((3, 2)), n_steps=7, seed=11, options={"tol": 1e-3}
    )
    assert seen["turning_radius"] == 0.05 and isinstance(seen["turning_radius"], float)
    assert (seen["u_max"], seen["n_steps"], seen["seed"], seen["tol"]) == (3.5, 7, 11, 1e-3)
    assert seen["P"] is not P  # the solver gets copies
    assert seq.dtype == np.int64 and u.tolist() == [0.0, 1.0, 3.5]


def test_plan_is_rerolled_with_the_exact_dynamics() -> None:
    sc = build_scenario(ScenarioConfig.from_kwargs(n_robots=5, n_groups=3, arena_size=(20.0, 20.0)))
    rng = np.random.default_rng(3)
    P, H = rng.uniform(2, 18, (5, 2)), rng.uniform(0, 6, 5)
    G = P + rng.uniform(-3, 3, (5, 2))
    res = solve_min_effort(P, H, G, sc.groups, n_steps=40, seed=0)
    plan = NCPlan.build(sc.robot, P, H, G, res.sequence, res.u, goal_tolerance=0.1, solve_time=0.0)
    Pk, Hk = dynamics.rollout(P, H, sc.groups, res.sequence, res.u, sc.turning_radius)
    assert np.array_equal(plan.positions, Pk) and np.array_equal(plan.headings, Hk)
    assert plan.reaches_goals == at_goals(Pk[-1], G, 0.1) == res.success
    assert plan.travel == dynamics.travel(sc.groups, res.sequence, res.u)
    assert plan.on_plan(P, H + 2 * np.pi, 1e-9)  # headings compare modulo 2 pi
    assert not plan.on_plan(P + 1e-3, H, 1e-6)
    plan.index = plan.remaining
    assert not plan.on_plan(Pk[-1], Hk[-1], 1.0)  # nothing left to follow
    assert state_matches(P, H, P, H - 2 * np.pi, 1e-12)


def test_sweep_checker_reads_the_robot_model_or_a_plain_scenario() -> None:
    sc = build_scenario(ScenarioConfig.from_kwargs(**OBSTACLES_A))
    plain = SimpleNamespace(
        **{k: getattr(sc, k) for k in ("arena_size", "robot_radius", "obstacles", "polygons")},
        groups=sc.groups,
        turning_radius=sc.turning_radius,
        u_max=sc.u_max,
    )
    a, b = SweepChecker(sc, 0.01), SweepChecker(plain, 0.01)
    assert a.robot is sc.robot
    rng = np.random.default_rng(0)
    P, H = sc.sample(rng)[:2]
    seq, u = rng.integers(0, 3, 30), rng.uniform(0, 3.5, 30)
    Pk, Hk = sc.robot.rollout(P, H, seq, u)
    first = next((j for j in range(30) if not a.is_free(Pk[j], Hk[j], int(seq[j]), float(u[j]))), None)
    assert a.first_collision(Pk, Hk, seq, u) == b.first_collision(Pk, Hk, seq, u) == first
    for g in range(3):
        assert a.free_length(P, H, g, 3.5) == b.free_length(P, H, g, 3.5)
