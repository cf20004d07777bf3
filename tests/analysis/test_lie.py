"""Tests of the Lie-bracket analysis (Sec. III-B, Table IV, Theorem 1) and the Sec. III-C primitives."""

from __future__ import annotations

import ast
import pathlib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from stressbot_gym.analysis.controllability import (
    FIG2D_GOALS,
    FIG2D_STARTS,
    move_behind,
    primitive_sequence,
    repeat_primitive,
    solve_primitive,
)
from stressbot_gym.analysis.lie import (
    accessibility_rank,
    bracket,
    lie_bracket,
    table_iv,
    vector_field,
)
from stressbot_gym.sim.dynamics import rollout
from stressbot_gym.sim.groups import group_matrix

ANALYSIS_DIR = pathlib.Path(__file__).resolve().parents[2] / "stressbot_gym" / "analysis"


def _fd_jacobian(field, q: np.ndarray, eps: float = 1e-6) -> np.ndarray:
    cols = []
    for i in range(q.size):
        e = np.zeros_like(q)
        e[i] = eps
        cols.append((field.evaluate(q + e) - field.evaluate(q - e)) / (2 * eps))
    return np.stack(cols, axis=1)


def _generic_bracket(f, g, q: np.ndarray) -> np.ndarray:
    """[f, g] = Dg f - Df g with finite-difference Jacobians: independent of the closed form."""
    return _fd_jacobian(g, q) @ f.evaluate(q) - _fd_jacobian(f, q) @ g.evaluate(q)


# ------------------------------------------------------------------------------------ fields
def test_fields_match_tables_ii_and_iii() -> None:
    """f_i drives the members of G_i (gamma_i, Table II) and turns the others at 1/r (beta_i, Table III)."""
    G = group_matrix(6)
    r = 0.5
    th = np.linspace(0.1, 1.1, 6)
    q = np.concatenate((np.zeros(12), th))
    for i in range(3):
        v = vector_field(G, i, r).evaluate(q)
        gamma, beta = v[:12].reshape(6, 2), v[12:]
        member = G[i].astype(bool)
        np.testing.assert_allclose(gamma[member], np.stack((np.cos(th), np.sin(th)), 1)[member])
        np.testing.assert_array_equal(gamma[~member], 0.0)
        np.testing.assert_allclose(beta, np.where(member, 0.0, 1 / r))


WORDS = [(0, 1), (1, 0), (0, (0, 1)), (2, (0, (0, 1))), ((0, 1), 2), ((0, 2), (1, 2)), (1, (2, (0, (1, 2))))]


@pytest.mark.parametrize("index", range(len(WORDS)), ids=[str(w) for w in WORDS])
@pytest.mark.parametrize("r", [1.0, 0.05])
def test_closed_form_brackets_match_dg_f_minus_df_g(index: int, r: float) -> None:
    G = group_matrix(6)
    word = WORDS[index]
    rng = np.random.default_rng(index)
    q = np.concatenate((rng.uniform(-3, 3, 12), rng.uniform(0, 2 * np.pi, 6)))
    f, g = bracket(G, word[0], r), bracket(G, word[1], r)
    exact = lie_bracket(f, g).evaluate(q)
    scale = max(1.0, float(np.max(np.abs(exact))))
    np.testing.assert_allclose(exact, _generic_bracket(f, g, q), atol=1e-5 * scale)


def test_antisymmetry_and_jacobi_identity() -> None:
    G = group_matrix(14)
    q = np.concatenate((np.zeros(28), np.random.default_rng(1).uniform(0, 6, 14)))
    a, b, c = (vector_field(G, i, 0.7) for i in (0, 2, 3))
    ab = lie_bracket(a, b).evaluate(q)
    np.testing.assert_allclose(ab, -lie_bracket(b, a).evaluate(q))
    x, y = lie_bracket(a, b), lie_bracket(b, c)
    jacobi = (
        lie_bracket(a, y).evaluate(q)
        + lie_bracket(b, lie_bracket(c, a)).evaluate(q)
        + lie_bracket(c, x).evaluate(q)
    )
    np.testing.assert_allclose(jacobi, 0.0, atol=1e-12)


# ----------------------------------------------------------------------------------- Table IV
def test_table_iv_rows_1_to_3_as_printed() -> None:
    rows = dict(table_iv(turning_radius=1.0))
    assert rows["[f1, f2]"] == ["-s2, c2", "-s3, c3", "s4, -c4", "s5, -c5"]
    assert rows["(ad^2 f1, f2)"] == ["-c2, -s2", "-c3, -s3", "0", "0"]
    assert rows["(ad^3 f1, f2)"] == ["s2, -c2", "s3, -c3", "0", "0"]


def test_table_iv_rows_4_and_5_hold_with_robots_2_and_3_swapped() -> None:
    """Under Table I robot 3 (011) drives under f3, so [f3, .] vanishes on it; robot 2 (010) turns.

    The paper prints the entries under p3; the computed ones are the same expressions for robot 2.
    """
    rows = dict(table_iv(turning_radius=1.0))
    assert rows["[f3, (ad^3 f1, f2)]"] == ["c2, s2", "0", "0", "0"]  # paper: 0, c3 s3
    assert rows["(ad^2 f3, (ad^3 f1, f2))"] == ["-s2, c2", "0", "0", "0"]  # paper: 0, -s3 c3


def test_table_iv_scales_with_powers_of_one_over_r() -> None:
    rows = dict(table_iv(turning_radius=0.05))
    assert rows["[f1, f2]"][0] == "-20*s2, 20*c2"
    assert rows["(ad^3 f1, f2)"][0] == "8000*s2, -8000*c2"


