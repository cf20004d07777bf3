"""Dynamics (eq. 2) against hand-computed steps; no env involved."""

import numpy as np
import pytest

from stressbot_gym import group_matrix
from stressbot_gym.sim import dynamics


def test_members_drive_others_turn_by_hand():
    groups = group_matrix(6)
    pos = np.array([[0.0, j] for j in range(6)])
    head = np.zeros(6)
    r = dynamics.as_radii(0.05, 6)
    # G1 = robots 4, 5, 6 (indices 3, 4, 5) drive 2.0 along heading 0
    p1, h1 = dynamics.step(pos, head, groups[0].astype(bool), 2.0, r)
    expected = pos.copy()
    expected[3:, 0] += 2.0
    np.testing.assert_array_equal(p1, expected)
    np.testing.assert_allclose(h1[:3], np.mod(2.0 / 0.05, 2 * np.pi))
    np.testing.assert_array_equal(h1[3:], 0.0)
    # G3 = robots 1, 3, 5; robot 1 now has heading 40 rad mod 2pi
    p2, h2 = dynamics.step(p1, h1, groups[2].astype(bool), 1.0, r)
    th = np.mod(40.0, 2 * np.pi)
    np.testing.assert_allclose(p2[0], [np.cos(th), np.sin(th)], rtol=0, atol=1e-14)
    np.testing.assert_allclose(p2[4], [2.0 + 1.0, 4.0], atol=1e-14)
    assert h2[0] == h1[0] and h2[2] == h1[2] and h2[4] == h1[4]
    np.testing.assert_allclose(h2[1], np.mod(h1[1] + 20.0, 2 * np.pi))


def test_zero_input_is_identity():
    groups = group_matrix(6)
    rng = np.random.default_rng(0)
    pos, head = rng.uniform(0, 10, (6, 2)), rng.uniform(0, 2 * np.pi, 6)
    p, h = dynamics.step(pos, head, groups[1].astype(bool), 0.0, dynamics.as_radii(0.05, 6))
    np.testing.assert_array_equal(p, pos)
    np.testing.assert_array_equal(h, head)


def test_per_robot_turning_radius():
    members = np.array([True, False, False])
    r = np.array([1.0, 0.5, 2.0])
    _, h = dynamics.step(np.zeros((3, 2)), np.zeros(3), members, 1.0, r)
    np.testing.assert_allclose(h, [0.0, 2.0, 0.5])


def test_inputs_not_modified_and_float64():
    pos, head = np.zeros((2, 2)), np.zeros(2)
    p, h = dynamics.step(pos, head, np.array([True, False]), 1.0, np.ones(2))
    assert p.dtype == np.float64 and h.dtype == np.float64
    assert (pos == 0).all() and (head == 0).all()


def test_rollout_matches_steps_and_travel():
    groups = group_matrix(6)
    rng = np.random.default_rng(1)
    seq = rng.integers(0, 3, 20)
    u = rng.uniform(0, 3.5, 20)
    pos, head = rng.uniform(0, 10, (6, 2)), rng.uniform(0, 2 * np.pi, 6)
    P, H = dynamics.rollout(pos, head, groups, seq, u, 0.05)
    assert P.shape == (21, 6, 2) and H.shape == (21, 6)
    p, h = pos, head
    r = dynamics.as_radii(0.05, 6)
    for g, uk in zip(seq, u, strict=True):
        p, h = dynamics.step(p, h, groups[g].astype(bool), uk, r)
    np.testing.assert_array_equal(P[-1], p)
    sizes = groups.sum(axis=1)
    assert dynamics.travel(groups, seq, u) == pytest.approx(float((sizes[seq] * u).sum()))
    driven = np.hypot(*np.diff(P, axis=0).transpose(2, 0, 1)).sum()
    assert driven == pytest.approx(dynamics.travel(groups, seq, u), rel=1e-12)


@pytest.mark.parametrize("bad", [0.0, -1.0, np.nan, [1.0, 0.0, 1.0]])
def test_bad_turning_radius(bad):
    with pytest.raises(ValueError, match="turning_radius"):
        dynamics.as_radii(bad, 3)
