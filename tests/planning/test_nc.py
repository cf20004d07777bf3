"""Tests of the minimum-effort NC solver (stressbot_gym/planning/nc.py, paper eq. 8)."""

from __future__ import annotations

import dataclasses
import importlib.util
from types import SimpleNamespace

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stressbot_gym.planning._nc_core import SwarmModel
from stressbot_gym.planning.nc import NCResult, default_n_steps, random_sequence, solve_min_effort
from stressbot_gym.sim.dynamics import as_radii, rollout
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.verification.replay import replay

PAPER_STARTS = np.array([[0.0, float(j)] for j in range(6)])
PAPER_GOALS = np.array([[7, 4], [7, 17], [7, 13], [7, 12], [7, 7], [7, 15]], dtype=float)


def random_case(rng: np.random.Generator, n: int = 5, side: float = 20.0):
    """Starts, headings, goals in [0, side]^2 (overlaps do not matter to NC)."""
    return rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2))


def assert_replays(res: NCResult, starts, headings, goals, groups, u_max, r) -> None:
    """A successful plan, replayed by the environment's own dynamics, lands on the goals."""
    assert res.success, res.message
    assert res.u.shape == res.sequence.shape
    assert np.all(res.u >= 0.0) and np.all(res.u <= u_max)
    P, H = rollout(starts, headings, groups, res.sequence, res.u, r)
    err = np.max(np.abs(P[-1] - goals))
    assert err <= res.tol
    assert err == pytest.approx(res.violation, abs=1e-12)
    np.testing.assert_array_equal(P, res.positions)
    np.testing.assert_array_equal(H, res.headings)
    sizes = groups.sum(axis=1)
    assert res.travel == pytest.approx(float(sizes[res.sequence] @ res.u))
    _assert_independent_replay(res, starts, headings, goals, groups, u_max, r)


def _assert_independent_replay(res: NCResult, starts, headings, goals, groups, u_max, r) -> None:
    """The plan, re-simulated by the independent checker (:mod:`stressbot_gym.verification.replay`,
    which shares no code with the solver's ``rollout``), lands on the goals too.

    NC plans ignore collisions, so only the checker's trajectory is used: the swarm is moved into an
    arena that holds every position of the plan (the dynamics are translation invariant) and its
    footprints are tiny, so that the overlaps it may report do not matter here.
    """
    lo = res.positions.reshape(-1, 2).min(axis=0) - 1.0
    hi = res.positions.reshape(-1, 2).max(axis=0) + 1.0
    scenario = SimpleNamespace(
        groups=groups, turning_radius=r, arena_size=tuple(hi - lo), robot_radius=1e-6,
        obstacles=(), polygons=(), goal_tolerance=res.tol, u_max=u_max,
    )  # fmt: skip
    actions = list(zip(res.sequence.tolist(), res.u.tolist(), strict=True))
    rep = replay(
        scenario, np.asarray(starts) - lo, headings, np.asarray(goals) - lo, actions, max_substep=0.5
    )
    final = rep.positions[-1] + lo
    assert np.max(np.abs(final - goals)) <= res.tol + 1e-9
    np.testing.assert_allclose(rep.positions + lo, res.positions, rtol=0, atol=1e-9)


# ---------------------------------------------------------------------------------- Jacobians
def _central_difference(f, x: np.ndarray, eps: float) -> np.ndarray:
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = eps
        cols.append((f(x + e) - f(x - e)) / (2 * eps))
    return np.stack(cols, axis=1)


@settings(max_examples=15, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n=st.sampled_from([2, 5, 6, 14]),
    r=st.sampled_from([0.05, 0.3, 1.0, "per-robot"]),
)
def test_true_jacobian_matches_finite_differences(seed: int, n: int, r) -> None:
    rng = np.random.default_rng(seed)
    groups = group_matrix(n)
    k = 2 * n + 3
    radii = rng.uniform(0.2, 1.5, n) if r == "per-robot" else as_radii(r, n)
    s, h, g = random_case(rng, n)
    model = SwarmModel(s, h, g, groups, random_sequence(groups.shape[0], k, rng), 3.5, radii)
    u = rng.uniform(0, 3.5, k)
    J = model.jacobian(u)
    # Headings move by u/r, so the step must resolve radians: eps * max(1/r) ~ 1e-6 rad.
    eps = 1e-6 * float(np.min(radii))
    Jfd = _central_difference(lambda x: model.residual(x).copy(), u, eps)
    scale = np.max(np.abs(J))
    np.testing.assert_allclose(J, Jfd, atol=1e-6 * scale, rtol=0)


