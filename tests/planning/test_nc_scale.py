"""NC for large swarms (issue 14): the travel bound, the large-swarm options and their numerics.

No environment here: cases are sampled directly at the paper's density.
"""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.planning._nc_core import SwarmModel
from stressbot_gym.planning.nc import NC_SCALE_OPTIONS, group_drive_bound, random_sequence, solve_min_effort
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


def _long_double_residual(model: SwarmModel, x: np.ndarray) -> np.ndarray:
    """The relaxed residual summed in long double: the reference both evaluations are held to."""
    L = np.longdouble
    k = model.k
    phi, w, A = x[:k].astype(L), x[k:].astype(L), model.A.astype(L)
    H = np.empty((k, model.n), L)
    H[0] = model.headings.astype(L)
    H[1:] = np.cumsum(np.mod((1 - A[:-1]) * phi[:-1, None], L(2 * np.pi)), axis=0) + H[0]
    drive = (L(model.r) * phi + L(model.lattice) * w)[:, None] * A
    total = np.stack(((np.cos(H) * drive).sum(0), (np.sin(H) * drive).sum(0)), axis=-1)
    return (model.starts.astype(L) + total - model.goals.astype(L)).ravel()


@pytest.mark.parametrize("n", [14, 126])
def test_adjoint_product_equals_the_jacobian_transpose(n):
    model, x, rng = relaxed_case(n, 0)
    v = rng.normal(size=2 * n)
    F, J = model.relaxed_residual_jacobian(x)
    F2, vjp = model.relaxed_residual_vjp(x)
    scale = np.abs(F).max()
    # The compiled path rotates unit vectors instead of summing angles: equal to round-off, and
    # closer to the long-double reference than the numpy path (whose angles reach 10^3 rad).
    np.testing.assert_allclose(F2, F, rtol=0, atol=1e-11 * scale)
    ref = _long_double_residual(model, x)
    err, err_numpy = float(np.abs(F2 - ref).max()), float(np.abs(F - ref).max())
    assert err <= 1e-13 * scale * n and err <= max(err_numpy, 1e-14 * scale)
    np.testing.assert_allclose(vjp(v), J.T @ v, rtol=0, atol=1e-11 * np.abs(J).max() * np.abs(v).max())


def test_adjoint_product_after_a_later_evaluation_is_its_own():
    model, x, rng = relaxed_case(14, 3)
    v = rng.normal(size=28)
    _, vjp = model.relaxed_residual_vjp(x)
    expected = vjp(v)
    # The kernels share one set of buffers; a stale product must not read the newer point's.
    model.relaxed_residual_vjp(x + 0.1)
    np.testing.assert_array_equal(vjp(v), expected)
    np.testing.assert_allclose(expected, model.relaxed_jacobian(x).T @ v, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("n", [5, 14])
@pytest.mark.slow
def test_every_plan_respects_the_group_drive_bound(n):
    G = group_matrix(n)
    s, h, g = density_case(n, n)
    d = np.hypot(*(g - s).T)
    bound, D = group_drive_bound(G, d)
    # The bound's group drives give every robot at least its straight-line distance.
    assert np.all(G.T @ D >= d - 1e-7) and np.all(D >= -1e-12)
    assert bound >= d.sum() - 1e-9
    for options in ({}, NC_SCALE_OPTIONS):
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


@pytest.mark.slow
def test_scale_options_solve_a_30_robot_case_exactly():
    n = 30
    G = group_matrix(n)
    s, h, g = density_case(n, 3)
    res = solve_min_effort(s, h, g, G, seed=0, **NC_SCALE_OPTIONS)
    # lp_insert grows the sequence beyond the k = 6 n it starts from; the plan is for that sequence.
    assert res.success and len(res.sequence) == len(res.u) >= NC_SCALE_OPTIONS["steps_per_robot"] * n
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
        ({"alm_extra_rounds": -1}, "alm_extra_rounds"),
        ({"alm_extra_rounds": 1.5}, "alm_extra_rounds"),
        ({"lp_insert": 1}, "lp_insert"),
        ({"lp_insert": "yes"}, "lp_insert"),
    ],
)
def test_bad_scale_options_raise(options, match):
    s, h, g = density_case(5, 0)
    with pytest.raises(ValueError, match=match):
        solve_min_effort(s, h, g, group_matrix(5), **options)


def _feasible_case(n: int, seed: int):
    """A density case's model with goals where the relaxation ends from x, so that x is feasible."""
    probe, x, _ = relaxed_case(n, seed)
    goals = probe.goals + probe.relaxed_residual(x).reshape(n, 2)
    model, _, _ = relaxed_case(n, seed, goals=goals)
    return model, x


def _relaxed_travel(model: SwarmModel, x: np.ndarray) -> float:
    return float(model.relaxed_cost() @ x)


def test_whole_turn_lp_keeps_the_goals_and_never_adds_travel():
    from stressbot_gym.planning.nc import _whole_turn_lp

    model, x = _feasible_case(14, 5)
    k = model.k
    assert np.abs(model.relaxed_residual(x)).max() < 1e-9
    y = _whole_turn_lp(model, x)
    np.testing.assert_array_equal(y[:k], x[:k])  # the headings are kept
    assert np.abs(model.relaxed_residual(y)).max() < 1e-7
    cost = model.relaxed_cost()
    assert cost @ y <= cost @ x + 1e-9
    assert np.all(y[k:] >= 0) and np.all(y[k:] <= model.w_max + 1e-12)


