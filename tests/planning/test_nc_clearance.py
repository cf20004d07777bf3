"""NC's clearance term (issue 14): the kernels against references, and plans that cross fewer paths.

No environment here: cases are sampled directly at the paper's density.
"""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.planning._nc_core import Clearance, SwarmModel
from stressbot_gym.planning._nc_kernels import path_vjp, relaxed_forward, relaxed_vjp
from stressbot_gym.planning.nc import random_sequence, solve_min_effort
from stressbot_gym.sim.groups import group_matrix


def _model(n: int, seed: int, clearance: Clearance | None, k_per_robot: int = 5):
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n)) / 3.0  # dense, so that many pairs come close
    G = group_matrix(n)
    s, h, g = rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2))
    k = k_per_robot * n
    model = SwarmModel(s, h, g, G, random_sequence(G.shape[0], k, rng), 3.5, np.full(n, 0.05), clearance)
    x = np.concatenate((rng.uniform(0, 2 * np.pi, k), rng.uniform(0, 1.5, k)))
    return model, x, side


def _reference_penalty(model: SwarmModel, x: np.ndarray, c: Clearance) -> float:
    """The clearance term by brute force: every pair, every sample, no pruning."""
    k, n = model.k, model.n
    F = np.empty(2 * n)
    C, S, cx, cy = (np.empty((k, n)) for _ in range(4))
    args = (model.A, model.headings, model.starts, model.goals, model.r, model.lattice, C, S, cx, cy, F)
    relaxed_forward(x[:k], x[k:], *args)
    after = model.starts[None] + np.stack((cx, cy), axis=-1)
    before = np.concatenate((model.starts[None], after[:-1]))
    total = 0.0
    for s in range(k):
        mem = model.A[s] != 0
        for t in np.arange(1, c.samples + 1) / c.samples:
            P = np.where(mem[:, None], before[s] + t * (after[s] - before[s]), after[s])
            d = np.linalg.norm(P[:, None] - P[None], axis=-1)
            either = mem[:, None] | mem[None]
            iu = np.triu_indices(n, 1)
            gap = np.maximum(c.distance - d[iu], 0.0) * either[iu]
            total += float(gap @ gap)
            Q = P[mem]
            if c.box is not None:
                # A robot that starts or ends outside the box may stay as far out as it is there.
                ends = np.stack((model.starts, model.goals))[:, mem]
                lo = np.minimum(ends.min(axis=0), [c.box[0], c.box[2]])
                hi = np.maximum(ends.max(axis=0), [c.box[1], c.box[3]])
                out = np.minimum(Q - lo, 0.0) + np.maximum(Q - hi, 0.0)
                total += float((out**2).sum())
            for cxy in c.circles:
                e = np.linalg.norm(Q - np.array(cxy[:2]), axis=1)
                total += float((np.maximum(cxy[2] - e, 0.0) ** 2).sum())
    return c.weight * total


@pytest.mark.parametrize("samples", [1, 3])
def test_clearance_term_equals_the_brute_force_sum(samples):
    c = Clearance(1.2, 7.0, samples, (0.6, 5.0, 0.6, 5.0), ((3.0, 3.0, 1.5), (1.0, 4.0, 0.9)))
    model, x, _ = _model(12, 0, c)
    value, _ = model.clearance_penalty(x)
    ref = _reference_penalty(model, x, c)
    assert ref > 0.0  # the case is dense enough to test something
    assert value == pytest.approx(ref, rel=1e-12)


def test_clearance_gradient_matches_finite_differences():
    c = Clearance(1.5, 1.0, 4, (0.5, 6.0, 0.5, 6.0), ((2.0, 2.0, 1.0),))
    model, x, _ = _model(6, 3, c, k_per_robot=5)
    value, grad = model.clearance_penalty(x)
    assert value > 0.0
    eps = 1e-6
    num = np.empty_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        num[i] = (model.clearance_penalty(x + e)[0] - model.clearance_penalty(x - e)[0]) / (2 * eps)
    np.testing.assert_allclose(grad, num, rtol=0, atol=1e-5 * np.abs(grad).max())