@settings(max_examples=10, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), r=st.sampled_from([0.05, 0.2]))
def test_relaxed_jacobian_matches_finite_differences(seed: int, r: float) -> None:
    rng = np.random.default_rng(seed)
    n = 5
    groups = group_matrix(n)
    k = 14
    s, h, g = random_case(rng, n)
    model = SwarmModel(s, h, g, groups, random_sequence(3, k, rng), 3.5, as_radii(r, n))
    x = np.concatenate((rng.uniform(0, 2 * np.pi, k), rng.uniform(0, 3, k)))
    J = model.relaxed_jacobian(x)
    Jfd = _central_difference(lambda y: model.relaxed_residual(y).copy(), x, 1e-6)
    np.testing.assert_allclose(J, Jfd, atol=1e-6 * np.max(np.abs(J)), rtol=0)


def test_model_residual_agrees_with_rollout() -> None:
    rng = np.random.default_rng(3)
    n, k = 6, 40
    groups = group_matrix(n)
    s, h, g = random_case(rng, n)
    seq = random_sequence(3, k, rng)
    u = rng.uniform(0, 3.5, k)
    model = SwarmModel(s, h, g, groups, seq, 3.5, as_radii(0.05, n))
    P, _ = rollout(s, h, groups, seq, u, 0.05)
    np.testing.assert_allclose(model.residual(u).reshape(n, 2), P[-1] - g, atol=1e-10)


def test_lattice_move_is_exact_and_linear() -> None:
    """One extra whole turn 2*pi*r at step k moves exactly the members of step k by 2*pi*r e(theta)."""
    rng = np.random.default_rng(4)
    n, k, r = 5, 20, 0.05
    groups = group_matrix(n)
    s, h, g = random_case(rng, n)
    model = SwarmModel(s, h, g, groups, random_sequence(3, k, rng), 3.5, as_radii(r, n))
    phi = rng.uniform(0, 2 * np.pi, k)
    N = rng.integers(0, 5, k).astype(float)
    G = model.lattice_columns(phi)
    base = model.residual(r * phi + 2 * np.pi * r * N).copy()
    N[7] += 1
    moved = model.residual(r * phi + 2 * np.pi * r * N).copy()
    np.testing.assert_allclose(moved - base, G[:, 7], atol=1e-9)


# ---------------------------------------------------------------------------- solving & replay
@pytest.mark.parametrize("k", [40, 60])
def test_paper_scenario_solves_and_replays(k: int) -> None:
    groups = group_matrix(6)
    res = solve_min_effort(PAPER_STARTS, np.zeros(6), PAPER_GOALS, groups, n_steps=k, seed=1)
    assert_replays(res, PAPER_STARTS, np.zeros(6), PAPER_GOALS, groups, 3.5, 0.05)
    assert res.method == "lattice"
    assert len(res.u) == k
    # The paper reports about 133.34 (k = 40) and 142.79 (k = 60) with fmincon.
    assert res.travel < 140.0


@pytest.mark.parametrize("r", [0.05, 1.0])
def test_random_five_robot_cases_replay(r: float) -> None:
    rng = np.random.default_rng(11)
    groups = group_matrix(5)
    for i in range(3):
        s, h, g = random_case(rng)
        res = solve_min_effort(s, h, g, groups, n_steps=40, turning_radius=r, seed=i)
        assert_replays(res, s, h, g, groups, 3.5, r)


def test_per_robot_radii_use_the_direct_method() -> None:
    rng = np.random.default_rng(5)
    groups = group_matrix(5)
    s, h, g = random_case(rng)
    radii = np.array([0.8, 1.0, 1.2, 0.9, 1.1])
    res = solve_min_effort(s, h, g, groups, n_steps=40, turning_radius=radii, seed=0)
    assert res.method == "direct"
    assert_replays(res, s, h, g, groups, 3.5, radii)


