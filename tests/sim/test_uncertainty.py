"""Uncertainty models: exact when off, reproducible when on, rates as configured."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scipy import stats

from stressbot_gym.sim import dynamics, uncertainty
from stressbot_gym.sim.groups import group_matrix
from stressbot_gym.sim.uncertainty import Actuation

NOISY = {"pfsm_error_rate": 0.1, "drive_noise": 0.2, "turn_noise": 0.3, "turning_radius_spread": 0.1}


def plan(n: int, steps: int, seed: int) -> tuple[np.ndarray, ...]:
    groups = group_matrix(n)
    rng = np.random.default_rng(seed)
    seq = rng.integers(0, groups.shape[0], steps)
    u = rng.uniform(0.0, 3.5, steps)
    return groups, seq, u, rng.uniform(0, 20, (n, 2)), rng.uniform(0, 2 * np.pi, n)


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_off_by_default_is_exact_and_draws_nothing(control: str) -> None:
    act = Actuation(control=control)
    assert act.exact
    groups = group_matrix(14)
    rng = np.random.default_rng(0)
    before = rng.bit_generator.state
    r = np.linspace(0.04, 0.06, 14)
    for g in range(groups.shape[0]):
        for u in (0.0, 1e-9, 1.0, 3.5, np.pi):
            res = act(rng, groups[g].astype(bool), u, r, group=g, groups=groups)
            drive, dtheta = dynamics.actuation(groups[g].astype(bool), u, r)
            assert np.array_equal(res.drive, drive) and np.array_equal(res.dtheta, dtheta)
            assert not res.misfire.any()
    assert act.sample_radii(rng, 0.05, 14).tolist() == [0.05] * 14
    assert rng.bit_generator.state == before


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_exact_rollout_equals_dynamics_rollout(control: str) -> None:
    groups, seq, u, pos, head = plan(30, 120, 1)
    res = uncertainty.rollout(
        pos, head, groups, seq, u, 0.05, Actuation(control=control), np.random.default_rng(2)
    )
    P, H = dynamics.rollout(pos, head, groups, seq, u, 0.05)
    assert np.array_equal(res.positions, P) and np.array_equal(res.headings, H)
    assert not res.misfire.any()


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_same_seed_same_result_with_noise_on(control: str) -> None:
    groups, seq, u, pos, head = plan(14, 60, 3)
    act = Actuation(control=control, **NOISY)

    def run(seed: int) -> uncertainty.NoisyRollout:
        rng = np.random.default_rng(seed)
        r = act.sample_radii(rng, 0.05, 14)
        return uncertainty.rollout(pos, head, groups, seq, u, r, act, rng)

    a, b, c = run(11), run(11), run(12)
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.misfire, b.misfire)
    assert not np.array_equal(a.positions, c.positions)
    assert a.misfire.any()


def test_pfsm_path_equals_abstract_path_with_noise_on() -> None:
    # Same draws pick the same misfiring robots; the PFSM-level misread then inverts exactly them.
    groups, seq, u, pos, head = plan(30, 80, 4)
    out = {}
    for control in ("abstract", "pfsm"):
        act = Actuation(control=control, **NOISY)
        rng = np.random.default_rng(5)
        out[control] = uncertainty.rollout(
            pos, head, groups, seq, u, act.sample_radii(rng, 0.05, 30), act, rng
        )
    assert np.array_equal(out["abstract"].positions, out["pfsm"].positions)
    assert np.array_equal(out["abstract"].misfire, out["pfsm"].misfire)


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
@pytest.mark.parametrize("p", [0.02, 0.25])
def test_misfire_rate_matches_configuration(control: str, p: float) -> None:
    groups, seq, u, pos, head = plan(62, 400 if control == "abstract" else 150, 6)
    res = uncertainty.rollout(
        pos,
        head,
        groups,
        seq,
        u,
        0.05,
        Actuation(pfsm_error_rate=p, control=control),
        np.random.default_rng(7),
    )
    k, trials = int(res.misfire.sum()), res.misfire.size
    # two-sided exact binomial test at 1e-3: fails only if the rate is off (the seed is fixed)
    assert stats.binomtest(k, trials, p).pvalue > 1e-3, (k, trials)


@pytest.mark.parametrize("control", ["abstract", "pfsm"])
def test_misfire_inverts_behaviour(control: str) -> None:
    groups = group_matrix(6)
    members = groups[1].astype(bool)
    res = Actuation(pfsm_error_rate=1.0, control=control)(
        np.random.default_rng(0), members, 2.0, 0.05, group=1, groups=groups
    )
    assert res.misfire.all()
    np.testing.assert_array_equal(res.drive, np.where(members, 0.0, 2.0))
    np.testing.assert_array_equal(res.dtheta, np.where(members, 2.0 / 0.05, 0.0))


def test_pfsm_path_cannot_invert_degenerate_robots() -> None:
    # robot 0 is in no group, robot 2 in both of m = 2 groups: no misread changes what they do
    groups = np.array([[0, 1, 1], [0, 0, 1]], dtype=np.int8)
    res = Actuation(pfsm_error_rate=1.0, control="pfsm")(
        np.random.default_rng(0), np.array([False, True, True]), 1.0, 0.05, group=0, groups=groups
    )
    assert res.misfire.tolist() == [False, True, False]
    assert res.drive.tolist() == [0.0, 0.0, 1.0]


def test_actuation_noise_is_relative_non_negative_and_calibrated() -> None:
    act = Actuation(drive_noise=0.2, turn_noise=0.5)
    rng = np.random.default_rng(8)
    n = 20000
    members = np.arange(n) % 2 == 0
    res = act(rng, members, 2.0, 0.05)
    assert (res.drive >= 0).all() and (res.dtheta >= 0).all()
    assert (res.drive[~members] == 0).all() and (res.dtheta[members] == 0).all()
    f_drive, f_turn = res.drive[members] / 2.0, res.dtheta[~members] / 40.0
    se = 5 / np.sqrt(n / 2)  # generous: about 5 standard errors
    assert abs(f_drive.mean() - 1) < 0.2 * se and abs(f_drive.std() / 0.2 - 1) < 2 * se
    assert abs(f_turn.mean() - 1) < 0.5 * se and abs(f_turn.std() / 0.5 - 1) < 4 * se


def test_draw_count_does_not_depend_on_the_selected_group() -> None:
    groups = group_matrix(14)
    act = Actuation(pfsm_error_rate=0.1, drive_noise=0.1)
    states = []
    for g in range(groups.shape[0]):
        rng = np.random.default_rng(9)
        act(rng, groups[g].astype(bool), 1.0, 0.05)
        states.append(rng.bit_generator.state)
    assert all(s == states[0] for s in states)


def test_sample_radii_heterogeneous_and_positive() -> None:
    act = Actuation(turning_radius_spread=0.3)
    r = act.sample_radii(np.random.default_rng(10), 0.05, 40000)
    assert r.shape == (40000,) and (r > 0).all()
    assert r.mean() == pytest.approx(0.05, rel=0.01) and (r / 0.05).std() == pytest.approx(0.3, rel=0.03)
    per_robot = act.sample_radii(np.random.default_rng(10), np.array([0.05, 1.0]), 2)
    assert per_robot[1] / per_robot[0] != 20.0 and (per_robot > 0).all()


def test_scaled_sweeps_every_model() -> None:
    act = Actuation(control="pfsm", **NOISY)
    assert act.scaled(0.0).exact and act.scaled(0.0).control == "pfsm"
    half = act.scaled(0.5)
    assert half.drive_noise == 0.1 and half.pfsm_error_rate == 0.05
    assert act.scaled(20.0).pfsm_error_rate == 1.0
    assert dataclasses.replace(act, drive_noise=0.0).drive_noise == 0.0


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"pfsm_error_rate": -0.1}, r"probability in \[0, 1\]"),
        ({"pfsm_error_rate": 1.5}, r"probability in \[0, 1\]"),
        ({"pfsm_error_rate": float("nan")}, r"probability in \[0, 1\]"),
        ({"pfsm_error_rate": "0.1"}, r"probability in \[0, 1\]"),
        ({"pfsm_error_rate": True}, r"probability in \[0, 1\]"),
        ({"drive_noise": -1.0}, "drive_noise must be a finite relative standard deviation >= 0"),
        ({"turn_noise": float("inf")}, "turn_noise must be"),
        ({"turning_radius_spread": -0.01}, "turning_radius_spread must be"),
        ({"control": "analog"}, "control must be"),
    ],
)
def test_invalid_configuration_raises(kwargs: dict, match: str) -> None:
    with pytest.raises(ValueError, match=match):
        Actuation(**kwargs)


def test_invalid_step_inputs_raise() -> None:
    groups = group_matrix(6)
    members = groups[0].astype(bool)
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="u must be finite and >= 0"):
        Actuation()(rng, members, -1.0, 0.05)
    with pytest.raises(ValueError, match="turning_radius"):
        Actuation()(rng, members, 1.0, -0.05)
    pf = Actuation(control="pfsm")
    with pytest.raises(ValueError, match="group=, groups="):
        pf(rng, members, 1.0, 0.05)
    with pytest.raises(ValueError, match="must equal groups"):
        pf(rng, members, 1.0, 0.05, group=1, groups=groups)
    with pytest.raises(ValueError, match=r"\[0, 3\)"):
        pf(rng, members, 1.0, 0.05, group=3, groups=groups)