@pytest.mark.slow
def test_alm_extra_rounds_keep_the_least_effort_feasible_point():
    from stressbot_gym.planning._nc_core import EffortProblem, effort_alm

    n = 14
    model, x0, _ = relaxed_case(n, 7)
    lo, hi = model.relaxed_bounds()
    p = EffortProblem(
        model.relaxed_cost(), model.relaxed_residual_jacobian, lo, hi, model.relaxed_residual_vjp
    )
    first = effort_alm(p, x0, max_iter=200, feas_tol=1e-2)
    more = effort_alm(p, x0, max_iter=200, feas_tol=1e-2, extra_rounds=4)
    # Both feasible; the later rounds start from the first feasible point, and the best is kept.
    assert np.abs(model.relaxed_residual(first)).max() <= 1e-2
    assert np.abs(model.relaxed_residual(more)).max() <= 1e-2
    assert p.cost @ more <= p.cost @ first + 1e-12
    assert np.all(more >= lo) and np.all(more <= hi)


def _is_subsequence(small: np.ndarray, big: np.ndarray) -> bool:
    it = iter(big.tolist())
    return all(any(b == a for b in it) for a in small.tolist())


def test_insertion_lp_keeps_the_goals_and_beats_the_whole_turn_lp():
    from stressbot_gym.planning.nc import _insertion_lp, _whole_turn_lp

    n = 14
    model, x = _feasible_case(n, 5)
    grown, y, lam, _ = _insertion_lp(model, x)
    # Its LP holds the whole-turn LP's columns and more: never more travel than that LP.
    assert _relaxed_travel(grown, y) <= _relaxed_travel(model, _whole_turn_lp(model, x)) + 1e-7
    assert grown.k > model.k  # at these headings other groups' drives pay off
    assert np.abs(grown.relaxed_residual(y)).max() < 1e-7
    assert _is_subsequence(model.sequence, grown.sequence)
    kk = grown.k
    phi, w = y[:kk], y[kk:]
    # Inserted steps turn nobody, so the original steps keep their headings and heading changes.
    assert np.isclose(phi.sum(), x[: model.k].sum())
    assert np.all(w >= 0) and np.all(w <= grown.w_max + 1e-9)
    assert lam.shape == (2 * n,) and np.all(np.isfinite(lam))


def test_insertion_lp_from_the_last_basis_finds_the_same_optimum():
    from stressbot_gym.planning.nc import _insertion_lp

    n = 14
    model, x = _feasible_case(n, 6)
    grown, y, _, basis = _insertion_lp(model, x)
    assert len(basis[0]) == grown.k and len(basis[1]) == 2 * n
    # The next round's headings: the same sequence with heading changes moved a little.
    rng = np.random.default_rng(0)
    y2 = y.copy()
    y2[: grown.k] = np.clip(y[: grown.k] + rng.normal(0, 0.01, grown.k), 0, 2 * np.pi)
    cold = _insertion_lp(grown, y2)
    warm = _insertion_lp(grown, y2, basis=basis)
    assert cold is not None and warm is not None
    # Both are optima of the same LP (column generation ends with no improving column either way).
    assert _relaxed_travel(warm[0], warm[1]) == pytest.approx(_relaxed_travel(cold[0], cold[1]), rel=1e-7)
    assert np.abs(warm[0].relaxed_residual(warm[1])).max() < 1e-7
    # A basis of another shape is not used (it would belong to another sequence).
    other = _insertion_lp(grown, y2, basis=(basis[0][:-1], basis[1]))
    assert other is not None
    assert _relaxed_travel(other[0], other[1]) == pytest.approx(_relaxed_travel(cold[0], cold[1]), rel=1e-7)


@pytest.mark.slow
def test_lp_insert_plans_replay_and_cost_less():
    n = 30
    G = group_matrix(n)
    s, h, g = density_case(n, 4)
    assert NC_SCALE_OPTIONS["lp_insert"]
    base = solve_min_effort(s, h, g, G, seed=0, **{**NC_SCALE_OPTIONS, "lp_insert": False})
    res = solve_min_effort(s, h, g, G, seed=0, **NC_SCALE_OPTIONS)
    assert base.success and res.success
    # The sequence grew by inserted steps and the plan's u are for that sequence.
    assert len(base.sequence) == NC_SCALE_OPTIONS["steps_per_robot"] * n
    assert len(res.sequence) == len(res.u) > len(base.sequence)
    P, _ = rollout(s, h, G, res.sequence, res.u, 0.05)
    assert np.max(np.abs(P[-1] - g)) <= res.tol
    assert np.all(res.u >= 0) and np.all(res.u <= 3.5 + 1e-12)
    assert res.travel < base.travel
    again = solve_min_effort(s, h, g, G, seed=0, **NC_SCALE_OPTIONS)
    np.testing.assert_array_equal(again.sequence, res.sequence)
    np.testing.assert_array_equal(again.u, res.u)