def test_given_sequence_is_used_and_small_u_max_respected() -> None:
    rng = np.random.default_rng(6)
    groups = group_matrix(5)
    s, h, _ = random_case(rng, side=6.0)
    g = s + rng.uniform(-2, 2, s.shape)
    seq = random_sequence(3, 40, rng)
    res = solve_min_effort(s, h, g, groups, sequence=seq, u_max=1.0, seed=0)
    np.testing.assert_array_equal(res.sequence, seq)
    assert_replays(res, s, h, g, groups, 1.0, 0.05)


def test_replanning_from_an_intermediate_state() -> None:
    """NC-CA re-plans from wherever a random walk left the swarm: arbitrary headings, partial progress."""
    groups = group_matrix(6)
    first = solve_min_effort(PAPER_STARTS, np.zeros(6), PAPER_GOALS, groups, n_steps=40, seed=2)
    mid = 17
    P, H = first.positions[mid], first.headings[mid] + 100.0  # headings need not be reduced mod 2 pi
    res = solve_min_effort(P, H, PAPER_GOALS, groups, n_steps=40, seed=3)
    assert_replays(res, P, H, PAPER_GOALS, groups, 3.5, 0.05)


def test_goals_already_reached_give_zero_input() -> None:
    groups = group_matrix(5)
    s = np.arange(10.0).reshape(5, 2)
    res = solve_min_effort(s, np.zeros(5), s.copy(), groups, n_steps=10)
    assert res.success and res.method == "trivial"
    np.testing.assert_array_equal(res.u, 0.0)
    assert res.travel == 0.0


def test_unreachable_goal_is_reported_as_failure() -> None:
    """A robot in every group never turns: a goal off its ray cannot be reached."""
    groups = np.array([[1, 1, 0], [1, 0, 1]])
    starts = np.array([[0.0, 0.0], [1.0, 0.0], [2.0, 0.0]])
    goals = np.array([[0.0, 5.0], [3.0, 3.0], [4.0, 1.0]])  # robot 0 faces +x, goal straight up
    res = solve_min_effort(starts, np.zeros(3), goals, groups, n_steps=12, seed=0, n_restarts=1)
    assert not res.success
    assert res.violation > res.tol
    assert "failed" in res.message
    assert res.u.shape == (12,)


def test_goals_out_of_range_fail_honestly() -> None:
    groups = group_matrix(5)
    rng = np.random.default_rng(7)
    s, h, g = random_case(rng)
    res = solve_min_effort(s, h, g + 500.0, groups, n_steps=10, seed=0, n_restarts=1, max_sequences=1)
    assert not res.success and res.violation > 100.0


# ---------------------------------------------------------------------------------- determinism
def test_seed_determinism_and_best_of_sequences() -> None:
    rng = np.random.default_rng(8)
    groups = group_matrix(5)
    s, h, g = random_case(rng)
    a = solve_min_effort(s, h, g, groups, n_steps=40, seed=123)
    b = solve_min_effort(s, h, g, groups, n_steps=40, seed=123)
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_array_equal(a.sequence, b.sequence)
    best3 = solve_min_effort(s, h, g, groups, n_steps=40, seed=123, n_sequences=3)
    assert best3.success and best3.n_sequences >= 3
    assert best3.travel <= a.travel + 1e-9


def test_random_sequence_has_no_immediate_repeats() -> None:
    seq = random_sequence(4, 500, np.random.default_rng(0))
    assert seq.min() >= 0 and seq.max() < 4
    assert np.all(seq[1:] != seq[:-1])
    assert set(seq.tolist()) == {0, 1, 2, 3}
    assert default_n_steps(5) == 40


def test_result_is_frozen_and_read_only() -> None:
    groups = group_matrix(5)
    s, h, g = random_case(np.random.default_rng(9))
    res = solve_min_effort(s, h, g, groups, n_steps=40, seed=0)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.success = False  # type: ignore[misc]
    with pytest.raises(ValueError):
        res.u[0] = 1.0


