"""NC for large swarms (issue 14): the travel bound, the large-swarm options and their numerics.

No environment here: cases are sampled directly at the paper's density.
"""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.planning._nc_core import SwarmModel
from stressbot_gym.planning.nc import SCALE_OPTIONS, group_drive_bound, random_sequence, solve_min_effort
from stressbot_gym.sim.dynamics import rollout
from stressbot_gym.sim.groups import group_matrix


def density_case(n: int, seed: int):
    """Starts, headings, goals in the square of side sqrt(80 n) (5 robots per 20 x 20)."""
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n))
    return rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2))


def relaxed_case(n: int, seed: int, goals=None):
    """A 6n-step model of a density case (goals replaced by ``goals`` when given), a relaxed point, a rng."""
    G = group_matrix(n)
    s, h, g = density_case(n, seed)
    rng = np.random.default_rng(seed + 1)
    k = 6 * n
    seq = random_sequence(G.shape[0], k, rng)
    x = np.concatenate((rng.uniform(0, 2 * np.pi, k), rng.uniform(0, 3, k)))
    model = SwarmModel(s, h, g if goals is None else goals, G, seq, 3.5, np.full(n, 0.05))
    return model, x, rng


def test_adjoint_product_equals_the_jacobian_transpose():
    n = 14
    model, x, rng = relaxed_case(n, 0)
    v = rng.normal(size=2 * n)
    F, J = model.relaxed_residual_jacobian(x)
    F2, vjp = model.relaxed_residual_vjp(x)
    np.testing.assert_array_equal(F, F2)
    np.testing.assert_allclose(vjp(v), J.T @ v, rtol=1e-12, atol=1e-12 * np.abs(J).max())


@pytest.mark.parametrize("n", [5, 14])
def test_every_plan_respects_the_group_drive_bound(n):
    G = group_matrix(n)
    s, h, g = density_case(n, n)
    d = np.hypot(*(g - s).T)
    bound, D = group_drive_bound(G, d)
    # The bound's group drives give every robot at least its straight-line distance.
    assert np.all(G.T @ D >= d - 1e-7) and np.all(D >= -1e-12)
    assert bound >= d.sum() - 1e-9
    for options in ({}, SCALE_OPTIONS):
        res = solve_min_effort(s, h, g, G, seed=0, **options)
        assert res.success
        # Each robot's path length is the summed drive of its groups: never below its distance.
        drive = np.zeros(n)
        for grp, u in zip(res.sequence, res.u, strict=True):
            drive += G[grp] * u
        assert np.all(drive >= d - 1e-6)
        assert res.travel >= bound - 1e-6


def test_one_group_per_robot_bound_is_the_straight_line():
    # With an identity allocation each robot is its own group: the bound is the straight-line sum.
    d = np.array([1.0, 2.0, 3.5])
    bound, D = group_drive_bound(np.eye(3, dtype=np.int64), d)
    assert bound == pytest.approx(d.sum()) and D == pytest.approx(d)


def test_scale_options_solve_a_30_robot_case_exactly():
    n = 30
    G = group_matrix(n)
    s, h, g = density_case(n, 3)
    res = solve_min_effort(s, h, g, G, seed=0, **SCALE_OPTIONS)
    assert res.success and len(res.u) == SCALE_OPTIONS["steps_per_robot"] * n
    P, _ = rollout(s, h, G, res.sequence, res.u, 0.05)
    assert np.max(np.abs(P[-1] - g)) <= res.tol


def test_group_lp_start_and_steps_per_robot():
    n = 5
    G = group_matrix(n)
    s, h, g = density_case(n, 2)
    res = solve_min_effort(s, h, g, G, seed=0, init="group-lp", init_turn=1.0, steps_per_robot=6)
    assert res.success and len(res.u) == 30
    again = solve_min_effort(s, h, g, G, seed=0, init="group-lp", init_turn=1.0, steps_per_robot=6)
    np.testing.assert_array_equal(res.u, again.u)  # seeded: reproducible


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"init": "lp"}, "init must be"),
        ({"init_turn": 0.0}, "init_turn"),
        ({"init_turn": 7.0}, "init_turn"),
        ({"steps_per_robot": 1}, "steps_per_robot"),
        ({"steps_per_robot": 2.5}, "steps_per_robot"),
        ({"lp_rounds": -1}, "lp_rounds"),
    ],
)
def test_bad_scale_options_raise(options, match):
    s, h, g = density_case(5, 0)
    with pytest.raises(ValueError, match=match):
        solve_min_effort(s, h, g, group_matrix(5), **options)


def test_whole_turn_lp_keeps_the_goals_and_never_adds_travel():
    from stressbot_gym.planning.nc import _whole_turn_lp

    n = 14
    probe, x, _ = relaxed_case(n, 5)
    # Goals where the relaxed model ends from x, so that x itself is feasible.
    goals = probe.goals + probe.relaxed_residual(x).reshape(n, 2)
    model, _, _ = relaxed_case(n, 5, goals=goals)
    k = model.k
    assert np.abs(model.relaxed_residual(x)).max() < 1e-9
    y = _whole_turn_lp(model, x)
    np.testing.assert_array_equal(y[:k], x[:k])  # the headings are kept
    assert np.abs(model.relaxed_residual(y)).max() < 1e-7
    cost = model.relaxed_cost()
    assert cost @ y <= cost @ x + 1e-9
    assert np.all(y[k:] >= 0) and np.all(y[k:] <= model.w_max + 1e-12)
