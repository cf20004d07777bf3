import numpy as np
import pytest

from stressbot_gym import group_matrix, min_groups
from stressbot_gym.sim.groups import validate_groups

TABLE_I = [
    [0, 0, 0, 1, 1, 1],
    [0, 1, 1, 0, 0, 1],
    [1, 0, 1, 0, 1, 0],
]


def test_table_i_exactly():
    g = group_matrix(6)
    assert g.shape == (3, 6)
    assert g.tolist() == TABLE_I


@pytest.mark.parametrize("m", range(2, 9))
def test_full_allocation_is_distinct_and_proper(m):
    n = 2**m - 2
    g = group_matrix(n)
    assert g.shape == (m, n)
    cols = {tuple(c) for c in g.T.tolist()}
    assert len(cols) == n
    assert (g.sum(axis=0) >= 1).all() and (g.sum(axis=0) <= m - 1).all()
    # column j-1 is the binary pattern of j, G1 most significant
    for j in range(1, n + 1):
        assert int("".join(map(str, g[:, j - 1])), 2) == j


@pytest.mark.parametrize(("n", "m"), [(1, 2), (2, 2), (3, 3), (6, 3), (7, 4), (14, 4), (15, 5), (254, 8)])
def test_min_groups(n, m):
    assert min_groups(n) == m
    assert group_matrix(n).shape[0] == m


def test_more_groups_than_needed():
    g = group_matrix(5, 4)
    assert g.shape == (4, 5)
    assert g[:, 4].tolist() == [0, 1, 0, 1]


def test_too_many_robots_names_smallest_m():
    with pytest.raises(ValueError, match=r"n_groups >= 4"):
        group_matrix(7, 3)


@pytest.mark.parametrize("bad", [0, -3, 2.5])
def test_bad_robot_count(bad):
    with pytest.raises(ValueError, match="positive integer"):
        group_matrix(bad)


def test_validate_groups():
    assert validate_groups(np.array([[0, 1], [1, 0]])).dtype == np.int8
    with pytest.raises(ValueError, match="only 0 and 1"):
        validate_groups(np.array([[0, 2], [1, 0]]))
    with pytest.raises(ValueError, match="2-D"):
        validate_groups(np.array([0, 1]))