# ------------------------------------------------------------------------------- Theorem 1
@settings(max_examples=12, deadline=None)
@given(
    m=st.sampled_from([3, 4, 5]),
    seed=st.integers(0, 2**31 - 1),
    r=st.sampled_from([1.0, 0.05, 2.5]),
)
def test_table_i_allocations_are_position_accessible(m: int, seed: int, r: float) -> None:
    n = 2**m - 2
    th = np.random.default_rng(seed).uniform(-10, 10, n)
    assert accessibility_rank(group_matrix(n), th, r) == 2 * n


@pytest.mark.parametrize("m", [3, 4, 5])
def test_paper_bracket_family_already_has_full_rank(m: int) -> None:
    n = 2**m - 2
    th = np.random.default_rng(m).uniform(0, 2 * np.pi, n)
    assert accessibility_rank(group_matrix(n), th, family="paper") == 2 * n


def test_partial_allocations_and_fewer_robots_are_accessible() -> None:
    th = np.random.default_rng(2).uniform(0, 6, 5)
    assert accessibility_rank(group_matrix(5), th) == 10
    assert accessibility_rank(group_matrix(4, 4), th[:4]) == 8


def test_rank_drops_for_two_robots_with_the_same_pattern() -> None:
    G = group_matrix(6)
    G[:, 1] = G[:, 2]  # robots 2 and 3 now move identically
    th = np.random.default_rng(3).uniform(0, 6, 6)
    assert accessibility_rank(G, th) == 12 - 2


def test_rank_drops_for_a_robot_in_every_group() -> None:
    G = group_matrix(6)
    G[:, 0] = 1  # robot 1 never turns: it can only move along its heading
    th = np.random.default_rng(4).uniform(0, 6, 6)
    assert accessibility_rank(G, th) == 12 - 1


def test_rank_drops_for_a_robot_in_no_group() -> None:
    G = group_matrix(6)
    G[:, 5] = 0  # robot 6 never drives
    th = np.random.default_rng(5).uniform(0, 6, 6)
    assert accessibility_rank(G, th) == 12 - 2


def test_one_group_gives_only_straight_motion() -> None:
    G = np.ones((1, 3), dtype=np.int8)
    assert accessibility_rank(G, np.zeros(3)) == 1  # all drive along the same heading


def test_rank_input_errors() -> None:
    with pytest.raises(ValueError, match="headings"):
        accessibility_rank(group_matrix(6), np.zeros(5))
    with pytest.raises(ValueError, match="family"):
        accessibility_rank(group_matrix(6), np.zeros(6), family="other")  # type: ignore[arg-type]
    with pytest.raises(ValueError, match="pair of words"):
        bracket(group_matrix(6), (0, 1, 2))  # type: ignore[arg-type]


# ------------------------------------------------------------------------- Sec. III-C, Fig. 2
@pytest.mark.parametrize("repeats", [3, 4])
def test_primitive_moves_one_robot_and_returns_the_others(repeats: int) -> None:
    """Fig. 2b/2c: 4 robots, primitive [g1, g2, g3]^p; only robot 3 ends somewhere else."""
    G = group_matrix(4)
    starts = np.array([[0.0, float(j)] for j in range(4)])
    res = solve_primitive(starts, np.zeros(4), G, mover=2, displacement=(0.5, 0.2), repeats=repeats, seed=0)
    assert res.success, res.message
    np.testing.assert_array_equal(res.sequence, primitive_sequence(3, repeats))
    P, _ = rollout(starts, np.zeros(4), G, res.sequence, res.u, 0.05)
    moved = np.linalg.norm(P[-1] - starts, axis=1)
    np.testing.assert_allclose(moved[[0, 1, 3]], 0.0, atol=1e-6)
    assert moved[2] == pytest.approx(np.hypot(0.5, 0.2), abs=1e-6)
    # Repeating it: the others come back after every repetition, and everything stays bounded.
    P_rep, _ = repeat_primitive(starts, np.zeros(4), G, res.sequence, res.u, 50)
    assert P_rep.shape == (50 * 3 * repeats + 1, 4, 2)
    assert np.all(np.isfinite(P_rep))


def test_fig2d_reaches_goals_behind_the_robots() -> None:
    res = move_behind(n_steps=40, seed=0)
    assert res.success, res.message
    P, _ = rollout(FIG2D_STARTS, np.zeros(6), group_matrix(6), res.sequence, res.u, 0.05)
    np.testing.assert_allclose(P[-1], FIG2D_GOALS, atol=1e-6)
    assert np.any(FIG2D_GOALS[:, 0] < FIG2D_STARTS[:, 0])  # a goal behind a robot facing +x


def test_primitive_input_errors() -> None:
    G = group_matrix(4)
    with pytest.raises(ValueError, match="mover"):
        solve_primitive(np.zeros((4, 2)), np.zeros(4), G, mover=4, displacement=(1, 0))
    with pytest.raises(ValueError, match="repeats"):
        primitive_sequence(3, 0)


# ------------------------------------------------------------------------------- no gymnasium
@pytest.mark.parametrize("path", sorted(ANALYSIS_DIR.glob("*.py")), ids=lambda p: p.name)
def test_analysis_modules_do_not_import_gymnasium(path: pathlib.Path) -> None:
    tree = ast.parse(path.read_text())
    names = []
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names += [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom) and node.module:
            names.append(node.module)
    assert not [n for n in names if n.split(".")[0] == "gymnasium" or n.startswith("stressbot_gym.envs")]