def test_path_product_with_final_positions_only_is_the_residual_product():
    model, x, _ = _model(14, 1, None)
    k, n = model.k, model.n
    rng = np.random.default_rng(9)
    v = rng.normal(size=2 * n)
    F = np.empty(2 * n)
    C, S, cx, cy = (np.empty((k, n)) for _ in range(4))
    relaxed_forward(x[:k], x[k:], model.A, model.headings, model.starts, model.goals, model.r,
                    model.lattice, C, S, cx, cy, F)  # fmt: skip
    gx, gy = np.zeros((k, n)), np.zeros((k, n))
    gx[-1], gy[-1] = v[0::2], v[1::2]
    a, b = np.empty(2 * k), np.empty(2 * k)
    path_vjp(gx, gy, model.A, C, S, cx, cy, model.r, model.lattice, a)
    relaxed_vjp(v, model.A, model.r, model.lattice, C, S, cx, cy, b)
    np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * np.abs(b).max())


def test_no_clearance_means_no_term():
    model, x, _ = _model(5, 0, None)
    value, grad = model.clearance_penalty(x)
    assert value == 0.0 and not grad.any()


def _density_case(n: int, seed: int):
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n))
    return rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2)), side


def _overlaps(positions: np.ndarray, R: float) -> int:
    """(step, pair) counts of footprints overlapping at the ends of a plan's steps."""
    d = np.linalg.norm(positions[:, :, None] - positions[:, None], axis=-1)
    iu = np.triu_indices(positions.shape[1], 1)
    return int((d[:, iu[0], iu[1]] < 2 * R).sum())


@pytest.mark.slow
def test_clearance_plans_reach_the_goals_and_cross_fewer_paths():
    n, R = 14, 0.3
    G = group_matrix(n)
    base = {"adjoint": True, "max_iter": 200, "steps_per_robot": 6}
    without, with_ = [], []
    for seed in range(3):
        s, h, g, side = _density_case(n, seed)
        box = (R + 0.3, side - R - 0.3, R + 0.3, side - R - 0.3)
        clear = {"clearance": 2 * R + 0.6, "clearance_weight": 100.0, "clearance_box": box}
        plain = solve_min_effort(s, h, g, G, seed=seed, **base)
        kept = solve_min_effort(s, h, g, G, seed=seed, **base, **clear)
        assert plain.success and kept.success  # the term never costs the goals
        assert kept.solver == "alm"
        without.append(_overlaps(plain.positions, R))
        with_.append(_overlaps(kept.positions, R))
    assert sum(with_) * 3 <= sum(without), (with_, without)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"clearance": -1.0}, "clearance must be"),
        ({"clearance": float("nan")}, "clearance must be"),
        ({"clearance_weight": -1.0}, "clearance_weight"),
        ({"clearance_samples": 0}, "clearance_samples"),
        ({"clearance_samples": 1.5}, "clearance_samples"),
        ({"clearance_box": (0.0, 1.0, 0.0)}, "clearance_box"),
        ({"clearance_box": (2.0, 1.0, 0.0, 1.0)}, "clearance_box"),
        ({"clearance_circles": ((1.0, 2.0),)}, "clearance_circles"),
        ({"clearance_circles": ((1.0, 2.0, -1.0),)}, "clearance_circles"),
        ({"clearance": 1.0, "solver": "slsqp"}, "needs solver 'alm'"),
    ],
)
def test_bad_clearance_options_raise(options, match):
    s, h, g, _ = _density_case(5, 0)
    with pytest.raises(ValueError, match=match):
        solve_min_effort(s, h, g, group_matrix(5), **options)


def test_clearance_needs_the_lattice_method():
    s, h, g, _ = _density_case(5, 0)
    with pytest.raises(ValueError, match="lattice method"):
        solve_min_effort(s, h, g, group_matrix(5), turning_radius=1.0, clearance=1.0)