# ---------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"starts": np.zeros((5, 3))}, r"starts must be an \(n, 2\)"),
        ({"goals": np.zeros((4, 2))}, "4 goals for 5 robots"),
        ({"headings": np.zeros(4)}, r"headings must have shape \(5,\)"),
        ({"groups": group_matrix(6)}, r"groups must be \(n_groups, 5\)"),
        ({"groups": np.full((3, 5), 2)}, "only 0 and 1"),
        ({"starts": np.full((5, 2), np.nan)}, "starts must be finite"),
        ({"goals": np.full((5, 2), np.inf)}, "goals must be finite"),
        ({"headings": np.array([0, 0, np.nan, 0, 0])}, "headings must be finite"),
        ({"u_max": 0.0}, "u_max must be a finite number > 0"),
        ({"u_max": -1.0}, "u_max must be a finite number > 0"),
        ({"u_max": float("nan")}, "u_max must be a finite number > 0"),
        ({"turning_radius": 0.0}, "turning_radius"),
        ({"sequence": np.array([0, 1, 3] * 5)}, r"group 3 at step 2; expected 0-based groups in \[0, 3\)"),
        ({"sequence": np.array([0, -1] * 8)}, "expected 0-based groups"),
        ({"sequence": np.array([0, 1] * 4)}, "at least 2n = 10 steps"),
        ({"sequence": np.array([0.5, 1.0] * 8)}, "integer group indices"),
        ({"sequence": np.zeros((4, 4), dtype=int)}, "1-D"),
        ({"n_steps": 9}, "at least 2n = 10 steps"),
        ({"n_steps": 0}, "n_steps must be a positive integer"),
        ({"sequence": np.array([0, 1] * 8), "n_steps": 20}, "disagrees with the sequence length 16"),
        ({"tol": 0.0}, "tol must be"),
        ({"method": "magic"}, "method must be"),
        ({"solver": "fmincon"}, "solver must be one of"),
        ({"n_restarts": 0}, "n_restarts must be a positive integer"),
        ({"warm_start": np.zeros(40)}, "warm_start needs an explicit sequence"),
        ({"blas_threads": 0}, "blas_threads must be a positive integer"),
    ],
)
def test_bad_input_raises_before_solving(kwargs: dict, match: str) -> None:
    rng = np.random.default_rng(0)
    s, h, g = random_case(rng)
    args = {"starts": s, "headings": h, "goals": g, "groups": group_matrix(5)}
    for key in list(args):
        if key in kwargs:
            args[key] = kwargs.pop(key)
    with pytest.raises(ValueError, match=match):
        solve_min_effort(args["starts"], args["headings"], args["goals"], args["groups"], **kwargs)


def test_blas_thread_cap_is_restored_and_optional() -> None:
    from stressbot_gym.planning._nc_threads import _openblas_libs, blas_threads

    libs = [lib for lib in _openblas_libs() if lib.get is not None]
    before = [lib.get() for lib in libs]
    with blas_threads(1):
        pass
    assert [lib.get() for lib in libs] == before
    s = np.arange(10.0).reshape(5, 2)
    res = solve_min_effort(s, np.zeros(5), s, group_matrix(5), n_steps=40, blas_threads=None)
    assert res.success


def test_unknown_option_is_a_type_error() -> None:
    s, h, g = random_case(np.random.default_rng(0))
    with pytest.raises(TypeError, match="unknown option"):
        solve_min_effort(s, h, g, group_matrix(5), n_steps=40, max_iters=3)


def test_lattice_method_rejects_per_robot_radii() -> None:
    s, h, g = random_case(np.random.default_rng(0))
    with pytest.raises(ValueError, match="one turning radius"):
        solve_min_effort(s, h, g, group_matrix(5), turning_radius=np.linspace(0.05, 0.1, 5), method="lattice")


