"""NC's capped leading drives (``lead_room``) and clearance repairs (issue 14), without an environment."""

from __future__ import annotations

import numpy as np
import pytest

from stressbot_gym.planning._nc_core import Clearance, SwarmModel, relaxed_to_lattice
from stressbot_gym.planning.nc import random_sequence, solve_min_effort
from stressbot_gym.sim.groups import group_matrix


def _case(n: int, seed: int):
    rng = np.random.default_rng(seed)
    side = float(np.sqrt(80.0 * n))
    return rng.uniform(0, side, (n, 2)), rng.uniform(0, 2 * np.pi, n), rng.uniform(0, side, (n, 2)), side


def _leading_drive(sequence: np.ndarray, u: np.ndarray, groups: np.ndarray) -> np.ndarray:
    """``(n,)``: what every robot drives before the first step it is not a member of."""
    member = groups.astype(bool)[sequence]  # (k, n)
    out = np.zeros(groups.shape[1])
    for i in range(groups.shape[1]):
        turns = np.flatnonzero(~member[:, i])
        f = int(turns[0]) if turns.size else len(u)
        out[i] = float(u[:f].sum())
    return out


def test_step_caps_split_each_robots_room_over_its_leading_steps():
    G = group_matrix(6)
    rng = np.random.default_rng(0)
    seq = random_sequence(G.shape[0], 24, rng)
    s, h, g, _ = _case(6, 0)
    room = np.full(6, np.inf)
    room[2], room[4] = 0.3, 0.0
    model = SwarmModel(s, h, g, G, seq, 3.5, np.full(6, 0.05), lead_room=room)
    member = G.astype(bool)[seq]
    expect = np.full(24, 3.5)
    for i in (2, 4):
        f = int(np.argmax(~member[:, i])) if (~member[:, i]).any() else 24
        expect[:f] = np.minimum(expect[:f], room[i] / max(f, 1))
    np.testing.assert_allclose(model.u_hi, expect)
    # The relaxation's box keeps r phi + L w within every cap, and the rounding bound agrees.
    _, hi = model.relaxed_bounds()
    k = model.k
    assert np.all(model.r * hi[:k] + model.lattice * hi[k:] <= np.maximum(model.u_hi, 0) + 1e-12)
    phi = np.minimum(hi[:k], 1.0)
    assert np.all(model.r * phi + model.lattice * model.lattice_max(phi) <= model.u_hi + 1e-9)
    assert np.all(model.lattice_max(phi) >= 0)


def test_no_lead_room_leaves_every_cap_at_u_max():
    s, h, g, _ = _case(5, 1)
    G = group_matrix(5)
    model = SwarmModel(
        s, h, g, G, random_sequence(G.shape[0], 20, np.random.default_rng(1)), 3.5, np.full(5, 0.05)
    )
    assert np.all(model.u_hi == 3.5)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_plans_keep_every_leading_drive_within_its_room(seed):
    n = 14
    s, h, g, _ = _case(n, seed)
    G = group_matrix(n)
    rng = np.random.default_rng(seed)
    room = np.where(rng.random(n) < 0.5, rng.uniform(0.0, 0.4, n), np.inf)
    opts = {"adjoint": True, "steps_per_robot": 6, "max_iter": 200}
    res = solve_min_effort(s, h, g, G, seed=seed, lead_room=tuple(room), **opts)
    assert res.success
    lead = _leading_drive(res.sequence, res.u, G)
    assert np.all(lead <= room + 1e-9), (lead[np.isfinite(room)], room[np.isfinite(room)])
    # Without the caps the same solve drives at least one of those robots further.
    free = solve_min_effort(s, h, g, G, seed=seed, **opts)
    assert np.any(_leading_drive(free.sequence, free.u, G) > room + 1e-9)


