"""``solve_min_effort`` picks its large-swarm settings by swarm size (issue 30): ``scale`` and its rules."""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.planning import nc
from stressbot_gym.planning.nc import NC_SCALE_OPTIONS, SCALE_FROM_N, _settings, solve_min_effort
from stressbot_gym.sim.groups import group_matrix


def _case(n: int, seed: int):
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n))
    return rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2))


def test_the_settings_follow_the_swarm_size_and_given_options_win():
    n = SCALE_FROM_N
    assert _settings({}, n - 1, True) == {}  # below the threshold: the options pass unchanged
    assert _settings({"max_iter": 20}, n, True) == {**NC_SCALE_OPTIONS, "max_iter": 20}
    assert _settings({"steps_per_robot": 8}, n, True) == {**NC_SCALE_OPTIONS, "steps_per_robot": 8}
    # An explicit sequence is the caller's: by size, nothing changes (lp_insert would grow it).
    assert _settings({}, n, False) == {}
    assert _settings({"scale": True}, 5, False) == {**NC_SCALE_OPTIONS, "scale": True}
    assert _settings({"scale": False}, 10 * n, True) == {"scale": False}  # the old defaults
    # lead_room cannot be combined with lp_insert: the given option wins, the set's lp_insert goes.
    room = {"lead_room": (1.0,) * n}
    expected = {k: v for k, v in NC_SCALE_OPTIONS.items() if k != "lp_insert"}
    assert _settings(room, n, True) == {**expected, **room}
    with pytest.raises(ValueError, match="scale must be True, False or None"):
        _settings({"scale": "yes"}, n, True)


def test_below_the_threshold_a_solve_is_the_one_before_scale_existed():
    s, h, g = _case(5, 4)
    G = group_matrix(5)
    plain = solve_min_effort(s, h, g, G, seed=3)
    for scale in (None, False):
        res = solve_min_effort(s, h, g, G, seed=3, scale=scale)
        np.testing.assert_array_equal(res.u, plain.u)
        np.testing.assert_array_equal(res.sequence, plain.sequence)


def test_from_the_threshold_a_solve_takes_the_scale_options(monkeypatch):
    # A 3-robot case stands in for a large swarm (the threshold moved down to it): the default solve
    # is the one with NC_SCALE_OPTIONS, and scale=False is the solve below the threshold.  Two LP rounds
    # instead of 20 keep it short, and show that a given option wins over the set.
    s, h, g = _case(3, 0)
    G = group_matrix(3)
    below = solve_min_effort(s, h, g, G, seed=1, lp_rounds=2)
    explicit = solve_min_effort(s, h, g, G, seed=1, **{**NC_SCALE_OPTIONS, "lp_rounds": 2})
    monkeypatch.setattr(nc, "SCALE_FROM_N", 3)
    auto = solve_min_effort(s, h, g, G, seed=1, lp_rounds=2)
    old = solve_min_effort(s, h, g, G, seed=1, lp_rounds=2, scale=False)
    assert auto.success and explicit.success
    np.testing.assert_array_equal(auto.u, explicit.u)
    np.testing.assert_array_equal(auto.sequence, explicit.sequence)
    np.testing.assert_array_equal(old.u, below.u)
    np.testing.assert_array_equal(old.sequence, below.sequence)
    assert len(explicit.sequence) != len(below.sequence) or not np.array_equal(explicit.u, below.u)