# ------------------------------------------------------------------------------ other solvers
@pytest.mark.parametrize("solver", ["alm", "trust-constr"])
def test_scipy_solver_choices_work(solver: str) -> None:
    groups = group_matrix(5)
    s, h, g = random_case(np.random.default_rng(12))
    res = solve_min_effort(s, h, g, groups, n_steps=40, seed=0, solver=solver, max_iter=60)
    assert_replays(res, s, h, g, groups, 3.5, 0.05)
    assert res.solver == solver


def test_ipopt_without_casadi_explains_the_optional_dependency(monkeypatch: pytest.MonkeyPatch) -> None:
    real = importlib.util.find_spec
    monkeypatch.setattr(
        importlib.util, "find_spec", lambda name, *a: None if name == "casadi" else real(name, *a)
    )
    s, h, g = random_case(np.random.default_rng(0))
    with pytest.raises(ImportError, match="optional dependency"):
        solve_min_effort(s, h, g, group_matrix(5), n_steps=40, solver="ipopt")


@pytest.mark.skipif(importlib.util.find_spec("casadi") is None, reason="casadi not installed")
def test_ipopt_solver_when_casadi_is_installed() -> None:
    groups = group_matrix(5)
    s, h, g = random_case(np.random.default_rng(13))
    for r in (0.05, 1.0):
        res = solve_min_effort(s, h, g, groups, n_steps=40, seed=0, solver="ipopt", turning_radius=r)
        assert_replays(res, s, h, g, groups, 3.5, r)


def test_a_whole_turn_of_exactly_u_max_fits_despite_round_off():
    """r = u_max / (2 pi), the RL ladder's radius: 2 pi r rounds to 3.5000000000000004 > 3.5."""
    from stressbot_gym.planning.nc import LATTICE_SLACK, whole_turn_fits

    edge = 3.5 / (2.0 * np.pi)
    assert 2.0 * np.pi * edge > 3.5  # the round-off the slack is there for
    assert whole_turn_fits(edge, 3.5) and whole_turn_fits(0.05, 3.5)
    # the slack is relative and tiny: a radius meant to lie beyond the edge stays beyond it
    assert not whole_turn_fits(edge * (1.0 + 100.0 * LATTICE_SLACK), 3.5)
    assert not whole_turn_fits(1.0, 3.5)


def test_the_ladder_radius_keeps_direct_and_takes_the_clearance_term_on_the_lattice():
    """At r = u_max / (2 pi) the lattice has no whole turn to use (w_max = 0): auto keeps the direct
    method (better there, docs/planners.md), and NC's clearance term (NC-CA's scale preset) takes the
    lattice instead of raising 'clearance needs the lattice method'; beyond the edge it still raises."""
    rng = np.random.default_rng(3)
    groups = group_matrix(5)
    s, h, g = random_case(rng)
    r = 3.5 / (2.0 * np.pi)
    plain = solve_min_effort(s, h, g, groups, n_steps=40, turning_radius=r, seed=0)
    assert plain.method == "direct"
    assert_replays(plain, s, h, g, groups, 3.5, r)
    box = (0.5, 19.5, 0.5, 19.5)
    kept = solve_min_effort(
        s, h, g, groups, n_steps=40, turning_radius=r, seed=0, clearance=1.2, clearance_box=box
    )
    assert kept.method == "lattice" and kept.solver == "alm"
    assert_replays(kept, s, h, g, groups, 3.5, r)
    # the large-swarm LP rounds (NC_SCALE_OPTIONS) have no whole turn to allocate at the edge: skipped
    lp = solve_min_effort(
        s, h, g, groups, n_steps=40, turning_radius=r, seed=0, clearance=1.2, clearance_box=box,
        lp_rounds=3, lp_insert=True,
    )  # fmt: skip
    assert lp.method == "lattice"
    assert_replays(lp, s, h, g, groups, 3.5, r)
    # just inside the edge there is room for whole turns: the lattice without any clearance
    inside = solve_min_effort(s, h, g, groups, n_steps=40, turning_radius=0.55, seed=0)
    assert inside.method == "lattice"
    with pytest.raises(ValueError, match="clearance needs the lattice method"):
        solve_min_effort(s, h, g, groups, n_steps=40, turning_radius=0.6, seed=0, clearance=1.2)