@pytest.mark.parametrize(
    ("options", "match"),
    [
        ({"lead_room": (1.0, 1.0)}, "one entry per robot"),
        ({"lead_room": (-1.0,) * 5}, "lead_room must be"),
        ({"lead_room": (float("nan"),) * 5}, "lead_room must be"),
        ({"lead_room": "far"}, "lead_room must be"),
        ({"lead_room": (1.0,) * 5, "lp_rounds": 2, "lp_insert": True}, "lp_insert"),
        ({"clearance_repairs": -1}, "clearance_repairs"),
        ({"clearance_repairs": 1.5}, "clearance_repairs"),
        ({"clearance": 1.0, "clearance_hard": 2.0}, "clearance_hard"),
        ({"clearance": 1.0, "clearance_hard": -0.1}, "clearance_hard"),
        ({"clearance": 1.0, "clearance_hard_box": (1.0, 0.0, 0.0, 1.0)}, "clearance_hard_box"),
    ],
)
def test_bad_lead_and_repair_options_raise(options, match):
    s, h, g, _ = _case(5, 0)
    with pytest.raises(ValueError, match=match):
        solve_min_effort(s, h, g, group_matrix(5), **options)


def test_clearance_violation_tests_the_hard_limit_only():
    s = np.array([[0.0, 0.0], [1.0, 0.0], [5.0, 5.0]])
    G = group_matrix(3)  # robot 0 is in group 2 only, robot 1 in group 1
    seq = np.array([2, 1, 2, 1, 0, 0])
    model = SwarmModel(s, np.zeros(3), s.copy(), G, seq, 3.5, np.full(3, 0.05))
    x = np.zeros(2 * model.k)  # nobody moves: robots 0 and 1 stay 1.0 apart
    model.clearance = Clearance(1.2, 100.0, 2, None, (), 0.6)
    assert model.clearance_penalty(x)[0] > 0.0  # inside the soft distance
    assert model.clearance_violation(x) == 0.0  # outside the hard one
    model.clearance = Clearance(1.2, 100.0, 2, None, (), 1.1)
    assert model.clearance_violation(x) > 0.0
    # A moving pivot that leaves the hard box breaks the limit; one that stands does not.
    model.clearance = Clearance(1.2, 100.0, 2, None, (), 0.0, (-0.01, 0.01, -0.01, 0.01))
    assert model.clearance_violation(x) == 0.0
    x[0] = 0.5  # step 0 (group 2) drives robot 0 by r phi = 0.025 along +x
    assert model.clearance_violation(x) > 0.0


@pytest.mark.slow
def test_repairs_never_leave_a_plan_further_from_the_hard_limit():
    n, R = 30, 0.3
    G = group_matrix(n)
    base = {"adjoint": True, "max_iter": 100, "steps_per_robot": 4}
    worse = better = 0
    for seed in range(3):
        s, h, g, side = _case(n, seed)
        g = s + np.clip(g - s, -3.0, 3.0)  # short hops, as NC-CA's sub-goals
        box = (R + 0.3, side - R - 0.3, R + 0.3, side - R - 0.3)
        clear = {
            "clearance": 2 * R + 0.6,
            "clearance_weight": 100.0,
            "clearance_samples": 2,
            "clearance_box": box,
            "clearance_hard": 2 * R + 0.01,
            "clearance_hard_box": (0.0, side, 0.0, side),
        }
        plain = solve_min_effort(s, h, g, G, seed=seed, **base, **clear)
        fixed = solve_min_effort(s, h, g, G, seed=seed, **base, **clear, clearance_repairs=3)
        assert plain.success and fixed.success
        v = []
        for res in (plain, fixed):
            model = SwarmModel(s, h, g, G, res.sequence, 3.5, np.full(n, 0.05))
            model.clearance = Clearance(2 * R + 0.6, 100.0, 2, box, (), 2 * R + 0.01, (0.0, side, 0.0, side))
            v.append(model.clearance_violation(relaxed_to_lattice(model, res.u)))
        worse += v[1] > v[0] + 1e-12
        better += v[1] < v[0]
    assert worse == 0
    assert better >= 1  # the cases are dense enough for the soft term to leave overlaps
